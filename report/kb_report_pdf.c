/* kb_report_pdf.c - report.pdf with cairo: A4 portrait, DejaVu Sans loaded
 * through FreeType (so the embedded font is exactly that file), the HTML's
 * sections in the same order with the same strings, key frames in place of
 * videos, the plots as vector paths, "page i of N" footers. The document is laid out twice: a first
 * pass into a discarding stream counts the pages (with identical font
 * metrics, since it is a PDF surface too), the second writes the file. The
 * creation date is fixed from the report's creation time, so equal inputs
 * give equal bytes. */
#define _POSIX_C_SOURCE 200809L
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include <cairo-ft.h>
#include <cairo-pdf.h>
#include <cairo.h>
#include <fontconfig/fontconfig.h>

#include "kb_report_internal.h"
#include "kb_util.h"

#define PAGE_W 595.276
#define PAGE_H 841.890
#define MARGIN_L 50.0
#define MARGIN_R 50.0
#define MARGIN_T 54.0
#define MARGIN_B 64.0
#define TEXT_W (PAGE_W - MARGIN_L - MARGIN_R)

typedef struct rgb {
    double r, g, b;
} rgb;

static const rgb INK = {0.13, 0.13, 0.13}, MUTED = {0.40, 0.40, 0.40}, RULE = {0.80, 0.80, 0.80},
                 RED = {0.69, 0.0, 0.125}, AMBER = {0.54, 0.29, 0.0}, GREEN = {0.11, 0.48, 0.23};

#define MAX_COLS 8
#define MAX_LINES 64

typedef struct kb__pdfw {
    char cell[MAX_COLS][2048];   /* scratch: wrapped table cells */
    char *lines[MAX_COLS][MAX_LINES];
    cairo_surface_t *surface;
    cairo_t *cr;
    cairo_font_face_t *face[2];  /* regular, bold */
    int draw;                    /* 0: layout pass, nothing painted */
    int page, pages;
    double y;                    /* top of the next line (pt from the page top) */
    const kb__doc *d;            /* the run report, or NULL for a custom document: */
    const kb__pdf_doc *custom;   /* the study report's (kb__pdf_render) */
    const char *dir;
    int rc;
    kb_error *err;
} pdf;

/* ------------------------------------------------------------ fonts */

/* A fontconfig pattern naming the file (no substitution); cairo owns the
 * FreeType face. */
int kb__font_face_open(const char *path, cairo_font_face_t **out, kb_error *err)
{
    FILE *f = fopen(path, "rb");
    unsigned char magic[4] = {0};
    int ok = f && fread(magic, 1, 4, f) == 4 &&
             ((magic[0] == 0 && magic[1] == 1 && magic[2] == 0 && magic[3] == 0) ||
              !memcmp(magic, "OTTO", 4) || !memcmp(magic, "true", 4));
    if (f)
        fclose(f);
    KB_CHECK(err, ok, KB_EINPUT,
             "%s: cannot load the PDF font: expected a TrueType file (install fonts-dejavu-core)",
             path);
    FcPattern *pat = FcPatternCreate();
    KB_CHECK(err, pat != NULL, KB_EFAIL, "report: out of memory");
    FcPatternAddString(pat, FC_FILE, (const FcChar8 *)path);
    FcPatternAddInteger(pat, FC_INDEX, 0);
    cairo_font_face_t *cf = cairo_ft_font_face_create_for_pattern(pat);
    FcPatternDestroy(pat);
    if (cairo_font_face_status(cf) != CAIRO_STATUS_SUCCESS) {
        cairo_font_face_destroy(cf);
        KB_FAIL(err, KB_EINPUT, "%s: cairo cannot use this font", path);
    }
    *out = cf;
    return KB_OK;
}

static void set_font(pdf *p, int bold, double size)
{
    cairo_set_font_face(p->cr, p->face[bold ? 1 : 0]);
    cairo_set_font_size(p->cr, size);
}

static double text_width(pdf *p, const char *s)
{
    cairo_text_extents_t e;
    cairo_text_extents(p->cr, s, &e);
    return e.x_advance;
}

static void colour(pdf *p, rgb c) { cairo_set_source_rgb(p->cr, c.r, c.g, c.b); }

static void show(pdf *p, double x, double baseline, const char *s)
{
    if (!p->draw || !s[0])
        return;
    cairo_move_to(p->cr, x, baseline);
    cairo_show_text(p->cr, s);
}

/* ------------------------------------------------------------ pages */

static void footer(pdf *p)
{
    if (!p->draw)
        return;
    char buf[160];
    set_font(p, 0, 7.5);
    colour(p, MUTED);
    cairo_set_line_width(p->cr, 0.5);
    cairo_move_to(p->cr, MARGIN_L, PAGE_H - 44);
    cairo_line_to(p->cr, PAGE_W - MARGIN_R, PAGE_H - 44);
    cairo_stroke(p->cr);
    snprintf(buf, sizeof buf, "%s · %s", p->custom ? p->custom->title : kb__report_title(p->d),
             p->custom ? p->custom->created : p->d->created);
    show(p, MARGIN_L, PAGE_H - 32, buf);
    snprintf(buf, sizeof buf, "page %d of %d", p->page, p->pages);
    show(p, PAGE_W - MARGIN_R - text_width(p, buf), PAGE_H - 32, buf);
    if (p->custom ? p->custom->synthetic : p->d->any_synthetic) {
        set_font(p, 1, 7.5);
        colour(p, RED);
        const char *s = "SYNTHETIC LOADS - not measured data, not a validation";
        show(p, (PAGE_W - text_width(p, s)) / 2, PAGE_H - 22, s);
    }
}

static void new_page(pdf *p)
{
    footer(p);
    cairo_show_page(p->cr);
    p->page++;
    p->y = MARGIN_T;
}

/* Starts a new page unless the cursor is at the top of one already. */
static void page_break(pdf *p)
{
    if (p->y > MARGIN_T + 1)
        new_page(p);
}

/* Starts a new page unless h points fit below the cursor. */
static void need(pdf *p, double h)
{
    if (p->y + h > PAGE_H - MARGIN_B && p->y > MARGIN_T + 1)
        new_page(p);
}

/* ------------------------------------------------------------ text */

/* Breaks s into lines no wider than width at the current font; lines[i]
 * are NUL-terminated copies in buf. Returns the line count. */
