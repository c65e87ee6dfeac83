/* kb_mesh_distance.c - signed distance to a closed triangle mesh (used for an
 * imported femoral component): a bounding-volume hierarchy for the nearest
 * triangle and angle-weighted pseudonormals (Baerentzen & Aanaes 2005) for
 * the sign, which is exact for closed, consistently oriented meshes. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "kb_geometry_internal.h"
#include "kb_util.h"

#define LEAF_SIZE 4

typedef struct bvh_node {
    float lo[3], hi[3];
    int32_t left, right; /* children, or -1 and the leaf's first/count in start/count */
    int32_t start, count;
} bvh_node;

struct kb__mesh_sdf {
    const kb_mesh *m;
    double *face_n;   /* n_t x 3 unit face normals */
    double *vert_n;   /* n_v x 3 angle-weighted vertex normals */
    double *edge_n;   /* n_t x 3 x 3: normal of edge k (v_k, v_k+1) = sum of both faces */
    double *corner_n; /* n_t x 3 x 3: the smooth surface's normal at corner k (see corner_normals) */
    unsigned char *smooth_v; /* n_v: 1 when no two triangles at the vertex are 30 deg apart */
    int32_t *order;   /* triangle ids in leaf order */
    bvh_node *nodes;
    size_t n_nodes;
};

