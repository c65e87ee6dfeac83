/* kb_model_fe.c - the deformable mode of the knee model (solver.mode:
 * deformable): the tibiofemoral contact is the finite-element
 * insert of kb_fe.h instead of the elastic foundation.
 *
 * Per residual evaluation the FE insert is solved at the current femur pose
 * relative to the tibia (kb_fe_femur_indenter: x_T = R_f (x_F - C) + C - t)
 * and its contact wrench W = (F, M about the T origin, on the insert) enters
 * the residual as the rigid EF contact did: the tibia rows get F, the femur
 * rows the moment of -W about C along the two free rotation axes. Its 6 x 6
 * derivative D (with respect to a rigid motion of the indenter: dx = dt +
 * dtheta x x about the T origin) is chain-ruled to the 5 tibiofemoral
 * unknowns:
 *  - tibia translation dt_tibia moves the indenter by -dt_tibia:
 *    dW/dt_tibia = -D[:, 0:3];
 *  - a femur rotation domega about C (spatial axis w_vv or w_ie) is the
 *    twist dtheta = domega, dt = domega x (t - C) (C sits at C - t in T):
 *    dW/domega = D[:, 3:6] w + D[:, 0:3] (w x (t - C)).
 * The femur's moment about C (ground frame, C - t in T) is
 * M_C = -(M + (t - C) x F).
 * The FE solve depends only on the committed state and the pose (flexion,
 * vv, ie, t), so an evaluation at the pose of the last solve reuses it (the
 * patella columns of a finite-difference check, the clamp tests). */
#include <math.h>
#include <string.h>

#include "kb_log.h"
#include "kb_model_internal.h"
#include "kb_util.h"
#include "kb_vec.h"

struct kb__model_fe {
    kb_fe_mesh_options mesh;      /* FE mesh of the insert (zero = defaults) */
    kb_fe *solver;                /* built per cycle (kb__model_fe_begin_cycle) */
    /* the last solve: its pose key (flexion, vv, ie, t) and result */
    int have_result, have_derivative;
    double key[6];
    kb_fe_result res;
    kb_fe_contact_node *nodes;    /* stats.surface_nodes */
    size_t cap_nodes;
    double *node_pressure;        /* n_nodes scratch (per-triangle pressure) */
    kb_model_fe_info info;
    double fe_solve_s_before;     /* t_solve_s of the FE objects of earlier cycles */
    /* state fields of the last accepted step (kb_model_step_state) */
    int want_fields, fields_valid;
    float *face_von_mises, *face_eqps;   /* per insert contact triangle (pressure face) */
    float *volume_displacement, *volume_von_mises, *volume_eqps;
    double *column_von_mises, *column_eqps; /* per FE face: the largest through the thickness */
    kb_error err;                 /* a software error met inside an evaluation */
    int failed;
};

int kb__model_fe_create(kb_model *m, kb_error *err)
{
    m->fe = kb_calloc(1, sizeof *m->fe);
    KB_CHECK(err, m->fe, KB_EFAIL, "out of memory");
    m->fe->info.active = 1;
    m->fe->want_fields = 1;
    /* the study's mesh sizes (kb_model_set_fe_mesh may override them) */
    m->fe->mesh.contact_element_mm = m->study->solver.fe_contact_element_mm;
    m->fe->mesh.coarse_element_mm = m->study->solver.fe_coarse_element_mm;
    return KB_OK;
}

static void free_fields(kb__model_fe *f)
{
    kb_free(f->face_von_mises);
    kb_free(f->face_eqps);
    kb_free(f->volume_displacement);
    kb_free(f->volume_von_mises);
    kb_free(f->volume_eqps);
    kb_free(f->column_von_mises);
    kb_free(f->column_eqps);
    f->face_von_mises = f->face_eqps = f->volume_displacement = f->volume_von_mises = NULL;
    f->volume_eqps = NULL;
    f->column_von_mises = f->column_eqps = NULL;
    f->fields_valid = 0;
}

