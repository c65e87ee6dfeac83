/* test_report_validation.c - the validation statistics (kb__validation_stats)
 * on hand-made rows with known answers: a constant offset, a scaled split,
 * pooling, rows that did not converge or carry no measurement, the equal-split
 * baseline, the frontal-plane moment; the unmeasured-moment test; grouping; the
 * relaxed steps. */
#define _XOPEN_SOURCE 700
#include "kb_test.h"

#include "kb_report_internal.h"

#define N 101

/* A run of N rows: measured total T(u) = 1000 + 500 sin(pi u), measured
 * medial share 0.6; predicted medial = share_pred * T + offset, lateral =
 * T - predicted medial (the model is given the total). */
static void make_run(kb__run *run, kb_step_state *rows, double share_pred, double offset)
{
    memset(run, 0, sizeof *run);
    memset(rows, 0, N * sizeof *rows);
    run->steps = rows;
    run->rows = N;
    run->measured = 1;
    run->body_weight_N = 654.3;
    run->cycle = (char *)"kneebend";
    snprintf(run->id, sizeof run->id, "kneebend-x");
    for (int i = 0; i < N; i++) {
        double u = i / (N - 1.0), T = 1000 + 500 * sin(M_PI * u);
        kb_step_state *s = &rows[i];
        s->reason = 1;
        s->flexion_deg = 100 * u;
        s->cycle_pct = 100 * u;
        s->F_tf_medial_measured_N = 0.6 * T;
        s->F_tf_lateral_measured_N = 0.4 * T;
        double pm = share_pred * T + offset;
        s->F_tf_medial[2] = -pm; /* force on the insert: compression negative z */
        s->F_tf_lateral[2] = -(T - pm);
        s->My_measured_Nm = 0.022 * (0.4 * T - 0.6 * T);
        s->M[1] = s->My_measured_Nm + 1.0;
    }
}

static void test_offset(void **state)
{
    (void)state;
    static kb_step_state rows[N];
    kb__run run;
    make_run(&run, rows, 0.6, 20.0);
    const kb__run *runs[1] = {&run};
    kb__val_stats s;
    kb__validation_stats(runs, 1, &s);
    assert_int_equal(s.n, N);
    KB_ASSERT_NEAR(s.rmse_N[0], 20, 1e-9);
    KB_ASSERT_NEAR(s.rmse_N[1], 20, 1e-9);
    KB_ASSERT_NEAR(s.r[0], 1, 1e-12);
    KB_ASSERT_NEAR(s.r[1], 1, 1e-12);
    KB_ASSERT_NEAR(s.peak_err_N[0], 20, 1e-9);
    KB_ASSERT_NEAR(s.peak_err_N[1], -20, 1e-9);
    KB_ASSERT_NEAR(s.peak_total_N, 1500, 1e-9);
    KB_ASSERT_NEAR(s.peak_flexion_deg, 50, 1e-9);
    KB_ASSERT_NEAR(s.share_meas_pct, 60, 1e-9);
    KB_ASSERT_NEAR(s.share_pred_pct, 100.0 * 920 / 1500, 1e-9);
    KB_ASSERT_NEAR(s.my_rmse_Nm, 1, 1e-9);
    KB_ASSERT_NEAR(s.my_r, 1, 1e-12);
    /* the equal split misses the medial force by 0.1 T at every row */
    double sum = 0;
    for (int i = 0; i < N; i++) {
        double T = 1000 + 500 * sin(M_PI * i / (N - 1.0));
        sum += 0.01 * T * T;
    }
    KB_ASSERT_NEAR(s.rmse_equal_N, sqrt(sum / N), 1e-9);
    kb__val_row row;
    kb__validation_row("kneebend-x", &s, 654.3, &row);
    assert_string_equal(row.rmse[0], "20 N (0.03 BW)");
    assert_string_equal(row.peak[0], "+20 N (+2 %)");
    assert_string_equal(row.share, "61 % / 60 %");
    assert_string_equal(row.total, "1500 N = 2.29 BW at 50 deg");
}

static void test_excluded_rows_and_pooling(void **state)
{
    (void)state;
    static kb_step_state a_rows[N], b_rows[N];
    kb__run a, b;
    make_run(&a, a_rows, 0.6, 20.0);
    make_run(&b, b_rows, 0.6, -20.0);
    a_rows[10].reason = -1;               /* did not converge: not compared */
    a_rows[10].F_tf_medial[2] = -1e6;
    a_rows[20].F_tf_medial_measured_N = NAN; /* no measurement */
    a_rows[20].F_tf_medial[2] = -1e6;
    const kb__run *one[1] = {&a};
    kb__val_stats s;
    kb__validation_stats(one, 1, &s);
    assert_int_equal(s.n, N - 2);
    KB_ASSERT_NEAR(s.rmse_N[0], 20, 1e-9);
    const kb__run *both[2] = {&a, &b};
    kb__validation_stats(both, 2, &s);
    assert_int_equal(s.n, 2 * N - 2);
    KB_ASSERT_NEAR(s.rmse_N[0], 20, 1e-9);   /* +-20 at every row */
    /* r by the two-pass formula over the same rows */
    double x[2 * N], y[2 * N], mx = 0, my = 0;
    int m = 0;
    for (int j = 0; j < 2; j++)
        for (int i = 0; i < N; i++) {
            const kb_step_state *st = &both[j]->steps[i];
            if (st->reason <= 0 || isnan(st->F_tf_medial_measured_N))
                continue;
            x[m] = -st->F_tf_medial[2], y[m] = st->F_tf_medial_measured_N;
            mx += x[m], my += y[m], m++;
        }
    mx /= m, my /= m;
    double sxy = 0, sxx = 0, syy = 0;
    for (int i = 0; i < m; i++)
        sxy += (x[i] - mx) * (y[i] - my), sxx += (x[i] - mx) * (x[i] - mx), syy += (y[i] - my) * (y[i] - my);
    KB_ASSERT_NEAR(s.r[0], sxy / sqrt(sxx * syy), 1e-9);
    assert_true(s.r[0] < 0.999);
    KB_ASSERT_NEAR(s.peak_err_N[0], 20, 1e-9); /* largest predicted 920 vs 900 measured */
    /* nothing usable: undefined, not zero */
    for (int i = 0; i < N; i++)
        b_rows[i].reason = 0;
    const kb__run *none[1] = {&b};
    kb__validation_stats(none, 1, &s);
    assert_int_equal(s.n, 0);
    assert_true(isnan(s.rmse_N[0]) && isnan(s.r[1]) && isnan(s.share_pred_pct) && isnan(s.rmse_equal_N));
    kb__val_row row;
    kb__validation_row("x", &s, 654.3, &row);
    assert_string_equal(row.rmse[0], "n/a");
}

