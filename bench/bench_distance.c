/* bench_distance.c - accuracy and speed of the femoral distance field of the
 * default parametric design: max/RMS error against the exact distance at
 * random points within 2 mm of the articular surface, ns per query (with and
 * without the Hessian), build time and memory. */
#define _POSIX_C_SOURCE 200809L
#include <math.h>
#include <stdio.h>
#include <stdlib.h>

#include "kb_geometry.h"
#include "kb_geometry_internal.h"
#include "kb_log.h"
#include "kb_util.h"

static double urand(unsigned long long *s)
{
    *s = *s * 6364136223846793005ULL + 1442695040888963407ULL;
    return (double)(*s >> 11) / 9007199254740992.0;
}

/* A random point within `within` mm of the articular patch (along its normal). */
static void near_point(const kb__femur_geom *g, unsigned long long *seed, double within, double p[3])
{
    double s = urand(seed) * g->sag.length;
    double sigma = (2 * urand(seed) - 1) * g->prof.half_length;
    double r = (2 * urand(seed) - 1) * within;
    double x, h, q[2], n[2], pt[3], grad[3];
    kb__profile_at(&g->prof, sigma, &x, &h);
    kb__sagittal_at(&g->sag, s, q, n);
    pt[0] = x;
    pt[1] = q[0] - h * n[0];
    pt[2] = q[1] - h * n[1];
    kb__femur_distance(g, pt, grad); /* the surface normal at that point */
    for (int a = 0; a < 3; a++)
        p[a] = pt[a] + r * grad[a];
}

int main(int argc, char **argv)
{
    long n_err = argc > 1 ? atol(argv[1]) : 200000, n_speed = argc > 2 ? atol(argv[2]) : 2000000;
    kb_study st;
    kb_study_defaults(&st);
    kb_error err = {0};
    kb_implant *imp = NULL;
    double t0 = kb_now();
    if (kb_implant_create(&st, &imp, &err) != KB_OK) {
        fprintf(stderr, "bench_distance: %s\n", err.message);
        return 1;
    }
    double t_create = kb_now() - t0;
    kb__femur_geom g;
    kb__femur_geom_init(&st.design.parametric, &g, NULL);
    /* the field alone (what kb_implant_create spends on it) */
    double lo[3] = {-36.5, -33.5, -4.0}, hi[3] = {36.5, 38.5, 63.5};
    kb_distance_field *f = NULL;
    t0 = kb_now();
    int rc = kb__distance_build((kb__sdf_fn)kb__femur_distance, &g, lo, hi, 0.25, 3.0, 2, &f, &err);
    double t_build = kb_now() - t0;
    if (rc != KB_OK) {
        fprintf(stderr, "bench_distance: %s\n", err.message);
        return 1;
    }
    unsigned long long seed = 12345;
    double max_err = 0, sum2 = 0, max_gerr = 0;
    for (long k = 0; k < n_err; k++) {
        double p[3], phi, grad[3], ge[3];
        near_point(&g, &seed, 2.0, p);
        double exact = kb_parametric_femur_distance(&st.design.parametric, p, ge);
        kb_distance_eval(imp->femur_distance, p, &phi, grad, NULL);
        double e = fabs(phi - exact);
        max_err = fmax(max_err, e);
        sum2 += e * e;
        double gd = sqrt((grad[0] - ge[0]) * (grad[0] - ge[0]) + (grad[1] - ge[1]) * (grad[1] - ge[1]) +
                         (grad[2] - ge[2]) * (grad[2] - ge[2]));
        max_gerr = fmax(max_gerr, gd);
    }
    /* speed: a fixed set of near points, cycled */
    enum { NP = 65536 };
    static double pts[NP][3];
    for (int k = 0; k < NP; k++)
        near_point(&g, &seed, 2.0, pts[k]);
    double acc = 0, phi, grad[3], hess[9];
    t0 = kb_now();
    for (long k = 0; k < n_speed; k++) {
        kb_distance_eval(imp->femur_distance, pts[k & (NP - 1)], &phi, grad, hess);
        acc += phi + hess[4];
    }
    double ns_hess = (kb_now() - t0) / n_speed * 1e9;
    t0 = kb_now();
    for (long k = 0; k < n_speed; k++) {
        kb_distance_eval(imp->femur_distance, pts[k & (NP - 1)], &phi, grad, NULL);
        acc += phi + grad[0];
    }
    double ns_grad = (kb_now() - t0) / n_speed * 1e9;
    /* solver-like access: the insert's contact centroids in mesh order, at
     * a sequence of slightly different poses (coherent memory access) */
    const kb_contact_surface *cs = &imp->insert_surface;
    long n_sweep = 0;
    t0 = kb_now();
    for (int r = 0; n_sweep < n_speed; r++)
        for (size_t i = 0; i < cs->n; i++, n_sweep++) {
            double p[3] = {cs->centroid[3 * i], cs->centroid[3 * i + 1] - 0.01 * (r % 100),
                           cs->centroid[3 * i + 2] + 0.3};
            kb_distance_eval(imp->femur_distance, p, &phi, grad, hess);
            acc += phi + hess[0];
        }
    double ns_sweep = (kb_now() - t0) / n_sweep * 1e9;
    t0 = kb_now();
    for (long k = 0; k < n_speed / 10; k++) {
        double gg[3];
        acc += kb__femur_distance(&g, pts[k & (NP - 1)], gg);
    }
    double ns_exact = (kb_now() - t0) / (n_speed / 10) * 1e9;
    printf("distance field of the default parametric femur (h = 0.25 mm, band 3 mm, 2 threads)\n");
    printf("  error within 2 mm of the surface (%ld points): max %.2e mm, RMS %.2e mm; max |grad error| %.2e\n",
           n_err, max_err, sqrt(sum2 / n_err), max_gerr);
    printf("  query at uniformly random points (cache-cold): %.1f ns with gradient, %.1f ns with gradient + Hessian (%ld queries each); exact analytic %.1f ns\n",
           ns_grad, ns_hess, n_speed, ns_exact);
    printf("  query in a solver-like sweep over the insert contact centroids: %.1f ns with gradient + Hessian (%ld queries)\n",
           ns_sweep, n_sweep);
    printf("  build: %.3f s (field alone), kb_implant_create total %.3f s\n", t_build, t_create);
    printf("  memory: %.1f MB, %zu nodes stored\n", kb__distance_bytes(f) / 1e6, kb__distance_nodes(f));
    printf("  meshes: femur %zu triangles, insert %zu, patella %zu (checksum %g)\n",
           imp->femur.n_triangles, imp->insert.n_triangles, imp->patella.n_triangles, acc * 0);
    kb__distance_destroy(&f);
    kb_implant_destroy(&imp);
    return 0;
}
