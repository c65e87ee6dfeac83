/* test_model.c - the rigid-body model: analytic Jacobian against central
 * finite differences on solved states of the synthetic knee bend (patella
 * model) and of walking (no-patella model); kinematic conventions on
 * hand-built poses; the load split and the tendon clamp; and full-cycle
 * integration tests (every step converges, equilibrium identity,
 * plausibility ranges that catch sign errors). */
#include "kb_test.h"

#include <stdlib.h>

#include "kb_model_internal.h"
#include "kb_vec.h"

#include "kb_geometry.h"
#include "kb_loads.h"
#include "kb_model.h"
#include "kb_run.h"
#include "kb_study.h"
#include "kb_util.h"

static kb_study g_study;
static kb_implant *g_implant;

static int setup(void **state)
{
    (void)state;
    kb_error err = {0};
    kb_study_defaults(&g_study);
    if (kb_implant_create(&g_study, &g_implant, &err) != KB_OK) {
        fprintf(stderr, "implant: %s\n", err.message);
        return -1;
    }
    return 0;
}

static int teardown(void **state)
{
    (void)state;
    kb_implant_destroy(&g_implant);
    return 0;
}

/* Central finite differences of the residual along the model's own pose
 * increments, compared with the analytic Jacobian column by column. */
static double jacobian_error(kb_model *m, int step, double *worst_entry)
{
    int n = kb_model_unknowns(m);
    double R[KB_NQ], J[KB_NQ * KB_NQ], Rp[KB_NQ], Rm[KB_NQ];
    kb_error err = {0};
    assert_int_equal(kb_model_residual(m, step, R, J, &err), KB_OK);
    kb_pose base = *kb_model_pose(m);
    double max_rel = 0.0;
    for (int c = 0; c < n; c++) {
        double h = (c == KB_Q_QUADRICEPS) ? 1e-2 : (c == KB_Q_FEMUR_VV || c == KB_Q_FEMUR_IE ||
                                                    c >= KB_Q_PATELLA_RX) ? 1e-7 : 1e-6;
        double dq[KB_NQ] = {0};
        dq[c] = h;
        *kb_model_pose(m) = base;
        kb_model_pose_add(m, kb_model_pose(m), dq, 1.0);
        assert_int_equal(kb_model_residual(m, step, Rp, NULL, &err), KB_OK);
        *kb_model_pose(m) = base;
        kb_model_pose_add(m, kb_model_pose(m), dq, -1.0);
        assert_int_equal(kb_model_residual(m, step, Rm, NULL, &err), KB_OK);
        double colnorm = 0.0, diff = 0.0;
        for (int r = 0; r < n; r++) {
            double fd = (Rp[r] - Rm[r]) / (2 * h);
            colnorm = fmax(colnorm, fabs(fd));
            diff = fmax(diff, fabs(fd - J[r * n + c]));
        }
        double rel = colnorm > 0 ? diff / colnorm : diff;
        if (rel > max_rel) {
            max_rel = rel;
            *worst_entry = c;
        }
    }
    *kb_model_pose(m) = base;
    return max_rel;
}

static void run_steps(kb_model *m, int upto)
{
    kb_error err = {0};
    for (int i = 0; i <= upto; i++) {
        kb_step_stats st;
        assert_int_equal(kb_model_solve_step(m, i, &st, &err), KB_OK);
        if (st.reason != KB_STEP_CONVERGED)
            fail_msg("step %d did not converge: reason %d residual %g", i, st.reason, st.residual);
    }
}

static void test_jacobian_fd(void **state)
{
    (void)state;
    kb_error err = {0};
    kb_load_cycle cycle = {0};
    assert_int_equal(kb_load_cycle_synth(KB_CYCLE_KNEEBEND, 601, &cycle, &err), KB_OK);
    kb_model *m = NULL;
    KB_ASSERT_OK(kb_model_create(&g_study, g_implant, 1, &m, &err), &err);
    KB_ASSERT_OK(kb_model_set_cycle(m, &cycle, &err), &err);
    /* Extension, mid flexion on the way down, deep flexion: each solved,
     * then moved off equilibrium so that no term vanishes. */
    const int checks[3] = {1, 150, 300}; /* 0.01, 49 and 98 deg (quadriceps wrapped) */
    int next = 0;
    for (int i = 0; i <= checks[2]; i++) {
        kb_step_stats st;
        assert_int_equal(kb_model_solve_step(m, i, &st, &err), KB_OK);
        if (st.reason != KB_STEP_CONVERGED)
            fail_msg("step %d did not converge: reason %d residual %g", i, st.reason, st.residual);
        if (i != checks[next])
            continue;
        next++;
        kb_pose saved = *kb_model_pose(m);
        kb_pose *p = kb_model_pose(m);
        p->tibia[0] += 0.01;
        p->tibia[2] += 0.005;
        p->vv += 1e-4;
        p->ie -= 2e-4;
        p->patella_c[0] += 0.01;
        double worst = -1;
        double e = jacobian_error(m, i, &worst);
        print_message("step %d: max relative column error of the analytic Jacobian %.2e (column %g)\n",
                      i, e, worst);
        KB_ASSERT_RANGE(e, 0.0, 1e-5);
        *kb_model_pose(m) = saved;
    }
    kb_model_destroy(&m);
    assert_null(m);
    kb_load_cycle_free(&cycle);
}

