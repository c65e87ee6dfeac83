/* test_report.c - report/ units: nice ticks, the template engine, moment
 * statistics, the study parameter table, verify.csv and manifest parsing,
 * the plot engine's pixels, and the summary marks. */
#define _POSIX_C_SOURCE 200809L
#include "kb_test.h"

#include <stdlib.h>
#include <unistd.h>

#include <libxml/parser.h>
#include <libxml/xpath.h>
#include <libxml/xpathInternals.h>

#include "kb_csv.h"
#include "kb_report_internal.h"
#include "kb_verify.h"
#include "kb_util.h"
#include "report_fixture.h"

/* ------------------------------------------------------------ ticks */

static void assert_ticks(double lo, double hi, int target, double t0, double step, int n)
{
    kb__ticks t;
    kb__nice_ticks(lo, hi, target, &t);
    KB_ASSERT_NEAR(t.v[0], t0, 1e-12 * fabs(step));
    KB_ASSERT_NEAR(t.step, step, 1e-12 * step);
    assert_int_equal(t.n, n);
    KB_ASSERT_NEAR(t.lo, t.v[0], 0);
    KB_ASSERT_NEAR(t.hi, t.v[t.n - 1], 0);
    /* the ticks cover the data and are round: every tick is a whole multiple of step */
    assert_true(t.lo <= lo && t.hi >= hi);
    for (int i = 0; i < t.n; i++)
        KB_ASSERT_NEAR(t.v[i] / t.step, round(t.v[i] / t.step), 1e-9);
}

static void test_nice_ticks(void **state)
{
    (void)state;
    assert_ticks(0, 98, 5, 0, 20, 6);          /* flexion: 0 20 40 60 80 100 */
    assert_ticks(0, 100, 5, 0, 20, 6);         /* cycle % */
    assert_ticks(-1.3, 2.7, 5, -2, 1, 6);      /* moments */
    assert_ticks(0, 3395, 5, 0, 500, 8);       /* forces: 0 .. 3500 */
    assert_ticks(2563, 3650, 5, 2400, 200, 8); /* a band: 2400 .. 3800 */
    assert_ticks(0.27, 0.75, 5, 0.2, 0.1, 7);  /* patellar shift, mm */
    assert_ticks(-12, -3.6, 5, -12, 2, 6);     /* all negative */
    assert_ticks(0, 186, 6, 0, 50, 5);         /* steps: 0 .. 200 */
    kb__ticks t;
    char s[32];
    kb__nice_ticks(0.27, 0.75, 5, &t);
    assert_int_equal(t.decimals, 1);
    kb__format_tick(&t, t.v[1], s, sizeof s);
    assert_string_equal(s, "0.3");
    kb__nice_ticks(-0.5, 0.5, 4, &t);
    for (int i = 0; i < t.n; i++) { /* exact zero, never "-0" */
        kb__format_tick(&t, t.v[i], s, sizeof s);
        assert_true(strcmp(s, "-0") && strcmp(s, "-0.0"));
    }
    /* a constant widens around its value; non-finite limits give 0..1 */
    kb__nice_ticks(5, 5, 5, &t);
    assert_true(t.lo < 5 && t.hi > 5 && t.n >= 2);
    kb__nice_ticks(0, 0, 5, &t);
    assert_true(t.lo < 0 && t.hi > 0);
    kb__nice_ticks(NAN, INFINITY, 5, &t);
    KB_ASSERT_NEAR(t.lo, 0, 0);
    KB_ASSERT_NEAR(t.hi, 1, 0);
    /* reversed limits are sorted */
    kb__nice_ticks(98, 0, 5, &t);
    KB_ASSERT_NEAR(t.lo, 0, 0);
    KB_ASSERT_NEAR(t.hi, 100, 0);
}

static void test_log_ticks(void **state)
{
    (void)state;
    kb__ticks t;
    char s[32];
    kb__log_ticks(2.7e-6, 0.1, &t);
    assert_int_equal(t.log, 1);
    KB_ASSERT_REL(t.lo, 1e-6, 1e-12);
    KB_ASSERT_REL(t.hi, 0.1, 1e-12);
    assert_int_equal(t.n, 6);
    kb__format_tick(&t, t.v[0], s, sizeof s);
    assert_string_equal(s, "1e-6");
    kb__format_tick(&t, t.v[5], s, sizeof s);
    assert_string_equal(s, "0.1");
    kb__log_ticks(1e-12, 1e12, &t); /* 24 decades: every third */
    assert_true(t.n <= 10);
    KB_ASSERT_REL(t.step, 1e3, 1e-12);
    kb__log_ticks(-1, 0, &t); /* nothing positive */
    KB_ASSERT_REL(t.lo, 1e-3, 1e-12);
}

/* ------------------------------------------------------------ templates */

static int render(const char *tpl, const kb__tpl *c, kb__buf *out, kb_error *err)
{
    return kb__tpl_render(tpl, strlen(tpl), "test.html", c, out, err);
}

