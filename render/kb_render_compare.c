/* kb_render_compare.c - two runs side by side on one colour scale
 * (kb_render_compare, `kneebench render --compare RUN_A RUN_B`).
 *
 * A compare frame (W x H, both multiples of 4) is four quarters:
 *   top left      run A's frame of the view (its own renderer at W/2 x H/2)
 *   top right     run B's frame at the same point of the cycle
 *   bottom left   pressure-like views whose surfaces coincide (the same
 *                 mesh and field faces in both runs): the difference
 *                 A - B, smooth, blue - white - red on a symmetric scale
 *                 (the largest |A - B| of the cycle); otherwise the peak
 *                 pressures of both runs over the cycle
 *   bottom right  the tibiofemoral and patellofemoral force of both runs
 *                 over the cycle, a cursor at the frame's step
 * Both renderers get the same scales (the larger peak of the two runs per
 * surface, or the given --pressure-scale), so equal colours mean equal
 * values across the halves. Each half carries a badge "A" / "B" and the
 * run's study, cycle and contact mode.
 *
 * Frames follow run A's steps (every stride-th); run B's step is the one
 * at the same fraction of its rows (equal for runs of the same cycle).
 */
#define _POSIX_C_SOURCE 200809L
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "kb_log.h"
#include "kb_render_internal.h"
#include "kb_util.h"

static const kb_rgb white = {240, 242, 245}, grey = {160, 166, 176};
static const kb_rgb colour_a = {255, 190, 60}, colour_b = {90, 200, 255};

typedef struct peaks {
    double insert, patella, force, von_mises;
} peaks;

static int run_peaks(const char *dir, peaks *p, kb_error *err)
{
    memset(p, 0, sizeof *p);
    kb_state_reader *rd = NULL;
    KB_CALL(kb_state_reader_open(dir, &rd, err));
    const kb_run_info *info = kb_state_reader_info(rd);
    int n = kb_state_reader_steps(rd), rc = KB_OK;
    for (int i = 0; i < n && rc == KB_OK; i++) {
        kb_step_state s;
        rc = kb_state_reader_read_step(rd, i, &s, err);
        if (rc)
            break;
        for (size_t k = 0; s.insert_pressure_MPa && k < info->n_insert_faces; k++)
            p->insert = fmax(p->insert, s.insert_pressure_MPa[k]);
        for (size_t k = 0; s.patella_pressure_MPa && k < info->n_patella_faces; k++)
            p->patella = fmax(p->patella, s.patella_pressure_MPa[k]);
        for (size_t k = 0; s.insert_von_mises_MPa && k < info->n_insert_faces; k++)
            p->von_mises = fmax(p->von_mises, s.insert_von_mises_MPa[k]);
        for (int t = info->with_patella ? 0 : 2; t < 4; t++)
            p->force = fmax(p->force, kb__tissue_force(&s, t));
    }
    kb_state_reader_destroy(&rd);
    return rc;
}

/* Same mesh and the same field faces: the face fields can be subtracted. */
static int same_surface(const kb_renderer *a, const kb_renderer *b, int body)
{
    const kb_state_mesh *ma = &a->info->mesh[body], *mb = &b->info->mesh[body];
    size_t na = body == KB_BODY_PATELLA ? a->info->n_patella_faces : a->info->n_insert_faces;
    size_t nb = body == KB_BODY_PATELLA ? b->info->n_patella_faces : b->info->n_insert_faces;
    const int32_t *fa = body == KB_BODY_PATELLA ? a->info->patella_faces : a->info->insert_faces;
    const int32_t *fb = body == KB_BODY_PATELLA ? b->info->patella_faces : b->info->insert_faces;
    if (!na || na != nb || ma->n_vertices != mb->n_vertices || ma->n_triangles != mb->n_triangles)
        return 0;
    if (memcmp(fa, fb, na * sizeof *fa) || memcmp(ma->triangles, mb->triangles, 3 * ma->n_triangles * sizeof(int32_t)))
        return 0;
    for (size_t i = 0; i < 3 * ma->n_vertices; i++)
        if (fabs(ma->vertices[i] - mb->vertices[i]) > 1e-9)
            return 0;
    return 1;
}

static int step_of_b(const kb_renderer *a, const kb_renderer *b, int step_a)
{
    if (a->n_steps <= 1)
        return 0;
    int s = (int)lround((double)step_a * (b->n_steps - 1) / (a->n_steps - 1));
    return s < 0 ? 0 : s >= b->n_steps ? b->n_steps - 1 : s;
}

