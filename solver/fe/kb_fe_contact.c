/* kb_fe_contact.c - the rigid indenter and the contact law of one surface
 * node: augmented-Lagrangian normal contact (Alart-Curnier form) and
 * regularised Coulomb friction against the slip since the reference step,
 * with the derivatives the condensed Newton and the wrench derivative need. */
#include <math.h>
#include <string.h>

#include "kb_fe_internal.h"
#include "kb_vec.h"

/* ------------------------------------------------------------ indenter */

static int femur_distance(void *ctx, const double x[3], double *phi, double grad[3], double hess[9])
{
    return kb_distance_eval((const kb_distance_field *)ctx, x, phi, grad, hess);
}

void kb_fe_femur_indenter(const kb_implant *implant, const double R[9], const double t_tibia[3],
                          kb_fe_indenter *out)
{
    memset(out, 0, sizeof *out);
    out->distance = femur_distance;
    out->ctx = implant->femur_distance;
    out->has_hessian = 1;
    memcpy(out->rotation, R, 9 * sizeof(double));
    const double *C = implant->landmarks.rotation_centre;
    double RC[3];
    kb__m_mul_v(RC, R, C);
    for (int i = 0; i < 3; i++)
        out->translation[i] = C[i] - RC[i] - t_tibia[i];
}

void kb__fe_indenter_eval(const kb_fe_indenter *ind, const double x[3], double *phi, double g[3],
                          double H[9])
{
    double d[3], xb[3], gb[3], Hb[9];
    kb__v_sub(d, x, ind->translation);
    kb__mt_mul_v(xb, ind->rotation, d);
    ind->distance(ind->ctx, xb, phi, gb, ind->has_hessian ? Hb : NULL);
    if (H && !ind->has_hessian) {
        const double h = 1e-5;
        for (int j = 0; j < 3; j++) {
            double p[3], m[3], gp[3], gm[3], f;
            memcpy(p, xb, sizeof p);
            memcpy(m, xb, sizeof m);
            p[j] += h;
            m[j] -= h;
            ind->distance(ind->ctx, p, &f, gp, NULL);
            ind->distance(ind->ctx, m, &f, gm, NULL);
            for (int i = 0; i < 3; i++)
                Hb[3 * i + j] = (gp[i] - gm[i]) / (2 * h);
        }
    }
    kb__m_mul_v(g, ind->rotation, gb);
    if (H) {
        double RH[9];
        kb__m_mul(RH, ind->rotation, Hb);
        for (int i = 0; i < 3; i++)
            for (int j = 0; j < 3; j++)
                H[3 * i + j] = RH[3 * i] * ind->rotation[3 * j] + RH[3 * i + 1] * ind->rotation[3 * j + 1] +
                               RH[3 * i + 2] * ind->rotation[3 * j + 2];
    }
}

void kb__fe_slip_reference(const kb_fe *fe, const kb_fe_indenter *ind, int c, double y[3])
{
    kb__m_mul_v(y, ind->rotation, fe->ref_xi + 3 * (size_t)c);
    kb__v_add(y, y, ind->translation);
}

/* ------------------------------------------------------------ law */

static void inactive(const double F[3], kb__fe_contact_eval *ce)
{
    ce->active = 0;
    ce->pressure = 0.0;
    memcpy(ce->R, F, 3 * sizeof(double));
    memset(ce->DF, 0, sizeof ce->DF);
    ce->DF[0] = ce->DF[4] = ce->DF[8] = 1.0;
    memset(ce->Dx, 0, sizeof ce->Dx);
    memset(ce->Dq, 0, sizeof ce->Dq);
}

/* O (3 x nc) = A (3 x 3) B (3 x nc), row-major */
static void mul3(double *O, const double A[9], const double *B, int nc)
{
    for (int i = 0; i < 3; i++)
        for (int c = 0; c < nc; c++)
            O[nc * i + c] = A[3 * i] * B[c] + A[3 * i + 1] * B[nc + c] + A[3 * i + 2] * B[2 * nc + c];
}

/* Coulomb friction regularised over the slip es (C2): the traction
 * t = -mu lambda g(|s|/es) s/|s| with g(r) = 1 - (1 - r)^3 below r = 1 and 1
 * beyond, i.e. an elastic stick of stiffness 3 mu lambda / es that reaches
 * full sliding friction mu lambda exactly at the slip es, smoothly (g' and
 * g'' vanish there). Because it is exactly saturated beyond es, a committed
 * state keeps its friction when the commit keeps each node's tangential slip,
 * capped at es, as the next step's reference (kb_fe_commit). Writes t,
 * dt/dlambda and Ts = dt/ds (3 x 3 row-major). */