static void test_template(void **state)
{
    (void)state;
    long live = kb_alloc_live();
    kb_error err = {0};
    kb__tpl *c = NULL;
    KB_ASSERT_OK(kb__tpl_create(&c, &err), &err);
    kb__tpl_set(c, "title", "M & L <forces> \"q\" 'a'");
    kb__tpl_setf(c, "n", "%d", 3);
    kb__tpl_flag(c, "yes", 1);
    kb__tpl_flag(c, "no", 0);
    for (int i = 0; i < 3; i++) {
        kb__tpl *row = kb__tpl_add(c, "rows");
        kb__tpl_setf(row, "i", "%d", i);
        kb__tpl_section(row, "cells");
        for (int k = 0; k <= i; k++)
            kb__tpl_setf(kb__tpl_add(row, "cells"), "v", "%d%d", i, k);
    }
    kb__tpl_section(c, "empty");
    kb__buf out = {0};
    KB_ASSERT_OK(render("<h1>{{title}}</h1>{{! a comment }}[{{#rows}}{{i}}:{{#cells}}{{v}}/{{n}} {{/cells}};"
                        "{{/rows}}]{{#yes}}Y{{/yes}}{{#no}}N{{/no}}{{^no}}not-no{{/no}}"
                        "{{^empty}}E{{/empty}}{{#empty}}X{{/empty}}{{ title }}",
                        c, &out, &err),
                 &err);
    assert_string_equal(out.data,
                        "<h1>M &amp; L &lt;forces&gt; &quot;q&quot; &#39;a&#39;</h1>"
                        "[0:00/3 ;1:10/3 11/3 ;2:20/3 21/3 22/3 ;]Ynot-noE"
                        "M &amp; L &lt;forces&gt; &quot;q&quot; &#39;a&#39;");
    kb__buf_free(&out);

    /* errors name the template, the line and the name */
    static const struct {
        const char *tpl, *message;
    } bad[] = {
        {"a\nb {{missing}}", "test.html:2: unknown name 'missing'"},
        {"x\n{{#rows}}\n{{i}}", "test.html:2: section '{{#rows}}' is never closed"},
        {"{{#rows}}{{/yes}}", "test.html:1: '{{/yes}}' closes section 'rows' opened on line 1"},
        {"{{/rows}}", "'{{/rows}}' without an open section"},
        {"\n\n{{bad name}}", "test.html:3: bad tag '{{bad name}}'"},
        {"{{title", "test.html:1: '{{' without a closing '}}'"},
        {"{{rows}}", "test.html:1: 'rows' is a section"},
        {"{{#title}}x{{/title}}", "test.html:1: 'title' is a value, not a section"},
    };
    for (size_t i = 0; i < sizeof bad / sizeof bad[0]; i++) {
        kb_error e = {0};
        kb__buf b = {0};
        KB_ASSERT_STATUS(render(bad[i].tpl, c, &b, &e), KB_EINPUT, &e);
        KB_ASSERT_CONTAINS(e.message, bad[i].message);
        kb__buf_free(&b);
    }
    kb__tpl_destroy(&c);
    assert_null(c);
    kb__tpl_destroy(&c); /* NULL-safe */
    assert_int_equal(kb_alloc_live(), live);
}

/* The built-in report template parses and every name it uses exists: a
 * context with no runs renders it (done by the report tests); here only the
 * syntax is checked, with a context that defines nothing (first unknown name). */
static void test_builtin_template_syntax(void **state)
{
    (void)state;
    kb_error err = {0};
    kb__tpl *c = NULL;
    KB_ASSERT_OK(kb__tpl_create(&c, &err), &err);
    kb__buf out = {0};
    int rc = render(kb__builtin_report_html, c, &out, &err);
    assert_int_equal(rc, KB_EINPUT);
    KB_ASSERT_CONTAINS(err.message, "unknown name"); /* not a syntax error */
    assert_null(strstr(kb__builtin_report_html, "http://"));
    assert_null(strstr(kb__builtin_report_html, "https://"));
    assert_null(strstr(kb__builtin_report_css, "url("));
    assert_null(strstr(kb__builtin_report_css, "@import"));
    kb__buf_free(&out);
    kb__tpl_destroy(&c);
}

/* ------------------------------------------------------------ statistics */

static void test_metrics(void **state)
{
    (void)state;
    enum { N = 41 };
    kb_step_state rows[N];
    memset(rows, 0, sizeof rows);
    for (int i = 0; i < N; i++) {
        double f = i <= 20 ? 5.0 * i : 5.0 * (40 - i); /* 0 -> 100 -> 0 deg */
        rows[i].reason = 1;
        rows[i].flexion_deg = f;
        rows[i].F_tf_medial[2] = -(1000 - 5 * f);  /* medial = lateral at 50 deg */
        rows[i].F_tf_lateral[2] = -(500 + 5 * f);
        rows[i].F_tf[2] = rows[i].F_tf_medial[2] + rows[i].F_tf_lateral[2];
        rows[i].F_pf[1] = 30.0 * f;
        rows[i].tibial_rotation_deg = i == 30 ? 9.0 : -2.0;
        rows[i].patella_spin_deg = i < 20 ? -0.05 * f : 0.0; /* way up only */
        rows[i].iterations = i % 3;
        rows[i].residual = 0.01 * i;
    }
    rows[N - 1].reason = KB_STEP_MAX_ITERATIONS; /* not counted */
    kb__metrics m;
    kb__metrics_compute(rows, N, 1, &m);
    assert_int_equal(m.n, N - 1);
    KB_ASSERT_NEAR(KB__MV(&m, PEAK_PF_N), 3000.0, 1e-9);
    KB_ASSERT_NEAR(KB__MF(&m, PEAK_PF_N), 100.0, 1e-12);
    KB_ASSERT_NEAR(KB__MV(&m, ML_EQUAL_FLEXION_DEG), 50.0, 1e-9);
    KB_ASSERT_NEAR(KB__MV(&m, MAX_TIBIAL_ROTATION_DEG), 9.0, 1e-12);
    KB_ASSERT_NEAR(KB__MV(&m, PEAK_PATELLA_SPIN_DEG), -0.05 * 95.0, 1e-12);
    assert_int_equal(m.k.i_max_flexion, 20);
    assert_int_equal(m.reason_count[KB_STEP_CONVERGED + 3], N - 1);
    assert_int_equal(m.reason_count[KB_STEP_MAX_ITERATIONS + 3], 1);
    KB_ASSERT_NEAR(m.max_residual, 0.4, 1e-12);
    /* medial share at the peak total force (both 1500 N everywhere): 1000 - 5f vs 500 + 5f */
    KB_ASSERT_NEAR(KB__MV(&m, MEDIAL_SHARE_AT_PEAK_TF_PCT), 100.0 * 1000.0 / 1500.0, 1e-9);
}

/* ------------------------------------------------------------ parameters */

