/* kb_render_scene.c - matrices, cameras and panels of the views, landmarks. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "kb_render_internal.h"
#include "kb_util.h"

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

/* ------------------------------------------------------------ matrices */
void kb__mat4_identity(double m[16])
{
    memset(m, 0, 16 * sizeof(double));
    m[0] = m[5] = m[10] = m[15] = 1;
}

void kb__mat4_mul(const double a[16], const double b[16], double out[16])
{
    double r[16];
    for (int c = 0; c < 4; c++)
        for (int row = 0; row < 4; row++) {
            double s = 0;
            for (int k = 0; k < 4; k++)
                s += a[k * 4 + row] * b[c * 4 + k];
            r[c * 4 + row] = s;
        }
    memcpy(out, r, sizeof r);
}

void kb__mat4_pose(const double R[9], const double t[3], double out[16])
{
    kb__mat4_identity(out);
    for (int i = 0; i < 3; i++) {
        for (int j = 0; j < 3; j++)
            out[j * 4 + i] = R[3 * i + j];
        out[12 + i] = t[i];
    }
}

void kb__mat4_pose_inverse(const double R[9], const double t[3], double out[16])
{
    /* x = R^T (y - t) */
    kb__mat4_identity(out);
    for (int i = 0; i < 3; i++) {
        double s = 0;
        for (int j = 0; j < 3; j++) {
            out[j * 4 + i] = R[3 * j + i];
            s += R[3 * j + i] * t[j];
        }
        out[12 + i] = -s;
    }
}

void kb__mat4_apply(const double m[16], const double p[3], double out[3])
{
    double r[3];
    for (int i = 0; i < 3; i++)
        r[i] = m[i] * p[0] + m[4 + i] * p[1] + m[8 + i] * p[2] + m[12 + i];
    memcpy(out, r, sizeof r);
}

static void normalize3(double v[3])
{
    double l = sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
    if (l > 0)
        for (int i = 0; i < 3; i++)
            v[i] /= l;
}

static void cross3(const double a[3], const double b[3], double out[3])
{
    double r[3] = {a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]};
    memcpy(out, r, sizeof r);
}

static void look_at(const double eye[3], const double centre[3], const double up[3], double m[16])
{
    double f[3] = {centre[0] - eye[0], centre[1] - eye[1], centre[2] - eye[2]}, s[3], u[3];
    normalize3(f);
    cross3(f, up, s);
    normalize3(s);
    cross3(s, f, u);
    kb__mat4_identity(m);
    for (int j = 0; j < 3; j++) {
        m[j * 4 + 0] = s[j];
        m[j * 4 + 1] = u[j];
        m[j * 4 + 2] = -f[j];
    }
    m[12] = -(s[0] * eye[0] + s[1] * eye[1] + s[2] * eye[2]);
    m[13] = -(u[0] * eye[0] + u[1] * eye[1] + u[2] * eye[2]);
    m[14] = f[0] * eye[0] + f[1] * eye[1] + f[2] * eye[2];
}

static void ortho(double l, double r, double b, double t, double n, double f, double m[16])
{
    memset(m, 0, 16 * sizeof(double));
    m[0] = 2 / (r - l);
    m[5] = 2 / (t - b);
    m[10] = -2 / (f - n);
    m[12] = -(r + l) / (r - l);
    m[13] = -(t + b) / (t - b);
    m[14] = -(f + n) / (f - n);
    m[15] = 1;
}

static void perspective(double fovy_rad, double aspect, double n, double f, double m[16])
{
    double c = 1 / tan(fovy_rad / 2);
    memset(m, 0, 16 * sizeof(double));
    m[0] = c / aspect;
    m[5] = c;
    m[10] = (f + n) / (n - f);
    m[11] = -1;
    m[14] = 2 * f * n / (n - f);
}

/* ------------------------------------------------------------ poses */
static void body_pose(const kb_renderer *r, int body, int step, double out[16])
{
    const kb_step_state *s = &r->steps[step];
    if (body == KB_BODY_FEMUR)
        kb__mat4_pose(s->femur_R, s->femur_t, out);
    else if (body == KB_BODY_PATELLA)
        kb__mat4_pose(s->patella_R, s->patella_t, out);
    else
        kb__mat4_identity(out);
}

