/* test_loads.c - load cycles: the synthetic stand-in against its recipe, the
 * shipped CSV files, the CSV/AKF/xlsx readers (units, body-weight scaling,
 * mirroring) and every bad-input message. Fixtures: tests/data/loads/ (text)
 * and workbooks built here with libxlsxwriter. */
#define _XOPEN_SOURCE 700
#include "kb_test.h"

#include <stdlib.h>
#include <unistd.h>

#include <xlsxwriter.h>

#include "kb_error.h"
#include "kb_loads.h"
#include "kb_util.h"

#define BW 981.0
#define DATA KB_SOURCE_DIR "/tests/data/loads/"

static const char *const names[KB_CYCLE_COUNT] = {
    "kneebend", "sitdown", "standup", "walking", "stairsup", "stairsdown",
};

static double resultant(const kb_load_cycle *c, size_t i)
{
    const double *F = c->force_N + 3 * i;
    return sqrt(F[0] * F[0] + F[1] * F[1] + F[2] * F[2]);
}

static size_t peak_index(const kb_load_cycle *c)
{
    size_t ip = 0;
    for (size_t i = 1; i < c->n; i++)
        if (resultant(c, i) > resultant(c, ip))
            ip = i;
    return ip;
}

static double max_flexion(const kb_load_cycle *c)
{
    double m = -1e9;
    for (size_t i = 0; i < c->n; i++)
        m = fmax(m, c->flexion_deg[i]);
    return m;
}

static void make_tmpdir(char *dir, size_t size)
{
    snprintf(dir, size, "/tmp/kb_test_loads_XXXXXX");
    assert_non_null(mkdtemp(dir));
}

/* ------------------------------------------------------------ synthetic */

static void test_synth_reproducible(void **state)
{
    (void)state;
    long live = kb_alloc_live();
    kb_error err = {0};
    for (int k = 0; k < KB_CYCLE_COUNT; k++) {
        kb_load_cycle a, b;
        KB_ASSERT_OK(kb_load_cycle_synth((kb_cycle_kind)k, 601, &a, &err), &err);
        KB_ASSERT_OK(kb_load_cycle_synth((kb_cycle_kind)k, 601, &b, &err), &err);
        assert_int_equal(a.n, 601);
        assert_int_equal(a.synthetic, 1);
        assert_string_equal(a.name, names[k]);
        assert_string_equal(a.source, "built-in synthetic");
        KB_ASSERT_NEAR(a.body_weight_N, BW, 0);
        assert_true(strlen(a.provenance) > 20);
        assert_memory_equal(a.force_N, b.force_N, 3 * a.n * sizeof(double));
        assert_memory_equal(a.moment_Nm, b.moment_Nm, 3 * a.n * sizeof(double));
        assert_memory_equal(a.flexion_deg, b.flexion_deg, a.n * sizeof(double));
        assert_true(a.source_hash == b.source_hash);
        KB_ASSERT_NEAR(a.cycle_pct[0], 0, 0);
        KB_ASSERT_NEAR(a.cycle_pct[600], 100, 1e-12);
        kb_load_cycle_free(&a);
        kb_load_cycle_free(&b);
    }
    kb_load_cycle c;
    KB_ASSERT_STATUS(kb_load_cycle_synth(KB_CYCLE_KNEEBEND, 1, &c, &err), KB_EINPUT, &err);
    KB_ASSERT_CONTAINS(err.message, "at least 2");
    assert_int_equal(kb_alloc_live(), live);
}

/* Checks shared by all cycles: compression, shear share, moment ranges. */
static void check_common(const kb_load_cycle *c)
{
    for (size_t i = 0; i < c->n; i++) {
        const double *F = c->force_N + 3 * i, *M = c->moment_Nm + 3 * i;
        assert_true(F[2] < 0); /* compression on the tray is negative Fz */
        KB_ASSERT_RANGE(fabs(F[0] / F[2]), 0.03 - 1e-9, 0.08);
        KB_ASSERT_RANGE(fabs(F[1] / F[2]), 0.03 - 1e-9, 0.08);
        /* Kutzner 2010: frontal -2.91..+1.61 %BW m, sagittal -0.44..+3.16 %BW m. */
        KB_ASSERT_RANGE(M[1] / (BW / 100.0), -2.91, 1.61);
        KB_ASSERT_RANGE(M[0] / (BW / 100.0), -0.44, 3.16);
        KB_ASSERT_RANGE(fabs(M[2]), 0, 5.0);
        KB_ASSERT_RANGE(c->flexion_deg[i], -10, 160);
    }
}

