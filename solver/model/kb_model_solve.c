/* kb_model_solve.c - model lifecycle and the per-step nonlinear solution:
 * Newton with the analytic Jacobian and a backtracking line search, then
 * step bisection, then pseudo-transient continuation. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "kb_log.h"
#include "kb_model_internal.h"
#include "kb_util.h"
#include "kb_vec.h"

#define MOMENT_SCALE_MM 50.0

int kb_model_create(const kb_study *study, const kb_implant *implant, int with_patella,
                    kb_model **out, kb_error *err)
{
    *out = NULL;
    KB_CHECK(err, implant && implant->femur_distance, KB_EFAIL, "internal: implant has no distance field");
    KB_CHECK(err, !with_patella || implant->patella_surface.n > 0, KB_EINPUT,
             "the patella model needs a patellar button mesh");
    kb_model *m = kb_calloc(1, sizeof *m);
    KB_CHECK(err, m, KB_EFAIL, "out of memory");
    m->study = study;
    m->implant = implant;
    m->with_patella = with_patella;
    m->n = with_patella ? KB_NQ : 5;
    const kb_materials *mat = &study->materials;
    double E = mat->pe_youngs_modulus_MPa, nu = mat->pe_poisson_ratio;
    m->ef_modulus = (1.0 - nu) * E / ((1.0 + nu) * (1.0 - 2.0 * nu));
    m->contact_law = mat->contact_law;
    m->friction = mat->friction;
    m->shear_modulus = E / (2.0 * (1.0 + nu));
    m->slip_eps = study->solver.friction_slip_mm;
    m->k_collateral = study->soft_tissue.collateral_stiffness_N_per_mm;
    m->k_pt_half = 0.5 * study->soft_tissue.patellar_tendon_stiffness_N_per_mm;
    m->ground_N = study->loads.ground_reaction_N;
    m->preload_N = study->soft_tissue.quadriceps_preload_N;
    m->tol = study->solver.force_tolerance_N;
    m->max_iter = study->solver.max_iterations;
    m->max_bisect = study->solver.max_bisections;
    m->lagged = study->solver.load_split == KB_SPLIT_LAGGED && with_patella;
    size_t ni = implant->insert_surface.n, np = implant->patella_surface.n;
    m->p_insert = kb_calloc(ni ? ni : 1, sizeof(float));
    m->p_patella = kb_calloc(np ? np : 1, sizeof(float));
    m->lazy_insert = kb_malloc(KB__LAZY_STRIDE * sizeof(double) * (ni ? ni : 1));
    m->lazy_patella = kb_malloc(KB__LAZY_STRIDE * sizeof(double) * (np ? np : 1));
    if (!m->p_insert || !m->p_patella || !m->lazy_insert || !m->lazy_patella) {
        kb_model_destroy(&m);
        KB_FAIL(err, KB_EFAIL, "out of memory");
    }
    /* --- deformable mode (kb_model_fe.c): the FE insert replaces the EF
     * insert contact, so the insert gets no contact clusters and the EF loop
     * of add_contacts skips it --- */
    m->debug_exact = getenv("KB_DEBUG_EXACT_CONTACT") != NULL;
    int rc = KB_OK;
    if (study->solver.mode == KB_MODE_DEFORMABLE)
        rc = kb__model_fe_create(m, err);
    if (rc == KB_OK)
        rc = kb__clusters_build(&m->cl_insert, implant->insert_surface.centroid, m->fe ? 0 : ni, err);
    if (rc == KB_OK)
        rc = kb__clusters_build(&m->cl_patella, implant->patella_surface.centroid, np, err);
    if (rc != KB_OK) {
        kb_model_destroy(&m);
        return rc;
    }
    *out = m;
    return KB_OK;
}

void kb_model_get_counters(const kb_model *m, kb_model_counters *c) { *c = m->counters; }

void kb_model_destroy(kb_model **pm)
{
    if (!pm || !*pm)
        return;
    kb_model *m = *pm;
    kb__model_fe_destroy(m); /* deformable mode */
    kb_free(m->lazy_insert);
    kb_free(m->lazy_patella);
    kb__clusters_free(&m->cl_insert);
    kb__clusters_free(&m->cl_patella);
    kb_free(m->p_insert);
    kb_free(m->p_patella);
    kb_free(m);
    *pm = NULL;
}

int kb_model_unknowns(const kb_model *m) { return m->n; }
kb_pose *kb_model_pose(kb_model *m) { return &m->pose; }

static void neutral_pose(const kb_model *m, kb_pose *p)
{
    memset(p, 0, sizeof *p);
    kb__v_copy(p->patella_c, m->implant->landmarks.patella_origin);
    kb__m_identity(p->patella_Q);
    p->quadriceps_N = m->with_patella ? m->preload_N : 0.0;
}

static double deg2rad(double d) { return d * M_PI / 180.0; }

/* Prescribed flexion (rad) and F^B at step i. */
static void prescribe(kb_model *m, int i)
{
    m->flex = deg2rad(m->cycle->flexion_deg[i]);
    kb_load_cycle_tibial_load(m->cycle, (size_t)i, m->FB);
}

int kb_model_set_cycle(kb_model *m, const kb_load_cycle *cycle, kb_error *err)
{
    KB_CHECK(err, cycle && cycle->n >= 2, KB_EINPUT, "load cycle has fewer than 2 samples");
    m->cycle = cycle;
    /* F^G follows the weight the cycle is solved at: loads.ground_reaction_N
     * is that of the standardized 100 kg (981 N) subject (docs/loads.md). */
    if (cycle->body_weight_N > 0)
        m->ground_N = m->study->loads.ground_reaction_N * cycle->body_weight_N / 981.0;
    const kb_landmarks *lm = &m->implant->landmarks;
    /* Collateral slack lengths at full extension (neutral pose), carrying
     * F_z^B - F^G of the sample closest to full extension, 55/45. */
    size_t iext = 0;
    for (size_t i = 1; i < cycle->n; i++)
        if (fabs(cycle->flexion_deg[i]) < fabs(cycle->flexion_deg[iext]))
            iext = i;
    double FB[3];
    kb_load_cycle_tibial_load(cycle, iext, FB);
    double Fz = FB[2] - m->ground_N;
    if (Fz < 0.0)
        Fz = 0.0;
    double share = m->study->soft_tissue.collateral_medial_share;
    const double *fem[2] = {lm->mcl_femur, lm->lcl_femur};
    const double *tib[2] = {lm->mcl_tibia, lm->lcl_tibia};
    double L0[2];
    for (int s = 0; s < 2; s++) {
        double e[3];
        kb__v_sub(e, fem[s], tib[s]);
        double L = kb__v_norm(e), nz = e[2] / L;
        KB_CHECK(err, nz > 0.2, KB_EINPUT,
                 "collateral ligament %s is nearly horizontal (n_z = %.2f): check the landmarks",
                 s ? "LCL" : "MCL", nz);
        double T = (s == 0 ? share : 1.0 - share) * Fz / nz;
        L0[s] = L - T / m->k_collateral;
    }
    m->L0_mcl = L0[0];
    m->L0_lcl = L0[1];
    /* Patellar tendon slack at the neutral pose (includes d_PD). */
    const double *pp[2] = {lm->pt_patella_medial, lm->pt_patella_lateral};
    const double *tt[2] = {lm->tubercle_medial, lm->tubercle_lateral};
    for (int s = 0; s < 2; s++) {
        double a[3], e[3];
        kb__v_add(a, pp[s], lm->patella_origin);
        kb__v_sub(e, a, tt[s]);
        m->L0_pt[s] = kb__v_norm(e);
    }
    neutral_pose(m, &m->pose);
    m->pose.tibia[2] = 0.02;
    m->pose.patella_c[1] -= 0.02;
    m->have_prev = 0;
    m->have_prev2 = 0;
    m->have_prev3 = 0;
    m->predict_best_left = 0;
    m->have_patella_ref = 0;
    m->cand_valid = 0;
    m->chord_valid = 0;
    m->predicted_R_valid = 0;
    m->clamped = 0;
    if (m->fe) /* deformable mode: a fresh FE insert for the cycle */
        KB_CALL(kb__model_fe_begin_cycle(m, err));
    return KB_OK;
}

