/* test_report_output.c - whole reports from fixture runs: the HTML is
 * well-formed XML and references only existing local files; pdfinfo and
 * pdftotext find the pages, section titles and the numbers of the state
 * files; synthetic and incomplete runs say so on the first page; equal
 * inputs give equal bytes; a failure leaves no report behind.
 *
 * With --site DIR it only builds the report the headless-Chromium checks
 * load (DIR/job/report.html; the fixture for chromium_check.sh). */
#define _POSIX_C_SOURCE 200809L
#include "kb_test.h"

#include <dirent.h>
#include <stdlib.h>
#include <sys/stat.h>
#include <unistd.h>

#include <libxml/parser.h>
#include <libxml/xpath.h>

#include "kb_report.h"
#include "kb_report_internal.h"
#include "kb_state.h"
#include "kb_util.h"
#include "report_fixture.h"

#define DATE 1700000000LL /* 2023-11-14 22:13:20 UTC */

/* snprintf into an array that fails the test instead of truncating. */
#define FMT(buf, ...) assert_true(snprintf(buf, sizeof buf, __VA_ARGS__) < (int)sizeof buf)

static char tmp_root[512];

static void path_of(char *buf, size_t size, const char *a, const char *b)
{
    assert_true(snprintf(buf, size, "%s/%s%s%s", tmp_root, a, b ? "/" : "", b ? b : "") < (int)size);
}

static int exists(const char *path)
{
    struct stat st;
    return stat(path, &st) == 0;
}

/* not inlined: GCC 12 at -O3 then takes the returned heap text for the
 * local pointer variable and warns of a dangling pointer */
__attribute__((noinline)) static char *slurp(const char *path)
{
    char *text = NULL;
    kb_error err = {0};
    KB_ASSERT_OK(kb_read_file(path, &text, NULL, &err), &err);
    return text;
}

/* Output of a shell command (poppler tools), NUL-terminated, caller frees. */
static char *run_cmd(const char *cmd)
{
    FILE *p = popen(cmd, "r");
    assert_non_null(p);
    size_t cap = 1 << 16, len = 0;
    char *buf = malloc(cap);
    assert_non_null(buf);
    size_t n;
    while ((n = fread(buf + len, 1, cap - len - 1, p)) > 0) {
        len += n;
        if (cap - len < 4096) {
            cap *= 2;
            buf = realloc(buf, cap);
            assert_non_null(buf);
        }
    }
    buf[len] = '\0';
    int status = pclose(p);
    if (status != 0)
        print_error("command failed (%d): %s\n%s\n", status, cmd, buf);
    assert_int_equal(status, 0);
    return buf;
}

static int pdf_pages(const char *pdf)
{
    char cmd[1200];
    FMT(cmd, "TZ=UTC pdfinfo '%s'", pdf);
    char *out = run_cmd(cmd);
    const char *p = strstr(out, "Pages:");
    assert_non_null(p);
    int pages = atoi(p + 6);
    free(out);
    return pages;
}

/* The text of pages first..last (0: all) with every run of white space
 * (line breaks of wrapped paragraphs included) squashed to one space. */
static char *pdf_text(const char *pdf, int first, int last)
{
    char cmd[1200];
    if (first > 0)
        FMT(cmd, "pdftotext -f %d -l %d '%s' -", first, last, pdf);
    else
        FMT(cmd, "pdftotext '%s' -", pdf);
    char *text = run_cmd(cmd), *w = text;
    for (const char *r = text; *r; r++) {
        int space = *r == ' ' || *r == '\n' || *r == '\f' || *r == '\t';
        if (space && (w == text || w[-1] == ' '))
            continue;
        *w++ = space ? ' ' : *r;
    }
    *w = '\0';
    return text;
}

/* ------------------------------------------------------------ HTML checks */

static int xml_errors;

static void count_error(void *ctx, const xmlError *e)
{
    (void)ctx;
    xml_errors++;
    print_error("report.html:%d: %s", e->line, e->message);
}

/* Parses dir/report.html as XML (well-formedness) and checks every src,
 * href and poster: a local file that exists under dir, or #id of an element
 * that exists; never a URL. Returns the number of references. */
static int check_html(const char *dir)
{
    char path[1200];
    FMT(path, "%s/report.html", dir);
    char *html = slurp(path);
    assert_null(strstr(html, "http://"));
    assert_null(strstr(html, "https://"));
    xml_errors = 0;
    xmlSetStructuredErrorFunc(NULL, (xmlStructuredErrorFunc)count_error);
    xmlDocPtr doc = xmlReadMemory(html, (int)strlen(html), path, "UTF-8", XML_PARSE_NONET);
    xmlSetStructuredErrorFunc(NULL, NULL);
    assert_non_null(doc);
    assert_int_equal(xml_errors, 0);
    xmlXPathContextPtr xc = xmlXPathNewContext(doc);
    xmlXPathObjectPtr refs = xmlXPathEvalExpression((const xmlChar *)"//@src | //@href | //@poster", xc);
    assert_non_null(refs);
    int n = refs->nodesetval ? refs->nodesetval->nodeNr : 0;
    for (int i = 0; i < n; i++) {
        xmlChar *v = xmlNodeGetContent(refs->nodesetval->nodeTab[i]);
        const char *ref = (const char *)v;
        assert_null(strstr(ref, "://"));
        assert_true(strncmp(ref, "//", 2) != 0);
        assert_true(ref[0] != '/');
        if (ref[0] == '#') {
            char q[300];
            FMT(q, "//*[@id='%s']", ref + 1);
            xmlXPathObjectPtr t = xmlXPathEvalExpression((const xmlChar *)q, xc);
            if (!t || !t->nodesetval || t->nodesetval->nodeNr != 1)
                print_error("anchor %s has no element\n", ref);
            assert_true(t && t->nodesetval && t->nodesetval->nodeNr == 1);
            xmlXPathFreeObject(t);
        } else {
            char file[1600];
            FMT(file, "%s/%s", dir, ref);
            if (!exists(file))
                print_error("report.html references %s, which does not exist\n", file);
            assert_true(exists(file));
            assert_non_null(strstr(ref, "assets/"));
        }
        xmlFree(v);
    }
    xmlXPathFreeObject(refs);
    xmlXPathFreeContext(xc);
    xmlFreeDoc(doc);
    FMT(path, "%s/assets/report.css", dir);
    char *css = slurp(path);
    assert_null(strstr(css, "url("));
    assert_null(strstr(css, "@import"));
    kb_free(css);
    kb_free(html);
    return n;
}

