/* kb_render_field.c - the smooth per-face fields of the recoloured views
 * (insert and button pressure, von Mises stress): vertex values from the
 * face values, per-sample interpolation, the patch outline, iso-lines and
 * their labels (see kb_render_internal.h).
 *
 * The state holds one value per face (the face's centroid: EF pressure, or
 * the largest von Mises stress under the face). Drawn flat, every patch is
 * a staircase of triangles. Here each vertex of the field's faces gets
 *
 *     v = mean_+ * (A_+ - A_0) / (A_+ + A_0)
 *
 * with mean_+ the area-weighted mean of its loaded faces (value > 0), A_+
 * their area and A_0 the area of its unloaded faces: inside a patch (no
 * unloaded neighbour) the plain mean, on the patch's edge (as much loaded
 * as unloaded area around) zero, outside negative. A vertex with no loaded
 * face takes minus half the largest mean_+ among the vertices it shares a
 * face with (minus one when none is loaded), so the field keeps falling
 * across the edge. Every sample of the face-id pass interpolates the three
 * vertex values of its face linearly (barycentric coordinates, exact for
 * the orthographic pressure cameras), and is coloured where the result is
 * > 0: the patch outline is the zero line of this field, which runs
 * between the centroids of loaded and unloaded faces and through the
 * triangles instead of along their edges.
 *
 * Iso-lines: at every multiple of the colour bar's tick step (kb__iso_step)
 * below the scale's top, drawn where a pixel's value (its samples' mean)
 * is within about half a pixel of the level (distance = |v - L| / |grad v|,
 * the gradient from the neighbouring pixels), anti-aliased by that
 * distance; dark on the light part of the colormap, light on the dark
 * part. Each level is labelled (in MPa) at the outermost point of its line
 * in each half of the panel (leftmost in the left half, rightmost in the
 * right: the medial and lateral plateau), where nested lines are furthest
 * apart.
 */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "kb_render_internal.h"
#include "kb_util.h"

double kb__iso_step(double top)
{
    if (!(top > 0))
        return 1;
    double raw = top / 6, p = pow(10, floor(log10(raw)));
    const double m[] = {1, 2, 2.5, 5, 10};
    for (int i = 0; i < 5; i++)
        if (m[i] * p >= raw * (1 - 1e-12))
            return m[i] * p;
    return 10 * p;
}

static void bary(const double a[2], const double b[2], const double c[2], double x, double y,
                 double *u, double *v)
{
    double d = (b[1] - c[1]) * (a[0] - c[0]) + (c[0] - b[0]) * (a[1] - c[1]);
    if (fabs(d) < 1e-18) {
        *u = *v = 1.0 / 3;
        return;
    }
    *u = ((b[1] - c[1]) * (x - c[0]) + (c[0] - b[0]) * (y - c[1])) / d;
    *v = ((c[1] - a[1]) * (x - c[0]) + (a[0] - c[0]) * (y - c[1])) / d;
}

