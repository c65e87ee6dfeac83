/* kb_state_layout.c - the table of per-step datasets under /steps (one row per
 * step) and the names shared by writer, reader, CSV and XDMF. docs/state.md
 * documents this table; keep them in step. */
#include <stddef.h>

#include "kb_state_internal.h"

#define S(field, type, units) {#field, offsetof(kb_step_state, field), type, 1, {0, 0}, units}
#define V(field, n, units) {#field, offsetof(kb_step_state, field), KB__Q_DOUBLE, 2, {n, 0}, units}
#define D(field, units) S(field, KB__Q_DOUBLE, units)
#define I(field) S(field, KB__Q_INT, "1")

const kb__state_quantity kb__state_quantities[] = {
    I(step),
    D(time_s, "s"),
    D(cycle_pct, "%"),
    D(flexion_deg, "deg"),
    I(reason),
    I(iterations),
    D(residual, "N"),
    I(tendon_clamped),
    I(relaxed),
    /* per component: tibia x,y,z; femur varus-valgus, int-ext; patella
     * x,y,z (F frame); patella rotations; quadriceps force */
    V(unknowns, 12, "mm,mm,mm,deg,deg,mm,mm,mm,deg,deg,deg,N"),
    V(femur_R, 9, "1"),
    V(femur_t, 3, "mm"),
    V(patella_R, 9, "1"),
    V(patella_t, 3, "mm"),
    D(ap_flexion_axis_mm, "mm"),
    D(rollback_lowest_medial_mm, "mm"),
    D(rollback_lowest_lateral_mm, "mm"),
    D(femoral_rotation_deg, "deg"),
    D(tibial_rotation_deg, "deg"),
    D(varus_valgus_deg, "deg"),
    V(tibia_mm, 3, "mm"),
    D(patella_flexion_deg, "deg"),
    D(patella_spin_deg, "deg"),
    D(patella_tilt_deg, "deg"),
    D(patella_shift_mm, "mm"),
    D(patella_flexion_change_deg, "deg"),
    D(patella_spin_change_deg, "deg"),
    D(patella_tilt_change_deg, "deg"),
    D(patella_shift_change_mm, "mm"),
    V(F_tf, 3, "N"),
    V(F_tf_medial, 3, "N"),
    V(F_tf_lateral, 3, "N"),
    V(FB, 3, "N"),
    V(M, 3, "Nm"),
    V(Mref, 3, "Nm"),
    V(F_pf, 3, "N"),
    D(F_patellar_tendon, "N"),
    D(F_quadriceps, "N"),
    D(F_mcl, "N"),
    D(F_lcl, "N"),
    V(Fr, 3, "N"),
    D(FG, "N"),
    V(reaction_moment_tibia_Nm, 3, "Nm"),
    D(reaction_flexion_moment_Nm, "Nm"),
    V(area_mm2, 3, "mm^2"),
    V(p_max_MPa, 3, "MPa"),
    V(p_mean_MPa, 3, "MPa"),
    /* rows: medial, lateral, patellofemoral; columns x, y, z */
    {"cop_mm", offsetof(kb_step_state, cop_mm), KB__Q_DOUBLE, 3, {3, 3}, "mm"},
    /* measured in vivo (NaN without a MEASURED load file) */
    D(F_tf_medial_measured_N, "N"),
    D(F_tf_lateral_measured_N, "N"),
    D(My_measured_Nm, "Nm"),
};

const int kb__state_n_quantities =
    (int)(sizeof kb__state_quantities / sizeof kb__state_quantities[0]);

_Static_assert(sizeof kb__state_quantities / sizeof kb__state_quantities[0] <= KB__STATE_MAX_QUANTITIES,
               "raise KB__STATE_MAX_QUANTITIES");

size_t kb__quantity_count(const kb__state_quantity *q)
{
    size_t n = 1;
    for (int d = 0; d < q->rank - 1; d++)
        n *= (size_t)q->dims[d];
    return n;
}

const char *const kb__body_names[KB_BODY_COUNT] = {"femur", "insert", "patella"};

const char *kb_step_reason_name(int reason)
{
    switch (reason) {
    case KB_STEP_CONVERGED: return "converged";
    case KB_STEP_NOT_SOLVED: return "not-solved";
    case KB_STEP_MAX_ITERATIONS: return "max-iterations";
    case KB_STEP_DIVERGED: return "diverged";
    case KB_STEP_SINGULAR: return "singular";
    default: return "unknown";
    }
}