static void body_pose_inverse(const kb_renderer *r, int body, int step, double out[16])
{
    const kb_step_state *s = &r->steps[step];
    if (body == KB_BODY_FEMUR)
        kb__mat4_pose_inverse(s->femur_R, s->femur_t, out);
    else if (body == KB_BODY_PATELLA)
        kb__mat4_pose_inverse(s->patella_R, s->patella_t, out);
    else
        kb__mat4_identity(out);
}

void kb__body_to_camera(const kb_renderer *r, const kb__camera *cam, int body, int step,
                        double out[16])
{
    double to_T[16], to_cam[16];
    body_pose(r, body, step, to_T);
    body_pose_inverse(r, cam->frame, step, to_cam);
    kb__mat4_mul(to_cam, to_T, out);
}

void kb__project(const kb__camera *cam, const double p[3], double *px, double *py)
{
    const double *m = cam->view_proj;
    double c[4];
    for (int i = 0; i < 4; i++)
        c[i] = m[i] * p[0] + m[4 + i] * p[1] + m[8 + i] * p[2] + m[12 + i];
    double w = fabs(c[3]) > 1e-12 ? c[3] : 1e-12;
    *px = cam->x + (c[0] / w + 1) * 0.5 * cam->w;
    *py = cam->y + (1 - c[1] / w) * 0.5 * cam->h;
}

double kb__tissue_force(const kb_step_state *s, int i)
{
    switch (i) {
    case 0: return s->F_patellar_tendon;
    case 1: return s->F_quadriceps;
    case 2: return s->F_mcl;
    default: return s->F_lcl;
    }
}

void kb__tissue_line(const kb_renderer *r, int i, int step, double a[3], double b[3])
{
    double pf[16], pp[16];
    body_pose(r, KB_BODY_FEMUR, step, pf);
    body_pose(r, KB_BODY_PATELLA, step, pp);
    const kb__landmarks *lm = &r->lm;
    switch (i) {
    case 0:
        kb__mat4_apply(pp, lm->pt_patella_P, a);
        memcpy(b, lm->tubercle_T, 3 * sizeof(double));
        break;
    case 1: {
        kb__mat4_apply(pp, lm->qt_patella_P, a);
        double o[3];
        kb__mat4_apply(pf, lm->quadriceps_origin_F, o);
        double d[3] = {o[0] - a[0], o[1] - a[1], o[2] - a[2]};
        double l = sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
        double k = l > 60 ? 60 / l : 1;
        for (int j = 0; j < 3; j++)
            b[j] = a[j] + k * d[j];
        break;
    }
    case 2:
        kb__mat4_apply(pf, lm->mcl_femur_F, a);
        memcpy(b, lm->mcl_tibia_T, 3 * sizeof(double));
        break;
    default:
        kb__mat4_apply(pf, lm->lcl_femur_F, a);
        memcpy(b, lm->lcl_tibia_T, 3 * sizeof(double));
        break;
    }
}

/* ------------------------------------------------------------ landmarks */
static void set3(double d[3], double x, double y, double z)
{
    d[0] = x;
    d[1] = y;
    d[2] = z;
}

/* Finds "key: [x, y, z]" in text; overrides out when found and not all zero. */
static void find_vec(const char *text, const char *key, double out[3])
{
    if (!text)
        return;
    size_t kl = strlen(key);
    for (const char *p = strstr(text, key); p; p = strstr(p + 1, key)) {
        if (p > text && (p[-1] != ' ' && p[-1] != '\n'))
            continue;
        const char *q = p + kl;
        if (*q != ':')
            continue;
        q++;
        while (*q == ' ')
            q++;
        if (*q != '[')
            continue;
        q++;
        double v[3];
        char *end;
        int ok = 1;
        for (int i = 0; i < 3 && ok; i++) {
            v[i] = strtod(q, &end);
            if (end == q)
                ok = 0;
            q = end;
            while (*q == ' ' || *q == ',')
                q++;
        }
        if (ok && (v[0] != 0 || v[1] != 0 || v[2] != 0))
            memcpy(out, v, sizeof v);
        return;
    }
}