static void test_synth_kneebend(void **state)
{
    (void)state;
    kb_error err = {0};
    kb_load_cycle c;
    KB_ASSERT_OK(kb_load_cycle_synth(KB_CYCLE_KNEEBEND, 601, &c, &err), &err);
    check_common(&c);
    size_t ip = peak_index(&c);
    KB_ASSERT_NEAR(resultant(&c, ip), 3400, 1.0);
    KB_ASSERT_NEAR(c.flexion_deg[ip], 98, 0.01);
    KB_ASSERT_NEAR(resultant(&c, 0), 1.07 * BW, 0.01);
    KB_ASSERT_NEAR(resultant(&c, 600), 1.07 * BW, 0.01);
    KB_ASSERT_NEAR(max_flexion(&c), 98, 1e-9);
    for (size_t i = 0; i <= 600; i++)
        KB_ASSERT_NEAR(c.flexion_deg[i], c.flexion_deg[600 - i], 1e-9); /* symmetric */
    /* My changes sign once on the way down, near 75 deg: medial dominant
     * (My < 0) below, lateral (My > 0) above. */
    int changes = 0;
    for (size_t i = 1; i <= 300; i++) {
        double m0 = c.moment_Nm[3 * (i - 1) + 1], m1 = c.moment_Nm[3 * i + 1];
        if ((m0 < 0) != (m1 < 0)) {
            changes++;
            KB_ASSERT_RANGE(c.flexion_deg[i], 73, 77);
        }
        if (c.flexion_deg[i] < 70)
            assert_true(m1 < 0);
        if (c.flexion_deg[i] > 80)
            assert_true(m1 > 0);
    }
    assert_int_equal(changes, 1);
    /* Medial share at the peak: My = d Fz (2 s - 1), d = 22 mm. */
    double s = 0.5 * (c.moment_Nm[3 * ip + 1] / (0.022 * c.force_N[3 * ip + 2]) + 1.0);
    KB_ASSERT_NEAR(s, 0.40, 0.005);
    /* F^B is the negative of the force on the tray. */
    double FB[3];
    kb_load_cycle_tibial_load(&c, ip, FB);
    for (int k = 0; k < 3; k++)
        KB_ASSERT_NEAR(FB[k], -c.force_N[3 * ip + k], 0);
    assert_true(FB[2] > 0);
    kb_load_cycle_free(&c);
}

static void test_synth_other_cycles(void **state)
{
    (void)state;
    kb_error err = {0};
    kb_load_cycle c;

    KB_ASSERT_OK(kb_load_cycle_synth(KB_CYCLE_SITDOWN, 601, &c, &err), &err);
    check_common(&c);
    size_t ip = peak_index(&c);
    KB_ASSERT_NEAR(resultant(&c, ip), 3370, 5);
    KB_ASSERT_NEAR(c.flexion_deg[ip], 85, 1.5);
    KB_ASSERT_NEAR(resultant(&c, 0), 1.07 * BW, 0.01);
    KB_ASSERT_NEAR(resultant(&c, 600), 0.2 * BW, 0.01);
    KB_ASSERT_NEAR(max_flexion(&c), 95, 1e-9);
    kb_load_cycle_free(&c);

    KB_ASSERT_OK(kb_load_cycle_synth(KB_CYCLE_STANDUP, 601, &c, &err), &err);
    check_common(&c);
    ip = peak_index(&c);
    KB_ASSERT_NEAR(resultant(&c, ip), 3600, 5);
    KB_ASSERT_RANGE(c.flexion_deg[ip], 86, 90);
    KB_ASSERT_NEAR(resultant(&c, 0), 0.2 * BW, 0.01);
    KB_ASSERT_NEAR(c.flexion_deg[0], 95, 1e-9);
    KB_ASSERT_NEAR(resultant(&c, 600), 1.07 * BW, 0.01);
    KB_ASSERT_NEAR(c.flexion_deg[600], 0, 1e-9);
    kb_load_cycle_free(&c);

    /* No-patella cycles: peaks within the published averages (Kutzner 2010). */
    static const struct {
        kb_cycle_kind kind;
        double published_pctBW, flexion_max;
    } np[] = {
        {KB_CYCLE_WALKING, 261, 65},
        {KB_CYCLE_STAIRSUP, 316, 95},
        {KB_CYCLE_STAIRSDOWN, 346, 90},
    };
    for (size_t k = 0; k < sizeof np / sizeof np[0]; k++) {
        KB_ASSERT_OK(kb_load_cycle_synth(np[k].kind, 601, &c, &err), &err);
        check_common(&c);
        double peak_pct = 100.0 * resultant(&c, peak_index(&c)) / BW;
        KB_ASSERT_RANGE(peak_pct, 0.95 * np[k].published_pctBW, np[k].published_pctBW);
        KB_ASSERT_NEAR(max_flexion(&c), np[k].flexion_max, 1e-9);
        KB_ASSERT_NEAR(resultant(&c, 0), resultant(&c, 600), 1.0); /* periodic */
        kb_load_cycle_free(&c);
    }
}

/* ------------------------------------------------------------ CSV */

static void test_shipped_csv_identical(void **state)
{
    (void)state;
    long live = kb_alloc_live();
    kb_error err = {0};
    char dir[64];
    make_tmpdir(dir, sizeof dir);
    for (int k = 0; k < KB_CYCLE_COUNT; k++) {
        char fresh[256], shipped[1024];
        snprintf(fresh, sizeof fresh, "%s/%s.csv", dir, names[k]);
        snprintf(shipped, sizeof shipped, "%s/data/loads/%s.csv", KB_SOURCE_DIR, names[k]);
        kb_load_cycle c;
        KB_ASSERT_OK(kb_load_cycle_synth((kb_cycle_kind)k, 601, &c, &err), &err);
        KB_ASSERT_OK(kb_load_cycle_write_csv(&c, fresh, &err), &err);
        kb_load_cycle_free(&c);
        char *a = NULL, *b = NULL;
        size_t na = 0, nb = 0;
        KB_ASSERT_OK(kb_read_file(fresh, &a, &na, &err), &err);
        KB_ASSERT_OK(kb_read_file(shipped, &b, &nb, &err), &err);
        int same = na == nb && memcmp(a, b, na) == 0;
        if (!same) {
            kb_free(a);
            kb_free(b);
            print_error("%s differs from the generator's output %s: run "
                        "'build/kneebench loads synth --out data/loads --force'\n", shipped, fresh);
            fail();
        }
        KB_ASSERT_CONTAINS(b, KB_SYNTHETIC_NOTICE);
        KB_ASSERT_CONTAINS(b, "not a validation");
        kb_free(a);
        kb_free(b);
    }
    KB_ASSERT_OK(kb_remove_tree(dir, &err), &err);
    assert_int_equal(kb_alloc_live(), live);
}

