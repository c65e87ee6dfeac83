/* kb_fe_mesh.c - structured hexahedral meshes of the insert and of blocks:
 * graded tensor grids in (x, y), layers following the articular height field. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "kb_fe_internal.h"
#include "kb_util.h"

void kb_fe_mesh_free(kb_fe_mesh *m)
{
    if (!m)
        return;
    kb_free(m->nodes);
    kb_free(m->elements);
    kb_free(m->fixed);
    kb_free(m->faces);
    kb_free(m->face_region);
    kb_free(m->face_contact);
    kb_free(m->x_grid);
    kb_free(m->y_grid);
    kb_free(m->triangle_face);
    kb_free(m->triangle_weight);
    memset(m, 0, sizeof *m);
}

void kb__fe_element_coords(const kb_fe_mesh *m, size_t e, double X[24])
{
    const int32_t *en = m->elements + 8 * e;
    for (int a = 0; a < 8; a++)
        memcpy(X + 3 * a, m->nodes + 3 * (size_t)en[a], 3 * sizeof(double));
}

static void *dup(const void *p, size_t bytes, int *fail)
{
    if (!p || bytes == 0)
        return NULL;
    void *q = kb_malloc(bytes);
    if (!q) {
        *fail = 1;
        return NULL;
    }
    memcpy(q, p, bytes);
    return q;
}

int kb__fe_mesh_copy(const kb_fe_mesh *s, kb_fe_mesh *d, kb_error *err)
{
    int fail = 0;
    memset(d, 0, sizeof *d);
    d->nx = s->nx;
    d->ny = s->ny;
    d->nz = s->nz;
    d->n_nodes = s->n_nodes;
    d->n_elements = s->n_elements;
    d->n_faces = s->n_faces;
    d->n_triangles = s->n_triangles;
    d->nodes = dup(s->nodes, 3 * s->n_nodes * sizeof(double), &fail);
    d->elements = dup(s->elements, 8 * s->n_elements * sizeof(int32_t), &fail);
    d->fixed = dup(s->fixed, 3 * s->n_nodes, &fail);
    d->faces = dup(s->faces, 4 * s->n_faces * sizeof(int32_t), &fail);
    d->face_region = dup(s->face_region, s->n_faces * sizeof(int), &fail);
    d->face_contact = dup(s->face_contact, s->n_faces, &fail);
    d->x_grid = dup(s->x_grid, (size_t)s->nx * sizeof(double), &fail);
    d->y_grid = dup(s->y_grid, (size_t)s->ny * sizeof(double), &fail);
    d->triangle_face = dup(s->triangle_face, s->n_triangles * sizeof(int32_t), &fail);
    d->triangle_weight = dup(s->triangle_weight, 4 * s->n_triangles * sizeof(double), &fail);
    if (fail) {
        kb_fe_mesh_free(d);
        KB_FAIL(err, KB_EFAIL, "FE mesh copy: out of memory");
    }
    return KB_OK;
}

/* ------------------------------------------------------------ 1-D grading */

typedef struct interval {
    double lo, hi;
} interval;

/* Node coordinates on [lo, hi]: the fine intervals (sorted, disjoint, inside)
 * uniform at <= h_f, elsewhere the element size grows linearly with the
 * distance to the nearest fine interval (h = h_f + (g - 1) d, i.e. geometric
 * growth g per element) up to h_c. Without fine intervals: uniform <= h_c. */