void kb__landmarks_from_study(const char *study_text, kb__landmarks *lm)
{
    /* parametric defaults (docs/geometry.md, Landmarks) */
    set3(lm->mcl_femur_F, -37, 0, 35);
    set3(lm->lcl_femur_F, 37, 0, 35);
    set3(lm->mcl_tibia_T, -34, 0, -50);
    set3(lm->lcl_tibia_T, 40, -8, -40);
    set3(lm->tubercle_T, 0, 27, -37);
    set3(lm->quadriceps_origin_F, 16.13, 44.66, 200);
    set3(lm->pt_patella_P, 0, 6, -20);
    set3(lm->qt_patella_P, 0, 6, 20);
    find_vec(study_text, "mcl_femur_mm", lm->mcl_femur_F);
    find_vec(study_text, "lcl_femur_mm", lm->lcl_femur_F);
    find_vec(study_text, "mcl_tibia_mm", lm->mcl_tibia_T);
    find_vec(study_text, "lcl_tibia_mm", lm->lcl_tibia_T);
    find_vec(study_text, "tibial_tubercle_mm", lm->tubercle_T);
    find_vec(study_text, "quadriceps_origin_mm", lm->quadriceps_origin_F);
}

double kb__yield_stress_from_study(const char *text)
{
    static const char key[] = "pe_yield_stress_MPa";
    if (!text)
        return KB__DEFAULT_YIELD_MPA;
    for (const char *p = strstr(text, key); p; p = strstr(p + 1, key)) {
        /* the key must open its line (indentation only): not a comment, not a longer key */
        const char *b = p;
        while (b > text && (b[-1] == ' ' || b[-1] == '\t'))
            b--;
        if (b > text && b[-1] != '\n')
            continue;
        const char *q = p + sizeof key - 1;
        while (*q == ' ')
            q++;
        if (*q != ':')
            continue;
        char *end;
        double v = strtod(q + 1, &end);
        if (end != q + 1 && v > 0 && isfinite(v))
            return v;
    }
    return KB__DEFAULT_YIELD_MPA;
}

/* ------------------------------------------------------------ cameras */
typedef struct pointset {
    double *xyz;
    size_t n, cap;
} pointset;

static void ps_add(pointset *ps, const double p[3])
{
    if (ps->n == ps->cap) {
        size_t cap = ps->cap ? 2 * ps->cap : 256;
        double *x = kb_realloc(ps->xyz, cap * 3 * sizeof(double));
        if (!x)
            return; /* framing only: fewer points is harmless */
        ps->xyz = x;
        ps->cap = cap;
    }
    memcpy(ps->xyz + 3 * ps->n++, p, 3 * sizeof(double));
}

static void mesh_box(const kb_state_mesh *m, double lo[3], double hi[3])
{
    for (int d = 0; d < 3; d++) {
        lo[d] = m->n_vertices ? INFINITY : 0;
        hi[d] = m->n_vertices ? -INFINITY : 0;
    }
    for (size_t i = 0; i < m->n_vertices; i++)
        for (int d = 0; d < 3; d++) {
            lo[d] = fmin(lo[d], m->vertices[3 * i + d]);
            hi[d] = fmax(hi[d], m->vertices[3 * i + d]);
        }
}

/* The 8 corners of a body's box, moved into the camera frame at step. */
static void add_box(pointset *ps, const kb_renderer *r, const kb__camera *cam, int body, int step)
{
    double lo[3], hi[3], m[16];
    mesh_box(&r->info->mesh[body], lo, hi);
    kb__body_to_camera(r, cam, body, step, m);
    for (int c = 0; c < 8; c++) {
        double p[3] = {c & 1 ? hi[0] : lo[0], c & 2 ? hi[1] : lo[1], c & 4 ? hi[2] : lo[2]}, q[3];
        kb__mat4_apply(m, p, q);
        ps_add(ps, q);
    }
}

static void add_mesh(pointset *ps, const kb_state_mesh *m)
{
    for (size_t i = 0; i < m->n_vertices; i++)
        ps_add(ps, m->vertices + 3 * i);
}

/* An orthographic camera looking along forward with up, framing the points
 * into the panel (fill: fraction of the panel used). */