static void assert_no_tmp_left(const char *dir)
{
    DIR *d = opendir(dir);
    assert_non_null(d);
    struct dirent *e;
    while ((e = readdir(d)) != NULL)
        if (!strncmp(e->d_name, ".report.tmp", 11)) {
            print_error("left behind: %s/%s\n", dir, e->d_name);
            fail();
        }
    closedir(d);
}

/* ------------------------------------------------------------ expected numbers */

typedef struct expected {
    char peak_pf[32], peak_bw[32], rmse[3][32], r[3][32], converged[64];
} expected;

/* The numbers the report must print, computed here from the state file
 * (independently of report/: own loops and formats). */
static void expected_from_state(const char *run_dir, expected *x)
{
    kb_error err = {0};
    kb_state_reader *rd = NULL;
    KB_ASSERT_OK(kb_state_reader_open(run_dir, &rd, &err), &err);
    int n = kb_state_reader_steps(rd);
    double peak = 0, sdd[3] = {0}, sx[3] = {0}, sy[3] = {0}, sxx[3] = {0}, syy[3] = {0}, sxy[3] = {0};
    for (int i = 0; i < n; i++) {
        kb_step_state s;
        KB_ASSERT_OK(kb_state_reader_read_step(rd, i, &s, &err), &err);
        double pf = sqrt(s.F_pf[0] * s.F_pf[0] + s.F_pf[1] * s.F_pf[1] + s.F_pf[2] * s.F_pf[2]);
        if (pf > peak)
            peak = pf;
        for (int k = 0; k < 3; k++) {
            double a = s.M[k], b = s.Mref[k];
            sdd[k] += (a - b) * (a - b);
            sx[k] += a;
            sy[k] += b;
            sxx[k] += a * a;
            syy[k] += b * b;
            sxy[k] += a * b;
        }
    }
    snprintf(x->peak_pf, sizeof x->peak_pf, "%.0f N", peak);
    snprintf(x->peak_bw, sizeof x->peak_bw, "%.2f BW", peak / kb_state_reader_info(rd)->body_weight_N);
    for (int k = 0; k < 3; k++) {
        double cov = sxy[k] / n - sx[k] * sy[k] / n / n;
        double vx = sxx[k] / n - sx[k] * sx[k] / n / n, vy = syy[k] / n - sy[k] * sy[k] / n / n;
        snprintf(x->rmse[k], sizeof x->rmse[k], "%.2f Nm", sqrt(sdd[k] / n));
        snprintf(x->r[k], sizeof x->r[k], "%.3f", cov / sqrt(vx * vy));
    }
    snprintf(x->converged, sizeof x->converged, "%d of %d steps converged", n,
             kb_state_reader_info(rd)->n_steps + 1);
    kb_state_reader_destroy(&rd);
}

/* ------------------------------------------------------------ fixtures */

static void make_job(const char *job, int synthetic)
{
    kb_error err = {0};
    char dir[1200];
    fixture_desc kneebend = {.cycle = "kneebend", .render = 1, .n_videos = 2, .synthetic = synthetic};
    fixture_desc sitdown = {.cycle = "sitdown", .render = 1, .n_videos = 1, .peak_pf_N = 2950,
                            .synthetic = synthetic};
    FMT(dir, "%s/kneebend", job);
    KB_ASSERT_OK(fixture_write_run(dir, &kneebend, &err), &err);
    FMT(dir, "%s/sitdown", job);
    KB_ASSERT_OK(fixture_write_run(dir, &sitdown, &err), &err);
    KB_ASSERT_OK(fixture_write_verify(job, &err), &err);
}

static const char *const section_titles[] = {
    "1 Summary", "2 Model and parameters", "3 Load data and provenance", "4 Results per cycle",
    "6 Verification", "7 Solver statistics and wall times", "8 Reproducibility",
};

/* ------------------------------------------------------------ tests */

/* The plots of report.pdf are vector paths: the only raster images in it
 * (pdfimages -list) are the n_keyframes key frames, each the fixture's
 * 320x180 PNG, yet the page of Figure 1 rasterised by poppler shows the
 * moment curve in the palette's first colour. */