static int grade_axis(double lo, double hi, const interval *fine, int n_fine, double h_f, double h_c,
                      double g, double **out, int *n_out)
{
    /* pieces: alternate gap / fine */
    enum { MAXP = 16 };
    double a[MAXP], b[MAXP];
    int is_fine[MAXP], np = 0;
    double x = lo;
    for (int k = 0; k < n_fine && np < MAXP - 2; k++) {
        double f0 = fmax(fine[k].lo, lo), f1 = fmin(fine[k].hi, hi);
        if (f1 <= f0)
            continue;
        if (f0 > x + 1e-9) {
            a[np] = x; b[np] = f0; is_fine[np++] = 0;
        }
        a[np] = fmax(f0, x); b[np] = f1; is_fine[np++] = 1;
        x = f1;
    }
    if (hi > x + 1e-9) {
        a[np] = x; b[np] = hi; is_fine[np++] = 0;
    }
    int any_fine = 0;
    for (int p = 0; p < np; p++)
        any_fine |= is_fine[p];
    /* count elements per piece */
    int counts[MAXP], total = 0;
    enum { SAMPLES = 4000 };
    for (int p = 0; p < np; p++) {
        double len = b[p] - a[p];
        if (is_fine[p] || !any_fine) {
            double h = is_fine[p] ? h_f : h_c;
            counts[p] = (int)ceil(len / h - 1e-9);
            if (counts[p] < 1)
                counts[p] = 1;
        } else {
            int left = p > 0 && is_fine[p - 1], right = p + 1 < np && is_fine[p + 1];
            double phi = 0.0;
            for (int s = 0; s < SAMPLES; s++) {
                double t = a[p] + (s + 0.5) * len / SAMPLES;
                double d = INFINITY;
                if (left)
                    d = fmin(d, t - a[p]);
                if (right)
                    d = fmin(d, b[p] - t);
                double h = fmin(h_c, h_f + (g - 1.0) * d);
                phi += (len / SAMPLES) / h;
            }
            counts[p] = (int)lround(phi);
            if (counts[p] < 1)
                counts[p] = 1;
        }
        total += counts[p];
    }
    double *v = kb_malloc(sizeof(double) * (size_t)(total + 1));
    if (!v)
        return KB_EFAIL;
    int m = 0;
    for (int p = 0; p < np; p++) {
        double len = b[p] - a[p];
        int c = counts[p];
        int left = p > 0 && is_fine[p - 1], right = p + 1 < np && is_fine[p + 1];
        if (is_fine[p] || !any_fine || c == 1) {
            for (int q = 0; q < c; q++)
                v[m++] = a[p] + len * q / c;
            continue;
        }
        /* invert the cumulative 1/h at the c equal levels */
        double cum[SAMPLES + 1];
        cum[0] = 0.0;
        for (int s = 0; s < SAMPLES; s++) {
            double t = a[p] + (s + 0.5) * len / SAMPLES;
            double d = INFINITY;
            if (left)
                d = fmin(d, t - a[p]);
            if (right)
                d = fmin(d, b[p] - t);
            cum[s + 1] = cum[s] + (len / SAMPLES) / fmin(h_c, h_f + (g - 1.0) * d);
        }
        int s = 0;
        for (int q = 0; q < c; q++) {
            double level = cum[SAMPLES] * q / c;
            while (s < SAMPLES && cum[s + 1] < level)
                s++;
            double f = (cum[s + 1] > cum[s]) ? (level - cum[s]) / (cum[s + 1] - cum[s]) : 0.0;
            v[m++] = a[p] + (s + f) * len / SAMPLES;
        }
    }
    v[m++] = hi;
    *out = v;
    *n_out = m;
    return KB_OK;
}

/* ------------------------------------------------------------ grid mesh */

/* Allocates the arrays of an nx x ny x nz grid mesh and fills connectivity,
 * faces and the held base. Node coordinates are left to the caller. */
