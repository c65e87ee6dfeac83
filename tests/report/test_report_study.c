/* test_report_study.c - the study report (report/kb_report_study.h): the
 * trend logic on hand-made tables (a trend as the paper reports it gives
 * "reproduced", the reverse "not reproduced", missing keys "not
 * assessable"), reading summary.csv (and its errors), and a whole study
 * report built from fixture runs (synthetic) without solving. */
#define _POSIX_C_SOURCE 200809L
#include <stdlib.h>
#include <unistd.h>

#include "kb_test.h"

#include "kb_report_study.h"
#include "kb_util.h"
#include "report_fixture.h"

static char tmp_root[4096];

static const double stiffness[4] = {300, 500, 1000, 2000};
static const double height[7] = {-6, -4, -2, 0, 2, 4, 6};

/* A 4 x 7 table with metrics from f(K, H, q). */
typedef double (*metric_fn)(double K, double H, int q);

static void make_table(kb_study_table *t, metric_fn f)
{
    memset(t, 0, sizeof *t);
    t->n_keys = 2;
    snprintf(t->key[0], sizeof t->key[0], "%s", KB_STUDY_KEY_STIFFNESS);
    snprintf(t->key[1], sizeof t->key[1], "%s", KB_STUDY_KEY_HEIGHT);
    t->n_rows = t->n_members = 28;
    t->member = kb_calloc(28, sizeof *t->member);
    t->key_value = kb_calloc(28 * 2, sizeof(double));
    t->metric = kb_calloc(28 * KB_STUDY_N_METRICS, sizeof(double));
    t->run_dir = kb_calloc(28, sizeof *t->run_dir);
    assert_non_null(t->metric);
    for (int i = 0; i < 28; i++) {
        double K = stiffness[i / 7], H = height[i % 7];
        t->member[i] = i;
        t->key_value[2 * i] = K;
        t->key_value[2 * i + 1] = H;
        for (int q = 0; q < KB_STUDY_N_METRICS; q++)
            t->metric[KB_STUDY_N_METRICS * i + q] = f(K, H, q);
    }
}

/* As the paper: |flexion| rises with K, falls with H; |spin| falls with K,
 * rises with H; tilt and shift smallest at H = 0, no monotone trend. */
static double paper_like(double K, double H, int q)
{
    switch (q) {
    case 0: return -(60.0 + 0.005 * K - 1.0 * H);
    case 1: return 4.0 - 0.0005 * K + 0.1 * H;
    case 2: return 3.4 + 0.02 * H * H;
    default: return 0.3 + 0.01 * H * H;
    }
}

/* The reverse of every trend. */
static double reverse(double K, double H, int q)
{
    switch (q) {
    case 0: return -(60.0 - 0.005 * K + 1.0 * H);
    case 1: return 4.0 + 0.0005 * K - 0.1 * H;
    case 2: return 3.4 + 0.1 * H + 7.0;
    default: return 0.3 + 0.05 * (H + 6.0);
    }
}

static void test_trends_reproduced(void **state)
{
    (void)state;
    size_t live = kb_alloc_live();
    kb_study_table t;
    make_table(&t, paper_like);
    kb_study_trend tr[KB_STUDY_N_TRENDS];
    kb_study_trends(&t, tr);
    for (int i = 0; i < KB_STUDY_N_TRENDS; i++) {
        if (tr[i].verdict != KB_TREND_REPRODUCED)
            print_error("trend %d: %s\n", i, tr[i].sentence);
        assert_int_equal(tr[i].verdict, KB_TREND_REPRODUCED);
        KB_ASSERT_CONTAINS(tr[i].sentence, "Reproduced: the paper reports");
        assert_non_null(tr[i].paper);
    }
    KB_ASSERT_CONTAINS(tr[1].sentence, "falls with soft_tissue.patella_height_offset_mm");
    KB_ASSERT_CONTAINS(tr[5].sentence, "smallest at a height of 0 mm");
    kb_study_table_free(&t);
    assert_int_equal(kb_alloc_live(), live);
}

