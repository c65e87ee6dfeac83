/* kb_report_plot.c - the plot engine: line plots and bar charts drawn with
 * cairo as vectors, one style for every figure (white background, light grid
 * at round ticks, framed axes, units in the axis labels, a legend row under
 * the title). A figure is drawn straight into an SVG (the HTML's), a PDF or a
 * PNG file, or recorded (a cairo recording surface) and replayed into the
 * report's PDF as vector paths. Sizes are in pixels of the figure's
 * width x height box (CSS pixels in the SVG, scaled to the text width in
 * the PDF). Text is drawn with the report's TrueType font. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <cairo-pdf.h>
#include <cairo-svg.h>
#include <cairo.h>

#include "kb_report_internal.h"

#define DEFAULT_FONT "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf"
#define PI 3.14159265358979323846

kb__rgb kb__palette(int i)
{
    static const kb__rgb okabe_ito[8] = {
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

static const kb__rgb white = {255, 255, 255}, ink = {34, 34, 34}, frame = {90, 90, 90},
                     grid = {225, 225, 225}, band_colour = {0, 158, 115}, red = {200, 0, 0},
                     zero_line = {170, 170, 170};

int kb__plotter_open(kb__plotter *p, const char *font_path, kb_error *err)
{
    memset(p, 0, sizeof *p);
    return kb__font_face_open(font_path ? font_path : DEFAULT_FONT, &p->face, err);
}

void kb__plotter_close(kb__plotter *p)
{
    if (p->face)
        cairo_font_face_destroy(p->face);
    p->face = NULL;
}

/* ------------------------------------------------------------ drawing */

static void source(cairo_t *cr, kb__rgb c, double alpha)
{
    cairo_set_source_rgba(cr, c.r / 255.0, c.g / 255.0, c.b / 255.0, alpha);
}

/* A polyline of n xy pairs, width w, dashed with dash-long dashes and gaps
 * (dash 0: solid). */
static void polyline(cairo_t *cr, const double *xy, int n, kb__rgb c, double w, double dash)
{
    if (n < 2)
        return;
    cairo_move_to(cr, xy[0], xy[1]);
    for (int i = 1; i < n; i++)
        cairo_line_to(cr, xy[2 * i], xy[2 * i + 1]);
    source(cr, c, 1.0);
    cairo_set_line_width(cr, w);
    cairo_set_line_join(cr, CAIRO_LINE_JOIN_ROUND);
    cairo_set_line_cap(cr, dash > 0 ? CAIRO_LINE_CAP_BUTT : CAIRO_LINE_CAP_ROUND);
    cairo_set_dash(cr, &dash, dash > 0 ? 1 : 0, 0.0);
    cairo_stroke(cr);
    cairo_set_dash(cr, NULL, 0, 0.0);
}

static void line(cairo_t *cr, double x0, double y0, double x1, double y1, kb__rgb c, double w)
{
    double xy[4] = {x0, y0, x1, y1};
    polyline(cr, xy, 2, c, w, 0.0);
}

/* A rectangle, filled with colour c at alpha (w <= 0) or outlined with width w. */
static void rect(cairo_t *cr, double x0, double y0, double x1, double y1, kb__rgb c, double alpha,
                 double w)
{
    cairo_rectangle(cr, x0, y0, x1 - x0, y1 - y0);
    source(cr, c, alpha);
    if (w > 0) {
        cairo_set_line_width(cr, w);
        cairo_set_line_join(cr, CAIRO_LINE_JOIN_MITER);
        cairo_stroke(cr);
    } else {
        cairo_fill(cr);
    }
}

static void dot(cairo_t *cr, double x, double y, double r, kb__rgb c)
{
    cairo_new_sub_path(cr);
    cairo_arc(cr, x, y, r, 0.0, 2 * PI);
    source(cr, c, 1.0);
    cairo_fill(cr);
}

/* Text anchors: where (x, y) sits on the text's box. */
typedef enum anchor {
    LEFT_TOP, CENTER_TOP, RIGHT_TOP, LEFT_MIDDLE, RIGHT_MIDDLE, CENTER_BASELINE
} anchor;

static void font(kb__plotter *pl, cairo_t *cr, double size)
{
    cairo_set_font_face(cr, pl->face);
    cairo_set_font_size(cr, size);
}

static double text_width(kb__plotter *pl, cairo_t *cr, const char *s, double size)
{
    cairo_text_extents_t te;
    font(pl, cr, size);
    cairo_text_extents(cr, s, &te);
    return te.x_advance;
}

