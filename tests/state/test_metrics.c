/* test_metrics.c - the cycle metrics (state/kb_metrics.h) on crafted series,
 * each expected value derived by hand from the series' formula. */
#include "kb_test.h"

#include <stdlib.h>

#include "kb_metrics.h"
#include "kb_util.h"

#define V(m, id) ((m).value[KB_METRIC_##id])
#define F(m, id) ((m).flexion_deg[KB_METRIC_##id])

/* A knee bend of 2N+1 rows: flexion 0 -> 100 deg (row N) -> 0, with
 * quantities chosen so that every metric has a different answer over the
 * whole cycle and over the downward half. */
enum { N = 20, ROWS = 2 * N + 1 };

static double flexion_of(int i) { return i <= N ? 5.0 * i : 5.0 * (2 * N - i); }

static void make_rows(kb_step_state *rows)
{
    memset(rows, 0, ROWS * sizeof *rows);
    for (int i = 0; i < ROWS; i++) {
        kb_step_state *s = &rows[i];
        double f = flexion_of(i), up = i > N ? 1.0 : 0.0;
        s->step = i;
        s->reason = KB_STEP_CONVERGED;
        s->flexion_deg = f;
        /* PF force with its maximum on the way back up (row 30, 50 deg):
         * |F_pf| = 3000 + 5 f on the way down (3500 at most), 3000 on the way
         * up, 4000 at row 30 */
        s->F_pf[1] = 3000.0 + 5.0 * f * (1 - up);
        s->F_pf[2] = i == 30 ? -4000.0 : 0.0;
        if (i == 30)
            s->F_pf[1] = 0.0;
        /* compartment forces with shear: medial (300, 0, -(1000 - 5f)),
         * lateral (0, -400, -(500 + 5f)); total peaks at row 10 (see below) */
        s->F_tf_medial[0] = 300.0;
        s->F_tf_medial[2] = -(1000.0 - 5.0 * f);
        s->F_tf_lateral[1] = -400.0;
        s->F_tf_lateral[2] = -(500.0 + 5.0 * f);
        for (int k = 0; k < 3; k++)
            s->F_tf[k] = s->F_tf_medial[k] + s->F_tf_lateral[k];
        if (i == 10)
            s->F_tf[2] -= 100.0; /* the peak total TF force: row 10 */
        s->ap_flexion_axis_mm = 0.15 * f - (i == 35 ? 20.0 : 0.0);
        s->rollback_lowest_medial_mm = 0.02 * f;
        s->rollback_lowest_lateral_mm = 0.03 * f + (i == 33 ? 5.0 : 0.0);
        s->tibial_rotation_deg = i == 7 ? -9.0 : 0.05 * f; /* largest |.|: -9 at 35 deg */
        /* patella: the largest magnitudes on the way back up (rows > N) must
         * not count; on the way down the peaks are at row N (or row 3) */
        s->patella_flexion_deg = up ? -200.0 : -8.0 - 0.6 * f;
        s->patella_spin_deg = up ? 50.0 : 1.0 + 0.04 * f;
        s->patella_tilt_deg = up ? -50.0 : (i == 3 ? -12.0 : 11.0 - 0.08 * f);
        s->patella_shift_mm = up ? 9.0 : 2.5 - 0.02 * f;
        s->patella_flexion_change_deg = s->patella_flexion_deg + 8.0;
        s->patella_spin_change_deg = s->patella_spin_deg - 1.0;
        s->patella_tilt_change_deg = s->patella_tilt_deg - 11.0;
        s->patella_shift_change_mm = s->patella_shift_mm - 2.5;
        s->M[0] = s->Mref[0] = sin(0.1 * i);
        s->M[1] = 2.0 * i;
        s->Mref[1] = i;
        s->M[2] = 1.0;
        s->Mref[2] = 0.5 * i;
    }
}

