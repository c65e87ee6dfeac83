/* kb_sweep.c - the `sweep:` section of a study file (libyaml document API,
 * for the line numbers), member enumeration (grid x Latin hypercube),
 * key-path application through the study schema table, the resolved-study
 * hash, and implant sharing between members of one design. */
#define _POSIX_C_SOURCE 200809L
#include "kb_sweep.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <yaml.h>

#include "kb_geometry_internal.h"
#include "kb_study_schema.h"
#include "kb_util.h"

typedef struct sweep_param {
    char path[160];
    const kb__field *field;
    int line;           /* line of the key */
    int lhs;            /* 1: a Latin-hypercube range */
    int n;              /* grid: number of values */
    double *values;     /* grid: n values */
    int *value_lines;   /* grid: line of each value */
    double lo, hi;      /* lhs: the range */
    int lhs_index;      /* lhs: column in sw->lhs */
} sweep_param;

struct kb_sweep {
    kb_study base;
    char file[KB_PATH_MAX];
    int n_params;
    sweep_param p[KB_SWEEP_MAX_PARAMS];
    int n_grid;         /* grid points (1 without a grid) */
    int n_lhs_params;
    int n_samples;      /* Latin-hypercube samples (1 without one) */
    unsigned long long seed;
    double *lhs;        /* n_samples x n_lhs_params */
    int n_members;
};

/* ================================================================ helpers */

static int node_line(const yaml_node_t *n) { return (int)n->start_mark.line + 1; }

static const char *node_kind(const yaml_node_t *n)
{
    switch (n->type) {
    case YAML_SCALAR_NODE: return "a scalar";
    case YAML_SEQUENCE_NODE: return "a sequence";
    case YAML_MAPPING_NODE: return "a mapping";
    default: return "nothing";
    }
}

static const char *scalar(const yaml_node_t *n)
{
    return n && n->type == YAML_SCALAR_NODE ? (const char *)n->data.scalar.value : NULL;
}

/* Parses a finite number that fills the whole text. */
static int parse_number(const char *text, double *v)
{
    if (!text || !text[0])
        return 0;
    char *end = NULL;
    *v = strtod(text, &end);
    while (end && (*end == ' ' || *end == '\t'))
        end++;
    return end && *end == '\0' && isfinite(*v);
}

static int number_node(const char *file, const yaml_node_t *n, const char *key, double *v,
                       kb_error *err)
{
    const char *t = scalar(n);
    KB_CHECK(err, t, KB_EINPUT, "%s:%d: key '%s': found %s: expected a number", file,
             node_line(n), key, node_kind(n));
    KB_CHECK(err, parse_number(t, v), KB_EINPUT, "%s:%d: key '%s': value %s: expected a number",
             file, node_line(n), key, t);
    return KB_OK;
}

static const kb__field *numeric_field(const char *path)
{
    for (size_t i = 0; i < kb__study_field_count; i++)
        if (strcmp(kb__study_fields[i].path, path) == 0)
            return &kb__study_fields[i];
    return NULL;
}

static int key_field(const char *file, int line, const char *path, const kb__field **out,
                     kb_error *err)
{
    const kb__field *f = numeric_field(path);
    KB_CHECK(err, f, KB_EINPUT,
             "%s:%d: key 'sweep.%s': not a study key: expected the dotted path of a numeric key "
             "such as soft_tissue.patella_height_offset_mm ('kneebench config --defaults' lists "
             "every key)",
             file, line, path);
    KB_CHECK(err, f->type == KB__DOUBLE || f->type == KB__INT, KB_EINPUT,
             "%s:%d: key 'sweep.%s': not a numeric key: only numbers can be swept (make one "
             "study file per value of a text, switch or vector key)",
             file, line, path);
    *out = f;
    return KB_OK;
}

/* splitmix64: a small, portable, reproducible generator. */
static unsigned long long next_u64(unsigned long long *state)
{
    unsigned long long z = (*state += 0x9E3779B97F4A7C15ULL);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
    return z ^ (z >> 31);
}

static double next_unit(unsigned long long *state)
{
    return (double)(next_u64(state) >> 11) * (1.0 / 9007199254740992.0); /* [0, 1) */
}

/* ================================================================ parse */