static void test_no_patella_jacobian(void **state)
{
    (void)state;
    kb_error err = {0};
    kb_load_cycle cycle = {0};
    assert_int_equal(kb_load_cycle_synth(KB_CYCLE_WALKING, 601, &cycle, &err), KB_OK);
    kb_model *m = NULL;
    KB_ASSERT_OK(kb_model_create(&g_study, g_implant, 0, &m, &err), &err);
    KB_ASSERT_OK(kb_model_set_cycle(m, &cycle, &err), &err);
    assert_int_equal(kb_model_unknowns(m), 5);
    run_steps(m, 100);
    kb_model_pose(m)->tibia[1] += 0.01;
    double worst = -1;
    double e = jacobian_error(m, 100, &worst);
    print_message("no-patella model, step 100: Jacobian error %.2e\n", e);
    KB_ASSERT_RANGE(e, 0.0, 1e-5);
    kb_model_destroy(&m);
    kb_load_cycle_free(&cycle);
}

/* ------------------------------------------------------------ conventions */

/* MODEL.md section 2 on hand-built poses: the patellar cardan angles
 * (flexion about x, spin about the floating y, tilt about the patellar z)
 * relative to the femur, and the signs of AP translation and rotation. */
static void test_kinematic_conventions(void **state)
{
    (void)state;
    kb_error err = {0};
    kb_load_cycle cycle = {0};
    assert_int_equal(kb_load_cycle_synth(KB_CYCLE_KNEEBEND, 601, &cycle, &err), KB_OK);
    kb_model *m = NULL;
    KB_ASSERT_OK(kb_model_create(&g_study, g_implant, 1, &m, &err), &err);
    KB_ASSERT_OK(kb_model_set_cycle(m, &cycle, &err), &err);
    double R[KB_NQ];
    KB_ASSERT_OK(kb_model_residual(m, 150, R, NULL, &err), &err); /* prescribes step 150 */
    const double a = -0.5, b = 0.07, c = 0.05, ie = 0.03; /* rad */
    kb_pose *p = kb_model_pose(m);
    p->vv = 0.0;
    p->ie = ie;
    p->tibia[0] = p->tibia[2] = 0.0;
    p->tibia[1] = 2.0; /* tibia 2 mm anterior: the femur sits 2 mm posterior */
    double Rf[9], Rx[9], Ry[9], Rz[9], T1[9], T2[9];
    kb__femur_rotation(Rf, m->flex, p->vv, p->ie);
    kb__rot_x(Rx, a);
    kb__rot_y(Ry, b);
    kb__rot_z(Rz, c);
    kb__m_mul(T1, Ry, Rz);
    kb__m_mul(T2, Rx, T1);
    kb__m_mul(p->patella_Q, Rf, T2);
    /* patella origin: its neutral point in F moved 1.5 mm laterally, in T */
    const double *C = g_implant->landmarks.rotation_centre, *o = g_implant->landmarks.patella_origin;
    double cF[3] = {o[0] + 1.5 - C[0], o[1] - C[1], o[2] - C[2]}, cT[3];
    kb__m_mul_v(cT, Rf, cF);
    kb__v_add(p->patella_c, cT, C);
    kb_step_stats st = {.reason = KB_STEP_CONVERGED};
    kb_step_state s;
    kb_model_step_state(m, 150, &st, &s);
    KB_ASSERT_NEAR(s.patella_flexion_deg, a * 180 / M_PI, 1e-9);
    KB_ASSERT_NEAR(s.patella_spin_deg, b * 180 / M_PI, 1e-9);
    KB_ASSERT_NEAR(s.patella_tilt_deg, c * 180 / M_PI, 1e-9);
    KB_ASSERT_NEAR(s.patella_shift_mm, 1.5, 1e-9);
    KB_ASSERT_NEAR(s.femoral_rotation_deg, ie * 180 / M_PI, 1e-12);
    KB_ASSERT_NEAR(s.tibial_rotation_deg, -ie * 180 / M_PI, 1e-12); /* the paper's sign */
    /* the flexion axis (through C) moves posterior with the tibia anterior */
    KB_ASSERT_NEAR(s.ap_flexion_axis_mm, 2.0, 1e-12);
    /* spin > 0: the proximal tip (+z of P) points lateral (+x) in F */
    double zF[3] = {T2[2], T2[5], T2[8]};
    assert_true(zF[0] > 0.0);
    /* tilt > 0: the anterior axis (+y of P) turns medial (-x) in F */
    double Rxy[9];
    kb__m_mul(Rxy, Rx, Ry);
    double yF[3] = {T2[1], T2[4], T2[7]};
    assert_true(yF[0] < 0.0);
    /* femoral internal rotation > 0 turns the femur's anterior (+y) medial */
    double yT[3], e_y[3] = {0, 1, 0};
    double Rie[9];
    kb__femur_rotation(Rie, 0.0, 0.0, ie);
    kb__m_mul_v(yT, Rie, e_y);
    assert_true(yT[0] < 0.0);
    /* AP: the tibia 2 mm anterior moves the lowest condyle points 2 mm
     * posterior relative to the tibia (femoral AP + posterior) at extension */
    KB_ASSERT_OK(kb_model_residual(m, 0, R, NULL, &err), &err);
    p->ie = 0.0;
    kb_model_step_state(m, 0, &st, &s);
    KB_ASSERT_NEAR(s.rollback_lowest_medial_mm, 2.0, 1e-6);
    KB_ASSERT_NEAR(s.rollback_lowest_lateral_mm, 2.0, 1e-6);
    (void)Rxy;
    kb_model_destroy(&m);
    kb_load_cycle_free(&cycle);
}

