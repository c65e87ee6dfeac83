/* kb_study.c - study files: load (check, parse, overlay on the defaults,
 * resolve paths, validate) and write (commented defaults, resolved study).
 *
 * Loading is two passes over the same text. The first walks libyaml's
 * events against the field table (kb_study_schema.c): it rejects unknown
 * keys, wrong shapes and unparsable scalars with the line and the allowed
 * keys, and records the line of every key path in a local table. The
 * second is libcyaml, which fills a kb_study; the keys the file contains are
 * then copied over kb_study_defaults, so a key that is present is taken
 * literally (`render: false`, `friction: 0`) and an absent one keeps its
 * default. The key table gives kb__validate its line numbers. */
#define _XOPEN_SOURCE 700
#include <ctype.h>
#include <errno.h>
#include <limits.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>

#include <cyaml/cyaml.h>
#include <yaml.h>

#include "kb_study.h"
#include "kb_study_schema.h"
#include "kb_util.h"

#define KEY_PATH_MAX KB__KEY_PATH_MAX

/* ================================================================ cycles */

/* The cycle table is core/kb_cycles.h. */

const char *kb_cycle_name(kb_cycle_kind kind)
{
    const kb_cycle_info *c = kb_cycle_info_of(kind);
    return c ? c->name : "unknown";
}

int kb_cycle_from_name(const char *name, kb_cycle_kind *kind, kb_error *err)
{
    int i = kb_cycle_index(name);
    if (i >= 0) {
        *kind = (kb_cycle_kind)i;
        return KB_OK;
    }
    char names[256] = "";
    for (int k = 0; k < KB_CYCLE_COUNT; k++)
        snprintf(names + strlen(names), sizeof names - strlen(names), "%s%s", k ? ", " : "",
                 kb_cycle_table[k].name);
    KB_FAIL(err, KB_EINPUT, "unknown cycle '%s': expected one of %s", name ? name : "(null)",
            names);
}

int kb_cycle_has_patella(kb_cycle_kind kind)
{
    const kb_cycle_info *c = kb_cycle_info_of(kind);
    return c && c->has_patella;
}

/* ================================================================ text helpers */

/* The shortest %g form that reads back as exactly v (so writers round-trip). */
static void format_double(char *buf, size_t size, double v)
{
    if (v == floor(v) && fabs(v) < 1e15) {
        snprintf(buf, size, "%.0f", v);
        return;
    }
    for (int prec = 6; prec <= 17; prec++) {
        snprintf(buf, size, "%.*g", prec, v);
        if (strtod(buf, NULL) == v)
            return;
    }
}

/* Appends a formatted string to buf (of total size `size`), truncating. */
static void appendf(char *buf, size_t size, const char *fmt, ...)
    __attribute__((format(printf, 3, 4)));
static void appendf(char *buf, size_t size, const char *fmt, ...)
{
    size_t len = strlen(buf);
    if (len + 1 >= size)
        return;
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(buf + len, size - len, fmt, ap);
    va_end(ap);
}

/* "in [0, 0.5)", ">= 0", "> 0", "<= 1" or "" for the bounds of f. */
static void bounds_text(const kb__field *f, char *buf, size_t size)
{
    char lo[32], hi[32];
    format_double(lo, sizeof lo, f->lo);
    format_double(hi, sizeof hi, f->hi);
    buf[0] = '\0';
    if (f->lo_kind && f->hi_kind)
        snprintf(buf, size, "in %c%s, %s%c", f->lo_kind == KB__INCL ? '[' : '(', lo, hi,
                 f->hi_kind == KB__INCL ? ']' : ')');
    else if (f->lo_kind)
        snprintf(buf, size, "%s %s", f->lo_kind == KB__INCL ? ">=" : ">", lo);
    else if (f->hi_kind)
        snprintf(buf, size, "%s %s", f->hi_kind == KB__INCL ? "<=" : "<", hi);
}

/* Joins a NULL-terminated name list: `a, b, c`, each optionally quoted. */
static void names_text(const char *const *names, int quoted, char *buf, size_t size)
{
    buf[0] = '\0';
    for (int i = 0; names[i]; i++)
        appendf(buf, size, quoted ? "%s\"%s\"" : "%s%s", i ? ", " : "", names[i]);
}

/* What a value of f must be, for messages: "a number >= 0". */
static void expected_text(const kb__field *f, char *buf, size_t size)
{
    char b[96], n[256];
    bounds_text(f, b, sizeof b);
    switch (f->type) {
    case KB__DOUBLE:
        snprintf(buf, size, b[0] ? "a number %s" : "a finite number", b);
        break;
    case KB__INT:
        snprintf(buf, size, b[0] ? "an integer %s" : "an integer", b);
        break;
    case KB__BOOL:
        snprintf(buf, size, "true or false");
        break;
    case KB__ENUM:
        names_text(f->names, 0, n, sizeof n);
        snprintf(buf, size, "one of %s", n);
        break;
    case KB__STRING:
        if (f->names) {
            names_text(f->names, 1, n, sizeof n);
            snprintf(buf, size, "one of %s", n);
        } else {
            snprintf(buf, size, "a %sstring of at most %zu bytes", f->nonempty ? "non-empty " : "",
                     f->size - 1);
        }
        break;
    case KB__VEC3:
        snprintf(buf, size, "a sequence of 3 finite numbers [x, y, z]");
        break;
    case KB__CYCLES:
        snprintf(buf, size, "a sequence of at most %d cycle mappings", KB_MAX_CYCLES);
        break;
    }
}

/* Short range note for the commented defaults: ">= 0", "linear | nonlinear". */
static void range_note(const kb__field *f, char *buf, size_t size)
{
    char b[96];
    buf[0] = '\0';
    switch (f->type) {
    case KB__DOUBLE:
        bounds_text(f, buf, size);
        break;
    case KB__INT:
        bounds_text(f, b, sizeof b);
        snprintf(buf, size, "integer %s", b);
        break;
    case KB__BOOL:
        snprintf(buf, size, "true | false");
        break;
    case KB__ENUM:
    case KB__STRING:
        if (f->names) {
            for (int i = 0; f->names[i]; i++)
                appendf(buf, size, "%s%s", i ? " | " : "", f->names[i][0] ? f->names[i] : "\"\"");
        }
        break;
    default:
        break;
    }
}

/* ================================================================ field lookup */

static const kb__field *find_in(const kb__field *table, size_t n, const char *path)
{
    for (size_t i = 0; i < n; i++)
        if (!strcmp(table[i].path, path))
            return &table[i];
    return NULL;
}