static const float *field_of(const kb_renderer *r, int view, int step)
{
    const kb_step_state *s = &r->steps[step];
    return view == KB_VIEW_PATELLA ? s->patella_pressure_MPa
           : view == KB_VIEW_VONMISES ? s->insert_von_mises_MPa
                                      : s->insert_pressure_MPa;
}

static double norm3(const double v[3]) { return sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]); }

static int text(kb_cv_image *img, kb_cv_font *f, const char *s, double x, double y, double px, kb_rgb c,
                kb_cv_anchor a, kb_error *err)
{
    return kb_cv_text(img, f, s, x, y, (int)lround(px), c, a, 0, err);
}

/* The A / B badge and the run's label, at the bottom right of a half (the
 * footer line's free end). */
static int badge(kb_cv_image *img, kb_cv_font *f, const kb_renderer *r, int x0, const char *tag, kb_rgb col,
                 kb_error *err)
{
    double ts = r->text_px, x1 = x0 + r->width - 0.6 * ts, y = r->height - 2.0 * ts;
    char buf[256];
    snprintf(buf, sizeof buf, "%s / %s / %s", r->info->study_name, r->info->cycle_name,
             r->deformable ? "deformable insert" : "rigid contact");
    int tw = 0;
    KB_CALL(kb_cv_text_size(f, buf, (int)lround(0.75 * ts), &tw, NULL, NULL, err));
    kb_cv_rect(img, x1 - 2.0 * ts, y - 0.1 * ts, x1, y + 1.9 * ts, col, 0);
    KB_CALL(text(img, f, tag, x1 - 1.0 * ts, y + 0.9 * ts, 1.5 * ts, (kb_rgb){20, 20, 24}, KB_CV_CENTER_MIDDLE, err));
    KB_CALL(text(img, f, buf, x1 - 2.4 * ts, y + 0.9 * ts, 0.75 * ts, col, KB_CV_RIGHT_MIDDLE, err));
    return KB_OK;
}

/* Curves of two runs' quantity over the cycle in the rectangle (x, y, w, h):
 * A solid, B dashed, 0 .. the larger maximum. q: 0 |F_tf|, 1 |F_pf|,
 * 2 the insert's peak pressure, 3 the button's. */
static double quantity(const kb_step_state *s, int q)
{
    switch (q) {
    case 0: return norm3(s->F_tf);
    case 1: return norm3(s->F_pf);
    case 2: return fmax(s->p_max_MPa[0], s->p_max_MPa[1]);
    default: return s->p_max_MPa[2];
    }
}

static int curves(kb_cv_image *img, kb_cv_font *f, const kb_renderer *a, const kb_renderer *b, int q,
                  double x, double y, double w, double h, kb_error *err)
{
    static const char *names[4] = {"tibiofemoral force / N", "patellofemoral force / N",
                                   "insert peak pressure / MPa", "button peak pressure / MPa"};
    double ts = a->text_px, top = 0;
    const kb_renderer *rs[2] = {a, b};
    for (int k = 0; k < 2; k++)
        for (int i = 0; i < rs[k]->n_steps; i++)
            top = fmax(top, quantity(&rs[k]->steps[i], q));
    if (!(top > 0))
        top = 1;
    double px0 = x + 3.2 * ts, px1 = x + w - 0.8 * ts, py0 = y + 1.5 * ts, py1 = y + h - 1.6 * ts;
    KB_CALL(text(img, f, names[q], px0, y + 1.0 * ts, 0.8 * ts, white, KB_CV_LEFT_BASELINE, err));
    kb_cv_rect(img, px0, py0, px1, py1, grey, 1);
    char buf[32];
    snprintf(buf, sizeof buf, "%.0f", top);
    KB_CALL(text(img, f, buf, px0 - 0.3 * ts, py0, 0.7 * ts, grey, KB_CV_RIGHT_MIDDLE, err));
    KB_CALL(text(img, f, "0", px0 - 0.3 * ts, py1, 0.7 * ts, grey, KB_CV_RIGHT_MIDDLE, err));
    KB_CALL(text(img, f, "cycle %", 0.5 * (px0 + px1), py1 + 1.1 * ts, 0.7 * ts, grey, KB_CV_CENTER_BASELINE, err));
    for (int k = 0; k < 2; k++) {
        const kb_renderer *r = rs[k];
        double *xy = kb_malloc(sizeof(double) * 2 * (size_t)r->n_steps);
        KB_CHECK(err, xy != NULL, KB_EFAIL, "compare: out of memory");
        for (int i = 0; i < r->n_steps; i++) {
            double u = r->n_steps > 1 ? (double)i / (r->n_steps - 1) : 0;
            xy[2 * i] = px0 + u * (px1 - px0);
            xy[2 * i + 1] = py1 - quantity(&r->steps[i], q) / top * (py1 - py0);
        }
        kb_cv_polyline(img, xy, (size_t)r->n_steps, k ? colour_b : colour_a, 2, k ? 6 : 0);
        kb_free(xy);
    }
    return KB_OK;
}

