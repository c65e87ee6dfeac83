/* kb_report_plot.c - the plot engine: line plots on the OpenCV shim, one
 * style for every figure (white background, light grid at round ticks,
 * framed axes, units in the axis labels, a legend row under the title),
 * drawn at twice the output size and downsampled by area averaging, which
 * gives sharper anti-aliased lines and text than drawing at 1x. */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "kb_report_internal.h"

#define SCALE 2 /* drawing scale before the downsampling */

kb_rgb kb__palette(int i)
{
    static const kb_rgb okabe_ito[8] = {
        {0, 114, 178},   /* blue */
        {213, 94, 0},    /* vermillion */
        {0, 158, 115},   /* bluish green */
        {204, 121, 167}, /* reddish purple */
        {230, 159, 0},   /* orange */
        {86, 180, 233},  /* sky blue */
        {120, 120, 120}, /* grey */
        {0, 0, 0},       /* black */
    };
    return okabe_ito[((i % 8) + 8) % 8];
}

static const kb_rgb white = {255, 255, 255}, ink = {34, 34, 34}, frame = {90, 90, 90},
                    grid = {225, 225, 225}, band_colour = {0, 158, 115}, red = {200, 0, 0};

int kb__plotter_open(kb__plotter *p, const char *font_path, kb_error *err)
{
    memset(p, 0, sizeof *p);
    return kb_cv_font_open(font_path, &p->font, err);
}

void kb__plotter_close(kb__plotter *p) { kb_cv_font_destroy(&p->font); }

/* ------------------------------------------------------------ layout */

typedef struct axes {
    double x0, y0, x1, y1;  /* plot area in pixels (y0 top) */
    kb__ticks xt, yt;
} axes;

static double map_x(const axes *a, double x)
{
    return a->x0 + (x - a->xt.lo) / (a->xt.hi - a->xt.lo) * (a->x1 - a->x0);
}

static double map_y(const axes *a, double y)
{
    double t;
    if (a->yt.log)
        t = (log10(y) - log10(a->yt.lo)) / (log10(a->yt.hi) - log10(a->yt.lo));
    else
        t = (y - a->yt.lo) / (a->yt.hi - a->yt.lo);
    return a->y1 - t * (a->y1 - a->y0);
}

static int usable(const kb__panel *p, double x, double y)
{
    if (!isfinite(x) || !isfinite(y))
        return 0;
    if (p->log_y && !(y > 0))
        return 0;
    if (p->fix_x && (x < p->x_lo - 1e-9 || x > p->x_hi + 1e-9))
        return 0;
    return 1;
}

static void data_range(const kb__panel *p, double *xlo, double *xhi, double *ylo, double *yhi)
{
    *xlo = *ylo = INFINITY;
    *xhi = *yhi = -INFINITY;
    for (int s = 0; s < p->n_series; s++) {
        const kb__series *se = &p->series[s];
        for (int i = 0; i < se->n; i++) {
            double x = se->x[i], y = se->y[i];
            if (!usable(p, x, y))
                continue;
            *xlo = fmin(*xlo, x);
            *xhi = fmax(*xhi, x);
            *ylo = fmin(*ylo, y);
            *yhi = fmax(*yhi, y);
        }
    }
    for (int b = 0; b < p->n_bands; b++) {
        *ylo = fmin(*ylo, p->bands[b].y0);
        *yhi = fmax(*yhi, p->bands[b].y1);
    }
    if (p->fix_x) {
        *xlo = p->x_lo;
        *xhi = p->x_hi;
    }
    if (p->zero_y && !p->log_y) {
        *ylo = fmin(*ylo, 0.0);
        *yhi = fmax(*yhi, 0.0);
    }
    if (p->bars) {
        for (int i = 0; i < p->bars->n_groups * p->bars->n_bars; i++)
            if (isfinite(p->bars->values[i])) {
                *ylo = fmin(*ylo, p->bars->values[i]);
                *yhi = fmax(*yhi, p->bars->values[i]);
            }
        *ylo = fmin(*ylo, 0.0);
        *yhi = fmax(*yhi, 0.0);
        *xlo = -0.5;
        *xhi = p->bars->n_groups - 0.5;
    }
    if (!isfinite(*xlo)) { *xlo = 0; *xhi = 1; }
    if (!isfinite(*ylo)) { *ylo = p->log_y ? 1e-3 : 0; *yhi = 1; }
}

