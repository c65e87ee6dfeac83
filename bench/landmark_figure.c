/* landmark_figure.c - the figure of docs/geometry.md "Landmarks from
 * meshes": where the mesh rules put the landmarks on a design, drawn with
 * cairo over the component meshes at full extension (F = T), a sagittal
 * view (y anterior to the right, z up) and a coronal view (x lateral to
 * the right, z up). Patellar points (P) are drawn at the neutral patella.
 * Usage: landmark_figure STUDY OUT.png TITLE
 * (docs/img/landmarks-gc4.png: examples/gc4-implant.yaml; for the parametric
 * design, a study that reads its exported meshes back, so the rules run.) */
#include <cairo.h>
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "kb_geometry.h"
#include "kb_log.h"

#define W 1400
#define H 700
#define PANEL 680

typedef struct view {
    double ox, oy, scale; /* screen = (ox + scale u, oy - scale v) */
    int ax_u, ax_v;       /* model axes shown horizontally and vertically */
} view;

static void to_screen(const view *v, const double p[3], double *x, double *y)
{
    *x = v->ox + v->scale * p[v->ax_u];
    *y = v->oy - v->scale * p[v->ax_v];
}

static void draw_mesh(cairo_t *cr, const view *v, const kb_mesh *m, const double off[3], double r,
                      double g, double b)
{
    cairo_set_source_rgba(cr, r, g, b, 0.06);
    for (size_t t = 0; t < m->n_triangles; t++) {
        for (int k = 0; k < 3; k++) {
            const double *q = m->vertices + 3 * m->triangles[3 * t + k];
            double p[3] = {q[0] + off[0], q[1] + off[1], q[2] + off[2]}, x, y;
            to_screen(v, p, &x, &y);
            if (k == 0)
                cairo_move_to(cr, x, y);
            else
                cairo_line_to(cr, x, y);
        }
        cairo_close_path(cr);
        cairo_fill(cr);
    }
}

static void mark(cairo_t *cr, const view *v, const double p[3], const char *label, double r,
                 double g, double b, int right)
{
    double x, y;
    to_screen(v, p, &x, &y);
    cairo_set_source_rgb(cr, r, g, b);
    cairo_arc(cr, x, y, 5, 0, 2 * 3.14159265358979);
    cairo_fill(cr);
    cairo_set_source_rgb(cr, 0.1, 0.1, 0.1);
    cairo_set_font_size(cr, 13);
    cairo_text_extents_t te;
    cairo_text_extents(cr, label, &te);
    cairo_move_to(cr, right ? x + 8 : x - 8 - te.width, y - 6);
    cairo_show_text(cr, label);
}