/* If path is "loads.cycles[N]" or "loads.cycles[N].rest", returns N and
 * points *rest at ".rest" or ""; else -1. */
static int cycle_index(const char *path, const char **rest)
{
    static const char prefix[] = "loads.cycles[";
    if (strncmp(path, prefix, sizeof prefix - 1))
        return -1;
    char *end;
    long i = strtol(path + sizeof prefix - 1, &end, 10);
    if (*end != ']')
        return -1;
    *rest = end + 1;
    return (int)i;
}

/* The field at path, or NULL (sections and unknown keys). */
static const kb__field *find_field(const char *path)
{
    const char *rest;
    if (cycle_index(path, &rest) >= 0)
        return *rest == '.' ? find_in(kb__cycle_fields, kb__cycle_field_count, rest + 1) : NULL;
    return find_in(kb__study_fields, kb__study_field_count, path);
}

/* 1 if path names a mapping of the layout ("" is the top level). */
static int is_section(const char *path)
{
    const char *rest;
    if (!path[0])
        return 1;
    if (cycle_index(path, &rest) >= 0)
        return *rest == '\0';
    size_t len = strlen(path);
    for (size_t i = 0; i < kb__study_field_count; i++)
        if (!strncmp(kb__study_fields[i].path, path, len) && kb__study_fields[i].path[len] == '.')
            return 1;
    return 0;
}

/* The keys allowed directly inside section `path`: "a, b, c". */
static void allowed_keys(const char *path, char *buf, size_t size)
{
    const char *rest;
    buf[0] = '\0';
    if (path[0] && cycle_index(path, &rest) >= 0) {
        for (size_t i = 0; i < kb__cycle_field_count; i++)
            appendf(buf, size, "%s%s", i ? ", " : "", kb__cycle_fields[i].path);
        return;
    }
    size_t len = strlen(path);
    char last[KEY_PATH_MAX] = "";
    for (size_t i = 0; i < kb__study_field_count; i++) {
        const char *p = kb__study_fields[i].path;
        if (len) {
            if (strncmp(p, path, len) || p[len] != '.')
                continue;
            p += len + 1;
        }
        size_t n = strcspn(p, ".");
        if (strlen(last) == n && !strncmp(last, p, n))
            continue;
        snprintf(last, sizeof last, "%.*s", (int)n, p);
        appendf(buf, size, "%s%s", buf[0] ? ", " : "", last);
    }
}

/* ================================================================ key line table */

typedef struct key_line {
    char path[KEY_PATH_MAX + 16]; /* a cycle entry path[i] too */
    int line;
} key_line;

typedef struct key_table {
    key_line *v;
    size_t n, cap;
} key_table;

static void keys_free(key_table *t)
{
    kb_free(t->v);
    t->v = NULL;
    t->n = t->cap = 0;
}

static int keys_find(const key_table *t, const char *path)
{
    if (!t)
        return 0;
    for (size_t i = 0; i < t->n; i++)
        if (!strcmp(t->v[i].path, path))
            return t->v[i].line;
    return 0;
}

static int keys_add(key_table *t, const char *path, int line, kb_error *err)
{
    if (t->n == t->cap) {
        size_t cap = t->cap ? 2 * t->cap : 64;
        key_line *v = kb_realloc(t->v, cap * sizeof *v);
        KB_CHECK(err, v, KB_EFAIL, "out of memory reading a study file");
        t->v = v;
        t->cap = cap;
    }
    snprintf(t->v[t->n].path, sizeof t->v[t->n].path, "%s", path);
    t->v[t->n].line = line;
    t->n++;
    return KB_OK;
}

/* Where a message points: "FILE:LINE: ", "FILE: " or "" (no file). */
typedef struct where {
    const char *file;      /* NULL for a study not read from a file */
    const key_table *keys; /* NULL: no line numbers */
} where;

static void where_text(const where *w, const char *path, char *buf, size_t size)
{
    int line = keys_find(w->keys, path);
    if (!w->file)
        buf[0] = '\0';
    else if (line)
        snprintf(buf, size, "%s:%d: ", w->file, line);
    else
        snprintf(buf, size, "%s: ", w->file);
}

/* ================================================================ pass 1: check (libyaml) */

typedef struct checker {
    yaml_parser_t parser;
    const char *file;
    key_table *keys;
    kb_error *err;
} checker;

static int next_event(checker *c, yaml_event_t *ev)
{
    if (yaml_parser_parse(&c->parser, ev))
        return KB_OK;
    const yaml_parser_t *p = &c->parser;
    if (p->context)
        KB_FAIL(c->err, KB_EINPUT, "%s:%zu: YAML syntax error: %s (%s started on line %zu)",
                c->file, p->problem_mark.line + 1, p->problem ? p->problem : "unknown problem",
                p->context, p->context_mark.line + 1);
    KB_FAIL(c->err, KB_EINPUT, "%s:%zu: YAML syntax error: %s", c->file, p->problem_mark.line + 1,
            p->problem ? p->problem : "unknown problem");
}

static int event_line(const yaml_event_t *ev) { return (int)ev->start_mark.line + 1; }

static const char *event_kind(const yaml_event_t *ev)
{
    switch (ev->type) {
    case YAML_SCALAR_EVENT: return "a scalar";
    case YAML_SEQUENCE_START_EVENT: return "a sequence";
    case YAML_MAPPING_START_EVENT: return "a mapping";
    case YAML_ALIAS_EVENT: return "an alias";
    default: return "nothing";
    }
}

/* Checks that a scalar can be read as a value of field f. */
static int check_scalar(checker *c, const kb__field *f, const char *path, const char *text,
                        int line)
{
    char expected[512];
    expected_text(f, expected, sizeof expected);
    int ok = 1;
    char *end;
    switch (f->type) {
    case KB__DOUBLE: {
        errno = 0;
        double v = strtod(text, &end);
        ok = text[0] && !*end && !isspace((unsigned char)text[0]) && isfinite(v);
        break;
    }
    case KB__INT: {
        errno = 0;
        long v = strtol(text, &end, 10);
        ok = text[0] && !*end && errno == 0 && v >= INT_MIN && v <= INT_MAX;
        break;
    }
    case KB__BOOL: {
        /* the spellings libcyaml accepts, any case */
        static const char *const spellings[] = {"true", "false", "yes", "no", "on", "off",
                                                "enable", "disable", "1", "0", NULL};
        ok = 0;
        for (int i = 0; spellings[i]; i++)
            ok |= !strcasecmp(text, spellings[i]);
        break;
    }
    case KB__ENUM:
        ok = 0;
        for (int i = 0; f->names[i]; i++)
            ok |= !strcmp(text, f->names[i]);
        break;
    case KB__STRING:
        ok = strlen(text) < f->size;
        break;
    default:
        ok = 0;
    }
    KB_CHECK(c->err, ok, KB_EINPUT, "%s:%d: key '%s': value %s%s%s: expected %s", c->file, line,
             path, f->type == KB__STRING ? "\"" : "", text[0] ? text : "(empty)",
             f->type == KB__STRING ? "\"" : "", expected);
    return KB_OK;
}

