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
    int deformable;           /* 1: a deformable run (below) */
    int measured;             /* 1: loads MEASURED in vivo (provenance attributes only; no
                                 reference columns) */
} fixture_desc;

/* A deformable run (solver.mode: deformable in the study, a one-hexahedron
 * insert volume, per-face von Mises stress and plastic strain) is the rigid
 * run above with, at every step:
 *   Mx           + FIXTURE_DEF_MX_OFFSET_NM (2 % of the 8 Nm range of Mx);
 *   My           * FIXTURE_DEF_MY_SCALE, Mz * FIXTURE_DEF_MZ_SCALE;
 *   F_pf z       + FIXTURE_DEF_PF_EXTRA_N sin^2(pi t) (the peak + 30 N);
 *   area_mm2     * FIXTURE_DEF_AREA_SCALE, p_max * FIXTURE_DEF_PMAX_SCALE;
 *   von Mises    (18 + 4 f) sin(pi t) MPa on insert face f (peak 22 MPa at
 *                98 deg flexion), eqps 0.002 (f + 1) sin^2(pi t) (max 0.004). */
#define FIXTURE_DEF_MX_OFFSET_NM 0.16
#define FIXTURE_DEF_MY_SCALE 1.02
#define FIXTURE_DEF_MZ_SCALE 1.10
#define FIXTURE_DEF_PF_EXTRA_N 30.0
#define FIXTURE_DEF_AREA_SCALE 1.25
#define FIXTURE_DEF_PMAX_SCALE 0.8

/* The moments of the rigid fixture at step i of n (the closed form above). */
void fixture_moments(int i, int n, double M[3]);

/* Creates dir (and parents) and writes the run into it. */
int fixture_write_run(const char *dir, const fixture_desc *d, kb_error *err);

/* Writes dir/verify.csv with three judged checks (two pass) and one reported. */
int fixture_write_verify(const char *dir, kb_error *err);

/* The peak PF force, the RMSE of each moment axis and the study parameter
 * value that fixture_write_run puts into the state (for assertions). */
#define FIXTURE_MODULUS_MPA "612.5"

#endif