static void test_peaks_and_halves(void **state)
{
    (void)state;
    kb_step_state rows[ROWS];
    make_rows(rows);
    kb_metrics m;
    kb_metrics_compute(rows, ROWS, 1, &m);
    assert_int_equal(m.n_used, ROWS);
    assert_int_equal(m.i_max_flexion, N);
    /* whole cycle: the PF peak of the way up (4000 N at row 30, 50 deg) */
    KB_ASSERT_NEAR(V(m, PEAK_PF_N), 4000.0, 1e-9);
    KB_ASSERT_NEAR(F(m, PEAK_PF_N), 50.0, 1e-12);
    assert_int_equal(m.row[KB_METRIC_PEAK_PF_N], 30);
    /* total TF: |(300, -400, -(1500))| everywhere, plus 100 N at row 10 */
    KB_ASSERT_NEAR(V(m, PEAK_TF_N), sqrt(300.0 * 300 + 400.0 * 400 + 1600.0 * 1600), 1e-9);
    assert_int_equal(m.row[KB_METRIC_PEAK_TF_N], 10);
    /* medial share at row 10 (50 deg) from the norms of the compartment
     * vectors: medial |(300, 0, -750)|, lateral |(0, -400, -750)| */
    double fm = sqrt(300.0 * 300 + 750.0 * 750), fl = sqrt(400.0 * 400 + 750.0 * 750);
    KB_ASSERT_NEAR(V(m, MEDIAL_SHARE_AT_PEAK_TF_PCT), 100.0 * fm / (fm + fl), 1e-9);
    KB_ASSERT_NEAR(F(m, MEDIAL_SHARE_AT_PEAK_TF_PCT), 50.0, 1e-12);
    /* medial = lateral: the first downward row pair where
     * sqrt(300^2 + (1000 - 5f)^2) - sqrt(400^2 + (500 + 5f)^2) changes sign,
     * linear between them */
    double f_cross = NAN;
    for (int i = 1; i <= N && isnan(f_cross); i++) {
        double f0 = flexion_of(i - 1), f1 = flexion_of(i);
        double a = sqrt(90000 + pow(1000 - 5 * f0, 2)) - sqrt(160000 + pow(500 + 5 * f0, 2));
        double b = sqrt(90000 + pow(1000 - 5 * f1, 2)) - sqrt(160000 + pow(500 + 5 * f1, 2));
        if (a > 0 && b <= 0)
            f_cross = f0 + (f1 - f0) * a / (a - b);
    }
    assert_true(isfinite(f_cross));
    KB_ASSERT_NEAR(V(m, ML_EQUAL_FLEXION_DEG), f_cross, 1e-9);
    /* AP of the flexion axis: 0.15 * 100 = 15 mm at row N (row 35 dips, not a max) */
    KB_ASSERT_NEAR(V(m, MAX_AP_FLEXION_AXIS_MM), 15.0, 1e-12);
    KB_ASSERT_NEAR(F(m, MAX_AP_FLEXION_AXIS_MM), 100.0, 1e-12);
    KB_ASSERT_NEAR(V(m, MAX_ROLLBACK_MEDIAL_MM), 2.0, 1e-12);
    /* lateral: 0.03 * 35 + 5 at row 33 (35 deg, on the way up: whole cycle) */
    KB_ASSERT_NEAR(V(m, MAX_ROLLBACK_LATERAL_MM), 0.03 * 35.0 + 5.0, 1e-12);
    /* tibial rotation: signed value of the largest magnitude */
    KB_ASSERT_NEAR(V(m, MAX_TIBIAL_ROTATION_DEG), -9.0, 1e-12);
    KB_ASSERT_NEAR(F(m, MAX_TIBIAL_ROTATION_DEG), 35.0, 1e-12);
    /* patella: downward half only, signed */
    KB_ASSERT_NEAR(V(m, PEAK_PATELLA_FLEXION_DEG), -8.0 - 60.0, 1e-12);
    KB_ASSERT_NEAR(V(m, PEAK_PATELLA_SPIN_DEG), 5.0, 1e-12);
    KB_ASSERT_NEAR(V(m, PEAK_PATELLA_TILT_DEG), -12.0, 1e-12); /* row 3 beats 11 at row 0 */
    KB_ASSERT_NEAR(F(m, PEAK_PATELLA_TILT_DEG), 15.0, 1e-12);
    KB_ASSERT_NEAR(V(m, PEAK_PATELLA_SHIFT_MM), 2.5, 1e-12);  /* row 0 */
    KB_ASSERT_NEAR(V(m, PEAK_PATELLA_FLEXION_CHANGE_DEG), -60.0, 1e-12);
    KB_ASSERT_NEAR(V(m, PEAK_PATELLA_SPIN_CHANGE_DEG), 4.0, 1e-12);
    KB_ASSERT_NEAR(V(m, PEAK_PATELLA_TILT_CHANGE_DEG), -23.0, 1e-12); /* row 3: -12 - 11 */
    KB_ASSERT_NEAR(V(m, PEAK_PATELLA_SHIFT_CHANGE_MM), -2.0, 1e-12);  /* row N */
    KB_ASSERT_NEAR(V(m, MAX_FLEXION_DEG), 100.0, 0.0);
    /* moments: x identical (RMSE 0, r 1); y: sim = 2 ref, ref 0..40;
     * z: constant sim (r undefined) */
    KB_ASSERT_NEAR(V(m, MOMENT_RMSE_X_NM), 0.0, 1e-15);
    KB_ASSERT_NEAR(V(m, MOMENT_R_X), 1.0, 1e-12);
    double ss = 0;
    for (int i = 0; i < ROWS; i++)
        ss += (double)i * i;
    KB_ASSERT_NEAR(V(m, MOMENT_RMSE_Y_NM), sqrt(ss / ROWS), 1e-9);
    KB_ASSERT_NEAR(V(m, MOMENT_NRMSE_Y_PCT), 100.0 * sqrt(ss / ROWS) / 40.0, 1e-9);
    KB_ASSERT_NEAR(V(m, MOMENT_R_Y), 1.0, 1e-12);
    assert_true(isnan(V(m, MOMENT_R_Z)));
}