static int add_param(kb_sweep *sw, const char *file, const yaml_node_t *key, kb_error *err,
                     sweep_param **out)
{
    const char *path = scalar(key);
    KB_CHECK(err, path, KB_EINPUT, "%s:%d: in 'sweep': only plain keys are allowed", file,
             node_line(key));
    KB_CHECK(err, strlen(path) < sizeof sw->p[0].path, KB_EINPUT, "%s:%d: key too long", file,
             node_line(key));
    for (int j = 0; j < sw->n_params; j++)
        KB_CHECK(err, strcmp(sw->p[j].path, path) != 0, KB_EINPUT,
                 "%s:%d: key 'sweep.%s': swept twice (first on line %d)", file, node_line(key),
                 path, sw->p[j].line);
    KB_CHECK(err, sw->n_params < KB_SWEEP_MAX_PARAMS, KB_EINPUT,
             "%s:%d: key 'sweep.%s': more than %d swept parameters", file, node_line(key), path,
             KB_SWEEP_MAX_PARAMS);
    sweep_param *p = &sw->p[sw->n_params];
    memset(p, 0, sizeof *p);
    snprintf(p->path, sizeof p->path, "%s", path);
    p->line = node_line(key);
    KB_CALL(key_field(file, p->line, path, &p->field, err));
    sw->n_params++;
    *out = p;
    return KB_OK;
}

static int push_value(sweep_param *p, double v, int line, kb_error *err)
{
    KB_CHECK(err, p->n < KB_SWEEP_MAX_VALUES, KB_EINPUT,
             "line %d: key 'sweep.grid.%s': more than %d values", line, p->path,
             KB_SWEEP_MAX_VALUES);
    if (!p->values) {
        p->values = kb_calloc(KB_SWEEP_MAX_VALUES, sizeof *p->values);
        p->value_lines = kb_calloc(KB_SWEEP_MAX_VALUES, sizeof *p->value_lines);
        KB_CHECK(err, p->values && p->value_lines, KB_EFAIL, "sweep: out of memory");
    }
    p->values[p->n] = v;
    p->value_lines[p->n] = line;
    p->n++;
    return KB_OK;
}

/* A grid entry: [v, v, ...] or {from: a, to: b, step: s}. */
static int parse_grid_values(const char *file, yaml_document_t *doc, const yaml_node_t *val,
                             sweep_param *p, kb_error *err)
{
    char key[200];
    snprintf(key, sizeof key, "sweep.grid.%s", p->path);
    if (val->type == YAML_SEQUENCE_NODE) {
        for (yaml_node_item_t *it = val->data.sequence.items.start;
             it < val->data.sequence.items.top; it++) {
            yaml_node_t *n = yaml_document_get_node(doc, *it);
            double v;
            KB_CALL(number_node(file, n, key, &v, err));
            KB_CALL(push_value(p, v, node_line(n), err));
        }
        KB_CHECK(err, p->n > 0, KB_EINPUT, "%s:%d: key '%s': an empty list: expected values",
                 file, node_line(val), key);
        return KB_OK;
    }
    KB_CHECK(err, val->type == YAML_MAPPING_NODE, KB_EINPUT,
             "%s:%d: key '%s': found %s: expected a list of values [a, b, ...] or "
             "{from: a, to: b, step: s}",
             file, node_line(val), key, node_kind(val));
    double r[3] = {NAN, NAN, NAN};
    static const char *const names[3] = {"from", "to", "step"};
    for (yaml_node_pair_t *pr = val->data.mapping.pairs.start; pr < val->data.mapping.pairs.top;
         pr++) {
        yaml_node_t *k = yaml_document_get_node(doc, pr->key);
        yaml_node_t *v = yaml_document_get_node(doc, pr->value);
        const char *name = scalar(k);
        int which = -1;
        for (int i = 0; i < 3 && name; i++)
            if (strcmp(name, names[i]) == 0)
                which = i;
        KB_CHECK(err, which >= 0, KB_EINPUT,
                 "%s:%d: key '%s.%s': unknown key; allowed: from, to, step", file, node_line(k),
                 key, name ? name : "?");
        char sub[220];
        snprintf(sub, sizeof sub, "%s.%s", key, names[which]);
        KB_CALL(number_node(file, v, sub, &r[which], err));
    }
    for (int i = 0; i < 3; i++)
        KB_CHECK(err, !isnan(r[i]), KB_EINPUT, "%s:%d: key '%s': missing '%s'", file,
                 node_line(val), key, names[i]);
    KB_CHECK(err, r[2] != 0 && (r[1] - r[0]) * r[2] >= 0, KB_EINPUT,
             "%s:%d: key '%s.step': value %g: expected a non-zero step towards 'to' (%g from %g)",
             file, node_line(val), key, r[2], r[1], r[0]);
    double count = floor((r[1] - r[0]) / r[2] + 1e-9) + 1;
    KB_CHECK(err, count <= KB_SWEEP_MAX_VALUES, KB_EINPUT,
             "%s:%d: key '%s': %.0f values: expected at most %d", file, node_line(val), key,
             count, KB_SWEEP_MAX_VALUES);
    for (int i = 0; i < (int)count; i++) {
        double v = r[0] + i * r[2];
        if (fabs(v) < 1e-12 * fabs(r[2]))
            v = 0; /* -6 + 3 * 2 is 0, not -0 or 1e-16 */
        KB_CALL(push_value(p, v, node_line(val), err));
    }
    return KB_OK;
}

