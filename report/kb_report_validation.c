/* kb_report_validation.c - the report's validation section for runs made
 * from loads MEASURED in vivo (a converted Grand Challenge eTibia trial):
 * predicted against measured medial and lateral axial forces per run
 * (a repetition) and pooled over the runs of one cycle (all repetitions of
 * a trial): RMSE, peak error, Pearson r, medial share at the measured peak;
 * the frontal-plane moment where the load file derives it from the split;
 * the unmeasured moments named as such. Figures, validation.csv, and the
 * HTML and PDF parts. Definitions: kb_report_internal.h (kb__val_stats). */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "kb_report_internal.h"
#include "kb_util.h"

static const char *const moment_channel[3] = {"Mx_Nm", "My_Nm", "Mz_Nm"};

int kb__moment_unmeasured(const kb__run *run, int k)
{
    if (!run->measured || k < 0 || k > 2)
        return 0;
    const char *p = run->unmeasured, *name = moment_channel[k];
    size_t n = strlen(name);
    while ((p = strstr(p, name)) != NULL) {
        if ((p == run->unmeasured || p[-1] == ' ') && (p[n] == '\0' || p[n] == ' '))
            return 1;
        p += n;
    }
    return 0;
}

const char *kb__moment_reference_axis(const kb__run *run, int k)
{
    if (!run->measured)
        return kb__moment_reference(run);
    if (kb__moment_unmeasured(run, k))
        return "not measured: the load file's column is a fill, not compared";
    if (k == 1 && strstr(run->fill_note, "My_Nm follows from the measured split"))
        return "the frontal moment derived from the measured medial/lateral split";
    return kb__moment_reference(run);
}

const char *kb__validation_intro(void)
{
    return "The loads of these runs were MEASURED in vivo: the instrumented tibial tray measured "
           "the axial force and its medial/lateral split, which the model predicts from the "
           "total force and the flexion angle (it is not given the split). Predicted = the axial "
           "component of each compartment's contact force on the insert; measured = the load "
           "file's reference columns (the eTibia calibration). RMSE and Pearson r over the "
           "converged steps; peak error = predicted minus measured peak force; medial share at "
           "the step of the largest measured total force. Pooled = all repetitions of a cycle "
           "together. The model is given the measured total force, so the medial and lateral "
           "errors are equal and opposite and r mostly reflects the total's shape: the column "
           "'equal split' is the RMSE of the naive prediction total / 2, which the model must "
           "beat to say anything about the split. 'Relaxed steps': converged steps solved by "
           "pseudo-time relaxation, where the equilibrium path folded and the pose jumped to "
           "another equilibrium (the curves may step there). The shear forces and the flexion-extension and axial moments were not "
           "measured: the loads carry them as fills and they are not compared.";
}

/* Row i of run counts when it converged and has a measurement. */
static int usable(const kb_step_state *s)
{
    return s->reason > 0 && isfinite(s->F_tf_medial_measured_N) &&
           isfinite(s->F_tf_lateral_measured_N);
}