static void friction_traction(double mu, double lam, double es, const double st[3], double t[3],
                              double dtdl[3], double Ts[9])
{
    double sn = kb__v_norm(st), r = sn / es;
    if (r < 1.0) {
        /* g(r) / r = 3 - 3 r + r^2, smooth at r = 0 */
        double q = 3.0 - 3.0 * r + r * r, dq = 2.0 * r - 3.0, c = -mu * lam / es;
        for (int i = 0; i < 3; i++) {
            dtdl[i] = -mu / es * q * st[i];
            t[i] = lam * dtdl[i];
            for (int j = 0; j < 3; j++)
                Ts[3 * i + j] = c * (q * (i == j) + (sn > 0 ? dq * st[i] * st[j] / (sn * es) : 0.0));
        }
    } else {
        double c = -mu * lam / sn;
        for (int i = 0; i < 3; i++) {
            dtdl[i] = -mu * st[i] / sn;
            t[i] = lam * dtdl[i];
            for (int j = 0; j < 3; j++)
                Ts[3 * i + j] = c * ((i == j) - st[i] * st[j] / (sn * sn));
        }
    }
}

void kb__fe_contact_law(const kb_fe *fe, const kb_fe_indenter *ind, int cand, const double x[3],
                        const double F[3], const double y[3], int want_q, kb__fe_contact_eval *ce)
{
    double A = fe->cand_area[cand], eps = fe->cand_eps[cand];
    double mu = fe->opt.friction, es = KB__FE_SLIP_SATURATION * fe->opt.slip_regularization_mm;
    double phi, gT[3], H[9];
    kb__fe_indenter_eval(ind, x, &phi, gT, H);
    memcpy(ce->x, x, sizeof ce->x);
    ce->gap = phi;
    double gn = kb__v_norm(gT);
    if (!(gn > 1e-12) || !isfinite(phi)) {
        memset(ce->normal, 0, sizeof ce->normal);
        inactive(F, ce);
        return;
    }
    double n[3];
    kb__v_scale(n, gT, 1.0 / gn);
    memcpy(ce->normal, n, sizeof n);
    double nF = kb__v_dot(n, F);
    double lam = nF / A;
    if (!(lam - eps * phi > 0.0)) {
        inactive(F, ce);
        return;
    }
    ce->active = 1;
    ce->pressure = lam;

    double P[9];
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++)
            P[3 * i + j] = (i == j) - n[i] * n[j];
    double s[3], st[3];
    kb__v_sub(s, x, y);
    double ns = kb__v_dot(n, s);
    for (int i = 0; i < 3; i++)
        st[i] = s[i] - ns * n[i];
    double t[3] = {0, 0, 0}, dtdl[3] = {0, 0, 0}, Ts[9] = {0};
    if (mu > 0.0)
        friction_traction(mu, lam, es, st, t, dtdl, Ts);
    for (int i = 0; i < 3; i++)
        ce->R[i] = F[i] - nF * n[i] - A * t[i] - A * eps * phi * n[i];
    /* dR/dF = P - dt/dlambda n^T */
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++)
            ce->DF[3 * i + j] = P[3 * i + j] - dtdl[i] * n[j];
    /* dR/dn, dR/dg, dR/ds at fixed F */
    double dRdn[9], dRds[9], dRdg[3];
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++) {
            double v = -(n[i] * F[j] + (i == j) * nF) - dtdl[i] * F[j] - A * eps * phi * (i == j);
            /* + A Ts (ns I + n s^T) */
            double w = 0.0;
            for (int k = 0; k < 3; k++)
                w += Ts[3 * i + k] * (ns * (k == j) + n[k] * s[j]);
            dRdn[3 * i + j] = v + A * w;
        }
    for (int i = 0; i < 3; i++) {
        dRdg[i] = -A * eps * n[i];
        for (int j = 0; j < 3; j++) {
            double w = 0.0;
            for (int k = 0; k < 3; k++)
                w += Ts[3 * i + k] * P[3 * k + j];
            dRds[3 * i + j] = -A * w;
        }
    }
    /* dn/dx = P H / |g| */
    double Nx[9];
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++) {
            double w = 0.0;
            for (int k = 0; k < 3; k++)
                w += P[3 * i + k] * H[3 * k + j];
            Nx[3 * i + j] = w / gn;
        }
    double tmp[9];
    mul3(tmp, dRdn, Nx, 3);
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++)
            ce->Dx[3 * i + j] = tmp[3 * i + j] + dRdg[i] * gT[j] + dRds[3 * i + j];
    if (!want_q) {
        memset(ce->Dq, 0, sizeof ce->Dq);
        return;
    }
    /* pose derivatives (twist dt, dtheta about the T origin) */
    double dn[18], dg[6], dsq[18];
    double X[9], Nn[9], NxX[9];
    kb__skew(X, x);
    kb__skew(Nn, n);
    kb__m_mul(NxX, Nx, X);
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++) {
            dn[6 * i + j] = -Nx[3 * i + j];
            dn[6 * i + 3 + j] = -Nn[3 * i + j] + NxX[3 * i + j];
        }
    double xg[3];
    kb__v_cross(xg, x, gT);
    for (int j = 0; j < 3; j++) {
        dg[j] = -gT[j];
        dg[3 + j] = -xg[j];
    }
    double Y[9];
    kb__skew(Y, y);
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++) {
            dsq[6 * i + j] = -(double)(i == j);
            dsq[6 * i + 3 + j] = Y[3 * i + j];
        }
    double a[18], b[18];
    mul3(a, dRdn, dn, 6);
    mul3(b, dRds, dsq, 6);
    for (int i = 0; i < 3; i++)
        for (int c = 0; c < 6; c++)
            ce->Dq[6 * i + c] = a[6 * i + c] + dRdg[i] * dg[c] + b[6 * i + c];
}