static int wrap(pdf *p, const char *s, double width, char *buf, size_t size, char **lines)
{
    int n = 0;
    size_t used = 0;
    const char *rest = s;
    while (*rest && n < MAX_LINES) {
        size_t len = strlen(rest), best = 0;
        char tmp[1024];
        /* longest prefix ending at a space (or the end) that fits */
        for (size_t k = 1; k <= len && k < sizeof tmp; k++) {
            if (k < len && rest[k] != ' ')
                continue;
            memcpy(tmp, rest, k);
            tmp[k] = '\0';
            if (text_width(p, tmp) <= width)
                best = k;
            else
                break;
        }
        if (best == 0) {
            /* one word wider than the column: cut it by characters (UTF-8 safe) */
            for (size_t k = 1; k <= len && k < sizeof tmp; k++) {
                if ((rest[k] & 0xC0) == 0x80)
                    continue;
                memcpy(tmp, rest, k);
                tmp[k] = '\0';
                if (text_width(p, tmp) <= width || best == 0)
                    best = k;
                else
                    break;
            }
        }
        if (used + best + 1 > size)
            break;
        lines[n] = buf + used;
        memcpy(buf + used, rest, best);
        buf[used + best] = '\0';
        used += best + 1;
        n++;
        rest += best;
        while (*rest == ' ')
            rest++;
    }
    return n;
}

/* A wrapped paragraph at the cursor. */
static void para(pdf *p, const char *s, double size, int bold, rgb c, double indent)
{
    char buf[8192], *lines[MAX_LINES];
    set_font(p, bold, size);
    int n = wrap(p, s, TEXT_W - indent, buf, sizeof buf, lines);
    double lh = size * 1.38;
    for (int i = 0; i < n; i++) {
        need(p, lh);
        set_font(p, bold, size);
        colour(p, c);
        show(p, MARGIN_L + indent, p->y + size, lines[i]);
        p->y += lh;
    }
    p->y += size * 0.45;
}

static void heading(pdf *p, int level, const char *s)
{
    double size = level == 1 ? 15.0 : level == 2 ? 12.0 : 10.0;
    need(p, size * 2 + 90); /* keep a heading with what follows it */
    p->y += level == 1 ? 10 : 6;
    set_font(p, 1, size);
    colour(p, INK);
    show(p, MARGIN_L, p->y + size, s);
    p->y += size * 1.35;
    if (level == 1 && p->draw) {
        cairo_set_line_width(p->cr, 1.0);
        cairo_move_to(p->cr, MARGIN_L, p->y);
        cairo_line_to(p->cr, PAGE_W - MARGIN_R, p->y);
        cairo_stroke(p->cr);
    }
    p->y += level == 1 ? 8 : 4;
}

/* A framed box of wrapped text (the SYNTHETIC and INCOMPLETE notes). */
static void banner(pdf *p, const char *s, rgb c, double size)
{
    char buf[8192], *lines[MAX_LINES];
    set_font(p, 1, size);
    int n = wrap(p, s, TEXT_W - 16, buf, sizeof buf, lines);
    double lh = size * 1.35, h = n * lh + 12;
    need(p, h + 6);
    if (p->draw) {
        cairo_set_source_rgb(p->cr, 1.0, 0.95, 0.95);
        cairo_rectangle(p->cr, MARGIN_L, p->y, TEXT_W, h);
        cairo_fill(p->cr);
        colour(p, c);
        cairo_set_line_width(p->cr, 1.5);
        cairo_rectangle(p->cr, MARGIN_L, p->y, TEXT_W, h);
        cairo_stroke(p->cr);
    }
    set_font(p, 1, size);
    colour(p, c);
    for (int i = 0; i < n; i++)
        show(p, MARGIN_L + 8, p->y + 6 + i * lh + size, lines[i]);
    p->y += h + 8;
}

/* ------------------------------------------------------------ tables */

typedef struct table {
    int ncols;
    double width[MAX_COLS];   /* pt; the sum is at most TEXT_W */
    const char *header[MAX_COLS];
    int right[MAX_COLS];      /* 1: right-aligned (numbers) */
    double size;
} table;

/* Height of a row of cells and the wrapped lines of each cell. */
static double row_layout(pdf *p, const table *t, const char *const *cells, int bold,
                         char buf[MAX_COLS][2048], char *lines[MAX_COLS][MAX_LINES], int *nl)
{
    int most = 1;
    set_font(p, bold, t->size);
    for (int c = 0; c < t->ncols; c++) {
        nl[c] = wrap(p, cells[c] ? cells[c] : "", t->width[c] - 5, buf[c], sizeof buf[c], lines[c]);
        if (nl[c] > most)
            most = nl[c];
    }
    return most * t->size * 1.3 + 4;
}

static void row_draw(pdf *p, const table *t, int bold, char *lines[MAX_COLS][MAX_LINES],
                     const int *nl, double h, const rgb *cell_colour, int last_coloured)
{
    double x = MARGIN_L;
    for (int c = 0; c < t->ncols; c++) {
        set_font(p, bold || (last_coloured && c == t->ncols - 1), t->size);
        colour(p, cell_colour && (!last_coloured || c == t->ncols - 1) ? *cell_colour : INK);
        for (int i = 0; i < nl[c]; i++) {
            double w = t->right[c] ? text_width(p, lines[c][i]) : 0;
            double xx = t->right[c] ? x + t->width[c] - 5 - w : x;
            show(p, xx, p->y + 2 + t->size + i * t->size * 1.3, lines[c][i]);
        }
        x += t->width[c];
    }
    if (p->draw) {
        cairo_set_source_rgb(p->cr, RULE.r, RULE.g, RULE.b);
        cairo_set_line_width(p->cr, bold ? 1.0 : 0.4);
        cairo_move_to(p->cr, MARGIN_L, p->y + h);
        double total = 0;
        for (int c = 0; c < t->ncols; c++)
            total += t->width[c];
        cairo_line_to(p->cr, MARGIN_L + total, p->y + h);
        cairo_stroke(p->cr);
    }
    p->y += h;
}

/* Draws a table of nrows rows (cells row-major), repeating the header after
 * every page break. colours (may be NULL) colours a row's mark cell (the
 * last column) when last_coloured, else the whole row. */
static void table_draw(pdf *p, const table *t, const char *const *cells, int nrows,
                       const rgb *const *colours, int last_coloured)
{
    char (*buf)[2048] = p->cell;
    char *(*lines)[MAX_LINES] = p->lines;
    int nl[MAX_COLS];
    int has_header = t->header[0] != NULL;
    double hh = has_header ? row_layout(p, t, t->header, 1, buf, lines, nl) : 0;
    double h0 = nrows > 0 ? row_layout(p, t, cells, 0, buf, lines, nl) : 0;
    need(p, hh + h0);
    if (has_header) {
        row_layout(p, t, t->header, 1, buf, lines, nl);
        row_draw(p, t, 1, lines, nl, hh, NULL, 0);
    }
    for (int r = 0; r < nrows; r++) {
        double h = row_layout(p, t, cells + (size_t)r * t->ncols, 0, buf, lines, nl);
        if (p->y + h > PAGE_H - MARGIN_B) {
            new_page(p);
            if (has_header) {
                row_layout(p, t, t->header, 1, buf, lines, nl);
                row_draw(p, t, 1, lines, nl, hh, NULL, 0);
                row_layout(p, t, cells + (size_t)r * t->ncols, 0, buf, lines, nl);
            }
        }
        row_draw(p, t, 0, lines, nl, h, colours ? colours[r] : NULL, last_coloured);
    }
    p->y += 8;
}

