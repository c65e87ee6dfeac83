/* kb_sweep.h - parameter studies: the `sweep:` section of a study file, the
 * members it defines, and the per-member study.
 *
 * A sweep is a base study (every key of the file except `sweep:`, read by
 * kb_study_load) plus a list of swept parameters, each a numeric study key
 * by its dotted path (the same keys as the study file, docs/study.md):
 *
 *   sweep:
 *     grid:                                  # full factorial, listed order
 *       soft_tissue.patellar_tendon_stiffness_N_per_mm: [300, 500, 1000, 2000]
 *       soft_tissue.patella_height_offset_mm: {from: -6, to: 6, step: 2}
 *     latin_hypercube:                       # optional, crossed with the grid
 *       samples: 8
 *       seed: 1
 *       ranges:
 *         materials.friction: [0, 0.1]
 *
 * Members are numbered 0 .. n-1. The grid is enumerated with the first
 * parameter varying slowest (nested loops in the listed order); with both a
 * grid and a Latin hypercube every grid point is crossed with every sample
 * (sample index fastest). Latin-hypercube samples put exactly one sample in
 * each of the `samples` equal strata of every range (uniform within the
 * stratum, strata permuted independently per parameter), reproducibly from
 * the seed (its own 64-bit generator, independent of the C library).
 *
 * Values are not range-checked when the sweep is loaded: kb_sweep_member
 * applies them to a copy of the base study and fails (KB_EINPUT) for a value
 * the key does not allow, naming the file and line where it was given, so
 * one bad value fails one member and the others can go on.
 *
 * Lifecycle: kb_sweep_load / kb_sweep_* queries / kb_sweep_destroy(&sw).
 */
#ifndef KB_SWEEP_H
#define KB_SWEEP_H

#include <stdint.h>

#include "kb_error.h"
#include "kb_geometry.h"
#include "kb_study.h"

#define KB_SWEEP_MAX_PARAMS 16
#define KB_SWEEP_MAX_VALUES 1024
#define KB_SWEEP_MAX_MEMBERS 100000

typedef struct kb_sweep kb_sweep;

/* Reads a study file with a `sweep:` section: the base study through
 * kb_study_load (which ignores `sweep:`) and the section itself. Fails with
 * KB_EINPUT and "FILE:LINE: key 'sweep...': ..." for a missing or malformed
 * section, a key path that is not a numeric study key, a non-number value,
 * an empty list, a bad range or sample count, a parameter given twice, or
 * more than KB_SWEEP_MAX_MEMBERS members. */
int kb_sweep_load(const char *path, kb_sweep **out, kb_error *err);

/* Parses only the sweep section of study text (file names the text in
 * messages); base study keys are not looked at. For tests and tools. */
int kb_sweep_parse(const char *file, const char *text, size_t len, kb_sweep **out,
                   kb_error *err);

/* Releases a sweep; accepts NULL and *sw == NULL, sets *sw to NULL. */
void kb_sweep_destroy(kb_sweep **sw);

/* The base study (defaults for a sweep made by kb_sweep_parse). */
const kb_study *kb_sweep_base(const kb_sweep *sw);

/* Number of members (>= 1) and of swept parameters. */
int kb_sweep_members(const kb_sweep *sw);
int kb_sweep_params(const kb_sweep *sw);

/* Dotted key path of parameter j (0 .. params-1); units are in the key
 * name (..._N_per_mm, ..._mm). */
const char *kb_sweep_param_path(const kb_sweep *sw, int j);

/* Value of parameter j in member i. */
double kb_sweep_value(const kb_sweep *sw, int i, int j);

/* Fills study with member i: the base study with every swept value applied
 * and the result validated (kb_study_validate). name is "<base>-NNN". A
 * value out of the key's range fails with KB_EINPUT "FILE:LINE: key 'K':
 * value V: expected ..." (the line of the value, or of the range for a
 * Latin-hypercube parameter). */
int kb_sweep_member(const kb_sweep *sw, int i, kb_study *study, kb_error *err);

/* Sets the numeric study key `path` (a KB__DOUBLE or KB__INT field of the
 * study schema) of study to value, checking it against the key's range.
 * file and line (may be NULL / 0) prefix the message of a failure:
 * unknown or non-numeric key, non-integer value for an integer key, value
 * out of range, NaN or infinity; all KB_EINPUT. */
int kb_sweep_set_value(kb_study *study, const char *path, double value, const char *file,
                       int line, kb_error *err);

/* A 64-bit hash of a resolved study, by which a re-run recognises a member
 * it solved already (member.txt). It is kb_hash64 (FNV-1a 64, seed
 * KB_HASH64_SEED) of the YAML text kb_study_write prints for the study with
 * outputs.dir and the source path emptied and the name set to
 * "sweep-member" (where a member is written, where it was read from and its
 * index do not change its results), its comments dropped (a '#' outside a
 * quoted string to the end of the line, then trailing blanks and empty
 * lines).
 *
 * So it depends on exactly: every key's path, nesting and order in the
 * study schema, and every value as kb_study_write formats it (numbers in
 * the shortest %g form that reads back exactly, strings quoted, cycles by
 * name). It does not depend on the key documentation or the kneebench
 * version, the machine, compiler, byte order or run: equal studies give
 * equal hashes in every build with the same key table (test_sweep checks
 * the defaults' hash against a recorded value). Adding, renaming or moving
 * a key, or changing a default or the number format, changes every hash:
 * a resumed sweep then solves every member again, which is right when the
 * new key can change results; update the recorded value in test_sweep. */
int kb_sweep_study_hash(const kb_study *study, uint64_t *hash, kb_error *err);

/* 1 when two studies build the same implant meshes and distance field
 * (their design sections are equal; for imported femur or insert meshes
 * also the soft-tissue keys the landmarks depend on), else 0. */
int kb_sweep_same_design(const kb_study *a, const kb_study *b);

/* Makes *view a copy of shared (an implant built for a study with the same
 * design, kb_sweep_same_design) whose landmarks are those of study: for a
 * parametric design they are recomputed (patella height, Q angle and the
 * quadriceps tendon thickness change only landmarks). view shares shared's
 * meshes and distance field: never pass it to kb_implant_destroy, and keep
 * shared alive while view is used. Fails like kb_implant_create does for
 * landmarks that cannot be placed (KB_EINPUT). */
int kb_sweep_implant_view(const kb_implant *shared, const kb_study *study, kb_implant *view,
                          kb_error *err);

#endif