/* Text helpers (pixel sizes at the drawing scale). */
static int text_width(kb__plotter *pl, const char *s, int h)
{
    int w = 0, a = 0, d = 0;
    kb_error e = {0};
    if (kb_cv_text_size(pl->font, s, h, &w, &a, &d, &e))
        return (int)(0.6 * h * strlen(s));
    return w;
}

static int text(kb__plotter *pl, kb_cv_image *img, const char *s, double x, double y, int h,
                kb_rgb c, kb_cv_anchor anchor, int rot, kb_error *err)
{
    return kb_cv_text(img, pl->font, s, x, y, h, c, anchor, rot, err);
}

/* Draws the legend entries in a row (wrapping) starting at (x, y) within
 * width w; *height receives the height used. */
static int legend(kb__plotter *pl, kb_cv_image *img, const kb__panel *p, double x, double y,
                  double w, double *height, kb_error *err)
{
    const int h = 13 * SCALE;
    const double sample = 24.0 * SCALE, gap = 16.0 * SCALE, row_h = 19.0 * SCALE;
    double cx = x, cy = y;
    int any = 0;
    for (int k = 0; k < p->n_bands + p->n_series; k++) {
        const char *label;
        int is_band = k < p->n_bands;
        const kb__series *se = is_band ? NULL : &p->series[k - p->n_bands];
        label = is_band ? p->bands[k].label : se->label;
        if (!label)
            continue;
        double ew = sample + 6.0 * SCALE + text_width(pl, label, h);
        if (any && cx + ew > x + w) {
            cx = x;
            cy += row_h;
        }
        any = 1;
        {
            double my = cy + row_h / 2;
            if (is_band) {
                double r[8] = {cx, my - 5.0 * SCALE, cx + sample, my - 5.0 * SCALE,
                               cx + sample, my + 5.0 * SCALE, cx, my + 5.0 * SCALE};
                kb_cv_polygon_fill(img, r, 4, band_colour, 0.25);
            } else if (se->style == 3) {
                double r[8] = {cx + 6.0 * SCALE, my - 6.0 * SCALE, cx + sample - 6.0 * SCALE,
                               my - 6.0 * SCALE, cx + sample - 6.0 * SCALE, my + 6.0 * SCALE,
                               cx + 6.0 * SCALE, my + 6.0 * SCALE};
                kb_cv_polygon_fill(img, r, 4, kb__palette(se->colour), 1.0);
            } else if (se->style == 2) {
                kb_cv_circle(img, cx + sample / 2, my, 2.5 * SCALE, kb__palette(se->colour), -1);
            } else {
                double xy[4] = {cx, my, cx + sample, my};
                kb_cv_polyline(img, xy, 2, kb__palette(se->colour), 1.8 * SCALE,
                               se->style == 1 ? 5.0 * SCALE : 0.0);
            }
            KB_CALL(text(pl, img, label, cx + sample + 6.0 * SCALE, my, h, ink, KB_CV_LEFT_MIDDLE, 0,
                         err));
        }
        cx += ew + gap;
    }
    *height = any ? cy - y + row_h : 0.0;
    return KB_OK;
}

static void draw_series(kb_cv_image *img, const kb__panel *p, const axes *a, const kb__series *se)
{
    kb_rgb c = kb__palette(se->colour);
    if (se->style == 2) {
        for (int i = 0; i < se->n; i++)
            if (usable(p, se->x[i], se->y[i]))
                kb_cv_circle(img, map_x(a, se->x[i]), map_y(a, se->y[i]), 2.0 * SCALE, c, -1);
        return;
    }
    double buf[2 * 512];
    int i = 0;
    while (i < se->n) {
        while (i < se->n && !usable(p, se->x[i], se->y[i]))
            i++;
        /* one unbroken run, drawn in chunks that share their end points */
        int k = 0;
        while (i < se->n && usable(p, se->x[i], se->y[i])) {
            buf[2 * k] = map_x(a, se->x[i]);
            buf[2 * k + 1] = map_y(a, se->y[i]);
            k++;
            i++;
            if (k == 512) {
                kb_cv_polyline(img, buf, (size_t)k, c, 1.8 * SCALE, se->style == 1 ? 6.0 * SCALE : 0);
                buf[0] = buf[2 * (k - 1)];
                buf[1] = buf[2 * (k - 1) + 1];
                k = 1;
            }
        }
        if (k >= 2)
            kb_cv_polyline(img, buf, (size_t)k, c, 1.8 * SCALE, se->style == 1 ? 6.0 * SCALE : 0);
        else if (k == 1)
            kb_cv_circle(img, buf[0], buf[1], 1.5 * SCALE, c, -1);
    }
}