/* ------------------------------------------------------------ images */

/* Width and height of a baseline or progressive JPEG from its SOF marker;
 * 0 when data is not a JPEG. */
static int jpeg_size(const unsigned char *data, size_t n, int *w, int *h)
{
    if (n < 4 || data[0] != 0xFF || data[1] != 0xD8)
        return 0;
    size_t i = 2;
    while (i + 9 < n) {
        if (data[i] != 0xFF)
            return 0;
        unsigned m = data[i + 1];
        size_t len = (size_t)data[i + 2] << 8 | data[i + 3];
        if (m >= 0xC0 && m <= 0xCF && m != 0xC4 && m != 0xC8 && m != 0xCC) {
            *h = data[i + 5] << 8 | data[i + 6];
            *w = data[i + 7] << 8 | data[i + 8];
            return *w > 0 && *h > 0;
        }
        i += 2 + len;
    }
    return 0;
}

/* A JPEG file as a cairo surface that carries the file's bytes as its JPEG
 * mime data: the PDF embeds the JPEG as it is (the pixels stay blank). */
static int load_jpeg(const char *path, cairo_surface_t **out, kb_error *err)
{
    size_t n = 0;
    unsigned char *data = NULL;
    FILE *f = fopen(path, "rb");
    KB_CHECK(err, f != NULL, KB_EINPUT, "%s: cannot open the image", path);
    if (fseek(f, 0, SEEK_END) == 0) {
        long len = ftell(f);
        if (len > 0 && fseek(f, 0, SEEK_SET) == 0 && (data = malloc((size_t)len)) != NULL)
            n = fread(data, 1, (size_t)len, f);
    }
    fclose(f);
    int w = 0, h = 0;
    if (!data || !jpeg_size(data, n, &w, &h)) {
        free(data);
        KB_FAIL(err, KB_EINPUT, "%s: not a readable PNG or JPEG image", path);
    }
    cairo_surface_t *s = cairo_image_surface_create(CAIRO_FORMAT_RGB24, w, h);
    if (cairo_surface_status(s) != CAIRO_STATUS_SUCCESS ||
        cairo_surface_set_mime_data(s, CAIRO_MIME_TYPE_JPEG, data, n, free, data) != CAIRO_STATUS_SUCCESS) {
        cairo_surface_destroy(s);
        KB_FAIL(err, KB_EFAIL, "%s: cannot make a %dx%d image", path, w, h);
    }
    *out = s;
    return KB_OK;
}

/* Loads an image file (PNG with cairo, JPEG passed through), a PNG
 * downsized to at most max_w pixels wide (max_w > 0), as a cairo surface. */
static int load_image(const char *path, int max_w, cairo_surface_t **out, kb_error *err)
{
    cairo_surface_t *img = cairo_image_surface_create_from_png(path);
    if (cairo_surface_status(img) != CAIRO_STATUS_SUCCESS) {
        cairo_surface_destroy(img);
        return load_jpeg(path, out, err);
    }
    int w = cairo_image_surface_get_width(img), h = cairo_image_surface_get_height(img);
    if (max_w > 0 && w > max_w) {
        int nh = (int)lround((double)h * max_w / w);
        cairo_surface_t *small = cairo_image_surface_create(CAIRO_FORMAT_RGB24, max_w, nh > 0 ? nh : 1);
        cairo_t *cr = cairo_create(small);
        cairo_scale(cr, (double)max_w / w, (double)(nh > 0 ? nh : 1) / h);
        cairo_set_source_surface(cr, img, 0, 0);
        cairo_pattern_set_filter(cairo_get_source(cr), CAIRO_FILTER_GOOD);
        cairo_paint(cr);
        cairo_destroy(cr);
        cairo_surface_destroy(img);
        img = small;
    }
    if (cairo_surface_status(img) != CAIRO_STATUS_SUCCESS) {
        cairo_surface_destroy(img);
        KB_FAIL(err, KB_EFAIL, "%s: cannot make a %dx%d image", path, w, h);
    }
    *out = img;
    return KB_OK;
}

/* Height / width of an image file: from a PNG's IHDR or a JPEG's SOF, else
 * fallback. The layout pass and the drawing pass both use this, so they agree. */
static double image_aspect(const char *path, double fallback)
{
    unsigned char h[65536];
    FILE *f = fopen(path, "rb");
    if (!f)
        return fallback;
    size_t n = fread(h, 1, sizeof h, f);
    fclose(f);
    int jw = 0, jh = 0;
    if (jpeg_size(h, n, &jw, &jh))
        return (double)jh / jw;
    if (n < 24 || memcmp(h, "\x89PNG\r\n\x1a\n", 8) || memcmp(h + 12, "IHDR", 4))
        return fallback;
    double w = (double)((uint32_t)h[16] << 24 | (uint32_t)h[17] << 16 | (uint32_t)h[18] << 8 | h[19]);
    double hh = (double)((uint32_t)h[20] << 24 | (uint32_t)h[21] << 16 | (uint32_t)h[22] << 8 | h[23]);
    return w > 0 && hh > 0 ? hh / w : fallback;
}

/* Paints the image at (x, y) scaled to width w (pt) and height w * aspect.
 * The layout pass paints nothing. */
static void image_at(pdf *p, const char *path, int max_px, double x, double y, double w,
                     double aspect)
{
    if (p->rc || !p->draw)
        return;
    cairo_surface_t *s = NULL;
    p->rc = load_image(path, max_px, &s, p->err);
    if (p->rc)
        return;
    double iw = cairo_image_surface_get_width(s), ih = cairo_image_surface_get_height(s);
    cairo_save(p->cr);
    cairo_translate(p->cr, x, y);
    cairo_scale(p->cr, w / iw, w * aspect / ih);
    cairo_set_source_surface(p->cr, s, 0, 0);
    cairo_pattern_set_filter(cairo_get_source(p->cr), CAIRO_FILTER_GOOD);
    cairo_paint(p->cr);
    cairo_restore(p->cr);
    cairo_surface_destroy(s);
}

static void figure_file(pdf *p, const char *path, double aspect_fallback, const char *cap)
{
    double aspect = image_aspect(path, aspect_fallback);
    double h = TEXT_W * aspect;
    char buf[8192], *lines[MAX_LINES];
    set_font(p, 0, 7.5);
    int n = wrap(p, cap, TEXT_W, buf, sizeof buf, lines);
    need(p, h + n * 10 + 10);
    image_at(p, path, 0, MARGIN_L, p->y, TEXT_W, aspect);
    p->y += h + 3;
    set_font(p, 0, 7.5);
    colour(p, MUTED);
    for (int i = 0; i < n; i++) {
        show(p, MARGIN_L, p->y + 7.5, lines[i]);
        p->y += 10;
    }
    p->y += 8;
}

