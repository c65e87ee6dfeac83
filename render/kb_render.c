/* kb_render.c - the renderer handle: options, the step cache, colour scales,
 * key steps, single frames and projection. */
#define _POSIX_C_SOURCE 200809L
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "kb_log.h"
#include "kb_render_internal.h"
#include "kb_util.h"

/* The automatic stride keeps a cycle's videos at most this many frames long. */
#define KB__AUTO_FRAMES 151

static int resolve_desc(const kb_render_desc *in, kb_render_desc *d, kb_error *err)
{
    kb_render_desc z;
    memset(&z, 0, sizeof z);
    *d = in ? *in : z;
    if (d->width == 0 && d->height == 0) {
        d->width = 1280;
        d->height = 720;
    }
    KB_CHECK(err, d->width >= 64 && d->height >= 64 && d->width <= 8192 && d->height <= 8192, KB_EINPUT,
             "--size %dx%d: expected WxH between 64x64 and 8192x8192 pixels", d->width, d->height);
    KB_CHECK(err, d->width % 2 == 0 && d->height % 2 == 0, KB_EINPUT,
             "--size %dx%d: expected even width and height (H.264 needs them)", d->width, d->height);
    if (d->fps == 0)
        d->fps = 30;
    KB_CHECK(err, d->fps > 0 && d->fps <= 240 && isfinite(d->fps), KB_EINPUT,
             "--fps %g: expected frames per second in (0, 240]", d->fps);
    KB_CHECK(err, d->every >= 0, KB_EINPUT, "--every %d: expected a step count >= 0 (0 = none)", d->every);
    KB_CHECK(err, d->stride >= 0, KB_EINPUT, "--stride %d: expected a step count >= 1", d->stride);
    KB_CHECK(err, d->pressure_scale_MPa >= 0 && isfinite(d->pressure_scale_MPa), KB_EINPUT,
             "--pressure-scale %g: expected MPa > 0 (or 0 for the peak of the run)", d->pressure_scale_MPa);
    if (d->samples == 0)
        d->samples = 4;
    KB_CHECK(err, d->patella_scale_MPa >= 0 && d->force_scale_N >= 0 && d->von_mises_scale_MPa >= 0 &&
                      isfinite(d->patella_scale_MPa + d->force_scale_N + d->von_mises_scale_MPa),
             KB_EINPUT, "colour scales: expected values >= 0 (0 = the run's peak)");
    KB_CHECK(err, d->samples >= 1 && d->samples <= 8, KB_EINPUT,
             "samples %d: expected 1 (no multisampling) to 8", d->samples);
    KB_CHECK(err, (d->views & ~KB_VIEW_ALL) == 0, KB_EINPUT, "views mask 0x%x: unknown view bits", d->views);
    return KB_OK;
}

