/* kb_mesh_repair.c - repairs of the defects CAD exporters leave in triangle
 * meshes (near-duplicate vertices, degenerate triangles, zero-volume fins of
 * coincident triangles) and the edge census that tells an open mesh from a
 * closed one (docs/geometry.md, "Replacing a component by a CAD mesh"). */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "kb_geometry_internal.h"
#include "kb_util.h"

static int cmp_u64(const void *a, const void *b)
{
    uint64_t x = *(const uint64_t *)a, y = *(const uint64_t *)b;
    return x < y ? -1 : (x > y ? 1 : 0);
}

/* union-find over vertex ids */
static int32_t root(int32_t *parent, int32_t i)
{
    while (parent[i] != i) {
        parent[i] = parent[parent[i]];
        i = parent[i];
    }
    return i;
}

static const double *g_sort_v; /* qsort has no context; import is not threaded */
static int cmp_x(const void *a, const void *b)
{
    double x = g_sort_v[3 * *(const int32_t *)a], y = g_sort_v[3 * *(const int32_t *)b];
    return x < y ? -1 : (x > y ? 1 : 0);
}

/* Welds vertices closer than tol (a sweep along x over the sorted order,
 * union-find, the lowest id of a cluster keeps its coordinates). */
static int weld_near(kb_mesh *m, double tol, size_t *n_welded)
{
    size_t n = m->n_vertices;
    int32_t *order = kb_malloc(n * sizeof(int32_t) + 1), *parent = kb_malloc(n * sizeof(int32_t) + 1);
    if (!order || !parent) {
        kb_free(order);
        kb_free(parent);
        return KB_EFAIL;
    }
    for (size_t i = 0; i < n; i++)
        order[i] = parent[i] = (int32_t)i;
    g_sort_v = m->vertices;
    qsort(order, n, sizeof *order, cmp_x);
    double tol2 = tol * tol;
    for (size_t i = 0; i < n; i++) {
        const double *p = m->vertices + 3 * order[i];
        for (size_t j = i + 1; j < n; j++) {
            const double *q = m->vertices + 3 * order[j];
            if (q[0] - p[0] > tol)
                break;
            double d[3] = {q[0] - p[0], q[1] - p[1], q[2] - p[2]};
            if (d[0] * d[0] + d[1] * d[1] + d[2] * d[2] <= tol2) {
                int32_t a = root(parent, order[i]), b = root(parent, order[j]);
                if (a != b) {
                    if (a < b)
                        parent[b] = a;
                    else
                        parent[a] = b;
                }
            }
        }
    }
    *n_welded = 0;
    for (size_t i = 0; i < n; i++) {
        int32_t r = root(parent, (int32_t)i);
        *n_welded += r != (int32_t)i;
    }
    for (size_t t = 0; t < 3 * m->n_triangles; t++)
        m->triangles[t] = root(parent, m->triangles[t]);
    kb_free(order);
    kb_free(parent);
    return KB_OK;
}

static double tri_area(const kb_mesh *m, size_t t)
{
    const double *a = m->vertices + 3 * m->triangles[3 * t];
    const double *b = m->vertices + 3 * m->triangles[3 * t + 1];
    const double *c = m->vertices + 3 * m->triangles[3 * t + 2];
    double u[3] = {b[0] - a[0], b[1] - a[1], b[2] - a[2]};
    double w[3] = {c[0] - a[0], c[1] - a[1], c[2] - a[2]};
    double n[3] = {u[1] * w[2] - u[2] * w[1], u[2] * w[0] - u[0] * w[2], u[0] * w[1] - u[1] * w[0]};
    return 0.5 * sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
}

/* Sorted vertex triple of triangle t packed for sorting (ids < 2^21 each is
 * not guaranteed, so the key is three 64-bit words compared in order). */
typedef struct tri_key {
    int32_t v[3];
    int32_t t;
} tri_key;

static int cmp_tri(const void *a, const void *b)
{
    const tri_key *x = a, *y = b;
    for (int k = 0; k < 3; k++)
        if (x->v[k] != y->v[k])
            return x->v[k] < y->v[k] ? -1 : 1;
    return x->t < y->t ? -1 : (x->t > y->t ? 1 : 0);
}

static void sort3(int32_t v[3])
{
    int32_t t;
    if (v[0] > v[1]) t = v[0], v[0] = v[1], v[1] = t;
    if (v[1] > v[2]) t = v[1], v[1] = v[2], v[2] = t;
    if (v[0] > v[1]) t = v[0], v[0] = v[1], v[1] = t;
}

/* 1 when triangles s and t on the same vertices have the same orientation. */
static int same_orientation(const kb_mesh *m, int32_t s, int32_t t)
{
    const int32_t *a = m->triangles + 3 * s, *b = m->triangles + 3 * t;
    for (int k = 0; k < 3; k++)
        if (b[k] == a[0])
            return b[(k + 1) % 3] == a[1];
    return 0;
}

