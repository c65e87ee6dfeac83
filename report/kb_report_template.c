/* kb_report_template.c - the template engine: named placeholders {{name}},
 * repeated sections {{#name}}...{{/name}}, inverted sections {{^name}},
 * comments {{! ...}}, HTML escaping of every value. The template is parsed
 * into a tree first (so a syntax error is reported before anything is
 * written), then rendered against a context tree. */
#include <stdarg.h>
#include <stdio.h>
#include <string.h>

#include "kb_report_internal.h"
#include "kb_util.h"

/* ------------------------------------------------------------ context */

typedef struct tpl_entry {
    char *name;
    char *value;        /* a value entry */
    int is_section;
    kb__tpl **items;    /* a section entry */
    int n_items, cap_items;
} tpl_entry;

struct kb__tpl {
    kb__tpl *parent;
    kb__tpl *root;
    tpl_entry *entries;
    int n_entries, cap_entries;
    int oom;            /* root only: an allocation failed somewhere */
};

static char *dup_string(const char *s)
{
    size_t n = strlen(s);
    char *p = kb_malloc(n + 1);
    if (p)
        memcpy(p, s, n + 1);
    return p;
}

static kb__tpl *node_new(kb__tpl *parent)
{
    kb__tpl *c = kb_calloc(1, sizeof *c);
    if (!c)
        return NULL;
    c->parent = parent;
    c->root = parent ? parent->root : c;
    return c;
}

int kb__tpl_create(kb__tpl **out, kb_error *err)
{
    *out = node_new(NULL);
    KB_CHECK(err, *out != NULL, KB_EFAIL, "template: out of memory");
    return KB_OK;
}

static void node_free(kb__tpl *c)
{
    if (!c)
        return;
    for (int i = 0; i < c->n_entries; i++) {
        tpl_entry *e = &c->entries[i];
        kb_free(e->name);
        kb_free(e->value);
        for (int k = 0; k < e->n_items; k++)
            node_free(e->items[k]);
        kb_free(e->items);
    }
    kb_free(c->entries);
    kb_free(c);
}

void kb__tpl_destroy(kb__tpl **c)
{
    if (!c)
        return;
    node_free(*c);
    *c = NULL;
}

static tpl_entry *find_local(const kb__tpl *c, const char *name, size_t len)
{
    for (int i = 0; i < c->n_entries; i++)
        if (strlen(c->entries[i].name) == len && !strncmp(c->entries[i].name, name, len))
            return &c->entries[i];
    return NULL;
}

static tpl_entry *get_entry(kb__tpl *c, const char *name)
{
    tpl_entry *e = find_local(c, name, strlen(name));
    if (e)
        return e;
    if (c->n_entries == c->cap_entries) {
        int cap = c->cap_entries ? 2 * c->cap_entries : 16;
        tpl_entry *p = kb_realloc(c->entries, (size_t)cap * sizeof *p);
        if (!p) {
            c->root->oom = 1;
            return NULL;
        }
        c->entries = p;
        c->cap_entries = cap;
    }
    e = &c->entries[c->n_entries];
    memset(e, 0, sizeof *e);
    e->name = dup_string(name);
    if (!e->name) {
        c->root->oom = 1;
        return NULL;
    }
    c->n_entries++;
    return e;
}

void kb__tpl_set(kb__tpl *c, const char *name, const char *value)
{
    tpl_entry *e = get_entry(c, name);
    if (!e)
        return;
    char *v = dup_string(value ? value : "");
    if (!v) {
        c->root->oom = 1;
        return;
    }
    kb_free(e->value);
    e->value = v;
    e->is_section = 0;
}

void kb__tpl_setf(kb__tpl *c, const char *name, const char *fmt, ...)
{
    char buf[2048];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    kb__tpl_set(c, name, buf);
}

void kb__tpl_section(kb__tpl *c, const char *name)
{
    tpl_entry *e = get_entry(c, name);
    if (e && !e->value)
        e->is_section = 1;
}