static void test_params(void **state)
{
    (void)state;
    long live = kb_alloc_live();
    kb_error err = {0};
    static const char yaml[] =
        "name: \"default\"\n"
        "design:\n"
        "  parametric:\n"
        "    distal_radius_mm: 35\n"
        "    articular_density_per_mm2: 3\n"
        "  femur:\n"
        "    file: \"\"\n"
        "    translation_mm: [0, 0, 1.5]\n"
        "soft_tissue:\n"
        "  patellar_tendon_stiffness_N_per_mm: 500\n"
        "  collateral_medial_share: 0.55\n"
        "loads:\n"
        "  cycles:\n"
        "    - cycle: kneebend\n"
        "      body_weight_N: 0\n"
        "    - cycle: sitdown\n"
        "  steps: 600\n"
        "materials:\n"
        "  pe_youngs_modulus_MPa: 600\n"
        "  contact_law: linear\n"
        "outputs:\n"
        "  video_fps: 30\n";
    kb__param *p = NULL;
    int n = 0;
    KB_ASSERT_OK(kb__params_parse(yaml, &p, &n, &err), &err);
    static const char *const expect[][3] = {
        {"name", "default", ""},
        {"design.parametric.distal_radius_mm", "35", "mm"},
        {"design.parametric.articular_density_per_mm2", "3", "1/mm²"},
        {"design.femur.file", "\"\"", ""},
        {"design.femur.translation_mm", "[0, 0, 1.5]", "mm"},
        {"soft_tissue.patellar_tendon_stiffness_N_per_mm", "500", "N/mm"},
        {"soft_tissue.collateral_medial_share", "0.55", "1"},
        {"loads.cycles[0].cycle", "kneebend", ""},
        {"loads.cycles[0].body_weight_N", "0", "N"},
        {"loads.cycles[1].cycle", "sitdown", ""},
        {"loads.steps", "600", "count"},
        {"materials.pe_youngs_modulus_MPa", "600", "MPa"},
        {"materials.contact_law", "linear", ""},
        {"outputs.video_fps", "30", "1/s"},
    };
    assert_int_equal(n, (int)(sizeof expect / sizeof expect[0]));
    for (int i = 0; i < n; i++) {
        assert_string_equal(p[i].key, expect[i][0]);
        assert_string_equal(p[i].value, expect[i][1]);
        assert_string_equal(p[i].unit, expect[i][2]);
    }
    kb_free(p);
    KB_ASSERT_STATUS(kb__params_parse("a: [1, 2\nb: 3\n", &p, &n, &err), KB_EINPUT, &err);
    KB_ASSERT_CONTAINS(err.message, "study text in the state, line");
    assert_int_equal(kb_alloc_live(), live);
}

/* ------------------------------------------------------------ input files */

static char tmp_root[256];

static void tmp_path(char *buf, size_t size, const char *name)
{
    snprintf(buf, size, "%s/%s", tmp_root, name);
}

static void write_text(const char *path, const char *text)
{
    kb_error err = {0};
    KB_ASSERT_OK(kb_write_file(path, text, strlen(text), &err), &err);
}

static void test_verify_csv(void **state)
{
    (void)state;
    kb_error err = {0};
    char path[512];
    kb__verify_row *rows = NULL;
    int n = 0;
    KB_ASSERT_OK(fixture_write_verify(tmp_root, &err), &err);
    tmp_path(path, sizeof path, "verify.csv");
    KB_ASSERT_OK(kb__verify_read(path, &rows, &n, &err), &err);
    assert_int_equal(n, 4);
    assert_string_equal(rows[1].check, "Jacobian vs finite differences, max rel. error");
    assert_string_equal(rows[1].measured, "2.1e-06");
    assert_int_equal(rows[2].judged, 1);
    assert_int_equal(rows[2].passed, 0);
    assert_int_equal(rows[3].judged, 0);
    kb_free(rows);

    tmp_path(path, sizeof path, "bad_verify.csv");
    write_text(path, "check,measured,tolerance,judged,passed\nok,1,1,1,1\nbroken,1,1,yes,1\n");
    KB_ASSERT_STATUS(kb__verify_read(path, &rows, &n, &err), KB_EINPUT, &err);
    KB_ASSERT_CONTAINS(err.message, "bad_verify.csv:3: expected 5 fields");
    kb_error_clear(&err);
    write_text(path, "check;measured\n");
    KB_ASSERT_STATUS(kb__verify_read(path, &rows, &n, &err), KB_EINPUT, &err);
    KB_ASSERT_CONTAINS(err.message, "bad_verify.csv:1: header must be");
    kb_error_clear(&err);
    tmp_path(path, sizeof path, "absent.csv");
    KB_ASSERT_STATUS(kb__verify_read(path, &rows, &n, &err), KB_EINPUT, &err);
    KB_ASSERT_CONTAINS(err.message, "absent.csv: cannot open");
}

/* verify.csv as `kneebench verify` writes it (kb_verify_write_csv, through
 * the kb_csv writer): text with a comma and quotes comes back unchanged
 * through the report's reader, and a plain row keeps the old layout (every
 * text column quoted) byte for byte. */
static void test_verify_csv_written(void **state)
{
    (void)state;
    kb_error err = {0};
    char path[512];
    static kb_verify_report rep;
    memset(&rep, 0, sizeof rep);
    rep.n = 2;
    snprintf(rep.checks[0].name, sizeof rep.checks[0].name, "plain");
    snprintf(rep.checks[0].measured, sizeof rep.checks[0].measured, "1.5 N");
    snprintf(rep.checks[0].tolerance, sizeof rep.checks[0].tolerance, "< 2 N");
    rep.checks[0].judged = rep.checks[0].passed = 1;
    snprintf(rep.checks[1].name, sizeof rep.checks[1].name, "say \"hi\", twice");
    snprintf(rep.checks[1].measured, sizeof rep.checks[1].measured, "a,b \"c\"");
    snprintf(rep.checks[1].tolerance, sizeof rep.checks[1].tolerance, "\"\"");
    tmp_path(path, sizeof path, "written_verify.csv");
    KB_ASSERT_OK(kb_verify_write_csv(&rep, path, &err), &err);
    char *text = NULL;
    size_t len = 0;
    KB_ASSERT_OK(kb_read_file(path, &text, &len, &err), &err);
    assert_string_equal(text, "check,measured,tolerance,judged,passed\n"
                              "\"plain\",\"1.5 N\",\"< 2 N\",1,1\n"
                              "\"say \"\"hi\"\", twice\",\"a,b \"\"c\"\"\",\"\"\"\"\"\",0,0\n");
    kb_free(text);
    kb__verify_row *rows = NULL;
    int n = 0;
    KB_ASSERT_OK(kb__verify_read(path, &rows, &n, &err), &err);
    assert_int_equal(n, 2);
    assert_string_equal(rows[1].check, "say \"hi\", twice");
    assert_string_equal(rows[1].measured, "a,b \"c\"");
    assert_string_equal(rows[1].tolerance, "\"\"");
    assert_int_equal(rows[0].passed, 1);
    assert_int_equal(rows[1].judged, 0);
    kb_free(rows);
}