static void pdf_plots_are_vectors(const char *pdf, int pages, int n_keyframes)
{
    char cmd[1600];
    FMT(cmd, "pdfimages -list '%s'", pdf);
    char *list = run_cmd(cmd);
    int n_images = 0, line_no = 0;
    for (char *line = strtok(list, "\n"); line; line = strtok(NULL, "\n"))
        if (++line_no > 2) { /* two header lines */
            int page, num, w, h;
            char type[16];
            assert_int_equal(sscanf(line, "%d %d %15s %d %d", &page, &num, type, &w, &h), 5);
            if (w != 320 || h != 180)
                print_error("a raster image of %dx%d on page %d: a plot embedded as pixels?\n", w, h, page);
            assert_int_equal(w, 320);
            assert_int_equal(h, 180);
            n_images++;
        }
    free(list);
    assert_int_equal(n_images, n_keyframes);
    int fig_page = 0;
    for (int pg = 1; pg <= pages && !fig_page; pg++) {
        char *t = pdf_text(pdf, pg, pg);
        if (strstr(t, "Figure 1. "))
            fig_page = pg;
        free(t);
    }
    assert_true(fig_page > 0);
    char png[1500];
    FMT(png, "%s.fig", pdf);
    FMT(cmd, "pdftoppm -f %d -l %d -r 100 -png -singlefile '%s' '%s'", fig_page, fig_page, pdf, png);
    free(run_cmd(cmd));
    FMT(png, "%s.fig.png", pdf);
    cairo_surface_t *img = cairo_image_surface_create_from_png(png);
    assert_int_equal(cairo_surface_status(img), CAIRO_STATUS_SUCCESS);
    kb__rgb blue = kb__palette(0);
    int w = cairo_image_surface_get_width(img), h = cairo_image_surface_get_height(img), n_blue = 0;
    for (int y = 0; y < h; y++) {
        const uint32_t *row = (const uint32_t *)(cairo_image_surface_get_data(img) +
                                                 (size_t)y * cairo_image_surface_get_stride(img));
        for (int x = 0; x < w; x++) {
            int r = (row[x] >> 16) & 255, g = (row[x] >> 8) & 255, b = row[x] & 255;
            n_blue += abs(r - blue.r) < 30 && abs(g - blue.g) < 30 && abs(b - blue.b) < 30;
        }
    }
    cairo_surface_destroy(img);
    unlink(png);
    if (n_blue < 300)
        print_error("page %d of %s: %d pixels of the curve colour\n", fig_page, pdf, n_blue);
    assert_true(n_blue >= 300);
}

static void test_measured_job(void **state)
{
    (void)state;
    long live = kb_alloc_live();
    kb_error err = {0};
    char job[1200], path[1400];
    path_of(job, sizeof job, "measured", NULL);
    make_job(job, 0);
    kb_report_desc desc = {.creation_time = DATE, .command_line = "kneebench report measured"};
    kb_report_result res;
    KB_ASSERT_OK(kb_report_build(job, &desc, NULL, &res, &err), &err);
    assert_int_equal(kb_alloc_live(), live);
    assert_int_equal(res.n_runs, 2);
    assert_int_equal(res.n_plots, 14);
    assert_int_equal(res.n_media, 2 * 4 + 1 * 4);
    assert_int_equal(res.any_synthetic, 0);
    assert_int_equal(res.any_incomplete, 0);
    FMT(path, "%s/report.html", job);
    assert_string_equal(res.html_path, path);
    FMT(path, "%s/report.pdf", job);
    assert_string_equal(res.pdf_path, path);
    assert_no_tmp_left(job);

    /* HTML: well formed, local references only, every section, the media */
    int refs = check_html(job);
    assert_true(refs >= 14 + 12 + 1);
    FMT(path, "%s/report.html", job);
    char *html = slurp(path);
    for (size_t i = 0; i < sizeof section_titles / sizeof section_titles[0]; i++)
        KB_ASSERT_CONTAINS(html, section_titles[i] + 2);
    KB_ASSERT_CONTAINS(html, "<h2>5 Validation metrics</h2>");
    KB_ASSERT_CONTAINS(html, "<title>kneebench validation report");
    KB_ASSERT_CONTAINS(html, "src=\"assets/kneebend/insert.mp4\"");
    KB_ASSERT_CONTAINS(html, "src=\"assets/sitdown/insert.mp4\"");
    KB_ASSERT_CONTAINS(html, "poster=\"assets/kneebend/keyframe_insert_max_flexion.png\"");
    KB_ASSERT_CONTAINS(html, "src=\"assets/kneebend/moments.svg\"");
    KB_ASSERT_CONTAINS(html, "materials.pe_youngs_modulus_MPa");
    KB_ASSERT_CONTAINS(html, "2 of 3 judged checks passed; 1 reported only");
    KB_ASSERT_CONTAINS(html, "Jacobian vs finite differences, max rel. error");
    KB_ASSERT_CONTAINS(html, "kneebench report measured");
    assert_null(strstr(html, "SYNTHETIC"));
    assert_null(strstr(html, "INCOMPLETE"));
    assert_null(strstr(html, "Not rendered"));
    assert_null(strstr(html, "Rigid vs deformable insert")); /* rigid runs only */
    /* the kneebend section comes before the sitdown one (pipeline order) */
    assert_true(strstr(html, "id=\"run-kneebend\"") < strstr(html, "id=\"run-sitdown\""));
    kb_free(html);

    /* PDF: pages, fonts, titles and the numbers of the state files */
    FMT(path, "%s/report.pdf", job);
    int pages = pdf_pages(path);
    assert_int_equal(pages, res.pdf_pages);
    assert_true(pages >= 8);
    char cmd[1600];
    FMT(cmd, "pdffonts '%s'", path);
    char *fonts = run_cmd(cmd);
    KB_ASSERT_CONTAINS(fonts, "DejaVuSans ");
    KB_ASSERT_CONTAINS(fonts, "DejaVuSans-Bold");
    int n_fonts = 0; /* every font line says embedded (emb) and subset (sub): "yes yes" */
    for (char *line = strtok(fonts, "\n"); line; line = strtok(NULL, "\n"))
        if (strstr(line, "DejaVu")) {
            KB_ASSERT_CONTAINS(line, " yes yes ");
            n_fonts++;
        }
    assert_int_equal(n_fonts, 2);
    free(fonts);
    pdf_plots_are_vectors(path, pages, 2 * 3 + 1 * 3);
    char *text = pdf_text(path, 0, 0);
    for (size_t i = 0; i < sizeof section_titles / sizeof section_titles[0]; i++)
        KB_ASSERT_CONTAINS(text, section_titles[i]);
    KB_ASSERT_CONTAINS(text, "5 Validation metrics");
    assert_null(strstr(text, "SYNTHETIC"));
    static const char *const runs[2] = {"kneebend", "sitdown"};
    for (int k = 0; k < 2; k++) {
        expected x;
        char run_dir[1300];
        FMT(run_dir, "%s/%s", job, runs[k]);
        expected_from_state(run_dir, &x);
        KB_ASSERT_CONTAINS(text, x.peak_pf);
        KB_ASSERT_CONTAINS(text, x.peak_bw);
        KB_ASSERT_CONTAINS(text, x.converged);
        for (int a = 0; a < 3; a++) {
            KB_ASSERT_CONTAINS(text, x.rmse[a]);
            KB_ASSERT_CONTAINS(text, x.r[a]);
        }
    }
    KB_ASSERT_CONTAINS(text, "2701 N");  /* the fixtures' peaks, as a cross-check */
    KB_ASSERT_CONTAINS(text, "2950 N");
    KB_ASSERT_CONTAINS(text, "materials.pe_youngs_modulus_MPa");
    KB_ASSERT_CONTAINS(text, FIXTURE_MODULUS_MPA);
    KB_ASSERT_CONTAINS(text, "N/mm");
    KB_ASSERT_CONTAINS(text, "2 of 3 judged checks passed");
    KB_ASSERT_CONTAINS(text, "f1x7u2e0ab12");        /* the git revision of the state */
    KB_ASSERT_CONTAINS(text, "00c0ffee12345678");    /* the load hash */
    KB_ASSERT_CONTAINS(text, "Trepczynski");
    KB_ASSERT_CONTAINS(text, "PASS");
    KB_ASSERT_CONTAINS(text, "Key frames");
    char last[32];
    FMT(last, "page %d of %d", pages, pages);
    KB_ASSERT_CONTAINS(text, last);
    free(text);
    FMT(cmd, "TZ=UTC pdfinfo '%s'", path);
    char *info = run_cmd(cmd);
    KB_ASSERT_CONTAINS(info, "Nov 14 22:13:20 2023");
    KB_ASSERT_CONTAINS(info, "A4");
    free(info);
}

