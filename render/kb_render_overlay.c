/* kb_render_overlay.c - the 2D layer of every frame, drawn on the read-back
 * image through the OpenCV shim: titles, step information, key forces, the
 * SYNTHETIC LOADS and INCOMPLETE marks, colour bars, centre-of-pressure
 * and patella paths, orientation labels. */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "kb_render_internal.h"
#include "kb_util.h"

const kb_rgb kb__background = {28, 32, 40};
const kb_rgb kb__cop_colour[3] = {{236, 64, 160}, {40, 200, 255}, {255, 140, 40}};

static const kb_rgb white = {240, 242, 245};
static const kb_rgb grey = {160, 166, 176};
static const kb_rgb black = {0, 0, 0};
static const kb_rgb warn_bg = {200, 40, 40};
static const kb_rgb amber = {255, 190, 60};

typedef struct ctx {
    const kb_renderer *r;
    kb_cv_font *font;
    kb_cv_image *img;
    kb_error *err;
    int rc;
} ctx;

static void text(ctx *c, const char *s, double x, double y, double size, kb_rgb col, kb_cv_anchor a)
{
    if (c->rc)
        return;
    c->rc = kb_cv_text(c->img, c->font, s, x, y, (int)lround(size), col, a, 0, c->err);
}

static double vnorm(const double v[3]) { return sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]); }

/* A "nice" tick step (1, 2, 2.5, 5 x 10^k) giving at most max_ticks intervals. */
static double nice_step(double range, int max_ticks)
{
    double raw = range / max_ticks, p = pow(10, floor(log10(raw)));
    const double m[] = {1, 2, 2.5, 5, 10};
    for (int i = 0; i < 5; i++)
        if (m[i] * p >= raw)
            return m[i] * p;
    return 10 * p;
}

static void fmt_tick(char *buf, size_t n, double v, double step)
{
    int dec = step >= 1 ? 0 : (int)ceil(-log10(step) - 1e-9);
    if (step < 1 && fabs(step * pow(10, dec) - round(step * pow(10, dec))) > 1e-6)
        dec++;
    snprintf(buf, n, "%.*f", dec, v);
}

/* Vertical colour bar at the renderer's bar rectangle: 0 at the bottom, top
 * at the top; ticks and a two-line title. mark > 0 (the yield stress of the
 * vonmises bar) draws a line across the bar at that value labelled
 * "<mark_name> <value>" in place of the ticks it would overlap, or a note
 * under the bar when the value is above the top. */
