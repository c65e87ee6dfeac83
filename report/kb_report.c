/* kb_report.c - the report builder: lifecycle, finding the runs of a job,
 * and writing the report folder atomically (see kb_report.h). */
#define _POSIX_C_SOURCE 200809L
#include <dirent.h>
#include <errno.h>
#include <fcntl.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

#include "kb_cycles.h"
#include "kb_log.h"
#include "kb_report_internal.h"
#include "kb_util.h"

#define DEFAULT_FONT_DIR "/usr/share/fonts/truetype/dejavu"

static char *dup_string(const char *s)
{
    size_t n = strlen(s);
    char *p = kb_malloc(n + 1);
    if (p)
        memcpy(p, s, n + 1);
    return p;
}

static int is_dir(const char *path)
{
    struct stat st;
    return stat(path, &st) == 0 && S_ISDIR(st.st_mode);
}

static int is_file(const char *path)
{
    struct stat st;
    return stat(path, &st) == 0 && S_ISREG(st.st_mode);
}

/* The creation time: desc, else $SOURCE_DATE_EPOCH, else now. */
static int creation_time(const kb_report_desc *desc, long long *t, kb_error *err)
{
    if (desc && desc->creation_time > 0) {
        *t = desc->creation_time;
        return KB_OK;
    }
    const char *env = getenv("SOURCE_DATE_EPOCH");
    if (env && env[0]) {
        char *end = NULL;
        errno = 0;
        long long v = strtoll(env, &end, 10);
        KB_CHECK(err, errno == 0 && *end == '\0' && v >= 0 && v < 253402300800LL, KB_EINPUT,
                 "SOURCE_DATE_EPOCH '%s': expected seconds since 1970 (a whole number)", env);
        *t = v;
        return KB_OK;
    }
    *t = (long long)time(NULL);
    return KB_OK;
}

int kb_report_create(const kb_report_desc *desc, kb_report **out, kb_error *err)
{
    *out = NULL;
    kb_report_desc zero = {0};
    if (!desc)
        desc = &zero;
    long long t = 0;
    KB_CALL(creation_time(desc, &t, err));
    KB_CHECK(err, !desc->template_dir || strlen(desc->template_dir) < KB_REPORT_PATH_MAX, KB_EINPUT,
             "report: template directory path too long");
    KB_CHECK(err, !desc->font_dir || strlen(desc->font_dir) < KB_REPORT_PATH_MAX, KB_EINPUT,
             "report: font directory path too long");
    KB_CHECK(err, desc->n_timings >= 0 && (desc->n_timings == 0 || desc->timings), KB_EINPUT,
             "report: %d timings without an array", desc->n_timings);
    KB_CHECK(err, !desc->rigid_dir || strlen(desc->rigid_dir) < KB_REPORT_PATH_MAX - 300, KB_EINPUT,
             "report: rigid baseline path too long");
    KB_CHECK(err, !desc->rigid_dir || !desc->rigid_dir[0] || is_dir(desc->rigid_dir), KB_EINPUT,
             "%s: the rigid baseline is not a directory (expected a rigid run or job directory)",
             desc->rigid_dir);
    kb_report *r = kb_calloc(1, sizeof *r);
    KB_CHECK(err, r != NULL, KB_EFAIL, "report: out of memory");
    snprintf(r->template_dir, sizeof r->template_dir, "%s", desc->template_dir ? desc->template_dir : "");
    snprintf(r->font_dir, sizeof r->font_dir, "%s", desc->font_dir ? desc->font_dir : DEFAULT_FONT_DIR);
    r->creation_time = t;
    r->no_pdf = desc->no_pdf;
    snprintf(r->rigid_dir, sizeof r->rigid_dir, "%s", desc->rigid_dir ? desc->rigid_dir : "");
    int oom = 0;
    if (desc->command_line) {
        r->command_line = dup_string(desc->command_line);
        oom |= r->command_line == NULL;
    }
    if (desc->n_timings > 0) {
        r->timings = kb_calloc((size_t)desc->n_timings, sizeof *r->timings);
        oom |= r->timings == NULL;
        for (int i = 0; r->timings && i < desc->n_timings; i++) {
            r->timings[i].label = dup_string(desc->timings[i].label ? desc->timings[i].label : "");
            r->timings[i].seconds = desc->timings[i].seconds;
            oom |= r->timings[i].label == NULL;
            r->n_timings = i + 1;
        }
    }
    if (oom) {
        kb_report_destroy(&r);
        KB_FAIL(err, KB_EFAIL, "report: out of memory");
    }
    *out = r;
    return KB_OK;
}

