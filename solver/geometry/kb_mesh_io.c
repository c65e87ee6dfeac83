/* kb_mesh_io.c - mesh import and export through assimp, and the checks an
 * imported CAD mesh must pass. */
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>

#include <assimp/cexport.h>
#include <assimp/cimport.h>
#include <assimp/postprocess.h>
#include <assimp/scene.h>

#include "kb_geometry_internal.h"
#include "kb_log.h"
#include "kb_util.h"

/* ------------------------------------------------------------ export */

static const char *format_id(const char *path)
{
    const char *dot = strrchr(path, '.');
    if (!dot)
        return NULL;
    if (!strcasecmp(dot, ".stl"))
        return "stlb"; /* binary STL */
    if (!strcasecmp(dot, ".obj"))
        return "obj";
    if (!strcasecmp(dot, ".ply"))
        return "ply";  /* ASCII PLY: assimp 5.2's binary PLY writer is buggy */
    return NULL;
}

int kb_mesh_export(const kb_mesh *m, const char *path, kb_error *err)
{
    const char *fmt = format_id(path);
    KB_CHECK(err, fmt, KB_EINPUT, "%s: unknown mesh format: expected the extension .stl, .obj or .ply",
             path);
    KB_CHECK(err, m->n_vertices > 0 && m->n_triangles > 0, KB_EINPUT, "%s: refusing to write an empty mesh", path);
    /* A scene built by hand in plain C: one node, one mesh, one (empty)
     * material. Everything is released here, never by assimp. */
    struct aiScene scene;
    struct aiNode root;
    struct aiMesh mesh;
    struct aiMaterial material;
    struct aiMaterial *materials[1] = {&material};
    struct aiMesh *meshes[1] = {&mesh};
    unsigned int mesh_index[1] = {0};
    memset(&scene, 0, sizeof scene);
    memset(&root, 0, sizeof root);
    memset(&mesh, 0, sizeof mesh);
    memset(&material, 0, sizeof material);
    strcpy(root.mName.data, "kneebench");
    root.mName.length = (ai_uint32)strlen(root.mName.data);
    root.mTransformation.a1 = root.mTransformation.b2 = root.mTransformation.c3 =
        root.mTransformation.d4 = 1;
    root.mNumMeshes = 1;
    root.mMeshes = mesh_index;
    scene.mRootNode = &root;
    scene.mNumMeshes = 1;
    scene.mMeshes = meshes;
    scene.mNumMaterials = 1;
    scene.mMaterials = materials;
    mesh.mPrimitiveTypes = aiPrimitiveType_TRIANGLE;
    mesh.mNumVertices = (unsigned int)m->n_vertices;
    mesh.mNumFaces = (unsigned int)m->n_triangles;
    mesh.mVertices = kb_malloc(m->n_vertices * sizeof(struct aiVector3D));
    mesh.mFaces = kb_malloc(m->n_triangles * sizeof(struct aiFace));
    unsigned int *idx = kb_malloc(3 * m->n_triangles * sizeof(unsigned int));
    int rc = KB_OK;
    if (!mesh.mVertices || !mesh.mFaces || !idx) {
        rc = kb_error_set(err, KB_EFAIL, __FILE__, __LINE__, "%s: out of memory", path);
        goto done;
    }
    for (size_t v = 0; v < m->n_vertices; v++) {
        mesh.mVertices[v].x = (ai_real)m->vertices[3 * v];
        mesh.mVertices[v].y = (ai_real)m->vertices[3 * v + 1];
        mesh.mVertices[v].z = (ai_real)m->vertices[3 * v + 2];
    }
    for (size_t t = 0; t < m->n_triangles; t++) {
        for (int k = 0; k < 3; k++)
            idx[3 * t + k] = (unsigned int)m->triangles[3 * t + k];
        mesh.mFaces[t].mNumIndices = 3;
        mesh.mFaces[t].mIndices = idx + 3 * t;
    }
    if (aiExportScene(&scene, fmt, path, 0) != aiReturn_SUCCESS)
        rc = kb_error_set(err, KB_EFAIL, __FILE__, __LINE__, "%s: assimp could not write it: %s",
                          path, aiGetErrorString());
done:
    kb_free(mesh.mVertices);
    kb_free(mesh.mFaces);
    kb_free(idx);
    return rc;
}

