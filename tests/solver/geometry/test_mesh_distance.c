/* test_mesh_distance.c - the smooth (Phong) distance of a triangle mesh
 * (kb__mesh_sdf_eval_smooth, the imported femur's field) against the exact
 * faceted one (kb__mesh_sdf_eval): on a faceted sphere it is closer to the
 * true sphere, its normal turns smoothly across facet edges and its value
 * agrees with that normal; on a box it equals the exact distance wherever
 * the nearest direction is far from the interpolated vertex normals (the
 * sharp edges and corners). Set KB_TEST_VERBOSE=1 to print the figures. */
#include "kb_test.h"

#include <stdlib.h>

#include "kb_geometry.h"
#include "kb_geometry_internal.h"
#include "kb_util.h"

#define SPHERE_R 20.0
#define DEG (3.14159265358979323846 / 180.0)

static int verbose(void) { return getenv("KB_TEST_VERBOSE") != NULL; }

static double urand(unsigned long long *s)
{
    *s = *s * 6364136223846793005ULL + 1442695040888963407ULL;
    return (double)(*s >> 11) / 9007199254740992.0;
}

static double norm3(const double *v) { return sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]); }

static double angle_deg(const double *a, const double *b)
{
    double c = (a[0] * b[0] + a[1] * b[1] + a[2] * b[2]) / (norm3(a) * norm3(b));
    return acos(fmax(-1.0, fmin(1.0, c))) / DEG;
}

/* A geodesic sphere of radius r: the icosahedron split `levels` times into
 * four at its edge midpoints, every vertex pushed out onto the sphere. */
static void icosphere(double r, int levels, kb_mesh *m)
{
    const double t = (1.0 + sqrt(5.0)) / 2.0;
    static const int32_t f[20][3] = {{0, 11, 5}, {0, 5, 1},  {0, 1, 7},   {0, 7, 10}, {0, 10, 11},
                                     {1, 5, 9},  {5, 11, 4}, {11, 10, 2}, {10, 7, 6}, {7, 1, 8},
                                     {3, 9, 4},  {3, 4, 2},  {3, 2, 6},   {3, 6, 8},  {3, 8, 9},
                                     {4, 9, 5},  {2, 4, 11}, {6, 2, 10},  {8, 6, 7},  {9, 8, 1}};
    const double v[12][3] = {{-1, t, 0}, {1, t, 0}, {-1, -t, 0}, {1, -t, 0}, {0, -1, t}, {0, 1, t},
                             {0, -1, -t}, {0, 1, -t}, {t, 0, -1}, {t, 0, 1}, {-t, 0, -1}, {-t, 0, 1}};
    m->n_vertices = 12;
    m->n_triangles = 20;
    m->vertices = kb_malloc(sizeof v);
    m->triangles = kb_malloc(sizeof f);
    assert_non_null(m->vertices);
    assert_non_null(m->triangles);
    memcpy(m->vertices, v, sizeof v);
    memcpy(m->triangles, f, sizeof f);
    kb_error err = {0};
    for (int l = 0; l < levels; l++)
        KB_ASSERT_OK(kb__mesh_subdivide(m, &err), &err);
    for (size_t i = 0; i < m->n_vertices; i++) {
        double *p = m->vertices + 3 * i, s = r / norm3(p);
        p[0] *= s, p[1] *= s, p[2] *= s;
    }
}

/* The mean and the longest edge of a mesh. */
static void edge_lengths(const kb_mesh *m, double *mean, double *longest)
{
    double sum = 0;
    *longest = 0;
    for (size_t t = 0; t < m->n_triangles; t++)
        for (int k = 0; k < 3; k++) {
            const double *a = m->vertices + 3 * m->triangles[3 * t + k];
            const double *b = m->vertices + 3 * m->triangles[3 * t + (k + 1) % 3];
            double d[3] = {b[0] - a[0], b[1] - a[1], b[2] - a[2]}, l = norm3(d);
            sum += l;
            *longest = fmax(*longest, l);
        }
    *mean = sum / (3.0 * m->n_triangles);
}