/* A recorded plot (vectors) scaled to the text width with its caption;
 * without a recording, the plot's file as an image. */
static void plot_figure(pdf *p, const kb__plot_file *pf, const char *cap)
{
    if (!pf->vector) {
        char path[KB_REPORT_PATH_MAX + 300];
        snprintf(path, sizeof path, "%s/%s", p->dir, pf->rel);
        figure_file(p, path, (double)pf->height / pf->width, cap);
        return;
    }
    double scale = TEXT_W / pf->width, h = pf->height * scale;
    char buf[8192], *lines[MAX_LINES];
    set_font(p, 0, 7.5);
    int n = wrap(p, cap, TEXT_W, buf, sizeof buf, lines);
    need(p, h + n * 10 + 10);
    if (!p->rc && p->draw) {
        cairo_save(p->cr);
        cairo_translate(p->cr, MARGIN_L, p->y);
        cairo_scale(p->cr, scale, scale);
        cairo_rectangle(p->cr, 0, 0, pf->width, pf->height);
        cairo_clip(p->cr);
        cairo_set_source_surface(p->cr, pf->vector, 0, 0);
        cairo_paint(p->cr);
        cairo_restore(p->cr);
    }
    p->y += h + 3;
    set_font(p, 0, 7.5);
    colour(p, MUTED);
    for (int i = 0; i < n; i++) {
        show(p, MARGIN_L, p->y + 7.5, lines[i]);
        p->y += 10;
    }
    p->y += 8;
}

static void figure(pdf *p, const kb__plot_file *pf, int number)
{
    char cap[400];
    snprintf(cap, sizeof cap, "Figure %d. %s", number, pf->caption);
    plot_figure(p, pf, cap);
}

/* Key frames two per row, each with a caption (in place of the videos). */
/* The key frames the PDF shows: the tagged ones (peak PF, peak TF, maximum
 * flexion); "every N steps" frames stay in the HTML. */
static int pdf_keyframe(const kb__media *md)
{
    return !md->is_video && (!strcmp(md->tag, "peak_pf") || !strcmp(md->tag, "peak_tf") ||
                             !strcmp(md->tag, "max_flexion"));
}

static void keyframes(pdf *p, const kb__run *run)
{
    const double gap = 15, w = (TEXT_W - gap) / 2;
    int col = 0, others = 0;
    double h = 0.0;
    for (int i = 0; i < run->n_media; i++) {
        const kb__media *md = &run->media[i];
        others += !md->is_video && !pdf_keyframe(md);
        if (!pdf_keyframe(md))
            continue;
        char path[KB_REPORT_PATH_MAX + 300], cap[200], fl[48];
        snprintf(path, sizeof path, "%s/%s", p->dir, md->rel);
        double aspect = image_aspect(path, 9.0 / 16.0);
        if (col == 0) {
            /* the row is as tall as its taller frame */
            h = w * aspect;
            for (int k = i + 1; k < run->n_media; k++)
                if (pdf_keyframe(&run->media[k])) {
                    char p2[KB_REPORT_PATH_MAX + 300];
                    snprintf(p2, sizeof p2, "%s/%s", p->dir, run->media[k].rel);
                    h = fmax(h, w * image_aspect(p2, 9.0 / 16.0));
                    break;
                }
            need(p, h + 30);
        }
        double x = MARGIN_L + col * (w + gap);
        image_at(p, path, 640, x, p->y, w, aspect);
        kb__fmt(fl, sizeof fl, md->flexion_deg, 1, "deg flexion");
        snprintf(cap, sizeof cap, "%s, %s: step %d, %s", kb__view_title(md->view),
                 md->tag[0] ? kb__tag_title(md->tag) : "frame", md->step, fl);
        char buf[1024], *lines[MAX_LINES];
        set_font(p, 0, 7.5);
        colour(p, MUTED);
        int nl = wrap(p, cap, w, buf, sizeof buf, lines);
        for (int k = 0; k < nl && k < 2; k++)
            show(p, x, p->y + h + 10 + 9.5 * k, lines[k]);
        if (++col == 2) {
            col = 0;
            p->y += h + 30;
        }
    }
    if (col)
        p->y += h + 30;
    if (others) {
        char note[160];
        snprintf(note, sizeof note, "%d further key frames (every N steps) are in the HTML report.",
                 others);
        para(p, note, 8, 0, MUTED, 0);
    }
}

/* ------------------------------------------------------------ content */

static void hex16(uint64_t v, char buf[17]) { snprintf(buf, 17, "%016llx", (unsigned long long)v); }

static void title_block(pdf *p)
{
    const kb__doc *d = p->d;
    const kb_report *r = d->r;
    set_font(p, 1, 19);
    colour(p, INK);
    char buf[8192], *lines[MAX_LINES];
    int n = wrap(p, kb__report_title(d), TEXT_W, buf, sizeof buf, lines);
    for (int i = 0; i < n; i++) {
        show(p, MARGIN_L, p->y + 19, lines[i]);
        p->y += 25;
    }
    char sub[2400], studies[1024], cycles[1024];
    kb__run_list(r, 1, studies, sizeof studies);
    kb__run_list(r, 0, cycles, sizeof cycles);
    snprintf(sub, sizeof sub, "Study %s; %d run(s): %s; generated %s by kneebench %s (git %s).",
             studies, r->n_runs, cycles, d->created, kb_version(), kb_git_revision());
    para(p, sub, 9, 0, MUTED, 0);
    if (d->any_synthetic) {
        char b[1024];
        size_t bl = (size_t)snprintf(b, sizeof b, "SYNTHETIC LOADS: %s Runs:", kb__synthetic_banner);
        for (int i = 0; i < r->n_runs && bl < sizeof b - 64; i++)
            if (r->runs[i]->synthetic)
                bl += (size_t)snprintf(b + bl, sizeof b - bl, " %s", r->runs[i]->cycle);
        banner(p, b, RED, 10);
    }
    kb__validation_pdf_banner(p, d);
    if (d->any_incomplete) {
        char b[2048];
        size_t bl = (size_t)snprintf(b, sizeof b, "INCOMPLETE RUN(S): the report shows what converged.");
        for (int i = 0; i < r->n_runs && bl < sizeof b - 300; i++) {
            char st[256];
            kb__run_status(r->runs[i], st, sizeof st);
            if (st[0])
                bl += (size_t)snprintf(b + bl, sizeof b - bl, " %s: %s.", r->runs[i]->cycle, st);
        }
        banner(p, b, AMBER, 9);
    }
}

