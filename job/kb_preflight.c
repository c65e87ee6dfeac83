/* kb_preflight.c - checks before work starts (contract in kb_preflight.h). */
#define _XOPEN_SOURCE 700
#include "kb_preflight.h"

#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "kb_loads.h"
#include "kb_sweep.h"
#include "kb_util.h"

double kb_preflight_memory_bytes(const kb_study *s)
{
    const kb_parametric_design *p = &s->design.parametric;
    double area = 3.0 * p->insert_width_mm * p->insert_depth_mm;
    return KB_PREFLIGHT_BASE_BYTES + KB_PREFLIGHT_BYTES_PER_TRIANGLE * p->articular_density_per_mm2 * area;
}

static double physical_memory_bytes(void)
{
    long pages = sysconf(_SC_PHYS_PAGES), size = sysconf(_SC_PAGESIZE);
    return pages > 0 && size > 0 ? (double)pages * (double)size : 0.0;
}

static int check_readable(const kb_study *s, const char *key, const char *path, kb_error *err)
{
    struct stat st;
    const char *study = s->source_path[0] ? s->source_path : "study";
    KB_CHECK(err, stat(path, &st) == 0, KB_EINPUT, "%s: key '%s': file %s: %s", study, key, path,
             strerror(errno));
    KB_CHECK(err, S_ISREG(st.st_mode) && access(path, R_OK) == 0, KB_EINPUT,
             "%s: key '%s': %s is not a readable file", study, key, path);
    return KB_OK;
}

int kb_preflight_study(const kb_study *s, kb_error *err)
{
    const kb_parametric_design *p = &s->design.parametric;
    double d = p->articular_density_per_mm2;
    KB_CHECK(err, d >= KB_PREFLIGHT_MIN_DENSITY_PER_MM2, KB_EINPUT,
             "%s: key 'design.parametric.articular_density_per_mm2': value %g: expected at least "
             "%g triangles/mm2 (coarser meshes, edges above 4 mm, cannot resolve the contact)",
             s->source_path[0] ? s->source_path : "study", d, KB_PREFLIGHT_MIN_DENSITY_PER_MM2);
    double need = kb_preflight_memory_bytes(s), have = physical_memory_bytes();
    KB_CHECK(err, have <= 0 || need <= 0.8 * have, KB_EINPUT,
             "%s: key 'design.parametric.articular_density_per_mm2': value %g needs about %.3g GB "
             "of memory (%.3g articular triangles), more than 80 %% of this machine's %.3g GB",
             s->source_path[0] ? s->source_path : "study", d, need / 1e9,
             d * 3.0 * p->insert_width_mm * p->insert_depth_mm, have / 1e9);
    const kb_mesh_component *parts[4] = {&s->design.femur, &s->design.insert, &s->design.patella,
                                         &s->design.tray};
    static const char *const keys[4] = {"design.femur.file", "design.insert.file",
                                        "design.patella.file", "design.tray.file"};
    for (int k = 0; k < 4; k++)
        if (parts[k]->file[0])
            KB_CALL(check_readable(s, keys[k], parts[k]->file, err));
    int n = s->loads.n_cycles;
    for (int i = 0; i < n; i++) {
        const kb_cycle_spec *c = &s->loads.cycles[i];
        if (!c->file[0])
            continue; /* the built-in synthetic stand-in */
        char key[64];
        snprintf(key, sizeof key, "loads.cycles[%d].file", i);
        KB_CALL(check_readable(s, key, c->file, err));
        if (c->flexion_file[0]) {
            snprintf(key, sizeof key, "loads.cycles[%d].flexion_file", i);
            KB_CALL(check_readable(s, key, c->flexion_file, err));
        }
        kb_load_cycle cycle;
        KB_CALL(kb_load_cycle_from_spec(c, s->loads.steps, &cycle, err));
        kb_load_cycle_free(&cycle);
    }
    return KB_OK;
}

int kb_preflight_output(const char *out_dir, kb_error *err)
{
    char dir[4096];
    KB_CHECK(err, out_dir && out_dir[0] && strlen(out_dir) < sizeof dir, KB_EINPUT,
             "output directory: empty or too long path");
    snprintf(dir, sizeof dir, "%s", out_dir);
    for (;;) {
        struct stat st;
        if (stat(dir, &st) == 0) {
            KB_CHECK(err, S_ISDIR(st.st_mode), KB_EINPUT,
                     "output directory %s: %s exists and is not a directory", out_dir, dir);
            KB_CHECK(err, access(dir, W_OK | X_OK) == 0, KB_EINPUT,
                     "output directory %s: %s is not writable: %s", out_dir, dir, strerror(errno));
            return KB_OK;
        }
        char *slash = strrchr(dir, '/');
        if (!slash)
            snprintf(dir, sizeof dir, ".");
        else if (slash == dir)
            dir[1] = '\0';
        else
            *slash = '\0';
    }
}

/* 1 when the file has a top-level `sweep:` key. */
static int has_sweep(const char *path)
{
    char *text = NULL;
    if (kb_read_file(path, &text, NULL, NULL) != KB_OK)
        return 0;
    int found = 0;
    for (const char *p = text; p && *p && !found; p = strchr(p, '\n')) {
        if (*p == '\n')
            p++;
        found = !strncmp(p, "sweep:", 6);
    }
    kb_free(text);
    return found;
}

int kb_preflight_file(const char *path, int *members, kb_error *err)
{
    if (members)
        *members = 1;
    kb_study *s = kb_malloc(sizeof *s);
    KB_CHECK(err, s, KB_EFAIL, "out of memory");
    int rc = kb_study_load(path, s, err);
    if (rc == KB_OK)
        rc = kb_preflight_study(s, err);
    if (rc == KB_OK && s->outputs.dir[0])
        rc = kb_preflight_output(s->outputs.dir, err);
    kb_sweep *sw = NULL;
    if (rc == KB_OK && has_sweep(path))
        rc = kb_sweep_load(path, &sw, err);
    for (int i = 0; rc == KB_OK && sw && i < kb_sweep_members(sw); i++) {
        kb_study *m = kb_malloc(sizeof *m);
        rc = m ? kb_sweep_member(sw, i, m, err)
               : kb_error_set(err, KB_EFAIL, __FILE__, __LINE__, "out of memory");
        if (rc == KB_OK && !kb_sweep_same_design(m, s))
            rc = kb_preflight_study(m, err);
        if (rc != KB_OK && m)
            rc = kb_error_set(err, rc, __FILE__, __LINE__, "sweep member %d", i);
        kb_free(m);
    }
    if (rc == KB_OK && sw && members)
        *members = kb_sweep_members(sw);
    kb_sweep_destroy(&sw);
    kb_free(s);
    return rc;
}