static void sub(const double *a, const double *b, double *o) { o[0] = a[0] - b[0]; o[1] = a[1] - b[1]; o[2] = a[2] - b[2]; }
static double dot(const double *a, const double *b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
static void cross(const double *a, const double *b, double *o)
{
    o[0] = a[1] * b[2] - a[2] * b[1];
    o[1] = a[2] * b[0] - a[0] * b[2];
    o[2] = a[0] * b[1] - a[1] * b[0];
}
static void normalize(double *v)
{
    double l = sqrt(dot(v, v));
    if (l > 0)
        v[0] /= l, v[1] /= l, v[2] /= l;
}

static const double *V(const kb_mesh *m, int32_t t, int k) { return m->vertices + 3 * m->triangles[3 * t + k]; }

static int cmp_u64(const void *a, const void *b)
{
    uint64_t x = *(const uint64_t *)a, y = *(const uint64_t *)b;
    return x < y ? -1 : (x > y ? 1 : 0);
}

static int pseudonormals(kb__mesh_sdf *s)
{
    const kb_mesh *m = s->m;
    size_t nt = m->n_triangles;
    for (size_t t = 0; t < nt; t++) {
        double e1[3], e2[3], *n = s->face_n + 3 * t;
        sub(V(m, (int32_t)t, 1), V(m, (int32_t)t, 0), e1);
        sub(V(m, (int32_t)t, 2), V(m, (int32_t)t, 0), e2);
        cross(e1, e2, n);
        normalize(n);
        for (int k = 0; k < 3; k++) {
            double a[3], b[3];
            sub(V(m, (int32_t)t, (k + 1) % 3), V(m, (int32_t)t, k), a);
            sub(V(m, (int32_t)t, (k + 2) % 3), V(m, (int32_t)t, k), b);
            normalize(a);
            normalize(b);
            double ang = acos(fmax(-1.0, fmin(1.0, dot(a, b))));
            double *vn = s->vert_n + 3 * m->triangles[3 * t + k];
            for (int q = 0; q < 3; q++)
                vn[q] += ang * n[q];
        }
    }
    /* edge normals: pair each half-edge with its twin (sorted keys) */
    uint64_t *key = kb_malloc(3 * nt * sizeof(uint64_t) + 1);
    if (!key)
        return KB_EFAIL;
    for (size_t t = 0; t < nt; t++)
        for (int k = 0; k < 3; k++) {
            uint32_t a = (uint32_t)m->triangles[3 * t + k], b = (uint32_t)m->triangles[3 * t + (k + 1) % 3];
            key[3 * t + k] = ((uint64_t)(a < b ? a : b) << 32) | (a < b ? b : a);
        }
    /* index array sorted by key */
    uint64_t *pairs = kb_malloc(3 * nt * sizeof(uint64_t) * 2 + 1);
    if (!pairs) {
        kb_free(key);
        return KB_EFAIL;
    }
    for (size_t h = 0; h < 3 * nt; h++) {
        pairs[2 * h] = key[h];
        pairs[2 * h + 1] = h;
    }
    qsort(pairs, 3 * nt, 2 * sizeof(uint64_t), cmp_u64);
    for (size_t h = 0; h < 3 * nt; h++) {
        size_t self = pairs[2 * h + 1];
        double *en = s->edge_n + 3 * self;
        const double *fn = s->face_n + 3 * (self / 3);
        for (int q = 0; q < 3; q++)
            en[q] = fn[q];
        size_t other = SIZE_MAX;
        if (h > 0 && pairs[2 * (h - 1)] == pairs[2 * h])
            other = pairs[2 * (h - 1) + 1];
        else if (h + 1 < 3 * nt && pairs[2 * (h + 1)] == pairs[2 * h])
            other = pairs[2 * (h + 1) + 1];
        if (other != SIZE_MAX)
            for (int q = 0; q < 3; q++)
                en[q] += s->face_n[3 * (other / 3) + q];
    }
    kb_free(pairs);
    kb_free(key);
    return KB_OK;
}

/* Angle of triangle t at its corner k (radians). */
static double corner_angle(const kb_mesh *m, int32_t t, int k)
{
    double a[3], b[3];
    sub(V(m, t, (k + 1) % 3), V(m, t, k), a);
    sub(V(m, t, (k + 2) % 3), V(m, t, k), b);
    normalize(a);
    normalize(b);
    return acos(fmax(-1.0, fmin(1.0, dot(a, b))));
}

/* The normals of the smooth surface at the triangles' corners. A vertex
 * whose triangles are all within 30 deg of each other is smooth: every
 * corner there takes its angle-weighted vertex normal. At any other vertex
 * (a crease: a sharp CAD edge or corner) a corner takes the angle-weighted
 * normal of the vertex's triangles within 30 deg of its own triangle (its
 * side of the crease), so the surface on each side is not bent towards the
 * other; the smooth distance is blended out towards such vertices
 * (kb__mesh_sdf_eval_smooth). Triangles without a normal (no area) are
 * left out of both tests. */
static int corner_normals(kb__mesh_sdf *s)
{
    const kb_mesh *m = s->m;
    size_t nt = m->n_triangles, nv = m->n_vertices;
    const double crease_cos = 0.86602540378443865; /* cos 30 deg */
    int32_t *start = kb_calloc(nv + 1, sizeof(int32_t)), *fill = kb_malloc(nv * sizeof(int32_t) + 1);
    int32_t *adj = kb_malloc(3 * nt * sizeof(int32_t) + 1);
    if (!start || !fill || !adj) {
        kb_free(start);
        kb_free(fill);
        kb_free(adj);
        return KB_EFAIL;
    }
    for (size_t h = 0; h < 3 * nt; h++)
        start[m->triangles[h] + 1]++;
    for (size_t v = 0; v < nv; v++) {
        start[v + 1] += start[v];
        fill[v] = start[v];
    }
    for (size_t h = 0; h < 3 * nt; h++)
        adj[fill[m->triangles[h]]++] = (int32_t)(h / 3);
    for (size_t v = 0; v < nv; v++) {
        const int32_t *f = adj + start[v];
        int32_t deg = start[v + 1] - start[v];
        int smooth = 1;
        for (int32_t i = 0; i < deg && smooth; i++)
            for (int32_t j = i + 1; j < deg && smooth; j++) {
                const double *na = s->face_n + 3 * f[i], *nb = s->face_n + 3 * f[j];
                if (dot(na, na) > 0 && dot(nb, nb) > 0 && dot(na, nb) < crease_cos)
                    smooth = 0;
            }
        s->smooth_v[v] = (unsigned char)smooth;
        for (int32_t i = 0; i < deg; i++) {
            int32_t t = f[i];
            const double *nt_ = s->face_n + 3 * t;
            double n[3] = {0, 0, 0};
            if (smooth) {
                memcpy(n, s->vert_n + 3 * v, sizeof n);
            } else {
                for (int32_t j = 0; j < deg; j++) {
                    const double *nf = s->face_n + 3 * f[j];
                    if (f[j] != t && !(dot(nf, nt_) >= crease_cos))
                        continue;
                    for (int k = 0; k < 3; k++)
                        if (m->triangles[3 * f[j] + k] == (int32_t)v)
                            for (int q = 0; q < 3; q++)
                                n[q] += corner_angle(m, f[j], k) * nf[q];
                }
            }
            for (int k = 0; k < 3; k++)
                if (m->triangles[3 * t + k] == (int32_t)v)
                    memcpy(s->corner_n + 9 * t + 3 * k, n, sizeof n);
        }
    }
    kb_free(start);
    kb_free(fill);
    kb_free(adj);
    return KB_OK;
}

static const kb_mesh *g_sort_mesh;
static int g_sort_axis;
static int cmp_centroid(const void *a, const void *b)
{
    int32_t ta = *(const int32_t *)a, tb = *(const int32_t *)b;
    const kb_mesh *m = g_sort_mesh;
    double ca = V(m, ta, 0)[g_sort_axis] + V(m, ta, 1)[g_sort_axis] + V(m, ta, 2)[g_sort_axis];
    double cb = V(m, tb, 0)[g_sort_axis] + V(m, tb, 1)[g_sort_axis] + V(m, tb, 2)[g_sort_axis];
    return ca < cb ? -1 : (ca > cb ? 1 : 0);
}

static int32_t build_node(kb__mesh_sdf *s, int32_t start, int32_t count)
{
    int32_t id = (int32_t)s->n_nodes++;
    bvh_node *nd = &s->nodes[id];
    for (int a = 0; a < 3; a++) {
        nd->lo[a] = INFINITY;
        nd->hi[a] = -INFINITY;
    }
    for (int32_t i = start; i < start + count; i++)
        for (int k = 0; k < 3; k++)
            for (int a = 0; a < 3; a++) {
                float c = (float)V(s->m, s->order[i], k)[a];
                nd->lo[a] = fminf(nd->lo[a], nextafterf(c, -INFINITY));
                nd->hi[a] = fmaxf(nd->hi[a], nextafterf(c, INFINITY));
            }
    nd->start = start;
    nd->count = count;
    nd->left = nd->right = -1;
    if (count <= LEAF_SIZE)
        return id;
    int axis = 0;
    for (int a = 1; a < 3; a++)
        if (nd->hi[a] - nd->lo[a] > nd->hi[axis] - nd->lo[axis])
            axis = a;
    g_sort_mesh = s->m; /* qsort has no context; mesh import/build is not threaded */
    g_sort_axis = axis;
    qsort(s->order + start, (size_t)count, sizeof(int32_t), cmp_centroid);
    int32_t half = count / 2;
    int32_t l = build_node(s, start, half);
    int32_t r = build_node(s, start + half, count - half);
    s->nodes[id].left = l;
    s->nodes[id].right = r;
    return id;
}

int kb__mesh_sdf_create(const kb_mesh *m, kb__mesh_sdf **out, kb_error *err)
{
    kb__mesh_sdf *s = kb_calloc(1, sizeof *s);
    KB_CHECK(err, s, KB_EFAIL, "mesh distance: out of memory");
    s->m = m;
    size_t nt = m->n_triangles;
    s->face_n = kb_calloc(3 * nt, sizeof(double));
    s->vert_n = kb_calloc(3 * m->n_vertices, sizeof(double));
    s->edge_n = kb_calloc(9 * nt, sizeof(double));
    s->corner_n = kb_calloc(9 * nt, sizeof(double));
    s->smooth_v = kb_calloc(m->n_vertices + 1, 1);
    s->order = kb_malloc(nt * sizeof(int32_t));
    s->nodes = kb_malloc(2 * nt * sizeof(bvh_node) + sizeof(bvh_node));
    if (!s->face_n || !s->vert_n || !s->edge_n || !s->corner_n || !s->smooth_v || !s->order || !s->nodes ||
        pseudonormals(s) != KB_OK || corner_normals(s) != KB_OK) {
        kb__mesh_sdf_destroy(&s);
        KB_FAIL(err, KB_EFAIL, "mesh distance: out of memory (%zu triangles)", nt);
    }
    for (size_t t = 0; t < nt; t++)
        s->order[t] = (int32_t)t;
    build_node(s, 0, (int32_t)nt);
    *out = s;
    return KB_OK;
}

void kb__mesh_sdf_destroy(kb__mesh_sdf **ps)
{
    if (!ps || !*ps)
        return;
    kb__mesh_sdf *s = *ps;
    kb_free(s->face_n);
    kb_free(s->vert_n);
    kb_free(s->edge_n);
    kb_free(s->corner_n);
    kb_free(s->smooth_v);
    kb_free(s->order);
    kb_free(s->nodes);
    kb_free(s);
    *ps = NULL;
}

/* Closest point on triangle abc to p (Ericson, Real-Time Collision Detection
 * 5.1.5); *feat = 0..2 vertex, 3..5 edge (a-b, b-c, c-a), 6 face. */
static void closest_on_triangle(const double *p, const double *a, const double *b, const double *c,
                                double *q, int *feat)
{
    double ab[3], ac[3], ap[3], bp[3], cp[3];
    sub(b, a, ab);
    sub(c, a, ac);
    sub(p, a, ap);
    double d1 = dot(ab, ap), d2 = dot(ac, ap);
    if (d1 <= 0 && d2 <= 0) { memcpy(q, a, 3 * sizeof(double)); *feat = 0; return; }
    sub(p, b, bp);
    double d3 = dot(ab, bp), d4 = dot(ac, bp);
    if (d3 >= 0 && d4 <= d3) { memcpy(q, b, 3 * sizeof(double)); *feat = 1; return; }
    double vc = d1 * d4 - d3 * d2;
    if (vc <= 0 && d1 >= 0 && d3 <= 0) {
        double v = d1 / (d1 - d3);
        for (int i = 0; i < 3; i++) q[i] = a[i] + v * ab[i];
        *feat = 3;
        return;
    }
    sub(p, c, cp);
    double d5 = dot(ab, cp), d6 = dot(ac, cp);
    if (d6 >= 0 && d5 <= d6) { memcpy(q, c, 3 * sizeof(double)); *feat = 2; return; }
    double vb = d5 * d2 - d1 * d6;
    if (vb <= 0 && d2 >= 0 && d6 <= 0) {
        double w = d2 / (d2 - d6);
        for (int i = 0; i < 3; i++) q[i] = a[i] + w * ac[i];
        *feat = 5;
        return;
    }
    double va = d3 * d6 - d5 * d4;
    if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0) {
        double w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
        for (int i = 0; i < 3; i++) q[i] = b[i] + w * (c[i] - b[i]);
        *feat = 4;
        return;
    }
    double den = 1.0 / (va + vb + vc), v = vb * den, w = vc * den;
    for (int i = 0; i < 3; i++) q[i] = a[i] + ab[i] * v + ac[i] * w;
    *feat = 6;
}

