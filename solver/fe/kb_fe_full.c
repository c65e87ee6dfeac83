/* kb_fe_full.c - the reference method (KB_FE_FULL): Newton on all
 * displacement components and the contact forces together, the unsymmetric
 * Jacobian (friction, augmented Lagrangian) factorized with UMFPACK
 * (umfpack_dl_*) at every iteration. Slow by design; it checks the
 * condensed method and measures what condensation saves. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include <umfpack.h>

#include "kb_fe_internal.h"
#include "kb_log.h"
#include "kb_util.h"
#include "kb_vec.h"

typedef struct triplets {
    SuiteSparse_long *i, *j;
    double *x;
    long n, cap;
} triplets;

static int tri_add(triplets *t, long i, long j, double x)
{
    if (x == 0.0)
        return 0;
    if (t->n == t->cap) {
        long cap = t->cap ? 2 * t->cap : 1 << 16;
        SuiteSparse_long *ni = kb_realloc(t->i, sizeof(SuiteSparse_long) * (size_t)cap);
        if (!ni)
            return -1;
        t->i = ni;
        SuiteSparse_long *nj = kb_realloc(t->j, sizeof(SuiteSparse_long) * (size_t)cap);
        if (!nj)
            return -1;
        t->j = nj;
        double *nx = kb_realloc(t->x, sizeof(double) * (size_t)cap);
        if (!nx)
            return -1;
        t->x = nx;
        t->cap = cap;
    }
    t->i[t->n] = i;
    t->j[t->n] = j;
    t->x[t->n++] = x;
    return 0;
}

static void tri_free(triplets *t)
{
    kb_free(t->i);
    kb_free(t->j);
    kb_free(t->x);
    memset(t, 0, sizeof *t);
}

/* Adds the contact block of candidate c (force unknown) if missing. */
static int ensure_block(kb_fe *fe, int32_t c)
{
    if (fe->cand_block[c] >= 0)
        return 0;
    if (fe->nb == fe->cap_b) {
        int cap = fe->cap_b ? fe->cap_b * 2 : 64;
        kb__fe_block *b = kb_realloc(fe->blocks, sizeof(kb__fe_block) * (size_t)cap);
        if (!b)
            return -1;
        fe->blocks = b;
        double *z = kb_realloc(fe->z, sizeof(double) * 3 * (size_t)cap);
        if (!z)
            return -1;
        fe->z = z;
        double *g = kb_realloc(fe->gam, sizeof(double) * 3 * (size_t)cap);
        if (!g)
            return -1;
        fe->gam = g;
        kb__fe_contact_eval *ce = kb_realloc(fe->ce, sizeof(kb__fe_contact_eval) * (size_t)cap);
        if (!ce)
            return -1;
        fe->ce = ce;
        fe->cap_b = cap;
    }
    int b = fe->nb++;
    fe->blocks[b] = (kb__fe_block){KB__FE_CONTACT, fe->cand_node[c], c, -1};
    memset(fe->z + 3 * b, 0, 3 * sizeof(double));
    memset(fe->gam + 3 * b, 0, 3 * sizeof(double));
    fe->cand_block[c] = b;
    return 0;
}

/* Residual of the full system at (u free, F) and optionally its Jacobian as
 * triplets; plastic elements detected at every point. */
