/* kb_state_xdmf.c - state.xdmf and state-xdmf2.xmf: XDMF descriptions of
 * state.h5 for ParaView in which each body is one block, named and in the same
 * place, at every time:
 *   femur            /mesh/femur/triangles on /xdmf/femur_vertices[snapshot]
 *   insert_contact   /xdmf/insert_pressure_triangles on /mesh/insert/vertices,
 *                    Cell attribute pressure_MPa = /fields/insert_pressure[step]
 *   insert           /xdmf/insert_other_triangles (the rest of the insert)
 *   patella_contact, patella: the same on /xdmf/patella_vertices[snapshot]
 *   insert_volume    deformable runs: hexahedra on /mesh/insert_volume/nodes,
 *                    Node attribute displacement_mm, Cell attributes
 *                    von_mises_MPa, eqps of that snapshot
 *   tray             the design's tibial tray mesh when it has one (display
 *                    only): /mesh/tray/triangles on /mesh/tray/vertices, in T
 * (a deformable run's insert_contact also carries the per-face von_mises_MPa
 * and eqps). The times are the snapshot steps (/xdmf/snapshot_steps: every
 * outputs.xdmf_every_steps-th step and the last): the moved meshes are stored
 * for those only, the fields keep every step and a snapshot picks its row.
 *
 * The two files differ in how a row is selected, because no form is read by
 * every XDMF reader of ParaView 5.11: state.xdmf uses the Xdmf3 form
 * "state.h5:/path|start:stride:count:dims" (the Xdmf3 readers; they skip
 * ItemType="HyperSlab" items as "unrecognized array type"), state-xdmf2.xmf
 * explicit HyperSlab items (the legacy XDMF reader, which cannot parse the
 * Xdmf3 form). They also differ in layout, each the one its readers keep the
 * block names in (docs/state.md has the table of layouts tried):
 *   state.xdmf       one temporal collection; per snapshot an UNNAMED spatial
 *                    collection carrying the time and holding one grid per
 *                    block, named by the block. vtkXdmf3Reader makes a grid's
 *                    name unique ("femur[5]") only when a named collection
 *                    is above it, and names a block only after a grid (a
 *                    collection's block is "BlockN"), so this is the one
 *                    layout in which Xdmf3ReaderT gives /Root/femur, ... at
 *                    every time. Xdmf3ReaderS flattens any layout into the
 *                    unnamed pieces of one block (in this order).
 *   state-xdmf2.xmf  one temporal collection per block with the block's grid,
 *                    named by the block, per snapshot: the legacy reader names
 *                    a top-level block after its temporal collection and
 *                    numbers the grids of the layout above ("femur[10]").
 * The pressure fields cover only some triangles of a body, so each body is
 * split into the triangles that carry a value and the others: together they
 * are the whole mesh, with no coincident faces. */
#include <errno.h>
#include <string.h>

#include "kb_state_internal.h"

