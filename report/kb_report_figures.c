/* kb_report_figures.c - the figures of one run, drawn with the plot engine
 * into assets/<run>/: moments against the reference (the paper's Fig. 5),
 * TF and PF contact forces (Fig. 6, with the in-vivo PF band), femoral
 * kinematics (Fig. 7), patellar kinematics, soft-tissue forces, contact areas
 * and pressures, solver statistics, one function each. Only converged rows are
 * drawn. Each figure is recorded for the PDF and written as SVG for the HTML. */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "kb_report_internal.h"
#include "kb_util.h"

enum {
    Q_PCT, Q_FLEX, Q_STEP, Q_MX, Q_MY, Q_MZ, Q_RX, Q_RY, Q_RZ, Q_TF_MED, Q_TF_LAT, Q_PF,
    Q_AP_MED, Q_AP_LAT, Q_AP_AXIS, Q_FEM_ROT, Q_P_FLEX, Q_P_SPIN, Q_P_TILT, Q_P_SHIFT,
    Q_D_FLEX, Q_D_SPIN, Q_D_TILT, Q_D_SHIFT, Q_PT, Q_QUAD, Q_MCL, Q_LCL, Q_A_MED, Q_A_LAT,
    Q_A_PF, Q_P_MED, Q_P_LAT, Q_P_PF, Q_ITER, Q_RES, Q_COUNT
};

static double vnorm(const double v[3]) { return sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]); }

/* Column q of every row (NaN for rows that did not converge). */
static void extract(const kb__run *run, double *col[Q_COUNT])
{
    for (int i = 0; i < run->rows; i++) {
        const kb_step_state *s = &run->steps[i];
        double v[Q_COUNT] = {
            s->cycle_pct, s->flexion_deg, s->step, s->M[0], s->M[1], s->M[2], s->Mref[0],
            s->Mref[1], s->Mref[2], vnorm(s->F_tf_medial), vnorm(s->F_tf_lateral), vnorm(s->F_pf),
            s->rollback_lowest_medial_mm, s->rollback_lowest_lateral_mm, s->ap_flexion_axis_mm,
            s->femoral_rotation_deg, s->patella_flexion_deg,
            s->patella_spin_deg, s->patella_tilt_deg, s->patella_shift_mm,
            s->patella_flexion_change_deg, s->patella_spin_change_deg, s->patella_tilt_change_deg,
            s->patella_shift_change_mm, s->F_patellar_tendon,
            s->F_quadriceps, s->F_mcl, s->F_lcl, s->area_mm2[0], s->area_mm2[1], s->area_mm2[2],
            s->p_max_MPa[0], s->p_max_MPa[1], s->p_max_MPa[2], s->iterations, s->residual};
        for (int q = 0; q < Q_COUNT; q++)
            col[q][i] = (s->reason > 0 || q == Q_STEP || q == Q_ITER || q == Q_RES) ? v[q] : NAN;
    }
}

static kb__series line(const double *x, const double *y, int n, int colour, int style,
                       const char *label)
{
    kb__series s = {x, y, n, colour, style, label};
    return s;
}

/* What every figure of a run shares: the run, the plotter, the columns of
 * its rows (col[q][i], NaN where step i did not converge) and the banner. */
typedef struct fig_ctx {
    kb__doc *d;
    kb__plotter *pl;
    int ri;
    const char *assets;
    const char *banner;
    const kb__run *run;
    double *col[Q_COUNT];
} fig_ctx;

/* Records a figure into pf (pf->vector, the PDF draws it) and writes it to
 * assets/<run>/<file> (an .svg for the HTML). */
static int emit_into(fig_ctx *c, kb__plot_file *pf, const char *file, const char *caption,
                     const kb__panel *panels, int n, int cols, int width, int height, kb_error *err)
{
    const kb__run *run = c->d->r->runs[c->ri];
    snprintf(pf->rel, sizeof pf->rel, "assets/%s/%s", run->id, file);
    snprintf(pf->caption, sizeof pf->caption, "%s", caption);
    pf->width = width;
    pf->height = height;
    char path[KB_REPORT_PATH_MAX + 300];
    snprintf(path, sizeof path, "%s/%s/%s", c->assets, run->id, file);
    kb__figure f = {panels, n, cols, width, height, c->banner};
    KB_CALL(kb__plot_record(c->pl, &f, &pf->vector, err));
    return kb__plot_write(c->pl, &f, path, err);
}