/* A random unit direction. */
static void direction(unsigned long long *seed, double u[3])
{
    double z = 2 * urand(seed) - 1, a = 2 * 3.14159265358979323846 * urand(seed), s = sqrt(1 - z * z);
    u[0] = s * cos(a), u[1] = s * sin(a), u[2] = z;
}

/* (a) On the geodesic sphere (R = 20 mm, 5 levels: 20480 triangles, edges
 * 0.55-0.69 mm) the faceted distance is off the true sphere by up to the
 * depth of a facet's centre, l^2 / (6 R) for an equilateral facet (l^2 /
 * (8 R) at an edge's midpoint): 2e-3 to 4e-3 mm here. The Phong surface
 * (with the vertices' true tangent planes) follows a circle through two
 * vertices to fourth order in the edge's angle, so its error is of order
 * l^4 / R^3 (~1e-6 mm) plus what the angle-weighted vertex normals of the
 * uneven geodesic mesh miss of the radial direction; it must stay below a
 * tenth of the faceted error, asserted as both a bound in mm and a ratio. */
static void test_sphere_accuracy(void **state)
{
    (void)state;
    kb_mesh m = {0};
    icosphere(SPHERE_R, 5, &m);
    double mean_l, max_l;
    edge_lengths(&m, &mean_l, &max_l);
    KB_ASSERT_RANGE(mean_l, 0.65, 0.8);
    kb_error err = {0};
    kb__mesh_sdf *s = NULL;
    KB_ASSERT_OK(kb__mesh_sdf_create(&m, &s, &err), &err);
    unsigned long long seed = 11;
    double worst_flat = 0, worst_smooth = 0, sum2_flat = 0, sum2_smooth = 0;
    const int n = 20000;
    for (int k = 0; k < n; k++) {
        double u[3], g[3], p[3];
        direction(&seed, u);
        /* within 1 mm of the sphere, both sides (contact is inside the femur) */
        double rho = SPHERE_R + (2 * urand(&seed) - 1) * 1.0;
        for (int a = 0; a < 3; a++)
            p[a] = rho * u[a];
        double truth = rho - SPHERE_R;
        double ef = fabs(kb__mesh_sdf_eval(s, p, g) - truth);
        double es = fabs(kb__mesh_sdf_eval_smooth(s, p, g) - truth);
        worst_flat = fmax(worst_flat, ef);
        worst_smooth = fmax(worst_smooth, es);
        sum2_flat += ef * ef;
        sum2_smooth += es * es;
    }
    if (verbose())
        fprintf(stderr, "sphere R %.0f mm, %zu triangles, edges mean %.3f max %.3f mm: error vs the true "
                "sphere, faceted max %.3e RMS %.3e mm, Phong max %.3e RMS %.3e mm\n",
                SPHERE_R, m.n_triangles, mean_l, max_l, worst_flat, sqrt(sum2_flat / n), worst_smooth,
                sqrt(sum2_smooth / n));
    /* the faceted error is the facets' depth (checks that the test sees it) */
    KB_ASSERT_RANGE(worst_flat, mean_l * mean_l / (8 * SPHERE_R), max_l * max_l / (6 * SPHERE_R));
    KB_ASSERT_RANGE(worst_smooth, 0.0, 0.1 * worst_flat);
    KB_ASSERT_RANGE(worst_smooth, 0.0, 3e-4);
    kb__mesh_sdf_destroy(&s);
    kb_mesh_free(&m);
}

/* (b) Along a great-circle arc 12 mm long (it crosses ~25 facet edges) at
 * 0.3 mm inside and outside the sphere, sampled every 0.01 mm: the exact
 * distance's gradient turns by up to the facets' angle (~l / R = 1.6-2 deg)
 * from one sample to the next where it crosses an edge; the smooth one's
 * turns by the arc's own 0.01 / R rad = 0.029 deg plus, inside, the switch
 * of the nearest facet where two are equally near (about depth x angle^2 /
 * l = 0.013 deg at 0.3 mm); asserted: below 0.08 deg. And the
 * smooth distance's value agrees with its gradient: its derivative along the
 * arc (central differences over 0.01 mm) matches the gradient's tangential
 * component within 0.1 deg (a surface whose values bulge between the
 * vertices while its normals do not would show the facets' kinks in the
 * value, up to half the facets' angle). */