static void test_run_and_manifest(void **state)
{
    (void)state;
    long live = kb_alloc_live();
    kb_error err = {0};
    char dir[512], path[600];
    tmp_path(dir, sizeof dir, "run_manifest");
    fixture_desc fd = {.render = 1, .n_videos = 1};
    KB_ASSERT_OK(fixture_write_run(dir, &fd, &err), &err);
    kb__run *run = NULL;
    KB_ASSERT_OK(kb__run_load(dir, &run, &err), &err);
    assert_int_equal(run->rows, 61);
    assert_int_equal(run->complete, 1);
    assert_int_equal(run->manifest_present, 1);
    assert_int_equal(run->n_media, 4); /* one video, three key frames */
    assert_int_equal(run->media[0].is_video, 1);
    assert_string_equal(run->media[0].mime, "video/mp4");
    assert_string_equal(run->media[0].rel, "assets/run_manifest/insert.mp4");
    assert_string_equal(run->media[1].tag, "peak_pf");
    KB_ASSERT_NEAR(run->media[1].flexion_deg, 98.0, 1e-12);
    KB_ASSERT_NEAR(KB__MV(&run->m, PEAK_PF_N), 2701.0, 1e-9);
    KB_ASSERT_NEAR(KB__MV(&run->m, MOMENT_RMSE_X_NM), 0.5, 1e-9);
    KB_ASSERT_NEAR(KB__MV(&run->m, MOMENT_RMSE_Y_NM), 0.25, 1e-9);
    KB_ASSERT_NEAR(KB__MV(&run->m, MOMENT_RMSE_Z_NM), 1.0, 1e-9);
    KB_ASSERT_NEAR(KB__MV(&run->m, MOMENT_R_X), 1.0, 1e-9);
    KB_ASSERT_NEAR(KB__MV(&run->m, ML_EQUAL_FLEXION_DEG), 49.0, 0.05);
    kb__run_free(&run);
    assert_null(run);

    static const struct {
        const char *text, *message;
    } bad[] = {
        {"kind,view,path\n", "manifest.csv:1: header must be 'kind,view,tag,step,flexion_deg,path'"},
        {"kind,view,tag,step,flexion_deg,path\nmovie,insert,,,,render/insert.mp4\n",
         "manifest.csv:2: kind 'movie': expected video or keyframe"},
        {"kind,view,tag,step,flexion_deg,path\nvideo,insert,,,,../outside.mp4\n",
         "manifest.csv:2: path '../outside.mp4': expected a path inside the run directory"},
        {"kind,view,tag,step,flexion_deg,path\nkeyframe,insert,peak_pf,x,1,render/a.png\n",
         "manifest.csv:2: step 'x': expected a step number"},
        {"kind,view,tag,step,flexion_deg,path\nkeyframe,insert,peak_pf,3,1,render/gone.png\n",
         "render/gone.png is listed but does not exist"},
    };
    snprintf(path, sizeof path, "%s/render/manifest.csv", dir);
    for (size_t i = 0; i < sizeof bad / sizeof bad[0]; i++) {
        kb_error e = {0};
        write_text(path, bad[i].text);
        KB_ASSERT_STATUS(kb__run_load(dir, &run, &e), KB_EINPUT, &e);
        KB_ASSERT_CONTAINS(e.message, bad[i].message);
        assert_null(run);
    }
    assert_int_equal(kb_alloc_live(), live);
}

/* ------------------------------------------------------------ summary marks */

