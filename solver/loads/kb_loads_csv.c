/* kb_loads_csv.c - the kneebench load CSV (docs/loads.md) and the flexion
 * CSV that accompanies AKF files.
 *
 * Columns are found by name, "<quantity>_<unit>": time_s (or time_ms,
 * cycle_pct), flexion_deg (or flexion_rad), Fx_N Fy_N Fz_N (or _kN, _pctBW),
 * Mx_Nm My_Nm Mz_Nm (or _Nmm, _pctBWm). Other columns (a resultant F_N, a
 * marker) are ignored. Records follow the one CSV rule of kneebench
 * (kb_csv.h: RFC 4180 quoting, '#' comment lines, a UTF-8 BOM skipped). The
 * delimiter is taken from the header row: ',' or, when there is none, ';' or
 * TAB, which also allow a decimal comma. Every data row has as many fields
 * as the header. */
#define _XOPEN_SOURCE 700
#include <ctype.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>

#include "kb_csv.h"
#include "kb_loads_internal.h"
#include "kb_util.h"

#define MAX_FIELDS 64

enum quantity { Q_TIME, Q_CYCLE, Q_FLEXION, Q_FX, Q_FY, Q_FZ, Q_MX, Q_MY, Q_MZ, Q_COUNT };

static const char *const quantity_names[Q_COUNT] = {
    "time", "cycle", "flexion", "Fx", "Fy", "Fz", "Mx", "My", "Mz",
};

typedef struct column {
    int index;      /* 0-based field index, -1 = absent */
    char name[64];  /* as written in the header */
    double scale;   /* to s, %, deg (units of forces/moments are kept in raw) */
    int unit;       /* kb__force_unit / kb__moment_unit for F and M */
} column;

typedef struct layout {
    column q[Q_COUNT];
    char delimiter;
    int decimal_comma;
    int n_fields;
    char names[512]; /* all header names, for messages */
    column ref[2];   /* F_medial_measured_N, F_lateral_measured_N (index -1 = absent) */
} layout;

static int unit_is(const char *unit, const char *a)
{
    return !strcmp(unit, a);
}

/* Classifies one header name; returns KB_EINPUT for a known quantity with a
 * missing or unknown unit. */
static int classify(const kb__load_raw *raw, long line, int index, const char *name, layout *lay,
                    kb_error *err)
{
    char where[KB_PATH_MAX + 64];
    const char *us = strchr(name, '_');
    size_t qlen = us ? (size_t)(us - name) : strlen(name);
    const char *unit = us ? us + 1 : "";
    int q = -1;
    for (int k = 0; k < Q_COUNT; k++)
        if (strlen(quantity_names[k]) == qlen && !strncasecmp(name, quantity_names[k], qlen))
            q = k;
    if (q < 0)
        return KB_OK; /* not a quantity kneebench reads (a resultant, a marker) */
    kb__load_raw_where(raw, line, where, sizeof where);
    KB_CHECK(err, lay->q[q].index < 0, KB_EINPUT,
             "%s: column %d '%s': a second column for %s (the first is column %d '%s')", where,
             index + 1, name, quantity_names[q], lay->q[q].index + 1, lay->q[q].name);
    column *c = &lay->q[q];
    c->scale = 1.0;
    char lunit[32];
    kb__lower(unit, lunit, sizeof lunit);
    int ok = 0;
    const char *expected = "";
    switch (q) {
    case Q_TIME:
        expected = "s or ms";
        if (unit_is(unit, "s"))
            ok = 1;
        else if (unit_is(unit, "ms"))
            ok = 1, c->scale = 0.001;
        break;
    case Q_CYCLE:
        expected = "pct";
        ok = unit_is(lunit, "pct") || unit_is(unit, "%");
        break;
    case Q_FLEXION:
        expected = "deg or rad";
        if (unit_is(lunit, "deg"))
            ok = 1;
        else if (unit_is(lunit, "rad"))
            ok = 1, c->scale = 180.0 / M_PI;
        break;
    case Q_FX:
    case Q_FY:
    case Q_FZ:
        expected = "N, kN or pctBW";
        if (unit_is(unit, "N"))
            ok = 1, c->unit = KB__FORCE_N;
        else if (unit_is(unit, "kN"))
            ok = 1, c->unit = KB__FORCE_KN;
        else if (unit_is(lunit, "pctbw") || unit_is(lunit, "%bw"))
            ok = 1, c->unit = KB__FORCE_PCTBW;
        break;
    default:
        expected = "Nm, Nmm or pctBWm";
        if (unit_is(unit, "Nm"))
            ok = 1, c->unit = KB__MOMENT_NM;
        else if (unit_is(unit, "Nmm"))
            ok = 1, c->unit = KB__MOMENT_NMM;
        else if (unit_is(lunit, "pctbwm") || unit_is(lunit, "pctbw_m") || unit_is(lunit, "%bwm") ||
                 unit_is(lunit, "%bw\xc2\xb7m") || unit_is(lunit, "%bw*m"))
            ok = 1, c->unit = KB__MOMENT_PCTBWM;
        break;
    }
    KB_CHECK(err, ok, KB_EINPUT, "%s: column %d '%s': %s unit '%s' for %s: expected %s", where,
             index + 1, name, unit[0] ? "unknown" : "missing", unit, quantity_names[q], expected);
    c->index = index;
    snprintf(c->name, sizeof c->name, "%s", name);
    return KB_OK;
}