static void test_synthetic_incomplete_run(void **state)
{
    (void)state;
    long live = kb_alloc_live();
    kb_error err = {0};
    char run[1200], path[1400];
    path_of(run, sizeof run, "synthetic_incomplete", NULL);
    fixture_desc fd = {.synthetic = 1, .rows = 25};
    KB_ASSERT_OK(fixture_write_run(run, &fd, &err), &err);
    kb_report_desc desc = {.creation_time = DATE};
    kb_report_result res;
    KB_ASSERT_OK(kb_report_build(run, &desc, NULL, &res, &err), &err);
    assert_int_equal(kb_alloc_live(), live);
    assert_int_equal(res.any_synthetic, 1);
    assert_int_equal(res.any_incomplete, 1);
    assert_int_equal(res.n_media, 0);
    check_html(run);

    /* first screen of the HTML: title and banners before the first section */
    FMT(path, "%s/report.html", run);
    char *html = slurp(path);
    const char *main_start = strstr(html, "<main>");
    assert_non_null(main_start);
    const char *syn = strstr(html, "id=\"synthetic-banner\"");
    const char *inc = strstr(html, "id=\"incomplete-banner\"");
    assert_true(syn && syn < main_start);
    assert_true(inc && inc < main_start);
    KB_ASSERT_CONTAINS(html, "<title>kneebench plausibility report (SYNTHETIC loads)");
    KB_ASSERT_CONTAINS(html, "synthetic stand-in shaped after published peaks, not measured data");
    KB_ASSERT_CONTAINS(html, "INCOMPLETE: 25 of 61 steps converged (steps 0..24)");
    KB_ASSERT_CONTAINS(html, "Not rendered");
    KB_ASSERT_CONTAINS(html, "Verify was not run");
    KB_ASSERT_CONTAINS(html, "Comparison metrics (not a validation: synthetic loads)");
    assert_null(strstr(html, "Validation metrics"));
    assert_null(strstr(html, ">PASS<")); /* partial peaks are never a pass */
    kb_free(html);

    FMT(path, "%s/report.pdf", run);
    char *first = pdf_text(path, 1, 1);
    KB_ASSERT_CONTAINS(first, "SYNTHETIC LOADS");
    KB_ASSERT_CONTAINS(first, "synthetic stand-in shaped after published peaks, not measured");
    KB_ASSERT_CONTAINS(first, "INCOMPLETE");
    KB_ASSERT_CONTAINS(first, "plausibility report");
    free(first);
    char *text = pdf_text(path, 0, 0);
    expected x;
    expected_from_state(run, &x);
    KB_ASSERT_CONTAINS(text, x.converged);
    KB_ASSERT_CONTAINS(text, x.peak_pf);
    KB_ASSERT_CONTAINS(text, "Not rendered");
    KB_ASSERT_CONTAINS(text, "Verify was not run");
    KB_ASSERT_CONTAINS(text, "not a validation");
    assert_null(strstr(text, "Validation metrics"));
    free(text);
}