void kb__validation_stats(const kb__run *const *runs, int n_runs, kb__val_stats *s)
{
    memset(s, 0, sizeof *s);
    for (int i = 0; i < KB__VAL_RELAXED_LISTED; i++)
        s->relaxed_step[i] = -1; /* pooled: the count only */
    double sx[2] = {0}, sy[2] = {0}, sxx[2] = {0}, syy[2] = {0}, sxy[2] = {0}, sdd[2] = {0};
    double mx = 0, my = 0, mxx = 0, myy = 0, mxy = 0, mdd = 0, edd = 0;
    int nm = 0;
    for (int k = 0; k < 2; k++)
        s->peak_pred_N[k] = s->peak_meas_N[k] = -INFINITY;
    s->peak_total_N = -INFINITY;
    for (int j = 0; j < n_runs; j++)
        for (int i = 0; i < runs[j]->rows; i++) {
            const kb_step_state *st = &runs[j]->steps[i];
            if (!usable(st))
                continue;
            double pred[2] = {-st->F_tf_medial[2], -st->F_tf_lateral[2]};
            double meas[2] = {st->F_tf_medial_measured_N, st->F_tf_lateral_measured_N};
            for (int k = 0; k < 2; k++) {
                sx[k] += pred[k];
                sy[k] += meas[k];
                sxx[k] += pred[k] * pred[k];
                syy[k] += meas[k] * meas[k];
                sxy[k] += pred[k] * meas[k];
                sdd[k] += (pred[k] - meas[k]) * (pred[k] - meas[k]);
                s->peak_pred_N[k] = fmax(s->peak_pred_N[k], pred[k]);
                s->peak_meas_N[k] = fmax(s->peak_meas_N[k], meas[k]);
            }
            double total = meas[0] + meas[1];
            edd += (0.5 * total - meas[0]) * (0.5 * total - meas[0]);
            if (total > s->peak_total_N) {
                s->peak_total_N = total;
                s->peak_flexion_deg = st->flexion_deg;
                s->share_meas_pct = total > 0 ? 100.0 * meas[0] / total : NAN;
                double pt = pred[0] + pred[1];
                s->share_pred_pct = pt > 0 ? 100.0 * pred[0] / pt : NAN;
            }
            if (st->relaxed) {
                if (n_runs == 1 && s->relaxed < KB__VAL_RELAXED_LISTED)
                    s->relaxed_step[s->relaxed] = st->step;
                s->relaxed++;
            }
            if (isfinite(st->My_measured_Nm)) {
                double a = st->M[1], b = st->My_measured_Nm;
                mx += a, my += b, mxx += a * a, myy += b * b, mxy += a * b;
                mdd += (a - b) * (a - b);
                nm++;
            }
            s->n++;
        }
    double n = s->n;
    for (int k = 0; k < 2; k++) {
        if (s->n < 2) {
            s->rmse_N[k] = s->r[k] = s->peak_err_N[k] = s->rmse_equal_N = NAN;
            continue;
        }
        s->rmse_N[k] = sqrt(sdd[k] / n);
        s->rmse_equal_N = sqrt(edd / n);
        double vx = sxx[k] / n - (sx[k] / n) * (sx[k] / n);
        double vy = syy[k] / n - (sy[k] / n) * (sy[k] / n);
        double cov = sxy[k] / n - (sx[k] / n) * (sy[k] / n);
        s->r[k] = vx > 0 && vy > 0 ? cov / sqrt(vx * vy) : NAN;
        s->peak_err_N[k] = s->peak_pred_N[k] - s->peak_meas_N[k];
    }
    if (s->n < 2) {
        s->share_meas_pct = s->share_pred_pct = s->peak_total_N = s->peak_flexion_deg = NAN;
        for (int k = 0; k < 2; k++)
            s->peak_pred_N[k] = s->peak_meas_N[k] = NAN;
    }
    if (nm >= 2) {
        double q = nm;
        s->my_rmse_Nm = sqrt(mdd / q);
        double vx = mxx / q - (mx / q) * (mx / q), vy = myy / q - (my / q) * (my / q);
        double cov = mxy / q - (mx / q) * (my / q);
        s->my_r = vx > 0 && vy > 0 ? cov / sqrt(vx * vy) : NAN;
    } else {
        s->my_rmse_Nm = s->my_r = NAN;
    }
}

void kb__validation_groups(const kb_report *r, kb__val_groups *g)
{
    memset(g, 0, sizeof *g);
    for (int i = 0; i < r->n_runs; i++) {
        const kb__run *run = r->runs[i];
        if (!run->measured)
            continue;
        int k = 0;
        while (k < g->n && strcmp(g->cycle[k], run->cycle))
            k++;
        if (k == g->n) {
            if (g->n == KB__VAL_MAX_GROUPS)
                continue;
            snprintf(g->cycle[g->n++], sizeof g->cycle[0], "%s", run->cycle);
        }
        g->members[k][g->n_members[k]++] = i;
    }
}

