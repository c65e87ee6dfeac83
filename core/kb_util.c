#define _GNU_SOURCE /* renameat2 (RENAME_NOREPLACE) */
#include "kb_util.h"

#include <ctype.h>
#include <dirent.h>
#include <errno.h>
#include <fcntl.h>
#include <ftw.h>
#include <signal.h>
#include <stdatomic.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

#ifndef KB_VERSION
#define KB_VERSION "0.0.0"
#endif
#ifndef KB_GIT_REVISION
#define KB_GIT_REVISION "unknown"
#endif

static atomic_long g_live_blocks;

void *kb_malloc(size_t size)
{
    void *p = malloc(size ? size : 1);
    if (p)
        atomic_fetch_add(&g_live_blocks, 1);
    return p;
}

void *kb_calloc(size_t count, size_t size)
{
    void *p = calloc(count ? count : 1, size ? size : 1);
    if (p)
        atomic_fetch_add(&g_live_blocks, 1);
    return p;
}

void *kb_realloc(void *ptr, size_t size)
{
    if (!ptr)
        return kb_malloc(size);
    return realloc(ptr, size ? size : 1);
}

void kb_free(void *ptr)
{
    if (!ptr)
        return;
    atomic_fetch_sub(&g_live_blocks, 1);
    free(ptr);
}

long kb_alloc_live(void) { return atomic_load(&g_live_blocks); }

int kb_read_file(const char *path, char **text, size_t *len, kb_error *err)
{
    *text = NULL;
    FILE *f = fopen(path, "rb");
    KB_CHECK(err, f, KB_EINPUT, "%s: cannot open: %s", path, strerror(errno));
    size_t cap = 1 << 16, n = 0;
    char *buf = kb_malloc(cap);
    if (!buf) {
        fclose(f);
        KB_FAIL(err, KB_EFAIL, "%s: out of memory", path);
    }
    for (;;) {
        if (n + 1 >= cap) {
            char *nb = kb_realloc(buf, cap * 2);
            if (!nb) {
                kb_free(buf);
                fclose(f);
                KB_FAIL(err, KB_EFAIL, "%s: out of memory", path);
            }
            buf = nb;
            cap *= 2;
        }
        size_t got = fread(buf + n, 1, cap - n - 1, f);
        n += got;
        if (got == 0)
            break;
    }
    int bad = ferror(f);
    fclose(f);
    if (bad) {
        kb_free(buf);
        KB_FAIL(err, KB_EINPUT, "%s: read error", path);
    }
    buf[n] = '\0';
    *text = buf;
    if (len)
        *len = n;
    return KB_OK;
}

int kb_write_file(const char *path, const void *data, size_t len, kb_error *err)
{
    FILE *f = fopen(path, "wb");
    KB_CHECK(err, f, KB_EFAIL, "%s: cannot create: %s", path, strerror(errno));
    size_t put = fwrite(data, 1, len, f);
    int rc = fclose(f);
    KB_CHECK(err, put == len && rc == 0, KB_EFAIL, "%s: write failed: %s", path, strerror(errno));
    return KB_OK;
}

int kb_mkdir_p(const char *path, kb_error *err)
{
    char buf[4096];
    KB_CHECK(err, strlen(path) < sizeof buf, KB_EINPUT, "path too long: %s", path);
    strcpy(buf, path);
    for (char *p = buf + 1; *p; p++) {
        if (*p != '/')
            continue;
        *p = '\0';
        if (mkdir(buf, 0777) != 0 && errno != EEXIST)
            KB_FAIL(err, KB_EFAIL, "%s: cannot create directory: %s", buf, strerror(errno));
        *p = '/';
    }
    if (mkdir(buf, 0777) != 0 && errno != EEXIST)
        KB_FAIL(err, KB_EFAIL, "%s: cannot create directory: %s", buf, strerror(errno));
    struct stat st;
    KB_CHECK(err, stat(buf, &st) == 0 && S_ISDIR(st.st_mode), KB_EFAIL,
             "%s: exists and is not a directory", buf);
    return KB_OK;
}

static int rm_entry(const char *fpath, const struct stat *sb, int flag, struct FTW *ftw)
{
    (void)sb;
    (void)flag;
    (void)ftw;
    return remove(fpath);
}

int kb_remove_tree(const char *path, kb_error *err)
{
    if (!kb_path_exists(path))
        return KB_OK;
    KB_CHECK(err, nftw(path, rm_entry, 16, FTW_DEPTH | FTW_PHYS) == 0, KB_EFAIL,
             "%s: cannot remove: %s", path, strerror(errno));
    return KB_OK;
}

int kb_path_exists(const char *path)
{
    struct stat st;
    return stat(path, &st) == 0;
}

