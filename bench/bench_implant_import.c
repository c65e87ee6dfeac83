/* bench_implant_import.c - building an imported implant: wall and CPU time of
 * kb_implant_create for a study with CAD meshes (default examples/gc4-implant.yaml,
 * the 80k-triangle GC4 femur) with the machine's CPU model and load; how far
 * the smooth (Phong) surface through the femur mesh's vertices, whose
 * distance the femur's field samples, lies from the faceted mesh (on the
 * articular surface, triangles facing away from the rotation centre, and
 * over the whole mesh); and the accuracy of the field against the function
 * it samples (kb__mesh_sdf_eval_smooth) at random points within 2 mm of the
 * articular surface, at the node spacing the implant uses and at others
 * (the parametric field's figure, from bench_distance, is the target).
 * Usage: bench_implant_import [STUDY] [N_POINTS] */
#define _POSIX_C_SOURCE 200809L
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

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

/* The CPU model (/proc/cpuinfo) and the load averages (/proc/loadavg). */
static void machine(char *model, size_t n_model, char *load, size_t n_load)
{
    snprintf(model, n_model, "unknown CPU");
    snprintf(load, n_load, "unknown");
    char line[256];
    FILE *f = fopen("/proc/cpuinfo", "r");
    while (f && fgets(line, sizeof line, f))
        if (!strncmp(line, "model name", 10) && strchr(line, ':')) {
            snprintf(model, n_model, "%s", strchr(line, ':') + 2);
            model[strcspn(model, "\n")] = 0;
            break;
        }
    if (f)
        fclose(f);
    f = fopen("/proc/loadavg", "r");
    double l[3];
    if (f && fscanf(f, "%lf %lf %lf", &l[0], &l[1], &l[2]) == 3)
        snprintf(load, n_load, "%.2f %.2f %.2f", l[0], l[1], l[2]);
    if (f)
        fclose(f);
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

static double angle_deg(const double a[3], const double b[3]);

/* Each vertex's sharpness: the largest angle (deg) between its
 * angle-weighted normal and the normals of its triangles (about half the
 * facets' angle on a smooth surface; 45 deg on a 90-degree crease). */
static double *vertex_sharpness(const kb_mesh *m)
{
    double *vn = kb_calloc(3 * m->n_vertices + 1, sizeof(double)), *fn = kb_malloc(3 * m->n_triangles * sizeof(double) + 1);
    double *sharp = kb_calloc(m->n_vertices + 1, sizeof(double));
    for (int pass = 0; pass < 2; pass++)
        for (size_t t = 0; t < m->n_triangles; t++) {
            const int32_t *tri = m->triangles + 3 * t;
            double *n = fn + 3 * t;
            if (pass == 0) {
                const double *a = m->vertices + 3 * tri[0], *b = m->vertices + 3 * tri[1], *c = m->vertices + 3 * tri[2];
                double e1[3] = {b[0] - a[0], b[1] - a[1], b[2] - a[2]}, e2[3] = {c[0] - a[0], c[1] - a[1], c[2] - a[2]};
                n[0] = e1[1] * e2[2] - e1[2] * e2[1], n[1] = e1[2] * e2[0] - e1[0] * e2[2], n[2] = e1[0] * e2[1] - e1[1] * e2[0];
                double l = sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
                for (int q = 0; q < 3; q++)
                    n[q] = l > 0 ? n[q] / l : 0;
            }
            for (int k = 0; k < 3; k++) {
                double *v = vn + 3 * tri[k];
                if (pass == 0) {
                    const double *o = m->vertices + 3 * tri[k], *x = m->vertices + 3 * tri[(k + 1) % 3],
                                 *y = m->vertices + 3 * tri[(k + 2) % 3];
                    double ex[3] = {x[0] - o[0], x[1] - o[1], x[2] - o[2]}, ey[3] = {y[0] - o[0], y[1] - o[1], y[2] - o[2]};
                    double ang = angle_deg(ex, ey);
                    for (int q = 0; q < 3; q++)
                        v[q] += ang * n[q];
                } else {
                    sharp[tri[k]] = fmax(sharp[tri[k]], angle_deg(v, n));
                }
            }
        }
    kb_free(vn);
    kb_free(fn);
    return sharp;
}

static double angle_deg(const double a[3], const double b[3])
{
    double c = a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
    double la = sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2]), lb = sqrt(b[0] * b[0] + b[1] * b[1] + b[2] * b[2]);
    return la > 0 && lb > 0 ? acos(fmax(-1.0, fmin(1.0, c / (la * lb)))) * 180.0 / 3.14159265358979323846 : 0.0;
}