static void test_sphere_normal_continuity(void **state)
{
    (void)state;
    kb_mesh m = {0};
    icosphere(SPHERE_R, 5, &m);
    kb_error err = {0};
    kb__mesh_sdf *s = NULL;
    KB_ASSERT_OK(kb__mesh_sdf_create(&m, &s, &err), &err);
    /* an arc in a plane through the centre, away from the icosahedron's
     * symmetry planes */
    double e1[3] = {0.48, 0.71, 0.52}, e2[3] = {-0.61, 0.05, 0.79};
    double l1 = norm3(e1);
    for (int a = 0; a < 3; a++)
        e1[a] /= l1;
    double d12 = e1[0] * e2[0] + e1[1] * e2[1] + e1[2] * e2[2];
    for (int a = 0; a < 3; a++)
        e2[a] -= d12 * e1[a];
    double l2 = norm3(e2);
    for (int a = 0; a < 3; a++)
        e2[a] /= l2;
    const double step = 0.01, arc = 12.0;
    for (int side = -1; side <= 1; side += 2) {
        double rho = SPHERE_R + 0.3 * side;
        double prev_f[3], prev_s[3], jump_flat = 0, jump_smooth = 0, mismatch = 0;
        int n = (int)(arc / step);
        for (int i = 0; i <= n; i++) {
            double th = i * step / rho, p[3], gf[3], gs[3];
            for (int a = 0; a < 3; a++)
                p[a] = rho * (cos(th) * e1[a] + sin(th) * e2[a]);
            kb__mesh_sdf_eval(s, p, gf);
            kb__mesh_sdf_eval_smooth(s, p, gs);
            if (i > 0) {
                jump_flat = fmax(jump_flat, angle_deg(gf, prev_f));
                jump_smooth = fmax(jump_smooth, angle_deg(gs, prev_s));
            }
            memcpy(prev_f, gf, sizeof gf);
            memcpy(prev_s, gs, sizeof gs);
            /* the value's derivative along the arc's tangent against the
             * gradient's component there (an angle: slope difference) */
            double tan_[3], pp[3], pm[3], g[3], h = 0.005;
            for (int a = 0; a < 3; a++) {
                tan_[a] = -sin(th) * e1[a] + cos(th) * e2[a];
                pp[a] = p[a] + h * tan_[a];
                pm[a] = p[a] - h * tan_[a];
            }
            double slope = (kb__mesh_sdf_eval_smooth(s, pp, g) - kb__mesh_sdf_eval_smooth(s, pm, g)) / (2 * h);
            double gt = gs[0] * tan_[0] + gs[1] * tan_[1] + gs[2] * tan_[2];
            mismatch = fmax(mismatch, fabs(atan(slope) - atan(gt)) / DEG);
        }
        if (verbose())
            fprintf(stderr, "arc at %.1f mm %s: largest normal turn between samples 0.01 mm apart: faceted "
                    "%.3f deg, Phong %.4f deg; Phong value slope vs its gradient: %.4f deg\n",
                    fabs(rho - SPHERE_R), side < 0 ? "inside" : "outside", jump_flat, jump_smooth, mismatch);
        KB_ASSERT_RANGE(jump_flat, 1.0, 3.0);
        KB_ASSERT_RANGE(jump_smooth, 0.0, 0.08);
        KB_ASSERT_RANGE(mismatch, 0.0, 0.1);
    }
    kb__mesh_sdf_destroy(&s);
    kb_mesh_free(&m);
}

/* A closed box [0,a] x [0,b] x [0,c] (mm), each face a grid of n x n
 * squares split into two triangles, outward orientation; vertices on the
 * edges shared (so the box's edges and corners are 90-degree creases). */