static int read_steps(kb_renderer *r, kb_error *err)
{
    const kb_run_info *info = r->info;
    size_t ni = info->n_insert_faces, np = info->n_patella_faces;
    size_t n_insert = (size_t)r->n_steps * (ni ? ni : 1);
    r->steps = kb_calloc((size_t)r->n_steps, sizeof *r->steps);
    r->insert_pressure = kb_calloc(n_insert, sizeof(float));
    r->patella_pressure = kb_calloc((size_t)r->n_steps * (np ? np : 1), sizeof(float));
    if (r->deformable) {
        r->insert_von_mises = kb_calloc(n_insert, sizeof(float));
        r->insert_eqps = kb_calloc(n_insert, sizeof(float));
    }
    KB_CHECK(err, r->steps && r->insert_pressure && r->patella_pressure &&
                      (!r->deformable || (r->insert_von_mises && r->insert_eqps)),
             KB_EFAIL, "%s: out of memory caching %d steps", r->run_dir, r->n_steps);
    for (int i = 0; i < r->n_steps; i++) {
        kb_step_state s;
        int rc = kb_state_reader_read_step(r->reader, i, &s, err);
        if (rc)
            return kb_error_set(err, rc, __FILE__, __LINE__, "%s: step %d", r->run_dir, i);
        float *pi = r->insert_pressure + (size_t)i * ni, *pp = r->patella_pressure + (size_t)i * np;
        if (ni && s.insert_pressure_MPa)
            memcpy(pi, s.insert_pressure_MPa, ni * sizeof(float));
        if (np && s.patella_pressure_MPa)
            memcpy(pp, s.patella_pressure_MPa, np * sizeof(float));
        s.insert_pressure_MPa = ni ? pi : NULL;
        s.patella_pressure_MPa = np ? pp : NULL;
        const float *vm = s.insert_von_mises_MPa, *eq = s.insert_eqps;
        s.insert_von_mises_MPa = s.insert_eqps = NULL;
        if (r->deformable && ni) {
            float *cvm = r->insert_von_mises + (size_t)i * ni, *ceq = r->insert_eqps + (size_t)i * ni;
            if (vm)
                memcpy(cvm, vm, ni * sizeof(float));
            if (eq)
                memcpy(ceq, eq, ni * sizeof(float));
            s.insert_von_mises_MPa = cvm;
            s.insert_eqps = ceq;
        }
        r->steps[i] = s;
    }
    return KB_OK;
}

static double norm3(const double v[3]) { return sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]); }

static void scales_and_key_steps(kb_renderer *r)
{
    const kb_run_info *info = r->info;
    double peak = 0, peak_pat = 0, fmax_ = 0, best_pf = -1, best_tf = -1, best_flex = -INFINITY;
    size_t ni = info->n_insert_faces, np = info->n_patella_faces;
    for (int i = 0; i < r->n_steps; i++) {
        const kb_step_state *s = &r->steps[i];
        for (size_t k = 0; k < ni; k++)
            if (r->insert_pressure[(size_t)i * ni + k] > peak)
                peak = r->insert_pressure[(size_t)i * ni + k];
        for (size_t k = 0; k < np; k++)
            if (r->patella_pressure[(size_t)i * np + k] > peak_pat)
                peak_pat = r->patella_pressure[(size_t)i * np + k];
        for (int t = info->with_patella ? 0 : 2; t < 4; t++)
            fmax_ = fmax(fmax_, kb__tissue_force(s, t));
        double pf = norm3(s->F_pf), tf = norm3(s->F_tf);
        if (pf > best_pf) {
            best_pf = pf;
            r->step_peak_pf = i;
        }
        if (tf > best_tf) {
            best_tf = tf;
            r->step_peak_tf = i;
        }
        if (s->flexion_deg > best_flex) {
            best_flex = s->flexion_deg;
            r->step_max_flexion = i;
        }
    }
    /* One fixed scale per run and surface: the insert's and the button's
     * peaks differ several-fold (a dome on the trochlea against conforming
     * dishes), and one shared scale left the insert maps dark. */
    r->peak_pressure_MPa = peak;
    r->peak_patella_MPa = peak_pat;
    r->pressure_scale_MPa = r->desc.pressure_scale_MPa > 0 ? r->desc.pressure_scale_MPa
                            : peak > 0                     ? peak
                                                           : 1.0;
    r->patella_scale_MPa = r->desc.patella_scale_MPa > 0    ? r->desc.patella_scale_MPa
                           : r->desc.pressure_scale_MPa > 0 ? r->desc.pressure_scale_MPa
                           : peak_pat > 0                   ? peak_pat
                                                            : 1.0;
    r->force_scale_N = r->desc.force_scale_N > 0 ? r->desc.force_scale_N : fmax_ > 1 ? fmax_ : 1.0;
    /* von Mises: its own scale, the run's peak (--pressure-scale is for pressure) */
    double peak_vm = 0;
    if (r->insert_von_mises)
        for (size_t k = 0; k < (size_t)r->n_steps * ni; k++)
            if (r->insert_von_mises[k] > peak_vm)
                peak_vm = r->insert_von_mises[k];
    r->von_mises_scale_MPa = r->desc.von_mises_scale_MPa > 0 ? r->desc.von_mises_scale_MPa
                             : peak_vm > 0                  ? peak_vm
                                                            : 1.0;
}