uint64_t kb_hash64(const void *data, size_t len, uint64_t seed)
{
    const unsigned char *p = data;
    uint64_t h = seed;
    for (size_t i = 0; i < len; i++) {
        h ^= p[i];
        h *= 0x100000001b3ULL;
    }
    return h;
}

int kb_rename_noreplace(const char *from, const char *to)
{
    return renameat2(AT_FDCWD, from, AT_FDCWD, to, RENAME_NOREPLACE);
}

int kb_process_alive(long pid)
{
    if (pid <= 0 || pid > 0x7fffffffL)
        return 0;
    return kill((pid_t)pid, 0) == 0 || errno == EPERM;
}

/* The pid of a temporary name: "X.tmp-PID" or "X.old-PID" (X may start
 * with '.'); 0 when name is not one. */
static long temporary_pid(const char *name)
{
    const char *dash = strrchr(name, '-');
    if (!dash || dash - name < 5 || !isdigit((unsigned char)dash[1]))
        return 0;
    if (strncmp(dash - 4, ".tmp", 4) != 0 && strncmp(dash - 4, ".old", 4) != 0)
        return 0;
    char *end = NULL;
    long pid = strtol(dash + 1, &end, 10);
    return *end == '\0' && pid > 0 ? pid : 0;
}

int kb_is_temporary_name(const char *name)
{
    size_t n = strlen(name);
    return temporary_pid(name) > 0 || (n > 5 && !strcmp(name + n - 5, ".lock"));
}

/* The pid written in a lock file, 0 if unreadable. */
static long lock_owner(const char *path)
{
    FILE *f = fopen(path, "r");
    long pid = 0;
    if (f) {
        if (fscanf(f, "%ld", &pid) != 1)
            pid = 0;
        fclose(f);
    }
    return pid;
}

int kb_clean_stale(const char *dir, const char *base, int *removed, kb_error *err)
{
    if (removed)
        *removed = 0;
    DIR *d = opendir(dir && dir[0] ? dir : ".");
    if (!d)
        return KB_OK; /* nothing to clean (the directory is made later) */
    size_t nb = strlen(base);
    struct dirent *e;
    int rc = KB_OK;
    while ((e = readdir(d)) != NULL && rc == KB_OK) {
        const char *rest = e->d_name + nb;
        if (strncmp(e->d_name, base, nb) != 0 ||
            (strncmp(rest, ".tmp-", 5) && strncmp(rest, ".old-", 5) && strcmp(rest, ".lock")))
            continue;
        char path[4096 + 256];
        snprintf(path, sizeof path, "%s/%s", dir && dir[0] ? dir : ".", e->d_name);
        long pid = !strcmp(rest, ".lock") ? lock_owner(path) : temporary_pid(e->d_name);
        if (pid <= 0 || pid == (long)getpid() || kb_process_alive(pid))
            continue; /* not ours to judge, or a live process is still writing it */
        rc = kb_remove_tree(path, err);
        if (rc == KB_OK && removed)
            (*removed)++;
    }
    closedir(d);
    return rc;
}

/* The directory holding path ("." for a bare name), into buf. */
static void parent_of(const char *path, char *buf, size_t size)
{
    snprintf(buf, size, "%s", path);
    char *slash = strrchr(buf, '/');
    if (!slash)
        snprintf(buf, size, ".");
    else if (slash == buf)
        buf[1] = '\0';
    else
        *slash = '\0';
}

/* Takes the lock "<final>.lock" (exclusive create, holding our pid); a lock
 * left by a dead process is taken over. */
static int take_lock(kb_outdir *o, kb_error *err)
{
    snprintf(o->lock_path, sizeof o->lock_path, "%s.lock", o->final_path);
    for (int attempt = 0; attempt < 2; attempt++) {
        int fd = open(o->lock_path, O_WRONLY | O_CREAT | O_EXCL, 0644);
        if (fd >= 0) {
            char pid[32];
            int n = snprintf(pid, sizeof pid, "%ld\n", (long)getpid());
            int bad = write(fd, pid, (size_t)n) != n;
            bad |= close(fd) != 0;
            if (bad) {
                unlink(o->lock_path);
                KB_FAIL(err, KB_EFAIL, "%s: cannot write: %s", o->lock_path, strerror(errno));
            }
            return KB_OK;
        }
        KB_CHECK(err, errno == EEXIST, KB_EFAIL, "%s: cannot create: %s", o->lock_path,
                 strerror(errno));
        long owner = lock_owner(o->lock_path);
        KB_CHECK(err, owner <= 0 || !kb_process_alive(owner), KB_EINPUT,
                 "%s is being written by process %ld (lock %s): wait for it to finish, or "
                 "choose another --out",
                 o->final_path, owner, o->lock_path);
        if (owner <= 0) {
            /* a lock being written this instant, or damaged: never steal a fresh one */
            struct stat st;
            KB_CHECK(err, stat(o->lock_path, &st) == 0 && time(NULL) - st.st_mtime > 60, KB_EINPUT,
                     "%s is being written by another process (lock %s): wait for it to finish, "
                     "or choose another --out",
                     o->final_path, o->lock_path);
        }
        unlink(o->lock_path); /* its owner is gone */
    }
    KB_FAIL(err, KB_EINPUT, "%s: another process keeps taking the lock %s", o->final_path,
            o->lock_path);
}

