/* kb_state_reader.c - reads state.h5 (layout in docs/state.md). Everything is
 * checked at open (format attribute, every /steps dataset and its shape, the
 * meshes, the pressure fields), so read_step only fails on I/O errors or a
 * step out of range. All failures name the file and what is missing. */
#include <errno.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#include "kb_state_internal.h"
#include "kb_util.h"

enum { STR_VERSION, STR_REVISION, STR_STUDY, STR_STUDY_TEXT, STR_CYCLE, STR_LOAD_SOURCE,
       STR_LOAD_HASH, STR_LOAD_PROVENANCE, STR_UNMEASURED, STR_FILL_NOTE, STR_COUNT };

struct kb_state_reader {
    char path[KB__STATE_PATH_MAX + 16];
    hid_t file;
    hid_t steps[KB__STATE_MAX_QUANTITIES];
    hid_t pressure[KB_BODY_COUNT];     /* insert, patella; -1 without faces */
    hsize_t pressure_dims[KB_BODY_COUNT][2];
    kb_run_info info;
    char *strings[STR_COUNT];
    double *vertices[KB_BODY_COUNT];
    int32_t *triangles[KB_BODY_COUNT];
    int32_t *faces[KB_BODY_COUNT];
    float *pressure_values[KB_BODY_COUNT];
    /* deformable runs */
    double *volume_nodes;
    int32_t *volume_hexahedra;
    double *tray_vertices;             /* NULL without /mesh/tray */
    int32_t *tray_triangles;
    hid_t face_vm, face_eqps;          /* -1 for a rigid run */
    hsize_t face_dims[2];
    float *face_vm_values, *face_eqps_values;
    int rows, complete;
    double wall_time_s;
};

static int resolve_path(const char *path, char *out, size_t size, kb_error *err)
{
    struct stat st;
    KB_CHECK(err, path && path[0], KB_EINPUT, "state: no state file given");
    KB_CHECK(err, stat(path, &st) == 0, KB_EINPUT, "%s: cannot open: %s", path, strerror(errno));
    int n = S_ISDIR(st.st_mode) ? snprintf(out, size, "%s/state.h5", path)
                                : snprintf(out, size, "%s", path);
    KB_CHECK(err, n > 0 && (size_t)n < size, KB_EINPUT, "state: path too long: %s", path);
    KB_CHECK(err, stat(out, &st) == 0, KB_EINPUT, "%s: cannot open: %s", out, strerror(errno));
    return KB_OK;
}

static int open_file(kb_state_reader *r, kb_error *err)
{
    htri_t is_h5 = H5Fis_hdf5(r->path);
    KB_CHECK(err, is_h5 > 0, KB_EINPUT, "%s: not an HDF5 file (expected a kneebench state.h5)",
             r->path);
    r->file = H5Fopen(r->path, H5F_ACC_RDONLY, H5P_DEFAULT);
    if (r->file < 0)
        return kb__h5_error(err, KB_EINPUT, __FILE__, __LINE__, "%s: cannot open as HDF5", r->path);
    char *format = NULL;
    int rc = kb__h5_read_attr_string(r->file, r->path, "format", &format, err);
    if (rc == KB_OK && strcmp(format, KB__STATE_FORMAT) != 0)
        rc = kb_error_set(err, KB_EINPUT, __FILE__, __LINE__,
                          "%s: attribute 'format' is '%s', expected '%s'", r->path, format,
                          KB__STATE_FORMAT);
    kb_free(format);
    KB_CALL(rc);
    int version = 0;
    KB_CALL(kb__h5_read_attr_int(r->file, r->path, "format_version", &version, err));
    KB_CHECK(err, version == KB__STATE_FORMAT_VERSION, KB_EINPUT,
             "%s: format_version %d, this kneebench reads version %d", r->path, version,
             KB__STATE_FORMAT_VERSION);
    return KB_OK;
}