static void test_unmeasured_and_groups(void **state)
{
    (void)state;
    static kb_step_state rows[N];
    kb__run run;
    make_run(&run, rows, 0.5, 0);
    snprintf(run.unmeasured, sizeof run.unmeasured, "Fx_N Fy_N Mx_Nm Mz_Nm");
    assert_true(kb__moment_unmeasured(&run, 0));
    assert_false(kb__moment_unmeasured(&run, 1));
    assert_true(kb__moment_unmeasured(&run, 2));
    snprintf(run.unmeasured, sizeof run.unmeasured, "Mx_Nmm");   /* names match whole */
    assert_false(kb__moment_unmeasured(&run, 0));
    run.measured = 0;                                            /* only measured runs */
    snprintf(run.unmeasured, sizeof run.unmeasured, "Mx_Nm");
    assert_false(kb__moment_unmeasured(&run, 0));

    static kb_step_state r2[N], r3[N];
    kb__run a, b, c;
    make_run(&a, rows, 0.5, 0);
    make_run(&b, r2, 0.5, 0);
    make_run(&c, r3, 0.5, 0);
    c.cycle = (char *)"standup";
    kb_report r;
    memset(&r, 0, sizeof r);
    r.runs[0] = &a, r.runs[1] = &c, r.runs[2] = &b;
    r.n_runs = 3;
    kb__val_groups g;
    kb__validation_groups(&r, &g);
    assert_int_equal(g.n, 2);
    assert_string_equal(g.cycle[0], "kneebend");
    assert_int_equal(g.n_members[0], 2);
    assert_int_equal(g.members[0][1], 2);
    assert_string_equal(g.cycle[1], "standup");
    b.measured = 0;                                               /* synthetic runs stay out */
    kb__validation_groups(&r, &g);
    assert_int_equal(g.n_members[0], 1);
}

/* The relaxed steps (kb_step_state.relaxed): counted among the compared rows
 * only, listed by step number for one run (at most three, then "..."), the
 * count alone when pooled. */
static void test_relaxed_steps(void **state)
{
    (void)state;
    static kb_step_state a_rows[N], b_rows[N];
    kb__run a, b;
    make_run(&a, a_rows, 0.5, 0);
    make_run(&b, b_rows, 0.5, 0);
    for (int i = 0; i < N; i++)
        a_rows[i].step = b_rows[i].step = i;
    const kb__run *one[1] = {&a};
    kb__val_stats s;
    kb__val_row row;
    kb__validation_stats(one, 1, &s);
    kb__validation_row("kneebend-x", &s, 654.3, &row);
    assert_int_equal(s.relaxed, 0);
    assert_string_equal(row.relaxed, "0");
    a_rows[0].relaxed = 1;                  /* step 0: the end of a ramp */
    a_rows[40].relaxed = 1;
    a_rows[60].relaxed = 1, a_rows[60].reason = -1; /* not converged: not compared */
    kb__validation_stats(one, 1, &s);
    kb__validation_row("kneebend-x", &s, 654.3, &row);
    assert_int_equal(s.relaxed, 2);
    assert_string_equal(row.relaxed, "2 (steps 0, 40)");
    a_rows[0].relaxed = 0;
    kb__validation_stats(one, 1, &s);
    kb__validation_row("kneebend-x", &s, 654.3, &row);
    assert_string_equal(row.relaxed, "1 (step 40)");
    for (int i = 70; i < 74; i++)
        a_rows[i].relaxed = 1;
    kb__validation_stats(one, 1, &s);
    kb__validation_row("kneebend-x", &s, 654.3, &row);
    assert_int_equal(s.relaxed, 5);
    assert_string_equal(row.relaxed, "5 (steps 40, 70, 71, ...)");
    b_rows[99].relaxed = 1;
    const kb__run *both[2] = {&a, &b};
    kb__validation_stats(both, 2, &s);
    kb__validation_row("pooled (2)", &s, 654.3, &row);
    assert_int_equal(s.relaxed, 6);
    assert_string_equal(row.relaxed, "6");
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_offset),
        cmocka_unit_test(test_excluded_rows_and_pooling),
        cmocka_unit_test(test_unmeasured_and_groups),
        cmocka_unit_test(test_relaxed_steps),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