/* ------------------------------------------------------------ import */

typedef struct mesh_acc {
    double *v;
    int32_t *t;
    size_t nv, nt, cap_v, cap_t;
} mesh_acc;

static void mat_mul(const struct aiMatrix4x4 *a, const struct aiMatrix4x4 *b, struct aiMatrix4x4 *o)
{
    const float *A = &a->a1, *B = &b->a1;
    float *O = &o->a1, r[16];
    for (int i = 0; i < 4; i++)
        for (int j = 0; j < 4; j++) {
            r[4 * i + j] = 0;
            for (int k = 0; k < 4; k++)
                r[4 * i + j] += A[4 * i + k] * B[4 * k + j];
        }
    memcpy(O, r, sizeof r);
}

static int acc_node(const struct aiScene *s, const struct aiNode *nd, const struct aiMatrix4x4 *parent,
                    mesh_acc *acc, const char *path, kb_error *err)
{
    struct aiMatrix4x4 M;
    mat_mul(parent, &nd->mTransformation, &M);
    const float *A = &M.a1;
    for (unsigned int k = 0; k < nd->mNumMeshes; k++) {
        KB_CHECK(err, nd->mMeshes[k] < s->mNumMeshes, KB_EINPUT,
                 "%s: node '%s' names mesh %u of %u", path, nd->mName.data, nd->mMeshes[k],
                 s->mNumMeshes);
        const struct aiMesh *me = s->mMeshes[nd->mMeshes[k]];
        size_t base = acc->nv;
        double *v = kb_realloc(acc->v, (acc->nv + me->mNumVertices) * 3 * sizeof(double) + 1);
        KB_CHECK(err, v, KB_EFAIL, "%s: out of memory for %u vertices", path, me->mNumVertices);
        acc->v = v;
        for (unsigned int i = 0; i < me->mNumVertices; i++) {
            double p[3] = {me->mVertices[i].x, me->mVertices[i].y, me->mVertices[i].z};
            for (int r = 0; r < 3; r++)
                acc->v[3 * (base + i) + r] = A[4 * r] * p[0] + A[4 * r + 1] * p[1] + A[4 * r + 2] * p[2] + A[4 * r + 3];
        }
        acc->nv += me->mNumVertices;
        KB_CHECK(err, acc->nv <= INT32_MAX, KB_EINPUT, "%s: more than %d vertices", path, INT32_MAX);
        int32_t *t = kb_realloc(acc->t, (acc->nt + me->mNumFaces) * 3 * sizeof(int32_t) + 1);
        KB_CHECK(err, t, KB_EFAIL, "%s: out of memory for %u faces", path, me->mNumFaces);
        acc->t = t;
        for (unsigned int f = 0; f < me->mNumFaces; f++) {
            if (me->mFaces[f].mNumIndices != 3)
                continue; /* points and lines are not part of a solid */
            for (int q = 0; q < 3; q++) {
                unsigned int index = me->mFaces[f].mIndices[q];
                KB_CHECK(err, index < me->mNumVertices, KB_EINPUT,
                         "%s: face %u refers to vertex %u of %u", path, f, index,
                         me->mNumVertices);
                acc->t[3 * acc->nt + q] = (int32_t)(base + index);
            }
            acc->nt++;
        }
    }
    for (unsigned int c = 0; c < nd->mNumChildren; c++)
        KB_CALL(acc_node(s, nd->mChildren[c], &M, acc, path, err));
    return KB_OK;
}

