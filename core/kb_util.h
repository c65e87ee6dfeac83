/* kb_util.h - memory accounting, files and output directories.
 *
 * Memory: kb_malloc/kb_calloc/kb_realloc/kb_free wrap the C allocator and keep
 * a process-wide count of live blocks so a test can assert that a module
 * released everything it allocated (kb_alloc_live()). They return NULL on
 * failure like malloc; callers check and return KB_EFAIL.
 *
 * Output directories are written atomically: kb_outdir_begin claims <dir>
 * by creating the lock file "<dir>.lock" exclusively (it holds the pid; a
 * second process writing the same <dir> is refused with KB_EINPUT before it
 * starts work), creates a temporary sibling "<dir>.tmp-<pid>", the caller
 * writes into it, and kb_outdir_commit renames it to <dir> (only when
 * complete; without force the rename never replaces a <dir> that appeared
 * meanwhile: the results are then kept in the temporary directory and the
 * message says where). An existing <dir> is never touched unless force is
 * set. kb_outdir_abort removes the temporary directory, so a failure never
 * leaves partial output that looks complete and never clobbers an earlier
 * result. The temporaries and lock of <dir> left by a killed process
 * ("<dir>.tmp-PID", "<dir>.old-PID", "<dir>.lock" whose process is gone) are
 * removed by kb_clean_stale, which kb_outdir_begin runs first.
 */
#ifndef KB_UTIL_H
#define KB_UTIL_H

#include <stddef.h>
#include <stdint.h>

#include "kb_error.h"

void *kb_malloc(size_t size);
void *kb_calloc(size_t count, size_t size);
/* Like realloc; a NULL return leaves ptr valid and counted. */
void *kb_realloc(void *ptr, size_t size);
/* Accepts NULL. */
void kb_free(void *ptr);
/* Number of blocks obtained from kb_malloc/kb_calloc/kb_realloc and not yet freed. */
long kb_alloc_live(void);

/* Reads a whole file into a NUL-terminated buffer that the caller frees with
 * kb_free. *len (may be NULL) receives the length without the NUL.
 * Fails with KB_EINPUT when the file cannot be opened. */
int kb_read_file(const char *path, char **text, size_t *len, kb_error *err);

/* Writes len bytes to path (created or truncated). */
int kb_write_file(const char *path, const void *data, size_t len, kb_error *err);

/* Creates a directory and its parents (like mkdir -p). Existing directories are fine. */
int kb_mkdir_p(const char *path, kb_error *err);

/* Removes a directory tree (like rm -rf). A missing path is fine. */
int kb_remove_tree(const char *path, kb_error *err);

/* Returns 1 if path exists (file or directory), else 0. */
int kb_path_exists(const char *path);

/* 64-bit FNV-1a hash of bytes, printed by callers as 16 hex digits. It
 * identifies inputs in provenance records; it is not a security hash. */
uint64_t kb_hash64(const void *data, size_t len, uint64_t seed);
#define KB_HASH64_SEED 0xcbf29ce484222325ULL

/* Atomic output directory (see the header comment). */
typedef struct kb_outdir {
    char final_path[4096];
    char tmp_path[4096];
    char lock_path[4096 + 8];
    int force;
    int active;
} kb_outdir;

/* Prepares writing into final_path (creating its parent directories).
 * Fails with KB_EINPUT if final_path exists and force is 0 (message says to
 * pass --force), if another live process holds its lock, or if the parent
 * is not writable. On success o->tmp_path is an empty, existing directory to
 * write into and the lock is held until commit or abort. */
int kb_outdir_begin(kb_outdir *o, const char *final_path, int force, kb_error *err);

/* Replaces final_path by the temporary directory (removing an old final_path
 * first when force was given). */
int kb_outdir_commit(kb_outdir *o, kb_error *err);

/* Removes the temporary directory if still active. Safe to call twice. */
void kb_outdir_abort(kb_outdir *o);

/* Renames from to to, failing (errno EEXIST) instead of replacing an
 * existing to. Returns 0 or -1 with errno set, like rename. */
int kb_rename_noreplace(const char *from, const char *to);

/* 1 when a process with this pid exists (also when it is another user's). */
int kb_process_alive(long pid);

/* 1 when name is a kneebench temporary or lock ("X.tmp-PID", ".X.tmp-PID",
 * "X.old-PID", "X.lock"): listings of results skip such entries. */
int kb_is_temporary_name(const char *name);

/* Removes, in dir, the temporaries and the lock of base ("base.tmp-PID",
 * "base.old-PID", "base.lock"; base may start with '.') whose process no
 * longer runs; never those of live processes or of this one, never any
 * other name. *removed (may be NULL) receives the count. A missing dir is
 * fine. */
int kb_clean_stale(const char *dir, const char *base, int *removed, kb_error *err);

/* The program version ("0.1.0") and git revision captured at build time
 * ("unknown" outside a git checkout). */
const char *kb_version(void);
const char *kb_git_revision(void);

#endif
