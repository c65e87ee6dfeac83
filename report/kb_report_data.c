/* kb_report_data.c - what the report reads: a run's state (every written
 * row), its INCOMPLETE note and render manifest, the verification table, and
 * the study parameters; and what it computes from them (metrics). */
#define _POSIX_C_SOURCE 200809L
#include <ctype.h>
#include <errno.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#include <yaml.h>

#include "kb_log.h"
#include "kb_csv.h"
#include "kb_report_internal.h"
#include "kb_util.h"

static char *dup_string(const char *s)
{
    size_t n = strlen(s ? s : "");
    char *p = kb_malloc(n + 1);
    if (p)
        memcpy(p, s ? s : "", n + 1);
    return p;
}

static int is_file(const char *path)
{
    struct stat st;
    return stat(path, &st) == 0 && S_ISREG(st.st_mode);
}

/* ------------------------------------------------------------ metrics */

/* The report's run statistics and the cycle metrics (kb_metrics.h); whether
 * the run has a patella comes from the state's provenance. */
void kb__metrics_compute(const kb_step_state *rows, int n, int with_patella, kb__metrics *m)
{
    memset(m, 0, sizeof *m);
    m->min_flexion = m->max_residual = m->mean_iterations = NAN;
    double iters = 0.0;
    for (int i = 0; i < n; i++) {
        const kb_step_state *s = &rows[i];
        int ri = s->reason + 3;
        if (ri >= 0 && ri < 5)
            m->reason_count[ri]++;
        if (s->iterations > m->max_iterations)
            m->max_iterations = s->iterations;
        if (!(m->max_residual >= s->residual))
            m->max_residual = s->residual;
        iters += s->iterations;
        if (s->reason <= 0)
            continue;
        m->n++;
        if (!(m->min_flexion <= s->flexion_deg))
            m->min_flexion = s->flexion_deg;
        for (int k = 0; k < 3; k++) {
            m->max_area[k] = fmax(m->max_area[k], s->area_mm2[k]);
            m->max_pmax[k] = fmax(m->max_pmax[k], s->p_max_MPa[k]);
        }
        m->max_tendon_N = fmax(m->max_tendon_N, s->F_patellar_tendon);
        m->max_quadriceps_N = fmax(m->max_quadriceps_N, s->F_quadriceps);
        m->max_mcl_N = fmax(m->max_mcl_N, s->F_mcl);
        m->max_lcl_N = fmax(m->max_lcl_N, s->F_lcl);
    }
    if (n > 0)
        m->mean_iterations = iters / n;
    kb_metrics_compute(rows, n, with_patella, &m->k);
}

/* ------------------------------------------------------------ CSV */

/* The fields of the current record of r in fld[0 .. max-1] ("" past the
 * last); returns the record's field count. */
static int fields_of(const kb_csv_reader *r, const char **fld, int max)
{
    for (int k = 0; k < max; k++)
        fld[k] = kb_csv_field(r, k);
    return kb_csv_n_fields(r);
}

static int parse_int01(const char *s, int *v)
{
    if (!strcmp(s, "0") || !strcmp(s, "1")) {
        *v = s[0] - '0';
        return 1;
    }
    return 0;
}