/* The next figure of the run's list (the order of the report). */
static int emit(fig_ctx *c, const char *file, const char *caption, const kb__panel *panels, int n,
                int cols, int width, int height, kb_error *err)
{
    KB_CHECK(err, c->d->n_plots[c->ri] < KB__MAX_PLOTS, KB_EFAIL, "report: too many plots");
    kb__plot_file *pf = &c->d->plots[c->ri][c->d->n_plots[c->ri]++];
    return emit_into(c, pf, file, caption, panels, n, cols, width, height, err);
}

static const char *const moment_titles[3] = {"Mx, sagittal plane", "My, frontal plane (varus-valgus)",
                                             "Mz, axial"};

/* A panel over the cycle percentage (0..100 %) with the y range including 0. */
static void cycle_panel(kb__panel *p, const char *title, const char *ylabel)
{
    memset(p, 0, sizeof *p);
    p->title = title;
    p->xlabel = "cycle (%)";
    p->ylabel = ylabel;
    p->fix_x = 1;
    p->x_lo = 0;
    p->x_hi = 100;
    p->zero_y = 1;
}

/* A panel over flexion with the y range including 0. */
static void flexion_panel(kb__panel *p, const char *title, const char *ylabel)
{
    memset(p, 0, sizeof *p);
    p->title = title;
    p->xlabel = "flexion (deg)";
    p->ylabel = ylabel;
    p->zero_y = 1;
}

/* Moments against the load file's reference (the paper's Fig. 5). */
static int moments_figure(fig_ctx *c, kb_error *err)
{
    const kb__run *run = c->run;
    const kb__metrics *m = &run->m;
    const char *ref_label = run->synthetic ? "reference (synthetic load file)" : "reference (load file)";
    char notes[3][224], cap[256];
    kb__panel mp[3];
    for (int k = 0; k < 3; k++) {
        char a[32], b[32], r[32];
        kb__fmt(a, sizeof a, m->k.value[KB_METRIC_MOMENT_RMSE_X_NM + k], 2, "Nm");
        kb__fmt(b, sizeof b, m->k.value[KB_METRIC_MOMENT_NRMSE_X_PCT + k], 0, "%");
        kb__fmt(r, sizeof r, m->k.value[KB_METRIC_MOMENT_R_X + k], 2, NULL);
        snprintf(notes[k], sizeof notes[k], "RMSE %s, nRMSE %s, r %s against %s", a, b, r,
                 run->synthetic ? "SYNTHETIC invented moments (not a validation)"
                                : kb__moment_reference_axis(run, k));
        cycle_panel(&mp[k], moment_titles[k], "moment (Nm)");
        mp[k].note = notes[k];
        mp[k].series[0] = line(c->col[Q_PCT], c->col[Q_MX + k], run->rows, 0, 0, "simulated");
        mp[k].series[1] = line(c->col[Q_PCT], c->col[Q_RX + k], run->rows, 7, 1, ref_label);
        mp[k].n_series = 2;
        if (kb__moment_unmeasured(run, k)) { /* its file column is a fill, not a reference */
            mp[k].n_series = 1;
            snprintf(notes[k], sizeof notes[k], "reference not measured: not compared");
        }
    }
    snprintf(cap, sizeof cap,
             "Tibial moments at the origin of T, simulated against the load file's reference "
             "(cf. the paper's Fig. 5), %s.%s",
             run->cycle, run->synthetic ? " SYNTHETIC reference: not a validation." : "");
    return emit(c, "moments.svg", cap, mp, 3, 3, 1000, 380, err);
}

