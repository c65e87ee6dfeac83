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
    int skip_far;          /* bound nodes far outside the band instead of sampling them */
    atomic_size_t next;
} build_job;

static void fill_brick(build_job *job, size_t b)
{
    kb_distance_field *f = job->f;
    const int32_t *bp = job->brick_pos + 3 * b;
    float *out = f->data + b * BRICK_NODES * 4;
    /* Far skipping (job->skip_far): the distance is 1-Lipschitz, so
     * |phi(node)| >= |phi(neighbour)| - h. A node whose bound exceeds
     * band + h sqrt(3) is a corner of no cell that holds a point within the
     * band; it gets the bound (a lower bound of |phi|, with the neighbour's
     * sign) and a zero gradient instead of an exact sample. */
    double lb[BRICK_NODES];
    double need = f->band + f->h * sqrt(3.0) + 0.05;
    for (int k = 0; k < BN; k++)
        for (int j = 0; j < BN; j++)
            for (int i = 0; i < BN; i++) {
                double p[3] = {f->lo[0] + (bp[0] * BRICK + i) * f->h,
                               f->lo[1] + (bp[1] * BRICK + j) * f->h,
                               f->lo[2] + (bp[2] * BRICK + k) * f->h};
                double g[3] = {0, 0, 0}, v = 0, bound = -1;
                int idx = (k * BN + j) * BN + i;
                if (job->skip_far) {
                    int nb[3] = {i ? idx - 1 : -1, j ? idx - BN : -1, k ? idx - BN * BN : -1};
                    for (int q = 0; q < 3; q++)
                        if (nb[q] >= 0 && fabs(lb[nb[q]]) - f->h > bound) {
                            bound = fabs(lb[nb[q]]) - f->h;
                            v = lb[nb[q]] < 0 ? -bound : bound;
                        }
                }
                if (bound <= need)
                    v = job->fn(job->ctx, p, g);
                else
                    g[0] = g[1] = g[2] = 0;
                lb[idx] = v;
                float *node = out + 4 * idx;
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
    return kb__distance_build_ex(fn, ctx, lo, hi, h, band, threads, 0, out, err);
}

int kb__distance_build_ex(kb__sdf_fn fn, const void *ctx, const double lo[3], const double hi[3],
                          double h, double band, int threads, int skip_far,
                          kb_distance_field **out, kb_error *err)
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
        build_job job = {f, fn, ctx, pos, skip_far, 0};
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

/* Locates p: the first node of its cell in q, the brick-local coordinate ul
 * and the in-cell coordinate t. Returns 0 outside the stored bricks. */
static inline int locate(const kb_distance_field *f, const double p[3], const float **q,
                         double ul[3], double t[3])
{
    double u[3];
    int ci[3];
    for (int a = 0; a < 3; a++) {
        u[a] = (p[a] - f->lo[a]) * f->inv_h;
        if (!(u[a] >= 0) || u[a] >= f->ncell[a])
            return 0;
        ci[a] = (int)u[a];
    }
    unsigned bx = (unsigned)ci[0] / BRICK, by = (unsigned)ci[1] / BRICK, bz = (unsigned)ci[2] / BRICK;
    int32_t b = f->brick_index[((size_t)bz * f->nbrick[1] + by) * f->nbrick[0] + bx];
    if (b < 0)
        return 0;
    unsigned lx = (unsigned)ci[0] % BRICK, ly = (unsigned)ci[1] % BRICK, lz = (unsigned)ci[2] % BRICK;
    *q = f->data + (size_t)b * BRICK_NODES * 4 + 4 * ((lz * BN + ly) * BN + lx);
    unsigned lc[3] = {lx, ly, lz};
    for (int a = 0; a < 3; a++) {
        t[a] = u[a] - ci[a];
        ul[a] = lc[a] + t[a];
    }
    return 1;
}

void kb__distance_prefetch(const kb_distance_field *f, const double p[3])
{
    const float *q;
    double ul[3], t[3];
    if (!locate(f, p, &q, ul, t))
        return;
    const int DY = 4 * BN, DZ = 4 * BN * BN;
    /* the 8 nodes: 4 pairs of 32 bytes, each pair within one or two lines */
    const float *pairs[4] = {q, q + DY, q + DZ, q + DZ + DY};
    for (int k = 0; k < 4; k++) {
        __builtin_prefetch(pairs[k]);
        __builtin_prefetch(pairs[k] + 7);
    }
}

/* Built for AVX2+FMA and for the baseline; the loader picks the one the
 * CPU runs (the v4d arithmetic is 256-bit wide with AVX2). */
__attribute__((target_clones("arch=x86-64-v3", "default")))
int kb__distance_eval_below(const kb_distance_field *f, const double p[3], double cutoff,
                            double *phi, double grad[3], double hess[9])
{
    const float *q;
    double ul[3], t[3];
    if (!locate(f, p, &q, ul, t))
        return far_value(f, phi, grad, hess);
    const int DY = 4 * BN, DZ = 4 * BN * BN;
    /* smoothstep weights s = 3t^2 - 2t^3 (s' = 6t(1-t), s'' = 6 - 12t) */
    double s[3], s1[3], s2[3];
    for (int a = 0; a < 3; a++) {
        s[a] = t[a] * t[a] * (3.0 - 2.0 * t[a]);
        s1[a] = 6.0 * t[a] * (1.0 - t[a]);
        s2[a] = 6.0 - 12.0 * t[a];
    }
    /* Interpolate the node quadruples Q = (a, G) with tensor smoothstep
     * weights, collapsing x, then y, then z; phi = Q0 + QG . ul. */
    v4d q000 = load4(q), q100 = load4(q + 4), q010 = load4(q + DY), q110 = load4(q + DY + 4);
    v4d q001 = load4(q + DZ), q101 = load4(q + DZ + 4), q011 = load4(q + DZ + DY),
        q111 = load4(q + DZ + DY + 4);
    v4d d00 = q100 - q000, d10 = q110 - q010, d01 = q101 - q001, d11 = q111 - q011;
    v4d l00 = q000 + s[0] * d00, l10 = q010 + s[0] * d10, l01 = q001 + s[0] * d01,
        l11 = q011 + s[0] * d11;
    v4d m0 = l00 + s[1] * (l10 - l00), m1 = l01 + s[1] * (l11 - l01);
    v4d V = m0 + s[2] * (m1 - m0);
    *phi = V[0] + V[1] * ul[0] + V[2] * ul[1] + V[3] * ul[2];
    if (hess && *phi >= cutoff) {
        memset(hess, 0, 9 * sizeof(double));
        hess = NULL;
    }
    if (!grad && !hess)
        return 1;
    /* first derivatives of the interpolated quadruple */
    v4d lx0 = d00 + s[1] * (d10 - d00), lx1 = d01 + s[1] * (d11 - d01);
    v4d Vx = s1[0] * (lx0 + s[2] * (lx1 - lx0));
    v4d ly0 = l10 - l00, ly1 = l11 - l01;
    v4d Vy = s1[1] * (ly0 + s[2] * (ly1 - ly0));
    v4d Vz = s1[2] * (m1 - m0);
    v4d D[3] = {Vx, Vy, Vz};
    double Gi[3] = {V[1], V[2], V[3]};
    double gt[3];
    for (int a = 0; a < 3; a++)
        gt[a] = D[a][0] + D[a][1] * ul[0] + D[a][2] * ul[1] + D[a][3] * ul[2] + Gi[a];
    if (grad)
        for (int a = 0; a < 3; a++)
            grad[a] = gt[a] * f->inv_h;
    if (!hess)
        return 1;
    (void)cutoff;
    /* second derivatives */
    v4d Vxx = s2[0] * (lx0 + s[2] * (lx1 - lx0));
    v4d Vyy = s2[1] * (ly0 + s[2] * (ly1 - ly0));
    v4d Vzz = s2[2] * (m1 - m0);
    v4d lxy0 = d10 - d00, lxy1 = d11 - d01;
    v4d Vxy = s1[0] * s1[1] * (lxy0 + s[2] * (lxy1 - lxy0));
    v4d Vxz = s1[0] * s1[2] * (lx1 - lx0);
    v4d Vyz = s1[1] * s1[2] * (ly1 - ly0);
    v4d DD[3][3] = {{Vxx, Vxy, Vxz}, {Vxy, Vyy, Vyz}, {Vxz, Vyz, Vzz}};
    double sc = f->inv_h * f->inv_h;
    for (int a = 0; a < 3; a++)
        for (int c = a; c < 3; c++) {
            v4d W = DD[a][c];
            double val = W[0] + W[1] * ul[0] + W[2] * ul[1] + W[3] * ul[2] + D[a][1 + c] + D[c][1 + a];
            hess[3 * a + c] = hess[3 * c + a] = val * sc;
        }
    return 1;
}

int kb_distance_eval(const kb_distance_field *f, const double p[3], double *phi, double grad[3],
                     double hess[9])
{
    return kb__distance_eval_below(f, p, INFINITY, phi, grad, hess);
}