static int read_provenance(kb_state_reader *r, kb_error *err)
{
    static const char *const names[STR_COUNT] = {"program_version", "git_revision", "study_name",
                                                 NULL, "cycle_name", "load_source", "load_hash",
                                                 "load_provenance", "unmeasured", "fill_note"};
    hid_t f = r->file;
    for (int k = 0; k < STR_COUNT; k++)
        if (k >= STR_LOAD_PROVENANCE && H5Aexists(f, names[k]) <= 0) /* older files */
            r->strings[k] = kb_calloc(1, 1);
        else if (names[k])
            KB_CALL(kb__h5_read_attr_string(f, r->path, names[k], &r->strings[k], err));
    KB_CALL(kb__h5_read_string_dataset(f, r->path, "/provenance/study.yaml",
                                       &r->strings[STR_STUDY_TEXT], err));
    kb_run_info *in = &r->info;
    char *end = NULL;
    errno = 0;
    in->load_hash = strtoull(r->strings[STR_LOAD_HASH], &end, 16);
    KB_CHECK(err, errno == 0 && end && *end == '\0' && end != r->strings[STR_LOAD_HASH],
             KB_EINPUT, "%s: attribute 'load_hash' is '%s', expected 16 hex digits", r->path,
             r->strings[STR_LOAD_HASH]);
    in->program_version = r->strings[STR_VERSION];
    in->git_revision = r->strings[STR_REVISION];
    in->study_name = r->strings[STR_STUDY];
    in->study_text = r->strings[STR_STUDY_TEXT];
    in->cycle_name = r->strings[STR_CYCLE];
    in->load_source = r->strings[STR_LOAD_SOURCE];
    KB_CALL(kb__h5_read_attr_int(f, r->path, "synthetic", &in->synthetic, err));
    in->measured = 0;
    if (H5Aexists(f, "measured") > 0)
        KB_CALL(kb__h5_read_attr_int(f, r->path, "measured", &in->measured, err));
    in->load_provenance = r->strings[STR_LOAD_PROVENANCE];
    in->unmeasured = r->strings[STR_UNMEASURED];
    in->fill_note = r->strings[STR_FILL_NOTE];
    KB_CALL(kb__h5_read_attr_int(f, r->path, "with_patella", &in->with_patella, err));
    KB_CALL(kb__h5_read_attr_double(f, r->path, "body_weight_N", &in->body_weight_N, err));
    KB_CALL(kb__h5_read_attr_int(f, r->path, "n_steps", &in->n_steps, err));
    KB_CALL(kb__h5_read_attr_int(f, r->path, "steps_written", &r->rows, err));
    KB_CALL(kb__h5_read_attr_int(f, r->path, "complete", &r->complete, err));
    KB_CALL(kb__h5_read_attr_double(f, r->path, "wall_time_s", &r->wall_time_s, err));
    KB_CHECK(err, r->rows >= 0, KB_EINPUT, "%s: steps_written = %d, expected >= 0", r->path,
             r->rows);
    return KB_OK;
}

/* Reads a whole fixed-size dataset (rank 1 or 2, trailing dim = cols) into a
 * kb_malloc'd array; *n receives the number of rows. */
static int read_array(kb_state_reader *r, const char *name, int rank, hsize_t cols,
                      hid_t mem_type, size_t elem, void **out, size_t *n, kb_error *err)
{
    hid_t d;
    hsize_t dims[2] = {0, 1};
    KB_CALL(kb__h5_open_dataset(r->file, r->path, name, rank, &cols, dims, &d, err));
    size_t count = (size_t)dims[0] * (rank == 2 ? (size_t)cols : 1);
    *out = kb_malloc(count * elem + 1);
    herr_t rc = !*out ? -1 : count ? H5Dread(d, mem_type, H5S_ALL, H5S_ALL, H5P_DEFAULT, *out) : 0;
    H5Dclose(d);
    *n = (size_t)dims[0];
    if (rc < 0)
        return kb__h5_error(err, KB_EFAIL, __FILE__, __LINE__, "%s: cannot read %s", r->path, name);
    return KB_OK;
}

static int check_indices(const kb_state_reader *r, const char *name, const int32_t *idx,
                         size_t n, size_t limit, kb_error *err)
{
    for (size_t i = 0; i < n; i++)
        KB_CHECK(err, idx[i] >= 0 && (size_t)idx[i] < limit, KB_EINPUT,
                 "%s: %s entry %zu is %d, expected 0..%zu", r->path, name, i, (int)idx[i],
                 limit ? limit - 1 : 0);
    return KB_OK;
}