void kb__validation_row(const char *what, const kb__val_stats *s, double bw_N, kb__val_row *row)
{
    memset(row, 0, sizeof *row);
    snprintf(row->what, sizeof row->what, "%s", what);
    snprintf(row->n, sizeof row->n, "%d", s->n);
    for (int k = 0; k < 2; k++) {
        if (isfinite(s->rmse_N[k]))
            snprintf(row->rmse[k], sizeof row->rmse[k], "%.0f N (%.2f BW)", s->rmse_N[k],
                     s->rmse_N[k] / bw_N);
        else
            snprintf(row->rmse[k], sizeof row->rmse[k], "n/a");
        if (isfinite(s->peak_err_N[k]))
            snprintf(row->peak[k], sizeof row->peak[k], "%+.0f N (%+.0f %%)", s->peak_err_N[k],
                     100.0 * s->peak_err_N[k] / s->peak_meas_N[k]);
        else
            snprintf(row->peak[k], sizeof row->peak[k], "n/a");
        kb__fmt(row->r[k], sizeof row->r[k], s->r[k], 2, NULL);
    }
    if (isfinite(s->share_pred_pct) && isfinite(s->share_meas_pct))
        snprintf(row->share, sizeof row->share, "%.0f %% / %.0f %%", s->share_pred_pct,
                 s->share_meas_pct);
    else
        snprintf(row->share, sizeof row->share, "n/a");
    if (isfinite(s->peak_total_N))
        snprintf(row->total, sizeof row->total, "%.0f N = %.2f BW at %.0f deg", s->peak_total_N,
                 s->peak_total_N / bw_N, s->peak_flexion_deg);
    else
        snprintf(row->total, sizeof row->total, "n/a");
    if (isfinite(s->rmse_equal_N))
        snprintf(row->equal, sizeof row->equal, "%.0f N (%.2f BW)", s->rmse_equal_N,
                 s->rmse_equal_N / bw_N);
    else
        snprintf(row->equal, sizeof row->equal, "n/a");
    if (isfinite(s->my_rmse_Nm))
        snprintf(row->my, sizeof row->my, "%.1f Nm, r %.2f", s->my_rmse_Nm, s->my_r);
    else
        snprintf(row->my, sizeof row->my, "not measured");
    /* the count, and for one run the first steps: where its curves jump */
    int listed = s->relaxed < KB__VAL_RELAXED_LISTED ? s->relaxed : KB__VAL_RELAXED_LISTED;
    size_t len = (size_t)snprintf(row->relaxed, sizeof row->relaxed, "%d", s->relaxed);
    for (int i = 0; i < listed && s->relaxed_step[0] >= 0 && len < sizeof row->relaxed; i++)
        len += (size_t)snprintf(row->relaxed + len, sizeof row->relaxed - len, "%s%d",
                                i ? ", " : (s->relaxed == 1 ? " (step " : " (steps "),
                                s->relaxed_step[i]);
    if (listed && s->relaxed_step[0] >= 0 && len < sizeof row->relaxed)
        snprintf(row->relaxed + len, sizeof row->relaxed - len, "%s)",
                 s->relaxed > listed ? ", ..." : "");
}

/* The body weight the group's figures are expressed in (its first run's). */
static double group_bw(const kb_report *r, const kb__val_groups *g, int k)
{
    double bw = r->runs[g->members[k][0]]->body_weight_N;
    return bw > 0 ? bw : 981.0;
}

int kb__validation_csv(const kb_report *r, const char *dir, kb_error *err)
{
    kb__val_groups g;
    kb__validation_groups(r, &g);
    if (g.n == 0)
        return KB_OK;
    kb__buf b = {0};
    kb__buf_puts(&b, "# kneebench validation: predicted vs MEASURED in vivo axial compartment "
                     "forces (docs/validation.md)\n"
                     "group,run,rows,body_weight_N,rmse_medial_N,rmse_lateral_N,"
                     "peak_error_medial_N,peak_error_lateral_N,r_medial,r_lateral,"
                     "medial_share_predicted_pct,medial_share_measured_pct,peak_total_measured_N,"
                     "peak_flexion_deg,my_rmse_Nm,my_r,rmse_equal_split_N,relaxed_steps\n");
    for (int k = 0; k < g.n; k++) {
        const kb__run *members[KB_REPORT_MAX_RUNS];
        for (int j = 0; j <= g.n_members[k]; j++) {
            kb__val_stats s;
            const char *name;
            if (j < g.n_members[k]) {
                const kb__run *run = r->runs[g.members[k][j]];
                members[j] = run;
                kb__validation_stats(&run, 1, &s);
                name = run->id;
            } else {
                kb__validation_stats(members, g.n_members[k], &s);
                name = "pooled";
            }
            kb__buf_printf(&b, "%s,%s,%d,%.1f,%.3f,%.3f,%.3f,%.3f,%.4f,%.4f,%.2f,%.2f,%.1f,%.1f,"
                               "%.3f,%.4f,%.3f,%d\n",
                           g.cycle[k], name, s.n, group_bw(r, &g, k), s.rmse_N[0], s.rmse_N[1],
                           s.peak_err_N[0], s.peak_err_N[1], s.r[0], s.r[1], s.share_pred_pct,
                           s.share_meas_pct, s.peak_total_N, s.peak_flexion_deg, s.my_rmse_Nm,
                           s.my_r, s.rmse_equal_N, s.relaxed);
        }
    }
    int rc = KB_OK;
    if (b.failed)
        rc = kb_error_set(err, KB_EFAIL, __FILE__, __LINE__, "report: out of memory");
    char path[KB_REPORT_PATH_MAX + 32];
    snprintf(path, sizeof path, "%s/validation.csv", dir);
    if (rc == KB_OK)
        rc = kb_write_file(path, b.data, b.len, err);
    kb__buf_free(&b);
    return rc;
}