static void sec_summary(pdf *p)
{
    const kb__doc *d = p->d;
    char title[128];
    snprintf(title, sizeof title, "%d %s", kb__section_number(d, KB__SEC_SUMMARY),
             kb__section_title(d, KB__SEC_SUMMARY));
    heading(p, 1, title);
    para(p, kb__summary_intro(d), 8.5, 0, INK, 0);
    table t = {7, {96, 42, 96, 66, 68, 92, 35}, {"quantity", "cycle", "this model", "target",
                                                 "criterion", "source", "mark"}, {0}, 7.2};
    int n = d->n_targets;
    const char **cells = kb_calloc((size_t)(n > 0 ? n : 1) * 7, sizeof *cells);
    const rgb **cols = kb_calloc((size_t)(n > 0 ? n : 1), sizeof *cols);
    char (*values)[200] = kb_calloc((size_t)(n > 0 ? n : 1), sizeof *values);
    if (!cells || !cols || !values) {
        p->rc = kb_error_set(p->err, KB_EFAIL, __FILE__, __LINE__, "report: out of memory");
    } else {
        for (int i = 0; i < n; i++) {
            const kb__target *tg = &d->targets[i];
            snprintf(values[i], sizeof values[i], tg->note[0] ? "%s (%s)" : "%s", tg->value, tg->note);
            const char *row[7] = {tg->quantity, tg->cycle, values[i], tg->target, tg->criterion,
                                  tg->source, kb__mark_name(tg->mark)};
            memcpy(cells + (size_t)i * 7, row, sizeof row);
            cols[i] = tg->mark == KB__MARK_PASS ? &GREEN : tg->mark == KB__MARK_WARN ? &AMBER : &MUTED;
        }
        table_draw(p, &t, cells, n, cols, 1);
    }
    kb_free(cells);
    kb_free(cols);
    kb_free(values);
    char counts[160];
    kb__mark_counts(d, counts, sizeof counts);
    para(p, counts, 8.5, 0, MUTED, 0);
}

static void sec_model(pdf *p)
{
    const kb__doc *d = p->d;
    const kb_report *r = d->r;
    char title[160];
    snprintf(title, sizeof title, "%d %s", kb__section_number(d, KB__SEC_MODEL),
             kb__section_title(d, KB__SEC_MODEL));
    heading(p, 1, title);
    para(p, "Quasi-static rigid-body model of femoral component, PE insert and patellar button with "
            "elastic-foundation contact (docs/model.md). Units are in the key names; the unit "
            "column spells them out (\"1\": dimensionless).",
         8.5, 0, INK, 0);
    for (int i = 0; i < r->n_runs && !p->rc; i++) {
        if (d->study_of[i] != i)
            continue;
        char hash[17], h[400], cycles[300];
        size_t len = 0;
        cycles[0] = '\0';
        for (int k = 0; k < r->n_runs; k++)
            if (d->study_of[k] == i && len < sizeof cycles - 40)
                len += (size_t)snprintf(cycles + len, sizeof cycles - len, "%s%s", len ? ", " : "",
                                        r->runs[k]->cycle);
        hex16(r->runs[i]->study_hash, hash);
        snprintf(h, sizeof h, "Study %s (study hash %s; cycles %s)", r->runs[i]->study_name, hash, cycles);
        heading(p, 2, h);
        table t = {3, {260, 170, 65}, {"parameter", "value", "unit"}, {0, 0, 0}, 7.2};
        int n = d->n_params[i];
        const char **cells = kb_calloc((size_t)(n > 0 ? n : 1) * 3, sizeof *cells);
        if (!cells) {
            p->rc = kb_error_set(p->err, KB_EFAIL, __FILE__, __LINE__, "report: out of memory");
            return;
        }
        for (int k = 0; k < n; k++) {
            cells[3 * k] = d->params[i][k].key;
            cells[3 * k + 1] = d->params[i][k].value;
            cells[3 * k + 2] = d->params[i][k].unit;
        }
        table_draw(p, &t, cells, n, NULL, 0);
        kb_free(cells);
    }
}

static void sec_loads(pdf *p)
{
    const kb__doc *d = p->d;
    const kb_report *r = d->r;
    char title[160];
    snprintf(title, sizeof title, "%d %s", kb__section_number(d, KB__SEC_LOADS),
             kb__section_title(d, KB__SEC_LOADS));
    heading(p, 1, title);
    if (d->any_synthetic)
        banner(p, "SYNTHETIC: synthetic stand-in shaped after published peaks, not measured data.", RED, 8.5);
    table t = {7, {55, 90, 80, 72, 60, 50, 88}, {"cycle", "load source", "load hash (FNV-1a 64)", "kind",
                                                 "body weight", "steps planned", "model"},
               {0, 0, 0, 0, 1, 1, 0}, 7.2};
    char cellbuf[KB_REPORT_MAX_RUNS][4][48];
    const char *cells[KB_REPORT_MAX_RUNS * 7];
    const rgb *cols[KB_REPORT_MAX_RUNS];
    for (int i = 0; i < r->n_runs; i++) {
        const kb__run *run = r->runs[i];
        hex16(run->load_hash, cellbuf[i][0]);
        snprintf(cellbuf[i][1], 48, "%.1f N", run->body_weight_N);
        snprintf(cellbuf[i][2], 48, "%d", run->n_steps + 1);
        const char *row[7] = {run->cycle, run->load_source, cellbuf[i][0], kb__load_kind(run),
                              cellbuf[i][1], cellbuf[i][2], kb__model_kind(run)};
        memcpy(cells + 7 * i, row, sizeof row);
        cols[i] = run->synthetic ? &RED : NULL;
    }
    table_draw(p, &t, cells, r->n_runs, cols, 0);
}

static void sec_results(pdf *p, int *figure_no)
{
    const kb__doc *d = p->d;
    const kb_report *r = d->r;
    char title[160];
    snprintf(title, sizeof title, "%d %s", kb__section_number(d, KB__SEC_RESULTS),
             kb__section_title(d, KB__SEC_RESULTS));
    heading(p, 1, title);
    for (int i = 0; i < r->n_runs && !p->rc; i++) {
        const kb__run *run = r->runs[i];
        char h[160], st[256], fl[64], line[KB_REPORT_PATH_MAX + 1024];
        if (i > 0)
            page_break(p); /* every cycle starts on its own page */
        snprintf(h, sizeof h, "4.%d %s", i + 1, run->cycle);
        heading(p, 2, h);
        if (run->synthetic)
            banner(p, "SYNTHETIC LOADS: synthetic stand-in shaped after published peaks, not measured data.",
                   RED, 8.5);
        kb__run_status(run, st, sizeof st);
        if (st[0])
            banner(p, st, AMBER, 8.5);
        kb__flexion_range(run, fl, sizeof fl);
        snprintf(line, sizeof line, "%d of %d steps converged; flexion %s; run directory %s.", run->m.n,
                 run->n_steps + 1, fl, run->dir);
        para(p, line, 8.5, 0, INK, 0);
        kb__kv kv[16];
        int nkv = kb__run_key_values(run, kv, 16);
        const char *cells[32];
        for (int k = 0; k < nkv; k++) {
            cells[2 * k] = kv[k].name;
            cells[2 * k + 1] = kv[k].value;
        }
        table t = {2, {200, 295}, {NULL}, {0, 0}, 7.8};
        table_draw(p, &t, cells, nkv, NULL, 0);
        for (int k = 0; k < d->n_plots[i] && !p->rc; k++)
            figure(p, &d->plots[i][k], ++*figure_no);
        heading(p, 3, "Key frames (the HTML report has the videos)");
        if (!run->manifest_present) {
            para(p, kb__not_rendered, 8.5, 0, MUTED, 0);
            continue;
        }
        size_t len = 0;
        line[0] = '\0';
        for (int k = 0; k < run->n_media; k++)
            if (run->media[k].is_video && len < sizeof line - 300)
                len += (size_t)snprintf(line + len, sizeof line - len, "%s%s (%s)", len ? ", " : "Videos: ",
                                        run->media[k].rel, kb__view_title(run->media[k].view));
        if (len)
            para(p, line, 8, 0, MUTED, 0);
        keyframes(p, run);
    }
}