/* TF contact forces (Fig. 6) and the PF force with the in-vivo band. */
static int forces_figure(fig_ctx *c, kb_error *err)
{
    const kb__run *run = c->run;
    const int n = run->rows;
    char cap[256];
    kb__panel fp[2];
    flexion_panel(&fp[0], "Tibiofemoral contact force", "force (N)");
    fp[0].series[0] = line(c->col[Q_FLEX], c->col[Q_TF_MED], n, 0, 0, "medial");
    fp[0].series[1] = line(c->col[Q_FLEX], c->col[Q_TF_LAT], n, 1, 0, "lateral");
    fp[0].n_series = 2;
    flexion_panel(&fp[1], "Patellofemoral contact force", "force (N)");
    fp[1].series[0] = line(c->col[Q_FLEX], c->col[Q_PF], n, 3, 0, "patellofemoral");
    fp[1].n_series = 1;
    if (run->body_weight_N > 0) {
        fp[1].bands[0] = (kb__band){2.6 * run->body_weight_N, 3.7 * run->body_weight_N,
                                    "in-vivo squat 2.6-3.7 BW (Trepczynski 2012)"};
        fp[1].n_bands = 1;
    }
    int nfp = run->with_patella ? 2 : 1;
    snprintf(cap, sizeof cap,
             "Medial and lateral tibiofemoral contact force (cf. Fig. 6)%s over flexion, %s%s.",
             run->with_patella ? " and patellofemoral force" : "", run->cycle,
             run->with_patella ? "; band: in-vivo squat range 2.6-3.7 BW, Trepczynski et al. 2012" : "");
    return emit(c, "contact_forces.svg", cap, fp, nfp, nfp, 1000, 420, err);
}

/* Femoral kinematics (Fig. 7). */
static int kinematics_figure(fig_ctx *c, kb_error *err)
{
    const int n = c->run->rows;
    char cap[256];
    kb__panel kp[2];
    flexion_panel(&kp[0], "Femoral AP translation (+ posterior)", "translation (mm)");
    kp[0].series[0] = line(c->col[Q_FLEX], c->col[Q_AP_AXIS], n, 2, 0, "flexion axis");
    kp[0].series[1] = line(c->col[Q_FLEX], c->col[Q_AP_MED], n, 0, 1, "medial lowest point");
    kp[0].series[2] = line(c->col[Q_FLEX], c->col[Q_AP_LAT], n, 1, 1, "lateral lowest point");
    kp[0].n_series = 3;
    flexion_panel(&kp[1], "Femoral rotation (internal +)", "rotation (deg)");
    kp[1].series[0] = line(c->col[Q_FLEX], c->col[Q_FEM_ROT], n, 2, 0, "femoral rotation");
    kp[1].n_series = 1;
    snprintf(cap, sizeof cap,
             "Femoral AP translation of the flexion axis (the seed paper's AP translation) and "
             "rollback of the lowest medial and lateral condyle points, and femoral rotation "
             "about the tibial axis (cf. Fig. 7), %s.",
             c->run->cycle);
    return emit(c, "kinematics.svg", cap, kp, 2, 2, 1000, 400, err);
}

/* Patellar kinematics (runs with a patella). */
static int patella_figure(fig_ctx *c, kb_error *err)
{
    static const char *const pt[4] = {"Patellar flexion", "Patellar spin (+ proximal tip lateral)",
                                      "Patellar tilt (+ medial)", "Patellar shift (+ lateral)"};
    char cap[256];
    kb__panel pp[4];
    for (int k = 0; k < 4; k++) {
        flexion_panel(&pp[k], pt[k], k == 3 ? "shift (mm)" : "angle (deg)");
        pp[k].series[0] = line(c->col[Q_FLEX], c->col[Q_P_FLEX + k], c->run->rows, k, 0,
                               "from the neutral pose");
        pp[k].series[1] = line(c->col[Q_FLEX], c->col[Q_D_FLEX + k], c->run->rows, k, 1,
                               "change from the loaded extension pose");
        pp[k].n_series = 2;
    }
    snprintf(cap, sizeof cap,
             "Patellar kinematics relative to the femoral component (flexion-spin-tilt cardan "
             "sequence, shift along the flexion axis) from the neutral pose (solid) and as the "
             "change from the loaded extension pose (dashed), %s.",
             c->run->cycle);
    return emit(c, "patella.svg", cap, pp, 4, 2, 1000, 640, err);
}

/* Ligament and tendon forces over the cycle. */
static int soft_tissue_figure(fig_ctx *c, kb_error *err)
{
    const kb__run *run = c->run;
    const int n = run->rows;
    char cap[256];
    kb__panel sp[1];
    cycle_panel(&sp[0], "Ligament and tendon forces", "force (N)");
    int ns = 0;
    if (run->with_patella) {
        sp[0].series[ns++] = line(c->col[Q_PCT], c->col[Q_PT], n, 0, 0, "patellar tendon");
        sp[0].series[ns++] = line(c->col[Q_PCT], c->col[Q_QUAD], n, 1, 0, "quadriceps");
    }
    sp[0].series[ns++] = line(c->col[Q_PCT], c->col[Q_MCL], n, 2, 0, "MCL");
    sp[0].series[ns++] = line(c->col[Q_PCT], c->col[Q_LCL], n, 4, 0, "LCL");
    sp[0].n_series = ns;
    snprintf(cap, sizeof cap, "Forces in the %scollateral ligaments over the cycle, %s.",
             run->with_patella ? "patellar and quadriceps tendons and the " : "", run->cycle);
    return emit(c, "soft_tissue.svg", cap, sp, 1, 1, 1000, 380, err);
}