static int parse_grid(kb_sweep *sw, const char *file, yaml_document_t *doc,
                      const yaml_node_t *grid, kb_error *err)
{
    KB_CHECK(err, grid->type == YAML_MAPPING_NODE, KB_EINPUT,
             "%s:%d: key 'sweep.grid': found %s: expected a mapping of study key paths to lists "
             "of values",
             file, node_line(grid), node_kind(grid));
    for (yaml_node_pair_t *pr = grid->data.mapping.pairs.start;
         pr < grid->data.mapping.pairs.top; pr++) {
        sweep_param *p;
        KB_CALL(add_param(sw, file, yaml_document_get_node(doc, pr->key), err, &p));
        KB_CALL(parse_grid_values(file, doc, yaml_document_get_node(doc, pr->value), p, err));
    }
    return KB_OK;
}

static int parse_lhs(kb_sweep *sw, const char *file, yaml_document_t *doc, const yaml_node_t *m,
                     kb_error *err)
{
    KB_CHECK(err, m->type == YAML_MAPPING_NODE, KB_EINPUT,
             "%s:%d: key 'sweep.latin_hypercube': found %s: expected a mapping with samples, "
             "seed and ranges",
             file, node_line(m), node_kind(m));
    double samples = NAN, seed = 0;
    const yaml_node_t *ranges = NULL;
    for (yaml_node_pair_t *pr = m->data.mapping.pairs.start; pr < m->data.mapping.pairs.top;
         pr++) {
        yaml_node_t *k = yaml_document_get_node(doc, pr->key);
        yaml_node_t *v = yaml_document_get_node(doc, pr->value);
        const char *name = scalar(k);
        if (name && strcmp(name, "samples") == 0) {
            KB_CALL(number_node(file, v, "sweep.latin_hypercube.samples", &samples, err));
            KB_CHECK(err, samples >= 1 && samples <= KB_SWEEP_MAX_MEMBERS && samples == floor(samples),
                     KB_EINPUT,
                     "%s:%d: key 'sweep.latin_hypercube.samples': value %s: expected an integer "
                     "in [1, %d]",
                     file, node_line(v), scalar(v), KB_SWEEP_MAX_MEMBERS);
        } else if (name && strcmp(name, "seed") == 0) {
            KB_CALL(number_node(file, v, "sweep.latin_hypercube.seed", &seed, err));
            KB_CHECK(err, seed >= 0 && seed == floor(seed) && seed < 9007199254740992.0,
                     KB_EINPUT,
                     "%s:%d: key 'sweep.latin_hypercube.seed': value %s: expected an integer >= 0",
                     file, node_line(v), scalar(v));
        } else if (name && strcmp(name, "ranges") == 0) {
            ranges = v;
        } else {
            KB_FAIL(err, KB_EINPUT,
                    "%s:%d: key 'sweep.latin_hypercube.%s': unknown key; allowed: samples, seed, "
                    "ranges",
                    file, node_line(k), name ? name : "?");
        }
    }
    KB_CHECK(err, !isnan(samples), KB_EINPUT,
             "%s:%d: key 'sweep.latin_hypercube': missing 'samples'", file, node_line(m));
    KB_CHECK(err, ranges && ranges->type == YAML_MAPPING_NODE &&
                      ranges->data.mapping.pairs.top > ranges->data.mapping.pairs.start,
             KB_EINPUT,
             "%s:%d: key 'sweep.latin_hypercube.ranges': expected a mapping of study key paths "
             "to [low, high]",
             file, ranges ? node_line(ranges) : node_line(m));
    sw->n_samples = (int)samples;
    sw->seed = (unsigned long long)seed;
    for (yaml_node_pair_t *pr = ranges->data.mapping.pairs.start;
         pr < ranges->data.mapping.pairs.top; pr++) {
        sweep_param *p;
        KB_CALL(add_param(sw, file, yaml_document_get_node(doc, pr->key), err, &p));
        yaml_node_t *v = yaml_document_get_node(doc, pr->value);
        char key[220];
        snprintf(key, sizeof key, "sweep.latin_hypercube.ranges.%s", p->path);
        int n_items = v->type == YAML_SEQUENCE_NODE
                          ? (int)(v->data.sequence.items.top - v->data.sequence.items.start)
                          : 0;
        KB_CHECK(err, n_items == 2, KB_EINPUT, "%s:%d: key '%s': found %s: expected [low, high]",
                 file, node_line(v), key,
                 v->type == YAML_SEQUENCE_NODE ? "a list of another length" : node_kind(v));
        KB_CALL(number_node(file, yaml_document_get_node(doc, v->data.sequence.items.start[0]),
                            key, &p->lo, err));
        KB_CALL(number_node(file, yaml_document_get_node(doc, v->data.sequence.items.start[1]),
                            key, &p->hi, err));
        KB_CHECK(err, p->hi > p->lo, KB_EINPUT,
                 "%s:%d: key '%s': range [%g, %g]: expected low < high", file, node_line(v), key,
                 p->lo, p->hi);
        p->lhs = 1;
        p->line = node_line(v);
        p->lhs_index = sw->n_lhs_params++;
    }
    return KB_OK;
}