int kb__mesh_repair(kb_mesh *m, double weld_tol_mm, kb__mesh_repair_report *r, kb_error *err)
{
    memset(r, 0, sizeof *r);
    KB_CHECK(err, weld_near(m, weld_tol_mm, &r->welded) == KB_OK, KB_EFAIL, "mesh repair: out of memory");
    size_t nt = m->n_triangles;
    unsigned char *drop = kb_calloc(nt + 1, 1);
    tri_key *keys = kb_malloc(nt * sizeof *keys + 1);
    if (!drop || !keys) {
        kb_free(drop);
        kb_free(keys);
        KB_FAIL(err, KB_EFAIL, "mesh repair: out of memory");
    }
    /* degenerate: a repeated vertex (after welding) or no area */
    double lo[3] = {INFINITY, INFINITY, INFINITY}, hi[3] = {-INFINITY, -INFINITY, -INFINITY};
    for (size_t v = 0; v < m->n_vertices; v++)
        for (int a = 0; a < 3; a++) {
            lo[a] = fmin(lo[a], m->vertices[3 * v + a]);
            hi[a] = fmax(hi[a], m->vertices[3 * v + a]);
        }
    double size = fmax(hi[0] - lo[0], fmax(hi[1] - lo[1], hi[2] - lo[2]));
    double min_area = 1e-14 * size * size; /* float round-off of a collapsed triangle */
    for (size_t t = 0; t < nt; t++) {
        const int32_t *v = m->triangles + 3 * t;
        if (v[0] == v[1] || v[1] == v[2] || v[2] == v[0] || tri_area(m, t) <= min_area) {
            drop[t] = 1;
            r->degenerate++;
        }
    }
    /* coincident triangles (the same three vertices): opposite pairs are
     * zero-volume fins and go both; same-orientation copies keep one */
    size_t nk = 0;
    for (size_t t = 0; t < nt; t++) {
        if (drop[t])
            continue;
        memcpy(keys[nk].v, m->triangles + 3 * t, 3 * sizeof(int32_t));
        sort3(keys[nk].v);
        keys[nk].t = (int32_t)t;
        nk++;
    }
    qsort(keys, nk, sizeof *keys, cmp_tri);
    for (size_t i = 0; i < nk;) {
        size_t j = i + 1;
        while (j < nk && !memcmp(keys[j].v, keys[i].v, sizeof keys[i].v))
            j++;
        if (j - i > 1) {
            /* count the two orientations in the group; pair opposite ones off */
            size_t fwd = 0, rev = 0;
            for (size_t q = i; q < j; q++)
                if (same_orientation(m, keys[i].t, keys[q].t))
                    fwd++;
                else
                    rev++;
            size_t pairs = fwd < rev ? fwd : rev, left_f = fwd - pairs, left_r = rev - pairs;
            r->fin_pairs += pairs;
            size_t keep_f = left_f > 0, keep_r = left_r > 0; /* one survivor of the majority */
            for (size_t q = i; q < j; q++) {
                int f = same_orientation(m, keys[i].t, keys[q].t);
                if (f && keep_f) {
                    keep_f = 0;
                    continue;
                }
                if (!f && keep_r) {
                    keep_r = 0;
                    continue;
                }
                drop[keys[q].t] = 1;
            }
            r->duplicates += (left_f > 0 ? left_f - 1 : 0) + (left_r > 0 ? left_r - 1 : 0);
        }
        i = j;
    }
    kb_free(keys);
    /* compact triangles, then vertices */
    size_t k = 0;
    for (size_t t = 0; t < nt; t++)
        if (!drop[t]) {
            memmove(m->triangles + 3 * k, m->triangles + 3 * t, 3 * sizeof(int32_t));
            k++;
        }
    kb_free(drop);
    m->n_triangles = k;
    int32_t *map = kb_malloc(m->n_vertices * sizeof(int32_t) + 1);
    KB_CHECK(err, map, KB_EFAIL, "mesh repair: out of memory");
    for (size_t v = 0; v < m->n_vertices; v++)
        map[v] = -1;
    for (size_t t = 0; t < 3 * m->n_triangles; t++)
        map[m->triangles[t]] = 0;
    size_t nv = 0;
    for (size_t v = 0; v < m->n_vertices; v++)
        if (map[v] == 0) {
            memmove(m->vertices + 3 * nv, m->vertices + 3 * v, 3 * sizeof(double));
            map[v] = (int32_t)nv++;
        }
    r->removed_vertices = m->n_vertices - nv; /* welded away or left unused */
    for (size_t t = 0; t < 3 * m->n_triangles; t++)
        m->triangles[t] = map[m->triangles[t]];
    m->n_vertices = nv;
    kb_free(map);
    return KB_OK;
}