static void sec_metrics(pdf *p)
{
    const kb__doc *d = p->d;
    const kb_report *r = d->r;
    char title[200];
    page_break(p);
    snprintf(title, sizeof title, "%d %s", kb__section_number(d, KB__SEC_METRICS),
             kb__section_title(d, KB__SEC_METRICS));
    heading(p, 1, title);
    para(p, kb__metrics_intro(d), 8.5, 0, INK, 0);
    table t = {7, {60, 35, 70, 90, 60, 45, 135}, {"cycle", "axis", "RMSE", "nRMSE (% of reference range)",
                                                  "Pearson r", "rows", "reference"},
               {0, 0, 1, 1, 1, 1, 0}, 7.5};
    char cb[KB_REPORT_MAX_RUNS * 3][4][48];
    const char *cells[KB_REPORT_MAX_RUNS * 3 * 7];
    const rgb *cols[KB_REPORT_MAX_RUNS * 3];
    static const char *const axis[3] = {"Mx", "My", "Mz"};
    int n = 0;
    for (int i = 0; i < r->n_runs; i++) {
        const kb__run *run = r->runs[i];
        for (int k = 0; k < 3; k++, n++) {
            kb__fmt(cb[n][0], 48, run->m.k.value[KB_METRIC_MOMENT_RMSE_X_NM + k], 2, "Nm");
            kb__fmt(cb[n][1], 48, run->m.k.value[KB_METRIC_MOMENT_NRMSE_X_PCT + k], 1, "%");
            kb__fmt(cb[n][2], 48, run->m.k.value[KB_METRIC_MOMENT_R_X + k], 3, NULL);
            if (kb__moment_unmeasured(run, k))
                for (int c = 0; c < 3; c++)
                    snprintf(cb[n][c], 48, "not measured");
            snprintf(cb[n][3], 48, "%d", run->m.n);
            const char *row[7] = {run->cycle, axis[k], cb[n][0], cb[n][1], cb[n][2], cb[n][3],
                                  kb__moment_reference_axis(run, k)};
            memcpy(cells + 7 * n, row, sizeof row);
            cols[n] = run->synthetic ? &RED : NULL;
        }
    }
    table_draw(p, &t, cells, n, cols, 1);
}

static void sec_rigid(pdf *p, int *figure_no)
{
    const kb__doc *d = p->d;
    const kb_report *r = d->r;
    char title[200];
    page_break(p);
    snprintf(title, sizeof title, "%d %s", kb__section_number(d, KB__SEC_RIGID),
             kb__section_title(d, KB__SEC_RIGID));
    heading(p, 1, title);
    para(p, kb__compare_intro(), 8.5, 0, INK, 0);
    if (d->rigid_synthetic) {
        char b[512];
        snprintf(b, sizeof b, "MODEL-TO-MODEL, NOT A VALIDATION: %s", kb__compare_synthetic_note);
        banner(p, b, RED, 8.5);
    }
    int index = 0;
    for (int i = 0; i < r->n_runs && !p->rc; i++) {
        const kb__compare *c = r->compare[i];
        const kb__run *run = r->runs[i];
        if (!c)
            continue;
        char h[160], line[2 * KB_REPORT_PATH_MAX + 600];
        snprintf(h, sizeof h, "%d.%d %s", kb__section_number(d, KB__SEC_RIGID), ++index, run->cycle);
        heading(p, 2, h);
        if (c->status != KB__CMP_OK) {
            snprintf(line, sizeof line, "Comparison absent: %s.", c->why);
            para(p, line, 8.5, 0, MUTED, 0);
            continue;
        }
        char extent[256];
        kb__compare_extent(c, extent, sizeof extent);
        snprintf(line, sizeof line, "Deformable run %s against the rigid baseline %s: %s.", run->dir,
                 c->rigid_dir, extent);
        para(p, line, 8.5, 0, INK, 0);
        kb__compare_row rows[24];
        int n = kb__compare_rows(c, run, rows, 24);
        const char *cells[24 * 6];
        const rgb *cols[24];
        for (int k = 0; k < n; k++) {
            const char *row[6] = {rows[k].quantity, rows[k].rigid, rows[k].deformable,
                                  rows[k].difference, rows[k].criterion, kb__mark_name(rows[k].mark)};
            memcpy(cells + 6 * k, row, sizeof row);
            cols[k] = rows[k].mark == KB__MARK_PASS ? &GREEN
                      : rows[k].mark == KB__MARK_WARN ? &AMBER
                                                      : &MUTED;
        }
        table t = {6, {105, 62, 78, 100, 115, 35},
                   {"quantity", "rigid insert", "deformable insert", "difference (deformable - rigid)",
                    "criterion (the paper's agreement)", "mark"},
                   {0, 1, 1, 1, 0, 0}, 7.2};
        table_draw(p, &t, cells, n, cols, 1);
        if (d->has_compare_plot[i])
            figure(p, &d->compare_plot[i], ++*figure_no);
    }
}