static int check_mapping(checker *c, const char *prefix);

/* Reads the value of key `path` (the next node) and checks its shape. */
static int check_value(checker *c, const char *path, int key_line)
{
    yaml_event_t ev;
    char expected[768];
    KB_CALL(next_event(c, &ev));
    int line = event_line(&ev), rc = KB_OK;
    if (ev.type == YAML_ALIAS_EVENT) {
        yaml_event_delete(&ev);
        KB_FAIL(c->err, KB_EINPUT, "%s:%d: key '%s': aliases (*name) are not supported", c->file,
                line, path);
    }
    if (is_section(path)) {
        int is_map = ev.type == YAML_MAPPING_START_EVENT;
        const char *kind = event_kind(&ev);
        yaml_event_delete(&ev);
        if (!is_map) {
            allowed_keys(path, expected, sizeof expected);
            KB_FAIL(c->err, KB_EINPUT, "%s:%d: key '%s': found %s: expected a mapping with keys %s",
                    c->file, line, path, kind, expected);
        }
        return check_mapping(c, path);
    }
    const kb__field *f = find_field(path);
    expected_text(f, expected, sizeof expected);
    if (f->type == KB__VEC3 || f->type == KB__CYCLES) {
        int is_seq = ev.type == YAML_SEQUENCE_START_EVENT;
        const char *kind = event_kind(&ev);
        yaml_event_delete(&ev);
        KB_CHECK(c->err, is_seq, KB_EINPUT, "%s:%d: key '%s': found %s: expected %s", c->file,
                 line, path, kind, expected);
        for (int i = 0;; i++) {
            KB_CALL(next_event(c, &ev));
            int item_line = event_line(&ev);
            if (ev.type == YAML_SEQUENCE_END_EVENT) {
                yaml_event_delete(&ev);
                KB_CHECK(c->err, f->type != KB__VEC3 || i == 3, KB_EINPUT,
                         "%s:%d: key '%s': %d numbers: expected %s", c->file, key_line, path, i,
                         expected);
                return KB_OK;
            }
            if (f->type == KB__VEC3) {
                static const kb__field number = {
                    .path = "", .type = KB__DOUBLE, .size = sizeof(double), .doc = ""};
                char item[KEY_PATH_MAX + 8];
                snprintf(item, sizeof item, "%s[%d]", path, i);
                if (ev.type != YAML_SCALAR_EVENT || i >= 3) {
                    const char *kind2 = event_kind(&ev);
                    yaml_event_delete(&ev);
                    KB_FAIL(c->err, KB_EINPUT, "%s:%d: key '%s': %s: expected %s", c->file,
                            item_line, path, i >= 3 ? "more than 3 entries" : kind2, expected);
                }
                rc = check_scalar(c, &number, item, (const char *)ev.data.scalar.value, item_line);
                yaml_event_delete(&ev);
                KB_CALL(rc);
                continue;
            }
            /* a cycle entry: a mapping with a required 'cycle' key */
            char entry[KEY_PATH_MAX + 16], key[KEY_PATH_MAX + 32];
            snprintf(entry, sizeof entry, "%s[%d]", path, i);
            int is_map = ev.type == YAML_MAPPING_START_EVENT;
            const char *kind2 = event_kind(&ev);
            yaml_event_delete(&ev);
            KB_CHECK(c->err, i < KB_MAX_CYCLES, KB_EINPUT,
                     "%s:%d: key '%s': more than %d cycles: expected %s", c->file, item_line, path,
                     KB_MAX_CYCLES, expected);
            KB_CHECK(c->err, is_map, KB_EINPUT,
                     "%s:%d: key '%s': found %s: expected a mapping such as {cycle: kneebend}",
                     c->file, item_line, entry, kind2);
            KB_CALL(keys_add(c->keys, entry, item_line, c->err));
            KB_CALL(check_mapping(c, entry));
            snprintf(key, sizeof key, "%s.cycle", entry);
            if (!keys_find(c->keys, key)) {
                expected_text(&kb__cycle_fields[0], expected, sizeof expected);
                KB_FAIL(c->err, KB_EINPUT, "%s:%d: key '%s': missing key 'cycle': expected %s",
                        c->file, item_line, entry, expected);
            }
        }
    }
    if (ev.type != YAML_SCALAR_EVENT) {
        const char *kind = event_kind(&ev);
        yaml_event_delete(&ev);
        KB_FAIL(c->err, KB_EINPUT, "%s:%d: key '%s': found %s: expected %s", c->file, line, path,
                kind, expected);
    }
    rc = check_scalar(c, f, path, (const char *)ev.data.scalar.value, line);
    yaml_event_delete(&ev);
    return rc;
}

/* Skips the node whose start event comes next (the `sweep:` section, which
 * job/kb_sweep.c reads). */
static int skip_node(checker *c)
{
    int depth = 0;
    do {
        yaml_event_t ev;
        KB_CALL(next_event(c, &ev));
        if (ev.type == YAML_MAPPING_START_EVENT || ev.type == YAML_SEQUENCE_START_EVENT)
            depth++;
        else if (ev.type == YAML_MAPPING_END_EVENT || ev.type == YAML_SEQUENCE_END_EVENT)
            depth--;
        yaml_event_delete(&ev);
    } while (depth > 0);
    return KB_OK;
}