/* Contact areas and peak pressures per compartment. */
static int contact_figure(fig_ctx *c, kb_error *err)
{
    static const char *const cn[3] = {"medial", "lateral", "patellofemoral"};
    const kb__run *run = c->run;
    char cap[256];
    kb__panel cp[2];
    for (int p = 0; p < 2; p++) {
        cycle_panel(&cp[p], p == 0 ? "Contact area" : "Peak contact pressure",
                    p == 0 ? "area (mm²)" : "pressure (MPa)");
        for (int k = 0; k < (run->with_patella ? 3 : 2); k++)
            cp[p].series[cp[p].n_series++] =
                line(c->col[Q_PCT], c->col[(p == 0 ? Q_A_MED : Q_P_MED) + k], run->rows, k == 2 ? 3 : k, 0, cn[k]);
    }
    snprintf(cap, sizeof cap, "Contact areas and peak contact pressures per compartment, %s.", run->cycle);
    return emit(c, "contact.svg", cap, cp, 2, 2, 1000, 400, err);
}

/* Newton iterations and final residuals of every step written. */
static int solver_figure(fig_ctx *c, kb_error *err)
{
    const kb__run *run = c->run;
    char cap[256];
    kb__panel vp[2];
    memset(vp, 0, sizeof vp);
    vp[0].title = "Newton iterations per step";
    vp[0].fix_x = vp[1].fix_x = 1;
    vp[0].x_hi = vp[1].x_hi = run->n_steps > 0 ? run->n_steps : 1;
    vp[0].xlabel = "step";
    vp[0].ylabel = "iterations";
    vp[0].zero_y = 1;
    vp[0].series[0] = line(c->col[Q_STEP], c->col[Q_ITER], run->rows, 0, 2, NULL);
    vp[0].n_series = 1;
    vp[1].title = "Final residual per step";
    vp[1].xlabel = "step";
    vp[1].ylabel = "residual (N)";
    vp[1].log_y = 1;
    vp[1].series[0] = line(c->col[Q_STEP], c->col[Q_RES], run->rows, 1, 2, NULL);
    vp[1].n_series = 1;
    snprintf(cap, sizeof cap,
             "Solver statistics, %s: Newton iterations and final residual norm (moments scaled to N) "
             "of every step written.",
             run->cycle);
    return emit(c, "solver.svg", cap, vp, 2, 2, 1000, 360, err);
}

/* The figures of a run, in report order; patella_only ones need a patella. */
static const struct {
    int (*draw)(fig_ctx *c, kb_error *err);
    int patella_only;
} run_figure_list[] = {
    {moments_figure, 0}, {forces_figure, 0},  {kinematics_figure, 0}, {patella_figure, 1},
    {soft_tissue_figure, 0}, {contact_figure, 0}, {solver_figure, 0},
};

static int run_figures(fig_ctx *c, kb_error *err)
{
    const kb__run *run = c->d->r->runs[c->ri];
    const size_t n = (size_t)(run->rows > 0 ? run->rows : 1);
    double *mem = kb_malloc(n * Q_COUNT * sizeof *mem);
    KB_CHECK(err, mem != NULL, KB_EFAIL, "report: out of memory");
    c->run = run;
    for (int q = 0; q < Q_COUNT; q++)
        c->col[q] = mem + (size_t)q * n;
    extract(run, c->col);
    int rc = KB_OK;
    for (size_t k = 0; k < sizeof run_figure_list / sizeof run_figure_list[0] && rc == KB_OK; k++)
        if (!run_figure_list[k].patella_only || run->with_patella)
            rc = run_figure_list[k].draw(c, err);
    kb_free(mem);
    return rc;
}

/* The overlay of the moment curves of a deformable run (solid) and its rigid
 * baseline (dashed), the RMS and largest difference under each title. */
