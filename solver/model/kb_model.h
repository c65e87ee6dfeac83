/* kb_model.h - the rigid-body knee model of docs/model.md sections 3-8: residual,
 * analytic Jacobian and the Newton solution of one load step.
 *
 * Unknowns q (12, index constants below): tibia translation t (mm, 3), femoral
 * varus-valgus beta and internal-external rotation gamma about the fixed
 * centre C (rad), patella position c (mm, ground frame) and a rotation
 * increment (rad, spatial) applied multiplicatively to the patella
 * orientation, and the quadriceps force F^Q (N). Flexion is prescribed.
 * Femur rotation R_f = R_z(gamma) R_y(beta) R_x(flexion): flexion is positive
 * about +x (lateral), beta about +y (anterior; + moves the lateral condyle
 * distally), gamma about +z (+ = medial/internal femoral rotation).
 * Ground = tibia frame at neutral: x_ground = x_T + t for tibia points,
 * x_ground = R_f (x_F - C) + C for femur points, x_ground = Q x_P + c for
 * patella points.
 *
 * The residual is the vector of generalized forces (principle of virtual
 * work): tibia force balance (N), femur moment balance about C along the two
 * free rotation axes (N mm), patella force (N) and moment (N mm) balance,
 * and the tendon equation F_z^P + F_z^C + F^G - F_z^B = 0 (N) of docs/model.md
 * section 5 (or F^Q = preload when the tendon cannot carry the target).
 *
 * Deformable mode (solver.mode: deformable, docs/deformable.md): the
 * tibiofemoral contact is the finite-element insert of kb_fe.h (its base tied
 * to the tibia) instead of the elastic foundation; the unknowns, residual
 * rows and outputs are the same; the patellofemoral contact stays elastic
 * foundation. kb_model_solve_step then also validates the step's yielding
 * (re-solving the step when it grew) and commits it.
 *
 * Lifecycle: kb_model_create / kb_model_set_cycle / kb_model_solve_step /
 * kb_model_destroy(&m). The model borrows the study, implant and cycle
 * (they must outlive it).
 */
#ifndef KB_MODEL_H
#define KB_MODEL_H

#include "kb_error.h"
#include "kb_fe.h"
#include "kb_geometry.h"
#include "kb_loads.h"
#include "kb_state.h"
#include "kb_study.h"

enum {
    KB_Q_TIBIA_X = 0, KB_Q_TIBIA_Y, KB_Q_TIBIA_Z,
    KB_Q_FEMUR_VV, KB_Q_FEMUR_IE,
    KB_Q_PATELLA_X, KB_Q_PATELLA_Y, KB_Q_PATELLA_Z,
    KB_Q_PATELLA_RX, KB_Q_PATELLA_RY, KB_Q_PATELLA_RZ,
    KB_Q_QUADRICEPS,
    KB_NQ
};

/* The configuration of the bodies (what Newton iterates on). */
typedef struct kb_pose {
    double tibia[3];      /* t, mm */
    double vv, ie;        /* rad */
    double patella_c[3];  /* ground, mm */
    double patella_Q[9];  /* orientation, row-major, P -> ground */
    double quadriceps_N;  /* F^Q */
} kb_pose;

/* Per-step statistics and outcome of kb_model_solve_step. */
typedef struct kb_step_stats {
    int reason;           /* kb_step_reason */
    int iterations;       /* Newton iterations incl. sub-steps */
    int bisections;       /* sub-steps used */
    int relaxed;          /* 1: solved by the pseudo-time relaxation (kb_model_solve.c relax) */
    double residual;      /* scaled residual norm at the end */
} kb_step_stats;

typedef struct kb_model kb_model;

/* Creates a model for the study and implant (rigid mode). with_patella = 0
 * gives the paper's no-patella model (5 unknowns: t, beta, gamma). */
int kb_model_create(const kb_study *study, const kb_implant *implant, int with_patella,
                    kb_model **out, kb_error *err);

/* Attaches a load cycle (resampled to the study's steps + 1 samples), sets
 * the collateral slack lengths from step 0 (55/45 split, docs/model.md section 4) and
 * resets the state to the neutral pose. */
int kb_model_set_cycle(kb_model *m, const kb_load_cycle *cycle, kb_error *err);

/* Solves step i (0..n-1) starting from the previous converged pose, with
 * line-searched Newton, then step bisection and pseudo-transient
 * continuation. A numerical failure is not an error: it is reported in
 * stats->reason; the function returns KB_OK unless something is broken. On
 * success the model's current pose becomes the solution. */