/* Checks the keys of a mapping whose start event was just read. */
static int check_mapping(checker *c, const char *prefix)
{
    char allowed[768];
    for (;;) {
        yaml_event_t ev;
        KB_CALL(next_event(c, &ev));
        int line = event_line(&ev);
        if (ev.type == YAML_MAPPING_END_EVENT) {
            yaml_event_delete(&ev);
            return KB_OK;
        }
        if (ev.type != YAML_SCALAR_EVENT) {
            yaml_event_delete(&ev);
            KB_FAIL(c->err, KB_EINPUT, "%s:%d: %s%s%sonly plain keys are allowed", c->file, line,
                    prefix[0] ? "in '" : "", prefix, prefix[0] ? "': " : "");
        }
        char path[KEY_PATH_MAX];
        int n = snprintf(path, sizeof path, "%s%s%s", prefix, prefix[0] ? "." : "",
                         (const char *)ev.data.scalar.value);
        yaml_event_delete(&ev);
        KB_CHECK(c->err, n > 0 && (size_t)n < sizeof path, KB_EINPUT, "%s:%d: key too long",
                 c->file, line);
        if (!prefix[0] && strcmp(path, "sweep") == 0) { /* a parameter study (kb_sweep.h) */
            KB_CALL(skip_node(c));
            continue;
        }
        if (!find_field(path) && !is_section(path)) {
            allowed_keys(prefix, allowed, sizeof allowed);
            if (prefix[0])
                KB_FAIL(c->err, KB_EINPUT, "%s:%d: key '%s': unknown key; allowed in '%s': %s",
                        c->file, line, path, prefix, allowed);
            KB_FAIL(c->err, KB_EINPUT, "%s:%d: key '%s': unknown key; allowed at the top level: %s",
                    c->file, line, path, allowed);
        }
        int first = keys_find(c->keys, path);
        KB_CHECK(c->err, !first, KB_EINPUT, "%s:%d: key '%s': given twice (first on line %d)",
                 c->file, line, path, first);
        KB_CALL(keys_add(c->keys, path, line, c->err));
        KB_CALL(check_value(c, path, line));
    }
}

/* Walks the whole document: one mapping at the top. */
static int check_document(checker *c)
{
    yaml_event_t ev;
    char allowed[512];
    allowed_keys("", allowed, sizeof allowed);
    KB_CALL(next_event(c, &ev)); /* stream start */
    yaml_event_delete(&ev);
    KB_CALL(next_event(c, &ev));
    int has_doc = ev.type == YAML_DOCUMENT_START_EVENT;
    yaml_event_delete(&ev);
    KB_CHECK(c->err, has_doc, KB_EINPUT,
             "%s: the study file is empty: expected a mapping of study keys (%s); "
             "'kneebench config --defaults' prints every key",
             c->file, allowed);
    KB_CALL(next_event(c, &ev));
    int line = event_line(&ev);
    int is_map = ev.type == YAML_MAPPING_START_EVENT;
    int is_null = ev.type == YAML_SCALAR_EVENT && ev.data.scalar.length == 0 &&
                  ev.data.scalar.style == YAML_PLAIN_SCALAR_STYLE;
    const char *kind = event_kind(&ev);
    yaml_event_delete(&ev);
    KB_CHECK(c->err, !is_null, KB_EINPUT,
             "%s: the study file is empty: expected a mapping of study keys (%s); "
             "'kneebench config --defaults' prints every key",
             c->file, allowed);
    KB_CHECK(c->err, is_map, KB_EINPUT,
             "%s:%d: found %s at the top level: expected a mapping of study keys (%s)", c->file,
             line, kind, allowed);
    KB_CALL(check_mapping(c, ""));
    KB_CALL(next_event(c, &ev)); /* document end */
    yaml_event_delete(&ev);
    KB_CALL(next_event(c, &ev));
    line = event_line(&ev);
    int more = ev.type != YAML_STREAM_END_EVENT;
    yaml_event_delete(&ev);
    KB_CHECK(c->err, !more, KB_EINPUT,
             "%s:%d: a second YAML document: a study file holds exactly one", c->file, line);
    return KB_OK;
}

static int check_text(const char *file, const char *text, size_t len, key_table *keys,
                      kb_error *err)
{
    checker c = {.file = file, .keys = keys, .err = err};
    KB_CHECK(err, yaml_parser_initialize(&c.parser), KB_EFAIL, "%s: cannot start the YAML parser",
             file);
    yaml_parser_set_input_string(&c.parser, (const unsigned char *)text, len);
    int rc = check_document(&c);
    yaml_parser_delete(&c.parser);
    return rc;
}

/* ================================================================ pass 2: parse (libcyaml) */

/* libcyaml's log, captured instead of printed (a local, per-load buffer). */
typedef struct cyaml_capture {
    char text[2048];
} cyaml_capture;

static void capture_log(cyaml_log_t level, void *ctx, const char *fmt, va_list args)
{
    (void)level;
    cyaml_capture *cap = ctx;
    size_t len = strlen(cap->text);
    if (len + 1 < sizeof cap->text)
        vsnprintf(cap->text + len, sizeof cap->text - len, fmt, args);
}

static void *cyaml_kb_mem(void *ctx, void *ptr, size_t size)
{
    (void)ctx;
    if (size == 0) {
        kb_free(ptr);
        return NULL;
    }
    return kb_realloc(ptr, size);
}

/* Turns a captured libcyaml log ("Load: Invalid INT value: 'x'\nLoad: Backtrace:\n
 * in mapping field 'steps' (line: 3, column: 10)\n...") into one line. */
static int cyaml_failure(const char *file, const cyaml_capture *cap, cyaml_err_t e, kb_error *err)
{
    char first[512] = "";
    const char *t = cap->text;
    if (!strncmp(t, "Load: ", 6))
        t += 6;
    snprintf(first, sizeof first, "%.*s", (int)strcspn(t, "\n"), t);
    const char *l = strstr(cap->text, "line: ");
    if (l)
        KB_FAIL(err, KB_EINPUT, "%s:%d: %s (%s)", file, atoi(l + 6), first[0] ? first : "error",
                cyaml_strerror(e));
    KB_FAIL(err, KB_EINPUT, "%s: %s (%s)", file, first[0] ? first : "error", cyaml_strerror(e));
}

static int parse_text(const char *file, const char *text, size_t len, kb_study **parsed,
                      kb_error *err)
{
    cyaml_capture cap = {.text = ""};
    cyaml_config_t cfg = {
        .log_fn = capture_log,
        .log_ctx = &cap,
        .mem_fn = cyaml_kb_mem,
        .log_level = CYAML_LOG_ERROR,
        .flags = CYAML_CFG_DEFAULT,
    };
    cyaml_data_t *data = NULL;
    const cyaml_schema_value_t *schema = kb__study_cyaml_schema();
    KB_CHECK(err, schema, KB_EFAIL, "%s: the study schema could not be generated", file);
    cyaml_err_t e = cyaml_load_data((const uint8_t *)text, len, &cfg, schema, &data, NULL);
    if (e != CYAML_OK)
        return cyaml_failure(file, &cap, e, err);
    *parsed = data; /* NULL when the top-level mapping was empty */
    return KB_OK;
}