/* One stratum per sample and parameter, strata permuted per parameter. */
static int build_lhs(kb_sweep *sw, kb_error *err)
{
    int N = sw->n_samples, P = sw->n_lhs_params;
    sw->lhs = kb_calloc((size_t)N * (size_t)P, sizeof *sw->lhs);
    int *perm = kb_calloc((size_t)N, sizeof *perm);
    if (!sw->lhs || !perm) {
        kb_free(perm);
        KB_FAIL(err, KB_EFAIL, "sweep: out of memory for %d samples", N);
    }
    unsigned long long state = sw->seed ^ 0x6b62737765657031ULL; /* "kbsweep1" */
    for (int j = 0; j < sw->n_params; j++) {
        const sweep_param *p = &sw->p[j];
        if (!p->lhs)
            continue;
        for (int s = 0; s < N; s++)
            perm[s] = s;
        for (int s = N - 1; s > 0; s--) {
            int r = (int)(next_u64(&state) % (unsigned long long)(s + 1));
            int t = perm[s];
            perm[s] = perm[r];
            perm[r] = t;
        }
        for (int s = 0; s < N; s++) {
            double u = (perm[s] + next_unit(&state)) / N;
            double v = p->lo + (p->hi - p->lo) * u;
            if (p->field->type == KB__INT)
                v = floor(v);
            sw->lhs[(size_t)s * (size_t)P + (size_t)p->lhs_index] = v;
        }
    }
    kb_free(perm);
    return KB_OK;
}