static double box_dist2(const bvh_node *n, const double *p)
{
    double d = 0;
    for (int a = 0; a < 3; a++) {
        double e = p[a] < n->lo[a] ? n->lo[a] - p[a] : (p[a] > n->hi[a] ? p[a] - n->hi[a] : 0);
        d += e * e;
    }
    return d;
}

/* The nearest triangle of this thread's previous query: the field is built
 * node after neighbouring node, so its distance is a tight first bound that
 * prunes most of the tree at once (only a bound: the result is exact). */
static _Thread_local const kb__mesh_sdf *g_hint_sdf;
static _Thread_local int32_t g_hint = -1;

/* The nearest point bq of the mesh to p: its triangle (-1 for an empty
 * mesh), the feature (as closest_on_triangle) and the squared distance. */
static int32_t nearest(const kb__mesh_sdf *s, const double p[3], double bq[3], int *feat, double *dist2)
{
    const kb_mesh *m = s->m;
    double best = INFINITY;
    int32_t bt = -1;
    int bf = 6;
    if (g_hint_sdf == s && g_hint >= 0 && (size_t)g_hint < m->n_triangles) {
        double d[3];
        closest_on_triangle(p, V(m, g_hint, 0), V(m, g_hint, 1), V(m, g_hint, 2), bq, &bf);
        sub(p, bq, d);
        best = dot(d, d);
        bt = g_hint;
    }
    int32_t stack[128];
    int sp = 0;
    stack[sp++] = 0;
    while (sp) {
        const bvh_node *n = &s->nodes[stack[--sp]];
        if (box_dist2(n, p) >= best)
            continue;
        if (n->left < 0) {
            for (int32_t i = n->start; i < n->start + n->count; i++) {
                int32_t t = s->order[i];
                double q[3], d[3];
                int f;
                closest_on_triangle(p, V(m, t, 0), V(m, t, 1), V(m, t, 2), q, &f);
                sub(p, q, d);
                double d2 = dot(d, d);
                if (d2 < best) {
                    best = d2;
                    bt = t;
                    bf = f;
                    memcpy(bq, q, 3 * sizeof(double));
                }
            }
            continue;
        }
        const bvh_node *l = &s->nodes[n->left], *r = &s->nodes[n->right];
        double dl = box_dist2(l, p), dr = box_dist2(r, p);
        /* push the farther child first so the nearer is searched first */
        if (dl < dr) {
            if (dr < best) stack[sp++] = n->right;
            if (dl < best) stack[sp++] = n->left;
        } else {
            if (dl < best) stack[sp++] = n->left;
            if (dr < best) stack[sp++] = n->right;
        }
    }
    if (bt >= 0) {
        g_hint_sdf = s;
        g_hint = bt;
    }
    *feat = bf;
    *dist2 = best;
    return bt;
}