/* Failed rows do not count, and the downward half ends at the first
 * maximum of the converged rows. */
static void test_failed_rows_and_no_patella(void **state)
{
    (void)state;
    kb_step_state rows[ROWS];
    make_rows(rows);
    rows[N].reason = KB_STEP_DIVERGED;   /* the 100 deg row: max flexion now 95 at row N-1 */
    rows[30].reason = KB_STEP_NOT_SOLVED; /* the PF peak row */
    kb_metrics m;
    kb_metrics_compute(rows, ROWS, 1, &m);
    assert_int_equal(m.n_used, ROWS - 2);
    assert_int_equal(m.i_max_flexion, N - 1); /* first of the two 95 deg rows */
    KB_ASSERT_NEAR(V(m, MAX_FLEXION_DEG), 95.0, 0.0);
    KB_ASSERT_NEAR(V(m, PEAK_PF_N), 3000.0 + 5.0 * 95.0, 1e-9);
    KB_ASSERT_NEAR(V(m, PEAK_PATELLA_FLEXION_DEG), -8.0 - 0.6 * 95.0, 1e-12);
    /* without a patella: PF and patellar metrics undefined, the rest not */
    kb_metrics_compute(rows, ROWS, 0, &m);
    assert_true(isnan(V(m, PEAK_PF_N)) && m.row[KB_METRIC_PEAK_PF_N] == -1);
    for (int id = KB_METRIC_PEAK_PATELLA_FLEXION_DEG; id <= KB_METRIC_PEAK_PATELLA_SHIFT_CHANGE_MM; id++)
        assert_true(isnan(m.value[id]));
    assert_true(isfinite(V(m, PEAK_TF_N)));
    /* nothing converged: every metric NaN */
    for (int i = 0; i < ROWS; i++)
        rows[i].reason = KB_STEP_MAX_ITERATIONS;
    kb_metrics_compute(rows, ROWS, 1, &m);
    assert_int_equal(m.n_used, 0);
    for (int id = 0; id < KB_METRIC_COUNT; id++)
        assert_true(isnan(m.value[id]));
    kb_metrics_compute(NULL, 0, 1, &m);
    assert_int_equal(m.i_max_flexion, -1);
}

/* Swapping the compartments changes the medial share to its complement:
 * the metric reads the medial compartment as medial. */
static void test_medial_is_medial(void **state)
{
    (void)state;
    kb_step_state s;
    memset(&s, 0, sizeof s);
    s.reason = KB_STEP_CONVERGED;
    s.F_tf_medial[2] = -900.0;
    s.F_tf_lateral[2] = -300.0;
    s.F_tf[2] = -1200.0;
    kb_metrics m;
    kb_metrics_compute(&s, 1, 0, &m);
    KB_ASSERT_NEAR(V(m, MEDIAL_SHARE_AT_PEAK_TF_PCT), 75.0, 1e-12);
    assert_true(isnan(V(m, ML_EQUAL_FLEXION_DEG))); /* one row: no crossing */
    assert_true(isnan(V(m, MOMENT_RMSE_X_NM)));     /* fewer than 2 rows */
}