static void fit_ortho(kb__camera *cam, const double forward[3], const double up[3],
                      const pointset *ps, double fill)
{
    double eye[3] = {-forward[0] * 1000, -forward[1] * 1000, -forward[2] * 1000}, zero[3] = {0, 0, 0};
    look_at(eye, zero, up, cam->view);
    double lo[3] = {INFINITY, INFINITY, INFINITY}, hi[3] = {-INFINITY, -INFINITY, -INFINITY};
    for (size_t i = 0; i < ps->n; i++) {
        double q[3];
        kb__mat4_apply(cam->view, ps->xyz + 3 * i, q);
        for (int d = 0; d < 3; d++) {
            lo[d] = fmin(lo[d], q[d]);
            hi[d] = fmax(hi[d], q[d]);
        }
    }
    if (ps->n == 0) {
        for (int d = 0; d < 3; d++) {
            lo[d] = -1;
            hi[d] = 1;
        }
        lo[2] = -1001;
        hi[2] = -999;
    }
    double ex = fmax(hi[0] - lo[0], 1e-3), ey = fmax(hi[1] - lo[1], 1e-3);
    double s = fill * fmin(cam->w / ex, cam->h / ey); /* px per mm */
    double cx = 0.5 * (lo[0] + hi[0]), cy = 0.5 * (lo[1] + hi[1]);
    double hw = 0.5 * cam->w / s, hh = 0.5 * cam->h / s;
    double depth = hi[2] - lo[2];
    ortho(cx - hw, cx + hw, cy - hh, cy + hh, -hi[2] - 0.05 * depth - 1, -lo[2] + 0.05 * depth + 1,
          cam->proj);
    kb__mat4_mul(cam->proj, cam->view, cam->view_proj);
    cam->mm_per_px = 1 / s;
}

/* How a perspective camera frames a point set from a direction: the
 * centre it looks at, its distance and the depth range. */
typedef struct persp_fit {
    double centre[3], dist, near, far;
} persp_fit;

/* The orthonormal camera axes of a view along -to_eye with up: side s, up u,
 * forward f. */
static void camera_axes(const double to_eye[3], const double up[3], double s[3], double u[3],
                        double f[3])
{
    f[0] = -to_eye[0];
    f[1] = -to_eye[1];
    f[2] = -to_eye[2];
    normalize3(f);
    cross3(f, up, s);
    normalize3(s);
    cross3(s, f, u);
}

/* A perspective camera looking from direction to_eye at the points: the
 * distance and centre are chosen so that every point is inside the view
 * with a small margin (three rounds: distance, then re-centring). */
static void fit_perspective_points(const double to_eye[3], const double up[3], const pointset *ps,
                                   double fovy_deg, double aspect, persp_fit *out)
{
    double c[3] = {0, 0, 0};
    if (ps->n) {
        double lo[3] = {INFINITY, INFINITY, INFINITY}, hi[3] = {-INFINITY, -INFINITY, -INFINITY};
        for (size_t i = 0; i < ps->n; i++)
            for (int d = 0; d < 3; d++) {
                lo[d] = fmin(lo[d], ps->xyz[3 * i + d]);
                hi[d] = fmax(hi[d], ps->xyz[3 * i + d]);
            }
        for (int d = 0; d < 3; d++)
            c[d] = 0.5 * (lo[d] + hi[d]);
    }
    double fovy = fovy_deg * M_PI / 180, ty = tan(fovy / 2), tx = ty * aspect;
    double s[3], u[3], f[3];
    camera_axes(to_eye, up, s, u, f);
    double dist = 10, near = 1, far = 1000;
    for (int round = 0; round < 3; round++) {
        dist = 10;
        for (size_t i = 0; i < ps->n; i++) {
            const double *p = ps->xyz + 3 * i;
            double q[3] = {p[0] - c[0], p[1] - c[1], p[2] - c[2]};
            double xs = q[0] * s[0] + q[1] * s[1] + q[2] * s[2];
            double ys = q[0] * u[0] + q[1] * u[1] + q[2] * u[2];
            double zf = q[0] * f[0] + q[1] * f[1] + q[2] * f[2];
            dist = fmax(dist, fabs(xs) / (0.94 * tx) - zf);
            dist = fmax(dist, fabs(ys) / (0.94 * ty) - zf);
        }
        /* re-centre on the points' projected extent */
        double xmin = INFINITY, xmax = -INFINITY, ymin = INFINITY, ymax = -INFINITY, zmin = INFINITY,
               zmax = -INFINITY;
        for (size_t i = 0; i < ps->n; i++) {
            const double *p = ps->xyz + 3 * i;
            double q[3] = {p[0] - c[0], p[1] - c[1], p[2] - c[2]};
            double zf = q[0] * f[0] + q[1] * f[1] + q[2] * f[2], depth = dist + zf;
            double xs = (q[0] * s[0] + q[1] * s[1] + q[2] * s[2]) / depth;
            double ys = (q[0] * u[0] + q[1] * u[1] + q[2] * u[2]) / depth;
            xmin = fmin(xmin, xs);
            xmax = fmax(xmax, xs);
            ymin = fmin(ymin, ys);
            ymax = fmax(ymax, ys);
            zmin = fmin(zmin, depth);
            zmax = fmax(zmax, depth);
        }
        if (ps->n == 0)
            break;
        near = fmax(1.0, 0.8 * zmin);
        far = 1.2 * zmax + 1;
        double sx = 0.5 * (xmin + xmax) * dist, sy = 0.5 * (ymin + ymax) * dist;
        for (int d = 0; d < 3; d++)
            c[d] += sx * s[d] + sy * u[d];
    }
    memcpy(out->centre, c, sizeof c);
    out->dist = dist;
    out->near = near;
    out->far = far;
}

