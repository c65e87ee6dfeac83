/* kb_loads.c - load cycles: what all readers share (validation, units,
 * body-weight scaling, mirroring), resampling, the CSV writer and the
 * dispatch by file extension. The readers live in kb_loads_csv.c,
 * kb_loads_akf.c and kb_loads_xlsx.c, the synthetic stand-in in
 * kb_loads_synth.c. */
#define _XOPEN_SOURCE 700
#include "kb_loads.h"

#include <ctype.h>
#include <errno.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "kb_csv.h"
#include "kb_loads_internal.h"
#include "kb_util.h"

/* ------------------------------------------------------------ small helpers */

void kb__lower(const char *s, char *buf, size_t size)
{
    size_t i = 0;
    for (; s[i] && i + 1 < size; i++)
        buf[i] = (char)tolower((unsigned char)s[i]);
    buf[i] = '\0';
}

int kb__parse_number(const char *token, int decimal_comma, double *value)
{
    return kb_csv_parse_double(token, decimal_comma, value);
}

const char *kb__side_from_file_name(const char *path)
{
    const char *base = strrchr(path, '/');
    base = base ? base + 1 : path;
    if (toupper((unsigned char)base[0]) != 'K' || !isdigit((unsigned char)base[1]))
        return "";
    const char *p = base + 1;
    while (isdigit((unsigned char)*p))
        p++;
    char side = (char)toupper((unsigned char)*p);
    if ((side != 'L' && side != 'R') || (p[1] != '_' && p[1] != '.' && p[1] != '-'))
        return "";
    return side == 'L' ? "left" : "right";
}

/* ------------------------------------------------------------ raw samples */

void kb__load_raw_init(kb__load_raw *raw, const char *path)
{
    memset(raw, 0, sizeof *raw);
    snprintf(raw->path, sizeof raw->path, "%s", path);
}

void kb__load_raw_free(kb__load_raw *raw)
{
    kb_free(raw->time);
    kb_free(raw->pct);
    kb_free(raw->flexion_deg);
    kb_free(raw->force);
    kb_free(raw->moment);
    kb_free(raw->line);
    kb_free(raw->ref);
    raw->ref = NULL;
    raw->time = raw->pct = raw->flexion_deg = raw->force = raw->moment = NULL;
    raw->line = NULL;
    raw->n = raw->cap = 0;
}

static int grow(void **p, size_t elem, size_t cap)
{
    void *q = *p ? kb_realloc(*p, elem * cap) : kb_malloc(elem * cap);
    if (!q)
        return 0;
    *p = q;
    return 1;
}

int kb__load_raw_push(kb__load_raw *raw, long line, double time, double pct, double flexion_deg,
                      const double force[3], const double moment[3], kb_error *err)
{
    if (raw->n == raw->cap) {
        size_t cap = raw->cap ? 2 * raw->cap : 1024;
        int ok = grow((void **)&raw->time, sizeof(double), cap) &&
                 grow((void **)&raw->pct, sizeof(double), cap) &&
                 grow((void **)&raw->flexion_deg, sizeof(double), cap) &&
                 grow((void **)&raw->force, 3 * sizeof(double), cap) &&
                 grow((void **)&raw->moment, 3 * sizeof(double), cap) &&
                 grow((void **)&raw->line, sizeof(long), cap) &&
                 grow((void **)&raw->ref, 2 * sizeof(double), cap);
        KB_CHECK(err, ok, KB_EFAIL, "%s: out of memory reading samples", raw->path);
        raw->cap = cap;
    }
    size_t i = raw->n++;
    raw->time[i] = time;
    raw->pct[i] = pct;
    raw->flexion_deg[i] = flexion_deg;
    raw->line[i] = line;
    raw->ref[2 * i] = raw->ref[2 * i + 1] = NAN;
    for (int k = 0; k < 3; k++) {
        raw->force[3 * i + k] = force ? force[k] : 0.0;
        raw->moment[3 * i + k] = moment ? moment[k] : 0.0;
    }
    return KB_OK;
}

