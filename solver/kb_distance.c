/* kb_distance.c - sparse narrow-band signed-distance field with exact
 * derivatives of its interpolant.
 *
 * Layout: the box is cut into bricks of 8 x 8 x 8 cells. A brick is stored
 * (9 x 9 x 9 nodes, boundary nodes duplicated) when it can contain points
 * within the band, so a query touches exactly one brick: one index lookup in
 * a dense brick table, then 8 neighbouring nodes of 16 bytes. Each node keeps
 * the sampled value f and h * gradient (float).
 *
 * Interpolant: phi(p) = sum_c w_c(t) (f_c + g_c . (p - x_c)), trilinear
 * weights w_c in the cell coordinates t in [0,1]^3. Its gradient and Hessian
 * are differentiated exactly (d2w/dt_a^2 = 0 for trilinear weights). The
 * error of the blended first-order Taylor expansions is about kappa h^2 / 8
 * per curved direction (kappa the curvature of the distance level sets). */
#define _POSIX_C_SOURCE 200809L
#include <math.h>
#include <pthread.h>
#include <stdatomic.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mman.h>

#include "kb_geometry_internal.h"
#include "kb_util.h"

#define BRICK 8
#define BN (BRICK + 1)
#define BRICK_NODES (BN * BN * BN)

struct kb_distance_field {
    double lo[3];          /* grid origin (node 0) */
    double h, inv_h, band;
    int ncell[3];          /* cells per axis */
    int nbrick[3];
    int32_t *brick_index;  /* nbrick[0]*nbrick[1]*nbrick[2], -1 = not stored */
    float *data;           /* n_bricks x BRICK_NODES x 4 */
    size_t n_bricks;
};

typedef struct build_job {
    kb_distance_field *f;
    kb__sdf_fn fn;
    const void *ctx;
    int32_t *brick_pos;    /* n_bricks x 3 brick coordinates */
    atomic_size_t next;
} build_job;

static void fill_brick(build_job *job, size_t b)
{
    kb_distance_field *f = job->f;
    const int32_t *bp = job->brick_pos + 3 * b;
    float *out = f->data + b * BRICK_NODES * 4;
    for (int k = 0; k < BN; k++)
        for (int j = 0; j < BN; j++)
            for (int i = 0; i < BN; i++) {
                double p[3] = {f->lo[0] + (bp[0] * BRICK + i) * f->h,
                               f->lo[1] + (bp[1] * BRICK + j) * f->h,
                               f->lo[2] + (bp[2] * BRICK + k) * f->h};
                double g[3];
                double v = job->fn(job->ctx, p, g);
                float *node = out + 4 * ((k * BN + j) * BN + i);
                /* stored as a + G . u with u the brick-local cell coordinate */
                node[0] = (float)(v - f->h * (g[0] * i + g[1] * j + g[2] * k));
                node[1] = (float)(g[0] * f->h);
                node[2] = (float)(g[1] * f->h);
                node[3] = (float)(g[2] * f->h);
            }
}

static void *build_worker(void *arg)
{
    build_job *job = arg;
    for (;;) {
        size_t b = atomic_fetch_add(&job->next, 1);
        if (b >= job->f->n_bricks)
            break;
        fill_brick(job, b);
    }
    return NULL;
}

/* Marks the bricks whose centre lies within band + brick half-diagonal of
 * the surface; fills brick_index and brick_pos. */
static int select_bricks(kb_distance_field *f, kb__sdf_fn fn, const void *ctx, int32_t **pos,
                         kb_error *err)
{
    size_t nb = (size_t)f->nbrick[0] * f->nbrick[1] * f->nbrick[2];
    f->brick_index = kb_malloc(nb * sizeof(int32_t));
    *pos = kb_malloc(nb * 3 * sizeof(int32_t));
    KB_CHECK(err, f->brick_index && *pos, KB_EFAIL, "distance field: out of memory (%zu bricks)", nb);
    double cover = 0.5 * sqrt(3.0) * BRICK * f->h;
    size_t n = 0;
    for (int k = 0; k < f->nbrick[2]; k++)
        for (int j = 0; j < f->nbrick[1]; j++)
            for (int i = 0; i < f->nbrick[0]; i++) {
                double c[3] = {f->lo[0] + (i + 0.5) * BRICK * f->h,
                               f->lo[1] + (j + 0.5) * BRICK * f->h,
                               f->lo[2] + (k + 0.5) * BRICK * f->h};
                double g[3];
                /* 1-Lipschitz: the brick holds a point within the band only if
                 * its centre is within band + half-diagonal */
                double v = fabs(fn(ctx, c, g));
                size_t idx = ((size_t)k * f->nbrick[1] + j) * f->nbrick[0] + i;
                if (v <= f->band + cover) {
                    f->brick_index[idx] = (int32_t)n;
                    (*pos)[3 * n] = i;
                    (*pos)[3 * n + 1] = j;
                    (*pos)[3 * n + 2] = k;
                    n++;
                } else {
                    f->brick_index[idx] = -1;
                }
            }
    f->n_bricks = n;
    return KB_OK;
}