void kb_model_pose_add(const kb_model *m, kb_pose *p, const double *dq, double s)
{
    for (int i = 0; i < 3; i++)
        p->tibia[i] += s * dq[KB_Q_TIBIA_X + i];
    p->vv += s * dq[KB_Q_FEMUR_VV];
    p->ie += s * dq[KB_Q_FEMUR_IE];
    if (m->n < KB_NQ)
        return;
    for (int i = 0; i < 3; i++)
        p->patella_c[i] += s * dq[KB_Q_PATELLA_X + i];
    double w[3] = {s * dq[KB_Q_PATELLA_RX], s * dq[KB_Q_PATELLA_RY], s * dq[KB_Q_PATELLA_RZ]}, E[9];
    kb__rot_exp(E, w);
    kb__m_mul(p->patella_Q, E, p->patella_Q);
    p->quadriceps_N += s * dq[KB_Q_QUADRICEPS];
}

/* Weight of residual row i in the norm: moments (N mm) count per
 * MOMENT_SCALE_MM of lever, forces as they are. */
static double residual_scale(int i)
{
    int moment = i == KB_Q_FEMUR_VV || i == KB_Q_FEMUR_IE || i == KB_Q_PATELLA_RX ||
                 i == KB_Q_PATELLA_RY || i == KB_Q_PATELLA_RZ;
    return moment ? 1.0 / MOMENT_SCALE_MM : 1.0;
}

double kb_model_residual_norm(const kb_model *m, const double *R)
{
    double s = 0.0;
    for (int i = 0; i < m->n; i++) {
        double v = R[i] * residual_scale(i);
        s += v * v;
    }
    return sqrt(s);
}

int kb_model_residual(kb_model *m, int i, double *R, double *J, kb_error *err)
{
    KB_CHECK(err, m->cycle && i >= 0 && (size_t)i < m->cycle->n, KB_EINPUT, "step %d out of range", i);
    prescribe(m, i);
    if (!m->cand_valid)
        kb__model_build_candidates(m, &m->pose);
    KB_CHECK(err, kb__model_eval(m, &m->pose, R, J, 0) == 0, KB_EFAIL, "residual is not finite");
    return KB_OK;
}

/* Solves A x = b (n x n, row-major, destroyed) by Gaussian elimination
 * with row equilibration and partial pivoting. Returns -1 if singular. */
static int dense_solve(int n, double *A, double *b)
{
    for (int i = 0; i < n; i++) {
        double mx = 0.0;
        for (int j = 0; j < n; j++)
            mx = fmax(mx, fabs(A[i * n + j]));
        if (mx == 0.0)
            return -1;
        for (int j = 0; j < n; j++)
            A[i * n + j] /= mx;
        b[i] /= mx;
    }
    for (int c = 0; c < n; c++) {
        int piv = c;
        for (int r = c + 1; r < n; r++)
            if (fabs(A[r * n + c]) > fabs(A[piv * n + c]))
                piv = r;
        if (fabs(A[piv * n + c]) < 1e-13)
            return -1;
        if (piv != c) {
            for (int j = 0; j < n; j++) {
                double t = A[c * n + j];
                A[c * n + j] = A[piv * n + j];
                A[piv * n + j] = t;
            }
            double t = b[c];
            b[c] = b[piv];
            b[piv] = t;
        }
        for (int r = c + 1; r < n; r++) {
            double f = A[r * n + c] / A[c * n + c];
            if (f == 0.0)
                continue;
            for (int j = c; j < n; j++)
                A[r * n + j] -= f * A[c * n + j];
            b[r] -= f * b[c];
        }
    }
    for (int r = n - 1; r >= 0; r--) {
        double s = b[r];
        for (int j = r + 1; j < n; j++)
            s -= A[r * n + j] * b[j];
        b[r] = s / A[r * n + r];
    }
    return 0;
}

/* Factor (<= 1) that brings a Newton step into the trust box (mm, rad, N). */
static double step_scale(const kb_model *m, const double *dq)
{
    double s = 1.0;
    for (int i = 0; i < m->n; i++) {
        double lim;
        if (i <= KB_Q_TIBIA_Z || (i >= KB_Q_PATELLA_X && i <= KB_Q_PATELLA_Z))
            lim = 1.0;
        else if (i == KB_Q_QUADRICEPS)
            lim = fmax(500.0, 0.5 * fabs(m->pose.quadriceps_N));
        else
            lim = 0.05;
        if (fabs(dq[i]) * s > lim)
            s = lim / fabs(dq[i]);
    }
    return s;
}

/* The weighted normal equations of the least-squares step: JtJ = J^T W^2 J
 * and g = -J^T W^2 R (n x n and n, W the residual scaling of
 * kb_model_residual_norm). */
static void normal_equations(const kb_model *m, const double *J, const double *R, double *JtJ, double *g)
{
    const int n = m->n;
    double w[KB_NQ];
    for (int i = 0; i < n; i++)
        w[i] = residual_scale(i) * residual_scale(i);
    for (int a = 0; a < n; a++) {
        g[a] = 0.0;
        for (int r = 0; r < n; r++)
            g[a] -= J[r * n + a] * w[r] * R[r];
        for (int b = 0; b < n; b++) {
            double acc = 0.0;
            for (int r = 0; r < n; r++)
                acc += J[r * n + a] * w[r] * J[r * n + b];
            JtJ[a * n + b] = acc;
        }
    }
}

/* Levenberg-Marquardt step for a nearly singular Jacobian (a Newton step
 * that the trust box would shrink a hundredfold, e.g. a patella free to
 * spin in a symmetric groove): minimises |W (R + J dq)|^2 + lambda
 * |D dq|^2 with W the residual scaling of kb_model_residual_norm and D^2
 * the diagonal of J^T W^2 J, increasing lambda until the step fits the box.
 * Returns 0, or -1 if no damped system could be solved. */
static int lm_step(const kb_model *m, const double *J, const double *R, double *dq)
{
    const int n = m->n;
    double A[KB_NQ * KB_NQ], g[KB_NQ], JtJ[KB_NQ * KB_NQ];
    normal_equations(m, J, R, JtJ, g);
    for (double lambda = 1e-6; lambda <= 1e6; lambda *= 10.0) {
        memcpy(A, JtJ, sizeof(double) * (size_t)n * (size_t)n);
        for (int a = 0; a < n; a++) {
            A[a * n + a] += lambda * (JtJ[a * n + a] + 1e-12);
            dq[a] = g[a];
        }
        if (dense_solve(n, A, dq) == 0 && step_scale(m, dq) > 0.1)
            return 0;
    }
    return -1;
}

/* Levenberg-Marquardt step for one damping lambda: minimises
 * |W (R + J dq)|^2 + lambda |D dq|^2 (W and D as in lm_step). Returns 0,
 * or -1 if the damped system is singular. */
static int damped_step(const kb_model *m, const double *J, const double *R, double lambda, double *dq)
{
    const int n = m->n;
    double A[KB_NQ * KB_NQ];
    normal_equations(m, J, R, A, dq);
    for (int a = 0; a < n; a++)
        A[a * n + a] *= 1.0 + lambda;
    return dense_solve(n, A, dq);
}

/* Limits a Newton step to a trust box (mm, rad, N). */
static void limit_step(const kb_model *m, double *dq)
{
    double s = step_scale(m, dq);
    for (int i = 0; i < m->n; i++)
        dq[i] *= s;
}

/* Newton from m->pose at the prescribed flexion/load already set.
 * ptc > 0 adds pseudo-transient damping. Returns a kb_step_reason. */
/* Chord (modified Newton) iterations from m->pose with the Jacobian saved at
 * an earlier converged step (m->chord_J): residual-only evaluations, which
 * skip the distance Hessians and the whole Jacobian assembly, at about half
 * the cost of a full one. Steps are 0.2-0.4 deg apart, so that Jacobian is
 * close to the current one and each chord step contracts the residual
 * almost as a Newton step does. A step is accepted only if it at least
 * halves |R|; otherwise the chord gives up (keeping the better pose) and the
 * caller continues with full Newton, which also refreshes the saved
 * Jacobian. Returns KB_STEP_CONVERGED, or -1 to fall back. */
