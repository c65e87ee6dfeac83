/* kb_geometry_mesh.c - mesh construction helpers, measures and checks. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "kb_geometry_internal.h"
#include "kb_util.h"

int kb__mb_vertex(kb__mesh_builder *b, double x, double y, double z, int32_t *id)
{
    if (b->m.n_vertices == b->cap_v) {
        size_t cap = b->cap_v ? 2 * b->cap_v : 1024;
        double *v = kb_realloc(b->m.vertices, cap * 3 * sizeof *v);
        if (!v)
            return KB_EFAIL;
        b->m.vertices = v;
        b->cap_v = cap;
    }
    double *v = b->m.vertices + 3 * b->m.n_vertices;
    v[0] = x;
    v[1] = y;
    v[2] = z;
    *id = (int32_t)b->m.n_vertices++;
    return KB_OK;
}

int kb__mb_triangle(kb__mesh_builder *b, int32_t a, int32_t c, int32_t d)
{
    if (b->m.n_triangles == b->cap_t) {
        size_t cap = b->cap_t ? 2 * b->cap_t : 2048;
        int32_t *t = kb_realloc(b->m.triangles, cap * 3 * sizeof *t);
        if (!t)
            return KB_EFAIL;
        b->m.triangles = t;
        b->cap_t = cap;
    }
    int32_t *t = b->m.triangles + 3 * b->m.n_triangles++;
    t[0] = a;
    t[1] = c;
    t[2] = d;
    return KB_OK;
}

int kb__mb_zipper(kb__mesh_builder *b, const int32_t *A, const double *ta, size_t na,
                  const int32_t *B, const double *tb, size_t nb, int flip)
{
    size_t ia = 0, ib = 0;
    while (ia + 1 < na || ib + 1 < nb) {
        int32_t t0, t1, t2;
        if (ib + 1 == nb || (ia + 1 < na && ta[ia + 1] <= tb[ib + 1])) {
            t0 = A[ia];
            t1 = A[ia + 1];
            t2 = B[ib];
            ia++;
        } else {
            t0 = A[ia];
            t1 = B[ib + 1];
            t2 = B[ib];
            ib++;
        }
        KB_CALL(flip ? kb__mb_triangle(b, t0, t2, t1) : kb__mb_triangle(b, t0, t1, t2));
    }
    return KB_OK;
}

void kb__mb_finish(kb__mesh_builder *b, kb_mesh *out)
{
    *out = b->m;
    memset(b, 0, sizeof *b);
}

static int grid_triangles(kb__mesh_builder *b, const int32_t *id, int ni, int nj, int reverse)
{
    for (int i = 0; i + 1 < ni; i++)
        for (int j = 0; j + 1 < nj; j++) {
            int32_t a = id[i * nj + j], c = id[i * nj + j + 1];
            int32_t e = id[(i + 1) * nj + j + 1], d = id[(i + 1) * nj + j];
            if (!reverse) {
                KB_CALL(kb__mb_triangle(b, a, c, e));
                KB_CALL(kb__mb_triangle(b, a, e, d));
            } else {
                KB_CALL(kb__mb_triangle(b, a, e, c));
                KB_CALL(kb__mb_triangle(b, a, d, e));
            }
        }
    return KB_OK;
}

static int subset(int n, int step, int *out)
{
    int k = 0;
    for (int i = 0; i < n - 1; i += step)
        out[k++] = i;
    if (k >= 2 && n - 1 - out[k - 1] < step / 2)
        k--; /* avoid a sliver at the end */
    out[k++] = n - 1;
    return k;
}

/* One wall: the top boundary line (n ids) against the bottom line (m ids). */
static int wall(kb__mesh_builder *b, const int32_t *top, const int *top_idx, int n,
                const int32_t *bot, const int *bot_idx, int m, int total, int flip)
{
    int rc = KB_EFAIL;
    double *ta = kb_malloc(sizeof(double) * (size_t)n), *tb = kb_malloc(sizeof(double) * (size_t)m);
    if (ta && tb) {
        for (int k = 0; k < n; k++)
            ta[k] = (double)top_idx[k] / (total - 1);
        for (int k = 0; k < m; k++)
            tb[k] = (double)bot_idx[k] / (total - 1);
        rc = kb__mb_zipper(b, top, ta, (size_t)n, bot, tb, (size_t)m, flip);
    }
    kb_free(ta);
    kb_free(tb);
    return rc;
}

typedef struct slab_ws {
    int32_t *top, *bot, *line_a, *line_b;
    int *is, *js, *all;
} slab_ws;

static void slab_ws_free(slab_ws *w)
{
    kb_free(w->top);
    kb_free(w->bot);
    kb_free(w->line_a);
    kb_free(w->line_b);
    kb_free(w->is);
    kb_free(w->js);
    kb_free(w->all);
}

