/* kb_report_study.c - the study report of a sweep directory (contract in
 * kb_report_study.h): summary.csv -> main effects, trends, bar charts ->
 * study.html (template engine) and study.pdf (the run report's PDF
 * primitives), built in a temporary directory and moved into place. */
#define _POSIX_C_SOURCE 200809L
#include <dirent.h>
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

#include "kb_csv.h"
#include "kb_report_internal.h"
#include "kb_report_study.h"
#include "kb_state.h"
#include "kb_log.h"
#include "kb_metrics.h"
#include "kb_util.h"

#define MAX_FIELDS 128
#define MAX_VALUES 40        /* distinct values of a key drawn as bar groups */
#define MAX_BARS 8           /* bars per group (the palette) */
#define TREND_R 0.7          /* |Pearson r| of the main effect for a trend */
#define TREND_RANGE 0.05     /* smallest range of the main effect for a trend (deg, mm) */

/* The paper's patellar peaks are responses to flexing: the study works on
 * the change from the loaded extension pose (the cycle metrics
 * peak_patella_*_change_*, kb_metrics.h), not on the seated pose that the
 * absolute peaks next to them in summary.csv mostly measure. */
static const char *const metric_cols[KB_STUDY_N_METRICS] = {
    "peak_patella_flexion_change_deg", "peak_patella_spin_change_deg",
    "peak_patella_tilt_change_deg", "peak_patella_shift_change_mm"};
static const char *const metric_titles[KB_STUDY_N_METRICS] = {
    "peak patellar flexion change", "peak patellar spin change", "peak patellar tilt change",
    "peak patellar shift change"};
static const char *const metric_units[KB_STUDY_N_METRICS] = {"deg", "deg", "deg", "mm"};

/* ------------------------------------------------------------ summary.csv */

/* A summary value: a plain decimal number, else NAN (an empty or "nan"
 * metric of a failed member). */
static double parse_number(const char *s)
{
    double v = NAN;
    return s && kb_csv_parse_double(s, 0, &v) ? v : NAN;
}

/* The run directory of member m: the first DIR/member-NNN/<x>/ with a state.h5,
 * preferring <cycle>. */
static void find_run_dir(const char *sweep_dir, int m, const char *cycle, char out[96])
{
    char dir[KB_REPORT_PATH_MAX + 32], path[KB_REPORT_PATH_MAX + 400];
    out[0] = '\0';
    snprintf(dir, sizeof dir, "%s/member-%03d", sweep_dir, m);
    if (cycle[0]) {
        snprintf(path, sizeof path, "%s/%s/state.h5", dir, cycle);
        if (kb_path_exists(path)) {
            snprintf(out, 96, "member-%03d/%.60s", m, cycle);
            return;
        }
    }
    DIR *dh = opendir(dir);
    if (!dh)
        return;
    struct dirent *e;
    char best[64] = "";
    while ((e = readdir(dh)) != NULL) {
        if (e->d_name[0] == '.' || strlen(e->d_name) >= sizeof best ||
            kb_is_temporary_name(e->d_name))
            continue;
        snprintf(path, sizeof path, "%s/%s/state.h5", dir, e->d_name);
        if (kb_path_exists(path) && (!best[0] || strcmp(e->d_name, best) < 0))
            snprintf(best, sizeof best, "%s", e->d_name);
    }
    closedir(dh);
    if (best[0])
        snprintf(out, 96, "member-%03d/%s", m, best);
}

void kb_study_table_free(kb_study_table *t)
{
    kb_free(t->member);
    kb_free(t->key_value);
    kb_free(t->metric);
    kb_free(t->run_dir);
    t->member = NULL;
    t->key_value = t->metric = NULL;
    t->run_dir = NULL;
    t->n_rows = 0;
}

/* The column of metric name: unprefixed, else "kneebend.<name>", else the first "<cycle>.<name>". */
static int metric_column(const char *const *hdr, int nh, const char *name, char *cycle, size_t cycle_size)
{
    int first = -1;
    size_t ln = strlen(name);
    for (int c = 0; c < nh; c++) {
        if (!strcmp(hdr[c], name))
            return c;
        size_t l = strlen(hdr[c]);
        if (l > ln + 1 && hdr[c][l - ln - 1] == '.' && !strcmp(hdr[c] + l - ln, name)) {
            if (!strncmp(hdr[c], "kneebend.", 9) && l == ln + 9) {
                snprintf(cycle, cycle_size, "kneebend");
                return c;
            }
            if (first < 0)
                first = c;
        }
    }
    if (first >= 0) {
        size_t l = strlen(hdr[first]) - ln - 1;
        snprintf(cycle, cycle_size, "%.*s", (int)(l < cycle_size ? l : cycle_size - 1), hdr[first]);
    }
    return first;
}

/* Counts the data records of summary.csv (for the table's arrays). */
static int count_records(const char *path, int *n, kb_error *err)
{
    kb_csv_reader *r = NULL;
    KB_CALL(kb_csv_open(path, NULL, &r, err));
    int kind, rc;
    *n = 0;
    while ((rc = kb_csv_next(r, &kind, err)) == KB_OK && kind != KB_CSV_END)
        (*n)++;
    kb_csv_close(&r);
    return rc;
}