/* The shipped CSV files against values worked out from the recipe (docs/loads.md)
 * by hand, not by the generator: a check that the generator and the files
 * both follow the recipe. Tolerances: the files print forces to 1e-3 N and
 * moments to 1e-4 Nm.
 *   knee bend, sample 300 (u = 0.5): flexion 98 deg, R = 3400 N;
 *     b = 0.03 + 0.04 * 0.98 = 0.0692, |Fz| = 3400 / sqrt(1 + 0.04^2 + 0.0692^2)
 *     = 3389.1911 N, Fx = -0.04 |Fz| = -135.5676, Fy = -0.0692 |Fz| = -234.5320;
 *     s = 0.5 + (75 - 98) 0.1 / 23 = 0.4: My = 0.022 Fz (2 s - 1) = 14.9124 Nm;
 *     Mx = (1 - 0.05 * 98) 1e-3 Fz = 13.2178 Nm; Mz = 3.4 (0.25 + 0.735) = 3.3490 Nm.
 *   knee bend, sample 150 (u = 0.25): flexion 98 sin^2(pi/4) = 49 deg,
 *     R = 1049.67 + 2350.33 * 0.5^1.5 = 1880.6371 N, b = 0.0496,
 *     |Fz| = 1876.8309 N, s = 0.5 + 26 * 0.1 / 23 = 0.61304: My = -9.3352 Nm.
 *   walking, sample 96 (u = 0.16, the 2550 N knot): flexion
 *     18 - 16 (1 - cos(pi 0.04)) / 2 = 17.9369 deg, |Fz| = 2546.2065 N,
 *     s = 0.66 (clamped): My = 0.022 Fz 0.32 = -17.9253 Nm. */
static void test_shipped_csv_recipe(void **state)
{
    (void)state;
    static const struct {
        const char *file;
        size_t i;
        double flexion, F[3], M[3];
    } rows[] = {
        {"kneebend", 300, 98.0, {-135.5676, -234.5320, -3389.1911}, {13.21785, 14.91244, 3.34900}},
        {"kneebend", 150, 49.0, {-75.0732, -93.0908, -1876.8309}, {2.72140, -9.33519, 1.16129}},
        {"kneebend", 0, 0.0, {-41.9344, -31.4508, -1048.3604}, {-1.04836, -7.38046, 0.26242}},
        {"walking", 96, 17.93692, {-101.84826, -94.65463, -2546.20648}, {-0.26265, -17.92529, 0.98054}},
    };
    kb_error err = {0};
    for (size_t k = 0; k < sizeof rows / sizeof rows[0]; k++) {
        char path[1024];
        snprintf(path, sizeof path, "%s/data/loads/%s.csv", KB_SOURCE_DIR, rows[k].file);
        kb_load_cycle c;
        KB_ASSERT_OK(kb_load_cycle_read(path, NULL, &c, &err), &err);
        assert_int_equal(c.n, 601);
        size_t i = rows[k].i;
        KB_ASSERT_NEAR(c.flexion_deg[i], rows[k].flexion, 1e-4);
        for (int j = 0; j < 3; j++) {
            KB_ASSERT_NEAR(c.force_N[3 * i + j], rows[k].F[j], 1e-3);
            KB_ASSERT_NEAR(c.moment_Nm[3 * i + j], rows[k].M[j], 1e-4);
        }
        kb_load_cycle_free(&c);
    }
}