/* The bars of a grouped bar chart and the group labels under the axis. */
static int draw_bars(kb__plotter *pl, kb_cv_image *img, const kb__bars *b, const axes *a, int h_tick,
                     kb_error *err)
{
    const double width = 0.8 / (b->n_bars > 0 ? b->n_bars : 1); /* 80 % of a group is bars */
    double base = map_y(a, a->yt.lo > 0 ? a->yt.lo : a->yt.hi < 0 ? a->yt.hi : 0.0);
    for (int g = 0; g < b->n_groups; g++) {
        for (int k = 0; k < b->n_bars; k++) {
            double v = b->values[g * b->n_bars + k];
            if (!isfinite(v))
                continue;
            double x0 = map_x(a, g - 0.4 + k * width), x1 = map_x(a, g - 0.4 + (k + 1) * width);
            double top = map_y(a, v), lo = fmin(top, base), hi = fmax(top, base);
            if (hi - lo < 1.0 * SCALE) /* a zero bar stays visible as a line */
                hi = lo + 1.0 * SCALE;
            double r[8] = {x0 + 0.5 * SCALE, lo, x1 - 0.5 * SCALE, lo,
                           x1 - 0.5 * SCALE, hi, x0 + 0.5 * SCALE, hi};
            kb_cv_polygon_fill(img, r, 4, kb__palette(k), 1.0);
        }
        if (b->group_labels && b->group_labels[g])
            KB_CALL(text(pl, img, b->group_labels[g], map_x(a, g), a->y1 + 4.0 * SCALE, h_tick, ink,
                         KB_CV_CENTER_TOP, 0, err));
    }
    return KB_OK;
}

static int draw_panel(kb__plotter *pl, kb_cv_image *img, const kb__panel *p, double cx0, double cy0,
                      double cx1, double cy1, kb_error *err)
{
    const int h_title = 17 * SCALE, h_note = 13 * SCALE, h_tick = 13 * SCALE, h_label = 14 * SCALE;
    const double pad = 8.0 * SCALE;
    double y = cy0 + pad;
    if (p->title) {
        KB_CALL(text(pl, img, p->title, cx0 + pad, y, h_title, ink, KB_CV_LEFT_TOP, 0, err));
        y += h_title * 1.35;
    }
    if (p->note) {
        KB_CALL(text(pl, img, p->note, cx0 + pad, y, h_note, frame, KB_CV_LEFT_TOP, 0, err));
        y += h_note * 1.4;
    }
    double lh = 0.0;
    KB_CALL(legend(pl, img, p, cx0 + pad, y, cx1 - cx0 - 2 * pad, &lh, err));
    y += lh + 4.0 * SCALE;

    axes a;
    double xlo, xhi, ylo, yhi;
    data_range(p, &xlo, &xhi, &ylo, &yhi);
    kb__nice_ticks(xlo, xhi, 6, &a.xt);
    if (p->fix_x) { /* a fixed range is the axis, not rounded outwards */
        a.xt.lo = p->x_lo;
        a.xt.hi = p->x_hi;
    }
    if (p->bars) { /* categories: one unit per group */
        a.xt.lo = xlo;
        a.xt.hi = xhi;
        a.xt.n = 0;
    }
    if (p->log_y)
        kb__log_ticks(ylo, yhi, &a.yt);
    else
        kb__nice_ticks(ylo, yhi, 5, &a.yt);

    int wmax = 0;
    char lab[32];
    for (int i = 0; i < a.yt.n; i++) {
        kb__format_tick(&a.yt, a.yt.v[i], lab, sizeof lab);
        int w = text_width(pl, lab, h_tick);
        if (w > wmax)
            wmax = w;
    }
    a.x0 = cx0 + pad + h_label * 1.4 + wmax + 6.0 * SCALE;
    a.x1 = cx1 - pad - 6.0 * SCALE;
    a.y0 = y + 4.0 * SCALE;
    a.y1 = cy1 - pad - h_label * 1.3 - h_tick * 1.5;
    if (a.x1 - a.x0 < 40 || a.y1 - a.y0 < 40)
        KB_FAIL(err, KB_EINPUT, "plot '%s': figure too small for its panels", p->title ? p->title : "");

    kb_cv_rect(img, a.x0, a.y0, a.x1, a.y1, white, -1);
    for (int i = 0; i < p->n_bands; i++) {
        double b0 = map_y(&a, p->bands[i].y0), b1 = map_y(&a, p->bands[i].y1);
        double r[8] = {a.x0, b1, a.x1, b1, a.x1, b0, a.x0, b0};
        kb_cv_polygon_fill(img, r, 4, band_colour, 0.18);
    }
    for (int i = 0; i < a.xt.n; i++) {
        if (a.xt.v[i] < a.xt.lo - 1e-9 || a.xt.v[i] > a.xt.hi + 1e-9)
            continue;
        double x = map_x(&a, a.xt.v[i]);
        kb_cv_line(img, x, a.y0, x, a.y1, grid, 1.0 * SCALE);
        kb__format_tick(&a.xt, a.xt.v[i], lab, sizeof lab);
        KB_CALL(text(pl, img, lab, x, a.y1 + 4.0 * SCALE, h_tick, ink, KB_CV_CENTER_TOP, 0, err));
    }
    for (int i = 0; i < a.yt.n; i++) {
        double yy = map_y(&a, a.yt.v[i]);
        kb_cv_line(img, a.x0, yy, a.x1, yy, grid, 1.0 * SCALE);
        kb__format_tick(&a.yt, a.yt.v[i], lab, sizeof lab);
        KB_CALL(text(pl, img, lab, a.x0 - 5.0 * SCALE, yy, h_tick, ink, KB_CV_RIGHT_MIDDLE, 0, err));
    }
    if (!p->log_y && a.yt.lo < 0 && a.yt.hi > 0) {
        double y0 = map_y(&a, 0.0);
        kb_cv_line(img, a.x0, y0, a.x1, y0, (kb_rgb){170, 170, 170}, 1.0 * SCALE);
    }
    for (int s = 0; s < p->n_series; s++)
        draw_series(img, p, &a, &p->series[s]);
    if (p->bars)
        KB_CALL(draw_bars(pl, img, p->bars, &a, h_tick, err));
    kb_cv_rect(img, a.x0, a.y0, a.x1, a.y1, frame, 1.0 * SCALE);
    if (p->xlabel)
        KB_CALL(text(pl, img, p->xlabel, (a.x0 + a.x1) / 2, cy1 - pad, h_label, ink,
                     KB_CV_CENTER_BASELINE, 0, err));
    if (p->ylabel)
        KB_CALL(text(pl, img, p->ylabel, cx0 + pad, (a.y0 + a.y1) / 2, h_label, ink, KB_CV_LEFT_MIDDLE,
                     1, err));
    return KB_OK;
}

