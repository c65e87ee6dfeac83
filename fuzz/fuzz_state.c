/* fuzz_state.c - the state reader (kb_state_reader_open, read_steps,
 * read_step) on damaged state files.
 *
 * Flipping bytes of an HDF5 file mostly tests libhdf5's own parser, so this
 * target is structure-aware: once per process it writes a small valid run
 * (a rigid run with patella, 4 steps, tiny meshes) with kb_state_writer; each
 * input is then a list of edits applied to a fresh copy through the HDF5
 * API before the reader opens it. Each edit is 4 bytes (op, which, a, b)
 * plus, for some, a payload:
 *   op 0  delete root attribute #which
 *   op 1  replace root attribute #which by the int32 a*256+b-32768
 *   op 2  replace root attribute #which by a string of a bytes (payload)
 *   op 3  delete dataset #which
 *   op 4  replace dataset #which by an int32 / double / float (b % 3)
 *         dataset of rank 1 + b/3 % 2 with a % 17 rows (x 3 columns), filled
 *         from the payload
 *   op 5  set element a of dataset #which (int32 or double, as stored) to a
 *         value from the next 4 payload bytes
 * The reader must refuse every damaged file with KB_EINPUT (or read it when
 * it is still valid), never crash, read out of bounds or leak. */
#define _XOPEN_SOURCE 700
#include <hdf5.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "kb_fuzz.h"
#include "kb_state.h"
#include "kb_util.h"

#define N_STEPS 4
#define MAX_NAMES 256

static char base_path[600], work_path[600];
static char *names[MAX_NAMES]; /* dataset paths of the valid file */
static int n_names;
static char *attrs[64];        /* root attribute names */
static int n_attrs;

static herr_t collect(hid_t obj, const char *name, const H5O_info_t *info, void *data)
{
    (void)obj;
    (void)data;
    if (info->type == H5O_TYPE_DATASET && n_names < MAX_NAMES)
        names[n_names++] = strdup(name);
    return 0;
}

static herr_t collect_attr(hid_t loc, const char *name, const H5A_info_t *info, void *data)
{
    (void)loc;
    (void)info;
    (void)data;
    if (n_attrs < 64)
        attrs[n_attrs++] = strdup(name);
    return 0;
}

static int write_base(void)
{
    static const double femur_v[] = {0, 0, 0, 10, 0, 0, 0, 10, 0, 0, 0, 10};
    static const int32_t femur_t[] = {0, 1, 2, 0, 1, 3, 0, 2, 3, 1, 2, 3};
    static const double insert_v[] = {-20, -20, 0, 20, -20, 0, 20, 20, 0, -20, 20, 0, 0, 0, -5};
    static const int32_t insert_t[] = {0, 1, 2, 0, 2, 3, 0, 1, 4, 1, 2, 4};
    static const int32_t insert_faces[] = {1, 0};
    static const double patella_v[] = {0, 0, 0, 5, 0, 0, 0, 5, 0};
    static const int32_t patella_t[] = {0, 1, 2};
    static const int32_t patella_faces[] = {0};
    const char *dir = kb__fuzz_dir();
    if (!dir)
        return 0;
    char run[400];
    snprintf(run, sizeof run, "%s/run", dir);
    kb_error err = {0};
    if (kb_mkdir_p(run, &err) != KB_OK)
        return 0;
    kb_run_info in = {0};
    in.program_version = "fuzz";
    in.git_revision = "fuzz";
    in.study_name = "fuzz";
    in.study_text = "name: fuzz\n";
    in.cycle_name = "kneebend";
    in.load_source = "built-in synthetic";
    in.load_hash = 0x0123456789abcdefULL;
    in.synthetic = 1;
    in.with_patella = 1;
    in.body_weight_N = 750;
    in.n_steps = N_STEPS - 1;
    in.mesh[KB_BODY_FEMUR] = (kb_state_mesh){4, 4, femur_v, femur_t};
    in.mesh[KB_BODY_INSERT] = (kb_state_mesh){5, 4, insert_v, insert_t};
    in.mesh[KB_BODY_PATELLA] = (kb_state_mesh){3, 1, patella_v, patella_t};
    in.n_insert_faces = 2;
    in.insert_faces = insert_faces;
    in.n_patella_faces = 1;
    in.patella_faces = patella_faces;
    kb_state_writer *w = NULL;
    if (kb_state_writer_create(run, &in, &w, &err) != KB_OK)
        return 0;
    for (int i = 0; i < N_STEPS; i++) {
        kb_step_state s;
        memset(&s, 0, sizeof s);
        float ip[2] = {1.0f * i, 2.0f}, pp[1] = {3.0f};
        s.step = i;
        s.reason = 1;
        s.time_s = 0.1 * i;
        s.flexion_deg = 10.0 * i;
        s.insert_pressure_MPa = ip;
        s.patella_pressure_MPa = pp;
        if (kb_state_writer_append(w, &s, &err) != KB_OK)
            break;
    }
    int rc = kb_state_writer_finish(w, 1, 1.0, &err);
    kb_state_writer_destroy(&w);
    if (rc != KB_OK)
        return 0;
    snprintf(base_path, sizeof base_path, "%s/state.h5", run);
    snprintf(work_path, sizeof work_path, "%s/work.h5", dir);
    hid_t f = H5Fopen(base_path, H5F_ACC_RDONLY, H5P_DEFAULT);
    if (f < 0)
        return 0;
    H5Ovisit2(f, H5_INDEX_NAME, H5_ITER_INC, collect, NULL, H5O_INFO_BASIC);
    H5Aiterate2(f, H5_INDEX_NAME, H5_ITER_INC, NULL, collect_attr, NULL);
    H5Fclose(f);
    return n_names > 0;
}

