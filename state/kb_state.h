/* kb_state.h - the per-step state of one run: written by the solver, read by
 * render/ and report/. This is the only coupling between the stages.
 *
 * Files of one run directory:
 *   state.h5        HDF5: provenance attributes, the component meshes, one
 *                   row per step of every scalar/vector quantity below, the
 *                   body poses and the per-triangle pressure fields;
 *   state.xdmf      XDMF 3 time series over state.h5 for ParaView;
 *   timeseries.csv  one row per step, units in the column names.
 * Frames: everything is in the tibia frame T (mm, N, Nm, deg in files) unless
 * the name says otherwise; the insert is fixed in T, the femur and patella
 * move (poses below map body coordinates to T: x_T = R x_body + t).
 * Sign conventions (docs/model.md section 2): F_tf is the force that the femur
 * exerts on the insert (compression negative z) and FB/Mref the load file's
 * force-on-tray values, so in equilibrium F_tf == FB.
 *
 * Lifecycle: kb_state_writer_create / _append_step / _finish /
 * kb_state_writer_destroy(&w); kb_state_reader_open / _read_step /
 * kb_state_reader_destroy(&r). Destroy accepts NULL and sets the pointer to
 * NULL. The writer copies what it is given; the caller keeps ownership.
 */
#ifndef KB_STATE_H
#define KB_STATE_H

#include <stddef.h>
#include <stdint.h>

#include "kb_error.h"

/* Converged reason of one step (PETSc style: > 0 converged, < 0 failed). */
typedef enum kb_step_reason {
    KB_STEP_CONVERGED = 1,
    KB_STEP_NOT_SOLVED = 0,
    KB_STEP_MAX_ITERATIONS = -1,
    KB_STEP_DIVERGED = -2,
    KB_STEP_SINGULAR = -3
} kb_step_reason;

/* Short name of a reason ("converged", "max-iterations", ...). */
const char *kb_step_reason_name(int reason);

/* A triangle mesh as stored in the state file (mm, body frame). */
typedef struct kb_state_mesh {
    size_t n_vertices, n_triangles;
    const double *vertices;   /* n_vertices x 3 */
    const int32_t *triangles; /* n_triangles x 3 */
} kb_state_mesh;

enum { KB_BODY_FEMUR = 0, KB_BODY_INSERT = 1, KB_BODY_PATELLA = 2, KB_BODY_COUNT = 3 };

/* The finite-element insert of a deformable run (solver.mode: deformable):
 * its hexahedral volume mesh in the insert's (tibia) frame T, fixed. A rigid
 * run has none (n_elements = 0). */
typedef struct kb_state_volume {
    size_t n_nodes, n_elements;
    const double *nodes;        /* n_nodes x 3, mm */
    const int32_t *hexahedra;   /* n_elements x 8 node indices, VTK/XDMF hexahedron order
                                   (bottom face counter-clockwise seen from above, then the top) */
} kb_state_volume;

