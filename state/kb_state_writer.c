/* kb_state_writer.c - writes state.h5 step by step, streams timeseries.csv,
 * and writes state.xdmf and state-xdmf2.xmf at finish. The per-step fields are written as they
 * come (one step per chunk); the scalar /steps rows are gathered and written
 * FLUSH_ROWS at a time, then steps_written is updated and the file flushed,
 * so an interrupted run keeps the steps of its last flush (complete = 0).
 * (Row-by-row appends with a flush per step cost ~5 s per 600-step run.) */
#include <errno.h>
#include <string.h>
#include <sys/stat.h>

#include "kb_state_internal.h"
#include "kb_util.h"

#define STEP_CHUNK_ROWS 256
#define FLUSH_ROWS 50

struct kb_state_writer {
    char h5_path[KB__STATE_PATH_MAX + 16];
    char csv_path[KB__STATE_PATH_MAX + 16];
    char xdmf_path[KB__STATE_PATH_MAX + 16];
    char xdmf2_path[KB__STATE_PATH_MAX + 24];   /* state-xdmf2.xmf, for the legacy reader */
    hid_t file;
    hid_t steps[KB__STATE_MAX_QUANTITIES];
    hid_t pressure[KB_BODY_COUNT]; /* /fields/<body>_pressure (insert, patella) or -1 */
    hid_t moved[KB_BODY_COUNT];    /* /xdmf/<body>_vertices (femur, patella) or -1 */
    /* deformable runs: /fields/insert_von_mises, /fields/insert_eqps (every
     * step), /fields/insert_volume/{displacement,von_mises,eqps} (snapshots) */
    hid_t face_vm, face_eqps, vol_u, vol_vm, vol_eqps;
    size_t n_faces, n_nodes, n_elements;
    size_t tray_vertices, tray_triangles; /* /mesh/tray (0: none) */
    FILE *csv;
    int n_steps, n_rows, finished;
    double *times;                 /* time_s of every row, for the XDMF */
    int every;                     /* XDMF snapshot stride (>= 1) */
    int *snap_steps, n_snaps;      /* the steps with a moved-mesh row */
    kb__xdmf_body bodies[KB_BODY_COUNT];
    double *vertices[KB_BODY_COUNT]; /* body-frame copies of the moving meshes */
    float *scratch;                  /* moved vertices or zero pressures */
    size_t scratch_len;
    kb_step_state pending[FLUSH_ROWS]; /* rows not yet in /steps (field pointers unused) */
    int n_pending;
    double gather[FLUSH_ROWS * 16];    /* one quantity of the pending rows */
};

/* ------------------------------------------------------------------ checks */

static int check_mesh(const kb_state_mesh *m, const char *body, kb_error *err)
{
    KB_CHECK(err, m->n_vertices == 0 || m->vertices, KB_EINPUT,
             "state: mesh %s has %zu vertices but no vertex array", body, m->n_vertices);
    KB_CHECK(err, m->n_triangles == 0 || m->triangles, KB_EINPUT,
             "state: mesh %s has %zu triangles but no triangle array", body, m->n_triangles);
    for (size_t i = 0; i < 3 * m->n_triangles; i++)
        KB_CHECK(err, m->triangles[i] >= 0 && (size_t)m->triangles[i] < m->n_vertices, KB_EINPUT,
                 "state: mesh %s triangle %zu references vertex %d, expected 0..%zu", body, i / 3,
                 (int)m->triangles[i], m->n_vertices - 1);
    return KB_OK;
}

static int check_faces(const int32_t *faces, size_t n, const kb_state_mesh *m, const char *body,
                       kb_error *err)
{
    KB_CHECK(err, n == 0 || faces, KB_EINPUT, "state: %zu %s pressure faces but no index array",
             n, body);
    for (size_t i = 0; i < n; i++)
        KB_CHECK(err, faces[i] >= 0 && (size_t)faces[i] < m->n_triangles, KB_EINPUT,
                 "state: %s pressure face %zu is triangle %d, expected 0..%zu", body, i,
                 (int)faces[i], m->n_triangles - 1);
    return KB_OK;
}