static int grid_alloc(kb_fe_mesh *m, int nx, int ny, int nz, kb_error *err)
{
    m->nx = nx;
    m->ny = ny;
    m->nz = nz;
    m->n_nodes = (size_t)nx * ny * nz;
    m->n_elements = (size_t)(nx - 1) * (ny - 1) * (nz - 1);
    m->n_faces = (size_t)(nx - 1) * (ny - 1);
    m->nodes = kb_calloc(3 * m->n_nodes, sizeof(double));
    m->elements = kb_malloc(8 * m->n_elements * sizeof(int32_t));
    m->fixed = kb_calloc(3 * m->n_nodes, 1);
    m->faces = kb_malloc(4 * m->n_faces * sizeof(int32_t));
    m->face_region = kb_calloc(m->n_faces, sizeof(int));
    m->face_contact = kb_malloc(m->n_faces);
    if (!m->nodes || !m->elements || !m->fixed || !m->faces || !m->face_region || !m->face_contact) {
        kb_fe_mesh_free(m);
        KB_FAIL(err, KB_EFAIL, "FE mesh %d x %d x %d: out of memory", nx, ny, nz);
    }
#define NODE(i, j, k) (((int32_t)(k) * ny + (j)) * nx + (i))
    size_t e = 0;
    for (int k = 0; k + 1 < nz; k++)
        for (int j = 0; j + 1 < ny; j++)
            for (int i = 0; i + 1 < nx; i++) {
                int32_t *en = m->elements + 8 * e++;
                for (int t = 0; t < 2; t++) {
                    en[4 * t + 0] = NODE(i, j, k + t);
                    en[4 * t + 1] = NODE(i + 1, j, k + t);
                    en[4 * t + 2] = NODE(i + 1, j + 1, k + t);
                    en[4 * t + 3] = NODE(i, j + 1, k + t);
                }
            }
    size_t f = 0;
    for (int j = 0; j + 1 < ny; j++)
        for (int i = 0; i + 1 < nx; i++) {
            int32_t *fn = m->faces + 4 * f;
            fn[0] = NODE(i, j, nz - 1);
            fn[1] = NODE(i + 1, j, nz - 1);
            fn[2] = NODE(i + 1, j + 1, nz - 1);
            fn[3] = NODE(i, j + 1, nz - 1);
            m->face_contact[f] = 1;
            m->face_region[f++] = KB_REGION_OTHER;
        }
    for (int j = 0; j < ny; j++)
        for (int i = 0; i < nx; i++)
            memset(m->fixed + 3 * (size_t)NODE(i, j, 0), 1, 3);
#undef NODE
    return KB_OK;
}

int kb_fe_mesh_block(const kb_fe_axis axes[3], kb_fe_mesh *out, kb_error *err)
{
    memset(out, 0, sizeof *out);
    double *c[3] = {NULL, NULL, NULL};
    int n[3];
    for (int a = 0; a < 3; a++) {
        const kb_fe_axis *ax = &axes[a];
        double g = ax->growth > 0 ? ax->growth : 1.3;
        if (!(ax->hi > ax->lo) || !(ax->fine_mm > 0) || !(ax->coarse_mm >= ax->fine_mm) || g < 1.0) {
            for (int b = 0; b < a; b++)
                kb_free(c[b]);
            KB_FAIL(err, KB_EINPUT,
                    "FE block axis %d: lo %g, hi %g, fine_mm %g, coarse_mm %g, growth %g: expected "
                    "hi > lo, fine_mm > 0, coarse_mm >= fine_mm, growth >= 1", a, ax->lo, ax->hi,
                    ax->fine_mm, ax->coarse_mm, g);
        }
        interval fi = {ax->fine_lo, ax->fine_hi};
        int nf = ax->fine_hi > ax->fine_lo ? 1 : 0;
        if (grade_axis(ax->lo, ax->hi, &fi, nf, ax->fine_mm, ax->coarse_mm, g, &c[a], &n[a]) != KB_OK) {
            for (int b = 0; b < a; b++)
                kb_free(c[b]);
            KB_FAIL(err, KB_EFAIL, "FE block: out of memory");
        }
    }
    int rc = grid_alloc(out, n[0], n[1], n[2], err);
    if (rc == KB_OK) {
        for (int k = 0; k < n[2]; k++)
            for (int j = 0; j < n[1]; j++)
                for (int i = 0; i < n[0]; i++) {
                    double *p = out->nodes + 3 * (((size_t)k * n[1] + j) * n[0] + i);
                    p[0] = c[0][i];
                    p[1] = c[1][j];
                    p[2] = c[2][k];
                }
        out->x_grid = c[0];
        out->y_grid = c[1];
        c[0] = c[1] = NULL;
    }
    for (int a = 0; a < 3; a++)
        kb_free(c[a]);
    return rc;
}

/* ------------------------------------------------------------ insert */

/* The articular surface as a height field: buckets of the contact-surface
 * triangles over (x, y). */
typedef struct height_field {
    const kb_mesh *mesh;
    const kb_contact_surface *cs;
    double lo[2], hi[2], cell;
    int nbx, nby;
    int *start, *items; /* CSR buckets of contact-surface triangle indices */
} height_field;

