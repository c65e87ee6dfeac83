/* kb_implant.c - builds the implant of a study (parametric or imported
 * components), its landmarks and the femoral distance field. */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "kb_geometry_internal.h"
#include "kb_log.h"
#include "kb_util.h"

#define KB__FIELD_H_PARAMETRIC_MM 0.25
#define KB__FIELD_H_MESH_MM 0.35
#define KB__FIELD_BAND_MM 3.0
#define KB__FIELD_THREADS 2

static double femur_sdf(const void *ctx, const double p[3], double grad[3])
{
    return kb__femur_distance(ctx, p, grad);
}

static void bbox(const double *v, size_t n, double lo[3], double hi[3])
{
    for (int a = 0; a < 3; a++) {
        lo[a] = INFINITY;
        hi[a] = -INFINITY;
    }
    for (size_t i = 0; i < n; i++)
        for (int a = 0; a < 3; a++) {
            lo[a] = fmin(lo[a], v[3 * i + a]);
            hi[a] = fmax(hi[a], v[3 * i + a]);
        }
}

/* Imported insert: articular = the top envelope (triangles facing up with
 * nothing above them); thickness = height above the base (kb__insert_base_z);
 * region by side of x = 0 outside |x| < 5 mm. */
static void imported_insert_cs(const void *ctx, const double c[3], double *thickness, int *region)
{
    const double *zmin = ctx;
    *thickness = c[2] - *zmin;
    *region = fabs(c[0]) < 5.0 ? KB_REGION_OTHER : (c[0] < 0 ? KB_REGION_MEDIAL : KB_REGION_LATERAL);
}

/* Imported patella: articular = triangles facing the femur (n_y < -0.5);
 * thickness = distance to the base plane (kb__patella_base; pegs beyond it
 * do not count). */