static void colour_bar(ctx *c, kb_rgb (*cmap)(double), double top, const char *title,
                       const char *unit, int saturated, double mark, const char *mark_name, int iso)
{
    const kb_renderer *r = c->r;
    int x = r->bar_x, y = r->bar_y, w = r->bar_w, h = r->bar_h;
    double ts = r->text_px;
    int on_bar = mark > 0 && mark <= top * (1 + 1e-9);
    double y_mark = y + h - fmin(mark / top, 1.0) * h;
    text(c, title, x - 0.2 * w, y - 1.9 * ts, 0.9 * ts, white, KB_CV_LEFT_BASELINE);
    text(c, unit, x - 0.2 * w, y - 0.8 * ts, 0.9 * ts, grey, KB_CV_LEFT_BASELINE);
    for (int i = 0; i < h; i++) {
        double t = h > 1 ? 1.0 - (double)i / (h - 1) : 1.0; /* exactly 1 at the top, 0 at the bottom */
        kb_cv_rect(c->img, x, y + i, x + w, y + i + 1, cmap(t), 0);
    }
    kb_cv_rect(c->img, x - 0.5, y - 0.5, x + w + 0.5, y + h + 0.5, grey, 1);
    double step = nice_step(top, 6);
    if (iso) {
        /* the field views' iso-lines are at these ticks: the same line across the bar */
        for (int k = 1; k * step < top * (1 - 1e-9); k++) {
            double yy = y + h - k * step / top * h;
            kb_rgb lc = cmap(k * step / top), dark = {20, 20, 20}, light = {245, 245, 245};
            double lum = (0.2126 * lc.r + 0.7152 * lc.g + 0.0722 * lc.b) / 255.0;
            kb_cv_line(c->img, x, yy, x + w, yy, lum > 0.45 ? dark : light, 1);
        }
    }
    char buf[64];
    for (int k = 0; k * step <= top * (1 + 1e-9); k++) {
        double v = k * step, yy = y + h - v / top * h;
        kb_cv_line(c->img, x + w, yy, x + w + 0.35 * w, yy, grey, 1);
        if (top - v < 0.45 * step && top - v > 1e-9 * top)
            continue; /* too close to the top's own label */
        if (on_bar && fabs(yy - y_mark) < 0.9 * ts)
            continue; /* the mark's label is there */
        fmt_tick(buf, sizeof buf, v, step);
        text(c, buf, x + 1.6 * w, yy, 0.8 * ts, white, KB_CV_LEFT_MIDDLE);
    }
    if (top - floor(top / step + 1e-9) * step > 1e-9 * top) {
        /* the top is always labelled (it is the run's peak or the given scale) */
        snprintf(buf, sizeof buf, "%.3g", top);
        kb_cv_line(c->img, x + w, y, x + w + 0.35 * w, y, grey, 1);
        if (!(on_bar && fabs(y - y_mark) < 0.9 * ts))
            text(c, buf, x + 1.6 * w, y, 0.8 * ts, white, KB_CV_LEFT_MIDDLE);
    }
    double note_y = y + h + 1.3 * ts;
    if (saturated) {
        text(c, "saturated above", x - 0.2 * w, note_y, 0.7 * ts, amber, KB_CV_LEFT_BASELINE);
        note_y += 1.0 * ts;
    }
    if (iso) {
        fmt_tick(buf, sizeof buf, step, step);
        char line[96];
        snprintf(line, sizeof line, "iso-lines every %s %s", buf, unit);
        text(c, line, x - 0.2 * w, note_y, 0.7 * ts, grey, KB_CV_LEFT_BASELINE);
        note_y += 1.0 * ts;
    }
    if (on_bar) {
        /* a dark-outlined light line, wider than the bar, so it shows on any colour */
        kb_cv_line(c->img, x - 0.3 * w, y_mark, x + w + 0.35 * w, y_mark, black, 4);
        kb_cv_line(c->img, x - 0.3 * w, y_mark, x + w + 0.35 * w, y_mark, white, 2);
        snprintf(buf, sizeof buf, "%s %.3g", mark_name, mark);
        text(c, buf, x + 1.6 * w, y_mark, 0.8 * ts, amber, KB_CV_LEFT_MIDDLE);
    } else if (mark > 0) {
        snprintf(buf, sizeof buf, "%s %.3g %s", mark_name, mark, unit);
        text(c, buf, x - 0.2 * w, note_y, 0.7 * ts, amber, KB_CV_LEFT_BASELINE);
        text(c, "is above the scale", x - 0.2 * w, note_y + 0.9 * ts, 0.7 * ts, amber, KB_CV_LEFT_BASELINE);
    }
}

/* A polyline with a dark outline for contrast on any background. */
static void path(ctx *c, const double *xy, size_t n, kb_rgb col, double thick)
{
    if (n >= 2) {
        kb_cv_polyline(c->img, xy, n, black, thick + 2, 0);
        kb_cv_polyline(c->img, xy, n, col, thick, 0);
    }
    if (n >= 1) {
        kb_cv_circle(c->img, xy[2 * n - 2], xy[2 * n - 1], thick * 2.2 + 1, black, 0);
        kb_cv_circle(c->img, xy[2 * n - 2], xy[2 * n - 1], thick * 2.2, col, 0);
    }
}

/* Centre-of-pressure path of compartment k (0 medial, 1 lateral, 2 pf) for
 * steps 0..step with contact, projected by cam (points given in T, moved
 * into the camera's frame). xy: scratch of 2 * (step + 1). */
static void cop_path(ctx *c, const kb__camera *cam, int k, int step, double *xy)
{
    const kb_renderer *r = c->r;
    size_t n = 0;
    for (int s = 0; s <= step; s++) {
        const kb_step_state *st = &r->steps[s];
        if (!(st->area_mm2[k] > 0))
            continue;
        double m[16], p[3];
        kb__body_to_camera(r, cam, KB_BODY_INSERT, s, m); /* T -> camera frame */
        kb__mat4_apply(m, st->cop_mm[k], p);
        kb__project(cam, p, &xy[2 * n], &xy[2 * n + 1]);
        n++;
    }
    path(c, xy, n, kb__cop_colour[k], fmax(1.5, r->height / 400.0));
}