static void test_trends_reversed(void **state)
{
    (void)state;
    kb_study_table t;
    make_table(&t, reverse);
    kb_study_trend tr[KB_STUDY_N_TRENDS];
    kb_study_trends(&t, tr);
    for (int i = 0; i < KB_STUDY_N_TRENDS; i++) {
        if (tr[i].verdict != KB_TREND_NOT_REPRODUCED)
            print_error("trend %d: %s\n", i, tr[i].sentence);
        assert_int_equal(tr[i].verdict, KB_TREND_NOT_REPRODUCED);
        KB_ASSERT_CONTAINS(tr[i].sentence, "Not reproduced: ");
    }
    KB_ASSERT_CONTAINS(tr[1].sentence, "rises with soft_tissue.patella_height_offset_mm");
    kb_study_table_free(&t);
}

/* A flat metric (range below 0.05) is no trend: "falls" is not reproduced. */
static double flat(double K, double H, int q)
{
    (void)K;
    return q == 0 ? -60.0 + 0.001 * H : 1.0;
}

static void test_trends_flat_and_missing(void **state)
{
    (void)state;
    kb_study_table t;
    make_table(&t, flat);
    kb_study_trend tr[KB_STUDY_N_TRENDS];
    kb_study_trends(&t, tr);
    assert_int_equal(tr[1].verdict, KB_TREND_NOT_REPRODUCED);
    KB_ASSERT_CONTAINS(tr[1].sentence, "shows no clear trend");
    assert_int_equal(tr[4].verdict, KB_TREND_REPRODUCED); /* flat tilt: no clear trend */
    /* only the stiffness swept: the height trends are not assessable */
    snprintf(t.key[1], sizeof t.key[1], "materials.friction");
    kb_study_trends(&t, tr);
    assert_int_equal(tr[0].verdict, KB_TREND_NOT_REPRODUCED);
    assert_int_equal(tr[1].verdict, KB_TREND_NOT_ASSESSABLE);
    assert_int_equal(tr[3].verdict, KB_TREND_NOT_ASSESSABLE);
    assert_int_equal(tr[5].verdict, KB_TREND_NOT_ASSESSABLE);
    KB_ASSERT_CONTAINS(tr[1].sentence, "Not assessable: ");
    KB_ASSERT_CONTAINS(tr[1].sentence, "it was not swept");
    kb_study_table_free(&t);
}

static const char header[] =
    "member,status," KB_STUDY_KEY_STIFFNESS "," KB_STUDY_KEY_HEIGHT
    ",peak_pf_N,medial_share_at_peak_tf_pct,peak_patella_flexion_change_deg,"
    "peak_patella_spin_change_deg,peak_patella_tilt_change_deg,peak_patella_shift_change_mm,"
    "max_rollback_medial_mm,max_rollback_lateral_mm,max_tibial_rotation_deg,moment_nrmse_x_pct,"
    "moment_nrmse_y_pct,moment_nrmse_z_pct,steps_converged,steps,wall_s,reason\n";

static void write_text(const char *path, const char *text)
{
    kb_error err = {0};
    KB_ASSERT_OK(kb_write_file(path, text, strlen(text), &err), &err);
}

static void test_read_errors(void **state)
{
    (void)state;
    char path[4200];
    kb_error err = {0};
    kb_study_table t;
    snprintf(path, sizeof path, "%s/bad.csv", tmp_root);
    write_text(path, "member,status,x,reason\n");
    KB_ASSERT_STATUS(kb_study_table_read(path, &t, &err), KB_EINPUT, &err);
    KB_ASSERT_CONTAINS(err.message, "bad.csv:1: header: no column 'peak_patella_flexion_change_deg'");
    char text[4096];
    snprintf(text, sizeof text, "%s0,ok,300,-2,1,2,3,4\n", header);
    write_text(path, text);
    kb_error_clear(&err);
    KB_ASSERT_STATUS(kb_study_table_read(path, &t, &err), KB_EINPUT, &err);
    KB_ASSERT_CONTAINS(err.message, "bad.csv:2: 8 fields, expected 20");
    snprintf(path, sizeof path, "%s/none.csv", tmp_root);
    kb_error_clear(&err);
    assert_int_not_equal(kb_study_table_read(path, &t, &err), KB_OK);
}

/* summary.csv + fixture runs (synthetic) -> study.html, study_assets/, study.pdf. */
/* A montage callback standing in for the renderer: records what it was
 * given and writes a file; or fails. */