/* Draws UTF-8 text of font size `size` (px) anchored at (x, y). rotate = 1
 * turns it 90 degrees counter-clockwise (y-axis labels), anchored the same
 * way on the turned box. The glyphs are filled outlines (vector paths). */
static void text(kb__plotter *pl, cairo_t *cr, const char *s, double x, double y, double size,
                 kb__rgb c, anchor a, int rotate)
{
    cairo_font_extents_t fe;
    font(pl, cr, size);
    cairo_font_extents(cr, &fe);
    double w = text_width(pl, cr, s, size);
    /* across: offset of the baseline from y (or x when turned), along: of the text start */
    double across = a == LEFT_TOP || a == CENTER_TOP || a == RIGHT_TOP ? fe.ascent
                    : a == CENTER_BASELINE                            ? 0.0
                                                                      : (fe.ascent - fe.descent) / 2;
    double along = a == LEFT_TOP || a == LEFT_MIDDLE ? 0.0 : a == RIGHT_TOP || a == RIGHT_MIDDLE ? -w : -w / 2;
    cairo_save(cr);
    cairo_translate(cr, x, y);
    if (rotate) {
        /* turned: "left" is the box's x extent, where the glyph tops point */
        cairo_rotate(cr, -PI / 2);
        double v = a == LEFT_TOP || a == LEFT_MIDDLE ? fe.ascent : a == RIGHT_TOP || a == RIGHT_MIDDLE ? -fe.descent
                                                                                                   : (fe.ascent - fe.descent) / 2;
        double u = a == LEFT_MIDDLE || a == RIGHT_MIDDLE ? -w / 2 : a == CENTER_BASELINE ? 0.0 : -w;
        cairo_move_to(cr, u, v);
    } else {
        cairo_move_to(cr, along, across);
    }
    source(cr, c, 1.0);
    cairo_text_path(cr, s);
    cairo_fill(cr);
    cairo_restore(cr);
}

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

/* Draws the legend entries in a row (wrapping) starting at (x, y) within
 * width w; returns the height used. */
static double legend(kb__plotter *pl, cairo_t *cr, const kb__panel *p, double x, double y, double w)
{
    const double h = 13, sample = 24, gap = 16, row_h = 19;
    double cx = x, cy = y;
    int any = 0;
    for (int k = 0; k < p->n_bands + p->n_series; k++) {
        int is_band = k < p->n_bands;
        const kb__series *se = is_band ? NULL : &p->series[k - p->n_bands];
        const char *label = is_band ? p->bands[k].label : se->label;
        if (!label)
            continue;
        double ew = sample + 6 + text_width(pl, cr, label, h);
        if (any && cx + ew > x + w) {
            cx = x;
            cy += row_h;
        }
        any = 1;
        double my = cy + row_h / 2;
        if (is_band)
            rect(cr, cx, my - 5, cx + sample, my + 5, band_colour, 0.25, 0);
        else if (se->style == 3)
            rect(cr, cx + 6, my - 6, cx + sample - 6, my + 6, kb__palette(se->colour), 1.0, 0);
        else if (se->style == 2)
            dot(cr, cx + sample / 2, my, 2.5, kb__palette(se->colour));
        else {
            double xy[4] = {cx, my, cx + sample, my};
            polyline(cr, xy, 2, kb__palette(se->colour), 1.8, se->style == 1 ? 5.0 : 0.0);
        }
        text(pl, cr, label, cx + sample + 6, my, h, ink, LEFT_MIDDLE, 0);
        cx += ew + gap;
    }
    return any ? cy - y + row_h : 0.0;
}

/* A series as one path per unbroken run of usable points (NaN breaks the
 * line), or dots (style 2); a lone point is a dot. */
