/* kb_state_internal.h - shared by the state writer and reader; not part of the
 * contract (kb_state.h is). Names carry the kb__ prefix.
 *
 * The layout of state.h5 is driven by one table (kb__state_quantities): every
 * per-step quantity of kb_step_state is one extendible dataset under /steps,
 * one row per step, so writer, reader and docs/state.md cannot drift apart
 * field by field.
 */
#ifndef KB_STATE_INTERNAL_H
#define KB_STATE_INTERNAL_H

#include <stdio.h>

#include <hdf5.h>

#include "kb_state.h"

#define KB__STATE_FORMAT "kneebench-state"
#define KB__STATE_FORMAT_VERSION 1
#define KB__STATE_NOTICE "SYNTHETIC stand-in loads shaped after published peaks, not measured data"
#define KB__STATE_PATH_MAX 4096

enum { KB__Q_INT = 0, KB__Q_DOUBLE = 1 };

/* One per-step quantity: /steps/<name>, shape (rows) or (rows x dims[0]) or
 * (rows x dims[0] x dims[1]); the value lives at offset in kb_step_state. */
typedef struct kb__state_quantity {
    const char *name;
    size_t offset;
    int type;       /* KB__Q_INT (int32 in the file) or KB__Q_DOUBLE (float64) */
    int rank;       /* 1, 2 or 3 (including the step dimension) */
    hsize_t dims[2];
    const char *units;
} kb__state_quantity;

extern const kb__state_quantity kb__state_quantities[];
extern const int kb__state_n_quantities;
#define KB__STATE_MAX_QUANTITIES 64

/* Number of values of q in one row. */
size_t kb__quantity_count(const kb__state_quantity *q);

/* Body names used in group and dataset names: "femur", "insert", "patella". */
extern const char *const kb__body_names[KB_BODY_COUNT];

/* Called first by every entry point that uses HDF5 (writer create, reader
 * open): stops HDF5 from shutting down in an exit handler (see the body). */
void kb__h5_init(void);

/* HDF5 prints its error stack to stderr unless told not to. Every public entry
 * point silences it for its duration and restores the caller's handler. */
typedef struct kb__h5_quiet {
    H5E_auto2_t func;
    void *data;
} kb__h5_quiet;
void kb__h5_quiet_begin(kb__h5_quiet *q);
void kb__h5_quiet_end(const kb__h5_quiet *q);

/* kb_error_set with the most specific HDF5 error description appended. */
int kb__h5_error(kb_error *err, int status, const char *src_file, int src_line,
                 const char *fmt, ...) __attribute__((format(printf, 5, 6)));
#define KB__H5_CHECK(err, cond, ...)                                                  \
    do {                                                                              \
        if (!(cond))                                                                  \
            return kb__h5_error((err), KB_EFAIL, __FILE__, __LINE__, __VA_ARGS__);    \
    } while (0)

/* ---- writing (HDF5 status: < 0 on failure) ---- */
herr_t kb__h5_write_attr_string(hid_t obj, const char *name, const char *value);
herr_t kb__h5_write_attr_int(hid_t obj, const char *name, int value);
herr_t kb__h5_write_attr_double(hid_t obj, const char *name, double value);
/* A scalar fixed-length UTF-8 string dataset. */
herr_t kb__h5_write_string_dataset(hid_t loc, const char *name, const char *text);
/* A fixed-size dataset of rank 1 or 2 (dims[0] may be 0: nothing is written). */
herr_t kb__h5_write_array(hid_t loc, const char *name, hid_t file_type, hid_t mem_type,
                          int rank, const hsize_t *dims, const void *data);
/* An extendible dataset with 0 rows: dims (0, row_dims...), chunk_rows rows per
 * chunk, optionally shuffle + deflate 4, and a chunk cache that holds at least
 * two chunks. Returns the open dataset or < 0. */
hid_t kb__h5_create_rows(hid_t loc, const char *name, hid_t file_type, int rank,
                         const hsize_t *row_dims, hsize_t chunk_rows, int compress);
