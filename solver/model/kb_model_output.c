/* kb_model_output.c - the per-step outputs of docs/model.md section 8 from the
 * solved pose: clinical kinematics, forces, moments, contact summaries. */
#include <math.h>
#include <string.h>

#include "kb_model_internal.h"
#include "kb_vec.h"

static double rad2deg(double r) { return r * 180.0 / M_PI; }

/* Cardan decomposition R = R_x(a) R_y(b) R_z(c) (flexion, spin, tilt). */
static void cardan_xyz(const double R[9], double *a, double *b, double *c)
{
    double s = R[2];
    if (s > 1.0) s = 1.0;
    if (s < -1.0) s = -1.0;
    *b = asin(s);
    *a = atan2(-R[5], R[8]);
    *c = atan2(-R[1], R[0]);
}

void kb__patella_kinematics(const kb_model *m, const kb_pose *p, double flex, double out[4])
{
    const kb_landmarks *lm = &m->implant->landmarks;
    const double *C = lm->rotation_centre;
    double Rf[9];
    kb__femur_rotation(Rf, flex, p->vv, p->ie);
    /* patella relative to the femur: Q_F = Rf^T Q, c_F = Rf^T (c - C) + C */
    double QF[9], d[3], cF[3];
    kb__mt_mul(QF, Rf, p->patella_Q);
    kb__v_sub(d, p->patella_c, C);
    kb__mt_mul_v(cF, Rf, d);
    kb__v_add(cF, cF, C);
    double a, b, c;
    cardan_xyz(QF, &a, &b, &c);
    out[0] = rad2deg(a);
    out[1] = rad2deg(b);
    out[2] = rad2deg(c);
    out[3] = cF[0] - lm->patella_origin[0];
}

void kb__note_extension_pose(kb_model *m)
{
    if (!m->with_patella || m->have_patella_ref || fabs(m->flex) > 2.0 * M_PI / 180.0)
        return;
    kb__patella_kinematics(m, &m->pose, m->flex, m->patella_ref);
    m->have_patella_ref = 1;
}