static int parse_header(const kb__load_raw *raw, const kb_csv_reader *r, layout *lay,
                        kb_error *err)
{
    char where[KB_PATH_MAX + 64];
    long line = kb_csv_line(r);
    for (int k = 0; k < Q_COUNT; k++)
        lay->q[k].index = -1;
    lay->ref[0].index = lay->ref[1].index = -1;
    lay->delimiter = kb_csv_delimiter(r);
    lay->decimal_comma = lay->delimiter != ',';
    lay->n_fields = kb_csv_n_fields(r);
    KB_CHECK(err, lay->n_fields <= MAX_FIELDS, KB_EINPUT,
             "%s: header row: %d columns; at most %d are read",
             kb__load_raw_where(raw, line, where, sizeof where), lay->n_fields, MAX_FIELDS);
    lay->names[0] = '\0';
    for (int i = 0; i < lay->n_fields; i++) {
        const char *name = kb_csv_field(r, i);
        if (!name) /* not for i < n_fields; said so that GCC's -O3 analysis knows it */
            name = "";
        size_t len = strlen(lay->names);
        snprintf(lay->names + len, sizeof lay->names - len, "%s%s", i ? ", " : "", name);
        /* the measured reference columns of a MEASURED file (not loads) */
        static const char *const ref_names[2] = {"F_medial_measured_N", "F_lateral_measured_N"};
        for (int k = 0; k < 2; k++)
            if (!strcmp(name, ref_names[k])) {
                lay->ref[k].index = i;
                lay->ref[k].scale = 1.0;
                snprintf(lay->ref[k].name, sizeof lay->ref[k].name, "%s", name);
            }
        KB_CALL(classify(raw, line, i, name, lay, err));
    }
    return KB_OK;
}

/* The name of a required column, for "no column for X (expected Y)". */
static int require(const kb__load_raw *raw, long line, const layout *lay, int ok, const char *what,
                   const char *expected, kb_error *err)
{
    char where[KB_PATH_MAX + 64];
    KB_CHECK(err, ok, KB_EINPUT,
             "%s: header row: no column for %s (expected %s); columns present: %s",
             kb__load_raw_where(raw, line, where, sizeof where), what, expected, lay->names);
    return KB_OK;
}

/* Reads one value of column c from the current data record. */
static int field_value(const kb__load_raw *raw, const kb_csv_reader *r, const layout *lay,
                       const column *c, double *value, kb_error *err)
{
    char where[KB_PATH_MAX + 64];
    kb__load_raw_where(raw, kb_csv_line(r), where, sizeof where);
    const char *tok = kb_csv_field(r, c->index);
    KB_CHECK(err, kb__parse_number(tok, lay->decimal_comma, value), KB_EINPUT,
             "%s: column %d '%s': value '%s' is not a finite number", where, c->index + 1,
             c->name, tok);
    *value *= c->scale;
    return KB_OK;
}

static void describe(char *buf, size_t size, const column *c)
{
    snprintf(buf, size, "column %d '%s'", c->index + 1, c->name);
}

/* Checks that the header names every required quantity in one unit and
 * records the layout in raw. With forces = 0 only time and flexion count. */