static void test_csv_round_trip(void **state)
{
    (void)state;
    long live = kb_alloc_live();
    kb_error err = {0};
    char dir[64], path[128];
    make_tmpdir(dir, sizeof dir);
    snprintf(path, sizeof path, "%s/kneebend.csv", dir);
    kb_load_cycle a, b;
    KB_ASSERT_OK(kb_load_cycle_synth(KB_CYCLE_KNEEBEND, 601, &a, &err), &err);
    KB_ASSERT_OK(kb_load_cycle_write_csv(&a, path, &err), &err);
    KB_ASSERT_OK(kb_load_cycle_read(path, NULL, &b, &err), &err);
    assert_int_equal(b.n, a.n);
    assert_int_equal(b.synthetic, 1);
    assert_string_equal(b.name, "kneebend");
    assert_string_equal(b.provenance, a.provenance);
    KB_ASSERT_NEAR(b.body_weight_N, BW, 0);
    for (size_t i = 0; i < a.n; i++) {
        KB_ASSERT_NEAR(b.time_s[i], a.time_s[i], 5e-6);
        KB_ASSERT_NEAR(b.flexion_deg[i], a.flexion_deg[i], 5e-5);
        for (int k = 0; k < 3; k++) {
            KB_ASSERT_NEAR(b.force_N[3 * i + k], a.force_N[3 * i + k], 5e-4);
            KB_ASSERT_NEAR(b.moment_Nm[3 * i + k], a.moment_Nm[3 * i + k], 5e-5);
        }
    }
    /* Written again, the file is byte-identical (a fixed point). */
    char path2[160];
    snprintf(path2, sizeof path2, "%s/again.csv", dir);
    snprintf(b.source, sizeof b.source, "%s", a.source);
    KB_ASSERT_OK(kb_load_cycle_write_csv(&b, path2, &err), &err);
    char *t1, *t2;
    KB_ASSERT_OK(kb_read_file(path, &t1, NULL, &err), &err);
    KB_ASSERT_OK(kb_read_file(path2, &t2, NULL, &err), &err);
    assert_string_equal(t1, t2);
    kb_free(t1);
    kb_free(t2);
    kb_load_cycle_free(&a);
    kb_load_cycle_free(&b);
    KB_ASSERT_OK(kb_remove_tree(dir, &err), &err);
    assert_int_equal(kb_alloc_live(), live);
}

/* A left knee in %BW: every number checked by hand (row 3 of the file:
 * Fx 13, Fy -5, Fz -230 %BW; Mx 0.5, My 1.3, Mz -0.2 %BW m). */
static void test_csv_left_pctbw(void **state)
{
    (void)state;
    long live = kb_alloc_live();
    kb_error err = {0};
    kb_load_cycle c;
    kb_load_options opt = {.body_weight_N = 700};
    KB_ASSERT_OK(kb_load_cycle_read(DATA "handmade_left_pctbw.csv", &opt, &c, &err), &err);
    assert_int_equal(c.n, 11);
    assert_int_equal(c.synthetic, 0);
    assert_string_equal(c.name, "handmade_left_pctbw");
    KB_ASSERT_NEAR(c.body_weight_N, 700, 0);
    const double *F = c.force_N + 9, *M = c.moment_Nm + 9;
    KB_ASSERT_NEAR(F[0], -91.0, 1e-9);   /* 13 %BW * 7 N, mirrored */
    KB_ASSERT_NEAR(F[1], -35.0, 1e-9);   /* -5 %BW * 7 N */
    KB_ASSERT_NEAR(F[2], -1610.0, 1e-9); /* -230 %BW * 7 N */
    KB_ASSERT_NEAR(M[0], 3.5, 1e-9);     /* 0.5 %BW m * 7 N m */
    KB_ASSERT_NEAR(M[1], -9.1, 1e-9);    /* 1.3 * 7, mirrored */
    KB_ASSERT_NEAR(M[2], 1.4, 1e-9);     /* -0.2 * 7, mirrored */
    KB_ASSERT_NEAR(c.time_s[3], 0.3, 1e-12);
    KB_ASSERT_NEAR(c.cycle_pct[3], 30, 1e-9);
    KB_ASSERT_NEAR(c.flexion_deg[3], 30, 0);
    KB_ASSERT_CONTAINS(c.provenance, "mirrored");
    double FB[3];
    kb_load_cycle_tibial_load(&c, 3, FB);
    KB_ASSERT_NEAR(FB[0], 91.0, 1e-9);
    KB_ASSERT_NEAR(FB[2], 1610.0, 1e-9);
    kb_load_cycle_free(&c);

    /* Default body weight 981 N; the caller's side overrides the file's. */
    kb_load_options right = {.side = "right"};
    KB_ASSERT_OK(kb_load_cycle_read(DATA "handmade_left_pctbw.csv", &right, &c, &err), &err);
    KB_ASSERT_NEAR(c.body_weight_N, BW, 0);
    KB_ASSERT_NEAR(c.force_N[9], 13 * 9.81, 1e-9);
    KB_ASSERT_NEAR(c.force_N[11], -230 * 9.81, 1e-9);
    KB_ASSERT_NEAR(c.moment_Nm[10], 1.3 * 9.81, 1e-9);
    kb_load_cycle_free(&c);
    assert_int_equal(kb_alloc_live(), live);
}

/* A right knee in N at 750 N body weight, time as cycle %: scaled to 981 N. */
static void test_csv_newton_scaling(void **state)
{
    (void)state;
    kb_error err = {0};
    kb_load_cycle c;
    KB_ASSERT_OK(kb_load_cycle_read(DATA "handmade_right_newton.csv", NULL, &c, &err), &err);
    double r = 981.0 / 750.0;
    assert_int_equal(c.n, 11);
    for (size_t i = 0; i < c.n; i++) {
        KB_ASSERT_NEAR(c.force_N[3 * i + 0], 30 * r, 1e-9); /* not mirrored */
        KB_ASSERT_NEAR(c.force_N[3 * i + 2], -1962.0, 1e-9);
        KB_ASSERT_NEAR(c.moment_Nm[3 * i + 1], -15 * r, 1e-9);
        KB_ASSERT_NEAR(c.moment_Nm[3 * i + 2], 1 * r, 1e-9);
    }
    KB_ASSERT_NEAR(c.time_s[10], 1.0, 1e-12); /* cycle_pct / 100 */
    KB_ASSERT_NEAR(c.cycle_pct[5], 50, 1e-9);
    KB_ASSERT_NEAR(c.flexion_deg[10], 50, 0);
    KB_ASSERT_CONTAINS(c.provenance, "scaled from body weight 750 N to 981 N");
    kb_load_cycle_free(&c);
}

