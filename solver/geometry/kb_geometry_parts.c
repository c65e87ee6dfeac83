/* kb_geometry_parts.c - meshes of the parametric femoral component, insert
 * and patellar button (docs/geometry.md describes the construction). */
#include <math.h>
#include <string.h>

#include "kb_geometry_internal.h"
#include "kb_util.h"

/* Edge length that gives at least `density` triangles per mm^2 on a grid of
 * right triangles (2 per a x a square), with a safety factor. */
static double edge_for_density(double density, double safety)
{
    if (!(density > 0))
        density = 3.0;
    return sqrt(2.0 / density) / safety;
}

/* ------------------------------------------------------------ femur */

typedef struct femur_ctx {
    const kb__femur_geom *g;
    int ni, nj;
    double thickness;
} femur_ctx;

static void femur_point(const femur_ctx *c, int i, int j, double extra, double out[3])
{
    double s = c->g->sag.length * i / (c->ni - 1);
    double sigma = -c->g->prof.half_length + 2 * c->g->prof.half_length * j / (c->nj - 1);
    double x, h, q[2], n[2];
    kb__profile_at(&c->g->prof, sigma, &x, &h);
    kb__sagittal_at(&c->g->sag, s, q, n);
    out[0] = x;
    out[1] = q[0] - (h + extra) * n[0];
    out[2] = q[1] - (h + extra) * n[1];
}

static void femur_top(const void *ctx, int i, int j, double out[3])
{
    femur_point(ctx, i, j, 0.0, out);
}

static void femur_bottom(const void *ctx, int i, int j, double out[3])
{
    const femur_ctx *c = ctx;
    femur_point(c, i, j, c->thickness, out);
}

int kb__build_femur(const kb_parametric_design *d, const kb__femur_geom *g, kb_mesh *out,
                    size_t *n_articular_vertices, kb_error *err)
{
    double a = edge_for_density(d->articular_density_per_mm2, 1.03);
    femur_ctx c = {g, 0, 0, d->femur_thickness_mm};
    c.ni = (int)ceil(g->sag.length / a) + 1;
    c.nj = (int)ceil(2 * g->prof.half_length / a) + 1;
    kb__mesh_builder b = {0};
    int rc = kb__mb_slab(&b, c.ni, c.nj, femur_top, femur_bottom, &c, 3, 3);
    kb__mb_finish(&b, out);
    if (rc != KB_OK) {
        kb_mesh_free(out);
        KB_FAIL(err, KB_EFAIL, "femoral component mesh: out of memory");
    }
    *n_articular_vertices = (size_t)c.ni * (size_t)c.nj;
    return KB_OK;
}

/* ------------------------------------------------------------ insert */

typedef struct insert_ctx {
    const kb_parametric_design *d;
    const kb__femur_geom *g;
    double ri_s, ri_c;       /* dish sagittal and coronal radii */
    double xc, x_eminence;
    double *xs, *ys;
    int nx, ny;
} insert_ctx;

#define KB__INSERT_GAP_MM 0.3      /* clearance to the femur away from the dish bottoms */
#define KB__INSERT_GAP_R0_MM 6.0   /* no clearance within this distance of a dish bottom */
#define KB__INSERT_GAP_R1_MM 12.0  /* full clearance beyond this distance */
#define KB__INSERT_LIP_RUN_MM 8.0  /* antero-posterior run of the anterior lip ramp */

static double smooth01(double t)
{
    t = t < 0 ? 0 : (t > 1 ? 1 : t);
    return t * t * (3 - 2 * t);
}

/* The torus-like dish: lowest point at (0, 0), sagittal radius rs, coronal rc. */
static double dish_z(double rs, double rc, double dx, double y)
{
    if (fabs(dx) >= rc)
        return INFINITY;
    double m = rs - rc + sqrt(rc * rc - dx * dx);
    double s = m * m - y * y;
    return s > 0 ? rs - sqrt(s) : INFINITY;
}

/* Lowest z of the femoral articular surface above (x, y) at extension
 * (sphere tracing the exact distance upwards from below). */