void kb__model_fe_destroy(kb_model *m)
{
    if (!m || !m->fe)
        return;
    kb_fe_destroy(&m->fe->solver);
    kb_free(m->fe->nodes);
    kb_free(m->fe->node_pressure);
    free_fields(m->fe);
    kb_free(m->fe);
    m->fe = NULL;
}

int kb_model_set_fe_mesh(kb_model *m, const kb_fe_mesh_options *mesh, kb_error *err)
{
    KB_CHECK(err, m && m->fe, KB_EINPUT,
             "kb_model_set_fe_mesh: the model is in rigid mode (solver.mode: rigid)");
    if (mesh)
        m->fe->mesh = *mesh;
    else
        memset(&m->fe->mesh, 0, sizeof m->fe->mesh);
    kb_fe_destroy(&m->fe->solver); /* rebuilt with this mesh by kb_model_set_cycle */
    m->fe->have_result = 0;
    return KB_OK;
}

void kb_model_set_fe_fields(kb_model *m, int on)
{
    if (m && m->fe)
        m->fe->want_fields = on != 0;
}

void kb_model_insert_volume(const kb_model *m, kb_state_volume *out)
{
    memset(out, 0, sizeof *out);
    if (!m->fe || !m->fe->solver)
        return;
    const kb_fe_mesh *mesh = kb_fe_get_mesh(m->fe->solver);
    out->n_nodes = mesh->n_nodes;
    out->n_elements = mesh->n_elements;
    out->nodes = mesh->nodes;
    out->hexahedra = mesh->elements;
}

void kb_model_get_fe_info(const kb_model *m, kb_model_fe_info *out)
{
    memset(out, 0, sizeof *out);
    if (!m->fe)
        return;
    *out = m->fe->info;
    if (m->fe->solver)
        kb_fe_get_stats(m->fe->solver, &out->fe);
}

/* The first step starts from the neutral pose, where the Newton needs
 * continuation (hundreds of iterations, each an FE solve here: ~40 s for
 * the default insert). The elastic-foundation model's solution of the first
 * step is within a few per cent of the deformable one, so a cycle that
 * starts at extension (no flexion ramp, kb_model_solve.c) starts from it:
 * a rigid-mode model solves step 0 (well under a second) and its pose
 * becomes the initial guess. A cycle that starts flexed keeps the ramp from
 * the neutral pose. */
static int start_from_rigid(kb_model *m, kb_error *err)
{
    if (!m->cycle || m->cycle->n == 0 || fabs(m->cycle->flexion_deg[0]) > 2.0)
        return KB_OK;
    kb_study rigid = *m->study;
    rigid.solver.mode = KB_MODE_RIGID;
    kb_model *r = NULL;
    kb_step_stats st;
    int rc = kb_model_create(&rigid, m->implant, m->with_patella, &r, err);
    if (rc == KB_OK)
        rc = kb_model_set_cycle(r, m->cycle, err);
    if (rc == KB_OK)
        rc = kb_model_solve_step(r, 0, &st, err);
    if (rc == KB_OK && st.reason == KB_STEP_CONVERGED)
        m->pose = *kb_model_pose(r);
    kb_model_destroy(&r);
    return rc;
}

