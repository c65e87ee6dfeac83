/* kb_verify.c - the verification suite behind `kneebench verify`. */
#define _POSIX_C_SOURCE 200809L /* open_memstream */
#include "kb_verify.h"

#include <math.h>
#include <stdarg.h>
#include <stdlib.h>
#include <string.h>

#include "kb_csv.h"
#include "kb_geometry.h"
#include "kb_geometry_internal.h"
#include "kb_loads.h"
#include "kb_log.h"
#include "kb_model.h"
#include "kb_model_internal.h"
#include "kb_vec.h"
#include "kb_fe.h"
#include "kb_run.h"
#include "kb_util.h"

static kb_verify_check *add_check(kb_verify_report *r, const char *name, int judged, int passed,
                                  const char *tol, const char *fmt, ...)
{
    kb_verify_check *c = &r->checks[r->n++];
    memset(c, 0, sizeof *c);
    snprintf(c->name, sizeof c->name, "%s", name);
    snprintf(c->tolerance, sizeof c->tolerance, "%s", tol);
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(c->measured, sizeof c->measured, fmt, ap);
    va_end(ap);
    c->judged = judged;
    c->passed = passed;
    return c;
}

/* ---- elastic foundation: rigid sphere on a flat layer ---- */

typedef struct sphere { double c[3], R; } sphere;

static double sphere_sdf(const void *ctx, const double p[3], double g[3])
{
    const sphere *s = ctx;
    double d[3] = {p[0] - s->c[0], p[1] - s->c[1], p[2] - s->c[2]};
    double r = sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
    for (int i = 0; i < 3; i++)
        g[i] = d[i] / r;
    return r - s->R;
}

/* Force (N) of a rigid sphere of radius R pressed delta into an EF layer of
 * thickness h and modulus K, by quadrature over r (exact up to 1e-9). */
static double ef_sphere_force(double K, double h, double R, double delta, int nonlinear)
{
    double a = sqrt(2 * R * delta - delta * delta), F = 0.0;
    const int n = 20000;
    for (int i = 0; i < n; i++) {
        double r = (i + 0.5) * a / n;
        double d = delta - (R - sqrt(R * R - r * r));
        double p = nonlinear ? -K * log(1 - d / h) : K * d / h;
        F += p * 2 * M_PI * r * (a / n);
    }
    return F;
}

/* Builds a flat PE layer (square of side L at z = 0, thickness h) with the
 * default articular density as the "insert" of a hand-made implant. */
static int flat_layer_implant(const kb_study *st, double L, double h, const sphere *sph,
                              kb_implant *imp, kb_error *err)
{
    memset(imp, 0, sizeof *imp);
    double dens = st->design.parametric.articular_density_per_mm2;
    int nx = (int)ceil(L * sqrt(dens / 2.0));
    double dx = L / nx;
    size_t nt = (size_t)2 * nx * nx;
    kb_contact_surface *cs = &imp->insert_surface;
    cs->n = nt;
    cs->centroid = kb_malloc(sizeof(double) * 3 * nt);
    cs->normal = kb_malloc(sizeof(double) * 3 * nt);
    cs->area = kb_malloc(sizeof(double) * nt);
    cs->thickness = kb_malloc(sizeof(double) * nt);
    cs->region = kb_malloc(sizeof(int) * nt);
    cs->mesh_triangle = kb_malloc(sizeof(int32_t) * nt);
    KB_CHECK(err, cs->centroid && cs->normal && cs->area && cs->thickness && cs->region && cs->mesh_triangle,
             KB_EFAIL, "out of memory");
    size_t k = 0;
    for (int i = 0; i < nx; i++)
        for (int j = 0; j < nx; j++)
            for (int t = 0; t < 2; t++, k++) {
                double x0 = -L / 2 + i * dx, y0 = -L / 2 + j * dx;
                /* centroids of the two triangles of the cell */
                cs->centroid[3 * k] = x0 + (t ? 2.0 : 1.0) * dx / 3.0;
                cs->centroid[3 * k + 1] = y0 + (t ? 1.0 : 2.0) * dx / 3.0;
                cs->centroid[3 * k + 2] = 0.0;
                cs->normal[3 * k] = cs->normal[3 * k + 1] = 0.0;
                cs->normal[3 * k + 2] = 1.0;
                cs->area[k] = 0.5 * dx * dx;
                cs->thickness[k] = h;
                cs->region[k] = cs->centroid[3 * k] < 0 ? KB_REGION_MEDIAL : KB_REGION_LATERAL;
                cs->mesh_triangle[k] = (int32_t)k;
            }
    double lo[3] = {-L / 2 - 1, -L / 2 - 1, -2}, hi[3] = {L / 2 + 1, L / 2 + 1, 8};
    KB_CALL(kb__distance_build(sphere_sdf, sph, lo, hi, 0.25, 3.0, 2, &imp->femur_distance, err));
    kb_landmarks *lm = &imp->landmarks;
    kb__v_set(lm->rotation_centre, sph->c[0], sph->c[1], sph->c[2]);
    /* vertical collaterals, far away, slack (no load in these checks) */
    kb__v_set(lm->mcl_femur, -40, 0, 30);
    kb__v_set(lm->mcl_tibia, -40, 0, -30);
    kb__v_set(lm->lcl_femur, 40, 0, 30);
    kb__v_set(lm->lcl_tibia, 40, 0, -30);
    return KB_OK;
}