static int parse_section(kb_sweep *sw, const char *file, yaml_document_t *doc, kb_error *err)
{
    yaml_node_t *root = yaml_document_get_root_node(doc);
    KB_CHECK(err, root && root->type == YAML_MAPPING_NODE, KB_EINPUT,
             "%s: the study file is not a mapping: expected study keys and a 'sweep:' section",
             file);
    const yaml_node_t *sec = NULL;
    for (yaml_node_pair_t *pr = root->data.mapping.pairs.start; pr < root->data.mapping.pairs.top;
         pr++) {
        const char *k = scalar(yaml_document_get_node(doc, pr->key));
        if (k && strcmp(k, "sweep") == 0)
            sec = yaml_document_get_node(doc, pr->value);
    }
    KB_CHECK(err, sec, KB_EINPUT,
             "%s: no 'sweep:' section: expected sweep: {grid: {KEY: [values]}} or "
             "sweep: {latin_hypercube: {samples: N, seed: S, ranges: {KEY: [low, high]}}} "
             "(docs/sweep.md)",
             file);
    KB_CHECK(err, sec->type == YAML_MAPPING_NODE, KB_EINPUT,
             "%s:%d: key 'sweep': found %s: expected a mapping with grid and/or latin_hypercube",
             file, node_line(sec), node_kind(sec));
    for (yaml_node_pair_t *pr = sec->data.mapping.pairs.start; pr < sec->data.mapping.pairs.top;
         pr++) {
        yaml_node_t *k = yaml_document_get_node(doc, pr->key);
        yaml_node_t *v = yaml_document_get_node(doc, pr->value);
        const char *name = scalar(k);
        if (name && strcmp(name, "grid") == 0)
            KB_CALL(parse_grid(sw, file, doc, v, err));
        else if (name && strcmp(name, "latin_hypercube") == 0)
            KB_CALL(parse_lhs(sw, file, doc, v, err));
        else
            KB_FAIL(err, KB_EINPUT,
                    "%s:%d: key 'sweep.%s': unknown key; allowed in 'sweep': grid, "
                    "latin_hypercube",
                    file, node_line(k), name ? name : "?");
    }
    KB_CHECK(err, sw->n_params > 0, KB_EINPUT,
             "%s:%d: key 'sweep': no parameters: expected grid and/or latin_hypercube entries",
             file, node_line(sec));
    double members = 1;
    sw->n_grid = 1;
    for (int j = 0; j < sw->n_params; j++)
        if (!sw->p[j].lhs) {
            members *= sw->p[j].n;
            if (members <= KB_SWEEP_MAX_MEMBERS)
                sw->n_grid *= sw->p[j].n;
        }
    if (sw->n_samples < 1)
        sw->n_samples = 1;
    members *= sw->n_samples;
    KB_CHECK(err, members <= KB_SWEEP_MAX_MEMBERS, KB_EINPUT,
             "%s:%d: key 'sweep': %.0f members: expected at most %d", file, node_line(sec),
             members, KB_SWEEP_MAX_MEMBERS);
    sw->n_members = (int)members;
    if (sw->n_lhs_params > 0)
        KB_CALL(build_lhs(sw, err));
    return KB_OK;
}

int kb_sweep_parse(const char *file, const char *text, size_t len, kb_sweep **out, kb_error *err)
{
    *out = NULL;
    kb_sweep *sw = kb_calloc(1, sizeof *sw);
    KB_CHECK(err, sw, KB_EFAIL, "sweep: out of memory");
    kb_study_defaults(&sw->base);
    snprintf(sw->file, sizeof sw->file, "%s", file);
    yaml_parser_t parser;
    yaml_document_t doc;
    int rc = KB_OK;
    if (!yaml_parser_initialize(&parser)) {
        kb_sweep_destroy(&sw);
        KB_FAIL(err, KB_EFAIL, "%s: cannot start the YAML parser", file);
    }
    yaml_parser_set_input_string(&parser, (const unsigned char *)text, len);
    if (!yaml_parser_load(&parser, &doc)) {
        rc = kb_error_set(err, KB_EINPUT, __FILE__, __LINE__, "%s:%d: %s", file,
                          (int)parser.problem_mark.line + 1,
                          parser.problem ? parser.problem : "invalid YAML");
        yaml_parser_delete(&parser);
        kb_sweep_destroy(&sw);
        return rc;
    }
    rc = parse_section(sw, file, &doc, err);
    yaml_document_delete(&doc);
    yaml_parser_delete(&parser);
    if (rc != KB_OK)
        kb_sweep_destroy(&sw);
    *out = sw;
    return rc;
}

int kb_sweep_load(const char *path, kb_sweep **out, kb_error *err)
{
    char *text = NULL;
    size_t len = 0;
    *out = NULL;
    KB_CALL(kb_read_file(path, &text, &len, err));
    kb_sweep *sw = NULL;
    int rc = kb_sweep_parse(path, text, len, &sw, err);
    kb_free(text);
    if (rc == KB_OK)
        rc = kb_study_load(path, &sw->base, err);
    if (rc != KB_OK) {
        kb_sweep_destroy(&sw);
        return rc;
    }
    *out = sw;
    return KB_OK;
}

