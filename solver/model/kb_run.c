/* kb_run.c - solve one cycle step by step and write its state directory. */
#define _POSIX_C_SOURCE 200809L
#include "kb_run.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "kb_loads.h"
#include "kb_log.h"
#include "kb_model.h"
#include "kb_state.h"
#include "kb_util.h"

static double vnorm(const double v[3]) { return sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]); }

/* Running statistics of the simulated against the reference moments. */
typedef struct moment_stats {
    double n, sx[3], sy[3], sxx[3], syy[3], sxy[3], sdd[3], ymin[3], ymax[3];
} moment_stats;

static void stats_add(moment_stats *m, const double sim[3], const double ref[3])
{
    if (m->n == 0)
        for (int k = 0; k < 3; k++)
            m->ymin[k] = m->ymax[k] = ref[k];
    m->n += 1;
    for (int k = 0; k < 3; k++) {
        double x = sim[k], y = ref[k];
        m->sx[k] += x; m->sy[k] += y;
        m->sxx[k] += x * x; m->syy[k] += y * y; m->sxy[k] += x * y;
        m->sdd[k] += (x - y) * (x - y);
        if (y < m->ymin[k]) m->ymin[k] = y;
        if (y > m->ymax[k]) m->ymax[k] = y;
    }
}

static void stats_finish(const moment_stats *m, kb_cycle_summary *s)
{
    for (int k = 0; k < 3; k++) {
        if (m->n < 2) {
            s->moment_rmse_Nm[k] = s->moment_nrmse_pct[k] = s->moment_r[k] = NAN;
            continue;
        }
        double rmse = sqrt(m->sdd[k] / m->n);
        double range = m->ymax[k] - m->ymin[k];
        double cov = m->sxy[k] / m->n - (m->sx[k] / m->n) * (m->sy[k] / m->n);
        double vx = m->sxx[k] / m->n - pow(m->sx[k] / m->n, 2);
        double vy = m->syy[k] / m->n - pow(m->sy[k] / m->n, 2);
        s->moment_rmse_Nm[k] = rmse;
        s->moment_nrmse_pct[k] = range > 0 ? 100.0 * rmse / range : NAN;
        s->moment_r[k] = (vx > 0 && vy > 0) ? cov / sqrt(vx * vy) : NAN;
    }
}

/* Running patella peaks (largest |.|, signed) over all steps so far, and
 * the flexion maximum at which they were last committed. */
typedef struct patella_tracker {
    double running[4], best[4], max_flexion;
    int any;
} patella_tracker;

static void patella_add(patella_tracker *t, kb_cycle_summary *s, const kb_step_state *st)
{
    const double v[4] = {st->patella_flexion_deg, st->patella_spin_deg, st->patella_tilt_deg,
                         st->patella_shift_mm};
    for (int k = 0; k < 4; k++)
        if (!t->any || fabs(v[k]) > t->best[k]) {
            t->best[k] = fabs(v[k]);
            t->running[k] = v[k];
        }
    if (!t->any || st->flexion_deg > t->max_flexion) {
        t->max_flexion = st->flexion_deg;
        memcpy(s->patella_peaks_downward, t->running, sizeof t->running);
    }
    t->any = 1;
}

static void summary_add(kb_cycle_summary *s, const kb_step_state *st, double *peak_tf)
{
    double pf = vnorm(st->F_pf);
    if (pf > s->peak_pf_N) {
        s->peak_pf_N = pf;
        s->peak_pf_flexion_deg = st->flexion_deg;
    }
    double tf = vnorm(st->F_tf);
    if (tf > *peak_tf) {
        *peak_tf = tf;
        s->peak_tf_N = tf;
        double fm = vnorm(st->F_tf_medial), fl = vnorm(st->F_tf_lateral);
        s->medial_share_at_peak_tf = fm + fl > 0 ? fm / (fm + fl) : NAN;
    }
    if (st->ap_medial_mm > s->max_ap_medial_mm) s->max_ap_medial_mm = st->ap_medial_mm;
    if (st->ap_lateral_mm > s->max_ap_lateral_mm) s->max_ap_lateral_mm = st->ap_lateral_mm;
    double tib_rot = -st->femoral_rotation_deg;
    if (fabs(tib_rot) > fabs(s->max_tibial_rotation_deg)) {
        s->max_tibial_rotation_deg = tib_rot;
        s->max_tibial_rotation_flexion_deg = st->flexion_deg;
    }
    double e[3] = {st->F_tf[0] - st->FB[0], st->F_tf[1] - st->FB[1], st->F_tf[2] - st->FB[2]};
    if (vnorm(e) > s->max_equilibrium_error_N)
        s->max_equilibrium_error_N = vnorm(e);
    s->clamped_steps += st->tendon_clamped;
}

static int write_incomplete_marker(const char *dir, int step, const char *reason, kb_error *err)
{
    char path[4200], text[256];
    snprintf(path, sizeof path, "%s/INCOMPLETE", dir);
    int n = snprintf(text, sizeof text,
                     "step %d did not converge (%s); the state holds steps 0..%d only\n", step,
                     reason, step - 1);
    return kb_write_file(path, text, (size_t)n, err);
}