int kb__distance_build(kb__sdf_fn fn, const void *ctx, const double lo[3], const double hi[3],
                       double h, double band, int threads, kb_distance_field **out,
                       kb_error *err)
{
    KB_CHECK(err, h > 0 && band > 0, KB_EINPUT, "distance field: spacing %g and band %g must be > 0",
             h, band);
    kb_distance_field *f = kb_calloc(1, sizeof *f);
    KB_CHECK(err, f, KB_EFAIL, "distance field: out of memory");
    f->h = h;
    f->inv_h = 1.0 / h;
    f->band = band;
    for (int a = 0; a < 3; a++) {
        f->lo[a] = lo[a];
        f->nbrick[a] = (int)ceil((hi[a] - lo[a]) / (h * BRICK));
        if (f->nbrick[a] < 1)
            f->nbrick[a] = 1;
        f->ncell[a] = f->nbrick[a] * BRICK;
    }
    int32_t *pos = NULL;
    int rc = select_bricks(f, fn, ctx, &pos, err);
    if (rc == KB_OK) {
        /* The node array is large and queried randomly: 2 MB alignment and
         * transparent huge pages remove most TLB misses. It is the one
         * allocation of the module not made through kb_malloc. */
        size_t bytes = f->n_bricks * BRICK_NODES * 4 * sizeof(float) + 1;
        void *mem = NULL;
        if (posix_memalign(&mem, (size_t)2 << 20, bytes) == 0) {
            f->data = mem;
#ifdef MADV_HUGEPAGE
            madvise(mem, bytes, MADV_HUGEPAGE);
#endif
        }
        if (!f->data)
            rc = kb_error_set(err, KB_EFAIL, __FILE__, __LINE__,
                              "distance field: out of memory (%zu bricks)", f->n_bricks);
    }
    if (rc == KB_OK) {
        build_job job = {f, fn, ctx, pos, 0};
        if (threads < 1)
            threads = 1;
        if (threads > 16)
            threads = 16;
        pthread_t tid[16];
        int started = 0;
        for (int t = 1; t < threads; t++)
            if (pthread_create(&tid[started], NULL, build_worker, &job) == 0)
                started++;
        build_worker(&job);
        for (int t = 0; t < started; t++)
            pthread_join(tid[t], NULL);
    }
    kb_free(pos);
    if (rc != KB_OK) {
        kb__distance_destroy(&f);
        return rc;
    }
    *out = f;
    return KB_OK;
}

void kb__distance_destroy(kb_distance_field **pf)
{
    if (!pf || !*pf)
        return;
    kb_free((*pf)->brick_index);
    free((*pf)->data); /* posix_memalign, see kb__distance_build */
    kb_free(*pf);
    *pf = NULL;
}

size_t kb__distance_bytes(const kb_distance_field *f)
{
    return sizeof *f + (size_t)f->nbrick[0] * f->nbrick[1] * f->nbrick[2] * sizeof(int32_t) +
           f->n_bricks * BRICK_NODES * 4 * sizeof(float);
}

size_t kb__distance_nodes(const kb_distance_field *f) { return f->n_bricks * BRICK_NODES; }

double kb_distance_band(const kb_distance_field *f) { return f->band; }

static int far_value(const kb_distance_field *f, double *phi, double grad[3], double hess[9])
{
    *phi = f->band;
    if (grad)
        grad[0] = grad[1] = grad[2] = 0;
    if (hess)
        memset(hess, 0, 9 * sizeof(double));
    return 0;
}

typedef double v4d __attribute__((vector_size(32)));

#define load4(q) ((v4d){(q)[0], (q)[1], (q)[2], (q)[3]})

