/* kb_loads_xlsx.c - OrthoLoad standard-load workbooks (K1L_KneeBend.xlsx,
 * sheets Dat_BW, Dat_AVER75, Dat_HIGH100), read directly with libzip and
 * libxml2: xl/workbook.xml gives the sheet's relationship id,
 * xl/_rels/workbook.xml.rels its part (xl/worksheets/sheetN.xml), and
 * xl/sharedStrings.xml the text of string cells.
 *
 * The exact headers of the OrthoLoad sheets are not known, so columns are
 * found liberally by header text (case-insensitive): time / cycle / %,
 * flexion / angle, Fx Fy Fz, Mx My Mz (also "F_x", "Fx [%BW]"). The header
 * row is the first of the top 30 rows that names Fx, Fy and Fz; a row of
 * text right below it is taken as a unit row. Units come from the header or
 * unit text ("%BW", "[N]", "kN", "%BW*m", "Nm"); without any, a sheet whose
 * name says BW (Dat_BW) is %BW, others N. Sheets named ..HIGH100 / ..AVER75
 * state the body weight (100 kg, 75 kg) of their N values. */
#define _XOPEN_SOURCE 700
#include <ctype.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>

#include <libxml/parser.h>
#include <libxml/tree.h>
#include <zip.h>

#include "kb_loads_internal.h"
#include "kb_util.h"

#define HEADER_SCAN_ROWS 30
/* The limits of a worksheet (Excel's: A..XFD, rows 1..1048576); beyond them
 * a reference is damaged. */
#define XLSX_MAX_ROW 1048576L
#define XLSX_MAX_COL 16384
/* Largest rows x columns span of a sheet that is indexed (128 MB of index). */
#define XLSX_MAX_SPAN (1L << 24)
#define G_ACCEL 9.81

enum { Q_TIME, Q_FLEXION, Q_FX, Q_FY, Q_FZ, Q_MX, Q_MY, Q_MZ, Q_COUNT };
static const char *const q_names[Q_COUNT] = {
    "time (time / cycle / %)", "flexion (flexion / angle)", "Fx", "Fy", "Fz", "Mx", "My", "Mz",
};

typedef struct cell {
    long row;       /* 1-based */
    int col;        /* 0-based */
    int is_number;
    double number;
    char *text;     /* kb_malloc'd; NULL for numbers */
} cell;

typedef struct sheet {
    cell *cells;
    size_t n, cap;
    long max_row;
    int max_col;
    long *index;    /* max_row x (max_col + 1) -> cell index + 1, 0 = empty */
} sheet;

typedef struct strings {
    char **s;
    size_t n, cap;
} strings;

/* ------------------------------------------------------------ zip + xml */

static int read_part(zip_t *za, const char *path, const char *name, char **data, size_t *len,
                     int optional, kb_error *err)
{
    *data = NULL;
    *len = 0;
    zip_stat_t st;
    if (zip_stat(za, name, 0, &st) != 0 || !(st.valid & ZIP_STAT_SIZE)) {
        if (optional)
            return KB_OK;
        KB_FAIL(err, KB_EINPUT, "%s: not an xlsx workbook: part '%s' is missing", path, name);
    }
    zip_file_t *zf = zip_fopen(za, name, 0);
    KB_CHECK(err, zf, KB_EINPUT, "%s: cannot open part '%s': %s", path, name, zip_strerror(za));
    char *buf = kb_malloc((size_t)st.size + 1);
    if (!buf) {
        zip_fclose(zf);
        KB_FAIL(err, KB_EFAIL, "%s: out of memory for part '%s'", path, name);
    }
    zip_int64_t got = zip_fread(zf, buf, st.size);
    zip_fclose(zf);
    if (got < 0 || (zip_uint64_t)got != st.size) {
        kb_free(buf);
        KB_FAIL(err, KB_EINPUT, "%s: cannot read part '%s' (damaged workbook?)", path, name);
    }
    buf[st.size] = '\0';
    *data = buf;
    *len = (size_t)st.size;
    return KB_OK;
}

static int parse_xml(const char *path, const char *part, const char *data, size_t len, xmlDoc **doc,
                     kb_error *err)
{
    *doc = xmlReadMemory(data, (int)len, part, NULL, XML_PARSE_NONET | XML_PARSE_NOERROR |
                                                      XML_PARSE_NOWARNING);
    KB_CHECK(err, *doc, KB_EINPUT, "%s: part '%s' is not well-formed XML", path, part);
    return KB_OK;
}