static void box_mesh(double a, double b, double c, int n, kb_mesh *m)
{
    size_t nv_max = 6 * (size_t)(n + 1) * (n + 1), nt = 12 * (size_t)n * n;
    double *v = kb_malloc(3 * nv_max * sizeof(double));
    int32_t *tri = kb_malloc(3 * nt * sizeof(int32_t));
    assert_non_null(v);
    assert_non_null(tri);
    size_t nv = 0, t = 0;
    const double size[3] = {a, b, c};
    for (int axis = 0; axis < 3; axis++)
        for (int hi = 0; hi < 2; hi++) {
            int u = (axis + 1) % 3, w = (axis + 2) % 3;
            int32_t *id = kb_malloc((size_t)(n + 1) * (n + 1) * sizeof(int32_t));
            assert_non_null(id);
            for (int j = 0; j <= n; j++)
                for (int i = 0; i <= n; i++) {
                    double p[3];
                    p[axis] = hi ? size[axis] : 0;
                    p[u] = size[u] * i / n;
                    p[w] = size[w] * j / n;
                    /* share the vertex with an earlier face (exact coordinates) */
                    int32_t found = -1;
                    for (size_t q = 0; q < nv && found < 0; q++)
                        if (v[3 * q] == p[0] && v[3 * q + 1] == p[1] && v[3 * q + 2] == p[2])
                            found = (int32_t)q;
                    if (found < 0) {
                        memcpy(v + 3 * nv, p, sizeof p);
                        found = (int32_t)nv++;
                    }
                    id[j * (n + 1) + i] = found;
                }
            for (int j = 0; j < n; j++)
                for (int i = 0; i < n; i++) {
                    int32_t q00 = id[j * (n + 1) + i], q10 = id[j * (n + 1) + i + 1];
                    int32_t q01 = id[(j + 1) * (n + 1) + i], q11 = id[(j + 1) * (n + 1) + i + 1];
                    /* (u, w, axis) is right-handed: u x w = +axis */
                    int32_t quad[2][3] = {{q00, q10, q11}, {q00, q11, q01}};
                    for (int h = 0; h < 2; h++) {
                        int32_t *o = tri + 3 * t++;
                        o[0] = quad[h][0];
                        o[1] = hi ? quad[h][1] : quad[h][2];
                        o[2] = hi ? quad[h][2] : quad[h][1];
                    }
                }
            kb_free(id);
        }
    m->n_vertices = nv;
    m->n_triangles = t;
    m->vertices = v;
    m->triangles = tri;
}

/* (c) A box's 90-degree edges and corners are creases: its vertices there
 * have triangles 90 deg apart, so each corner takes its own face's normal
 * (its side of the crease) and the smooth distance fades out towards them.
 * On a box the smooth distance must therefore be the exact one everywhere
 * (1e-9 mm): at points off the edges and corners along a face's normal
 * (tilted up to 8 deg towards the outside of the edge: the nearest point is
 * on the edge or corner, the nearest direction near a face's normal), on
 * the faces (no lift off the flat faces) and at random points within 2 mm
 * inside and outside. The exact distance is checked too (against the
 * analytic distance to the box). Meshes: faces of one square (two
 * triangles: every vertex a corner of the box) and of 12 x 12 squares. */
static double box_distance(const double size[3], const double p[3])
{
    double out2 = 0, in = -INFINITY;
    for (int a = 0; a < 3; a++) {
        double d = fmax(-p[a], p[a] - size[a]);
        if (d > 0)
            out2 += d * d;
        in = fmax(in, d);
    }
    return out2 > 0 ? sqrt(out2) : in;
}