static double full_residual(kb_fe *fe, const kb_fe_indenter *ind, const double *uf, double *R,
                            triplets *T, int want_q, int *n_plastic_el)
{
    const kb_fe_mesh *m = &fe->mesh;
    long n = fe->n;
    /* nodal displacements */
    for (size_t v = 0; v < m->n_nodes; v++)
        for (int r = 0; r < 3; r++) {
            long d = fe->dof[3 * v + r];
            fe->u_full[3 * v + r] = d >= 0 ? uf[d] : 0.0;
        }
    /* K u - f_eig (f_eig = K u0) */
    double *w = R;
    memset(w, 0, sizeof(double) * (size_t)(n + 3 * fe->nb));
    const SuiteSparse_long *Kp = fe->K->p, *Ki = fe->K->i;
    const double *Kx = fe->K->x;
    for (long j = 0; j < n; j++)
        for (SuiteSparse_long q = Kp[j]; q < Kp[j + 1]; q++) {
            long i = Ki[q];
            double a = Kx[q];
            w[i] += a * (uf[j] - fe->u0[j]);
            if (i != j)
                w[j] += a * (uf[i] - fe->u0[i]);
            if (T) {
                if (tri_add(T, i, j, a) || (i != j && tri_add(T, j, i, a)))
                    return -1;
            }
        }
    /* plastic corrections of every yielding element */
    int nel = 0;
    for (size_t e = 0; e < m->n_elements; e++) {
        double X[24], u[24], g[24], dK[576];
        const int32_t *en = m->elements + 8 * e;
        kb__fe_element_coords(m, e, X);
        for (int a = 0; a < 8; a++)
            memcpy(u + 3 * a, fe->u_full + 3 * (size_t)en[a], 3 * sizeof(double));
        kb__fe_hex_geom geom;
        if (kb__fe_hex_setup(X, &geom) != 0)
            return -1;
        if (!fe->plastic_material)
            continue;
        int np = kb__fe_hex_plastic(&geom, u, &fe->mat, fe->D, fe->hist + 8 * e, g, T ? dK : NULL,
                                    NULL, NULL);
        if (np == 0)
            continue;
        nel++;
        for (int a = 0; a < 24; a++) {
            long da = fe->dof[3 * (size_t)en[a / 3] + a % 3];
            if (da < 0)
                continue;
            w[da] += g[a];
            if (!T)
                continue;
            for (int c = 0; c < 24; c++) {
                long dc = fe->dof[3 * (size_t)en[c / 3] + c % 3];
                if (dc >= 0 && tri_add(T, da, dc, dK[24 * a + c]))
                    return -1;
            }
        }
    }
    if (n_plastic_el)
        *n_plastic_el = nel;
    /* contact: - sum E_a F_a in the equilibrium rows; the contact law rows */
    double rmax = 0.0;
    for (int b = 0; b < fe->nb; b++) {
        int c = fe->blocks[b].cand;
        const double *F = fe->z + 3 * b;
        double x[3], y[3];
        for (int r = 0; r < 3; r++)
            x[r] = fe->cand_X[3 * c + r] + fe->u_full[3 * (size_t)fe->cand_node[c] + r];
        kb__fe_slip_reference(fe, ind, c, y);
        kb__fe_contact_law(fe, ind, c, x, F, y, want_q, &fe->ce[b]);
        const kb__fe_contact_eval *ce = &fe->ce[b];
        long row = n + 3 * b;
        for (int r = 0; r < 3; r++) {
            long d = fe->cand_dof[3 * (size_t)c + r];
            if (d >= 0) {
                w[d] -= F[r];
                if (T && tri_add(T, d, row + r, -1.0))
                    return -1;
            }
            w[row + r] = ce->R[r];
            if (!T)
                continue;
            for (int s = 0; s < 3; s++) {
                if (tri_add(T, row + r, row + s, ce->DF[3 * r + s]))
                    return -1;
                long ds = fe->cand_dof[3 * (size_t)c + s];
                if (ds >= 0 && ce->active && tri_add(T, row + r, ds, ce->Dx[3 * r + s]))
                    return -1;
            }
        }
    }
    for (long i = 0; i < n + 3 * fe->nb; i++) {
        double a = fabs(w[i]);
        if (!(a <= 1e300))
            return -1;
        rmax = fmax(rmax, a);
    }
    return rmax;
}

/* Factorizes the triplets with UMFPACK and solves for nrhs right-hand sides
 * (B, X: N x nrhs). */
static int umf_solve(const triplets *T, long N, const double *B, double *X, int nrhs)
{
    SuiteSparse_long *Ap = kb_malloc(sizeof(SuiteSparse_long) * (size_t)(N + 1));
    SuiteSparse_long *Ai = kb_malloc(sizeof(SuiteSparse_long) * (size_t)(T->n > 0 ? T->n : 1));
    double *Ax = kb_malloc(sizeof(double) * (size_t)(T->n > 0 ? T->n : 1));
    int rc = -1;
    void *sym = NULL, *num = NULL;
    if (!Ap || !Ai || !Ax)
        goto done;
    if (umfpack_dl_triplet_to_col(N, N, T->n, T->i, T->j, T->x, Ap, Ai, Ax, NULL) != UMFPACK_OK)
        goto done;
    double control[UMFPACK_CONTROL], info[UMFPACK_INFO];
    umfpack_dl_defaults(control);
    control[UMFPACK_ORDERING] = UMFPACK_ORDERING_METIS;
    if (umfpack_dl_symbolic(N, N, Ap, Ai, Ax, &sym, control, info) != UMFPACK_OK)
        goto done;
    if (umfpack_dl_numeric(Ap, Ai, Ax, sym, &num, control, info) != UMFPACK_OK)
        goto done;
    rc = 0;
    for (int c = 0; c < nrhs && rc == 0; c++)
        if (umfpack_dl_solve(UMFPACK_A, Ap, Ai, Ax, X + (size_t)c * N, B + (size_t)c * N, num, control,
                             info) != UMFPACK_OK)
            rc = -1;
done:
    if (sym)
        umfpack_dl_free_symbolic(&sym);
    if (num)
        umfpack_dl_free_numeric(&num);
    kb_free(Ap);
    kb_free(Ai);
    kb_free(Ax);
    return rc;
}

