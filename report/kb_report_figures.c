/* kb_report_figures.c - the figures of one run, drawn with the plot engine
 * into assets/<run>/: moments against the reference (the paper's Fig. 5),
 * TF and PF contact forces (Fig. 6, with the in-vivo PF band), femoral
 * kinematics (Fig. 7), patellar kinematics, soft-tissue forces, contact areas
 * and pressures, solver statistics. Only converged rows are drawn. */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "kb_report_internal.h"
#include "kb_util.h"

enum {
    Q_PCT, Q_FLEX, Q_STEP, Q_MX, Q_MY, Q_MZ, Q_RX, Q_RY, Q_RZ, Q_TF_MED, Q_TF_LAT, Q_PF,
    Q_AP_MED, Q_AP_LAT, Q_FEM_ROT, Q_P_FLEX, Q_P_SPIN, Q_P_TILT, Q_P_SHIFT, Q_PT, Q_QUAD, Q_MCL,
    Q_LCL, Q_A_MED, Q_A_LAT, Q_A_PF, Q_P_MED, Q_P_LAT, Q_P_PF, Q_ITER, Q_RES, Q_COUNT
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
            s->ap_medial_mm, s->ap_lateral_mm, s->femoral_rotation_deg, s->patella_flexion_deg,
            s->patella_spin_deg, s->patella_tilt_deg, s->patella_shift_mm, s->F_patellar_tendon,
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

typedef struct fig_ctx {
    kb__doc *d;
    kb__plotter *pl;
    int ri;
    const char *assets;
    const char *banner;
} fig_ctx;

static int emit(fig_ctx *c, const char *file, const char *caption, const kb__panel *panels, int n,
                int cols, int width, int height, kb_error *err)
{
    const kb__run *run = c->d->r->runs[c->ri];
    KB_CHECK(err, c->d->n_plots[c->ri] < KB__MAX_PLOTS, KB_EFAIL, "report: too many plots");
    kb__plot_file *pf = &c->d->plots[c->ri][c->d->n_plots[c->ri]];
    snprintf(pf->rel, sizeof pf->rel, "assets/%s/%s", run->id, file);
    snprintf(pf->caption, sizeof pf->caption, "%s", caption);
    pf->width = width;
    pf->height = height;
    char path[KB_REPORT_PATH_MAX + 300];
    snprintf(path, sizeof path, "%s/%s/%s", c->assets, run->id, file);
    kb__figure f = {panels, n, cols, width, height, c->banner};
    KB_CALL(kb__plot_write(c->pl, &f, path, err));
    c->d->n_plots[c->ri]++;
    return KB_OK;
}

static int run_figures(fig_ctx *c, kb_error *err)
{
    const kb__run *run = c->d->r->runs[c->ri];
    const kb__metrics *m = &run->m;
    const int n = run->rows;
    double *col[Q_COUNT];
    double *mem = kb_malloc((size_t)(n > 0 ? n : 1) * Q_COUNT * sizeof *mem);
    KB_CHECK(err, mem != NULL, KB_EFAIL, "report: out of memory");
    for (int q = 0; q < Q_COUNT; q++)
        col[q] = mem + (size_t)q * (n > 0 ? n : 1);
    extract(run, col);
    int rc = KB_OK;
    const char *ref_label = run->synthetic ? "reference (synthetic load file)" : "reference (load file)";
    char notes[3][160], cap[256];

    /* moments (Fig. 5) */
    static const char *const mtitle[3] = {"Mx, sagittal plane", "My, frontal plane (varus-valgus)",
                                          "Mz, axial"};
    kb__panel mp[3];
    memset(mp, 0, sizeof mp);
    for (int k = 0; k < 3; k++) {
        char a[32], b[32], r[32];
        kb__fmt(a, sizeof a, m->rmse[k], 2, "Nm");
        kb__fmt(b, sizeof b, m->nrmse[k], 0, "%");
        kb__fmt(r, sizeof r, m->r[k], 2, NULL);
        snprintf(notes[k], sizeof notes[k], "RMSE %s, nRMSE %s, r %s", a, b, r);
        mp[k].title = mtitle[k];
        mp[k].note = notes[k];
        mp[k].xlabel = "cycle (%)";
        mp[k].ylabel = "moment (Nm)";
        mp[k].fix_x = 1;
        mp[k].x_lo = 0;
        mp[k].x_hi = 100;
        mp[k].zero_y = 1;
        mp[k].series[0] = line(col[Q_PCT], col[Q_MX + k], n, 0, 0, "simulated");
        mp[k].series[1] = line(col[Q_PCT], col[Q_RX + k], n, 7, 1, ref_label);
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
    KB_CALL_GOTO(rc, done, emit(c, "moments.png", cap, mp, 3, 3, 1000, 380, err));

    /* contact forces (Fig. 6) and PF force with the in-vivo band */
    kb__panel fp[2];
    memset(fp, 0, sizeof fp);
    fp[0].title = "Tibiofemoral contact force";
    fp[0].xlabel = "flexion (deg)";
    fp[0].ylabel = "force (N)";
    fp[0].zero_y = 1;
    fp[0].series[0] = line(col[Q_FLEX], col[Q_TF_MED], n, 0, 0, "medial");
    fp[0].series[1] = line(col[Q_FLEX], col[Q_TF_LAT], n, 1, 0, "lateral");
    fp[0].n_series = 2;
    int nfp = 1;
    if (run->with_patella) {
        fp[1].title = "Patellofemoral contact force";
        fp[1].xlabel = "flexion (deg)";
        fp[1].ylabel = "force (N)";
        fp[1].zero_y = 1;
        fp[1].series[0] = line(col[Q_FLEX], col[Q_PF], n, 3, 0, "patellofemoral");
        fp[1].n_series = 1;
        if (run->body_weight_N > 0) {
            fp[1].bands[0] = (kb__band){2.6 * run->body_weight_N, 3.7 * run->body_weight_N,
                                        "in-vivo squat 2.6-3.7 BW (Trepczynski 2012)"};
            fp[1].n_bands = 1;
        }
        nfp = 2;
    }
    snprintf(cap, sizeof cap,
             "Medial and lateral tibiofemoral contact force (cf. Fig. 6)%s over flexion, %s%s.",
             run->with_patella ? " and patellofemoral force" : "", run->cycle,
             run->with_patella ? "; band: in-vivo squat range 2.6-3.7 BW, Trepczynski et al. 2012" : "");
    KB_CALL_GOTO(rc, done, emit(c, "contact_forces.png", cap, fp, nfp, nfp, 1000, 420, err));

    /* femoral kinematics (Fig. 7) */
    kb__panel kp[2];
    memset(kp, 0, sizeof kp);
    kp[0].title = "Femoral AP translation (+ posterior)";
    kp[0].xlabel = "flexion (deg)";
    kp[0].ylabel = "translation (mm)";
    kp[0].zero_y = 1;
    kp[0].series[0] = line(col[Q_FLEX], col[Q_AP_MED], n, 0, 0, "medial condyle");
    kp[0].series[1] = line(col[Q_FLEX], col[Q_AP_LAT], n, 1, 0, "lateral condyle");
    kp[0].n_series = 2;
    kp[1].title = "Femoral rotation (internal +)";
    kp[1].xlabel = "flexion (deg)";
    kp[1].ylabel = "rotation (deg)";
    kp[1].zero_y = 1;
    kp[1].series[0] = line(col[Q_FLEX], col[Q_FEM_ROT], n, 2, 0, "femoral rotation");
    kp[1].n_series = 1;
    snprintf(cap, sizeof cap,
             "Femoral AP translation of the lowest medial and lateral condyle points and femoral "
             "rotation about the tibial axis (cf. Fig. 7), %s.",
             run->cycle);
    KB_CALL_GOTO(rc, done, emit(c, "kinematics.png", cap, kp, 2, 2, 1000, 400, err));

    if (run->with_patella) {
        kb__panel pp[4];
        memset(pp, 0, sizeof pp);
        static const char *const pt[4] = {"Patellar flexion", "Patellar spin (+ proximal tip lateral)",
                                          "Patellar tilt (+ medial)", "Patellar shift (+ lateral)"};
        for (int k = 0; k < 4; k++) {
            pp[k].title = pt[k];
            pp[k].xlabel = "flexion (deg)";
            pp[k].ylabel = k == 3 ? "shift (mm)" : "angle (deg)";
            pp[k].zero_y = 1;
            pp[k].series[0] = line(col[Q_FLEX], col[Q_P_FLEX + k], n, k, 0, NULL);
            pp[k].n_series = 1;
        }
        snprintf(cap, sizeof cap,
                 "Patellar kinematics relative to the femoral component (flexion-spin-tilt cardan "
                 "sequence, shift along the flexion axis), %s.",
                 run->cycle);
        KB_CALL_GOTO(rc, done, emit(c, "patella.png", cap, pp, 4, 2, 1000, 640, err));
    }

    kb__panel sp[1];
    memset(sp, 0, sizeof sp);
    sp[0].title = "Ligament and tendon forces";
    sp[0].xlabel = "cycle (%)";
    sp[0].ylabel = "force (N)";
    sp[0].fix_x = 1;
    sp[0].x_hi = 100;
    sp[0].zero_y = 1;
    int ns = 0;
    if (run->with_patella) {
        sp[0].series[ns++] = line(col[Q_PCT], col[Q_PT], n, 0, 0, "patellar tendon");
        sp[0].series[ns++] = line(col[Q_PCT], col[Q_QUAD], n, 1, 0, "quadriceps");
    }
    sp[0].series[ns++] = line(col[Q_PCT], col[Q_MCL], n, 2, 0, "MCL");
    sp[0].series[ns++] = line(col[Q_PCT], col[Q_LCL], n, 4, 0, "LCL");
    sp[0].n_series = ns;
    snprintf(cap, sizeof cap, "Forces in the %scollateral ligaments over the cycle, %s.",
             run->with_patella ? "patellar and quadriceps tendons and the " : "", run->cycle);
    KB_CALL_GOTO(rc, done, emit(c, "soft_tissue.png", cap, sp, 1, 1, 1000, 380, err));

    kb__panel cp[2];
    memset(cp, 0, sizeof cp);
    static const char *const cn[3] = {"medial", "lateral", "patellofemoral"};
    for (int p = 0; p < 2; p++) {
        cp[p].title = p == 0 ? "Contact area" : "Peak contact pressure";
        cp[p].xlabel = "cycle (%)";
        cp[p].ylabel = p == 0 ? "area (mm²)" : "pressure (MPa)";
        cp[p].fix_x = 1;
        cp[p].x_hi = 100;
        cp[p].zero_y = 1;
        for (int k = 0; k < (run->with_patella ? 3 : 2); k++)
            cp[p].series[cp[p].n_series++] =
                line(col[Q_PCT], col[(p == 0 ? Q_A_MED : Q_P_MED) + k], n, k == 2 ? 3 : k, 0, cn[k]);
    }
    snprintf(cap, sizeof cap, "Contact areas and peak contact pressures per compartment, %s.",
             run->cycle);
    KB_CALL_GOTO(rc, done, emit(c, "contact.png", cap, cp, 2, 2, 1000, 400, err));

    kb__panel vp[2];
    memset(vp, 0, sizeof vp);
    vp[0].title = "Newton iterations per step";
    vp[0].fix_x = vp[1].fix_x = 1;
    vp[0].x_hi = vp[1].x_hi = run->n_steps > 0 ? run->n_steps : 1;
    vp[0].xlabel = "step";
    vp[0].ylabel = "iterations";
    vp[0].zero_y = 1;
    vp[0].series[0] = line(col[Q_STEP], col[Q_ITER], n, 0, 2, NULL);
    vp[0].n_series = 1;
    vp[1].title = "Final residual per step";
    vp[1].xlabel = "step";
    vp[1].ylabel = "residual (N)";
    vp[1].log_y = 1;
    vp[1].series[0] = line(col[Q_STEP], col[Q_RES], n, 1, 2, NULL);
    vp[1].n_series = 1;
    snprintf(cap, sizeof cap,
             "Solver statistics, %s: Newton iterations and final residual norm (moments scaled to N) "
             "of every step written.",
             run->cycle);
    KB_CALL_GOTO(rc, done, emit(c, "solver.png", cap, vp, 2, 2, 1000, 360, err));
done:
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
    static const char *const mtitle[3] = {"Mx, sagittal plane", "My, frontal plane (varus-valgus)",
                                          "Mz, axial"};
    kb__panel mp[3];
    char notes[3][160], cap[256];
    memset(mp, 0, sizeof mp);
    for (int k = 0; k < 3; k++) {
        char a[32], b[32];
        kb__fmt(a, sizeof a, cmp->rms_pct[k], 2, "%");
        kb__fmt(b, sizeof b, cmp->max_pct[k], 2, "%");
        snprintf(notes[k], sizeof notes[k], "difference RMS %s, max %s of range", a, b);
        mp[k].title = mtitle[k];
        mp[k].note = notes[k];
        mp[k].xlabel = "cycle (%)";
        mp[k].ylabel = "moment (Nm)";
        mp[k].fix_x = 1;
        mp[k].x_lo = 0;
        mp[k].x_hi = 100;
        mp[k].zero_y = 1;
        mp[k].series[0] = line(xd, yd + (size_t)k * (n + 1), n, 0, 0, "deformable insert");
        mp[k].series[1] = line(xr, yr + (size_t)k * (nr + 1), nr, 1, 1, "rigid insert");
        mp[k].n_series = 2;
    }
    snprintf(cap, sizeof cap,
             "Tibial moments with the deformable insert (solid) and the rigid insert (dashed), %s; "
             "the paper's rigid-vs-deformable agreement is < 4 %%.%s",
             run->cycle, run->synthetic || rigid->synthetic ? " SYNTHETIC loads: model-to-model, not a validation." : "");
    kb__plot_file *pf = &c->d->compare_plot[c->ri];
    snprintf(pf->rel, sizeof pf->rel, "assets/%s/rigid_vs_deformable.png", run->id);
    snprintf(pf->caption, sizeof pf->caption, "%s", cap);
    pf->width = 1000;
    pf->height = 380;
    char path[KB_REPORT_PATH_MAX + 300];
    snprintf(path, sizeof path, "%s/%s/rigid_vs_deformable.png", c->assets, run->id);
    kb__figure f = {mp, 3, 3, pf->width, pf->height, c->banner};
    int rc = kb__plot_write(c->pl, &f, path, err);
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
        fig_ctx c = {d, &pl, i, assets_dir, banner[0] ? banner : NULL};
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