/* ------------------------------------------------------------ full cycles */

typedef struct cycle_stats {
    int steps, converged, clamped;
    double max_equilibrium_N;   /* max |F_tf - FB| */
    double max_split_error_N;   /* max |F_z^P + F_z^C + F^G - F_z^B| on unclamped steps */
    double max_clamp_error_N;   /* max |F^Q - preload| on clamped steps */
    double peak_pf_N, peak_tf_N, medial_share_at_peak;
    double ap_at_max_flexion_mm, max_flexion_deg;
} cycle_stats;

static void solve_cycle(kb_cycle_kind kind, int with_patella, cycle_stats *cs)
{
    kb_error err = {0};
    kb_load_cycle cycle = {0};
    memset(cs, 0, sizeof *cs);
    assert_int_equal(kb_load_cycle_synth(kind, 601, &cycle, &err), KB_OK);
    kb_model *m = NULL;
    KB_ASSERT_OK(kb_model_create(&g_study, g_implant, with_patella, &m, &err), &err);
    KB_ASSERT_OK(kb_model_set_cycle(m, &cycle, &err), &err);
    for (int i = 0; i < (int)cycle.n; i++) {
        kb_step_stats st;
        KB_ASSERT_OK(kb_model_solve_step(m, i, &st, &err), &err);
        cs->steps++;
        if (st.reason != KB_STEP_CONVERGED) {
            print_error("%s: step %d (%.1f deg) did not converge: %s, residual %g\n",
                        kb_cycle_name(kind), i, cycle.flexion_deg[i], kb_step_reason_name(st.reason),
                        st.residual);
            continue;
        }
        cs->converged++;
        kb_step_state s;
        kb_model_step_state(m, i, &st, &s);
        double d[3], tf = 0.0;
        for (int k = 0; k < 3; k++) {
            d[k] = s.F_tf[k] - s.FB[k];
            tf += s.F_tf[k] * s.F_tf[k];
        }
        cs->max_equilibrium_N = fmax(cs->max_equilibrium_N, kb__v_norm(d));
        tf = sqrt(tf);
        if (tf > cs->peak_tf_N) {
            cs->peak_tf_N = tf;
            double med = fabs(s.F_tf_medial[2]), lat = fabs(s.F_tf_lateral[2]);
            cs->medial_share_at_peak = med / (med + lat);
        }
        cs->peak_pf_N = fmax(cs->peak_pf_N, kb__v_norm(s.F_pf));
        if (s.flexion_deg > cs->max_flexion_deg) {
            cs->max_flexion_deg = s.flexion_deg;
            cs->ap_at_max_flexion_mm = 0.5 * (s.rollback_lowest_medial_mm + s.rollback_lowest_lateral_mm);
        }
        if (!with_patella)
            continue;
        /* MODEL.md 5: F_z^P = F_z^B - F^G - F_z^C on the tibia (F^B in the
         * load file's on-tray sign: FB_z = -F_z^B) unless clamped */
        double target = -s.FB[2] - m->ground_N - m->sum.FC[2];
        if (s.tendon_clamped) {
            /* held at the preload because the target is below what the
             * preload alone makes the tendon carry */
            cs->clamped++;
            cs->max_clamp_error_N = fmax(cs->max_clamp_error_N,
                                         fabs(s.F_quadriceps - g_study.soft_tissue.quadriceps_preload_N));
            assert_true(target <= m->sum.FP[2] + 0.5);
        } else {
            cs->max_split_error_N = fmax(cs->max_split_error_N, fabs(m->sum.FP[2] - target));
        }
    }
    kb_model_destroy(&m);
    kb_load_cycle_free(&cycle);
}