int kb__verify_read(const char *path, kb__verify_row **rows_out, int *n_out, kb_error *err)
{
    *rows_out = NULL;
    *n_out = 0;
    kb_csv_reader *r = NULL;
    KB_CALL(kb_csv_open(path, NULL, &r, err));
    int lineno = 0, rc = KB_OK, n = 0, cap = 0, kind, records = 0;
    kb__verify_row *rows = NULL;
    while ((rc = kb_csv_next(r, &kind, err)) == KB_OK && kind == KB_CSV_ROW) {
        lineno = (int)kb_csv_line(r);
        const char *fld[6];
        int nf = fields_of(r, fld, 6);
        if (++records == 1) {
            if (nf != 5 || strcmp(fld[0], "check") || strcmp(fld[1], "measured") ||
                strcmp(fld[2], "tolerance") || strcmp(fld[3], "judged") || strcmp(fld[4], "passed")) {
                rc = kb_error_set(err, KB_EINPUT, __FILE__, __LINE__,
                                  "%s:1: header must be 'check,measured,tolerance,judged,passed'", path);
                break;
            }
            continue;
        }
        if (nf == 1 && fld[0][0] == '\0')
            continue; /* blank line */
        kb__verify_row row;
        memset(&row, 0, sizeof row);
        if (nf != 5 || !parse_int01(fld[3], &row.judged) || !parse_int01(fld[4], &row.passed)) {
            rc = kb_error_set(err, KB_EINPUT, __FILE__, __LINE__,
                              "%s:%d: expected 5 fields check,measured,tolerance,judged,passed with "
                              "judged and passed 0 or 1",
                              path, lineno);
            break;
        }
        snprintf(row.check, sizeof row.check, "%s", fld[0]);
        snprintf(row.measured, sizeof row.measured, "%s", fld[1]);
        snprintf(row.tolerance, sizeof row.tolerance, "%s", fld[2]);
        if (n == cap) {
            cap = cap ? 2 * cap : 16;
            kb__verify_row *p = kb_realloc(rows, (size_t)cap * sizeof *p);
            if (!p) {
                rc = kb_error_set(err, KB_EFAIL, __FILE__, __LINE__, "%s: out of memory", path);
                break;
            }
            rows = p;
        }
        rows[n++] = row;
    }
    if (rc == KB_OK && records == 0)
        rc = kb_error_set(err, KB_EINPUT, __FILE__, __LINE__, "%s: empty file (expected a header)", path);
    kb_csv_close(&r);
    if (rc) {
        kb_free(rows);
        return rc;
    }
    *rows_out = rows;
    *n_out = n;
    return KB_OK;
}

/* ------------------------------------------------------------ manifest */

static const char *mime_of(const char *path)
{
    const char *dot = strrchr(path, '.');
    if (!dot)
        return NULL;
    if (!strcmp(dot, ".mp4")) return "video/mp4";
    if (!strcmp(dot, ".webm")) return "video/webm";
    if (!strcmp(dot, ".png")) return "image/png";
    if (!strcmp(dot, ".jpg") || !strcmp(dot, ".jpeg")) return "image/jpeg";
    return NULL;
}

static int safe_word(const char *s)
{
    for (; *s; s++)
        if (!isalnum((unsigned char)*s) && *s != '_' && *s != '-')
            return 0;
    return 1;
}