void kb_report_destroy(kb_report **rp)
{
    if (!rp || !*rp)
        return;
    kb_report *r = *rp;
    for (int i = 0; i < r->n_runs; i++) {
        kb__run_free(&r->runs[i]);
        kb__compare_free(&r->compare[i]);
    }
    for (int i = 0; i < r->n_timings; i++)
        kb_free((void *)r->timings[i].label);
    kb_free(r->timings);
    kb_free(r->command_line);
    kb_free(r->verify);
    kb_free(r);
    *rp = NULL;
}

int kb_report_add_run(kb_report *r, const char *run_dir, kb_error *err)
{
    KB_CHECK(err, r->n_runs < KB_REPORT_MAX_RUNS, KB_EINPUT,
             "%s: a report holds at most %d runs", run_dir, KB_REPORT_MAX_RUNS);
    double t0 = kb_now();
    kb__run *run = NULL;
    KB_CALL(kb__run_load(run_dir, &run, err));
    /* two runs with one directory name (from different jobs) get distinct asset folders */
    char base[64];
    snprintf(base, sizeof base, "%s", run->id);
    for (int k = 2;; k++) {
        int clash = 0;
        for (int i = 0; i < r->n_runs; i++)
            clash |= !strcmp(r->runs[i]->id, run->id);
        if (!clash)
            break;
        snprintf(run->id, sizeof run->id, "%.50s-%d", base, k);
        for (int m = 0; m < run->n_media; m++) {
            const char *file = strrchr(run->media[m].rel, '/') + 1;
            char rel[256];
            snprintf(rel, sizeof rel, "assets/%s/%s", run->id, file);
            memcpy(run->media[m].rel, rel, sizeof rel);
        }
    }
    kb__compare *cmp = NULL;
    int rc = kb__compare_load(run, r->rigid_dir, &cmp, err);
    if (rc) {
        kb__run_free(&run);
        return rc;
    }
    r->compare[r->n_runs] = cmp;
    r->runs[r->n_runs++] = run;
    r->load_s += kb_now() - t0;
    return KB_OK;
}

int kb_report_set_verify(kb_report *r, const char *verify_csv, kb_error *err)
{
    KB_CHECK(err, strlen(verify_csv) < sizeof r->verify_path, KB_EINPUT, "report: path too long: %s",
             verify_csv);
    kb__verify_row *rows = NULL;
    int n = 0;
    KB_CALL(kb__verify_read(verify_csv, &rows, &n, err));
    kb_free(r->verify);
    r->verify = rows;
    r->n_verify = n;
    r->verify_present = 1;
    snprintf(r->verify_path, sizeof r->verify_path, "%s", verify_csv);
    return KB_OK;
}

/* ------------------------------------------------------------ jobs */

/* The cycle table's order (core/kb_cycles.h); other names after it. */
static int cycle_rank(const char *name)
{
    int i = kb_cycle_index(name);
    return i >= 0 ? i : KB_CYCLE_COUNT;
}

static int compare_runs(const void *a, const void *b)
{
    const char *x = *(const char *const *)a, *y = *(const char *const *)b;
    int rx = cycle_rank(x), ry = cycle_rank(y);
    return rx != ry ? rx - ry : strcmp(x, y);
}

int kb_report_add_job(kb_report *r, const char *job_dir, kb_error *err)
{
    DIR *dh = opendir(job_dir);
    KB_CHECK(err, dh != NULL, KB_EINPUT, "%s: cannot open the job directory: %s", job_dir,
             strerror(errno));
    char *names[KB_REPORT_MAX_RUNS + 1];
    int n = 0, rc = KB_OK;
    struct dirent *e;
    while ((e = readdir(dh)) != NULL) {
        if (e->d_name[0] == '.' || kb_is_temporary_name(e->d_name))
            continue; /* temporaries of unfinished or killed runs are not cycles */
        char path[KB_REPORT_PATH_MAX + 300];
        snprintf(path, sizeof path, "%s/%s/state.h5", job_dir, e->d_name);
        if (!is_file(path))
            continue;
        if (n == KB_REPORT_MAX_RUNS) {
            rc = kb_error_set(err, KB_EINPUT, __FILE__, __LINE__,
                              "%s: more than %d run directories; report them separately", job_dir,
                              KB_REPORT_MAX_RUNS);
            break;
        }
        names[n] = dup_string(e->d_name);
        if (!names[n]) {
            rc = kb_error_set(err, KB_EFAIL, __FILE__, __LINE__, "report: out of memory");
            break;
        }
        n++;
    }
    closedir(dh);
    if (rc == KB_OK && n == 0)
        rc = kb_error_set(err, KB_EINPUT, __FILE__, __LINE__,
                          "%s: no run here: expected DIR/state.h5 (a run) or DIR/<cycle>/state.h5 "
                          "(a job); run 'kneebench run --out %s' first",
                          job_dir, job_dir);
    if (rc == KB_OK)
        qsort(names, (size_t)n, sizeof names[0], compare_runs);
    for (int i = 0; i < n && rc == KB_OK; i++) {
        char path[KB_REPORT_PATH_MAX + 300];
        snprintf(path, sizeof path, "%s/%s", job_dir, names[i]);
        rc = kb_report_add_run(r, path, err);
    }
    for (int i = 0; i < n; i++)
        kb_free(names[i]);
    KB_CALL(rc);
    char verify[KB_REPORT_PATH_MAX + 32];
    snprintf(verify, sizeof verify, "%s/verify.csv", job_dir);
    if (is_file(verify))
        KB_CALL(kb_report_set_verify(r, verify, err));
    return KB_OK;
}

