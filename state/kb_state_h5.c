/* kb_state_h5.c - small HDF5 helpers for the state writer and reader:
 * attributes, strings, fixed arrays, extendible one-row-per-step datasets,
 * and turning HDF5's error stack into a kb_error message. */
#include <errno.h>
#include <stdarg.h>
#include <stdatomic.h>
#include <string.h>

#include "kb_state_internal.h"
#include "kb_util.h"

void kb__h5_init(void)
{
    static atomic_int done;
    /* No library shutdown at exit: after a write failure (a full disk) HDF5
     * 1.10 keeps the file half-closed, and its exit handler then closes it
     * again and crashes (SIGSEGV in H5F__close_cb), turning exit status 1
     * into 139. Every file kneebench writes is closed explicitly; the kernel
     * releases the rest. Must run before any other HDF5 call. */
    if (!atomic_exchange(&done, 1))
        H5dont_atexit();
}

void kb__h5_quiet_begin(kb__h5_quiet *q)
{
    q->func = NULL;
    q->data = NULL;
    H5Eget_auto2(H5E_DEFAULT, &q->func, &q->data);
    H5Eset_auto2(H5E_DEFAULT, NULL, NULL);
}

void kb__h5_quiet_end(const kb__h5_quiet *q)
{
    H5Eset_auto2(H5E_DEFAULT, q->func, q->data);
}

static herr_t first_error(unsigned n, const H5E_error2_t *e, void *data)
{
    char *buf = data;
    if (n == 0 && e->desc) {
        snprintf(buf, 256, "%s", e->desc);
        for (char *p = buf; *p; p++)
            if (*p == '\n' || *p == '\r')
                *p = ' '; /* one-line messages */
    }
    return 0;
}

int kb__h5_error(kb_error *err, int status, const char *src_file, int src_line,
                 const char *fmt, ...)
{
    int os_error = errno; /* what the failed write left: a full disk, a quota */
    char msg[KB_ERROR_MSG_MAX], h5[256] = "";
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(msg, sizeof msg, fmt, ap);
    va_end(ap);
    /* Walking upward starts at the most specific entry (the root cause). */
    H5Ewalk2(H5E_DEFAULT, H5E_WALK_UPWARD, first_error, h5);
    H5Eclear2(H5E_DEFAULT);
    if ((os_error == ENOSPC || os_error == EDQUOT || os_error == EFBIG) && !strstr(h5, "errno")) {
        size_t n = strlen(h5);
        snprintf(h5 + n, sizeof h5 - n, "%s%s", n ? ": " : "", strerror(os_error));
    }
    if (h5[0])
        return kb_error_set(err, status, src_file, src_line, "%s (HDF5: %s)", msg, h5);
    return kb_error_set(err, status, src_file, src_line, "%s", msg);
}

/* ------------------------------------------------------------------ writing */

static herr_t write_attr(hid_t obj, const char *name, hid_t file_type, hid_t mem_type,
                         const void *value)
{
    if (H5Aexists(obj, name) > 0 && H5Adelete(obj, name) < 0)
        return -1;
    hid_t space = H5Screate(H5S_SCALAR);
    hid_t attr = H5Acreate2(obj, name, file_type, space, H5P_DEFAULT, H5P_DEFAULT);
    herr_t rc = attr < 0 ? -1 : H5Awrite(attr, mem_type, value);
    if (attr >= 0)
        H5Aclose(attr);
    H5Sclose(space);
    return rc;
}

static hid_t string_type(size_t len)
{
    hid_t t = H5Tcopy(H5T_C_S1);
    H5Tset_size(t, len + 1);
    H5Tset_strpad(t, H5T_STR_NULLTERM);
    H5Tset_cset(t, H5T_CSET_UTF8);
    return t;
}

herr_t kb__h5_write_attr_string(hid_t obj, const char *name, const char *value)
{
    if (!value)
        value = "";
    hid_t t = string_type(strlen(value));
    herr_t rc = write_attr(obj, name, t, t, value);
    H5Tclose(t);
    return rc;
}

herr_t kb__h5_write_attr_int(hid_t obj, const char *name, int value)
{
    return write_attr(obj, name, H5T_STD_I32LE, H5T_NATIVE_INT, &value);
}