/* Sign of p's distance from the nearest point bq on feature bf of triangle
 * bt: the side of that feature's angle-weighted pseudonormal. */
static double side(const kb__mesh_sdf *s, int32_t bt, int bf, const double p[3], const double bq[3])
{
    const double *pn;
    if (bf < 3)
        pn = s->vert_n + 3 * s->m->triangles[3 * bt + bf];
    else if (bf < 6)
        pn = s->edge_n + 9 * bt + 3 * (bf - 3);
    else
        pn = s->face_n + 3 * bt;
    double d[3];
    sub(p, bq, d);
    return dot(d, pn) >= 0 ? 1.0 : -1.0;
}

/* The exact signed distance of p to the mesh: its nearest triangle (-1 for
 * an empty mesh; then *dist = INFINITY and ge = 0), the feature and point
 * bq there, and the unit gradient ge (the face normal on the surface). */
static int32_t exact_distance(const kb__mesh_sdf *s, const double p[3], double bq[3], int *bf,
                              double *dist, double ge[3])
{
    double best;
    int32_t bt = nearest(s, p, bq, bf, &best);
    if (bt < 0) {
        ge[0] = ge[1] = ge[2] = 0;
        *dist = INFINITY;
        return bt;
    }
    double d[3];
    sub(p, bq, d);
    double len = sqrt(best), sign = side(s, bt, *bf, p, bq);
    if (len > 1e-12)
        for (int a = 0; a < 3; a++)
            ge[a] = sign * d[a] / len;
    else
        memcpy(ge, s->face_n + 3 * bt, 3 * sizeof(double));
    *dist = sign * len;
    return bt;
}