static double femur_lower_z(const kb__femur_geom *g, double x, double y)
{
    double p[3] = {x, y, -1.0};
    for (int k = 0; k < 500; k++) {
        double d = kb__femur_distance(g, p, NULL);
        if (d < 1e-9)
            return p[2];
        p[2] += d;
        if (p[2] > 60)
            break;
    }
    return INFINITY;
}

static double insert_top_z(const insert_ctx *c, double x, double y)
{
    const kb_parametric_design *d = c->d;
    double dm = dish_z(c->ri_s, c->ri_c, x + c->xc, y);
    double dl = dish_z(c->ri_s, c->ri_c, x - c->xc, y);
    double z = fmin(dm, dl);
    double half_depth = d->insert_depth_mm / 2;
    double run = fmin(KB__INSERT_LIP_RUN_MM, half_depth);
    double t = (y - (half_depth - run)) / run;
    if (t > 0 && d->anterior_lip_mm > 0) {
        double zs = c->ri_s - sqrt(fmax(c->ri_s * c->ri_s - y * y, 0));
        z = fmax(z, zs + d->anterior_lip_mm * smooth01(t));
    }
    double rho = fmin(hypot(x + c->xc, y), hypot(x - c->xc, y));
    double gap = KB__INSERT_GAP_MM *
                 smooth01((rho - KB__INSERT_GAP_R0_MM) / (KB__INSERT_GAP_R1_MM - KB__INSERT_GAP_R0_MM));
    /* the central eminence: a plateau just below the groove bottom, rising
     * at 45 deg outside the groove facets so the dishes and the lip are kept */
    double cap = d->groove_depth_mm - KB__INSERT_GAP_MM + fmax(fabs(x) - c->x_eminence, 0.0);
    return fmin(fmin(z, cap), femur_lower_z(c->g, x, y) - gap);
}

static void insert_top(const void *ctx, int i, int j, double out[3])
{
    const insert_ctx *c = ctx;
    out[0] = c->xs[j];
    out[1] = c->ys[i];
    out[2] = insert_top_z(c, out[0], out[1]);
}

static void insert_bottom(const void *ctx, int i, int j, double out[3])
{
    const insert_ctx *c = ctx;
    out[0] = c->xs[j];
    out[1] = c->ys[i];
    out[2] = -c->d->insert_min_thickness_mm;
}

/* Coordinates from breakpoints br[0..nb-1], each interval split to <= a. */
static int breakpoints(const double *br, int nb, double a, double **out, int *n)
{
    int total = 1;
    for (int k = 0; k + 1 < nb; k++)
        total += (int)ceil((br[k + 1] - br[k]) / a - 1e-9);
    double *v = kb_malloc(sizeof(double) * (size_t)total);
    if (!v)
        return KB_EFAIL;
    int m = 0;
    for (int k = 0; k + 1 < nb; k++) {
        int pieces = (int)ceil((br[k + 1] - br[k]) / a - 1e-9);
        for (int q = 0; q < pieces; q++)
            v[m++] = br[k] + (br[k + 1] - br[k]) * q / pieces;
    }
    v[m++] = br[nb - 1];
    *out = v;
    *n = m;
    return KB_OK;
}

static void insert_cs(const void *ctx, const double c[3], double *thickness, int *region)
{
    const insert_ctx *ic = ctx;
    *thickness = c[2] + ic->d->insert_min_thickness_mm;
    if (fabs(c[0]) < ic->x_eminence)
        *region = KB_REGION_OTHER;
    else
        *region = c[0] < 0 ? KB_REGION_MEDIAL : KB_REGION_LATERAL;
}