static const double *g_weld_v;
static int cmp_vertex(const void *a, const void *b)
{
    const double *p = g_weld_v + 3 * *(const int32_t *)a, *q = g_weld_v + 3 * *(const int32_t *)b;
    for (int k = 0; k < 3; k++)
        if (p[k] != q[k])
            return p[k] < q[k] ? -1 : 1;
    return 0;
}

/* Joins vertices with identical coordinates (STL repeats them per face). */
static int weld(kb_mesh *m)
{
    size_t n = m->n_vertices;
    int32_t *order = kb_malloc(n * sizeof(int32_t) + 1), *remap = kb_malloc(n * sizeof(int32_t) + 1);
    double *nv = kb_malloc(3 * n * sizeof(double) + 1);
    if (!order || !remap || !nv) {
        kb_free(order);
        kb_free(remap);
        kb_free(nv);
        return KB_EFAIL;
    }
    for (size_t i = 0; i < n; i++)
        order[i] = (int32_t)i;
    g_weld_v = m->vertices; /* qsort has no context argument; import is not threaded */
    qsort(order, n, sizeof *order, cmp_vertex);
    /* keep the first occurrence's index order so that round trips keep ids */
    size_t k = 0;
    for (size_t i = 0; i < n;) {
        size_t j = i;
        int32_t first = order[i];
        while (j < n && cmp_vertex(&order[i], &order[j]) == 0) {
            if (order[j] < first)
                first = order[j];
            j++;
        }
        for (size_t q = i; q < j; q++)
            remap[order[q]] = first;
        i = j;
    }
    for (size_t i = 0; i < n; i++)
        order[i] = -1;
    for (size_t i = 0; i < n; i++)
        if (remap[i] == (int32_t)i) {
            order[i] = (int32_t)k;
            memcpy(nv + 3 * k, m->vertices + 3 * i, 3 * sizeof(double));
            k++;
        }
    for (size_t t = 0; t < 3 * m->n_triangles; t++)
        m->triangles[t] = order[remap[m->triangles[t]]];
    kb_free(m->vertices);
    m->vertices = nv;
    m->n_vertices = k;
    kb_free(order);
    kb_free(remap);
    return KB_OK;
}

static void pose_matrix(const kb_mesh_component *c, double R[9])
{
    double ax = c->rotation_deg[0] * KB__DEG, ay = c->rotation_deg[1] * KB__DEG,
           az = c->rotation_deg[2] * KB__DEG;
    double Rx[9] = {1, 0, 0, 0, cos(ax), -sin(ax), 0, sin(ax), cos(ax)};
    double Ry[9] = {cos(ay), 0, sin(ay), 0, 1, 0, -sin(ay), 0, cos(ay)};
    double Rz[9] = {cos(az), -sin(az), 0, sin(az), cos(az), 0, 0, 0, 1};
    double T[9];
    /* about x first, then y, then z: R = Rz Ry Rx */
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++) {
            T[3 * i + j] = 0;
            for (int k = 0; k < 3; k++)
                T[3 * i + j] += Ry[3 * i + k] * Rx[3 * k + j];
        }
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++) {
            R[3 * i + j] = 0;
            for (int k = 0; k < 3; k++)
                R[3 * i + j] += Rz[3 * i + k] * T[3 * k + j];
        }
}

#define KB__WELD_TOL_MM 1e-3 /* vertices closer than 1 um are one (CAD export round-off) */
#define KB__WELD_TOL_REL 1e-5 /* ... or than 1e-5 of the size, for a mesh too small in mm */