#define KB__CHORD_MAX_ITERATIONS 4
static int chord(kb_model *m, int *iters, double *res)
{
    const int n = m->n;
    double R[KB_NQ], Rt[KB_NQ], A[KB_NQ * KB_NQ], dq[KB_NQ];
    if (m->predicted_R_valid && m->predicted_R_clamped == m->clamped &&
        m->predicted_R_flex == m->flex && memcmp(m->predicted_R_FB, m->FB, sizeof m->FB) == 0 &&
        memcmp(&m->predicted_R_pose, &m->pose, sizeof m->pose) == 0) {
        /* predict_best evaluated this pose already (the same residual:
         * outputs are collected at the converged pose anyway) */
        memcpy(R, m->predicted_R, sizeof(double) * (size_t)n);
    } else if (kb__model_eval(m, &m->pose, R, NULL, 1) != 0) {
        m->predicted_R_valid = 0;
        return -1;
    }
    m->predicted_R_valid = 0;
    double nr = kb_model_residual_norm(m, R);
    for (int k = 0;; k++) {
        *res = nr;
        if (nr < m->tol)
            return KB_STEP_CONVERGED;
        if (k == KB__CHORD_MAX_ITERATIONS)
            return -1;
        memcpy(A, m->chord_J, sizeof(double) * (size_t)n * (size_t)n);
        for (int i = 0; i < n; i++)
            dq[i] = -R[i];
        if (dense_solve(n, A, dq) != 0)
            return -1;
        limit_step(m, dq);
        kb_pose trial = m->pose;
        kb_model_pose_add(m, &trial, dq, 1.0);
        (*iters)++;
        if (kb__model_eval(m, &trial, Rt, NULL, 1) != 0)
            return -1;
        double nt = kb_model_residual_norm(m, Rt);
        if (getenv("KB_DEBUG_CHORD"))
            fprintf(stderr, "  chord %d |R| %.3e -> %.3e\n", k, nr, nt);
        if (!(nt <= 0.5 * nr)) {
            if (nt < nr)
                m->pose = trial;
            return -1;
        }
        m->pose = trial;
        memcpy(R, Rt, sizeof(double) * (size_t)n);
        nr = nt;
    }
}

#define KB__STALL_ITERATIONS 5
/* continuation from the predictor before bisection when plain Newton stalled below this many tolerances */
#define KB__CONTINUATION_FIRST_BELOW 100.0
/* a step that took this many Newton iterations (or was bisected) is hard: the
 * next KB__PREDICT_BEST_STEPS steps choose the best of three predictors */
#define KB__HARD_STEP_ITERATIONS 8
#define KB__PREDICT_BEST_STEPS 2
static int newton(kb_model *m, int *iters, double *res, int ptc)
{
    const int n = m->n;
    /* rigid mode, a saved Jacobian of the same clamp state: chord first */
    if (!ptc && !m->fe && m->chord_valid && m->chord_clamped == m->clamped && !getenv("KB_NO_CHORD") &&
        chord(m, iters, res) == KB_STEP_CONVERGED)
        return KB_STEP_CONVERGED;
    double R[KB_NQ], J[KB_NQ * KB_NQ], dq[KB_NQ], Rt[KB_NQ], Jt[KB_NQ * KB_NQ];
    double tau_inv = 1.0;
    int max_it = ptc ? 4 * m->max_iter : m->max_iter;
    int have = 0; /* R and J hold the evaluation at m->pose (from the line search) */
    double stall_ref = INFINITY;
    int stall_it = 0;
    for (int it = 0; it <= max_it; it++) {
        if (!have) {
            if (kb__model_eval(m, &m->pose, R, J, 1) != 0)
                return KB_STEP_DIVERGED;
        }
        have = 0;
        double nr = kb_model_residual_norm(m, R);
        *res = nr;
        if (getenv("KB_DEBUG_NEWTON"))
            fprintf(stderr, "  it %d ptc %d |R| %.3e R=[%.2e %.2e %.2e | %.2e %.2e | %.2e %.2e %.2e | %.2e %.2e %.2e | %.2e] evals %ld\n", it, ptc, nr,
                    R[0], R[1], R[2], R[3], R[4], n > 5 ? R[5] : 0, n > 5 ? R[6] : 0, n > 5 ? R[7] : 0,
                    n > 5 ? R[8] : 0, n > 5 ? R[9] : 0, n > 5 ? R[10] : 0, n > 5 ? R[11] : 0, m->counters.contact_evaluations);
        if (nr < m->tol) {
            if (!ptc) { /* J is this pose's own: keep it for the chord iterations */
                memcpy(m->chord_J, J, sizeof(double) * (size_t)n * (size_t)n);
                m->chord_valid = 1;
                m->chord_clamped = m->clamped;
            }
            return KB_STEP_CONVERGED;
        }
        if (it == max_it)
            break;
        /* Stagnation: plain Newton that has not reduced |R| by a quarter in
         * KB__STALL_ITERATIONS iterations sits in a local minimum of |R|
         * (an ill-conditioned mode of an imported design's contact); the
         * caller's step bisection gets there from the last converged step
         * instead of wasting the remaining iterations here. */
        if (!ptc && m->stall_exit && !m->fe) {
            if (it == 0 || nr < 0.75 * stall_ref) {
                stall_ref = nr;
                stall_it = it;
            } else if (it - stall_it >= KB__STALL_ITERATIONS) {
                return KB_STEP_MAX_ITERATIONS;
            }
        }
        (*iters)++;
        double J0[KB_NQ * KB_NQ];
        memcpy(J0, J, sizeof(double) * (size_t)n * (size_t)n);
        for (int i = 0; i < n; i++)
            dq[i] = -R[i];
        if (ptc) {
            /* (J - D/tau) dq = -R with D = |diag J|: damped towards small steps. */
            for (int i = 0; i < n; i++)
                J[i * n + i] -= tau_inv * (fabs(J[i * n + i]) + 1e-6);
        }
        memcpy(Jt, J, sizeof(double) * (size_t)n * (size_t)n);
        if (dense_solve(n, J, dq) != 0 || step_scale(m, dq) < 0.01) {
            if (lm_step(m, Jt, R, dq) != 0)
                return KB_STEP_SINGULAR;
        }
        limit_step(m, dq);
        /* Backtracking line search on |R|; each trial is evaluated with its
         * Jacobian so that an accepted trial starts the next iteration. */
        double alpha = 1.0, nt = INFINITY;
        kb_pose trial;
        for (int ls = 0; ls < 14; ls++) {
            trial = m->pose;
            kb_model_pose_add(m, &trial, dq, alpha);
            if (kb__model_eval(m, &trial, Rt, Jt, 1) == 0) {
                nt = kb_model_residual_norm(m, Rt);
                if (nt <= (1.0 - 1e-4 * alpha) * nr || (ptc && nt < 10.0 * nr))
                    break;
            }
            alpha *= 0.5;
        }
        if (!ptc && alpha < 0.125 && m->stall_exit && !m->fe) {
            /* the Newton direction is poor (a nearly singular mode): damped
             * steps, from little damping to much, the first that does better;
             * only where bisection follows (in the ramp to a flexed first
             * step they led the parametric chair rise's fourth stand up
             * astray) */
            for (double lambda = 1e-3; lambda <= 1e3; lambda *= 4.0) {
                double dl[KB_NQ], Rl[KB_NQ], Jl[KB_NQ * KB_NQ];
                if (damped_step(m, J0, R, lambda, dl) != 0)
                    continue;
                limit_step(m, dl);
                kb_pose tl = m->pose;
                kb_model_pose_add(m, &tl, dl, 1.0);
                if (kb__model_eval(m, &tl, Rl, Jl, 1) != 0)
                    continue;
                double nl = kb_model_residual_norm(m, Rl);
                if (getenv("KB_DEBUG_NEWTON"))
                    fprintf(stderr, "    lm lambda %.1e |R| %.3e (line search %.3e alpha %.2e)\n", lambda, nl, nt, alpha);
                if (nl < nt && nl < 0.9 * nr) {
                    trial = tl;
                    nt = nl;
                    memcpy(Rt, Rl, sizeof Rl);
                    memcpy(Jt, Jl, sizeof Jl);
                    break;
                }
            }
        }
        if (!isfinite(nt))
            return KB_STEP_DIVERGED;
        if (nt > nr && !ptc)
            return KB_STEP_DIVERGED;
        m->pose = trial;
        memcpy(R, Rt, sizeof(double) * (size_t)n);
        memcpy(J, Jt, sizeof(double) * (size_t)n * (size_t)n);
        have = 1;
        if (ptc)
            tau_inv = fmax(tau_inv * fmin(nt / nr, 1.0) * 0.5, 0.0);
        if (nr > 1e12)
            return KB_STEP_DIVERGED;
    }
    return KB_STEP_MAX_ITERATIONS;
}