static int check_header(kb__load_raw *raw, long line, const layout *lay, int forces, kb_error *err)
{
    KB_CALL(require(raw, line, lay, lay->q[Q_TIME].index >= 0 || lay->q[Q_CYCLE].index >= 0,
                    "time", "time_s or cycle_pct", err));
    KB_CALL(require(raw, line, lay, lay->q[Q_FLEXION].index >= 0, "flexion",
                    "flexion_deg", err));
    if (forces) {
        static const char *const fnames[3] = {"Fx", "Fy", "Fz"};
        static const char *const mnames[3] = {"Mx", "My", "Mz"};
        int n_moments = 0;
        for (int k = 0; k < 3; k++) {
            char expected[32];
            snprintf(expected, sizeof expected, "%s_N or %s_pctBW", fnames[k], fnames[k]);
            KB_CALL(require(raw, line, lay, lay->q[Q_FX + k].index >= 0, fnames[k],
                            expected, err));
            n_moments += lay->q[Q_MX + k].index >= 0;
        }
        for (int k = 0; k < 3 && n_moments > 0; k++) {
            char expected[32];
            snprintf(expected, sizeof expected, "%s_Nm or %s_pctBWm", mnames[k], mnames[k]);
            KB_CALL(require(raw, line, lay, lay->q[Q_MX + k].index >= 0, mnames[k],
                            expected, err));
        }
        raw->has_moments = n_moments == 3;
        char where[KB_PATH_MAX + 64];
        kb__load_raw_where(raw, line, where, sizeof where);
        for (int k = 1; k < 3; k++) {
            KB_CHECK(err, lay->q[Q_FX + k].unit == lay->q[Q_FX].unit, KB_EINPUT,
                     "%s: column %d '%s': unit differs from column %d '%s': all forces "
                     "must use one unit",
                     where, lay->q[Q_FX + k].index + 1, lay->q[Q_FX + k].name,
                     lay->q[Q_FX].index + 1, lay->q[Q_FX].name);
            KB_CHECK(err, !raw->has_moments || lay->q[Q_MX + k].unit == lay->q[Q_MX].unit,
                     KB_EINPUT,
                     "%s: column %d '%s': unit differs from column %d '%s': all moments "
                     "must use one unit",
                     where, lay->q[Q_MX + k].index + 1, lay->q[Q_MX + k].name,
                     lay->q[Q_MX].index + 1, lay->q[Q_MX].name);
        }
        raw->force_unit = (kb__force_unit)lay->q[Q_FX].unit;
        raw->moment_unit = raw->has_moments ? (kb__moment_unit)lay->q[Q_MX].unit
                                            : KB__MOMENT_NM;
    }
    const column *tc = lay->q[Q_TIME].index >= 0 ? &lay->q[Q_TIME] : &lay->q[Q_CYCLE];
    raw->time_is_pct = tc == &lay->q[Q_CYCLE];
    describe(raw->time_col, sizeof raw->time_col, tc);
    describe(raw->flexion_col, sizeof raw->flexion_col, &lay->q[Q_FLEXION]);
    return KB_OK;
}

/* Records a "# key: value" comment line (text after the '#') in raw; a
 * body weight or side that is stated but unusable is an error. */
static int parse_comment(kb__load_raw *raw, long line, const char *p, char *other,
                         size_t other_size, kb_error *err)
{
    char where[KB_PATH_MAX + 64];
    kb__load_raw_where(raw, line, where, sizeof where);
    if (strstr(p, "SYNTHETIC"))
        raw->synthetic = 1;
    if (!strncmp(p, "MEASURED", 8))
        raw->measured = 1;
    char lower[256];
    kb__lower(p, lower, sizeof lower);
    const char *colon = strchr(p, ':');
    const char *value = colon ? colon + 1 : "";
    while (*value == ' ' || *value == '\t')
        value++;
    /* the key before ':' without blanks, '_' and brackets: "body_weight_N",
     * "Body weight [N]" and "bodyweight" all give "bodyweightn"/"bodyweight" */
    char key[64] = "";
    size_t nk = 0;
    /* index arithmetic: the key may be longer than the lowered copy, and a
     * pointer beyond lower's end is undefined even when not dereferenced */
    const size_t key_len = colon ? (size_t)(colon - p) : 0;
    for (size_t i = 0; i < key_len && lower[i] && nk + 1 < sizeof key; i++)
        if (!strchr(" \t_[]()", lower[i]))
            key[nk++] = lower[i];
    key[nk] = '\0';
    if (!strcmp(key, "bodyweight") || !strcmp(key, "bodyweightn")) {
        double bw = 0;
        KB_CHECK(err, kb__parse_number(value, 1, &bw) && bw >= KB__BODY_WEIGHT_MIN_N &&
                          bw <= KB__BODY_WEIGHT_MAX_N,
                 KB_EINPUT, "%s: body weight '%s': expected a number of newtons in %g..%g", where,
                 value, KB__BODY_WEIGHT_MIN_N, KB__BODY_WEIGHT_MAX_N);
        raw->source_body_weight_N = bw;
    } else if (!strcmp(key, "side")) {
        char v[16];
        kb__lower(value, v, sizeof v);
        KB_CHECK(err, !strcmp(v, "left") || !strcmp(v, "right"), KB_EINPUT,
                 "%s: side '%s': expected 'left' or 'right'", where, value);
        strcpy(raw->side, v);
    } else if (!strncmp(lower, "not_measured:", 13)) {
        raw->unmeasured = kb__load_channel_mask(value);
    } else if (!strncmp(lower, "filled:", 7)) {
        snprintf(raw->fill_note, sizeof raw->fill_note, "%s", value);
    } else if (!strncmp(lower, "cycle:", 6)) {
        snprintf(raw->name, sizeof raw->name, "%s", value);
    } else if (!strncmp(lower, "provenance:", 11)) {
        size_t n = strlen(raw->provenance);
        snprintf(raw->provenance + n, sizeof raw->provenance - n, "%s%s", n ? "; " : "", value);
    } else if (*p) {
        size_t n = strlen(other);
        snprintf(other + n, other_size - n, "%s%s", n ? "; " : "", p);
    }
    return KB_OK;
}