static int is_elem(const xmlNode *n, const char *name)
{
    return n->type == XML_ELEMENT_NODE && !strcmp((const char *)n->name, name);
}

/* An attribute by local name, whatever its namespace (r:id). Caller xmlFree's. */
static char *attr(const xmlNode *n, const char *name)
{
    for (const xmlAttr *a = n->properties; a; a = a->next)
        if (!strcmp((const char *)a->name, name))
            return (char *)xmlNodeGetContent((const xmlNode *)a);
    return NULL;
}

static const xmlNode *child(const xmlNode *n, const char *name)
{
    for (const xmlNode *c = n ? n->children : NULL; c; c = c->next)
        if (is_elem(c, name))
            return c;
    return NULL;
}

/* Concatenated text of all <t> descendants (rich text runs included). */
static void collect_text(const xmlNode *n, char *buf, size_t size)
{
    for (const xmlNode *c = n->children; c; c = c->next) {
        if (is_elem(c, "t")) {
            xmlChar *t = xmlNodeGetContent(c);
            size_t len = strlen(buf);
            snprintf(buf + len, size - len, "%s", t ? (const char *)t : "");
            xmlFree(t);
        } else if (c->type == XML_ELEMENT_NODE && strcmp((const char *)c->name, "rPh") != 0) {
            collect_text(c, buf, size);
        }
    }
}

static char *dup_text(const char *s)
{
    size_t n = strlen(s);
    char *d = kb_malloc(n + 1);
    if (d)
        memcpy(d, s, n + 1);
    return d;
}

/* ------------------------------------------------------------ workbook parts */

/* Finds the part name of the sheet called sheet_name. */
static int find_sheet_part(const char *path, zip_t *za, const char *sheet_name, char *part,
                           size_t part_size, kb_error *err)
{
    char *data;
    size_t len;
    xmlDoc *doc;
    KB_CALL(read_part(za, path, "xl/workbook.xml", &data, &len, 0, err));
    int rc = parse_xml(path, "xl/workbook.xml", data, len, &doc, err);
    kb_free(data);
    KB_CALL(rc);
    char rid[128] = "", present[512] = "";
    const xmlNode *sheets = child(xmlDocGetRootElement(doc), "sheets");
    for (const xmlNode *s = sheets ? sheets->children : NULL; s; s = s->next) {
        if (!is_elem(s, "sheet"))
            continue;
        char *name = attr(s, "name"), *id = attr(s, "id");
        size_t n = strlen(present);
        snprintf(present + n, sizeof present - n, "%s'%s'", n ? ", " : "", name ? name : "?");
        if (name && id && !strcmp(name, sheet_name) && !rid[0])
            snprintf(rid, sizeof rid, "%s", id);
        xmlFree(name);
        xmlFree(id);
    }
    xmlFreeDoc(doc);
    KB_CHECK(err, rid[0], KB_EINPUT,
             "%s: no sheet '%s' in the workbook; sheets present: %s (choose one with --sheet NAME "
             "or the study key sheet)",
             path, sheet_name, present[0] ? present : "none");

    KB_CALL(read_part(za, path, "xl/_rels/workbook.xml.rels", &data, &len, 0, err));
    rc = parse_xml(path, "xl/_rels/workbook.xml.rels", data, len, &doc, err);
    kb_free(data);
    KB_CALL(rc);
    part[0] = '\0';
    for (const xmlNode *r = xmlDocGetRootElement(doc)->children; r; r = r->next) {
        if (!is_elem(r, "Relationship"))
            continue;
        char *id = attr(r, "Id"), *target = attr(r, "Target");
        if (id && target && !strcmp(id, rid)) {
            if (target[0] == '/')
                snprintf(part, part_size, "%s", target + 1);
            else
                snprintf(part, part_size, "xl/%s", target);
        }
        xmlFree(id);
        xmlFree(target);
    }
    xmlFreeDoc(doc);
    KB_CHECK(err, part[0], KB_EINPUT, "%s: sheet '%s' (relationship %s) has no worksheet part", path,
             sheet_name, rid);
    return KB_OK;
}