static int check_info(const char *dir, const kb_run_info *info, kb_error *err)
{
    struct stat st;
    KB_CHECK(err, dir && info, KB_EINPUT, "state: no output directory or run info given");
    KB_CHECK(err, strlen(dir) < KB__STATE_PATH_MAX, KB_EINPUT, "state: path too long: %s", dir);
    KB_CHECK(err, stat(dir, &st) == 0 && S_ISDIR(st.st_mode), KB_EINPUT,
             "%s: output directory does not exist", dir);
    KB_CHECK(err, info->n_steps >= 0, KB_EINPUT, "state: n_steps = %d, expected >= 0",
             info->n_steps);
    for (int b = 0; b < KB_BODY_COUNT; b++)
        KB_CALL(check_mesh(&info->mesh[b], kb__body_names[b], err));
    KB_CALL(check_mesh(&info->tray, "tray", err));
    KB_CALL(check_faces(info->insert_faces, info->n_insert_faces, &info->mesh[KB_BODY_INSERT],
                        "insert", err));
    KB_CALL(check_faces(info->patella_faces, info->n_patella_faces, &info->mesh[KB_BODY_PATELLA],
                        "patella", err));
    const kb_state_volume *v = &info->insert_volume;
    if (v->n_elements > 0) {
        KB_CHECK(err, v->nodes && v->hexahedra && v->n_nodes >= 8, KB_EINPUT,
                 "state: insert volume with %zu elements but %zu nodes or no arrays",
                 v->n_elements, v->n_nodes);
        for (size_t i = 0; i < 8 * v->n_elements; i++)
            KB_CHECK(err, v->hexahedra[i] >= 0 && (size_t)v->hexahedra[i] < v->n_nodes, KB_EINPUT,
                     "state: insert volume element %zu references node %d, expected 0..%zu",
                     i / 8, (int)v->hexahedra[i], v->n_nodes - 1);
    }
    return KB_OK;
}

/* ------------------------------------------------------------------ create */

static int write_provenance(kb_state_writer *w, const kb_run_info *info, kb_error *err)
{
    char hash[32];
    snprintf(hash, sizeof hash, "%016llx", (unsigned long long)info->load_hash);
    hid_t f = w->file;
    herr_t rc = 0;
    rc |= kb__h5_write_attr_string(f, "format", KB__STATE_FORMAT);
    rc |= kb__h5_write_attr_int(f, "format_version", KB__STATE_FORMAT_VERSION);
    rc |= kb__h5_write_attr_string(f, "program_version", info->program_version);
    rc |= kb__h5_write_attr_string(f, "git_revision", info->git_revision);
    rc |= kb__h5_write_attr_string(f, "study_name", info->study_name);
    rc |= kb__h5_write_attr_string(f, "cycle_name", info->cycle_name);
    rc |= kb__h5_write_attr_string(f, "load_source", info->load_source);
    rc |= kb__h5_write_attr_string(f, "load_hash", hash);
    rc |= kb__h5_write_attr_int(f, "synthetic", info->synthetic);
    rc |= kb__h5_write_attr_int(f, "measured", info->measured);
    rc |= kb__h5_write_attr_string(f, "load_provenance", info->load_provenance ? info->load_provenance : "");
    rc |= kb__h5_write_attr_string(f, "unmeasured", info->unmeasured ? info->unmeasured : "");
    rc |= kb__h5_write_attr_string(f, "fill_note", info->fill_note ? info->fill_note : "");
    rc |= kb__h5_write_attr_int(f, "with_patella", info->with_patella);
    rc |= kb__h5_write_attr_double(f, "body_weight_N", info->body_weight_N);
    rc |= kb__h5_write_attr_int(f, "n_steps", info->n_steps);
    rc |= kb__h5_write_attr_int(f, "steps_written", 0);
    rc |= kb__h5_write_attr_int(f, "complete", 0);
    rc |= kb__h5_write_attr_double(f, "wall_time_s", 0.0);
    if (info->synthetic)
        rc |= kb__h5_write_attr_string(f, "notice", KB__STATE_NOTICE);
    KB__H5_CHECK(err, rc >= 0, "%s: cannot write the provenance attributes", w->h5_path);

    hid_t g = H5Gcreate2(f, "provenance", H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT);
    rc = g < 0 ? -1 : kb__h5_write_string_dataset(g, "study.yaml", info->study_text);
    if (g >= 0)
        H5Gclose(g);
    KB__H5_CHECK(err, rc >= 0, "%s: cannot write /provenance/study.yaml", w->h5_path);
    return KB_OK;
}

static herr_t write_mesh(hid_t g, const kb_state_mesh *m)
{
    hsize_t vd[2] = {m->n_vertices, 3}, td[2] = {m->n_triangles, 3};
    herr_t rc = kb__h5_write_array(g, "vertices", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, 2, vd,
                                   m->vertices);
    if (rc >= 0)
        rc = kb__h5_write_array(g, "triangles", H5T_STD_I32LE, H5T_NATIVE_INT32, 2, td,
                                m->triangles);
    if (rc >= 0) {
        hid_t d = H5Dopen2(g, "vertices", H5P_DEFAULT);
        rc = d < 0 ? -1 : kb__h5_write_attr_string(d, "units", "mm");
        if (d >= 0)
            H5Dclose(d);
    }
    return rc;
}