/* Reads the CSV records into raw. With forces = 0 only time and flexion are
 * required (the flexion file of an AKF). */
static int parse_csv(kb_csv_reader *r, kb__load_raw *raw, int forces, kb_error *err)
{
    layout lay;
    int have_header = 0, kind;
    char other[1024] = "";
    for (;;) {
        KB_CALL(kb_csv_next(r, &kind, err));
        if (kind == KB_CSV_END)
            break;
        long lineno = kb_csv_line(r);
        if (kind == KB_CSV_COMMENT) {
            if (!have_header)
                KB_CALL(parse_comment(raw, lineno, kb_csv_comment(r), other, sizeof other, err));
            continue;
        }
        if (!have_header) {
            KB_CALL(parse_header(raw, r, &lay, err));
            raw->header_line = lineno;
            have_header = 1;
            KB_CALL(check_header(raw, lineno, &lay, forces, err));
            raw->has_ref = forces && lay.ref[0].index >= 0 && lay.ref[1].index >= 0;
            continue;
        }
        char where[KB_PATH_MAX + 64];
        int nf = kb_csv_n_fields(r);
        KB_CHECK(err, nf == lay.n_fields, KB_EINPUT,
                 "%s: %d fields, the header has %d%s",
                 kb__load_raw_where(raw, lineno, where, sizeof where), nf, lay.n_fields,
                 nf > lay.n_fields && lay.delimiter == ','
                     ? " (a decimal comma in a comma-separated file? use '.' or ';' between "
                       "fields)"
                     : "");
        const column *tc = raw->time_is_pct ? &lay.q[Q_CYCLE] : &lay.q[Q_TIME];
        double t, pct = NAN, flex, F[3] = {0, 0, 0}, M[3] = {0, 0, 0};
        KB_CALL(field_value(raw, r, &lay, tc, &t, err));
        if (!raw->time_is_pct && lay.q[Q_CYCLE].index >= 0)
            KB_CALL(field_value(raw, r, &lay, &lay.q[Q_CYCLE], &pct, err));
        KB_CALL(field_value(raw, r, &lay, &lay.q[Q_FLEXION], &flex, err));
        for (int k = 0; k < 3 && forces; k++) {
            KB_CALL(field_value(raw, r, &lay, &lay.q[Q_FX + k], &F[k], err));
            if (raw->has_moments)
                KB_CALL(field_value(raw, r, &lay, &lay.q[Q_MX + k], &M[k], err));
        }
        KB_CALL(kb__load_raw_push(raw, lineno, t, pct, flex, F, M, err));
        for (int k = 0; k < 2 && raw->has_ref; k++)
            KB_CALL(field_value(raw, r, &lay, &lay.ref[k], &raw->ref[2 * (raw->n - 1) + k], err));
    }
    KB_CHECK(err, have_header, KB_EINPUT,
             "%s: no header row (expected e.g. time_s,flexion_deg,Fx_N,Fy_N,Fz_N,Mx_Nm,My_Nm,Mz_Nm)",
             raw->path);
    if (!raw->provenance[0])
        snprintf(raw->provenance, sizeof raw->provenance, "%s", other);
    return KB_OK;
}

