/* bench_implant_import.c - building an imported implant: wall and CPU time of
 * kb_implant_create for a study with CAD meshes (default examples/gc4-implant.yaml,
 * the 80k-triangle GC4 femur), and the accuracy of the mesh femur's distance
 * field against the exact mesh distance at random points within 2 mm of the
 * articular surface (triangles facing away from the rotation centre), at the node spacing the implant uses and at others (the
 * parametric field's figure, from bench_distance, is the target).
 * Usage: bench_implant_import [STUDY] [N_POINTS] */
#define _POSIX_C_SOURCE 200809L
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

#include "kb_geometry.h"
#include "kb_geometry_internal.h"
#include "kb_log.h"
#include "kb_util.h"

static double cpu_now(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
    return ts.tv_sec + 1e-9 * ts.tv_nsec;
}

static int cmp_double(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return x < y ? -1 : (x > y ? 1 : 0);
}

static double urand(unsigned long long *s)
{
    *s = *s * 6364136223846793005ULL + 1442695040888963407ULL;
    return (double)(*s >> 11) / 9007199254740992.0;
}

/* A random point within `within` mm of the mesh surface: a triangle by
 * area, a uniform point on it, offset along its normal. */
static void near_point(const kb_mesh *m, const double *cum_area, unsigned long long *seed,
                       double within, double p[3])
{
    double u = urand(seed) * cum_area[m->n_triangles - 1];
    size_t lo = 0, hi = m->n_triangles - 1;
    while (lo < hi) {
        size_t mid = (lo + hi) / 2;
        if (cum_area[mid] < u)
            lo = mid + 1;
        else
            hi = mid;
    }
    const double *a = m->vertices + 3 * m->triangles[3 * lo];
    const double *b = m->vertices + 3 * m->triangles[3 * lo + 1];
    const double *c = m->vertices + 3 * m->triangles[3 * lo + 2];
    double r1 = urand(seed), r2 = urand(seed);
    if (r1 + r2 > 1)
        r1 = 1 - r1, r2 = 1 - r2;
    double e1[3] = {b[0] - a[0], b[1] - a[1], b[2] - a[2]}, e2[3] = {c[0] - a[0], c[1] - a[1], c[2] - a[2]};
    double n[3] = {e1[1] * e2[2] - e1[2] * e2[1], e1[2] * e2[0] - e1[0] * e2[2], e1[0] * e2[1] - e1[1] * e2[0]};
    double len = sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
    double off = (2 * urand(seed) - 1) * within;
    for (int k = 0; k < 3; k++)
        p[k] = a[k] + r1 * e1[k] + r2 * e2[k] + off * n[k] / len;
}