static int write_meshes(kb_state_writer *w, const kb_run_info *info, kb_error *err)
{
    hid_t mesh = H5Gcreate2(w->file, "mesh", H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT);
    KB__H5_CHECK(err, mesh >= 0, "%s: cannot create /mesh", w->h5_path);
    herr_t rc = 0;
    for (int b = 0; b < KB_BODY_COUNT && rc >= 0; b++) {
        hid_t g = H5Gcreate2(mesh, kb__body_names[b], H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT);
        rc = g < 0 ? -1 : write_mesh(g, &info->mesh[b]);
        if (rc >= 0 && (b == KB_BODY_INSERT || b == KB_BODY_PATELLA)) {
            hsize_t n = b == KB_BODY_INSERT ? info->n_insert_faces : info->n_patella_faces;
            const int32_t *faces = b == KB_BODY_INSERT ? info->insert_faces : info->patella_faces;
            rc = kb__h5_write_array(g, "pressure_faces", H5T_STD_I32LE, H5T_NATIVE_INT32, 1, &n,
                                    faces);
        }
        if (g >= 0)
            H5Gclose(g);
    }
    const kb_state_volume *v = &info->insert_volume;
    if (rc >= 0 && v->n_elements > 0) {
        hid_t g = H5Gcreate2(mesh, "insert_volume", H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT);
        hsize_t nd[2] = {v->n_nodes, 3}, ed[2] = {v->n_elements, 8};
        rc = g < 0 ? -1 : kb__h5_write_array(g, "nodes", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, 2, nd, v->nodes);
        if (rc >= 0)
            rc = kb__h5_write_array(g, "hexahedra", H5T_STD_I32LE, H5T_NATIVE_INT32, 2, ed, v->hexahedra);
        if (rc >= 0) {
            hid_t d = H5Dopen2(g, "nodes", H5P_DEFAULT);
            rc = d < 0 ? -1 : kb__h5_write_attr_string(d, "units", "mm");
            if (d >= 0)
                H5Dclose(d);
        }
        if (g >= 0)
            H5Gclose(g);
    }
    if (rc >= 0 && info->tray.n_triangles > 0) {
        w->tray_vertices = info->tray.n_vertices;
        w->tray_triangles = info->tray.n_triangles;
        hid_t g = H5Gcreate2(mesh, "tray", H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT);
        rc = g < 0 ? -1 : write_mesh(g, &info->tray);
        if (g >= 0)
            H5Gclose(g);
    }
    H5Gclose(mesh);
    KB__H5_CHECK(err, rc >= 0, "%s: cannot write the meshes under /mesh", w->h5_path);
    return KB_OK;
}

/* Splits a body's triangles into those carrying a pressure value (in the
 * order of the pressure field) and the rest, for the XDMF grids. */
static herr_t write_split_topology(hid_t g, const char *body, const kb_state_mesh *m,
                                   const int32_t *faces, size_t n, size_t *n_other)
{
    int32_t *pressure_tri = kb_malloc((3 * n + 1) * sizeof *pressure_tri);
    int32_t *other = kb_malloc((3 * m->n_triangles + 1) * sizeof *other);
    unsigned char *used = kb_calloc(m->n_triangles + 1, 1);
    herr_t rc = (!pressure_tri || !other || !used) ? -1 : 0;
    for (size_t i = 0; rc >= 0 && i < n; i++) {
        memcpy(pressure_tri + 3 * i, m->triangles + 3 * (size_t)faces[i], 3 * sizeof(int32_t));
        used[faces[i]] = 1;
    }
    size_t k = 0;
    for (size_t t = 0; rc >= 0 && t < m->n_triangles; t++)
        if (!used[t])
            memcpy(other + 3 * k++, m->triangles + 3 * t, 3 * sizeof(int32_t));
    char name[64];
    hsize_t pd[2] = {n, 3}, od[2] = {k, 3};
    snprintf(name, sizeof name, "%s_pressure_triangles", body);
    if (rc >= 0)
        rc = kb__h5_write_array(g, name, H5T_STD_I32LE, H5T_NATIVE_INT32, 2, pd, pressure_tri);
    snprintf(name, sizeof name, "%s_other_triangles", body);
    if (rc >= 0)
        rc = kb__h5_write_array(g, name, H5T_STD_I32LE, H5T_NATIVE_INT32, 2, od, other);
    *n_other = k;
    kb_free(used);
    kb_free(other);
    kb_free(pressure_tri);
    return rc;
}