static void parsed_free(kb_study *parsed)
{
    cyaml_config_t cfg = {.mem_fn = cyaml_kb_mem, .log_level = CYAML_LOG_ERROR};
    if (parsed)
        cyaml_free(&cfg, kb__study_cyaml_schema(), parsed, 0);
}

/* ================================================================ overlay and paths */

/* Copies every field the file contains from parsed over s (the defaults). */
static void overlay(kb_study *s, const kb_study *parsed, const key_table *keys)
{
    if (!parsed)
        return;
    char *dst = (char *)s;
    const char *src = (const char *)parsed;
    for (size_t i = 0; i < kb__study_field_count; i++) {
        const kb__field *f = &kb__study_fields[i];
        if (!keys_find(keys, f->path))
            continue;
        if (f->type != KB__CYCLES) {
            memcpy(dst + f->offset, src + f->offset, f->size);
            continue;
        }
        if (parsed->loads.n_cycles == 0)
            continue; /* `cycles: []` keeps the default cycles */
        kb_study d;
        kb_study_defaults(&d);
        s->loads.n_cycles = parsed->loads.n_cycles;
        for (int c = 0; c < parsed->loads.n_cycles; c++) {
            char *cd = (char *)&s->loads.cycles[c];
            const char *cs = (const char *)&parsed->loads.cycles[c];
            s->loads.cycles[c] = d.loads.cycles[c];
            for (size_t k = 0; k < kb__cycle_field_count; k++) {
                const kb__field *cf = &kb__cycle_fields[k];
                char path[KEY_PATH_MAX];
                snprintf(path, sizeof path, "loads.cycles[%d].%s", c, cf->path);
                if (keys_find(keys, path))
                    memcpy(cd + cf->offset, cs + cf->offset, cf->size);
            }
        }
    }
}

/* Makes a relative path in field[KB_PATH_MAX] relative to dir (absolute). */
static int resolve_one(char *field, const char *dir, const where *w, const char *key,
                       kb_error *err)
{
    if (!field[0] || field[0] == '/')
        return KB_OK;
    char joined[KB_PATH_MAX];
    int n = snprintf(joined, sizeof joined, "%s/%s", dir, field);
    if (n < 0 || (size_t)n >= sizeof joined) {
        char loc[KB_PATH_MAX + 32];
        where_text(w, key, loc, sizeof loc);
        KB_FAIL(err, KB_EINPUT, "%skey '%s': value \"%s\": expected a path shorter than %d bytes "
                "once joined with %s", loc, key, field, KB_PATH_MAX, dir);
    }
    memcpy(field, joined, (size_t)n + 1);
    return KB_OK;
}

/* Resolves the mesh and load file paths against the study file's directory. */
/* The absolute directory of the study file at study_path, into abs_dir[PATH_MAX]. */
static int study_dir(const char *study_path, char *abs_dir, kb_error *err)
{
    char dir[KB_PATH_MAX];
    snprintf(dir, sizeof dir, "%s", study_path);
    char *slash = strrchr(dir, '/');
    if (!slash)
        strcpy(dir, ".");
    else if (slash == dir)
        dir[1] = '\0';
    else
        *slash = '\0';
    KB_CHECK(err, realpath(dir, abs_dir), KB_EFAIL, "%s: cannot resolve the directory %s: %s",
             study_path, dir, strerror(errno));
    return KB_OK;
}

static int resolve_paths(kb_study *s, const char *study_path, const where *w, kb_error *err)
{
    char abs_dir[PATH_MAX];
    KB_CALL(study_dir(study_path, abs_dir, err));
    KB_CALL(resolve_one(s->design.femur.file, abs_dir, w, "design.femur.file", err));
    KB_CALL(resolve_one(s->design.insert.file, abs_dir, w, "design.insert.file", err));
    KB_CALL(resolve_one(s->design.patella.file, abs_dir, w, "design.patella.file", err));
    KB_CALL(resolve_one(s->design.tray.file, abs_dir, w, "design.tray.file", err));
    for (int i = 0; i < s->loads.n_cycles && i < KB_MAX_CYCLES; i++) {
        char key[64];
        snprintf(key, sizeof key, "loads.cycles[%d].file", i);
        KB_CALL(resolve_one(s->loads.cycles[i].file, abs_dir, w, key, err));
        snprintf(key, sizeof key, "loads.cycles[%d].flexion_file", i);
        KB_CALL(resolve_one(s->loads.cycles[i].flexion_file, abs_dir, w, key, err));
    }
    return KB_OK;
}

/* ================================================================ validation */

static int range_ok(const kb__field *f, double v)
{
    if (!isfinite(v))
        return 0;
    if (f->lo_kind == KB__INCL && !(v >= f->lo)) return 0;
    if (f->lo_kind == KB__EXCL && !(v > f->lo)) return 0;
    if (f->hi_kind == KB__INCL && !(v <= f->hi)) return 0;
    if (f->hi_kind == KB__EXCL && !(v < f->hi)) return 0;
    return 1;
}

static int value_error(const where *w, const char *path, const kb__field *f, const char *value,
                       kb_error *err)
{
    char loc[KB_PATH_MAX + 32], expected[512];
    where_text(w, path, loc, sizeof loc);
    expected_text(f, expected, sizeof expected);
    KB_FAIL(err, KB_EINPUT, "%skey '%s': value %s: expected %s", loc, path, value, expected);
}