const char *kb__load_raw_where(const kb__load_raw *raw, long line, char *buf, size_t size)
{
    if (raw->sheet[0])
        snprintf(buf, size, "%s: sheet '%s' row %ld", raw->path, raw->sheet, line);
    else
        snprintf(buf, size, "%s:%ld", raw->path, line);
    return buf;
}

/* Checks count, time order and flexion range with file/line/column messages. */
static int validate_raw(const kb__load_raw *raw, kb_error *err)
{
    char where[KB_PATH_MAX + 128];
    long last = raw->n ? raw->line[raw->n - 1] : raw->header_line;
    KB_CHECK(err, raw->n >= KB__MIN_SAMPLES, KB_EINPUT,
             "%s: %s: only %zu data samples (after the column names on %s %ld); at least %d are needed",
             kb__load_raw_where(raw, last, where, sizeof where), raw->time_col, raw->n,
             raw->sheet[0] ? "row" : "line", raw->header_line, KB__MIN_SAMPLES);
    for (size_t i = 1; i < raw->n; i++)
        KB_CHECK(err, raw->time[i] > raw->time[i - 1], KB_EINPUT,
                 "%s: %s: value %g is not greater than the previous sample's %g: time must increase strictly",
                 kb__load_raw_where(raw, raw->line[i], where, sizeof where), raw->time_col,
                 raw->time[i], raw->time[i - 1]);
    for (size_t i = 0; i < raw->n; i++) {
        const double *F = raw->force + 3 * i, *M = raw->moment + 3 * i;
        double largest = fabs(raw->time[i]);
        for (int k = 0; k < 3; k++)
            largest = fmax(largest, fmax(fabs(F[k]), fabs(M[k])));
        KB_CHECK(err, largest <= KB__SAMPLE_ABS_MAX, KB_EINPUT,
                 "%s: a time, force or moment value of magnitude %g: expected at most %g in the "
                 "file's units (is the file damaged?)",
                 kb__load_raw_where(raw, raw->line[i], where, sizeof where), largest,
                 KB__SAMPLE_ABS_MAX);
        double f = raw->flexion_deg[i];
        KB_CHECK(err, f >= KB__FLEXION_MIN_DEG && f <= KB__FLEXION_MAX_DEG, KB_EINPUT,
                 "%s: %s: flexion %g deg is implausible: expected %g..%g deg (is the column in radians?)",
                 kb__load_raw_where(raw, raw->line[i], where, sizeof where), raw->flexion_col, f,
                 KB__FLEXION_MIN_DEG, KB__FLEXION_MAX_DEG);
    }
    return KB_OK;
}

int kb__load_cycle_alloc(kb_load_cycle *c, size_t n, kb_error *err)
{
    memset(c, 0, sizeof *c);
    c->time_s = kb_calloc(n, sizeof(double));
    c->cycle_pct = kb_calloc(n, sizeof(double));
    c->flexion_deg = kb_calloc(n, sizeof(double));
    c->force_N = kb_calloc(3 * n, sizeof(double));
    c->moment_Nm = kb_calloc(3 * n, sizeof(double));
    if (!c->time_s || !c->cycle_pct || !c->flexion_deg || !c->force_N || !c->moment_Nm) {
        kb_load_cycle_free(c);
        KB_FAIL(err, KB_EFAIL, "out of memory for a load cycle of %zu samples", n);
    }
    c->n = n;
    return KB_OK;
}

static void append_provenance(char *dst, size_t size, const char *text)
{
    size_t n = strlen(dst);
    if (n + 1 >= size)
        return;
    snprintf(dst + n, size - n, "%s%s", n ? "; " : "", text);
}

