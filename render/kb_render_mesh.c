/* kb_render_mesh.c - display meshes: decimation by vertex clustering and
 * unindexed triangles with crease-aware normals. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "kb_render_internal.h"
#include "kb_util.h"

#define CREASE_COS 0.6427876 /* cos 50 deg */
#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

void kb__dmesh_free(kb__dmesh *m)
{
    if (!m)
        return;
    kb_free(m->positions);
    kb_free(m->normals);
    memset(m, 0, sizeof *m);
}

typedef struct keyed {
    int64_t key;
    int32_t index;
} keyed;

static int cmp_keyed(const void *a, const void *b)
{
    const keyed *x = a, *y = b;
    if (x->key != y->key)
        return x->key < y->key ? -1 : 1;
    return x->index - y->index;
}

/* Clusters the vertices on a grid of cell size `cell`, and within a cell
 * by side (side[i]: the dominant axis and sign of vertex i's normal, 0..5):
 * cluster[i] is the cluster of vertex i, *n_clusters their count. keys is
 * scratch (nv). Splitting by side keeps the two faces of a thin shell (the
 * femoral component's metal, a few mm thick: opposite normals) apart where
 * plain clustering merges them into a ragged rim. */
static void cluster_vertices(const double *v, size_t nv, const unsigned char *side, const double lo[3],
                             double cell, keyed *keys, int32_t *cluster, size_t *n_clusters)
{
    int64_t g = (int64_t)1 << 17; /* cells are >= 1e-4 of the diagonal: < 2^14 per axis */
    for (size_t i = 0; i < nv; i++) {
        int64_t ix = (int64_t)floor((v[3 * i] - lo[0]) / cell);
        int64_t iy = (int64_t)floor((v[3 * i + 1] - lo[1]) / cell);
        int64_t iz = (int64_t)floor((v[3 * i + 2] - lo[2]) / cell);
        keys[i].key = 8 * (ix + g * (iy + g * iz)) + side[i];
        keys[i].index = (int32_t)i;
    }
    qsort(keys, nv, sizeof *keys, cmp_keyed);
    size_t c = 0;
    for (size_t i = 0; i < nv; i++) {
        if (i > 0 && keys[i].key != keys[i - 1].key)
            c++;
        cluster[keys[i].index] = (int32_t)c;
    }
    *n_clusters = nv ? c + 1 : 0;
}

/* side[i] of cluster_vertices: 2 * axis + (component < 0) of the
 * dominant component of vertex i's area-weighted normal. */
static void vertex_sides(const kb_state_mesh *m, unsigned char *side, double *scratch)
{
    memset(scratch, 0, sizeof(double) * 3 * m->n_vertices);
    for (size_t f = 0; f < m->n_triangles; f++) {
        const int32_t *t = m->triangles + 3 * f;
        const double *a = m->vertices + 3 * t[0], *b = m->vertices + 3 * t[1], *c = m->vertices + 3 * t[2];
        double e1[3] = {b[0] - a[0], b[1] - a[1], b[2] - a[2]}, e2[3] = {c[0] - a[0], c[1] - a[1], c[2] - a[2]};
        double n[3] = {e1[1] * e2[2] - e1[2] * e2[1], e1[2] * e2[0] - e1[0] * e2[2], e1[0] * e2[1] - e1[1] * e2[0]};
        for (int k = 0; k < 3; k++)
            for (int d = 0; d < 3; d++)
                scratch[3 * t[k] + d] += n[d];
    }
    for (size_t i = 0; i < m->n_vertices; i++) {
        const double *n = scratch + 3 * i;
        int axis = fabs(n[0]) >= fabs(n[1]) && fabs(n[0]) >= fabs(n[2]) ? 0 : fabs(n[1]) >= fabs(n[2]) ? 1 : 2;
        side[i] = (unsigned char)(2 * axis + (n[axis] < 0));
    }
}

static size_t count_kept(const int32_t *t, size_t nt, const int32_t *cluster)
{
    size_t k = 0;
    for (size_t f = 0; f < nt; f++) {
        int32_t a = cluster[t[3 * f]], b = cluster[t[3 * f + 1]], c = cluster[t[3 * f + 2]];
        if (a != b && b != c && a != c)
            k++;
    }
    return k;
}