/* The difference quarter's static parts: the view's base image of run A
 * (the lit surface), its title and colour bar replaced. */
static int diff_base(const kb_renderer *a, int view, double dscale, kb_cv_font *f, kb_cv_image **out,
                     kb_error *err)
{
    KB_CALL(kb_cv_image_create(a->width, a->height, kb__background, out, err));
    kb_cv_image *img = *out;
    const kb__camera *cam = &a->cam[view][0];
    /* only the 3D panel of the base (no overlays of run A) */
    kb_cv_image *panel = NULL;
    KB_CALL(kb_cv_image_create(a->width, a->height, kb__background, &panel, err));
    kb_cv_image_blit(a->stat[view].base, panel, 0, 0);
    for (int yy = cam->y; yy < cam->y + cam->h; yy++) {
        const uint8_t *src = kb_cv_image_row(panel, yy);
        uint8_t *dst = kb_cv_image_row(img, yy);
        if (src && dst)
            memcpy(dst + 3 * cam->x, src + 3 * cam->x, 3 * (size_t)cam->w);
    }
    kb_cv_image_destroy(&panel);
    double ts = a->text_px;
    char buf[128];
    snprintf(buf, sizeof buf, "difference A - B: %s", view == KB_VIEW_VONMISES ? "von Mises stress" : "contact pressure");
    KB_CALL(text(img, f, buf, 0.015 * a->width, 1.25 * ts, 1.0 * ts, white, KB_CV_LEFT_BASELINE, err));
    KB_CALL(text(img, f, "where both surfaces coincide; red: A higher, blue: B higher", 0.015 * a->width,
                 2.4 * ts, 0.7 * ts, grey, KB_CV_LEFT_BASELINE, err));
    const unsigned char(*cm)[3] = kb__render_diverging();
    int x = a->bar_x, y = a->bar_y, w = a->bar_w, h = a->bar_h;
    for (int i = 0; i < h; i++) {
        int idx = (int)lround(255.0 * (1.0 - (double)i / (h > 1 ? h - 1 : 1)));
        kb_cv_rect(img, x, y + i, x + w, y + i + 1, (kb_rgb){cm[idx][0], cm[idx][1], cm[idx][2]}, 0);
    }
    kb_cv_rect(img, x - 0.5, y - 0.5, x + w + 0.5, y + h + 0.5, grey, 1);
    KB_CALL(text(img, f, "A - B / MPa", x - 0.2 * w, y - 0.8 * ts, 0.8 * ts, white, KB_CV_LEFT_BASELINE, err));
    snprintf(buf, sizeof buf, "+%.3g", dscale);
    KB_CALL(text(img, f, buf, x + 1.4 * w, y, 0.75 * ts, white, KB_CV_LEFT_MIDDLE, err));
    KB_CALL(text(img, f, "0", x + 1.4 * w, y + 0.5 * h, 0.75 * ts, white, KB_CV_LEFT_MIDDLE, err));
    snprintf(buf, sizeof buf, "-%.3g", dscale);
    KB_CALL(text(img, f, buf, x + 1.4 * w, y + h, 0.75 * ts, white, KB_CV_LEFT_MIDDLE, err));
    return kb_cv_image_check(img, err);
}

typedef struct cmp_view {
    int view, diff;            /* diff: the surfaces coincide */
    double dscale;             /* symmetric difference scale */
    float *dfield;             /* n faces: work */
    kb_cv_image *dbase;        /* difference quarter's static image */
    kb_cv_video *video;
    char video_name[64];
} cmp_view;