static void free_strings(strings *ss)
{
    for (size_t i = 0; i < ss->n; i++)
        kb_free(ss->s[i]);
    kb_free(ss->s);
    memset(ss, 0, sizeof *ss);
}

static int read_shared_strings(const char *path, zip_t *za, strings *ss, kb_error *err)
{
    char *data;
    size_t len;
    xmlDoc *doc;
    KB_CALL(read_part(za, path, "xl/sharedStrings.xml", &data, &len, 1, err));
    if (!data)
        return KB_OK;
    int rc = parse_xml(path, "xl/sharedStrings.xml", data, len, &doc, err);
    kb_free(data);
    KB_CALL(rc);
    for (const xmlNode *si = xmlDocGetRootElement(doc)->children; si && rc == KB_OK; si = si->next) {
        if (!is_elem(si, "si"))
            continue;
        char text[1024] = "";
        collect_text(si, text, sizeof text);
        if (ss->n == ss->cap) {
            size_t cap = ss->cap ? 2 * ss->cap : 64;
            char **s = ss->s ? kb_realloc(ss->s, cap * sizeof *s) : kb_malloc(cap * sizeof *s);
            if (!s) {
                rc = kb_error_set(err, KB_EFAIL, __FILE__, __LINE__, "%s: out of memory", path);
                break;
            }
            ss->s = s;
            ss->cap = cap;
        }
        ss->s[ss->n] = dup_text(text);
        if (!ss->s[ss->n]) {
            rc = kb_error_set(err, KB_EFAIL, __FILE__, __LINE__, "%s: out of memory", path);
            break;
        }
        ss->n++;
    }
    xmlFreeDoc(doc);
    return rc;
}

/* A row number "12" in 1..XLSX_MAX_ROW. Returns 0 otherwise. */
static int parse_row(const char *text, long *row)
{
    long r = 0;
    const char *p = text;
    if (!isdigit((unsigned char)*p))
        return 0;
    for (; isdigit((unsigned char)*p); p++) {
        r = r * 10 + (*p - '0');
        if (r > XLSX_MAX_ROW)
            return 0;
    }
    if (*p != '\0' || r < 1)
        return 0;
    *row = r;
    return 1;
}

/* "AB12" -> col 27, row 12 (at most 3 letters, A..XFD). Returns 0 on a
 * malformed or out-of-range reference. */
static int parse_ref(const char *ref, long *row, int *col)
{
    int c = 0, letters = 0;
    const char *p = ref;
    while (isalpha((unsigned char)*p)) {
        if (++letters > 3)
            return 0;
        c = c * 26 + (toupper((unsigned char)*p) - 'A' + 1);
        p++;
    }
    if (c == 0 || c > XLSX_MAX_COL)
        return 0;
    *col = c - 1;
    return parse_row(p, row);
}

static void col_letters(int col, char *buf)
{
    char tmp[8];
    int n = 0;
    for (int c = col + 1; c > 0 && n < 7; c = (c - 1) / 26)
        tmp[n++] = (char)('A' + (c - 1) % 26);
    for (int i = 0; i < n; i++)
        buf[i] = tmp[n - 1 - i];
    buf[n] = '\0';
}

static void free_sheet(sheet *sh)
{
    for (size_t i = 0; i < sh->n; i++)
        kb_free(sh->cells[i].text);
    kb_free(sh->cells);
    kb_free(sh->index);
    memset(sh, 0, sizeof *sh);
}

static int add_cell(sheet *sh, const cell *c)
{
    if (sh->n == sh->cap) {
        size_t cap = sh->cap ? 2 * sh->cap : 1024;
        cell *nc = sh->cells ? kb_realloc(sh->cells, cap * sizeof *nc) : kb_malloc(cap * sizeof *nc);
        if (!nc)
            return 0;
        sh->cells = nc;
        sh->cap = cap;
    }
    sh->cells[sh->n++] = *c;
    if (c->row > sh->max_row)
        sh->max_row = c->row;
    if (c->col > sh->max_col)
        sh->max_col = c->col;
    return 1;
}