int kb__field_setup(kb_renderer *r, int view, kb_error *err)
{
    kb__static_view *sv = &r->stat[view];
    int on_patella = view == KB_VIEW_PATELLA;
    int body = on_patella ? KB_BODY_PATELLA : KB_BODY_INSERT;
    const kb_state_mesh *m = &r->info->mesh[body];
    size_t nf = on_patella ? r->info->n_patella_faces : r->info->n_insert_faces;
    const int32_t *faces = on_patella ? r->info->patella_faces : r->info->insert_faces;
    const kb__camera *cam = &r->cam[view][0];
    size_t na = sv->n_active ? sv->n_active : 1;
    int32_t *local = kb_malloc(sizeof(int32_t) * (m->n_vertices ? m->n_vertices : 1));
    double *screen = kb_malloc(sizeof(double) * 2 * (m->n_vertices ? m->n_vertices : 1));
    sv->face_vert = kb_malloc(sizeof(int32_t) * 3 * (nf ? nf : 1));
    sv->face_area = kb_malloc(sizeof(float) * (nf ? nf : 1));
    sv->active_bary = kb_malloc(sizeof(uint16_t) * 8 * na);
    sv->active_nb = kb_malloc(sizeof(int32_t) * 4 * na);
    sv->pixel_value = kb_malloc(sizeof(float) * na);
    int rc = KB_OK;
    if (!local || !screen || !sv->face_vert || !sv->face_area || !sv->active_bary || !sv->active_nb ||
        !sv->pixel_value) {
        rc = kb_error_set(err, KB_EFAIL, __FILE__, __LINE__, "renderer: out of memory (field of %s)",
                          kb_render_view_name(view));
        goto done;
    }
    /* the field's vertices, numbered locally; their screen positions */
    for (size_t i = 0; i < m->n_vertices; i++)
        local[i] = -1;
    double mm[16];
    kb__body_to_camera(r, cam, body, 0, mm);
    size_t nv = 0;
    for (size_t f = 0; f < nf; f++) {
        const int32_t *t = m->triangles + 3 * (size_t)faces[f];
        double p[3][3];
        for (int k = 0; k < 3; k++) {
            int32_t vi = t[k];
            if (local[vi] < 0) {
                double q[3];
                kb__mat4_apply(mm, m->vertices + 3 * (size_t)vi, q);
                kb__project(cam, q, &screen[2 * vi], &screen[2 * vi + 1]);
                local[vi] = (int32_t)nv++;
            }
            sv->face_vert[3 * f + k] = local[vi];
            memcpy(p[k], m->vertices + 3 * (size_t)vi, sizeof p[k]);
        }
        double e1[3], e2[3], c[3];
        for (int k = 0; k < 3; k++) {
            e1[k] = p[1][k] - p[0][k];
            e2[k] = p[2][k] - p[0][k];
        }
        c[0] = e1[1] * e2[2] - e1[2] * e2[1];
        c[1] = e1[2] * e2[0] - e1[0] * e2[2];
        c[2] = e1[0] * e2[1] - e1[1] * e2[0];
        sv->face_area[f] = (float)(0.5 * sqrt(c[0] * c[0] + c[1] * c[1] + c[2] * c[2]));
    }
    sv->n_field_vertices = nv;
    sv->vertex_scratch = kb_malloc(sizeof(float) * 4 * (nv ? nv : 1));
    if (!sv->vertex_scratch) {
        rc = kb_error_set(err, KB_EFAIL, __FILE__, __LINE__, "renderer: out of memory");
        goto done;
    }
    /* barycentric coordinates of every sample (2x2 per pixel, at the
     * sample centres the id pass rasterised) */
    for (size_t i = 0; i < sv->n_active; i++) {
        int32_t pix = sv->active_pixel[i];
        int X = pix % r->width, Y = pix / r->width;
        for (int s = 0; s < 4; s++) {
            int32_t f = sv->active_face[4 * i + s];
            uint16_t *b = sv->active_bary + 8 * i + 2 * s;
            if (f < 0) {
                b[0] = b[1] = 0;
                continue;
            }
            const int32_t *t = m->triangles + 3 * (size_t)faces[f];
            double u, v, x = X + 0.25 + 0.5 * (s & 1), y = Y + 0.25 + 0.5 * (s >> 1);
            bary(&screen[2 * t[0]], &screen[2 * t[1]], &screen[2 * t[2]], x, y, &u, &v);
            /* a sample the rasteriser gave to this face lies in it up to rounding */
            u = u < 0 ? 0 : u > 1 ? 1 : u;
            v = v < 0 ? 0 : v > 1 ? 1 : v;
            if (u + v > 1) {
                double s_ = u + v;
                u /= s_;
                v /= s_;
            }
            b[0] = (uint16_t)lround(u * 65535);
            b[1] = (uint16_t)lround(v * 65535);
        }
    }
    /* neighbours among the active pixels (left, right, up, down; -1 none) */
    {
        int W = r->width;
        for (size_t i = 0; i < sv->n_active; i++)
            for (int k = 0; k < 4; k++)
                sv->active_nb[4 * i + k] = -1;
        /* active pixels are listed row by row, left to right */
        for (size_t i = 0; i < sv->n_active; i++) {
            int32_t pix = sv->active_pixel[i];
            if (i > 0 && sv->active_pixel[i - 1] == pix - 1) {
                sv->active_nb[4 * i + 0] = (int32_t)(i - 1);
                sv->active_nb[4 * (i - 1) + 1] = (int32_t)i;
            }
        }
        /* up/down: walk two cursors over consecutive rows */
        size_t j = 0;
        for (size_t i = 0; i < sv->n_active; i++) {
            int32_t want = sv->active_pixel[i] + W;
            while (j < sv->n_active && sv->active_pixel[j] < want)
                j++;
            if (j < sv->n_active && sv->active_pixel[j] == want) {
                sv->active_nb[4 * i + 3] = (int32_t)j;
                sv->active_nb[4 * j + 2] = (int32_t)i;
            }
        }
    }
done:
    kb_free(local);
    kb_free(screen);
    return rc;
}

/* Vertex values of a face field into out (n_field_vertices). scratch:
 * 3 * n_field_vertices floats. */
