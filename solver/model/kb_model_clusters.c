/* kb_model_clusters.c - spatial clusters of contact-surface triangles for the
 * cluster-level skip of the contact evaluation (see kb__clusters in
 * kb_model_internal.h and add_contacts in kb_model.c). */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "kb_model_internal.h"
#include "kb_util.h"

void kb__clusters_free(kb__clusters *c)
{
    kb_free(c->start);
    kb_free(c->order);
    kb_free(c->centre);
    kb_free(c->radius);
    kb_free(c->store);
    memset(c, 0, sizeof *c);
}

int kb__clusters_build(kb__clusters *c, const double *centroid, size_t n, kb_error *err)
{
    memset(c, 0, sizeof *c);
    if (n == 0)
        return KB_OK;
    double lo[3] = {INFINITY, INFINITY, INFINITY}, hi[3] = {-INFINITY, -INFINITY, -INFINITY};
    for (size_t e = 0; e < n; e++)
        for (int a = 0; a < 3; a++) {
            lo[a] = fmin(lo[a], centroid[3 * e + a]);
            hi[a] = fmax(hi[a], centroid[3 * e + a]);
        }
    size_t dim[3];
    for (int a = 0; a < 3; a++)
        dim[a] = (size_t)((hi[a] - lo[a]) / KB__CLUSTER_CELL_MM) + 1;
    size_t ncell = dim[0] * dim[1] * dim[2];
    size_t *cell = kb_malloc(n * sizeof *cell), *count = kb_calloc(ncell + 1, sizeof *count);
    c->order = kb_malloc(n * sizeof *c->order);
    if (!(cell && count && c->order))
        goto fail;
    for (size_t e = 0; e < n; e++) {
        size_t i[3];
        for (int a = 0; a < 3; a++) {
            i[a] = (size_t)((centroid[3 * e + a] - lo[a]) / KB__CLUSTER_CELL_MM);
            if (i[a] >= dim[a])
                i[a] = dim[a] - 1;
        }
        cell[e] = (i[2] * dim[1] + i[1]) * dim[0] + i[0];
        count[cell[e] + 1]++;
    }
    for (size_t k = 0; k < ncell; k++)
        count[k + 1] += count[k];
    /* counting sort: ascending triangle index within a cell */
    size_t *fill = kb_malloc((ncell + 1) * sizeof *fill);
    if (!(fill))
        goto fail;
    memcpy(fill, count, (ncell + 1) * sizeof *fill);
    for (size_t e = 0; e < n; e++)
        c->order[fill[cell[e]]++] = (int32_t)e;
    kb_free(fill);
    for (size_t k = 0; k < ncell; k++)
        c->n += count[k + 1] > count[k];
    c->start = kb_malloc((c->n + 1) * sizeof *c->start);
    c->centre = kb_calloc(3 * c->n, sizeof *c->centre);
    c->radius = kb_calloc(c->n, sizeof *c->radius);
    c->store = kb_malloc(KB__CLUSTER_STRIDE * c->n * sizeof *c->store);
    if (!(c->start && c->centre && c->radius && c->store))
        goto fail;
    size_t j = 0;
    for (size_t k = 0; k < ncell; k++) {
        if (count[k + 1] == count[k])
            continue;
        c->start[j] = count[k];
        double *ce = c->centre + 3 * j;
        for (size_t q = count[k]; q < count[k + 1]; q++)
            for (int a = 0; a < 3; a++)
                ce[a] += centroid[3 * (size_t)c->order[q] + a] / (double)(count[k + 1] - count[k]);
        for (size_t q = count[k]; q < count[k + 1]; q++) {
            const double *x = centroid + 3 * (size_t)c->order[q];
            double d = sqrt((x[0] - ce[0]) * (x[0] - ce[0]) + (x[1] - ce[1]) * (x[1] - ce[1]) +
                            (x[2] - ce[2]) * (x[2] - ce[2]));
            c->radius[j] = fmax(c->radius[j], d);
        }
        c->store[KB__CLUSTER_STRIDE * j] = NAN;
        j++;
    }
    c->start[c->n] = n;
    kb_free(cell);
    kb_free(count);
    return KB_OK;
fail:
    kb_free(cell);
    kb_free(count);
    kb__clusters_free(c);
    return kb_error_set(err, KB_EFAIL, __FILE__, __LINE__, "out of memory (contact clusters)");
}
