/* kb_state_xdmf.c - state.xdmf: an XDMF 3 temporal collection over state.h5
 * for ParaView. Each step is a spatial collection of triangle grids:
 *   femur            /mesh/femur/triangles on /xdmf/femur_vertices[snapshot]
 *   insert_contact   /xdmf/insert_pressure_triangles on /mesh/insert/vertices,
 *                    Cell attribute pressure_MPa = /fields/insert_pressure[step]
 *   insert           /xdmf/insert_other_triangles (the rest of the insert)
 *   patella_contact, patella: the same on /xdmf/patella_vertices[snapshot].
 * The times are the snapshot steps (/xdmf/snapshot_steps: every
 * outputs.xdmf_every_steps-th step and the last), so the moved meshes are
 * stored for those only; the fields keep every step and the snapshot picks
 * its row. Rows are selected with the Xdmf3 hyperslab syntax (see put_row).
 * A deformable run adds, per snapshot, the insert_volume grid (hexahedra on
 * /mesh/insert_volume/nodes with Node attribute displacement_mm and Cell
 * attributes von_mises_MPa, eqps of that snapshot) and the Cell attributes
 * von_mises_MPa, eqps on insert_contact.
 * The pressure fields cover only some triangles of a body, so each body is
 * split into the triangles that carry a value and the others: together they
 * are the whole mesh, with no coincident faces. */
#include <errno.h>
#include <string.h>

#include "kb_state_internal.h"

typedef struct xdmf_ctx {
    FILE *f;
    const char *h5;
    int n_rows, row;   /* /fields rows: all steps, this snapshot's step */
    int n_snaps, snap; /* /xdmf/<body>_vertices rows: snapshots, this one */
    const kb__xdmf_volume *volume;
} xdmf_ctx;

static void put_hdf(const xdmf_ctx *x, const char *dims, const char *type, int precision,
                    const char *dataset)
{
    fprintf(x->f,
            "<DataItem Dimensions=\"%s\" NumberType=\"%s\" Precision=\"%d\" Format=\"HDF\">"
            "%s:%s</DataItem>\n",
            dims, type, precision, x->h5, dataset);
}

/* Row `row` of an (n_rows x rest) dataset, rest = "a" or "a b", in the
 * Xdmf3 hyperslab form "file:/path|start:stride:count:dataset dims". ParaView
 * 5.11 reads this form; it skips ItemType="HyperSlab" items of XDMF 2
 * ("unrecognized array type"). */
static void put_row(const xdmf_ctx *x, int row, int n_rows, const char *rest, int rest_rank,
                    const char *type, int precision, const char *dataset)
{
    const char *zeros = rest_rank == 2 ? "0 0" : "0", *ones = rest_rank == 2 ? "1 1" : "1";
    fprintf(x->f,
            "<DataItem Dimensions=\"1 %s\" NumberType=\"%s\" Precision=\"%d\" Format=\"HDF\">"
            "%s:%s|%d %s:1 %s:1 %s:%d %s</DataItem>\n",
            rest, type, precision, x->h5, dataset, row, zeros, ones, rest, n_rows, rest);
}

static void put_grid(const xdmf_ctx *x, const char *body, const char *grid_name,
                     const kb__xdmf_body *b, const char *topology, size_t n_triangles,
                     const char *pressure)
{
    char dims[64], path[128];
    fprintf(x->f, "<Grid Name=\"%s\" GridType=\"Uniform\">\n", grid_name);
    fprintf(x->f, "<Topology TopologyType=\"Triangle\" NumberOfElements=\"%zu\">\n", n_triangles);
    snprintf(dims, sizeof dims, "%zu 3", n_triangles);
    put_hdf(x, dims, "Int", 4, topology);
    fputs("</Topology>\n<Geometry GeometryType=\"XYZ\">\n", x->f);
    snprintf(dims, sizeof dims, "%zu 3", b->n_vertices);
    if (b->moving) {
        snprintf(path, sizeof path, "/xdmf/%s_vertices", body);
        put_row(x, x->snap, x->n_snaps, dims, 2, "Float", 4, path);
    } else {
        snprintf(path, sizeof path, "/mesh/%s/vertices", body);
        put_hdf(x, dims, "Float", 8, path);
    }
    fputs("</Geometry>\n", x->f);
    if (pressure) {
        fputs("<Attribute Name=\"pressure_MPa\" AttributeType=\"Scalar\" Center=\"Cell\">\n", x->f);
        snprintf(dims, sizeof dims, "%zu", b->n_pressure);
        put_row(x, x->row, x->n_rows, dims, 1, "Float", 4, pressure);
        fputs("</Attribute>\n", x->f);
        if (strcmp(body, "insert") == 0 && x->volume->n_elements > 0 && x->volume->n_faces > 0) {
            fputs("<Attribute Name=\"von_mises_MPa\" AttributeType=\"Scalar\" Center=\"Cell\">\n", x->f);
            put_row(x, x->row, x->n_rows, dims, 1, "Float", 4, "/fields/insert_von_mises");
            fputs("</Attribute>\n<Attribute Name=\"eqps\" AttributeType=\"Scalar\" Center=\"Cell\">\n", x->f);
            put_row(x, x->row, x->n_rows, dims, 1, "Float", 4, "/fields/insert_eqps");
            fputs("</Attribute>\n", x->f);
        }
    }
    fputs("</Grid>\n", x->f);
}