/* Unindexed output with crease normals from an indexed mesh (v: nv x 3,
 * t: the nt triangles to emit, in order). */
static int emit(const double *v, size_t nv, const int32_t *t, size_t nt, kb__dmesh *out,
                kb_error *err)
{
    double *fn = kb_malloc(sizeof(double) * 3 * (nt ? nt : 1));
    int32_t *start = kb_calloc(nv + 1, sizeof(int32_t));
    int32_t *adj = kb_malloc(sizeof(int32_t) * 3 * (nt ? nt : 1));
    int32_t *fill = kb_calloc(nv + 1, sizeof(int32_t));
    out->positions = kb_malloc(sizeof(float) * 9 * (nt ? nt : 1));
    out->normals = kb_malloc(sizeof(float) * 9 * (nt ? nt : 1));
    out->n_triangles = nt;
    if (!fn || !start || !adj || !fill || !out->positions || !out->normals) {
        kb_free(fn);
        kb_free(start);
        kb_free(adj);
        kb_free(fill);
        kb__dmesh_free(out);
        KB_FAIL(err, KB_EFAIL, "display mesh: out of memory (%zu triangles)", nt);
    }
    for (size_t f = 0; f < nt; f++) {
        const double *a = v + 3 * t[3 * f], *b = v + 3 * t[3 * f + 1], *c = v + 3 * t[3 * f + 2];
        double e1[3] = {b[0] - a[0], b[1] - a[1], b[2] - a[2]};
        double e2[3] = {c[0] - a[0], c[1] - a[1], c[2] - a[2]};
        fn[3 * f] = e1[1] * e2[2] - e1[2] * e2[1];
        fn[3 * f + 1] = e1[2] * e2[0] - e1[0] * e2[2];
        fn[3 * f + 2] = e1[0] * e2[1] - e1[1] * e2[0];
        for (int k = 0; k < 3; k++)
            start[t[3 * f + k] + 1]++;
    }
    for (size_t i = 0; i < nv; i++)
        start[i + 1] += start[i];
    for (size_t f = 0; f < nt; f++)
        for (int k = 0; k < 3; k++) {
            int32_t vi = t[3 * f + k];
            adj[start[vi] + fill[vi]++] = (int32_t)f;
        }
    for (size_t f = 0; f < nt; f++) {
        double lf = sqrt(fn[3 * f] * fn[3 * f] + fn[3 * f + 1] * fn[3 * f + 1] + fn[3 * f + 2] * fn[3 * f + 2]);
        for (int k = 0; k < 3; k++) {
            int32_t vi = t[3 * f + k];
            double n[3] = {0, 0, 0};
            for (int32_t j = start[vi]; j < start[vi + 1]; j++) {
                const double *g = fn + 3 * adj[j];
                double lg = sqrt(g[0] * g[0] + g[1] * g[1] + g[2] * g[2]);
                double d = fn[3 * f] * g[0] + fn[3 * f + 1] * g[1] + fn[3 * f + 2] * g[2];
                if (adj[j] == (int32_t)f || (lf > 0 && lg > 0 && d > CREASE_COS * lf * lg)) {
                    n[0] += g[0];
                    n[1] += g[1];
                    n[2] += g[2];
                }
            }
            double ln = sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
            if (!(ln > 0)) {
                n[0] = 0;
                n[1] = 0;
                n[2] = 1;
                ln = 1;
            }
            for (int d = 0; d < 3; d++) {
                out->positions[9 * f + 3 * k + d] = (float)v[3 * vi + d];
                out->normals[9 * f + 3 * k + d] = (float)(n[d] / ln);
            }
        }
    }
    kb_free(fn);
    kb_free(start);
    kb_free(adj);
    kb_free(fill);
    return KB_OK;
}

/* Each cluster's representative: the point minimising the summed squared
 * distances to the planes of the faces around its vertices (Lindstrom's
 * out-of-core simplification), which stays on sharp edges and creases,
 * where the mean of the vertices cuts the corner (the ragged rim of a
 * clustered femoral component). Kept at the mean (cv on entry) when the
 * system is ill-conditioned (a flat or cylindrical patch) or the point
 * leaves the cluster's neighbourhood (more than a cell away). */
