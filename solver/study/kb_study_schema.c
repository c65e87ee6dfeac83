/* kb_study_schema.c - the study key table (paths, types, defaults, ranges,
 * documentation; kb_study_schema.h), the section table, and what is
 * generated from them: the libcyaml schema that loads a study file into a
 * kb_study, and the defaults. To add a key, see kb_study.h ("Adding a
 * study key"). */
#include <math.h>
#include <pthread.h>
#include <stddef.h>
#include <stdio.h>
#include <string.h>

#include "kb_study.h"
#include "kb_study_schema.h"

/* ------------------------------------------------------------ value names */

static const char *const contact_law_names[] = {"linear", "nonlinear", NULL};
static const char *const mode_names[] = {"rigid", "deformable", NULL};
static const char *const split_names[] = {"coupled", "lagged", NULL};
#define cycle_names kb_cycle_names /* the cycle table, core/kb_cycles.h */
static const char *const unit_names[] = {"mm", "m", NULL};
static const char *const side_names[] = {"", "right", "left", NULL};

/* ------------------------------------------------------------ field table */

#define MEMBER_SIZE(type, member) sizeof(((type *)0)->member)
/* One row: path, type, where in kb_study, default, bounds, names, doc. */
#define F(path_, type_, member, def_, defstr_, lok, lo_, hik, hi_, names_, nonempty_, doc_)  \
    {.path = path_, .type = type_, .offset = offsetof(kb_study, member),                     \
     .size = MEMBER_SIZE(kb_study, member), .def = def_, .def_str = defstr_, .lo_kind = lok, \
     .lo = lo_, .hi_kind = hik, .hi = hi_, .names = names_, .nonempty = nonempty_, .doc = doc_}
/* A number (KB__DOUBLE or KB__INT) with its default and bounds. */
#define NUM(path, ftype, member, def, lok, lo, hik, hi, doc) \
    F(path, ftype, member, def, NULL, lok, lo, hik, hi, NULL, 0, doc)
/* A string with its default; names: the allowed values or NULL; nonempty: "" not allowed. */
#define STR(path, member, def, names, nonempty, doc) \
    F(path, KB__STRING, member, 0, def, KB__NONE, 0, KB__NONE, 0, names, nonempty, doc)
/* true/false with its default (0 or 1). */
#define BOOL(path, member, def, doc) \
    F(path, KB__BOOL, member, def, NULL, KB__NONE, 0, KB__NONE, 0, NULL, 0, doc)
/* [x, y, z], default [0, 0, 0]. */
#define VEC(path, member, doc) \
    F(path, KB__VEC3, member, 0, NULL, KB__NONE, 0, KB__NONE, 0, NULL, 0, doc)
/* A landmark [x, y, z]: optional, default NAN (not given: found by its rule). */
#define LMK(path, member, doc) \
    F(path, KB__VEC3, member, NAN, NULL, KB__NONE, 0, KB__NONE, 0, NULL, -1, doc)
/* A C enum named by names[value]; def is its default value. */
#define ENUM(path, member, def, names, doc) \
    F(path, KB__ENUM, member, def, NULL, KB__NONE, 0, KB__NONE, 0, names, 0, doc)

#define PD "design.parametric."
#define P_(m) design.parametric.m
#define MESH(part, doc)                                                                         \
    STR("design." #part ".file", design.part.file, "", NULL, 0,                                 \
        doc " mesh (any assimp format); \"\" = parametric; relative to the study file"),       \
    STR("design." #part ".units", design.part.units, "mm", unit_names, 1,                       \
        "units of the mesh file"),                                                              \
    VEC("design." #part ".translation_mm", design.part.translation_mm,                          \
        "pose x' = R x + t, t in mm"),                                                           \
    VEC("design." #part ".rotation_deg", design.part.rotation_deg,                              \
        "R: rotations about x, then y, then z, deg")
/* femur and insert only: the button needs its base plane */
#define ARTICULAR_ONLY(part)                                                                    \
    BOOL("design." #part ".articular_only", design.part.articular_only, 0,                     \
         "the file is only the open articular (contact) face, an open mesh")