herr_t kb__h5_write_attr_double(hid_t obj, const char *name, double value)
{
    return write_attr(obj, name, H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, &value);
}

herr_t kb__h5_write_string_dataset(hid_t loc, const char *name, const char *text)
{
    if (!text)
        text = "";
    hid_t t = string_type(strlen(text));
    hid_t space = H5Screate(H5S_SCALAR);
    hid_t d = H5Dcreate2(loc, name, t, space, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT);
    herr_t rc = d < 0 ? -1 : H5Dwrite(d, t, H5S_ALL, H5S_ALL, H5P_DEFAULT, text);
    if (d >= 0)
        H5Dclose(d);
    H5Sclose(space);
    H5Tclose(t);
    return rc;
}

herr_t kb__h5_write_array(hid_t loc, const char *name, hid_t file_type, hid_t mem_type,
                          int rank, const hsize_t *dims, const void *data)
{
    hid_t space = H5Screate_simple(rank, dims, NULL);
    if (space < 0)
        return -1;
    hid_t d = H5Dcreate2(loc, name, file_type, space, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT);
    herr_t rc = d < 0 ? -1 : 0;
    if (rc == 0 && H5Sget_simple_extent_npoints(space) > 0)
        rc = H5Dwrite(d, mem_type, H5S_ALL, H5S_ALL, H5P_DEFAULT, data);
    if (d >= 0)
        H5Dclose(d);
    H5Sclose(space);
    return rc;
}

hid_t kb__h5_create_rows(hid_t loc, const char *name, hid_t file_type, int rank,
                         const hsize_t *row_dims, hsize_t chunk_rows, int compress)
{
    hsize_t dims[3] = {0}, maxdims[3] = {H5S_UNLIMITED}, chunk[3] = {chunk_rows};
    size_t chunk_bytes = H5Tget_size(file_type) * (size_t)chunk_rows;
    for (int d = 1; d < rank; d++) {
        dims[d] = maxdims[d] = chunk[d] = row_dims[d - 1];
        chunk_bytes *= (size_t)row_dims[d - 1];
    }
    hid_t space = H5Screate_simple(rank, dims, maxdims);
    hid_t dcpl = H5Pcreate(H5P_DATASET_CREATE);
    hid_t dapl = H5Pcreate(H5P_DATASET_ACCESS);
    H5Pset_chunk(dcpl, rank, chunk);
    if (compress) {
        H5Pset_shuffle(dcpl);
        H5Pset_deflate(dcpl, 1); /* level 1: ~3x faster than 4, files ~10 % larger */
    }
    /* The default 1 MiB cache cannot hold one large chunk (ENVIRONMENT.md):
     * keep two chunks; w0 = 1 evicts chunks that were written in full. */
    size_t cache = 2 * chunk_bytes > (1u << 20) ? 2 * chunk_bytes : (1u << 20);
    H5Pset_chunk_cache(dapl, 521, cache, 1.0);
    hid_t d = H5Dcreate2(loc, name, file_type, space, H5P_DEFAULT, dcpl, dapl);
    H5Pclose(dapl);
    H5Pclose(dcpl);
    H5Sclose(space);
    return d;
}

herr_t kb__h5_append_row(hid_t dset, hsize_t row, hid_t mem_type, const void *values)
{
    return kb__h5_append_rows(dset, row, 1, mem_type, values);
}

herr_t kb__h5_append_rows(hid_t dset, hsize_t row, hsize_t rows, hid_t mem_type, const void *values)
{
    hsize_t dims[3] = {0}, start[3] = {row}, count[3] = {rows};
    hid_t space = H5Dget_space(dset);
    int rank = H5Sget_simple_extent_dims(space, dims, NULL);
    H5Sclose(space);
    if (rank < 1 || rank > 3)
        return -1;
    for (int d = 1; d < rank; d++)
        count[d] = dims[d];
    dims[0] = row + rows;
    if (H5Dset_extent(dset, dims) < 0)
        return -1;
    space = H5Dget_space(dset);
    /* the memory space has the selection's own shape: HDF5 then copies
     * whole rows instead of iterating element by element */
    hid_t mem = H5Screate_simple(rank, count, NULL);
    herr_t rc = H5Sselect_hyperslab(space, H5S_SELECT_SET, start, NULL, count, NULL);
    if (rc >= 0)
        rc = H5Dwrite(dset, mem_type, mem, space, H5P_DEFAULT, values);
    H5Sclose(mem);
    H5Sclose(space);
    return rc;
}