static int read_meshes(kb_state_reader *r, kb_error *err)
{
    char name[128];
    for (int b = 0; b < KB_BODY_COUNT; b++) {
        kb_state_mesh *m = &r->info.mesh[b];
        const char *body = kb__body_names[b];
        snprintf(name, sizeof name, "/mesh/%s/vertices", body);
        KB_CALL(read_array(r, name, 2, 3, H5T_NATIVE_DOUBLE, sizeof(double),
                           (void **)&r->vertices[b], &m->n_vertices, err));
        snprintf(name, sizeof name, "/mesh/%s/triangles", body);
        KB_CALL(read_array(r, name, 2, 3, H5T_NATIVE_INT32, sizeof(int32_t),
                           (void **)&r->triangles[b], &m->n_triangles, err));
        KB_CALL(check_indices(r, name, r->triangles[b], 3 * m->n_triangles, m->n_vertices, err));
        m->vertices = r->vertices[b];
        m->triangles = r->triangles[b];
        if (b == KB_BODY_FEMUR)
            continue;
        size_t *nf = b == KB_BODY_INSERT ? &r->info.n_insert_faces : &r->info.n_patella_faces;
        snprintf(name, sizeof name, "/mesh/%s/pressure_faces", body);
        KB_CALL(read_array(r, name, 1, 1, H5T_NATIVE_INT32, sizeof(int32_t),
                           (void **)&r->faces[b], nf, err));
        KB_CALL(check_indices(r, name, r->faces[b], *nf, m->n_triangles, err));
    }
    r->info.insert_faces = r->faces[KB_BODY_INSERT];
    r->info.patella_faces = r->faces[KB_BODY_PATELLA];
    if (H5Lexists(r->file, "/mesh/insert_volume", H5P_DEFAULT) > 0) {
        kb_state_volume *v = &r->info.insert_volume;
        size_t ne = 0;
        KB_CALL(read_array(r, "/mesh/insert_volume/nodes", 2, 3, H5T_NATIVE_DOUBLE, sizeof(double),
                           (void **)&r->volume_nodes, &v->n_nodes, err));
        KB_CALL(read_array(r, "/mesh/insert_volume/hexahedra", 2, 8, H5T_NATIVE_INT32,
                           sizeof(int32_t), (void **)&r->volume_hexahedra, &ne, err));
        KB_CALL(check_indices(r, "/mesh/insert_volume/hexahedra", r->volume_hexahedra, 8 * ne,
                              v->n_nodes, err));
        KB_CHECK(err, ne > 0, KB_EINPUT, "%s: /mesh/insert_volume has no elements", r->path);
        v->n_elements = ne;
        v->nodes = r->volume_nodes;
        v->hexahedra = r->volume_hexahedra;
    }
    if (H5Lexists(r->file, "/mesh/tray", H5P_DEFAULT) > 0) {
        kb_state_mesh *m = &r->info.tray;
        KB_CALL(read_array(r, "/mesh/tray/vertices", 2, 3, H5T_NATIVE_DOUBLE, sizeof(double),
                           (void **)&r->tray_vertices, &m->n_vertices, err));
        KB_CALL(read_array(r, "/mesh/tray/triangles", 2, 3, H5T_NATIVE_INT32, sizeof(int32_t),
                           (void **)&r->tray_triangles, &m->n_triangles, err));
        KB_CALL(check_indices(r, "/mesh/tray/triangles", r->tray_triangles, 3 * m->n_triangles,
                              m->n_vertices, err));
        m->vertices = r->tray_vertices;
        m->triangles = r->tray_triangles;
    }
    return KB_OK;
}

static int check_rows(const kb_state_reader *r, const char *name, hsize_t rows, kb_error *err)
{
    KB_CHECK(err, rows >= (hsize_t)r->rows, KB_EINPUT,
             "%s: dataset %s has %llu rows, but steps_written = %d", r->path, name,
             (unsigned long long)rows, r->rows);
    return KB_OK;
}

static int open_step_datasets(kb_state_reader *r, kb_error *err)
{
    char name[128];
    hsize_t dims[3];
    for (int q = 0; q < kb__state_n_quantities; q++) {
        const kb__state_quantity *s = &kb__state_quantities[q];
        snprintf(name, sizeof name, "/steps/%s", s->name);
        KB_CALL(kb__h5_open_dataset(r->file, r->path, name, s->rank, s->dims, dims, &r->steps[q],
                                    err));
        KB_CALL(check_rows(r, name, dims[0], err));
    }
    for (int b = KB_BODY_INSERT; b < KB_BODY_COUNT; b++) {
        hsize_t nf = b == KB_BODY_INSERT ? r->info.n_insert_faces : r->info.n_patella_faces;
        if (nf == 0)
            continue; /* no faces, no field (docs/state.md) */
        snprintf(name, sizeof name, "/fields/%s_pressure", kb__body_names[b]);
        KB_CALL(kb__h5_open_dataset(r->file, r->path, name, 2, &nf, r->pressure_dims[b],
                                    &r->pressure[b], err));
        KB_CALL(check_rows(r, name, r->pressure_dims[b][0], err));
        r->pressure_values[b] = kb_malloc((size_t)nf * sizeof(float));
        KB_CHECK(err, r->pressure_values[b], KB_EFAIL, "%s: out of memory", r->path);
    }
    hsize_t nf = r->info.n_insert_faces;
    if (r->info.insert_volume.n_elements > 0 && nf > 0) {
        hsize_t dims[2];
        KB_CALL(kb__h5_open_dataset(r->file, r->path, "/fields/insert_von_mises", 2, &nf,
                                    r->face_dims, &r->face_vm, err));
        KB_CALL(check_rows(r, "/fields/insert_von_mises", r->face_dims[0], err));
        KB_CALL(kb__h5_open_dataset(r->file, r->path, "/fields/insert_eqps", 2, &nf, dims,
                                    &r->face_eqps, err));
        KB_CALL(check_rows(r, "/fields/insert_eqps", dims[0], err));
        r->face_vm_values = kb_malloc((size_t)nf * sizeof(float));
        r->face_eqps_values = kb_malloc((size_t)nf * sizeof(float));
        KB_CHECK(err, r->face_vm_values && r->face_eqps_values, KB_EFAIL, "%s: out of memory",
                 r->path);
    }
    return KB_OK;
}

