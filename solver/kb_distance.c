/* kb_distance.c - sparse narrow-band signed-distance field with exact
 * derivatives of its interpolant.
 *
 * Layout: the box is cut into bricks of 8 x 8 x 8 cells. A brick is stored
 * (9 x 9 x 9 nodes, boundary nodes duplicated) when it can contain points
 * within the band, so a query touches exactly one brick: one index lookup in
 * a dense brick table, then 8 neighbouring nodes of 16 bytes. Each node keeps
 * the sampled value f and h * gradient (float).
 *
 * Interpolant: phi(p) = sum_c w_c(t) (f_c + g_c . (p - x_c)), tensor
 * smoothstep weights w_c (s(t) = 3t^2 - 2t^3 per axis) in the cell
 * coordinates t in [0,1]^3. Because s' vanishes at the cell faces, phi and
 * its gradient are continuous across cells (C1): the contact normal never
 * jumps, which Newton needs to converge below ~0.1 N (trilinear weights gave
 * normal jumps of ~h kappa / 2 at every face and a residual that stalled).
 * Gradient and Hessian are differentiated exactly; the Hessian jumps at
 * faces (s'' = +-6), which only makes the Jacobian piecewise continuous.
 * The error of the blended first-order Taylor expansions is about
 * kappa h^2 / 8 per curved direction (kappa the level-set curvature). */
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

/* Smoothstep weight s(t) = 3t^2 - 2t^3 with s(0) = 0, s(1) = 1 and
 * s'(0) = s'(1) = 0, and its first two derivatives. */
static inline void smoothstep(double t, double w[3])
{
    w[0] = t * t * (3.0 - 2.0 * t);
    w[1] = 6.0 * t * (1.0 - t);
    w[2] = 6.0 - 12.0 * t;
}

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
    /* brick-local coordinate: the stored node is (a, G), its plane T = a + G . ul */
    double ul[3] = {lx + (u[0] - ci[0]), ly + (u[1] - ci[1]), lz + (u[2] - ci[2])};
    double sw[3][3];
    for (int a = 0; a < 3; a++)
        smoothstep(u[a] - ci[a], sw[a]);
    const int DY = 4 * BN, DZ = 4 * BN * BN;
    double v = 0, g[3] = {0, 0, 0}, H[6] = {0, 0, 0, 0, 0, 0};
    for (int c = 0; c < 8; c++) {
        int cx = c & 1, cy = (c >> 1) & 1, cz = (c >> 2) & 1;
        const float *n = q + cx * 4 + cy * DY + cz * DZ;
        double G[3] = {n[1], n[2], n[3]};
        double T = n[0] + G[0] * ul[0] + G[1] * ul[1] + G[2] * ul[2];
        /* 1D weights (value, d/dt, d2/dt2) of this corner along each axis */
        double w[3][3];
        int cc[3] = {cx, cy, cz};
        for (int a = 0; a < 3; a++) {
            if (cc[a]) {
                w[a][0] = sw[a][0]; w[a][1] = sw[a][1]; w[a][2] = sw[a][2];
            } else {
                w[a][0] = 1.0 - sw[a][0]; w[a][1] = -sw[a][1]; w[a][2] = -sw[a][2];
            }
        }
        double W = w[0][0] * w[1][0] * w[2][0];
        v += W * T;
        if (!grad && !hess)
            continue;
        double dW[3] = {w[0][1] * w[1][0] * w[2][0], w[0][0] * w[1][1] * w[2][0],
                        w[0][0] * w[1][0] * w[2][1]};
        for (int a = 0; a < 3; a++)
            g[a] += dW[a] * T + W * G[a];
        if (hess) {
            /* xx, yy, zz, xy, xz, yz */
            double d2[6] = {w[0][2] * w[1][0] * w[2][0], w[0][0] * w[1][2] * w[2][0],
                            w[0][0] * w[1][0] * w[2][2], w[0][1] * w[1][1] * w[2][0],
                            w[0][1] * w[1][0] * w[2][1], w[0][0] * w[1][1] * w[2][1]};
            static const int ia[6] = {0, 1, 2, 0, 0, 1}, ib[6] = {0, 1, 2, 1, 2, 2};
            for (int k = 0; k < 6; k++)
                H[k] += d2[k] * T + dW[ia[k]] * G[ib[k]] + dW[ib[k]] * G[ia[k]];
        }
    }
    *phi = v;
    if (grad)
        for (int a = 0; a < 3; a++)
            grad[a] = g[a] * f->inv_h;
    if (hess) {
        double s2 = f->inv_h * f->inv_h;
        hess[0] = H[0] * s2; hess[4] = H[1] * s2; hess[8] = H[2] * s2;
        hess[1] = hess[3] = H[3] * s2;
        hess[2] = hess[6] = H[4] * s2;
        hess[5] = hess[7] = H[5] * s2;
    }
    return 1;
}