int kb__model_fe_begin_cycle(kb_model *m, kb_error *err)
{
    kb__model_fe *f = m->fe;
    /* a new cycle starts from virgin material and the neutral friction
     * reference: kb_fe has no reset, so the solver is rebuilt (once per
     * cycle; ~12 s for the default mesh) unless it is still unused */
    if (f->solver) {
        kb_fe_stats st;
        kb_fe_get_stats(f->solver, &st);
        if (st.solves > 0) {
            f->fe_solve_s_before += st.t_solve_s;
            kb_fe_destroy(&f->solver);
        }
    }
    f->have_result = 0;
    f->failed = 0;
    if (f->solver)
        return start_from_rigid(m, err);
    double t0 = kb_now();
    kb_fe_options o;
    kb_fe_options_default(&o);
    /* the model's Newton iterates on the pose and validates once per step */
    o.yield_check = KB_FE_YIELD_AT_VALIDATE;
    int rc = kb_fe_create_insert(m->study, m->implant, &f->mesh, &o, &f->solver, err);
    if (rc != KB_OK)
        return kb_error_set(err, rc, __FILE__, __LINE__,
                            "solver.mode: deformable: building the FE insert");
    kb_fe_stats st;
    kb_fe_get_stats(f->solver, &st);
    const kb_fe_mesh *mesh = kb_fe_get_mesh(f->solver);
    kb_free(f->nodes);
    kb_free(f->node_pressure);
    free_fields(f);
    f->cap_nodes = (size_t)st.surface_nodes;
    f->nodes = kb_malloc(sizeof *f->nodes * (f->cap_nodes ? f->cap_nodes : 1));
    f->node_pressure = kb_calloc(mesh->n_nodes, sizeof(double));
    size_t nt = mesh->n_triangles ? mesh->n_triangles : 1;
    f->face_von_mises = kb_calloc(nt, sizeof(float));
    f->face_eqps = kb_calloc(nt, sizeof(float));
    f->volume_displacement = kb_calloc(3 * mesh->n_nodes, sizeof(float));
    f->volume_von_mises = kb_calloc(mesh->n_elements, sizeof(float));
    f->volume_eqps = kb_calloc(mesh->n_elements, sizeof(float));
    f->column_von_mises = kb_calloc(mesh->n_faces, sizeof(double));
    f->column_eqps = kb_calloc(mesh->n_faces, sizeof(double));
    if (!f->nodes || !f->node_pressure || !f->face_von_mises || !f->face_eqps ||
        !f->volume_displacement || !f->volume_von_mises || !f->volume_eqps ||
        !f->column_von_mises || !f->column_eqps) {
        kb_fe_destroy(&f->solver);
        KB_FAIL(err, KB_EFAIL, "out of memory (deformable insert)");
    }
    KB_CHECK(err, mesh->n_triangles == m->implant->insert_surface.n, KB_EFAIL,
             "internal: FE insert maps %zu triangles, the insert contact surface has %zu",
             mesh->n_triangles, m->implant->insert_surface.n);
    f->info.t_create_s += kb_now() - t0;
    kb_log_info("deformable insert: %zu hexahedra, %ld unknowns, %ld contact candidate nodes, "
                "factor %.1f M entries, %.1f s setup, %.2f GB",
                mesh->n_elements, st.unknowns, st.surface_nodes, st.factor_nonzeros / 1e6,
                kb_now() - t0, st.bytes / 1e9);
    return start_from_rigid(m, err);
}

/* Solves the FE insert at pose p (flexion m->flex), or reuses the last
 * solve when it was at the same pose. Returns 0, or -1 (not converged, or a
 * software error kept in f->err). */
static int solve_at(kb_model *m, const kb_pose *p, double Rf[9], int want_derivative)
{
    kb__model_fe *f = m->fe;
    kb__femur_rotation(Rf, m->flex, p->vv, p->ie);
    double key[6] = {m->flex, p->vv, p->ie, p->tibia[0], p->tibia[1], p->tibia[2]};
    if (f->have_result && memcmp(key, f->key, sizeof key) == 0 &&
        (f->have_derivative || !want_derivative)) {
        f->info.pose_reuses++;
        return 0;
    }
    if (!f->solver) {
        if (!f->failed)
            kb_error_set(&f->err, KB_EFAIL, __FILE__, __LINE__,
                         "internal: deformable mode evaluated before kb_model_set_cycle");
        f->failed = 1;
        return -1;
    }
    kb_fe_indenter ind;
    kb_fe_femur_indenter(m->implant, Rf, p->tibia, &ind);
    double t0 = kb_now();
    kb_error e = {0};
    /* residual-only evaluations (the model's chord iterations) skip the
     * wrench derivative and with it the solve's fresh LU */
    kb_fe_set_compute_derivative(f->solver, want_derivative);
    int rc = kb_fe_solve(f->solver, &ind, &f->res, &e);
    f->have_derivative = want_derivative;
    f->info.t_solve_s += kb_now() - t0;
    f->info.pose_solves++;
    memcpy(f->key, key, sizeof key);
    f->have_result = rc == KB_OK && f->res.reason == KB_FE_CONVERGED;
    if (rc != KB_OK) {
        if (!f->failed)
            f->err = e;
        f->failed = 1;
        return -1;
    }
    if (f->res.reason != KB_FE_CONVERGED) {
        f->info.failed_solves++;
        kb_log_debug("deformable insert: FE solve %s at flexion %.2f deg (residual %.3g N)",
                     kb_fe_reason_name(f->res.reason), m->flex * 180.0 / M_PI, f->res.residual_N);
        return -1;
    }
    return 0;
}