double kb__mesh_sdf_eval(const void *sdf, const double p[3], double grad[3])
{
    double bq[3] = {0, 0, 0}, ge[3], dist;
    int bf;
    exact_distance(sdf, p, bq, &bf, &dist, ge);
    if (grad)
        memcpy(grad, ge, sizeof ge);
    return dist;
}

/* Barycentric coordinates of q (a point of triangle abc's plane), clamped
 * to the triangle. A triangle without area (collinear or repeated vertices:
 * repair drops them on import, a caller's mesh may still hold one) gives
 * the coordinates along its longest edge, so that q on that edge gets the
 * same coordinates as from the proper triangle beside it. */
static void barycentric(const double *q, const double *a, const double *b, const double *c, double u[3])
{
    double v0[3], v1[3], v2[3];
    sub(b, a, v0);
    sub(c, a, v1);
    sub(q, a, v2);
    double d00 = dot(v0, v0), d01 = dot(v0, v1), d11 = dot(v1, v1), d20 = dot(v2, v0), d21 = dot(v2, v1);
    double den = d00 * d11 - d01 * d01;
    if (!(den > 1e-12 * d00 * d11)) {
        const double *x[3] = {a, b, c};
        int i = 0;
        double e[3], longest = -1;
        for (int k = 0; k < 3; k++) {
            sub(x[(k + 1) % 3], x[k], e);
            if (dot(e, e) > longest)
                longest = dot(e, e), i = k;
        }
        int j = (i + 1) % 3;
        sub(x[j], x[i], e);
        sub(q, x[i], v2);
        double t = longest > 0 ? fmin(1.0, fmax(0.0, dot(v2, e) / longest)) : 0.0;
        u[i] = 1.0 - t;
        u[j] = t;
        u[3 - i - j] = 0.0;
        return;
    }
    u[1] = (d11 * d20 - d01 * d21) / den;
    u[2] = (d00 * d21 - d01 * d20) / den;
    for (int k = 1; k < 3; k++)
        u[k] = fmin(1.0, fmax(0.0, u[k]));
    if (u[1] + u[2] > 1.0) {
        double t = u[1] + u[2];
        u[1] /= t;
        u[2] /= t;
    }
    u[0] = 1.0 - u[1] - u[2];
}