static int compose(const kb_renderer *a, const kb_renderer *b, cmp_view *cv, int sa, kb_cv_image *qa,
                   kb_cv_image *qb, kb_cv_image *qd, const kb_cv_image *curves_img, kb_cv_image *frame,
                   kb_error *err)
{
    int sb = step_of_b(a, b, sa), hw = a->width, hh = a->height;
    KB_CALL(kb_renderer_draw((kb_renderer *)a, cv->view, sa, qa, err));
    KB_CALL(kb_renderer_draw((kb_renderer *)b, cv->view, sb, qb, err));
    KB_CALL(badge(qa, a->font, a, 0, "A", colour_a, err));
    KB_CALL(badge(qb, b->font, b, 0, "B", colour_b, err));
    kb_cv_image_blit(qa, frame, 0, 0);
    kb_cv_image_blit(qb, frame, hw, 0);
    if (cv->diff) {
        size_t n = cv->view == KB_VIEW_PATELLA ? a->info->n_patella_faces : a->info->n_insert_faces;
        const float *fa = field_of(a, cv->view, sa), *fb = field_of(b, cv->view, sb);
        for (size_t k = 0; k < n; k++)
            cv->dfield[k] = (fa ? fa[k] : 0) - (fb ? fb[k] : 0);
        kb_cv_image_blit(cv->dbase, qd, 0, 0);
        kb__field_draw_signed(&a->stat[cv->view], cv->dfield, n, kb__render_diverging(), cv->dscale, a->width, qd);
    } else {
        kb_cv_image_clear(qd, kb__background);
        KB_CALL(curves(qd, a->font, a, b, 2, 0, 0, hw, 0.5 * hh, err));
        if (a->info->with_patella && b->info->with_patella)
            KB_CALL(curves(qd, a->font, a, b, 3, 0, 0.5 * hh, hw, 0.5 * hh, err));
    }
    kb_cv_image_blit(qd, frame, 0, hh);
    kb_cv_image_blit(curves_img, frame, hw, hh);
    /* the cursor: the frame's point of the cycle in both curve panels */
    double u = a->n_steps > 1 ? (double)sa / (a->n_steps - 1) : 0, ts = a->text_px;
    double x = hw + 3.2 * ts + u * (hw - 4.0 * ts);
    kb_cv_line(frame, x, hh + 1.5 * ts, x, 2 * hh - 1.6 * ts, white, 1);
    if (!cv->diff) {
        double xl = 3.2 * ts + u * (hw - 4.0 * ts);
        kb_cv_line(frame, xl, hh + 1.5 * ts, xl, 2 * hh - 1.6 * ts, white, 1);
    }
    return kb_cv_image_check(frame, err);
}