void kb_sweep_destroy(kb_sweep **sw)
{
    if (!sw || !*sw)
        return;
    for (int j = 0; j < (*sw)->n_params; j++) {
        kb_free((*sw)->p[j].values);
        kb_free((*sw)->p[j].value_lines);
    }
    kb_free((*sw)->lhs);
    kb_free(*sw);
    *sw = NULL;
}

/* ================================================================ queries */

const kb_study *kb_sweep_base(const kb_sweep *sw) { return &sw->base; }
int kb_sweep_members(const kb_sweep *sw) { return sw->n_members; }
int kb_sweep_params(const kb_sweep *sw) { return sw->n_params; }
const char *kb_sweep_param_path(const kb_sweep *sw, int j) { return sw->p[j].path; }

/* Value of parameter j in member i and the line it was given on. */
static double value_at(const kb_sweep *sw, int i, int j, int *line)
{
    const sweep_param *p = &sw->p[j];
    int g = i / sw->n_samples, s = i % sw->n_samples;
    if (p->lhs) {
        *line = p->line;
        return sw->lhs[(size_t)s * (size_t)sw->n_lhs_params + (size_t)p->lhs_index];
    }
    int stride = 1; /* the last grid parameter varies fastest */
    for (int k = j + 1; k < sw->n_params; k++)
        if (!sw->p[k].lhs)
            stride *= sw->p[k].n;
    int idx = (g / stride) % p->n;
    *line = p->value_lines[idx];
    return p->values[idx];
}

double kb_sweep_value(const kb_sweep *sw, int i, int j)
{
    int line;
    return value_at(sw, i, j, &line);
}

/* ================================================================ apply */

static int in_range(const kb__field *f, double v)
{
    if (f->lo_kind == KB__INCL && !(v >= f->lo))
        return 0;
    if (f->lo_kind == KB__EXCL && !(v > f->lo))
        return 0;
    if (f->hi_kind == KB__INCL && !(v <= f->hi))
        return 0;
    if (f->hi_kind == KB__EXCL && !(v < f->hi))
        return 0;
    return 1;
}

static void range_text(const kb__field *f, char *buf, size_t size)
{
    const char *what = f->type == KB__INT ? "an integer" : "a number";
    if (f->lo_kind && f->hi_kind)
        snprintf(buf, size, "%s in %c%.10g, %.10g%c", what, f->lo_kind == KB__INCL ? '[' : '(', f->lo,
                 f->hi, f->hi_kind == KB__INCL ? ']' : ')');
    else if (f->lo_kind)
        snprintf(buf, size, "%s %s %.10g", what, f->lo_kind == KB__INCL ? ">=" : ">", f->lo);
    else if (f->hi_kind)
        snprintf(buf, size, "%s %s %.10g", what, f->hi_kind == KB__INCL ? "<=" : "<", f->hi);
    else
        snprintf(buf, size, "%s", what);
}

int kb_sweep_set_value(kb_study *study, const char *path, double value, const char *file,
                       int line, kb_error *err)
{
    char where[KB_PATH_MAX + 32] = "";
    if (file && line > 0)
        snprintf(where, sizeof where, "%s:%d: ", file, line);
    else if (file)
        snprintf(where, sizeof where, "%s: ", file);
    const kb__field *f = numeric_field(path);
    KB_CHECK(err, f && (f->type == KB__DOUBLE || f->type == KB__INT), KB_EINPUT,
             "%skey '%s': %s: expected a numeric study key", where, path,
             f ? "not a numeric key" : "unknown key");
    char expected[96];
    range_text(f, expected, sizeof expected);
    KB_CHECK(err, isfinite(value), KB_EINPUT, "%skey '%s': value %g: expected %s", where, path,
             value, expected);
    KB_CHECK(err, f->type != KB__INT || (value == floor(value) && fabs(value) < 2e9), KB_EINPUT,
             "%skey '%s': value %.17g: expected %s", where, path, value, expected);
    KB_CHECK(err, in_range(f, value), KB_EINPUT, "%skey '%s': value %.17g: expected %s", where,
             path, value, expected);
    char *base = (char *)study + f->offset;
    if (f->type == KB__INT) {
        int iv = (int)value;
        memcpy(base, &iv, sizeof iv);
    } else {
        memcpy(base, &value, sizeof value);
    }
    return KB_OK;
}