static void flat_layer_free(kb_implant *imp)
{
    kb_contact_surface *cs = &imp->insert_surface;
    kb_free(cs->centroid);
    kb_free(cs->normal);
    kb_free(cs->area);
    kb_free(cs->thickness);
    kb_free(cs->region);
    kb_free(cs->mesh_triangle);
    kb__distance_destroy(&imp->femur_distance);
}

static int check_ef_sphere(const kb_study *study, kb_verify_report *rep, kb_error *err)
{
    const double R = 20.0, h = 8.0, delta = 0.2;
    sphere sph = {{0, 0, R}, R};
    kb_implant imp;
    int rc = flat_layer_implant(study, 24.0, h, &sph, &imp, err);
    if (rc) {
        flat_layer_free(&imp);
        return rc;
    }
    /* a zero-load, zero-flexion cycle of two samples */
    double t[2] = {0, 1}, pct[2] = {0, 100}, flex[2] = {0, 0}, F[6] = {0}, M[6] = {0};
    kb_load_cycle cyc = {0};
    cyc.n = 2;
    cyc.time_s = t;
    cyc.cycle_pct = pct;
    cyc.flexion_deg = flex;
    cyc.force_N = F;
    cyc.moment_Nm = M;
    for (int law = 0; law < 2 && rc == KB_OK; law++) {
        kb_study st = *study;
        st.materials.contact_law = law ? KB_CONTACT_NONLINEAR : KB_CONTACT_LINEAR;
        st.loads.ground_reaction_N = 0.0;
        kb_model *m = NULL;
        rc = kb_model_create(&st, &imp, 0, &m, err);
        if (rc == KB_OK)
            rc = kb_model_set_cycle(m, &cyc, err);
        double Rv[KB_NQ];
        if (rc == KB_OK) {
            kb_pose *p = kb_model_pose(m);
            memset(p->tibia, 0, sizeof p->tibia);
            p->tibia[2] = delta; /* the layer moves up into the sphere */
            rc = kb_model_residual(m, 0, Rv, NULL, err);
            if (rc == KB_OK)
                kb__model_eval(m, p, Rv, NULL, 1);
        }
        if (rc == KB_OK) {
            double E = st.materials.pe_youngs_modulus_MPa, nu = st.materials.pe_poisson_ratio;
            double K = (1 - nu) * E / ((1 + nu) * (1 - 2 * nu));
            double Fa = ef_sphere_force(K, h, R, delta, law);
            double pa = law ? -K * log(1 - delta / h) : K * delta / h;
            /* the sphere pushes the layer down: F_z on the tibia = -Fa */
            double Fm = -Rv[2];
            double pm = fmax(m->sum.p_max[0], m->sum.p_max[1]);
            double ferr = fabs(Fm - Fa) / Fa, perr = fabs(pm - pa) / pa;
            add_check(rep, law ? "EF sphere, nonlinear law: force" : "EF sphere, linear law: force",
                      1, ferr <= 0.01, "<= 1 %", "%.1f N vs analytic %.1f N (%.2f %%), R 20 mm, d 0.2 mm",
                      Fm, Fa, 100 * ferr);
            add_check(rep, law ? "EF sphere, nonlinear law: peak pressure" : "EF sphere, linear law: peak pressure",
                      1, perr <= 0.02, "<= 2 %", "%.2f MPa vs analytic %.2f MPa (%.2f %%)", pm, pa,
                      100 * perr);
        }
        kb_model_destroy(&m);
    }
    flat_layer_free(&imp);
    return rc;
}