static int read_sheet(const char *path, zip_t *za, const char *part, const strings *ss, sheet *sh,
                      kb_error *err)
{
    char *data;
    size_t len;
    xmlDoc *doc;
    KB_CALL(read_part(za, path, part, &data, &len, 0, err));
    int rc = parse_xml(path, part, data, len, &doc, err);
    kb_free(data);
    KB_CALL(rc);
    const xmlNode *rows = child(xmlDocGetRootElement(doc), "sheetData");
    long next_row = 1;
    for (const xmlNode *r = rows ? rows->children : NULL; r && rc == KB_OK; r = r->next) {
        if (!is_elem(r, "row"))
            continue;
        char *rattr = attr(r, "r");
        long row = next_row;
        int ok = rattr ? parse_row(rattr, &row) : row <= XLSX_MAX_ROW;
        if (!ok)
            rc = kb_error_set(err, KB_EINPUT, __FILE__, __LINE__,
                              "%s: sheet part '%s': row number '%.40s': expected 1..%ld", path,
                              part, rattr ? rattr : "(after the last)", XLSX_MAX_ROW);
        xmlFree(rattr);
        if (!ok)
            break;
        next_row = row + 1;
        int next_col = 0;
        for (const xmlNode *c = r->children; c && rc == KB_OK; c = c->next) {
            if (!is_elem(c, "c"))
                continue;
            cell cl = {.row = row, .col = next_col};
            char *ref = attr(c, "r"), *type = attr(c, "t");
            if (ref) {
                long rr;
                int cc;
                if (!parse_ref(ref, &rr, &cc)) {
                    rc = kb_error_set(err, KB_EINPUT, __FILE__, __LINE__,
                                      "%s: sheet part '%s' row %ld: cell reference '%.40s': "
                                      "expected a column A..XFD and a row 1..%ld",
                                      path, part, row, ref, XLSX_MAX_ROW);
                    xmlFree(ref);
                    xmlFree(type);
                    break;
                }
                cl.row = rr;
                cl.col = cc;
            } else if (cl.col >= XLSX_MAX_COL) {
                rc = kb_error_set(err, KB_EINPUT, __FILE__, __LINE__,
                                  "%s: sheet part '%s' row %ld: more than %d columns", path, part,
                                  row, XLSX_MAX_COL);
                xmlFree(type);
                break;
            }
            next_col = cl.col + 1;
            const xmlNode *v = child(c, "v");
            xmlChar *vt = v ? xmlNodeGetContent(v) : NULL;
            char text[1024] = "";
            int have = 1;
            if (type && !strcmp(type, "s")) {
                long k = vt ? strtol((const char *)vt, NULL, 10) : -1;
                if (k >= 0 && (size_t)k < ss->n)
                    snprintf(text, sizeof text, "%s", ss->s[k]);
                cl.text = dup_text(text);
            } else if (type && !strcmp(type, "inlineStr")) {
                const xmlNode *is = child(c, "is");
                if (is)
                    collect_text(is, text, sizeof text);
                cl.text = dup_text(text);
            } else if (type && (!strcmp(type, "str") || !strcmp(type, "e") || !strcmp(type, "b"))) {
                cl.text = dup_text(vt ? (const char *)vt : "");
            } else if (vt) {
                /* A number as stored by the writer, '.' decimal point. */
                double x;
                if (kb__parse_number((const char *)vt, 0, &x)) {
                    cl.is_number = 1;
                    cl.number = x;
                } else {
                    cl.text = dup_text((const char *)vt);
                }
            } else {
                have = 0; /* a styled empty cell */
            }
            xmlFree(vt);
            xmlFree(ref);
            xmlFree(type);
            if (!have)
                continue;
            if ((!cl.is_number && !cl.text) || !add_cell(sh, &cl)) {
                kb_free(cl.text);
                rc = kb_error_set(err, KB_EFAIL, __FILE__, __LINE__, "%s: out of memory", path);
            }
        }
    }
    xmlFreeDoc(doc);
    KB_CALL(rc);
    if (sh->max_row == 0)
        return KB_OK;
    size_t ncol = (size_t)sh->max_col + 1;
    KB_CHECK(err, (size_t)sh->max_row <= (size_t)XLSX_MAX_SPAN / ncol, KB_EINPUT,
             "%s: sheet part '%s' spans %ld rows x %zu columns: more than the %ld cells read "
             "(is a cell reference damaged?)",
             path, part, sh->max_row, ncol, XLSX_MAX_SPAN);
    sh->index = kb_calloc((size_t)sh->max_row * ncol, sizeof(long));
    KB_CHECK(err, sh->index, KB_EFAIL, "%s: out of memory for a sheet of %ld rows", path,
             sh->max_row);
    for (size_t i = 0; i < sh->n; i++)
        sh->index[(size_t)(sh->cells[i].row - 1) * ncol + (size_t)sh->cells[i].col] = (long)i + 1;
    return KB_OK;
}