/* Forces in kN and moments in N mm, each row different: the factors 1000
 * and 1/1000 and the body-weight ratio 981/750 are applied once each (a kN
 * column read as N would give forces 1000 times too small). */
static void test_csv_kilonewton(void **state)
{
    (void)state;
    kb_error err = {0};
    kb_load_cycle c;
    KB_ASSERT_OK(kb_load_cycle_read(DATA "handmade_right_kN_Nmm.csv", NULL, &c, &err), &err);
    double r = 981.0 / 750.0;
    assert_int_equal(c.n, 11);
    for (size_t i = 0; i < c.n; i++) {
        KB_ASSERT_NEAR(c.force_N[3 * i + 0], 30.0 * r, 1e-9);
        KB_ASSERT_NEAR(c.force_N[3 * i + 1], -20.0 * r, 1e-9);
        KB_ASSERT_NEAR(c.force_N[3 * i + 2], -(1000.0 + 100.0 * (double)i) * r, 1e-9);
        KB_ASSERT_NEAR(c.moment_Nm[3 * i + 0], (2.0 + 0.1 * (double)i) * r, 1e-9);
        KB_ASSERT_NEAR(c.moment_Nm[3 * i + 1], -15.0 * r, 1e-9);
        KB_ASSERT_NEAR(c.moment_Nm[3 * i + 2], 1.0 * r, 1e-9);
    }
    kb_load_cycle_free(&c);
}

/* A spreadsheet's CSV (UTF-8 BOM, CR LF, quoted names) reads as the plain
 * file it was made from. */
static void test_csv_bom_crlf(void **state)
{
    (void)state;
    kb_error err = {0};
    kb_load_cycle c;
    KB_ASSERT_OK(kb_load_cycle_read(DATA "bom_crlf_quoted.csv", NULL, &c, &err), &err);
    assert_int_equal(c.n, 12);
    for (size_t i = 0; i < c.n; i++) {
        KB_ASSERT_NEAR(c.time_s[i], 0.1 * (double)i, 1e-12);
        KB_ASSERT_NEAR(c.flexion_deg[i], 10.0 * (double)i, 0);
        KB_ASSERT_NEAR(c.force_N[3 * i + 1], -20.0, 1e-12);
        KB_ASSERT_NEAR(c.force_N[3 * i + 2], -1500.0, 1e-12);
        KB_ASSERT_NEAR(c.moment_Nm[3 * i + 2], 1.0, 1e-12);
    }
    kb_load_cycle_free(&c);
}

/* ------------------------------------------------------------ AKF */

static void test_akf(void **state)
{
    (void)state;
    long live = kb_alloc_live();
    kb_error err = {0};
    kb_load_cycle c;
    kb_load_options opt = {.flexion_path = DATA "akf_flexion.csv"};
    KB_ASSERT_OK(kb_load_cycle_read(DATA "K5L_kneebend_trial.akf", &opt, &c, &err), &err);
    double r = 981.0 / 750.5; /* "BodyWeight [N]: 750,5" */
    assert_int_equal(c.n, 11);
    const double *F = c.force_N + 9, *M = c.moment_Nm + 9;
    KB_ASSERT_NEAR(c.time_s[3], 0.3, 1e-12);
    KB_ASSERT_NEAR(F[0], -10 * r, 1e-9); /* K5L: left, mirrored */
    KB_ASSERT_NEAR(F[1], -20 * r, 1e-9);
    KB_ASSERT_NEAR(F[2], -1300 * r, 1e-9);
    KB_ASSERT_NEAR(M[0], 1 * r, 1e-9);
    KB_ASSERT_NEAR(M[1], -2 * r, 1e-9);
    KB_ASSERT_NEAR(M[2], -0.5 * r, 1e-9);
    /* Flexion 0 -> 90 -> 0 deg at t = 0, 0.5, 1 s, interpolated. */
    KB_ASSERT_NEAR(c.flexion_deg[3], 54, 1e-9);
    KB_ASSERT_NEAR(c.flexion_deg[5], 90, 1e-9);
    KB_ASSERT_NEAR(c.flexion_deg[7], 54, 1e-9);
    KB_ASSERT_CONTAINS(c.provenance, "750.5");
    KB_ASSERT_CONTAINS(c.provenance, "mirrored");
    kb_load_cycle_free(&c);

    /* Without a flexion file: says which file, the name row's line and column. */
    KB_ASSERT_STATUS(kb_load_cycle_read(DATA "K5L_kneebend_trial.akf", NULL, &c, &err), KB_EINPUT,
                     &err);
    KB_ASSERT_CONTAINS(err.message, "K5L_kneebend_trial.akf:26");
    KB_ASSERT_CONTAINS(err.message, "column 'Flexion'");
    KB_ASSERT_CONTAINS(err.message, "--flexion");
    assert_int_equal(kb_alloc_live(), live);
}