/* The insert part of m->sum and m->p_insert from the contact nodes of the
 * last solve (the same quantities the EF loop of add_contacts collects:
 * per-compartment force, area, peak pressure, sum p A, centre of pressure;
 * the area is the FE's contact area at the face integration points, by the
 * loaded nodes' shares; sum p A uses the nodal areas, i.e. the force). */
static int collect_insert(kb_model *m)
{
    kb__model_fe *f = m->fe;
    size_t cnt = 0;
    kb_error e = {0};
    if (kb_fe_contact_nodes(f->solver, f->nodes, f->cap_nodes, &cnt, &e) != KB_OK) {
        if (!f->failed)
            f->err = e;
        f->failed = 1;
        return -1;
    }
    kb__summary *s = &m->sum;
    /* the EF insert loop must have contributed nothing (the insert has no
     * contact clusters in deformable mode) */
    if (s->area[0] != 0.0 || s->area[1] != 0.0 || s->F_region[0][2] != 0.0 || s->F_region[1][2] != 0.0) {
        if (!f->failed)
            kb_error_set(&f->err, KB_EFAIL, __FILE__, __LINE__,
                         "internal: the rigid insert contact ran in deformable mode");
        f->failed = 1;
        return -1;
    }
    const kb_fe_mesh *mesh = kb_fe_get_mesh(f->solver);
    for (size_t k = 0; k < cnt; k++) {
        const kb_fe_contact_node *nd = f->nodes + k;
        int reg = nd->region == KB_REGION_LATERAL ? 1 : 0;
        if (nd->region == KB_REGION_OTHER)
            reg = nd->x[0] > 0 ? 1 : 0;
        kb__v_axpy(s->F_region[reg], 1.0, nd->force_N);
        double p = nd->pressure_MPa;
        f->node_pressure[nd->node] = p;
        if (p <= 0.0)
            continue;
        s->area[reg] += nd->contact_area_mm2;
        if (p > s->p_max[reg])
            s->p_max[reg] = p;
        double pa = p * nd->area_mm2;
        s->normal_sum[reg] += pa;
        kb__v_axpy(s->cop_num[reg], pa, nd->x);
    }
    kb__v_copy(s->M_insert, f->res.moment_Nmm);
    /* per insert contact triangle: bilinear in its FE face (as kb_fe_fields) */
    for (size_t t = 0; t < mesh->n_triangles; t++) {
        const int32_t *fn = mesh->faces + 4 * (size_t)mesh->triangle_face[t];
        const double *w = mesh->triangle_weight + 4 * t;
        double v = 0.0;
        for (int a = 0; a < 4; a++)
            v += w[a] * f->node_pressure[fn[a]];
        m->p_insert[t] = (float)v;
    }
    for (size_t k = 0; k < cnt; k++)
        f->node_pressure[f->nodes[k].node] = 0.0;
    return 0;
}

