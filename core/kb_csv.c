/* kb_csv.c - the one CSV reader and writer (rules in kb_csv.h).
 *
 * The reader keeps the whole input in one buffer and splits records in
 * place: unquoting never makes a field longer than its source text, so each
 * field is written over the bytes it was read from. */
#define _XOPEN_SOURCE 700
#include "kb_csv.h"

#include <errno.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "kb_util.h"

struct kb_csv_reader {
    char path[4096];
    char *text;   /* the input, NUL-terminated, split in place */
    size_t len;
    size_t pos;   /* next unread byte */
    long line;    /* 1-based line of pos */
    long record_line;
    char delimiter;
    char comment;
    char **fields;
    int n_fields;
    int cap_fields;
    const char *comment_text;
    unsigned long long hash;
};

static int is_blank(char c)
{
    return c == ' ' || c == '\t';
}

int kb_csv_open_text(const char *name, const char *text, size_t len, const kb_csv_options *opt,
                     kb_csv_reader **out, kb_error *err)
{
    *out = NULL;
    const char *nul = memchr(text, '\0', len);
    if (nul) {
        long line = 1;
        for (const char *p = text; p < nul; p++)
            line += *p == '\n';
        KB_FAIL(err, KB_EINPUT, "%s:%ld: a NUL byte (at byte %zu): not a text file", name, line,
                (size_t)(nul - text));
    }
    kb_csv_reader *r = kb_calloc(1, sizeof *r);
    KB_CHECK(err, r, KB_EFAIL, "%s: out of memory", name);
    r->text = kb_malloc(len + 1);
    if (!r->text) {
        kb_free(r);
        KB_FAIL(err, KB_EFAIL, "%s: out of memory (%zu bytes)", name, len + 1);
    }
    memcpy(r->text, text, len);
    r->text[len] = '\0';
    r->len = len;
    r->hash = kb_hash64(text, len, KB_HASH64_SEED);
    snprintf(r->path, sizeof r->path, "%s", name);
    r->line = 1;
    if (len >= 3 && !memcmp(text, "\xef\xbb\xbf", 3))
        r->pos = 3; /* UTF-8 byte order mark (spreadsheets write one) */
    r->delimiter = opt && opt->delimiter ? opt->delimiter : ',';
    r->comment = opt ? opt->comment : 0;
    *out = r;
    return KB_OK;
}

int kb_csv_open(const char *path, const kb_csv_options *opt, kb_csv_reader **out, kb_error *err)
{
    *out = NULL;
    char *text = NULL;
    size_t len = 0;
    KB_CALL(kb_read_file(path, &text, &len, err));
    int rc = kb_csv_open_text(path, text, len, opt, out, err);
    kb_free(text);
    return rc;
}

void kb_csv_close(kb_csv_reader **r)
{
    if (!r || !*r)
        return;
    kb_free((*r)->text);
    kb_free((*r)->fields);
    kb_free(*r);
    *r = NULL;
}

/* The delimiter of the record starting at p: ',' if the line holds one
 * outside quotes, else ';', else TAB, else ','. */
static char sniff(const char *p)
{
    int quoted = 0, comma = 0, semicolon = 0, tab = 0;
    for (; *p && (quoted || *p != '\n'); p++) {
        if (*p == '"')
            quoted = !quoted;
        else if (!quoted) {
            comma |= *p == ',';
            semicolon |= *p == ';';
            tab |= *p == '\t';
        }
    }
    return comma ? ',' : semicolon ? ';' : tab ? '\t' : ',';
}

static int push_field(kb_csv_reader *r, char *field, kb_error *err)
{
    if (r->n_fields == r->cap_fields) {
        KB_CHECK(err, r->cap_fields < KB_CSV_MAX_FIELDS, KB_EINPUT,
                 "%s:%ld: more than %d fields in one record", r->path, r->record_line,
                 KB_CSV_MAX_FIELDS);
        int cap = r->cap_fields ? 2 * r->cap_fields : 32;
        if (cap > KB_CSV_MAX_FIELDS)
            cap = KB_CSV_MAX_FIELDS;
        char **f = kb_realloc(r->fields, (size_t)cap * sizeof *f);
        KB_CHECK(err, f, KB_EFAIL, "%s: out of memory", r->path);
        r->fields = f;
        r->cap_fields = cap;
    }
    r->fields[r->n_fields++] = field;
    return KB_OK;
}

/* Skips blank lines and hands out a comment line when comments are on.
 * Returns 1 when a comment was found (r->comment_text set). */
