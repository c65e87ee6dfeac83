/* kb_fe_element.c - the material point (J2 radial return) and the 8-node
 * mean-dilatation (B-bar) hexahedron of the deformable insert. */
#include <math.h>
#include <string.h>

#include "kb_fe_internal.h"

/* ------------------------------------------------------------ material */

void kb_fe_material_from_study(const kb_study *study, kb_fe_material *out)
{
    out->youngs_modulus_MPa = study->materials.pe_youngs_modulus_MPa;
    out->poisson_ratio = study->materials.pe_poisson_ratio;
    out->yield_stress_MPa = study->materials.pe_yield_stress_MPa;
    out->tangent_modulus_MPa = study->materials.pe_tangent_modulus_MPa;
}

int kb_fe_material_check(const kb_fe_material *m, kb_error *err)
{
    KB_CHECK(err, isfinite(m->youngs_modulus_MPa) && m->youngs_modulus_MPa > 0, KB_EINPUT,
             "FE material: youngs_modulus_MPa %g: expected > 0", m->youngs_modulus_MPa);
    KB_CHECK(err, m->poisson_ratio >= 0 && m->poisson_ratio < 0.5, KB_EINPUT,
             "FE material: poisson_ratio %g: expected in [0, 0.5)", m->poisson_ratio);
    if (m->yield_stress_MPa > 0) {
        KB_CHECK(err, isfinite(m->yield_stress_MPa), KB_EINPUT,
                 "FE material: yield_stress_MPa %g: expected finite", m->yield_stress_MPa);
        KB_CHECK(err, m->tangent_modulus_MPa >= 0 && m->tangent_modulus_MPa < m->youngs_modulus_MPa,
                 KB_EINPUT, "FE material: tangent_modulus_MPa %g: expected in [0, E = %g)",
                 m->tangent_modulus_MPa, m->youngs_modulus_MPa);
    }
    return KB_OK;
}

static void lame(const kb_fe_material *m, double *G, double *K)
{
    double E = m->youngs_modulus_MPa, nu = m->poisson_ratio;
    *G = E / (2.0 * (1.0 + nu));
    *K = E / (3.0 * (1.0 - 2.0 * nu));
}

static double hardening(const kb_fe_material *m)
{
    double E = m->youngs_modulus_MPa, Et = m->tangent_modulus_MPa;
    return E * Et / (E - Et);
}

void kb__fe_elastic_matrix(const kb_fe_material *m, double D[36])
{
    double G, K;
    lame(m, &G, &K);
    memset(D, 0, 36 * sizeof(double));
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++)
            D[6 * i + j] = K + 2.0 * G * ((i == j) - 1.0 / 3.0);
    for (int i = 3; i < 6; i++)
        D[6 * i + i] = G;
}

double kb_fe_von_mises(const double s[6])
{
    double p = (s[0] + s[1] + s[2]) / 3.0;
    double a = s[0] - p, b = s[1] - p, c = s[2] - p;
    double j2 = 0.5 * (a * a + b * b + c * c) + s[3] * s[3] + s[4] * s[4] + s[5] * s[5];
    return sqrt(3.0 * j2);
}