/* Study text for provenance. */
static char *study_text(const kb_study *study)
{
    char *buf = NULL;
    size_t len = 0;
    FILE *f = open_memstream(&buf, &len);
    if (!f)
        return NULL;
    kb_error e = {0};
    kb_study_write(study, f, &e);
    fclose(f);
    return buf;
}

int kb_run_cycle(const kb_study *study, const kb_implant *imp, const kb_cycle_spec *spec,
                 const kb_run_options *opt, kb_cycle_summary *s, kb_error *err)
{
    memset(s, 0, sizeof *s);
    s->failed_step = -1;
    const char *name = kb_cycle_name(spec->kind);
    snprintf(s->cycle, sizeof s->cycle, "%s", spec->label[0] ? spec->label : name);
    double t0 = kb_now();
    int rc = KB_OK;
    kb_load_cycle cycle = {0};
    kb_model *model = NULL;
    kb_state_writer *writer = NULL;
    kb_outdir od = {0};
    char *text = NULL;
    char unmeasured[128] = "";
    const int steps = study->loads.steps;

    KB_CALL_GOTO(rc, done, kb_load_cycle_from_spec(spec, steps, &cycle, err));
    s->synthetic = cycle.synthetic;
    s->measured = cycle.measured;
    s->unmeasured = cycle.unmeasured;
    s->body_weight_N = cycle.body_weight_N > 0 ? cycle.body_weight_N : 981.0;
    s->with_patella = kb_cycle_has_patella(spec->kind) && imp->patella_surface.n > 0;
    KB_CALL_GOTO(rc, done, kb_model_create(study, imp, s->with_patella, &model, err));
    KB_CALL_GOTO(rc, done, kb_model_set_cycle(model, &cycle, err));

    if (opt->write_state) {
        char final[4096];
        snprintf(final, sizeof final, "%s/%s", opt->out_dir, spec->label[0] ? spec->label : name);
        if (strlen(final) >= sizeof s->dir)
            KB_CALL_GOTO(rc, done, kb_error_set(err, KB_EINPUT, __FILE__, __LINE__, "output path too long: %s", final));
        memcpy(s->dir, final, strlen(final) + 1);
        KB_CALL_GOTO(rc, done, kb_outdir_begin(&od, final, opt->force, err));
        text = study_text(study);
        kb_run_info info = {0};
        info.program_version = kb_version();
        info.git_revision = kb_git_revision();
        info.study_name = study->name;
        info.study_text = text ? text : "";
        info.cycle_name = name;
        info.load_source = cycle.source;
        info.load_hash = cycle.source_hash;
        info.synthetic = cycle.synthetic;
        info.measured = cycle.measured;
        info.load_provenance = cycle.provenance;
        kb_load_channel_names(cycle.unmeasured, unmeasured, sizeof unmeasured);
        info.unmeasured = unmeasured;
        info.fill_note = cycle.fill_note;
        info.with_patella = s->with_patella;
        info.body_weight_N = s->body_weight_N;
        info.n_steps = (int)cycle.n - 1;
        info.xdmf_every = study->outputs.xdmf_every_steps;
        const kb_mesh *meshes[3] = {&imp->femur, &imp->insert, &imp->patella};
        for (int b = 0; b < 3; b++) {
            info.mesh[b].n_vertices = meshes[b]->n_vertices;
            info.mesh[b].n_triangles = meshes[b]->n_triangles;
            info.mesh[b].vertices = meshes[b]->vertices;
            info.mesh[b].triangles = meshes[b]->triangles;
        }
        info.n_insert_faces = imp->insert_surface.n;
        info.insert_faces = imp->insert_surface.mesh_triangle;
        info.n_patella_faces = s->with_patella ? imp->patella_surface.n : 0;
        info.patella_faces = imp->patella_surface.mesh_triangle;
        kb_model_insert_volume(model, &info.insert_volume); /* deformable mode; zero if rigid */
        KB_CALL_GOTO(rc, done, kb_state_writer_create(od.tmp_path, &info, &writer, err));
    }

    kb_progress bar;
    char label[64];
    snprintf(label, sizeof label, "%s steps", name);
    kb_progress_begin(&bar, label, cycle.n);
    if (opt->quiet_progress)
        bar.enabled = 0;
    moment_stats ms = {0};
    patella_tracker pt = {0};
    for (int k = 0; k < 4; k++)
        s->patella_peaks_downward[k] = NAN;
    double peak_tf = 0.0, iters = 0.0;
    for (size_t i = 0; i < cycle.n; i++) {
        kb_step_stats st;
        double ts = kb_now();
        KB_CALL_GOTO(rc, done, kb_model_solve_step(model, (int)i, &st, err));
        s->solve_s += kb_now() - ts;
        s->steps++;
        if (st.reason != KB_STEP_CONVERGED) {
            s->failed_step = (int)i;
            kb_log_error("%s: step %zu (flexion %.1f deg) did not converge: %s, residual %.3g after %d iterations",
                         name, i, cycle.flexion_deg[i], kb_step_reason_name(st.reason), st.residual,
                         st.iterations);
            break;
        }
        kb_step_state state;
        kb_model_step_state(model, (int)i, &st, &state);
        s->converged++;
        iters += st.iterations;
        summary_add(s, &state, &peak_tf);
        if (s->with_patella)
            patella_add(&pt, s, &state);
        stats_add(&ms, state.M, state.Mref);
        if (opt->moments_Nm)
            memcpy(opt->moments_Nm + 3 * i, state.M, sizeof state.M);
        if (writer) {
            double tw = kb_now();
            KB_CALL_GOTO(rc, done, kb_state_writer_append(writer, &state, err));
            s->write_s += kb_now() - tw;
        }
        char note[48];
        snprintf(note, sizeof note, "%5.1f deg", cycle.flexion_deg[i]);
        kb_progress_update(&bar, i + 1, note);
    }
    kb_progress_end(&bar);
    s->complete = s->failed_step < 0;
    s->mean_iterations = s->converged ? iters / s->converged : 0.0;
    kb_model_get_counters(model, &s->counters);
    stats_finish(&ms, s);
    /* a moment that was not measured is not compared (its file column is a fill) */
    for (int k = 0; k < 3; k++)
        if (s->unmeasured & (KB_CHANNEL_MX << k))
            s->moment_rmse_Nm[k] = s->moment_nrmse_pct[k] = s->moment_r[k] = NAN;
    s->wall_s = kb_now() - t0;
    if (writer) {
        KB_CALL_GOTO(rc, done, kb_state_writer_finish(writer, s->complete, s->wall_s, err));
        kb_state_writer_destroy(&writer);
        if (!s->complete)
            KB_CALL_GOTO(rc, done, write_incomplete_marker(od.tmp_path, s->failed_step, "see the log", err));
        KB_CALL_GOTO(rc, done, kb_outdir_commit(&od, err));
    }
    if (!s->complete)
        rc = kb_error_set(err, KB_ENOCONV, __FILE__, __LINE__,
                          "%s: the solver did not converge at step %d; %d converged steps written%s%s",
                          name, s->failed_step, s->converged, s->dir[0] ? " to " : "", s->dir);
done:
    kb_state_writer_destroy(&writer);
    kb_outdir_abort(&od);
    kb_model_destroy(&model);
    kb_load_cycle_free(&cycle);
    free(text);
    return rc;
}