double kb__fe_uncovered_penetration(const kb_fe *fe, const kb_fe_indenter *ind);
/* Contact area at the faces' sample points for the displacement field
 * of the last residual (fe->u_full) and the blocks' pressures. */
static double full_contact_area(kb_fe *fe, const kb_fe_indenter *ind, int *rc, kb_error *err)
{
    size_t M = (size_t)fe->m;
    double *p = kb_calloc(M, sizeof(double)), *x = kb_malloc(sizeof(double) * 3 * M);
    double area = 0.0;
    if (!p || !x) {
        *rc = kb_error_set(err, KB_EFAIL, __FILE__, __LINE__, "FE full: out of memory");
    } else {
        for (size_t c = 0; c < M; c++)
            for (int r = 0; r < 3; r++)
                x[3 * c + r] = fe->cand_X[3 * c + r] + fe->u_full[3 * (size_t)fe->cand_node[c] + r];
        for (int b = 0; b < fe->nb; b++)
            if (fe->ce[b].active && fe->ce[b].pressure > 0)
                p[fe->blocks[b].cand] = fe->ce[b].pressure;
        area = kb__fe_sampled_contact_area(fe, ind, x, p, fe->cand_contact_area);
    }
    kb_free(p);
    kb_free(x);
    return area;
}