/* ------------------------------------------------------------ area */

double kb__fe_sampled_contact_area(const kb_fe *fe, const kb_fe_indenter *ind, const double *x,
                                 const double *p, double *share)
{
    const kb_fe_mesh *m = &fe->mesh;
    const int ns = KB__FE_AREA_SAMPLES;
    static const double nat[4][2] = {{-1, -1}, {1, -1}, {1, 1}, {-1, 1}};
    memset(share, 0, sizeof(double) * (size_t)fe->m);
    double total = 0.0;
    for (size_t f = 0; f < m->n_faces; f++) {
        if (m->face_contact && !m->face_contact[f])
            continue;
        int c[4], loaded = 0;
        for (int a = 0; a < 4; a++) {
            c[a] = fe->node_cand[m->faces[4 * f + a]];
            loaded += p[c[a]] > 0.0;
        }
        if (!loaded)
            continue;
        for (int q = 0; q < ns * ns; q++) {
            double xi = -1.0 + (2.0 * (q % ns) + 1.0) / ns, eta = -1.0 + (2.0 * (q / ns) + 1.0) / ns;
            double dxi[3] = {0, 0, 0}, deta[3] = {0, 0, 0}, N[4], xq[3] = {0, 0, 0};
            for (int a = 0; a < 4; a++) {
                const double *X = fe->cand_X + 3 * (size_t)c[a], *xa = x + 3 * (size_t)c[a];
                N[a] = 0.25 * (1 + xi * nat[a][0]) * (1 + eta * nat[a][1]);
                double dNx = 0.25 * nat[a][0] * (1 + eta * nat[a][1]);
                double dNe = 0.25 * nat[a][1] * (1 + xi * nat[a][0]);
                for (int r = 0; r < 3; r++) {
                    dxi[r] += dNx * X[r];
                    deta[r] += dNe * X[r];
                    xq[r] += N[a] * xa[r];
                }
            }
            double phi, g[3];
            kb__fe_indenter_eval(ind, xq, &phi, g, NULL);
            if (!(phi <= KB__FE_AREA_GAP_MM))
                continue;
            double cr[3];
            kb__v_cross(cr, dxi, deta);
            double dA = kb__v_norm(cr) * 4.0 / (ns * ns), wsum = 0.0;
            for (int a = 0; a < 4; a++)
                wsum += p[c[a]] > 0.0 ? N[a] : 0.0;
            for (int a = 0; a < 4; a++)
                if (p[c[a]] > 0.0)
                    share[c[a]] += dA * N[a] / wsum;
            total += dA;
        }
    }
    return total;
}
