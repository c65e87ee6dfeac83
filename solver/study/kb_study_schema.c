/* kb_study_schema.c - the study file layout: the field table (paths, types,
 * ranges, documentation) and the libcyaml schema that loads it into a
 * kb_study. Both mirror kb_study.h; keep them in the same order. */
#include <stddef.h>

#include "kb_study.h"
#include "kb_study_schema.h"

/* ------------------------------------------------------------ value names */

static const char *const contact_law_names[] = {"linear", "nonlinear", NULL};
static const char *const mode_names[] = {"rigid", "deformable", NULL};
static const char *const split_names[] = {"coupled", "lagged", NULL};
static const char *const cycle_names[] = {"kneebend", "sitdown", "standup", "walking",
                                          "stairsup", "stairsdown", NULL};
static const char *const unit_names[] = {"mm", "m", NULL};
static const char *const side_names[] = {"", "right", "left", NULL};

/* ------------------------------------------------------------ field table */

#define MEMBER_SIZE(type, member) sizeof(((type *)0)->member)
#define F(path, ftype, member, lok, lo, hik, hi, names, nonempty, doc)                        \
    {path, ftype, offsetof(kb_study, member), MEMBER_SIZE(kb_study, member), lok, lo, hik, hi, \
     names, nonempty, doc}
#define NUM(path, ftype, member, lok, lo, hik, hi, doc) \
    F(path, ftype, member, lok, lo, hik, hi, NULL, 0, doc)
#define STR(path, member, names, nonempty, doc) \
    F(path, KB__STRING, member, KB__NONE, 0, KB__NONE, 0, names, nonempty, doc)
#define VEC(path, member, doc) F(path, KB__VEC3, member, KB__NONE, 0, KB__NONE, 0, NULL, 0, doc)
#define ENUM(path, member, names, doc) \
    F(path, KB__ENUM, member, KB__NONE, 0, KB__NONE, 0, names, 0, doc)