/* Pseudo-time relaxation (rigid mode), the last resort of a step whose
 * equilibrium branch ended (a fold: the AP/IE mode held only by friction
 * slipped): implicit Euler steps of the damped flow D dq/dtau = -R(q) at
 * the step's fixed prescribed values, each pseudo-step solved to
 * convergence by Newton on R(q) - D (q - q_k) / dtau = 0, D = |diag J| at
 * the start (subtracted as in the continuation of newton: R sums forces, so
 * its Jacobian is the negative stiffness; J - D / dtau is well conditioned
 * where J is nearly singular).
 * A pseudo-step that Newton cannot solve is retried shorter; one that
 * converges lets the next be twice as long. Ends when |R| itself is below
 * the tolerance (a true equilibrium: the damping force vanishes with the
 * flow), or after KB__RELAX_ITERATIONS Newton iterations. Returns
 * KB_STEP_CONVERGED with m->pose the equilibrium, else a failure reason
 * with m->pose unchanged. */
#define KB__RELAX_ITERATIONS 1500
#define KB__RELAX_NEWTON 12
static int relax(kb_model *m, int *iters, double *res)
{
    const int n = m->n;
    double R[KB_NQ], J[KB_NQ * KB_NQ], D[KB_NQ], A[KB_NQ * KB_NQ], dq[KB_NQ];
    kb_pose q0 = m->pose;
    if (kb__model_eval(m, &m->pose, R, J, 1) != 0)
        return KB_STEP_DIVERGED;
    for (int i = 0; i < n; i++)
        D[i] = fabs(J[i * n + i]) + 1e-6;
    double inv_dt = 1.0;
    int used = 0, debug = getenv("KB_DEBUG_RELAX") != NULL;
    double nr = kb_model_residual_norm(m, R);
    while (used < KB__RELAX_ITERATIONS) {
        *res = nr;
        if (nr < m->tol)
            return KB_STEP_CONVERGED;
        if (inv_dt > 1e8)
            break;
        /* one pseudo-step from q_k = m->pose */
        kb_pose qk = m->pose, trial = m->pose;
        double delta[KB_NQ] = {0}, Rt[KB_NQ], Jt[KB_NQ * KB_NQ], Rs[KB_NQ];
        memcpy(Rt, R, sizeof R);
        memcpy(Jt, J, sizeof J);
        int ok = 0;
        for (int it = 0; it < KB__RELAX_NEWTON && used < KB__RELAX_ITERATIONS; it++) {
            for (int i = 0; i < n; i++)
                Rs[i] = Rt[i] - D[i] * inv_dt * delta[i];
            double ns = kb_model_residual_norm(m, Rs);
            if (ns < 0.25 * m->tol) {
                ok = 1;
                break;
            }
            memcpy(A, Jt, sizeof(double) * (size_t)n * (size_t)n);
            for (int i = 0; i < n; i++) {
                A[i * n + i] -= D[i] * inv_dt;
                dq[i] = -Rs[i];
            }
            if (dense_solve(n, A, dq) != 0)
                break;
            limit_step(m, dq);
            /* backtracking on the damped residual */
            double alpha = 1.0, nt = INFINITY;
            kb_pose t2;
            double R2[KB_NQ], J2[KB_NQ * KB_NQ];
            for (int ls = 0; ls < 8; ls++) {
                t2 = trial;
                kb_model_pose_add(m, &t2, dq, alpha);
                if (kb__model_eval(m, &t2, R2, J2, 1) == 0) {
                    double s2[KB_NQ];
                    for (int i = 0; i < n; i++)
                        s2[i] = R2[i] - D[i] * inv_dt * (delta[i] + alpha * dq[i]);
                    nt = kb_model_residual_norm(m, s2);
                    if (nt <= (1.0 - 1e-4 * alpha) * ns)
                        break;
                }
                nt = INFINITY;
                alpha *= 0.5;
            }
            used++;
            (*iters)++;
            if (!isfinite(nt))
                break;
            trial = t2;
            for (int i = 0; i < n; i++)
                delta[i] += alpha * dq[i];
            memcpy(Rt, R2, sizeof R2);
            memcpy(Jt, J2, sizeof J2);
        }
        if (debug)
            fprintf(stderr, "  relax 1/dt %.2e -> %s |R| %.3e (from %.3e) iters %d\n", inv_dt,
                    ok ? "ok" : "fail", ok ? kb_model_residual_norm(m, Rt) : nr, nr, used);
        if (!ok) {
            m->pose = qk;
            inv_dt *= 4.0;
            continue;
        }
        m->pose = trial;
        memcpy(R, Rt, sizeof R);
        memcpy(J, Jt, sizeof J);
        nr = kb_model_residual_norm(m, R);
        inv_dt = fmax(inv_dt * 0.5, 1e-8);
    }
    m->pose = q0;
    return KB_STEP_MAX_ITERATIONS;
}

/* Carries the patella along with the femur when the flexion changes. */
static void transport_patella(const kb_model *m, kb_pose *p, double flex_from, double flex_to)
{
    if (m->n < KB_NQ)
        return;
    double R0[9], R1[9], D[9];
    kb__femur_rotation(R0, flex_from, p->vv, p->ie);
    kb__femur_rotation(R1, flex_to, p->vv, p->ie);
    double R0t[9];
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++)
            R0t[3 * i + j] = R0[3 * j + i];
    kb__m_mul(D, R1, R0t);
    const double *C = m->implant->landmarks.rotation_centre;
    double r[3], o[3];
    kb__v_sub(r, p->patella_c, C);
    kb__m_mul_v(o, D, r);
    kb__v_add(p->patella_c, o, C);
    kb__m_mul(p->patella_Q, D, p->patella_Q);
}

/* Lagged load split (the paper's scheme): F^C and the tendon direction of
 * the previous converged step. */
static void update_lagged(kb_model *m)
{
    kb__summary *s = &m->sum;
    double target = m->FB[2] - m->ground_N - s->FC[2];
    m->lag_target = target > 0.0 ? target : 0.0;
    double FP[3] = {0, 0, 0};
    if (s->pt_dir[2] > 1e-6)
        kb__v_scale(FP, s->pt_dir, m->lag_target / s->pt_dir[2]);
    for (int i = 0; i < 3; i++)
        m->lag_Fr[i] = m->FB[i] - s->FC[i] - FP[i];
    m->lag_Fr[2] = 0.0;
    m->lag_Fr[2] = m->FB[2] - m->ground_N - s->FC[2] - FP[2];
}

/* KB_DEBUG_PF=1: one line per converged step with the patellofemoral lever
 * geometry (dome centre, tendon directions, moment arms about the centre). */