const kb__field kb__study_fields[] = {
    STR("name", name, "default", NULL, 1, "study name; outputs go to out/<name> by default"),

    STR("design.from", design.from, "", NULL, 0, "a study file whose design block this one starts from (its own design keys override it); \"\" = none; relative to the study file; no chains"),
    STR("design.name", design.name, "generic-uc-size4", NULL, 1, "design label used in reports"),
    NUM(PD "distal_radius_mm", KB__DOUBLE, P_(distal_radius_mm), 35.0, KB__EXCL, 0, KB__NONE, 0, "distal sagittal arc radius (centre C), mm"),
    NUM(PD "posterior_radius_mm", KB__DOUBLE, P_(posterior_radius_mm), 21.0, KB__EXCL, 0, KB__NONE, 0, "posterior sagittal arc radius, mm"),
    NUM(PD "distal_arc_deg", KB__DOUBLE, P_(distal_arc_deg), 35.0, KB__EXCL, 0, KB__EXCL, 180, "posterior extent of the distal arc from the lowest point, deg"),
    NUM(PD "posterior_arc_end_deg", KB__DOUBLE, P_(posterior_arc_end_deg), 150.0, KB__EXCL, 0, KB__INCL, 180, "end of the posterior arc from the lowest point, deg, > distal_arc_deg"),
    NUM(PD "anterior_arc_deg", KB__DOUBLE, P_(anterior_arc_deg), 90.0, KB__EXCL, 0, KB__EXCL, 180, "anterior extent of the distal arc before the flange, deg"),
    NUM(PD "flange_length_mm", KB__DOUBLE, P_(flange_length_mm), 25.0, KB__INCL, 0, KB__NONE, 0, "straight anterior flange length, mm"),
    NUM(PD "flange_angle_deg", KB__DOUBLE, P_(flange_angle_deg), 0.0, KB__INCL, -45, KB__INCL, 45, "forward tilt of the flange from the z axis, deg"),
    NUM(PD "coronal_radius_mm", KB__DOUBLE, P_(coronal_radius_mm), 25.0, KB__EXCL, 0, KB__NONE, 0, "condyle coronal radius, mm"),
    NUM(PD "condyle_spacing_mm", KB__DOUBLE, P_(condyle_spacing_mm), 44.0, KB__EXCL, 0, KB__NONE, 0, "distance between the condyle crests, mm"),
    NUM(PD "condyle_width_mm", KB__DOUBLE, P_(condyle_width_mm), 20.0, KB__EXCL, 0, KB__NONE, 0, "medio-lateral width of one condyle, mm"),
    NUM(PD "sulcus_angle_deg", KB__DOUBLE, P_(sulcus_angle_deg), 145.0, KB__EXCL, 90, KB__INCL, 180, "trochlear sulcus angle, deg (180 = flat)"),
    NUM(PD "groove_depth_mm", KB__DOUBLE, P_(groove_depth_mm), 4.56, KB__INCL, 0, KB__NONE, 0, "trochlear groove depth below the crests, mm (4.56: groove-bottom radius = dome radius / 0.92)"),
    NUM(PD "femur_thickness_mm", KB__DOUBLE, P_(femur_thickness_mm), 8.0, KB__EXCL, 0, KB__NONE, 0, "metal shell thickness, mm"),
    NUM(PD "sagittal_conformity", KB__DOUBLE, P_(sagittal_conformity), 0.92, KB__EXCL, 0, KB__INCL, 1, "femoral / insert sagittal radius"),
    NUM(PD "coronal_conformity", KB__DOUBLE, P_(coronal_conformity), 0.95, KB__EXCL, 0, KB__INCL, 1, "femoral / insert coronal radius"),
    NUM(PD "insert_min_thickness_mm", KB__DOUBLE, P_(insert_min_thickness_mm), 9.0, KB__EXCL, 0, KB__NONE, 0, "PE thickness under the deepest dish points, mm"),
    NUM(PD "insert_width_mm", KB__DOUBLE, P_(insert_width_mm), 72.0, KB__EXCL, 0, KB__NONE, 0, "insert footprint, medio-lateral, mm"),
    NUM(PD "insert_depth_mm", KB__DOUBLE, P_(insert_depth_mm), 48.0, KB__EXCL, 0, KB__NONE, 0, "insert footprint, antero-posterior, mm"),
    NUM(PD "anterior_lip_mm", KB__DOUBLE, P_(anterior_lip_mm), 3.0, KB__INCL, 0, KB__NONE, 0, "anterior lip height above the dish rim, mm"),
    NUM(PD "patella_diameter_mm", KB__DOUBLE, P_(patella_diameter_mm), 32.0, KB__EXCL, 0, KB__NONE, 0, "patellar button diameter, mm"),
    NUM(PD "patella_dome_radius_mm", KB__DOUBLE, P_(patella_dome_radius_mm), 22.0, KB__EXCL, 0, KB__NONE, 0, "dome radius, mm, >= patella_diameter_mm / 2"),
    NUM(PD "patella_thickness_mm", KB__DOUBLE, P_(patella_thickness_mm), 9.0, KB__EXCL, 0, KB__NONE, 0, "button thickness, mm"),
    NUM(PD "articular_density_per_mm2", KB__DOUBLE, P_(articular_density_per_mm2), 3.0, KB__EXCL, 0, KB__NONE, 0, "mesh triangles per mm^2 on articular surfaces"),
    MESH(femur, "femoral component"),
    ARTICULAR_ONLY(femur),
    MESH(insert, "PE insert"),
    ARTICULAR_ONLY(insert),
    MESH(patella, "patellar button"),
    MESH(tray, "tibial tray (display only: the overview draws it, the contact does not use it)"),
    LMK("design.landmarks.rotation_centre_mm", design.landmarks.rotation_centre_mm, "C, femur frame, mm"),
    LMK("design.landmarks.mcl_femur_mm", design.landmarks.mcl_femur_mm, "medial epicondyle, femur frame, mm"),
    LMK("design.landmarks.lcl_femur_mm", design.landmarks.lcl_femur_mm, "lateral epicondyle, femur frame, mm"),
    LMK("design.landmarks.mcl_tibia_mm", design.landmarks.mcl_tibia_mm, "MCL tibial attachment, tibia frame, mm"),
    LMK("design.landmarks.lcl_tibia_mm", design.landmarks.lcl_tibia_mm, "LCL tibial attachment, tibia frame, mm"),
    LMK("design.landmarks.tibial_tubercle_mm", design.landmarks.tibial_tubercle_mm, "patellar tendon insertion, tibia frame, mm"),
    LMK("design.landmarks.quadriceps_origin_mm", design.landmarks.quadriceps_origin_mm, "quadriceps line of action origin, femur frame, mm"),
    LMK("design.landmarks.patella_centre_mm", design.landmarks.patella_centre_mm, "neutral button centre, femur frame, mm"),

    NUM("materials.pe_youngs_modulus_MPa", KB__DOUBLE, materials.pe_youngs_modulus_MPa, 600.0, KB__EXCL, 0, KB__NONE, 0, "UHMWPE Young's modulus E, MPa"),
    NUM("materials.pe_poisson_ratio", KB__DOUBLE, materials.pe_poisson_ratio, 0.46, KB__INCL, 0, KB__EXCL, 0.5, "UHMWPE Poisson's ratio nu"),
    NUM("materials.pe_yield_stress_MPa", KB__DOUBLE, materials.pe_yield_stress_MPa, 25.0, KB__EXCL, 0, KB__NONE, 0, "UHMWPE yield stress (deformable mode), MPa"),
    NUM("materials.pe_tangent_modulus_MPa", KB__DOUBLE, materials.pe_tangent_modulus_MPa, 50.0, KB__INCL, 0, KB__NONE, 0, "plastic tangent modulus (deformable mode), MPa"),
    ENUM("materials.contact_law", materials.contact_law, KB_CONTACT_LINEAR, contact_law_names, "elastic foundation pressure law"),
    NUM("materials.friction", KB__DOUBLE, materials.friction, 0.05, KB__INCL, 0, KB__NONE, 0, "Coulomb coefficient"),

    NUM("soft_tissue.patellar_tendon_stiffness_N_per_mm", KB__DOUBLE, soft_tissue.patellar_tendon_stiffness_N_per_mm, 500.0, KB__EXCL, 0, KB__NONE, 0, "both halves together, N/mm"),
    NUM("soft_tissue.patella_height_offset_mm", KB__DOUBLE, soft_tissue.patella_height_offset_mm, 0.0, KB__INCL, -20, KB__INCL, 20, "d_PD: + alta, - baja, mm"),
    NUM("soft_tissue.collateral_stiffness_N_per_mm", KB__DOUBLE, soft_tissue.collateral_stiffness_N_per_mm, 60.0, KB__INCL, 0, KB__NONE, 0, "each of MCL and LCL, N/mm"),
    NUM("soft_tissue.collateral_medial_share", KB__DOUBLE, soft_tissue.collateral_medial_share, 0.55, KB__INCL, 0, KB__INCL, 1, "medial share of F_z^B(0) - F^G"),
    NUM("soft_tissue.quadriceps_q_angle_deg", KB__DOUBLE, soft_tissue.quadriceps_q_angle_deg, 6.0, KB__INCL, -30, KB__INCL, 30, "valgus line of action of the quadriceps, deg"),
    NUM("soft_tissue.quadriceps_preload_N", KB__DOUBLE, soft_tissue.quadriceps_preload_N, 20.0, KB__INCL, 0, KB__NONE, 0, "seats the patella near extension, N"),
    NUM("soft_tissue.quadriceps_tendon_thickness_mm", KB__DOUBLE, soft_tissue.quadriceps_tendon_thickness_mm, 8.0, KB__INCL, 0, KB__INCL, 30, "the tendon wraps over the trochlear crests at half this, mm"),

    F("loads.cycles", KB__CYCLES, loads.cycles, 0, NULL, KB__NONE, 0, KB__NONE, 0, NULL, 0,
      "load cycles to run, in order (at most 8)"),
    NUM("loads.ground_reaction_N", KB__DOUBLE, loads.ground_reaction_N, 490.5, KB__INCL, 0, KB__NONE, 0, "F^G, N"),
    NUM("loads.steps", KB__INT, loads.steps, 600, KB__INCL, 10, KB__INCL, 1000000, "solver steps per cycle"),

    ENUM("solver.mode", solver.mode, KB_MODE_RIGID, mode_names, "rigid bodies or deformable insert"),
    ENUM("solver.load_split", solver.load_split, KB_SPLIT_COUPLED, split_names, "medial/lateral load split solved with the pose or from the last step"),
    NUM("solver.max_iterations", KB__INT, solver.max_iterations, 50, KB__INCL, 1, KB__INCL, 10000, "Newton iterations per step"),
    NUM("solver.force_tolerance_N", KB__DOUBLE, solver.force_tolerance_N, 0.1, KB__EXCL, 0, KB__NONE, 0, "residual norm for convergence, N"),
    NUM("solver.friction_slip_mm", KB__DOUBLE, solver.friction_slip_mm, 0.0, KB__INCL, 0, KB__NONE, 0, "friction regularisation slip, mm; 0 = the elastic foundation's shear compliance, mu p h / G"),
    NUM("solver.max_bisections", KB__INT, solver.max_bisections, 6, KB__INCL, 0, KB__INCL, 20, "step bisection depth"),
    NUM("solver.fe_contact_element_mm", KB__DOUBLE, solver.fe_contact_element_mm, 1.0, KB__INCL, 0.25, KB__INCL, 5, "deformable mode: FE element size in the insert's contact zones, mm"),
    NUM("solver.fe_coarse_element_mm", KB__DOUBLE, solver.fe_coarse_element_mm, 3.0, KB__INCL, 0.25, KB__INCL, 10, "deformable mode: largest FE element size elsewhere, mm"),

    STR("outputs.dir", outputs.dir, "", NULL, 0, "output directory; \"\" = out/<name>; relative to the working directory"),
    BOOL("outputs.render", outputs.render, 1, "render images and videos"),
    NUM("outputs.video_width", KB__INT, outputs.video_width, 1280, KB__INCL, 16, KB__INCL, 7680, "pixels, even"),
    NUM("outputs.video_height", KB__INT, outputs.video_height, 720, KB__INCL, 16, KB__INCL, 4320, "pixels, even"),
    NUM("outputs.video_fps", KB__INT, outputs.video_fps, 30, KB__INCL, 1, KB__INCL, 240, "frames per second"),
    NUM("outputs.pressure_scale_MPa", KB__DOUBLE, outputs.pressure_scale_MPa, 0.0, KB__INCL, 0, KB__NONE, 0, "colour bar maximum, MPa; 0 = peak of the run"),
    NUM("outputs.xdmf_every_steps", KB__INT, outputs.xdmf_every_steps, 4, KB__INCL, 1, KB__INCL, 100000, "steps between the moved-mesh snapshots of state.xdmf (ParaView); state.h5 keeps every step"),
};
const size_t kb__study_field_count = sizeof kb__study_fields / sizeof kb__study_fields[0];