static void perspective_camera(kb__camera *cam, const double to_eye[3], const double up[3],
                               double fovy_deg, const persp_fit *fit)
{
    double s[3], u[3], f[3];
    camera_axes(to_eye, up, s, u, f);
    const double *c = fit->centre;
    double eye[3] = {c[0] - fit->dist * f[0], c[1] - fit->dist * f[1], c[2] - fit->dist * f[2]};
    look_at(eye, c, up, cam->view);
    perspective(fovy_deg * M_PI / 180, (double)cam->w / cam->h, fit->near, fit->far, cam->proj);
    kb__mat4_mul(cam->proj, cam->view, cam->view_proj);
    cam->mm_per_px = 0;
}

static void panel(kb__camera *cam, int frame, int x, int y, int w, int h, const char *title)
{
    memset(cam, 0, sizeof *cam);
    cam->frame = frame;
    cam->x = x;
    cam->y = y;
    cam->w = w > 16 ? w : 16;
    cam->h = h > 16 ? h : 16;
    snprintf(cam->title, sizeof cam->title, "%s", title);
}

/* The overview's direction at flexion f (deg): from antero-medial and a
 * little above, raised by a share of the flexion (the knee's front turns up
 * as it bends, and the camera follows it part of the way). */
static void overview_direction(double flexion_deg, double to_eye[3])
{
    double a = KB__OVERVIEW_FOLLOW * flexion_deg * M_PI / 180;
    const double base[3] = {-0.55, 1.0, 0.35};
    to_eye[0] = base[0];
    to_eye[1] = base[1] * cos(a) - base[2] * sin(a);
    to_eye[2] = base[1] * sin(a) + base[2] * cos(a);
}

/* Gaussian smoothing of n samples (stride values apart) with sigma in
 * samples, the weights renormalised at the ends. */
static void smooth(double *v, int n, int stride, double sigma, double *scratch)
{
    int h = (int)ceil(3 * sigma);
    for (int i = 0; i < n; i++) {
        double sum = 0, wsum = 0;
        for (int k = i - h; k <= i + h; k++) {
            if (k < 0 || k >= n)
                continue;
            double w = exp(-0.5 * (k - i) * (k - i) / (sigma * sigma));
            sum += w * v[(size_t)k * stride];
            wsum += w;
        }
        scratch[i] = sum / wsum;
    }
    for (int i = 0; i < n; i++)
        v[(size_t)i * stride] = scratch[i];
}

/* One camera per step: at each step the implant (the insert with the tray's
 * plate, the femoral component's vertices and the button where they are at
 * that step; not the tubes' far ends or the bone outline) is framed from the
 * step's direction; centre, distance, depth range and direction are then
 * smoothed over KB__OVERVIEW_SMOOTH of the cycle, the distance after a
 * running maximum over the same window so that smoothing does not pull the
 * camera in where the knee is largest. */