#define PD "design.parametric."
#define P_(m) design.parametric.m
#define MESH(part, doc)                                                                         \
    STR("design." #part ".file", design.part.file, NULL, 0,                                     \
        doc " mesh (any assimp format); \"\" = parametric; relative to the study file"),       \
    STR("design." #part ".units", design.part.units, unit_names, 1, "units of the mesh file"), \
    VEC("design." #part ".translation_mm", design.part.translation_mm,                          \
        "pose x' = R x + t, t in mm"),                                                           \
    VEC("design." #part ".rotation_deg", design.part.rotation_deg,                              \
        "R: rotations about x, then y, then z, deg")

const kb__field kb__study_fields[] = {
    STR("name", name, NULL, 1, "study name; outputs go to out/<name> by default"),

    STR("design.name", design.name, NULL, 1, "design label used in reports"),
    NUM(PD "distal_radius_mm", KB__DOUBLE, P_(distal_radius_mm), KB__EXCL, 0, KB__NONE, 0,
        "distal sagittal arc radius (centre C), mm"),
    NUM(PD "posterior_radius_mm", KB__DOUBLE, P_(posterior_radius_mm), KB__EXCL, 0, KB__NONE, 0,
        "posterior sagittal arc radius, mm"),
    NUM(PD "distal_arc_deg", KB__DOUBLE, P_(distal_arc_deg), KB__EXCL, 0, KB__EXCL, 180,
        "posterior extent of the distal arc from the lowest point, deg"),
    NUM(PD "posterior_arc_end_deg", KB__DOUBLE, P_(posterior_arc_end_deg), KB__EXCL, 0, KB__INCL,
        180, "end of the posterior arc from the lowest point, deg, > distal_arc_deg"),
    NUM(PD "anterior_arc_deg", KB__DOUBLE, P_(anterior_arc_deg), KB__EXCL, 0, KB__EXCL, 180,
        "anterior extent of the distal arc before the flange, deg"),
    NUM(PD "flange_length_mm", KB__DOUBLE, P_(flange_length_mm), KB__INCL, 0, KB__NONE, 0,
        "straight anterior flange length, mm"),
    NUM(PD "flange_angle_deg", KB__DOUBLE, P_(flange_angle_deg), KB__INCL, -45, KB__INCL, 45,
        "forward tilt of the flange from the z axis, deg"),
    NUM(PD "coronal_radius_mm", KB__DOUBLE, P_(coronal_radius_mm), KB__EXCL, 0, KB__NONE, 0,
        "condyle coronal radius, mm"),
    NUM(PD "condyle_spacing_mm", KB__DOUBLE, P_(condyle_spacing_mm), KB__EXCL, 0, KB__NONE, 0,
        "distance between the condyle crests, mm"),
    NUM(PD "condyle_width_mm", KB__DOUBLE, P_(condyle_width_mm), KB__EXCL, 0, KB__NONE, 0,
        "medio-lateral width of one condyle, mm"),
    NUM(PD "sulcus_angle_deg", KB__DOUBLE, P_(sulcus_angle_deg), KB__EXCL, 90, KB__INCL, 180,
        "trochlear sulcus angle, deg (180 = flat)"),
    NUM(PD "groove_depth_mm", KB__DOUBLE, P_(groove_depth_mm), KB__INCL, 0, KB__NONE, 0,
        "trochlear groove depth below the crests, mm"),
    NUM(PD "femur_thickness_mm", KB__DOUBLE, P_(femur_thickness_mm), KB__EXCL, 0, KB__NONE, 0,
        "metal shell thickness, mm"),
    NUM(PD "sagittal_conformity", KB__DOUBLE, P_(sagittal_conformity), KB__EXCL, 0, KB__INCL, 1,
        "femoral / insert sagittal radius"),
    NUM(PD "coronal_conformity", KB__DOUBLE, P_(coronal_conformity), KB__EXCL, 0, KB__INCL, 1,
        "femoral / insert coronal radius"),
    NUM(PD "insert_min_thickness_mm", KB__DOUBLE, P_(insert_min_thickness_mm), KB__EXCL, 0,
        KB__NONE, 0, "PE thickness under the deepest dish points, mm"),
    NUM(PD "insert_width_mm", KB__DOUBLE, P_(insert_width_mm), KB__EXCL, 0, KB__NONE, 0,
        "insert footprint, medio-lateral, mm"),
    NUM(PD "insert_depth_mm", KB__DOUBLE, P_(insert_depth_mm), KB__EXCL, 0, KB__NONE, 0,
        "insert footprint, antero-posterior, mm"),
    NUM(PD "anterior_lip_mm", KB__DOUBLE, P_(anterior_lip_mm), KB__INCL, 0, KB__NONE, 0,
        "anterior lip height above the dish rim, mm"),
    NUM(PD "patella_diameter_mm", KB__DOUBLE, P_(patella_diameter_mm), KB__EXCL, 0, KB__NONE, 0,
        "patellar button diameter, mm"),
    NUM(PD "patella_dome_radius_mm", KB__DOUBLE, P_(patella_dome_radius_mm), KB__EXCL, 0,
        KB__NONE, 0, "dome radius, mm, >= patella_diameter_mm / 2"),
    NUM(PD "patella_thickness_mm", KB__DOUBLE, P_(patella_thickness_mm), KB__EXCL, 0, KB__NONE, 0,
        "button thickness, mm"),
    NUM(PD "articular_density_per_mm2", KB__DOUBLE, P_(articular_density_per_mm2), KB__EXCL, 0,
        KB__NONE, 0, "mesh triangles per mm^2 on articular surfaces"),
    MESH(femur, "femoral component"),
    MESH(insert, "PE insert"),
    MESH(patella, "patellar button"),
    VEC("design.landmarks.rotation_centre_mm", design.landmarks.rotation_centre_mm,
        "C, femur frame, mm"),
    VEC("design.landmarks.mcl_femur_mm", design.landmarks.mcl_femur_mm,
        "medial epicondyle, femur frame, mm"),
    VEC("design.landmarks.lcl_femur_mm", design.landmarks.lcl_femur_mm,
        "lateral epicondyle, femur frame, mm"),
    VEC("design.landmarks.mcl_tibia_mm", design.landmarks.mcl_tibia_mm,
        "MCL tibial attachment, tibia frame, mm"),
    VEC("design.landmarks.lcl_tibia_mm", design.landmarks.lcl_tibia_mm,
        "LCL tibial attachment, tibia frame, mm"),
    VEC("design.landmarks.tibial_tubercle_mm", design.landmarks.tibial_tubercle_mm,
        "patellar tendon insertion, tibia frame, mm"),
    VEC("design.landmarks.quadriceps_origin_mm", design.landmarks.quadriceps_origin_mm,
        "quadriceps line of action origin, femur frame, mm"),
    VEC("design.landmarks.patella_centre_mm", design.landmarks.patella_centre_mm,
        "neutral button centre, femur frame, mm"),

    NUM("materials.pe_youngs_modulus_MPa", KB__DOUBLE, materials.pe_youngs_modulus_MPa, KB__EXCL,
        0, KB__NONE, 0, "UHMWPE Young's modulus E, MPa"),
    NUM("materials.pe_poisson_ratio", KB__DOUBLE, materials.pe_poisson_ratio, KB__INCL, 0,
        KB__EXCL, 0.5, "UHMWPE Poisson's ratio nu"),
    NUM("materials.pe_yield_stress_MPa", KB__DOUBLE, materials.pe_yield_stress_MPa, KB__EXCL, 0,
        KB__NONE, 0, "UHMWPE yield stress (deformable mode), MPa"),
    NUM("materials.pe_tangent_modulus_MPa", KB__DOUBLE, materials.pe_tangent_modulus_MPa,
        KB__INCL, 0, KB__NONE, 0, "plastic tangent modulus (deformable mode), MPa"),
    ENUM("materials.contact_law", materials.contact_law, contact_law_names,
         "elastic foundation pressure law"),
    NUM("materials.friction", KB__DOUBLE, materials.friction, KB__INCL, 0, KB__NONE, 0,
        "Coulomb coefficient"),

    NUM("soft_tissue.patellar_tendon_stiffness_N_per_mm", KB__DOUBLE,
        soft_tissue.patellar_tendon_stiffness_N_per_mm, KB__EXCL, 0, KB__NONE, 0,
        "both halves together, N/mm"),
    NUM("soft_tissue.patella_height_offset_mm", KB__DOUBLE, soft_tissue.patella_height_offset_mm,
        KB__INCL, -20, KB__INCL, 20, "d_PD: + alta, - baja, mm"),
    NUM("soft_tissue.collateral_stiffness_N_per_mm", KB__DOUBLE,
        soft_tissue.collateral_stiffness_N_per_mm, KB__INCL, 0, KB__NONE, 0,
        "each of MCL and LCL, N/mm"),
    NUM("soft_tissue.collateral_medial_share", KB__DOUBLE, soft_tissue.collateral_medial_share,
        KB__INCL, 0, KB__INCL, 1, "medial share of F_z^B(0) - F^G"),
    NUM("soft_tissue.quadriceps_q_angle_deg", KB__DOUBLE, soft_tissue.quadriceps_q_angle_deg,
        KB__INCL, -30, KB__INCL, 30, "valgus line of action of the quadriceps, deg"),
    NUM("soft_tissue.quadriceps_preload_N", KB__DOUBLE, soft_tissue.quadriceps_preload_N,
        KB__INCL, 0, KB__NONE, 0, "seats the patella near extension, N"),
    NUM("soft_tissue.quadriceps_tendon_thickness_mm", KB__DOUBLE,
        soft_tissue.quadriceps_tendon_thickness_mm, KB__INCL, 0, KB__INCL, 30,
        "the tendon wraps over the trochlear crests at half this, mm"),

    {"loads.cycles", KB__CYCLES, offsetof(kb_study, loads.cycles), MEMBER_SIZE(kb_study, loads.cycles),
     KB__NONE, 0, KB__NONE, 0, NULL, 0, "load cycles to run, in order (at most 8)"},
    NUM("loads.ground_reaction_N", KB__DOUBLE, loads.ground_reaction_N, KB__INCL, 0, KB__NONE, 0,
        "F^G, N"),
    NUM("loads.steps", KB__INT, loads.steps, KB__INCL, 10, KB__INCL, 1000000,
        "solver steps per cycle"),

    ENUM("solver.mode", solver.mode, mode_names, "rigid bodies or deformable insert"),
    ENUM("solver.load_split", solver.load_split, split_names,
         "medial/lateral load split solved with the pose or from the last step"),
    NUM("solver.max_iterations", KB__INT, solver.max_iterations, KB__INCL, 1, KB__INCL, 10000,
        "Newton iterations per step"),
    NUM("solver.force_tolerance_N", KB__DOUBLE, solver.force_tolerance_N, KB__EXCL, 0, KB__NONE,
        0, "residual norm for convergence, N"),
    NUM("solver.friction_slip_mm", KB__DOUBLE, solver.friction_slip_mm, KB__EXCL, 0, KB__NONE, 0,
        "slip at which friction is fully developed, mm"),
    NUM("solver.max_bisections", KB__INT, solver.max_bisections, KB__INCL, 0, KB__INCL, 20,
        "step bisection depth"),
    NUM("solver.fe_contact_element_mm", KB__DOUBLE, solver.fe_contact_element_mm, KB__INCL, 0.25,
        KB__INCL, 5, "deformable mode: FE element size in the insert's contact zones, mm"),
    NUM("solver.fe_coarse_element_mm", KB__DOUBLE, solver.fe_coarse_element_mm, KB__INCL, 0.25,
        KB__INCL, 10, "deformable mode: largest FE element size elsewhere, mm"),

    STR("outputs.dir", outputs.dir, NULL, 0,
        "output directory; \"\" = out/<name>; relative to the working directory"),
    F("outputs.render", KB__BOOL, outputs.render, KB__NONE, 0, KB__NONE, 0, NULL, 0,
      "render images and videos"),
    NUM("outputs.video_width", KB__INT, outputs.video_width, KB__INCL, 16, KB__INCL, 7680,
        "pixels, even"),
    NUM("outputs.video_height", KB__INT, outputs.video_height, KB__INCL, 16, KB__INCL, 4320,
        "pixels, even"),
    NUM("outputs.video_fps", KB__INT, outputs.video_fps, KB__INCL, 1, KB__INCL, 240,
        "frames per second"),
    NUM("outputs.pressure_scale_MPa", KB__DOUBLE, outputs.pressure_scale_MPa, KB__INCL, 0,
        KB__NONE, 0, "colour bar maximum, MPa; 0 = peak of the run"),
    NUM("outputs.xdmf_every_steps", KB__INT, outputs.xdmf_every_steps, KB__INCL, 1, KB__INCL,
        100000, "steps between the moved-mesh snapshots of state.xdmf (ParaView); state.h5 keeps every step"),
};
const size_t kb__study_field_count = sizeof kb__study_fields / sizeof kb__study_fields[0];

#define C(path, ftype, member, lok, lo, names, nonempty, doc)                            \
    {path, ftype, offsetof(kb_cycle_spec, member), MEMBER_SIZE(kb_cycle_spec, member), lok, \
     lo, KB__NONE, 0, names, nonempty, doc}

const kb__field kb__cycle_fields[] = {
    C("cycle", KB__ENUM, kind, KB__NONE, 0, cycle_names, 0, "activity (required)"),
    C("file", KB__STRING, file, KB__NONE, 0, NULL, 0,
      "load file (OrthoLoad .txt/.xlsx, AKF); \"\" = built-in synthetic cycle"),
    C("sheet", KB__STRING, sheet, KB__NONE, 0, NULL, 1, "xlsx sheet"),
    C("flexion_file", KB__STRING, flexion_file, KB__NONE, 0, NULL, 0,
      "flexion angles for AKF files, which carry none"),
    C("side", KB__STRING, side, KB__NONE, 0, side_names, 0,
      "\"\" = as recorded; left is mirrored"),
    C("body_weight_N", KB__DOUBLE, body_weight_N, KB__INCL, 0, NULL, 0,
      "for %BW files, N; 0 = the file's, else 981"),
    C("label", KB__STRING, label, KB__NONE, 0, NULL, 0,
      "output directory <out>/<label>; \"\" = the cycle name (repetitions of one cycle need labels)"),
};
const size_t kb__cycle_field_count = sizeof kb__cycle_fields / sizeof kb__cycle_fields[0];

const kb__section_doc kb__study_sections[] = {
    {"design", "Implant design: the parametric generic ultra-congruent design, or CAD meshes."},
    {"design.parametric", "Parametric design (used for every component without a mesh file)."},
    {"design.femur", "Imported components: file \"\" keeps the parametric one."},
    {"design.landmarks", "Landmarks, required with a femur or insert mesh (ignored otherwise)."},
    {"materials", "Insert material and contact."},
    {"soft_tissue", "Ligaments, tendon and quadriceps."},
    {"loads", "Load cycles (tibial forces and flexion angle)."},
    {"solver", "Quasi-static equilibrium solver."},
    {"outputs", "What is written, and where."},
    {NULL, NULL},
};

/* ------------------------------------------------------------ libcyaml schema */

#define OPT CYAML_FLAG_OPTIONAL

static const cyaml_strval_t contact_law_strings[] = {
    {"linear", KB_CONTACT_LINEAR}, {"nonlinear", KB_CONTACT_NONLINEAR}};
static const cyaml_strval_t mode_strings[] = {{"rigid", KB_MODE_RIGID},
                                              {"deformable", KB_MODE_DEFORMABLE}};
static const cyaml_strval_t split_strings[] = {{"coupled", KB_SPLIT_COUPLED},
                                               {"lagged", KB_SPLIT_LAGGED}};
static const cyaml_strval_t cycle_strings[] = {
    {"kneebend", KB_CYCLE_KNEEBEND}, {"sitdown", KB_CYCLE_SITDOWN},
    {"standup", KB_CYCLE_STANDUP},   {"walking", KB_CYCLE_WALKING},
    {"stairsup", KB_CYCLE_STAIRSUP}, {"stairsdown", KB_CYCLE_STAIRSDOWN}};
#define N_STRINGS(a) (sizeof(a) / sizeof((a)[0]))

static const cyaml_schema_value_t double_entry = {CYAML_VALUE_FLOAT(CYAML_FLAG_DEFAULT, double)};

#define DBL(key, st, m) CYAML_FIELD_FLOAT(key, OPT, st, m)
#define V3(key, st, m) CYAML_FIELD_SEQUENCE_FIXED(key, OPT, st, m, &double_entry, 3)

static const cyaml_schema_field_t parametric_fields[] = {
    DBL("distal_radius_mm", kb_parametric_design, distal_radius_mm),
    DBL("posterior_radius_mm", kb_parametric_design, posterior_radius_mm),
    DBL("distal_arc_deg", kb_parametric_design, distal_arc_deg),
    DBL("posterior_arc_end_deg", kb_parametric_design, posterior_arc_end_deg),
    DBL("anterior_arc_deg", kb_parametric_design, anterior_arc_deg),
    DBL("flange_length_mm", kb_parametric_design, flange_length_mm),
    DBL("flange_angle_deg", kb_parametric_design, flange_angle_deg),
    DBL("coronal_radius_mm", kb_parametric_design, coronal_radius_mm),
    DBL("condyle_spacing_mm", kb_parametric_design, condyle_spacing_mm),
    DBL("condyle_width_mm", kb_parametric_design, condyle_width_mm),
    DBL("sulcus_angle_deg", kb_parametric_design, sulcus_angle_deg),
    DBL("groove_depth_mm", kb_parametric_design, groove_depth_mm),
    DBL("femur_thickness_mm", kb_parametric_design, femur_thickness_mm),
    DBL("sagittal_conformity", kb_parametric_design, sagittal_conformity),
    DBL("coronal_conformity", kb_parametric_design, coronal_conformity),
    DBL("insert_min_thickness_mm", kb_parametric_design, insert_min_thickness_mm),
    DBL("insert_width_mm", kb_parametric_design, insert_width_mm),
    DBL("insert_depth_mm", kb_parametric_design, insert_depth_mm),
    DBL("anterior_lip_mm", kb_parametric_design, anterior_lip_mm),
    DBL("patella_diameter_mm", kb_parametric_design, patella_diameter_mm),
    DBL("patella_dome_radius_mm", kb_parametric_design, patella_dome_radius_mm),
    DBL("patella_thickness_mm", kb_parametric_design, patella_thickness_mm),
    DBL("articular_density_per_mm2", kb_parametric_design, articular_density_per_mm2),
    CYAML_FIELD_END};

static const cyaml_schema_field_t mesh_fields[] = {
    CYAML_FIELD_STRING("file", OPT, kb_mesh_component, file, 0),
    CYAML_FIELD_STRING("units", OPT, kb_mesh_component, units, 0),
    V3("translation_mm", kb_mesh_component, translation_mm),
    V3("rotation_deg", kb_mesh_component, rotation_deg),
    CYAML_FIELD_END};

static const cyaml_schema_field_t landmark_fields[] = {
    V3("rotation_centre_mm", kb_landmarks_in, rotation_centre_mm),
    V3("mcl_femur_mm", kb_landmarks_in, mcl_femur_mm),
    V3("lcl_femur_mm", kb_landmarks_in, lcl_femur_mm),
    V3("mcl_tibia_mm", kb_landmarks_in, mcl_tibia_mm),
    V3("lcl_tibia_mm", kb_landmarks_in, lcl_tibia_mm),
    V3("tibial_tubercle_mm", kb_landmarks_in, tibial_tubercle_mm),
    V3("quadriceps_origin_mm", kb_landmarks_in, quadriceps_origin_mm),
    V3("patella_centre_mm", kb_landmarks_in, patella_centre_mm),
    CYAML_FIELD_END};

static const cyaml_schema_field_t design_fields[] = {
    CYAML_FIELD_STRING("name", OPT, kb_design, name, 0),
    CYAML_FIELD_MAPPING("parametric", OPT, kb_design, parametric, parametric_fields),
    CYAML_FIELD_MAPPING("femur", OPT, kb_design, femur, mesh_fields),
    CYAML_FIELD_MAPPING("insert", OPT, kb_design, insert, mesh_fields),
    CYAML_FIELD_MAPPING("patella", OPT, kb_design, patella, mesh_fields),
    CYAML_FIELD_MAPPING("landmarks", OPT, kb_design, landmarks, landmark_fields),
    CYAML_FIELD_END};

static const cyaml_schema_field_t materials_fields[] = {
    DBL("pe_youngs_modulus_MPa", kb_materials, pe_youngs_modulus_MPa),
    DBL("pe_poisson_ratio", kb_materials, pe_poisson_ratio),
    DBL("pe_yield_stress_MPa", kb_materials, pe_yield_stress_MPa),
    DBL("pe_tangent_modulus_MPa", kb_materials, pe_tangent_modulus_MPa),
    CYAML_FIELD_ENUM("contact_law", OPT | CYAML_FLAG_STRICT, kb_materials, contact_law,
                     contact_law_strings, N_STRINGS(contact_law_strings)),
    DBL("friction", kb_materials, friction),
    CYAML_FIELD_END};

static const cyaml_schema_field_t soft_tissue_fields[] = {
    DBL("patellar_tendon_stiffness_N_per_mm", kb_soft_tissue, patellar_tendon_stiffness_N_per_mm),
    DBL("patella_height_offset_mm", kb_soft_tissue, patella_height_offset_mm),
    DBL("collateral_stiffness_N_per_mm", kb_soft_tissue, collateral_stiffness_N_per_mm),
    DBL("collateral_medial_share", kb_soft_tissue, collateral_medial_share),
    DBL("quadriceps_q_angle_deg", kb_soft_tissue, quadriceps_q_angle_deg),
    DBL("quadriceps_preload_N", kb_soft_tissue, quadriceps_preload_N),
    DBL("quadriceps_tendon_thickness_mm", kb_soft_tissue, quadriceps_tendon_thickness_mm),
    CYAML_FIELD_END};

static const cyaml_schema_field_t cycle_fields[] = {
    CYAML_FIELD_ENUM("cycle", CYAML_FLAG_STRICT, kb_cycle_spec, kind, cycle_strings,
                     N_STRINGS(cycle_strings)),
    CYAML_FIELD_STRING("file", OPT, kb_cycle_spec, file, 0),
    CYAML_FIELD_STRING("sheet", OPT, kb_cycle_spec, sheet, 0),
    CYAML_FIELD_STRING("flexion_file", OPT, kb_cycle_spec, flexion_file, 0),
    CYAML_FIELD_STRING("side", OPT, kb_cycle_spec, side, 0),
    DBL("body_weight_N", kb_cycle_spec, body_weight_N),
    CYAML_FIELD_STRING("label", OPT, kb_cycle_spec, label, 0),
    CYAML_FIELD_END};

static const cyaml_schema_value_t cycle_entry = {
    CYAML_VALUE_MAPPING(CYAML_FLAG_DEFAULT, kb_cycle_spec, cycle_fields)};

static const cyaml_schema_field_t loads_fields[] = {
    CYAML_FIELD_SEQUENCE_COUNT("cycles", OPT, kb_loads, cycles, n_cycles, &cycle_entry, 0,
                               KB_MAX_CYCLES),
    DBL("ground_reaction_N", kb_loads, ground_reaction_N),
    CYAML_FIELD_INT("steps", OPT, kb_loads, steps),
    CYAML_FIELD_END};

static const cyaml_schema_field_t solver_fields[] = {
    CYAML_FIELD_ENUM("mode", OPT | CYAML_FLAG_STRICT, kb_solver_settings, mode, mode_strings,
                     N_STRINGS(mode_strings)),
    CYAML_FIELD_ENUM("load_split", OPT | CYAML_FLAG_STRICT, kb_solver_settings, load_split,
                     split_strings, N_STRINGS(split_strings)),
    CYAML_FIELD_INT("max_iterations", OPT, kb_solver_settings, max_iterations),
    DBL("force_tolerance_N", kb_solver_settings, force_tolerance_N),
    DBL("friction_slip_mm", kb_solver_settings, friction_slip_mm),
    CYAML_FIELD_INT("max_bisections", OPT, kb_solver_settings, max_bisections),
    DBL("fe_contact_element_mm", kb_solver_settings, fe_contact_element_mm),
    DBL("fe_coarse_element_mm", kb_solver_settings, fe_coarse_element_mm),
    CYAML_FIELD_END};

static const cyaml_schema_field_t outputs_fields[] = {
    CYAML_FIELD_STRING("dir", OPT, kb_outputs, dir, 0),
    CYAML_FIELD_BOOL("render", OPT, kb_outputs, render),
    CYAML_FIELD_INT("video_width", OPT, kb_outputs, video_width),
    CYAML_FIELD_INT("video_height", OPT, kb_outputs, video_height),
    CYAML_FIELD_INT("video_fps", OPT, kb_outputs, video_fps),
    DBL("pressure_scale_MPa", kb_outputs, pressure_scale_MPa),
    CYAML_FIELD_INT("xdmf_every_steps", OPT, kb_outputs, xdmf_every_steps),
    CYAML_FIELD_END};

static const cyaml_schema_field_t study_fields[] = {
    CYAML_FIELD_STRING("name", OPT, kb_study, name, 0),
    CYAML_FIELD_MAPPING("design", OPT, kb_study, design, design_fields),
    CYAML_FIELD_MAPPING("materials", OPT, kb_study, materials, materials_fields),
    CYAML_FIELD_MAPPING("soft_tissue", OPT, kb_study, soft_tissue, soft_tissue_fields),
    CYAML_FIELD_MAPPING("loads", OPT, kb_study, loads, loads_fields),
    CYAML_FIELD_MAPPING("solver", OPT, kb_study, solver, solver_fields),
    CYAML_FIELD_MAPPING("outputs", OPT, kb_study, outputs, outputs_fields),
    CYAML_FIELD_IGNORE("sweep", OPT), /* read by kb_sweep.c */
    CYAML_FIELD_END};

const cyaml_schema_value_t kb__study_cyaml_schema = {
    CYAML_VALUE_MAPPING(CYAML_FLAG_POINTER, kb_study, study_fields)};