static void imported_patella_cs(const void *ctx, const double c[3], double *thickness, int *region)
{
    const double *ymax = ctx;
    *thickness = *ymax - c[1];
    *region = KB_REGION_PATELLA;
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

static int imported_surface(const kb_mesh *m, int axis, double sign, kb__cs_fn fn,
                            const double *ref, kb_contact_surface *cs, kb_error *err)
{
    unsigned char *art = kb_calloc(m->n_triangles + 1, 1);
    KB_CHECK(err, art, KB_EFAIL, "contact surface: out of memory");
    for (size_t t = 0; t < m->n_triangles; t++) {
        const double *a = m->vertices + 3 * m->triangles[3 * t];
        const double *b = m->vertices + 3 * m->triangles[3 * t + 1];
        const double *c = m->vertices + 3 * m->triangles[3 * t + 2];
        double u[3] = {b[0] - a[0], b[1] - a[1], b[2] - a[2]};
        double w[3] = {c[0] - a[0], c[1] - a[1], c[2] - a[2]};
        double n[3] = {u[1] * w[2] - u[2] * w[1], u[2] * w[0] - u[0] * w[2], u[0] * w[1] - u[1] * w[0]};
        double len = sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
        art[t] = len > 0 && sign * n[axis] / len > 0.5;
    }
    int rc = kb__contact_surface_from(m, art, fn, ref, cs, err);
    kb_free(art);
    return rc;
}

static int build_components(const kb_study *st, kb_implant *imp, const kb__femur_geom *g,
                            kb__mesh_sdf **msdf, size_t *n_art_femur, kb_error *err)
{
    const kb_design *d = &st->design;
    if (d->femur.file[0]) {
        KB_CALL(kb_mesh_import(&d->femur, &imp->femur, err));
        KB_CALL(kb__mesh_sdf_create(&imp->femur, msdf, err));
        *n_art_femur = 0;
    } else {
        KB_CALL(kb__build_femur(&imp->design, g, &imp->femur, n_art_femur, err));
    }
    if (d->insert.file[0]) {
        KB_CALL(kb_mesh_import(&d->insert, &imp->insert, err));
        double zb = kb__insert_base_z(st, &imp->insert);
        /* the elastic foundation needs the parametric design's articular
         * density (the contact zone of a conforming insert is a few dozen
         * triangles of a coarse CAD mesh): 1-to-4 splits until the top
         * envelope's mean triangle area is at most 1 / density */
        for (int round = 0; round < 3; round++) {
            unsigned char *tp = kb_calloc(imp->insert.n_triangles + 1, 1);
            KB_CHECK(err, tp, KB_EFAIL, "contact surface: out of memory");
            int r0 = kb__insert_top_envelope(&imp->insert, tp, err);
            double area = 0;
            size_t n_top = 0;
            for (size_t t = 0; r0 == KB_OK && t < imp->insert.n_triangles; t++)
                if (tp[t]) {
                    area += tri_area(&imp->insert, t);
                    n_top++;
                }
            kb_free(tp);
            KB_CALL(r0);
            if (n_top == 0 || area / n_top <= 1.0 / imp->design.articular_density_per_mm2)
                break;
            KB_CALL(kb__mesh_subdivide(&imp->insert, err));
        }
        unsigned char *top = kb_calloc(imp->insert.n_triangles + 1, 1);
        KB_CHECK(err, top, KB_EFAIL, "contact surface: out of memory");
        int rc = kb__insert_top_envelope(&imp->insert, top, err);
        if (rc == KB_OK)
            rc = kb__contact_surface_from(&imp->insert, top, imported_insert_cs, &zb,
                                          &imp->insert_surface, err);
        kb_free(top);
        KB_CALL(rc);
    } else {
        KB_CALL(kb__build_insert(&imp->design, g, &imp->insert, &imp->insert_surface, err));
    }
    if (d->patella.file[0]) {
        KB_CALL(kb_mesh_import(&d->patella, &imp->patella, err));
        double yb, centre[2], half_width, half_height;
        kb__patella_base(&imp->patella, &yb, centre, &half_width, &half_height);
        KB_CALL(imported_surface(&imp->patella, 1, -1.0, imported_patella_cs, &yb,
                                 &imp->patella_surface, err));
    } else {
        KB_CALL(kb__build_patella(&imp->design, &imp->patella, &imp->patella_surface, err));
    }
    return KB_OK;
}

static int build_field(kb_implant *imp, const kb__femur_geom *g, kb__mesh_sdf *msdf,
                       size_t n_art, kb_error *err)
{
    double lo[3], hi[3], band = KB__FIELD_BAND_MM;
    /* the articular grid's vertices come first in the parametric femur mesh */
    size_t nv = msdf || !n_art ? imp->femur.n_vertices : n_art;
    bbox(imp->femur.vertices, nv, lo, hi);
    for (int a = 0; a < 3; a++) {
        lo[a] -= band + 0.5;
        hi[a] += band + 0.5;
    }
    if (msdf)
        return kb__distance_build_ex(kb__mesh_sdf_eval_smooth, msdf, lo, hi, KB__FIELD_H_MESH_MM, band,
                                     KB__FIELD_THREADS, 1, &imp->femur_distance, err);
    return kb__distance_build(femur_sdf, g, lo, hi, KB__FIELD_H_PARAMETRIC_MM, band,
                              KB__FIELD_THREADS, &imp->femur_distance, err);
}

int kb_implant_create(const kb_study *study, kb_implant **out, kb_error *err)
{
    *out = NULL;
    kb_implant *imp = kb_calloc(1, sizeof *imp);
    KB_CHECK(err, imp, KB_EFAIL, "implant: out of memory");
    const kb_design *d = &study->design;
    imp->design = d->parametric;
    imp->parametric = !d->femur.file[0] && !d->insert.file[0] && !d->patella.file[0];
    kb__femur_geom g;
    kb__mesh_sdf *msdf = NULL;
    size_t n_art = 0;
    int rc = kb__femur_geom_init(&imp->design, &g, err);
    if (rc != KB_OK && !d->femur.file[0])
        goto fail;
    double t0 = kb_now();
    rc = build_components(study, imp, &g, &msdf, &n_art, err);
    if (rc != KB_OK)
        goto fail;
    double t1 = kb_now();
    rc = build_field(imp, &g, msdf, n_art, err);
    if (rc != KB_OK)
        goto fail;
    double t2 = kb_now();
    /* landmarks last: the mesh rules seat the patella on the distance field */
    if (imp->parametric)
        rc = kb__parametric_landmarks(study, &g, &imp->patella, &imp->landmarks, err);
    else
        rc = kb__mesh_landmarks(study, imp, err);
    if (rc != KB_OK)
        goto fail;
    kb_log_debug("implant: components %.2f s, distance field %.2f s, landmarks %.2f s",
                 t1 - t0, t2 - t1, kb_now() - t2);
    kb__mesh_sdf_destroy(&msdf);
    *out = imp;
    return KB_OK;
fail:
    kb__mesh_sdf_destroy(&msdf);
    kb_implant_destroy(&imp);
    return rc;
}

void kb_implant_destroy(kb_implant **p)
{
    if (!p || !*p)
        return;
    kb_implant *imp = *p;
    kb_mesh_free(&imp->femur);
    kb_mesh_free(&imp->insert);
    kb_mesh_free(&imp->patella);
    kb__contact_surface_free(&imp->insert_surface);
    kb__contact_surface_free(&imp->patella_surface);
    kb__distance_destroy(&imp->femur_distance);
    kb_free(imp);
    *p = NULL;
}

void kb_implant_condyle_lowest_point(const kb_implant *imp, int side, const double R[9],
                                     const double t_tibia[3], double out_T[3])
{
    const double *C = imp->landmarks.rotation_centre;
    kb__femur_geom g;
    if (imp->parametric && kb__femur_geom_init(&imp->design, &g, NULL) == KB_OK) {
        /* the parametric femur: analytic minimum along the crest line */
        double xc = imp->design.condyle_spacing_mm / 2;
        kb__crest_lowest(&g, side == KB_REGION_MEDIAL ? -xc : xc, R, t_tibia, out_T);
        return;
    }
    /* imported femur (or mixed design): over the femur vertices of that side */
    out_T[0] = out_T[1] = 0;
    out_T[2] = INFINITY;
    for (size_t v = 0; v < imp->femur.n_vertices; v++) {
        const double *x = imp->femur.vertices + 3 * v;
        if ((side == KB_REGION_MEDIAL) != (x[0] < 0))
            continue;
        double d[3] = {x[0] - C[0], x[1] - C[1], x[2] - C[2]}, p[3];
        for (int i = 0; i < 3; i++)
            p[i] = R[3 * i] * d[0] + R[3 * i + 1] * d[1] + R[3 * i + 2] * d[2] + C[i] - t_tibia[i];
        if (p[2] < out_T[2])
            memcpy(out_T, p, sizeof p);
    }
}

int kb_implant_export(const kb_implant *imp, const char *dir, const char *format, kb_error *err)
{
    KB_CHECK(err, format && (!strcmp(format, "stl") || !strcmp(format, "obj") || !strcmp(format, "ply")),
             KB_EINPUT, "mesh format '%s': expected stl, obj or ply", format ? format : "(null)");
    const kb_mesh *m[3] = {&imp->femur, &imp->insert, &imp->patella};
    const char *name[3] = {"femur", "insert", "patella"};
    for (int k = 0; k < 3; k++) {
        char path[4200];
        snprintf(path, sizeof path, "%s/%s.%s", dir, name[k], format);
        KB_CALL(kb_mesh_export(m[k], path, err));
    }
    return KB_OK;
}