static const cell *at(const sheet *sh, long row, int col)
{
    if (row < 1 || row > sh->max_row || col < 0 || col > sh->max_col)
        return NULL;
    long k = sh->index[(size_t)(row - 1) * ((size_t)sh->max_col + 1) + (size_t)col];
    return k ? &sh->cells[k - 1] : NULL;
}

/* ------------------------------------------------------------ header text */

/* Axis of "fx" / "f_x" / "f x" (letter 'f' or 'm') as a word; -1 if none. */
static int axis_of(const char *lower, char letter)
{
    for (const char *p = lower; *p; p++) {
        if (*p != letter || (p > lower && isalpha((unsigned char)p[-1])))
            continue;
        const char *q = p + 1;
        if (*q == '_' || *q == ' ')
            q++;
        if ((*q == 'x' || *q == 'y' || *q == 'z') && !isalpha((unsigned char)q[1]))
            return *q - 'x';
    }
    return -1;
}

static int classify_header(const char *text)
{
    char h[256];
    kb__lower(text, h, sizeof h);
    int a = axis_of(h, 'f');
    if (a >= 0)
        return Q_FX + a;
    a = axis_of(h, 'm');
    if (a >= 0)
        return Q_MX + a;
    if (strstr(h, "flex") || strstr(h, "angle"))
        return Q_FLEXION;
    if (strstr(h, "time") || strstr(h, "cycle") || strstr(h, "zeit"))
        return Q_TIME;
    int letters = 0;
    for (const char *p = h; *p; p++)
        letters += isalpha((unsigned char)*p) != 0;
    if (strchr(h, '%') && !strstr(h, "bw") && letters <= 3)
        return Q_TIME; /* "%", "[%]", "% " */
    return -1;
}

/* ------------------------------------------------------------ reader */

typedef struct found {
    int col[Q_COUNT];
    char text[Q_COUNT][200]; /* header + unit text */
} found;

static int scan_row(const sheet *sh, long row, found *f)
{
    int n = 0;
    for (int k = 0; k < Q_COUNT; k++) {
        f->col[k] = -1;
        f->text[k][0] = '\0';
    }
    for (int c = 0; c <= sh->max_col; c++) {
        const cell *cl = at(sh, row, c);
        if (!cl || cl->is_number)
            continue;
        int q = classify_header(cl->text);
        if (q < 0 || f->col[q] >= 0)
            continue;
        f->col[q] = c;
        snprintf(f->text[q], sizeof f->text[q], "%s", cl->text);
        n++;
    }
    return n;
}

static int row_is_text(const sheet *sh, long row)
{
    int any = 0;
    for (int c = 0; c <= sh->max_col; c++) {
        const cell *cl = at(sh, row, c);
        if (cl && cl->is_number)
            return 0;
        any |= cl != NULL;
    }
    return any;
}

static void headers_present(const sheet *sh, long row, char *buf, size_t size)
{
    buf[0] = '\0';
    for (int c = 0; c <= sh->max_col; c++) {
        const cell *cl = at(sh, row, c);
        if (!cl)
            continue;
        char letters[8], val[64];
        col_letters(c, letters);
        if (cl->is_number)
            snprintf(val, sizeof val, "%g", cl->number);
        else
            snprintf(val, sizeof val, "%s", cl->text);
        size_t n = strlen(buf);
        snprintf(buf + n, size - n, "%s%s '%s'", n ? ", " : "", letters, val);
    }
    if (!buf[0])
        snprintf(buf, size, "none");
}

/* Body weight of a sheet named like Dat_HIGH100 / Dat_AVER75 (kg -> N). */
static double sheet_body_weight(const char *name)
{
    char h[KB_NAME_MAX];
    kb__lower(name, h, sizeof h);
    if (!strstr(h, "high") && !strstr(h, "aver") && !strstr(h, "kg"))
        return 0.0;
    size_t n = strlen(h);
    while (n > 0 && !isdigit((unsigned char)h[n - 1]))
        n--;
    size_t e = n;
    while (n > 0 && isdigit((unsigned char)h[n - 1]))
        n--;
    if (n == e)
        return 0.0;
    return strtod(h + n, NULL) * G_ACCEL;
}