/* The synthetic knee bend: every step converges; F_tf = FB (MODEL.md 5);
 * the load split holds; plausibility ranges that a sign error would break
 * (peak PF 1.5-4.5 BW, medial share at the peak TF force 25-65 %, femoral
 * rollback posterior at maximum flexion). */
static void test_knee_bend_cycle(void **state)
{
    (void)state;
    cycle_stats cs;
    solve_cycle(KB_CYCLE_KNEEBEND, 1, &cs);
    print_message("knee bend: %d/%d converged, max |F_tf - FB| %.3f N, split error %.3f N, "
                  "PF peak %.0f N (%.2f BW), medial share %.0f %%, AP at %.0f deg %.2f mm\n",
                  cs.converged, cs.steps, cs.max_equilibrium_N, cs.max_split_error_N, cs.peak_pf_N,
                  cs.peak_pf_N / 981.0, 100 * cs.medial_share_at_peak, cs.max_flexion_deg,
                  cs.ap_at_max_flexion_mm);
    assert_int_equal(cs.converged, cs.steps);
    assert_int_equal(cs.steps, 601);
    KB_ASSERT_RANGE(cs.max_equilibrium_N, 0.0, 0.5);
    KB_ASSERT_RANGE(cs.max_split_error_N, 0.0, 0.5);
    KB_ASSERT_RANGE(cs.peak_pf_N / 981.0, 1.5, 4.5);
    KB_ASSERT_RANGE(cs.medial_share_at_peak, 0.25, 0.65);
    KB_ASSERT_RANGE(cs.ap_at_max_flexion_mm, 0.0, 20.0);
}

/* Sit down ends seated (~0.2 BW): F_z^B - F^G - F_z^C < 0 there, so the
 * tendon clamp must hold F^Q at the preload and flag the steps. */
static void test_sit_down_clamp(void **state)
{
    (void)state;
    cycle_stats cs;
    solve_cycle(KB_CYCLE_SITDOWN, 1, &cs);
    print_message("sit down: %d/%d converged, %d clamped steps (F^Q error %.3g N), max |F_tf - FB| %.3f N\n",
                  cs.converged, cs.steps, cs.clamped, cs.max_clamp_error_N, cs.max_equilibrium_N);
    assert_int_equal(cs.converged, cs.steps);
    assert_true(cs.clamped > 10);
    KB_ASSERT_RANGE(cs.max_clamp_error_N, 0.0, 1e-6);
    KB_ASSERT_RANGE(cs.max_equilibrium_N, 0.0, 0.5);
}

/* The no-patella model on walking: every step converges, F_tf = FB. */
static void test_walking_no_patella_cycle(void **state)
{
    (void)state;
    cycle_stats cs;
    solve_cycle(KB_CYCLE_WALKING, 0, &cs);
    print_message("walking (no patella): %d/%d converged, max |F_tf - FB| %.3f N\n", cs.converged,
                  cs.steps, cs.max_equilibrium_N);
    assert_int_equal(cs.converged, cs.steps);
    KB_ASSERT_RANGE(cs.max_equilibrium_N, 0.0, 0.5);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_jacobian_fd),
        cmocka_unit_test(test_no_patella_jacobian),
        cmocka_unit_test(test_kinematic_conventions),
        cmocka_unit_test(test_knee_bend_cycle),
        cmocka_unit_test(test_sit_down_clamp),
        cmocka_unit_test(test_walking_no_patella_cycle),
    };
    return cmocka_run_group_tests(tests, setup, teardown);
}