static void draw_series(cairo_t *cr, const kb__panel *p, const axes *a, const kb__series *se)
{
    kb__rgb c = kb__palette(se->colour);
    if (se->style == 2) {
        for (int i = 0; i < se->n; i++)
            if (usable(p, se->x[i], se->y[i]))
                dot(cr, map_x(a, se->x[i]), map_y(a, se->y[i]), 2.0, c);
        return;
    }
    int i = 0;
    while (i < se->n) {
        while (i < se->n && !usable(p, se->x[i], se->y[i]))
            i++;
        int first = i;
        while (i < se->n && usable(p, se->x[i], se->y[i])) {
            double x = map_x(a, se->x[i]), y = map_y(a, se->y[i]);
            if (i == first)
                cairo_move_to(cr, x, y);
            else
                cairo_line_to(cr, x, y);
            i++;
        }
        if (i - first == 1) {
            cairo_new_path(cr);
            dot(cr, map_x(a, se->x[first]), map_y(a, se->y[first]), 1.5, c);
        } else if (i - first >= 2) {
            double dash = se->style == 1 ? 6.0 : 0.0;
            source(cr, c, 1.0);
            cairo_set_line_width(cr, 1.8);
            cairo_set_line_join(cr, CAIRO_LINE_JOIN_ROUND);
            cairo_set_line_cap(cr, dash > 0 ? CAIRO_LINE_CAP_BUTT : CAIRO_LINE_CAP_ROUND);
            cairo_set_dash(cr, &dash, dash > 0 ? 1 : 0, 0.0);
            cairo_stroke(cr);
            cairo_set_dash(cr, NULL, 0, 0.0);
        }
    }
}

/* The bars of a grouped bar chart and the group labels under the axis. */
static void draw_bars(kb__plotter *pl, cairo_t *cr, const kb__bars *b, const axes *a, double h_tick)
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
            if (hi - lo < 1.0) /* a zero bar stays visible as a line */
                hi = lo + 1.0;
            rect(cr, x0 + 0.5, lo, x1 - 0.5, hi, kb__palette(k), 1.0, 0);
        }
        if (b->group_labels && b->group_labels[g])
            text(pl, cr, b->group_labels[g], map_x(a, g), a->y1 + 4, h_tick, ink, CENTER_TOP, 0);
    }
}

/* The axes of panel p: ranges, ticks and the plot box inside the cell
 * (cx0, cy0)-(cx1, cy1), whose top part above y is taken by the title,
 * note and legend. */
static int layout_axes(kb__plotter *pl, cairo_t *cr, const kb__panel *p, double cx0, double y,
                       double cx1, double cy1, axes *a, kb_error *err)
{
    const double h_tick = 13, h_label = 14, pad = 8;
    double xlo, xhi, ylo, yhi;
    data_range(p, &xlo, &xhi, &ylo, &yhi);
    kb__nice_ticks(xlo, xhi, 6, &a->xt);
    if (p->fix_x) { /* a fixed range is the axis, not rounded outwards */
        a->xt.lo = p->x_lo;
        a->xt.hi = p->x_hi;
    }
    if (p->bars) { /* categories: one unit per group */
        a->xt.lo = xlo;
        a->xt.hi = xhi;
        a->xt.n = 0;
    }
    if (p->log_y)
        kb__log_ticks(ylo, yhi, &a->yt);
    else
        kb__nice_ticks(ylo, yhi, 5, &a->yt);
    double wmax = 0;
    char lab[32];
    for (int i = 0; i < a->yt.n; i++) {
        kb__format_tick(&a->yt, a->yt.v[i], lab, sizeof lab);
        wmax = fmax(wmax, text_width(pl, cr, lab, h_tick));
    }
    a->x0 = cx0 + pad + h_label * 1.4 + wmax + 6;
    a->x1 = cx1 - pad - 6;
    a->y0 = y + 4;
    a->y1 = cy1 - pad - h_label * 1.3 - h_tick * 1.5;
    KB_CHECK(err, a->x1 - a->x0 >= 20 && a->y1 - a->y0 >= 20, KB_EINPUT,
             "plot '%s': figure too small for its panels", p->title ? p->title : "");
    return KB_OK;
}