int kb_fe_material_update(const kb_fe_material *m, const double strain[6],
                          const kb_fe_point_state *committed, double stress[6], double tangent[36],
                          kb_fe_point_state *updated)
{
    double G, K;
    lame(m, &G, &K);
    double ee[6];
    for (int i = 0; i < 6; i++)
        ee[i] = strain[i] - committed->plastic_strain[i];
    double tr = ee[0] + ee[1] + ee[2];
    /* trial deviatoric stress as a tensor (shear components are tensor ones) */
    double s[6];
    for (int i = 0; i < 3; i++)
        s[i] = 2.0 * G * (ee[i] - tr / 3.0);
    for (int i = 3; i < 6; i++)
        s[i] = G * ee[i];
    double snorm = sqrt(s[0] * s[0] + s[1] * s[1] + s[2] * s[2] +
                        2.0 * (s[3] * s[3] + s[4] * s[4] + s[5] * s[5]));
    double q_trial = sqrt(1.5) * snorm;
    double H = 0.0, sy = INFINITY;
    if (m->yield_stress_MPa > 0) {
        H = hardening(m);
        sy = m->yield_stress_MPa + H * committed->eqps;
    }
    double f = q_trial - sy;
    if (!(f > 1e-12 * (m->yield_stress_MPa > 0 ? m->yield_stress_MPa : 1.0))) {
        for (int i = 0; i < 6; i++)
            stress[i] = s[i] + (i < 3 ? K * tr : 0.0);
        if (tangent)
            kb__fe_elastic_matrix(m, tangent);
        if (updated)
            *updated = *committed;
        return 0;
    }
    double dgam = f / (3.0 * G + H);
    double nhat[6];
    for (int i = 0; i < 6; i++)
        nhat[i] = s[i] / snorm;
    double shrink = 2.0 * G * dgam * sqrt(1.5);
    for (int i = 0; i < 6; i++)
        stress[i] = s[i] - shrink * nhat[i] + (i < 3 ? K * tr : 0.0);
    if (updated) {
        *updated = *committed;
        for (int i = 0; i < 6; i++)
            updated->plastic_strain[i] += dgam * sqrt(1.5) * nhat[i] * (i < 3 ? 1.0 : 2.0);
        updated->eqps += dgam;
    }
    if (tangent) {
        double theta = 1.0 - 3.0 * G * dgam / q_trial;
        double theta_bar = 1.0 / (1.0 + H / (3.0 * G)) - (1.0 - theta);
        for (int i = 0; i < 6; i++)
            for (int j = 0; j < 6; j++) {
                double idev = 0.0;
                if (i < 3 && j < 3)
                    idev = (i == j) - 1.0 / 3.0;
                else if (i == j)
                    idev = 0.5;
                double mm = (i < 3 && j < 3) ? 1.0 : 0.0;
                tangent[6 * i + j] = K * mm + 2.0 * G * theta * idev -
                                     2.0 * G * theta_bar * nhat[i] * nhat[j];
            }
    }
    return 1;
}

/* ------------------------------------------------------------ hexahedron */

static const double hex_nat[8][3] = {{-1, -1, -1}, {1, -1, -1}, {1, 1, -1}, {-1, 1, -1},
                                     {-1, -1, 1},  {1, -1, 1},  {1, 1, 1},  {-1, 1, 1}};

int kb__fe_hex_setup(const double X[24], kb__fe_hex_geom *g)
{
    const double gp = 1.0 / sqrt(3.0);
    g->volume = 0.0;
    memset(g->mean_dN, 0, sizeof g->mean_dN);
    for (int q = 0; q < 8; q++) {
        double xi = (q & 1 ? gp : -gp), eta = (q & 2 ? gp : -gp), zeta = (q & 4 ? gp : -gp);
        double dNn[8][3];
        for (int a = 0; a < 8; a++) {
            double ax = hex_nat[a][0], ay = hex_nat[a][1], az = hex_nat[a][2];
            dNn[a][0] = 0.125 * ax * (1 + eta * ay) * (1 + zeta * az);
            dNn[a][1] = 0.125 * ay * (1 + xi * ax) * (1 + zeta * az);
            dNn[a][2] = 0.125 * az * (1 + xi * ax) * (1 + eta * ay);
        }
        double Jm[3][3] = {{0}};
        for (int a = 0; a < 8; a++)
            for (int i = 0; i < 3; i++)
                for (int j = 0; j < 3; j++)
                    Jm[i][j] += X[3 * a + i] * dNn[a][j];
        double det = Jm[0][0] * (Jm[1][1] * Jm[2][2] - Jm[1][2] * Jm[2][1]) -
                     Jm[0][1] * (Jm[1][0] * Jm[2][2] - Jm[1][2] * Jm[2][0]) +
                     Jm[0][2] * (Jm[1][0] * Jm[2][1] - Jm[1][1] * Jm[2][0]);
        if (!(det > 0))
            return -1;
        double inv[3][3];
        inv[0][0] = (Jm[1][1] * Jm[2][2] - Jm[1][2] * Jm[2][1]) / det;
        inv[0][1] = (Jm[0][2] * Jm[2][1] - Jm[0][1] * Jm[2][2]) / det;
        inv[0][2] = (Jm[0][1] * Jm[1][2] - Jm[0][2] * Jm[1][1]) / det;
        inv[1][0] = (Jm[1][2] * Jm[2][0] - Jm[1][0] * Jm[2][2]) / det;
        inv[1][1] = (Jm[0][0] * Jm[2][2] - Jm[0][2] * Jm[2][0]) / det;
        inv[1][2] = (Jm[0][2] * Jm[1][0] - Jm[0][0] * Jm[1][2]) / det;
        inv[2][0] = (Jm[1][0] * Jm[2][1] - Jm[1][1] * Jm[2][0]) / det;
        inv[2][1] = (Jm[0][1] * Jm[2][0] - Jm[0][0] * Jm[2][1]) / det;
        inv[2][2] = (Jm[0][0] * Jm[1][1] - Jm[0][1] * Jm[1][0]) / det;
        /* dN/dx_i = sum_j dN/dxi_j (J^-1)_ji */
        for (int a = 0; a < 8; a++)
            for (int i = 0; i < 3; i++)
                g->dN[q][a][i] = dNn[a][0] * inv[0][i] + dNn[a][1] * inv[1][i] + dNn[a][2] * inv[2][i];
        g->wdet[q] = det; /* Gauss weights are 1 */
        g->volume += det;
        for (int a = 0; a < 8; a++)
            for (int i = 0; i < 3; i++)
                g->mean_dN[a][i] += det * g->dN[q][a][i];
    }
    for (int a = 0; a < 8; a++)
        for (int i = 0; i < 3; i++)
            g->mean_dN[a][i] /= g->volume;
    return 0;
}