static int open_impl(const char *path, kb_state_reader *r, kb_error *err)
{
    KB_CALL(resolve_path(path, r->path, sizeof r->path, err));
    KB_CALL(open_file(r, err));
    KB_CALL(read_provenance(r, err));
    KB_CALL(read_meshes(r, err));
    KB_CALL(open_step_datasets(r, err));
    return KB_OK;
}

int kb_state_reader_open(const char *path, kb_state_reader **out, kb_error *err)
{
    *out = NULL;
    kb__h5_init();
    kb_state_reader *r = kb_calloc(1, sizeof *r);
    KB_CHECK(err, r, KB_EFAIL, "state: out of memory");
    r->file = -1;
    for (int q = 0; q < KB__STATE_MAX_QUANTITIES; q++)
        r->steps[q] = -1;
    for (int b = 0; b < KB_BODY_COUNT; b++)
        r->pressure[b] = -1;
    r->face_vm = r->face_eqps = -1;
    kb__h5_quiet quiet;
    kb__h5_quiet_begin(&quiet);
    int rc = open_impl(path, r, err);
    kb__h5_quiet_end(&quiet);
    if (rc != KB_OK) {
        kb_state_reader_destroy(&r);
        return rc;
    }
    *out = r;
    return KB_OK;
}

const kb_run_info *kb_state_reader_info(const kb_state_reader *r)
{
    return &r->info;
}

int kb_state_reader_steps(const kb_state_reader *r)
{
    return r->rows;
}

int kb_state_reader_complete(const kb_state_reader *r)
{
    return r->complete;
}

double kb_state_reader_wall_time(const kb_state_reader *r)
{
    return r->wall_time_s;
}

static int read_step_impl(kb_state_reader *r, int i, kb_step_state *s, kb_error *err)
{
    KB_CHECK(err, r && s, KB_EINPUT, "state: read_step without a reader or a step");
    KB_CHECK(err, i >= 0 && i < r->rows, KB_EINPUT,
             "%s: step %d out of range: %d steps written (0..%d)", r->path, i, r->rows,
             r->rows - 1);
    memset(s, 0, sizeof *s);
    for (int q = 0; q < kb__state_n_quantities; q++) {
        const kb__state_quantity *d = &kb__state_quantities[q];
        hsize_t dims[3] = {0, d->dims[0], d->dims[1]};
        hid_t mem = d->type == KB__Q_INT ? H5T_NATIVE_INT : H5T_NATIVE_DOUBLE;
        KB__H5_CHECK(err, kb__h5_read_row(r->steps[q], (hsize_t)i, d->rank, dims, mem,
                                          (char *)s + d->offset) >= 0,
                     "%s: cannot read step %d of /steps/%s", r->path, i, d->name);
    }
    for (int b = KB_BODY_INSERT; b < KB_BODY_COUNT; b++) {
        if (r->pressure[b] < 0)
            continue;
        KB__H5_CHECK(err, kb__h5_read_row(r->pressure[b], (hsize_t)i, 2, r->pressure_dims[b],
                                          H5T_NATIVE_FLOAT, r->pressure_values[b]) >= 0,
                     "%s: cannot read step %d of /fields/%s_pressure", r->path, i,
                     kb__body_names[b]);
    }
    s->insert_pressure_MPa = r->pressure_values[KB_BODY_INSERT];
    s->patella_pressure_MPa = r->pressure_values[KB_BODY_PATELLA];
    if (r->face_vm >= 0) {
        hsize_t dims[2] = {r->face_dims[0], r->face_dims[1]};
        KB__H5_CHECK(err, kb__h5_read_row(r->face_vm, (hsize_t)i, 2, dims, H5T_NATIVE_FLOAT,
                                          r->face_vm_values) >= 0,
                     "%s: cannot read step %d of /fields/insert_von_mises", r->path, i);
        KB__H5_CHECK(err, kb__h5_read_row(r->face_eqps, (hsize_t)i, 2, dims, H5T_NATIVE_FLOAT,
                                          r->face_eqps_values) >= 0,
                     "%s: cannot read step %d of /fields/insert_eqps", r->path, i);
        s->insert_von_mises_MPa = r->face_vm_values;
        s->insert_eqps = r->face_eqps_values;
    }
    return KB_OK;
}