static int overview_cameras(kb_renderer *r, const kb__camera *panel_cam, pointset *ps, kb_error *err)
{
    int n = r->n_steps;
    /* par: 7 per step: the centre (3), distance, near and far planes, flexion (deg) */
    r->overview_cam = kb_calloc((size_t)n, sizeof *r->overview_cam);
    double *par = kb_calloc((size_t)n * 7 + (size_t)n, sizeof(double)), *scratch = par + (size_t)n * 7;
    if (!r->overview_cam || !par) {
        kb_free(par);
        return kb_error_set(err, KB_EFAIL, __FILE__, __LINE__, "renderer: out of memory");
    }
    double lo[3], hi[3];
    mesh_box(&r->info->mesh[KB_BODY_INSERT], lo, hi);
    lo[2] -= KB__TRAY_PLATE_MM;
    const kb_state_mesh *fm = &r->info->mesh[KB_BODY_FEMUR];
    size_t every = fm->n_vertices > 1500 ? fm->n_vertices / 1500 : 1;
    double aspect = (double)panel_cam->w / panel_cam->h;
    double sigma = fmax(1.0, KB__OVERVIEW_SMOOTH * n);
    for (int s = 0; s < n; s++) {
        ps->n = 0;
        for (int k = 0; k < 8; k++) {
            double p[3] = {k & 1 ? hi[0] : lo[0], k & 2 ? hi[1] : lo[1], k & 4 ? hi[2] : lo[2]};
            ps_add(ps, p);
        }
        double pose[16];
        body_pose(r, KB_BODY_FEMUR, s, pose);
        for (size_t i = 0; i < fm->n_vertices; i += every) {
            double q[3];
            kb__mat4_apply(pose, fm->vertices + 3 * i, q);
            ps_add(ps, q);
        }
        if (r->info->with_patella)
            add_box(ps, r, panel_cam, KB_BODY_PATELLA, s);
        double *p = par + (size_t)s * 7, to_eye[3];
        p[6] = r->steps[s].flexion_deg;
        overview_direction(p[6], to_eye);
        persp_fit fit;
        fit_perspective_points(to_eye, (double[3]){0, 0, 1}, ps, KB__OVERVIEW_FOVY_DEG, aspect, &fit);
        memcpy(p, fit.centre, 3 * sizeof(double));
        p[3] = fit.dist;
        p[4] = fit.near;
        p[5] = fit.far;
    }
    /* the running maximum of the distance and the far plane, the minimum of the near plane */
    int h = (int)ceil(2 * sigma);
    for (int q = 3; q < 6; q++) {
        for (int s = 0; s < n; s++) {
            double m = par[(size_t)s * 7 + q];
            for (int k = s - h > 0 ? s - h : 0; k <= s + h && k < n; k++)
                m = q == 4 ? fmin(m, par[(size_t)k * 7 + q]) : fmax(m, par[(size_t)k * 7 + q]);
            scratch[s] = m;
        }
        for (int s = 0; s < n; s++)
            par[(size_t)s * 7 + q] = scratch[s];
    }
    for (int q = 0; q < 7; q++)
        smooth(par + q, n, 7, sigma, scratch);
    for (int s = 0; s < n; s++) {
        const double *p = par + (size_t)s * 7;
        persp_fit fit = {{p[0], p[1], p[2]}, p[3], p[4], p[5]};
        double to_eye[3];
        overview_direction(p[6], to_eye);
        kb__camera *cam = &r->overview_cam[s];
        *cam = *panel_cam;
        perspective_camera(cam, to_eye, (double[3]){0, 0, 1}, KB__OVERVIEW_FOVY_DEG, &fit);
    }
    kb_free(par);
    return KB_OK;
}

const kb__camera *kb__camera_at(const kb_renderer *r, int view, int panel, int step)
{
    if (view == KB_VIEW_OVERVIEW && r->overview_cam && step >= 0 && step < r->n_steps)
        return &r->overview_cam[step];
    return &r->cam[view][panel];
}