static int write_xdmf_topology(kb_state_writer *w, const kb_run_info *info, kb_error *err)
{
    hid_t g = H5Gcreate2(w->file, "xdmf", H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT);
    KB__H5_CHECK(err, g >= 0, "%s: cannot create /xdmf", w->h5_path);
    herr_t rc = 0;
    for (int b = 0; b < KB_BODY_COUNT; b++) {
        kb__xdmf_body *xb = &w->bodies[b];
        xb->n_vertices = info->mesh[b].n_vertices;
        xb->n_triangles = info->mesh[b].n_triangles;
        xb->moving = b != KB_BODY_INSERT && xb->n_vertices > 0;
        xb->n_pressure = b == KB_BODY_INSERT ? info->n_insert_faces
                       : b == KB_BODY_PATELLA ? info->n_patella_faces : 0;
        const int32_t *faces = b == KB_BODY_INSERT ? info->insert_faces : info->patella_faces;
        if (rc >= 0 && xb->n_pressure > 0)
            rc = write_split_topology(g, kb__body_names[b], &info->mesh[b], faces, xb->n_pressure,
                                      &xb->n_other);
    }
    H5Gclose(g);
    KB__H5_CHECK(err, rc >= 0, "%s: cannot write the XDMF topology under /xdmf", w->h5_path);
    return KB_OK;
}

static int create_step_datasets(kb_state_writer *w, kb_error *err)
{
    hid_t g = H5Gcreate2(w->file, "steps", H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT);
    KB__H5_CHECK(err, g >= 0, "%s: cannot create /steps", w->h5_path);
    int q = 0;
    for (; q < kb__state_n_quantities; q++) {
        const kb__state_quantity *s = &kb__state_quantities[q];
        hid_t type = s->type == KB__Q_INT ? H5T_STD_I32LE : H5T_IEEE_F64LE;
        w->steps[q] = kb__h5_create_rows(g, s->name, type, s->rank, s->dims, STEP_CHUNK_ROWS, 0);
        if (w->steps[q] < 0 || kb__h5_write_attr_string(w->steps[q], "units", s->units) < 0)
            break;
    }
    H5Gclose(g);
    KB__H5_CHECK(err, q == kb__state_n_quantities, "%s: cannot create /steps/%s", w->h5_path,
                 kb__state_quantities[q < kb__state_n_quantities ? q : 0].name);
    return KB_OK;
}

/* /fields/<body>_pressure (one step per chunk, shuffle + deflate) and
 * /xdmf/<body>_vertices (one snapshot per chunk, stored plain). Bodies
 * without faces or vertices get none. */
static int create_per_step_fields(kb_state_writer *w, const kb_run_info *info, kb_error *err)
{
    hid_t fields = H5Gcreate2(w->file, "fields", H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT);
    hid_t xdmf = H5Gopen2(w->file, "xdmf", H5P_DEFAULT);
    herr_t rc = fields < 0 || xdmf < 0 ? -1 : 0;
    char name[64];
    for (int b = 0; b < KB_BODY_COUNT && rc >= 0; b++) {
        hsize_t nf = w->bodies[b].n_pressure, nv[2] = {info->mesh[b].n_vertices, 3};
        if (nf > 0) {
            snprintf(name, sizeof name, "%s_pressure", kb__body_names[b]);
            w->pressure[b] = kb__h5_create_rows(fields, name, H5T_IEEE_F32LE, 2, &nf, 1, 1);
            rc = w->pressure[b] < 0 ? -1 : kb__h5_write_attr_string(w->pressure[b], "units", "MPa");
        }
        if (rc >= 0 && w->bodies[b].moving) {
            snprintf(name, sizeof name, "%s_vertices", kb__body_names[b]);
            /* moving coordinates compress 1.3:1 at best: not worth the deflate time */
            w->moved[b] = kb__h5_create_rows(xdmf, name, H5T_IEEE_F32LE, 3, nv, 1, 0);
            rc = w->moved[b] < 0 ? -1 : kb__h5_write_attr_string(w->moved[b], "units", "mm");
        }
        if (nf > w->scratch_len)
            w->scratch_len = nf;
        if (w->bodies[b].moving && 3 * nv[0] > w->scratch_len)
            w->scratch_len = 3 * nv[0];
    }
    const kb_state_volume *v = &info->insert_volume;
    if (rc >= 0 && v->n_elements > 0) {
        w->n_faces = info->n_insert_faces;
        w->n_nodes = v->n_nodes;
        w->n_elements = v->n_elements;
        hsize_t nf = w->n_faces, nu[2] = {v->n_nodes, 3}, ne = v->n_elements;
        if (nf > 0) {
            w->face_vm = kb__h5_create_rows(fields, "insert_von_mises", H5T_IEEE_F32LE, 2, &nf, 1, 1);
            w->face_eqps = kb__h5_create_rows(fields, "insert_eqps", H5T_IEEE_F32LE, 2, &nf, 1, 1);
            rc = w->face_vm < 0 || w->face_eqps < 0 ? -1 : 0;
            if (rc >= 0)
                rc = kb__h5_write_attr_string(w->face_vm, "units", "MPa");
            if (rc >= 0)
                rc = kb__h5_write_attr_string(w->face_eqps, "units", "1");
        }
        hid_t g = rc < 0 ? -1 : H5Gcreate2(fields, "insert_volume", H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT);
        rc = g < 0 ? -1 : 0;
        if (rc >= 0) {
            w->vol_u = kb__h5_create_rows(g, "displacement", H5T_IEEE_F32LE, 3, nu, 1, 1);
            w->vol_vm = kb__h5_create_rows(g, "von_mises", H5T_IEEE_F32LE, 2, &ne, 1, 1);
            w->vol_eqps = kb__h5_create_rows(g, "eqps", H5T_IEEE_F32LE, 2, &ne, 1, 1);
            rc = w->vol_u < 0 || w->vol_vm < 0 || w->vol_eqps < 0 ? -1 : 0;
        }
        if (rc >= 0)
            rc = kb__h5_write_attr_string(w->vol_u, "units", "mm");
        if (rc >= 0)
            rc = kb__h5_write_attr_string(w->vol_vm, "units", "MPa");
        if (rc >= 0)
            rc = kb__h5_write_attr_string(w->vol_eqps, "units", "1");
        if (g >= 0)
            H5Gclose(g);
        if (3 * v->n_nodes > w->scratch_len)
            w->scratch_len = 3 * v->n_nodes;
        if (v->n_elements > w->scratch_len)
            w->scratch_len = v->n_elements;
    }
    if (xdmf >= 0)
        H5Gclose(xdmf);
    if (fields >= 0)
        H5Gclose(fields);
    KB__H5_CHECK(err, rc >= 0, "%s: cannot create the per-step fields", w->h5_path);
    return KB_OK;
}