/* Repairs what CAD exporters leave behind and reports it as one warning. */
static int repair_mesh(const char *path, kb_mesh *m, kb_error *err)
{
    kb__mesh_repair_report r;
    double lo[3] = {INFINITY, INFINITY, INFINITY}, hi[3] = {-INFINITY, -INFINITY, -INFINITY};
    for (size_t v = 0; v < m->n_vertices; v++)
        for (int a = 0; a < 3; a++) {
            lo[a] = fmin(lo[a], m->vertices[3 * v + a]);
            hi[a] = fmax(hi[a], m->vertices[3 * v + a]);
        }
    double diag = sqrt((hi[0] - lo[0]) * (hi[0] - lo[0]) + (hi[1] - lo[1]) * (hi[1] - lo[1]) +
                       (hi[2] - lo[2]) * (hi[2] - lo[2]));
    double tol = fmin(KB__WELD_TOL_MM, KB__WELD_TOL_REL * diag);
    KB_CALL(kb__mesh_repair(m, tol, &r, err));
    if (r.welded || r.degenerate || r.fin_pairs || r.duplicates)
        kb_log_warn("%s: repaired: welded %zu vertices closer than %g mm, removed %zu degenerate "
                    "triangles, %zu pairs of coincident opposite triangles (zero-volume sliver "
                    "fins) and %zu duplicate triangles; now %zu vertices, %zu triangles",
                    path, r.welded, tol, r.degenerate, r.fin_pairs, r.duplicates,
                    m->n_vertices, m->n_triangles);
    return KB_OK;
}

static int check_mesh(const kb_mesh_component *comp, kb_mesh *m, kb_error *err)
{
    const char *path = comp->file, *units = comp->units[0] ? comp->units : "mm";
    KB_CHECK(err, m->n_triangles > 0 && m->n_vertices >= 4, KB_EINPUT,
             "%s: the mesh has no triangles (expected a closed triangle mesh)", path);
    for (size_t v = 0; v < 3 * m->n_vertices; v++)
        KB_CHECK(err, isfinite(m->vertices[v]), KB_EINPUT,
                 "%s: vertex %zu has a non-finite coordinate (%g): expected finite numbers", path,
                 v / 3, m->vertices[v]);
    kb__edge_census c;
    KB_CALL(kb__mesh_edge_census(m, &c, err));
    KB_CHECK(err, c.misoriented == 0, KB_EINPUT,
             "%s: %zu edges are used twice in the same direction (inconsistent orientation or a "
             "non-manifold edge) after repair: expected every edge shared by two triangles in "
             "opposite directions; fix the orientation in the CAD tool", path, c.misoriented);
    if (!comp->articular_only && c.open) {
        char where[256];
        int n = snprintf(where, sizeof where, "(%.2f, %.2f, %.2f)", c.first_open[0][0],
                         c.first_open[0][1], c.first_open[0][2]);
        for (size_t k = 1; k < c.open && k < 3 && n > 0 && (size_t)n < sizeof where; k++)
            n += snprintf(where + n, sizeof where - (size_t)n, ", (%.2f, %.2f, %.2f)",
                          c.first_open[k][0], c.first_open[k][1], c.first_open[k][2]);
        KB_FAIL(err, KB_EINPUT,
                "%s: the mesh is open after repair: %zu open edges (not shared by two triangles), "
                "first at %s mm, all within x %.1f..%.1f, y %.1f..%.1f, z %.1f..%.1f mm (component "
                "frame): close the hole in the CAD tool, or set articular_only: true if the file "
                "is only the articular face", path, c.open, where, c.open_lo[0], c.open_hi[0],
                c.open_lo[1], c.open_hi[1], c.open_lo[2], c.open_hi[2]);
    }
    double lo[3] = {INFINITY, INFINITY, INFINITY}, hi[3] = {-INFINITY, -INFINITY, -INFINITY};
    for (size_t v = 0; v < m->n_vertices; v++)
        for (int a = 0; a < 3; a++) {
            lo[a] = fmin(lo[a], m->vertices[3 * v + a]);
            hi[a] = fmax(hi[a], m->vertices[3 * v + a]);
        }
    double diag = sqrt((hi[0] - lo[0]) * (hi[0] - lo[0]) + (hi[1] - lo[1]) * (hi[1] - lo[1]) +
                       (hi[2] - lo[2]) * (hi[2] - lo[2]));
    int in_m = !strcmp(units, "m");
    KB_CHECK(err, diag >= 10.0 && diag <= 300.0, KB_EINPUT,
             "%s: bounding-box diagonal %.4g mm after scaling (units: %s): expected 10 to 300 mm "
             "for a knee component; did you mean units: %s?", path, diag, units,
             diag < 10.0 && !in_m ? "m" : "mm");
    if (comp->articular_only)
        return KB_OK; /* an open face has no volume; its side is checked by its user */
    double vol = kb_mesh_volume(m);
    KB_CHECK(err, vol > 0, KB_EINPUT,
             "%s: the mesh is oriented inwards (volume %.4g mm^3): expected outward normals "
             "(counter-clockwise seen from outside); flip the faces", path, vol);
    return KB_OK;
}

