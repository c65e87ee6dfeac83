/* kb_state_csv.c - timeseries.csv: one row per step, units in the column
 * names, written with the CSV module (core/kb_csv.h). The first columns are
 * a fixed contract for report/ and external scripts (do not reorder them);
 * further columns may be appended. Values use %.15g so sums and peaks
 * computed from the CSV match state.h5 to ~1e-15. */
#include <math.h>
#include <stddef.h>
#include <string.h>

#include "kb_csv.h"
#include "kb_state_internal.h"

typedef enum column_kind {
    COL_INT,       /* an int field */
    COL_DOUBLE,    /* a double field */
    COL_NORM3,     /* Euclidean norm of a double[3] field */
    COL_CONVERGED, /* 1 if reason > 0 else 0 */
    COL_REASON     /* kb_step_reason_name(reason) */
} column_kind;

typedef struct column {
    const char *name;
    column_kind kind;
    size_t offset;
} column;

#define OFF(field) offsetof(kb_step_state, field)
#define CI(name, field) {name, COL_INT, OFF(field)}
#define CD(name, field) {name, COL_DOUBLE, OFF(field)}
#define CE(name, field, i) {name, COL_DOUBLE, OFF(field) + (i) * sizeof(double)}
#define C3(prefix, field, unit) \
    CE(prefix "_x_" unit, field, 0), CE(prefix "_y_" unit, field, 1), CE(prefix "_z_" unit, field, 2)

static const column columns[] = {
    /* ---- fixed contract ---- */
    CI("step", step),
    CD("time_s", time_s),
    CD("cycle_pct", cycle_pct),
    CD("flexion_deg", flexion_deg),
    {"converged", COL_CONVERGED, OFF(reason)},
    CI("iterations", iterations),
    CD("residual", residual),
    C3("F_tf", F_tf, "N"),
    {"F_tf_medial_N", COL_NORM3, OFF(F_tf_medial)},
    {"F_tf_lateral_N", COL_NORM3, OFF(F_tf_lateral)},
    C3("FB", FB, "N"),
    C3("M", M, "Nm"),
    C3("Mref", Mref, "Nm"),
    {"F_pf_N", COL_NORM3, OFF(F_pf)},
    CD("rollback_lowest_medial_mm", rollback_lowest_medial_mm),
    CD("rollback_lowest_lateral_mm", rollback_lowest_lateral_mm),
    CD("femoral_rotation_deg", femoral_rotation_deg),
    CE("tibia_x_mm", tibia_mm, 0), CE("tibia_y_mm", tibia_mm, 1), CE("tibia_z_mm", tibia_mm, 2),
    CD("patella_flexion_deg", patella_flexion_deg),
    CD("patella_spin_deg", patella_spin_deg),
    CD("patella_tilt_deg", patella_tilt_deg),
    CD("patella_shift_mm", patella_shift_mm),
    CD("F_patellar_tendon_N", F_patellar_tendon),
    CD("F_quadriceps_N", F_quadriceps),
    CD("F_mcl_N", F_mcl),
    CD("F_lcl_N", F_lcl),
    C3("Fr", Fr, "N"),
    CE("area_medial_mm2", area_mm2, 0), CE("area_lateral_mm2", area_mm2, 1),
    CE("area_pf_mm2", area_mm2, 2),
    CE("p_max_medial_MPa", p_max_MPa, 0), CE("p_max_lateral_MPa", p_max_MPa, 1),
    CE("p_max_pf_MPa", p_max_MPa, 2),
    /* ---- further columns ---- */
    {"reason", COL_REASON, OFF(reason)},
    CI("reason_code", reason),
    CI("tendon_clamped", tendon_clamped),
    CI("relaxed", relaxed),
    CD("varus_valgus_deg", varus_valgus_deg),
    CD("ap_flexion_axis_mm", ap_flexion_axis_mm),
    CD("tibial_rotation_deg", tibial_rotation_deg),
    CD("patella_flexion_change_deg", patella_flexion_change_deg),
    CD("patella_spin_change_deg", patella_spin_change_deg),
    CD("patella_tilt_change_deg", patella_tilt_change_deg),
    CD("patella_shift_change_mm", patella_shift_change_mm),
    CE("p_mean_medial_MPa", p_mean_MPa, 0), CE("p_mean_lateral_MPa", p_mean_MPa, 1),
    CE("p_mean_pf_MPa", p_mean_MPa, 2),
    C3("cop_medial", cop_mm[0], "mm"),
    C3("cop_lateral", cop_mm[1], "mm"),
    C3("cop_pf", cop_mm[2], "mm"),
    C3("F_tf_medial", F_tf_medial, "N"),
    C3("F_tf_lateral", F_tf_lateral, "N"),
    C3("F_pf", F_pf, "N"),
    C3("reaction_moment_tibia", reaction_moment_tibia_Nm, "Nm"),
    CD("reaction_flexion_moment_Nm", reaction_flexion_moment_Nm),
    CD("FG_N", FG),
    C3("femur_t", femur_t, "mm"),
    C3("patella_t", patella_t, "mm"),
    CE("u_tibia_x_mm", unknowns, 0), CE("u_tibia_y_mm", unknowns, 1),
    CE("u_tibia_z_mm", unknowns, 2), CE("u_femur_varus_valgus_deg", unknowns, 3),
    CE("u_femur_int_ext_deg", unknowns, 4), CE("u_patella_x_mm", unknowns, 5),
    CE("u_patella_y_mm", unknowns, 6), CE("u_patella_z_mm", unknowns, 7),
    CE("u_patella_rot_1_deg", unknowns, 8), CE("u_patella_rot_2_deg", unknowns, 9),
    CE("u_patella_rot_3_deg", unknowns, 10), CE("u_quadriceps_N", unknowns, 11),
    /* measured in vivo: nan without a MEASURED load file */
    CD("F_tf_medial_measured_N", F_tf_medial_measured_N),
    CD("F_tf_lateral_measured_N", F_tf_lateral_measured_N),
    CD("My_measured_Nm", My_measured_Nm),
};