static void hf_free(height_field *h)
{
    kb_free(h->start);
    kb_free(h->items);
}

static void tri_xyz(const height_field *h, size_t t, double P[3][3])
{
    const int32_t *tv = h->mesh->triangles + 3 * (size_t)h->cs->mesh_triangle[t];
    for (int v = 0; v < 3; v++)
        memcpy(P[v], h->mesh->vertices + 3 * (size_t)tv[v], 3 * sizeof(double));
}

static int hf_build(height_field *h, const kb_implant *imp)
{
    memset(h, 0, sizeof *h);
    h->mesh = &imp->insert;
    h->cs = &imp->insert_surface;
    size_t nt = h->cs->n;
    if (nt == 0)
        return KB_EINPUT;
    h->lo[0] = h->lo[1] = INFINITY;
    h->hi[0] = h->hi[1] = -INFINITY;
    for (size_t t = 0; t < nt; t++) {
        double P[3][3];
        tri_xyz(h, t, P);
        for (int v = 0; v < 3; v++)
            for (int a = 0; a < 2; a++) {
                h->lo[a] = fmin(h->lo[a], P[v][a]);
                h->hi[a] = fmax(h->hi[a], P[v][a]);
            }
    }
    h->cell = 1.0;
    h->nbx = (int)ceil((h->hi[0] - h->lo[0]) / h->cell) + 1;
    h->nby = (int)ceil((h->hi[1] - h->lo[1]) / h->cell) + 1;
    size_t nb = (size_t)h->nbx * h->nby;
    h->start = kb_calloc(nb + 1, sizeof(int));
    if (!h->start)
        return KB_EFAIL;
    for (int pass = 0; pass < 2; pass++) {
        for (size_t t = 0; t < nt; t++) {
            double P[3][3], l[2] = {INFINITY, INFINITY}, u[2] = {-INFINITY, -INFINITY};
            tri_xyz(h, t, P);
            for (int v = 0; v < 3; v++)
                for (int a = 0; a < 2; a++) {
                    l[a] = fmin(l[a], P[v][a]);
                    u[a] = fmax(u[a], P[v][a]);
                }
            int i0 = (int)floor((l[0] - h->lo[0]) / h->cell), i1 = (int)floor((u[0] - h->lo[0]) / h->cell);
            int j0 = (int)floor((l[1] - h->lo[1]) / h->cell), j1 = (int)floor((u[1] - h->lo[1]) / h->cell);
            for (int j = j0; j <= j1; j++)
                for (int i = i0; i <= i1; i++) {
                    size_t b = (size_t)j * h->nbx + i;
                    if (pass == 0)
                        h->start[b + 1]++;
                    else
                        h->items[h->start[b]++] = (int)t;
                }
        }
        if (pass == 0) {
            for (size_t b = 0; b < nb; b++)
                h->start[b + 1] += h->start[b];
            h->items = kb_malloc(sizeof(int) * (size_t)(h->start[nb] > 0 ? h->start[nb] : 1));
            if (!h->items)
                return KB_EFAIL;
        } else {
            for (size_t b = nb; b > 0; b--)
                h->start[b] = h->start[b - 1];
            h->start[0] = 0;
        }
    }
    return KB_OK;
}

/* z of the articular surface above (x, y) and the triangle hit; returns 0
 * when no triangle covers the point (within a small tolerance). */
static int hf_eval(const height_field *h, double x, double y, double *z, int *tri)
{
    int i = (int)floor((x - h->lo[0]) / h->cell), j = (int)floor((y - h->lo[1]) / h->cell);
    double best = -INFINITY;
    int found = 0;
    for (int dj = -1; dj <= 1; dj++)
        for (int di = -1; di <= 1; di++) {
            int ii = i + di, jj = j + dj;
            if (ii < 0 || jj < 0 || ii >= h->nbx || jj >= h->nby)
                continue;
            size_t b = (size_t)jj * h->nbx + ii;
            for (int s = h->start[b]; s < h->start[b + 1]; s++) {
                double P[3][3];
                tri_xyz(h, (size_t)h->items[s], P);
                double d = (P[1][0] - P[0][0]) * (P[2][1] - P[0][1]) - (P[2][0] - P[0][0]) * (P[1][1] - P[0][1]);
                if (fabs(d) < 1e-14)
                    continue;
                double l1 = ((x - P[0][0]) * (P[2][1] - P[0][1]) - (P[2][0] - P[0][0]) * (y - P[0][1])) / d;
                double l2 = ((P[1][0] - P[0][0]) * (y - P[0][1]) - (x - P[0][0]) * (P[1][1] - P[0][1])) / d;
                double l0 = 1.0 - l1 - l2;
                double mn = fmin(l0, fmin(l1, l2));
                if (mn < -1e-7 || mn <= best)
                    continue;
                best = mn;
                *z = l0 * P[0][2] + l1 * P[1][2] + l2 * P[2][2];
                *tri = h->items[s];
                found = 1;
            }
        }
    return found;
}