static void test_targets(void **state)
{
    (void)state;
    kb_error err = {0};
    char dir[512];
    tmp_path(dir, sizeof dir, "run_targets");
    fixture_desc fd = {0};
    KB_ASSERT_OK(fixture_write_run(dir, &fd, &err), &err);
    kb__run *run = NULL;
    KB_ASSERT_OK(kb__run_load(dir, &run, &err), &err);
    kb__target t[32];
    int n = kb__targets_for_run(run, t, 32);
    assert_true(n >= 10);
    /* peak PF 2701 N / 981 N = 2.75 BW: inside 2.6-3.7 */
    assert_string_equal(t[0].quantity, "Peak patellofemoral force");
    KB_ASSERT_CONTAINS(t[0].value, "2701 N = 2.75 BW at 98.0 deg");
    assert_int_equal(t[0].mark, KB__MARK_PASS);
    KB_ASSERT_CONTAINS(t[0].source, "Trepczynski");
    /* medial share at the peak: 1400 / 3200 = 44 %: inside 34-50 */
    assert_string_equal(t[2].quantity, "Medial share of the TF force at its peak");
    KB_ASSERT_CONTAINS(t[2].value, "44 %");
    assert_int_equal(t[2].mark, KB__MARK_PASS);
    /* at 90 deg the lateral side dominates in the paper and here (medial 1380 < lateral 1700) */
    assert_int_equal(t[5].mark, KB__MARK_PASS);
    /* the crossing at 49 deg is more than 15 deg from 75: WARN */
    assert_string_equal(t[6].quantity, "Flexion where medial = lateral TF force");
    assert_int_equal(t[6].mark, KB__MARK_WARN);
    kb__run_free(&run);

    /* a MEASURED subject at 654.3 N: the seed paper's figures in N (HIGH100
     * at 100 kg) get no mark, both sides are shown in BW; the in-vivo BW band
     * and the medial share are still judged */
    tmp_path(dir, sizeof dir, "run_targets_measured");
    fixture_desc fm = {.measured = 1, .body_weight_N = 654.3};
    KB_ASSERT_OK(fixture_write_run(dir, &fm, &err), &err);
    KB_ASSERT_OK(kb__run_load(dir, &run, &err), &err);
    n = kb__targets_for_run(run, t, 32);
    assert_true(n >= 10);
    /* 2701 / 654.3 = 4.13 BW: outside 2.6-3.7 */
    KB_ASSERT_CONTAINS(t[0].value, "2701 N = 4.13 BW");
    assert_int_equal(t[0].mark, KB__MARK_WARN);
    assert_string_equal(t[1].quantity, "Peak PF force (seed paper)");
    KB_ASSERT_CONTAINS(t[1].value, "2701 N = 4.13 BW");
    assert_int_equal(t[1].mark, KB__MARK_NA);
    KB_ASSERT_CONTAINS(t[1].note, "HIGH100 at 100 kg");
    assert_int_equal(t[2].mark, KB__MARK_PASS);
    for (int k = 3; k <= 5; k++) {
        KB_ASSERT_CONTAINS(t[k].quantity, "TF force medial / lateral at");
        assert_int_equal(t[k].mark, KB__MARK_NA);
        KB_ASSERT_CONTAINS(t[k].value, " BW");
    }
    /* 90 deg: 1373 / 981 = 1.40, 1700 / 981 = 1.73 BW */
    KB_ASSERT_CONTAINS(t[5].target, "1373 / 1700 N = 1.40 / 1.73 BW");
    kb__run_free(&run);

    /* an incomplete run: no PASS, every computed value says it is partial */
    tmp_path(dir, sizeof dir, "run_targets_incomplete");
    fixture_desc fi = {.rows = 20};
    KB_ASSERT_OK(fixture_write_run(dir, &fi, &err), &err);
    KB_ASSERT_OK(kb__run_load(dir, &run, &err), &err);
    n = kb__targets_for_run(run, t, 32);
    for (int i = 0; i < n; i++) {
        assert_int_not_equal(t[i].mark, KB__MARK_PASS);
        if (t[i].mark == KB__MARK_WARN && strcmp(t[i].value, "n/a"))
            KB_ASSERT_CONTAINS(t[i].note, "incomplete run: steps 0..19 only");
    }
    char st[256];
    kb__run_status(run, st, sizeof st);
    KB_ASSERT_CONTAINS(st, "INCOMPLETE: 20 of 61 steps converged (steps 0..19)");
    KB_ASSERT_CONTAINS(st, "step 20 did not converge");
    kb__run_free(&run);
}

/* ------------------------------------------------------------ plots */

/* ------------------------------------------------------------ rigid vs deformable */

/* RMS and largest |difference| of scale * M_k against M_k (plus offset), in %
 * of the rigid curve's range, from the fixture's closed form (own loop). */
static void expected_moment_diff(int k, double scale, double offset, int n, double *rms,
                                 double *max)
{
    double lo = INFINITY, hi = -INFINITY, sdd = 0, md = 0;
    for (int i = 0; i <= n; i++) {
        double M[3];
        fixture_moments(i, n, M);
        double d = (scale * M[k] + offset) - M[k];
        sdd += d * d;
        md = fmax(md, fabs(d));
        lo = fmin(lo, M[k]);
        hi = fmax(hi, M[k]);
    }
    *rms = 100.0 * sqrt(sdd / (n + 1)) / (hi - lo);
    *max = 100.0 * md / (hi - lo);
}

/* A job as `kneebench run` writes it for a deformable study: JOB/kneebend
 * (deformable) and JOB/rigid/kneebend (its rigid baseline); rigid_steps
 * other than 0 give the baseline another number of steps. */
static void make_compare_job(const char *job, int def_rows, int rigid_steps, kb_error *err)
{
    char dir[600];
    fixture_desc def = {.deformable = 1, .rows = def_rows};
    fixture_desc rig = {.n_steps = rigid_steps};
    snprintf(dir, sizeof dir, "%s/kneebend", job);
    KB_ASSERT_OK(fixture_write_run(dir, &def, err), err);
    snprintf(dir, sizeof dir, "%s/rigid/kneebend", job);
    KB_ASSERT_OK(fixture_write_run(dir, &rig, err), err);
}