static int read_manifest(kb__run *run, const char *path, kb_error *err)
{
    kb_csv_reader *r = NULL;
    KB_CALL(kb_csv_open(path, NULL, &r, err));
    int lineno = 0, rc = KB_OK, cap = 0, kind, records = 0;
    while ((rc = kb_csv_next(r, &kind, err)) == KB_OK && kind == KB_CSV_ROW) {
        lineno = (int)kb_csv_line(r);
        const char *fld[7];
        int nf = fields_of(r, fld, 7);
        if (++records == 1) {
            if (nf != 6 || strcmp(fld[0], "kind") || strcmp(fld[1], "view") || strcmp(fld[2], "tag") ||
                strcmp(fld[3], "step") || strcmp(fld[4], "flexion_deg") || strcmp(fld[5], "path")) {
                rc = kb_error_set(err, KB_EINPUT, __FILE__, __LINE__,
                                  "%s:1: header must be 'kind,view,tag,step,flexion_deg,path'", path);
                break;
            }
            continue;
        }
        if (nf == 1 && fld[0][0] == '\0')
            continue;
        if (nf != 6) {
            rc = kb_error_set(err, KB_EINPUT, __FILE__, __LINE__,
                              "%s:%d: expected 6 fields kind,view,tag,step,flexion_deg,path, got %d",
                              path, lineno, nf);
            break;
        }
        kb__media md;
        memset(&md, 0, sizeof md);
        if (!strcmp(fld[0], "video"))
            md.is_video = 1;
        else if (strcmp(fld[0], "keyframe")) {
            rc = kb_error_set(err, KB_EINPUT, __FILE__, __LINE__,
                              "%s:%d: kind '%s': expected video or keyframe", path, lineno, fld[0]);
            break;
        }
        if (!fld[1][0] || !safe_word(fld[1]) || strlen(fld[1]) >= sizeof md.view ||
            !safe_word(fld[2]) || strlen(fld[2]) >= sizeof md.tag) {
            rc = kb_error_set(err, KB_EINPUT, __FILE__, __LINE__,
                              "%s:%d: view '%s' / tag '%s': expected short words of letters, digits, _ -",
                              path, lineno, fld[1], fld[2]);
            break;
        }
        snprintf(md.view, sizeof md.view, "%s", fld[1]);
        snprintf(md.tag, sizeof md.tag, "%s", fld[2]);
        char *end = NULL;
        md.step = -1;
        if (fld[3][0]) {
            long v = strtol(fld[3], &end, 10);
            if (*end || v < 0 || v > 1000000) {
                rc = kb_error_set(err, KB_EINPUT, __FILE__, __LINE__,
                                  "%s:%d: step '%s': expected a step number", path, lineno, fld[3]);
                break;
            }
            md.step = (int)v;
        }
        md.flexion_deg = NAN;
        if (fld[4][0]) {
            md.flexion_deg = strtod(fld[4], &end);
            if (*end || !isfinite(md.flexion_deg)) {
                rc = kb_error_set(err, KB_EINPUT, __FILE__, __LINE__,
                                  "%s:%d: flexion_deg '%s': expected a number (deg)", path, lineno,
                                  fld[4]);
                break;
            }
        }
        const char *rel = fld[5];
        const char *mime = mime_of(rel);
        if (!rel[0] || rel[0] == '/' || strstr(rel, "..") || !mime ||
            (md.is_video != !strncmp(mime, "video/", 6))) {
            rc = kb_error_set(err, KB_EINPUT, __FILE__, __LINE__,
                              "%s:%d: path '%s': expected a path inside the run directory ending in "
                              "%s",
                              path, lineno, rel, md.is_video ? ".mp4 or .webm" : ".png or .jpg");
            break;
        }
        snprintf(md.mime, sizeof md.mime, "%s", mime);
        snprintf(md.src, sizeof md.src, "%s/%s", run->dir, rel);
        if (!is_file(md.src)) {
            rc = kb_error_set(err, KB_EINPUT, __FILE__, __LINE__,
                              "%s:%d: %s is listed but does not exist (re-run 'kneebench render %s')",
                              path, lineno, md.src, run->dir);
            break;
        }
        const char *base = strrchr(rel, '/');
        base = base ? base + 1 : rel;
        snprintf(md.rel, sizeof md.rel, "assets/%s/%s", run->id, base);
        for (int k = 0; k < run->n_media; k++)
            if (!strcmp(run->media[k].rel, md.rel)) /* two files with one name: keep both */
                snprintf(md.rel, sizeof md.rel, "assets/%s/%d-%s", run->id, run->n_media, base);
        if (run->n_media == cap) {
            cap = cap ? 2 * cap : 16;
            kb__media *p = kb_realloc(run->media, (size_t)cap * sizeof *p);
            if (!p) {
                rc = kb_error_set(err, KB_EFAIL, __FILE__, __LINE__, "%s: out of memory", path);
                break;
            }
            run->media = p;
        }
        run->media[run->n_media++] = md;
    }
    if (rc == KB_OK && records == 0)
        rc = kb_error_set(err, KB_EINPUT, __FILE__, __LINE__, "%s: empty file (expected a header)", path);
    kb_csv_close(&r);
    return rc;
}

/* ------------------------------------------------------------ runs */

static void make_id(const char *dir, char *id, size_t size)
{
    char tmp[KB_REPORT_PATH_MAX];
    snprintf(tmp, sizeof tmp, "%s", dir);
    size_t L = strlen(tmp);
    while (L > 1 && tmp[L - 1] == '/')
        tmp[--L] = '\0';
    const char *base = strrchr(tmp, '/');
    base = base ? base + 1 : tmp;
    if (!strcmp(base, ".") || !base[0])
        base = "run";
    size_t k = 0;
    for (; *base && k + 1 < size; base++)
        id[k++] = (isalnum((unsigned char)*base) || *base == '-' || *base == '_') ? *base : '_';
    id[k] = '\0';
}