static void debug_patella(const kb_model *m, int i)
{
    {
        const kb_landmarks *lm = &m->implant->landmarks;
        double Rf[9], C[3];
        kb__femur_rotation(Rf, m->flex, m->pose.vv, m->pose.ie);
        kb__v_copy(C, lm->rotation_centre);
        const kb_parametric_design *d = &m->study->design.parametric;
        double cen_P[3] = {0, -d->patella_thickness_mm + d->patella_dome_radius_mm, 0}, cen[3];
        kb__m_mul_v(cen, m->pose.patella_Q, cen_P);
        kb__v_add(cen, cen, m->pose.patella_c);
        double dp[3], dq[3], pp[3], qp[3], tb[3], qo[3], tmp[3];
        kb__m_mul_v(pp, m->pose.patella_Q, lm->pt_patella_medial);
        kb__v_add(pp, pp, m->pose.patella_c);
        kb__m_mul_v(qp, m->pose.patella_Q, lm->qt_patella_medial);
        kb__v_add(qp, qp, m->pose.patella_c);
        kb__v_add(tb, lm->tubercle_medial, m->pose.tibia);
        kb__v_sub(tmp, lm->quad_origin_medial, C);
        kb__m_mul_v(qo, Rf, tmp);
        kb__v_add(qo, qo, C);
        kb__v_sub(dp, tb, pp); kb__v_scale(dp, dp, 1.0 / kb__v_norm(dp));
        kb__v_sub(dq, qo, qp); kb__v_scale(dq, dq, 1.0 / kb__v_norm(dq));
        if (m->sum.quad_wrapped[0]) kb__v_copy(dq, m->sum.quad_dir[0]);
        double rP[3], rQ[3], aP[3], aQ[3];
        kb__v_sub(rP, pp, cen); kb__v_sub(rQ, qp, cen);
        kb__v_cross(aP, rP, dp); kb__v_cross(aQ, rQ, dq);
        double cop[3] = {0, 0, 0};
        if (m->sum.normal_sum[2] > 0)
            kb__v_scale(cop, m->sum.cop_num[2], 1.0 / m->sum.normal_sum[2]);
        /* the same arms about the patellar contact's centre of pressure cP
         * (any button shape; the dome centre above is the parametric one's) */
        double cw[3] = {0, 0, 0}, cP[3] = {0, 0, 0}, wsum = 0, rPc[3], rQc[3], aPc[3], aQc[3];
        const kb_contact_surface *ps = &m->implant->patella_surface;
        for (size_t e = 0; e < ps->n; e++) {
            double w = m->p_patella[e] * ps->area[e];
            kb__v_axpy(cP, w, ps->centroid + 3 * e);
            wsum += w;
        }
        if (wsum > 0)
            kb__v_scale(cP, cP, 1.0 / wsum);
        kb__m_mul_v(cw, m->pose.patella_Q, cP);
        kb__v_add(cw, cw, m->pose.patella_c);
        kb__v_sub(rPc, pp, cw); kb__v_sub(rQc, qp, cw);
        kb__v_cross(aPc, rPc, dp); kb__v_cross(aQc, rQc, dq);
        fprintf(stderr, "PF wrap %d step %d flex %.1f cen %.1f %.1f %.1f | cop(T-t) %.1f %.1f %.1f | dPT %.2f %.2f %.2f dQ %.2f %.2f %.2f | armP %.1f armQ %.1f | cP %.1f %.1f %.1f armP %.1f armQ %.1f | FPT %.0f FQ %.0f | F_pf %.0f %.0f %.0f\n",
                m->sum.quad_wrapped[0], i, m->flex * 57.2958, cen[0], cen[1], cen[2], cop[0], cop[1], cop[2], dp[0], dp[1], dp[2], dq[0], dq[1], dq[2],
                aP[0], aQ[0], cP[0], cP[1], cP[2], aPc[0], aQc[0], m->sum.F_pt[0] + m->sum.F_pt[1], m->pose.quadriceps_N,
                m->sum.F_region[2][0], m->sum.F_region[2][1], m->sum.F_region[2][2]);
    }
}

/* Small-angle axis-angle (vee of the skew part) of A = Q1 Q0^T. */
static void rotation_increment(const double Q1[9], const double Q0[9], double w[3])
{
    double A[9];
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++)
            A[3 * i + j] = Q1[3 * i] * Q0[3 * j] + Q1[3 * i + 1] * Q0[3 * j + 1] + Q1[3 * i + 2] * Q0[3 * j + 2];
    w[0] = 0.5 * (A[7] - A[5]);
    w[1] = 0.5 * (A[2] - A[6]);
    w[2] = 0.5 * (A[3] - A[1]);
}

/* Predictor of every unknown from the last converged steps (the patella
 * follows its own path, not the femur's: the tendon holds it nearly still
 * in T). With three steps of history at the same time spacing it
 * extrapolates quadratically in time (q = 3 q1 - 3 q2 + q3), with two
 * linearly per unit of flexion change. Returns 0 when there is no usable
 * history (the caller transports the patella with the femur). */
static int predict(kb_model *m, double flex0)
{
    if (!m->have_prev2)
        return 0;
    const kb_pose *p1 = &m->prev, *p2 = &m->prev2, *p3 = &m->prev3;
    kb_pose *p = &m->pose;
    double c1, c2, c3; /* q = q1 + c1 (q1 - q2) + c3 (q2 - q3) */
    if (m->have_prev3) {
        c1 = 2.0;
        c3 = -1.0;
    } else {
        double a = (m->flex - flex0) / (flex0 - m->prev2_flex);
        if (!isfinite(a) || fabs(a) > 3.0)
            return 0;
        c1 = a;
        c3 = 0.0;
    }
    c2 = 0.0;
    (void)c2;
#define KB__EXTRAP(x) ((x##1) + c1 * ((x##1) - (x##2)) + c3 * ((x##2) - (x##3)))
    for (int k = 0; k < 3; k++) {
        double t1 = p1->tibia[k], t2 = p2->tibia[k], t3 = p3->tibia[k];
        p->tibia[k] = KB__EXTRAP(t);
    }
    double v1 = p1->vv, v2 = p2->vv, v3 = p3->vv, e1 = p1->ie, e2 = p2->ie, e3 = p3->ie;
    p->vv = KB__EXTRAP(v);
    p->ie = KB__EXTRAP(e);
    if (m->n < KB_NQ)
        return 1;
    for (int k = 0; k < 3; k++) {
        double c_1 = p1->patella_c[k], c_2 = p2->patella_c[k], c_3 = p3->patella_c[k];
        p->patella_c[k] = c_1 + c1 * (c_1 - c_2) + c3 * (c_2 - c_3);
    }
    double w12[3], w23[3] = {0, 0, 0}, w[3], E[9];
    rotation_increment(p1->patella_Q, p2->patella_Q, w12);
    if (m->have_prev3)
        rotation_increment(p2->patella_Q, p3->patella_Q, w23);
    for (int k = 0; k < 3; k++)
        w[k] = c1 * w12[k] + c3 * w23[k];
    kb__rot_exp(E, w);
    kb__m_mul(p->patella_Q, E, p1->patella_Q);
    double f1 = p1->quadriceps_N, f2 = p2->quadriceps_N, f3 = p3->quadriceps_N;
    p->quadriceps_N = fmax(KB__EXTRAP(f), m->preload_N);
#undef KB__EXTRAP
    return 1;
}

/* The predictor of a step after the first (rigid mode): the quadratic
 * extrapolation of predict, the linear one and the last converged pose
 * (patella carried with the femur), whichever has the smallest residual
 * (residual-only evaluations, no Jacobian). Why: after a step whose
 * equilibrium jumped (an AP/IE mode held only by friction that slipped,
 * e.g. on the GC4 implant) the extrapolation carries the jump on and starts
 * the next steps at |R| of hundreds of N, where the last pose is within a
 * few N. Only in the KB__PREDICT_BEST_STEPS steps after a hard one (the
 * extrapolation uses the last three poses, so only those can carry a jump
 * on): elsewhere the quadratic extrapolation alone, so that the two extra
 * residual evaluations are not paid at every step (on the parametric design
 * they were 40 % of the cycle's time). Leaves the chosen pose in m->pose;
 * returns 0 when predict has no history (m->pose untouched). */
/* Keeps R, the residual at m->pose with the prescribed values now in m, for
 * the step's first chord iteration (chord), which would evaluate it again. */
static void keep_predicted_residual(kb_model *m, const double *R)
{
    memcpy(m->predicted_R, R, sizeof(double) * (size_t)m->n);
    m->predicted_R_pose = m->pose;
    m->predicted_R_flex = m->flex;
    memcpy(m->predicted_R_FB, m->FB, sizeof m->FB);
    m->predicted_R_clamped = m->clamped;
    m->predicted_R_valid = 1;
}