void kb__measured_banner(const kb__doc *d, char *buf, size_t size)
{
    const kb_report *r = d->r;
    buf[0] = '\0';
    if (!d->any_measured)
        return;
    size_t n = (size_t)snprintf(buf, size, "MEASURED LOADS (in vivo): runs");
    const char *prov = NULL;
    for (int i = 0; i < r->n_runs && n < size; i++)
        if (r->runs[i]->measured) {
            n += (size_t)snprintf(buf + n, size - n, " %s", r->runs[i]->id);
            if (!prov)
                prov = r->runs[i]->load_provenance;
        }
    if (n < size && prov && prov[0]) {
        /* the first item of the provenance names the data set and subject */
        const char *e = strchr(prov, ';');
        int len = e ? (int)(e - prov) : (int)strlen(prov);
        snprintf(buf + n, size - n, ". %.*s. Each run's load file and state.h5 carry its full "
                                    "provenance.", len, prov);
    }
}

/* ------------------------------------------------------------ figures */

static int draw(kb__plotter *pl, kb__plot_file *pf, const char *assets_dir, const char *file,
                const kb__panel *panels, int n, kb_error *err)
{
    char path[KB_REPORT_PATH_MAX + 300];
    snprintf(pf->rel, sizeof pf->rel, "assets/%s", file);
    snprintf(path, sizeof path, "%s/%s", assets_dir, file);
    kb__figure f = {panels, n, n, pf->width, pf->height, NULL};
    KB_CALL(kb__plot_record(pl, &f, &pf->vector, err)); /* the PDF draws the recording */
    return kb__plot_write(pl, &f, path, err);           /* the HTML shows the SVG */
}