static int copy_base(void)
{
    char *text = NULL;
    size_t len = 0;
    kb_error err = {0};
    if (kb_read_file(base_path, &text, &len, &err) != KB_OK)
        return 0;
    int rc = kb_write_file(work_path, text, len, &err);
    kb_free(text);
    return rc == KB_OK;
}

/* Takes n payload bytes (zeros past the end). */
static void take(const uint8_t **p, const uint8_t *end, void *out, size_t n)
{
    size_t have = (size_t)(end - *p) < n ? (size_t)(end - *p) : n;
    memset(out, 0, n);
    memcpy(out, *p, have);
    *p += have;
}

static void replace_dataset(hid_t f, const char *name, int a, int b, const uint8_t **p,
                            const uint8_t *end)
{
    static const hid_t *types[3] = {&H5T_NATIVE_INT32_g, &H5T_NATIVE_DOUBLE_g, &H5T_NATIVE_FLOAT_g};
    static const size_t sizes[3] = {4, 8, 4};
    int t = b % 3, rank = 1 + (b / 3) % 2;
    hsize_t dims[2] = {(hsize_t)(a % 17), 3};
    H5Ldelete(f, name, H5P_DEFAULT);
    hid_t space = H5Screate_simple(rank, dims, NULL);
    hid_t lcpl = H5Pcreate(H5P_LINK_CREATE);
    H5Pset_create_intermediate_group(lcpl, 1);
    hid_t d = H5Dcreate2(f, name, *types[t], space, lcpl, H5P_DEFAULT, H5P_DEFAULT);
    size_t count = (size_t)dims[0] * (rank == 2 ? 3 : 1);
    if (d >= 0 && count) {
        unsigned char *buf = calloc(count, sizeof(double));
        take(p, end, buf, count * sizes[t]);
        H5Dwrite(d, *types[t], H5S_ALL, H5S_ALL, H5P_DEFAULT, buf);
        free(buf);
    }
    if (d >= 0)
        H5Dclose(d);
    H5Pclose(lcpl);
    H5Sclose(space);
}