static void sec_verify(pdf *p)
{
    const kb__doc *d = p->d;
    const kb_report *r = d->r;
    char title[160], buf[KB_REPORT_PATH_MAX + 200];
    snprintf(title, sizeof title, "%d %s", kb__section_number(d, KB__SEC_VERIFY),
             kb__section_title(d, KB__SEC_VERIFY));
    heading(p, 1, title);
    if (!r->verify_present) {
        para(p, kb__verify_missing, 8.5, 0, MUTED, 0);
        return;
    }
    char sum[160];
    kb__verify_summary(r, sum, sizeof sum);
    snprintf(buf, sizeof buf, "%s (from %s)", sum, r->verify_path);
    para(p, buf, 8.5, 0, INK, 0);
    table t = {5, {230, 85, 85, 50, 45}, {"check", "measured", "tolerance", "judged", "result"},
               {0, 1, 1, 0, 0}, 7.5};
    int n = r->n_verify;
    const char **cells = kb_calloc((size_t)(n > 0 ? n : 1) * 5, sizeof *cells);
    const rgb **cols = kb_calloc((size_t)(n > 0 ? n : 1), sizeof *cols);
    if (!cells || !cols) {
        p->rc = kb_error_set(p->err, KB_EFAIL, __FILE__, __LINE__, "report: out of memory");
    } else {
        for (int i = 0; i < n; i++) {
            const kb__verify_row *v = &r->verify[i];
            const char *row[5] = {v->check, v->measured, v->tolerance, v->judged ? "yes" : "reported",
                                  !v->judged ? "-" : v->passed ? "PASS" : "FAIL"};
            memcpy(cells + (size_t)5 * i, row, sizeof row);
            cols[i] = !v->judged ? &MUTED : v->passed ? &GREEN : &AMBER;
        }
        table_draw(p, &t, cells, n, cols, 1);
    }
    kb_free(cells);
    kb_free(cols);
}

static void sec_solver(pdf *p)
{
    const kb__doc *d = p->d;
    const kb_report *r = d->r;
    char title[160];
    snprintf(title, sizeof title, "%d %s", kb__section_number(d, KB__SEC_SOLVER),
             kb__section_title(d, KB__SEC_SOLVER));
    heading(p, 1, title);
    table t = {7, {60, 62, 60, 55, 65, 133, 60}, {"cycle", "converged", "mean iterations", "max iterations",
                                                  "max residual", "step reasons", "wall time"},
               {0, 1, 1, 1, 1, 0, 1}, 7.5};
    char cb[KB_REPORT_MAX_RUNS][6][200];
    const char *cells[KB_REPORT_MAX_RUNS * 7];
    for (int i = 0; i < r->n_runs; i++) {
        const kb__run *run = r->runs[i];
        snprintf(cb[i][0], 200, "%d / %d", run->m.n, run->n_steps + 1);
        kb__fmt(cb[i][1], 200, run->m.mean_iterations, 1, NULL);
        snprintf(cb[i][2], 200, "%d", run->m.max_iterations);
        if (isfinite(run->m.max_residual))
            snprintf(cb[i][3], 200, "%.3g N", run->m.max_residual);
        else
            snprintf(cb[i][3], 200, "n/a");
        kb__run_reasons(run, cb[i][4], 200);
        snprintf(cb[i][5], 200, "%.1f s", run->wall_time_s);
        const char *row[7] = {run->cycle, cb[i][0], cb[i][1], cb[i][2], cb[i][3], cb[i][4], cb[i][5]};
        memcpy(cells + 7 * i, row, sizeof row);
    }
    table_draw(p, &t, cells, r->n_runs, NULL, 0);
    if (r->n_timings > 0) {
        heading(p, 2, "Wall times of this job");
        const char *tc[64];
        char secs[32][32];
        int n = r->n_timings < 32 ? r->n_timings : 32;
        for (int i = 0; i < n; i++) {
            snprintf(secs[i], sizeof secs[i], "%.2f s", r->timings[i].seconds);
            tc[2 * i] = r->timings[i].label;
            tc[2 * i + 1] = secs[i];
        }
        table tt = {2, {250, 80}, {NULL}, {0, 1}, 7.8};
        table_draw(p, &tt, tc, n, NULL, 0);
    }
}

static void sec_repro(pdf *p)
{
    const kb__doc *d = p->d;
    const kb_report *r = d->r;
    char title[160], ver[200];
    snprintf(title, sizeof title, "%d %s", kb__section_number(d, KB__SEC_REPRO),
             kb__section_title(d, KB__SEC_REPRO));
    heading(p, 1, title);
    snprintf(ver, sizeof ver, "kneebench %s (git %s)", kb_version(), kb_git_revision());
    const char *kv[6] = {"report written by", ver, "command line",
                         r->command_line ? r->command_line : "(not given)", "report date", d->created};
    table tk = {2, {150, 345}, {NULL}, {0, 0}, 7.8};
    table_draw(p, &tk, kv, 3, NULL, 0);
    table t = {6, {55, 75, 70, 80, 80, 135}, {"cycle", "solved by", "git revision", "study hash",
                                              "load hash", "to reproduce"},
               {0}, 7.2};
    char cb[KB_REPORT_MAX_RUNS][4][160];
    const char *cells[KB_REPORT_MAX_RUNS * 6];
    for (int i = 0; i < r->n_runs; i++) {
        const kb__run *run = r->runs[i];
        snprintf(cb[i][0], 160, "kneebench %s", run->program_version);
        hex16(run->study_hash, cb[i][1]);
        hex16(run->load_hash, cb[i][2]);
        kb__run_rerun(run, cb[i][3], 160);
        const char *row[6] = {run->cycle, cb[i][0], run->git_revision, cb[i][1], cb[i][2], cb[i][3]};
        memcpy(cells + 6 * i, row, sizeof row);
    }
    table_draw(p, &t, cells, r->n_runs, NULL, 0);
    para(p, "Each state.h5 holds the resolved study in /provenance/study.yaml: "
            "h5dump -d /provenance/study.yaml RUN/state.h5 prints it, and the study hash above is the "
            "FNV-1a 64 hash of that text.",
         8, 0, MUTED, 0);
}

static void document(pdf *p)
{
    int figure_no = 0;
    p->page = 1;
    p->y = MARGIN_T;
    title_block(p);
    sec_summary(p);
    if (!p->rc) sec_model(p);
    if (!p->rc) sec_loads(p);
    if (!p->rc) {
        page_break(p);
        sec_results(p, &figure_no);
    }
    if (!p->rc) sec_metrics(p);
    if (!p->rc && p->d->has_rigid) sec_rigid(p, &figure_no);
    if (!p->rc && p->d->has_validation) kb__validation_pdf(p, p->d, p->dir, &figure_no);
    if (!p->rc) sec_verify(p);
    if (!p->rc) sec_solver(p);
    if (!p->rc) sec_repro(p);
    footer(p);
    cairo_show_page(p->cr);
}

/* ------------------------------------------------------------ file */

static cairo_status_t discard(void *closure, const unsigned char *data, unsigned int length)
{
    (void)closure;
    (void)data;
    (void)length;
    return CAIRO_STATUS_SUCCESS;
}