int kb__run_load(const char *dir, kb__run **out, kb_error *err)
{
    *out = NULL;
    KB_CHECK(err, strlen(dir) < KB_REPORT_PATH_MAX - 64, KB_EINPUT, "report: path too long: %s", dir);
    kb_state_reader *rd = NULL;
    KB_CALL(kb_state_reader_open(dir, &rd, err));
    int rc = KB_OK;
    kb__run *run = kb_calloc(1, sizeof *run);
    if (!run) {
        kb_state_reader_destroy(&rd);
        KB_FAIL(err, KB_EFAIL, "report: out of memory");
    }
    snprintf(run->dir, sizeof run->dir, "%s", dir);
    make_id(dir, run->id, sizeof run->id);
    const kb_run_info *in = kb_state_reader_info(rd);
    run->program_version = dup_string(in->program_version);
    run->git_revision = dup_string(in->git_revision);
    run->study_name = dup_string(in->study_name);
    run->study_text = dup_string(in->study_text);
    run->cycle = dup_string(in->cycle_name);
    run->load_source = dup_string(in->load_source);
    run->load_hash = in->load_hash;
    run->synthetic = in->synthetic;
    run->measured = in->measured;
    run->load_provenance = dup_string(in->load_provenance ? in->load_provenance : "");
    snprintf(run->unmeasured, sizeof run->unmeasured, "%s", in->unmeasured ? in->unmeasured : "");
    snprintf(run->fill_note, sizeof run->fill_note, "%s", in->fill_note ? in->fill_note : "");
    run->with_patella = in->with_patella;
    run->n_steps = in->n_steps;
    run->body_weight_N = in->body_weight_N;
    run->rows = kb_state_reader_steps(rd);
    run->complete = kb_state_reader_complete(rd);
    run->wall_time_s = kb_state_reader_wall_time(rd);
    if (!run->program_version || !run->git_revision || !run->study_name || !run->study_text ||
        !run->cycle || !run->load_source || !run->load_provenance) {
        rc = kb_error_set(err, KB_EFAIL, __FILE__, __LINE__, "report: out of memory");
        goto done;
    }
    run->study_hash = kb_hash64(run->study_text, strlen(run->study_text), KB_HASH64_SEED);
    run->steps = kb_calloc((size_t)(run->rows > 0 ? run->rows : 1), sizeof *run->steps);
    if (!run->steps) {
        rc = kb_error_set(err, KB_EFAIL, __FILE__, __LINE__, "report: out of memory");
        goto done;
    }
    run->insert_elements = in->insert_volume.n_elements;
    run->peak_von_mises_MPa = run->peak_von_mises_flexion = NAN;
    run->max_eqps = run->max_eqps_flexion = NAN;
    for (int i = 0; i < run->rows; i++) {
        kb_step_state *s = &run->steps[i];
        KB_CALL_GOTO(rc, done, kb_state_reader_read_step(rd, i, s, err));
        /* the per-face fields of a deformable run: only their peaks are kept */
        for (size_t f = 0; s->reason > 0 && f < in->n_insert_faces; f++) {
            double vm = s->insert_von_mises_MPa ? s->insert_von_mises_MPa[f] : NAN;
            double ep = s->insert_eqps ? s->insert_eqps[f] : NAN;
            if (vm > run->peak_von_mises_MPa || (isnan(run->peak_von_mises_MPa) && isfinite(vm))) {
                run->peak_von_mises_MPa = vm;
                run->peak_von_mises_flexion = s->flexion_deg;
            }
            if (ep > run->max_eqps || (isnan(run->max_eqps) && isfinite(ep))) {
                run->max_eqps = ep;
                run->max_eqps_flexion = s->flexion_deg;
            }
        }
        s->insert_pressure_MPa = NULL;
        s->patella_pressure_MPa = NULL;
        s->insert_von_mises_MPa = NULL;
        s->insert_eqps = NULL;
    }
    kb__metrics_compute(run->steps, run->rows, run->with_patella, &run->m);
    /* a moment the load file does not measure is not compared with its fill */
    for (int k = 0; k < 3; k++)
        if (kb__moment_unmeasured(run, k))
            run->m.k.value[KB_METRIC_MOMENT_RMSE_X_NM + k] =
                run->m.k.value[KB_METRIC_MOMENT_NRMSE_X_PCT + k] =
                    run->m.k.value[KB_METRIC_MOMENT_R_X + k] = NAN;

    char path[KB_REPORT_PATH_MAX + 64];
    snprintf(path, sizeof path, "%s/INCOMPLETE", dir);
    if (is_file(path)) {
        run->has_incomplete_file = 1;
        char *text = NULL;
        if (kb_read_file(path, &text, NULL, NULL) == KB_OK) {
            snprintf(run->incomplete_note, sizeof run->incomplete_note, "%s", text);
            size_t L = strlen(run->incomplete_note);
            while (L > 0 && isspace((unsigned char)run->incomplete_note[L - 1]))
                run->incomplete_note[--L] = '\0';
        }
        kb_free(text);
    }
    snprintf(path, sizeof path, "%s/render/manifest.csv", dir);
    if (is_file(path)) {
        run->manifest_present = 1;
        KB_CALL_GOTO(rc, done, read_manifest(run, path, err));
    }
done:
    kb_state_reader_destroy(&rd);
    if (rc)
        kb__run_free(&run);
    *out = run;
    return rc;
}