static int same_file(const char *a, const char *b)
{
    char *x = slurp(a), *y = slurp(b);
    int same = !strcmp(x, y);
    kb_free(x);
    kb_free(y);
    return same;
}

static int same_bytes(const char *a, const char *b)
{
    char *x = NULL, *y = NULL;
    size_t nx = 0, ny = 0;
    kb_error err = {0};
    KB_ASSERT_OK(kb_read_file(a, &x, &nx, &err), &err);
    KB_ASSERT_OK(kb_read_file(b, &y, &ny, &err), &err);
    int same = nx == ny && !memcmp(x, y, nx);
    kb_free(x);
    kb_free(y);
    return same;
}

static void test_reproducible(void **state)
{
    (void)state;
    kb_error err = {0};
    char job[1200], out[2][1200], a[1400], b[1400];
    path_of(job, sizeof job, "repro", NULL);
    make_job(job, 1);
    for (int k = 0; k < 2; k++) {
        FMT(out[k], "%s/out%d", job, k);
        KB_ASSERT_OK(kb_mkdir_p(out[k], &err), &err);
        kb_report_desc desc = {.creation_time = DATE};
        KB_ASSERT_OK(kb_report_build(job, &desc, out[k], NULL, &err), &err);
    }
    static const char *const files[] = {"report.pdf", "report.html", "assets/kneebend/moments.svg",
                                        "assets/sitdown/patella.svg", "assets/report.css"};
    for (size_t i = 0; i < sizeof files / sizeof files[0]; i++) {
        FMT(a, "%s/%s", out[0], files[i]);
        FMT(b, "%s/%s", out[1], files[i]);
        if (!same_bytes(a, b))
            print_error("%s differs between two builds of the same job\n", files[i]);
        assert_true(same_bytes(a, b));
    }
    /* SOURCE_DATE_EPOCH sets the date when the caller gives none */
    setenv("SOURCE_DATE_EPOCH", "1600000000", 1);
    KB_ASSERT_OK(kb_report_build(job, NULL, out[0], NULL, &err), &err);
    FMT(a, "TZ=UTC pdfinfo '%s/report.pdf'", out[0]);
    char *info = run_cmd(a);
    KB_ASSERT_CONTAINS(info, "Sep 13 12:26:40 2020");
    free(info);
    setenv("SOURCE_DATE_EPOCH", "yesterday", 1);
    KB_ASSERT_STATUS(kb_report_build(job, NULL, out[0], NULL, &err), KB_EINPUT, &err);
    KB_ASSERT_CONTAINS(err.message, "SOURCE_DATE_EPOCH 'yesterday'");
    unsetenv("SOURCE_DATE_EPOCH");
}

static void test_failure_is_atomic(void **state)
{
    (void)state;
    long live = kb_alloc_live();
    kb_error err = {0};
    char job[1200], tdir[1200], html[1400], copy[1400], path[1400];
    path_of(job, sizeof job, "atomic", NULL);
    fixture_desc fd = {0};
    FMT(path, "%s/kneebend", job);
    KB_ASSERT_OK(fixture_write_run(path, &fd, &err), &err);
    kb_report_desc desc = {.creation_time = DATE};
    KB_ASSERT_OK(kb_report_build(job, &desc, NULL, NULL, &err), &err);
    FMT(html, "%s/report.html", job);
    FMT(copy, "%s/before.html", tmp_root);
    char *before = slurp(html);
    KB_ASSERT_OK(kb_write_file(copy, before, strlen(before), &err), &err);
    kb_free(before);

    /* a broken template: the error names it and its line; nothing changes */
    path_of(tdir, sizeof tdir, "broken_templates", NULL);
    KB_ASSERT_OK(kb_mkdir_p(tdir, &err), &err);
    FMT(path, "%s/report.html", tdir);
    static const char broken[] = "<html>\n<body>\n{{#runs}}\n<p>{{cycle}}</p>\n</body></html>\n";
    KB_ASSERT_OK(kb_write_file(path, broken, sizeof broken - 1, &err), &err);
    FMT(path, "%s/report.css", tdir);
    KB_ASSERT_OK(kb_write_file(path, "body {}\n", 8, &err), &err);
    kb_report_desc bad = {.creation_time = DATE + 100, .template_dir = tdir};
    KB_ASSERT_STATUS(kb_report_build(job, &bad, NULL, NULL, &err), KB_EINPUT, &err);
    KB_ASSERT_CONTAINS(err.message, "broken_templates/report.html:3: section '{{#runs}}' is never closed");
    assert_true(same_file(html, copy));
    assert_no_tmp_left(job);

    /* an unknown placeholder */
    static const char unknown[] = "<html><body>{{no_such_name}}</body></html>\n";
    FMT(path, "%s/report.html", tdir);
    KB_ASSERT_OK(kb_write_file(path, unknown, sizeof unknown - 1, &err), &err);
    kb_error_clear(&err);
    KB_ASSERT_STATUS(kb_report_build(job, &bad, NULL, NULL, &err), KB_EINPUT, &err);
    KB_ASSERT_CONTAINS(err.message, "report.html:1: unknown name 'no_such_name'");
    assert_true(same_file(html, copy));

    /* a missing font */
    kb_report_desc nofont = {.creation_time = DATE, .font_dir = "/nonexistent/fonts"};
    kb_error_clear(&err);
    KB_ASSERT_STATUS(kb_report_build(job, &nofont, NULL, NULL, &err), KB_EINPUT, &err);
    KB_ASSERT_CONTAINS(err.message, "/nonexistent/fonts/DejaVuSans.ttf: font not found");
    assert_true(same_file(html, copy));
    assert_no_tmp_left(job);
    assert_int_equal(kb_alloc_live(), live);
}