static int slab_walls(kb__mesh_builder *b, slab_ws *w, int ni, int nj, int mi, int mj)
{
    int mbj = mj;
    /* j = 0 and j = nj-1 walls run along i */
    for (int side = 0; side < 2; side++) {
        int j = side ? nj - 1 : 0, jb = side ? mbj - 1 : 0;
        for (int i = 0; i < ni; i++)
            w->line_a[i] = w->top[i * nj + j];
        for (int k = 0; k < mi; k++)
            w->line_b[k] = w->bot[k * mbj + jb];
        KB_CALL(wall(b, w->line_a, w->all, ni, w->line_b, w->is, mi, ni, side));
    }
    /* i = 0 and i = ni-1 walls run along j */
    for (int side = 0; side < 2; side++) {
        int i = side ? ni - 1 : 0, ib = side ? mi - 1 : 0;
        for (int j = 0; j < nj; j++)
            w->line_a[j] = w->top[i * nj + j];
        for (int k = 0; k < mj; k++)
            w->line_b[k] = w->bot[ib * mbj + k];
        KB_CALL(wall(b, w->line_a, w->all, nj, w->line_b, w->js, mj, nj, !side));
    }
    return KB_OK;
}

int kb__mb_slab(kb__mesh_builder *b, int ni, int nj, kb__slab_fn top, kb__slab_fn bottom,
                const void *ctx, int step_i, int step_j)
{
    slab_ws w = {0};
    int rc = KB_EFAIL, nmax = ni > nj ? ni : nj;
    w.top = kb_malloc(sizeof(int32_t) * (size_t)ni * (size_t)nj);
    w.bot = kb_malloc(sizeof(int32_t) * (size_t)ni * (size_t)nj);
    w.line_a = kb_malloc(sizeof(int32_t) * (size_t)nmax);
    w.line_b = kb_malloc(sizeof(int32_t) * (size_t)nmax);
    w.is = kb_malloc(sizeof(int) * (size_t)ni);
    w.js = kb_malloc(sizeof(int) * (size_t)nj);
    w.all = kb_malloc(sizeof(int) * (size_t)nmax);
    if (!w.top || !w.bot || !w.line_a || !w.line_b || !w.is || !w.js || !w.all)
        goto done;
    for (int k = 0; k < nmax; k++)
        w.all[k] = k;
    int mi = subset(ni, step_i, w.is), mj = subset(nj, step_j, w.js);
    double p[3];
    for (int i = 0; i < ni; i++)
        for (int j = 0; j < nj; j++) {
            top(ctx, i, j, p);
            KB_CALL_GOTO(rc, done, kb__mb_vertex(b, p[0], p[1], p[2], &w.top[i * nj + j]));
        }
    for (int i = 0; i < mi; i++)
        for (int j = 0; j < mj; j++) {
            bottom(ctx, w.is[i], w.js[j], p);
            KB_CALL_GOTO(rc, done, kb__mb_vertex(b, p[0], p[1], p[2], &w.bot[i * mj + j]));
        }
    KB_CALL_GOTO(rc, done, grid_triangles(b, w.top, ni, nj, 0));
    KB_CALL_GOTO(rc, done, grid_triangles(b, w.bot, mi, mj, 1));
    KB_CALL_GOTO(rc, done, slab_walls(b, &w, ni, nj, mi, mj));
    rc = KB_OK;
done:
    slab_ws_free(&w);
    return rc;
}

double kb_mesh_volume(const kb_mesh *m)
{
    double v = 0;
    for (size_t t = 0; t < m->n_triangles; t++) {
        const double *a = m->vertices + 3 * m->triangles[3 * t];
        const double *b = m->vertices + 3 * m->triangles[3 * t + 1];
        const double *c = m->vertices + 3 * m->triangles[3 * t + 2];
        v += a[0] * (b[1] * c[2] - b[2] * c[1]) - a[1] * (b[0] * c[2] - b[2] * c[0]) +
             a[2] * (b[0] * c[1] - b[1] * c[0]);
    }
    return v / 6.0;
}

double kb_mesh_area(const kb_mesh *m)
{
    double s = 0;
    for (size_t t = 0; t < m->n_triangles; t++) {
        const double *a = m->vertices + 3 * m->triangles[3 * t];
        const double *b = m->vertices + 3 * m->triangles[3 * t + 1];
        const double *c = m->vertices + 3 * m->triangles[3 * t + 2];
        double u[3] = {b[0] - a[0], b[1] - a[1], b[2] - a[2]};
        double w[3] = {c[0] - a[0], c[1] - a[1], c[2] - a[2]};
        double n[3] = {u[1] * w[2] - u[2] * w[1], u[2] * w[0] - u[0] * w[2], u[0] * w[1] - u[1] * w[0]};
        s += 0.5 * sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
    }
    return s;
}

static int cmp_u64(const void *a, const void *b)
{
    uint64_t x = *(const uint64_t *)a, y = *(const uint64_t *)b;
    return x < y ? -1 : (x > y ? 1 : 0);
}

int kb_mesh_is_closed_oriented(const kb_mesh *m)
{
    int closed = 0;
    return kb_mesh_check_closed(m, &closed, NULL) == KB_OK && closed;
}