int kb__model_fe_contact(kb_model *m, const kb_pose *p, double *R, double *J, int collect)
{
    kb__model_fe *f = m->fe;
    double Rf[9];
    if (solve_at(m, p, Rf, J != NULL) != 0) {
        m->collected_valid = 0;
        return -1;
    }
    const double *F = f->res.force_N, *M = f->res.moment_Nmm, *D = f->res.dwrench;
    const double *C = m->implant->landmarks.rotation_centre;
    double tc[3], MC[3], a[3];
    kb__v_sub(tc, p->tibia, C);
    kb__v_cross(a, tc, F);
    for (int i = 0; i < 3; i++)
        MC[i] = -(M[i] + a[i]);
    double w_vv[3] = {-sin(p->ie), cos(p->ie), 0.0}, w_ie[3] = {0.0, 0.0, 1.0};
    double dw_vv_die[3] = {-cos(p->ie), -sin(p->ie), 0.0};
    for (int i = 0; i < 3; i++)
        R[KB_Q_TIBIA_X + i] += F[i];
    R[KB_Q_FEMUR_VV] += kb__v_dot(w_vv, MC);
    R[KB_Q_FEMUR_IE] += kb__v_dot(w_ie, MC);
    if (J) {
        const int n = m->n;
        for (int c = 0; c <= KB_Q_FEMUR_IE; c++) {
            /* dW/dq_c: the indenter twist (dt, dtheta) of unknown c */
            double dt[3] = {0, 0, 0}, dth[3] = {0, 0, 0};
            if (c <= KB_Q_TIBIA_Z) {
                dt[c] = -1.0;
            } else {
                const double *w = c == KB_Q_FEMUR_VV ? w_vv : w_ie;
                kb__v_copy(dth, w);
                kb__v_cross(dt, w, tc);
            }
            double dW[6];
            for (int r = 0; r < 6; r++) {
                const double *Dr = D + 6 * r;
                dW[r] = Dr[0] * dt[0] + Dr[1] * dt[1] + Dr[2] * dt[2] + Dr[3] * dth[0] +
                        Dr[4] * dth[1] + Dr[5] * dth[2];
            }
            for (int i = 0; i < 3; i++)
                J[(size_t)(KB_Q_TIBIA_X + i) * n + c] += dW[i];
            /* dM_C = -(dM + (t - C) x dF + dt_tibia x F) */
            double b[3], dMC[3], et[3] = {0, 0, 0}, cF[3] = {0, 0, 0};
            kb__v_cross(b, tc, dW);
            if (c <= KB_Q_TIBIA_Z) {
                et[c] = 1.0;
                kb__v_cross(cF, et, F);
            }
            for (int i = 0; i < 3; i++)
                dMC[i] = -(dW[3 + i] + b[i] + cF[i]);
            J[(size_t)KB_Q_FEMUR_VV * n + c] += kb__v_dot(w_vv, dMC);
            J[(size_t)KB_Q_FEMUR_IE * n + c] += kb__v_dot(w_ie, dMC);
        }
        J[(size_t)KB_Q_FEMUR_VV * n + KB_Q_FEMUR_IE] += kb__v_dot(dw_vv_die, MC);
    }
    if (collect && collect_insert(m) != 0) {
        m->collected_valid = 0;
        return -1;
    }
    return 0;
}

int kb__model_fe_validate(kb_model *m, int *changed, kb_error *err)
{
    kb__model_fe *f = m->fe;
    *changed = 0;
    double Rf[9];
    if (solve_at(m, &m->pose, Rf, 0) != 0) {
        KB_CALL(kb__model_fe_take_error(m, err));
        KB_FAIL(err, KB_ENOCONV, "deformable insert: the FE solve at the converged pose did not converge");
    }
    double t0 = kb_now();
    int rc = kb_fe_validate(f->solver, changed, err);
    f->info.t_accept_s += kb_now() - t0;
    f->info.validations++;
    if (rc != KB_OK)
        return rc;
    if (*changed) {
        f->have_result = 0; /* the yielding set grew: the last result is void */
        m->collected_valid = 0;
        f->info.yield_resolves++;
    }
    return KB_OK;
}

/* The state fields of the accepted step (before the commit, which changes
 * the plastic history they are computed from): per insert contact triangle
 * the largest von Mises stress and plastic strain of the element column
 * under its FE face (through the thickness), and the volume fields. */