static int insert_check(const kb_parametric_design *d, kb_error *err)
{
    KB_CHECK(err, d->sagittal_conformity > 0 && d->sagittal_conformity <= 1 &&
             d->coronal_conformity > 0 && d->coronal_conformity <= 1, KB_EINPUT,
             "design.parametric: sagittal_conformity (%g) and coronal_conformity (%g): expected "
             "in (0, 1]", d->sagittal_conformity, d->coronal_conformity);
    KB_CHECK(err, d->insert_width_mm / 2 > d->condyle_spacing_mm / 2 + 2, KB_EINPUT,
             "design.parametric.insert_width_mm: value %g: expected wider than "
             "condyle_spacing_mm + 4 (%g)", d->insert_width_mm, d->condyle_spacing_mm + 4);
    KB_CHECK(err, d->insert_depth_mm > 4 && d->insert_min_thickness_mm > 0 &&
             d->anterior_lip_mm >= 0, KB_EINPUT,
             "design.parametric: insert_depth_mm (%g) > 4, insert_min_thickness_mm (%g) > 0 "
             "and anterior_lip_mm (%g) >= 0 expected", d->insert_depth_mm,
             d->insert_min_thickness_mm, d->anterior_lip_mm);
    return KB_OK;
}

int kb__build_insert(const kb_parametric_design *d, const kb__femur_geom *g, kb_mesh *out,
                     kb_contact_surface *cs, kb_error *err)
{
    KB_CALL(insert_check(d, err));
    insert_ctx c = {d, g, d->distal_radius_mm / d->sagittal_conformity,
                    d->coronal_radius_mm / d->coronal_conformity, d->condyle_spacing_mm / 2,
                    g->prof.bx, NULL, NULL, 0, 0};
    double w = d->insert_width_mm / 2, h = d->insert_depth_mm / 2;
    double bx[5] = {-w, -c.xc, 0, c.xc, w}, by[3] = {-h, 0, h};
    /* the top is not flat: allow for slopes up to ~35 deg in the density */
    double a = edge_for_density(d->articular_density_per_mm2, 1.12);
    int rc = breakpoints(bx, 5, a, &c.xs, &c.nx);
    if (rc == KB_OK)
        rc = breakpoints(by, 3, a, &c.ys, &c.ny);
    kb__mesh_builder b = {0};
    if (rc == KB_OK)
        rc = kb__mb_slab(&b, c.ny, c.nx, insert_top, insert_bottom, &c, 4, 4);
    kb__mb_finish(&b, out);
    if (rc == KB_OK) {
        for (size_t v = 0; v < out->n_vertices; v++)
            if (!isfinite(out->vertices[3 * v + 2])) {
                rc = kb_error_set(err, KB_EINPUT, __FILE__, __LINE__,
                                  "design.parametric: the insert top surface is undefined at "
                                  "(%.1f, %.1f) mm: dish radii too small for the footprint",
                                  out->vertices[3 * v], out->vertices[3 * v + 1]);
                break;
            }
    } else {
        kb_error_set(err, rc, __FILE__, __LINE__, "insert mesh: out of memory");
    }
    size_t n_art = 2 * (size_t)(c.nx - 1) * (size_t)(c.ny - 1);
    unsigned char *art = rc == KB_OK ? kb_calloc(out->n_triangles, 1) : NULL;
    if (rc == KB_OK && !art)
        rc = kb_error_set(err, KB_EFAIL, __FILE__, __LINE__, "insert mesh: out of memory");
    if (rc == KB_OK) {
        memset(art, 1, n_art);
        rc = kb__contact_surface_from(out, art, insert_cs, &c, cs, err);
    }
    kb_free(art);
    kb_free(c.xs);
    kb_free(c.ys);
    if (rc != KB_OK)
        kb_mesh_free(out);
    return rc;
}

/* ------------------------------------------------------------ patella */

static void patella_cs(const void *ctx, const double c[3], double *thickness, int *region)
{
    (void)ctx;
    *thickness = -c[1];
    *region = KB_REGION_PATELLA;
}

/* Rings of the surface of revolution about the y axis, from the apex to the
 * base centre; ring k has radius rad[k] at height yk[k]. */