static void test_bad_inputs(void **state)
{
    (void)state;
    long live = kb_alloc_live();
    kb_error err = {0};
    char dir[1200], path[1400];
    path_of(dir, sizeof dir, "empty_job", NULL);
    KB_ASSERT_OK(kb_mkdir_p(dir, &err), &err);
    KB_ASSERT_STATUS(kb_report_build(dir, NULL, NULL, NULL, &err), KB_EINPUT, &err);
    KB_ASSERT_CONTAINS(err.message, "empty_job: no run here");
    kb_error_clear(&err);
    KB_ASSERT_STATUS(kb_report_build("/nonexistent/job", NULL, NULL, NULL, &err), KB_EINPUT, &err);
    KB_ASSERT_CONTAINS(err.message, "/nonexistent/job: not a directory");

    path_of(dir, sizeof dir, "corrupt_run", NULL);
    KB_ASSERT_OK(kb_mkdir_p(dir, &err), &err);
    FMT(path, "%s/state.h5", dir);
    KB_ASSERT_OK(kb_write_file(path, "not hdf5", 8, &err), &err);
    kb_error_clear(&err);
    KB_ASSERT_STATUS(kb_report_build(dir, NULL, NULL, NULL, &err), KB_EINPUT, &err);
    KB_ASSERT_CONTAINS(err.message, "state.h5: not an HDF5 file");
    FMT(path, "%s/report.html", dir);
    assert_false(exists(path));

    kb_report *r = NULL;
    KB_ASSERT_OK(kb_report_create(NULL, &r, &err), &err);
    KB_ASSERT_STATUS(kb_report_write(r, dir, NULL, &err), KB_EINPUT, &err);
    KB_ASSERT_CONTAINS(err.message, "no runs");
    path_of(path, sizeof path, "verify_bad.csv", NULL);
    KB_ASSERT_OK(kb_write_file(path, "check,measured\n", 15, &err), &err);
    kb_error_clear(&err);
    KB_ASSERT_STATUS(kb_report_set_verify(r, path, &err), KB_EINPUT, &err);
    KB_ASSERT_CONTAINS(err.message, "verify_bad.csv:1: header");
    kb_report_destroy(&r);
    assert_null(r);
    kb_report_destroy(&r);
    kb_report_destroy(NULL);
    assert_int_equal(kb_alloc_live(), live);
}

static void test_no_patella_run(void **state)
{
    (void)state;
    kb_error err = {0};
    char run[1200], path[1400];
    path_of(run, sizeof run, "walking", NULL);
    fixture_desc fd = {.cycle = "walking", .no_patella = 1};
    KB_ASSERT_OK(fixture_write_run(run, &fd, &err), &err);
    kb_report_desc desc = {.creation_time = DATE};
    kb_report_result res;
    KB_ASSERT_OK(kb_report_build(run, &desc, NULL, &res, &err), &err);
    assert_int_equal(res.n_plots, 6); /* no patella plot */
    check_html(run);
    FMT(path, "%s/report.html", run);
    char *html = slurp(path);
    assert_null(strstr(html, "patella.svg"));
    assert_null(strstr(html, "Peak patellofemoral force"));
    KB_ASSERT_CONTAINS(html, "no-patella model");
    KB_ASSERT_CONTAINS(html, "Medial share of the TF force at its peak");
    kb_free(html);
    FMT(path, "%s/report.pdf", run);
    assert_int_equal(pdf_pages(path), res.pdf_pages);
}

/* Runs that stopped at once still give a report (with n/a where nothing is known). */
static void test_tiny_runs(void **state)
{
    (void)state;
    long live = kb_alloc_live();
    kb_error err = {0};
    char job[1200], run[1300], path[1400];
    path_of(job, sizeof job, "tiny", NULL);
    fixture_desc none = {.cycle = "kneebend", .rows = -1}, one = {.cycle = "sitdown", .rows = 1};
    FMT(run, "%s/kneebend", job);
    KB_ASSERT_OK(fixture_write_run(run, &none, &err), &err);
    FMT(run, "%s/sitdown", job);
    KB_ASSERT_OK(fixture_write_run(run, &one, &err), &err);
    kb_report_desc desc = {.creation_time = DATE};
    kb_report_result res;
    KB_ASSERT_OK(kb_report_build(job, &desc, NULL, &res, &err), &err);
    assert_int_equal(res.any_incomplete, 1);
    check_html(job);
    FMT(path, "%s/report.pdf", job);
    char *text = pdf_text(path, 1, 1);
    KB_ASSERT_CONTAINS(text, "INCOMPLETE: 0 of 61 steps converged");
    KB_ASSERT_CONTAINS(text, "INCOMPLETE: 1 of 61 steps converged (steps 0..0)");
    free(text);
    assert_int_equal(kb_alloc_live(), live);
}

/* RMS and largest difference (% of the rigid range) of scale * M_k against
 * M_k, from the fixture's closed form, printed as the report prints them. */