static int read_csv_file(const char *path, kb__load_raw *raw, int forces, kb_error *err)
{
    kb_csv_reader *r = NULL;
    KB_CALL(kb_csv_open(path, &(kb_csv_options){.delimiter = KB_CSV_SNIFF, .comment = '#'}, &r,
                        err));
    raw->hash = kb_csv_hash(r);
    int rc = parse_csv(r, raw, forces, err);
    kb_csv_close(&r);
    return rc;
}

int kb__load_read_csv(const char *path, const kb_load_options *opt, kb__load_raw *raw, kb_error *err)
{
    (void)opt;
    return read_csv_file(path, raw, 1, err);
}

int kb__load_flexion_file(const char *flexion_path, kb__load_raw *raw, kb_error *err)
{
    kb__load_raw flex;
    kb__load_raw_init(&flex, flexion_path);
    int rc = read_csv_file(flexion_path, &flex, 0, err);
    char where[KB_PATH_MAX + 64];
    if (rc == KB_OK && flex.n < 2)
        rc = kb_error_set(err, KB_EINPUT, __FILE__, __LINE__,
                          "%s: %s: %zu flexion samples; at least 2 are needed",
                          kb__load_raw_where(&flex, flex.header_line, where, sizeof where),
                          flex.time_col, flex.n);
    for (size_t i = 1; rc == KB_OK && i < flex.n; i++)
        if (!(flex.time[i] > flex.time[i - 1]))
            rc = kb_error_set(err, KB_EINPUT, __FILE__, __LINE__,
                              "%s: %s: value %g is not greater than the previous sample's %g: "
                              "time must increase strictly",
                              kb__load_raw_where(&flex, flex.line[i], where, sizeof where),
                              flex.time_col, flex.time[i], flex.time[i - 1]);
    for (size_t i = 0; rc == KB_OK && i < flex.n; i++)
        if (flex.flexion_deg[i] < KB__FLEXION_MIN_DEG || flex.flexion_deg[i] > KB__FLEXION_MAX_DEG)
            rc = kb_error_set(err, KB_EINPUT, __FILE__, __LINE__,
                              "%s: %s: flexion %g deg is implausible: expected %g..%g deg",
                              kb__load_raw_where(&flex, flex.line[i], where, sizeof where),
                              flex.flexion_col, flex.flexion_deg[i], KB__FLEXION_MIN_DEG,
                              KB__FLEXION_MAX_DEG);
    if (rc != KB_OK || raw->n == 0) {
        kb__load_raw_free(&flex);
        return rc;
    }
    /* By time when the flexion file has time_s, else by cycle fraction. */
    double t0 = raw->time[0], t1 = raw->time[raw->n - 1];
    double f0 = flex.time[0], f1 = flex.time[flex.n - 1];
    double tol = 1e-6 * (fabs(t1) + fabs(t0) + 1.0);
    size_t j = 0;
    for (size_t i = 0; i < raw->n; i++) {
        double x = raw->time[i];
        if (flex.time_is_pct) {
            x = t1 > t0 ? 100.0 * (raw->time[i] - t0) / (t1 - t0) : 0.0;
        } else if (x < f0 - tol || x > f1 + tol) {
            rc = kb_error_set(err, KB_EINPUT, __FILE__, __LINE__,
                              "%s: %s: time %g s is outside the flexion file %s (%s %g..%g s); "
                              "give the flexion file a cycle_pct column to map it by cycle fraction",
                              kb__load_raw_where(raw, raw->line[i], where, sizeof where),
                              raw->time_col, raw->time[i], flexion_path, flex.time_col, f0, f1);
            break;
        }
        while (j + 2 < flex.n && flex.time[j + 1] < x)
            j++;
        double w = (x - flex.time[j]) / (flex.time[j + 1] - flex.time[j]);
        w = w < 0 ? 0 : w > 1 ? 1 : w;
        raw->flexion_deg[i] = flex.flexion_deg[j] + w * (flex.flexion_deg[j + 1] - flex.flexion_deg[j]);
    }
    if (rc == KB_OK) {
        char col[96];
        snprintf(col, sizeof col, "flexion interpolated from %s", flexion_path);
        snprintf(raw->flexion_col, sizeof raw->flexion_col, "%s", col);
        size_t n = strlen(raw->provenance);
        snprintf(raw->provenance + n, sizeof raw->provenance - n, "%sflexion from %s", n ? "; " : "",
                 flexion_path);
    }
    kb__load_raw_free(&flex);
    return rc;
}