int kb__validation_figures(kb__doc *d, kb__plotter *pl, const char *assets_dir, kb_error *err)
{
    const kb_report *r = d->r;
    kb__validation_groups(r, &d->val_groups);
    const kb__val_groups *g = &d->val_groups;
    static const char *const side[2] = {"medial", "lateral"};
    int rc = KB_OK;
    for (int k = 0; k < g->n && rc == KB_OK; k++) {
        int m = g->n_members[k];
        int n_pts = 0;
        for (int j = 0; j < m; j++)
            n_pts += r->runs[g->members[k][j]]->rows + 1;
        double *mem = kb_malloc((size_t)(n_pts > 0 ? n_pts : 1) * 5 * sizeof *mem);
        KB_CHECK(err, mem, KB_EFAIL, "report: out of memory");
        double *x = mem, *y[4] = {mem + n_pts, mem + 2 * (size_t)n_pts, mem + 3 * (size_t)n_pts,
                                  mem + 4 * (size_t)n_pts};
        kb__panel pooled[2];
        memset(pooled, 0, sizeof pooled);
        char gnote[2][160], labels[KB_REPORT_MAX_RUNS][64];
        const kb__run *members[KB_REPORT_MAX_RUNS];
        size_t off = 0;
        for (int j = 0; j < m && rc == KB_OK; j++) {
            const kb__run *run = r->runs[g->members[k][j]];
            members[j] = run;
            const int n = run->rows;
            double *xr = x + off, *yr[4];
            for (int q = 0; q < 4; q++)
                yr[q] = y[q] + off;
            for (int i = 0; i < n; i++) {
                const kb_step_state *s = &run->steps[i];
                int ok = usable(s);
                xr[i] = s->cycle_pct;
                yr[0][i] = ok ? -s->F_tf_medial[2] : NAN;
                yr[1][i] = ok ? s->F_tf_medial_measured_N : NAN;
                yr[2][i] = ok ? -s->F_tf_lateral[2] : NAN;
                yr[3][i] = ok ? s->F_tf_lateral_measured_N : NAN;
            }
            off += (size_t)n + 1;
            /* one figure per run: medial and lateral, predicted vs measured */
            kb__val_stats st;
            kb__validation_stats(&run, 1, &st);
            kb__panel p[2];
            char note[2][160], file[160];
            memset(p, 0, sizeof p);
            for (int c = 0; c < 2; c++) {
                snprintf(note[c], sizeof note[c], "RMSE %.0f N, r %.2f, peak error %+.0f N",
                         st.rmse_N[c], st.r[c], st.peak_err_N[c]);
                p[c].title = c ? "lateral compartment, axial force" : "medial compartment, axial force";
                p[c].note = note[c];
                p[c].xlabel = "cycle (%)";
                p[c].ylabel = "force (N)";
                p[c].fix_x = 1, p[c].x_lo = 0, p[c].x_hi = 100, p[c].zero_y = 1;
                p[c].series[0] = (kb__series){xr, yr[2 * c], n, 0, 0, "predicted"};
                p[c].series[1] = (kb__series){xr, yr[2 * c + 1], n, 7, 1, "measured (eTibia)"};
                p[c].n_series = 2;
            }
            kb__plot_file *pf = &d->val_run_plot[g->members[k][j]];
            pf->width = 1000;
            pf->height = 380;
            snprintf(pf->caption, sizeof pf->caption,
                     "%s: predicted (solid) and MEASURED (dashed) medial and lateral axial forces "
                     "over the cycle.",
                     run->id);
            snprintf(file, sizeof file, "%s/validation.svg", run->id);
            char dir[KB_REPORT_PATH_MAX + 100];
            snprintf(dir, sizeof dir, "%s/%s", assets_dir, run->id);
            rc = kb_mkdir_p(dir, err);
            if (rc == KB_OK)
                rc = draw(pl, pf, assets_dir, file, p, 2, err);
            if (rc == KB_OK)
                d->has_val_run_plot[g->members[k][j]] = 1;
            /* the pooled panels: each repetition in its own colour */
            snprintf(labels[j], sizeof labels[j], "%s", run->id);
            for (int c = 0; c < 2 && j < 4; c++) {
                pooled[c].series[pooled[c].n_series++] =
                    (kb__series){xr, yr[2 * c], n, j, 0, labels[j]};
                pooled[c].series[pooled[c].n_series++] =
                    (kb__series){xr, yr[2 * c + 1], n, j, 1, NULL};
            }
        }
        if (rc == KB_OK) {
            kb__val_stats st;
            kb__validation_stats(members, m, &st);
            for (int c = 0; c < 2; c++) {
                snprintf(gnote[c], sizeof gnote[c], "pooled: RMSE %.0f N, r %.2f, peak error %+.0f N",
                         st.rmse_N[c], st.r[c], st.peak_err_N[c]);
                pooled[c].title = c ? "lateral compartment, axial force" : "medial compartment, axial force";
                (void)side;
                pooled[c].note = gnote[c];
                pooled[c].xlabel = "cycle (%)";
                pooled[c].ylabel = "force (N)";
                pooled[c].fix_x = 1, pooled[c].x_lo = 0, pooled[c].x_hi = 100, pooled[c].zero_y = 1;
            }
            kb__plot_file *pf = &d->val_plot[k];
            pf->width = 1000;
            pf->height = 400;
            snprintf(pf->caption, sizeof pf->caption,
                     "%s, %d repetition(s)%s: predicted (solid) and MEASURED in vivo (dashed, same "
                     "colour) medial and lateral axial forces.",
                     g->cycle[k], m, m > 4 ? " (the first 4 drawn)" : "");
            char file[96];
            snprintf(file, sizeof file, "validation_%s.svg", g->cycle[k]);
            rc = draw(pl, pf, assets_dir, file, pooled, 2, err);
        }
        kb_free(mem);
    }
    return rc;
}

/* ------------------------------------------------------------ HTML */