static void expected_moment_text(int k, double scale, char *buf, size_t size)
{
    double lo = INFINITY, hi = -INFINITY, sdd = 0, md = 0;
    for (int i = 0; i <= 60; i++) {
        double M[3];
        fixture_moments(i, 60, M);
        double d = (scale - 1.0) * M[k];
        sdd += d * d;
        md = fmax(md, fabs(d));
        lo = fmin(lo, M[k]);
        hi = fmax(hi, M[k]);
    }
    snprintf(buf, size, "RMS %.2f %%, max %.2f %% of the rigid range",
             100.0 * sqrt(sdd / 61) / (hi - lo), 100.0 * md / (hi - lo));
}

/* A deformable job as `kneebench run` writes it (JOB/<cycle> deformable,
 * JOB/rigid/<cycle> rigid): kneebend with its baseline, sitdown with a
 * baseline of 30 steps (mismatched), standup without one. */
static void test_rigid_vs_deformable(void **state)
{
    (void)state;
    long live = kb_alloc_live();
    kb_error err = {0};
    char job[1200], dir[1400], path[1500];
    path_of(job, sizeof job, "deformable", NULL);
    static const char *const cycles[3] = {"kneebend", "sitdown", "standup"};
    for (int k = 0; k < 3; k++) {
        fixture_desc def = {.cycle = cycles[k], .deformable = 1};
        fixture_desc rig = {.cycle = cycles[k], .n_steps = k == 1 ? 30 : 0};
        FMT(dir, "%s/%s", job, cycles[k]);
        KB_ASSERT_OK(fixture_write_run(dir, &def, &err), &err);
        FMT(dir, "%s/rigid/%s", job, cycles[k]);
        if (k < 2)
            KB_ASSERT_OK(fixture_write_run(dir, &rig, &err), &err);
    }
    kb_report_desc desc = {.creation_time = DATE};
    kb_report_result res;
    KB_ASSERT_OK(kb_report_build(job, &desc, NULL, &res, &err), &err);
    assert_int_equal(kb_alloc_live(), live);
    assert_int_equal(res.n_runs, 3); /* rigid/ is not a run of the job */
    assert_int_equal(res.n_rigid_compared, 1);
    assert_int_equal(res.n_rigid_absent, 2);
    assert_int_equal(res.n_plots, 3 * 7 + 1);
    FMT(path, "%s/assets/kneebend/rigid_vs_deformable.svg", job);
    assert_true(exists(path));
    check_html(job);

    char my[96], mz[96];
    expected_moment_text(1, FIXTURE_DEF_MY_SCALE, my, sizeof my);
    expected_moment_text(2, FIXTURE_DEF_MZ_SCALE, mz, sizeof mz);
    KB_ASSERT_CONTAINS(mz, "max 7.50 %");
    FMT(path, "%s/report.html", job);
    char *html = slurp(path);
    const char *sec = strstr(html, "<h2>6 Rigid vs deformable insert</h2>");
    assert_non_null(sec);
    const char *end = strstr(sec, "</section>");
    assert_non_null(end);
    char *section = strndup(sec, (size_t)(end - sec));
    KB_ASSERT_CONTAINS(html, "<a href=\"#rigid\">Rigid vs deformable insert</a>");
    KB_ASSERT_CONTAINS(html, "<h2>7 Verification</h2>");
    KB_ASSERT_CONTAINS(html, "<h2>9 Reproducibility</h2>");
    KB_ASSERT_CONTAINS(section, "docs/model.md section 7");
    KB_ASSERT_CONTAINS(section, "the peak PF force by 42 N");
    KB_ASSERT_CONTAINS(section, "<td class=\"num\">RMS 2.00 %, max 2.00 % of the rigid range</td>");
    KB_ASSERT_CONTAINS(section, my);
    KB_ASSERT_CONTAINS(section, mz);
    KB_ASSERT_CONTAINS(section, "<td class=\"num\">2701 N</td><td class=\"num\">2731 N</td>"
                                "<td class=\"num\">+30 N</td>");
    KB_ASSERT_CONTAINS(section, "<td class=\"num\">180 mm²</td><td class=\"num\">225 mm²</td>"
                                "<td class=\"num\">+25.0 %</td>");
    KB_ASSERT_CONTAINS(section, "<td class=\"num\">22.0 MPa</td><td class=\"num\">17.6 MPa</td>"
                                "<td class=\"num\">-20.0 %</td>");
    KB_ASSERT_CONTAINS(section, "22.0 MPa at 98.0 deg");
    KB_ASSERT_CONTAINS(section, "0.0040 at 98.0 deg");
    KB_ASSERT_CONTAINS(section, "61 of 61 steps compared");
    KB_ASSERT_CONTAINS(section, "src=\"assets/kneebend/rigid_vs_deformable.svg\"");
    /* Mx, My and the PF force pass, Mz (10 %) warns */
    KB_ASSERT_CONTAINS(section, "<tr class=\"warn\"><td>Mz moment curve (axial)</td>");
    KB_ASSERT_CONTAINS(section, "<tr class=\"pass\"><td>Peak PF force</td>");
    KB_ASSERT_CONTAINS(section, "Comparison absent: the baseline ");
    KB_ASSERT_CONTAINS(section, "has 30 planned steps, this run 60");
    char expect_missing[1600];
    FMT(expect_missing, "Comparison absent: no rigid baseline: %s/rigid/standup/state.h5 does not exist",
        job);
    KB_ASSERT_CONTAINS(section, expect_missing);
    assert_null(strstr(section, "MODEL-TO-MODEL")); /* measured loads */
    free(section);
    kb_free(html);

    FMT(path, "%s/report.pdf", job);
    assert_int_equal(pdf_pages(path), res.pdf_pages);
    char *text = pdf_text(path, 0, 0);
    KB_ASSERT_CONTAINS(text, "6 Rigid vs deformable insert");
    KB_ASSERT_CONTAINS(text, "7 Verification");
    KB_ASSERT_CONTAINS(text, "9 Reproducibility");
    KB_ASSERT_CONTAINS(text, "+30 N");
    KB_ASSERT_CONTAINS(text, "2731 N");
    KB_ASSERT_CONTAINS(text, "RMS 2.00 %");
    KB_ASSERT_CONTAINS(text, "has 30 planned steps, this run 60");
    KB_ASSERT_CONTAINS(text, "rigid/standup/state.h5 does not exist");
    KB_ASSERT_CONTAINS(text, "docs/model.md section 7");
    free(text);
    assert_int_equal(kb_alloc_live(), live);
}