int main(int argc, char **argv)
{
    if (argc != 4) {
        fprintf(stderr, "usage: landmark_figure STUDY OUT.png TITLE\n");
        return 2;
    }
    kb_log_set_level(KB_LOG_ERROR);
    static kb_study st;
    kb_error err = {0};
    kb_study_defaults(&st);
    kb_implant *imp = NULL;
    if (kb_study_load(argv[1], &st, &err) != KB_OK || kb_implant_create(&st, &imp, &err) != KB_OK) {
        fprintf(stderr, "landmark_figure: %s\n", err.message);
        return 1;
    }
    const kb_landmarks *lm = &imp->landmarks;
    cairo_surface_t *s = cairo_image_surface_create(CAIRO_FORMAT_RGB24, W, H);
    cairo_t *cr = cairo_create(s);
    cairo_set_source_rgb(cr, 1, 1, 1);
    cairo_paint(cr);
    double scale = 5.2, zero[3] = {0, 0, 0};
    view sag = {PANEL / 2.0 + 10, 400, scale, 1, 2}, cor = {PANEL + PANEL / 2.0 + 30, 400, scale, 0, 2};
    const view *views[2] = {&sag, &cor};
    const char *vname[2] = {"sagittal (y anterior ->, z up), medial side in front",
                            "coronal, seen from anterior (x lateral ->, z up)"};
    for (int k = 0; k < 2; k++) {
        const view *v = views[k];
        draw_mesh(cr, v, &imp->insert, zero, 0.1, 0.3, 0.8);
        draw_mesh(cr, v, &imp->femur, zero, 0.3, 0.3, 0.3);
        draw_mesh(cr, v, &imp->patella, lm->patella_origin, 0.8, 0.4, 0.1);
        cairo_set_source_rgb(cr, 0.2, 0.2, 0.2);
        cairo_set_font_size(cr, 14);
        cairo_move_to(cr, k ? PANEL + 40 : 20, 60);
        cairo_show_text(cr, vname[k]);
        /* landmarks (F = T at extension; P points at the neutral patella) */
        double pole[4][3];
        const double *pp[4] = {lm->pt_patella_medial, lm->pt_patella_lateral, lm->qt_patella_medial,
                               lm->qt_patella_lateral};
        for (int q = 0; q < 4; q++)
            for (int a = 0; a < 3; a++)
                pole[q][a] = pp[q][a] + lm->patella_origin[a];
        int sagv = k == 0;
        mark(cr, v, lm->rotation_centre, "C", 0.85, 0.1, 0.1, 1);
        mark(cr, v, lm->mcl_femur, sagv ? "epicondyles" : "MCL F", 0.1, 0.6, 0.1, !sagv ? 0 : 1);
        if (!sagv)
            mark(cr, v, lm->lcl_femur, "LCL F", 0.1, 0.6, 0.1, 1);
        mark(cr, v, lm->mcl_tibia, "MCL T", 0.1, 0.6, 0.6, 0);
        mark(cr, v, lm->lcl_tibia, "LCL T", 0.1, 0.6, 0.6, 1);
        mark(cr, v, lm->tubercle_medial, sagv ? "tubercle" : "", 0.6, 0.1, 0.6, 1);
        if (!sagv)
            mark(cr, v, lm->tubercle_lateral, "tubercle", 0.6, 0.1, 0.6, 1);
        mark(cr, v, pole[0], sagv ? "PT pole" : "", 0.9, 0.5, 0.0, 1);
        mark(cr, v, pole[2], sagv ? "QT pole" : "", 0.9, 0.5, 0.0, 1);
        if (!sagv) {
            mark(cr, v, pole[1], "PT", 0.9, 0.5, 0.0, 1);
            mark(cr, v, pole[3], "QT", 0.9, 0.5, 0.0, 1);
        }
        mark(cr, v, lm->patella_origin, "P origin", 0.9, 0.2, 0.5, sagv ? 0 : 1);
        mark(cr, v, lm->dish_lowest_medial, "", 0.1, 0.2, 0.9, 0);
        mark(cr, v, lm->dish_lowest_lateral, "", 0.1, 0.2, 0.9, 1);
        mark(cr, v, lm->condyle_lowest_medial, sagv ? "" : "dish, condyle lowest", 0.9, 0.8, 0.0, 0);
        mark(cr, v, lm->condyle_lowest_lateral, sagv ? "dish, condyle lowest" : "", 0.9, 0.8, 0.0, 1);
    }
    cairo_set_source_rgb(cr, 0, 0, 0);
    cairo_set_font_size(cr, 20);
    cairo_move_to(cr, 20, 30);
    cairo_show_text(cr, argv[3]);
    cairo_set_font_size(cr, 12);
    cairo_move_to(cr, 20, H - 15);
    cairo_show_text(cr, "grey: femoral component, blue: insert, orange: patellar button (neutral); "
                        "landmarks from the mesh rules of docs/geometry.md (kneebench geometry lists them)");
    int rc = cairo_surface_write_to_png(s, argv[2]) == CAIRO_STATUS_SUCCESS ? 0 : 1;
    cairo_destroy(cr);
    cairo_surface_destroy(s);
    kb_implant_destroy(&imp);
    return rc;
}