/* ------------------------------------------------------------------ reading */

/* Reads a string attribute (is_attr) or scalar string dataset, fixed or
 * variable length, into a kb_malloc'd NUL-terminated copy. */
static int read_string(hid_t obj, int is_attr, const char *file, const char *name,
                       char **out, kb_error *err)
{
    *out = NULL;
    hid_t t = is_attr ? H5Aget_type(obj) : H5Dget_type(obj);
    if (t < 0 || H5Tget_class(t) != H5T_STRING) {
        if (t >= 0)
            H5Tclose(t);
        KB_FAIL(err, KB_EINPUT, "%s: %s '%s' is not a string", file,
                is_attr ? "attribute" : "dataset", name);
    }
    hid_t mem = H5Tcopy(t);
    int rc = KB_OK;
    if (H5Tis_variable_str(t) > 0) {
        char *v = NULL;
        herr_t h = is_attr ? H5Aread(obj, mem, &v) : H5Dread(obj, mem, H5S_ALL, H5S_ALL, H5P_DEFAULT, &v);
        size_t n = (h >= 0 && v) ? strlen(v) : 0;
        *out = h >= 0 ? kb_malloc(n + 1) : NULL;
        if (*out) {
            memcpy(*out, v ? v : "", n);
            (*out)[n] = '\0';
        }
        if (v)
            H5free_memory(v);
    } else {
        size_t n = H5Tget_size(t);
        *out = kb_calloc(n + 1, 1);
        herr_t h = !*out ? -1
                   : is_attr ? H5Aread(obj, mem, *out)
                             : H5Dread(obj, mem, H5S_ALL, H5S_ALL, H5P_DEFAULT, *out);
        if (h < 0) {
            kb_free(*out);
            *out = NULL;
        }
    }
    H5Tclose(mem);
    H5Tclose(t);
    if (!*out)
        rc = kb__h5_error(err, KB_EINPUT, __FILE__, __LINE__, "%s: cannot read string '%s'", file, name);
    return rc;
}

static int open_attr(hid_t obj, const char *file, const char *name, hid_t *attr, kb_error *err)
{
    KB_CHECK(err, H5Aexists(obj, name) > 0, KB_EINPUT, "%s: missing attribute '%s'", file, name);
    *attr = H5Aopen(obj, name, H5P_DEFAULT);
    if (*attr < 0)
        return kb__h5_error(err, KB_EINPUT, __FILE__, __LINE__, "%s: cannot open attribute '%s'",
                            file, name);
    return KB_OK;
}

int kb__h5_read_attr_string(hid_t obj, const char *file, const char *name, char **out,
                            kb_error *err)
{
    hid_t a = H5I_INVALID_HID;
    *out = NULL;
    KB_CALL(open_attr(obj, file, name, &a, err));
    int rc = read_string(a, 1, file, name, out, err);
    H5Aclose(a);
    return rc;
}

static int read_attr_number(hid_t obj, const char *file, const char *name, hid_t mem_type,
                            void *out, kb_error *err)
{
    hid_t a = H5I_INVALID_HID;
    KB_CALL(open_attr(obj, file, name, &a, err));
    hid_t t = H5Aget_type(a), space = H5Aget_space(a);
    H5T_class_t cls = H5Tget_class(t);
    int ok = (cls == H5T_INTEGER || cls == H5T_FLOAT) && H5Sget_simple_extent_npoints(space) == 1;
    herr_t h = ok ? H5Aread(a, mem_type, out) : -1;
    H5Sclose(space);
    H5Tclose(t);
    H5Aclose(a);
    if (h < 0)
        return kb__h5_error(err, KB_EINPUT, __FILE__, __LINE__,
                            "%s: attribute '%s' is not a single number", file, name);
    return KB_OK;
}