/* One synthetic deformable run against a baseline given explicitly
 * (`kneebench report RUN --rigid RIGID_JOB`): model-to-model, said so. */
static void test_rigid_explicit_synthetic(void **state)
{
    (void)state;
    long live = kb_alloc_live();
    kb_error err = {0};
    char run[1200], rigid_job[1200], dir[1400], path[1500];
    path_of(run, sizeof run, "fe_synthetic", "kneebend");
    path_of(rigid_job, sizeof rigid_job, "rigid_elsewhere", NULL);
    fixture_desc def = {.deformable = 1, .synthetic = 1};
    fixture_desc rig = {.synthetic = 1};
    KB_ASSERT_OK(fixture_write_run(run, &def, &err), &err);
    FMT(dir, "%s/kneebend", rigid_job);
    KB_ASSERT_OK(fixture_write_run(dir, &rig, &err), &err);
    kb_report_desc desc = {.creation_time = DATE, .rigid_dir = rigid_job};
    kb_report_result res;
    KB_ASSERT_OK(kb_report_build(run, &desc, NULL, &res, &err), &err);
    assert_int_equal(res.n_rigid_compared, 1);
    assert_int_equal(res.n_rigid_absent, 0);
    check_html(run);
    FMT(path, "%s/report.html", run);
    char *html = slurp(path);
    KB_ASSERT_CONTAINS(html, "<strong>MODEL-TO-MODEL, NOT A VALIDATION:</strong> The loads are "
                             "SYNTHETIC stand-ins: this is a model-to-model comparison");
    KB_ASSERT_CONTAINS(html, dir); /* the baseline used */
    KB_ASSERT_CONTAINS(html, "+30 N");
    kb_free(html);
    FMT(path, "%s/report.pdf", run);
    char *text = pdf_text(path, 0, 0);
    KB_ASSERT_CONTAINS(text, "6 Rigid vs deformable insert");
    KB_ASSERT_CONTAINS(text, "MODEL-TO-MODEL, NOT A VALIDATION");
    KB_ASSERT_CONTAINS(text, "model-to-model comparison");
    KB_ASSERT_CONTAINS(text, "not a validation");
    free(text);

    /* a baseline directory that does not exist is a bad argument */
    desc.rigid_dir = "/nonexistent/rigid";
    KB_ASSERT_STATUS(kb_report_build(run, &desc, NULL, NULL, &err), KB_EINPUT, &err);
    KB_ASSERT_CONTAINS(err.message, "/nonexistent/rigid: the rigid baseline is not a directory");
    assert_int_equal(kb_alloc_live(), live);
}

/* The site the Chromium checks load: a synthetic job with three videos. */
static int make_site(const char *dir)
{
    kb_error err = {0};
    char job[1200];
    FMT(job, "%s/job", dir);
    if (kb_remove_tree(dir, &err) || kb_mkdir_p(job, &err))
        goto fail;
    fixture_desc kneebend = {.cycle = "kneebend", .render = 1, .n_videos = 2, .synthetic = 1};
    fixture_desc sitdown = {.cycle = "sitdown", .render = 1, .n_videos = 1, .synthetic = 1, .rows = 40};
    char run[1300];
    FMT(run, "%s/kneebend", job);
    if (fixture_write_run(run, &kneebend, &err))
        goto fail;
    FMT(run, "%s/sitdown", job);
    if (fixture_write_run(run, &sitdown, &err))
        goto fail;
    kb_report_desc desc = {.creation_time = DATE};
    kb_report_result res;
    if (kb_report_build(job, &desc, NULL, &res, &err))
        goto fail;
    printf("%s (3 videos)\n", res.html_path);
    return 0;
fail:
    fprintf(stderr, "test_report_output --site: %s\n", err.message);
    return 1;
}

int main(int argc, char **argv)
{
    if (argc == 3 && !strcmp(argv[1], "--site"))
        return make_site(argv[2]);
    FMT(tmp_root, "%s/tests/report/output-%ld", KB_BINARY_DIR, (long)getpid());
    kb_error err = {0};
    if (kb_remove_tree(tmp_root, &err) || kb_mkdir_p(tmp_root, &err)) {
        fprintf(stderr, "%s\n", err.message);
        return 1;
    }
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_measured_job),
        cmocka_unit_test(test_synthetic_incomplete_run),
        cmocka_unit_test(test_reproducible),
        cmocka_unit_test(test_failure_is_atomic),
        cmocka_unit_test(test_bad_inputs),
        cmocka_unit_test(test_no_patella_run),
        cmocka_unit_test(test_tiny_runs),
        cmocka_unit_test(test_rigid_vs_deformable),
        cmocka_unit_test(test_rigid_explicit_synthetic),
    };
    int failed = cmocka_run_group_tests(tests, NULL, NULL);
    if (!failed)
        kb_remove_tree(tmp_root, NULL);
    xmlCleanupParser();
    return failed;
}