/* ---- analytic Jacobian against central differences ---- */

static double jacobian_rel_error(kb_model *m, int step, kb_error *err, int *rc)
{
    int n = kb_model_unknowns(m);
    double R[KB_NQ], J[KB_NQ * KB_NQ], Rp[KB_NQ], Rm[KB_NQ];
    *rc = kb_model_residual(m, step, R, J, err);
    if (*rc)
        return NAN;
    kb_pose base = *kb_model_pose(m);
    double worst = 0.0;
    for (int c = 0; c < n; c++) {
        double h = c == KB_Q_QUADRICEPS ? 1e-2 : (c == KB_Q_FEMUR_VV || c == KB_Q_FEMUR_IE || c >= KB_Q_PATELLA_RX) ? 1e-7 : 1e-6;
        double dq[KB_NQ] = {0};
        dq[c] = h;
        *kb_model_pose(m) = base;
        kb_model_pose_add(m, kb_model_pose(m), dq, 1.0);
        kb_model_residual(m, step, Rp, NULL, err);
        *kb_model_pose(m) = base;
        kb_model_pose_add(m, kb_model_pose(m), dq, -1.0);
        kb_model_residual(m, step, Rm, NULL, err);
        double colmax = 0.0, diff = 0.0;
        for (int r = 0; r < n; r++) {
            double fd = (Rp[r] - Rm[r]) / (2 * h);
            colmax = fmax(colmax, fabs(fd));
            diff = fmax(diff, fabs(fd - J[r * n + c]));
        }
        worst = fmax(worst, colmax > 0 ? diff / colmax : diff);
    }
    *kb_model_pose(m) = base;
    return worst;
}

static int check_jacobian(const kb_study *study, const kb_implant *imp, kb_verify_report *rep,
                          kb_error *err)
{
    kb_load_cycle cyc = {0};
    KB_CALL(kb_load_cycle_synth(KB_CYCLE_KNEEBEND, (size_t)study->loads.steps + 1, &cyc, err));
    kb_model *m = NULL;
    int rc = kb_model_create(study, imp, 1, &m, err);
    if (rc == KB_OK)
        rc = kb_model_set_cycle(m, &cyc, err);
    const int at[3] = {1, study->loads.steps / 5, study->loads.steps / 2};
    double worst = 0.0;
    int next = 0;
    for (int i = 0; rc == KB_OK && next < 3; i++) {
        kb_step_stats st;
        rc = kb_model_solve_step(m, i, &st, err);
        if (rc || st.reason != KB_STEP_CONVERGED)
            break;
        if (i != at[next])
            continue;
        next++;
        kb_pose saved = *kb_model_pose(m);
        kb_pose *p = kb_model_pose(m);
        p->tibia[0] += 0.01;
        p->tibia[2] += 0.005;
        p->vv += 1e-4;
        p->ie -= 2e-4;
        p->patella_c[0] += 0.01;
        double e = jacobian_rel_error(m, i, err, &rc);
        worst = fmax(worst, e);
        *kb_model_pose(m) = saved;
    }
    if (rc == KB_OK)
        add_check(rep, "Jacobian vs central differences", 1, next == 3 && worst <= 1e-5, "<= 1e-5",
                  "max relative column error %.2e at steps %d, %d, %d of the knee bend", worst,
                  at[0], at[1], at[2]);
    kb_model_destroy(&m);
    kb_load_cycle_free(&cyc);
    return rc;
}

