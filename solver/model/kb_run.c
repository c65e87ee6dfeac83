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

/* What the solver's summary adds to the metrics: the equilibrium identity
 * and the clamp count. */
static void summary_add(kb_cycle_summary *s, const kb_step_state *st)
{
    double e[3] = {st->F_tf[0] - st->FB[0], st->F_tf[1] - st->FB[1], st->F_tf[2] - st->FB[2]};
    if (vnorm(e) > s->max_equilibrium_error_N)
        s->max_equilibrium_error_N = vnorm(e);
    s->clamped_steps += st->tendon_clamped;
    s->relaxed_steps += st->relaxed;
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
    kb_metrics_compute(NULL, 0, 0, &s->metrics);
    s->failed_step = -1;
    const char *name = kb_cycle_name(spec->kind);
    snprintf(s->cycle, sizeof s->cycle, "%s", spec->label[0] ? spec->label : name);
    double t0 = kb_now();
    int rc = KB_OK;
    kb_load_cycle cycle = {0};
    kb_model *model = NULL;
    kb_state_writer *writer = NULL;
    kb_step_state *rows = NULL;
    kb_outdir od = {0};
    char *text = NULL;
    char unmeasured[128] = "";
    kb_mesh tray = {0};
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
        if (study->design.tray.file[0]) { /* display only: stored for the renderer */
            KB_CALL_GOTO(rc, done, kb_mesh_import(&study->design.tray, &tray, err));
            info.tray = (kb_state_mesh){tray.n_vertices, tray.n_triangles, tray.vertices,
                                        tray.triangles};
        }
        KB_CALL_GOTO(rc, done, kb_state_writer_create(od.tmp_path, &info, &writer, err));
    }

    kb_progress bar;
    char label[64];
    snprintf(label, sizeof label, "%s steps", name);
    kb_progress_begin(&bar, label, cycle.n);
    if (opt->quiet_progress)
        bar.enabled = 0;
    /* the converged rows (field pointers dropped) for the metrics */
    rows = kb_calloc(cycle.n, sizeof *rows);
    if (!rows)
        KB_CALL_GOTO(rc, done, kb_error_set(err, KB_EFAIL, __FILE__, __LINE__, "out of memory"));
    double iters = 0.0;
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
        if (st.relaxed)
            kb_log_info("%s: step %zu (flexion %.1f deg): the equilibrium path folded; solved by "
                        "pseudo-time relaxation (the pose jumped; column 'relaxed' = 1)",
                        name, i, cycle.flexion_deg[i]);
        kb_step_state state;
        kb_model_step_state(model, (int)i, &st, &state);
        s->converged++;
        iters += st.iterations;
        summary_add(s, &state);
        rows[i] = state;
        rows[i].insert_pressure_MPa = rows[i].patella_pressure_MPa = NULL;
        rows[i].insert_von_mises_MPa = rows[i].insert_eqps = NULL;
        rows[i].volume_displacement_mm = rows[i].volume_von_mises_MPa = NULL;
        rows[i].volume_eqps = NULL;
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
    kb_metrics_compute(rows, s->converged, s->with_patella, &s->metrics);
    /* a moment that was not measured is not compared (its file column is a fill) */
    for (int k = 0; k < 3; k++)
        if (s->unmeasured & (KB_CHANNEL_MX << k))
            s->metrics.value[KB_METRIC_MOMENT_RMSE_X_NM + k] =
                s->metrics.value[KB_METRIC_MOMENT_NRMSE_X_PCT + k] =
                    s->metrics.value[KB_METRIC_MOMENT_R_X + k] = NAN;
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
    if (rc != KB_OK && rc != KB_ENOCONV && s->converged > 0 && rows)
        kb_metrics_compute(rows, s->converged, s->with_patella, &s->metrics);
    kb_free(rows);
    kb_state_writer_destroy(&writer);
    kb_outdir_abort(&od);
    kb_model_destroy(&model);
    kb_load_cycle_free(&cycle);
    kb_mesh_free(&tray);
    free(text);
    return rc;
}

void kb_run_print_summary(const kb_cycle_summary *s, int n)
{
    int synth = 0;
    for (int i = 0; i < n; i++)
        synth |= s[i].synthetic;
    printf("\n%-11s %6s %9s %9s %8s %8s %8s %8s %8s %7s  %-22s %-22s %-22s\n", "cycle", "steps",
           "PF peak N", "PF peak", "med.shr", "AP ax mm", "rb m/l", "tib.rot", "wall s",
           "it/step", "Mx rmse Nm/nrmse%/r", "My rmse Nm/nrmse%/r", "Mz rmse Nm/nrmse%/r");
    for (int i = 0; i < n; i++) {
        const kb_cycle_summary *c = &s[i];
        const double *v = c->metrics.value;
        char conv[24], bw[16], rb[24], mom[3][32];
        snprintf(conv, sizeof conv, "%d/%d", c->converged, c->steps);
        snprintf(bw, sizeof bw, "%.2f BW", v[KB_METRIC_PEAK_PF_N] / c->body_weight_N);
        snprintf(rb, sizeof rb, "%.1f/%.1f", v[KB_METRIC_MAX_ROLLBACK_MEDIAL_MM],
                 v[KB_METRIC_MAX_ROLLBACK_LATERAL_MM]);
        for (int k = 0; k < 3; k++)
            if (c->unmeasured & (KB_CHANNEL_MX << k))
                snprintf(mom[k], sizeof mom[k], "not measured");
            else
                snprintf(mom[k], sizeof mom[k], "%.2f/%.0f/%.2f", v[KB_METRIC_MOMENT_RMSE_X_NM + k],
                         v[KB_METRIC_MOMENT_NRMSE_X_PCT + k], v[KB_METRIC_MOMENT_R_X + k]);
        printf("%-11s %6s %9.0f %9s %7.0f%% %8.1f %8s %8.1f %8.2f %7.1f  %-22s %-22s %-22s\n",
               c->cycle, conv, c->with_patella ? v[KB_METRIC_PEAK_PF_N] : 0.0,
               c->with_patella ? bw : "-", v[KB_METRIC_MEDIAL_SHARE_AT_PEAK_TF_PCT],
               v[KB_METRIC_MAX_AP_FLEXION_AXIS_MM], rb, v[KB_METRIC_MAX_TIBIAL_ROTATION_DEG],
               c->wall_s, c->mean_iterations, mom[0], mom[1], mom[2]);
    }
    printf("(PF: patellofemoral force; med.shr: medial share of the TF force at its peak; AP ax:\n"
           " max AP translation of the femoral flexion axis, + posterior; rb m/l: max rollback of\n"
           " the lowest medial / lateral condyle points; tib.rot: tibial rotation of the largest\n"
           " magnitude, deg; moments: simulated vs the load file's, RMSE / nRMSE of the reference\n"
           " range / Pearson r%s; definitions: docs/model.md, Cycle metrics)\n",
           synth ? ", against SYNTHETIC moments" : "");
    if (synth)
        printf("\nWARNING: these loads are a " KB_SYNTHETIC_NOTICE ".\n"
               "The moment comparison above is against invented moment shapes: it is NOT a "
               "validation.\n");
    int measured = 0;
    for (int i = 0; i < n; i++)
        measured |= s[i].measured;
    if (measured)
        printf("\nMEASURED in vivo loads (provenance in each load file and state.h5). Moments marked\n"
               "'not measured' were filled in the load file and are not compared; the measured\n"
               "medial/lateral forces are compared in 'kneebench report' (validation section).\n");
}