static int skip_to_record(kb_csv_reader *r)
{
    for (;;) {
        size_t p = r->pos;
        while (p < r->len && (is_blank(r->text[p]) || r->text[p] == '\r'))
            p++;
        if (p < r->len && r->text[p] == '\n') {
            r->pos = p + 1;
            r->line++;
            continue;
        }
        if (p >= r->len) {
            r->pos = r->len;
            return 0;
        }
        if (r->text[p] != r->comment)
            return 0;
        while (p < r->len && (r->text[p] == r->comment || is_blank(r->text[p])))
            p++;
        char *start = r->text + p;
        char *nl = strchr(start, '\n');
        size_t end = nl ? (size_t)(nl - r->text) : r->len;
        r->record_line = r->line;
        r->pos = nl ? end + 1 : end;
        r->line += nl != NULL;
        while (end > p && (r->text[end - 1] == '\r' || is_blank(r->text[end - 1])))
            end--;
        r->text[end] = '\0';
        r->comment_text = start;
        return 1;
    }
}

int kb_csv_next(kb_csv_reader *r, int *kind, kb_error *err)
{
    *kind = KB_CSV_END;
    r->n_fields = 0;
    r->comment_text = "";
    if (r->comment) {
        if (skip_to_record(r)) {
            *kind = KB_CSV_COMMENT;
            return KB_OK;
        }
    }
    if (r->pos >= r->len)
        return KB_OK;
    if (r->delimiter == KB_CSV_SNIFF)
        r->delimiter = sniff(r->text + r->pos);
    const char delim = r->delimiter;
    r->record_line = r->line;
    char *s = r->text;
    size_t p = r->pos, w = r->pos;
    for (;;) {
        /* one field: s[p..] read, s[w..] written */
        while (p < r->len && s[p] == ' ' && delim != ' ')
            p++;
        while (delim != '\t' && p < r->len && s[p] == '\t')
            p++;
        size_t start = w;
        int quoted = p < r->len && s[p] == '"';
        if (quoted) {
            long open_line = r->line;
            p++;
            for (;;) {
                KB_CHECK(err, p < r->len, KB_EINPUT,
                         "%s:%ld: a quoted field opened on line %ld is not closed before the "
                         "end of the file",
                         r->path, r->line, open_line);
                if (s[p] == '"' && p + 1 < r->len && s[p + 1] == '"') {
                    s[w++] = '"';
                    p += 2;
                } else if (s[p] == '"') {
                    p++;
                    break;
                } else {
                    r->line += s[p] == '\n';
                    s[w++] = s[p++];
                }
            }
            while (p < r->len && (s[p] == ' ' || (delim != '\t' && s[p] == '\t')))
                p++;
            if (p < r->len && s[p] == '\r' && p + 1 < r->len && s[p + 1] == '\n')
                p++;
            KB_CHECK(err, p >= r->len || s[p] == delim || s[p] == '\n', KB_EINPUT,
                     "%s:%ld: field %d: text after the closing quote ('%c'): expected '%c' or "
                     "the end of the line",
                     r->path, r->line, r->n_fields + 1, s[p], delim);
        } else {
            while (p < r->len && s[p] != delim && s[p] != '\n') {
                KB_CHECK(err, s[p] != '"', KB_EINPUT,
                         "%s:%ld: field %d: a double quote inside an unquoted field (quote the "
                         "whole field and write a quote as \"\")",
                         r->path, r->line, r->n_fields + 1);
                s[w++] = s[p++];
            }
            while (w > start && (s[w - 1] == '\r' || s[w - 1] == ' ' ||
                                 (delim != '\t' && s[w - 1] == '\t')))
                w--;
        }
        int end_of_record = p >= r->len || s[p] == '\n';
        if (p < r->len && s[p] == '\n')
            r->line++;
        p++; /* past the delimiter or line break (or the final NUL) */
        s[w] = '\0';
        KB_CALL(push_field(r, s + start, err));
        w = p <= r->len ? p : r->len;
        if (end_of_record)
            break;
    }
    r->pos = p <= r->len ? p : r->len;
    *kind = KB_CSV_ROW;
    return KB_OK;
}

int kb_csv_n_fields(const kb_csv_reader *r)
{
    return r->n_fields;
}

const char *kb_csv_field(const kb_csv_reader *r, int i)
{
    return i >= 0 && i < r->n_fields ? r->fields[i] : "";
}

const char *kb_csv_comment(const kb_csv_reader *r)
{
    return r->comment_text;
}

long kb_csv_line(const kb_csv_reader *r)
{
    return r->record_line;
}

const char *kb_csv_path(const kb_csv_reader *r)
{
    return r->path;
}

char kb_csv_delimiter(const kb_csv_reader *r)
{
    return r->delimiter == KB_CSV_SNIFF ? ',' : r->delimiter;
}

unsigned long long kb_csv_hash(const kb_csv_reader *r)
{
    return r->hash;
}

/* ------------------------------------------------------------ numbers */

static int is_digit(char c)
{
    return c >= '0' && c <= '9';
}