static int find_interval(const double *g, int n, double v)
{
    int lo = 0, hi = n - 1;
    if (v <= g[0])
        return 0;
    if (v >= g[n - 1])
        return n - 2;
    while (hi - lo > 1) {
        int mid = (lo + hi) / 2;
        if (g[mid] <= v)
            lo = mid;
        else
            hi = mid;
    }
    return lo;
}

/* The implant's contact-surface triangles onto the top faces: the face under
 * each triangle's centroid and the centroid's bilinear weights there. */
static int map_triangles(const kb_implant *imp, const double *xs, int nx, const double *ys, int ny,
                         kb_fe_mesh *out, kb_error *err)
{
    size_t nt = imp->insert_surface.n;
    out->n_triangles = nt;
    out->triangle_face = kb_malloc(sizeof(int32_t) * nt);
    out->triangle_weight = kb_malloc(sizeof(double) * 4 * nt);
    KB_CHECK(err, out->triangle_face && out->triangle_weight, KB_EFAIL, "FE insert mesh: out of memory");
    for (size_t t = 0; t < nt; t++) {
        const double *c = imp->insert_surface.centroid + 3 * t;
        int i = find_interval(xs, nx, c[0]), j = find_interval(ys, ny, c[1]);
        double xi = (c[0] - xs[i]) / (xs[i + 1] - xs[i]), eta = (c[1] - ys[j]) / (ys[j + 1] - ys[j]);
        xi = fmin(fmax(xi, 0.0), 1.0);
        eta = fmin(fmax(eta, 0.0), 1.0);
        out->triangle_face[t] = (int32_t)((size_t)j * (nx - 1) + i);
        double *wt = out->triangle_weight + 4 * t;
        wt[0] = (1 - xi) * (1 - eta);
        wt[1] = xi * (1 - eta);
        wt[2] = xi * eta;
        wt[3] = (1 - xi) * eta;
    }
    return KB_OK;
}

/* The insert mesh options with their defaults filled in (a zero field takes
 * its default), checked against their ranges. */
static int insert_options(const kb_fe_mesh_options *options, kb_fe_mesh_options *out, kb_error *err)
{
    kb_fe_mesh_options o = options ? *options : (kb_fe_mesh_options){0};
    if (o.contact_element_mm == 0) o.contact_element_mm = 1.0;
    if (o.coarse_element_mm == 0) o.coarse_element_mm = 3.0;
    if (o.growth == 0) o.growth = 1.3;
    if (o.layers == 0) o.layers = 6;
    if (o.top_layer_mm == 0) o.top_layer_mm = 0.6;
    if (o.zone_half_width_mm == 0) o.zone_half_width_mm = 12.0;
    KB_CHECK(err, o.contact_element_mm > 0.05 && o.coarse_element_mm >= o.contact_element_mm &&
             o.growth >= 1.0 && o.layers >= 1 && o.layers <= 200 && o.top_layer_mm > 0 &&
             o.zone_half_width_mm > 0, KB_EINPUT,
             "FE insert mesh options: contact_element_mm %g (> 0.05), coarse_element_mm %g "
             "(>= contact), growth %g (>= 1), layers %d (1..200), top_layer_mm %g (> 0), "
             "zone_half_width_mm %g (> 0)", o.contact_element_mm, o.coarse_element_mm, o.growth,
             o.layers, o.top_layer_mm, o.zone_half_width_mm);
    *out = o;
    return KB_OK;
}