static int solve_kneebend(const kb_study *study, const kb_implant *imp, kb_cycle_summary *s,
                          double *moments, kb_error *err)
{
    kb_cycle_spec spec;
    memset(&spec, 0, sizeof spec);
    spec.kind = KB_CYCLE_KNEEBEND;
    kb_run_options opt = {.write_state = 0, .quiet_progress = 1, .moments_Nm = moments};
    int rc = kb_run_cycle(study, imp, &spec, &opt, s, err);
    return rc == KB_ENOCONV ? KB_OK : rc;
}

/* ---- mirror symmetry ---- */

typedef struct sym_result { double vv, ie, shift; int converged, steps; } sym_result;

/* The meshes are generated independently of the side, so their triangles are
 * not mirror images: the elastic foundation sees a mesh-level asymmetry of
 * ~1e-3 deg / 1e-3 mm. 0.01 deg is far below any clinical reading (tibial
 * rotation ranges over degrees) and far above that noise; a sign error in a
 * medio-lateral term gives tenths of a degree. The patellar shift gets
 * 0.05 mm: the dome sits in a groove only 1.97 mm larger in radius (the
 * dome-compatible trochlea), which centres it like a pendulum of that
 * radius, softly at the small forces near extension, and the mesh noise
 * shows as ~0.02 mm there (1.5e-3 mm in the former V-shaped groove); 0.05 mm
 * is still 5 times below the smallest shift of the paper's study (0.27 mm). */
static int check_symmetry(const kb_study *study, kb_verify_report *rep, kb_error *err)
{
    kb_study st = *study;
    st.soft_tissue.quadriceps_q_angle_deg = 1e-9; /* zero means default: use a negligible angle */
    st.soft_tissue.collateral_medial_share = 0.5;
    kb_implant *imp = NULL;
    KB_CALL(kb_implant_create(&st, &imp, err));
    /* mirror the lateral collateral onto the medial one */
    kb_landmarks *lm = &imp->landmarks;
    lm->lcl_femur[0] = -lm->mcl_femur[0]; lm->lcl_femur[1] = lm->mcl_femur[1]; lm->lcl_femur[2] = lm->mcl_femur[2];
    lm->lcl_tibia[0] = -lm->mcl_tibia[0]; lm->lcl_tibia[1] = lm->mcl_tibia[1]; lm->lcl_tibia[2] = lm->mcl_tibia[2];
    kb_load_cycle cyc = {0};
    int rc = kb_load_cycle_synth(KB_CYCLE_KNEEBEND, 121, &cyc, err);
    for (size_t i = 0; rc == KB_OK && i < cyc.n; i++)
        cyc.force_N[3 * i] = 0.0; /* symmetric load: no medio-lateral shear */
    kb_model *m = NULL;
    if (rc == KB_OK)
        rc = kb_model_create(&st, imp, 1, &m, err);
    if (rc == KB_OK)
        rc = kb_model_set_cycle(m, &cyc, err);
    sym_result r = {0};
    for (size_t i = 0; rc == KB_OK && i < cyc.n; i++) {
        kb_step_stats sts;
        rc = kb_model_solve_step(m, (int)i, &sts, err);
        r.steps++;
        if (rc || sts.reason != KB_STEP_CONVERGED)
            break;
        r.converged++;
        kb_step_state s;
        kb_model_step_state(m, (int)i, &sts, &s);
        r.vv = fmax(r.vv, fabs(s.varus_valgus_deg));
        r.ie = fmax(r.ie, fabs(s.femoral_rotation_deg));
        r.shift = fmax(r.shift, fabs(s.patella_shift_mm));
    }
    if (rc == KB_OK)
        add_check(rep, "mirror symmetry", 1,
                  r.converged == (int)cyc.n && r.vv < 1e-2 && r.ie < 1e-2 && r.shift < 5e-2,
                  "< 0.01 deg, shift < 0.05 mm", "max |VV| %.1e deg, |IE| %.1e deg, |shift| %.1e mm over %d steps",
                  r.vv, r.ie, r.shift, r.converged);
    kb_model_destroy(&m);
    kb_load_cycle_free(&cyc);
    kb_implant_destroy(&imp);
    return rc;
}