static int sheet_to_raw(const sheet *sh, kb__load_raw *raw, kb_error *err)
{
    char where[KB_PATH_MAX + 128];
    found f = {0}, best = {0};
    long header = 0, best_row = 1;
    int best_n = -1;
    for (long r = 1; r <= sh->max_row && r <= HEADER_SCAN_ROWS; r++) {
        int n = scan_row(sh, r, &f);
        if (n > best_n) {
            best_n = n;
            best = f;
            best_row = r;
        }
        if (f.col[Q_FX] >= 0 && f.col[Q_FY] >= 0 && f.col[Q_FZ] >= 0) {
            header = r;
            break;
        }
    }
    if (!header)
        f = best;
    long hrow = header ? header : best_row;
    raw->header_line = hrow;
    /* A text row right below the names holds units. */
    long data_row = hrow + 1;
    if (row_is_text(sh, hrow + 1)) {
        for (int k = 0; k < Q_COUNT; k++) {
            const cell *u = f.col[k] >= 0 ? at(sh, hrow + 1, f.col[k]) : NULL;
            if (u && u->text) {
                size_t n = strlen(f.text[k]);
                snprintf(f.text[k] + n, sizeof f.text[k] - n, " %s", u->text);
            }
        }
        data_row++;
    }
    int n_moments = (f.col[Q_MX] >= 0) + (f.col[Q_MY] >= 0) + (f.col[Q_MZ] >= 0);
    char missing[256] = "";
    for (int k = 0; k < Q_COUNT; k++) {
        if (f.col[k] >= 0 || (k >= Q_MX && n_moments == 0))
            continue;
        size_t n = strlen(missing);
        snprintf(missing + n, sizeof missing - n, "%s%s", n ? ", " : "", q_names[k]);
    }
    if (missing[0]) {
        char present[600];
        headers_present(sh, hrow, present, sizeof present);
        KB_FAIL(err, KB_EINPUT,
                "%s: could not find the column%s for: %s; headers present in row %ld: %s",
                kb__load_raw_where(raw, hrow, where, sizeof where), strchr(missing, ',') ? "s" : "",
                missing, hrow, present);
    }
    raw->has_moments = n_moments == 3;

    /* Units from the header text. */
    char lsheet[KB_NAME_MAX];
    kb__lower(raw->sheet, lsheet, sizeof lsheet);
    int sheet_pct = strstr(lsheet, "bw") != NULL;
    for (int k = Q_FX; k <= Q_MZ; k++) {
        if (f.col[k] < 0)
            continue;
        char h[200];
        kb__lower(f.text[k], h, sizeof h);
        int pct = strstr(h, "bw") != NULL;
        int has_unit = pct || strchr(h, '[') || strchr(h, '(') || strchr(h, '_') || strchr(h, ' ');
        if (!has_unit)
            pct = sheet_pct;
        int unit;
        if (k <= Q_FZ)
            unit = pct ? KB__FORCE_PCTBW : strstr(h, "kn") ? KB__FORCE_KN : KB__FORCE_N;
        else
            unit = pct ? KB__MOMENT_PCTBWM : strstr(h, "nmm") ? KB__MOMENT_NMM : KB__MOMENT_NM;
        int first = k <= Q_FZ ? Q_FX : Q_MX;
        if (k == first) {
            if (k <= Q_FZ)
                raw->force_unit = (kb__force_unit)unit;
            else
                raw->moment_unit = (kb__moment_unit)unit;
            continue;
        }
        int ref_unit = k <= Q_FZ ? (int)raw->force_unit : (int)raw->moment_unit;
        char a[8], b[8];
        col_letters(f.col[k], a);
        col_letters(f.col[first], b);
        KB_CHECK(err, unit == ref_unit, KB_EINPUT,
                 "%s: column %s '%s': unit differs from column %s '%s'",
                 kb__load_raw_where(raw, hrow, where, sizeof where), a, f.text[k], b,
                 f.text[first]);
    }
    char th[200];
    kb__lower(f.text[Q_TIME], th, sizeof th);
    raw->time_is_pct = (strchr(th, '%') || strstr(th, "cycle") || strstr(th, "pct")) &&
                       !strstr(th, "[s]") && !strstr(th, "(s)");
    double time_scale = !raw->time_is_pct && (strstr(th, "[ms]") || strstr(th, "(ms)")) ? 0.001 : 1.0;
    char fh[200];
    kb__lower(f.text[Q_FLEXION], fh, sizeof fh);
    double flex_scale = strstr(fh, "rad") ? 180.0 / 3.14159265358979323846 : 1.0;
    char letters[8];
    col_letters(f.col[Q_TIME], letters);
    snprintf(raw->time_col, sizeof raw->time_col, "column %s '%.60s'", letters, f.text[Q_TIME]);
    col_letters(f.col[Q_FLEXION], letters);
    snprintf(raw->flexion_col, sizeof raw->flexion_col, "column %s '%.60s'", letters,
             f.text[Q_FLEXION]);

    for (long r = data_row; r <= sh->max_row; r++) {
        int any = 0;
        for (int k = 0; k < Q_COUNT; k++)
            any |= f.col[k] >= 0 && at(sh, r, f.col[k]) != NULL;
        if (!any)
            continue; /* an empty row (or trailing notes elsewhere) */
        double v[Q_COUNT] = {0};
        for (int k = 0; k < Q_COUNT; k++) {
            if (f.col[k] < 0)
                continue;
            const cell *cl = at(sh, r, f.col[k]);
            col_letters(f.col[k], letters);
            KB_CHECK(err, cl && cl->is_number, KB_EINPUT,
                     "%s: column %s '%s': %s%s%s is not a number",
                     kb__load_raw_where(raw, r, where, sizeof where), letters, f.text[k],
                     cl ? "value '" : "an empty cell", cl ? cl->text : "", cl ? "'" : "");
            v[k] = cl->number;
        }
        double F[3] = {v[Q_FX], v[Q_FY], v[Q_FZ]}, M[3] = {v[Q_MX], v[Q_MY], v[Q_MZ]};
        KB_CALL(kb__load_raw_push(raw, r, v[Q_TIME] * time_scale, NAN, v[Q_FLEXION] * flex_scale, F, M,
                                  err));
    }
    return KB_OK;
}