static void patella_path(ctx *c, const kb__camera *cam, int step, double *xy)
{
    const kb_renderer *r = c->r;
    for (int s = 0; s <= step; s++) {
        double m[16], p[3];
        kb__body_to_camera(r, cam, KB_BODY_PATELLA, s, m);
        kb__mat4_apply(m, r->patella_centre_P, p);
        kb__project(cam, p, &xy[2 * s], &xy[2 * s + 1]);
    }
    path(c, xy, (size_t)step + 1, kb__cop_colour[2], fmax(1.5, r->height / 400.0));
}

static void legend_item(ctx *c, double x, double y, kb_rgb col, const char *label, double *adv)
{
    double ts = c->r->text_px;
    kb_cv_line(c->img, x, y, x + 1.6 * ts, y, black, 5);
    kb_cv_line(c->img, x, y, x + 1.6 * ts, y, col, 3);
    text(c, label, x + 2.0 * ts, y, 0.8 * ts, white, KB_CV_LEFT_MIDDLE);
    int w = 0;
    if (!c->rc)
        c->rc = kb_cv_text_size(c->font, label, (int)lround(0.8 * ts), &w, NULL, NULL, c->err);
    *adv = 2.0 * ts + w + 1.2 * ts;
}

static const char *const titles[KB_VIEW_COUNT] = {
    "insert: contact pressure", "patellar button: contact pressure",
    "patella tracking (femoral frame)", "knee overview", "insert: von Mises stress"};

/* The insert views' orientation labels and centre-of-pressure legend. */
static void insert_labels(ctx *c, const kb__camera *cam)
{
    double ts = c->r->text_px, adv = 0, lx = cam->x + 0.5 * ts, ly = cam->y + cam->h + 0.75 * ts;
    text(c, "medial", cam->x + 0.3 * ts, cam->y + 0.5 * cam->h, 0.8 * ts, grey, KB_CV_LEFT_MIDDLE);
    text(c, "lateral", cam->x + cam->w - 0.3 * ts, cam->y + 0.5 * cam->h, 0.8 * ts, grey,
         KB_CV_RIGHT_MIDDLE);
    text(c, "anterior", cam->x + 0.5 * cam->w, cam->y + 0.2 * ts, 0.8 * ts, grey, KB_CV_CENTER_TOP);
    legend_item(c, lx, ly, kb__cop_colour[0], "medial centre of pressure", &adv);
    legend_item(c, lx + adv, ly, kb__cop_colour[1], "lateral centre of pressure", &adv);
}