static void put_body(const xdmf_ctx *x, int body, const kb__xdmf_body *b)
{
    const char *name = kb__body_names[body];
    char grid[64], topology[128], field[128];
    if (b->n_vertices == 0 || b->n_triangles == 0)
        return;
    if (b->n_pressure == 0) {
        snprintf(topology, sizeof topology, "/mesh/%s/triangles", name);
        put_grid(x, name, name, b, topology, b->n_triangles, NULL);
        return;
    }
    snprintf(grid, sizeof grid, "%s_contact", name);
    snprintf(topology, sizeof topology, "/xdmf/%s_pressure_triangles", name);
    snprintf(field, sizeof field, "/fields/%s_pressure", name);
    put_grid(x, name, grid, b, topology, b->n_pressure, field);
    if (b->n_other > 0) {
        snprintf(topology, sizeof topology, "/xdmf/%s_other_triangles", name);
        put_grid(x, name, name, b, topology, b->n_other, NULL);
    }
}

/* The insert's volume mesh at snapshot x->snap (deformable runs). */
static void put_volume(const xdmf_ctx *x)
{
    const kb__xdmf_volume *v = x->volume;
    char dims[64];
    fputs("<Grid Name=\"insert_volume\" GridType=\"Uniform\">\n", x->f);
    fprintf(x->f, "<Topology TopologyType=\"Hexahedron\" NumberOfElements=\"%zu\">\n", v->n_elements);
    snprintf(dims, sizeof dims, "%zu 8", v->n_elements);
    put_hdf(x, dims, "Int", 4, "/mesh/insert_volume/hexahedra");
    fputs("</Topology>\n<Geometry GeometryType=\"XYZ\">\n", x->f);
    snprintf(dims, sizeof dims, "%zu 3", v->n_nodes);
    put_hdf(x, dims, "Float", 8, "/mesh/insert_volume/nodes");
    fputs("</Geometry>\n<Attribute Name=\"displacement_mm\" AttributeType=\"Vector\" Center=\"Node\">\n", x->f);
    put_row(x, x->snap, x->n_snaps, dims, 2, "Float", 4, "/fields/insert_volume/displacement");
    snprintf(dims, sizeof dims, "%zu", v->n_elements);
    fputs("</Attribute>\n<Attribute Name=\"von_mises_MPa\" AttributeType=\"Scalar\" Center=\"Cell\">\n", x->f);
    put_row(x, x->snap, x->n_snaps, dims, 1, "Float", 4, "/fields/insert_volume/von_mises");
    fputs("</Attribute>\n<Attribute Name=\"eqps\" AttributeType=\"Scalar\" Center=\"Cell\">\n", x->f);
    put_row(x, x->snap, x->n_snaps, dims, 1, "Float", 4, "/fields/insert_volume/eqps");
    fputs("</Attribute>\n</Grid>\n", x->f);
}

int kb__xdmf_write(const char *path, const char *h5_name, const kb__xdmf_body bodies[KB_BODY_COUNT],
                   const kb__xdmf_volume *volume, int n_rows, const double *times, int n_snaps,
                   const int *snap_steps, kb_error *err)
{
    FILE *f = fopen(path, "w");
    KB_CHECK(err, f, KB_EFAIL, "%s: cannot create: %s", path, strerror(errno));
    xdmf_ctx x = {f, h5_name, n_rows, 0, n_snaps, 0, volume};
    fputs("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n"
          "<Xdmf xmlns:xi=\"http://www.w3.org/2001/XInclude\" Version=\"3.0\">\n<Domain>\n"
          "<Grid Name=\"kneebench\" GridType=\"Collection\" CollectionType=\"Temporal\">\n",
          f);
    for (x.snap = 0; x.snap < n_snaps; x.snap++) {
        x.row = snap_steps[x.snap];
        fprintf(f, "<Grid Name=\"step_%d\" GridType=\"Collection\" CollectionType=\"Spatial\">\n",
                x.row);
        fprintf(f, "<Time Value=\"%.17g\"/>\n", times[x.row]);
        for (int b = 0; b < KB_BODY_COUNT; b++)
            put_body(&x, b, &bodies[b]);
        if (volume->n_elements > 0)
            put_volume(&x);
        fputs("</Grid>\n", f);
    }
    fputs("</Grid>\n</Domain>\n</Xdmf>\n", f);
    int bad = ferror(f);
    bad |= fclose(f) != 0;
    KB_CHECK(err, !bad, KB_EFAIL, "%s: write failed: %s", path, strerror(errno));
    return KB_OK;
}