static int copy_moving_meshes(kb_state_writer *w, const kb_run_info *info, kb_error *err)
{
    w->scratch = kb_malloc((w->scratch_len + 1) * sizeof *w->scratch);
    w->times = kb_malloc(((size_t)info->n_steps + 1) * sizeof *w->times);
    w->snap_steps = kb_malloc(((size_t)info->n_steps + 1) * sizeof *w->snap_steps);
    KB_CHECK(err, w->scratch && w->times && w->snap_steps, KB_EFAIL, "%s: out of memory", w->h5_path);
    for (int b = 0; b < KB_BODY_COUNT; b++) {
        if (!w->bodies[b].moving)
            continue;
        size_t bytes = 3 * info->mesh[b].n_vertices * sizeof(double);
        w->vertices[b] = kb_malloc(bytes);
        KB_CHECK(err, w->vertices[b], KB_EFAIL, "%s: out of memory", w->h5_path);
        memcpy(w->vertices[b], info->mesh[b].vertices, bytes);
    }
    return KB_OK;
}

static int open_csv(kb_state_writer *w, const kb_run_info *info, kb_error *err)
{
    w->csv = fopen(w->csv_path, "w");
    KB_CHECK(err, w->csv, KB_EFAIL, "%s: cannot create: %s", w->csv_path, strerror(errno));
    KB_CHECK(err, kb__csv_write_header(w->csv, info) == KB_OK, KB_EFAIL, "%s: write failed: %s",
             w->csv_path, strerror(errno));
    return KB_OK;
}

static int create_impl(const char *dir, const kb_run_info *info, kb_state_writer *w,
                       kb_error *err)
{
    KB_CALL(check_info(dir, info, err));
    snprintf(w->h5_path, sizeof w->h5_path, "%s/state.h5", dir);
    snprintf(w->csv_path, sizeof w->csv_path, "%s/timeseries.csv", dir);
    snprintf(w->xdmf_path, sizeof w->xdmf_path, "%s/state.xdmf", dir);
    snprintf(w->xdmf2_path, sizeof w->xdmf2_path, "%s/state-xdmf2.xmf", dir);
    w->n_steps = info->n_steps;
    w->every = info->xdmf_every > 1 ? info->xdmf_every : 1;
    w->file = H5Fcreate(w->h5_path, H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT);
    KB__H5_CHECK(err, w->file >= 0, "%s: cannot create", w->h5_path);
    KB_CALL(write_provenance(w, info, err));
    KB_CALL(write_meshes(w, info, err));
    KB_CALL(write_xdmf_topology(w, info, err));
    KB_CALL(create_step_datasets(w, err));
    KB_CALL(create_per_step_fields(w, info, err));
    KB_CALL(copy_moving_meshes(w, info, err));
    KB_CALL(open_csv(w, info, err));
    KB__H5_CHECK(err, H5Fflush(w->file, H5F_SCOPE_LOCAL) >= 0, "%s: cannot flush", w->h5_path);
    return KB_OK;
}