int kb_csv_parse_double(const char *field, int decimal_comma, double *value)
{
    char buf[128];
    size_t n = 0;
    const char *p = field;
    while (is_blank(*p))
        p++;
    if (*p == '+' || *p == '-')
        buf[n++] = *p++;
    int digits = 0;
    while (is_digit(*p) && n < sizeof buf - 8)
        buf[n++] = *p++, digits++;
    if (*p == '.' || (decimal_comma && *p == ',')) {
        buf[n++] = '.';
        p++;
        while (is_digit(*p) && n < sizeof buf - 8)
            buf[n++] = *p++, digits++;
    }
    if (!digits)
        return 0;
    if (*p == 'e' || *p == 'E') {
        buf[n++] = 'e';
        p++;
        if (*p == '+' || *p == '-')
            buf[n++] = *p++;
        int exp_digits = 0;
        while (is_digit(*p) && n < sizeof buf - 1)
            buf[n++] = *p++, exp_digits++;
        if (!exp_digits)
            return 0;
    }
    while (is_blank(*p) || *p == '\r')
        p++;
    if (*p != '\0')
        return 0; /* trailing text, or a number longer than buf */
    buf[n] = '\0';
    char *end = NULL;
    errno = 0;
    double v = strtod(buf, &end);
    if (*end != '\0' || !isfinite(v))
        return 0;
    *value = v;
    return 1;
}

int kb_csv_parse_long(const char *field, long min, long max, long *value)
{
    const char *p = field;
    while (is_blank(*p))
        p++;
    const char *q = p + (*p == '+' || *p == '-');
    if (!is_digit(*q))
        return 0;
    char *end = NULL;
    errno = 0;
    long v = strtol(p, &end, 10);
    while (is_blank(*end) || *end == '\r')
        end++;
    if (*end != '\0' || errno == ERANGE || v < min || v > max)
        return 0;
    *value = v;
    return 1;
}

/* ------------------------------------------------------------ writer */

void kb_csv_writer_init(kb_csv_writer *w, FILE *f)
{
    w->f = f;
    w->delimiter = ',';
    w->n_fields = 0;
}

static void begin_field(kb_csv_writer *w)
{
    if (w->n_fields++)
        fputc(w->delimiter, w->f);
}

void kb_csv_put_text(kb_csv_writer *w, const char *text)
{
    begin_field(w);
    if (!text || !*text)
        return;
    size_t n = strlen(text);
    /* a leading UTF-8 byte order mark would be skipped at the start of a file */
    int quote = text[0] == '#' || is_blank(text[0]) || is_blank(text[n - 1]) ||
                !strncmp(text, "\xef\xbb\xbf", 3) || strchr(text, w->delimiter) ||
                strpbrk(text, "\"\r\n") != NULL;
    if (!quote) {
        fputs(text, w->f);
        return;
    }
    fputc('"', w->f);
    for (const char *p = text; *p; p++) {
        if (*p == '"')
            fputc('"', w->f);
        fputc(*p, w->f);
    }
    fputc('"', w->f);
}

void kb_csv_put_double(kb_csv_writer *w, double value)
{
    begin_field(w);
    if (isnan(value))
        fputs("nan", w->f);
    else if (isinf(value))
        fputs(value > 0 ? "inf" : "-inf", w->f);
    else
        fprintf(w->f, "%.15g", value);
}

void kb_csv_put_long(kb_csv_writer *w, long value)
{
    begin_field(w);
    fprintf(w->f, "%ld", value);
}

void kb_csv_put_quoted(kb_csv_writer *w, const char *text)
{
    begin_field(w);
    fputc('"', w->f);
    for (const char *p = text; p && *p; p++) {
        if (*p == '"')
            fputc('"', w->f);
        fputc(*p, w->f);
    }
    fputc('"', w->f);
}

void kb_csv_put_number_fmt(kb_csv_writer *w, const char *fmt, double value)
{
    if (!isfinite(value)) {
        kb_csv_put_double(w, value);
        return;
    }
    char buf[64];
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wformat-nonliteral"
    snprintf(buf, sizeof buf, fmt, value);
#pragma GCC diagnostic pop
    kb_csv_put_text(w, buf);
}

void kb_csv_put_comment(kb_csv_writer *w, const char *text)
{
    fputs("# ", w->f);
    for (const char *p = text; p && *p; p++)
        fputc(*p == '\n' || *p == '\r' ? ' ' : *p, w->f);
    fputc('\n', w->f);
    w->n_fields = 0;
}

int kb_csv_end_row(kb_csv_writer *w, const char *path, kb_error *err)
{
    fputc('\n', w->f);
    w->n_fields = 0;
    int bad = fflush(w->f) != 0 || ferror(w->f);
    KB_CHECK(err, !bad, KB_EFAIL, "%s: write failed: %s", path ? path : "csv",
             strerror(errno ? errno : EIO));
    return KB_OK;
}