/* How far the smooth (Phong) distance lies from the exact faceted one over
 * the triangles weighted by cum (cumulative areas): at n points on the
 * facets (the exact distance is 0 there, so |smooth| is the Phong surface's
 * offset from the facets) and at n points within 2 mm (the distance and the
 * angle between the two gradients). */
static void phong_vs_facets(const char *what, const kb_mesh *m, const double *cum, const kb__mesh_sdf *sdf,
                            long n)
{
    unsigned long long seed = 4242;
    double on_max = 0, on_sum2 = 0, near_max = 0, near_sum2 = 0, ang_max = 0, ang_sum2 = 0;
    double *offs = kb_malloc((size_t)n * sizeof(double) + 1);
    for (long k = 0; k < n; k++) {
        double p[3], gs[3], ge[3];
        near_point(m, cum, &seed, 0.0, p);
        double e = fabs(kb__mesh_sdf_eval_smooth(sdf, p, gs) - kb__mesh_sdf_eval(sdf, p, ge));
        on_max = fmax(on_max, e);
        on_sum2 += e * e;
        offs[k] = e;
        near_point(m, cum, &seed, 2.0, p);
        e = fabs(kb__mesh_sdf_eval_smooth(sdf, p, gs) - kb__mesh_sdf_eval(sdf, p, ge));
        near_max = fmax(near_max, e);
        near_sum2 += e * e;
        double a = angle_deg(gs, ge);
        ang_max = fmax(ang_max, a);
        ang_sum2 += a * a;
    }
    qsort(offs, (size_t)n, sizeof(double), cmp_double);
    printf("  Phong surface vs the faceted mesh, %s (%ld points): offset on the facets max %.2e mm, RMS %.2e mm, "
           "99.9th percentile %.2e mm; within 2 mm: distance difference max %.2e mm, RMS %.2e mm, "
           "normal angle max %.2f deg, RMS %.2f deg\n",
           what, n, on_max, sqrt(on_sum2 / (n ? n : 1)), n ? offs[(long)(0.999 * n)] : 0, near_max,
           sqrt(near_sum2 / (n ? n : 1)), ang_max, sqrt(ang_sum2 / (n ? n : 1)));
    kb_free(offs);
}

/* The box of the femur's vertices grown by 3.5 mm (the field's 3 mm band
 * and a margin), mm. */
