/* kb_fuzz.c - the scratch files of the fuzz targets (kb_fuzz.h). */
#define _XOPEN_SOURCE 700
#include "kb_fuzz.h"

#include <dirent.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "kb_error.h"

static char dir[256];

/* Removes the scratch directory and the files in it at exit. */
static void remove_dir(void)
{
    DIR *d = opendir(dir);
    struct dirent *e;
    while (d && (e = readdir(d)) != NULL) {
        char path[600];
        if (e->d_name[0] == '.')
            continue;
        snprintf(path, sizeof path, "%s/%s", dir, e->d_name);
        unlink(path);
    }
    if (d)
        closedir(d);
    rmdir(dir);
}

const char *kb__fuzz_dir(void)
{
    if (!dir[0]) {
        const char *tmp = getenv("TMPDIR");
        snprintf(dir, sizeof dir, "%s/kb_fuzz_XXXXXX", tmp && tmp[0] ? tmp : "/tmp");
        if (!mkdtemp(dir)) {
            dir[0] = '\0';
            return NULL;
        }
        atexit(remove_dir);
    }
    return dir;
}

const char *kb__fuzz_file(const uint8_t *data, size_t size, const char *suffix)
{
    static char path[512];
    const char *d = kb__fuzz_dir();
    if (!d)
        return NULL;
    snprintf(path, sizeof path, "%s/input%s", d, suffix);
    FILE *f = fopen(path, "wb");
    if (!f)
        return NULL;
    size_t put = size ? fwrite(data, 1, size, f) : 0;
    int bad = fclose(f) != 0 || put != size;
    return bad ? NULL : path;
}

void kb__fuzz_report(int status, const struct kb_error *err)
{
    if (getenv("KB_FUZZ_VERBOSE"))
        fprintf(stderr, "  -> %s%s%s\n", kb_status_name(status), status ? ": " : "",
                status ? err->message : "");
}