static int compare_figure(fig_ctx *c, kb_error *err)
{
    const kb__run *run = c->d->r->runs[c->ri];
    const kb__compare *cmp = c->d->r->compare[c->ri];
    const kb__run *rigid = cmp->rigid;
    const int n = run->rows, nr = rigid->rows;
    double *mem = kb_malloc((size_t)(n + nr + 2) * 4 * sizeof *mem);
    KB_CHECK(err, mem != NULL, KB_EFAIL, "report: out of memory");
    double *xd = mem, *yd = xd + n + 1, *xr = yd + 3 * ((size_t)n + 1), *yr = xr + nr + 1;
    for (int i = 0; i < n; i++) {
        const kb_step_state *s = &run->steps[i];
        xd[i] = s->cycle_pct;
        for (int k = 0; k < 3; k++)
            yd[(size_t)k * (n + 1) + i] = s->reason > 0 ? s->M[k] : NAN;
    }
    for (int i = 0; i < nr; i++) {
        const kb_step_state *s = &rigid->steps[i];
        xr[i] = s->cycle_pct;
        for (int k = 0; k < 3; k++)
            yr[(size_t)k * (nr + 1) + i] = s->reason > 0 ? s->M[k] : NAN;
    }
    kb__panel mp[3];
    char notes[3][224], cap[256];
    for (int k = 0; k < 3; k++) {
        char a[32], b[32];
        kb__fmt(a, sizeof a, cmp->rms_pct[k], 2, "%");
        kb__fmt(b, sizeof b, cmp->max_pct[k], 2, "%");
        snprintf(notes[k], sizeof notes[k], "difference RMS %s, max %s of range", a, b);
        cycle_panel(&mp[k], moment_titles[k], "moment (Nm)");
        mp[k].note = notes[k];
        mp[k].series[0] = line(xd, yd + (size_t)k * (n + 1), n, 0, 0, "deformable insert");
        mp[k].series[1] = line(xr, yr + (size_t)k * (nr + 1), nr, 1, 1, "rigid insert");
        mp[k].n_series = 2;
    }
    snprintf(cap, sizeof cap,
             "Tibial moments with the deformable insert (solid) and the rigid insert (dashed), %s; "
             "the paper's rigid-vs-deformable agreement is < 4 %%.%s",
             run->cycle, run->synthetic || rigid->synthetic ? " SYNTHETIC loads: model-to-model, not a validation." : "");
    int rc = emit_into(c, &c->d->compare_plot[c->ri], "rigid_vs_deformable.svg", cap, mp, 3, 3, 1000,
                       380, err);
    kb_free(mem);
    KB_CALL(rc);
    c->d->has_compare_plot[c->ri] = 1;
    return KB_OK;
}

int kb__figures_write(kb__doc *d, const char *assets_dir, kb_error *err)
{
    kb__plotter pl;
    char font[KB_REPORT_PATH_MAX + 32];
    snprintf(font, sizeof font, "%s", d->font_regular);
    KB_CALL(kb__plotter_open(&pl, font, err));
    int rc = KB_OK;
    for (int i = 0; i < d->r->n_runs && rc == KB_OK; i++) {
        const kb__run *run = d->r->runs[i];
        char dir[KB_REPORT_PATH_MAX + 100], banner[160], st[256];
        snprintf(dir, sizeof dir, "%s/%s", assets_dir, run->id);
        rc = kb_mkdir_p(dir, err);
        if (rc)
            break;
        kb__run_status(run, st, sizeof st);
        banner[0] = '\0';
        if (run->synthetic)
            snprintf(banner, sizeof banner, "SYNTHETIC LOADS - not measured data");
        if (st[0])
            snprintf(banner + strlen(banner), sizeof banner - strlen(banner), "%sINCOMPLETE: %d of %d steps",
                     banner[0] ? "   " : "", run->m.n, run->n_steps + 1);
        fig_ctx c = {d, &pl, i, assets_dir, banner[0] ? banner : NULL, NULL, {NULL}};
        d->n_plots[i] = 0;
        rc = run_figures(&c, err);
        d->has_compare_plot[i] = 0;
        if (rc == KB_OK && d->r->compare[i] && d->r->compare[i]->status == KB__CMP_OK)
            rc = compare_figure(&c, err);
    }
    if (rc == KB_OK && d->has_validation)
        rc = kb__validation_figures(d, &pl, assets_dir, err);
    kb__plotter_close(&pl);
    return rc;
}
