/* kb_study.h - the study: everything one kneebench job needs to know.
 *
 * A study is plain data, filled from a YAML study file (kb_study_load) or
 * from the built-in defaults (kb_study_defaults). Every field has a default;
 * in a study file every key is optional: an absent key takes its default, a
 * present key is taken literally (so `friction: 0` is frictionless and
 * `render: false` turns rendering off). Units are in the field names: mm, deg, N, N_per_mm, MPa.
 * docs/study.md describes every key; `kneebench config --defaults` prints a
 * complete commented study file.
 *
 * Adding a study key (one row; everything else is generated from it):
 *   1. the member in the struct below, units in its name (`_mm`, `_deg`,
 *      `_N`, `_N_per_mm`, `_MPa`);
 *   2. one row in the key table kb__study_fields (kb_study_schema.c), where
 *      the key is to appear in the study file:
 *        NUM("solver.my_tolerance_mm", KB__DOUBLE, solver.my_tolerance_mm, 0.5,
 *            KB__EXCL, 0, KB__NONE, 0, "what it is, mm"),
 *      i.e. dotted path, type (KB__DOUBLE or KB__INT), member, DEFAULT, lower
 *      bound (KB__NONE / KB__INCL >= / KB__EXCL >), upper bound, doc; STR
 *      (path, member, default, allowed names or NULL, non-empty, doc), BOOL
 *      (path, member, 0 or 1, doc), ENUM (path, member, default value, names,
 *      doc) and VEC (path, member, doc; default [0, 0, 0]) likewise. A key
 *      in a new mapping also needs the mapping's row in kb__study_sections;
 *   3. its line in docs/study.md.
 * From the row come: the default (kb_study_defaults), the libcyaml schema,
 * the loader's checks and messages ("FILE:LINE: key 'K': value V: expected
 * ..."), the range check of kb_study_validate, both writers (`config
 * --defaults` with the doc and range as comment, the resolved study) and
 * the key path for sweeps. A check involving two keys goes in
 * validate_where (kb_study.c). A new key changes the resolved study text and
 * so the sweep hash: update the recorded value in tests/job/test_sweep.c
 * (the test prints it). Do not set defaults anywhere else.
 *
 * Frames (docs/model.md section 2): tibia frame T with x lateral, y anterior,
 * z proximal, origin halfway between the deepest points of the medial and
 * lateral insert dishes (right knee); femur frame F coincides with T at full
 * extension. The medial side of a right knee is -x.
 */
#ifndef KB_STUDY_H
#define KB_STUDY_H

#include <stdio.h>

#include "kb_cycles.h"
#include "kb_error.h"

#define KB_NAME_MAX 64
#define KB_PATH_MAX 1024
#define KB_MAX_CYCLES 8

/* Parametric generic ultra-congruent (UC) design, size-4-like. */
typedef struct kb_parametric_design {
    /* femoral component: sagittal J-curve (in the y-z plane of F) */
    double distal_radius_mm;         /* distal sagittal arc radius; its centre is C */
    double posterior_radius_mm;      /* posterior sagittal arc radius */
    double distal_arc_deg;           /* posterior extent of the distal arc from the lowest point */
    double posterior_arc_end_deg;    /* where the posterior arc ends (angle from the lowest point) */
    double anterior_arc_deg;         /* anterior extent of the distal arc before the flange */
    double flange_length_mm;         /* straight anterior flange length above the anterior arc */
    double flange_angle_deg;         /* forward tilt of the flange from the z axis */
    /* femoral component: coronal profile */
    double coronal_radius_mm;        /* condyle coronal radius */
    double condyle_spacing_mm;       /* distance between the medial and lateral condyle crests */
    double condyle_width_mm;         /* width of one condyle (medio-lateral) */
    double sulcus_angle_deg;         /* trochlear sulcus angle (180 = flat) */
    double groove_depth_mm;          /* trochlear groove depth below the condyle crests */
    double femur_thickness_mm;       /* metal shell thickness */
    /* insert */
    double sagittal_conformity;      /* femoral / insert sagittal radius, (0, 1] */
    double coronal_conformity;       /* femoral / insert coronal radius, (0, 1] */
    double insert_min_thickness_mm;  /* PE thickness under the deepest dish points */
    double insert_width_mm;          /* footprint, medio-lateral */
    double insert_depth_mm;          /* footprint, antero-posterior */
    double anterior_lip_mm;          /* extra height of the anterior lip above the dish rim */
    /* patellar button (dome) */
    double patella_diameter_mm;
    double patella_dome_radius_mm;
    double patella_thickness_mm;
    /* meshing */
    double articular_density_per_mm2; /* triangles per mm^2 on articular surfaces */
} kb_parametric_design;