static void set_element(hid_t f, const char *name, int a, const uint8_t **p, const uint8_t *end)
{
    hid_t d = H5Dopen2(f, name, H5P_DEFAULT);
    if (d < 0)
        return;
    hid_t space = H5Dget_space(d), type = H5Dget_type(d);
    hssize_t n = H5Sget_simple_extent_npoints(space);
    if (n > 0 && H5Tget_class(type) != H5T_STRING) {
        int is_int = H5Tget_class(type) == H5T_INTEGER;
        hid_t mem = is_int ? H5T_NATIVE_INT32 : H5T_NATIVE_DOUBLE;
        double *buf = calloc((size_t)n, sizeof(double));
        if (buf && H5Dread(d, mem, H5S_ALL, H5S_ALL, H5P_DEFAULT, buf) >= 0) {
            int32_t v;
            take(p, end, &v, 4);
            if (is_int)
                ((int32_t *)buf)[a % n] = v;
            else
                buf[a % n] = (double)v / 16.0;
            H5Dwrite(d, mem, H5S_ALL, H5S_ALL, H5P_DEFAULT, buf);
        }
        free(buf);
    }
    H5Tclose(type);
    H5Sclose(space);
    H5Dclose(d);
}

static void edit(const uint8_t *data, size_t size)
{
    hid_t f = H5Fopen(work_path, H5F_ACC_RDWR, H5P_DEFAULT);
    if (f < 0)
        return;
    const uint8_t *p = data, *end = data + size;
    for (int k = 0; k < 16 && end - p >= 4; k++) {
        int op = p[0] % 6, which = p[1], a = p[2], b = p[3];
        p += 4;
        const char *attr = attrs[which % n_attrs];
        const char *ds = names[which % n_names];
        switch (op) {
        case 0:
            H5Adelete(f, attr);
            break;
        case 1: {
            H5Adelete(f, attr);
            int32_t v = a * 256 + b - 32768;
            hid_t s = H5Screate(H5S_SCALAR);
            hid_t at = H5Acreate2(f, attr, H5T_NATIVE_INT32, s, H5P_DEFAULT, H5P_DEFAULT);
            if (at >= 0) {
                H5Awrite(at, H5T_NATIVE_INT32, &v);
                H5Aclose(at);
            }
            H5Sclose(s);
            break;
        }
        case 2: {
            H5Adelete(f, attr);
            char text[256];
            take(&p, end, text, (size_t)a);
            text[a < 255 ? a : 255] = '\0';
            hid_t t = H5Tcopy(H5T_C_S1);
            H5Tset_size(t, (size_t)(a ? a : 1));
            hid_t s = H5Screate(H5S_SCALAR);
            hid_t at = H5Acreate2(f, attr, t, s, H5P_DEFAULT, H5P_DEFAULT);
            if (at >= 0) {
                H5Awrite(at, t, text);
                H5Aclose(at);
            }
            H5Sclose(s);
            H5Tclose(t);
            break;
        }
        case 3:
            H5Ldelete(f, ds, H5P_DEFAULT);
            break;
        case 4:
            replace_dataset(f, ds, a, b, &p, end);
            break;
        default:
            set_element(f, ds, a, &p, end);
            break;
        }
    }
    H5Fclose(f);
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    static int ready = -1;
    if (ready < 0) {
        H5Eset_auto2(H5E_DEFAULT, NULL, NULL);
        ready = write_base();
    }
    if (!ready || !copy_base())
        return 0;
    edit(data, size);
    kb_error err = {0};
    kb_state_reader *r = NULL;
    int rc = kb_state_reader_open(work_path, &r, &err);
    if (rc == KB_OK) {
        int n = kb_state_reader_steps(r);
        kb_step_state *rows = n > 0 && n < 1000 ? calloc((size_t)n, sizeof *rows) : NULL;
        if (rows)
            rc = kb_state_reader_read_steps(r, 0, n, rows, &err);
        free(rows);
        for (int i = 0; rc == KB_OK && i < n && i < 8; i++) {
            kb_step_state s;
            rc = kb_state_reader_read_step(r, i, &s, &err);
        }
        kb_state_reader_read_step(r, n, &(kb_step_state){0}, &err); /* out of range: refused */
    }
    kb__fuzz_report(rc, &err);
    kb_state_reader_destroy(&r);
    return 0;
}