/* ---- mesh convergence and coupled vs lagged ---- */

static int check_runs_inner(const kb_study *study, const kb_implant *imp, int quick,
                            kb_verify_report *rep, kb_cycle_summary *basep, double *mb, double *mf,
                            size_t nrow, kb_error *err);

static int check_runs(const kb_study *study, const kb_implant *imp, int quick,
                      const kb_cycle_summary *given, kb_verify_report *rep, kb_error *err)
{
    kb_cycle_summary base;
    if (given) {
        add_check(rep, "knee bend converges at every step", 1, given->complete, "all steps",
                  "%d/%d steps, %.2f Newton iterations per step", given->converged, given->steps,
                  given->mean_iterations);
        add_check(rep, "equilibrium identity F_tf = FB", 1,
                  given->complete && given->max_equilibrium_error_N <= 0.5, "<= 0.5 N",
                  "max |F_tf - FB| %.3g N over the knee bend", given->max_equilibrium_error_N);
        return KB_OK;
    }
    size_t nrow = (size_t)study->loads.steps + 1;
    double *mb = kb_calloc(3 * nrow, sizeof(double)), *mf = kb_calloc(3 * nrow, sizeof(double));
    int rc = (mb && mf) ? KB_OK : kb_error_set(err, KB_EFAIL, __FILE__, __LINE__, "out of memory");
    if (rc == KB_OK)
        rc = check_runs_inner(study, imp, quick, rep, &base, mb, mf, nrow, err);
    kb_free(mb);
    kb_free(mf);
    return rc;
}

