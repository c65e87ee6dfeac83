/* kb_render_compose.c - one frame of a view from its static layer, what GL
 * drew for the step and the step's overlays (see kb_render_internal.h). */
#include <math.h>
#include <string.h>

#include "kb_render_internal.h"

/* Recoloured views: the pixels covered by pressure faces take the colour of
 * a per-face field (one value per face in field order). Each pixel
 * averages its 2x2 samples: a sample on a face with value v > 0 takes the
 * colormap colour of v / scale times the face's shading, any other sample
 * the base image's colour. */
static void recolour_faces(const kb__static_view *sv, const float *field,
                           const unsigned char (*cmap)[3], double scale, int W, kb_cv_image *img)
{
    if (!field)
        return;
    const double k = 255.0 / scale;
    for (size_t i = 0; i < sv->n_active; i++) {
        const int32_t *face = sv->active_face + 4 * i;
        const uint8_t *shade = sv->active_shade + 4 * i;
        int32_t pix = sv->active_pixel[i];
        uint8_t *dst = kb_cv_image_row(img, pix / W) + 3 * (pix % W); /* BGR */
        int any = 0;
        for (int s = 0; s < 4; s++)
            any |= face[s] >= 0 && field[face[s]] > 0;
        if (!any)
            continue;
        unsigned sum[3] = {0, 0, 0};
        for (int s = 0; s < 4; s++) {
            float v = face[s] >= 0 ? field[face[s]] : 0;
            if (v > 0) {
                double t = v * k;
                int idx = t >= 255 ? 255 : (int)lround(t);
                const unsigned char *c = cmap[idx];
                /* the same rounding as 8-bit output of c * shade */
                sum[0] += (unsigned)((c[2] * shade[s] + 127) / 255);
                sum[1] += (unsigned)((c[1] * shade[s] + 127) / 255);
                sum[2] += (unsigned)((c[0] * shade[s] + 127) / 255);
            } else {
                sum[0] += dst[0];
                sum[1] += dst[1];
                sum[2] += dst[2];
            }
        }
        dst[0] = (uint8_t)((sum[0] + 2) / 4);
        dst[1] = (uint8_t)((sum[1] + 2) / 4);
        dst[2] = (uint8_t)((sum[2] + 2) / 4);
    }
}

/* The field, colormap and scale of a recoloured view at step. */
static void recolour(const kb_renderer *r, int view, int step, kb_cv_image *img)
{
    const kb_step_state *s = &r->steps[step];
    const kb__static_view *sv = &r->stat[view];
    switch (view) {
    case KB_VIEW_INSERT:
        recolour_faces(sv, s->insert_pressure_MPa, kb__render_viridis(), r->pressure_scale_MPa,
                       r->width, img);
        break;
    case KB_VIEW_PATELLA:
        recolour_faces(sv, s->patella_pressure_MPa, kb__render_viridis(), r->patella_scale_MPa,
                       r->width, img);
        break;
    default: /* KB_VIEW_VONMISES */
        recolour_faces(sv, s->insert_von_mises_MPa, kb__render_plasma(), r->von_mises_scale_MPa,
                       r->width, img);
        break;
    }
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
        recolour(r, view, step, img);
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