static void test_compare(void **state)
{
    (void)state;
    long live = kb_alloc_live();
    kb_error err = {0};
    char job[400], dir[600];
    tmp_path(job, sizeof job, "compare_job");
    make_compare_job(job, 0, 0, &err);
    snprintf(dir, sizeof dir, "%s/kneebend", job);
    kb__run *run = NULL;
    KB_ASSERT_OK(kb__run_load(dir, &run, &err), &err);
    assert_int_equal(run->insert_elements, 1);
    /* the per-face fields' peaks: 22 MPa on face 1 at sin(pi t) = 1 (98 deg), eqps 0.004 */
    KB_ASSERT_NEAR(run->peak_von_mises_MPa, 22.0, 1e-5);
    KB_ASSERT_NEAR(run->peak_von_mises_flexion, 98.0, 1e-9);
    KB_ASSERT_NEAR(run->max_eqps, 0.004, 1e-8);
    KB_ASSERT_NEAR(run->max_eqps_flexion, 98.0, 1e-9);

    kb__compare *c = NULL;
    KB_ASSERT_OK(kb__compare_load(run, "", &c, &err), &err);
    assert_non_null(c);
    if (c->status != KB__CMP_OK)
        print_error("absent: %s\n", c->why);
    assert_int_equal(c->status, KB__CMP_OK);
    assert_int_equal(c->n_compared, 61);
    assert_int_equal(c->n_planned, 61);
    snprintf(dir, sizeof dir, "%s/rigid/kneebend", job);
    assert_string_equal(c->rigid_dir, dir);
    /* Mx + 0.16 Nm on an 8 Nm range: RMS and largest difference are 2 % exactly */
    KB_ASSERT_NEAR(c->range_Nm[0], 8.0, 1e-12);
    KB_ASSERT_NEAR(c->rms_pct[0], 2.0, 1e-6);
    KB_ASSERT_NEAR(c->max_pct[0], 2.0, 1e-6);
    /* My * 1.02 and Mz * 1.10: 2 and 10 % of the curve's RMS over its range,
     * not of the range itself (the curves do not span 0..range) */
    double rms, max;
    expected_moment_diff(1, FIXTURE_DEF_MY_SCALE, 0, 60, &rms, &max);
    KB_ASSERT_NEAR(c->rms_pct[1], rms, 1e-9);
    KB_ASSERT_NEAR(c->max_pct[1], max, 1e-9);
    KB_ASSERT_NEAR(max, 2.0 * 6.25 / 6.0, 1e-9); /* |My| peaks at 6.25 Nm, range 6 Nm */
    expected_moment_diff(2, FIXTURE_DEF_MZ_SCALE, 0, 60, &rms, &max);
    KB_ASSERT_NEAR(c->rms_pct[2], rms, 1e-9);
    KB_ASSERT_NEAR(c->max_pct[2], 7.5, 1e-9);    /* 0.1 * 3 Nm on a 4 Nm range */
    KB_ASSERT_NEAR(c->max_pct[2], max, 1e-9);
    assert_int_equal(c->moment_mark[0], KB__MARK_PASS);
    assert_int_equal(c->moment_mark[1], KB__MARK_PASS);
    assert_int_equal(c->moment_mark[2], KB__MARK_WARN);
    /* the PF peak: + 30 N exactly as constructed, within the paper's 42 N */
    KB_ASSERT_NEAR(c->pf_rigid_N, 2701.0, 1e-9);
    KB_ASSERT_NEAR(c->pf_deformable_N, 2731.0, 1e-9);
    KB_ASSERT_NEAR(c->pf_diff_N, FIXTURE_DEF_PF_EXTRA_N, 1e-9);
    assert_int_equal(c->pf_mark, KB__MARK_PASS);
    for (int k = 0; k < 3; k++) {
        KB_ASSERT_NEAR(c->area_rigid[k], 180.0 + 50 * k, 1e-9);
        KB_ASSERT_NEAR(c->area_deformable[k], 1.25 * (180.0 + 50 * k), 1e-9);
        KB_ASSERT_NEAR(c->area_pct[k], 25.0, 1e-9);
        KB_ASSERT_NEAR(c->pmax_rigid[k], 22.0 + 5 * k, 1e-9);
        KB_ASSERT_NEAR(c->pmax_pct[k], -20.0, 1e-9);
    }
    kb__compare_row rows[24];
    int n = kb__compare_rows(c, run, rows, 24);
    assert_int_equal(n, 3 + 1 + 3 + 3 + 2);
    assert_string_equal(rows[0].difference, "RMS 2.00 %, max 2.00 % of the rigid range");
    assert_string_equal(rows[3].quantity, "Peak PF force");
    assert_string_equal(rows[3].difference, "+30 N");
    assert_string_equal(rows[4].difference, "+25.0 %");
    assert_string_equal(rows[7].difference, "-20.0 %");
    assert_string_equal(rows[10].deformable, "22.0 MPa at 98.0 deg");
    assert_string_equal(rows[11].deformable, "0.0040 at 98.0 deg");
    kb__compare_free(&c);
    assert_null(c);

    /* an incomplete deformable run: what both converged, never a PASS */
    tmp_path(job, sizeof job, "compare_incomplete");
    make_compare_job(job, 40, 0, &err);
    snprintf(dir, sizeof dir, "%s/kneebend", job);
    kb__run *part = NULL;
    KB_ASSERT_OK(kb__run_load(dir, &part, &err), &err);
    KB_ASSERT_OK(kb__compare_load(part, NULL, &c, &err), &err);
    assert_int_equal(c->status, KB__CMP_OK);
    assert_int_equal(c->n_compared, 40);
    assert_int_equal(c->moment_mark[0], KB__MARK_WARN);
    assert_int_equal(c->pf_mark, KB__MARK_WARN);
    kb__compare_free(&c);
    kb__run_free(&part);

    /* another number of steps */
    tmp_path(job, sizeof job, "compare_steps");
    make_compare_job(job, 0, 30, &err);
    snprintf(dir, sizeof dir, "%s/kneebend", job);
    KB_ASSERT_OK(kb__run_load(dir, &part, &err), &err);
    KB_ASSERT_OK(kb__compare_load(part, NULL, &c, &err), &err);
    assert_int_equal(c->status, KB__CMP_ABSENT);
    assert_null(c->rigid);
    KB_ASSERT_CONTAINS(c->why, "has 30 planned steps, this run 60");
    kb__compare_free(&c);

    /* an explicit baseline of another cycle, a deformable one, a missing one */
    snprintf(dir, sizeof dir, "%s/sitdown", job);
    fixture_desc sit = {.cycle = "sitdown"};
    KB_ASSERT_OK(fixture_write_run(dir, &sit, &err), &err);
    KB_ASSERT_OK(kb__compare_load(part, dir, &c, &err), &err);
    assert_int_equal(c->status, KB__CMP_ABSENT);
    KB_ASSERT_CONTAINS(c->why, "is of cycle 'sitdown', this run of cycle 'kneebend'");
    kb__compare_free(&c);
    snprintf(dir, sizeof dir, "%s", job); /* holds the deformable kneebend itself */
    KB_ASSERT_OK(kb__compare_load(part, dir, &c, &err), &err);
    assert_int_equal(c->status, KB__CMP_ABSENT);
    KB_ASSERT_CONTAINS(c->why, "is itself a deformable run (insert volume of 1 elements)");
    kb__compare_free(&c);
    tmp_path(dir, sizeof dir, "compare_nothing_here");
    KB_ASSERT_OK(kb_mkdir_p(dir, &err), &err);
    KB_ASSERT_OK(kb__compare_load(part, dir, &c, &err), &err);
    assert_int_equal(c->status, KB__CMP_ABSENT);
    KB_ASSERT_CONTAINS(c->why, "no rigid baseline for cycle kneebend in");
    kb__compare_free(&c);
    kb__run_free(&part);

    /* no baseline where `kneebench run` puts it */
    tmp_path(dir, sizeof dir, "compare_alone/kneebend");
    fixture_desc def = {.deformable = 1};
    KB_ASSERT_OK(fixture_write_run(dir, &def, &err), &err);
    KB_ASSERT_OK(kb__run_load(dir, &part, &err), &err);
    KB_ASSERT_OK(kb__compare_load(part, NULL, &c, &err), &err);
    assert_int_equal(c->status, KB__CMP_ABSENT);
    KB_ASSERT_CONTAINS(c->why, "compare_alone/rigid/kneebend/state.h5 does not exist");
    kb__compare_free(&c);
    kb__run_free(&part);

    /* a rigid run: nothing to compare, unless a baseline was asked for */
    tmp_path(dir, sizeof dir, "compare_job/rigid/kneebend");
    KB_ASSERT_OK(kb__run_load(dir, &part, &err), &err);
    assert_int_equal(part->insert_elements, 0);
    assert_true(isnan(part->peak_von_mises_MPa));
    KB_ASSERT_OK(kb__compare_load(part, NULL, &c, &err), &err);
    assert_null(c);
    KB_ASSERT_OK(kb__compare_load(part, dir, &c, &err), &err);
    assert_int_equal(c->status, KB__CMP_ABSENT);
    KB_ASSERT_CONTAINS(c->why, "is a rigid run");
    kb__compare_free(&c);
    kb__run_free(&part);

    /* undefined numbers: a flat rigid curve has no range */
    kb_step_state a[3], b[3];
    memset(a, 0, sizeof a);
    memset(b, 0, sizeof b);
    for (int i = 0; i < 3; i++) {
        a[i].reason = b[i].reason = 1;
        a[i].M[0] = 1.0;
        b[i].M[0] = 1.5;
        a[i].M[1] = i;
        b[i].M[1] = 1.02 * i;
    }
    kb__compare h;
    memset(&h, 0, sizeof h);
    kb__compare_compute(a, b, 3, 3, 0, &h);
    assert_true(isnan(h.rms_pct[0]) && isnan(h.max_pct[0]));
    assert_int_equal(h.moment_mark[0], KB__MARK_NA);
    assert_true(isnan(h.pf_diff_N));          /* no patella */
    assert_int_equal(h.pf_mark, KB__MARK_NA);
    /* My = 0, 1, 2 scaled by 1.02: differences 0, 0.02, 0.04 on a range of 2 */
    KB_ASSERT_NEAR(h.rms_pct[1], 100.0 * sqrt((0.02 * 0.02 + 0.04 * 0.04) / 3) / 2.0, 1e-9);
    KB_ASSERT_NEAR(h.max_pct[1], 2.0, 1e-9);

    kb__run_free(&run);
    assert_int_equal(kb_alloc_live(), live);
}