static void test_box_sharp_edges(void **state)
{
    (void)state;
    const double size[3] = {10, 8, 6};
    for (int n = 1; n <= 12; n += 11) {
        kb_mesh m = {0};
        box_mesh(size[0], size[1], size[2], n, &m);
        assert_true(kb_mesh_is_closed_oriented(&m));
        KB_ASSERT_REL(kb_mesh_volume(&m), size[0] * size[1] * size[2], 1e-12);
        kb_error err = {0};
        kb__mesh_sdf *s = NULL;
        KB_ASSERT_OK(kb__mesh_sdf_create(&m, &s, &err), &err);
        unsigned long long seed = 5;
        double worst = 0;
        int count = 0;
        for (int k = 0; k < 4000; k++) {
            /* a point of an edge or a corner of the box */
            double q[3];
            int along = (int)(3 * urand(&seed)), corner = urand(&seed) < 0.2;
            for (int a = 0; a < 3; a++)
                q[a] = urand(&seed) < 0.5 ? 0 : size[a];
            if (!corner)
                q[along] = size[along] * (0.05 + 0.9 * urand(&seed));
            /* off it along a face's outward normal (tilted by up to 8 deg
             * towards the outside of the edge), 0.05 to 2 mm */
            int face = (int)(3 * urand(&seed));
            if (!corner && face == along)
                face = (face + 1) % 3;
            double dir[3] = {0, 0, 0}, tilt = 8 * DEG * urand(&seed);
            dir[face] = q[face] > 0 ? 1 : -1;
            int other = (face + 1) % 3 == along && !corner ? (face + 2) % 3 : (face + 1) % 3;
            dir[face] *= cos(tilt);
            dir[other] = (q[other] > 0 ? 1 : -1) * sin(tilt);
            double r = 0.05 + 1.95 * urand(&seed), p[3], g[3];
            for (int a = 0; a < 3; a++)
                p[a] = q[a] + r * dir[a];
            double ex = kb__mesh_sdf_eval(s, p, g);
            KB_ASSERT_NEAR(ex, box_distance(size, p), 1e-9);
            worst = fmax(worst, fabs(kb__mesh_sdf_eval_smooth(s, p, g) - ex));
            count++;
        }
        /* on the faces, and anywhere within 2 mm */
        double worst_face = 0, worst_near = 0;
        for (int k = 0; k < 4000; k++) {
            double p[3], g[3];
            int face = (int)(3 * urand(&seed));
            for (int a = 0; a < 3; a++)
                p[a] = size[a] * urand(&seed);
            p[face] = urand(&seed) < 0.5 ? 0 : size[face];
            worst_face = fmax(worst_face, fabs(kb__mesh_sdf_eval_smooth(s, p, g)));
            for (int a = 0; a < 3; a++)
                p[a] = -2 + (size[a] + 4) * urand(&seed);
            double ex = kb__mesh_sdf_eval(s, p, g);
            if (fabs(ex) > 2)
                continue;
            KB_ASSERT_NEAR(ex, box_distance(size, p), 1e-9);
            worst_near = fmax(worst_near, fabs(kb__mesh_sdf_eval_smooth(s, p, g) - ex));
        }
        if (verbose())
            fprintf(stderr, "box %gx%gx%g mm, %d x %d squares per face: largest |smooth - exact| %.3e mm at %d "
                    "points off its edges and corners, %.3e mm on its faces, %.3e mm within 2 mm\n", size[0],
                    size[1], size[2], n, n, worst, count, worst_face, worst_near);
        KB_ASSERT_RANGE(worst, 0.0, 1e-9);
        KB_ASSERT_RANGE(worst_face, 0.0, 1e-9);
        KB_ASSERT_RANGE(worst_near, 0.0, 1e-9);
        kb__mesh_sdf_destroy(&s);
        kb_mesh_free(&m);
    }
}

/* A closed cylinder (radius r, height h, axis z from 0 to h): n_seg
 * segments around, rings every ~dz, each end cap a fan of long thin
 * triangles from its centre (as CAD tools export flat faces). The rims are
 * 90-degree creases between the curved side and the flat caps. */
static void cylinder_mesh(double r, double h, int n_seg, double dz, kb_mesh *m)
{
    int n_ring = (int)ceil(h / dz) + 1;
    size_t nv = (size_t)n_seg * n_ring + 2, nt = 2 * (size_t)n_seg * (n_ring - 1) + 2 * (size_t)n_seg;
    m->vertices = kb_malloc(3 * nv * sizeof(double));
    m->triangles = kb_malloc(3 * nt * sizeof(int32_t));
    assert_non_null(m->vertices);
    assert_non_null(m->triangles);
    for (int j = 0; j < n_ring; j++)
        for (int i = 0; i < n_seg; i++) {
            double a = 2 * 3.14159265358979323846 * i / n_seg, *v = m->vertices + 3 * ((size_t)j * n_seg + i);
            v[0] = r * cos(a), v[1] = r * sin(a), v[2] = h * j / (n_ring - 1);
        }
    int32_t bottom = (int32_t)(nv - 2), top = (int32_t)(nv - 1);
    double *vb = m->vertices + 3 * (size_t)bottom, *vt = m->vertices + 3 * (size_t)top;
    vb[0] = vb[1] = vb[2] = 0;
    vt[0] = vt[1] = 0, vt[2] = h;
    size_t t = 0;
    for (int j = 0; j + 1 < n_ring; j++)
        for (int i = 0; i < n_seg; i++) {
            int32_t a = j * n_seg + i, b = j * n_seg + (i + 1) % n_seg, c = a + n_seg, d = b + n_seg;
            int32_t q[2][3] = {{a, b, d}, {a, d, c}};
            memcpy(m->triangles + 3 * t++, q[0], sizeof q[0]);
            memcpy(m->triangles + 3 * t++, q[1], sizeof q[1]);
        }
    for (int i = 0; i < n_seg; i++) {
        int32_t a = i, b = (i + 1) % n_seg, c = (n_ring - 1) * n_seg + i, d = (n_ring - 1) * n_seg + (i + 1) % n_seg;
        int32_t lo[3] = {bottom, b, a}, hi[3] = {top, c, d};
        memcpy(m->triangles + 3 * t++, lo, sizeof lo);
        memcpy(m->triangles + 3 * t++, hi, sizeof hi);
    }
    m->n_vertices = nv;
    m->n_triangles = t;
}