int kb__scene_setup(kb_renderer *r, kb_error *err)
{
    for (int b = 0; b < KB_BODY_COUNT; b++)
        mesh_box(&r->info->mesh[b], r->box_lo[b], r->box_hi[b]);
    mesh_box(&r->info->tray, r->tray_lo, r->tray_hi);
    int W = r->width, H = r->height;
    int top = (int)lround(0.15 * H), bottom = (int)lround(0.075 * H);
    int side = (int)lround(0.16 * W), margin = (int)lround(0.015 * W);
    r->text_px = fmax(10.0, 21.0 * H / 720.0);
    r->bar_w = (int)lround(fmax(8, 0.022 * W));
    r->bar_x = W - side + (int)lround(0.03 * W);
    r->bar_y = top + (int)lround(0.06 * H);
    r->bar_h = H - bottom - r->bar_y - (int)lround(0.04 * H);
    int main_w = W - side - margin, main_h = H - top - bottom;
    pointset ps = {0};

    /* insert: from above, anterior up, lateral right */
    kb__camera *c = &r->cam[KB_VIEW_INSERT][0];
    panel(c, KB_BODY_INSERT, margin, top, main_w, main_h, "");
    r->n_panels[KB_VIEW_INSERT] = 1;
    add_mesh(&ps, &r->info->mesh[KB_BODY_INSERT]);
    double down[3] = {0, 0, -1}, north[3] = {0, 1, 0}, up_z[3] = {0, 0, 1};
    fit_ortho(c, down, north, &ps, 0.9);
    /* vonmises: the insert view's camera (the same pixels, another field) */
    r->cam[KB_VIEW_VONMISES][0] = *c;
    r->n_panels[KB_VIEW_VONMISES] = 1;

    /* patella: the articular dome seen from the femur (looking along +y of P) */
    ps.n = 0;
    c = &r->cam[KB_VIEW_PATELLA][0];
    panel(c, KB_BODY_PATELLA, margin, top, main_w, main_h, "");
    r->n_panels[KB_VIEW_PATELLA] = 1;
    add_mesh(&ps, &r->info->mesh[KB_BODY_PATELLA]);
    double ant[3] = {0, 1, 0};
    fit_ortho(c, ant, up_z, &ps, 0.85);

    /* tracking: femur frame, anterior (looking -y) and skyline (looking +z, anterior up) */
    ps.n = 0;
    int half = (W - 3 * margin) / 2;
    c = &r->cam[KB_VIEW_TRACKING][0];
    panel(c, KB_BODY_FEMUR, margin, top, half, main_h, "anterior");
    kb__camera *c2 = &r->cam[KB_VIEW_TRACKING][1];
    panel(c2, KB_BODY_FEMUR, 2 * margin + half, top, half, main_h, "skyline (along the femoral axis)");
    r->n_panels[KB_VIEW_TRACKING] = 2;
    add_mesh(&ps, &r->info->mesh[KB_BODY_FEMUR]);
    if (r->info->with_patella)
        for (int s = 0; s < r->n_steps; s++)
            add_box(&ps, r, c, KB_BODY_PATELLA, s);
    double post[3] = {0, -1, 0}, prox[3] = {0, 0, 1};
    fit_ortho(c, post, up_z, &ps, 0.9);
    fit_ortho(c2, prox, ant, &ps, 0.9);

    /* overview: perspective, in T */
    c = &r->cam[KB_VIEW_OVERVIEW][0];
    panel(c, KB_BODY_INSERT, margin, top, main_w, main_h, "");
    r->n_panels[KB_VIEW_OVERVIEW] = 1;
    int rc = overview_cameras(r, c, &ps, err);
    kb_free(ps.xyz);
    if (rc)
        return rc;
    *c = r->overview_cam[0];

    /* the patella's reference point for paths: the middle of its box */
    double plo[3], phi[3];
    mesh_box(&r->info->mesh[KB_BODY_PATELLA], plo, phi);
    for (int d = 0; d < 3; d++)
        r->patella_centre_P[d] = 0.5 * (plo[d] + phi[d]);
    r->patella_radius_mm = 0.5 * sqrt((phi[0] - plo[0]) * (phi[0] - plo[0]) +
                                      (phi[1] - plo[1]) * (phi[1] - plo[1]) +
                                      (phi[2] - plo[2]) * (phi[2] - plo[2]));
    return KB_OK;
}