int kb_state_writer_create(const char *dir, const kb_run_info *info, kb_state_writer **out,
                           kb_error *err)
{
    *out = NULL;
    kb__h5_init();
    kb_state_writer *w = kb_calloc(1, sizeof *w);
    KB_CHECK(err, w, KB_EFAIL, "state: out of memory");
    w->file = -1;
    for (int q = 0; q < KB__STATE_MAX_QUANTITIES; q++)
        w->steps[q] = -1;
    for (int b = 0; b < KB_BODY_COUNT; b++)
        w->pressure[b] = w->moved[b] = -1;
    w->face_vm = w->face_eqps = w->vol_u = w->vol_vm = w->vol_eqps = -1;
    kb__h5_quiet quiet;
    kb__h5_quiet_begin(&quiet);
    int rc = create_impl(dir, info, w, err);
    kb__h5_quiet_end(&quiet);
    if (rc != KB_OK) {
        kb_state_writer_destroy(&w);
        return rc;
    }
    *out = w;
    return KB_OK;
}

/* ------------------------------------------------------------------ append */

/* Writes the pending rows of every /steps quantity, then steps_written,
 * and flushes the file. */
static int flush_pending(kb_state_writer *w, kb_error *err)
{
    if (w->n_pending == 0)
        return KB_OK;
    hsize_t row0 = (hsize_t)(w->n_rows - w->n_pending), rows = (hsize_t)w->n_pending;
    for (int q = 0; q < kb__state_n_quantities; q++) {
        const kb__state_quantity *d = &kb__state_quantities[q];
        size_t width = kb__quantity_count(d);
        KB_CHECK(err, width <= 16, KB_EFAIL, "internal: /steps/%s is wider than 16", d->name);
        herr_t rc;
        if (d->type == KB__Q_INT) {
            int *v = (int *)w->gather;
            for (int r = 0; r < w->n_pending; r++)
                memcpy(v + (size_t)r * width, (const char *)&w->pending[r] + d->offset, width * sizeof(int));
            rc = kb__h5_append_rows(w->steps[q], row0, rows, H5T_NATIVE_INT, v);
        } else {
            for (int r = 0; r < w->n_pending; r++)
                memcpy(w->gather + (size_t)r * width, (const char *)&w->pending[r] + d->offset,
                       width * sizeof(double));
            rc = kb__h5_append_rows(w->steps[q], row0, rows, H5T_NATIVE_DOUBLE, w->gather);
        }
        KB__H5_CHECK(err, rc >= 0, "%s: cannot write steps %d..%d to /steps/%s", w->h5_path,
                     (int)row0, (int)(row0 + rows - 1), d->name);
    }
    w->n_pending = 0;
    /* steps_written is the reader's row count: set it only once every
     * dataset holds the rows, then flush, so a killed run stays readable. */
    KB__H5_CHECK(err, kb__h5_write_attr_int(w->file, "steps_written", w->n_rows) >= 0,
                 "%s: cannot update steps_written", w->h5_path);
    KB__H5_CHECK(err, H5Fflush(w->file, H5F_SCOPE_LOCAL) >= 0, "%s: cannot flush", w->h5_path);
    return KB_OK;
}

static int append_fields(kb_state_writer *w, const kb_step_state *s, kb_error *err)
{
    for (int b = 0; b < KB_BODY_COUNT; b++) {
        if (w->pressure[b] < 0)
            continue;
        const float *p = b == KB_BODY_INSERT ? s->insert_pressure_MPa : s->patella_pressure_MPa;
        if (!p) {
            memset(w->scratch, 0, w->bodies[b].n_pressure * sizeof *w->scratch);
            p = w->scratch;
        }
        KB__H5_CHECK(err, kb__h5_append_row(w->pressure[b], (hsize_t)w->n_rows, H5T_NATIVE_FLOAT, p) >= 0,
                     "%s: cannot append step %d to /fields/%s_pressure", w->h5_path, s->step,
                     kb__body_names[b]);
    }
    return KB_OK;
}

/* One row of a float field; values NULL = zeros. */
static int append_float_row(kb_state_writer *w, hid_t d, hsize_t row, const float *values,
                            size_t n, const char *name, int step, kb_error *err)
{
    if (!values) {
        memset(w->scratch, 0, n * sizeof *w->scratch);
        values = w->scratch;
    }
    KB__H5_CHECK(err, kb__h5_append_row(d, row, H5T_NATIVE_FLOAT, values) >= 0,
                 "%s: cannot append step %d to /fields/%s", w->h5_path, step, name);
    return KB_OK;
}