int kb_study_table_read(const char *path, kb_study_table *t, kb_error *err)
{
    memset(t, 0, sizeof *t);
    int records = 0, kind;
    KB_CALL(count_records(path, &records, err));
    kb_csv_reader *r = NULL;
    KB_CALL(kb_csv_open(path, NULL, &r, err));
    int rc = KB_OK, nh = 0, c_status = 1, c_metric[KB_STUDY_N_METRICS], c_key[KB_STUDY_MAX_KEYS];
    char sweep_dir[KB_REPORT_PATH_MAX];
    snprintf(sweep_dir, sizeof sweep_dir, "%s", path);
    char *slash = strrchr(sweep_dir, '/');
    if (slash)
        *slash = '\0';
    else
        snprintf(sweep_dir, sizeof sweep_dir, ".");
    const char *hdr[MAX_FIELDS];
    char (*hdr_text)[160] = NULL; /* the header's names (the reader reuses its buffer) */
    KB_CALL_GOTO(rc, done, kb_csv_next(r, &kind, err));
    if (kind == KB_CSV_END) {
        rc = kb_error_set(err, KB_EINPUT, __FILE__, __LINE__, "%s:1: empty file: expected the header "
                          "'member,status,<swept keys>,<metrics>,reason'", path);
        goto done;
    }
    nh = kb_csv_n_fields(r);
    if (nh > MAX_FIELDS || nh < 3 || strcmp(kb_csv_field(r, 0), "member") ||
        strcmp(kb_csv_field(r, 1), "status") || strcmp(kb_csv_field(r, nh - 1), "reason")) {
        rc = kb_error_set(err, KB_EINPUT, __FILE__, __LINE__,
                          "%s:1: header: expected 'member,status,<swept keys>,<metrics>,reason' "
                          "(at most %d columns), got %d columns starting '%.60s'", path,
                          MAX_FIELDS, nh, kb_csv_field(r, 0));
        goto done;
    }
    hdr_text = kb_malloc((size_t)nh * sizeof *hdr_text);
    if (!hdr_text) {
        rc = kb_error_set(err, KB_EFAIL, __FILE__, __LINE__, "report: out of memory");
        goto done;
    }
    for (int c = 0; c < nh; c++) {
        snprintf(hdr_text[c], sizeof hdr_text[c], "%s", kb_csv_field(r, c));
        hdr[c] = hdr_text[c];
    }
    for (int q = 0; q < KB_STUDY_N_METRICS; q++) {
        c_metric[q] = metric_column(hdr, nh, metric_cols[q], t->cycle, sizeof t->cycle);
        if (c_metric[q] < 0) {
            rc = kb_error_set(err, KB_EINPUT, __FILE__, __LINE__,
                              "%s:1: header: no column '%s' (a summary.csv of 'kneebench sweep' "
                              "has one)", path, metric_cols[q]);
            goto done;
        }
    }
    /* swept keys: the columns between status and the first cycle metric
     * (kb_metrics.h; "<cycle>.<metric>" with several cycles) */
    for (int c = 2; c < nh - 1; c++) {
        const char *leaf = strrchr(hdr[c], '.');
        if (kb_metric_find(leaf ? leaf + 1 : hdr[c]) >= 0)
            break;
        if (t->n_keys == KB_STUDY_MAX_KEYS) {
            rc = kb_error_set(err, KB_EINPUT, __FILE__, __LINE__,
                              "%s:1: more than %d swept keys", path, KB_STUDY_MAX_KEYS);
            goto done;
        }
        c_key[t->n_keys] = c;
        snprintf(t->key[t->n_keys], sizeof t->key[0], "%s", hdr[c]);
        t->n_keys++;
    }
    t->member = kb_calloc((size_t)records + 1, sizeof *t->member);
    t->key_value = kb_calloc(((size_t)records + 1) * (t->n_keys > 0 ? t->n_keys : 1), sizeof(double));
    t->metric = kb_calloc(((size_t)records + 1) * KB_STUDY_N_METRICS, sizeof(double));
    t->run_dir = kb_calloc((size_t)records + 1, sizeof *t->run_dir);
    if (!t->member || !t->key_value || !t->metric || !t->run_dir) {
        rc = kb_error_set(err, KB_EFAIL, __FILE__, __LINE__, "report: out of memory");
        goto done;
    }
    for (;;) {
        KB_CALL_GOTO(rc, done, kb_csv_next(r, &kind, err));
        if (kind == KB_CSV_END)
            break;
        long lineno = kb_csv_line(r);
        int nf = kb_csv_n_fields(r);
        if (nf == 1 && !kb_csv_field(r, 0)[0])
            continue; /* a blank line */
        if (nf != nh) {
            rc = kb_error_set(err, KB_EINPUT, __FILE__, __LINE__,
                              "%s:%ld: %d fields, expected %d (as in the header)", path, lineno, nf,
                              nh);
            goto done;
        }
        long m = 0;
        if (!kb_csv_parse_long(kb_csv_field(r, 0), 0, 9999999, &m)) {
            rc = kb_error_set(err, KB_EINPUT, __FILE__, __LINE__,
                              "%s:%ld: member '%s': expected a member index", path, lineno,
                              kb_csv_field(r, 0));
            goto done;
        }
        t->n_members++;
        if (strcmp(kb_csv_field(r, c_status), "ok") != 0)
            continue;
        int i = t->n_rows++;
        t->member[i] = (int)m;
        for (int j = 0; j < t->n_keys; j++)
            t->key_value[(size_t)i * t->n_keys + j] = parse_number(kb_csv_field(r, c_key[j]));
        for (int q = 0; q < KB_STUDY_N_METRICS; q++)
            t->metric[(size_t)i * KB_STUDY_N_METRICS + q] =
                parse_number(kb_csv_field(r, c_metric[q]));
        find_run_dir(sweep_dir, (int)m, t->cycle[0] ? t->cycle : "kneebend", t->run_dir[i]);
    }
done:
    kb_free(hdr_text);
    kb_csv_close(&r);
    if (rc)
        kb_study_table_free(t);
    return rc;
}

/* ------------------------------------------------------------ statistics */

static int key_index(const kb_study_table *t, const char *key)
{
    for (int j = 0; j < t->n_keys; j++)
        if (!strcmp(t->key[j], key))
            return j;
    return -1;
}