void kb_run_print_summary(const kb_cycle_summary *s, int n)
{
    int synth = 0;
    for (int i = 0; i < n; i++)
        synth |= s[i].synthetic;
    printf("\n%-11s %6s %9s %9s %8s %9s %8s %8s %7s  %-22s %-22s %-22s\n", "cycle", "steps",
           "PF peak N", "PF peak", "med.shr", "AP max mm", "tib.rot", "wall s", "it/step",
           "Mx rmse Nm/nrmse%/r", "My rmse Nm/nrmse%/r", "Mz rmse Nm/nrmse%/r");
    for (int i = 0; i < n; i++) {
        const kb_cycle_summary *c = &s[i];
        char conv[24], bw[16], mom[3][32];
        snprintf(conv, sizeof conv, "%d/%d", c->converged, c->steps);
        snprintf(bw, sizeof bw, "%.2f BW", c->peak_pf_N / c->body_weight_N);
        for (int k = 0; k < 3; k++)
            if (c->unmeasured & (KB_CHANNEL_MX << k))
                snprintf(mom[k], sizeof mom[k], "not measured");
            else
                snprintf(mom[k], sizeof mom[k], "%.2f/%.0f/%.2f", c->moment_rmse_Nm[k],
                         c->moment_nrmse_pct[k], c->moment_r[k]);
        printf("%-11s %6s %9.0f %9s %7.0f%% %9.1f %7.1f%s %8.2f %7.1f  %-22s %-22s %-22s\n", c->cycle,
               conv, c->peak_pf_N, c->with_patella ? bw : "-", 100.0 * c->medial_share_at_peak_tf,
               fmax(c->max_ap_medial_mm, c->max_ap_lateral_mm), c->max_tibial_rotation_deg, "d",
               c->wall_s, c->mean_iterations, mom[0], mom[1], mom[2]);
    }
    printf("(PF: patellofemoral force; med.shr: medial share of the TF force at its peak; AP: femoral\n"
           " rollback of the lowest condyle points, + posterior; tib.rot: max tibial rotation, deg;\n"
           " moments: simulated vs the load file's, RMSE / nRMSE of the reference range / Pearson r)\n");
    if (synth)
        printf("\nWARNING: these loads are a " KB_SYNTHETIC_NOTICE ".\n"
               "The moment comparison above is NOT a validation.\n");
    int measured = 0;
    for (int i = 0; i < n; i++)
        measured |= s[i].measured;
    if (measured)
        printf("\nMEASURED in vivo loads (provenance in each load file and state.h5). Moments marked\n"
               "'not measured' were filled in the load file and are not compared; the measured\n"
               "medial/lateral forces are compared in 'kneebench report' (validation section).\n");
}