int kb_mesh_check_closed(const kb_mesh *m, int *closed, kb_error *err)
{
    *closed = 0;
    if (!m || m->n_triangles == 0)
        return KB_OK;
    size_t ne = 3 * m->n_triangles;
    uint64_t *e = kb_malloc(ne * sizeof *e);
    KB_CHECK(err, e, KB_EFAIL, "out of memory checking a mesh of %zu triangles (%zu bytes)",
             m->n_triangles, ne * sizeof *e);
    for (size_t t = 0; t < m->n_triangles; t++)
        for (int k = 0; k < 3; k++) {
            uint32_t a = (uint32_t)m->triangles[3 * t + k];
            uint32_t b = (uint32_t)m->triangles[3 * t + (k + 1) % 3];
            e[3 * t + k] = ((uint64_t)a << 32) | b;
        }
    qsort(e, ne, sizeof *e, cmp_u64);
    int ok = 1;
    for (size_t i = 0; i < ne && ok; i++) {
        if (i + 1 < ne && e[i] == e[i + 1])
            ok = 0; /* the same directed edge twice: inconsistent orientation */
        uint64_t rev = (e[i] << 32) | (e[i] >> 32);
        if (ok && !bsearch(&rev, e, ne, sizeof *e, cmp_u64))
            ok = 0; /* no opposite half-edge: open boundary */
        if ((uint32_t)(e[i] >> 32) == (uint32_t)e[i])
            ok = 0;
    }
    kb_free(e);
    *closed = ok;
    return KB_OK;
}

void kb_mesh_free(kb_mesh *m)
{
    if (!m)
        return;
    kb_free(m->vertices);
    kb_free(m->triangles);
    memset(m, 0, sizeof *m);
}

void kb__mesh_orient_outward(kb_mesh *m)
{
    if (kb_mesh_volume(m) >= 0)
        return;
    for (size_t t = 0; t < m->n_triangles; t++) {
        int32_t tmp = m->triangles[3 * t + 1];
        m->triangles[3 * t + 1] = m->triangles[3 * t + 2];
        m->triangles[3 * t + 2] = tmp;
    }
}

void kb__contact_surface_free(kb_contact_surface *s)
{
    if (!s)
        return;
    kb_free(s->centroid);
    kb_free(s->normal);
    kb_free(s->area);
    kb_free(s->thickness);
    kb_free(s->region);
    kb_free(s->mesh_triangle);
    memset(s, 0, sizeof *s);
}

int kb__contact_surface_from(const kb_mesh *m, const unsigned char *is_articular,
                             kb__cs_fn fn, const void *ctx, kb_contact_surface *cs,
                             kb_error *err)
{
    size_t n = 0;
    for (size_t t = 0; t < m->n_triangles; t++)
        n += !is_articular || is_articular[t];
    memset(cs, 0, sizeof *cs);
    cs->centroid = kb_malloc(3 * n * sizeof(double) + 1);
    cs->normal = kb_malloc(3 * n * sizeof(double) + 1);
    cs->area = kb_malloc(n * sizeof(double) + 1);
    cs->thickness = kb_malloc(n * sizeof(double) + 1);
    cs->region = kb_malloc(n * sizeof(int) + 1);
    cs->mesh_triangle = kb_malloc(n * sizeof(int32_t) + 1);
    if (!cs->centroid || !cs->normal || !cs->area || !cs->thickness || !cs->region ||
        !cs->mesh_triangle) {
        kb__contact_surface_free(cs);
        KB_FAIL(err, KB_EFAIL, "contact surface: out of memory (%zu triangles)", n);
    }
    size_t k = 0;
    for (size_t t = 0; t < m->n_triangles; t++) {
        if (is_articular && !is_articular[t])
            continue;
        const double *a = m->vertices + 3 * m->triangles[3 * t];
        const double *b = m->vertices + 3 * m->triangles[3 * t + 1];
        const double *c = m->vertices + 3 * m->triangles[3 * t + 2];
        double u[3] = {b[0] - a[0], b[1] - a[1], b[2] - a[2]};
        double w[3] = {c[0] - a[0], c[1] - a[1], c[2] - a[2]};
        double nn[3] = {u[1] * w[2] - u[2] * w[1], u[2] * w[0] - u[0] * w[2], u[0] * w[1] - u[1] * w[0]};
        double len = sqrt(nn[0] * nn[0] + nn[1] * nn[1] + nn[2] * nn[2]);
        for (int i = 0; i < 3; i++) {
            cs->centroid[3 * k + i] = (a[i] + b[i] + c[i]) / 3.0;
            cs->normal[3 * k + i] = len > 0 ? nn[i] / len : 0;
        }
        cs->area[k] = 0.5 * len;
        fn(ctx, cs->centroid + 3 * k, &cs->thickness[k], &cs->region[k]);
        cs->mesh_triangle[k] = (int32_t)t;
        k++;
    }
    cs->n = n;
    return KB_OK;
}