void kb__run_free(kb__run **run)
{
    if (!run || !*run)
        return;
    kb__run *r = *run;
    kb_free(r->program_version);
    kb_free(r->git_revision);
    kb_free(r->study_name);
    kb_free(r->study_text);
    kb_free(r->cycle);
    kb_free(r->load_source);
    kb_free(r->load_provenance);
    kb_free(r->steps);
    kb_free(r->media);
    kb_free(r);
    *run = NULL;
}

/* ------------------------------------------------------------ study parameters */

static const struct {
    const char *suffix, *unit;
} unit_suffixes[] = {
    {"_N_per_mm", "N/mm"}, {"_per_mm2", "1/mm²"}, {"_mm2", "mm²"}, {"_MPa", "MPa"},
    {"_Nm", "Nm"},         {"_mm", "mm"},        {"_deg", "deg"},  {"_N", "N"},
    {"_s", "s"},           {"_pct", "%"},
};

static const char *unit_of(const char *key, int is_text)
{
    const char *leaf = strrchr(key, '.');
    leaf = leaf ? leaf + 1 : key;
    for (size_t i = 0; i < sizeof unit_suffixes / sizeof unit_suffixes[0]; i++) {
        size_t ls = strlen(leaf), ss = strlen(unit_suffixes[i].suffix);
        if (ls > ss && !strcmp(leaf + ls - ss, unit_suffixes[i].suffix))
            return unit_suffixes[i].unit;
    }
    if (!strcmp(leaf, "video_width") || !strcmp(leaf, "video_height"))
        return "px";
    if (!strcmp(leaf, "video_fps"))
        return "1/s";
    if (!strcmp(leaf, "steps") || !strcmp(leaf, "max_iterations") || !strcmp(leaf, "max_bisections"))
        return "count";
    return is_text ? "" : "1";
}

typedef struct yctx {
    char path[16][64];
    int is_seq[16], seq_index[16];
    int depth;
    int expect_key[16];
    char flow[256];
    int in_flow;
    kb__param *params;
    int n, cap;
    int oom;
} yctx;

static void key_path(const yctx *y, char *buf, size_t size)
{
    buf[0] = '\0';
    size_t L = 0;
    for (int d = 0; d < y->depth; d++) {
        int n;
        if (y->is_seq[d])
            n = snprintf(buf + L, size - L, "[%d]", y->seq_index[d]);
        else
            n = snprintf(buf + L, size - L, "%s%s", L ? "." : "", y->path[d]);
        if (n < 0 || (size_t)n >= size - L)
            return;
        L += (size_t)n;
    }
}

static void add_param(yctx *y, const char *value, int is_text)
{
    if (y->n == y->cap) {
        int cap = y->cap ? 2 * y->cap : 64;
        kb__param *p = kb_realloc(y->params, (size_t)cap * sizeof *p);
        if (!p) {
            y->oom = 1;
            return;
        }
        y->params = p;
        y->cap = cap;
    }
    kb__param *p = &y->params[y->n++];
    key_path(y, p->key, sizeof p->key);
    snprintf(p->value, sizeof p->value, "%s", is_text && !value[0] ? "\"\"" : value);
    snprintf(p->unit, sizeof p->unit, "%s", unit_of(p->key, is_text));
}

/* Called for a scalar or after a completed flow sequence at the current
 * position: in a mapping, alternate key / value; in a sequence, an item. */
static void on_value(yctx *y, const char *text, int is_text, int is_key_candidate)
{
    int d = y->depth - 1;
    if (d < 0)
        return;
    if (!y->is_seq[d]) {
        if (y->expect_key[d] && is_key_candidate) {
            snprintf(y->path[d], sizeof y->path[d], "%s", text);
            y->expect_key[d] = 0;
            return;
        }
        add_param(y, text, is_text);
        y->expect_key[d] = 1;
    } else {
        add_param(y, text, is_text);
        y->seq_index[d]++;
    }
}