static int predict_best(kb_model *m, double flex0)
{
    if (!predict(m, flex0))
        return 0;
    if (m->fe || !m->have_prev3 || getenv("KB_NO_PREDICT_BEST"))
        return 1;
    double R[KB_NQ], Rbest[KB_NQ];
    kb_pose best = m->pose;
    double nbest = kb__model_eval(m, &m->pose, R, NULL, 0) == 0 ? kb_model_residual_norm(m, R) : INFINITY;
    memcpy(Rbest, R, sizeof R);
    if (m->predict_best_left <= 0 && nbest < KB__CONTINUATION_FIRST_BELOW * m->tol) {
        keep_predicted_residual(m, R);
        return 1;
    }
    m->have_prev3 = 0;
    int lin = predict(m, flex0);
    m->have_prev3 = 1;
    for (int c = 0; c < 2; c++) {
        if (c == 0 && !lin)
            continue;
        if (c == 1) {
            m->pose = m->prev;
            transport_patella(m, &m->pose, flex0, m->flex);
        }
        if (kb__model_eval(m, &m->pose, R, NULL, 0) != 0)
            continue;
        double nr = kb_model_residual_norm(m, R);
        if (getenv("KB_DEBUG_PREDICT"))
            fprintf(stderr, "  predictor %s |R| %.3e (best %.3e)\n", c ? "last" : "linear", nr, nbest);
        if (nr < nbest) {
            nbest = nr;
            best = m->pose;
            memcpy(Rbest, R, sizeof R);
        }
    }
    m->pose = best;
    if (isfinite(nbest))
        keep_predicted_residual(m, Rbest);
    return 1;
}

/* Shifts the history: the solved pose becomes the previous step. */
static void push_history(kb_model *m)
{
    if (m->have_prev2) {
        m->prev3 = m->prev2;
        m->have_prev3 = 1;
    }
    if (m->have_prev) {
        m->prev2 = m->prev;
        m->prev2_flex = m->prev_flex;
        m->have_prev2 = 1;
    }
    m->prev = m->pose;
    m->prev_flex = m->flex;
    m->have_prev = 1;
    kb__note_extension_pose(m);
}

static int solve_here(kb_model *m, int *iters, double *res, int ptc);

/* --- deformable mode (kb_model_fe.c) --- A step (or ramp increment) whose
 * Newton converged at m->pose: the exact yield check of the FE insert; when
 * new elements yield the step is solved again from its pose (at most
 * KB__FE_YIELD_ROUNDS times), then the outputs are collected at the pose and
 * the step is committed (plastic history, friction reference). Returns
 * KB_OK with *reason the step's outcome, or a software error. */
#define KB__FE_YIELD_ROUNDS 8
static int fe_accept_step(kb_model *m, int step, int *reason, int *iters, double *res, kb_error *err)
{
    for (int round = 0; *reason == KB_STEP_CONVERGED; round++) {
        int changed = 0;
        KB_CALL(kb__model_fe_validate(m, &changed, err));
        if (!changed)
            break;
        if (round == KB__FE_YIELD_ROUNDS) {
            *reason = KB_STEP_MAX_ITERATIONS;
            break;
        }
        *reason = solve_here(m, iters, res, 0);
        KB_CALL(kb__model_fe_take_error(m, err));
    }
    if (*reason != KB_STEP_CONVERGED)
        return KB_OK;
    if (!m->collected_valid || memcmp(&m->collected_pose, &m->pose, sizeof m->pose) != 0 ||
        m->collected_flex != m->flex || m->clamped != m->collected_clamped) {
        double R[KB_NQ];
        kb__model_eval(m, &m->pose, R, NULL, 1);
        KB_CALL(kb__model_fe_take_error(m, err));
    }
    return kb__model_fe_commit(m, step, err);
}

/* 1 when m holds F^Q at the preload although the load asks for more (the
 * vertical balance F_z^P + F_z^C + F^G - F_z^B is negative at the preload):
 * a clamped pose that is not the step's equilibrium. */
static int clamped_below_target(kb_model *m)
{
    if (!m->clamped)
        return 0;
    double R[KB_NQ];
    m->clamped = 0;
    int bad = kb__model_eval(m, &m->pose, R, NULL, 0) == 0 && R[KB_Q_QUADRICEPS] < 0.0;
    m->clamped = 1;
    return bad;
}

/* The first step of a cycle at (nearly) full extension, rigid mode, from
 * the neutral pose at m->pose (start: the same pose, kept for the
 * fallbacks). The neutral pose is far from equilibrium in the tibia and
 * femur (the whole of F^B is unbalanced) while the patella is seated in
 * the groove; solving all unknowns at once couples them through the
 * quadriceps row (the vertical balance), and on designs whose patella
 * carries the tendons far from its contact (the GC4 implant) continuation
 * then wanders for hundreds of iterations. So, in order, the first that
 * converges:
 * 1. F^Q held at the preload (the clamp): continuation on the tibia, femur
 *    and patella with the quadriceps fixed, which settles the patella's
 *    own unknowns in the groove under the preload; then the clamp is
 *    released (solve_here) from there and F^Q rises to the load's value;
 * 2. continuation on every unknown from the neutral pose, then plain
 *    Newton from where it ended (it may have got most of the way);
 * 3. plain Newton from the neutral pose.
 * A converged answer that is still clamped below the load's target is not
 * accepted. Counts the iterations in *it, the last residual in *res;
 * returns the reason of the last attempt. */
static int solve_first_step(kb_model *m, int *it, double *res, const kb_pose *start)
{
    int reason = KB_STEP_MAX_ITERATIONS;
    if (m->with_patella && !m->clamped) {
        m->clamped = 1;
        m->pose.quadriceps_N = m->preload_N;
        reason = solve_here(m, it, res, 1);
        if (reason == KB_STEP_CONVERGED)
            reason = solve_here(m, it, res, 0);
        if (reason == KB_STEP_CONVERGED && clamped_below_target(m))
            reason = KB_STEP_MAX_ITERATIONS;
        if (reason == KB_STEP_CONVERGED)
            return reason;
        m->clamped = 0;
        m->pose = *start;
    }
    reason = solve_here(m, it, res, 1);
    if (reason == KB_STEP_CONVERGED)
        return solve_here(m, it, res, 0);
    if (isfinite(*res) && solve_here(m, it, res, 0) == KB_STEP_CONVERGED)
        return KB_STEP_CONVERGED;
    m->clamped = 0;
    m->pose = *start;
    return solve_here(m, it, res, 0);
}

/* A cycle that starts flexed (stand up starts at ~95 deg): reach the first
 * step from the neutral pose at full extension by continuation in flexion,
 * the load going linearly from that of the cycle's sample nearest full
 * extension to the first step's. The increment at extension is solved by
 * solve_first_step, then increments of 1 degree, each solved from the last
 * converged one and taken as the previous step (predictor, friction
 * reference); an increment that fails is halved (down to 1/16 degree) and
 * one that converges lets the next be twice as long again (up to 1 degree),
 * so a hard spot on the way (the GC4 implant near 45 deg) costs a few short
 * increments instead of the cycle. Stops one degree short of the first
 * step (the step proper solves the last increment) and returns the flexion
 * of the last converged increment. Counts the increments' iterations in
 * st. */