/* Deformable runs: the per-face fields at every step. */
static int append_face_fields(kb_state_writer *w, const kb_step_state *s, kb_error *err)
{
    if (w->face_vm < 0)
        return KB_OK;
    KB_CALL(append_float_row(w, w->face_vm, (hsize_t)w->n_rows, s->insert_von_mises_MPa, w->n_faces,
                             "insert_von_mises", s->step, err));
    KB_CALL(append_float_row(w, w->face_eqps, (hsize_t)w->n_rows, s->insert_eqps, w->n_faces,
                             "insert_eqps", s->step, err));
    return KB_OK;
}

/* Deformable runs: the volume fields at a snapshot step (row w->n_snaps). */
static int append_volume_fields(kb_state_writer *w, const kb_step_state *s, kb_error *err)
{
    if (w->vol_u < 0)
        return KB_OK;
    hsize_t row = (hsize_t)w->n_snaps;
    KB_CALL(append_float_row(w, w->vol_u, row, s->volume_displacement_mm, 3 * w->n_nodes,
                             "insert_volume/displacement", s->step, err));
    KB_CALL(append_float_row(w, w->vol_vm, row, s->volume_von_mises_MPa, w->n_elements,
                             "insert_volume/von_mises", s->step, err));
    KB_CALL(append_float_row(w, w->vol_eqps, row, s->volume_eqps, w->n_elements,
                             "insert_volume/eqps", s->step, err));
    return KB_OK;
}

/* The femur and patella vertices in T (x_T = R x + t) for the XDMF, and the
 * volume fields of a deformable run, at the snapshot steps (every
 * w->every-th and the last planned one). */
static int append_snapshot(kb_state_writer *w, const kb_step_state *s, kb_error *err)
{
    if (s->step % w->every != 0 && s->step != w->n_steps)
        return KB_OK;
    KB_CALL(append_volume_fields(w, s, err));
    for (int b = 0; b < KB_BODY_COUNT; b++) {
        if (w->moved[b] < 0)
            continue;
        const double *R = b == KB_BODY_FEMUR ? s->femur_R : s->patella_R;
        const double *t = b == KB_BODY_FEMUR ? s->femur_t : s->patella_t;
        const double *x = w->vertices[b];
        for (size_t v = 0; v < w->bodies[b].n_vertices; v++, x += 3)
            for (int i = 0; i < 3; i++)
                w->scratch[3 * v + i] =
                    (float)(R[3 * i] * x[0] + R[3 * i + 1] * x[1] + R[3 * i + 2] * x[2] + t[i]);
        KB__H5_CHECK(err, kb__h5_append_row(w->moved[b], (hsize_t)w->n_snaps, H5T_NATIVE_FLOAT, w->scratch) >= 0,
                     "%s: cannot append step %d to /xdmf/%s_vertices", w->h5_path, s->step,
                     kb__body_names[b]);
    }
    w->snap_steps[w->n_snaps++] = s->step;
    return KB_OK;
}

static int append_impl(kb_state_writer *w, const kb_step_state *s, kb_error *err)
{
    KB_CHECK(err, w && s, KB_EINPUT, "state: append without a writer or a step");
    KB_CHECK(err, !w->finished, KB_EINPUT, "%s: append after finish", w->h5_path);
    KB_CHECK(err, s->step == w->n_rows, KB_EINPUT,
             "%s: step %d appended, expected step %d (steps come in order 0, 1, 2, ...)",
             w->h5_path, s->step, w->n_rows);
    KB_CHECK(err, w->n_rows <= w->n_steps, KB_EINPUT,
             "%s: step %d is beyond the %d planned steps (rows 0..%d)", w->h5_path, s->step,
             w->n_steps, w->n_steps);
    KB_CALL(append_fields(w, s, err));
    KB_CALL(append_face_fields(w, s, err));
    KB_CALL(append_snapshot(w, s, err));
    w->pending[w->n_pending] = *s;
    w->pending[w->n_pending].insert_pressure_MPa = w->pending[w->n_pending].patella_pressure_MPa = NULL;
    w->pending[w->n_pending].insert_von_mises_MPa = w->pending[w->n_pending].insert_eqps = NULL;
    w->pending[w->n_pending].volume_displacement_mm = w->pending[w->n_pending].volume_von_mises_MPa = NULL;
    w->pending[w->n_pending].volume_eqps = NULL;
    w->n_pending++;
    w->times[w->n_rows++] = s->time_s;
    if (w->n_pending == FLUSH_ROWS)
        KB_CALL(flush_pending(w, err));
    KB_CHECK(err, kb__csv_write_row(w->csv, s) == KB_OK, KB_EFAIL, "%s: write failed: %s",
             w->csv_path, strerror(errno));
    return KB_OK;
}