/* ------------------------------------------------------------ writing */

/* Hard-links src to dst, or copies it when a link is impossible. */
static int link_or_copy(const char *src, const char *dst, kb_error *err)
{
    if (link(src, dst) == 0)
        return KB_OK;
    int in = open(src, O_RDONLY);
    KB_CHECK(err, in >= 0, KB_EINPUT, "%s: cannot open: %s", src, strerror(errno));
    int out = open(dst, O_WRONLY | O_CREAT | O_TRUNC, 0644);
    if (out < 0) {
        close(in);
        KB_FAIL(err, KB_EFAIL, "%s: cannot create: %s", dst, strerror(errno));
    }
    char buf[1 << 16];
    ssize_t n;
    int rc = KB_OK;
    while ((n = read(in, buf, sizeof buf)) > 0) {
        if (write(out, buf, (size_t)n) != n) {
            rc = kb_error_set(err, KB_EFAIL, __FILE__, __LINE__, "%s: write failed: %s", dst,
                              strerror(errno));
            break;
        }
    }
    if (n < 0 && rc == KB_OK)
        rc = kb_error_set(err, KB_EFAIL, __FILE__, __LINE__, "%s: read failed: %s", src, strerror(errno));
    close(in);
    if (close(out) != 0 && rc == KB_OK)
        rc = kb_error_set(err, KB_EFAIL, __FILE__, __LINE__, "%s: %s", dst, strerror(errno));
    return rc;
}

static int copy_media(const kb_report *r, const char *tmp, kb_error *err, int *count)
{
    for (int i = 0; i < r->n_runs; i++) {
        const kb__run *run = r->runs[i];
        char dir[KB_REPORT_PATH_MAX + 200];
        snprintf(dir, sizeof dir, "%s/assets/%s", tmp, run->id);
        KB_CALL(kb_mkdir_p(dir, err));
        for (int k = 0; k < run->n_media; k++) {
            char dst[KB_REPORT_PATH_MAX + 400];
            snprintf(dst, sizeof dst, "%s/%s", tmp, run->media[k].rel);
            KB_CALL(link_or_copy(run->media[k].src, dst, err));
            (*count)++;
        }
    }
    return KB_OK;
}

static void doc_free(kb__doc *d)
{
    for (int i = 0; i < KB_REPORT_MAX_RUNS; i++) {
        for (int k = 0; k < KB__MAX_PLOTS; k++)
            kb__plot_file_clear(&d->plots[i][k]);
        kb__plot_file_clear(&d->compare_plot[i]);
        kb__plot_file_clear(&d->val_run_plot[i]);
    }
    for (int i = 0; i < KB__VAL_MAX_GROUPS; i++) {
        kb__plot_file_clear(&d->val_plot[i]);
    }
    kb_free(d->targets);
    for (int i = 0; i < KB_REPORT_MAX_RUNS; i++)
        if (d->study_of[i] == i)
            kb_free(d->params[i]);
    kb_free(d);
}