double kb__mesh_sdf_eval_smooth(const void *sdf, const double p[3], double grad[3])
{
    const kb__mesh_sdf *s = sdf;
    const kb_mesh *m = s->m;
    double bq[3] = {0, 0, 0}, ge[3], ex;
    int bf;
    int32_t bt = exact_distance(s, p, bq, &bf, &ex, ge);
    if (bt < 0) {
        if (grad)
            grad[0] = grad[1] = grad[2] = 0;
        return INFINITY;
    }
    /* Phong surface over the nearest triangle: the interpolated unit corner
     * normal ns at the nearest point (the vertex normals, or at a crease
     * vertex the normal of this triangle's side: corner_normals) and the
     * point P moved towards the corners' tangent planes (Phong
     * tessellation, Boubekeur & Alexa 2008, with shape factor 1/2:
     * P = bq - 1/2 sum u_k ((bq - v_k) . n_k) n_k).
     * On a circle through two vertices with their true normals, half the
     * angle a between them, the edge's midpoint goes from R cos a (the
     * chord, sagitta R a^2 / 2 below) to R cos a (1 + sin^2 a / 2) =
     * R (1 + O(a^4)); shape factor 1 (the full projection) would overshoot
     * by the sagitta, as far outside as the chord is inside, and put the
     * facets' slope kinks back into the values (not the normals) at every
     * vertex. The distance is measured along ns from P. */
    double u[3], ns[3] = {0, 0, 0}, P[3] = {0, 0, 0};
    barycentric(bq, V(m, bt, 0), V(m, bt, 1), V(m, bt, 2), u);
    /* towards a crease vertex the smooth distance fades out (weight
     * omega = the interpolated smooth flags, 0 on a crease edge itself):
     * there the two sides' surfaces meet at an angle, and which side's
     * triangle is the nearest is a tie */
    double omega = 0.0;
    for (int k = 0; k < 3; k++)
        omega += u[k] * s->smooth_v[m->triangles[3 * bt + k]];
    for (int k = 0; k < 3; k++) {
        const double *v = V(m, bt, k), *nk = s->corner_n + 9 * bt + 3 * k;
        double ln = sqrt(dot(nk, nk));
        if (!(ln > 0))
            nk = s->face_n + 3 * bt, ln = 1.0;
        double n[3] = {nk[0] / ln, nk[1] / ln, nk[2] / ln}, w[3];
        sub(bq, v, w);
        double h = dot(w, n);
        for (int a = 0; a < 3; a++) {
            ns[a] += u[k] * n[a];
            P[a] += u[k] * (bq[a] - 0.5 * h * n[a]);
        }
    }
    double ln = sqrt(dot(ns, ns));
    /* Where the nearest direction ge (the exact gradient; the face normal
     * on the surface itself) and the interpolated normal disagree, blend
     * back to the exact distance: weight 1 for cos >= 0.95 (18.2 deg), a
     * smoothstep down to 0 at cos <= 0.8 (36.9 deg). That is the case
     * beyond an open mesh's boundary and outside convex edges (p well off
     * the smooth normal), where the normals nearly cancel (|ns| <= 0.5) and
     * where they point against the pseudonormal sign (cos < 0: a fold or a
     * misoriented patch; the smooth distance would have the wrong sign).
     * The weight is multiplied by omega (creases, above). */
    double wgt = 0.0;
    if (ln > 0.5) {
        for (int a = 0; a < 3; a++)
            ns[a] /= ln;
        double c = dot(ge, ns);
        double t = fmin(1.0, fmax(0.0, (c - 0.8) / 0.15));
        wgt = omega * t * t * (3.0 - 2.0 * t);
    }
    if (wgt <= 0.0) {
        if (grad)
            memcpy(grad, ge, sizeof ge);
        return ex;
    }
    double dp[3];
    sub(p, P, dp);
    double sm = dot(dp, ns);
    if (grad)
        for (int a = 0; a < 3; a++)
            grad[a] = wgt * ns[a] + (1.0 - wgt) * ge[a];
    return wgt * sm + (1.0 - wgt) * ex;
}