int kb__load_raw_finish(kb__load_raw *raw, const kb_load_options *opt, kb_load_cycle *out,
                        kb_error *err)
{
    static const kb_load_options no_options;
    if (!opt)
        opt = &no_options;
    KB_CALL(validate_raw(raw, err));

    /* Side: the caller's word, then the file's, then the file name, then right. */
    const char *side = opt->side && opt->side[0] ? opt->side
                       : raw->side[0]            ? raw->side
                                                 : kb__side_from_file_name(raw->path);
    if (!side[0])
        side = "right";
    KB_CHECK(err, !strcmp(side, "left") || !strcmp(side, "right"), KB_EINPUT,
             "%s: side '%s': expected 'left' or 'right'", raw->path, side);
    int mirror = !strcmp(side, "left");

    double source = raw->source_body_weight_N;
    /* A measured subject runs at its own load level unless told otherwise. */
    double target = opt->body_weight_N > 0           ? opt->body_weight_N
                    : raw->measured && source > 0    ? source
                                                     : KB__DEFAULT_BODY_WEIGHT_N;
    /* Absolute values are scaled by target/source when the file states its
     * body weight; %BW values only need the target. */
    double ratio = source > 0 ? target / source : 1.0;
    double fscale = raw->force_unit == KB__FORCE_PCTBW ? target / 100.0
                    : raw->force_unit == KB__FORCE_KN  ? 1000.0 * ratio
                                                       : ratio;
    double mscale = raw->moment_unit == KB__MOMENT_PCTBWM ? target / 100.0
                    : raw->moment_unit == KB__MOMENT_NMM  ? 0.001 * ratio
                                                          : ratio;

    KB_CALL(kb__load_cycle_alloc(out, raw->n, err));
    if (raw->has_ref) {
        out->ref_medial_N = kb_calloc(raw->n, sizeof(double));
        out->ref_lateral_N = kb_calloc(raw->n, sizeof(double));
        if (!out->ref_medial_N || !out->ref_lateral_N) {
            kb_load_cycle_free(out);
            KB_FAIL(err, KB_EFAIL, "out of memory for the reference columns");
        }
    }
    /* N values (the reference columns are N) scale by target/source. */
    for (size_t i = 0; i < raw->n && raw->has_ref; i++) {
        double med = raw->ref[2 * i] * ratio, lat = raw->ref[2 * i + 1] * ratio;
        out->ref_medial_N[i] = med; /* anatomical sides: mirroring keeps them */
        out->ref_lateral_N[i] = lat;
    }
    out->measured = raw->measured;
    out->unmeasured = raw->unmeasured;
    snprintf(out->fill_note, sizeof out->fill_note, "%s", raw->fill_note);
    double t0 = raw->time[0], t1 = raw->time[raw->n - 1];
    /* A cycle_pct column next to time_s is kept as written (a CSV written
     * by kneebench reads back unchanged), else % follows from the time. */
    int keep_pct = !raw->time_is_pct;
    for (size_t i = 0; i < raw->n && keep_pct; i++)
        keep_pct = isfinite(raw->pct[i]);
    for (size_t i = 0; i < raw->n; i++) {
        double u = keep_pct ? raw->pct[i] / 100.0 : (raw->time[i] - t0) / (t1 - t0);
        /* A cycle-% column becomes a 1 s cycle: time_s = pct / 100. */
        out->time_s[i] = raw->time_is_pct ? raw->time[i] / 100.0 : raw->time[i];
        out->cycle_pct[i] = 100.0 * u;
        out->flexion_deg[i] = raw->flexion_deg[i];
        for (int k = 0; k < 3; k++) {
            out->force_N[3 * i + k] = raw->force[3 * i + k] * fscale;
            out->moment_Nm[3 * i + k] = raw->moment[3 * i + k] * mscale;
        }
        if (mirror) {
            /* x -> -x: the force's x component flips; moments are axial
             * vectors, so under a reflection their y and z components flip. */
            out->force_N[3 * i + 0] = -out->force_N[3 * i + 0];
            out->moment_Nm[3 * i + 1] = -out->moment_Nm[3 * i + 1];
            out->moment_Nm[3 * i + 2] = -out->moment_Nm[3 * i + 2];
        }
    }
    out->body_weight_N = target;
    out->synthetic = raw->synthetic;
    out->source_hash = raw->hash;
    snprintf(out->source, sizeof out->source, "%s", raw->path);
    if (opt->name && opt->name[0]) {
        snprintf(out->name, sizeof out->name, "%s", opt->name);
    } else if (raw->name[0]) {
        snprintf(out->name, sizeof out->name, "%s", raw->name);
    } else {
        const char *base = strrchr(raw->path, '/');
        base = base ? base + 1 : raw->path;
        snprintf(out->name, sizeof out->name, "%.*s", (int)sizeof out->name - 1, base);
        char *dot = strrchr(out->name, '.');
        if (dot && dot != out->name)
            *dot = '\0';
    }
    snprintf(out->provenance, sizeof out->provenance, "%s", raw->provenance);
    char note[256];
    if (mirror) {
        append_provenance(out->provenance, sizeof out->provenance,
                          "left knee mirrored to the right (Fx, My, Mz negated)");
    }
    if (raw->force_unit == KB__FORCE_PCTBW || raw->moment_unit == KB__MOMENT_PCTBWM) {
        snprintf(note, sizeof note, "%%BW values converted with body weight %g N", target);
        append_provenance(out->provenance, sizeof out->provenance, note);
    }
    if (source > 0 && ratio != 1.0) {
        snprintf(note, sizeof note, "scaled from body weight %g N to %g N", source, target);
        append_provenance(out->provenance, sizeof out->provenance, note);
    }
    if (!raw->has_moments)
        append_provenance(out->provenance, sizeof out->provenance,
                          "no moment columns: moments set to 0");
    return KB_OK;
}