static void set_row(kb__tpl *it, const kb__val_row *row)
{
    kb__tpl_set(it, "what", row->what);
    kb__tpl_set(it, "n", row->n);
    kb__tpl_set(it, "rmse_med", row->rmse[0]);
    kb__tpl_set(it, "rmse_lat", row->rmse[1]);
    kb__tpl_set(it, "peak_med", row->peak[0]);
    kb__tpl_set(it, "peak_lat", row->peak[1]);
    kb__tpl_set(it, "r_med", row->r[0]);
    kb__tpl_set(it, "r_lat", row->r[1]);
    kb__tpl_set(it, "share", row->share);
    kb__tpl_set(it, "total", row->total);
    kb__tpl_set(it, "my", row->my);
    kb__tpl_set(it, "equal", row->equal);
    kb__tpl_set(it, "relaxed", row->relaxed);
}

static void add_plot(kb__tpl *it, const kb__plot_file *p, int *figure_no)
{
    kb__tpl *pi = kb__tpl_add(it, "plot");
    if (!pi)
        return;
    kb__tpl_set(pi, "src", p->rel);
    kb__tpl_set(pi, "caption", p->caption);
    kb__tpl_setf(pi, "width", "%d", p->width);
    kb__tpl_setf(pi, "height", "%d", p->height);
    kb__tpl_setf(pi, "number", "%d", ++*figure_no);
}

void kb__validation_html(const kb__doc *d, kb__tpl *root, int *figure_no)
{
    const kb_report *r = d->r;
    const kb__val_groups *g = &d->val_groups;
    char banner[2048];
    kb__measured_banner(d, banner, sizeof banner);
    kb__tpl_flag(root, "measured", d->any_measured);
    kb__tpl_set(root, "measured_banner", banner);
    kb__tpl_flag(root, "has_validation", d->has_validation);
    kb__tpl_set(root, "validation_intro", kb__validation_intro());
    kb__tpl_section(root, "val_groups");
    for (int k = 0; k < g->n; k++) {
        kb__tpl *it = kb__tpl_add(root, "val_groups");
        if (!it)
            return;
        kb__tpl_setf(it, "index", "%d", k + 1);
        kb__tpl_set(it, "cycle", g->cycle[k]);
        double bw = group_bw(r, g, k);
        kb__tpl_setf(it, "bw", "%.1f N", bw);
        const kb__run *first = r->runs[g->members[k][0]];
        kb__tpl_set(it, "provenance", first->load_provenance ? first->load_provenance : "");
        kb__tpl_set(it, "fill_note", first->fill_note);
        char moments[256];
        snprintf(moments, sizeof moments, "Mx (flexion-extension): %s; My (frontal plane): %s; "
                                          "Mz (axial): %s",
                 kb__moment_unmeasured(first, 0) ? "not measured" : "measured",
                 kb__moment_unmeasured(first, 1) ? "not measured" : "derived from the measured split",
                 kb__moment_unmeasured(first, 2) ? "not measured" : "measured");
        kb__tpl_set(it, "moments", moments);
        kb__tpl_section(it, "rows");
        const kb__run *members[KB_REPORT_MAX_RUNS];
        for (int j = 0; j <= g->n_members[k]; j++) {
            kb__val_stats s;
            kb__val_row row;
            char what[96];
            if (j < g->n_members[k]) {
                members[j] = r->runs[g->members[k][j]];
                kb__validation_stats(&members[j], 1, &s);
                snprintf(what, sizeof what, "%s", members[j]->id);
            } else {
                kb__validation_stats(members, g->n_members[k], &s);
                snprintf(what, sizeof what, "pooled (%d)", g->n_members[k]);
            }
            kb__validation_row(what, &s, bw, &row);
            kb__tpl *ri = kb__tpl_add(it, "rows");
            if (!ri)
                return;
            set_row(ri, &row);
            kb__tpl_set(ri, "row_class", j == g->n_members[k] ? "pooled" : "");
        }
        kb__tpl_section(it, "plot");
        add_plot(it, &d->val_plot[k], figure_no);
        for (int j = 0; j < g->n_members[k]; j++)
            if (d->has_val_run_plot[g->members[k][j]])
                add_plot(it, &d->val_run_plot[g->members[k][j]], figure_no);
    }
}

/* ------------------------------------------------------------ PDF */

void kb__validation_pdf_banner(kb__pdfw *p, const kb__doc *d)
{
    char b[2048];
    kb__measured_banner(d, b, sizeof b);
    if (b[0])
        kb__pdfw_banner(p, b, 1);
}

