/* kb_util.h - memory accounting, files and output directories.
 *
 * Memory: kb_malloc/kb_calloc/kb_realloc/kb_free wrap the C allocator and keep
 * a process-wide count of live blocks so a test can assert that a module
 * released everything it allocated (kb_alloc_live()). They return NULL on
 * failure like malloc; callers check and return KB_EFAIL.
 *
 * Output directories are written atomically: kb_outdir_begin creates a
 * hidden temporary sibling "<dir>.tmp-<pid>", the caller writes into it, and
 * kb_outdir_commit renames it over <dir> (only when complete). An existing
 * <dir> is never touched unless force is set. kb_outdir_abort removes the
 * temporary directory, so a failure never leaves partial output that looks
 * complete and never clobbers an earlier result.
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
    int active;
} kb_outdir;

/* Prepares writing into final_path. Fails with KB_EINPUT if final_path exists
 * and force is 0 (message says to pass --force). On success o->tmp_path is an
 * empty, existing directory to write into. */
int kb_outdir_begin(kb_outdir *o, const char *final_path, int force, kb_error *err);

/* Replaces final_path by the temporary directory (removing an old final_path
 * first when force was given). */
int kb_outdir_commit(kb_outdir *o, kb_error *err);

/* Removes the temporary directory if still active. Safe to call twice. */
void kb_outdir_abort(kb_outdir *o);

/* The program version ("0.1.0") and git revision captured at build time
 * ("unknown" outside a git checkout). */
const char *kb_version(void);
const char *kb_git_revision(void);

#endif