static void quadric_positions(const kb_state_mesh *m, const int32_t *cluster, size_t n_clusters,
                              double cell, double *cv)
{
    double *Q = kb_calloc(10 * (n_clusters ? n_clusters : 1), sizeof(double));
    if (!Q)
        return; /* the means stay */
    for (size_t f = 0; f < m->n_triangles; f++) {
        const int32_t *t = m->triangles + 3 * f;
        const double *a = m->vertices + 3 * t[0], *b = m->vertices + 3 * t[1], *c = m->vertices + 3 * t[2];
        double e1[3] = {b[0] - a[0], b[1] - a[1], b[2] - a[2]}, e2[3] = {c[0] - a[0], c[1] - a[1], c[2] - a[2]};
        double n[3] = {e1[1] * e2[2] - e1[2] * e2[1], e1[2] * e2[0] - e1[0] * e2[2], e1[0] * e2[1] - e1[1] * e2[0]};
        double l = sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
        if (!(l > 0))
            continue;
        double area = 0.5 * l;
        for (int d = 0; d < 3; d++)
            n[d] /= l;
        double dd = -(n[0] * a[0] + n[1] * a[1] + n[2] * a[2]);
        double q[10] = {n[0] * n[0], n[0] * n[1], n[0] * n[2], n[1] * n[1], n[1] * n[2], n[2] * n[2],
                        n[0] * dd,   n[1] * dd,   n[2] * dd,   dd * dd};
        for (int k = 0; k < 3; k++) {
            double *Qc = Q + 10 * cluster[t[k]];
            for (int j = 0; j < 10; j++)
                Qc[j] += area * q[j];
        }
    }
    for (size_t c = 0; c < n_clusters; c++) {
        const double *q = Q + 10 * c;
        /* A x = -b with A = [q0 q1 q2; q1 q3 q4; q2 q4 q5], b = (q6, q7, q8) */
        double A00 = q[0], A01 = q[1], A02 = q[2], A11 = q[3], A12 = q[4], A22 = q[5];
        double det = A00 * (A11 * A22 - A12 * A12) - A01 * (A01 * A22 - A12 * A02) + A02 * (A01 * A12 - A11 * A02);
        double tr = A00 + A11 + A22;
        if (!(tr > 0) || fabs(det) < 1e-3 * tr * tr * tr)
            continue; /* fewer than three independent planes */
        double b0 = -q[6], b1 = -q[7], b2 = -q[8];
        double x = (b0 * (A11 * A22 - A12 * A12) - A01 * (b1 * A22 - A12 * b2) + A02 * (b1 * A12 - A11 * b2)) / det;
        double y = (A00 * (b1 * A22 - A12 * b2) - b0 * (A01 * A22 - A12 * A02) + A02 * (A01 * b2 - b1 * A02)) / det;
        double z = (A00 * (A11 * b2 - b1 * A12) - A01 * (A01 * b2 - b1 * A02) + b0 * (A01 * A12 - A11 * A02)) / det;
        double *p = cv + 3 * c;
        double dx = x - p[0], dy = y - p[1], dz = z - p[2];
        if (dx * dx + dy * dy + dz * dz > cell * cell)
            continue;
        p[0] = x, p[1] = y, p[2] = z;
    }
    kb_free(Q);
}