static void release_lock(kb_outdir *o)
{
    if (o->lock_path[0] && lock_owner(o->lock_path) == (long)getpid())
        unlink(o->lock_path);
    o->lock_path[0] = '\0';
}

int kb_outdir_begin(kb_outdir *o, const char *final_path, int force, kb_error *err)
{
    memset(o, 0, sizeof *o);
    KB_CHECK(err, strlen(final_path) + 32 < sizeof o->final_path, KB_EINPUT,
             "output path too long: %s", final_path);
    snprintf(o->final_path, sizeof o->final_path, "%s", final_path);
    /* Strip trailing slashes so the temporary sibling is next to it. */
    size_t n = strlen(o->final_path);
    while (n > 1 && o->final_path[n - 1] == '/')
        o->final_path[--n] = '\0';
    o->force = force;
    char parent[4096];
    parent_of(o->final_path, parent, sizeof parent);
    KB_CALL(kb_mkdir_p(parent, err));
    KB_CHECK(err, access(parent, W_OK | X_OK) == 0, KB_EINPUT,
             "%s: the output directory's parent %s is not writable: %s", o->final_path, parent,
             strerror(errno));
    KB_CALL(take_lock(o, err));
    const char *base = strrchr(o->final_path, '/');
    int rc = kb_clean_stale(parent, base ? base + 1 : o->final_path, NULL, err);
    if (rc == KB_OK && !force && kb_path_exists(o->final_path))
        rc = kb_error_set(err, KB_EINPUT, __FILE__, __LINE__,
                          "%s already exists: pass --force to replace it, or choose another --out",
                          o->final_path);
    if (rc == KB_OK) {
        snprintf(o->tmp_path, sizeof o->tmp_path, "%s.tmp-%ld", o->final_path, (long)getpid());
        rc = kb_remove_tree(o->tmp_path, err);
    }
    if (rc == KB_OK)
        rc = kb_mkdir_p(o->tmp_path, err);
    if (rc != KB_OK) {
        release_lock(o);
        return rc;
    }
    o->active = 1;
    return KB_OK;
}

int kb_outdir_commit(kb_outdir *o, kb_error *err)
{
    KB_CHECK(err, o->active, KB_EFAIL, "internal: output directory not active");
    if (!o->force) {
        /* never replace what appeared meanwhile (made by something else than
         * kneebench, which would have held the lock) */
        if (kb_rename_noreplace(o->tmp_path, o->final_path) != 0) {
            int e = errno;
            o->active = 0; /* keep the results: they are not lost */
            release_lock(o);
            KB_FAIL(err, e == EEXIST || e == ENOTEMPTY ? KB_EINPUT : KB_EFAIL,
                    "%s: cannot move the results in place (%s); they are kept in %s",
                    o->final_path, e == EEXIST || e == ENOTEMPTY ? "it already exists" : strerror(e),
                    o->tmp_path);
        }
    } else if (kb_path_exists(o->final_path)) {
        char old[4200];
        snprintf(old, sizeof old, "%s.old-%ld", o->final_path, (long)getpid());
        KB_CHECK(err, rename(o->final_path, old) == 0, KB_EFAIL, "%s: cannot replace: %s",
                 o->final_path, strerror(errno));
        if (rename(o->tmp_path, o->final_path) != 0) {
            int e = errno;
            rename(old, o->final_path);
            KB_FAIL(err, KB_EFAIL, "%s: cannot move results in place: %s", o->final_path, strerror(e));
        }
        KB_CALL(kb_remove_tree(old, err));
    } else {
        KB_CHECK(err, rename(o->tmp_path, o->final_path) == 0, KB_EFAIL,
                 "%s: cannot move results in place: %s", o->final_path, strerror(errno));
    }
    o->active = 0;
    release_lock(o);
    return KB_OK;
}

void kb_outdir_abort(kb_outdir *o)
{
    if (o->active)
        kb_remove_tree(o->tmp_path, NULL);
    o->active = 0;
    release_lock(o);
}

const char *kb_version(void) { return KB_VERSION; }
const char *kb_git_revision(void) { return KB_GIT_REVISION; }