kb__tpl *kb__tpl_add(kb__tpl *c, const char *name)
{
    tpl_entry *e = get_entry(c, name);
    if (!e)
        return NULL;
    e->is_section = 1;
    if (e->n_items == e->cap_items) {
        int cap = e->cap_items ? 2 * e->cap_items : 4;
        kb__tpl **p = kb_realloc(e->items, (size_t)cap * sizeof *p);
        if (!p) {
            c->root->oom = 1;
            return NULL;
        }
        e->items = p;
        e->cap_items = cap;
    }
    kb__tpl *item = node_new(c);
    if (!item) {
        c->root->oom = 1;
        return NULL;
    }
    e->items[e->n_items++] = item;
    return item;
}

void kb__tpl_flag(kb__tpl *c, const char *name, int on)
{
    kb__tpl_section(c, name);
    if (on)
        kb__tpl_add(c, name);
}

/* ------------------------------------------------------------ parse */

enum { NODE_TEXT, NODE_VAR, NODE_SECTION, NODE_INVERTED };

typedef struct tnode {
    int kind;
    const char *s;      /* text or name */
    size_t len;
    int line;
    struct tnode *child, *next;
} tnode;

typedef struct parser {
    const char *text, *end, *name;
    int line;
    kb_error *err;
} parser;

static tnode *tnode_new(int kind, const char *s, size_t len, int line)
{
    tnode *n = kb_calloc(1, sizeof *n);
    if (n) {
        n->kind = kind;
        n->s = s;
        n->len = len;
        n->line = line;
    }
    return n;
}

static void tnode_free(tnode *n)
{
    while (n) {
        tnode *next = n->next;
        tnode_free(n->child);
        kb_free(n);
        n = next;
    }
}

static int count_lines(const char *a, const char *b)
{
    int n = 0;
    for (; a < b; a++)
        n += *a == '\n';
    return n;
}

static int is_name_char(char ch)
{
    return (ch >= 'a' && ch <= 'z') || (ch >= 'A' && ch <= 'Z') || (ch >= '0' && ch <= '9') ||
           ch == '_' || ch == '-' || ch == '.';
}

/* Parses nodes until the closing tag of `open` (NULL at top level). *p
 * advances past what was consumed. */
static int parse_list(parser *ps, const char **p, const tnode *open, tnode **out)
{
    tnode *head = NULL, **tail = &head;
    int rc = KB_OK;
    const char *s = *p;
    for (;;) {
        const char *tag = strstr(s, "{{");
        if (!tag || tag >= ps->end)
            tag = ps->end;
        if (tag > s) {
            tnode *t = tnode_new(NODE_TEXT, s, (size_t)(tag - s), ps->line);
            if (!t) {
                rc = kb_error_set(ps->err, KB_EFAIL, __FILE__, __LINE__, "template: out of memory");
                goto fail;
            }
            *tail = t;
            tail = &t->next;
            ps->line += count_lines(s, tag);
        }
        if (tag == ps->end) {
            if (open) {
                rc = kb_error_set(ps->err, KB_EINPUT, __FILE__, __LINE__,
                                  "%s:%d: section '{{%c%.*s}}' is never closed (expected '{{/%.*s}}')",
                                  ps->name, open->line, open->kind == NODE_SECTION ? '#' : '^',
                                  (int)open->len, open->s, (int)open->len, open->s);
                goto fail;
            }
            *p = tag;
            *out = head;
            return KB_OK;
        }
        const char *close = strstr(tag + 2, "}}");
        if (!close || close > ps->end) {
            rc = kb_error_set(ps->err, KB_EINPUT, __FILE__, __LINE__,
                              "%s:%d: '{{' without a closing '}}'", ps->name, ps->line);
            goto fail;
        }
        const char *body = tag + 2;
        int tag_line = ps->line;
        ps->line += count_lines(tag, close);
        s = close + 2;
        char sigil = *body;
        if (sigil == '!')
            continue; /* comment */
        if (sigil == '#' || sigil == '^' || sigil == '/')
            body++;
        while (body < close && *body == ' ')
            body++;
        const char *name_end = body;
        while (name_end < close && is_name_char(*name_end))
            name_end++;
        const char *trail = name_end;
        while (trail < close && *trail == ' ')
            trail++;
        if (name_end == body || trail != close) {
            rc = kb_error_set(ps->err, KB_EINPUT, __FILE__, __LINE__,
                              "%s:%d: bad tag '{{%.*s}}': expected {{name}}, {{#name}}, {{^name}}, "
                              "{{/name}} or {{! comment}} with a name of letters, digits, _ - .",
                              ps->name, tag_line, (int)(close - tag - 2), tag + 2);
            goto fail;
        }
        size_t len = (size_t)(name_end - body);
        if (sigil == '/') {
            if (!open || open->len != len || strncmp(open->s, body, len)) {
                if (open)
                    rc = kb_error_set(ps->err, KB_EINPUT, __FILE__, __LINE__,
                                      "%s:%d: '{{/%.*s}}' closes section '%.*s' opened on line %d",
                                      ps->name, tag_line, (int)len, body, (int)open->len, open->s,
                                      open->line);
                else
                    rc = kb_error_set(ps->err, KB_EINPUT, __FILE__, __LINE__,
                                      "%s:%d: '{{/%.*s}}' without an open section", ps->name,
                                      tag_line, (int)len, body);
                goto fail;
            }
            *p = s;
            *out = head;
            return KB_OK;
        }
        int kind = sigil == '#' ? NODE_SECTION : sigil == '^' ? NODE_INVERTED : NODE_VAR;
        tnode *n = tnode_new(kind, body, len, tag_line);
        if (!n) {
            rc = kb_error_set(ps->err, KB_EFAIL, __FILE__, __LINE__, "template: out of memory");
            goto fail;
        }
        *tail = n;
        tail = &n->next;
        if (kind != NODE_VAR) {
            rc = parse_list(ps, &s, n, &n->child);
            if (rc)
                goto fail;
        }
    }
fail:
    tnode_free(head);
    *out = NULL;
    return rc;
}