int kb__dmesh_build(const kb_state_mesh *m, const int32_t *first, size_t n_first,
                    size_t target_triangles, kb__dmesh *out, kb_error *err)
{
    memset(out, 0, sizeof *out);
    size_t nv = m->n_vertices, nt = m->n_triangles;
    for (size_t f = 0; f < 3 * nt; f++)
        KB_CHECK(err, m->triangles[f] >= 0 && (size_t)m->triangles[f] < nv, KB_EINPUT,
                 "state mesh: triangle %zu refers to vertex %d of %zu", f / 3, (int)m->triangles[f], nv);
    if (target_triangles == 0 || target_triangles >= nt) {
        /* full mesh, the listed faces first in their order */
        int32_t *order = kb_malloc(sizeof(int32_t) * 3 * (nt ? nt : 1));
        unsigned char *used = kb_calloc(nt ? nt : 1, 1);
        if (!order || !used) {
            kb_free(order);
            kb_free(used);
            KB_FAIL(err, KB_EFAIL, "display mesh: out of memory");
        }
        size_t k = 0;
        for (size_t i = 0; i < n_first; i++) {
            int32_t f = first[i];
            if (f < 0 || (size_t)f >= nt || used[f]) {
                kb_free(order);
                kb_free(used);
                KB_FAIL(err, KB_EINPUT, "state mesh: pressure face %zu is triangle %d (of %zu, or repeated)",
                        i, (int)f, nt);
            }
            used[f] = 1;
            memcpy(order + 3 * k++, m->triangles + 3 * f, 3 * sizeof(int32_t));
        }
        for (size_t f = 0; f < nt; f++)
            if (!used[f])
                memcpy(order + 3 * k++, m->triangles + 3 * f, 3 * sizeof(int32_t));
        int rc = emit(m->vertices, nv, order, nt, out, err);
        kb_free(order);
        kb_free(used);
        return rc;
    }
    /* Vertex clustering: bisect the cell size until about target triangles survive. */
    double lo[3] = {INFINITY, INFINITY, INFINITY}, hi[3] = {-INFINITY, -INFINITY, -INFINITY};
    for (size_t i = 0; i < nv; i++)
        for (int d = 0; d < 3; d++) {
            lo[d] = fmin(lo[d], m->vertices[3 * i + d]);
            hi[d] = fmax(hi[d], m->vertices[3 * i + d]);
        }
    double diag = sqrt((hi[0] - lo[0]) * (hi[0] - lo[0]) + (hi[1] - lo[1]) * (hi[1] - lo[1]) +
                       (hi[2] - lo[2]) * (hi[2] - lo[2]));
    keyed *keys = kb_malloc(sizeof(keyed) * nv);
    int32_t *cluster = kb_malloc(sizeof(int32_t) * nv);
    unsigned char *side = kb_malloc(nv);
    double *normal_sum = kb_malloc(sizeof(double) * 3 * nv);
    if (!keys || !cluster || !side || !normal_sum) {
        kb_free(keys);
        kb_free(cluster);
        kb_free(side);
        kb_free(normal_sum);
        KB_FAIL(err, KB_EFAIL, "display mesh: out of memory");
    }
    vertex_sides(m, side, normal_sum);
    kb_free(normal_sum);
    double c_lo = diag * 1e-4, c_hi = diag * 0.2, cell = c_hi;
    size_t n_clusters = 0;
    for (int it = 0; it < 24; it++) {
        cell = sqrt(c_lo * c_hi);
        cluster_vertices(m->vertices, nv, side, lo, cell, keys, cluster, &n_clusters);
        size_t kept = count_kept(m->triangles, nt, cluster);
        if (kept > target_triangles)
            c_lo = cell;
        else
            c_hi = cell;
        if (c_hi / c_lo < 1.02)
            break;
    }
    cell = c_hi;
    cluster_vertices(m->vertices, nv, side, lo, cell, keys, cluster, &n_clusters);
    double *cv = kb_calloc(3 * (n_clusters ? n_clusters : 1), sizeof(double));
    int *cn = kb_calloc(n_clusters ? n_clusters : 1, sizeof(int));
    int32_t *ct = kb_malloc(sizeof(int32_t) * 3 * (nt ? nt : 1));
    if (!cv || !cn || !ct) {
        kb_free(keys);
        kb_free(cluster);
        kb_free(side);
        kb_free(cv);
        kb_free(cn);
        kb_free(ct);
        KB_FAIL(err, KB_EFAIL, "display mesh: out of memory");
    }
    for (size_t i = 0; i < nv; i++) {
        for (int d = 0; d < 3; d++)
            cv[3 * cluster[i] + d] += m->vertices[3 * i + d];
        cn[cluster[i]]++;
    }
    for (size_t c = 0; c < n_clusters; c++)
        for (int d = 0; d < 3; d++)
            cv[3 * c + d] /= cn[c] ? cn[c] : 1;
    quadric_positions(m, cluster, n_clusters, cell, cv);
    size_t k = 0;
    for (size_t f = 0; f < nt; f++) {
        int32_t a = cluster[m->triangles[3 * f]], b = cluster[m->triangles[3 * f + 1]],
                c = cluster[m->triangles[3 * f + 2]];
        if (a != b && b != c && a != c) {
            ct[3 * k] = a;
            ct[3 * k + 1] = b;
            ct[3 * k + 2] = c;
            k++;
        }
    }
    int rc = emit(cv, n_clusters, ct, k, out, err);
    kb_free(keys);
    kb_free(cluster);
    kb_free(side);
    kb_free(cv);
    kb_free(cn);
    kb_free(ct);
    return rc;
}

