/* kb_render_compose.c - one frame of a view from its static layer, what GL
 * drew for the step and the step's overlays (see kb_render_internal.h). */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "kb_render_internal.h"

/* The field, colormap and scale of a recoloured view at step; the
 * iso-line labels (value in MPa, light with a dark halo) on each line's
 * outermost point in each half of the panel, left out where a lower
 * level's label already is. */
static int recolour(const kb_renderer *r, int view, int step, kb_cv_font *font, kb_cv_image *img,
                    kb_error *err)
{
    const kb_step_state *s = &r->steps[step];
    const kb__static_view *sv = &r->stat[view];
    const kb__camera *cam = &r->cam[view][0];
    kb__iso_labels lab;
    lab.x_mid = cam->x + cam->w / 2;
    const float *field;
    size_t nf = r->info->n_insert_faces;
    double scale;
    const unsigned char(*cmap)[3] = kb__render_viridis();
    switch (view) {
    case KB_VIEW_INSERT:
        field = s->insert_pressure_MPa;
        scale = r->pressure_scale_MPa;
        break;
    case KB_VIEW_PATELLA:
        field = s->patella_pressure_MPa;
        nf = r->info->n_patella_faces;
        scale = r->patella_scale_MPa;
        break;
    default: /* KB_VIEW_VONMISES */
        field = s->insert_von_mises_MPa;
        scale = r->von_mises_scale_MPa;
        cmap = kb__render_plasma();
        break;
    }
    kb__field_draw(sv, field, nf, cmap, scale, r->width, img, &lab);
    int px = (int)lround(0.62 * r->text_px);
    double boxes[2 * KB__ISO_MAX][4];
    int nb = 0;
    for (int l = 0; l < lab.n; l++)
        for (int h = 0; h < 2; h++) {
            if (lab.y[l][h] < 0)
                continue;
            char buf[32];
            snprintf(buf, sizeof buf, lab.step >= 1 ? "%.0f" : "%.2g", (l + 1) * lab.step);
            int tw = 0, ta = 0, td = 0;
            KB_CALL(kb_cv_text_size(font, buf, px, &tw, &ta, &td, err));
            double x = lab.x[l][h], y = lab.y[l][h];
            double b[4] = {x - 0.5 * tw - 1, y - 0.5 * (ta + td) - 1, x + 0.5 * tw + 1, y + 0.5 * (ta + td) + 1};
            int clash = 0;
            for (int k = 0; k < nb && !clash; k++)
                clash = b[0] < boxes[k][2] && boxes[k][0] < b[2] && b[1] < boxes[k][3] && boxes[k][1] < b[3];
            if (clash)
                continue; /* a lower level's label is there */
            memcpy(boxes[nb++], b, sizeof b);
            kb_rgb dark = {16, 18, 24}, light = {250, 250, 250};
            for (int d = 0; d < 4; d++)
                KB_CALL(kb_cv_text(img, font, buf, x + (d & 1 ? 1 : -1), y + (d & 2 ? 1 : -1), px, dark,
                                   KB_CV_CENTER_MIDDLE, 0, err));
            KB_CALL(kb_cv_text(img, font, buf, x, y, px, light, KB_CV_CENTER_MIDDLE, 0, err));
        }
    return KB_OK;
}

static uint8_t over(unsigned premultiplied, unsigned below, unsigned inverse_alpha)
{
    unsigned v = premultiplied + (below * inverse_alpha + 127) / 255;
    return (uint8_t)(v > 255 ? 255 : v);
}

/* Puts a rectangle of RGBA pixels (bottom-up rows) into img: opaque, or
 * premultiplied by coverage and blended over what is there. */
static void put_rect(const int rect[4], const uint8_t *rgba, int premultiplied, kb_cv_image *img)
{
    int x0 = rect[0], y0 = rect[1], w = rect[2], h = rect[3];
    for (int y = 0; y < h; y++) {
        uint8_t *dst = kb_cv_image_row(img, y0 + y);
        if (!dst)
            continue;
        dst += 3 * x0;
        const uint8_t *src = rgba + (size_t)4 * w * (h - 1 - y);
        if (!premultiplied) {
            for (int x = 0; x < w; x++, dst += 3, src += 4) {
                dst[0] = src[2];
                dst[1] = src[1];
                dst[2] = src[0];
            }
        } else {
            for (int x = 0; x < w; x++, dst += 3, src += 4) {
                unsigned a = src[3];
                if (a == 0)
                    continue;
                unsigned ia = 255 - a;
                dst[0] = over(src[2], dst[0], ia);
                dst[1] = over(src[1], dst[1], ia);
                dst[2] = over(src[0], dst[2], ia);
            }
        }
    }
}

int kb__compose(const kb_renderer *r, int view, int step, const kb__frame_data *fd,
                kb_cv_font *font, kb_cv_image *img, kb_error *err)
{
    const kb__static_view *sv = &r->stat[view];
    KB_CHECK(err, sv->base != NULL, KB_EFAIL, "internal: view %s has no static layer",
             kb_render_view_name(view));
    kb_cv_image_blit(sv->base, img, 0, 0);
    if (kb__view_recoloured(view)) {
        KB_CALL(recolour(r, view, step, font, img, err));
    } else {
        size_t off = 0;
        for (int i = 0; i < fd->n_rects; i++) {
            put_rect(fd->rect[i], fd->rgba + off, fd->premultiplied, img);
            off += (size_t)fd->rect[i][2] * fd->rect[i][3] * 4;
        }
    }
    KB_CALL(kb__overlay_step(r, view, step, font, img, err));
    return kb_cv_image_check(img, err); /* a failed drawing call of the overlays */
}