static void test_moment_stats(void **state)
{
    (void)state;
    double sim[5], ref[5], rmse, nrmse, r;
    for (int i = 0; i < 5; i++) {
        ref[i] = 2.0 * i - 3.0; /* range 8 */
        sim[i] = ref[i] + 0.5;
    }
    kb_metrics_moment_stats(sim, ref, 5, 1, &rmse, &nrmse, &r);
    KB_ASSERT_NEAR(rmse, 0.5, 1e-12);
    KB_ASSERT_NEAR(nrmse, 100.0 * 0.5 / 8.0, 1e-10);
    KB_ASSERT_NEAR(r, 1.0, 1e-12);
    for (int i = 0; i < 5; i++)
        sim[i] = -ref[i];
    kb_metrics_moment_stats(sim, ref, 5, 1, &rmse, &nrmse, &r);
    KB_ASSERT_NEAR(r, -1.0, 1e-12);
    /* by hand: sim (1, 2, 4), ref (1, 3, 2): differences 0, -1, 2, so RMSE = sqrt(5/3);
     * cov = 15/3 - (7/3) 2 = 1/3, var sim = 21/3 - 49/9 = 14/9, var ref = 14/3 - 4 = 2/3 */
    double a[3] = {1, 2, 4}, b[3] = {1, 3, 2};
    kb_metrics_moment_stats(a, b, 3, 1, &rmse, &nrmse, &r);
    KB_ASSERT_NEAR(rmse, sqrt(5.0 / 3.0), 1e-12);
    KB_ASSERT_NEAR(nrmse, 100.0 * sqrt(5.0 / 3.0) / 2.0, 1e-10);
    KB_ASSERT_NEAR(r, (1.0 / 3.0) / sqrt(14.0 / 9.0 * 2.0 / 3.0), 1e-12);
    kb_metrics_moment_stats(a, b, 1, 1, &rmse, &nrmse, &r);
    assert_true(isnan(rmse) && isnan(nrmse) && isnan(r));
    double k3[3] = {2, 2, 2};
    kb_metrics_moment_stats(a, k3, 3, 1, &rmse, &nrmse, &r);
    assert_true(isfinite(rmse) && isnan(nrmse) && isnan(r));
}

static const char *g_model_md; /* docs/model.md (argv[1]) */

/* The table: every metric defined, names unique, the unit in the name, and
 * docs/model.md's "Cycle metrics" table row for row the same. */
static void test_table(void **state)
{
    (void)state;
    char *doc = NULL;
    kb_error err = {0};
    assert_non_null(g_model_md);
    KB_ASSERT_OK(kb_read_file(g_model_md, &doc, NULL, &err), &err);
    static const struct {
        const char *unit, *suffix;
    } units[] = {{"N", "_N"}, {"mm", "_mm"}, {"deg", "_deg"}, {"%", "_pct"}, {"Nm", "_Nm"},
                 {"1", ""}};
    for (int id = 0; id < KB_METRIC_COUNT; id++) {
        const kb_metric_def *d = kb_metric_def_of(id);
        assert_non_null(d);
        assert_non_null(d->name);
        assert_true(d->formula && d->formula[0]);
        assert_true(!strcmp(d->half, "whole") || !strcmp(d->half, "downward"));
        assert_int_equal(kb_metric_find(d->name), id);
        int ok = 0;
        for (size_t u = 0; u < sizeof units / sizeof units[0]; u++) {
            size_t ln = strlen(d->name), ls = strlen(units[u].suffix);
            if (!strcmp(d->unit, units[u].unit) && ln > ls && !strcmp(d->name + ln - ls, units[u].suffix))
                ok = 1;
        }
        if (!ok)
            fail_msg("metric %s: unit '%s' is not in its name", d->name, d->unit);
        char row[512];
        snprintf(row, sizeof row, "| `%s` | %s | %s | %s | %s |\n", d->name, d->unit, d->half,
                 d->reduction, d->formula);
        if (!strstr(doc, row))
            fail_msg("%s: no row '%s' in the Cycle metrics table", g_model_md, row);
    }
    kb_free(doc);
    assert_null(kb_metric_def_of(KB_METRIC_COUNT));
    assert_int_equal(kb_metric_find("no_such_metric"), -1);
}

int main(int argc, char **argv)
{
    g_model_md = argc > 1 ? argv[1] : NULL;
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_peaks_and_halves),
        cmocka_unit_test(test_failed_rows_and_no_patella),
        cmocka_unit_test(test_medial_is_medial),
        cmocka_unit_test(test_moment_stats),
        cmocka_unit_test(test_table),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