/* A key of one loads.cycles entry (offsets in kb_cycle_spec). */
#define C(path_, type_, member, defstr_, lok, lo_, names_, nonempty_, doc_)                    \
    {.path = path_, .type = type_, .offset = offsetof(kb_cycle_spec, member),                 \
     .size = MEMBER_SIZE(kb_cycle_spec, member), .def_str = defstr_, .lo_kind = lok, .lo = lo_, \
     .names = names_, .nonempty = nonempty_, .doc = doc_}

const kb__field kb__cycle_fields[] = {
    C("cycle", KB__ENUM, kind, NULL, KB__NONE, 0, cycle_names, 0, "activity (required)"),
    C("file", KB__STRING, file, "", KB__NONE, 0, NULL, 0,
      "load file (OrthoLoad .txt/.xlsx, AKF); \"\" = built-in synthetic cycle"),
    C("sheet", KB__STRING, sheet, "Dat_HIGH100", KB__NONE, 0, NULL, 1, "xlsx sheet"),
    C("flexion_file", KB__STRING, flexion_file, "", KB__NONE, 0, NULL, 0,
      "flexion angles for AKF files, which carry none"),
    C("side", KB__STRING, side, "", KB__NONE, 0, side_names, 0,
      "\"\" = as recorded; left is mirrored"),
    C("body_weight_N", KB__DOUBLE, body_weight_N, NULL, KB__INCL, 0, NULL, 0,
      "for %BW files, N; 0 = the file's, else 981"),
    C("label", KB__STRING, label, "", KB__NONE, 0, NULL, 0,
      "output directory <out>/<label>; \"\" = the cycle name (repetitions of one cycle need labels)"),
};
const size_t kb__cycle_field_count = sizeof kb__cycle_fields / sizeof kb__cycle_fields[0];