int kb_renderer_create(const char *run_dir, const kb_render_desc *desc, kb_renderer **out,
                       kb_error *err)
{
    *out = NULL;
    kb_render_desc d;
    KB_CALL(resolve_desc(desc, &d, err));
    /* cheap checks first: a bad driver crashes OSMesa, a missing font throws late */
    KB_CALL(kb_render_check_environment(err));
    kb_renderer *r = kb_calloc(1, sizeof *r);
    KB_CHECK(err, r != NULL, KB_EFAIL, "renderer: out of memory");
    r->desc = d;
    r->width = d.width;
    r->height = d.height;
    snprintf(r->run_dir, sizeof r->run_dir, "%s", run_dir);
    int rc = kb_cv_font_open(d.font_path, &r->font, err);
    if (rc)
        goto fail;
    rc = kb_state_reader_open(run_dir, &r->reader, err);
    if (rc)
        goto fail;
    r->info = kb_state_reader_info(r->reader);
    r->n_steps = kb_state_reader_steps(r->reader);
    r->complete = kb_state_reader_complete(r->reader);
    if (r->n_steps <= 0) {
        rc = kb_error_set(err, KB_EINPUT, __FILE__, __LINE__,
                          "%s: the state holds no step (nothing to render)", run_dir);
        goto fail;
    }
    r->deformable = r->info->insert_volume.n_elements > 0;
    if ((d.views & KB_VIEW_BIT(KB_VIEW_VONMISES)) && !r->deformable) {
        rc = kb_error_set(err, KB_EINPUT, __FILE__, __LINE__,
                          "%s: view 'vonmises' needs a deformable run (solver.mode: deformable); "
                          "this run is rigid (its state has no insert volume mesh, no von Mises "
                          "stress)",
                          run_dir);
        goto fail;
    }
    unsigned have = KB_VIEW_ALL;
    if (!r->info->with_patella || r->info->mesh[KB_BODY_PATELLA].n_triangles == 0)
        have &= ~(KB_VIEW_BIT(KB_VIEW_PATELLA) | KB_VIEW_BIT(KB_VIEW_TRACKING));
    if (!r->deformable)
        have &= ~KB_VIEW_BIT(KB_VIEW_VONMISES);
    r->views = (d.views ? d.views : KB_VIEW_ALL) & have;
    if (!r->views) {
        rc = kb_error_set(err, KB_EINPUT, __FILE__, __LINE__,
                          "%s: the run has no patella (no-patella model), so it has no patella or "
                          "tracking views; ask for insert or overview",
                          run_dir);
        goto fail;
    }
    if (r->desc.stride == 0) {
        /* automatic: at most KB__AUTO_FRAMES video frames for the planned cycle */
        int planned = r->info->n_steps > r->n_steps - 1 ? r->info->n_steps : r->n_steps - 1;
        r->desc.stride = (planned + KB__AUTO_FRAMES - 2) / (KB__AUTO_FRAMES - 1);
        if (r->desc.stride < 1)
            r->desc.stride = 1;
    }
    rc = read_steps(r, err);
    if (rc)
        goto fail;
    scales_and_key_steps(r);
    kb__landmarks_from_study(r->info->study_text, &r->lm);
    r->yield_stress_MPa = kb__yield_stress_from_study(r->info->study_text);
    rc = kb__scene_setup(r, err);
    if (rc)
        goto fail;
    r->rgba = kb_malloc((size_t)r->width * r->height * 4);
    if (!r->rgba) {
        rc = kb_error_set(err, KB_EFAIL, __FILE__, __LINE__, "renderer: out of memory");
        goto fail;
    }
    rc = kb__gl_create(r, err);
    if (rc)
        goto fail;
    for (int v = 0; v < KB_VIEW_COUNT && rc == KB_OK; v++)
        if (r->views & KB_VIEW_BIT(v)) {
            rc = kb__overlay_static(r, v, r->font, r->stat[v].base, err);
            if (rc == KB_OK)
                rc = kb_cv_image_check(r->stat[v].base, err);
        }
    if (rc)
        goto fail;
    *out = r;
    return KB_OK;
fail:
    kb_renderer_destroy(&r);
    return rc;
}