void kb_model_step_state(kb_model *m, int i, const kb_step_stats *st, kb_step_state *s)
{
    memset(s, 0, sizeof *s);
    const kb_pose *p = &m->pose;
    const kb_landmarks *lm = &m->implant->landmarks;
    const kb__summary *sum = &m->sum;
    const kb_load_cycle *cy = m->cycle;
    s->step = i;
    s->time_s = cy->time_s[i];
    s->cycle_pct = cy->cycle_pct[i];
    s->flexion_deg = cy->flexion_deg[i];
    s->reason = st->reason;
    s->iterations = st->iterations;
    s->residual = st->residual;
    /* flagged whenever F^Q is held at the preload: F_z^P then differs from
     * F_z^B - F^G - F_z^C (which is negative or below what the preload
     * gives) and F_z^r takes the difference */
    s->tendon_clamped = m->with_patella && m->clamped;
    s->relaxed = st->relaxed;

    double Rf[9];
    kb__femur_rotation(Rf, m->flex, p->vv, p->ie);
    const double *C = lm->rotation_centre;
    /* poses in T: femur x_T = Rf (x_F - C) + C - t; patella x_T = Q x_P + c - t */
    memcpy(s->femur_R, Rf, sizeof Rf);
    double RC[3];
    kb__m_mul_v(RC, Rf, C);
    for (int k = 0; k < 3; k++)
        s->femur_t[k] = C[k] - RC[k] - p->tibia[k];
    memcpy(s->patella_R, p->patella_Q, sizeof p->patella_Q);
    for (int k = 0; k < 3; k++)
        s->patella_t[k] = p->patella_c[k] - p->tibia[k];

    /* kinematics */
    double low[3];
    kb_implant_condyle_lowest_point(m->implant, KB_REGION_MEDIAL, Rf, p->tibia, low);
    s->rollback_lowest_medial_mm = -(low[1] - lm->condyle_lowest_medial[1]);
    kb_implant_condyle_lowest_point(m->implant, KB_REGION_LATERAL, Rf, p->tibia, low);
    s->rollback_lowest_lateral_mm = -(low[1] - lm->condyle_lowest_lateral[1]);
    /* the flexion axis passes through C, which the femur pose maps to C - t
     * (x_T = Rf (x_F - C) + C - t): its posterior (-y) displacement relative
     * to the tibia is +t_y */
    s->ap_flexion_axis_mm = p->tibia[1];
    s->femoral_rotation_deg = rad2deg(p->ie);
    s->tibial_rotation_deg = -s->femoral_rotation_deg;
    s->varus_valgus_deg = rad2deg(p->vv);
    memcpy(s->tibia_mm, p->tibia, sizeof s->tibia_mm);

    s->unknowns[0] = p->tibia[0];
    s->unknowns[1] = p->tibia[1];
    s->unknowns[2] = p->tibia[2];
    s->unknowns[3] = rad2deg(p->vv);
    s->unknowns[4] = rad2deg(p->ie);
    if (m->with_patella) {
        /* patella relative to the femur: c_F = Rf^T (c - C) + C */
        double d[3], cF[3], pk[4];
        kb__v_sub(d, p->patella_c, C);
        kb__mt_mul_v(cF, Rf, d);
        kb__v_add(cF, cF, C);
        kb__patella_kinematics(m, p, m->flex, pk);
        s->patella_flexion_deg = pk[0];
        s->patella_spin_deg = pk[1];
        s->patella_tilt_deg = pk[2];
        s->patella_shift_mm = pk[3];
        double *chg[4] = {&s->patella_flexion_change_deg, &s->patella_spin_change_deg,
                          &s->patella_tilt_change_deg, &s->patella_shift_change_mm};
        for (int k = 0; k < 4; k++)
            *chg[k] = m->have_patella_ref ? pk[k] - m->patella_ref[k] : NAN;
        s->unknowns[5] = cF[0];
        s->unknowns[6] = cF[1];
        s->unknowns[7] = cF[2];
        s->unknowns[8] = s->patella_flexion_deg;
        s->unknowns[9] = s->patella_spin_deg;
        s->unknowns[10] = s->patella_tilt_deg;
        s->unknowns[11] = p->quadriceps_N;
    }

    /* forces: the contact force on the insert (= force on the tray) */
    for (int k = 0; k < 3; k++) {
        s->F_tf_medial[k] = sum->F_region[0][k];
        s->F_tf_lateral[k] = sum->F_region[1][k];
        s->F_tf[k] = sum->F_region[0][k] + sum->F_region[1][k];
        s->F_pf[k] = sum->F_region[2][k];
        s->FB[k] = cy->force_N[3 * i + k];
        s->Mref[k] = cy->moment_Nm[3 * i + k];
        s->M[k] = sum->M_insert[k] / 1000.0;
    }
    /* the measurement to compare with (MEASURED load files) */
    int ref = cy->ref_medial_N && cy->ref_lateral_N;
    s->F_tf_medial_measured_N = ref ? cy->ref_medial_N[i] : NAN;
    s->F_tf_lateral_measured_N = ref ? cy->ref_lateral_N[i] : NAN;
    s->My_measured_Nm = ref && !(cy->unmeasured & KB_CHANNEL_MY) ? cy->moment_Nm[3 * i + 1] : NAN;
    s->F_patellar_tendon = sum->F_pt[0] + sum->F_pt[1];
    s->F_quadriceps = m->with_patella ? p->quadriceps_N : 0.0;
    s->F_mcl = sum->F_mcl;
    s->F_lcl = sum->F_lcl;
    s->FG = m->ground_N;
    /* F^r = F^B - F^G z - F^C - F^P (tissue forces on the tibia) */
    double FBm[3];
    kb_load_cycle_tibial_load(cy, (size_t)i, FBm);
    for (int k = 0; k < 3; k++)
        s->Fr[k] = FBm[k] - sum->FC[k] - sum->FP[k];
    s->Fr[2] -= m->ground_N;
    if (m->lagged)
        memcpy(s->Fr, m->lag_Fr, sizeof s->Fr);
    /* Constraint moments holding the tibia's rotations: minus the moment of
     * everything acting on it about the T origin (F^r, F^G at the origin). */
    for (int k = 0; k < 3; k++)
        s->reaction_moment_tibia_Nm[k] = -(sum->M_insert[k] + sum->M_tibia_other[k]) / 1000.0;
    s->reaction_flexion_moment_Nm = sum->femur_flexion_moment / 1000.0;

    for (int r = 0; r < 3; r++) {
        s->area_mm2[r] = sum->area[r];
        s->p_max_MPa[r] = sum->p_max[r];
        s->p_mean_MPa[r] = sum->area[r] > 0 ? sum->normal_sum[r] / sum->area[r] : 0.0;
        for (int k = 0; k < 3; k++)
            s->cop_mm[r][k] = sum->normal_sum[r] > 0 ? sum->cop_num[r][k] / sum->normal_sum[r] : 0.0;
    }
    s->insert_pressure_MPa = m->p_insert;
    s->patella_pressure_MPa = m->with_patella ? m->p_patella : NULL;
    if (m->fe) /* deformable mode (kb_model_fe.c): von Mises, plastic strain, displacement */
        kb__model_fe_step_state(m, s);
}