/* Extends dset to row + 1 rows and writes row (values in mem_type). */
herr_t kb__h5_append_row(hid_t dset, hsize_t row, hid_t mem_type, const void *values);
/* Extends dset to row + rows rows and writes rows consecutive rows. */
herr_t kb__h5_append_rows(hid_t dset, hsize_t row, hsize_t rows, hid_t mem_type, const void *values);

/* ---- reading (kb status; file names the file in messages) ---- */
int kb__h5_read_attr_string(hid_t obj, const char *file, const char *name, char **out,
                            kb_error *err);
int kb__h5_read_attr_int(hid_t obj, const char *file, const char *name, int *out,
                         kb_error *err);
int kb__h5_read_attr_double(hid_t obj, const char *file, const char *name, double *out,
                            kb_error *err);
int kb__h5_read_string_dataset(hid_t loc, const char *file, const char *name, char **out,
                               kb_error *err);
/* Opens dataset name of the given rank; trailing dims (all but the first) must
 * equal expect[0..rank-2] unless expect is NULL. dims receives the shape. */
int kb__h5_open_dataset(hid_t loc, const char *file, const char *name, int rank,
                        const hsize_t *expect, hsize_t *dims, hid_t *out, kb_error *err);
/* Reads row of a dataset of the given rank and shape into values (mem_type). */
herr_t kb__h5_read_row(hid_t dset, hsize_t row, int rank, const hsize_t *dims,
                       hid_t mem_type, void *values);
/* Reads rows row .. row + rows - 1 (same shape rules) into values. */
herr_t kb__h5_read_rows(hid_t dset, hsize_t row, hsize_t rows, int rank, const hsize_t *dims,
                        hid_t mem_type, void *values);

/* ---- timeseries.csv (streamed: header at create, one row per append) ---- */
int kb__csv_write_header(FILE *f, const kb_run_info *info);
int kb__csv_write_row(FILE *f, const kb_step_state *s);

/* ---- state.xdmf, state-xdmf2.xmf ---- */
typedef struct kb__xdmf_body {
    size_t n_vertices, n_triangles;
    int moving;           /* vertices per step in /xdmf/<body>_vertices */
    size_t n_pressure;    /* triangles with a pressure value (0: no field) */
    size_t n_other;       /* the remaining triangles */
} kb__xdmf_body;
/* The insert volume of a deformable run (n_elements 0: none) and its number
 * of pressure faces, for the XDMF. */
typedef struct kb__xdmf_volume {
    size_t n_nodes, n_elements, n_faces;
    size_t tray_vertices, tray_triangles; /* the static /mesh/tray (0: none) */
} kb__xdmf_volume;
/* How a file selects a row of a dataset: the Xdmf3 "path|start:stride:count:dims"
 * form (state.xdmf, the Xdmf3 readers) or explicit HyperSlab items
 * (state-xdmf2.xmf, the legacy XDMF reader). */
typedef enum kb__xdmf_form { KB__XDMF3, KB__XDMF2 } kb__xdmf_form;
/* Writes an XDMF description of h5_name (relative to the XDMF file) with the
 * blocks femur, insert_contact, insert, patella_contact, patella,
 * insert_volume, tray (those that exist; the volume's counts and the tray's
 * in volume), each a grid named by the block at every
 * time: KB__XDMF3 one temporal collection of unnamed spatial collections (one
 * per snapshot, holding the blocks' grids), KB__XDMF2 one temporal collection
 * per block. One time per snapshot, snap_steps[k] (rows of /steps and
 * /fields, n_rows in all; times per row) with moved-mesh row k (n_snaps rows).
 * KB_EFAIL when the file cannot be written. */
int kb__xdmf_write(const char *path, const char *h5_name, kb__xdmf_form form,
                   const kb__xdmf_body bodies[KB_BODY_COUNT], const kb__xdmf_volume *volume,
                   int n_rows, const double *times, int n_snaps, const int *snap_steps, kb_error *err);

#endif