void kb__fe_hex_strain(const kb__fe_hex_geom *g, int q, const double u[24], double e[6])
{
    double gr[3][3] = {{0}}; /* du_i/dx_j */
    double div_bar = 0.0;
    for (int a = 0; a < 8; a++) {
        const double *d = g->dN[q][a], *u_a = u + 3 * a;
        for (int i = 0; i < 3; i++)
            for (int j = 0; j < 3; j++)
                gr[i][j] += u_a[i] * d[j];
        div_bar += u_a[0] * g->mean_dN[a][0] + u_a[1] * g->mean_dN[a][1] + u_a[2] * g->mean_dN[a][2];
    }
    double corr = (div_bar - (gr[0][0] + gr[1][1] + gr[2][2])) / 3.0;
    e[0] = gr[0][0] + corr;
    e[1] = gr[1][1] + corr;
    e[2] = gr[2][2] + corr;
    e[3] = gr[0][1] + gr[1][0];
    e[4] = gr[1][2] + gr[2][1];
    e[5] = gr[0][2] + gr[2][0];
}

void kb__fe_hex_bbar(const kb__fe_hex_geom *g, int q, double B[144])
{
    memset(B, 0, 144 * sizeof(double));
    for (int a = 0; a < 8; a++) {
        const double *b = g->dN[q][a], *m = g->mean_dN[a];
        int c = 3 * a;
        for (int r = 0; r < 3; r++)
            for (int j = 0; j < 3; j++)
                B[24 * r + c + j] = (r == j ? b[j] : 0.0) + (m[j] - b[j]) / 3.0;
        B[24 * 3 + c + 0] = b[1];
        B[24 * 3 + c + 1] = b[0];
        B[24 * 4 + c + 1] = b[2];
        B[24 * 4 + c + 2] = b[1];
        B[24 * 5 + c + 0] = b[2];
        B[24 * 5 + c + 2] = b[0];
    }
}

/* K += w B^T M B for a 6 x 6 M. */
static void add_btmb(const double B[144], const double M[36], double w, double K[576])
{
    double MB[144];
    for (int i = 0; i < 6; i++)
        for (int c = 0; c < 24; c++) {
            double s = 0.0;
            for (int k = 0; k < 6; k++)
                s += M[6 * i + k] * B[24 * k + c];
            MB[24 * i + c] = w * s;
        }
    for (int r = 0; r < 24; r++)
        for (int c = 0; c < 24; c++) {
            double s = 0.0;
            for (int k = 0; k < 6; k++)
                s += B[24 * k + r] * MB[24 * k + c];
            K[24 * r + c] += s;
        }
}

/* f += w B^T s. */
static void add_bts(const double B[144], const double s[6], double w, double f[24])
{
    for (int c = 0; c < 24; c++) {
        double v = 0.0;
        for (int k = 0; k < 6; k++)
            v += B[24 * k + c] * s[k];
        f[c] += w * v;
    }
}