int kb__plot_draw(kb__plotter *pl, const kb__figure *f, kb_cv_image **out, kb_error *err)
{
    *out = NULL;
    KB_CHECK(err, f->n_panels >= 1 && f->n_panels <= KB__PLOT_MAX_PANELS && f->cols >= 1, KB_EINPUT,
             "plot: %d panels in %d columns (expected 1..%d panels)", f->n_panels, f->cols,
             KB__PLOT_MAX_PANELS);
    int W = f->width * SCALE, H = f->height * SCALE;
    kb_cv_image *big = NULL, *small = NULL;
    KB_CALL(kb_cv_image_create(W, H, white, &big, err));
    int rc = KB_OK;
    double top = 0.0;
    if (f->banner) {
        top = 20.0 * SCALE;
        KB_CALL_GOTO(rc, done, text(pl, big, f->banner, W - 8.0 * SCALE, 4.0 * SCALE, 13 * SCALE, red,
                                    KB_CV_RIGHT_TOP, 0, err));
    }
    int rows = (f->n_panels + f->cols - 1) / f->cols;
    double cw = (double)W / f->cols, ch = (H - top) / rows;
    for (int i = 0; i < f->n_panels; i++) {
        int r = i / f->cols, c = i % f->cols;
        KB_CALL_GOTO(rc, done, draw_panel(pl, big, &f->panels[i], c * cw, top + r * ch, (c + 1) * cw,
                                          top + (r + 1) * ch, err));
    }
    KB_CALL_GOTO(rc, done, kb_cv_image_create(f->width, f->height, white, &small, err));
    KB_CALL_GOTO(rc, done, kb_cv_image_resize(big, small, err));
done:
    kb_cv_image_destroy(&big);
    if (rc)
        kb_cv_image_destroy(&small);
    *out = small;
    return rc;
}

int kb__plot_write(kb__plotter *pl, const kb__figure *f, const char *path, kb_error *err)
{
    kb_cv_image *img = NULL;
    KB_CALL(kb__plot_draw(pl, f, &img, err));
    int rc = kb_cv_image_write_png(img, path, err);
    kb_cv_image_destroy(&img);
    return rc;
}
