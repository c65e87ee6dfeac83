/* kb_preflight.h - what can be checked about a study before any work starts.
 *
 * `config --check`, `run` and the default job call these so that a study
 * that would fail after minutes (a missing load file, an unwritable output
 * directory, a mesh density that leaves no contact or needs more memory than
 * the machine has, a sweep member with a value its key does not allow) fails
 * at once with exit code 2 and a message that names the key or file.
 *
 * Memory estimate: the parametric design meshes its articular surfaces at
 * design.parametric.articular_density_per_mm2 triangles per mm^2; the
 * articular area of the femur, insert and patella together is at most
 * 3 x insert footprint (width x depth). A run needs about
 * KB_PREFLIGHT_BASE_BYTES plus KB_PREFLIGHT_BYTES_PER_TRIANGLE per articular
 * triangle (measured peak RSS of `kneebench run`, docs/reliability.md). */
#ifndef KB_PREFLIGHT_H
#define KB_PREFLIGHT_H

#include <stddef.h>

#include "kb_error.h"
#include "kb_study.h"

/* Coarsest articular mesh that still resolves contact: the triangle edge
 * sqrt(2 / density) / 1.03 stays below 4 mm. */
#define KB_PREFLIGHT_MIN_DENSITY_PER_MM2 0.125
#define KB_PREFLIGHT_BASE_BYTES (400.0 * 1024 * 1024)
#define KB_PREFLIGHT_BYTES_PER_TRIANGLE 2048.0

/* Estimated peak memory (bytes) of one run of study s. */
double kb_preflight_memory_bytes(const kb_study *s);

/* Checks study s: mesh density (range and memory against the machine's
 * physical memory), imported mesh files readable, every load file of its
 * cycles readable and valid (read in full, as the run would). KB_EINPUT
 * with a message naming the key or file. */
int kb_preflight_study(const kb_study *s, kb_error *err);

/* Checks that out_dir can be written: it, or the nearest existing ancestor
 * it would be created in, is a writable directory. KB_EINPUT otherwise. */
int kb_preflight_output(const char *out_dir, kb_error *err);

/* Checks a study file as `config --check` does: kb_study_load, then, when
 * the file has a `sweep:` section, the sweep and every member's values;
 * kb_preflight_study on the base study and on every member whose design
 * differs. *members (may be NULL) receives the member count (1 without a
 * sweep). */
int kb_preflight_file(const char *path, int *members, kb_error *err);

#endif