/* (d) Creases next to a curved surface: a cylinder R = 20 mm, 20 mm high,
 * 180 segments (0.70 mm chords) and 0.7 mm rings, with fan caps. On the
 * side away from the rims the smooth distance follows the true cylinder
 * (the faceted error l^2 / (8R) = 3.0e-3 mm; asserted below a tenth of
 * the faceted one and 3e-4 mm). Near the rims (the last 1.5 mm of the
 * side) the side's corner normals are the side's own, so the smooth
 * surface stays between the facets and the true cylinder: on the facets
 * its distance is at most 0 and at least -1.2 l^2 / (8R) (the true
 * cylinder lies that far outside the chords; the crease-averaged vertex
 * normals would lift it by up to ~0.1 of a triangle's size). On the flat
 * caps, long fan triangles whose rim vertices are creases, the smooth
 * distance is the exact one (1e-9 mm), and so it is beyond the rims along
 * a face's normal (tilted up to 8 deg): there the two sides' surfaces meet
 * and the blend is off. */
static void test_cylinder_creases(void **state)
{
    (void)state;
    const double r = 20, h = 20, sag = 2 * r * sin(3.14159265358979323846 / 180) * 2 * r *
                                      sin(3.14159265358979323846 / 180) / (8 * r);
    kb_mesh m = {0};
    cylinder_mesh(r, h, 180, 0.7, &m);
    assert_true(kb_mesh_is_closed_oriented(&m));
    kb_error err = {0};
    kb__mesh_sdf *s = NULL;
    KB_ASSERT_OK(kb__mesh_sdf_create(&m, &s, &err), &err);
    unsigned long long seed = 33;
    double side_flat = 0, side_smooth = 0, rim_hi = -INFINITY, rim_lo = INFINITY, cap = 0, beyond = 0;
    for (int k = 0; k < 20000; k++) {
        double a = 2 * 3.14159265358979323846 * urand(&seed), g[3];
        /* the side, 3 mm or more from the rims, within 1 mm radially */
        double rho = r + (2 * urand(&seed) - 1), z = 3 + (h - 6) * urand(&seed);
        double p[3] = {rho * cos(a), rho * sin(a), z};
        side_flat = fmax(side_flat, fabs(kb__mesh_sdf_eval(s, p, g) - (rho - r)));
        side_smooth = fmax(side_smooth, fabs(kb__mesh_sdf_eval_smooth(s, p, g) - (rho - r)));
        /* a point of the side's facets in the last 1.5 mm before a rim */
        int i = (int)(180 * urand(&seed)) % 180;
        double f = urand(&seed), a0 = 2 * 3.14159265358979323846 * i / 180, a1 = 2 * 3.14159265358979323846 * (i + 1) / 180;
        z = 1.5 * urand(&seed);
        if (urand(&seed) < 0.5)
            z = h - z;
        double q[3] = {r * ((1 - f) * cos(a0) + f * cos(a1)), r * ((1 - f) * sin(a0) + f * sin(a1)), z};
        double d = kb__mesh_sdf_eval_smooth(s, q, g);
        rim_hi = fmax(rim_hi, d);
        rim_lo = fmin(rim_lo, d);
        /* a point of a cap */
        double rc = (r - 0.5) * sqrt(urand(&seed)), ac = 2 * 3.14159265358979323846 * urand(&seed);
        double c[3] = {rc * cos(ac), rc * sin(ac), urand(&seed) < 0.5 ? 0 : h};
        cap = fmax(cap, fabs(kb__mesh_sdf_eval_smooth(s, c, g) - kb__mesh_sdf_eval(s, c, g)));
        /* beyond a rim vertex along the side's or the cap's normal, tilted
         * up to 8 deg outwards */
        int top = urand(&seed) < 0.5, j = (int)(180 * urand(&seed)) % 180;
        const double *v = m.vertices + 3 * ((top ? m.n_vertices - 2 - 180 : 0) + (size_t)j);
        double rad[3] = {v[0] / r, v[1] / r, 0}, ax[3] = {0, 0, top ? 1 : -1}, tilt = 8 * DEG * urand(&seed);
        double dist = 0.05 + 1.95 * urand(&seed), pb[3];
        int along_side = urand(&seed) < 0.5;
        for (int b = 0; b < 3; b++)
            pb[b] = v[b] + dist * (along_side ? cos(tilt) * rad[b] + sin(tilt) * ax[b]
                                              : cos(tilt) * ax[b] + sin(tilt) * rad[b]);
        beyond = fmax(beyond, fabs(kb__mesh_sdf_eval_smooth(s, pb, g) - kb__mesh_sdf_eval(s, pb, g)));
    }
    if (verbose())
        fprintf(stderr, "cylinder R %g mm, %zu triangles (faceted depth %.2e mm): side vs the true cylinder "
                "faceted %.3e, Phong %.3e mm; side facets near the rims: smooth distance %.3e to %.3e mm; "
                "caps |smooth - exact| %.3e mm; beyond the rims %.3e mm\n", r, m.n_triangles, sag, side_flat,
                side_smooth, rim_lo, rim_hi, cap, beyond);
    KB_ASSERT_RANGE(side_flat, 0.9 * sag, 1.1 * sag);
    KB_ASSERT_RANGE(side_smooth, 0.0, fmin(0.1 * side_flat, 3e-4));
    KB_ASSERT_RANGE(rim_hi, -INFINITY, 1e-9);
    KB_ASSERT_RANGE(rim_lo, -1.2 * sag, 0.0);
    KB_ASSERT_RANGE(cap, 0.0, 1e-9);
    KB_ASSERT_RANGE(beyond, 0.0, 1e-9);
    kb__mesh_sdf_destroy(&s);
    kb_mesh_free(&m);
}