int kb_state_reader_read_step(kb_state_reader *r, int i, kb_step_state *s, kb_error *err)
{
    kb__h5_quiet quiet;
    kb__h5_quiet_begin(&quiet);
    int rc = read_step_impl(r, i, s, err);
    kb__h5_quiet_end(&quiet);
    return rc;
}

static int read_steps_impl(kb_state_reader *r, int first, int n, kb_step_state *rows,
                           kb_error *err)
{
    KB_CHECK(err, r && rows && n >= 0, KB_EINPUT, "state: read_steps without a reader or rows");
    KB_CHECK(err, first >= 0 && first + n <= r->rows, KB_EINPUT,
             "%s: steps %d..%d out of range: %d steps written (0..%d)", r->path, first,
             first + n - 1, r->rows, r->rows - 1);
    memset(rows, 0, (size_t)n * sizeof *rows);
    if (n == 0)
        return KB_OK;
    double *buf = kb_malloc((size_t)n * 16 * sizeof(double));
    KB_CHECK(err, buf, KB_EFAIL, "%s: out of memory", r->path);
    int rc = KB_OK;
    for (int q = 0; q < kb__state_n_quantities && rc == KB_OK; q++) {
        const kb__state_quantity *d = &kb__state_quantities[q];
        size_t width = kb__quantity_count(d);
        size_t elem = d->type == KB__Q_INT ? sizeof(int) : sizeof(double);
        hsize_t dims[3] = {0, d->dims[0], d->dims[1]};
        hid_t mem = d->type == KB__Q_INT ? H5T_NATIVE_INT : H5T_NATIVE_DOUBLE;
        if (width > 16 || kb__h5_read_rows(r->steps[q], (hsize_t)first, (hsize_t)n, d->rank, dims,
                                           mem, buf) < 0) {
            rc = kb__h5_error(err, KB_EFAIL, __FILE__, __LINE__,
                              "%s: cannot read steps %d..%d of /steps/%s", r->path, first,
                              first + n - 1, d->name);
            break;
        }
        for (int k = 0; k < n; k++)
            memcpy((char *)&rows[k] + d->offset, (const char *)buf + (size_t)k * width * elem,
                   width * elem);
    }
    kb_free(buf);
    return rc;
}

int kb_state_reader_read_steps(kb_state_reader *r, int first, int n, kb_step_state *rows,
                               kb_error *err)
{
    kb__h5_quiet quiet;
    kb__h5_quiet_begin(&quiet);
    int rc = read_steps_impl(r, first, n, rows, err);
    kb__h5_quiet_end(&quiet);
    return rc;
}

void kb_state_reader_destroy(kb_state_reader **pr)
{
    if (!pr || !*pr)
        return;
    kb_state_reader *r = *pr;
    kb__h5_quiet quiet;
    kb__h5_quiet_begin(&quiet);
    for (int q = 0; q < KB__STATE_MAX_QUANTITIES; q++)
        if (r->steps[q] >= 0)
            H5Dclose(r->steps[q]);
    for (int b = 0; b < KB_BODY_COUNT; b++) {
        if (r->pressure[b] >= 0)
            H5Dclose(r->pressure[b]);
        kb_free(r->vertices[b]);
        kb_free(r->triangles[b]);
        kb_free(r->faces[b]);
        kb_free(r->pressure_values[b]);
    }
    if (r->face_vm >= 0)
        H5Dclose(r->face_vm);
    if (r->face_eqps >= 0)
        H5Dclose(r->face_eqps);
    kb_free(r->face_vm_values);
    kb_free(r->face_eqps_values);
    kb_free(r->volume_nodes);
    kb_free(r->tray_vertices);
    kb_free(r->tray_triangles);
    kb_free(r->volume_hexahedra);
    if (r->file >= 0)
        H5Fclose(r->file);
    kb__h5_quiet_end(&quiet);
    for (int k = 0; k < STR_COUNT; k++)
        kb_free(r->strings[k]);
    kb_free(r);
    *pr = NULL;
}