int kb__h5_read_attr_int(hid_t obj, const char *file, const char *name, int *out, kb_error *err)
{
    return read_attr_number(obj, file, name, H5T_NATIVE_INT, out, err);
}

int kb__h5_read_attr_double(hid_t obj, const char *file, const char *name, double *out,
                            kb_error *err)
{
    return read_attr_number(obj, file, name, H5T_NATIVE_DOUBLE, out, err);
}

static int exists(hid_t loc, const char *name)
{
    /* H5Lexists fails (< 0) when an intermediate group is missing: same answer. */
    return H5Lexists(loc, name, H5P_DEFAULT) > 0;
}

int kb__h5_read_string_dataset(hid_t loc, const char *file, const char *name, char **out,
                               kb_error *err)
{
    *out = NULL;
    KB_CHECK(err, exists(loc, name), KB_EINPUT, "%s: missing dataset %s", file, name);
    hid_t d = H5Dopen2(loc, name, H5P_DEFAULT);
    if (d < 0)
        return kb__h5_error(err, KB_EINPUT, __FILE__, __LINE__, "%s: cannot open dataset %s",
                            file, name);
    int rc = read_string(d, 0, file, name, out, err);
    H5Dclose(d);
    return rc;
}

int kb__h5_open_dataset(hid_t loc, const char *file, const char *name, int rank,
                        const hsize_t *expect, hsize_t *dims, hid_t *out, kb_error *err)
{
    *out = -1;
    KB_CHECK(err, exists(loc, name), KB_EINPUT, "%s: missing dataset %s", file, name);
    hid_t d = H5Dopen2(loc, name, H5P_DEFAULT);
    if (d < 0)
        return kb__h5_error(err, KB_EINPUT, __FILE__, __LINE__, "%s: cannot open dataset %s",
                            file, name);
    hid_t space = H5Dget_space(d);
    int got = H5Sget_simple_extent_ndims(space);
    hsize_t shape[H5S_MAX_RANK] = {0};
    if (got > 0 && got <= H5S_MAX_RANK)
        H5Sget_simple_extent_dims(space, shape, NULL);
    H5Sclose(space);
    int ok = got == rank;
    for (int k = 1; ok && expect && k < rank; k++)
        ok = shape[k] == expect[k - 1];
    if (!ok) {
        H5Dclose(d);
        char want[64] = "n", have[96] = "";
        for (int k = 1; k < rank; k++)
            snprintf(want + strlen(want), sizeof want - strlen(want), " x %llu",
                     expect ? (unsigned long long)expect[k - 1] : 0ULL);
        for (int k = 0; k < got && k < 4; k++)
            snprintf(have + strlen(have), sizeof have - strlen(have), "%s%llu", k ? " x " : "",
                     (unsigned long long)shape[k]);
        KB_FAIL(err, KB_EINPUT, "%s: dataset %s has shape (%s), expected (%s)", file, name, have,
                want);
    }
    for (int k = 0; k < rank; k++)
        dims[k] = shape[k];
    *out = d;
    return KB_OK;
}

herr_t kb__h5_read_row(hid_t dset, hsize_t row, int rank, const hsize_t *dims,
                       hid_t mem_type, void *values)
{
    return kb__h5_read_rows(dset, row, 1, rank, dims, mem_type, values);
}

herr_t kb__h5_read_rows(hid_t dset, hsize_t row, hsize_t rows, int rank, const hsize_t *dims,
                        hid_t mem_type, void *values)
{
    hsize_t start[3] = {row, 0, 0}, count[3] = {rows, 1, 1};
    for (int d = 1; d < rank; d++)
        count[d] = dims[d];
    hid_t space = H5Dget_space(dset);
    /* the selection's own shape: whole rows are copied, not element by element */
    hid_t mem = H5Screate_simple(rank, count, NULL);
    herr_t rc = H5Sselect_hyperslab(space, H5S_SELECT_SET, start, NULL, count, NULL);
    if (rc >= 0)
        rc = H5Dread(dset, mem_type, mem, space, H5P_DEFAULT, values);
    H5Sclose(mem);
    H5Sclose(space);
    return rc;
}