/* Run-level description (provenance). Strings are copied by the writer. */
typedef struct kb_run_info {
    const char *program_version;
    const char *git_revision;
    const char *study_name;
    const char *study_text;      /* the resolved study file (YAML) */
    const char *cycle_name;
    const char *load_source;     /* load file name or "built-in synthetic" */
    uint64_t load_hash;
    int synthetic;               /* 1 = synthetic stand-in loads */
    /* measured loads (attributes absent in older files read as 0 / ""): */
    int measured;                /* 1 = loads MEASURED in vivo */
    const char *load_provenance; /* the load file's provenance (may be NULL on write) */
    const char *unmeasured;      /* channels not measured, "Fx_N Fy_N Mx_Nm Mz_Nm" ("" = none) */
    const char *fill_note;       /* how they were filled */
    int with_patella;            /* 0 = no-patella model */
    double body_weight_N;
    int n_steps;                 /* steps planned (rows = n_steps + 1 incl. step 0) */
    kb_state_mesh mesh[KB_BODY_COUNT];
    /* which component triangles carry the pressure fields (n entries each) */
    size_t n_insert_faces, n_patella_faces;
    const int32_t *insert_faces;  /* indices into mesh[KB_BODY_INSERT] triangles */
    const int32_t *patella_faces; /* indices into mesh[KB_BODY_PATELLA] triangles */
    /* state.xdmf shows every xdmf_every-th step and the last one (0 or 1 =
     * every step): the moved femur and patella meshes are stored for those
     * steps only (/xdmf/<body>_vertices, one row per snapshot listed in
     * /xdmf/snapshot_steps). /steps and /fields keep every step. */
    int xdmf_every;
    /* deformable runs: the insert's volume mesh (n_elements 0 = rigid run).
     * The writer then stores the per-face von Mises stress and plastic
     * strain at every step and the volume fields at the snapshot steps. */
    kb_state_volume insert_volume;
    /* the tibial tray of the design (study design.tray.file), for display
     * only (not in the contact), in the insert's frame T, fixed: stored as
     * /mesh/tray when it has triangles; n_triangles 0 = none (a parametric
     * tray is drawn instead). */
    kb_state_mesh tray;
} kb_run_info;

/* Everything of docs/model.md section 8 at one step. Plain data. */
typedef struct kb_step_state {
    int step;
    double time_s, cycle_pct, flexion_deg;
    int reason;                  /* kb_step_reason */
    int iterations;
    double residual;             /* final residual norm (N, N*mm scaled) */
    int tendon_clamped;          /* 1: F_z^P would be < 0, set to 0 (docs/model.md section 5) */
    int relaxed;                 /* 1: solved by pseudo-time relaxation: the equilibrium path
                                    folded and the pose jumped to another equilibrium */
    double unknowns[12];         /* tibia x,y,z (mm); femur varus-valgus, int-ext (deg);
                                    patella x,y,z (mm, F frame), rotations (deg); F^Q (N) */
    /* poses in T: x_T = R x_body + t; R row-major */
    double femur_R[9], femur_t[3];
    double patella_R[9], patella_t[3];
    /* clinical kinematics */
    /* femoral AP translation, + posterior, along tibial y, from the neutral
     * pose: of the femoral flexion axis (the axis through the fixed centre C,
     * the seed paper's AP translation: equal to the tibia's y translation)
     * and of the lowest point of each condyle (rollback of the contact
     * region) */
    double ap_flexion_axis_mm;
    double rollback_lowest_medial_mm, rollback_lowest_lateral_mm;
    double femoral_rotation_deg;             /* about tibial z, medial (internal) + */
    double tibial_rotation_deg;              /* -femoral_rotation_deg (the seed paper's sign) */
    double varus_valgus_deg;
    double tibia_mm[3];
    /* patella relative to the femur (femoral frame F), cardan flexion-spin-
     * tilt, from the neutral (unloaded) pose at full extension; shift along
     * the femoral flexion axis, + lateral */
    double patella_flexion_deg, patella_spin_deg, patella_tilt_deg, patella_shift_mm;
    /* the same minus their values in the loaded extension pose (the first
     * equilibrium of the cycle at full extension, |flexion| <= 2 deg, under
     * the load of the sample nearest full extension); NaN without one */
    double patella_flexion_change_deg, patella_spin_change_deg, patella_tilt_change_deg;
    double patella_shift_change_mm;
    /* forces (N) and moments (Nm), T frame */
    double F_tf[3], F_tf_medial[3], F_tf_lateral[3];
    double FB[3];
    double M[3], Mref[3];
    double F_pf[3];
    double F_patellar_tendon, F_quadriceps, F_mcl, F_lcl;
    double Fr[3], FG;
    double reaction_moment_tibia_Nm[3];      /* constraint moments holding the tibia's rotations */
    double reaction_flexion_moment_Nm;       /* moment driving the prescribed flexion */
    /* contact summary */
    double area_mm2[3];                      /* medial, lateral, patellofemoral */
    double p_max_MPa[3], p_mean_MPa[3];
    double cop_mm[3][3];                     /* centres of pressure (medial, lateral in T; pf in T) */
    /* measured in vivo (a MEASURED load file's reference columns), NaN when
     * the loads carry none: the axial compartment forces (N, compression
     * positive) and the frontal-plane moment that follows from them (Nm,
     * the load file's My when it is derived from the measured split) */
    double F_tf_medial_measured_N, F_tf_lateral_measured_N, My_measured_Nm;
    /* fields, n_insert_faces and n_patella_faces long (MPa); may be NULL on write for zeros */
    const float *insert_pressure_MPa;
    const float *patella_pressure_MPa;
    /* deformable runs only (kb_run_info.insert_volume); NULL on write for
     * zeros, NULL on read for a rigid run. Per insert pressure face, in the
     * order of insert_pressure_MPa: the largest von Mises stress (MPa) and
     * equivalent plastic strain (1) of the elements under the face, through
     * the thickness. */
    const float *insert_von_mises_MPa;
    const float *insert_eqps;
    /* volume fields (written at the XDMF snapshot steps only, not read
     * back): nodal displacement (n_nodes x 3, mm) and per element the
     * largest von Mises stress (MPa) and equivalent plastic strain of its
     * integration points (n_elements each) */
    const float *volume_displacement_mm;
    const float *volume_von_mises_MPa;
    const float *volume_eqps;
} kb_step_state;