static void vertex_values(const kb__static_view *sv, const float *field, size_t nf, float *out,
                          float *scratch)
{
    size_t nv = sv->n_field_vertices;
    float *sp = scratch, *ap = scratch + nv, *az = scratch + 2 * nv;
    memset(scratch, 0, sizeof(float) * 3 * nv);
    for (size_t f = 0; f < nf; f++) {
        float a = sv->face_area[f], p = field[f];
        const int32_t *t = sv->face_vert + 3 * f;
        for (int k = 0; k < 3; k++)
            if (p > 0) {
                sp[t[k]] += a * p;
                ap[t[k]] += a;
            } else {
                az[t[k]] += a;
            }
    }
    for (size_t v = 0; v < nv; v++)
        out[v] = ap[v] > 0 ? sp[v] / ap[v] * (ap[v] - az[v]) / (ap[v] + az[v]) : 0.0f;
    /* vertices without a loaded face: minus half the largest loaded mean
     * among the vertices they share a face with (sp becomes that mean) */
    for (size_t v = 0; v < nv; v++)
        sp[v] = ap[v] > 0 ? sp[v] / ap[v] : 0.0f;
    memset(az, 0, sizeof(float) * nv);
    for (size_t f = 0; f < nf; f++) {
        const int32_t *t = sv->face_vert + 3 * f;
        float mx = fmaxf(sp[t[0]], fmaxf(sp[t[1]], sp[t[2]]));
        for (int k = 0; k < 3; k++)
            if (mx > az[t[k]])
                az[t[k]] = mx;
    }
    for (size_t v = 0; v < nv; v++)
        if (!(ap[v] > 0))
            out[v] = az[v] > 0 ? -0.5f * az[v] : -1.0f;
}

static double luminance(const unsigned char c[3])
{
    return (0.2126 * c[0] + 0.7152 * c[1] + 0.0722 * c[2]) / 255.0;
}

void kb__field_draw(const kb__static_view *sv, const float *field, size_t n_faces,
                    const unsigned char (*cmap)[3], double scale, int W, kb_cv_image *img,
                    kb__iso_labels *labels)
{
    if (labels)
        labels->n = 0;
    if (!field || !sv->n_active)
        return;
    float *vv = sv->vertex_scratch;
    vertex_values(sv, field, n_faces, vv, vv + sv->n_field_vertices);
    const double k = 255.0 / scale;
    float *pv = sv->pixel_value;
    for (size_t i = 0; i < sv->n_active; i++) {
        const int32_t *face = sv->active_face + 4 * i;
        const uint16_t *b = sv->active_bary + 8 * i;
        const uint8_t *shade = sv->active_shade + 4 * i;
        int32_t pix = sv->active_pixel[i];
        uint8_t *dst = kb_cv_image_row(img, pix / W) + 3 * (pix % W); /* BGR */
        float val[4];
        int any = 0, all = 1;
        double mean = 0;
        for (int s = 0; s < 4; s++) {
            if (face[s] < 0) {
                val[s] = 0;
                all = 0;
                continue;
            }
            const int32_t *t = sv->face_vert + 3 * face[s];
            float u = b[2 * s] * (1.0f / 65535), v = b[2 * s + 1] * (1.0f / 65535);
            val[s] = u * vv[t[0]] + v * vv[t[1]] + (1 - u - v) * vv[t[2]];
            mean += val[s];
            any |= val[s] > 0;
        }
        pv[i] = all ? (float)(mean / 4) : -1e30f;
        if (!any)
            continue;
        unsigned sum[3] = {0, 0, 0};
        for (int s = 0; s < 4; s++) {
            if (val[s] > 0) {
                double tt = val[s] * k;
                int idx = tt >= 255 ? 255 : (int)lround(tt);
                const unsigned char *c = cmap[idx];
                sum[0] += (unsigned)((c[2] * shade[s] + 127) / 255);
                sum[1] += (unsigned)((c[1] * shade[s] + 127) / 255);
                sum[2] += (unsigned)((c[0] * shade[s] + 127) / 255);
            } else {
                sum[0] += dst[0];
                sum[1] += dst[1];
                sum[2] += dst[2];
            }
        }
        dst[0] = (uint8_t)((sum[0] + 2) / 4);
        dst[1] = (uint8_t)((sum[1] + 2) / 4);
        dst[2] = (uint8_t)((sum[2] + 2) / 4);
    }
    /* iso-lines */
    double step = kb__iso_step(scale);
    int n_levels = (int)floor(scale / step * (1 + 1e-9));
    if (n_levels > KB__ISO_MAX)
        n_levels = KB__ISO_MAX;
    if (labels) {
        labels->n = n_levels;
        labels->step = step;
        for (int l = 0; l < n_levels; l++)
            for (int h = 0; h < 2; h++)
                labels->y[l][h] = -1;
    }
    int x_mid = labels ? labels->x_mid : 0;
    for (size_t i = 0; i < sv->n_active; i++) {
        float v = pv[i];
        if (!(v > 0.25 * step))
            continue;
        int lv = (int)lround(v / step);
        if (lv < 1 || lv > n_levels)
            continue;
        double L = lv * step;
        const int32_t *nb = sv->active_nb + 4 * i;
        double g[2] = {0, 0};
        for (int a = 0; a < 2; a++) {
            int32_t lo = nb[2 * a], hi = nb[2 * a + 1];
            float vl = lo >= 0 ? pv[lo] : -1e30f, vh = hi >= 0 ? pv[hi] : -1e30f;
            int ol = vl > -1e29f, oh = vh > -1e29f;
            if (ol && oh)
                g[a] = 0.5 * (vh - vl);
            else if (oh)
                g[a] = vh - v;
            else if (ol)
                g[a] = v - vl;
        }
        double gm = sqrt(g[0] * g[0] + g[1] * g[1]);
        if (!(gm > 1e-6 * step))
            continue; /* flat: no crossing */
        double dist = fabs(v - L) / gm, alpha = 1.1 - dist; /* line 1.2 px wide, AA */
        if (alpha <= 0)
            continue;
        if (alpha > 1)
            alpha = 1;
        alpha *= 0.85;
        const unsigned char *c = cmap[(int)lround(fmin(L / scale, 1.0) * 255)];
        unsigned char lc = luminance(c) > 0.45 ? 20 : 245;
        int32_t pix = sv->active_pixel[i];
        uint8_t *dst = kb_cv_image_row(img, pix / W) + 3 * (pix % W);
        for (int ch = 0; ch < 3; ch++)
            dst[ch] = (uint8_t)lround(dst[ch] * (1 - alpha) + lc * alpha);
        if (labels && alpha > 0.6) {
            /* the outermost point: leftmost in the left half, rightmost in the right */
            int X = pix % W, Y = pix / W, h = X >= x_mid;
            int *lx = &labels->x[lv - 1][h];
            if (labels->y[lv - 1][h] < 0 || (h ? X > *lx : X < *lx)) {
                *lx = X;
                labels->y[lv - 1][h] = Y;
            }
        }
    }
}