/* The contact zones over (x, y): one x interval around each dish's lowest
 * point (merged when they overlap) and a y interval, the whole footprint
 * unless the options bound it. */
typedef struct contact_zones {
    interval fx[2];
    int nfx;
    interval fy;
} contact_zones;

static void contact_zones_set(const kb_implant *imp, const kb_fe_mesh_options *o, const height_field *hf,
                              contact_zones *z)
{
    double xm = imp->landmarks.dish_lowest_medial[0], xl = imp->landmarks.dish_lowest_lateral[0];
    double w = o->zone_half_width_mm;
    z->fx[0] = (interval){fmin(xm, xl) - w, fmin(xm, xl) + w};
    z->fx[1] = (interval){fmax(xm, xl) - w, fmax(xm, xl) + w};
    z->nfx = 2;
    if (z->fx[0].hi >= z->fx[1].lo) { /* zones overlap: one zone */
        z->fx[0].hi = z->fx[1].hi;
        z->nfx = 1;
    }
    z->fy = (interval){hf->lo[1], hf->hi[1]};
    if (o->zone_y_max_mm > o->zone_y_min_mm) {
        z->fy.lo = o->zone_y_min_mm;
        z->fy.hi = o->zone_y_max_mm;
    }
}

/* The articular height above every (x, y) grid point into ztop and the
 * thinnest point's thickness over zmin into *tmin; fails when a point has
 * no triangle above it or the insert is thinner than 0.5 mm. */
static int top_heights(const height_field *hf, const double *xs, int nx, const double *ys, int ny,
                       double zmin, double *ztop, double *tmin, kb_error *err)
{
    *tmin = INFINITY;
    for (int j = 0; j < ny; j++)
        for (int i = 0; i < nx; i++) {
            double z;
            int t;
            KB_CHECK(err, hf_eval(hf, xs[i], ys[j], &z, &t), KB_EINPUT,
                     "FE insert mesh: no articular triangle above (%.2f, %.2f) mm: the "
                     "insert's articular surface must be a height field over a "
                     "rectangular footprint", xs[i], ys[j]);
            ztop[(size_t)j * nx + i] = z;
            *tmin = fmin(*tmin, z - zmin);
        }
    KB_CHECK(err, *tmin > 0.5, KB_EINPUT, "FE insert mesh: insert thickness %g mm: expected > 0.5 mm",
             *tmin);
    return KB_OK;
}

/* The fraction of the thickness below node layer k (k = 0 base, nz - 1
 * top) for geometric layers: top layer t0 at the thinnest point tmin,
 * growing downwards by the ratio that fills the thickness. */
static void layer_fractions(int layers, double top_layer_mm, double tmin, double *frac)
{
    int nz = layers + 1;
    double t0 = fmin(top_layer_mm, tmin / layers);
    double r = 1.0;
    if (t0 * layers < tmin * (1 - 1e-12)) {
        double lo = 1.0, hi = 10.0;
        for (int it = 0; it < 200; it++) {
            double mid = 0.5 * (lo + hi), s = 0.0, p = 1.0;
            for (int k = 0; k < layers; k++, p *= mid)
                s += p;
            if (t0 * s > tmin)
                hi = mid;
            else
                lo = mid;
        }
        r = 0.5 * (lo + hi);
    }
    double s = 0.0, p = 1.0, tot = 0.0;
    for (int k = 0; k < layers; k++, p *= r)
        tot += p;
    frac[nz - 1] = 1.0;
    p = 1.0;
    for (int k = nz - 2; k >= 0; k--, p *= r) {
        s += p;
        frac[k] = 1.0 - s / tot;
    }
    frac[0] = 0.0;
}

/* Node positions: each grid column from zmin up to its articular height,
 * split at the layer fractions. */
static void place_nodes(kb_fe_mesh *out, const double *xs, int nx, const double *ys, int ny, int nz,
                        double zmin, const double *ztop, const double *frac)
{
    for (int k = 0; k < nz; k++)
        for (int j = 0; j < ny; j++)
            for (int i = 0; i < nx; i++) {
                double *q = out->nodes + 3 * (((size_t)k * ny + j) * nx + i);
                q[0] = xs[i];
                q[1] = ys[j];
                q[2] = zmin + (ztop[(size_t)j * nx + i] - zmin) * frac[k];
            }
}