/* A new nested node (mapping or block sequence) starts at the current position. */
static void push(yctx *y, int is_seq)
{
    int d = y->depth;
    if (d >= 15)
        return;
    if (d > 0 && !y->is_seq[d - 1])
        y->expect_key[d - 1] = 0;
    y->is_seq[d] = is_seq;
    y->seq_index[d] = 0;
    y->expect_key[d] = 1;
    y->path[d][0] = '\0';
    y->depth++;
}

static void pop(yctx *y)
{
    if (y->depth > 0)
        y->depth--;
    int d = y->depth - 1;
    if (d >= 0) {
        if (y->is_seq[d])
            y->seq_index[d]++;
        else
            y->expect_key[d] = 1;
    }
}

/* The mapping key pending at depth d is part of the path of the node below;
 * the scalar path entries are kept in path[d] for mappings. For sequences the
 * key is the parent's path entry plus [i]. */
int kb__params_parse(const char *text, kb__param **params, int *n, kb_error *err)
{
    *params = NULL;
    *n = 0;
    yaml_parser_t parser;
    KB_CHECK(err, yaml_parser_initialize(&parser), KB_EFAIL, "study: cannot start the YAML parser");
    yaml_parser_set_input_string(&parser, (const unsigned char *)text, strlen(text));
    yctx *y = kb_calloc(1, sizeof *y);
    if (!y) {
        yaml_parser_delete(&parser);
        KB_FAIL(err, KB_EFAIL, "study: out of memory");
    }
    int rc = KB_OK, done = 0;
    int flow_depth = 0;
    while (!done) {
        yaml_event_t ev;
        if (!yaml_parser_parse(&parser, &ev)) {
            rc = kb_error_set(err, KB_EINPUT, __FILE__, __LINE__,
                              "study text in the state, line %lu: %s",
                              (unsigned long)parser.problem_mark.line + 1,
                              parser.problem ? parser.problem : "YAML error");
            break;
        }
        switch (ev.type) {
        case YAML_STREAM_END_EVENT: done = 1; break;
        case YAML_MAPPING_START_EVENT:
            if (flow_depth == 0)
                push(y, 0);
            break;
        case YAML_MAPPING_END_EVENT:
            if (flow_depth == 0)
                pop(y);
            break;
        case YAML_SEQUENCE_START_EVENT:
            if (flow_depth > 0 || ev.data.sequence_start.style == YAML_FLOW_SEQUENCE_STYLE) {
                if (flow_depth == 0)
                    snprintf(y->flow, sizeof y->flow, "[");
                else
                    strncat(y->flow, y->flow[strlen(y->flow) - 1] == '[' ? "[" : ", [",
                            sizeof y->flow - strlen(y->flow) - 1);
                flow_depth++;
            } else {
                push(y, 1);
            }
            break;
        case YAML_SEQUENCE_END_EVENT:
            if (flow_depth > 0) {
                strncat(y->flow, "]", sizeof y->flow - strlen(y->flow) - 1);
                if (--flow_depth == 0)
                    on_value(y, y->flow, 0, 0);
            } else {
                pop(y);
            }
            break;
        case YAML_SCALAR_EVENT: {
            const char *v = (const char *)ev.data.scalar.value;
            if (flow_depth > 0) {
                if (y->flow[strlen(y->flow) - 1] != '[')
                    strncat(y->flow, ", ", sizeof y->flow - strlen(y->flow) - 1);
                strncat(y->flow, v, sizeof y->flow - strlen(y->flow) - 1);
            } else {
                int quoted = ev.data.scalar.style == YAML_SINGLE_QUOTED_SCALAR_STYLE ||
                             ev.data.scalar.style == YAML_DOUBLE_QUOTED_SCALAR_STYLE;
                char *end = NULL;
                strtod(v, &end);
                int is_text = quoted || !v[0] || *end != '\0';
                on_value(y, v, is_text, 1);
            }
            break;
        }
        default: break;
        }
        yaml_event_delete(&ev);
    }
    yaml_parser_delete(&parser);
    if (rc == KB_OK && y->oom)
        rc = kb_error_set(err, KB_EFAIL, __FILE__, __LINE__, "study: out of memory");
    if (rc) {
        kb_free(y->params);
        kb_free(y);
        return rc;
    }
    *params = y->params;
    *n = y->n;
    kb_free(y);
    return KB_OK;
}