int kb__overlay_static(const kb_renderer *r, int view, kb_cv_font *font, kb_cv_image *img,
                       kb_error *err)
{
    ctx c = {r, font, img, err, KB_OK};
    const kb_run_info *info = r->info;
    int W = r->width, H = r->height;
    double ts = r->text_px, x0 = 0.015 * W;
    char buf[512];

    snprintf(buf, sizeof buf, "%s  |  %s", info->cycle_name, titles[view]);
    text(&c, buf, x0, 1.25 * ts, 1.15 * ts, white, KB_CV_LEFT_BASELINE);
    if (info->synthetic) {
        const char *m = "SYNTHETIC LOADS";
        int tw = 0;
        double my = 0.6 * ts;
        if (!c.rc)
            c.rc = kb_cv_text_size(font, m, (int)lround(1.0 * ts), &tw, NULL, NULL, err);
        double bx1 = W - 0.6 * ts, bx0 = bx1 - tw - 1.2 * ts;
        kb_cv_rect(img, bx0, my, bx1, my + 1.7 * ts, warn_bg, 0);
        text(&c, m, 0.5 * (bx0 + bx1), my + 0.85 * ts, 1.0 * ts, white, KB_CV_CENTER_MIDDLE);
        text(&c, "stand-in loads, not measured data", W - 0.6 * ts, my + 2.45 * ts, 0.7 * ts, amber,
             KB_CV_RIGHT_BASELINE);
    }
    /* footer: provenance left, run status right */
    snprintf(buf, sizeof buf, "kneebench %s  |  study %s  |  loads %s", info->program_version,
             info->study_name, info->synthetic ? "synthetic stand-in" : info->load_source);
    text(&c, buf, x0, H - 0.6 * ts, 0.7 * ts, grey, KB_CV_LEFT_BASELINE);
    if (!r->complete || r->n_steps < info->n_steps + 1) {
        snprintf(buf, sizeof buf, "INCOMPLETE RUN: steps 0..%d of %d", r->n_steps - 1, info->n_steps);
        text(&c, buf, W - 0.6 * ts, H - 0.6 * ts, 0.8 * ts, amber, KB_CV_RIGHT_BASELINE);
    }

    const kb__camera *cam = &r->cam[view][0];
    int sat = r->peak_pressure_MPa > r->pressure_scale_MPa * (1 + 1e-9);
    int sat_pat = r->peak_patella_MPa > r->patella_scale_MPa * (1 + 1e-9);
    double adv = 0, lx = cam->x + 0.5 * ts, ly = cam->y + cam->h + 0.75 * ts;
    switch (view) {
    case KB_VIEW_INSERT:
        colour_bar(&c, kb_render_colormap, r->pressure_scale_MPa, "contact pressure", "MPa", sat, 0, NULL, 1);
        insert_labels(&c, cam);
        break;
    case KB_VIEW_VONMISES:
        /* the run's peak is the top: never saturated; the PE yield stress marked */
        colour_bar(&c, kb_render_stress_colormap, r->von_mises_scale_MPa, "von Mises stress", "MPa", 0,
                   r->yield_stress_MPa, "yield", 1);
        insert_labels(&c, cam);
        break;
    case KB_VIEW_PATELLA:
        colour_bar(&c, kb_render_colormap, r->patella_scale_MPa, "contact pressure", "MPa", sat_pat, 0, NULL, 1);
        text(&c, "medial", cam->x + 0.3 * ts, cam->y + 0.5 * cam->h, 0.8 * ts, grey, KB_CV_LEFT_MIDDLE);
        text(&c, "lateral", cam->x + cam->w - 0.3 * ts, cam->y + 0.5 * cam->h, 0.8 * ts, grey,
             KB_CV_RIGHT_MIDDLE);
        text(&c, "proximal", cam->x + 0.5 * cam->w, cam->y + 0.2 * ts, 0.8 * ts, grey, KB_CV_CENTER_TOP);
        text(&c, "articular surface seen from the femur", cam->x + 0.5 * cam->w, cam->y + cam->h,
             0.75 * ts, grey, KB_CV_CENTER_BASELINE);
        legend_item(&c, lx, ly, kb__cop_colour[2], "centre of pressure", &adv);
        break;
    case KB_VIEW_TRACKING:
        for (int p = 0; p < 2; p++) {
            const kb__camera *cp = &r->cam[view][p];
            text(&c, cp->title, cp->x + 0.5 * cp->w, cp->y + 0.2 * ts, 0.85 * ts, white, KB_CV_CENTER_TOP);
            /* lateral is on the viewer's left in both panels */
            text(&c, "lateral", cp->x + 0.3 * ts, cp->y + 0.5 * cp->h, 0.8 * ts, grey, KB_CV_LEFT_MIDDLE);
            text(&c, "medial", cp->x + cp->w - 0.3 * ts, cp->y + 0.5 * cp->h, 0.8 * ts, grey,
                 KB_CV_RIGHT_MIDDLE);
        }
        legend_item(&c, lx, ly, kb__cop_colour[2], "patella path (button centre)", &adv);
        break;
    default:
        colour_bar(&c, kb_render_force_colormap, r->force_scale_N, "tissue force", "N", 0, 0, NULL, 0);
        legend_item(&c, lx, ly, kb_render_force_colormap(0.6),
                    info->with_patella ? "patellar tendon, quadriceps (60 mm), MCL, LCL" : "MCL, LCL", &adv);
        break;
    }
    return c.rc;
}

/* The largest value of a per-face field (0 for none). */
static double field_max(const float *f, size_t n)
{
    float m = 0;
    for (size_t i = 0; f && i < n; i++)
        if (f[i] > m)
            m = f[i];
    return m;
}