void kb__validation_pdf(kb__pdfw *p, const kb__doc *d, const char *dir, int *figure_no)
{
    (void)dir; /* the figures are drawn from their recordings */
    const kb_report *r = d->r;
    const kb__val_groups *g = &d->val_groups;
    char title[200];
    kb__pdfw_page_break(p);
    snprintf(title, sizeof title, "%d %s", kb__section_number(d, KB__SEC_VALIDATION),
             kb__section_title(d, KB__SEC_VALIDATION));
    kb__pdfw_heading(p, 1, title);
    kb__pdfw_para(p, kb__validation_intro(), 8.5, 0);
    for (int k = 0; k < g->n; k++) {
        char h[160], line[2048];
        double bw = group_bw(r, g, k);
        snprintf(h, sizeof h, "%d.%d %s (subject body weight %.1f N)",
                 kb__section_number(d, KB__SEC_VALIDATION), k + 1, g->cycle[k], bw);
        kb__pdfw_heading(p, 2, h);
        const kb__run *first = r->runs[g->members[k][0]];
        snprintf(line, sizeof line, "Provenance: %s", first->load_provenance ? first->load_provenance : "");
        kb__pdfw_para(p, line, 7.5, 1);
        snprintf(line, sizeof line, "Channels: %s. Moments: Mx %s, My %s, Mz %s.",
                 first->fill_note,
                 kb__moment_unmeasured(first, 0) ? "not measured" : "measured",
                 kb__moment_unmeasured(first, 1) ? "not measured" : "derived from the measured split",
                 kb__moment_unmeasured(first, 2) ? "not measured" : "measured");
        kb__pdfw_para(p, line, 7.5, 1);
        /* at most 8 columns in the PDF: pairs share a cell (medial / lateral) */
        enum { NC = 8 };
        static const double width[NC] = {58, 30, 92, 62, 80, 52, 62, 80};
        static const char *const header[NC] = {"run", "steps", "RMSE medial / lateral",
                                               "RMSE of an equal split", "peak error medial / lateral",
                                               "r medial / lateral", "medial share pred. / meas.",
                                               "measured peak total"};
        static const int right[NC] = {0, 1, 1, 1, 1, 1, 1, 1};
        kb__val_row rows[KB_REPORT_MAX_RUNS + 1];
        char pair[KB_REPORT_MAX_RUNS + 1][3][112];
        const char *cells[(KB_REPORT_MAX_RUNS + 1) * NC];
        const kb__run *members[KB_REPORT_MAX_RUNS];
        int m = g->n_members[k];
        for (int j = 0; j <= m; j++) {
            kb__val_stats s;
            char what[96];
            if (j < m) {
                members[j] = r->runs[g->members[k][j]];
                kb__validation_stats(&members[j], 1, &s);
                snprintf(what, sizeof what, "%s", members[j]->id);
            } else {
                kb__validation_stats(members, m, &s);
                snprintf(what, sizeof what, "pooled (%d)", m);
            }
            kb__validation_row(what, &s, bw, &rows[j]);
            snprintf(pair[j][0], sizeof pair[j][0], "%s / %s", rows[j].rmse[0], rows[j].rmse[1]);
            snprintf(pair[j][1], sizeof pair[j][1], "%s / %s", rows[j].peak[0], rows[j].peak[1]);
            snprintf(pair[j][2], sizeof pair[j][2], "%s / %s", rows[j].r[0], rows[j].r[1]);
            const char *row[NC] = {rows[j].what, rows[j].n,     pair[j][0],    rows[j].equal,
                                   pair[j][1],   pair[j][2],    rows[j].share, rows[j].total};
            memcpy(cells + NC * j, row, sizeof row);
        }
        kb__pdfw_table(p, NC, width, header, right, 6.8, cells, m + 1);
        /* the relaxed steps as a line (the table has its 8 columns) */
        size_t len = (size_t)snprintf(line, sizeof line, "Relaxed steps (solved by pseudo-time "
                                                         "relaxation: the path jumped):");
        for (int j = 0; j <= m && len < sizeof line; j++)
            len += (size_t)snprintf(line + len, sizeof line - len, "%s %s %s", j ? ";" : "",
                                    rows[j].what, rows[j].relaxed);
        if (len < sizeof line)
            snprintf(line + len, sizeof line - len, ".");
        kb__pdfw_para(p, line, 7.5, 1);
        char cap[400];
        snprintf(cap, sizeof cap, "Figure %d. %s", ++*figure_no, d->val_plot[k].caption);
        kb__pdfw_plot(p, &d->val_plot[k], cap);
    }
}