static int check_runs_inner(const kb_study *study, const kb_implant *imp, int quick,
                            kb_verify_report *rep, kb_cycle_summary *basep, double *mb, double *mf,
                            size_t nrow, kb_error *err)
{
    kb_cycle_summary base;
    KB_CALL(solve_kneebend(study, imp, &base, mb, err));
    *basep = base;
    add_check(rep, "knee bend converges at every step", 1, base.complete, "all steps",
              "%d/%d steps, %.2f Newton iterations per step", base.converged, base.steps,
              base.mean_iterations);
    add_check(rep, "equilibrium identity F_tf = FB", 1, base.complete && base.max_equilibrium_error_N <= 0.5,
              "<= 0.5 N", "max |F_tf - FB| %.3g N over the knee bend", base.max_equilibrium_error_N);

    kb_study lag = *study;
    lag.solver.load_split = KB_SPLIT_LAGGED;
    kb_cycle_summary ls;
    KB_CALL(solve_kneebend(&lag, imp, &ls, NULL, err));
    add_check(rep, "lagged load split (paper) vs coupled", 0, 1, "reported",
              "PF peak %.0f vs %.0f N (%+.1f N); max |F_tf - FB| %.1f N lagged", ls.metrics.value[KB_METRIC_PEAK_PF_N],
              base.metrics.value[KB_METRIC_PEAK_PF_N], ls.metrics.value[KB_METRIC_PEAK_PF_N] - base.metrics.value[KB_METRIC_PEAK_PF_N], ls.max_equilibrium_error_N);
    if (quick)
        return KB_OK;

    kb_study fine = *study;
    fine.design.parametric.articular_density_per_mm2 *= 4.0; /* halves the triangle size */
    kb_implant *imp2 = NULL;
    KB_CALL(kb_implant_create(&fine, &imp2, err));
    kb_cycle_summary fs;
    int rc = solve_kneebend(&fine, imp2, &fs, mf, err);
    kb_implant_destroy(&imp2);
    KB_CALL(rc);
    double dpf = fabs(fs.metrics.value[KB_METRIC_PEAK_PF_N] - base.metrics.value[KB_METRIC_PEAK_PF_N]) / base.metrics.value[KB_METRIC_PEAK_PF_N];
    /* moment curves: max difference relative to the curve's range, per axis */
    /* moment curves: RMS of the change relative to the curve's range per
     * axis (the nRMSE used for the moment comparison), and the largest
     * pointwise change for information */
    double dm = 0.0, dk[3] = {0, 0, 0}, dmax = 0.0;
    for (int k = 0; k < 3; k++) {
        double ss = 0.0;
        double lo = INFINITY, hi = -INFINITY, d = 0.0;
        for (size_t i = 0; i < nrow; i++) {
            lo = fmin(lo, mb[3 * i + k]);
            hi = fmax(hi, mb[3 * i + k]);
            d = fmax(d, fabs(mb[3 * i + k] - mf[3 * i + k]));
            ss += (mb[3 * i + k] - mf[3 * i + k]) * (mb[3 * i + k] - mf[3 * i + k]);
        }
        if (hi > lo) {
            dk[k] = sqrt(ss / (double)nrow) / (hi - lo);
            dmax = fmax(dmax, d / (hi - lo));
        }
        dm = fmax(dm, dk[k]);
    }
    add_check(rep, "mesh convergence (half triangle size)", 1, fs.complete && dpf < 0.02 && dm < 0.02,
              "< 2 %", "PF peak %.0f -> %.0f N (%.2f %%); moment curves RMS change Mx %.2f, My %.2f, Mz %.2f %% of range (largest pointwise %.2f %%)",
              base.metrics.value[KB_METRIC_PEAK_PF_N], fs.metrics.value[KB_METRIC_PEAK_PF_N], 100 * dpf, 100 * dk[0], 100 * dk[1], 100 * dk[2], 100 * dmax);
    return KB_OK;
}

/* verify.csv: every text column quoted, as it always was. */
int kb_verify_write_csv(const kb_verify_report *r, const char *path, kb_error *err)
{
    char *buf = NULL;
    size_t len = 0;
    FILE *f = open_memstream(&buf, &len);
    KB_CHECK(err, f, KB_EFAIL, "%s: out of memory", path);
    kb_csv_writer w;
    kb_csv_writer_init(&w, f);
    const char *head[] = {"check", "measured", "tolerance", "judged", "passed"};
    for (int k = 0; k < 5; k++)
        kb_csv_put_text(&w, head[k]);
    int rc = kb_csv_end_row(&w, path, err);
    for (int i = 0; i < r->n && rc == KB_OK; i++) {
        const kb_verify_check *c = &r->checks[i];
        kb_csv_put_quoted(&w, c->name);
        kb_csv_put_quoted(&w, c->measured);
        kb_csv_put_quoted(&w, c->tolerance);
        kb_csv_put_long(&w, c->judged ? 1 : 0);
        kb_csv_put_long(&w, c->judged && c->passed ? 1 : 0);
        rc = kb_csv_end_row(&w, path, err);
    }
    if (fclose(f) != 0 && rc == KB_OK)
        rc = kb_error_set(err, KB_EFAIL, __FILE__, __LINE__, "%s: out of memory", path);
    if (rc == KB_OK)
        rc = kb_write_file(path, buf, len, err);
    free(buf);
    return rc;
}

void kb_verify_print(const kb_verify_report *r, FILE *out)
{
    fprintf(out, "%-40s %-8s %-14s %s\n", "check", "result", "criterion", "measured");
    for (int i = 0; i < r->n; i++) {
        const kb_verify_check *c = &r->checks[i];
        fprintf(out, "%-40s %-8s %-14s %s\n", c->name, c->judged ? (c->passed ? "PASS" : "FAIL") : "report",
                c->tolerance, c->measured);
    }
    fprintf(out, "%s\n", r->all_passed ? "all checks passed" : "SOME CHECKS FAILED");
}

