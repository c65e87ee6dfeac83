/* test_model.c - the rigid-body model: analytic Jacobian against central
 * finite differences on solved states of the synthetic knee bend (patella
 * model, steps 1, 60, 150) and of walking (no-patella model). The full-cycle
 * integration test (every step converges, equilibrium identity,
 * plausibility ranges) lands with the solver issue once the knee bend
 * converges past 67 degrees. */
#include "kb_test.h"

#include <stdlib.h>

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
    const int checks[3] = {1, 60, 150};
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

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_jacobian_fd),
        cmocka_unit_test(test_no_patella_jacobian),
    };
    return cmocka_run_group_tests(tests, setup, teardown);
}