#define N_COLUMNS (sizeof columns / sizeof columns[0])

/* Appends s to buf (bounded). */
static void append(char *buf, size_t size, const char *s)
{
    size_t n = strlen(buf);
    snprintf(buf + n, size - n, "%s", s ? s : "");
}

int kb__csv_write_header(FILE *f, const kb_run_info *info)
{
    char line[2048] = "", hash[32];
    append(line, sizeof line, "kneebench ");
    append(line, sizeof line, info->program_version);
    append(line, sizeof line, " | study ");
    append(line, sizeof line, info->study_name);
    append(line, sizeof line, " | cycle ");
    append(line, sizeof line, info->cycle_name);
    snprintf(hash, sizeof hash, " | loads %016llx", (unsigned long long)info->load_hash);
    append(line, sizeof line, hash);
    if (info->synthetic)
        append(line, sizeof line, " | " KB__STATE_NOTICE);
    kb_csv_writer w;
    kb_csv_writer_init(&w, f);
    kb_csv_put_comment(&w, line);
    for (size_t c = 0; c < N_COLUMNS; c++)
        kb_csv_put_text(&w, columns[c].name);
    return kb_csv_end_row(&w, "timeseries.csv", NULL);
}

static void put_value(kb_csv_writer *w, const column *c, const kb_step_state *s)
{
    const void *field = (const char *)s + c->offset;
    const double *d = field;
    const int *i = field;
    switch (c->kind) {
    case COL_INT: kb_csv_put_long(w, *i); break;
    case COL_DOUBLE: kb_csv_put_double(w, d[0]); break;
    case COL_NORM3: kb_csv_put_double(w, sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])); break;
    case COL_CONVERGED: kb_csv_put_long(w, *i > 0); break;
    case COL_REASON: kb_csv_put_text(w, kb_step_reason_name(*i)); break;
    }
}

int kb__csv_write_row(FILE *f, const kb_step_state *s)
{
    kb_csv_writer w;
    kb_csv_writer_init(&w, f);
    for (size_t c = 0; c < N_COLUMNS; c++)
        put_value(&w, &columns[c], s);
    /* kb_csv_end_row flushes, so an interrupted run keeps the rows written so far */
    return kb_csv_end_row(&w, "timeseries.csv", NULL);
}
