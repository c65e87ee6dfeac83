#define _XOPEN_SOURCE 700
#include "kb_util.h"

#include <errno.h>
#include <ftw.h>
#include <stdatomic.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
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

int kb_outdir_begin(kb_outdir *o, const char *final_path, int force, kb_error *err)
{
    memset(o, 0, sizeof *o);
    KB_CHECK(err, strlen(final_path) + 32 < sizeof o->final_path, KB_EINPUT,
             "output path too long: %s", final_path);
    KB_CHECK(err, force || !kb_path_exists(final_path), KB_EINPUT,
             "%s already exists: pass --force to replace it, or choose another --out", final_path);
    snprintf(o->final_path, sizeof o->final_path, "%s", final_path);
    /* Strip trailing slashes so the temporary sibling is next to it. */
    size_t n = strlen(o->final_path);
    while (n > 1 && o->final_path[n - 1] == '/')
        o->final_path[--n] = '\0';
    snprintf(o->tmp_path, sizeof o->tmp_path, "%s.tmp-%ld", o->final_path, (long)getpid());
    KB_CALL(kb_remove_tree(o->tmp_path, err));
    KB_CALL(kb_mkdir_p(o->tmp_path, err));
    o->active = 1;
    return KB_OK;
}

int kb_outdir_commit(kb_outdir *o, kb_error *err)
{
    KB_CHECK(err, o->active, KB_EFAIL, "internal: output directory not active");
    if (kb_path_exists(o->final_path)) {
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
    return KB_OK;
}

void kb_outdir_abort(kb_outdir *o)
{
    if (!o->active)
        return;
    kb_remove_tree(o->tmp_path, NULL);
    o->active = 0;
}

const char *kb_version(void) { return KB_VERSION; }
const char *kb_git_revision(void) { return KB_GIT_REVISION; }