/* ------------------------------------------------------------ xlsx */

static void write_sheet(lxw_workbook *wb, const char *name, const char *title,
                        const char *const *headers, int n_headers, int n_rows, int pct, int text_row)
{
    lxw_worksheet *ws = workbook_add_worksheet(wb, name);
    assert_non_null(ws);
    int r0 = 0;
    if (title)
        worksheet_write_string(ws, r0++, 0, title, NULL);
    for (int j = 0; j < n_headers; j++)
        worksheet_write_string(ws, r0, (lxw_col_t)j, headers[j], NULL);
    for (int i = 0; i < n_rows; i++) {
        double v[9] = {0.1 * i, 8.0 * i, 0, 0, 0, 0, 0, 0, 0};
        if (pct) {
            double row[9] = {0.1 * i, 8.0 * i, 5 + i, -3, -150 - 10 * i, 150 + 10 * i, 0.2, 0.8, -0.1};
            memcpy(v, row, sizeof v);
        } else {
            double row[9] = {0.1 * i, 8.0 * i, 40, -25, -2000 - 50 * i, 2000 + 50 * i, 3, 12, -2};
            memcpy(v, row, sizeof v);
        }
        for (int j = 0; j < n_headers; j++) {
            lxw_row_t row = (lxw_row_t)(r0 + 1 + i);
            if (i == text_row && j == 3)
                worksheet_write_string(ws, row, (lxw_col_t)j, "n/a", NULL);
            else
                worksheet_write_number(ws, row, (lxw_col_t)j, v[j], NULL);
        }
    }
}

static void build_workbook(const char *path)
{
    static const char *const pct_headers[9] = {
        "Time [s]", "Knee flexion angle [deg]", "Fx [%BW]", "Fy [%BW]", "Fz [%BW]",
        "F [%BW]", "Mx [%BW*m]", "My [%BW*m]", "Mz [%BW*m]",
    };
    static const char *const n_headers[9] = {
        "time (s)", "Flexion [\xc2\xb0]", "Fx [N]", "Fy [N]", "Fz [N]", "F [N]", "Mx [Nm]", "My [Nm]",
        "Mz [Nm]",
    };
    static const char *const no_flexion[7] = {
        "Time [s]", "Fx [N]", "Fy [N]", "Fz [N]", "Mx [Nm]", "My [Nm]", "Mz [Nm]",
    };
    lxw_workbook *wb = workbook_new(path);
    assert_non_null(wb);
    write_sheet(wb, "Dat_BW", NULL, pct_headers, 9, 12, 1, -1);
    write_sheet(wb, "Dat_AVER75", "K1L knee bend, average load level, 75 kg", n_headers, 9, 12, 0, -1);
    write_sheet(wb, "Dat_HIGH100", "K1L knee bend, high load level, 100 kg", n_headers, 9, 12, 0, -1);
    write_sheet(wb, "Dat_NoFlexion", NULL, no_flexion, 7, 12, 0, -1);
    write_sheet(wb, "Dat_Text", NULL, n_headers, 9, 12, 0, 4);
    assert_int_equal(workbook_close(wb), LXW_NO_ERROR);
}