int kb__dmesh_cylinder(int segments, kb__dmesh *out, kb_error *err)
{
    memset(out, 0, sizeof *out);
    size_t nt = 2 * (size_t)segments;
    out->positions = kb_malloc(sizeof(float) * 9 * nt);
    out->normals = kb_malloc(sizeof(float) * 9 * nt);
    if (!out->positions || !out->normals) {
        kb__dmesh_free(out);
        KB_FAIL(err, KB_EFAIL, "tube mesh: out of memory");
    }
    out->n_triangles = nt;
    float *p = out->positions, *n = out->normals;
    for (int i = 0; i < segments; i++) {
        double a0 = 2 * M_PI * i / segments, a1 = 2 * M_PI * (i + 1) / segments;
        float c0 = (float)cos(a0), s0 = (float)sin(a0), c1 = (float)cos(a1), s1 = (float)sin(a1);
        float quad[6][3] = {{c0, s0, 0}, {c1, s1, 0}, {c1, s1, 1}, {c0, s0, 0}, {c1, s1, 1}, {c0, s0, 1}};
        for (int k = 0; k < 6; k++) {
            *p++ = quad[k][0];
            *p++ = quad[k][1];
            *p++ = quad[k][2];
            *n++ = quad[k][0];
            *n++ = quad[k][1];
            *n++ = 0;
        }
    }
    return KB_OK;
}

/* ------------------------------------------------------------ schematic parts (overview) */

/* A growable unindexed mesh. */
typedef struct builder {
    kb__dmesh m;
    size_t cap;
    int failed;
} builder;

static void tri(builder *b, const double p[3][3], const double n[3][3])
{
    if (b->failed)
        return;
    if (b->m.n_triangles == b->cap) {
        size_t cap = b->cap ? 2 * b->cap : 256;
        float *pp = kb_realloc(b->m.positions, sizeof(float) * 9 * cap);
        if (pp)
            b->m.positions = pp;
        float *nn = pp ? kb_realloc(b->m.normals, sizeof(float) * 9 * cap) : NULL;
        if (nn)
            b->m.normals = nn;
        if (!pp || !nn) {
            b->failed = 1;
            return;
        }
        b->cap = cap;
    }
    /* wound counter-clockwise seen from the side the normals point to (the
     * outside: back faces can be culled), whatever the order given */
    double e1[3], e2[3], dot = 0;
    for (int d = 0; d < 3; d++) {
        e1[d] = p[1][d] - p[0][d];
        e2[d] = p[2][d] - p[0][d];
    }
    for (int d = 0; d < 3; d++) {
        double g = e1[(d + 1) % 3] * e2[(d + 2) % 3] - e1[(d + 2) % 3] * e2[(d + 1) % 3];
        dot += g * (n[0][d] + n[1][d] + n[2][d]);
    }
    if (dot < 0) {
        const double q[3][3] = {{p[0][0], p[0][1], p[0][2]}, {p[2][0], p[2][1], p[2][2]}, {p[1][0], p[1][1], p[1][2]}};
        const double m[3][3] = {{n[0][0], n[0][1], n[0][2]}, {n[2][0], n[2][1], n[2][2]}, {n[1][0], n[1][1], n[1][2]}};
        tri(b, q, m);
        return;
    }
    float *pp = b->m.positions + 9 * b->m.n_triangles, *nn = b->m.normals + 9 * b->m.n_triangles;
    for (int k = 0; k < 3; k++)
        for (int d = 0; d < 3; d++) {
            pp[3 * k + d] = (float)p[k][d];
            nn[3 * k + d] = (float)n[k][d];
        }
    b->m.n_triangles++;
}

/* Point theta of a superellipse |x/ax|^e + |y/ay|^e = 1 around (cx, cy),
 * and its outward unit normal in the plane. */