/* A component imported from a CAD mesh (any assimp-readable file). */
typedef struct kb_mesh_component {
    char file[KB_PATH_MAX];          /* empty: use the parametric component */
    char units[8];                   /* "mm" (default) or "m" */
    double translation_mm[3];        /* pose applied after scaling: x' = R x + t */
    double rotation_deg[3];          /* rotations about x, then y, then z (degrees) */
    int articular_only;              /* 1: the file is only the articular (contact) face, an
                                        open surface (a key for the femur and insert only;
                                        always 0 for the patella) */
} kb_mesh_component;

/* Landmarks given in the study file. A landmark that is not given is NAN in
 * all three coordinates (the default) and is found from the geometry by the
 * rules of docs/geometry.md; a given one overrides its rule, for imported and
 * parametric designs alike. */
typedef struct kb_landmarks_in {
    double rotation_centre_mm[3];    /* C, femur frame */
    double mcl_femur_mm[3], lcl_femur_mm[3];       /* epicondyle points, femur frame */
    double mcl_tibia_mm[3], lcl_tibia_mm[3];       /* tibial attachment points, tibia frame */
    double tibial_tubercle_mm[3];                  /* tibia frame */
    double quadriceps_origin_mm[3];                /* femur frame */
    double patella_centre_mm[3];                   /* neutral button centre, femur frame */
} kb_landmarks_in;

typedef struct kb_design {
    char from[KB_PATH_MAX];          /* the study file key design.from: a study file whose
                                        design this one starts from. Applied and cleared by
                                        kb_study_load: a loaded study holds the whole design
                                        and "" here (so the resolved study stands alone) */
    char name[KB_NAME_MAX];          /* default "generic-uc-size4" */
    kb_parametric_design parametric;
    kb_mesh_component femur, insert, patella;
    kb_mesh_component tray;          /* the tibial tray: display only (the overview), posed
                                        into T like the insert; file "" = a parametric one */
    kb_landmarks_in landmarks;
} kb_design;

typedef enum kb_contact_law { KB_CONTACT_LINEAR = 0, KB_CONTACT_NONLINEAR = 1 } kb_contact_law;

typedef struct kb_materials {
    double pe_youngs_modulus_MPa;    /* UHMWPE E, default 600 */
    double pe_poisson_ratio;         /* default 0.46, in [0, 0.5) */
    double pe_yield_stress_MPa;      /* default 25 (deformable mode) */
    double pe_tangent_modulus_MPa;   /* plastic tangent (deformable mode) */
    kb_contact_law contact_law;      /* "linear" (default) or "nonlinear" */
    double friction;                 /* Coulomb coefficient, default 0.05 */
} kb_materials;

typedef struct kb_soft_tissue {
    double patellar_tendon_stiffness_N_per_mm; /* total of both halves, default 500 */
    double patella_height_offset_mm;           /* d_PD: + alta, - baja, default 0 */
    double collateral_stiffness_N_per_mm;      /* each of MCL, LCL, default 60 */
    double collateral_medial_share;            /* of F_z^B(0) - F^G, default 0.55 */
    double quadriceps_q_angle_deg;             /* valgus line of action, default 6 */
    double quadriceps_preload_N;               /* seats the patella near extension */
    double quadriceps_tendon_thickness_mm;     /* the tendon wraps over the trochlear crests
                                                  at half this thickness, default 8 */
} kb_soft_tissue;

/* kb_cycle_kind (KB_CYCLE_KNEEBEND ... KB_CYCLE_COUNT) and the cycles'
 * names and properties: the cycle table, core/kb_cycles.h. */

/* Where one load cycle comes from. */
typedef struct kb_cycle_spec {
    kb_cycle_kind kind;
    char file[KB_PATH_MAX];          /* empty: the built-in synthetic stand-in */
    char sheet[KB_NAME_MAX];         /* xlsx sheet, default "Dat_HIGH100" */
    char flexion_file[KB_PATH_MAX];  /* for AKF files, which carry no flexion */
    char side[8];                    /* "", "right" or "left" (left is mirrored) */
    double body_weight_N;            /* for %BW files; 0 = the file's, else 981 */
    char label[KB_NAME_MAX];         /* output directory name; "" = the cycle name (two
                                        cycles of one kind, e.g. repetitions, need labels) */
} kb_cycle_spec;