#define SECTION(path_, member, doc_) \
    {.path = path_, .offset = offsetof(kb_study, member), .size = MEMBER_SIZE(kb_study, member), .doc = doc_}

const kb__section kb__study_sections[] = {
    SECTION("design", design,
            "Implant design: the parametric generic ultra-congruent design, or CAD meshes."),
    SECTION("design.parametric", design.parametric,
            "Parametric design (used for every component without a mesh file)."),
    SECTION("design.femur", design.femur, "Imported components: file \"\" keeps the parametric one."),
    SECTION("design.insert", design.insert, NULL),
    SECTION("design.patella", design.patella, NULL),
    SECTION("design.tray", design.tray, NULL),
    SECTION("design.landmarks", design.landmarks,
            "Landmarks: a given key overrides its rule (docs/geometry.md); absent = rule."),
    SECTION("materials", materials, "Insert material and contact."),
    SECTION("soft_tissue", soft_tissue, "Ligaments, tendon and quadriceps."),
    SECTION("loads", loads, "Load cycles (tibial forces and flexion angle)."),
    SECTION("solver", solver, "Quasi-static equilibrium solver."),
    SECTION("outputs", outputs, "What is written, and where."),
    {NULL, 0, 0, NULL},
};

/* ------------------------------------------------------------ libcyaml schema
 *
 * Generated once from the tables above: one cyaml mapping per section (its
 * fields in table order), one leaf per key, the loads.cycles sequence of
 * kb__cycle_fields mappings ("cycle" required), and `sweep:` ignored (read
 * by job/kb_sweep.c). Offsets are relative to the enclosing section's
 * struct, as libcyaml expects. */