int main(int argc, char **argv)
{
    const char *path = argc > 1 ? argv[1] : "examples/gc4-implant.yaml";
    long n_err = argc > 2 ? atol(argv[2]) : 100000;
    kb_log_set_level(KB_LOG_ERROR);
    static kb_study st;
    kb_error err = {0};
    kb_study_defaults(&st);
    if (kb_study_load(path, &st, &err) != KB_OK) {
        fprintf(stderr, "bench_implant_import: %s\n", err.message);
        return 1;
    }
    kb_implant *imp = NULL;
    double w0 = kb_now(), c0 = cpu_now();
    if (kb_implant_create(&st, &imp, &err) != KB_OK) {
        fprintf(stderr, "bench_implant_import: %s\n", err.message);
        return 1;
    }
    double wall = kb_now() - w0, cpu = cpu_now() - c0;
    printf("kb_implant_create(%s): %.2f s wall, %.2f s CPU (2 threads); femur %zu triangles, "
           "insert %zu, patella %zu; field %zu nodes, %.0f MB\n",
           path, wall, cpu, imp->femur.n_triangles, imp->insert.n_triangles,
           imp->patella.n_triangles, kb__distance_nodes(imp->femur_distance),
           kb__distance_bytes(imp->femur_distance) / 1e6);
    if (!st.design.femur.file[0]) {
        kb_implant_destroy(&imp);
        return 0;
    }
    /* accuracy of the implant's own field and of fields at other spacings */
    kb__mesh_sdf *sdf = NULL;
    if (kb__mesh_sdf_create(&imp->femur, &sdf, &err) != KB_OK) {
        fprintf(stderr, "bench_implant_import: %s\n", err.message);
        return 1;
    }
    const kb_mesh *m = &imp->femur;
    double *cum = kb_malloc(m->n_triangles * sizeof(double));
    double acc = 0;
    for (size_t t = 0; t < m->n_triangles; t++) {
        const double *a = m->vertices + 3 * m->triangles[3 * t];
        const double *b = m->vertices + 3 * m->triangles[3 * t + 1];
        const double *c = m->vertices + 3 * m->triangles[3 * t + 2];
        double e1[3] = {b[0] - a[0], b[1] - a[1], b[2] - a[2]}, e2[3] = {c[0] - a[0], c[1] - a[1], c[2] - a[2]};
        double n[3] = {e1[1] * e2[2] - e1[2] * e2[1], e1[2] * e2[0] - e1[0] * e2[2], e1[0] * e2[1] - e1[1] * e2[0]};
        double len = sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]), d[3];
        /* articular: the outer surface, facing away from the rotation centre
         * (the bone-side cuts face it) */
        const double *C = imp->landmarks.rotation_centre;
        for (int k = 0; k < 3; k++)
            d[k] = (a[k] + b[k] + c[k]) / 3 - C[k];
        double dl = sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
        int art = len > 0 && (d[0] * n[0] + d[1] * n[1] + d[2] * n[2]) / (dl * len) > 0.8;
        acc += art ? 0.5 * len : 0;
        cum[t] = acc;
    }
    double spacing[3] = {0, 0.35, 0.5};
    for (int s = 0; s < 3; s++) {
        kb_distance_field *f = imp->femur_distance, *own = NULL;
        double tb = 0;
        if (spacing[s] > 0) {
            double lo[3], hi[3];
            for (int a = 0; a < 3; a++)
                lo[a] = INFINITY, hi[a] = -INFINITY;
            for (size_t v = 0; v < m->n_vertices; v++)
                for (int a = 0; a < 3; a++) {
                    lo[a] = fmin(lo[a], m->vertices[3 * v + a] - 3.5);
                    hi[a] = fmax(hi[a], m->vertices[3 * v + a] + 3.5);
                }
            double t0 = kb_now();
            if (kb__distance_build_ex(kb__mesh_sdf_eval, sdf, lo, hi, spacing[s], 3.0, 2, 1, &own, &err) != KB_OK) {
                fprintf(stderr, "bench_implant_import: %s\n", err.message);
                return 1;
            }
            tb = kb_now() - t0;
            f = own;
        }
        unsigned long long seed = 777;
        double max_e = 0, sum2 = 0;
        long n_in = 0;
        double *errs = kb_malloc((size_t)n_err * sizeof(double) + 1);
        for (long k = 0; k < n_err; k++) {
            double p[3], g[3], phi;
            near_point(m, cum, &seed, 2.0, p);
            double exact = kb__mesh_sdf_eval(sdf, p, g);
            if (!kb_distance_eval(f, p, &phi, g, NULL))
                continue;
            double e = fabs(phi - exact);
            max_e = fmax(max_e, e);
            sum2 += e * e;
            errs[n_in++] = e;
        }
        qsort(errs, (size_t)n_in, sizeof(double), cmp_double);
        if (spacing[s] > 0)
            printf("  field at h = %.2f mm (build %.2f s wall): ", spacing[s], tb);
        else
            printf("  the implant's field: ");
        printf("error vs the exact mesh distance within 2 mm of the articular surface (%ld points): max %.2e mm, RMS %.2e mm; median %.2e, 99th percentile %.2e, 99.9th %.2e mm\n",
               n_in, max_e, sqrt(sum2 / (n_in ? n_in : 1)), n_in ? errs[n_in / 2] : 0,
               n_in ? errs[(long)(0.99 * n_in)] : 0, n_in ? errs[(long)(0.999 * n_in)] : 0);
        kb_free(errs);
        kb__distance_destroy(&own);
    }
    kb_free(cum);
    kb__mesh_sdf_destroy(&sdf);
    kb_implant_destroy(&imp);
    return 0;
}