int kb__mesh_edge_census(const kb_mesh *m, kb__edge_census *c, kb_error *err)
{
    memset(c, 0, sizeof *c);
    size_t ne = 3 * m->n_triangles;
    uint64_t *e = kb_malloc(ne * sizeof *e + 1);
    KB_CHECK(err, e, KB_EFAIL, "mesh edges: out of memory");
    for (size_t t = 0; t < m->n_triangles; t++)
        for (int k = 0; k < 3; k++) {
            uint32_t a = (uint32_t)m->triangles[3 * t + k];
            uint32_t b = (uint32_t)m->triangles[3 * t + (k + 1) % 3];
            e[3 * t + k] = ((uint64_t)a << 32) | b;
        }
    qsort(e, ne, sizeof *e, cmp_u64);
    for (int a = 0; a < 3; a++) {
        c->open_lo[a] = INFINITY;
        c->open_hi[a] = -INFINITY;
    }
    for (size_t i = 0; i < ne; i++) {
        if (i + 1 < ne && e[i] == e[i + 1]) {
            c->misoriented++; /* the same directed edge twice */
            continue;
        }
        if (i > 0 && e[i] == e[i - 1])
            continue;
        uint64_t rev = (e[i] << 32) | (e[i] >> 32);
        uint64_t *hit = bsearch(&rev, e, ne, sizeof *e, cmp_u64);
        if (hit)
            continue;
        /* an open (boundary) edge: where is it */
        const double *p = m->vertices + 3 * (uint32_t)(e[i] >> 32);
        const double *q = m->vertices + 3 * (uint32_t)e[i];
        double mid[3] = {0.5 * (p[0] + q[0]), 0.5 * (p[1] + q[1]), 0.5 * (p[2] + q[2])};
        if (c->open < 3)
            memcpy(c->first_open[c->open], mid, sizeof mid);
        for (int a = 0; a < 3; a++) {
            c->open_lo[a] = fmin(c->open_lo[a], mid[a]);
            c->open_hi[a] = fmax(c->open_hi[a], mid[a]);
        }
        c->open++;
    }
    kb_free(e);
    return KB_OK;
}

/* edge key -> midpoint vertex id, sorted for bsearch */
typedef struct edge_mid {
    uint64_t key;
    int32_t mid;
} edge_mid;

static int cmp_edge_mid(const void *a, const void *b)
{
    uint64_t x = ((const edge_mid *)a)->key, y = ((const edge_mid *)b)->key;
    return x < y ? -1 : (x > y ? 1 : 0);
}

static uint64_t edge_key(int32_t a, int32_t b)
{
    uint32_t lo = (uint32_t)(a < b ? a : b), hi = (uint32_t)(a < b ? b : a);
    return ((uint64_t)lo << 32) | hi;
}

int kb__mesh_subdivide(kb_mesh *m, kb_error *err)
{
    size_t nt = m->n_triangles, ne = 3 * nt;
    edge_mid *e = kb_malloc(ne * sizeof *e + 1);
    KB_CHECK(err, e, KB_EFAIL, "mesh subdivision: out of memory");
    for (size_t t = 0; t < nt; t++)
        for (int k = 0; k < 3; k++)
            e[3 * t + k].key = edge_key(m->triangles[3 * t + k], m->triangles[3 * t + (k + 1) % 3]);
    qsort(e, ne, sizeof *e, cmp_edge_mid);
    size_t nu = 0;
    for (size_t i = 0; i < ne; i++)
        if (nu == 0 || e[i].key != e[nu - 1].key)
            e[nu++] = e[i];
    size_t nv = m->n_vertices + nu;
    double *v = kb_realloc(m->vertices, 3 * nv * sizeof(double));
    int32_t *tri = kb_malloc(12 * nt * sizeof(int32_t) + 1);
    if (!v || !tri) {
        if (v)
            m->vertices = v;
        kb_free(tri);
        kb_free(e);
        KB_FAIL(err, KB_EFAIL, "mesh subdivision: out of memory");
    }
    m->vertices = v;
    for (size_t i = 0; i < nu; i++) {
        uint32_t a = (uint32_t)(e[i].key >> 32), b = (uint32_t)e[i].key;
        size_t id = m->n_vertices + i;
        for (int q = 0; q < 3; q++)
            v[3 * id + q] = 0.5 * (v[3 * a + q] + v[3 * b + q]);
        e[i].mid = (int32_t)id;
    }
    for (size_t t = 0; t < nt; t++) {
        int32_t c[3], mid[3];
        for (int k = 0; k < 3; k++) {
            c[k] = m->triangles[3 * t + k];
            edge_mid q = {edge_key(m->triangles[3 * t + k], m->triangles[3 * t + (k + 1) % 3]), 0};
            mid[k] = ((edge_mid *)bsearch(&q, e, nu, sizeof *e, cmp_edge_mid))->mid;
        }
        /* corners keep the orientation: (c0 m01 m20), (m01 c1 m12), (m20 m12 c2), (m01 m12 m20) */
        int32_t out[12] = {c[0], mid[0], mid[2], mid[0], c[1], mid[1],
                           mid[2], mid[1], c[2], mid[0], mid[1], mid[2]};
        memcpy(tri + 12 * t, out, sizeof out);
    }
    kb_free(m->triangles);
    m->triangles = tri;
    m->n_triangles = 4 * nt;
    m->n_vertices = nv;
    kb_free(e);
    return KB_OK;
}