#define SCHEMA_FIELDS_MAX 512
#define SCHEMA_STRVALS_MAX 128
#define SCHEMA_KEYTEXT_MAX 2048

static struct {
    cyaml_schema_field_t fields[SCHEMA_FIELDS_MAX];
    size_t n_fields;
    cyaml_strval_t strvals[SCHEMA_STRVALS_MAX];
    size_t n_strvals;
    char keytext[SCHEMA_KEYTEXT_MAX]; /* section keys, NUL-separated */
    size_t n_keytext;
    cyaml_schema_field_t cycle_fields[32];
    cyaml_schema_value_t double_entry, cycle_entry, top;
    int failed;                       /* a table too large for the arrays above */
} gen;

static const kb__section *find_section(const char *path)
{
    for (const kb__section *s = kb__study_sections; s->path; s++)
        if (!strcmp(s->path, path))
            return s;
    return NULL;
}

static cyaml_schema_field_t *alloc_fields(size_t n)
{
    if (gen.n_fields + n > SCHEMA_FIELDS_MAX) {
        gen.failed = 1;
        return NULL;
    }
    cyaml_schema_field_t *f = &gen.fields[gen.n_fields];
    gen.n_fields += n;
    return f;
}

static const char *keep_key(const char *key, size_t len)
{
    if (gen.n_keytext + len + 1 > SCHEMA_KEYTEXT_MAX) {
        gen.failed = 1;
        return "";
    }
    char *k = &gen.keytext[gen.n_keytext];
    memcpy(k, key, len);
    k[len] = '\0';
    gen.n_keytext += len + 1;
    return k;
}