static int extract_fields(kb_model *m, kb_error *err)
{
    kb__model_fe *f = m->fe;
    double t0 = kb_now();
    kb_fe_fields fl;
    KB_CALL(kb_fe_fields_get(f->solver, &fl, err));
    const kb_fe_mesh *mesh = kb_fe_get_mesh(f->solver);
    size_t nf = mesh->n_faces;
    for (size_t c = 0; c < nf; c++)
        f->column_von_mises[c] = f->column_eqps[c] = 0.0;
    /* element (i, j, k) = k (nx - 1)(ny - 1) + face (i, j) */
    for (size_t e = 0; e < mesh->n_elements; e++) {
        size_t c = e % nf;
        f->column_von_mises[c] = fmax(f->column_von_mises[c], fl.von_mises[e]);
        f->column_eqps[c] = fmax(f->column_eqps[c], fl.eqps[e]);
        f->volume_von_mises[e] = (float)fl.von_mises[e];
        f->volume_eqps[e] = (float)fl.eqps[e];
    }
    for (size_t t = 0; t < mesh->n_triangles; t++) {
        size_t c = (size_t)mesh->triangle_face[t];
        f->face_von_mises[t] = (float)f->column_von_mises[c];
        f->face_eqps[t] = (float)f->column_eqps[c];
    }
    for (size_t k = 0; k < 3 * mesh->n_nodes; k++)
        f->volume_displacement[k] = (float)fl.displacement[k];
    f->fields_valid = 1;
    f->info.t_fields_s += kb_now() - t0;
    return KB_OK;
}

void kb__model_fe_step_state(const kb_model *m, kb_step_state *s)
{
    const kb__model_fe *f = m->fe;
    if (!f->fields_valid)
        return;
    s->insert_von_mises_MPa = f->face_von_mises;
    s->insert_eqps = f->face_eqps;
    s->volume_displacement_mm = f->volume_displacement;
    s->volume_von_mises_MPa = f->volume_von_mises;
    s->volume_eqps = f->volume_eqps;
}

int kb__model_fe_commit(kb_model *m, int step, kb_error *err)
{
    kb__model_fe *f = m->fe;
    f->fields_valid = 0;
    if (f->want_fields && step >= 0)
        KB_CALL(extract_fields(m, err));
    double t0 = kb_now();
    double unc = f->res.uncovered_penetration_mm;
    int rc = kb_fe_commit(f->solver, err);
    f->info.t_accept_s += kb_now() - t0;
    f->have_result = 0; /* the committed state (friction reference, history) changed */
    if (rc != KB_OK)
        return rc;
    f->info.commits++;
    if (unc > 0.0) {
        f->info.uncovered_steps++;
        if (unc > f->info.max_uncovered_mm)
            f->info.max_uncovered_mm = unc;
        if (f->info.uncovered_steps == 1)
            kb_log_warn("deformable insert: step %d: a node outside the FE contact zones penetrates "
                        "the femur by %.3g mm (contact there is not resolved)", step, unc);
    }
    if (m->cycle && step == (int)m->cycle->n - 1) {
        kb_fe_stats st;
        kb_fe_get_stats(f->solver, &st);
        double steps = (double)m->cycle->n;
        kb_log_info("deformable insert: %ld unknowns, %ld sparse factorizations, %.2f FE solves "
                    "per step (%.2f evaluations reused a solve), %.2f dense LU per solve, %ld "
                    "yield re-solves; time: setup %.1f s, FE solves %.1f s, validate/commit %.1f s, "
                    "fields %.1f s",
                    st.unknowns, st.sparse_factorizations, st.solves / steps,
                    f->info.pose_reuses / steps,
                    st.solves ? (double)st.dense_factorizations / st.solves : 0.0,
                    f->info.yield_resolves, st.t_setup_s, st.t_solve_s, f->info.t_accept_s,
                    f->info.t_fields_s);
    }
    return KB_OK;
}

int kb__model_fe_take_error(kb_model *m, kb_error *err)
{
    kb__model_fe *f = m->fe;
    if (!f || !f->failed)
        return KB_OK;
    f->failed = 0;
    int status = f->err.status ? f->err.status : KB_EFAIL;
    int rc = kb_error_set(err, status, __FILE__, __LINE__, "deformable insert: %s", f->err.message);
    memset(&f->err, 0, sizeof f->err);
    return rc;
}