#define KB__RAMP_MIN_FRACTION (1.0 / 16.0)
static double ramp_to_first_step(kb_model *m, kb_step_stats *st)
{
    double target = m->flex, FB[3] = {m->FB[0], m->FB[1], m->FB[2]}, FBext[3];
    size_t iext = 0;
    for (size_t i = 1; i < m->cycle->n; i++)
        if (fabs(m->cycle->flexion_deg[i]) < fabs(m->cycle->flexion_deg[iext]))
            iext = i;
    kb_load_cycle_tibial_load(m->cycle, iext, FBext);
    int K = (int)ceil(fabs(target) / deg2rad(1.0));
    const double d_max = 1.0 / K, s_end = (double)(K - 1) / K;
    double from = 0.0, s = 0.0, ds = d_max, ds_last = 0.0;
    for (int k = 0;; k++) {
        double s1 = k == 0 ? 0.0 : fmin(s + ds, s_end);
        m->flex = target * s1;
        for (int j = 0; j < 3; j++)
            m->FB[j] = FBext[j] + s1 * (FB[j] - FBext[j]);
        if (k > 0 && fabs((s1 - s) - ds_last) > 1e-12 * d_max)
            m->have_prev3 = 0; /* the quadratic predictor needs equal increments */
        if (!predict(m, from))
            transport_patella(m, &m->pose, from, m->flex);
        double res;
        kb_pose before = m->pose;
        int clamped_before = m->clamped, reason;
        if (k == 0 && !m->fe) { /* at extension from the neutral pose */
            reason = solve_first_step(m, &st->iterations, &res, &before);
        } else {
            reason = solve_here(m, &st->iterations, &res, 0);
            if (reason != KB_STEP_CONVERGED) {
                m->pose = before;
                m->clamped = clamped_before;
                if (solve_here(m, &st->iterations, &res, 1) == KB_STEP_CONVERGED)
                    reason = solve_here(m, &st->iterations, &res, 0);
            }
        }
        if (reason == KB_STEP_CONVERGED && m->fe) { /* deformable mode */
            kb_error e = {0};
            if (fe_accept_step(m, -1, &reason, &st->iterations, &res, &e) != KB_OK)
                reason = KB_STEP_DIVERGED;
        }
        if (getenv("KB_DEBUG_RAMP"))
            fprintf(stderr, "  ramp flex %.3f deg (increment %.3f) -> %d res %.3e iters %d\n",
                    m->flex / deg2rad(1.0), (s1 - s) * K, reason, res, st->iterations);
        if (reason != KB_STEP_CONVERGED && k > 0 && !m->fe &&
            ds <= KB__RAMP_MIN_FRACTION * d_max * (1 + 1e-9) && !getenv("KB_NO_RELAX")) {
            /* the shortest increment failed too: the pseudo-time
             * relaxation from the last converged increment */
            kb_pose failed = m->pose;
            int clamped_failed = m->clamped;
            m->pose = m->prev;
            transport_patella(m, &m->pose, from, m->flex);
            m->clamped = clamped_before;
            reason = relax(m, &st->iterations, &res);
            if (reason == KB_STEP_CONVERGED)
                reason = solve_here(m, &st->iterations, &res, 0);
            if (reason != KB_STEP_CONVERGED) { /* as if it had not been tried */
                m->pose = failed;
                m->clamped = clamped_failed;
            } else {
                st->relaxed = 1; /* the ramp's path jumped: the first step carries the flag */
            }
            if (getenv("KB_DEBUG_RAMP"))
                fprintf(stderr, "  ramp relax at %.3f deg -> %d res %.3e iters %d\n", m->flex / deg2rad(1.0),
                        reason, res, st->iterations);
        }
        if (reason != KB_STEP_CONVERGED) {
            if (k == 0 || m->fe || ds <= KB__RAMP_MIN_FRACTION * d_max * (1 + 1e-9))
                break;
            /* back to the last converged increment, half as far */
            m->pose = m->prev;
            m->clamped = clamped_before;
            ds *= 0.5;
            k--;
            continue;
        }
        push_history(m);
        from = m->flex;
        ds_last = s1 - s;
        s = s1;
        if (k > 0)
            ds = fmin(d_max, 2.0 * ds);
        if (s >= s_end - 1e-12 * d_max)
            break;
    }
    if (fabs((1.0 - s) - ds_last) > 1e-12 * d_max)
        m->have_prev3 = 0;
    m->flex = target;
    memcpy(m->FB, FB, sizeof FB);
    return from;
}

/* Solves at the prescribed values currently in m, with the clamp logic. */
static int solve_here(kb_model *m, int *iters, double *res, int ptc)
{
    kb_pose start = m->pose;
    int reason = newton(m, iters, res, ptc);
    if (reason != KB_STEP_CONVERGED || !m->with_patella)
        return reason;
    /* Tendon clamp: the quadriceps cannot go below the preload; if the
     * tendon target asks for less, hold F^Q at the preload (docs/model.md section 5). */
    if (!m->clamped && m->pose.quadriceps_N < m->preload_N) {
        /* the clamped equilibrium is near the unclamped one: start there,
         * and from the step's start only if that fails */
        m->clamped = 1;
        m->pose.quadriceps_N = m->preload_N;
        reason = newton(m, iters, res, 0);
        if (reason != KB_STEP_CONVERGED) {
            m->pose = start;
            reason = newton(m, iters, res, ptc);
        }
    } else if (m->clamped) {
        /* Release the clamp when the target is above what the preload gives. */
        double R[KB_NQ];
        m->clamped = 0;
        kb__model_eval(m, &m->pose, R, NULL, 0);
        double gap = R[KB_Q_QUADRICEPS]; /* F_z^P + F_z^C + F^G - F_z^B */
        if (gap < 0.0) {
            kb_pose keep = m->pose;
            int r2 = newton(m, iters, res, ptc);
            if (r2 != KB_STEP_CONVERGED || m->pose.quadriceps_N < m->preload_N) {
                m->clamped = 1;
                m->pose = keep;
                reason = newton(m, iters, res, ptc);
            } else {
                reason = r2;
            }
        } else {
            m->clamped = 1;
        }
    }
    return reason;
}

static void interpolate_prescribed(kb_model *m, int i, double s, const double FB0[3], double flex0)
{
    prescribe(m, i);
    m->flex = flex0 + s * (m->flex - flex0);
    for (int k = 0; k < 3; k++)
        m->FB[k] = FB0[k] + s * (m->FB[k] - FB0[k]);
}

/* Step bisection of deformable mode: the step in 2, 4, ... 2^max_bisections
 * equal pieces, each level restarted from the step's start. Returns the
 * reason of the last level. */
static int bisect_uniform(kb_model *m, int i, kb_step_stats *st, const kb_pose *start,
                          const double FB0[3], double flex0)
{
    int reason = KB_STEP_MAX_ITERATIONS, pieces = 2;
    for (int level = 1; level <= m->max_bisect && reason != KB_STEP_CONVERGED; level++, pieces *= 2) {
        m->pose = *start;
        double fprev = flex0;
        reason = KB_STEP_CONVERGED;
        for (int k = 1; k <= pieces && reason == KB_STEP_CONVERGED; k++) {
            interpolate_prescribed(m, i, (double)k / pieces, FB0, flex0);
            transport_patella(m, &m->pose, fprev, m->flex);
            fprev = m->flex;
            reason = solve_here(m, &st->iterations, &st->residual, 0);
        }
        st->bisections = level;
    }
    prescribe(m, i);
    return reason;
}

/* Adaptive step bisection (rigid mode) between the last converged and the
 * target values: a piece that fails is halved (down to 2^-max_bisections
 * of the step), one that converges is kept and the next one may be twice
 * as long (up to half the step), so a hard spot costs a few short pieces
 * instead of restarting the whole step at every level. Pieces that can
 * still be halved may give up on stagnation. Returns the reason. */
static int bisect_adaptive(kb_model *m, int i, kb_step_stats *st, const kb_pose *start,
                           const double FB0[3], double flex0)
{
    double s = 0.0, ds = 0.5, ds_min = ldexp(1.0, -m->max_bisect), fprev = flex0;
    int reason = KB_STEP_CONVERGED;
    m->pose = *start;
    st->bisections = 1;
    while (s < 1.0) {
        double s1 = s + ds > 1.0 - 1e-12 ? 1.0 : s + ds;
        kb_pose before = m->pose;
        interpolate_prescribed(m, i, s1, FB0, flex0);
        transport_patella(m, &m->pose, fprev, m->flex);
        m->stall_exit = ds > ds_min;
        int r = solve_here(m, &st->iterations, &st->residual, 0);
        m->stall_exit = 0;
        if (getenv("KB_DEBUG_BISECT"))
            fprintf(stderr, "  piece step %d s %.4f ds %.4f -> %d res %.3e iters %d\n", i, s, ds, r,
                    st->residual, st->iterations);
        if (r == KB_STEP_CONVERGED) {
            s = s1;
            fprev = m->flex;
            ds = fmin(0.5, 2.0 * ds);
            continue;
        }
        m->pose = before;
        if (ds <= ds_min) {
            reason = r;
            break;
        }
        ds *= 0.5;
        int level = (int)lround(-log2(ds));
        if (level > st->bisections)
            st->bisections = level;
    }
    prescribe(m, i);
    return reason;
}

