/* kb_loads.h - load cycles: standardized in-vivo tibial loads plus flexion.
 *
 * A kb_load_cycle holds n samples of one activity cycle for a RIGHT knee
 * (left-knee data are mirrored on reading), scaled to the study body weight:
 *   time_s[n], cycle_pct[n] (0..100), flexion_deg[n],
 *   force_N[3n]   force acting ON THE TRAY (from the femur), OrthoLoad
 *                 convention: +x lateral, +y anterior, +z superior, so axial
 *                 compression is negative z; row-major, sample i at [3i..3i+2];
 *   moment_Nm[3n] tibial moments in the same frame and convention.
 * The model's F^B (MODEL.md section 5: load that tissues and ground exert on
 * the tibia) is the negative of force_N: use kb_load_cycle_tibial_load.
 *
 * The cycle owns its arrays; kb_load_cycle_free releases them. `synthetic`
 * is 1 for the built-in stand-in, and later stages print that.
 */
#ifndef KB_LOADS_H
#define KB_LOADS_H

#include <stddef.h>
#include <stdint.h>

#include "kb_error.h"
#include "kb_study.h"

#define KB_SYNTHETIC_NOTICE \
    "SYNTHETIC stand-in shaped after published peaks, not measured data"

typedef struct kb_load_cycle {
    char name[KB_NAME_MAX];          /* cycle name, e.g. "kneebend" */
    char source[KB_PATH_MAX];        /* file read, or "built-in synthetic" */
    char provenance[1024];           /* free text: header comments, subject, sheet */
    int synthetic;                   /* 1 = not measured data */
    uint64_t source_hash;            /* kb_hash64 of the source bytes (or of the samples) */
    double body_weight_N;            /* body weight the forces are scaled to */
    size_t n;                        /* number of samples */
    double *time_s;
    double *cycle_pct;
    double *flexion_deg;
    double *force_N;                 /* n x 3 */
    double *moment_Nm;               /* n x 3 */
} kb_load_cycle;

/* Options for reading a measured file. Zero means default. */
typedef struct kb_load_options {
    double body_weight_N;            /* scale forces to this body weight; 0 = 981 N (100 kg) */
    const char *side;                /* "right", "left" or NULL/"" = from the file or its name */
    const char *sheet;               /* xlsx sheet; NULL = "Dat_HIGH100" */
    const char *flexion_path;        /* AKF only: CSV with time_s,flexion_deg */
    const char *name;                /* cycle name to record; NULL = from the file name */
} kb_load_options;

/* Reads a load file, choosing the reader by extension: .csv (kneebench CSV,
 * docs/loads.md), .akf/.txt (OrthoLoad AKF text), .xlsx (OrthoLoad workbook).
 * Bad input fails with KB_EINPUT naming file, line (or row) and column. */
int kb_load_cycle_read(const char *path, const kb_load_options *opt, kb_load_cycle *out,
                       kb_error *err);

/* Builds the synthetic stand-in of LOADS.md for one cycle with n_samples
 * samples (601 for 600 steps). Deterministic; sets synthetic = 1. */
int kb_load_cycle_synth(kb_cycle_kind kind, size_t n_samples, kb_load_cycle *out, kb_error *err);

/* Writes the cycle as kneebench CSV (header comment block with provenance,
 * sign convention and, when synthetic, the SYNTHETIC notice). The file is
 * written to "<path>.tmp-<pid>" and renamed over path when complete. */
int kb_load_cycle_write_csv(const kb_load_cycle *c, const char *path, kb_error *err);

/* Same, but without force an existing path is never replaced: KB_EINPUT
 * "already exists: pass --force" (checked again at the final rename, which
 * cannot replace a file that appeared meanwhile). The temporaries of killed
 * writers of path ("<path>.tmp-PID" of a dead PID) are removed first. */
int kb_load_cycle_save_csv(const kb_load_cycle *c, const char *path, int force, kb_error *err);

/* Resamples to n samples evenly spaced in time (linear interpolation). */
int kb_load_cycle_resample(const kb_load_cycle *in, size_t n, kb_load_cycle *out, kb_error *err);

/* Loads the cycle a study asks for (file or built-in synthetic), resampled
 * to steps + 1 samples. */
int kb_load_cycle_from_spec(const kb_cycle_spec *spec, int steps, kb_load_cycle *out, kb_error *err);

/* F^B at sample i in N (tibia frame): the negative of force_N. */
void kb_load_cycle_tibial_load(const kb_load_cycle *c, size_t i, double FB[3]);

/* Releases the arrays and zeroes the struct. Accepts NULL. */
void kb_load_cycle_free(kb_load_cycle *c);

#endif