static int doc_build(const kb_report *r, kb__doc **out, kb_error *err)
{
    kb__doc *d = kb_calloc(1, sizeof *d);
    KB_CHECK(err, d != NULL, KB_EFAIL, "report: out of memory");
    d->r = r;
    for (int i = 0; i < KB_REPORT_MAX_RUNS; i++)
        d->study_of[i] = -1;
    time_t t = (time_t)r->creation_time;
    struct tm tm;
    gmtime_r(&t, &tm);
    strftime(d->created, sizeof d->created, "%Y-%m-%d %H:%M UTC", &tm);
    d->all_synthetic = r->n_runs > 0;
    for (int i = 0; i < r->n_runs; i++) {
        char st[256];
        kb__run_status(r->runs[i], st, sizeof st);
        d->any_incomplete |= st[0] != '\0';
        d->any_synthetic |= r->runs[i]->synthetic;
        d->all_synthetic &= r->runs[i]->synthetic;
        d->any_measured |= r->runs[i]->measured;
        d->has_validation = d->any_measured;
        const kb__compare *c = r->compare[i];
        if (c) {
            d->has_rigid = 1;
            d->rigid_synthetic |= r->runs[i]->synthetic || (c->rigid && c->rigid->synthetic);
        }
    }
    int cap = 32 * (r->n_runs > 0 ? r->n_runs : 1);
    d->targets = kb_calloc((size_t)cap, sizeof *d->targets);
    if (!d->targets) {
        doc_free(d);
        KB_FAIL(err, KB_EFAIL, "report: out of memory");
    }
    for (int i = 0; i < r->n_runs; i++)
        d->n_targets += kb__targets_for_run(r->runs[i], d->targets + d->n_targets, cap - d->n_targets);
    for (int i = 0; i < r->n_runs; i++) {
        int same = i;
        for (int k = 0; k < i; k++)
            if (r->runs[k]->study_hash == r->runs[i]->study_hash &&
                !strcmp(r->runs[k]->study_text, r->runs[i]->study_text)) {
                same = k;
                break;
            }
        d->study_of[i] = same;
        if (same != i) {
            d->params[i] = d->params[same];
            d->n_params[i] = d->n_params[same];
            continue;
        }
        int rc = kb__params_parse(r->runs[i]->study_text, &d->params[i], &d->n_params[i], err);
        if (rc) {
            kb_error_set(err, rc, __FILE__, __LINE__, "%s/state.h5", r->runs[i]->dir);
            doc_free(d);
            return rc;
        }
    }
    snprintf(d->font_regular, sizeof d->font_regular, "%s/DejaVuSans.ttf", r->font_dir);
    snprintf(d->font_bold, sizeof d->font_bold, "%s/DejaVuSans-Bold.ttf", r->font_dir);
    if (!is_file(d->font_regular) || (!r->no_pdf && !is_file(d->font_bold))) {
        const char *missing = is_file(d->font_regular) ? d->font_bold : d->font_regular;
        kb_error_set(err, KB_EINPUT, __FILE__, __LINE__,
                     "%s: font not found (install fonts-dejavu-core, or give a font directory with "
                     "DejaVuSans.ttf and DejaVuSans-Bold.ttf)",
                     missing);
        doc_free(d);
        return KB_EINPUT;
    }
    *out = d;
    return KB_OK;
}

static int remove_file(const char *path, kb_error *err)
{
    if (unlink(path) == 0 || errno == ENOENT)
        return KB_OK;
    KB_FAIL(err, KB_EFAIL, "%s: cannot remove the earlier report file: %s", path, strerror(errno));
}

static int move(const char *from, const char *to, kb_error *err)
{
    KB_CHECK(err, rename(from, to) == 0, KB_EFAIL, "cannot move %s to %s: %s", from, to,
             strerror(errno));
    return KB_OK;
}

/* Replaces out_dir's report by the finished one in tmp: the old report.html
 * goes first and the new one comes last, so an interruption never leaves a
 * report.html next to the wrong assets. */
static int commit(const char *tmp, const char *out_dir, int with_pdf, kb_error *err)
{
    char a[KB_REPORT_PATH_MAX + 128], b[KB_REPORT_PATH_MAX + 128];
    snprintf(b, sizeof b, "%s/report.html", out_dir);
    KB_CALL(remove_file(b, err));
    snprintf(b, sizeof b, "%s/report.pdf", out_dir);
    KB_CALL(remove_file(b, err));
    snprintf(b, sizeof b, "%s/assets", out_dir);
    KB_CALL(kb_remove_tree(b, err));
    snprintf(a, sizeof a, "%s/assets", tmp);
    KB_CALL(move(a, b, err));
    if (with_pdf) {
        snprintf(a, sizeof a, "%s/report.pdf", tmp);
        snprintf(b, sizeof b, "%s/report.pdf", out_dir);
        KB_CALL(move(a, b, err));
    }
    snprintf(a, sizeof a, "%s/report.html", tmp);
    snprintf(b, sizeof b, "%s/report.html", out_dir);
    KB_CALL(move(a, b, err));
    return KB_OK;
}