typedef struct xdmf_ctx {
    FILE *f;
    const char *h5;
    kb__xdmf_form form;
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

/* Row `row` of an (n_rows x rest) dataset, rest = "a" or "a b" (rest_rank 1
 * or 2): the Xdmf3 form "file:/path|start:stride:count:dataset dims" or an
 * explicit HyperSlab item (start, stride, count rows, then the dataset). */
static void put_row(const xdmf_ctx *x, int row, int n_rows, const char *rest, int rest_rank,
                    const char *type, int precision, const char *dataset)
{
    const char *zeros = rest_rank == 2 ? "0 0" : "0", *ones = rest_rank == 2 ? "1 1" : "1";
    if (x->form == KB__XDMF3) {
        fprintf(x->f,
                "<DataItem Dimensions=\"1 %s\" NumberType=\"%s\" Precision=\"%d\" Format=\"HDF\">"
                "%s:%s|%d %s:1 %s:1 %s:%d %s</DataItem>\n",
                rest, type, precision, x->h5, dataset, row, zeros, ones, rest, n_rows, rest);
        return;
    }
    fprintf(x->f,
            "<DataItem ItemType=\"HyperSlab\" Dimensions=\"1 %s\" Type=\"HyperSlab\">\n"
            "<DataItem Dimensions=\"3 %d\" Format=\"XML\">%d %s 1 %s 1 %s</DataItem>\n"
            "<DataItem Dimensions=\"%d %s\" NumberType=\"%s\" Precision=\"%d\" Format=\"HDF\">"
            "%s:%s</DataItem>\n</DataItem>\n",
            rest, rest_rank + 1, row, zeros, ones, rest, n_rows, rest, type, precision, x->h5, dataset);
}

/* Opens the grid of one block at this snapshot; in state-xdmf2.xmf the grid
 * carries the time (in state.xdmf the spatial collection around it does). */
static void open_grid(const xdmf_ctx *x, const char *grid_name, double time)
{
    fprintf(x->f, "<Grid Name=\"%s\" GridType=\"Uniform\">\n", grid_name);
    if (x->form == KB__XDMF2)
        fprintf(x->f, "<Time Value=\"%.17g\"/>\n", time);
}

static void close_grid(const xdmf_ctx *x) { fputs("</Grid>\n", x->f); }

/* One body's (or body part's) grid at this snapshot. */
static void put_grid(const xdmf_ctx *x, const char *body, const char *grid_name, double time,
                     const kb__xdmf_body *b, const char *topology, size_t n_triangles,
                     const char *pressure)
{
    char dims[64], path[128];
    open_grid(x, grid_name, time);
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
    close_grid(x);
}

/* The insert's volume mesh at this snapshot (deformable runs). */
static void put_volume(const xdmf_ctx *x, double time)
{
    const kb__xdmf_volume *v = x->volume;
    char dims[64];
    open_grid(x, "insert_volume", time);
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
    fputs("</Attribute>\n", x->f);
    close_grid(x);
}

/* The tibial tray at this snapshot: static, in T (the insert's frame). */
static void put_tray(const xdmf_ctx *x, double time)
{
    const kb__xdmf_volume *v = x->volume;
    char dims[64];
    open_grid(x, "tray", time);
    fprintf(x->f, "<Topology TopologyType=\"Triangle\" NumberOfElements=\"%zu\">\n", v->tray_triangles);
    snprintf(dims, sizeof dims, "%zu 3", v->tray_triangles);
    put_hdf(x, dims, "Int", 4, "/mesh/tray/triangles");
    fputs("</Topology>\n<Geometry GeometryType=\"XYZ\">\n", x->f);
    snprintf(dims, sizeof dims, "%zu 3", v->tray_vertices);
    put_hdf(x, dims, "Float", 8, "/mesh/tray/vertices");
    fputs("</Geometry>\n", x->f);
    close_grid(x);
}

/* The blocks of the files, in their order: the grids of body b (part 0 the
 * pressure triangles or the whole body, part 1 the others), the volume or
 * the tray. */
enum { BLOCK_VOLUME = -1, BLOCK_TRAY = -2 };
typedef struct block {
    const char *name;
    int body, part; /* body BLOCK_VOLUME, BLOCK_TRAY: not a body */
} block;

/* Fills blocks[] with the blocks that exist (a body without triangles or
 * without the other part, no volume in a rigid run, are left out). */
static int list_blocks(const kb__xdmf_body bodies[KB_BODY_COUNT], const kb__xdmf_volume *volume,
                       block blocks[2 * KB_BODY_COUNT + 2], char names[2 * KB_BODY_COUNT][64])
{
    int n = 0;
    for (int b = 0; b < KB_BODY_COUNT; b++) {
        const kb__xdmf_body *xb = &bodies[b];
        if (xb->n_vertices == 0 || xb->n_triangles == 0)
            continue;
        if (xb->n_pressure == 0) {
            blocks[n++] = (block){kb__body_names[b], b, 0};
            continue;
        }
        snprintf(names[n], sizeof names[n], "%s_contact", kb__body_names[b]);
        blocks[n] = (block){names[n], b, 0};
        n++;
        if (xb->n_other > 0)
            blocks[n++] = (block){kb__body_names[b], b, 1};
    }
    if (volume->n_elements > 0)
        blocks[n++] = (block){"insert_volume", BLOCK_VOLUME, 0};
    if (volume->tray_triangles > 0 && volume->tray_vertices > 0)
        blocks[n++] = (block){"tray", BLOCK_TRAY, 0};
    return n;
}

static void put_block(const xdmf_ctx *x, const kb__xdmf_body bodies[KB_BODY_COUNT], const block *bl,
                      double time)
{
    if (bl->body == BLOCK_VOLUME) {
        put_volume(x, time);
        return;
    }
    if (bl->body == BLOCK_TRAY) {
        put_tray(x, time);
        return;
    }
    const char *name = kb__body_names[bl->body];
    const kb__xdmf_body *b = &bodies[bl->body];
    char topology[128], field[128];
    if (b->n_pressure == 0) {
        snprintf(topology, sizeof topology, "/mesh/%s/triangles", name);
        put_grid(x, name, bl->name, time, b, topology, b->n_triangles, NULL);
    } else if (bl->part == 0) {
        snprintf(topology, sizeof topology, "/xdmf/%s_pressure_triangles", name);
        snprintf(field, sizeof field, "/fields/%s_pressure", name);
        put_grid(x, name, bl->name, time, b, topology, b->n_pressure, field);
    } else {
        snprintf(topology, sizeof topology, "/xdmf/%s_other_triangles", name);
        put_grid(x, name, bl->name, time, b, topology, b->n_other, NULL);
    }
}

int kb__xdmf_write(const char *path, const char *h5_name, kb__xdmf_form form,
                   const kb__xdmf_body bodies[KB_BODY_COUNT], const kb__xdmf_volume *volume,
                   int n_rows, const double *times, int n_snaps, const int *snap_steps, kb_error *err)
{
    FILE *f = fopen(path, "w");
    KB_CHECK(err, f, KB_EFAIL, "%s: cannot create: %s", path, strerror(errno));
    xdmf_ctx x = {f, h5_name, form, n_rows, 0, n_snaps, 0, volume};
    block blocks[2 * KB_BODY_COUNT + 2];
    char names[2 * KB_BODY_COUNT][64];
    int n_blocks = list_blocks(bodies, volume, blocks, names);
    fprintf(f,
            "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n"
            "<Xdmf xmlns:xi=\"http://www.w3.org/2001/XInclude\" Version=\"%s\">\n<Domain>\n",
            form == KB__XDMF3 ? "3.0" : "2.0");
    if (form == KB__XDMF3) {
        /* the spatial collection must stay unnamed: a name above the grids
         * makes the Xdmf3 readers number them as the time advances */
        fputs("<Grid Name=\"bodies\" GridType=\"Collection\" CollectionType=\"Temporal\">\n", f);
        for (x.snap = 0; x.snap < n_snaps; x.snap++) {
            x.row = snap_steps[x.snap];
            fprintf(f, "<Grid GridType=\"Collection\" CollectionType=\"Spatial\">\n<Time Value=\"%.17g\"/>\n",
                    times[x.row]);
            for (int k = 0; k < n_blocks; k++)
                put_block(&x, bodies, &blocks[k], times[x.row]);
            fputs("</Grid>\n", f);
        }
        fputs("</Grid>\n", f);
    } else {
        for (int k = 0; k < n_blocks; k++) {
            fprintf(f, "<Grid Name=\"%s\" GridType=\"Collection\" CollectionType=\"Temporal\">\n",
                    blocks[k].name);
            for (x.snap = 0; x.snap < n_snaps; x.snap++) {
                x.row = snap_steps[x.snap];
                put_block(&x, bodies, &blocks[k], times[x.row]);
            }
            fputs("</Grid>\n", f);
        }
    }
    fputs("</Domain>\n</Xdmf>\n", f);
    int bad = ferror(f);
    bad |= fclose(f) != 0;
    KB_CHECK(err, !bad, KB_EFAIL, "%s: write failed: %s", path, strerror(errno));
    return KB_OK;
}