/* ------------------------------------------------------------ public API */

static const char *const channel_names[6] = {"Fx_N", "Fy_N", "Fz_N", "Mx_Nm", "My_Nm", "Mz_Nm"};

const char *kb_load_channel_names(unsigned mask, char *buf, size_t size)
{
    size_t len = 0;
    buf[0] = '\0';
    for (int k = 0; k < 6; k++)
        if (mask & (1u << k) && len < size)
            len += (size_t)snprintf(buf + len, size - len, "%s%s", len ? " " : "", channel_names[k]);
    return buf;
}

unsigned kb__load_channel_mask(const char *names)
{
    unsigned mask = 0;
    for (int k = 0; k < 6; k++) {
        const char *p = names;
        size_t n = strlen(channel_names[k]);
        while ((p = strstr(p, channel_names[k])) != NULL) {
            int start = p == names || p[-1] == ' ' || p[-1] == ',';
            int end = p[n] == '\0' || p[n] == ' ' || p[n] == ',';
            if (start && end)
                mask |= 1u << k;
            p += n;
        }
    }
    return mask;
}

static int has_extension(const char *path, const char *ext)
{
    size_t n = strlen(path), m = strlen(ext);
    if (n < m)
        return 0;
    for (size_t i = 0; i < m; i++)
        if (tolower((unsigned char)path[n - m + i]) != ext[i])
            return 0;
    return 1;
}

int kb_load_cycle_read(const char *path, const kb_load_options *opt, kb_load_cycle *out,
                       kb_error *err)
{
    static const kb_load_options no_options;
    if (!opt)
        opt = &no_options;
    memset(out, 0, sizeof *out);
    kb__load_raw raw;
    kb__load_raw_init(&raw, path);
    int rc;
    if (has_extension(path, ".csv")) {
        rc = kb__load_read_csv(path, opt, &raw, err);
    } else if (has_extension(path, ".akf") || has_extension(path, ".txt")) {
        rc = kb__load_read_akf(path, opt, &raw, err);
    } else if (has_extension(path, ".xlsx")) {
        rc = kb__load_read_xlsx(path, opt, &raw, err);
    } else {
        rc = kb_error_set(err, KB_EINPUT, __FILE__, __LINE__,
                          "%s: unknown load file type: expected .csv (kneebench CSV), .akf/.txt "
                          "(OrthoLoad AKF) or .xlsx (OrthoLoad workbook)",
                          path);
    }
    if (rc == KB_OK)
        rc = kb__load_raw_finish(&raw, opt, out, err);
    kb__load_raw_free(&raw);
    return rc;
}