static void superellipse(double cx, double cy, double ax, double ay, double e, double theta, double p[2],
                         double nrm[2])
{
    double c = cos(theta), s = sin(theta), q = 2.0 / e;
    p[0] = cx + ax * (c < 0 ? -1 : 1) * pow(fabs(c), q);
    p[1] = cy + ay * (s < 0 ? -1 : 1) * pow(fabs(s), q);
    /* gradient of the implicit function */
    double gx = fabs(c) > 1e-12 ? (c < 0 ? -1 : 1) * pow(fabs(c), q * (e - 1)) / ax : 0;
    double gy = fabs(s) > 1e-12 ? (s < 0 ? -1 : 1) * pow(fabs(s), q * (e - 1)) / ay : 0;
    double l = sqrt(gx * gx + gy * gy);
    nrm[0] = l > 0 ? gx / l : c;
    nrm[1] = l > 0 ? gy / l : s;
}

/* A solid whose cross-sections are superellipses (exponent e) around
 * (cx, cy) with semi-axes scaled linearly from (ax0, ay0) at z0 to
 * (ax1, ay1) at z1; caps at either end when asked. seg segments around. */
static void extrude(builder *b, double cx, double cy, double ax0, double ay0, double z0, double ax1,
                    double ay1, double z1, double e, int seg, int cap0, int cap1)
{
    double slope = 0.5 * ((ax0 - ax1) + (ay0 - ay1)) / (z1 - z0); /* radius shrink per mm up */
    for (int i = 0; i < seg; i++) {
        double t0 = 2 * M_PI * i / seg, t1 = 2 * M_PI * (i + 1) / seg, p[4][2], nr[4][2];
        superellipse(cx, cy, ax0, ay0, e, t0, p[0], nr[0]);
        superellipse(cx, cy, ax0, ay0, e, t1, p[1], nr[1]);
        superellipse(cx, cy, ax1, ay1, e, t1, p[2], nr[2]);
        superellipse(cx, cy, ax1, ay1, e, t0, p[3], nr[3]);
        double z[4] = {z0, z0, z1, z1}, P[4][3], N[4][3];
        for (int k = 0; k < 4; k++) {
            double nz = slope, l = sqrt(1 + nz * nz);
            P[k][0] = p[k][0], P[k][1] = p[k][1], P[k][2] = z[k];
            N[k][0] = nr[k][0] / l, N[k][1] = nr[k][1] / l, N[k][2] = nz / l;
        }
        tri(b, (const double[3][3]){{P[0][0], P[0][1], P[0][2]}, {P[1][0], P[1][1], P[1][2]}, {P[2][0], P[2][1], P[2][2]}},
            (const double[3][3]){{N[0][0], N[0][1], N[0][2]}, {N[1][0], N[1][1], N[1][2]}, {N[2][0], N[2][1], N[2][2]}});
        tri(b, (const double[3][3]){{P[0][0], P[0][1], P[0][2]}, {P[2][0], P[2][1], P[2][2]}, {P[3][0], P[3][1], P[3][2]}},
            (const double[3][3]){{N[0][0], N[0][1], N[0][2]}, {N[2][0], N[2][1], N[2][2]}, {N[3][0], N[3][1], N[3][2]}});
        for (int cap = 0; cap < 2; cap++) {
            if (!(cap ? cap1 : cap0))
                continue;
            double zz = cap ? z1 : z0, dir = cap ? 1 : -1;
            const double *a = cap ? p[3] : p[0], *bb = cap ? p[2] : p[1];
            double n3[3] = {0, 0, dir};
            tri(b, (const double[3][3]){{cx, cy, zz}, {a[0], a[1], zz}, {bb[0], bb[1], zz}},
                (const double[3][3]){{n3[0], n3[1], n3[2]}, {n3[0], n3[1], n3[2]}, {n3[0], n3[1], n3[2]}});
        }
    }
}

static int finish(builder *b, kb__dmesh *out, kb_error *err)
{
    if (b->failed) {
        kb__dmesh_free(&b->m);
        KB_FAIL(err, KB_EFAIL, "schematic mesh: out of memory");
    }
    *out = b->m;
    return KB_OK;
}