static int montage_calls, montage_n;
static char montage_first[512], montage_label[64];
static int fake_montage(const char *const *dirs, const char *const *labels, int n, const char *png, kb_error *err)
{
    montage_calls++;
    montage_n = n;
    snprintf(montage_first, sizeof montage_first, "%s", dirs[0]);
    snprintf(montage_label, sizeof montage_label, "%s", labels[0]);
    return kb_write_file(png, "png", 3, err);
}
static int failing_montage(const char *const *dirs, const char *const *labels, int n, const char *png, kb_error *err)
{
    (void)dirs, (void)labels, (void)n, (void)png;
    return kb_error_set(err, KB_EINPUT, __FILE__, __LINE__, "member-001/kneebend/state.h5: not an HDF5 file");
}

static void test_build(void **state)
{
    (void)state;
    char dir[4200], path[4400], text[8192];
    kb_error err = {0};
    snprintf(dir, sizeof dir, "%s/sweep", tmp_root);
    size_t len = (size_t)snprintf(text, sizeof text, "%s", header);
    int m = 0;
    for (int k = 0; k < 2; k++)
        for (int h = 0; h < 4; h++, m++) {
            double H = h == 3 ? 30 : height[2 * h + 1], K = k ? 1000 : 500;
            if (h == 3) {
                len += (size_t)snprintf(text + len, sizeof text - len,
                                        "%d,invalid,%g,%g,,,,,,,,,,,,,,,,\"s.yaml:12: value 30\"\n",
                                        m, K, H);
                continue;
            }
            len += (size_t)snprintf(text + len, sizeof text - len,
                                    "%d,ok,%g,%g,2500,50,%g,%g,%g,%g,2,3,1,20,30,40,61,61,2.5,\"\"\n",
                                    m, K, H, paper_like(K, H, 0), paper_like(K, H, 1),
                                    paper_like(K, H, 2), paper_like(K, H, 3));
            snprintf(path, sizeof path, "%s/member-%03d/kneebend", dir, m);
            fixture_desc fd = {0};
            fd.synthetic = 1;
            fd.study_name = "tiny-000";
            KB_ASSERT_OK(fixture_write_run(path, &fd, &err), &err);
        }
    snprintf(path, sizeof path, "%s/summary.csv", dir);
    write_text(path, text);

    kb_study_table t;
    KB_ASSERT_OK(kb_study_table_read(path, &t, &err), &err);
    assert_int_equal(t.n_members, 8);
    assert_int_equal(t.n_rows, 6);
    assert_int_equal(t.n_keys, 2);
    assert_string_equal(t.run_dir[0], "member-000/kneebend");
    KB_ASSERT_NEAR(t.key_value[2 * 5 + 1], 4.0, 0.0);
    kb_study_table_free(&t);

    kb_report_desc desc = {0};
    desc.creation_time = 1700000000;
    kb_report_result res;
    KB_ASSERT_OK(kb_report_study_build(dir, &desc, &res, &err), &err);
    assert_int_equal(res.n_runs, 6);
    assert_int_equal(res.n_plots, 4);
    assert_int_equal(res.any_synthetic, 1);
    assert_true(res.pdf_pages >= 2);
    char *html = NULL;
    size_t n = 0;
    KB_ASSERT_OK(kb_read_file(res.html_path, &html, &n, &err), &err);
    KB_ASSERT_CONTAINS(html, "SYNTHETIC LOADS:");
    KB_ASSERT_CONTAINS(html, "Reproduced: the paper reports that |patellar flexion change| falls with a "
                             "more proximal patella");
    KB_ASSERT_CONTAINS(html, "href=\"member-000/kneebend/\"");
    KB_ASSERT_CONTAINS(html, "study_assets/peak_patella_tilt_change_deg.svg");
    assert_null(strstr(html, "alidation report"));
    assert_null(strstr(html, "montage_insert_peak_tf.png")); /* no montage callback: none */
    kb_free(html);

    /* the montage: every ok member's run directory, labelled by member, in study_assets/ */
    desc.montage = fake_montage;
    desc.no_pdf = 1;
    KB_ASSERT_OK(kb_report_study_build(dir, &desc, &res, &err), &err);
    assert_int_equal(montage_calls, 1);
    assert_int_equal(montage_n, 6);
    KB_ASSERT_CONTAINS(montage_first, "/member-000/kneebend");
    assert_string_equal(montage_label, "member-000");
    KB_ASSERT_OK(kb_read_file(res.html_path, &html, &n, &err), &err);
    KB_ASSERT_CONTAINS(html, "<img src=\"study_assets/montage_insert_peak_tf.png\"");
    kb_free(html);
    snprintf(path, sizeof path, "%s/study_assets/montage_insert_peak_tf.png", dir);
    assert_true(kb_path_exists(path));
    /* a failing montage is a note, not a failed report */
    desc.montage = failing_montage;
    KB_ASSERT_OK(kb_report_study_build(dir, &desc, &res, &err), &err);
    KB_ASSERT_OK(kb_read_file(res.html_path, &html, &n, &err), &err);
    KB_ASSERT_CONTAINS(html, "No montage: member-001/kneebend/state.h5: not an HDF5 file");
    assert_null(strstr(html, "<img src=\"study_assets/montage_insert_peak_tf.png\""));
    kb_free(html);
    desc.montage = NULL;
    desc.no_pdf = 0;
    snprintf(path, sizeof path, "%s/study_assets/peak_patella_flexion_change_deg.svg", dir);
    assert_true(kb_path_exists(path));
    snprintf(path, sizeof path, "%s/.study.tmp-%ld", dir, (long)getpid());
    assert_false(kb_path_exists(path));

    /* another key: charts against it (a single group), every paper trend not assessable */
    snprintf(path, sizeof path, "%s/summary.csv", dir);
    len = (size_t)snprintf(text, sizeof text,
                           "member,status,materials.friction,peak_patella_flexion_change_deg,"
                           "peak_patella_spin_change_deg,peak_patella_tilt_change_deg,"
                           "peak_patella_shift_change_mm,reason\n");
    for (int i = 0; i < 3; i++)
        len += (size_t)snprintf(text + len, sizeof text - len, "%d,ok,%g,-70,%g,3,0.5,\"\"\n", i,
                                0.05 * i, 2.0 + i);
    write_text(path, text);
    desc.no_pdf = 1;
    KB_ASSERT_OK(kb_report_study_build(dir, &desc, &res, &err), &err);
    assert_int_equal(res.n_plots, 4);
    KB_ASSERT_OK(kb_read_file(res.html_path, &html, &n, &err), &err);
    int not_assessable = 0;
    for (const char *p = html; (p = strstr(p, "Not assessable: the paper reports")) != NULL; p++)
        not_assessable++;
    assert_int_equal(not_assessable, KB_STUDY_N_TRENDS);
    KB_ASSERT_CONTAINS(html, "<code>materials.friction</code>");
    kb_free(html);
    desc.no_pdf = 0;

    /* no member ok: an error, the earlier report stays */
    snprintf(path, sizeof path, "%s/summary.csv", dir);
    snprintf(text, sizeof text, "%s0,failed,500,-2,,,,,,,,,,,,,,,,\"boom\"\n", header);
    write_text(path, text);
    kb_error_clear(&err);
    KB_ASSERT_STATUS(kb_report_study_build(dir, &desc, &res, &err), KB_EINPUT, &err);
    KB_ASSERT_CONTAINS(err.message, "no member with status ok");
    snprintf(path, sizeof path, "%s/study.html", dir);
    assert_true(kb_path_exists(path));
}

int main(void)
{
    snprintf(tmp_root, sizeof tmp_root, "%s/tests/report/study-%ld", KB_BINARY_DIR, (long)getpid());
    kb_error err = {0};
    if (kb_mkdir_p(tmp_root, &err)) {
        fprintf(stderr, "%s\n", err.message);
        return 1;
    }
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_trends_reproduced),
        cmocka_unit_test(test_trends_reversed),
        cmocka_unit_test(test_trends_flat_and_missing),
        cmocka_unit_test(test_read_errors),
        cmocka_unit_test(test_build),
    };
    int failed = cmocka_run_group_tests(tests, NULL, NULL);
    if (!failed)
        kb_remove_tree(tmp_root, NULL);
    return failed;
}