int kb_renderer_steps(const kb_renderer *r) { return r ? r->n_steps : 0; }
unsigned kb_renderer_views(const kb_renderer *r) { return r ? r->views : 0; }
double kb_renderer_pressure_scale(const kb_renderer *r) { return r ? r->pressure_scale_MPa : 0; }
double kb_renderer_von_mises_scale(const kb_renderer *r)
{
    return r && r->deformable ? r->von_mises_scale_MPa : 0;
}
double kb_renderer_yield_stress(const kb_renderer *r) { return r && r->deformable ? r->yield_stress_MPa : 0; }

int kb_renderer_draw(kb_renderer *r, int view, int step, kb_cv_image *frame, kb_error *err)
{
    KB_CHECK(err, view >= 0 && view < KB_VIEW_COUNT && (r->views & KB_VIEW_BIT(view)), KB_EINPUT,
             "view %d (%s) is not rendered for this run", view, kb_render_view_name(view));
    KB_CHECK(err, step >= 0 && step < r->n_steps, KB_EINPUT, "step %d: the state has steps 0..%d",
             step, r->n_steps - 1);
    KB_CHECK(err, kb_cv_image_width(frame) == r->width && kb_cv_image_height(frame) == r->height,
             KB_EINPUT, "frame %dx%d: expected %dx%d", kb_cv_image_width(frame),
             kb_cv_image_height(frame), r->width, r->height);
    kb__frame_data fd = {0};
    fd.rgba = r->rgba;
    KB_CALL(kb__gl_frame(r, view, step, &fd, err));
    return kb__compose(r, view, step, &fd, r->font, frame, err);
}

int kb_renderer_project(const kb_renderer *r, int view, int panel, int body, int step,
                        const double xyz[3], double *px, double *py, kb_error *err)
{
    KB_CHECK(err, view >= 0 && view < KB_VIEW_COUNT, KB_EINPUT, "view %d: out of range", view);
    KB_CHECK(err, panel >= 0 && panel < r->n_panels[view], KB_EINPUT, "view %s has no panel %d",
             kb_render_view_name(view), panel);
    KB_CHECK(err, body >= 0 && body < KB_BODY_COUNT, KB_EINPUT, "body %d: out of range", body);
    KB_CHECK(err, step >= 0 && step < r->n_steps, KB_EINPUT, "step %d: the state has steps 0..%d",
             step, r->n_steps - 1);
    const kb__camera *cam = kb__camera_at(r, view, panel, step);
    double m[16], p[3];
    kb__body_to_camera(r, cam, body, step, m);
    kb__mat4_apply(m, xyz, p);
    kb__project(cam, p, px, py);
    return KB_OK;
}

void kb_renderer_destroy(kb_renderer **rp)
{
    if (!rp || !*rp)
        return;
    kb_renderer *r = *rp;
    kb__gl_destroy(&r->gl);
    for (int v = 0; v < KB_VIEW_COUNT; v++)
        kb__static_free(&r->stat[v]);
    kb_cv_font_destroy(&r->font);
    kb_state_reader_destroy(&r->reader);
    kb_free(r->steps);
    kb_free(r->insert_pressure);
    kb_free(r->patella_pressure);
    kb_free(r->insert_von_mises);
    kb_free(r->insert_eqps);
    kb_free(r->rgba);
    kb_free(r->overview_cam);
    kb_free(r);
    *rp = NULL;
}