/* The colour of pixel (x, y) of an RGB24 cairo image surface. */
static kb__rgb surface_pixel(cairo_surface_t *s, int x, int y)
{
    cairo_surface_flush(s);
    const uint32_t *row = (const uint32_t *)(cairo_image_surface_get_data(s) +
                                             (size_t)y * cairo_image_surface_get_stride(s));
    uint32_t v = row[x];
    return (kb__rgb){(uint8_t)(v >> 16), (uint8_t)(v >> 8), (uint8_t)v};
}

/* The vector plot rasterised: the series colour in the middle column, the
 * band's tint, white corners, the red banner; a figure without panels fails. */
static void test_plot_pixels(void **state)
{
    (void)state;
    long live = kb_alloc_live();
    kb_error err = {0};
    kb__plotter pl;
    KB_ASSERT_OK(kb__plotter_open(&pl, NULL, &err), &err);
    double x[2] = {0, 100}, y[2] = {0, 4};
    kb__panel p;
    memset(&p, 0, sizeof p);
    p.title = "a line";
    p.xlabel = "cycle (%)";
    p.ylabel = "force (N)";
    p.fix_x = 1;
    p.x_hi = 100;
    p.series[0] = (kb__series){x, y, 2, 0, 0, "line"};
    p.n_series = 1;
    p.bands[0] = (kb__band){2, 3, "band"};
    p.n_bands = 1;
    kb__figure f = {&p, 1, 1, 600, 400, "SYNTHETIC"};
    cairo_surface_t *img = cairo_image_surface_create(CAIRO_FORMAT_RGB24, 600, 400);
    cairo_t *cr = cairo_create(img);
    KB_ASSERT_OK(kb__plot_draw(&pl, &f, cr, &err), &err);
    /* find the series colour (palette 0) somewhere in the middle column, and
     * the band's tint above it; the corners stay white */
    kb__rgb blue = kb__palette(0);
    int found_line = 0, found_band = 0;
    for (int yy = 0; yy < 400; yy++) {
        kb__rgb c = surface_pixel(img, 300, yy);
        if (abs(c.r - blue.r) < 40 && abs(c.g - blue.g) < 40 && abs(c.b - blue.b) < 40)
            found_line = 1;
        if (c.g > c.r + 20 && c.g > 200 && c.b > 200 && c.r < 235)
            found_band = 1;
    }
    assert_true(found_line);
    assert_true(found_band);
    kb__rgb corner = surface_pixel(img, 2, 398);
    assert_true(corner.r == 255 && corner.g == 255 && corner.b == 255);
    /* the banner is red ink in the top right */
    int red = 0;
    for (int yy = 0; yy < 20; yy++)
        for (int xx = 500; xx < 600; xx++) {
            kb__rgb c = surface_pixel(img, xx, yy);
            red |= c.r > 150 && c.g < 100 && c.b < 100;
        }
    assert_true(red);
    kb__figure bad = {&p, 0, 1, 600, 400, NULL};
    KB_ASSERT_STATUS(kb__plot_draw(&pl, &bad, cr, &err), KB_EINPUT, &err);
    cairo_destroy(cr);
    cairo_surface_destroy(img);
    kb__plotter_close(&pl);
    assert_int_equal(kb_alloc_live(), live);
}

/* The points of an SVG path's d attribute made of M/L/Z commands only. */
static int path_points(const char *d, double *xy, int cap)
{
    int n = 0;
    while (*d) {
        while (*d == ' ' || *d == 'M' || *d == 'L')
            d++;
        if (*d == 'Z' || !*d)
            break;
        char *end;
        double x = strtod(d, &end), y = strtod(end, &end);
        if (end == d || n == cap)
            return -1;
        xy[2 * n] = x;
        xy[2 * n + 1] = y;
        n++;
        d = end;
    }
    return n;
}

