/* kb_render_montage.c - one picture of many runs' insert pressure at each
 * run's peak tibiofemoral step, on one colour scale (the study report's
 * montage; see kb_render.h). */
#define _POSIX_C_SOURCE 200809L
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "kb_render_internal.h"
#include "kb_util.h"

/* The tile each run is drawn at, then shrunk by area averaging (sharp text
 * and anti-aliased edges at the montage's size). */
enum { TILE_W = 640, TILE_H = 360, SHRINK = 2, MAX_COLS = 5 };

int kb_render_montage(const char *const *run_dirs, const char *const *labels, int n,
                      double pressure_scale_MPa, const char *png_path, kb_render_montage_info *info,
                      kb_error *err)
{
    kb_render_montage_info local;
    if (!info)
        info = &local;
    memset(info, 0, sizeof *info);
    KB_CHECK(err, n > 0, KB_EINPUT, "montage: no run to draw");
    /* the one scale: the largest insert pressure of all runs (or the given one) */
    double scale = pressure_scale_MPa;
    if (!(scale > 0)) {
        for (int i = 0; i < n; i++) {
            kb_state_reader *rd = NULL;
            KB_CALL(kb_state_reader_open(run_dirs[i], &rd, err));
            const kb_run_info *ri = kb_state_reader_info(rd);
            int ns = kb_state_reader_steps(rd), rc = KB_OK;
            for (int s = 0; s < ns && rc == KB_OK; s++) {
                kb_step_state st;
                rc = kb_state_reader_read_step(rd, s, &st, err);
                for (size_t k = 0; rc == KB_OK && st.insert_pressure_MPa && k < ri->n_insert_faces; k++)
                    scale = fmax(scale, st.insert_pressure_MPa[k]);
            }
            kb_state_reader_destroy(&rd);
            KB_CALL(rc);
        }
        if (!(scale > 0))
            scale = 1;
    }
    int cols = n < MAX_COLS ? n : MAX_COLS, rows = (n + cols - 1) / cols;
    int tw = TILE_W / SHRINK, th = TILE_H / SHRINK, label_h = 22;
    kb_cv_image *out = NULL, *tile = NULL, *small = NULL;
    KB_CALL(kb_cv_image_create(cols * tw, rows * (th + label_h), kb__background, &out, err));
    int rc = kb_cv_image_create(TILE_W, TILE_H, kb__background, &tile, err);
    if (rc == KB_OK)
        rc = kb_cv_image_create(tw, th, kb__background, &small, err);
    kb_render_desc d;
    memset(&d, 0, sizeof d);
    d.width = TILE_W;
    d.height = TILE_H;
    d.views = KB_VIEW_BIT(KB_VIEW_INSERT);
    d.pressure_scale_MPa = scale;
    d.no_video = 1;
    d.quiet_progress = 1;
    for (int i = 0; i < n && rc == KB_OK; i++) {
        kb_renderer *r = NULL;
        rc = kb_renderer_create(run_dirs[i], &d, &r, err);
        if (rc)
            break;
        int step = r->step_peak_tf;
        rc = kb_renderer_draw(r, KB_VIEW_INSERT, step, tile, err);
        if (rc == KB_OK)
            rc = kb_cv_image_resize(tile, small, err);
        int x = (i % cols) * tw, y = (i / cols) * (th + label_h);
        if (rc == KB_OK) {
            kb_cv_image_blit(small, out, x, y + label_h);
            char buf[256];
            snprintf(buf, sizeof buf, "%s  (step %d, F_tf %.0f N)", labels && labels[i] ? labels[i] : run_dirs[i],
                     step, sqrt(r->steps[step].F_tf[0] * r->steps[step].F_tf[0] +
                                r->steps[step].F_tf[1] * r->steps[step].F_tf[1] +
                                r->steps[step].F_tf[2] * r->steps[step].F_tf[2]));
            rc = kb_cv_text(out, r->font, buf, x + 6, y + label_h - 6, 13, (kb_rgb){240, 242, 245},
                            KB_CV_LEFT_BASELINE, 0, err);
        }
        if (rc == KB_OK && i == 0)
            info->first_step = step;
        kb_renderer_destroy(&r);
    }
    if (rc == KB_OK)
        rc = kb_cv_image_write_png(out, png_path, err);
    if (rc == KB_OK) {
        info->n = n;
        info->scale_MPa = scale;
        info->width = kb_cv_image_width(out);
        info->height = kb_cv_image_height(out);
    }
    kb_cv_image_destroy(&out);
    kb_cv_image_destroy(&tile);
    kb_cv_image_destroy(&small);
    return rc;
}

int kb_render_study_montage(const char *const *run_dirs, const char *const *labels, int n, const char *png_path,
                            kb_error *err)
{
    return kb_render_montage(run_dirs, labels, n, 0, png_path, NULL, err);
}
