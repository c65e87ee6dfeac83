/* kb_loads_akf.c - OrthoLoad raw trial files (*.akf, text in cp1252).
 *
 * Layout: ~25 free header lines, one of them "BodyWeight [N]: <value>"
 * (possibly with a decimal comma), then a tab-separated name row
 * "Time Fx Fy Fz F Mx My Mz Marker", a unit row ("s N N N N Nm Nm Nm", or
 * "%BW" / "%BW*m"), then data rows (decimal commas possible). Only ASCII
 * bytes matter here, so cp1252 needs no conversion. AKF has no flexion
 * column: the flexion comes from a separate CSV (opt->flexion_path),
 * interpolated onto the AKF times. */
#define _XOPEN_SOURCE 700
#include <ctype.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>

#include "kb_loads_internal.h"
#include "kb_util.h"

#define MAX_FIELDS 32

enum { C_TIME, C_FLEX, C_FX, C_FY, C_FZ, C_MX, C_MY, C_MZ, C_COUNT };
static const char *const col_names[C_COUNT] = {"Time", "Flexion", "Fx", "Fy", "Fz", "Mx", "My", "Mz"};

/* Splits at tabs when the line has any, else at runs of blanks. */
static int split(char *line, int tabs, char **fields)
{
    int n = 0;
    char *p = line;
    if (tabs) {
        for (;;) {
            if (n == MAX_FIELDS)
                break;
            fields[n++] = p;
            char *d = strchr(p, '\t');
            if (!d)
                break;
            *d = '\0';
            p = d + 1;
        }
    } else {
        while (*p && n < MAX_FIELDS) {
            while (*p == ' ')
                p++;
            if (!*p)
                break;
            fields[n++] = p;
            while (*p && *p != ' ')
                p++;
            if (*p)
                *p++ = '\0';
        }
    }
    for (int i = 0; i < n; i++) {
        while (*fields[i] == ' ')
            fields[i]++;
        size_t len = strlen(fields[i]);
        while (len > 0 && (fields[i][len - 1] == ' ' || fields[i][len - 1] == '\r'))
            fields[i][--len] = '\0';
    }
    return n;
}

/* Header text in cp1252 -> UTF-8 for provenance: 0xA0..0xFF are Latin-1,
 * the 0x80..0x9F punctuation block becomes '?'. */
static void cp1252_to_utf8(const char *in, char *out, size_t size)
{
    size_t n = 0;
    for (const unsigned char *p = (const unsigned char *)in; *p && n + 3 < size; p++) {
        if (*p < 0x80) {
            out[n++] = (char)*p;
        } else if (*p < 0xA0) {
            out[n++] = '?';
        } else {
            out[n++] = (char)(0xC0 | (*p >> 6));
            out[n++] = (char)(0x80 | (*p & 0x3F));
        }
    }
    out[n] = '\0';
}

/* "BodyWeight [N]: 981,0" -> 981.0. Returns 1 for a usable body weight, 0
 * when line states none, -1 when it states one that is not a number of
 * newtons in KB__BODY_WEIGHT_MIN_N..MAX_N (tok then holds it). */
static int parse_body_weight(const char *line, double *bw, char *tok, size_t tok_size)
{
    char lower[256];
    kb__lower(line, lower, sizeof lower);
    if (!strstr(lower, "bodyweight") && !strstr(lower, "body weight"))
        return 0;
    const char *colon = strchr(line, ':');
    if (!colon)
        return 0;
    const char *p = colon + 1;
    while (*p == ' ' || *p == '\t')
        p++;
    size_t n = 0;
    while (p[n] && p[n] != ' ' && p[n] != '\t' && p[n] != '\r' && n + 1 < tok_size)
        n++;
    memcpy(tok, p, n);
    tok[n] = '\0';
    if (kb__parse_number(tok, 1, bw) && *bw >= KB__BODY_WEIGHT_MIN_N &&
        *bw <= KB__BODY_WEIGHT_MAX_N)
        return 1;
    return -1;
}