/* Checks one field stored at base + f->offset. */
static int validate_field(const kb__field *f, const char *base, const char *path, const where *w,
                          kb_error *err)
{
    const char *p = base + f->offset;
    char value[KB_PATH_MAX + 8];
    switch (f->type) {
    case KB__DOUBLE: {
        double v;
        memcpy(&v, p, sizeof v);
        format_double(value, sizeof value, v);
        if (!range_ok(f, v))
            return value_error(w, path, f, value, err);
        break;
    }
    case KB__INT:
    case KB__BOOL:
    case KB__ENUM: {
        int v;
        memcpy(&v, p, sizeof v);
        int n_names = 0;
        if (f->type == KB__ENUM)
            while (f->names[n_names])
                n_names++;
        snprintf(value, sizeof value, "%d", v);
        int ok = f->type == KB__INT    ? range_ok(f, v)
                 : f->type == KB__BOOL ? (v == 0 || v == 1)
                                       : (v >= 0 && v < n_names);
        if (!ok)
            return value_error(w, path, f, value, err);
        break;
    }
    case KB__STRING: {
        KB_CHECK(err, memchr(p, '\0', f->size), KB_EFAIL, "key '%s': string not terminated", path);
        snprintf(value, sizeof value, "\"%s\"", p);
        if (f->nonempty && !p[0])
            return value_error(w, path, f, value, err);
        if (f->names) {
            int ok = 0;
            for (int i = 0; f->names[i]; i++)
                ok |= !strcmp(p, f->names[i]);
            if (!ok)
                return value_error(w, path, f, value, err);
        }
        break;
    }
    case KB__VEC3: {
        double v[3];
        memcpy(v, p, sizeof v);
        if (f->nonempty < 0 && isnan(v[0]) && isnan(v[1]) && isnan(v[2]))
            break; /* an optional vector that is not given */
        for (int i = 0; i < 3; i++) {
            if (!isfinite(v[i])) {
                char a[32], b[32], c[32];
                format_double(a, sizeof a, v[0]);
                format_double(b, sizeof b, v[1]);
                format_double(c, sizeof c, v[2]);
                snprintf(value, sizeof value, "[%s, %s, %s]", a, b, c);
                return value_error(w, path, f, value, err);
            }
        }
        break;
    }
    case KB__CYCLES:
        break;
    }
    return KB_OK;
}

/* A check that involves two keys: names `path`, points at the line of
 * `path` or, when the file does not set it, of `other`. */
static int cross_error(const where *w, const char *path, const char *other, double v,
                       const char *expected, kb_error *err)
{
    char loc[KB_PATH_MAX + 32], value[32];
    where_text(w, keys_find(w->keys, path) || !other ? path : other, loc, sizeof loc);
    format_double(value, sizeof value, v);
    KB_FAIL(err, KB_EINPUT, "%skey '%s': value %s: expected %s", loc, path, value, expected);
}

static int validate_where(const kb_study *s, const where *w, kb_error *err)
{
    const char *base = (const char *)s;
    char buf[160];
    for (size_t i = 0; i < kb__study_field_count; i++)
        KB_CALL(validate_field(&kb__study_fields[i], base, kb__study_fields[i].path, w, err));

    /* the study name names the output directory */
    for (const char *c = s->name; *c; c++) {
        if (!isalnum((unsigned char)*c) && *c != '-' && *c != '_' && *c != '.') {
            where_text(w, "name", buf, sizeof buf);
            KB_FAIL(err, KB_EINPUT, "%skey 'name': value \"%s\": expected letters, digits, "
                    "'-', '_' or '.' (it names the output directory)", buf, s->name);
        }
    }

    const kb_parametric_design *p = &s->design.parametric;
    if (!(p->posterior_arc_end_deg > p->distal_arc_deg)) {
        snprintf(buf, sizeof buf, "a number > distal_arc_deg (%g)", p->distal_arc_deg);
        return cross_error(w, "design.parametric.posterior_arc_end_deg",
                           "design.parametric.distal_arc_deg", p->posterior_arc_end_deg,
                           buf, err);
    }
    if (!(p->patella_dome_radius_mm >= 0.5 * p->patella_diameter_mm)) {
        snprintf(buf, sizeof buf, "a number >= patella_diameter_mm / 2 (%g)",
                 0.5 * p->patella_diameter_mm);
        return cross_error(w, "design.parametric.patella_dome_radius_mm",
                           "design.parametric.patella_diameter_mm", p->patella_dome_radius_mm, buf,
                           err);
    }
    if (s->outputs.video_width % 2)
        return cross_error(w, "outputs.video_width", NULL, s->outputs.video_width,
                           "an even number of pixels (H.264 needs even frame sizes)", err);
    if (s->outputs.video_height % 2)
        return cross_error(w, "outputs.video_height", NULL, s->outputs.video_height,
                           "an even number of pixels (H.264 needs even frame sizes)", err);

    const kb_loads *l = &s->loads;
    if (l->n_cycles < 0 || l->n_cycles > KB_MAX_CYCLES) {
        snprintf(buf, sizeof buf, "a count in [0, %d] (0 = kneebend, sitdown, standup)",
                 KB_MAX_CYCLES);
        return cross_error(w, "loads.cycles", NULL, l->n_cycles, buf, err);
    }
    for (int c = 0; c < l->n_cycles; c++) {
        for (size_t k = 0; k < kb__cycle_field_count; k++) {
            char path[KEY_PATH_MAX];
            snprintf(path, sizeof path, "loads.cycles[%d].%s", c, kb__cycle_fields[k].path);
            KB_CALL(validate_field(&kb__cycle_fields[k], (const char *)&l->cycles[c], path, w, err));
        }
        /* Each cycle writes <out>/<label or cycle name>: they must differ. */
        const char *dir = l->cycles[c].label[0] ? l->cycles[c].label : kb_cycle_name(l->cycles[c].kind);
        char path[KEY_PATH_MAX], loc[KB_PATH_MAX + 32];
        snprintf(path, sizeof path, "loads.cycles[%d].label", c);
        where_text(w, path, loc, sizeof loc);
        KB_CHECK(err, !strchr(dir, '/') && strcmp(dir, ".") && strcmp(dir, ".."), KB_EINPUT,
                 "%skey '%s': value \"%s\": expected a directory name (no '/')", loc, path, dir);
        for (int o = 0; o < c; o++) {
            const char *od = l->cycles[o].label[0] ? l->cycles[o].label : kb_cycle_name(l->cycles[o].kind);
            KB_CHECK(err, strcmp(dir, od) != 0, KB_EINPUT,
                     "%skey '%s': value \"%s\": loads.cycles[%d] writes the same output directory; "
                     "expected a label unique in the study (e.g. %s-%d)",
                     loc, path, dir, o, kb_cycle_name(l->cycles[c].kind), c + 1);
        }
    }
    return KB_OK;
}

int kb_study_validate(const kb_study *s, kb_error *err)
{
    where w = {.file = s->source_path[0] ? s->source_path : NULL, .keys = NULL};
    return validate_where(s, &w, err);
}

/* ================================================================ load */

/* The study that names a file with design.from (its messages prefix the
 * naming file, line and value: apply_from). */
