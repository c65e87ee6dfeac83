/* kb_fe_hertz.c - the Hertz verification problem of the FE insert's solver
 * (kb_fe_hertz_run in kb_fe.h), shared by kneebench verify, test_fe and
 * bench_fe. */
#include <math.h>
#include <string.h>

#include "kb_fe.h"
#include "kb_log.h"
#include "kb_util.h"
#include "kb_vec.h"

static int sphere_distance(void *ctx, const double x[3], double *phi, double g[3], double H[9])
{
    const double R = *(const double *)ctx;
    double r = sqrt(x[0] * x[0] + x[1] * x[1] + x[2] * x[2]);
    *phi = r - R;
    for (int i = 0; i < 3; i++)
        g[i] = x[i] / r;
    if (H)
        for (int i = 0; i < 3; i++)
            for (int j = 0; j < 3; j++)
                H[3 * i + j] = ((i == j) - g[i] * g[j]) / r;
    return 1;
}

int kb_fe_hertz_run(double load_N, double refinement, kb_fe_hertz *out, kb_error *err)
{
    memset(out, 0, sizeof *out);
    KB_CHECK(err, refinement > 0 && load_N > 0, KB_EINPUT,
             "Hertz check: refinement %g, load %g N, expected both > 0", refinement, load_N);
    const double R = 20.0, E = 600.0, nu = 0.45;
    out->load_N = load_N;
    out->radius_mm = R;
    out->youngs_modulus_MPa = E;
    out->poisson_ratio = nu;
    /* the mesh follows the contact radius of the load (a guess for the mesh
     * only: the solve finds the approach) */
    const double a_mesh = cbrt(3.0 * load_N * R * (1 - nu * nu) / (4.0 * E));
    const double k = refinement, L = 120, h = 0.65 * a_mesh / k, g = pow(2.56, 1.0 / k), hc = 80.0 / k;
    const double z1 = 1.3 * a_mesh;
    kb_fe_axis ax[3] = {{0, L, 0, z1, h, hc, g}, {0, L, 0, z1, h, hc, g}, {-L, 0, -z1, 0, h, hc, g}};
    kb_fe_mesh mesh;
    KB_CALL(kb_fe_mesh_block(ax, &mesh, err));
    for (size_t v = 0; v < mesh.n_nodes; v++) { /* the two symmetry planes */
        if (mesh.nodes[3 * v] == 0)
            mesh.fixed[3 * v] = 1;
        if (mesh.nodes[3 * v + 1] == 0)
            mesh.fixed[3 * v + 1] = 1;
    }
    kb_fe_material mat = {E, nu, 0.0, 0.0};
    kb_fe_options o;
    kb_fe_options_default(&o);
    o.friction = 0.0;
    kb_fe *fe = NULL;
    double t0 = kb_now();
    int rc = kb_fe_create(&mesh, &mat, &o, &fe, err);
    kb_fe_mesh_free(&mesh);
    KB_CALL(rc);
    out->setup_s = kb_now() - t0;
    kb_fe_stats st;
    kb_fe_get_stats(fe, &st);
    out->unknowns = st.unknowns;
    out->element_mm = h;
    kb_fe_indenter ind;
    memset(&ind, 0, sizeof ind);
    ind.distance = sphere_distance;
    ind.ctx = (void *)&R;
    ind.has_hessian = 1;
    ind.rotation[0] = ind.rotation[4] = ind.rotation[8] = 1.0;
    ind.translation[2] = R; /* touching at the origin */
    const double down[3] = {0, 0, -1};
    kb_fe_result res;
    double s = 0.0;
    t0 = kb_now();
    rc = kb_fe_solve_load(fe, &ind, down, 0.25 * load_N, &s, &res, err);
    out->solve_s = kb_now() - t0;
    kb_fe_fields fl;
    if (rc == KB_OK && res.reason == KB_FE_CONVERGED && (rc = kb_fe_fields_get(fe, &fl, err)) == KB_OK) {
        const kb_fe_mesh *m = kb_fe_get_mesh(fe);
        for (size_t e = 0; e < m->n_elements; e++)
            out->peak_von_mises_MPa = fmax(out->peak_von_mises_MPa, fl.von_mises[e]);
    }
    kb_fe_destroy(&fe);
    KB_CALL(rc);
    KB_CHECK(err, res.reason == KB_FE_CONVERGED, KB_EFAIL, "Hertz check: the FE solve did not reach "
             "the load (%s)", kb_fe_reason_name(res.reason));
    out->force_N = -4.0 * res.force_N[2]; /* the quarter model carries a quarter of it */
    out->approach_mm = s;
    out->peak_pressure_MPa = res.peak_pressure_MPa;
    out->contact_area_mm2 = 4.0 * res.contact_area_mm2;
    out->stiffness_N_per_mm = 4.0 * res.dwrench[2 * 6 + 2];
    return KB_OK;
}