int kb_state_writer_append(kb_state_writer *w, const kb_step_state *s, kb_error *err)
{
    kb__h5_quiet quiet;
    kb__h5_quiet_begin(&quiet);
    int rc = append_impl(w, s, err);
    kb__h5_quiet_end(&quiet);
    return rc;
}

/* ------------------------------------------------------------------ finish */

/* Closes every HDF5 object and the file; returns < 0 if closing failed. */
static herr_t close_h5(kb_state_writer *w)
{
    for (int q = 0; q < KB__STATE_MAX_QUANTITIES; q++)
        if (w->steps[q] >= 0)
            H5Dclose(w->steps[q]);
    for (int b = 0; b < KB_BODY_COUNT; b++) {
        if (w->pressure[b] >= 0)
            H5Dclose(w->pressure[b]);
        if (w->moved[b] >= 0)
            H5Dclose(w->moved[b]);
        w->pressure[b] = w->moved[b] = -1;
    }
    hid_t *extra[5] = {&w->face_vm, &w->face_eqps, &w->vol_u, &w->vol_vm, &w->vol_eqps};
    for (int i = 0; i < 5; i++) {
        if (*extra[i] >= 0)
            H5Dclose(*extra[i]);
        *extra[i] = -1;
    }
    for (int q = 0; q < KB__STATE_MAX_QUANTITIES; q++)
        w->steps[q] = -1;
    herr_t rc = w->file >= 0 ? H5Fclose(w->file) : 0;
    w->file = -1;
    return rc;
}

static int finish_impl(kb_state_writer *w, int complete, double wall_time_s, kb_error *err)
{
    KB_CHECK(err, w, KB_EINPUT, "state: finish without a writer");
    KB_CHECK(err, !w->finished, KB_EINPUT, "%s: finished twice", w->h5_path);
    KB_CALL(flush_pending(w, err));
    herr_t rc = kb__h5_write_attr_int(w->file, "complete", complete ? 1 : 0);
    rc |= kb__h5_write_attr_double(w->file, "wall_time_s", wall_time_s);
    if (w->n_snaps > 0) {
        hid_t xdmf = H5Gopen2(w->file, "xdmf", H5P_DEFAULT);
        hsize_t n = (hsize_t)w->n_snaps;
        rc |= xdmf < 0 ? -1
                       : kb__h5_write_array(xdmf, "snapshot_steps", H5T_STD_I32LE, H5T_NATIVE_INT, 1,
                                            &n, w->snap_steps);
        if (xdmf >= 0)
            H5Gclose(xdmf);
    }
    KB__H5_CHECK(err, rc >= 0, "%s: cannot write the closing attributes", w->h5_path);
    KB__H5_CHECK(err, close_h5(w) >= 0, "%s: cannot close", w->h5_path);
    w->finished = 1;
    int bad = fclose(w->csv) != 0;
    w->csv = NULL;
    KB_CHECK(err, !bad, KB_EFAIL, "%s: write failed: %s", w->csv_path, strerror(errno));
    kb__xdmf_volume vol = {w->n_nodes, w->n_elements, w->n_faces, w->tray_vertices, w->tray_triangles};
    KB_CALL(kb__xdmf_write(w->xdmf_path, "state.h5", KB__XDMF3, w->bodies, &vol, w->n_rows, w->times,
                           w->n_snaps, w->snap_steps, err));
    return kb__xdmf_write(w->xdmf2_path, "state.h5", KB__XDMF2, w->bodies, &vol, w->n_rows, w->times,
                          w->n_snaps, w->snap_steps, err);
}

int kb_state_writer_finish(kb_state_writer *w, int complete, double wall_time_s, kb_error *err)
{
    kb__h5_quiet quiet;
    kb__h5_quiet_begin(&quiet);
    int rc = finish_impl(w, complete, wall_time_s, err);
    kb__h5_quiet_end(&quiet);
    return rc;
}

void kb_state_writer_destroy(kb_state_writer **pw)
{
    if (!pw || !*pw)
        return;
    kb_state_writer *w = *pw;
    kb__h5_quiet quiet;
    kb__h5_quiet_begin(&quiet);
    if (!w->finished && w->file >= 0) {
        /* destroyed without finish (an aborted run): keep the rows appended */
        kb_error ignored = {0};
        flush_pending(w, &ignored);
    }
    close_h5(w);
    kb__h5_quiet_end(&quiet);
    if (w->csv)
        fclose(w->csv);
    for (int b = 0; b < KB_BODY_COUNT; b++)
        kb_free(w->vertices[b]);
    kb_free(w->scratch);
    kb_free(w->times);
    kb_free(w->snap_steps);
    kb_free(w);
    *pw = NULL;
}