/* The d attributes of the SVG's paths whose style has the given stroke
 * colour, in document order (xmlFree each). */
static int stroked_paths(xmlDocPtr doc, kb__rgb c, char **d, int cap)
{
    char colour[160], xp[256];
    /* cairo prints each channel as 100 * c / 255 with %f, trailing zeros cut */
    char ch[3][32];
    const uint8_t v[3] = {c.r, c.g, c.b};
    for (int k = 0; k < 3; k++) {
        snprintf(ch[k], sizeof ch[k], "%f", 100.0 * v[k] / 255.0);
        char *e = ch[k] + strlen(ch[k]) - 1;
        while (*e == '0')
            *e-- = '\0';
        if (*e == '.')
            *e = '\0';
    }
    snprintf(colour, sizeof colour, "stroke:rgb(%s%%,%s%%,%s%%)", ch[0], ch[1], ch[2]);
    snprintf(xp, sizeof xp, "//svg:path[contains(@style, '%s')]", colour);
    xmlXPathContextPtr x = xmlXPathNewContext(doc);
    xmlXPathRegisterNs(x, BAD_CAST "svg", BAD_CAST "http://www.w3.org/2000/svg");
    xmlXPathObjectPtr r = xmlXPathEvalExpression(BAD_CAST xp, x);
    int n = 0;
    for (int i = 0; r && r->nodesetval && i < r->nodesetval->nodeNr && n < cap; i++)
        d[n++] = (char *)xmlGetProp(r->nodesetval->nodeTab[i], BAD_CAST "d");
    xmlXPathFreeObject(r);
    xmlXPathFreeContext(x);
    return n;
}

/* An SVG plot is well-formed XML (libxml2, no recovery) of the figure's
 * size, and its curve passes through the data: each point of the series,
 * mapped through the axes frame found in the same file (x 0..100, y ticks
 * 0..10), is a vertex of the curve's path within 0.01 px. */
static void test_plot_svg(void **state)
{
    (void)state;
    kb_error err = {0};
    char dir[256], path[300];
    snprintf(dir, sizeof dir, "%s/tests/report/svg-%ld", KB_BINARY_DIR, (long)getpid());
    KB_ASSERT_OK(kb_mkdir_p(dir, &err), &err);
    snprintf(path, sizeof path, "%s/plot.svg", dir);
    kb__plotter pl;
    KB_ASSERT_OK(kb__plotter_open(&pl, NULL, &err), &err);
    const double x[5] = {0, 25, 50, 75, 100}, y[5] = {0, 10, 5, 2.5, 7.5};
    kb__panel p;
    memset(&p, 0, sizeof p);
    p.title = "points <&> at known places";   /* markup characters must be escaped (glyphs are paths) */
    p.xlabel = "cycle (%)";
    p.ylabel = "force (N)";
    p.fix_x = 1;
    p.x_hi = 100;
    p.zero_y = 1;
    p.series[0] = (kb__series){x, y, 5, 0, 0, "data"};
    p.n_series = 1;
    kb__figure f = {&p, 1, 1, 640, 360, NULL};
    KB_ASSERT_OK(kb__plot_write(&pl, &f, path, &err), &err);
    kb__plotter_close(&pl);

    xmlDocPtr doc = xmlReadFile(path, NULL, XML_PARSE_NONET);
    assert_non_null(doc);
    xmlNodePtr root = xmlDocGetRootElement(doc);
    assert_string_equal((const char *)root->name, "svg");
    xmlChar *w = xmlGetProp(root, BAD_CAST "width"), *h = xmlGetProp(root, BAD_CAST "height");
    assert_string_equal((const char *)w, "640px");
    assert_string_equal((const char *)h, "360px");
    xmlFree(w);
    xmlFree(h);

    char *frames[4], *curves[4];
    int nf = stroked_paths(doc, (kb__rgb){90, 90, 90}, frames, 4);
    int nc = stroked_paths(doc, kb__palette(0), curves, 4);
    assert_int_equal(nf, 1);       /* the axes frame */
    assert_int_equal(nc, 2);       /* the legend sample, then the curve */
    double fr[2 * 8], cv[2 * 8];
    assert_int_equal(path_points(frames[0], fr, 8), 4);
    assert_int_equal(path_points(curves[1], cv, 8), 5);
    const double x0 = fr[0], y0 = fr[1], x1 = fr[4], y1 = fr[5];
    assert_true(x1 - x0 > 300 && y1 - y0 > 150);
    for (int i = 0; i < 5; i++) {
        KB_ASSERT_NEAR(cv[2 * i], x0 + x[i] / 100.0 * (x1 - x0), 0.01);
        KB_ASSERT_NEAR(cv[2 * i + 1], y1 - y[i] / 10.0 * (y1 - y0), 0.01);
    }
    for (int i = 0; i < nf; i++)
        xmlFree(frames[i]);
    for (int i = 0; i < nc; i++)
        xmlFree(curves[i]);
    xmlFreeDoc(doc);
    KB_ASSERT_OK(kb_remove_tree(dir, &err), &err);
}

int main(void)
{
    snprintf(tmp_root, sizeof tmp_root, "%s/tests/report/unit-%ld", KB_BINARY_DIR, (long)getpid());
    kb_error err = {0};
    if (kb_mkdir_p(tmp_root, &err)) {
        fprintf(stderr, "%s\n", err.message);
        return 1;
    }
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_nice_ticks),
        cmocka_unit_test(test_log_ticks),
        cmocka_unit_test(test_template),
        cmocka_unit_test(test_builtin_template_syntax),
        cmocka_unit_test(test_metrics),
        cmocka_unit_test(test_params),
        cmocka_unit_test(test_verify_csv),
        cmocka_unit_test(test_verify_csv_written),
        cmocka_unit_test(test_run_and_manifest),
        cmocka_unit_test(test_targets),
        cmocka_unit_test(test_compare),
        cmocka_unit_test(test_plot_pixels),
        cmocka_unit_test(test_plot_svg),
    };
    int failed = cmocka_run_group_tests(tests, NULL, NULL);
    if (!failed)
        kb_remove_tree(tmp_root, NULL);
    return failed;
}