void kb__field_draw_signed(const kb__static_view *sv, const float *field, size_t n_faces,
                           const unsigned char (*cmap)[3], double scale, int W, kb_cv_image *img)
{
    if (!field || !sv->n_active)
        return;
    size_t nv = sv->n_field_vertices;
    float *vv = sv->vertex_scratch, *sum = vv + nv, *area = vv + 2 * nv;
    memset(sum, 0, sizeof(float) * 2 * nv);
    for (size_t f = 0; f < n_faces; f++) {
        const int32_t *t = sv->face_vert + 3 * f;
        for (int k = 0; k < 3; k++) {
            sum[t[k]] += sv->face_area[f] * field[f];
            area[t[k]] += sv->face_area[f];
        }
    }
    for (size_t v = 0; v < nv; v++)
        vv[v] = area[v] > 0 ? sum[v] / area[v] : 0.0f;
    const double floor_ = scale / 255;
    for (size_t i = 0; i < sv->n_active; i++) {
        const int32_t *face = sv->active_face + 4 * i;
        const uint16_t *b = sv->active_bary + 8 * i;
        const uint8_t *shade = sv->active_shade + 4 * i;
        int32_t pix = sv->active_pixel[i];
        uint8_t *dst = kb_cv_image_row(img, pix / W) + 3 * (pix % W);
        unsigned acc[3] = {0, 0, 0};
        int any = 0;
        for (int s = 0; s < 4; s++) {
            double val = 0;
            if (face[s] >= 0) {
                const int32_t *t = sv->face_vert + 3 * face[s];
                float u = b[2 * s] * (1.0f / 65535), v = b[2 * s + 1] * (1.0f / 65535);
                val = u * vv[t[0]] + v * vv[t[1]] + (1 - u - v) * vv[t[2]];
            }
            if (face[s] >= 0 && fabs(val) > floor_) {
                double tt = 127.5 + 127.5 * val / scale;
                int idx = tt <= 0 ? 0 : tt >= 255 ? 255 : (int)lround(tt);
                const unsigned char *c = cmap[idx];
                acc[0] += (unsigned)((c[2] * shade[s] + 127) / 255);
                acc[1] += (unsigned)((c[1] * shade[s] + 127) / 255);
                acc[2] += (unsigned)((c[0] * shade[s] + 127) / 255);
                any = 1;
            } else {
                acc[0] += dst[0];
                acc[1] += dst[1];
                acc[2] += dst[2];
            }
        }
        if (any)
            for (int c = 0; c < 3; c++)
                dst[c] = (uint8_t)((acc[c] + 2) / 4);
    }
}