int kb__overlay_step(const kb_renderer *r, int view, int step, kb_cv_font *font,
                     kb_cv_image *img, kb_error *err)
{
    ctx c = {r, font, img, err, KB_OK};
    const kb_run_info *info = r->info;
    const kb_step_state *s = &r->steps[step];
    int W = r->width;
    double ts = r->text_px, x0 = 0.015 * W;
    char buf[512];

    snprintf(buf, sizeof buf, "step %d / %d    %.1f %% of cycle    flexion %.1f\xc2\xb0    t = %.2f s",
             s->step, info->n_steps, s->cycle_pct, s->flexion_deg, s->time_s);
    text(&c, buf, x0, 2.55 * ts, 0.95 * ts, white, KB_CV_LEFT_BASELINE);
    double ftf = vnorm(s->F_tf), fm = vnorm(s->F_tf_medial), fl = vnorm(s->F_tf_lateral);
    double fpf = vnorm(s->F_pf);
    switch (view) {
    case KB_VIEW_INSERT:
        snprintf(buf, sizeof buf,
                 "F_tf %.0f N (medial %.0f N, lateral %.0f N)    p_max %.1f / %.1f MPa    area %.0f / %.0f mm\xc2\xb2",
                 ftf, fm, fl, s->p_max_MPa[0], s->p_max_MPa[1], s->area_mm2[0], s->area_mm2[1]);
        break;
    case KB_VIEW_VONMISES: {
        size_t n = info->n_insert_faces;
        double vm = field_max(s->insert_von_mises_MPa, n), eq = field_max(s->insert_eqps, n);
        snprintf(buf, sizeof buf,
                 "peak von Mises %.1f MPa (yield %.3g MPa)    peak equivalent plastic strain %.4f    F_tf %.0f N",
                 vm, r->yield_stress_MPa, eq, ftf);
        break;
    }
    case KB_VIEW_PATELLA:
        snprintf(buf, sizeof buf, "F_pf %.0f N    p_max %.1f MPa    mean %.1f MPa    area %.0f mm\xc2\xb2",
                 fpf, s->p_max_MPa[2], s->p_mean_MPa[2], s->area_mm2[2]);
        break;
    case KB_VIEW_TRACKING:
        snprintf(buf, sizeof buf,
                 "patella: shift %+.1f mm    tilt %+.1f\xc2\xb0    spin %+.1f\xc2\xb0    flexion %.1f\xc2\xb0    F_pf %.0f N",
                 s->patella_shift_mm, s->patella_tilt_deg, s->patella_spin_deg, s->patella_flexion_deg, fpf);
        break;
    default:
        if (info->with_patella)
            snprintf(buf, sizeof buf,
                     "patellar tendon %.0f N    quadriceps %.0f N    MCL %.0f N    LCL %.0f N    F_tf %.0f N",
                     s->F_patellar_tendon, s->F_quadriceps, s->F_mcl, s->F_lcl, ftf);
        else
            snprintf(buf, sizeof buf, "MCL %.0f N    LCL %.0f N    F_tf %.0f N (no-patella model)",
                     s->F_mcl, s->F_lcl, ftf);
        break;
    }
    text(&c, buf, x0, 3.75 * ts, 0.85 * ts, grey, KB_CV_LEFT_BASELINE);
    if (s->reason <= 0) {
        snprintf(buf, sizeof buf, "step not converged (%s)", kb_step_reason_name(s->reason));
        text(&c, buf, W - 0.6 * ts, 4.0 * ts, 0.8 * ts, amber, KB_CV_RIGHT_BASELINE);
    }

    double *xy = NULL;
    if (view != KB_VIEW_OVERVIEW) {
        xy = kb_malloc(sizeof(double) * 2 * ((size_t)r->n_steps + 1));
        KB_CHECK(err, xy != NULL, KB_EFAIL, "overlay: out of memory");
    }
    const kb__camera *cam = &r->cam[view][0];
    switch (view) {
    case KB_VIEW_INSERT:
    case KB_VIEW_VONMISES:
        cop_path(&c, cam, 0, step, xy);
        cop_path(&c, cam, 1, step, xy);
        break;
    case KB_VIEW_PATELLA:
        cop_path(&c, cam, 2, step, xy);
        break;
    case KB_VIEW_TRACKING:
        for (int p = 0; p < 2; p++)
            patella_path(&c, &r->cam[view][p], step, xy);
        break;
    default:
        break;
    }
    kb_free(xy);
    return c.rc;
}