static int revolve(kb__mesh_builder *b, const double *rad, const double *yk, int nr, int nphi)
{
    int32_t first = 0, id;
    KB_CALL(kb__mb_vertex(b, 0, yk[0], 0, &first)); /* apex */
    for (int k = 1; k < nr - 1; k++)
        for (int q = 0; q < nphi; q++) {
            double ph = 2 * KB__PI * q / nphi;
            KB_CALL(kb__mb_vertex(b, rad[k] * cos(ph), yk[k], rad[k] * sin(ph), &id));
        }
    int32_t last;
    KB_CALL(kb__mb_vertex(b, 0, yk[nr - 1], 0, &last)); /* base centre */
    for (int q = 0; q < nphi; q++)
        KB_CALL(kb__mb_triangle(b, first, 1 + (q + 1) % nphi, 1 + q));
    for (int k = 1; k + 2 < nr; k++) {
        int32_t r0 = 1 + (k - 1) * nphi, r1 = r0 + nphi;
        for (int q = 0; q < nphi; q++) {
            int32_t a = r0 + q, c = r0 + (q + 1) % nphi, d = r1 + q, e = r1 + (q + 1) % nphi;
            KB_CALL(kb__mb_triangle(b, a, c, e));
            KB_CALL(kb__mb_triangle(b, a, e, d));
        }
    }
    int32_t rl = 1 + (nr - 3) * nphi;
    for (int q = 0; q < nphi; q++)
        KB_CALL(kb__mb_triangle(b, last, rl + q, rl + (q + 1) % nphi));
    return KB_OK;
}

int kb__build_patella(const kb_parametric_design *d, kb_mesh *out, kb_contact_surface *cs,
                      kb_error *err)
{
    double rd = d->patella_diameter_mm / 2, R = d->patella_dome_radius_mm, T = d->patella_thickness_mm;
    KB_CHECK(err, rd > 0 && R >= rd, KB_EINPUT,
             "design.parametric.patella_dome_radius_mm: value %g: expected >= half the "
             "patella_diameter_mm (%g)", R, rd);
    double hc = R - sqrt(R * R - rd * rd);
    KB_CHECK(err, T >= hc, KB_EINPUT,
             "design.parametric.patella_thickness_mm: value %g: expected at least the dome cap "
             "height %.3g mm (dome radius %g, diameter %g)", T, hc, R, 2 * rd);
    double a = edge_for_density(d->articular_density_per_mm2, 1.03);
    double psi_m = asin(rd / R), yc = -T + R;
    int n_dome = (int)ceil(R * psi_m / a), n_cyl = (int)ceil((T - hc) / a);
    if (T - hc < 1e-6)
        n_cyl = 0;
    int nphi = (int)ceil(2 * KB__PI * rd / a);
    int nr = 1 + n_dome + n_cyl + 1;
    double rad[nr], yk[nr];
    for (int k = 0; k <= n_dome; k++) {
        double psi = psi_m * k / n_dome;
        rad[k] = R * sin(psi);
        yk[k] = yc - R * cos(psi);
    }
    for (int k = 1; k <= n_cyl; k++) {
        rad[n_dome + k] = rd;
        yk[n_dome + k] = (-T + hc) * (1.0 - (double)k / n_cyl);
    }
    rad[nr - 1] = 0;
    yk[nr - 1] = 0;
    kb__mesh_builder b = {0};
    int rc = revolve(&b, rad, yk, nr, nphi);
    kb__mb_finish(&b, out);
    if (rc != KB_OK) {
        kb_mesh_free(out);
        KB_FAIL(err, KB_EFAIL, "patella mesh: out of memory");
    }
    kb__mesh_orient_outward(out);
    /* dome triangles: the apex fan and the rings up to the dome rim */
    size_t n_dome_tri = (size_t)nphi * (1 + 2 * (size_t)(n_dome - 1));
    unsigned char *art = kb_calloc(out->n_triangles, 1);
    if (!art) {
        kb_mesh_free(out);
        KB_FAIL(err, KB_EFAIL, "patella mesh: out of memory");
    }
    memset(art, 1, n_dome_tri);
    rc = kb__contact_surface_from(out, art, patella_cs, NULL, cs, err);
    kb_free(art);
    if (rc != KB_OK)
        kb_mesh_free(out);
    return rc;
}