int kb__dmesh_tray(const double lo[3], const double hi[3], kb__dmesh *out, kb_error *err)
{
    builder b = {0};
    double cx = 0.5 * (lo[0] + hi[0]), cy = 0.5 * (lo[1] + hi[1]);
    double ax = 0.5 * (hi[0] - lo[0]) * 0.99, ay = 0.5 * (hi[1] - lo[1]) * 0.97;
    double z1 = lo[2], z0 = z1 - KB__TRAY_PLATE_MM;
    extrude(&b, cx, cy, ax, ay, z0, ax, ay, z1, 4.0, 96, 1, 1);        /* the plate */
    extrude(&b, cx, cy, 7.0, 7.0, z0 - KB__TRAY_STEM_MM, 8.0, 8.0, z0, 2.0, 32, 1, 0); /* the stem */
    return finish(&b, out, err);
}

int kb__dmesh_bones(const double insert_lo[3], const double insert_hi[3], const double femur_lo[3],
                    const double femur_hi[3], kb__dmesh *tibia, kb__dmesh *femur, kb_error *err)
{
    builder b = {0};
    double cx = 0.5 * (insert_lo[0] + insert_hi[0]), cy = 0.5 * (insert_lo[1] + insert_hi[1]);
    double ax = 0.5 * (insert_hi[0] - insert_lo[0]), ay = 0.5 * (insert_hi[1] - insert_lo[1]);
    double z1 = insert_lo[2] - KB__TRAY_PLATE_MM, z0 = z1 - KB__BONE_MM;
    /* the proximal tibia: the plateau's outline narrowing to the shaft */
    extrude(&b, cx, cy, 0.42 * ax, 0.5 * ay, z0, ax, ay, z1, 2.6, 64, 1, 0);
    KB_CALL(finish(&b, tibia, err));
    builder f = {0};
    double fx = 0.5 * (femur_lo[0] + femur_hi[0]), fy = 0.5 * (femur_lo[1] + femur_hi[1]);
    double fax = 0.5 * (femur_hi[0] - femur_lo[0]), fay = 0.5 * (femur_hi[1] - femur_lo[1]);
    double f0 = femur_lo[2] + 0.55 * (femur_hi[2] - femur_lo[2]), f1 = femur_hi[2] + KB__BONE_MM;
    /* the distal femur: inside the component, widening condyles to the shaft */
    extrude(&f, fx, fy, 0.85 * fax, 0.8 * fay, f0, 0.36 * fax, 0.42 * fay, f1, 2.6, 64, 0, 1);
    int rc = finish(&f, femur, err);
    if (rc)
        kb__dmesh_free(tibia);
    return rc;
}

typedef struct directed_edge {
    int32_t a, b;
} directed_edge;

static int cmp_edge(const void *x, const void *y)
{
    const directed_edge *e = x, *f = y;
    if (e->a != f->a)
        return e->a < f->a ? -1 : 1;
    return (e->b > f->b) - (e->b < f->b);
}

int kb__mesh_closed_outward(const kb_state_mesh *m)
{
    size_t ne = 3 * m->n_triangles;
    if (ne == 0)
        return 0;
    directed_edge *e = kb_malloc(sizeof *e * ne);
    if (!e)
        return 0;
    double vol = 0;
    for (size_t f = 0; f < m->n_triangles; f++) {
        const int32_t *t = m->triangles + 3 * f;
        for (int k = 0; k < 3; k++)
            e[3 * f + k] = (directed_edge){t[k], t[(k + 1) % 3]};
        const double *p = m->vertices + 3 * t[0], *q = m->vertices + 3 * t[1], *r = m->vertices + 3 * t[2];
        vol += p[0] * (q[1] * r[2] - q[2] * r[1]) - p[1] * (q[0] * r[2] - q[2] * r[0]) +
               p[2] * (q[0] * r[1] - q[1] * r[0]);
    }
    qsort(e, ne, sizeof *e, cmp_edge);
    int ok = vol > 0;
    for (size_t i = 0; ok && i < ne; i++) {
        /* each directed edge once, and its reverse present */
        if (i > 0 && e[i].a == e[i - 1].a && e[i].b == e[i - 1].b)
            ok = 0;
        directed_edge rev = {e[i].b, e[i].a};
        if (ok && !bsearch(&rev, e, ne, sizeof *e, cmp_edge))
            ok = 0;
    }
    kb_free(e);
    return ok;
}