static double lerp_at(const double *t, const double *v, size_t stride, size_t n, size_t *seg,
                      double x)
{
    /* seg is a running segment index: queries come in increasing x. */
    while (*seg + 2 < n && t[*seg + 1] < x)
        (*seg)++;
    size_t j = *seg;
    double w = (x - t[j]) / (t[j + 1] - t[j]);
    if (w < 0)
        w = 0;
    if (w > 1)
        w = 1;
    return v[j * stride] + w * (v[(j + 1) * stride] - v[j * stride]);
}

int kb_load_cycle_resample(const kb_load_cycle *in, size_t n, kb_load_cycle *out, kb_error *err)
{
    KB_CHECK(err, n >= 2, KB_EINPUT, "%s: cannot resample to %zu samples: at least 2 are needed",
             in->name, n);
    KB_CHECK(err, in->n >= 2, KB_EINPUT, "%s: cannot resample a cycle of %zu samples", in->name,
             in->n);
    kb_load_cycle r;
    KB_CALL(kb__load_cycle_alloc(&r, n, err));
    memcpy(r.name, in->name, sizeof r.name);
    memcpy(r.source, in->source, sizeof r.source);
    memcpy(r.provenance, in->provenance, sizeof r.provenance);
    r.synthetic = in->synthetic;
    r.source_hash = in->source_hash;
    r.body_weight_N = in->body_weight_N;
    r.measured = in->measured;
    r.unmeasured = in->unmeasured;
    memcpy(r.fill_note, in->fill_note, sizeof r.fill_note);
    if (in->ref_medial_N && in->ref_lateral_N) {
        r.ref_medial_N = kb_calloc(n, sizeof(double));
        r.ref_lateral_N = kb_calloc(n, sizeof(double));
        if (!r.ref_medial_N || !r.ref_lateral_N) {
            kb_load_cycle_free(&r);
            KB_FAIL(err, KB_EFAIL, "out of memory resampling %s", in->name);
        }
    }
    double t0 = in->time_s[0], t1 = in->time_s[in->n - 1];
    size_t seg[10] = {0};
    for (size_t i = 0; i < n; i++) {
        double u = (double)i / (double)(n - 1);
        double t = i + 1 == n ? t1 : t0 + u * (t1 - t0);
        r.time_s[i] = t;
        r.cycle_pct[i] = 100.0 * u;
        r.flexion_deg[i] = lerp_at(in->time_s, in->flexion_deg, 1, in->n, &seg[0], t);
        for (int k = 0; k < 3; k++) {
            r.force_N[3 * i + k] = lerp_at(in->time_s, in->force_N + k, 3, in->n, &seg[1 + k], t);
            r.moment_Nm[3 * i + k] =
                lerp_at(in->time_s, in->moment_Nm + k, 3, in->n, &seg[4 + k], t);
        }
        if (r.ref_medial_N) {
            r.ref_medial_N[i] = lerp_at(in->time_s, in->ref_medial_N, 1, in->n, &seg[7], t);
            r.ref_lateral_N[i] = lerp_at(in->time_s, in->ref_lateral_N, 1, in->n, &seg[8], t);
        }
    }
    if (out == in)
        kb_load_cycle_free(out);
    *out = r;
    return KB_OK;
}