static void test_xlsx(void **state)
{
    (void)state;
    long live = kb_alloc_live();
    kb_error err = {0};
    char dir[64], path[128];
    make_tmpdir(dir, sizeof dir);
    snprintf(path, sizeof path, "%s/K1L_KneeBend.xlsx", dir);
    build_workbook(path);
    kb_load_cycle c;

    /* %BW sheet of a left knee (from the file name), at 981 N. Row 4 of the
     * data: Fx 9, Fy -3, Fz -190 %BW; Mx 0.2, My 0.8, Mz -0.1 %BW m. */
    kb_load_options opt = {.sheet = "Dat_BW"};
    KB_ASSERT_OK(kb_load_cycle_read(path, &opt, &c, &err), &err);
    assert_int_equal(c.n, 12);
    const double *F = c.force_N + 12, *M = c.moment_Nm + 12;
    KB_ASSERT_NEAR(F[0], -9 * 9.81, 1e-9);
    KB_ASSERT_NEAR(F[1], -3 * 9.81, 1e-9);
    KB_ASSERT_NEAR(F[2], -190 * 9.81, 1e-9);
    KB_ASSERT_NEAR(M[0], 0.2 * 9.81, 1e-9);
    KB_ASSERT_NEAR(M[1], -0.8 * 9.81, 1e-9);
    KB_ASSERT_NEAR(M[2], 0.1 * 9.81, 1e-9);
    KB_ASSERT_NEAR(c.flexion_deg[4], 32, 1e-9);
    KB_ASSERT_NEAR(c.time_s[4], 0.4, 1e-12);
    assert_string_equal(c.name, "K1L_KneeBend");
    KB_ASSERT_CONTAINS(c.provenance, "Dat_BW");
    kb_load_cycle_free(&c);

    /* Default sheet Dat_HIGH100: N at 100 kg, a title row above the headers. */
    KB_ASSERT_OK(kb_load_cycle_read(path, NULL, &c, &err), &err);
    assert_int_equal(c.n, 12);
    KB_ASSERT_NEAR(c.force_N[0], -40, 1e-9);
    KB_ASSERT_NEAR(c.force_N[2], -2000, 1e-9);
    KB_ASSERT_NEAR(c.moment_Nm[1], -12, 1e-9);
    KB_ASSERT_NEAR(c.moment_Nm[2], 2, 1e-9);
    kb_load_cycle_free(&c);

    /* Dat_AVER75: N at 75 kg scaled to 100 kg; the caller says right. */
    kb_load_options aver = {.sheet = "Dat_AVER75", .side = "right"};
    KB_ASSERT_OK(kb_load_cycle_read(path, &aver, &c, &err), &err);
    KB_ASSERT_NEAR(c.force_N[0], 40 * 981.0 / 735.75, 1e-9);
    KB_ASSERT_NEAR(c.force_N[2], -2000 * 981.0 / 735.75, 1e-9);
    kb_load_cycle_free(&c);

    /* Bad: missing sheet, missing column, a text cell. */
    kb_load_options missing = {.sheet = "Dat_HIGH90"};
    KB_ASSERT_STATUS(kb_load_cycle_read(path, &missing, &c, &err), KB_EINPUT, &err);
    KB_ASSERT_CONTAINS(err.message, "K1L_KneeBend.xlsx");
    KB_ASSERT_CONTAINS(err.message, "no sheet 'Dat_HIGH90'");
    KB_ASSERT_CONTAINS(err.message, "'Dat_BW'");
    kb_error_clear(&err);
    kb_load_options noflex = {.sheet = "Dat_NoFlexion"};
    KB_ASSERT_STATUS(kb_load_cycle_read(path, &noflex, &c, &err), KB_EINPUT, &err);
    KB_ASSERT_CONTAINS(err.message, "K1L_KneeBend.xlsx: sheet 'Dat_NoFlexion' row 1");
    KB_ASSERT_CONTAINS(err.message, "could not find the column for: flexion");
    KB_ASSERT_CONTAINS(err.message, "A 'Time [s]'");
    kb_error_clear(&err);
    kb_load_options text = {.sheet = "Dat_Text"};
    KB_ASSERT_STATUS(kb_load_cycle_read(path, &text, &c, &err), KB_EINPUT, &err);
    KB_ASSERT_CONTAINS(err.message, "sheet 'Dat_Text' row 6");
    KB_ASSERT_CONTAINS(err.message, "column D 'Fy [N]'");
    KB_ASSERT_CONTAINS(err.message, "'n/a' is not a number");
    kb_error_clear(&err);

    KB_ASSERT_OK(kb_remove_tree(dir, &err), &err);
    assert_int_equal(kb_alloc_live(), live);
}

/* ------------------------------------------------------------ bad input */

static void test_bad_csv(void **state)
{
    (void)state;
    long live = kb_alloc_live();
    static const struct {
        const char *file;
        const char *expect[3];
    } cases[] = {
        {"bad_missing_column.csv",
         {"bad_missing_column.csv:2: header row: no column for Fz", "Fz_N", "columns present"}},
        {"bad_nan.csv", {"bad_nan.csv:5: ", "column 4 'Fy_N'", "'NaN' is not a finite number"}},
        {"bad_number.csv", {"bad_number.csv:9: ", "column 8 'Mz_Nm'", "'1.2.3' is not a finite"}},
        {"bad_nonmonotonic.csv",
         {"bad_nonmonotonic.csv:8: ", "column 1 'time_s'", "time must increase"}},
        {"bad_few_samples.csv",
         {"bad_few_samples.csv:7: ", "column 1 'time_s'", "only 5 data samples"}},
        {"bad_flexion.csv", {"bad_flexion.csv:6: ", "column 2 'flexion_deg'", "170 deg is implausible"}},
        {"bad_unit.csv", {"bad_unit.csv:2: ", "column 3 'Fx_lbf'", "unknown unit 'lbf'"}},
        {"does_not_exist.csv", {"does_not_exist.csv", "cannot open", ""}},
        {"bad_decimal_comma.csv",
         {"bad_decimal_comma.csv:5: 9 fields, the header has 8", "a decimal comma", ""}},
        {"bad_hex_float.csv",
         {"bad_hex_float.csv:6: ", "column 5 'Fz_N'", "'-0x1F126.685' is not a finite number"}},
        {"bad_huge.csv", {"bad_huge.csv:7: ", "magnitude 1e+300", "expected at most 1e+06"}},
        {"bad_side.csv", {"bad_side.csv:1: ", "side 'middle'", "expected 'left' or 'right'"}},
        {"bad_body_weight_nan.csv",
         {"bad_body_weight_nan.csv:1: ", "body weight 'nan'", "newtons in 50..5000"}},
        {"bad_body_weight_negative.csv",
         {"bad_body_weight_negative.csv:1: ", "body weight '-5'", "newtons in 50..5000"}},
        {"bad_quote.csv", {"bad_quote.csv:", "opened on line 4 is not closed", ""}},
        {"bad_akf_body_weight_zero.akf",
         {"bad_akf_body_weight_zero.akf:13: ", "body weight '0'", "newtons in 50..5000"}},
    };
    for (size_t k = 0; k < sizeof cases / sizeof cases[0]; k++) {
        char path[1024];
        snprintf(path, sizeof path, DATA "%s", cases[k].file);
        kb_error err = {0};
        kb_load_cycle c;
        KB_ASSERT_STATUS(kb_load_cycle_read(path, NULL, &c, &err), KB_EINPUT, &err);
        for (int j = 0; j < 3; j++)
            KB_ASSERT_CONTAINS(err.message, cases[k].expect[j]);
        assert_null(c.force_N);
    }
    kb_error err = {0};
    kb_load_cycle c;
    KB_ASSERT_STATUS(kb_load_cycle_read(DATA "akf_flexion.csv.bak", NULL, &c, &err), KB_EINPUT, &err);
    KB_ASSERT_CONTAINS(err.message, "unknown load file type");
    assert_int_equal(kb_alloc_live(), live);
}