static int compare_doubles(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

/* Distinct finite values of key j (sorted, at most cap); returns the count. */
static int key_values(const kb_study_table *t, int j, double *v, int cap)
{
    int n = 0;
    for (int i = 0; i < t->n_rows; i++) {
        double x = t->key_value[(size_t)i * t->n_keys + j];
        if (!isfinite(x))
            continue;
        int seen = 0;
        for (int k = 0; k < n && !seen; k++)
            seen = fabs(v[k] - x) <= 1e-9 * fmax(1.0, fabs(x));
        if (!seen) {
            if (n == cap)
                return cap + 1;
            v[n++] = x;
        }
    }
    qsort(v, (size_t)n, sizeof *v, compare_doubles);
    return n;
}

static int value_slot(const double *v, int n, double x)
{
    for (int k = 0; k < n; k++)
        if (fabs(v[k] - x) <= 1e-9 * fmax(1.0, fabs(x)))
            return k;
    return -1;
}

/* The main effect of key j on metric q: the mean of the metric (of |.| with
 * use_abs) at each distinct value xs[k] of the key over the other keys.
 * Values with no finite metric are dropped. Returns the count (0 when the
 * key has more than MAX_VALUES values). */
static int main_effect(const kb_study_table *t, int j, int q, int use_abs, double *xs, double *means)
{
    double v[MAX_VALUES + 1], sum[MAX_VALUES] = {0};
    int cnt[MAX_VALUES] = {0};
    int n = key_values(t, j, v, MAX_VALUES);
    if (n > MAX_VALUES)
        return 0;
    for (int i = 0; i < t->n_rows; i++) {
        double y = t->metric[(size_t)i * KB_STUDY_N_METRICS + q];
        int k = value_slot(v, n, t->key_value[(size_t)i * t->n_keys + j]);
        if (k < 0 || !isfinite(y))
            continue;
        sum[k] += use_abs ? fabs(y) : y;
        cnt[k]++;
    }
    int m = 0;
    for (int k = 0; k < n; k++)
        if (cnt[k] > 0) {
            xs[m] = v[k];
            means[m++] = sum[k] / cnt[k];
        }
    return m;
}

/* +1 rises, -1 falls, 0 no clear trend; r and range of the means. */
static int trend_sign(const double *xs, const double *ys, int n, double *r, double *range)
{
    double mx = 0, my = 0, lo = INFINITY, hi = -INFINITY;
    for (int k = 0; k < n; k++) {
        mx += xs[k] / n;
        my += ys[k] / n;
        lo = fmin(lo, ys[k]);
        hi = fmax(hi, ys[k]);
    }
    double sxy = 0, sxx = 0, syy = 0;
    for (int k = 0; k < n; k++) {
        sxy += (xs[k] - mx) * (ys[k] - my);
        sxx += (xs[k] - mx) * (xs[k] - mx);
        syy += (ys[k] - my) * (ys[k] - my);
    }
    *range = n > 0 ? hi - lo : NAN;
    *r = sxx > 0 && syy > 0 ? sxy / sqrt(sxx * syy) : 0.0;
    if (n < 2 || !(*range >= TREND_RANGE))
        return 0;
    return *r >= TREND_R ? 1 : *r <= -TREND_R ? -1 : 0;
}

static const char *trend_word(int s) { return s > 0 ? "rises" : s < 0 ? "falls" : "shows no clear trend"; }

/* ------------------------------------------------------------ trends */

/* One "metric q with key" trend: expected sign, softer/proximal wording. */
static void judge_monotone(const kb_study_table *t, kb_study_trend *tr, const char *paper, int q,
                           const char *key, int expected, const char *direction)
{
    tr->paper = paper;
    int j = key_index(t, key);
    double xs[MAX_VALUES], ys[MAX_VALUES], r = 0, range = 0;
    int n = j >= 0 ? main_effect(t, j, q, 1, xs, ys) : 0;
    if (n < 2) {
        tr->verdict = KB_TREND_NOT_ASSESSABLE;
        snprintf(tr->sentence, sizeof tr->sentence,
                 "Not assessable: the paper reports that |%s| %s; this needs %s swept over at least "
                 "two values with results, and %s.", metric_titles[q] + 5, direction, key,
                 j < 0 ? "it was not swept" : "it has fewer");
        return;
    }
    int s = trend_sign(xs, ys, n, &r, &range);
    /* as the key rises: "falls with softer tendon" = rises with stiffness */
    tr->verdict = s == expected ? KB_TREND_REPRODUCED : KB_TREND_NOT_REPRODUCED;
    snprintf(tr->sentence, sizeof tr->sentence,
             "%s: the paper reports that |%s| %s; in this model the mean |%s| %s with %s "
             "(%.3g %s at %g to %.3g %s at %g, r = %.2f).",
             s == expected ? "Reproduced" : "Not reproduced", metric_titles[q] + 5, direction,
             metric_titles[q] + 5, trend_word(s), key, ys[0], metric_units[q], xs[0], ys[n - 1],
             metric_units[q], xs[n - 1], r);
}

void kb_study_trends(const kb_study_table *t, kb_study_trend trends[KB_STUDY_N_TRENDS])
{
    memset(trends, 0, sizeof(kb_study_trend) * KB_STUDY_N_TRENDS);
    judge_monotone(t, &trends[0], "|patellar flexion| falls with a softer patellar tendon", 0,
                   KB_STUDY_KEY_STIFFNESS, +1, "falls with a softer tendon (rises with stiffness)");
    judge_monotone(t, &trends[1], "|patellar flexion| falls with a more proximal patella (alta)", 0,
                   KB_STUDY_KEY_HEIGHT, -1, "falls with a more proximal patella (rising height)");
    judge_monotone(t, &trends[2], "patellar spin rises with a softer patellar tendon", 1,
                   KB_STUDY_KEY_STIFFNESS, -1, "rises with a softer tendon (falls with stiffness)");
    judge_monotone(t, &trends[3], "patellar spin rises with a more proximal patella (alta)", 1,
                   KB_STUDY_KEY_HEIGHT, +1, "rises with a more proximal patella (rising height)");

    /* tilt: no clear trend with either key */
    kb_study_trend *tr = &trends[4];
    tr->paper = "patellar tilt shows no clear trend";
    {
        const char *keys[2] = {KB_STUDY_KEY_STIFFNESS, KB_STUDY_KEY_HEIGHT};
        int assessed = 0, clear = 0;
        char detail[400] = "";
        size_t dl = 0;
        for (int k = 0; k < 2; k++) {
            int j = key_index(t, keys[k]);
            double xs[MAX_VALUES], ys[MAX_VALUES], r = 0, range = 0;
            int n = j >= 0 ? main_effect(t, j, 2, 1, xs, ys) : 0;
            if (n < 2)
                continue;
            int s = trend_sign(xs, ys, n, &r, &range);
            assessed++;
            clear += s != 0;
            if (dl < sizeof detail)
                dl += (size_t)snprintf(detail + dl, sizeof detail - dl,
                                       "%s%s with %s (range %.3g deg, r = %.2f)", dl ? "; it " : "",
                                       trend_word(s), keys[k], range, r);
        }
        if (!assessed) {
            tr->verdict = KB_TREND_NOT_ASSESSABLE;
            snprintf(tr->sentence, sizeof tr->sentence,
                     "Not assessable: the paper reports no clear trend of patellar tilt; this needs "
                     "%s or %s swept over at least two values with results.",
                     KB_STUDY_KEY_STIFFNESS, KB_STUDY_KEY_HEIGHT);
        } else {
            tr->verdict = clear ? KB_TREND_NOT_REPRODUCED : KB_TREND_REPRODUCED;
            snprintf(tr->sentence, sizeof tr->sentence,
                     "%s: the paper reports no clear trend of patellar tilt; in this model the mean "
                     "|tilt change| %s.", clear ? "Not reproduced" : "Reproduced", detail);
        }
    }

    /* tilt and shift smallest for a central patella */
    tr = &trends[5];
    tr->paper = "patellar tilt and shift are smallest for a central patella";
    {
        int j = key_index(t, KB_STUDY_KEY_HEIGHT);
        double xs[2][MAX_VALUES], ys[2][MAX_VALUES];
        int n[2] = {0, 0}, at_min[2] = {0, 0}, central[2] = {-1, -1};
        for (int m = 0; m < 2 && j >= 0; m++) {
            n[m] = main_effect(t, j, 2 + m, 1, xs[m], ys[m]);
            for (int k = 0; k < n[m]; k++) {
                if (central[m] < 0 || fabs(xs[m][k]) < fabs(xs[m][central[m]]))
                    central[m] = k;
                if (ys[m][k] < ys[m][at_min[m]])
                    at_min[m] = k;
            }
        }
        int ok = j >= 0;
        for (int m = 0; m < 2 && ok; m++)
            ok = n[m] >= 3 && central[m] > 0 && central[m] < n[m] - 1;
        if (!ok) {
            tr->verdict = KB_TREND_NOT_ASSESSABLE;
            snprintf(tr->sentence, sizeof tr->sentence,
                     "Not assessable: the paper reports that tilt and shift are smallest for a central "
                     "patella; this needs %s swept over at least three values with results, with one "
                     "near 0 between a lower (baja) and a higher (alta) one%s.",
                     KB_STUDY_KEY_HEIGHT, j < 0 ? ", and it was not swept" : "");
        } else {
            int both = at_min[0] == central[0] && at_min[1] == central[1];
            tr->verdict = both ? KB_TREND_REPRODUCED : KB_TREND_NOT_REPRODUCED;
            snprintf(tr->sentence, sizeof tr->sentence,
                     "%s: the paper reports that tilt and shift are smallest for a central patella; "
                     "in this model the mean |tilt change| is smallest at a height of %g mm "
                     "(%.3g deg) and the mean |shift change| at %g mm (%.3g mm), the most central "
                     "height swept being %g mm.",
                     both ? "Reproduced" : "Not reproduced", xs[0][at_min[0]], ys[0][at_min[0]],
                     xs[1][at_min[1]], ys[1][at_min[1]], xs[0][central[0]]);
        }
    }
}

/* ------------------------------------------------------------ the report */

typedef struct study {
    const char *dir;
    kb_study_table t;
    kb_study_trend trends[KB_STUDY_N_TRENDS];
    int synthetic;
    char load_source[256], name[128], created[32];
    const char *command_line;
    long long creation_time;
    char font_regular[KB_REPORT_PATH_MAX + 32], font_bold[KB_REPORT_PATH_MAX + 32];
    int x_key, bar_key;                 /* key indices (-1 = none) */
    int n_fig;
    char fig_rel[KB_STUDY_N_METRICS][64], fig_caption[KB_STUDY_N_METRICS][512];
    kb__plot_file fig[KB_STUDY_N_METRICS];   /* the recorded charts (the PDF draws them) */
    char fig_note[256];                 /* why there is no chart, or "" */
    int has_montage;                    /* study_assets/montage_insert_peak_tf.png written */
    char montage_note[1100];            /* why there is no montage, or "" */
    /* sensitivity rows: n_keys x 4 */
    char (*sens)[6][96];
    int n_sens;
    char tmp[KB_REPORT_PATH_MAX + 64];
} study;

static const char study_title[] = "Parameter study report";

static void fmt_value(char *buf, size_t size, double v)
{
    if (isfinite(v))
        snprintf(buf, size, "%.4g", v);
    else
        snprintf(buf, size, "n/a");
}

/* The run's synthetic flag, load source and study name from the first member with a state. */
static void read_flags(study *s)
{
    snprintf(s->name, sizeof s->name, "%s", "sweep");
    const char *slash = strrchr(s->dir, '/');
    snprintf(s->name, sizeof s->name, "%s", slash && slash[1] ? slash + 1 : s->dir);
    for (int i = 0; i < s->t.n_rows; i++) {
        if (!s->t.run_dir[i][0])
            continue;
        char path[KB_REPORT_PATH_MAX + 128];
        snprintf(path, sizeof path, "%s/%s", s->dir, s->t.run_dir[i]);
        kb_state_reader *r = NULL;
        kb_error e = {0};
        if (kb_state_reader_open(path, &r, &e) != KB_OK)
            continue;
        const kb_run_info *info = kb_state_reader_info(r);
        s->synthetic = info->synthetic;
        snprintf(s->load_source, sizeof s->load_source, "%s",
                 info->load_source ? info->load_source : "");
        if (info->study_name && info->study_name[0]) {
            snprintf(s->name, sizeof s->name, "%s", info->study_name);
            size_t l = strlen(s->name); /* members are "<base>-NNN" */
            if (l > 4 && s->name[l - 4] == '-' && strspn(s->name + l - 3, "0123456789") == 3)
                s->name[l - 4] = '\0';
        }
        kb_state_reader_destroy(&r);
        return;
    }
}

static const char *short_key(const char *key)
{
    const char *dot = strrchr(key, '.');
    return dot ? dot + 1 : key;
}

static void key_label(const char *key, char *buf, size_t size)
{
    if (!strcmp(key, KB_STUDY_KEY_HEIGHT))
        snprintf(buf, size, "patella height offset (mm): baja (-) to alta (+)");
    else if (!strcmp(key, KB_STUDY_KEY_STIFFNESS))
        snprintf(buf, size, "patellar tendon stiffness (N/mm)");
    else
        snprintf(buf, size, "%s", key);
}

static int draw_figures(study *s, kb_error *err)
{
    const kb_study_table *t = &s->t;
    s->x_key = key_index(t, KB_STUDY_KEY_HEIGHT);
    s->bar_key = key_index(t, KB_STUDY_KEY_STIFFNESS);
    if (s->x_key < 0 || s->bar_key < 0) {
        s->x_key = t->n_keys > 0 ? 0 : -1;
        s->bar_key = t->n_keys > 1 ? 1 : -1;
    }
    if (s->x_key < 0) {
        snprintf(s->fig_note, sizeof s->fig_note, "No swept key: nothing to chart.");
        return KB_OK;
    }
    double xv[MAX_VALUES + 1], bv[MAX_BARS + 1] = {0};
    int nx = key_values(t, s->x_key, xv, MAX_VALUES);
    int nb = s->bar_key >= 0 ? key_values(t, s->bar_key, bv, MAX_BARS) : 1;
    if (nx > MAX_VALUES || nb > MAX_BARS) {
        snprintf(s->fig_note, sizeof s->fig_note,
                 "No bar charts: %s has more than %d distinct values or %s more than %d (e.g. a "
                 "Latin-hypercube sample); the sensitivity table and summary.csv hold the numbers.",
                 t->key[s->x_key], MAX_VALUES, s->bar_key >= 0 ? t->key[s->bar_key] : "-", MAX_BARS);
        return KB_OK;
    }
    char glab[MAX_VALUES][32], blab[MAX_BARS][96], xlabel[200];
    const char *gptr[MAX_VALUES];
    int is_height = !strcmp(t->key[s->x_key], KB_STUDY_KEY_HEIGHT);
    for (int g = 0; g < nx; g++) {
        snprintf(glab[g], sizeof glab[g], is_height && xv[g] > 0 ? "+%g" : "%g", xv[g]);
        gptr[g] = glab[g];
    }
    key_label(t->key[s->x_key], xlabel, sizeof xlabel);
    for (int b = 0; b < nb; b++) {
        if (s->bar_key < 0)
            snprintf(blab[b], sizeof blab[b], "all members");
        else if (s->bar_key == key_index(t, KB_STUDY_KEY_STIFFNESS))
            snprintf(blab[b], sizeof blab[b], "tendon %g N/mm", bv[b]);
        else
            snprintf(blab[b], sizeof blab[b], "%s = %g", short_key(t->key[s->bar_key]), bv[b]);
    }
    kb__plotter pl;
    KB_CALL(kb__plotter_open(&pl, s->font_regular, err));
    int rc = KB_OK;
    for (int q = 0; q < KB_STUDY_N_METRICS && rc == KB_OK; q++) {
        double sum[MAX_VALUES * MAX_BARS] = {0}, val[MAX_VALUES * MAX_BARS];
        int cnt[MAX_VALUES * MAX_BARS] = {0};
        for (int i = 0; i < t->n_rows; i++) {
            double y = t->metric[(size_t)i * KB_STUDY_N_METRICS + q];
            int g = value_slot(xv, nx, t->key_value[(size_t)i * t->n_keys + s->x_key]);
            int b = s->bar_key >= 0 ? value_slot(bv, nb, t->key_value[(size_t)i * t->n_keys + s->bar_key]) : 0;
            if (g < 0 || b < 0 || !isfinite(y))
                continue;
            sum[g * nb + b] += y;
            cnt[g * nb + b]++;
        }
        for (int k = 0; k < nx * nb; k++)
            val[k] = cnt[k] ? sum[k] / cnt[k] : NAN;
        kb__bars bars = {nx, nb, gptr, val};
        kb__panel panel;
        memset(&panel, 0, sizeof panel);
        char title[160], ylabel[96];
        snprintf(title, sizeof title, "%s, downward half of the knee bend", metric_titles[q]);
        snprintf(ylabel, sizeof ylabel, "%s (%s)", metric_titles[q] + 5, metric_units[q]);
        panel.title = title;
        panel.note = t->n_keys > 2 ? "each bar: mean over the other swept keys" : NULL;
        panel.xlabel = xlabel;
        panel.ylabel = ylabel;
        panel.bars = &bars;
        panel.n_series = nb;
        for (int b = 0; b < nb; b++) {
            panel.series[b].colour = b;
            panel.series[b].style = 3;
            panel.series[b].label = blab[b];
        }
        kb__figure fig = {&panel, 1, 1, 900, 430, s->synthetic ? "SYNTHETIC LOADS" : NULL};
        snprintf(s->fig_rel[q], sizeof s->fig_rel[q], "study_assets/%s.svg", metric_cols[q]);
        char path[KB_REPORT_PATH_MAX + 200];
        snprintf(path, sizeof path, "%s/%s", s->tmp, s->fig_rel[q]);
        kb__plot_file *pf = &s->fig[q];
        snprintf(pf->rel, sizeof pf->rel, "%s", s->fig_rel[q]);
        pf->width = fig.width;
        pf->height = fig.height;
        rc = kb__plot_record(&pl, &fig, &pf->vector, err);
        if (rc == KB_OK)
            rc = kb__plot_write(&pl, &fig, path, err);
        snprintf(s->fig_caption[q], sizeof s->fig_caption[q],
                 "%s (signed peak over the downward half of the knee bend of the change from "
                 "the loaded extension pose; patella relative to the femoral frame, cardan "
                 "flexion-spin-tilt; tilt + medial, spin + proximal tip lateral) against %s, one colour per %s, as in the paper's Fig. %d%s.",
                 metric_titles[q], t->key[s->x_key],
                 s->bar_key >= 0 ? t->key[s->bar_key] : "study (a single group)", 8 + q,
                 s->synthetic ? "; SYNTHETIC loads" : "");
        s->n_fig++;
    }
    kb__plotter_close(&pl);
    return rc;
}

/* The montage of every member's insert pressure at its peak TF step (one
 * colour scale), drawn by desc->montage; its failure is a note. */
static void draw_montage(study *s, const kb_report_desc *desc)
{
    if (!desc || !desc->montage)
        return;
    const kb_study_table *t = &s->t;
    char(*dirs)[KB_REPORT_PATH_MAX + 128] = kb_calloc((size_t)t->n_rows + 1, sizeof *dirs);
    char(*names)[32] = kb_calloc((size_t)t->n_rows + 1, sizeof *names);
    const char **dp = kb_calloc((size_t)t->n_rows + 1, sizeof *dp), **np = kb_calloc((size_t)t->n_rows + 1, sizeof *np);
    int n = 0;
    if (dirs && names && dp && np) {
        for (int i = 0; i < t->n_rows; i++) {
            if (!t->run_dir[i][0])
                continue;
            snprintf(dirs[n], sizeof dirs[n], "%s/%s", s->dir, t->run_dir[i]);
            snprintf(names[n], sizeof names[n], "member-%03d", t->member[i]);
            dp[n] = dirs[n];
            np[n] = names[n];
            n++;
        }
        char png[KB_REPORT_PATH_MAX + 128];
        snprintf(png, sizeof png, "%s/study_assets/montage_insert_peak_tf.png", s->tmp);
        kb_error e = {0};
        if (n == 0)
            snprintf(s->montage_note, sizeof s->montage_note, "No montage: no member has a run directory.");
        else if (desc->montage(dp, np, n, png, &e) == KB_OK)
            s->has_montage = 1;
        else
            snprintf(s->montage_note, sizeof s->montage_note, "No montage: %s", e.message);
    } else {
        snprintf(s->montage_note, sizeof s->montage_note, "No montage: out of memory.");
    }
    kb_free(dirs);
    kb_free(names);
    kb_free(dp);
    kb_free(np);
}

static int build_sensitivity(study *s, kb_error *err)
{
    const kb_study_table *t = &s->t;
    s->n_sens = 0;
    s->sens = kb_calloc((size_t)(t->n_keys > 0 ? t->n_keys : 1) * KB_STUDY_N_METRICS, sizeof *s->sens);
    KB_CHECK(err, s->sens != NULL, KB_EFAIL, "report: out of memory");
    for (int j = 0; j < t->n_keys; j++)
        for (int q = 0; q < KB_STUDY_N_METRICS; q++) {
            double xs[MAX_VALUES], ys[MAX_VALUES], r = 0, range = NAN;
            int n = main_effect(t, j, q, 0, xs, ys);
            char (*row)[96] = s->sens[s->n_sens++];
            snprintf(row[0], 96, "%s", t->key[j]);
            snprintf(row[1], 96, "%s (%s)", metric_titles[q], metric_units[q]);
            if (n < 1) {
                snprintf(row[2], 96, "n/a");
                snprintf(row[3], 96, "n/a");
                snprintf(row[4], 96, "n/a");
                snprintf(row[5], 96, "%s", n == 0 ? "not assessable" : "n/a");
                continue;
            }
            int sg = trend_sign(xs, ys, n, &r, &range);
            snprintf(row[2], 96, "%.4g at %g", ys[0], xs[0]);
            snprintf(row[3], 96, "%.4g at %g", ys[n - 1], xs[n - 1]);
            snprintf(row[4], 96, "%.4g", range);
            if (n < 2)
                snprintf(row[5], 96, "one value");
            else
                snprintf(row[5], 96, "%s (r = %.2f)", sg > 0 ? "+ rises" : sg < 0 ? "- falls" : "0 none", r);
        }
    return KB_OK;
}

static const char sens_intro[] =
    "For each swept key and metric: the mean of the signed peak at the key's lowest and highest "
    "value (each mean over the other swept keys), the range of those means over all the key's "
    "values, and the sign of the trend (+ rises, - falls with the key; \"0 none\" when the "
    "Pearson r of the means is within +-0.7 or the range is below 0.05).";

static const char trends_intro[] =
    "The seed paper's patella study (their implant, not ours) reports the trends below. Each "
    "sentence is computed from summary.csv on the peak change from the loaded extension pose "
    "(the response to flexing, not the seated pose): the mean of the peak magnitude at each value "
    "of a key over the other keys, a trend when |r| >= 0.7 and the range is at least 0.05 deg (mm). "
    "This compares trends with the paper; it is not a validation.";

static void synthetic_text(const study *s, char *buf, size_t size)
{
    snprintf(buf, size,
             "SYNTHETIC LOADS: the members were solved on synthetic stand-in loads (%s), not on "
             "measured data. The charts and trend statements show how this model responds to the swept "
             "parameters under those loads; they are not a validation.",
             s->load_source[0] ? s->load_source : "built-in synthetic");
}

/* ---- HTML */

static int write_html(study *s, const kb_report_desc *desc, kb_error *err)
{
    const kb_study_table *t = &s->t;
    char *tpl_text = NULL;
    size_t tpl_len = 0;
    const char *text = kb__builtin_study_html;
    if (desc && desc->template_dir) {
        char p[KB_REPORT_PATH_MAX + 32];
        snprintf(p, sizeof p, "%s/study.html", desc->template_dir);
        if (kb_path_exists(p)) {
            KB_CALL(kb_read_file(p, &tpl_text, &tpl_len, err));
            text = tpl_text;
        }
    }
    kb__tpl *c = NULL;
    int rc = kb__tpl_create(&c, err);
    if (rc) {
        kb_free(tpl_text);
        return rc;
    }
    char buf[2048];
    kb__tpl_set(c, "title", study_title);
    kb__tpl_set(c, "study_name", s->name);
    kb__tpl_set(c, "css", "study_assets/report.css");
    kb__tpl_set(c, "created", s->created);
    kb__tpl_set(c, "kb_version", kb_version());
    kb__tpl_set(c, "kb_git", kb_git_revision());
    kb__tpl_setf(c, "n_members", "%d", t->n_members);
    kb__tpl_setf(c, "n_ok", "%d", t->n_rows);
    kb__tpl_set(c, "cycle", t->cycle[0] ? t->cycle : "kneebend");
    kb__tpl_flag(c, "synthetic", s->synthetic);
    synthetic_text(s, buf, sizeof buf);
    kb__tpl_set(c, "synthetic_text", buf + strlen("SYNTHETIC LOADS: "));
    kb__tpl_section(c, "keys");
    for (int j = 0; j < t->n_keys; j++) {
        double v[MAX_VALUES + 1];
        int n = key_values(t, j, v, MAX_VALUES);
        kb__tpl *it = kb__tpl_add(c, "keys");
        if (!it)
            continue;
        kb__tpl_set(it, "key", t->key[j]);
        size_t l = 0;
        buf[0] = '\0';
        for (int k = 0; k < n && k < MAX_VALUES && l < sizeof buf - 32; k++)
            l += (size_t)snprintf(buf + l, sizeof buf - l, "%s%g", k ? ", " : "", v[k]);
        kb__tpl_set(it, "values", n > MAX_VALUES ? "more than 40 values" : buf);
    }
    kb__tpl_flag(c, "has_montage", s->has_montage);
    kb__tpl_set(c, "montage_note", s->montage_note);
    kb__tpl_flag(c, "has_montage_note", s->montage_note[0] != '\0');
    kb__tpl_set(c, "figure_note", s->fig_note);
    kb__tpl_flag(c, "has_figure_note", s->fig_note[0] != '\0');
    kb__tpl_section(c, "figures");
    for (int q = 0; q < s->n_fig; q++) {
        kb__tpl *it = kb__tpl_add(c, "figures");
        if (!it)
            continue;
        kb__tpl_set(it, "src", s->fig_rel[q]);
        kb__tpl_set(it, "caption", s->fig_caption[q]);
        kb__tpl_setf(it, "number", "%d", q + 1);
    }
    kb__tpl_set(c, "sens_intro", sens_intro);
    kb__tpl_section(c, "sens");
    for (int i = 0; i < s->n_sens; i++) {
        kb__tpl *it = kb__tpl_add(c, "sens");
        if (!it)
            continue;
        static const char *const names[6] = {"key", "metric", "low", "high", "range", "trend"};
        for (int k = 0; k < 6; k++)
            kb__tpl_set(it, names[k], s->sens[i][k]);
    }
    kb__tpl_set(c, "trends_intro", trends_intro);
    kb__tpl_section(c, "trends");
    for (int i = 0; i < KB_STUDY_N_TRENDS; i++) {
        kb__tpl *it = kb__tpl_add(c, "trends");
        if (!it)
            continue;
        kb__tpl_set(it, "paper", s->trends[i].paper);
        kb__tpl_set(it, "sentence", s->trends[i].sentence);
        kb_trend_verdict v = s->trends[i].verdict;
        kb__tpl_set(it, "verdict", v == KB_TREND_REPRODUCED ? "reproduced"
                                   : v == KB_TREND_NOT_REPRODUCED ? "not reproduced"
                                                                  : "not assessable");
        kb__tpl_set(it, "verdict_class", v == KB_TREND_REPRODUCED ? "pass"
                                         : v == KB_TREND_NOT_REPRODUCED ? "warn"
                                                                        : "na");
    }
    kb__tpl_section(c, "key_cols");
    for (int j = 0; j < t->n_keys; j++) {
        kb__tpl *it = kb__tpl_add(c, "key_cols");
        if (it)
            kb__tpl_set(it, "name", short_key(t->key[j]));
    }
    kb__tpl_section(c, "members");
    for (int i = 0; i < t->n_rows; i++) {
        kb__tpl *it = kb__tpl_add(c, "members");
        if (!it)
            continue;
        kb__tpl_setf(it, "member", "%03d", t->member[i]);
        kb__tpl_flag(it, "has_run", t->run_dir[i][0] != '\0');
        snprintf(buf, sizeof buf, "%s/", t->run_dir[i]);
        kb__tpl_set(it, "href", buf);
        kb__tpl_set(it, "run_dir", t->run_dir[i]);
        kb__tpl_section(it, "cells");
        for (int j = 0; j < t->n_keys; j++) {
            kb__tpl *cell = kb__tpl_add(it, "cells");
            fmt_value(buf, sizeof buf, t->key_value[(size_t)i * t->n_keys + j]);
            if (cell)
                kb__tpl_set(cell, "v", buf);
        }
        static const char *const mnames[4] = {"flexion", "spin", "tilt", "shift"};
        for (int q = 0; q < KB_STUDY_N_METRICS; q++) {
            fmt_value(buf, sizeof buf, t->metric[(size_t)i * KB_STUDY_N_METRICS + q]);
            kb__tpl_set(it, mnames[q], buf);
        }
    }
    kb__tpl_flag(c, "has_command", s->command_line != NULL);
    kb__tpl_set(c, "command_line", s->command_line ? s->command_line : "");
    snprintf(buf, sizeof buf, "%s of %s, generated %s by kneebench %s.%s", study_title, s->name,
             s->created, kb_version(),
             s->synthetic ? " SYNTHETIC LOADS: not measured data, not a validation." : "");
    kb__tpl_set(c, "footer", buf);

    kb__buf out = {0};
    rc = kb__tpl_render(text, strlen(text), tpl_text ? "study.html" : "templates/study.html (built in)",
                        c, &out, err);
    kb__tpl_destroy(&c);
    kb_free(tpl_text);
    if (rc == KB_OK && out.failed)
        rc = kb_error_set(err, KB_EFAIL, __FILE__, __LINE__, "report: out of memory");
    char path[KB_REPORT_PATH_MAX + 128];
    if (rc == KB_OK) {
        snprintf(path, sizeof path, "%s/study.html", s->tmp);
        rc = kb_write_file(path, out.data, out.len, err);
    }
    kb__buf_free(&out);
    if (rc == KB_OK) {
        const char *css = kb__builtin_report_css;
        char *css_text = NULL;
        size_t css_len = 0;
        if (desc && desc->template_dir) {
            char p[KB_REPORT_PATH_MAX + 32];
            snprintf(p, sizeof p, "%s/report.css", desc->template_dir);
            if (kb_path_exists(p)) {
                KB_CALL(kb_read_file(p, &css_text, &css_len, err));
                css = css_text;
            }
        }
        snprintf(path, sizeof path, "%s/study_assets/report.css", s->tmp);
        rc = kb_write_file(path, css, strlen(css), err);
        kb_free(css_text);
    }
    return rc;
}

/* ---- PDF */

static void pdf_body(kb__pdfw *p, void *ctx)
{
    const study *s = ctx;
    const kb_study_table *t = &s->t;
    char buf[2048];
    snprintf(buf, sizeof buf,
             "Sweep %s: %d members, %d ok (reported here); cycle %s; generated %s by kneebench %s "
             "(git %s).",
             s->name, t->n_members, t->n_rows, t->cycle[0] ? t->cycle : "kneebend", s->created,
             kb_version(), kb_git_revision());
    char title[256];
    snprintf(title, sizeof title, "%s: %s", study_title, s->name);
    kb__pdfw_title(p, title, buf);
    if (s->synthetic) {
        synthetic_text(s, buf, sizeof buf);
        kb__pdfw_banner(p, buf, 0);
    }

    kb__pdfw_heading(p, 1, "1 Swept parameters");
    {
        const char *cells[2 * KB_STUDY_MAX_KEYS];
        char vals[KB_STUDY_MAX_KEYS][512];
        for (int j = 0; j < t->n_keys; j++) {
            double v[MAX_VALUES + 1];
            int n = key_values(t, j, v, MAX_VALUES);
            size_t l = 0;
            vals[j][0] = '\0';
            for (int k = 0; k < n && k < MAX_VALUES && l < sizeof vals[j] - 32; k++)
                l += (size_t)snprintf(vals[j] + l, sizeof vals[j] - l, "%s%g", k ? ", " : "", v[k]);
            cells[2 * j] = t->key[j];
            cells[2 * j + 1] = n > MAX_VALUES ? "more than 40 values" : vals[j];
        }
        const double w[2] = {230, 265};
        const char *hdr[2] = {"key", "values"};
        kb__pdfw_table(p, 2, w, hdr, NULL, 8, cells, t->n_keys);
    }

    kb__pdfw_heading(p, 1, "2 Patellar kinematics");
    if (s->fig_note[0])
        kb__pdfw_para(p, s->fig_note, 9, 1);
    for (int q = 0; q < s->n_fig; q++) {
        char cap[640];
        snprintf(cap, sizeof cap, "Figure %d. %s", q + 1, s->fig_caption[q]);
        kb__pdfw_plot(p, &s->fig[q], cap);
    }

    kb__pdfw_heading(p, 1, "3 Sensitivity");
    kb__pdfw_para(p, sens_intro, 8.5, 1);
    {
        const char **cells = kb_calloc((size_t)(s->n_sens > 0 ? s->n_sens : 1) * 6, sizeof *cells);
        if (cells) {
            for (int i = 0; i < s->n_sens; i++)
                for (int k = 0; k < 6; k++)
                    cells[i * 6 + k] = s->sens[i][k];
            const double w[6] = {180, 90, 62, 62, 36, 65};
            const char *hdr[6] = {"key", "metric", "lowest value", "highest value", "range", "trend"};
            const int right[6] = {0, 0, 1, 1, 1, 0};
            kb__pdfw_table(p, 6, w, hdr, right, 7, cells, s->n_sens);
            kb_free(cells);
        }
    }

    kb__pdfw_heading(p, 1, "4 Trends of the paper");
    kb__pdfw_para(p, trends_intro, 8.5, 1);
    for (int i = 0; i < KB_STUDY_N_TRENDS; i++)
        kb__pdfw_para(p, s->trends[i].sentence, 9, 0);

    kb__pdfw_heading(p, 1, "5 Member runs");
    {
        int nk = t->n_keys < 2 ? t->n_keys : 2; /* the PDF shows the first two keys */
        int ncols = 2 + nk + 4;
        const char **cells = kb_calloc((size_t)(t->n_rows > 0 ? t->n_rows : 1) * ncols, sizeof *cells);
        char (*txt)[32] = kb_calloc((size_t)(t->n_rows > 0 ? t->n_rows : 1) * ncols, sizeof *txt);
        if (cells && txt) {
            for (int i = 0; i < t->n_rows; i++) {
                int base = i * ncols;
                snprintf(txt[base], 32, "%03d", t->member[i]);
                cells[base] = txt[base];
                cells[base + 1] = t->run_dir[i][0] ? t->run_dir[i] : "-";
                for (int j = 0; j < nk; j++) {
                    fmt_value(txt[base + 2 + j], 32, t->key_value[(size_t)i * t->n_keys + j]);
                    cells[base + 2 + j] = txt[base + 2 + j];
                }
                for (int q = 0; q < 4; q++) {
                    fmt_value(txt[base + 2 + nk + q], 32, t->metric[(size_t)i * KB_STUDY_N_METRICS + q]);
                    cells[base + 2 + nk + q] = txt[base + 2 + nk + q];
                }
            }
            double w[8] = {40, 110};
            const char *hdr[8] = {"member", "run directory"};
            int right[8] = {0, 0};
            for (int j = 0; j < nk; j++) {
                w[2 + j] = 70;
                hdr[2 + j] = short_key(t->key[j]);
                right[2 + j] = 1;
            }
            static const char *const mh[4] = {"flexion (deg)", "spin (deg)", "tilt (deg)", "shift (mm)"};
            for (int q = 0; q < 4; q++) {
                w[2 + nk + q] = 52;
                hdr[2 + nk + q] = mh[q];
                right[2 + nk + q] = 1;
            }
            kb__pdfw_table(p, ncols, w, hdr, right, 7, cells, t->n_rows);
        }
        kb_free(cells);
        kb_free(txt);
        kb__pdfw_para(p, "Run directories are relative to the sweep directory; study.html links "
                         "to them, summary.csv has every metric of every member.", 8, 1);
    }
    kb__pdfw_heading(p, 1, "6 Reproducibility");
    snprintf(buf, sizeof buf, "Report written by kneebench %s (git %s) on %s.%s%s", kb_version(),
             kb_git_revision(), s->created, s->command_line ? " Command line: " : "",
             s->command_line ? s->command_line : "");
    kb__pdfw_para(p, buf, 8.5, 1);
}

/* ---- build */

static int move_into_place(const study *s, int with_pdf, kb_error *err)
{
    char a[KB_REPORT_PATH_MAX + 128], b[KB_REPORT_PATH_MAX + 128];
    snprintf(b, sizeof b, "%s/study.html", s->dir);
    KB_CHECK(err, unlink(b) == 0 || errno == ENOENT, KB_EFAIL, "%s: cannot remove: %s", b, strerror(errno));
    snprintf(b, sizeof b, "%s/study.pdf", s->dir);
    KB_CHECK(err, unlink(b) == 0 || errno == ENOENT, KB_EFAIL, "%s: cannot remove: %s", b, strerror(errno));
    snprintf(b, sizeof b, "%s/study_assets", s->dir);
    KB_CALL(kb_remove_tree(b, err));
    const char *names[3] = {"study_assets", "study.pdf", "study.html"};
    for (int i = 0; i < 3; i++) {
        if (i == 1 && !with_pdf)
            continue;
        snprintf(a, sizeof a, "%s/%s", s->tmp, names[i]);
        snprintf(b, sizeof b, "%s/%s", s->dir, names[i]);
        KB_CHECK(err, rename(a, b) == 0, KB_EFAIL, "cannot move %s to %s: %s", a, b, strerror(errno));
    }
    return KB_OK;
}

int kb_report_study_build(const char *sweep_dir, const kb_report_desc *desc,
                          kb_report_result *res, kb_error *err)
{
    kb_report_result local;
    if (!res)
        res = &local;
    memset(res, 0, sizeof *res);
    double t0 = kb_now();
    KB_CHECK(err, sweep_dir && sweep_dir[0], KB_EINPUT, "study report: no directory given");
    KB_CHECK(err, strlen(sweep_dir) < KB_REPORT_PATH_MAX - 200, KB_EINPUT,
             "study report: path too long: %s", sweep_dir);
    study *s = kb_calloc(1, sizeof *s);
    KB_CHECK(err, s != NULL, KB_EFAIL, "report: out of memory");
    s->dir = sweep_dir;
    int rc = KB_OK;
    char path[KB_REPORT_PATH_MAX + 64];
    snprintf(path, sizeof path, "%s/summary.csv", sweep_dir);
    KB_CALL_GOTO(rc, done, kb_study_table_read(path, &s->t, err));
    if (s->t.n_rows == 0)
        KB_CALL_GOTO(rc, done, kb_error_set(err, KB_EINPUT, __FILE__, __LINE__,
                                            "%s: no member with status ok (of %d): nothing to report",
                                            path, s->t.n_members));
    kb_study_trends(&s->t, s->trends);
    read_flags(s);
    s->command_line = desc ? desc->command_line : NULL;
    s->creation_time = desc ? desc->creation_time : 0;
    if (s->creation_time <= 0) {
        const char *sde = getenv("SOURCE_DATE_EPOCH");
        s->creation_time = sde && atoll(sde) > 0 ? atoll(sde) : (long long)time(NULL);
    }
    {
        time_t tt = (time_t)s->creation_time;
        struct tm tm;
        gmtime_r(&tt, &tm);
        strftime(s->created, sizeof s->created, "%Y-%m-%d %H:%M UTC", &tm);
    }
    const char *fonts = desc && desc->font_dir ? desc->font_dir : "/usr/share/fonts/truetype/dejavu";
    snprintf(s->font_regular, sizeof s->font_regular, "%s/DejaVuSans.ttf", fonts);
    snprintf(s->font_bold, sizeof s->font_bold, "%s/DejaVuSans-Bold.ttf", fonts);
    if (!kb_path_exists(s->font_regular) || (!(desc && desc->no_pdf) && !kb_path_exists(s->font_bold)))
        KB_CALL_GOTO(rc, done, kb_error_set(err, KB_EINPUT, __FILE__, __LINE__,
                                            "%s: font not found (install fonts-dejavu-core, or give a "
                                            "font directory with DejaVuSans.ttf and DejaVuSans-Bold.ttf)",
                                            kb_path_exists(s->font_regular) ? s->font_bold : s->font_regular));

    snprintf(s->tmp, sizeof s->tmp, "%s/.study.tmp-%ld", sweep_dir, (long)getpid());
    char assets[KB_REPORT_PATH_MAX + 96];
    snprintf(assets, sizeof assets, "%s/study_assets", s->tmp);
    KB_CALL_GOTO(rc, done, kb_clean_stale(sweep_dir, ".study", NULL, err)); /* killed reports */
    KB_CALL_GOTO(rc, done, kb_remove_tree(s->tmp, err));
    KB_CALL_GOTO(rc, done, kb_mkdir_p(assets, err));
    double t1 = kb_now();
    KB_CALL_GOTO(rc, done, draw_figures(s, err));
    draw_montage(s, desc);
    KB_CALL_GOTO(rc, done, build_sensitivity(s, err));
    double t2 = kb_now();
    KB_CALL_GOTO(rc, done, write_html(s, desc, err));
    double t3 = kb_now();
    int with_pdf = !(desc && desc->no_pdf);
    if (with_pdf) {
        char pdf_path[KB_REPORT_PATH_MAX + 96];
        snprintf(pdf_path, sizeof pdf_path, "%s/study.pdf", s->tmp);
        char title[256];
        snprintf(title, sizeof title, "%s: %s", study_title, s->name);
        kb__pdf_doc doc = {pdf_path, s->font_regular, s->font_bold, title, s->created,
                           s->creation_time, s->synthetic, pdf_body, s};
        KB_CALL_GOTO(rc, done, kb__pdf_render(&doc, &res->pdf_pages, err));
    }
    double t4 = kb_now();
    KB_CALL_GOTO(rc, done, move_into_place(s, with_pdf, err));
    snprintf(res->html_path, sizeof res->html_path, "%s/study.html", sweep_dir);
    if (with_pdf)
        snprintf(res->pdf_path, sizeof res->pdf_path, "%s/study.pdf", sweep_dir);
    snprintf(res->assets_dir, sizeof res->assets_dir, "%s/study_assets", sweep_dir);
    res->n_runs = s->t.n_rows;
    res->n_plots = s->n_fig;
    res->any_synthetic = s->synthetic;
    res->load_s = t1 - t0;
    res->plots_s = t2 - t1;
    res->html_s = t3 - t2;
    res->pdf_s = t4 - t3;
    res->total_s = kb_now() - t0;
done:
    if (s->tmp[0])
        kb_remove_tree(s->tmp, NULL);
    kb_study_table_free(&s->t);
    kb_free(s->sens);
    for (int q = 0; q < KB_STUDY_N_METRICS; q++)
        kb__plot_file_clear(&s->fig[q]);
    kb_free(s);
    return rc;
}