typedef struct kb_loads {
    int n_cycles;                    /* 0 = kneebend, sitdown, standup */
    kb_cycle_spec cycles[KB_MAX_CYCLES];
    double ground_reaction_N;        /* F^G, default 490.5 */
    int steps;                       /* steps per cycle, default 600 */
} kb_loads;

typedef enum kb_solver_mode { KB_MODE_RIGID = 0, KB_MODE_DEFORMABLE = 1 } kb_solver_mode;
typedef enum kb_load_split { KB_SPLIT_COUPLED = 0, KB_SPLIT_LAGGED = 1 } kb_load_split;

typedef struct kb_solver_settings {
    kb_solver_mode mode;             /* "rigid" (default) or "deformable" */
    kb_load_split load_split;        /* "coupled" (default) or "lagged" */
    int max_iterations;              /* Newton iterations per step, default 50 */
    double force_tolerance_N;        /* residual norm for convergence, default 0.1 */
    double friction_slip_mm;         /* regularisation of Coulomb friction, mm; default 0: the EF
                                        layer's shear compliance (eps = mu p h / G per triangle);
                                        the FE insert then keeps its own 0.01 mm */
    int max_bisections;              /* step bisection depth, default 6 */
    /* deformable mode: FE mesh of the insert */
    double fe_contact_element_mm;    /* in-plane element size in the contact zones, default 1.0 */
    double fe_coarse_element_mm;     /* largest in-plane element size elsewhere, default 3.0 */
} kb_solver_settings;

typedef struct kb_outputs {
    char dir[KB_PATH_MAX];           /* default "out/<study name>" */
    int render;                      /* 1 (default) or 0 */
    int video_width, video_height;   /* default 1280 x 720 */
    int video_fps;                   /* default 30 */
    double pressure_scale_MPa;       /* colour bar maximum, 0 = peak of the run */
    int xdmf_every_steps;            /* state.xdmf snapshot stride, default 4 (the video stride) */
} kb_outputs;

typedef struct kb_study {
    char name[KB_NAME_MAX];          /* default "default" */
    char source_path[KB_PATH_MAX];   /* the file it was read from, "" for defaults */
    kb_design design;
    kb_materials materials;
    kb_soft_tissue soft_tissue;
    kb_loads loads;
    kb_solver_settings solver;
    kb_outputs outputs;
} kb_study;

/* Fills s with the complete default study (every field set). */
void kb_study_defaults(kb_study *s);

/* Reads and validates a YAML study file. Absent or zero fields take their
 * defaults. Unknown keys, wrong types and out-of-range values fail with
 * KB_EINPUT and a message "FILE:LINE: key 'a.b.c': value V: expected ...".
 * design.from: FILE (relative to the study file's directory) starts the
 * design from FILE's design block (kb_study_load_design); the study's own
 * design keys override it. FILE must exist, have design keys and no
 * design.from of its own (no chains, no cycles); each failure is KB_EINPUT
 * naming the study file, the line of design.from and its value. */
int kb_study_load(const char *path, kb_study *s, kb_error *err);

/* The design block of the study file at path, as a study that names it
 * with design.from (or `kneebench validate --design`) takes it: the file is
 * loaded and validated as a whole (kb_study_load, its own design.from
 * applied), and its design, with the defaults of the keys it does not set and
 * absolute mesh paths, is copied to *design. A file without design keys gives
 * the default (parametric) design. Fails like kb_study_load; *design is
 * untouched on failure. */
int kb_study_load_design(const char *path, kb_design *design, kb_error *err);

/* Checks every field against its allowed range (after defaults are applied);
 * messages name the key path and the range. */
int kb_study_validate(const kb_study *s, kb_error *err);

/* Writes a complete, commented study file with every key at its default
 * value and unit (what `kneebench config --defaults` prints). */
int kb_study_write_defaults(FILE *out, kb_error *err);

/* Writes the resolved study (every field, defaults applied) as YAML; the
 * text is stored in run provenance and can be read back by kb_study_load. */
int kb_study_write(const kb_study *s, FILE *out, kb_error *err);

/* Names of cycles (the cycle table, core/kb_cycles.h: "kneebend", "sitdown",
 * ...; "unknown" outside it); kb_cycle_from_name returns KB_EINPUT for
 * anything else, listing the names. */
const char *kb_cycle_name(kb_cycle_kind kind);
int kb_cycle_from_name(const char *name, kb_cycle_kind *kind, kb_error *err);

/* 1 for the cycles that the patella model handles (the table's patella
 * column: knee bend, sit down, stand up); the others run with the
 * no-patella model. */
int kb_cycle_has_patella(kb_cycle_kind kind);

#endif