int kb__fe_full_solve(kb_fe *fe, const kb_fe_indenter *ind, kb_fe_result *res, kb_error *err);
int kb__fe_full_solve(kb_fe *fe, const kb_fe_indenter *ind, kb_fe_result *res, kb_error *err)
{
    long n = fe->n;
    double *uf = kb_calloc((size_t)n, sizeof(double));
    KB_CHECK(err, uf != NULL, KB_EFAIL, "FE full: out of memory");
    /* start from the last full field */
    for (size_t v = 0; v < fe->mesh.n_nodes; v++)
        for (int r = 0; r < 3; r++) {
            long d = fe->dof[3 * v + r];
            if (d >= 0)
                uf[d] = fe->u_full[3 * v + r];
        }
    double *R = NULL, *dx = NULL;
    triplets T = {0};
    int rc = KB_OK, reason = KB_FE_MAX_ITERATIONS, it = 0;
    double r = 0.0;
    for (;;) {
        /* contact blocks for every penetrating surface node */
        for (size_t v = 0; v < fe->mesh.n_nodes; v++)
            for (int q = 0; q < 3; q++) {
                long d = fe->dof[3 * v + q];
                fe->u_full[3 * v + q] = d >= 0 ? uf[d] : 0.0;
            }
        for (int c = 0; c < fe->m; c++) {
            double x[3], phi, g[3];
            for (int q = 0; q < 3; q++)
                x[q] = fe->cand_X[3 * c + q] + fe->u_full[3 * (size_t)fe->cand_node[c] + q];
            kb__fe_indenter_eval(ind, x, &phi, g, NULL);
            if (phi < 0 && ensure_block(fe, c) != 0) {
                rc = kb_error_set(err, KB_EFAIL, __FILE__, __LINE__, "FE full: out of memory");
                break;
            }
        }
        if (rc != KB_OK)
            break;
        long N = n + 3 * fe->nb;
        kb_free(R);
        kb_free(dx);
        R = kb_malloc(sizeof(double) * (size_t)N * 6);
        dx = kb_malloc(sizeof(double) * (size_t)N * 6);
        if (!R || !dx) {
            rc = kb_error_set(err, KB_EFAIL, __FILE__, __LINE__, "FE full: out of memory");
            break;
        }
        T.n = 0;
        r = full_residual(fe, ind, uf, R, &T, 0, NULL);
        if (r < 0) {
            reason = KB_FE_DIVERGED;
            break;
        }
        if (r <= fe->opt.force_tolerance_N) {
            reason = KB_FE_CONVERGED;
            break;
        }
        if (it >= fe->opt.max_iterations)
            break;
        it++;
        fe->stats.newton_iterations++;
        for (long i = 0; i < N; i++)
            R[i] = -R[i];
        if (umf_solve(&T, N, R, dx, 1) != 0) {
            reason = KB_FE_LINEAR_SOLVE_FAILED;
            break;
        }
        fe->stats.sparse_factorizations++;
        for (long i = 0; i < n; i++)
            uf[i] += dx[i];
        for (int b = 0; b < 3 * fe->nb; b++)
            fe->z[b] += dx[n + b];
    }
    if (rc == KB_OK) {
        res->reason = reason;
        res->iterations = it;
        res->residual_N = r;
        long N = n + 3 * fe->nb;
        int nplel = 0;
        T.n = 0;
        full_residual(fe, ind, uf, R, &T, 1, &nplel);
        res->plastic_elements = nplel;
        double F[3] = {0, 0, 0}, M[3] = {0, 0, 0};
        for (int b = 0; b < fe->nb; b++) {
            const kb__fe_contact_eval *ce = &fe->ce[b];
            const double *f = fe->z + 3 * b;
            double mx[3];
            kb__v_cross(mx, ce->x, f);
            kb__v_add(F, F, f);
            kb__v_add(M, M, mx);
            int reg = fe->cand_region[fe->blocks[b].cand];
            kb__v_add(res->force_region_N[reg], res->force_region_N[reg], f);
            if (ce->active && ce->pressure > 0) {
                res->contact_nodes++;
                res->peak_pressure_MPa = fmax(res->peak_pressure_MPa, ce->pressure);
            }
            res->max_penetration_mm = fmax(res->max_penetration_mm, -ce->gap);
        }
        memcpy(res->force_N, F, sizeof F);
        memcpy(res->moment_Nmm, M, sizeof M);
        fe->u_full_valid = 1;
        res->contact_area_mm2 = full_contact_area(fe, ind, &rc, err);
        res->uncovered_penetration_mm = kb__fe_uncovered_penetration(fe, ind);
        if (fe->opt.compute_derivative && reason == KB_FE_CONVERGED && fe->nb > 0) {
            memset(R, 0, sizeof(double) * (size_t)N * 6);
            for (int b = 0; b < fe->nb; b++)
                if (fe->ce[b].active)
                    for (int q = 0; q < 3; q++)
                        for (int c = 0; c < 6; c++)
                            R[(size_t)c * N + n + 3 * b + q] = -fe->ce[b].Dq[6 * q + c];
            if (umf_solve(&T, N, R, dx, 6) != 0) {
                res->reason = KB_FE_LINEAR_SOLVE_FAILED;
            } else {
                double dW[36] = {0};
                for (int b = 0; b < fe->nb; b++) {
                    if (!fe->ce[b].active)
                        continue;
                    int c = fe->blocks[b].cand;
                    double Xs[9], Fs[9];
                    kb__skew(Xs, fe->ce[b].x);
                    kb__skew(Fs, fe->z + 3 * b);
                    for (int q = 0; q < 6; q++) {
                        const double *col = dx + (size_t)q * N;
                        double df[3], du[3], a[3], bb[3];
                        for (int s = 0; s < 3; s++) {
                            df[s] = col[n + 3 * b + s];
                            long d = fe->cand_dof[3 * (size_t)c + s];
                            du[s] = d >= 0 ? col[d] : 0.0;
                        }
                        kb__m_mul_v(a, Xs, df);
                        kb__m_mul_v(bb, Fs, du);
                        for (int s = 0; s < 3; s++) {
                            dW[6 * s + q] += df[s];
                            dW[6 * (3 + s) + q] += a[s] - bb[s];
                        }
                    }
                }
                memcpy(res->dwrench, dW, sizeof dW);
            }
        }
        fe->u_full_valid = 1;
    }
    tri_free(&T);
    kb_free(R);
    kb_free(dx);
    kb_free(uf);
    return rc;
}