/* An open mesh (an articular-only surface): the cap z > 10 mm of the
 * geodesic sphere (R = 20 mm, 4 levels, edges ~1.5 mm). Its boundary's
 * vertex normals average only the faces present and stay sane: at points
 * beyond a boundary edge (up to 1 mm, up to 30 deg off the face's plane)
 * whose nearest direction is within 30 deg of the tangent (60 deg or more
 * from the normal) the blend is off and the smooth distance is the exact
 * one (1e-9 mm); over the cap's interior it is as accurate as on the
 * closed sphere (within 3e-4 mm of the true sphere). */
static void test_open_cap(void **state)
{
    (void)state;
    kb_mesh sphere = {0};
    icosphere(SPHERE_R, 4, &sphere);
    kb_mesh cap = {sphere.n_vertices, 0, sphere.vertices, kb_malloc(3 * sphere.n_triangles * sizeof(int32_t))};
    assert_non_null(cap.triangles);
    for (size_t t = 0; t < sphere.n_triangles; t++) {
        const int32_t *tri = sphere.triangles + 3 * t;
        double z = (sphere.vertices[3 * tri[0] + 2] + sphere.vertices[3 * tri[1] + 2] + sphere.vertices[3 * tri[2] + 2]) / 3;
        if (z > 10.0)
            memcpy(cap.triangles + 3 * cap.n_triangles++, tri, 3 * sizeof(int32_t));
    }
    kb_error err = {0};
    kb__mesh_sdf *s = NULL;
    KB_ASSERT_OK(kb__mesh_sdf_create(&cap, &s, &err), &err);
    /* the boundary: directed edges whose reverse is not in the cap */
    unsigned long long seed = 21;
    double worst_rim = 0, worst_in = 0;
    int n_rim = 0;
    for (size_t t = 0; t < cap.n_triangles; t++)
        for (int k = 0; k < 3; k++) {
            int32_t a = cap.triangles[3 * t + k], b = cap.triangles[3 * t + (k + 1) % 3];
            int twin = 0;
            for (size_t q = 0; q < cap.n_triangles && !twin; q++)
                for (int j = 0; j < 3 && !twin; j++)
                    twin = cap.triangles[3 * q + j] == b && cap.triangles[3 * q + (j + 1) % 3] == a;
            if (twin)
                continue;
            const double *va = cap.vertices + 3 * a, *vb = cap.vertices + 3 * b;
            const double *vc = cap.vertices + 3 * cap.triangles[3 * t + (k + 2) % 3];
            double e[3], f[3], n[3], out[3];
            for (int i = 0; i < 3; i++)
                e[i] = vb[i] - va[i], f[i] = vc[i] - va[i];
            n[0] = e[1] * f[2] - e[2] * f[1], n[1] = e[2] * f[0] - e[0] * f[2], n[2] = e[0] * f[1] - e[1] * f[0];
            /* out: in the face's plane, perpendicular to the edge, away from the triangle */
            out[0] = e[1] * n[2] - e[2] * n[1], out[1] = e[2] * n[0] - e[0] * n[2], out[2] = e[0] * n[1] - e[1] * n[0];
            double ln = norm3(n), lo = norm3(out);
            for (int i = 0; i < 3; i++)
                n[i] /= ln, out[i] /= lo;
            for (int r = 0; r < 4; r++) {
                double tt = 0.1 + 0.8 * urand(&seed), beta = (2 * urand(&seed) - 1) * 30 * DEG;
                double dist = 0.05 + 0.95 * urand(&seed), p[3], g[3];
                for (int i = 0; i < 3; i++)
                    p[i] = va[i] + tt * e[i] + dist * (cos(beta) * out[i] + sin(beta) * n[i]);
                double gs[3], ex = kb__mesh_sdf_eval(s, p, g);
                /* the zigzag rim: p may lie over a neighbouring facet (a
                 * nearest direction close to the normal, an ordinary Phong
                 * point); keep the points off the boundary itself */
                if (fabs(g[0] * n[0] + g[1] * n[1] + g[2] * n[2]) > 0.5)
                    continue;
                worst_rim = fmax(worst_rim, fabs(kb__mesh_sdf_eval_smooth(s, p, gs) - ex));
                n_rim++;
            }
        }
    for (int k = 0; k < 5000; k++) {
        double u[3], p[3], g[3];
        direction(&seed, u);
        if (u[2] < 0.6)
            continue; /* well inside the cap (its rim is at z ~ 0.5 R) */
        double rho = SPHERE_R + (2 * urand(&seed) - 1) * 1.0;
        for (int a = 0; a < 3; a++)
            p[a] = rho * u[a];
        worst_in = fmax(worst_in, fabs(kb__mesh_sdf_eval_smooth(s, p, g) - (rho - SPHERE_R)));
    }
    if (verbose())
        fprintf(stderr, "open cap, %zu triangles: %d points beyond its boundary, largest |smooth - exact| %.3e mm; "
                "inside the cap, error vs the true sphere %.3e mm\n", cap.n_triangles, n_rim, worst_rim, worst_in);
    assert_true(n_rim > 100);
    KB_ASSERT_RANGE(worst_rim, 0.0, 1e-9);
    KB_ASSERT_RANGE(worst_in, 0.0, 3e-4);
    kb__mesh_sdf_destroy(&s);
    kb_free(cap.triangles);
    kb_mesh_free(&sphere);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_sphere_accuracy),
        cmocka_unit_test(test_sphere_normal_continuity),
        cmocka_unit_test(test_box_sharp_edges),
        cmocka_unit_test(test_cylinder_creases),
        cmocka_unit_test(test_open_cap),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