int kb__load_read_xlsx(const char *path, const kb_load_options *opt, kb__load_raw *raw, kb_error *err)
{
    const char *sheet_name = opt->sheet && opt->sheet[0] ? opt->sheet : "Dat_HIGH100";
    char *bytes = NULL;
    size_t nbytes = 0;
    KB_CALL(kb_read_file(path, &bytes, &nbytes, err));
    raw->hash = kb_hash64(bytes, nbytes, KB_HASH64_SEED);
    kb_free(bytes);

    int zerr = 0;
    zip_t *za = zip_open(path, ZIP_RDONLY, &zerr);
    if (!za) {
        zip_error_t ze;
        zip_error_init_with_code(&ze, zerr);
        kb_error_set(err, KB_EINPUT, __FILE__, __LINE__, "%s: not an xlsx workbook (zip): %s", path,
                     zip_error_strerror(&ze));
        zip_error_fini(&ze);
        return KB_EINPUT;
    }
    char part[512];
    strings ss = {0};
    sheet sh = {0};
    int rc = find_sheet_part(path, za, sheet_name, part, sizeof part, err);
    if (rc == KB_OK)
        rc = read_shared_strings(path, za, &ss, err);
    if (rc == KB_OK)
        rc = read_sheet(path, za, part, &ss, &sh, err);
    zip_close(za);
    free_strings(&ss);
    if (rc == KB_OK) {
        snprintf(raw->sheet, sizeof raw->sheet, "%s", sheet_name);
        raw->source_body_weight_N = sheet_body_weight(sheet_name);
        rc = sheet_to_raw(&sh, raw, err);
    }
    free_sheet(&sh);
    if (rc == KB_OK) {
        const char *base = strrchr(path, '/');
        base = base ? base + 1 : path;
        snprintf(raw->provenance, sizeof raw->provenance, "OrthoLoad workbook %s, sheet %s", base,
                 sheet_name);
    }
    return rc;
}