/* Top-face regions from the triangle under each face centre; contact faces
 * are those whose centre lies inside a zone. */
static void face_regions(kb_fe_mesh *out, const kb_implant *imp, const height_field *hf, const double *xs,
                         int nx, const double *ys, int ny, const contact_zones *zn)
{
    for (int j = 0; j + 1 < ny; j++)
        for (int i = 0; i + 1 < nx; i++) {
            double z, xc = 0.5 * (xs[i] + xs[i + 1]), yc = 0.5 * (ys[j] + ys[j + 1]);
            int t;
            size_t f = (size_t)j * (nx - 1) + i;
            if (hf_eval(hf, xc, yc, &z, &t))
                out->face_region[f] = imp->insert_surface.region[t];
            int in = 0;
            for (int k = 0; k < zn->nfx; k++)
                in |= xc >= zn->fx[k].lo && xc <= zn->fx[k].hi;
            out->face_contact[f] = (unsigned char)(in && yc >= zn->fy.lo && yc <= zn->fy.hi);
        }
}

int kb_fe_mesh_insert(const kb_implant *imp, const kb_fe_mesh_options *options, kb_fe_mesh *out,
                      kb_error *err)
{
    memset(out, 0, sizeof *out);
    kb_fe_mesh_options o = {0};
    KB_CALL(insert_options(options, &o, err));
    height_field hf;
    int rc = hf_build(&hf, imp);
    if (rc != KB_OK) {
        hf_free(&hf);
        KB_FAIL(err, rc, rc == KB_EINPUT ? "FE insert mesh: the insert has no articular surface"
                                         : "FE insert mesh: out of memory");
    }
    double zmin = INFINITY;
    for (size_t v = 0; v < imp->insert.n_vertices; v++)
        zmin = fmin(zmin, imp->insert.vertices[3 * v + 2]);

    /* (x, y) grid */
    contact_zones zn;
    contact_zones_set(imp, &o, &hf, &zn);
    double *xs = NULL, *ys = NULL;
    int nx = 0, ny = 0;
    rc = grade_axis(hf.lo[0], hf.hi[0], zn.fx, zn.nfx, o.contact_element_mm, o.coarse_element_mm,
                    o.growth, &xs, &nx);
    if (rc == KB_OK)
        rc = grade_axis(hf.lo[1], hf.hi[1], &zn.fy, 1, o.contact_element_mm, o.coarse_element_mm,
                        o.growth, &ys, &ny);
    if (rc != KB_OK) {
        kb_free(xs);
        hf_free(&hf);
        KB_FAIL(err, KB_EFAIL, "FE insert mesh: out of memory");
    }
    int nz = o.layers + 1;
    rc = grid_alloc(out, nx, ny, nz, err);
    if (rc != KB_OK) {
        kb_free(xs);
        kb_free(ys);
        hf_free(&hf);
        return rc;
    }
    out->x_grid = xs;
    out->y_grid = ys;

    /* top heights; the thinnest point sets the layer grading */
    double *ztop = kb_malloc(sizeof(double) * (size_t)nx * ny);
    double *frac = kb_malloc(sizeof(double) * (size_t)nz);
    double tmin = INFINITY;
    rc = ztop && frac ? KB_OK : kb_error_set(err, KB_EFAIL, __FILE__, __LINE__, "FE insert mesh: out of memory");
    if (rc == KB_OK)
        rc = top_heights(&hf, xs, nx, ys, ny, zmin, ztop, &tmin, err);
    if (rc == KB_OK) {
        layer_fractions(o.layers, o.top_layer_mm, tmin, frac);
        place_nodes(out, xs, nx, ys, ny, nz, zmin, ztop, frac);
        face_regions(out, imp, &hf, xs, nx, ys, ny, &zn);
        rc = map_triangles(imp, xs, nx, ys, ny, out, err);
    }
    kb_free(ztop);
    kb_free(frac);
    hf_free(&hf);
    if (rc != KB_OK)
        kb_fe_mesh_free(out);
    return rc;
}