typedef struct kb_state_writer kb_state_writer;

/* Creates dir/state.h5 (and later state.xdmf, timeseries.csv) in an existing
 * directory, writing the provenance and meshes. */
int kb_state_writer_create(const char *dir, const kb_run_info *info, kb_state_writer **out,
                           kb_error *err);

/* Appends one step (steps must come in order 0, 1, 2, ...). */
int kb_state_writer_append(kb_state_writer *w, const kb_step_state *s, kb_error *err);

/* Writes the closing attributes (complete = 1 when every planned step
 * converged, steps written, wall time), state.xdmf and timeseries.csv, and
 * closes the files. */
int kb_state_writer_finish(kb_state_writer *w, int complete, double wall_time_s, kb_error *err);

/* Releases the writer (closing files without finishing if needed). */
void kb_state_writer_destroy(kb_state_writer **w);

typedef struct kb_state_reader kb_state_reader;

/* Opens dir/state.h5 (or a path to a .h5 file). Fails with KB_EINPUT and a
 * clear message for a missing or corrupt file. */
int kb_state_reader_open(const char *path, kb_state_reader **out, kb_error *err);

/* Run information; strings and meshes stay owned by the reader. */
const kb_run_info *kb_state_reader_info(const kb_state_reader *r);
int kb_state_reader_steps(const kb_state_reader *r);   /* rows written */
int kb_state_reader_complete(const kb_state_reader *r);
double kb_state_reader_wall_time(const kb_state_reader *r);

/* Reads step i into s. The pressure (and, for a deformable run, the per-face
 * von Mises and plastic strain) arrays point into reader-owned buffers valid
 * until the next read or destroy; the volume fields are left NULL. */
int kb_state_reader_read_step(kb_state_reader *r, int i, kb_step_state *s, kb_error *err);

/* Reads the per-step quantities (/steps: everything but the fields) of rows
 * first .. first + n - 1 into rows[0 .. n-1], one read per quantity: for
 * whole-cycle series much faster than n read_step calls. The field pointers
 * are set to NULL. Fails with KB_EINPUT for rows out of range. */
int kb_state_reader_read_steps(kb_state_reader *r, int first, int n, kb_step_state *rows,
                               kb_error *err);

void kb_state_reader_destroy(kb_state_reader **r);

#endif