static int run_pass(pdf *p, const char *path, kb_error *err)
{
    p->surface = path ? cairo_pdf_surface_create(path, PAGE_W, PAGE_H)
                      : cairo_pdf_surface_create_for_stream(discard, NULL, PAGE_W, PAGE_H);
    KB_CHECK(err, cairo_surface_status(p->surface) == CAIRO_STATUS_SUCCESS, KB_EFAIL,
             "%s: cannot create the PDF: %s", path ? path : "(layout)",
             cairo_status_to_string(cairo_surface_status(p->surface)));
    cairo_pdf_surface_restrict_to_version(p->surface, CAIRO_PDF_VERSION_1_5);
    time_t t = (time_t)(p->custom ? p->custom->creation_time : p->d->r->creation_time);
    struct tm tm;
    char date[40];
    gmtime_r(&t, &tm);
    strftime(date, sizeof date, "%Y-%m-%dT%H:%M:%SZ", &tm);
    cairo_pdf_surface_set_metadata(p->surface, CAIRO_PDF_METADATA_CREATE_DATE, date);
    cairo_pdf_surface_set_metadata(p->surface, CAIRO_PDF_METADATA_MOD_DATE, date);
    cairo_pdf_surface_set_metadata(p->surface, CAIRO_PDF_METADATA_TITLE,
                                   p->custom ? p->custom->title : kb__report_title(p->d));
    cairo_pdf_surface_set_metadata(p->surface, CAIRO_PDF_METADATA_CREATOR, "kneebench report");
    p->cr = cairo_create(p->surface);
    cairo_font_options_t *fo = cairo_font_options_create();
    cairo_font_options_set_hint_metrics(fo, CAIRO_HINT_METRICS_OFF);
    cairo_font_options_set_hint_style(fo, CAIRO_HINT_STYLE_NONE);
    cairo_set_font_options(p->cr, fo);
    cairo_font_options_destroy(fo);
    if (p->custom) {
        p->page = 1;
        p->y = MARGIN_T;
        p->custom->body(p, p->custom->ctx);
        footer(p);
        cairo_show_page(p->cr);
    } else {
        document(p);
    }
    cairo_status_t cs = cairo_status(p->cr);
    cairo_destroy(p->cr);
    p->cr = NULL;
    cairo_surface_finish(p->surface);
    if (cs == CAIRO_STATUS_SUCCESS)
        cs = cairo_surface_status(p->surface);
    cairo_surface_destroy(p->surface);
    p->surface = NULL;
    KB_CALL(p->rc);
    KB_CHECK(err, cs == CAIRO_STATUS_SUCCESS, KB_EFAIL, "%s: cairo: %s", path ? path : "(layout)",
             cairo_status_to_string(cs));
    return KB_OK;
}

int kb__pdf_write(const kb__doc *d, const char *dir, int *pages, kb_error *err)
{
    pdf *p = kb_calloc(1, sizeof *p); /* ~20 kB of scratch: not on the stack */
    KB_CHECK(err, p != NULL, KB_EFAIL, "report: out of memory");
    p->d = d;
    p->dir = dir;
    p->err = err;
    int rc = KB_OK;
    char path[KB_REPORT_PATH_MAX + 32];
    KB_CALL_GOTO(rc, done, kb__font_face_open(d->font_regular, &p->face[0], err));
    KB_CALL_GOTO(rc, done, kb__font_face_open(d->font_bold, &p->face[1], err));
    p->draw = 0;
    KB_CALL_GOTO(rc, done, run_pass(p, NULL, err));
    p->pages = p->page;
    p->draw = 1;
    snprintf(path, sizeof path, "%s/report.pdf", dir);
    KB_CALL_GOTO(rc, done, run_pass(p, path, err));
    if (p->page != p->pages)
        KB_CALL_GOTO(rc, done, kb_error_set(err, KB_EFAIL, __FILE__, __LINE__,
                                            "%s: layout gave %d pages, drawing %d", path, p->pages,
                                            p->page));
    *pages = p->pages;
done:
    for (int i = 0; i < 2; i++)
        if (p->face[i])
            cairo_font_face_destroy(p->face[i]);
    kb_free(p);
    return rc;
}

/* ------------------------------------------------------------ custom documents */

int kb__pdf_render(const kb__pdf_doc *doc, int *pages, kb_error *err)
{
    pdf *p = kb_calloc(1, sizeof *p);
    KB_CHECK(err, p != NULL, KB_EFAIL, "report: out of memory");
    p->custom = doc;
    p->err = err;
    int rc = KB_OK;
    KB_CALL_GOTO(rc, done, kb__font_face_open(doc->font_regular, &p->face[0], err));
    KB_CALL_GOTO(rc, done, kb__font_face_open(doc->font_bold, &p->face[1], err));
    p->draw = 0;
    KB_CALL_GOTO(rc, done, run_pass(p, NULL, err));
    p->pages = p->page;
    p->draw = 1;
    KB_CALL_GOTO(rc, done, run_pass(p, doc->path, err));
    if (p->page != p->pages)
        KB_CALL_GOTO(rc, done, kb_error_set(err, KB_EFAIL, __FILE__, __LINE__,
                                            "%s: layout gave %d pages, drawing %d", doc->path,
                                            p->pages, p->page));
    *pages = p->pages;
done:
    for (int i = 0; i < 2; i++)
        if (p->face[i])
            cairo_font_face_destroy(p->face[i]);
    kb_free(p);
    return rc;
}

void kb__pdfw_title(kb__pdfw *p, const char *title, const char *subtitle)
{
    set_font(p, 1, 19);
    colour(p, INK);
    char buf[8192], *lines[MAX_LINES];
    int n = wrap(p, title, TEXT_W, buf, sizeof buf, lines);
    for (int i = 0; i < n; i++) {
        show(p, MARGIN_L, p->y + 19, lines[i]);
        p->y += 25;
    }
    if (subtitle)
        para(p, subtitle, 9, 0, MUTED, 0);
}

void kb__pdfw_heading(kb__pdfw *p, int level, const char *s) { heading(p, level, s); }

void kb__pdfw_para(kb__pdfw *p, const char *s, double size, int muted)
{
    para(p, s, size, 0, muted ? MUTED : INK, 0);
}

void kb__pdfw_banner(kb__pdfw *p, const char *s, int amber)
{
    banner(p, s, amber ? AMBER : RED, amber ? 9 : 10);
}

void kb__pdfw_table(kb__pdfw *p, int ncols, const double *width, const char *const *header,
                    const int *right, double size, const char *const *cells, int nrows)
{
    table t = {0};
    t.ncols = ncols < MAX_COLS ? ncols : MAX_COLS;
    double total = 0;
    for (int c = 0; c < t.ncols; c++)
        total += width[c];
    for (int c = 0; c < t.ncols; c++) {
        t.width[c] = width[c] * (total > TEXT_W ? TEXT_W / total : 1.0);
        t.header[c] = header ? header[c] : NULL;
        t.right[c] = right ? right[c] : 0;
    }
    t.size = size;
    table_draw(p, &t, cells, nrows, NULL, 0);
}

void kb__pdfw_figure(kb__pdfw *p, const char *path, double aspect_fallback, const char *caption)
{
    figure_file(p, path, aspect_fallback, caption);
}

void kb__pdfw_plot(kb__pdfw *p, const kb__plot_file *pf, const char *caption)
{
    plot_figure(p, pf, caption);
}

void kb__pdfw_page_break(kb__pdfw *p) { page_break(p); }