int kb__load_read_akf(const char *path, const kb_load_options *opt, kb__load_raw *raw, kb_error *err)
{
    char *text = NULL;
    size_t len = 0;
    KB_CALL(kb_read_file(path, &text, &len, err));
    raw->hash = kb_hash64(text, len, KB_HASH64_SEED);
    int rc = KB_OK;
    int col[C_COUNT];
    for (int k = 0; k < C_COUNT; k++)
        col[k] = -1;
    char where[KB_PATH_MAX + 64];
    int state = 0; /* 0 header, 1 unit row next, 2 data */
    int tabs = 1;
    long lineno = 0;
    char first_line[160] = "";
    char *save = text;
    while (save && rc == KB_OK) {
        char *line = save;
        char *nl = strchr(save, '\n');
        if (nl) {
            *nl = '\0';
            save = nl + 1;
        } else {
            save = NULL;
        }
        lineno++;
        size_t l = strlen(line);
        if (l && line[l - 1] == '\r')
            line[--l] = '\0';
        if (state == 0) {
            double bw;
            char tok[64];
            if (!first_line[0] && line[0])
                cp1252_to_utf8(line, first_line, sizeof first_line);
            int stated = parse_body_weight(line, &bw, tok, sizeof tok);
            if (stated < 0) {
                rc = kb_error_set(err, KB_EINPUT, __FILE__, __LINE__,
                                  "%s: body weight '%s': expected a number of newtons in %g..%g",
                                  kb__load_raw_where(raw, lineno, where, sizeof where), tok,
                                  KB__BODY_WEIGHT_MIN_N, KB__BODY_WEIGHT_MAX_N);
                break;
            }
            if (stated > 0) {
                raw->source_body_weight_N = bw;
                continue;
            }
            char copy[1024], *fields[MAX_FIELDS];
            snprintf(copy, sizeof copy, "%s", line);
            int has_tabs = strchr(copy, '\t') != NULL;
            int nf = split(copy, has_tabs, fields);
            if (nf < 4 || strcasecmp(fields[0], "Time") != 0)
                continue;
            int found[C_COUNT];
            for (int k = 0; k < C_COUNT; k++)
                found[k] = -1;
            for (int i = 0; i < nf; i++) {
                for (int k = 0; k < C_COUNT; k++)
                    if (!strcasecmp(fields[i], col_names[k]) && found[k] < 0)
                        found[k] = i;
                if (!strncasecmp(fields[i], "flex", 4) && found[C_FLEX] < 0)
                    found[C_FLEX] = i;
            }
            if (found[C_FX] < 0 || found[C_FY] < 0 || found[C_FZ] < 0)
                continue;
            memcpy(col, found, sizeof col);
            tabs = has_tabs;
            raw->header_line = lineno;
            state = 1;
            continue;
        }
        if (line[0] == '\0' || strspn(line, " \t") == strlen(line))
            continue;
        char *fields[MAX_FIELDS];
        int nf = split(line, tabs, fields);
        if (state == 1) {
            state = 2;
            double probe;
            if (!kb__parse_number(fields[0], 1, &probe)) {
                /* The unit row. */
                for (int k = C_FX; k <= C_MZ; k++) {
                    if (col[k] < 0 || col[k] >= nf)
                        continue;
                    char u[32];
                    kb__lower(fields[col[k]], u, sizeof u);
                    if (k <= C_FZ) {
                        raw->force_unit = strstr(u, "bw") ? KB__FORCE_PCTBW
                                          : strstr(u, "kn") ? KB__FORCE_KN
                                                            : KB__FORCE_N;
                    } else {
                        raw->moment_unit = strstr(u, "bw") ? KB__MOMENT_PCTBWM
                                           : strstr(u, "nmm") ? KB__MOMENT_NMM
                                                              : KB__MOMENT_NM;
                    }
                }
                continue;
            }
        }
        double t = 0.0, flex = 0.0, F[3] = {0, 0, 0}, M[3] = {0, 0, 0};
        for (int k = 0; k < C_COUNT && rc == KB_OK; k++) {
            if (col[k] < 0)
                continue;
            double v;
            kb__load_raw_where(raw, lineno, where, sizeof where);
            if (col[k] >= nf || !kb__parse_number(fields[col[k]], tabs, &v)) {
                rc = kb_error_set(err, KB_EINPUT, __FILE__, __LINE__,
                                  "%s: column %d '%s': value '%s' is not a finite number", where,
                                  col[k] + 1, col_names[k], col[k] < nf ? fields[col[k]] : "(missing)");
                break;
            }
            if (k == C_TIME)
                t = v;
            else if (k == C_FLEX)
                flex = v;
            else if (k <= C_FZ)
                F[k - C_FX] = v;
            else
                M[k - C_MX] = v;
        }
        if (rc == KB_OK)
            rc = kb__load_raw_push(raw, lineno, t, NAN, flex, F, M, err);
    }
    kb_free(text);
    KB_CALL(rc);
    KB_CHECK(err, state > 0, KB_EINPUT,
             "%s:%ld: no AKF name row found (a line starting 'Time' with tab-separated Fx Fy Fz "
             "Mx My Mz columns)",
             path, lineno);
    raw->has_moments = col[C_MX] >= 0 && col[C_MY] >= 0 && col[C_MZ] >= 0;
    snprintf(raw->time_col, sizeof raw->time_col, "column %d 'Time'", col[C_TIME] + 1);
    const char *base = strrchr(path, '/');
    base = base ? base + 1 : path;
    if (raw->source_body_weight_N > 0)
        snprintf(raw->provenance, sizeof raw->provenance,
                 "OrthoLoad AKF file %s (body weight %g N); %s", base, raw->source_body_weight_N,
                 first_line);
    else
        snprintf(raw->provenance, sizeof raw->provenance, "OrthoLoad AKF file %s; %s", base,
                 first_line);
    if (col[C_FLEX] >= 0) {
        snprintf(raw->flexion_col, sizeof raw->flexion_col, "column %d 'Flexion'", col[C_FLEX] + 1);
        return KB_OK;
    }
    KB_CHECK(err, opt->flexion_path && opt->flexion_path[0], KB_EINPUT,
             "%s:%ld: column 'Flexion': the AKF name row has no flexion column (AKF files carry "
             "none): pass a flexion CSV with columns time_s,flexion_deg (or cycle_pct,flexion_deg) "
             "via --flexion FILE or the study key flexion_file",
             path, raw->header_line);
    return kb__load_flexion_file(opt->flexion_path, raw, err);
}