/* The leaf of key f, its struct offset relative to base. */
static void leaf(cyaml_schema_field_t *out, const kb__field *f, size_t base, int required)
{
    const char *dot = strrchr(f->path, '.');
    memset(out, 0, sizeof *out);
    out->key = dot ? dot + 1 : f->path;
    out->data_offset = (uint32_t)(f->offset - base);
    cyaml_schema_value_t *v = &out->value;
    v->flags = required ? CYAML_FLAG_DEFAULT : CYAML_FLAG_OPTIONAL;
    v->data_size = (uint32_t)f->size;
    switch (f->type) {
    case KB__DOUBLE: v->type = CYAML_FLOAT; break;
    case KB__INT: v->type = CYAML_INT; break;
    case KB__BOOL: v->type = CYAML_BOOL; break;
    case KB__STRING:
        v->type = CYAML_STRING;
        v->string.min = 0;
        v->string.max = (uint32_t)f->size - 1;
        break;
    case KB__VEC3:
        v->type = CYAML_SEQUENCE_FIXED;
        v->data_size = sizeof(double);
        v->sequence.entry = &gen.double_entry;
        v->sequence.min = v->sequence.max = 3;
        break;
    case KB__ENUM: {
        size_t n = 0;
        while (f->names[n])
            n++;
        if (gen.n_strvals + n > SCHEMA_STRVALS_MAX) {
            gen.failed = 1;
            break;
        }
        cyaml_strval_t *sv = &gen.strvals[gen.n_strvals];
        gen.n_strvals += n;
        for (size_t i = 0; i < n; i++)
            sv[i] = (cyaml_strval_t){f->names[i], (int64_t)i};
        v->type = CYAML_ENUM;
        v->flags |= CYAML_FLAG_STRICT;
        v->enumeration.strings = sv;
        v->enumeration.count = (uint32_t)n;
        break;
    }
    case KB__CYCLES:
        v->type = CYAML_SEQUENCE;
        v->data_size = sizeof(kb_cycle_spec);
        v->sequence.entry = &gen.cycle_entry;
        v->sequence.min = 0;
        v->sequence.max = KB_MAX_CYCLES;
        out->count_offset = (uint32_t)(offsetof(kb_study, loads.n_cycles) - base);
        out->count_size = sizeof(((kb_study *)0)->loads.n_cycles);
        break;
    }
}

/* The fields of section prefix ("" = the top level, whose struct is
 * kb_study) in table order: keys as leaves, sub-sections as mappings. */