int kb_mesh_import(const kb_mesh_component *comp, kb_mesh *out, kb_error *err)
{
    memset(out, 0, sizeof *out);
    const char *path = comp->file, *units = comp->units[0] ? comp->units : "mm";
    KB_CHECK(err, !strcmp(units, "mm") || !strcmp(units, "m"), KB_EINPUT,
             "%s: units '%s': expected \"mm\" or \"m\"", path, units);
    KB_CHECK(err, kb_path_exists(path), KB_EINPUT, "%s: cannot open the mesh file", path);
    /* ValidateDataStructure runs first and refuses a damaged scene (face
     * indices past the vertices, counts that do not match) that the later
     * steps would otherwise trip over (assimp aborts in an assertion). */
    const struct aiScene *s = aiImportFile(path, aiProcess_ValidateDataStructure |
                                                     aiProcess_JoinIdenticalVertices |
                                                     aiProcess_Triangulate);
    KB_CHECK(err, s && s->mRootNode, KB_EINPUT, "%s: assimp cannot read it: %s", path, aiGetErrorString());
    mesh_acc acc = {0};
    struct aiMatrix4x4 I;
    memset(&I, 0, sizeof I);
    I.a1 = I.b2 = I.c3 = I.d4 = 1;
    int rc = acc_node(s, s->mRootNode, &I, &acc, path, err);
    aiReleaseImport(s);
    out->vertices = acc.v;
    out->triangles = acc.t;
    out->n_vertices = acc.nv;
    out->n_triangles = acc.nt;
    if (rc != KB_OK) {
        kb_mesh_free(out);
        return rc; /* acc_node said why */
    }
    for (size_t v = 0; v < 3 * out->n_vertices; v++)
        if (!isfinite(out->vertices[v])) {
            rc = kb_error_set(err, KB_EINPUT, __FILE__, __LINE__,
                              "%s: vertex %zu has a non-finite coordinate (%g): expected finite "
                              "numbers", path, v / 3, out->vertices[v]);
            kb_mesh_free(out);
            return rc;
        }
    if (out->n_vertices)
        rc = weld(out);
    if (rc != KB_OK) {
        kb_mesh_free(out);
        KB_FAIL(err, KB_EFAIL, "%s: out of memory", path);
    }
    double scale = !strcmp(units, "m") ? 1000.0 : 1.0, R[9];
    pose_matrix(comp, R);
    for (size_t v = 0; v < out->n_vertices; v++) {
        double *p = out->vertices + 3 * v, q[3] = {p[0] * scale, p[1] * scale, p[2] * scale};
        for (int i = 0; i < 3; i++)
            p[i] = R[3 * i] * q[0] + R[3 * i + 1] * q[1] + R[3 * i + 2] * q[2] + comp->translation_mm[i];
    }
    rc = repair_mesh(path, out, err);
    if (rc == KB_OK)
        rc = check_mesh(comp, out, err);
    if (rc != KB_OK)
        kb_mesh_free(out);
    return rc;
}