int kb_sweep_member(const kb_sweep *sw, int i, kb_study *study, kb_error *err)
{
    KB_CHECK(err, i >= 0 && i < sw->n_members, KB_EINPUT,
             "sweep: member %d: expected an index in [0, %d]", i, sw->n_members - 1);
    *study = sw->base;
    for (int j = 0; j < sw->n_params; j++) {
        int line;
        double v = value_at(sw, i, j, &line);
        KB_CALL(kb_sweep_set_value(study, sw->p[j].path, v, sw->file, line, err));
    }
    char name[KB_NAME_MAX];
    snprintf(name, sizeof name, "%.*s-%03d", KB_NAME_MAX - 12, sw->base.name, i);
    memcpy(study->name, name, sizeof name);
    return kb_study_validate(study, err);
}

/* Drops the comments of study YAML text in place: from a '#' outside a
 * double-quoted scalar (kb_study_write quotes every string, escaping '"'
 * and '\\') to the end of the line, then trailing blanks and empty lines.
 * What is left is the keys, their nesting and order, and the values.
 * Returns the new length. */
static size_t strip_comments(char *text, size_t len)
{
    size_t out = 0, line_start = 0;
    int quoted = 0, comment = 0;
    for (size_t i = 0; i < len; i++) {
        char ch = text[i];
        if (ch == '\n') {
            while (out > line_start && (text[out - 1] == ' ' || text[out - 1] == '\t'))
                out--;
            if (out > line_start)
                text[out++] = '\n';
            line_start = out;
            quoted = comment = 0;
            continue;
        }
        if (comment)
            continue;
        if (quoted && ch == '\\' && i + 1 < len && text[i + 1] != '\n') {
            text[out++] = ch;
            text[out++] = text[++i];
            continue;
        }
        if (ch == '"')
            quoted = !quoted;
        else if (ch == '#' && !quoted) {
            comment = 1;
            continue;
        }
        text[out++] = ch;
    }
    while (out > line_start && (text[out - 1] == ' ' || text[out - 1] == '\t'))
        out--;
    return out;
}

int kb_sweep_study_hash(const kb_study *study, uint64_t *hash, kb_error *err)
{
    kb_study *s = kb_malloc(sizeof *s);
    KB_CHECK(err, s, KB_EFAIL, "sweep: out of memory");
    *s = *study;
    s->outputs.dir[0] = '\0';
    s->source_path[0] = '\0';
    snprintf(s->name, sizeof s->name, "sweep-member"); /* the index is not configuration */
    char *text = NULL;
    size_t len = 0;
    FILE *f = open_memstream(&text, &len);
    int rc = KB_OK;
    if (!f)
        rc = kb_error_set(err, KB_EFAIL, __FILE__, __LINE__, "sweep: cannot open a memory stream");
    else {
        rc = kb_study_write(s, f, err);
        fclose(f);
    }
    if (rc == KB_OK)
        *hash = kb_hash64(text, strip_comments(text, len), KB_HASH64_SEED);
    free(text); /* open_memstream allocates with malloc */
    kb_free(s);
    return rc;
}

/* ================================================================ implants */

int kb_sweep_same_design(const kb_study *a, const kb_study *b)
{
    const kb_design *da = &a->design, *db = &b->design;
    if (memcmp(da, db, sizeof *da) != 0)
        return 0;
    if (da->femur.file[0] || da->insert.file[0] || da->patella.file[0]) {
        const kb_soft_tissue *ta = &a->soft_tissue, *tb = &b->soft_tissue;
        return ta->patella_height_offset_mm == tb->patella_height_offset_mm &&
               ta->quadriceps_q_angle_deg == tb->quadriceps_q_angle_deg &&
               ta->quadriceps_tendon_thickness_mm == tb->quadriceps_tendon_thickness_mm;
    }
    return 1;
}

int kb_sweep_implant_view(const kb_implant *shared, const kb_study *study, kb_implant *view,
                          kb_error *err)
{
    *view = *shared;
    if (!shared->parametric)
        return KB_OK; /* imported: shared only between equal landmark inputs */
    /* kb_implant_create: landmarks from the parametric femur geometry and the
     * soft-tissue keys; nothing else it builds depends on them */
    kb__femur_geom g;
    KB_CALL(kb__femur_geom_init(&view->design, &g, err));
    return kb__parametric_landmarks(study, &g, &view->patella, &view->landmarks, err);
}