/* ------------------------------------------------------------ resample, spec */

static void test_resample_and_spec(void **state)
{
    (void)state;
    long live = kb_alloc_live();
    kb_error err = {0};
    kb_load_cycle c, r;
    KB_ASSERT_OK(kb_load_cycle_synth(KB_CYCLE_KNEEBEND, 601, &c, &err), &err);
    KB_ASSERT_OK(kb_load_cycle_resample(&c, 121, &r, &err), &err);
    assert_int_equal(r.n, 121);
    assert_int_equal(r.synthetic, 1);
    for (size_t i = 0; i < r.n; i++) {
        /* every 5th original sample, exactly on the grid */
        KB_ASSERT_NEAR(r.time_s[i], c.time_s[5 * i], 1e-9);
        KB_ASSERT_NEAR(r.force_N[3 * i + 2], c.force_N[3 * 5 * i + 2], 1e-6);
        KB_ASSERT_NEAR(r.moment_Nm[3 * i + 1], c.moment_Nm[3 * 5 * i + 1], 1e-6);
    }
    kb_load_cycle_free(&r);
    /* Upsampling a linear ramp is exact in between. */
    KB_ASSERT_OK(kb_load_cycle_read(DATA "handmade_left_pctbw.csv", NULL, &r, &err), &err);
    KB_ASSERT_OK(kb_load_cycle_resample(&r, 21, &r, &err), &err); /* in place */
    assert_int_equal(r.n, 21);
    KB_ASSERT_NEAR(r.flexion_deg[7], 35, 1e-9);
    KB_ASSERT_NEAR(r.force_N[3 * 7 + 2], (-200 - 35) * 9.81, 1e-9);
    kb_load_cycle_free(&r);
    kb_load_cycle_free(&c);

    kb_cycle_spec spec = {.kind = KB_CYCLE_STANDUP};
    KB_ASSERT_OK(kb_load_cycle_from_spec(&spec, 600, &c, &err), &err);
    assert_int_equal(c.n, 601);
    assert_int_equal(c.synthetic, 1);
    assert_string_equal(c.name, "standup");
    kb_load_cycle_free(&c);

    kb_cycle_spec file = {.kind = KB_CYCLE_KNEEBEND};
    snprintf(file.file, sizeof file.file, DATA "handmade_right_newton.csv");
    KB_ASSERT_OK(kb_load_cycle_from_spec(&file, 20, &c, &err), &err);
    assert_int_equal(c.n, 21);
    assert_int_equal(c.synthetic, 0);
    assert_string_equal(c.name, "kneebend");
    KB_ASSERT_NEAR(c.force_N[3 * 20 + 2], -1962, 1e-9);
    KB_ASSERT_NEAR(c.time_s[20] - c.time_s[19], 0.05, 1e-12);
    kb_load_cycle_free(&c);

    kb_cycle_spec akf = {.kind = KB_CYCLE_KNEEBEND};
    snprintf(akf.file, sizeof akf.file, DATA "K5L_kneebend_trial.akf");
    KB_ASSERT_STATUS(kb_load_cycle_from_spec(&akf, 20, &c, &err), KB_EINPUT, &err);
    KB_ASSERT_CONTAINS(err.message, "load cycle 'kneebend'");
    KB_ASSERT_CONTAINS(err.message, "flexion_file");
    kb_error_clear(&err);
    snprintf(akf.flexion_file, sizeof akf.flexion_file, DATA "akf_flexion.csv");
    snprintf(akf.side, sizeof akf.side, "right");
    akf.body_weight_N = 750.5;
    KB_ASSERT_OK(kb_load_cycle_from_spec(&akf, 20, &c, &err), &err);
    KB_ASSERT_NEAR(c.force_N[0], 10, 1e-9); /* side right: not mirrored; BW as recorded */
    kb_load_cycle_free(&c);
    assert_int_equal(kb_alloc_live(), live);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_synth_reproducible),
        cmocka_unit_test(test_synth_kneebend),
        cmocka_unit_test(test_synth_other_cycles),
        cmocka_unit_test(test_shipped_csv_identical),
        cmocka_unit_test(test_shipped_csv_recipe),
        cmocka_unit_test(test_csv_round_trip),
        cmocka_unit_test(test_csv_left_pctbw),
        cmocka_unit_test(test_csv_newton_scaling),
        cmocka_unit_test(test_csv_kilonewton),
        cmocka_unit_test(test_csv_bom_crlf),
        cmocka_unit_test(test_akf),
        cmocka_unit_test(test_xlsx),
        cmocka_unit_test(test_bad_csv),
        cmocka_unit_test(test_resample_and_spec),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