int kb_report_write(kb_report *r, const char *out_dir, kb_report_result *res, kb_error *err)
{
    kb_report_result local;
    if (!res)
        res = &local;
    memset(res, 0, sizeof *res);
    double t0 = kb_now();
    KB_CHECK(err, r->n_runs > 0, KB_EINPUT, "report: no runs to report");
    KB_CHECK(err, out_dir && is_dir(out_dir), KB_EINPUT, "%s: the report directory does not exist",
             out_dir ? out_dir : "(null)");
    KB_CHECK(err, strlen(out_dir) < KB_REPORT_PATH_MAX - 64, KB_EINPUT, "report: path too long: %s",
             out_dir);
    char probe[KB_REPORT_PATH_MAX + 32];
    snprintf(probe, sizeof probe, "%s/assets/state.h5", out_dir);
    KB_CHECK(err, !is_file(probe), KB_EINPUT,
             "%s/assets is a run directory: the report would replace it; write the report elsewhere",
             out_dir);

    kb__doc *d = NULL;
    KB_CALL(doc_build(r, &d, err));
    char tmp[KB_REPORT_PATH_MAX + 64], assets[KB_REPORT_PATH_MAX + 80];
    snprintf(tmp, sizeof tmp, "%s/.report.tmp-%ld", out_dir, (long)getpid());
    snprintf(assets, sizeof assets, "%s/assets", tmp);
    int rc = KB_OK;
    KB_CALL_GOTO(rc, done, kb_clean_stale(out_dir, ".report", NULL, err)); /* killed reports */
    KB_CALL_GOTO(rc, done, kb_remove_tree(tmp, err));
    KB_CALL_GOTO(rc, done, kb_mkdir_p(assets, err));
    KB_CALL_GOTO(rc, done, copy_media(r, tmp, err, &res->n_media));

    double t1 = kb_now();
    KB_CALL_GOTO(rc, done, kb__figures_write(d, assets, err));
    KB_CALL_GOTO(rc, done, kb__validation_csv(r, assets, err));
    for (int i = 0; i < r->n_runs; i++) {
        res->n_plots += d->n_plots[i] + d->has_compare_plot[i];
        if (r->compare[i] && r->compare[i]->status == KB__CMP_OK)
            res->n_rigid_compared++;
        else if (r->compare[i])
            res->n_rigid_absent++;
    }
    double t2 = kb_now();
    KB_CALL_GOTO(rc, done, kb__html_write(d, tmp, err));
    double t3 = kb_now();
    if (!r->no_pdf)
        KB_CALL_GOTO(rc, done, kb__pdf_write(d, tmp, &res->pdf_pages, err));
    double t4 = kb_now();
    KB_CALL_GOTO(rc, done, commit(tmp, out_dir, !r->no_pdf, err));

    snprintf(res->html_path, sizeof res->html_path, "%s/report.html", out_dir);
    if (!r->no_pdf)
        snprintf(res->pdf_path, sizeof res->pdf_path, "%s/report.pdf", out_dir);
    snprintf(res->assets_dir, sizeof res->assets_dir, "%s/assets", out_dir);
    res->n_runs = r->n_runs;
    res->any_synthetic = d->any_synthetic;
    res->any_incomplete = d->any_incomplete;
    res->load_s = r->load_s;
    res->plots_s = t2 - t1;
    res->html_s = t3 - t2;
    res->pdf_s = t4 - t3;
    res->total_s = r->load_s + (kb_now() - t0);
done:
    kb_remove_tree(tmp, NULL);
    doc_free(d);
    return rc;
}

int kb_report_build(const char *dir, const kb_report_desc *desc, const char *out_dir,
                    kb_report_result *res, kb_error *err)
{
    KB_CHECK(err, dir && dir[0], KB_EINPUT, "report: no directory given");
    KB_CHECK(err, is_dir(dir), KB_EINPUT, "%s: not a directory (expected a run or a job directory)", dir);
    kb_report *r = NULL;
    KB_CALL(kb_report_create(desc, &r, err));
    char state[KB_REPORT_PATH_MAX + 32];
    snprintf(state, sizeof state, "%s/state.h5", dir);
    int rc;
    if (is_file(state)) {
        rc = kb_report_add_run(r, dir, err);
        char verify[KB_REPORT_PATH_MAX + 32];
        snprintf(verify, sizeof verify, "%s/verify.csv", dir);
        if (rc == KB_OK && is_file(verify))
            rc = kb_report_set_verify(r, verify, err);
    } else {
        rc = kb_report_add_job(r, dir, err);
    }
    if (rc == KB_OK)
        rc = kb_report_write(r, out_dir ? out_dir : dir, res, err);
    kb_report_destroy(&r);
    return rc;
}