typedef struct from_ref {
    const char *file;  /* the naming study file */
} from_ref;

/* 1 if the file of keys sets any design key (design.from aside). */
static int has_design_keys(const key_table *keys)
{
    for (size_t i = 0; i < keys->n; i++)
        if (!strncmp(keys->v[i].path, "design.", 7) && strcmp(keys->v[i].path, "design.from"))
            return 1;
    return 0;
}

static int load_study(const char *path, kb_study *s, const from_ref *referrer, kb_error *err);

/* Applies design.from of the study file `path` (value as written, on line
 * `line`): s->design becomes the named file's design. */
static int apply_from(const char *path, int line, const char *value, kb_study *s, kb_error *err)
{
    char dir[PATH_MAX], file[KB_PATH_MAX];
    KB_CALL(study_dir(path, dir, err));
    int n = value[0] == '/' ? snprintf(file, sizeof file, "%s", value)
                            : snprintf(file, sizeof file, "%s/%s", dir, value);
    KB_CHECK(err, n > 0 && (size_t)n < sizeof file, KB_EINPUT,
             "%s:%d: key 'design.from': value \"%s\": expected a path shorter than %d bytes once "
             "joined with %s", path, line, value, KB_PATH_MAX, dir);
    KB_CHECK(err, kb_path_exists(file), KB_EINPUT,
             "%s:%d: key 'design.from': value \"%s\": no such file %s: expected a study file "
             "(relative to the directory of %s)", path, line, value, file, path);
    kb_study *other = kb_malloc(sizeof *other);
    KB_CHECK(err, other, KB_EFAIL, "out of memory reading a study file");
    from_ref ref = {.file = path};
    int rc = load_study(file, other, &ref, err);
    if (rc != KB_OK)
        rc = kb_error_set(err, rc, __FILE__, __LINE__, "%s:%d: key 'design.from': value \"%s\"",
                          path, line, value);
    else
        s->design = other->design;
    kb_free(other);
    return rc;
}

/* kb_study_load; referrer: the study whose design.from names this file
 * (NULL at the top), which must then have design keys and no design.from. */
static int load_study(const char *path, kb_study *s, const from_ref *referrer, kb_error *err)
{
    char *text = NULL;
    size_t len = 0;
    key_table keys = {0};
    kb_study *parsed = NULL;
    int rc;
    KB_CHECK(err, strlen(path) < KB_PATH_MAX, KB_EINPUT, "%s: path longer than %d bytes", path,
             KB_PATH_MAX - 1);
    KB_CALL(kb_read_file(path, &text, &len, err));
    KB_CALL_GOTO(rc, done, check_text(path, text, len, &keys, err));
    KB_CALL_GOTO(rc, done, parse_text(path, text, len, &parsed, err));

    kb_study_defaults(s);
    int from_line = keys_find(&keys, "design.from");
    const char *from = from_line && parsed ? parsed->design.from : "";
    if (referrer && from[0]) {
        /* a chain (or a cycle): the design would depend on files the
         * naming study does not name */
        char self[PATH_MAX], next[PATH_MAX], dir[PATH_MAX], joined[2 * PATH_MAX];
        int cycle = 0;
        if (study_dir(path, dir, NULL) == KB_OK) {
            snprintf(joined, sizeof joined, "%s/%s", dir, from);
            cycle = realpath(from[0] == '/' ? from : joined, next) &&
                    realpath(referrer->file, self) && !strcmp(self, next);
        }
        rc = kb_error_set(err, KB_EINPUT, __FILE__, __LINE__,
                          "%s:%d has a design.from of its own (\"%s\"%s): expected a study "
                          "file whose design block is complete (design.from does not chain)",
                          path, from_line, from,
                          cycle ? ", back to the first file: a cycle" : ", a chain");
        goto done;
    }
    if (referrer && !has_design_keys(&keys)) {
        rc = kb_error_set(err, KB_EINPUT, __FILE__, __LINE__,
                          "%s has no design block: expected a study file with design keys "
                          "(e.g. design.femur.file)", path);
        goto done;
    }
    if (from[0])
        KB_CALL_GOTO(rc, done, apply_from(path, from_line, from, s, err));
    overlay(s, parsed, &keys);   /* the file's own keys, design keys over design.from's */
    memset(s->design.from, 0, sizeof s->design.from); /* applied: s holds the whole design */
    snprintf(s->source_path, sizeof s->source_path, "%s", path);
    where w = {.file = path, .keys = &keys};
    KB_CALL_GOTO(rc, done, resolve_paths(s, path, &w, err));
    KB_CALL_GOTO(rc, done, validate_where(s, &w, err));
done:
    parsed_free(parsed);
    keys_free(&keys);
    kb_free(text);
    return rc;
}

int kb_study_load(const char *path, kb_study *s, kb_error *err)
{
    return load_study(path, s, NULL, err);
}

int kb_study_load_design(const char *path, kb_design *design, kb_error *err)
{
    kb_study *s = kb_malloc(sizeof *s);
    KB_CHECK(err, s, KB_EFAIL, "out of memory reading a study file");
    int rc = load_study(path, s, NULL, err);
    if (rc == KB_OK)
        *design = s->design;
    kb_free(s);
    return rc;
}

/* ================================================================ write */

/* Formats the YAML value of field f stored at base: strings double-quoted
 * and escaped, numbers in their shortest exact form. */
static void value_text(char *buf, size_t size, const kb__field *f, const char *base)
{
    const char *p = base + f->offset;
    char a[32], b[32], c[32];
    double d, v[3];
    int i;
    buf[0] = '\0';
    switch (f->type) {
    case KB__DOUBLE:
        memcpy(&d, p, sizeof d);
        format_double(buf, size, d);
        break;
    case KB__INT:
        memcpy(&i, p, sizeof i);
        snprintf(buf, size, "%d", i);
        break;
    case KB__BOOL:
        memcpy(&i, p, sizeof i);
        snprintf(buf, size, "%s", i ? "true" : "false");
        break;
    case KB__ENUM:
        memcpy(&i, p, sizeof i);
        snprintf(buf, size, "%s", f->names[i]); /* validated before writing */
        break;
    case KB__STRING:
        appendf(buf, size, "\"");
        for (const unsigned char *ch = (const unsigned char *)p; *ch; ch++) {
            if (*ch == '"' || *ch == '\\')
                appendf(buf, size, "\\%c", *ch);
            else if (*ch < 0x20 || *ch == 0x7f)
                appendf(buf, size, "\\x%02x", *ch);
            else
                appendf(buf, size, "%c", *ch);
        }
        appendf(buf, size, "\"");
        break;
    case KB__VEC3:
        memcpy(v, p, sizeof v);
        format_double(a, sizeof a, v[0]);
        format_double(b, sizeof b, v[1]);
        format_double(c, sizeof c, v[2]);
        snprintf(buf, size, "[%s, %s, %s]", a, b, c);
        break;
    case KB__CYCLES:
        break;
    }
}