static void femur_box(const kb_mesh *m, double lo[3], double hi[3])
{
    for (int a = 0; a < 3; a++)
        lo[a] = INFINITY, hi[a] = -INFINITY;
    for (size_t v = 0; v < m->n_vertices; v++)
        for (int a = 0; a < 3; a++) {
            lo[a] = fmin(lo[a], m->vertices[3 * v + a] - 3.5);
            hi[a] = fmax(hi[a], m->vertices[3 * v + a] + 3.5);
        }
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
    char model[128], load[64];
    machine(model, sizeof model, load, sizeof load);
    printf("kb_implant_create(%s): %.2f s wall, %.2f s CPU (2 threads); femur %zu triangles, "
           "insert %zu, patella %zu; field %zu nodes, %.0f MB\n",
           path, wall, cpu, imp->femur.n_triangles, imp->insert.n_triangles,
           imp->patella.n_triangles, kb__distance_nodes(imp->femur_distance),
           kb__distance_bytes(imp->femur_distance) / 1e6);
    printf("  machine: %s, %ld cores; load average (1, 5, 15 min) at the end of the build: %s\n", model,
           sysconf(_SC_NPROCESSORS_ONLN), load);
    if (!st.design.femur.file[0]) {
        kb_implant_destroy(&imp);
        return 0;
    }
    /* the Phong surface against the facets; the accuracy of the implant's own
     * field and of fields at other spacings */
    kb__mesh_sdf *sdf = NULL;
    if (kb__mesh_sdf_create(&imp->femur, &sdf, &err) != KB_OK) {
        fprintf(stderr, "bench_implant_import: %s\n", err.message);
        return 1;
    }
    const kb_mesh *m = &imp->femur;
    double *cum = kb_malloc(m->n_triangles * sizeof(double));
    double *cum_all = kb_malloc(m->n_triangles * sizeof(double));
    double *cum_smooth = kb_malloc(m->n_triangles * sizeof(double));
    double *cum_crease = kb_malloc(m->n_triangles * sizeof(double));
    double *sharp = vertex_sharpness(m);
    double acc = 0, acc_all = 0, acc_smooth = 0, acc_crease = 0;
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
        acc_all += 0.5 * len;
        cum_all[t] = acc_all;
        /* a crease triangle: one of its vertices sharper than 10 deg */
        const int32_t *tri = m->triangles + 3 * t;
        int crease = fmax(sharp[tri[0]], fmax(sharp[tri[1]], sharp[tri[2]])) > 10.0;
        acc_smooth += art && !crease ? 0.5 * len : 0;
        acc_crease += art && crease ? 0.5 * len : 0;
        cum_smooth[t] = acc_smooth;
        cum_crease[t] = acc_crease;
    }
    printf("  articular surface %.0f mm^2: %.0f mm^2 of triangles with every vertex within 10 deg of its triangles' "
           "normals (smooth), %.0f mm^2 touching a sharper vertex (crease); whole mesh %.0f mm^2\n",
           acc, acc_smooth, acc_crease, acc_all);
    phong_vs_facets("articular surface", m, cum, sdf, n_err);
    phong_vs_facets("articular surface, smooth triangles", m, cum_smooth, sdf, n_err);
    if (acc_crease > 0)
        phong_vs_facets("articular surface, crease triangles", m, cum_crease, sdf, n_err);
    phong_vs_facets("whole mesh (sharp CAD edges and flat cuts included)", m, cum_all, sdf, n_err);
    /* the Phong distance's cost: the implant's field (h = 0.35 mm, band 3
     * mm, this box) built from the exact distance instead */
    {
        double lo[3], hi[3];
        femur_box(m, lo, hi);
        kb_distance_field *fe = NULL;
        double t0 = kb_now(), c1 = cpu_now();
        if (kb__distance_build_ex(kb__mesh_sdf_eval, sdf, lo, hi, 0.35, 3.0, 2, 1, &fe, &err) != KB_OK) {
            fprintf(stderr, "bench_implant_import: %s\n", err.message);
            return 1;
        }
        double te = kb_now() - t0, ce = cpu_now() - c1;
        kb__distance_destroy(&fe);
        t0 = kb_now(), c1 = cpu_now();
        if (kb__distance_build_ex(kb__mesh_sdf_eval_smooth, sdf, lo, hi, 0.35, 3.0, 2, 1, &fe, &err) != KB_OK) {
            fprintf(stderr, "bench_implant_import: %s\n", err.message);
            return 1;
        }
        printf("  field at h = 0.35 mm over the whole femur's box: from the exact distance %.2f s wall, %.2f s CPU; "
               "from the Phong distance %.2f s wall, %.2f s CPU\n", te, ce, kb_now() - t0, cpu_now() - c1);
        kb__distance_destroy(&fe);
    }
    double spacing[3] = {0, 0.35, 0.5};
    for (int s = 0; s < 3; s++) {
        kb_distance_field *f = imp->femur_distance, *own = NULL;
        double tb = 0;
        if (spacing[s] > 0) {
            double lo[3], hi[3];
            femur_box(m, lo, hi);
            double t0 = kb_now();
            if (kb__distance_build_ex(kb__mesh_sdf_eval_smooth, sdf, lo, hi, spacing[s], 3.0, 2, 1, &own, &err) != KB_OK) {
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
            double sampled = kb__mesh_sdf_eval_smooth(sdf, p, g);
            if (!kb_distance_eval(f, p, &phi, g, NULL))
                continue;
            double e = fabs(phi - sampled);
            max_e = fmax(max_e, e);
            sum2 += e * e;
            errs[n_in++] = e;
        }
        qsort(errs, (size_t)n_in, sizeof(double), cmp_double);
        if (spacing[s] > 0)
            printf("  field at h = %.2f mm (build %.2f s wall): ", spacing[s], tb);
        else
            printf("  the implant's field: ");
        printf("error vs the function it samples (the Phong distance) within 2 mm of the articular surface (%ld points): max %.2e mm, RMS %.2e mm; median %.2e, 99th percentile %.2e, 99.9th %.2e mm\n",
               n_in, max_e, sqrt(sum2 / (n_in ? n_in : 1)), n_in ? errs[n_in / 2] : 0,
               n_in ? errs[(long)(0.99 * n_in)] : 0, n_in ? errs[(long)(0.999 * n_in)] : 0);
        kb_free(errs);
        kb__distance_destroy(&own);
    }
    kb_free(cum);
    kb_free(cum_all);
    kb_free(cum_smooth);
    kb_free(cum_crease);
    kb_free(sharp);
    kb__mesh_sdf_destroy(&sdf);
    kb_implant_destroy(&imp);
    return 0;
}