static cyaml_schema_field_t *section_fields(const char *prefix, size_t base)
{
    size_t plen = strlen(prefix), n = 0;
    const char *child[KB__SECTION_CHILDREN_MAX];
    size_t child_len[KB__SECTION_CHILDREN_MAX];
    const kb__field *child_field[KB__SECTION_CHILDREN_MAX];
    for (size_t i = 0; i < kb__study_field_count; i++) {
        const char *p = kb__study_fields[i].path;
        if (plen && (strncmp(p, prefix, plen) || p[plen] != '.'))
            continue;
        const char *rest = plen ? p + plen + 1 : p;
        size_t len = strcspn(rest, ".");
        size_t k = 0;
        while (k < n && !(child_len[k] == len && !strncmp(child[k], rest, len)))
            k++;
        if (k < n)
            continue;
        if (n == KB__SECTION_CHILDREN_MAX) {
            gen.failed = 1;
            return NULL;
        }
        child[n] = rest;
        child_len[n] = len;
        child_field[n] = rest[len] ? NULL : &kb__study_fields[i];
        n++;
    }
    int top = plen == 0;
    cyaml_schema_field_t *out = alloc_fields(n + (size_t)top + 1);
    if (!out)
        return NULL;
    memset(out, 0, (n + (size_t)top + 1) * sizeof *out); /* ends with {NULL}: CYAML_FIELD_END */
    for (size_t k = 0; k < n; k++) {
        if (child_field[k]) {
            leaf(&out[k], child_field[k], base, 0);
            continue;
        }
        char sub[KB__KEY_PATH_MAX];
        snprintf(sub, sizeof sub, "%s%s%.*s", prefix, plen ? "." : "", (int)child_len[k], child[k]);
        const kb__section *sec = find_section(sub);
        if (!sec) { /* a key path whose section has no kb__study_sections row */
            gen.failed = 1;
            return NULL;
        }
        out[k].key = keep_key(child[k], child_len[k]);
        out[k].data_offset = (uint32_t)(sec->offset - base);
        out[k].value.type = CYAML_MAPPING;
        out[k].value.flags = CYAML_FLAG_OPTIONAL;
        out[k].value.data_size = (uint32_t)sec->size;
        out[k].value.mapping.fields = section_fields(sub, sec->offset);
    }
    if (top) {
        out[n].key = "sweep"; /* read by job/kb_sweep.c */
        out[n].value.type = CYAML_IGNORE;
        out[n].value.flags = CYAML_FLAG_OPTIONAL;
    }
    return out;
}

static void generate(void)
{
    gen.double_entry = (cyaml_schema_value_t){CYAML_VALUE_FLOAT(CYAML_FLAG_DEFAULT, double)};
    if (kb__cycle_field_count + 1 > sizeof gen.cycle_fields / sizeof gen.cycle_fields[0]) {
        gen.failed = 1;
        return;
    }
    for (size_t i = 0; i < kb__cycle_field_count; i++)
        leaf(&gen.cycle_fields[i], &kb__cycle_fields[i], 0, i == 0); /* "cycle" is required */
    gen.cycle_entry = (cyaml_schema_value_t){
        CYAML_VALUE_MAPPING(CYAML_FLAG_DEFAULT, kb_cycle_spec, gen.cycle_fields)};
    gen.top = (cyaml_schema_value_t){
        CYAML_VALUE_MAPPING(CYAML_FLAG_POINTER, kb_study, section_fields("", 0))};
}

static pthread_once_t generated = PTHREAD_ONCE_INIT;

const cyaml_schema_value_t *kb__study_cyaml_schema(void)
{
    pthread_once(&generated, generate);
    return gen.failed ? NULL : &gen.top;
}

/* ------------------------------------------------------------ defaults */

void kb__study_apply_defaults(kb_study *s)
{
    char *base = (char *)s;
    for (size_t i = 0; i < kb__study_field_count; i++) {
        const kb__field *f = &kb__study_fields[i];
        char *p = base + f->offset;
        switch (f->type) {
        case KB__DOUBLE: {
            double v = f->def;
            memcpy(p, &v, sizeof v);
            break;
        }
        case KB__INT:
        case KB__BOOL:
        case KB__ENUM: {
            int v = (int)f->def;
            memcpy(p, &v, sizeof v);
            break;
        }
        case KB__STRING:
            snprintf(p, f->size, "%s", f->def_str ? f->def_str : "");
            break;
        case KB__VEC3: { /* every component at def (0, or NAN for a landmark) */
            double v[3] = {f->def, f->def, f->def};
            memcpy(p, v, sizeof v);
            break;
        }
        case KB__CYCLES:
            break;
        }
    }
    for (int c = 0; c < KB_MAX_CYCLES; c++) {
        char *cb = (char *)&s->loads.cycles[c];
        for (size_t i = 0; i < kb__cycle_field_count; i++) {
            const kb__field *f = &kb__cycle_fields[i];
            if (f->type == KB__STRING)
                snprintf(cb + f->offset, f->size, "%s", f->def_str ? f->def_str : "");
        }
    }
}