int kb_render_compare(const char *run_a, const char *run_b, const kb_render_desc *desc, const char *out_dir,
                      int force, kb_render_summary *sum, kb_error *err)
{
    kb_render_summary local;
    if (!sum)
        sum = &local;
    memset(sum, 0, sizeof *sum);
    double t0 = kb_now();
    kb_render_desc d;
    memset(&d, 0, sizeof d);
    if (desc)
        d = *desc;
    if (d.width == 0 && d.height == 0) {
        d.width = 1280;
        d.height = 720;
    }
    KB_CHECK(err, d.width % 4 == 0 && d.height % 4 == 0 && d.width >= 128 && d.height >= 128, KB_EINPUT,
             "--size %dx%d: a compare frame is four quarters of even size: expected multiples of 4, "
             "at least 128x128", d.width, d.height);
    peaks pa, pb;
    KB_CALL(run_peaks(run_a, &pa, err));
    KB_CALL(run_peaks(run_b, &pb, err));
    kb_render_desc h = d;
    h.width = d.width / 2;
    h.height = d.height / 2;
    h.no_video = 1;
    h.quiet_progress = 1;
    if (!(d.pressure_scale_MPa > 0)) {
        double pi = fmax(pa.insert, pb.insert), pp = fmax(pa.patella, pb.patella);
        h.pressure_scale_MPa = pi > 0 ? pi : 1;
        h.patella_scale_MPa = pp > 0 ? pp : 1;
    }
    h.force_scale_N = fmax(1, fmax(pa.force, pb.force));
    h.von_mises_scale_MPa = fmax(pa.von_mises, pb.von_mises) > 0 ? fmax(pa.von_mises, pb.von_mises) : 0;
    kb_renderer *a = NULL, *b = NULL;
    int rc = kb_renderer_create(run_a, &h, &a, err);
    if (rc == KB_OK)
        rc = kb_renderer_create(run_b, &h, &b, err);
    if (rc) {
        kb_renderer_destroy(&a);
        kb_renderer_destroy(&b);
        return rc;
    }
    unsigned views = kb_renderer_views(a) & kb_renderer_views(b);
    if (!views || (d.views && views != (d.views & views)) || (d.views && (d.views & ~views))) {
        rc = kb_error_set(err, KB_EINPUT, __FILE__, __LINE__,
                          "compare %s and %s: the views asked for are not in both runs (A has 0x%x, B "
                          "0x%x: a no-patella or rigid run lacks patella/tracking or vonmises)",
                          run_a, run_b, kb_renderer_views(a), kb_renderer_views(b));
        kb_renderer_destroy(&a);
        kb_renderer_destroy(&b);
        return rc;
    }
    sum->views = views;
    sum->steps_available = a->n_steps;
    sum->steps_planned = a->info->n_steps + 1;
    sum->complete = a->complete && b->complete;
    sum->pressure_scale_MPa = a->pressure_scale_MPa;
    sum->patella_scale_MPa = a->patella_scale_MPa;
    sum->force_scale_N = a->force_scale_N;
    sum->von_mises_scale_MPa = kb_renderer_von_mises_scale(a);
    sum->stride = a->desc.stride;

    kb_outdir od;
    rc = kb_outdir_begin(&od, out_dir, force, err);
    if (rc) {
        kb_renderer_destroy(&a);
        kb_renderer_destroy(&b);
        return rc;
    }
    cmp_view cvs[KB_VIEW_COUNT];
    memset(cvs, 0, sizeof cvs);
    int nv = 0;
    kb_cv_image *qa = NULL, *qb = NULL, *qd = NULL, *cur = NULL, *frame = NULL;
    FILE *man = NULL;
    kb_csv_writer mw = {0};
    char man_path[4400] = "manifest.csv";
    char path[4400];
    rc = kb_cv_image_create(h.width, h.height, kb__background, &qa, err);
    if (!rc)
        rc = kb_cv_image_create(h.width, h.height, kb__background, &qb, err);
    if (!rc)
        rc = kb_cv_image_create(h.width, h.height, kb__background, &qd, err);
    if (!rc)
        rc = kb_cv_image_create(h.width, h.height, kb__background, &cur, err);
    if (!rc)
        rc = kb_cv_image_create(d.width, d.height, kb__background, &frame, err);
    if (!rc) {
        rc = curves(cur, a->font, a, b, 0, 0, 0, h.width, 0.5 * h.height, err);
        if (!rc && a->info->with_patella && b->info->with_patella)
            rc = curves(cur, a->font, a, b, 1, 0, 0.5 * h.height, h.width, 0.5 * h.height, err);
        if (!rc)
            rc = text(cur, a->font, "A solid, B dashed", h.width - 0.8 * a->text_px, 1.0 * a->text_px,
                      0.7 * a->text_px, grey, KB_CV_RIGHT_BASELINE, err);
    }
    for (int v = 0; v < KB_VIEW_COUNT && rc == KB_OK; v++) {
        if (!(views & KB_VIEW_BIT(v)))
            continue;
        cmp_view *cv = &cvs[nv++];
        cv->view = v;
        int body = v == KB_VIEW_PATELLA ? KB_BODY_PATELLA : KB_BODY_INSERT;
        cv->diff = kb__view_recoloured(v) && same_surface(a, b, body);
        if (cv->diff) {
            size_t n = body == KB_BODY_PATELLA ? a->info->n_patella_faces : a->info->n_insert_faces;
            cv->dfield = kb_malloc(sizeof(float) * (n ? n : 1));
            if (!cv->dfield) {
                rc = kb_error_set(err, KB_EFAIL, __FILE__, __LINE__, "compare: out of memory");
                break;
            }
            double m = 0;
            for (int sa = 0; sa < a->n_steps; sa++) {
                const float *fa = field_of(a, v, sa), *fb = field_of(b, v, step_of_b(a, b, sa));
                for (size_t k = 0; k < n; k++)
                    m = fmax(m, fabs((fa ? fa[k] : 0) - (fb ? fb[k] : 0)));
            }
            cv->dscale = m > 0 ? m : 1;
            rc = diff_base(a, v, cv->dscale, a->font, &cv->dbase, err);
        }
        if (rc == KB_OK && !d.no_video) {
            char stem[4200];
            snprintf(stem, sizeof stem, "%s/compare_%s", od.tmp_path, kb_render_view_name(v));
            kb_cv_video_desc vd = {d.width, d.height, a->desc.fps, 1};
            rc = kb_cv_video_open(stem, &vd, &cv->video, err);
            if (rc == KB_OK) {
                const char *p = kb_cv_video_path(cv->video), *slash = strrchr(p, '/');
                snprintf(cv->video_name, sizeof cv->video_name, "%s", slash ? slash + 1 : p);
                snprintf(sum->codec, sizeof sum->codec, "%s", kb_cv_video_codec(cv->video));
            }
        }
    }
    if (rc == KB_OK) {
        snprintf(path, sizeof path, "%s/manifest.csv", od.tmp_path);
        man = fopen(path, "w");
        if (!man)
            rc = kb_error_set(err, KB_EFAIL, __FILE__, __LINE__, "%s: cannot write", path);
        else {
            snprintf(man_path, sizeof man_path, "%s", path);
            kb_csv_writer_init(&mw, man);
            rc = kb__manifest_header(&mw, man_path, err);
        }
    }
    /* key frames: run A's peak TF (and peak PF) step */
    int keys[2] = {a->step_peak_tf, a->info->with_patella ? a->step_peak_pf : -1};
    const char *key_names[2] = {"peak_tf", "peak_pf"};
    int stride = a->desc.stride > 0 ? a->desc.stride : 1;
    for (int i = 0; i < nv && rc == KB_OK; i++) {
        cmp_view *cv = &cvs[i];
        if (cv->video)
            rc = kb__manifest_row(&mw, "video", kb_render_view_name(cv->view), NULL, -1, NAN,
                                  cv->video_name, man_path, err);
        for (int s = 0; s < a->n_steps && rc == KB_OK; s++) {
            int to_video = cv->video && s % stride == 0;
            int key = (s == keys[0]) | (s == keys[1]) << 1;
            if (!to_video && !key)
                continue;
            rc = compose(a, b, cv, s, qa, qb, qd, cur, frame, err);
            if (rc == KB_OK && to_video) {
                rc = kb_cv_video_write(cv->video, frame, err);
                sum->frames_per_view += i == 0;
            }
            for (int k = 0; k < 2 && rc == KB_OK; k++)
                if (key >> k & 1) {
                    snprintf(path, sizeof path, "%s/compare_%s_%s.png", od.tmp_path, kb_render_view_name(cv->view),
                             key_names[k]);
                    rc = kb_cv_image_write_png(frame, path, err);
                    char png[96];
                    snprintf(png, sizeof png, "compare_%s_%s.png", kb_render_view_name(cv->view),
                             key_names[k]);
                    if (rc == KB_OK)
                        rc = kb__manifest_row(&mw, "keyframe", kb_render_view_name(cv->view),
                                              key_names[k], s, a->steps[s].flexion_deg, png, man_path,
                                              err);
                    sum->n_keyframes++;
                }
        }
        if (rc == KB_OK && cv->video) {
            rc = kb_cv_video_close(&cv->video, err);
            sum->n_videos += rc == KB_OK;
        }
    }
    if (man) {
        int bad = ferror(man) | (fclose(man) != 0);
        if (rc == KB_OK && bad)
            rc = kb_error_set(err, KB_EFAIL, __FILE__, __LINE__, "%s/manifest.csv: write failed", out_dir);
    }
    if (rc == KB_OK)
        rc = kb_outdir_commit(&od, err);
    else
        kb_outdir_abort(&od);
    for (int i = 0; i < nv; i++) {
        kb_cv_video_abort(&cvs[i].video);
        kb_cv_image_destroy(&cvs[i].dbase);
        kb_free(cvs[i].dfield);
    }
    kb_cv_image_destroy(&qa);
    kb_cv_image_destroy(&qb);
    kb_cv_image_destroy(&qd);
    kb_cv_image_destroy(&cur);
    kb_cv_image_destroy(&frame);
    kb_renderer_destroy(&a);
    kb_renderer_destroy(&b);
    sum->seconds = kb_now() - t0;
    snprintf(sum->dir, sizeof sum->dir, "%s", out_dir);
    return rc;
}