static int draw_panel(kb__plotter *pl, cairo_t *cr, const kb__panel *p, double cx0, double cy0,
                      double cx1, double cy1, kb_error *err)
{
    const double h_title = 17, h_note = 13, h_tick = 13, h_label = 14, pad = 8;
    double y = cy0 + pad;
    if (p->title) {
        text(pl, cr, p->title, cx0 + pad, y, h_title, ink, LEFT_TOP, 0);
        y += h_title * 1.35;
    }
    if (p->note) {
        text(pl, cr, p->note, cx0 + pad, y, h_note, frame, LEFT_TOP, 0);
        y += h_note * 1.4;
    }
    y += legend(pl, cr, p, cx0 + pad, y, cx1 - cx0 - 2 * pad) + 4;
    axes a;
    KB_CALL(layout_axes(pl, cr, p, cx0, y, cx1, cy1, &a, err));

    char lab[32];
    rect(cr, a.x0, a.y0, a.x1, a.y1, white, 1.0, 0);
    for (int i = 0; i < p->n_bands; i++)
        rect(cr, a.x0, map_y(&a, p->bands[i].y1), a.x1, map_y(&a, p->bands[i].y0), band_colour, 0.18, 0);
    for (int i = 0; i < a.xt.n; i++) {
        if (a.xt.v[i] < a.xt.lo - 1e-9 || a.xt.v[i] > a.xt.hi + 1e-9)
            continue;
        double x = map_x(&a, a.xt.v[i]);
        line(cr, x, a.y0, x, a.y1, grid, 1.0);
        kb__format_tick(&a.xt, a.xt.v[i], lab, sizeof lab);
        text(pl, cr, lab, x, a.y1 + 4, h_tick, ink, CENTER_TOP, 0);
    }
    for (int i = 0; i < a.yt.n; i++) {
        double yy = map_y(&a, a.yt.v[i]);
        line(cr, a.x0, yy, a.x1, yy, grid, 1.0);
        kb__format_tick(&a.yt, a.yt.v[i], lab, sizeof lab);
        text(pl, cr, lab, a.x0 - 5, yy, h_tick, ink, RIGHT_MIDDLE, 0);
    }
    if (!p->log_y && a.yt.lo < 0 && a.yt.hi > 0)
        line(cr, a.x0, map_y(&a, 0.0), a.x1, map_y(&a, 0.0), zero_line, 1.0);
    /* the curves are clipped to the plot box */
    cairo_save(cr);
    cairo_rectangle(cr, a.x0, a.y0, a.x1 - a.x0, a.y1 - a.y0);
    cairo_clip(cr);
    for (int s = 0; s < p->n_series; s++)
        draw_series(cr, p, &a, &p->series[s]);
    cairo_restore(cr);
    if (p->bars)
        draw_bars(pl, cr, p->bars, &a, h_tick);
    rect(cr, a.x0, a.y0, a.x1, a.y1, frame, 1.0, 1.0);
    if (p->xlabel)
        text(pl, cr, p->xlabel, (a.x0 + a.x1) / 2, cy1 - pad, h_label, ink, CENTER_BASELINE, 0);
    if (p->ylabel)
        text(pl, cr, p->ylabel, cx0 + pad, (a.y0 + a.y1) / 2, h_label, ink, LEFT_MIDDLE, 1);
    return KB_OK;
}

int kb__plot_draw(kb__plotter *pl, const kb__figure *f, cairo_t *cr, kb_error *err)
{
    KB_CHECK(err, f->n_panels >= 1 && f->n_panels <= KB__PLOT_MAX_PANELS && f->cols >= 1, KB_EINPUT,
             "plot: %d panels in %d columns (expected 1..%d panels)", f->n_panels, f->cols,
             KB__PLOT_MAX_PANELS);
    KB_CHECK(err, f->width >= 16 && f->height >= 16 && f->width <= 16384 && f->height <= 16384, KB_EINPUT,
             "plot: size %dx%d (expected 16..16384 px each way)", f->width, f->height);
    const double W = f->width, H = f->height;
    cairo_save(cr);
    rect(cr, 0, 0, W, H, white, 1.0, 0);
    double top = 0.0;
    if (f->banner) {
        top = 20.0;
        text(pl, cr, f->banner, W - 8, 4, 13, red, RIGHT_TOP, 0);
    }
    int rows = (f->n_panels + f->cols - 1) / f->cols, rc = KB_OK;
    double cw = W / f->cols, ch = (H - top) / rows;
    for (int i = 0; i < f->n_panels && rc == KB_OK; i++) {
        int r = i / f->cols, c = i % f->cols;
        rc = draw_panel(pl, cr, &f->panels[i], c * cw, top + r * ch, (c + 1) * cw, top + (r + 1) * ch, err);
    }
    cairo_restore(cr);
    KB_CALL(rc);
    KB_CHECK(err, cairo_status(cr) == CAIRO_STATUS_SUCCESS, KB_EFAIL, "plot: cairo: %s",
             cairo_status_to_string(cairo_status(cr)));
    return KB_OK;
}

/* Draws f onto a new surface s with cairo; destroys s on failure. */
static int draw_on(kb__plotter *pl, const kb__figure *f, cairo_surface_t *s, kb_error *err)
{
    KB_CHECK(err, cairo_surface_status(s) == CAIRO_STATUS_SUCCESS, KB_EFAIL, "plot: cairo surface: %s",
             cairo_status_to_string(cairo_surface_status(s)));
    cairo_t *cr = cairo_create(s);
    int rc = kb__plot_draw(pl, f, cr, err);
    cairo_destroy(cr);
    return rc;
}