int kb_distance_eval(const kb_distance_field *f, const double p[3], double *phi, double grad[3],
                     double hess[9])
{
    double u[3];
    int ci[3];
    for (int a = 0; a < 3; a++) {
        u[a] = (p[a] - f->lo[a]) * f->inv_h;
        if (!(u[a] >= 0) || u[a] >= f->ncell[a])
            return far_value(f, phi, grad, hess);
        ci[a] = (int)u[a];
    }
    unsigned bx = (unsigned)ci[0] / BRICK, by = (unsigned)ci[1] / BRICK, bz = (unsigned)ci[2] / BRICK;
    int32_t b = f->brick_index[((size_t)bz * f->nbrick[1] + by) * f->nbrick[0] + bx];
    if (b < 0)
        return far_value(f, phi, grad, hess);
    unsigned lx = (unsigned)ci[0] % BRICK, ly = (unsigned)ci[1] % BRICK, lz = (unsigned)ci[2] % BRICK;
    const float *q = f->data + (size_t)b * BRICK_NODES * 4 + 4 * ((lz * BN + ly) * BN + lx);
    double tx = u[0] - ci[0], ty = u[1] - ci[1], tz = u[2] - ci[2];
    /* brick-local coordinate: the stored node is Q = (a, G), T = a + G . ul */
    double ul[3] = {lx + tx, ly + ty, lz + tz};
    const int DY = 4 * BN, DZ = 4 * BN * BN;
    /* trilinear interpolation of Q with its first and mixed second derivatives,
     * collapsing x, then y, then z */
    v4d q000 = load4(q), q100 = load4(q + 4), q010 = load4(q + DY), q110 = load4(q + DY + 4);
    v4d q001 = load4(q + DZ), q101 = load4(q + DZ + 4), q011 = load4(q + DZ + DY),
        q111 = load4(q + DZ + DY + 4);
    v4d d00 = q100 - q000, d10 = q110 - q010, d01 = q101 - q001, d11 = q111 - q011;
    v4d l00 = q000 + tx * d00, l10 = q010 + tx * d10, l01 = q001 + tx * d01, l11 = q011 + tx * d11;
    v4d ll0 = l00 + ty * (l10 - l00), ll1 = l01 + ty * (l11 - l01);
    v4d lx0 = d00 + ty * (d10 - d00), lx1 = d01 + ty * (d11 - d01);
    v4d ly0 = l10 - l00, ly1 = l11 - l01;
    v4d V = ll0 + tz * (ll1 - ll0);
    v4d Dx = lx0 + tz * (lx1 - lx0), Dy = ly0 + tz * (ly1 - ly0), Dz = ll1 - ll0;
    double Gi[3] = {V[1], V[2], V[3]};
    *phi = V[0] + Gi[0] * ul[0] + Gi[1] * ul[1] + Gi[2] * ul[2];
    if (!grad && !hess)
        return 1;
    v4d D[3] = {Dx, Dy, Dz};
    double gt[3];
    for (int a = 0; a < 3; a++)
        gt[a] = D[a][0] + D[a][1] * ul[0] + D[a][2] * ul[1] + D[a][3] * ul[2] + Gi[a];
    if (grad)
        for (int a = 0; a < 3; a++)
            grad[a] = gt[a] * f->inv_h;
    if (hess) {
        v4d lxy0 = d10 - d00, lxy1 = d11 - d01;
        v4d Dxy = lxy0 + tz * (lxy1 - lxy0), Dxz = lx1 - lx0, Dyz = ly1 - ly0;
        double m[3] = {Dxy[0] + Dxy[1] * ul[0] + Dxy[2] * ul[1] + Dxy[3] * ul[2],
                       Dxz[0] + Dxz[1] * ul[0] + Dxz[2] * ul[1] + Dxz[3] * ul[2],
                       Dyz[0] + Dyz[1] * ul[0] + Dyz[2] * ul[1] + Dyz[3] * ul[2]};
        double off[3][3] = {{0, m[0], m[1]}, {m[0], 0, m[2]}, {m[1], m[2], 0}};
        double s = f->inv_h * f->inv_h;
        for (int a = 0; a < 3; a++)
            for (int c = 0; c < 3; c++)
                hess[3 * a + c] = (off[a][c] + D[a][1 + c] + D[c][1 + a]) * s;
    }
    return 1;
}