/* ------------------------------------------------------------ render */

static const tpl_entry *lookup(const kb__tpl *c, const char *name, size_t len)
{
    for (; c; c = c->parent) {
        const tpl_entry *e = find_local(c, name, len);
        if (e)
            return e;
    }
    return NULL;
}

static int render_list(const tnode *n, const kb__tpl *c, const char *tpl_name, kb__buf *out,
                       kb_error *err)
{
    for (; n; n = n->next) {
        if (n->kind == NODE_TEXT) {
            kb__buf_append(out, n->s, n->len);
            continue;
        }
        const tpl_entry *e = lookup(c, n->s, n->len);
        KB_CHECK(err, e != NULL, KB_EINPUT, "%s:%d: unknown name '%.*s' (the report does not define it)",
                 tpl_name, n->line, (int)n->len, n->s);
        if (n->kind == NODE_VAR) {
            KB_CHECK(err, !e->is_section, KB_EINPUT,
                     "%s:%d: '%.*s' is a section: write {{#%.*s}}...{{/%.*s}}", tpl_name, n->line,
                     (int)n->len, n->s, (int)n->len, n->s, (int)n->len, n->s);
            kb__html_escape(out, e->value ? e->value : "");
        } else if (n->kind == NODE_SECTION) {
            KB_CHECK(err, e->is_section, KB_EINPUT, "%s:%d: '%.*s' is a value, not a section",
                     tpl_name, n->line, (int)n->len, n->s);
            for (int k = 0; k < e->n_items; k++)
                KB_CALL(render_list(n->child, e->items[k], tpl_name, out, err));
        } else {
            KB_CHECK(err, e->is_section, KB_EINPUT, "%s:%d: '%.*s' is a value, not a section",
                     tpl_name, n->line, (int)n->len, n->s);
            if (e->n_items == 0)
                KB_CALL(render_list(n->child, c, tpl_name, out, err));
        }
    }
    return KB_OK;
}

int kb__tpl_render(const char *text, size_t len, const char *tpl_name, const kb__tpl *c,
                   kb__buf *out, kb_error *err)
{
    KB_CHECK(err, !c->root->oom, KB_EFAIL, "template: out of memory while filling the context");
    parser ps = {text, text + len, tpl_name ? tpl_name : "template", 1, err};
    const char *p = text;
    tnode *tree = NULL;
    KB_CALL(parse_list(&ps, &p, NULL, &tree));
    int rc = render_list(tree, c, ps.name, out, err);
    tnode_free(tree);
    KB_CALL(rc);
    KB_CHECK(err, !out->failed, KB_EFAIL, "template: out of memory while rendering %s", ps.name);
    return KB_OK;
}