int kb_load_cycle_from_spec(const kb_cycle_spec *spec, int steps, kb_load_cycle *out, kb_error *err)
{
    KB_CHECK(err, steps >= 1, KB_EINPUT, "loads.steps: value %d: expected at least 1", steps);
    const char *name = kb_cycle_name(spec->kind);
    if (!spec->file[0])
        return kb_load_cycle_synth(spec->kind, (size_t)steps + 1, out, err);
    kb_load_options opt = {
        .body_weight_N = spec->body_weight_N,
        .side = spec->side,
        .sheet = spec->sheet[0] ? spec->sheet : NULL,
        .flexion_path = spec->flexion_file[0] ? spec->flexion_file : NULL,
        .name = name,
    };
    kb_load_cycle read;
    int rc = kb_load_cycle_read(spec->file, &opt, &read, err);
    if (rc != KB_OK)
        return kb_error_set(err, rc, __FILE__, __LINE__, "load cycle '%s'", name);
    rc = kb_load_cycle_resample(&read, (size_t)steps + 1, out, err);
    kb_load_cycle_free(&read);
    return rc;
}

void kb_load_cycle_tibial_load(const kb_load_cycle *c, size_t i, double FB[3])
{
    for (int k = 0; k < 3; k++)
        FB[k] = -c->force_N[3 * i + k];
}

void kb_load_cycle_free(kb_load_cycle *c)
{
    if (!c)
        return;
    kb_free(c->time_s);
    kb_free(c->cycle_pct);
    kb_free(c->flexion_deg);
    kb_free(c->force_N);
    kb_free(c->moment_Nm);
    kb_free(c->ref_medial_N);
    kb_free(c->ref_lateral_N);
    memset(c, 0, sizeof *c);
}

/* ------------------------------------------------------------ CSV writer */

/* Puts one "# " comment line, formatted. */
#if defined(__GNUC__)
__attribute__((format(printf, 2, 3)))
#endif
static void comment_f(kb_csv_writer *w, const char *fmt, ...)
{
    char line[KB_PATH_MAX + 1200];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(line, sizeof line, fmt, ap);
    va_end(ap);
    kb_csv_put_comment(w, line);
}

/* Writes each line of text as "# key: line". */
static void write_comment_lines(kb_csv_writer *w, const char *key, const char *text)
{
    const char *p = text;
    while (*p) {
        const char *e = strpbrk(p, "\n;");
        size_t len = e ? (size_t)(e - p) : strlen(p);
        while (len > 0 && *p == ' ') {
            p++;
            len--;
        }
        if (len > 0)
            comment_f(w, "%s: %.*s", key, (int)len, p);
        if (!e)
            break;
        p = e + 1;
    }
}