int kb__plot_record(kb__plotter *pl, const kb__figure *f, cairo_surface_t **out, kb_error *err)
{
    *out = NULL;
    cairo_rectangle_t extents = {0, 0, f->width, f->height};
    cairo_surface_t *s = cairo_recording_surface_create(CAIRO_CONTENT_COLOR_ALPHA, &extents);
    int rc = draw_on(pl, f, s, err);
    if (rc) {
        cairo_surface_destroy(s);
        return rc;
    }
    *out = s;
    return KB_OK;
}

static int ends_with(const char *s, const char *suffix)
{
    size_t n = strlen(s), k = strlen(suffix);
    return n >= k && strcmp(s + n - k, suffix) == 0;
}

static cairo_status_t to_buf(void *closure, const unsigned char *data, unsigned int length)
{
    kb__buf *b = closure;
    kb__buf_append(b, (const char *)data, length);
    return b->failed ? CAIRO_STATUS_NO_MEMORY : CAIRO_STATUS_SUCCESS;
}

/* Writes cairo's SVG text to path with its surface ids ("surface<N>", N from
 * a counter over every surface the process made) numbered from 1 in order of
 * appearance, so that equal figures give equal files. */
static int write_svg(const kb__buf *svg, const char *path, kb_error *err)
{
    FILE *f = fopen(path, "wb");
    KB_CHECK(err, f != NULL, KB_EFAIL, "%s: cannot create the plot", path);
    long ids[64];
    int n_ids = 0;
    const char *p = svg->data, *end = svg->data + svg->len;
    while (p < end) {
        const char *q = strstr(p, "surface");
        if (!q || q >= end) {
            fwrite(p, 1, (size_t)(end - p), f);
            break;
        }
        q += strlen("surface");
        fwrite(p, 1, (size_t)(q - p), f);
        char *digits_end;
        long id = strtol(q, &digits_end, 10);
        if (digits_end == q) {
            p = q;
            continue;
        }
        int k = 0;
        while (k < n_ids && ids[k] != id)
            k++;
        if (k == n_ids && n_ids < 64)
            ids[n_ids++] = id;
        fprintf(f, "%d", k + 1);
        p = digits_end;
    }
    int bad = ferror(f);
    bad |= fclose(f) != 0;
    KB_CHECK(err, !bad, KB_EFAIL, "%s: cannot write the plot", path);
    return KB_OK;
}

int kb__plot_write(kb__plotter *pl, const kb__figure *f, const char *path, kb_error *err)
{
    int png = ends_with(path, ".png"), svg = ends_with(path, ".svg"), pdf = ends_with(path, ".pdf");
    KB_CHECK(err, png || svg || pdf, KB_EINPUT, "%s: unknown plot format (expected .svg, .pdf or .png)", path);
    KB_CHECK(err, f->width >= 16 && f->height >= 16 && f->width <= 16384 && f->height <= 16384, KB_EINPUT,
             "plot: size %dx%d (expected 16..16384 px each way)", f->width, f->height);
    kb__buf text = {0};
    cairo_surface_t *s = png   ? cairo_image_surface_create(CAIRO_FORMAT_RGB24, f->width, f->height)
                         : svg ? cairo_svg_surface_create_for_stream(to_buf, &text, f->width, f->height)
                               : cairo_pdf_surface_create(path, f->width, f->height);
    if (svg)
        cairo_svg_surface_set_document_unit(s, CAIRO_SVG_UNIT_PX);
    int rc = draw_on(pl, f, s, err);
    cairo_surface_finish(s);
    cairo_status_t st = cairo_surface_status(s);
    if (rc == KB_OK && png && st == CAIRO_STATUS_SUCCESS)
        st = cairo_surface_write_to_png(s, path);
    cairo_surface_destroy(s);
    if (rc == KB_OK && st != CAIRO_STATUS_SUCCESS)
        rc = kb_error_set(err, KB_EFAIL, __FILE__, __LINE__, "%s: cannot write the plot: %s", path,
                          cairo_status_to_string(st));
    if (rc == KB_OK && svg)
        rc = text.failed ? kb_error_set(err, KB_EFAIL, __FILE__, __LINE__, "report: out of memory")
                         : write_svg(&text, path, err);
    kb__buf_free(&text);
    return rc;
}

void kb__plot_file_clear(kb__plot_file *pf)
{
    if (pf->vector)
        cairo_surface_destroy(pf->vector);
    pf->vector = NULL;
}