int kb_model_solve_step(kb_model *m, int i, kb_step_stats *stats, kb_error *err);

/* Fills the outputs of the current (solved) step i into s (docs/model.md section 8).
 * Pressure arrays in s point into model-owned buffers valid until the next
 * solve. */
void kb_model_step_state(kb_model *m, int i, const kb_step_stats *stats, kb_step_state *s);

/* Number of unknowns (12, or 5 without patella). */
int kb_model_unknowns(const kb_model *m);

/* Current pose (read/write access for tests and the verification). */
kb_pose *kb_model_pose(kb_model *m);

/* Evaluates the residual R (n) and, when J is not NULL, the analytic
 * Jacobian (n x n row-major) at the current pose for step i's prescribed
 * flexion and load. Exposed for the finite-difference check. */
int kb_model_residual(kb_model *m, int i, double *R, double *J, kb_error *err);

/* Applies an increment dq (n) to a pose (the patella rotation
 * multiplicatively), as Newton does. */
void kb_model_pose_add(const kb_model *m, kb_pose *p, const double *dq, double scale);

/* Scaled residual norm used for convergence (moments divided by 50 mm). */
double kb_model_residual_norm(const kb_model *m, const double *R);

/* Deformable mode only: the finite-element mesh of the insert for the next
 * kb_model_set_cycle (NULL or zero fields = the kb_fe_mesh_options defaults,
 * 1 mm contact-zone elements). The study has no key for it; tests use a
 * coarser mesh. Fails with KB_EINPUT in rigid mode. */
int kb_model_set_fe_mesh(kb_model *m, const kb_fe_mesh_options *mesh, kb_error *err);

/* Work and time of the deformable mode since kb_model_create (all zero in
 * rigid mode). The FE object is rebuilt by every kb_model_set_cycle, so
 * `fe` (the kb_fe counters) covers the current cycle only. */
typedef struct kb_model_fe_info {
    int active;                   /* 1 in deformable mode */
    long pose_solves;             /* kb_fe_solve calls made for residual evaluations */
    long pose_reuses;             /* evaluations at the pose of the last solve (no solve) */
    long failed_solves;           /* FE solves that did not converge (the evaluation failed) */
    long validations;             /* kb_fe_validate calls (one per accepted step or ramp increment) */
    long yield_resolves;          /* steps solved again because new elements yielded */
    long commits;
    long uncovered_steps;         /* accepted steps with contact outside the FE contact zones */
    double max_uncovered_mm;      /* the largest such penetration */
    double t_create_s;            /* mesh, assembly, factorization, surface inverse (all cycles) */
    double t_solve_s;             /* inside kb_fe_solve */
    double t_accept_s;            /* kb_fe_validate + kb_fe_commit */
    double t_fields_s;            /* state fields (kb_fe_fields_get: displacement, stresses) */
    kb_fe_stats fe;               /* the FE solver's counters (current cycle) */
} kb_model_fe_info;
void kb_model_get_fe_info(const kb_model *m, kb_model_fe_info *out);

/* Deformable mode: compute the stress and plastic-strain fields at every
 * accepted step (on = 1, the default; kb_model_step_state then points
 * kb_step_state's insert_von_mises_MPa, insert_eqps and volume_* arrays at
 * them; ~15-50 ms per step for the default mesh). No-op in rigid mode. */
void kb_model_set_fe_fields(kb_model *m, int on);

/* Deformable mode: the FE insert's hexahedral mesh for kb_run_info
 * (pointers owned by the model, valid until the next kb_model_set_cycle or
 * destroy); all zero in rigid mode or before kb_model_set_cycle. */
void kb_model_insert_volume(const kb_model *m, kb_state_volume *out);

/* Releases the model; accepts NULL, sets *m to NULL. */
void kb_model_destroy(kb_model **m);

/* Work counters since kb_model_create, for benchmarks: residual
 * evaluations (with Jacobian), PE triangles whose distance was evaluated
 * exactly in them (the others are skipped by the lazy bound), times the
 * curvature bound of that test had to be widened, triangle clusters skipped
 * whole by their Lipschitz bound, and the wall time (s) spent in
 * evaluations. */
typedef struct kb_model_counters {
    long evaluations, jacobians, contact_evaluations, curvature_widenings, clusters_skipped;
    double eval_s;
} kb_model_counters;
void kb_model_get_counters(const kb_model *m, kb_model_counters *c);

#endif