static int write_csv_stream(const kb_load_cycle *c, FILE *f, const char *path, kb_error *err)
{
    kb_csv_writer w;
    kb_csv_writer_init(&w, f);
    kb_csv_put_comment(&w, "kneebench load cycle (CSV format: docs/loads.md)");
    if (c->synthetic) {
        comment_f(&w, "%s.", KB_SYNTHETIC_NOTICE);
        kb_csv_put_comment(&w, "Not for validation: results made from these loads are not a "
                               "validation of any design.");
    }
    if (c->measured) {
        char names[128];
        kb_csv_put_comment(&w, "MEASURED in vivo (the provenance lines say where from)");
        comment_f(&w, "not_measured: %s", kb_load_channel_names(c->unmeasured, names, sizeof names));
        if (c->fill_note[0])
            comment_f(&w, "filled: %s", c->fill_note);
    }
    comment_f(&w, "cycle: %s", c->name);
    comment_f(&w, "source: %s", c->source);
    write_comment_lines(&w, "provenance", c->provenance);
    comment_f(&w, "body_weight_N: %g", c->body_weight_N);
    kb_csv_put_comment(&w, "side: right");
    kb_csv_put_comment(&w, "frame: right-knee tibial tray (OrthoLoad): +x lateral, +y anterior, "
                           "+z superior along the stem, origin at the lowest point of the PE insert");
    kb_csv_put_comment(&w, "forces: the force acting ON THE TRAY (from the femur); axial compression "
                           "is negative Fz_N; the model's F^B is the negative");
    kb_csv_put_comment(&w, "moments: about the origin, M = r x F of the forces on the tray (My = "
                           "z*Fx - x*Fz: compression carried medially, x < 0, gives My < 0); "
                           "positive Mz: the femur rotates inwards");
    int ref = c->ref_medial_N && c->ref_lateral_N;
    if (ref)
        kb_csv_put_comment(&w, "reference columns (not loads): F_medial_measured_N, "
                               "F_lateral_measured_N: the measured axial compartment forces, "
                               "compression positive");
    static const char *const head[] = {"time_s", "cycle_pct", "flexion_deg", "Fx_N", "Fy_N",
                                       "Fz_N", "Mx_Nm", "My_Nm", "Mz_Nm",
                                       "F_medial_measured_N", "F_lateral_measured_N"};
    for (int k = 0; k < (ref ? 11 : 9); k++)
        kb_csv_put_text(&w, head[k]);
    KB_CALL(kb_csv_end_row(&w, path, err));
    /* fixed precision per column; + 0.0 writes -0 as 0 */
    static const char *const fmt[] = {"%.5f", "%.4f", "%.4f", "%.3f", "%.3f", "%.3f",
                                      "%.4f", "%.4f", "%.4f", "%.3f", "%.3f"};
    for (size_t i = 0; i < c->n; i++) {
        const double *F = c->force_N + 3 * i, *M = c->moment_Nm + 3 * i;
        double v[11] = {c->time_s[i], c->cycle_pct[i], c->flexion_deg[i], F[0] + 0.0, F[1] + 0.0,
                        F[2] + 0.0, M[0] + 0.0, M[1] + 0.0, M[2] + 0.0,
                        ref ? c->ref_medial_N[i] + 0.0 : 0.0, ref ? c->ref_lateral_N[i] + 0.0 : 0.0};
        for (int k = 0; k < (ref ? 11 : 9); k++)
            kb_csv_put_number_fmt(&w, fmt[k], v[k]);
        KB_CALL(kb_csv_end_row(&w, path, err));
    }
    return KB_OK;
}

int kb_load_cycle_save_csv(const kb_load_cycle *c, const char *path, int force, kb_error *err)
{
    char tmp[KB_PATH_MAX + 32], dir[KB_PATH_MAX];
    KB_CHECK(err, strlen(path) < KB_PATH_MAX, KB_EINPUT, "output path too long: %s", path);
    snprintf(dir, sizeof dir, "%s", path);
    char *slash = strrchr(dir, '/');
    const char *base = slash ? slash + 1 : path;
    if (slash)
        *slash = '\0';
    KB_CALL(kb_clean_stale(slash ? (dir[0] ? dir : "/") : ".", base, NULL, err));
    KB_CHECK(err, force || !kb_path_exists(path), KB_EINPUT,
             "%s already exists: pass --force to replace it, or choose another --out", path);
    snprintf(tmp, sizeof tmp, "%s.tmp-%ld", path, (long)getpid());
    FILE *f = fopen(tmp, "w");
    KB_CHECK(err, f, KB_EFAIL, "%s: cannot create: %s", tmp, strerror(errno));
    int rc = write_csv_stream(c, f, tmp, err);
    if (fclose(f) != 0 && rc == KB_OK)
        rc = kb_error_set(err, KB_EFAIL, __FILE__, __LINE__, "%s: write failed: %s", tmp,
                          strerror(errno));
    if (rc != KB_OK) {
        remove(tmp);
        return rc;
    }
    if ((force ? rename(tmp, path) : kb_rename_noreplace(tmp, path)) != 0) {
        int e = errno;
        remove(tmp);
        KB_CHECK(err, e != EEXIST, KB_EINPUT,
                 "%s already exists (written meanwhile by another process): pass --force to "
                 "replace it", path);
        KB_FAIL(err, KB_EFAIL, "%s: cannot move %s into place: %s", path, tmp, strerror(e));
    }
    return KB_OK;
}

int kb_load_cycle_write_csv(const kb_load_cycle *c, const char *path, kb_error *err)
{
    return kb_load_cycle_save_csv(c, path, 1, err);
}