/* ---- deformable insert: Hertz contact of a rigid sphere on an elastic block ---- */

/* Hertz's solution for a rigid sphere of radius R on an elastic half-space
 * under load F: contact radius a = (3 F R / 4 E*)^(1/3), approach a^2 / R,
 * peak pressure 3 F / (2 pi a^2), E* = E / (1 - nu^2). */
static void hertz_reference(const kb_fe_hertz *h, double *a, double *approach, double *p0)
{
    double Es = h->youngs_modulus_MPa / (1 - h->poisson_ratio * h->poisson_ratio);
    *a = cbrt(3.0 * h->force_N * h->radius_mm / (4.0 * Es));
    *approach = *a * *a / h->radius_mm;
    *p0 = 3.0 * h->force_N / (2.0 * M_PI * *a * *a);
}

static int check_fe_hertz(kb_verify_report *rep, kb_error *err)
{
    double de[2], pe[2], ae[2], hmm[2];
    long n[2];
    const double level[2] = {1.5, 3.0}, load = 500.0;
    for (int k = 0; k < 2; k++) {
        kb_fe_hertz h;
        KB_CALL(kb_fe_hertz_run(load, level[k], &h, err));
        double a, d, p0;
        hertz_reference(&h, &a, &d, &p0);
        de[k] = h.approach_mm / d - 1.0;
        pe[k] = h.peak_pressure_MPa / p0 - 1.0;
        ae[k] = h.contact_area_mm2 / (M_PI * a * a) - 1.0;
        n[k] = h.unknowns;
        hmm[k] = h.element_mm;
    }
    int conv_d = fabs(de[1]) < fabs(de[0]), conv_p = fabs(pe[1]) < fabs(pe[0]);
    add_check(rep, "FE insert, Hertz sphere: approach", 1, fabs(de[1]) <= 0.05 && conv_d,
              "<= 5 %, falls", "%+.2f %% (%ld unknowns) -> %+.2f %% (%ld unknowns), R 20 mm on E 600 MPa, "
              "nu 0.45, %.0f N", 100 * de[0], n[0], 100 * de[1], n[1], load);
    add_check(rep, "FE insert, Hertz sphere: peak pressure", 1, fabs(pe[1]) <= 0.05 && conv_p,
              "<= 5 %, falls", "%+.2f %% -> %+.2f %% with refinement", 100 * pe[0], 100 * pe[1]);
    add_check(rep, "FE insert, Hertz sphere: contact area", 1, fabs(ae[0]) <= 0.05 && fabs(ae[1]) <= 0.05,
              "<= 5 % both", "%+.2f %% (%.2f mm elements) -> %+.2f %% (%.2f mm) against pi a^2",
              100 * ae[0], hmm[0], 100 * ae[1], hmm[1]);
    return KB_OK;
}

int kb_verify_run(const kb_study *study, const kb_verify_options *opt, kb_verify_report *rep,
                  kb_error *err)
{
    memset(rep, 0, sizeof *rep);
    KB_CALL(check_ef_sphere(study, rep, err));
    kb_implant *own = NULL;
    const kb_implant *imp = opt ? opt->implant : NULL;
    if (!imp) {
        KB_CALL(kb_implant_create(study, &own, err));
        imp = own;
    }
    int rc = check_jacobian(study, imp, rep, err);
    if (rc == KB_OK)
        rc = check_runs(study, imp, opt && opt->quick, opt ? opt->kneebend : NULL, rep, err);
    kb_implant_destroy(&own);
    KB_CALL(rc);
    KB_CALL(check_symmetry(study, rep, err));
    if (!(opt && opt->quick))
        KB_CALL(check_fe_hertz(rep, err));
    rep->all_passed = 1;
    for (int i = 0; i < rep->n; i++)
        if (rep->checks[i].judged && !rep->checks[i].passed)
            rep->all_passed = 0;
    return KB_OK;
}