void kb__fe_hex_elastic_stiffness(const kb__fe_hex_geom *g, const double D[36], double K[576])
{
    memset(K, 0, 576 * sizeof(double));
    double B[144];
    for (int q = 0; q < 8; q++) {
        kb__fe_hex_bbar(g, q, B);
        add_btmb(B, D, g->wdet[q], K);
    }
}

int kb_fe_hex_response(const double X[24], const double u[24], const kb_fe_material *m,
                       const kb_fe_point_state committed[8], double f[24], double K[576],
                       kb_fe_point_state updated[8])
{
    kb__fe_hex_geom g;
    if (kb__fe_hex_setup(X, &g) != 0)
        return -1;
    if (f)
        memset(f, 0, 24 * sizeof(double));
    if (K)
        memset(K, 0, 576 * sizeof(double));
    int n_plastic = 0;
    double B[144];
    for (int q = 0; q < 8; q++) {
        double e[6], s[6], Dt[36];
        kb__fe_hex_strain(&g, q, u, e);
        kb_fe_point_state zero = {{0}, 0};
        const kb_fe_point_state *c = committed ? &committed[q] : &zero;
        n_plastic += kb_fe_material_update(m, e, c, s, K ? Dt : NULL, updated ? &updated[q] : NULL);
        kb__fe_hex_bbar(&g, q, B);
        if (f)
            add_bts(B, s, g.wdet[q], f);
        if (K)
            add_btmb(B, Dt, g.wdet[q], K);
    }
    return n_plastic;
}

int kb__fe_hex_plastic(const kb__fe_hex_geom *g, const double u[24], const kb_fe_material *m,
                       const double D[36], const kb_fe_point_state committed[8], double gamma[24],
                       double dK[576], kb_fe_point_state updated[8], double *max_von_mises)
{
    memset(gamma, 0, 24 * sizeof(double));
    if (dK)
        memset(dK, 0, 576 * sizeof(double));
    int n_plastic = 0;
    double vm_max = 0.0, B[144];
    for (int q = 0; q < 8; q++) {
        double e[6], s[6], Dt[36];
        kb__fe_hex_strain(g, q, u, e);
        int pl = kb_fe_material_update(m, e, &committed[q], s, dK ? Dt : NULL,
                                       updated ? &updated[q] : NULL);
        double vm = kb_fe_von_mises(s);
        if (vm > vm_max)
            vm_max = vm;
        if (!pl)
            continue;
        n_plastic++;
        /* sigma - sigma_trial = sigma - D (eps - eps_p^n) */
        double ee[6], st[6];
        for (int i = 0; i < 6; i++)
            ee[i] = e[i] - committed[q].plastic_strain[i];
        for (int i = 0; i < 6; i++) {
            double v = 0.0;
            for (int k = 0; k < 6; k++)
                v += D[6 * i + k] * ee[k];
            st[i] = s[i] - v;
        }
        kb__fe_hex_bbar(g, q, B);
        add_bts(B, st, g->wdet[q], gamma);
        if (dK) {
            for (int i = 0; i < 36; i++)
                Dt[i] -= D[i];
            add_btmb(B, Dt, g->wdet[q], dK);
        }
    }
    if (max_von_mises)
        *max_von_mises = vm_max;
    return n_plastic;
}

void kb__fe_hex_eigen_load(const kb__fe_hex_geom *g, const double D[36],
                           const kb_fe_point_state committed[8], double f[24])
{
    memset(f, 0, 24 * sizeof(double));
    double B[144];
    for (int q = 0; q < 8; q++) {
        const double *ep = committed[q].plastic_strain;
        if (ep[0] == 0 && ep[1] == 0 && ep[2] == 0 && ep[3] == 0 && ep[4] == 0 && ep[5] == 0)
            continue;
        double s[6];
        for (int i = 0; i < 6; i++) {
            double v = 0.0;
            for (int k = 0; k < 6; k++)
                v += D[6 * i + k] * ep[k];
            s[i] = v;
        }
        kb__fe_hex_bbar(g, q, B);
        add_bts(B, s, g->wdet[q], f);
    }
}
