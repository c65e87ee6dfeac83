/* report_fixture.h - run directories with known contents for the report
 * tests and the report benchmark: a state.h5 written through the state
 * writer from closed-form curves (so every number the report prints can be
 * predicted), an optional INCOMPLETE run, optional render/ media (H.264
 * videos and PNG key frames through the OpenCV shim) and a verify.csv. */
#ifndef REPORT_FIXTURE_H
#define REPORT_FIXTURE_H

#include "kb_error.h"

/* The closed-form run. Step i of n_steps, t = i / n_steps:
 *   flexion      = 98 sin(pi t) deg (0 -> 98 -> 0), cycle % = 100 t;
 *   Mref         = (4 sin(2 pi t) + 1, -6 sin(pi t), 2 cos(2 pi t)) Nm;
 *   M            = Mref + (0.5, -0.25, 1.0) Nm (so RMSE = |offset|, r = 1);
 *   F_pf         = (0, 0, peak_pf_N sin^2(pi t)) N;
 *   F_tf medial  = 800 + 600 sin(pi t) N, lateral = 400 + 1400 sin(pi t) N
 *                  (medial = lateral at sin(pi t) = 0.5, flexion 49 deg);
 *   iterations   = 3 + i % 4, residual = 1e-3 (1 + i % 5) N. */
typedef struct fixture_desc {
    const char *cycle;        /* "kneebend" (default), "sitdown", ... */
    int n_steps;              /* rows = n_steps + 1; 0 = 60 */
    int rows;                 /* rows written; 0 = all (complete); fewer = incomplete run;
                                 -1 = none (the solver failed at step 0) */
    int synthetic;
    double peak_pf_N;         /* 0 = 2701 */
    double body_weight_N;     /* 0 = 981 */
    int render;               /* 1: render/manifest.csv, key frames and videos */
    int n_videos;             /* videos when rendering (views insert, patella, overview); 0 = 2 */
    const char *study_name;   /* NULL = "fixture" */
    int no_patella;           /* 1: the no-patella model (walking, stairs): no PF force */
} fixture_desc;

/* Creates dir (and parents) and writes the run into it. */
int fixture_write_run(const char *dir, const fixture_desc *d, kb_error *err);

/* Writes dir/verify.csv with three judged checks (two pass) and one reported. */
int fixture_write_verify(const char *dir, kb_error *err);

/* The peak PF force, the RMSE of each moment axis and the study parameter
 * value that fixture_write_run puts into the state (for assertions). */
#define FIXTURE_MODULUS_MPA "612.5"

#endif