#define COMMENT_COLUMN 44

/* One "key: value" line at indent, with an aligned comment if asked. */
static void write_line(FILE *out, int indent, const char *lead, const char *key,
                       const kb__field *f, const char *base, int comments)
{
    char value[4 * KB_PATH_MAX + 8], line[4 * KB_PATH_MAX + 256];
    value_text(value, sizeof value, f, base);
    int n = snprintf(line, sizeof line, "%*s%s%s: %s", indent, "", lead, key, value);
    fputs(line, out);
    if (comments) {
        char note[160];
        range_note(f, note, sizeof note);
        int pad = n < COMMENT_COLUMN ? COMMENT_COLUMN - n : 1;
        fprintf(out, "%*s# %s%s%s", pad, "", f->doc, note[0] ? ", " : "", note);
    }
    fputc('\n', out);
}

static const char *section_doc(const char *path)
{
    for (const kb__section *d = kb__study_sections; d->path; d++)
        if (!strcmp(d->path, path))
            return d->doc;
    return NULL;
}

static void write_cycles(FILE *out, int indent, const kb__field *f, const kb_study *s,
                         int comments)
{
    kb_study d;
    const kb_loads *l = &s->loads;
    if (l->n_cycles == 0) { /* 0 means the default cycles: write them out */
        kb_study_defaults(&d);
        l = &d.loads;
    }
    fprintf(out, "%*scycles:", indent, "");
    if (comments)
        fprintf(out, "%*s# %s", COMMENT_COLUMN - indent - 7, "", f->doc);
    fputc('\n', out);
    for (int c = 0; c < l->n_cycles; c++) {
        for (size_t k = 0; k < kb__cycle_field_count; k++)
            write_line(out, indent + 2, k == 0 ? "- " : "  ", kb__cycle_fields[k].path,
                       &kb__cycle_fields[k], (const char *)&l->cycles[c], comments && c == 0);
    }
}

static int unset_vec(const kb_study *s, const kb__field *f)
{
    double v[3];
    if (f->type != KB__VEC3 || f->nonempty >= 0)
        return 0;
    memcpy(v, (const char *)s + f->offset, sizeof v);
    return isnan(v[0]) && isnan(v[1]) && isnan(v[2]);
}

/* 1 when every field under the mapping `section` is an optional vector
 * that is not given (the writer then writes the mapping as {}). */
static int all_unset(const kb_study *s, const char *section)
{
    size_t len = strlen(section);
    int any = 0;
    for (size_t i = 0; i < kb__study_field_count; i++) {
        const kb__field *f = &kb__study_fields[i];
        if (strncmp(f->path, section, len) || f->path[len] != '.')
            continue;
        if (!unset_vec(s, f))
            return 0;
        any = 1;
    }
    return any;
}

/* Writes s in the layout of the field table, opening mappings as the
 * dotted paths change. */
static int write_study(const kb_study *s, FILE *out, int comments, kb_error *err)
{
    char prev[KEY_PATH_MAX] = ""; /* parent path of the previous field */
    if (comments)
        fputs("# kneebench study file: every key at its default value.\n"
              "# Every key is optional; delete the ones you do not change. Units are in the\n"
              "# key names (mm, deg, N, N_per_mm, MPa). Relative mesh and load file paths\n"
              "# are resolved against the directory of this file. See docs/study.md.\n",
              out);
    for (size_t i = 0; i < kb__study_field_count; i++) {
        const kb__field *f = &kb__study_fields[i];
        const char *dot = strrchr(f->path, '.');
        char parent[KEY_PATH_MAX] = "";
        if (dot)
            snprintf(parent, sizeof parent, "%.*s", (int)(dot - f->path), f->path);
        const char *key = dot ? dot + 1 : f->path;
        /* open the mappings of parent that prev did not have open */
        size_t j = 0, depth = 0;
        while (parent[j]) {
            size_t n = strcspn(parent + j, ".");
            int open = !strncmp(prev, parent, j + n) && (prev[j + n] == '\0' || prev[j + n] == '.');
            if (!open) {
                char section[KEY_PATH_MAX];
                snprintf(section, sizeof section, "%.*s", (int)(j + n), parent);
                const char *doc = comments ? section_doc(section) : NULL;
                if (doc)
                    fprintf(out, "%s%*s# %s\n", depth == 0 ? "\n" : "", (int)(2 * depth), "", doc);
                /* a mapping of optional vectors none of which is given: {} */
                fprintf(out, "%*s%.*s:%s\n", (int)(2 * depth), "", (int)n, parent + j,
                        all_unset(s, section) ? " {}" : "");
            }
            depth++;
            j += n;
            if (parent[j] == '.')
                j++;
        }
        snprintf(prev, sizeof prev, "%s", parent);
        if (f->type == KB__CYCLES)
            write_cycles(out, (int)(2 * depth), f, s, comments);
        else if (unset_vec(s, f)) {
            if (comments) /* not given: found by its rule; show the key commented out */
                fprintf(out, "%*s# %s: [x, y, z]%*s# %s; absent = the rule\n", (int)(2 * depth),
                        "", key, 8, "", f->doc);
        } else
            write_line(out, (int)(2 * depth), "", key, f, (const char *)s, comments);
    }
    fflush(out);
    KB_CHECK(err, !ferror(out), KB_EFAIL, "cannot write the study: %s", strerror(errno));
    return KB_OK;
}

int kb_study_write_defaults(FILE *out, kb_error *err)
{
    kb_study s;
    kb_study_defaults(&s);
    return write_study(&s, out, 1, err);
}

int kb_study_write(const kb_study *s, FILE *out, kb_error *err)
{
    kb_study copy = *s;
    copy.source_path[0] = '\0'; /* validate without a file: the values are the writer's */
    int rc = kb_study_validate(&copy, err);
    if (rc)
        return kb_error_set(err, rc, __FILE__, __LINE__, "cannot write an invalid study");
    return write_study(s, out, 0, err);
}