int kb_model_solve_step(kb_model *m, int i, kb_step_stats *st, kb_error *err)
{
    KB_CHECK(err, m->cycle && i >= 0 && (size_t)i < m->cycle->n, KB_EINPUT, "step %d out of range", i);
    memset(st, 0, sizeof *st);
    double flex0 = m->have_prev ? m->prev_flex : deg2rad(m->cycle->flexion_deg[i]);
    double FB0[3];
    kb_load_cycle_tibial_load(m->cycle, (size_t)(i > 0 ? i - 1 : 0), FB0);
    prescribe(m, i);
    if (m->lagged) {
        if (m->have_prev)
            update_lagged(m);
        else {
            /* first step: ligaments carry F_z^B - F^G, tendon nothing */
            m->lag_target = 0.0;
            for (int k = 0; k < 3; k++)
                m->lag_Fr[k] = 0.0;
            m->lag_Fr[0] = m->FB[0];
            m->lag_Fr[1] = m->FB[1];
        }
    }
    if (!m->have_prev && fabs(m->flex) > deg2rad(2.0))
        flex0 = ramp_to_first_step(m, st);
    kb_pose start = m->pose;
    m->predicted_R_valid = 0;
    if (!predict_best(m, flex0))
        transport_patella(m, &m->pose, flex0, m->flex);
    kb_pose predicted = m->pose;
    /* The first step starts from the neutral pose, far from equilibrium:
     * solve_first_step (rigid mode). */
    int first = !m->have_prev && !m->fe;
    /* a stagnating Newton gives up early only where step bisection follows
     * (not on step 0, even after a ramp: it has no earlier step of the
     * cycle to bisect from) */
    m->stall_exit = m->have_prev && i > 0;
    int reason = first ? solve_first_step(m, &st->iterations, &st->residual, &start)
                       : solve_here(m, &st->iterations, &st->residual, 0);
    m->stall_exit = 0;

    /* Rigid mode, a step after the first that plain Newton could not solve
     * (it stalled in a local minimum of |R|: an equilibrium that slipped
     * away along a mode held only by friction, e.g. on the GC4 implant):
     * pseudo-transient continuation from the predictor first. It follows
     * the damped path to the other branch in ~15-25 iterations where
     * bisection from the last step needs 20-60, and bisection (then
     * continuation from the step's start) remains when it fails. Only for
     * a stall within KB__CONTINUATION_FIRST_BELOW tolerances: the
     * parametric design's rare hard steps stall far from equilibrium
     * (sit down step 343 at 15.9 N), where bisection takes ~10 iterations
     * and continuation 227. */
    if (reason != KB_STEP_CONVERGED && m->have_prev && !m->fe && i > 0 &&
        st->residual < KB__CONTINUATION_FIRST_BELOW * m->tol) {
        if (getenv("KB_DEBUG_BISECT"))
            fprintf(stderr, "  newton step %d -> %d res %.3e iters %d\n", i, reason, st->residual, st->iterations);
        m->pose = predicted;
        reason = solve_here(m, &st->iterations, &st->residual, 1);
        if (getenv("KB_DEBUG_BISECT"))
            fprintf(stderr, "  ptc step %d -> %d res %.3e iters %d\n", i, reason, st->residual, st->iterations);
        if (reason == KB_STEP_CONVERGED)
            reason = solve_here(m, &st->iterations, &st->residual, 0);
    }
    if (reason != KB_STEP_CONVERGED && m->have_prev && m->max_bisect > 0)
        reason = m->fe ? bisect_uniform(m, i, st, &start, FB0, flex0)
                       : bisect_adaptive(m, i, st, &start, FB0, flex0);
    /* Pseudo-transient continuation. */
    if (reason != KB_STEP_CONVERGED) {
        m->pose = start;
        transport_patella(m, &m->pose, flex0, m->flex);
        reason = solve_here(m, &st->iterations, &st->residual, 1);
        if (reason == KB_STEP_CONVERGED)
            reason = solve_here(m, &st->iterations, &st->residual, 0);
    }
    /* Rigid mode, a step after the first that nothing above solved: the
     * pseudo-time relaxation from the step's start (relax). */
    if (reason != KB_STEP_CONVERGED && m->have_prev && !m->fe && !getenv("KB_NO_RELAX")) {
        m->pose = start;
        transport_patella(m, &m->pose, flex0, m->flex);
        m->clamped = 0;
        reason = relax(m, &st->iterations, &st->residual);
        if (reason == KB_STEP_CONVERGED)
            reason = solve_here(m, &st->iterations, &st->residual, 0);
        st->relaxed |= reason == KB_STEP_CONVERGED;
        if (getenv("KB_DEBUG_BISECT"))
            fprintf(stderr, "  relax step %d -> %d res %.3e iters %d\n", i, reason, st->residual, st->iterations);
    }
    /* The first step has nothing converged to bisect from: when continuation
     * failed too, a load ramp from the neutral pose, F^B in ten increments at
     * the step's flexion, each increment solved from the last (with
     * continuation if needed). */
    if (reason != KB_STEP_CONVERGED && !m->have_prev) {
        double FBt[3] = {m->FB[0], m->FB[1], m->FB[2]};
        m->pose = start;
        reason = KB_STEP_CONVERGED;
        for (int k = 1; k <= 10 && reason == KB_STEP_CONVERGED; k++) {
            for (int j = 0; j < 3; j++)
                m->FB[j] = FBt[j] * k / 10.0;
            reason = solve_here(m, &st->iterations, &st->residual, 0);
            if (reason != KB_STEP_CONVERGED &&
                solve_here(m, &st->iterations, &st->residual, 1) == KB_STEP_CONVERGED)
                reason = solve_here(m, &st->iterations, &st->residual, 0);
        }
        memcpy(m->FB, FBt, sizeof FBt);
    }
    if (m->fe) { /* deformable mode: a software error of an FE solve is an error */
        KB_CALL(kb__model_fe_take_error(m, err));
        if (reason == KB_STEP_CONVERGED)
            KB_CALL(fe_accept_step(m, i, &reason, &st->iterations, &st->residual, err));
    }
    st->reason = reason;
    if (reason != KB_STEP_CONVERGED) {
        m->pose = start;
        return KB_OK;
    }
    /* Final evaluation with collection (outputs, lagged split of the next step). */
    /* (Newton evaluates with collection, so the last evaluation usually is
     * at the converged pose already.) */
    if (!m->collected_valid || memcmp(&m->collected_pose, &m->pose, sizeof m->pose) != 0 ||
        m->collected_flex != m->flex || m->clamped != m->collected_clamped) {
        double R[KB_NQ];
        kb__model_eval(m, &m->pose, R, NULL, 1);
    }
    if (getenv("KB_DEBUG_POSE"))
        fprintf(stderr, "step %d flex %.2f t %.3f %.3f %.3f vv %.3f ie %.3f c %.2f %.2f %.2f FQ %.0f | Fmed %.0f Flat %.0f Fpf %.0f area %.0f %.0f %.0f it %d\n",
                i, m->flex * 57.2958, m->pose.tibia[0], m->pose.tibia[1], m->pose.tibia[2], m->pose.vv * 57.3,
                m->pose.ie * 57.3, m->pose.patella_c[0], m->pose.patella_c[1], m->pose.patella_c[2],
                m->pose.quadriceps_N, m->sum.F_region[0][2], m->sum.F_region[1][2],
                sqrt(m->sum.F_region[2][0] * m->sum.F_region[2][0] + m->sum.F_region[2][1] * m->sum.F_region[2][1] + m->sum.F_region[2][2] * m->sum.F_region[2][2]),
                m->sum.area[0], m->sum.area[1], m->sum.area[2], st->iterations);
    if (getenv("KB_DEBUG_PF") && m->with_patella)
        debug_patella(m, i);
    if (st->iterations >= KB__HARD_STEP_ITERATIONS || st->bisections > 0)
        m->predict_best_left = KB__PREDICT_BEST_STEPS;
    else if (m->predict_best_left > 0)
        m->predict_best_left--;
    push_history(m);
    return KB_OK;
}
