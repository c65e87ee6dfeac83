/* test_render.c - the off-screen renderer: pixels of known states (colormap
 * colour of a known pressure, the colour bar, the background, a patella
 * moved by a known amount), videos checked with ffprobe, the manifest,
 * incomplete and no-patella runs, the von Mises view of a deformable run
 * (its colormap colour, colour bar and yield mark, its video), and failures
 * (missing or corrupt state, bad GALLIUM_DRIVER, missing font, vonmises of
 * a rigid run) that leave nothing behind.
 *
 * The fixtures are written with kb_state_writer_*: a flat 40 x 40 mm insert
 * grid at z = 0 (normal +z), a box for the femur, a box for the patella
 * (its -y face carries pressure), identity femur pose, the patella moving
 * 4 mm laterally (+x) per step. A deformable fixture adds one hexahedron
 * under the insert as its volume mesh and a uniform von Mises field. */
#define _XOPEN_SOURCE 700
#include "kb_test.h"

#include <dirent.h>
#include <errno.h>
#include <math.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <sys/wait.h>
#include <unistd.h>

#include "kb_csv.h"
#include "kb_cv.h"
#include "kb_render.h"
#include "kb_render_internal.h"
#include "kb_state.h"
#include "kb_util.h"

static const char *kneebench_exe = NULL;
static char root[512];

/* ------------------------------------------------------------ fixtures */
enum { GRID = 16, N_INSERT_TRI = 2 * GRID * GRID };
enum { PRESSURE_UNIFORM = 0, PRESSURE_MEDIAL = 1 };

typedef struct fixture_opts {
    int steps;          /* rows written */
    int planned;        /* n_steps planned (rows - 1 when complete) */
    int finish;         /* 1: writer finished (complete) */
    int with_patella;
    int pressure;       /* PRESSURE_UNIFORM or PRESSURE_MEDIAL */
    double p_MPa;       /* insert pressure */
    double vm_MPa;      /* > 0: a deformable run, von Mises vm_MPa on every face (VM_PEAK_STEP: 4/3 of it) */
    const char *study_text; /* NULL: "name: render fixture" */
    double flex_deg_per_step; /* > 0: the femur flexes about x through (0, 0, 25) T, flexion = this x step */
    int with_tray;      /* 1: a tray mesh (the box tray_v, wider than the insert) in the state */
} fixture_opts;

/* The deformable fixture's step of peak von Mises and its equivalent plastic strain. */
enum { VM_PEAK_STEP = 4 };
static double fixture_eqps(int step) { return 0.001 * step; }

/* One hexahedron under the 40 x 40 mm insert, 8 mm thick (VTK order). */
static const double volume_nodes[24] = {-20, -20, -8, 20, -20, -8, 20, 20, -8, -20, 20, -8,
                                        -20, -20, 0,  20, -20, 0,  20, 20, 0,  -20, 20, 0};
static const int32_t volume_hexahedra[8] = {0, 1, 2, 3, 4, 5, 6, 7};

static double insert_v[(GRID + 1) * (GRID + 1) * 3];
static int32_t insert_tri[N_INSERT_TRI * 3];
static int32_t insert_faces[N_INSERT_TRI];

/* A flat 40 x 40 mm plate at z = 0 (x, y in [-20, 20]) of n x n squares, two
 * triangles each, counter-clockwise from above: (n + 1)^2 vertices, 2 n^2
 * triangles. */
static void build_plate(int n, double *v, int32_t *tri)
{
    for (int j = 0; j <= n; j++)
        for (int i = 0; i <= n; i++) {
            double *q = v + 3 * (j * (n + 1) + i);
            q[0] = -20 + 40.0 * i / n;
            q[1] = -20 + 40.0 * j / n;
            q[2] = 0;
        }
    int t = 0;
    for (int j = 0; j < n; j++)
        for (int i = 0; i < n; i++) {
            int a = j * (n + 1) + i, b = a + 1, c = a + n + 1, d = c + 1;
            int32_t *f = tri + 6 * t++;
            f[0] = a, f[1] = b, f[2] = d;
            f[3] = a, f[4] = d, f[5] = c;
        }
}

static void build_insert(void)
{
    build_plate(GRID, insert_v, insert_tri);
    /* pressure faces in reverse triangle order: the field order is not the mesh order */
    for (int k = 0; k < N_INSERT_TRI; k++)
        insert_faces[k] = N_INSERT_TRI - 1 - k;
}

/* A box [lo, hi] as 12 outward triangles; vertex k has bit 0 = x, 1 = y, 2 = z. */
static const int32_t box_tri[36] = {0, 2, 3, 0, 3, 1, 4, 5, 7, 4, 7, 6, 0, 1, 5, 0, 5, 4,
                                    2, 6, 7, 2, 7, 3, 0, 4, 6, 0, 6, 2, 1, 3, 7, 1, 7, 5};
static void box(double lo[3], double hi[3], double v[24])
{
    for (int k = 0; k < 8; k++) {
        v[3 * k] = k & 1 ? hi[0] : lo[0];
        v[3 * k + 1] = k & 2 ? hi[1] : lo[1];
        v[3 * k + 2] = k & 4 ? hi[2] : lo[2];
    }
}
static double femur_v[24], patella_v[24], tray_v[24];
static const int32_t patella_faces[2] = {4, 5}; /* the y = lo (-y facing) pair: 0,1,5 / 0,5,4 */

static double patella_x(int step) { return 4.0 * step; }

static int write_fixture(const char *dir, const fixture_opts *o)
{
    kb_error err = {0};
    build_insert();
    box((double[3]){-25, -15, 2}, (double[3]){25, 15, 40}, femur_v);
    box((double[3]){-8, -8, -8}, (double[3]){8, 0, 8}, patella_v);
    kb_remove_tree(dir, &err);
    if (kb_mkdir_p(dir, &err))
        return 1;
    kb_run_info in = {0};
    in.program_version = "0.1.0-test";
    in.git_revision = "test";
    in.study_name = "render fixture";
    in.study_text = o->study_text ? o->study_text : "name: render fixture\n";
    in.cycle_name = "fixture";
    in.load_source = "built-in synthetic";
    in.synthetic = 1;
    in.with_patella = o->with_patella;
    in.body_weight_N = 700;
    in.n_steps = o->planned;
    in.mesh[KB_BODY_FEMUR] = (kb_state_mesh){8, 12, femur_v, box_tri};
    in.mesh[KB_BODY_INSERT] = (kb_state_mesh){(GRID + 1) * (GRID + 1), N_INSERT_TRI, insert_v, insert_tri};
    in.n_insert_faces = N_INSERT_TRI;
    in.insert_faces = insert_faces;
    if (o->with_patella) {
        in.mesh[KB_BODY_PATELLA] = (kb_state_mesh){8, 12, patella_v, box_tri};
        in.n_patella_faces = 2;
        in.patella_faces = patella_faces;
    }
    if (o->vm_MPa > 0)
        in.insert_volume = (kb_state_volume){8, 1, volume_nodes, volume_hexahedra};
    box((double[3]){-36, -20, -6}, (double[3]){36, 20, -1}, tray_v);
    if (o->with_tray)
        in.tray = (kb_state_mesh){8, 12, tray_v, box_tri};
    kb_state_writer *w = NULL;
    if (kb_state_writer_create(dir, &in, &w, &err)) {
        print_error("%s\n", err.message);
        return 1;
    }
    static float ip[N_INSERT_TRI], pp[2], vm[N_INSERT_TRI], eq[N_INSERT_TRI];
    for (int s = 0; s < o->steps; s++) {
        kb_step_state st;
        memset(&st, 0, sizeof st);
        st.step = s;
        st.reason = KB_STEP_CONVERGED;
        st.time_s = 0.1 * s;
        st.cycle_pct = 100.0 * s / (o->planned > 0 ? o->planned : 1);
        st.flexion_deg = s == 5 ? 60 : 10.0 * s;
        for (int k = 0; k < 9; k += 4) {
            st.femur_R[k] = 1;
            st.patella_R[k] = 1;
        }
        st.patella_t[0] = patella_x(s);
        st.patella_t[1] = 30;
        st.patella_t[2] = 20;
        if (o->flex_deg_per_step > 0) {
            /* x_T = R (x_F - C) + C, R about +x: the femur's +z turns posterior */
            double a = o->flex_deg_per_step * s * M_PI / 180, c = cos(a), sn = sin(a);
            st.flexion_deg = o->flex_deg_per_step * s;
            st.femur_R[4] = st.femur_R[8] = c;
            st.femur_R[5] = -sn;
            st.femur_R[7] = sn;
            st.femur_t[1] = 25 * sn;
            st.femur_t[2] = 25 - 25 * c;
            st.patella_t[0] = 0;
            st.patella_t[1] = 30 * c - (20 - 25) * sn - 0;
            st.patella_t[2] = 30 * sn + (20 - 25) * c + 25;
        }
        st.F_tf[2] = s == 2 ? -3000 : -1000 - 100 * s;
        st.F_pf[1] = s == 3 ? 2500 : 500;
        st.F_patellar_tendon = 400 + 10 * s;
        st.F_quadriceps = 600;
        st.F_mcl = 100;
        st.F_lcl = 50;
        for (int c = 0; c < 3; c++)
            st.area_mm2[c] = 50;
        st.cop_mm[0][0] = -10;
        st.cop_mm[1][0] = 10;
        st.p_max_MPa[0] = st.p_max_MPa[1] = o->p_MPa;
        for (int k = 0; k < N_INSERT_TRI; k++) {
            /* field k is triangle N-1-k; triangle t's cell column decides medial (x < 0) */
            int t = N_INSERT_TRI - 1 - k, cell = t / 2, col = cell % GRID;
            ip[k] = o->pressure == PRESSURE_UNIFORM || col < GRID / 2 ? (float)o->p_MPa : 0.0f;
        }
        pp[0] = pp[1] = 5.0f;
        st.insert_pressure_MPa = ip;
        st.patella_pressure_MPa = o->with_patella ? pp : NULL;
        if (o->vm_MPa > 0) {
            for (int k = 0; k < N_INSERT_TRI; k++) {
                vm[k] = (float)(s == VM_PEAK_STEP ? 4.0 / 3.0 * o->vm_MPa : o->vm_MPa);
                eq[k] = (float)fixture_eqps(s);
            }
            st.insert_von_mises_MPa = vm;
            st.insert_eqps = eq;
        }
        if (kb_state_writer_append(w, &st, &err)) {
            print_error("%s\n", err.message);
            return 1;
        }
    }
    int rc = 0;
    if (o->finish && kb_state_writer_finish(w, 1, 1.0, &err)) {
        print_error("%s\n", err.message);
        rc = 1;
    }
    kb_state_writer_destroy(&w);
    return rc;
}

static void fixture_path(char *buf, size_t n, const char *name)
{
    snprintf(buf, n, "%s/%s", root, name);
}

/* Entries of dir whose names start with prefix. */
static int count_entries(const char *dir, const char *prefix)
{
    DIR *d = opendir(dir);
    if (!d)
        return -1;
    int n = 0;
    struct dirent *e;
    while ((e = readdir(d)))
        if (!strncmp(e->d_name, prefix, strlen(prefix)))
            n++;
    closedir(d);
    return n;
}

static int near_rgb(kb_rgb a, kb_rgb b, int tol)
{
    return abs(a.r - b.r) <= tol && abs(a.g - b.g) <= tol && abs(a.b - b.b) <= tol;
}

#define ASSERT_RGB(got, want, tol)                                                              \
    do {                                                                                        \
        kb_rgb g_ = (got), w_ = (want);                                                         \
        if (!near_rgb(g_, w_, (tol))) {                                                         \
            print_error("%s = (%d, %d, %d), expected %s = (%d, %d, %d) +- %d\n", #got, g_.r, g_.g, \
                        g_.b, #want, w_.r, w_.g, w_.b, (tol));                                  \
            fail();                                                                             \
        }                                                                                       \
    } while (0)

static int setup(void **state)
{
    (void)state;
    kb_error err = {0};
    snprintf(root, sizeof root, "%s/test_render.%ld", KB_BINARY_DIR, (long)getpid());
    kb_remove_tree(root, &err);
    if (kb_mkdir_p(root, &err))
        return 1;
    unsetenv("GALLIUM_DRIVER");
    char dir[600];
    fixture_path(dir, sizeof dir, "uniform");
    fixture_opts u = {6, 5, 1, 1, PRESSURE_UNIFORM, 10, 0, NULL, 0, 0};
    if (write_fixture(dir, &u))
        return 1;
    fixture_path(dir, sizeof dir, "medial");
    fixture_opts m = {6, 5, 1, 1, PRESSURE_MEDIAL, 10, 0, NULL, 0, 0};
    if (write_fixture(dir, &m))
        return 1;
    /* deformable: von Mises 12 MPa (16 at step 4: the scale), yield 14 MPa in the study */
    fixture_path(dir, sizeof dir, "deformable");
    fixture_opts f = {6, 5, 1, 1, PRESSURE_UNIFORM, 10, 12,
                      "name: render fixture\nmaterials:\n  pe_youngs_modulus_MPa: 600\n"
                      "  pe_yield_stress_MPa: 14          # MPa\n", 0, 0};
    if (write_fixture(dir, &f))
        return 1;
    return 0;
}

static int teardown(void **state)
{
    (void)state;
    kb_error err = {0};
    if (!getenv("KB_KEEP_TEST_OUTPUT"))
        kb_remove_tree(root, &err);
    return 0;
}

/* ------------------------------------------------------------ pixels */

static void test_uniform_pressure_colour(void **state)
{
    (void)state;
    kb_error err = {0};
    char dir[600];
    fixture_path(dir, sizeof dir, "uniform");
    long live = kb_alloc_live();
    kb_render_desc d = {.width = 640, .height = 360, .pressure_scale_MPa = 20};
    kb_renderer *r = NULL;
    KB_ASSERT_OK(kb_renderer_create(dir, &d, &r, &err), &err);
    assert_int_equal(kb_renderer_steps(r), 6);
    KB_ASSERT_NEAR(kb_renderer_pressure_scale(r), 20, 0);
    kb_cv_image *img = NULL;
    KB_ASSERT_OK(kb_cv_image_create(640, 360, (kb_rgb){0, 0, 0}, &img, &err), &err);
    KB_ASSERT_OK(kb_renderer_draw(r, KB_VIEW_INSERT, 1, img, &err), &err);
    double px, py;
    KB_ASSERT_OK(kb_renderer_project(r, KB_VIEW_INSERT, 0, KB_BODY_INSERT, 1, (double[3]){0, 0, 0}, &px, &py, &err), &err);
    /* the insert centre is mid-panel: 10 MPa of 20 is the colormap's middle */
    kb_rgb want = kb_render_colormap(0.5), got = kb_cv_image_pixel(img, (int)px, (int)py);
    ASSERT_RGB(got, want, 1);
    assert_true(near_rgb(want, (kb_rgb){33, 145, 140}, 3)); /* viridis(0.5) */
    /* 5 mm off the centre too (a whole neighbourhood, not one lucky pixel) */
    for (int dy = -20; dy <= 20; dy += 10)
        for (int dx = -20; dx <= 20; dx += 10)
            ASSERT_RGB(kb_cv_image_pixel(img, (int)px + dx, (int)py + dy), want, 1);
    /* the corner of the panel is background */
    const kb__camera *cam = &r->cam[KB_VIEW_INSERT][0];
    ASSERT_RGB(kb_cv_image_pixel(img, cam->x + 3, cam->y + cam->h - 3), kb__background, 0);
    ASSERT_RGB(kb_cv_image_pixel(img, cam->x + 3, cam->y + 3), kb__background, 0);
    /* outside the insert, between it and the panel edge: background */
    double ex, ey;
    KB_ASSERT_OK(kb_renderer_project(r, KB_VIEW_INSERT, 0, KB_BODY_INSERT, 1, (double[3]){-24, 10, 0}, &ex, &ey, &err), &err);
    ASSERT_RGB(kb_cv_image_pixel(img, (int)ex, (int)ey), kb__background, 0);
    /* the colour bar: viridis from 0 at the bottom to 1 at the top */
    int bx = r->bar_x + r->bar_w / 2;
    ASSERT_RGB(kb_cv_image_pixel(img, bx, r->bar_y + 2), kb_render_colormap(1), 6);
    ASSERT_RGB(kb_cv_image_pixel(img, bx, r->bar_y + r->bar_h - 3), kb_render_colormap(0), 6);
    /* (3 px off the middle: an iso-line mark crosses the bar at 10 of 20 MPa) */
    ASSERT_RGB(kb_cv_image_pixel(img, bx, r->bar_y + r->bar_h / 2 + 3), kb_render_colormap(0.5), 6);
    /* a run without a scale uses its peak (10 MPa here): the centre is viridis(1) */
    kb_renderer_destroy(&r);
    assert_null(r);
    d.pressure_scale_MPa = 0;
    KB_ASSERT_OK(kb_renderer_create(dir, &d, &r, &err), &err);
    KB_ASSERT_NEAR(kb_renderer_pressure_scale(r), 10, 1e-6);
    KB_ASSERT_OK(kb_renderer_draw(r, KB_VIEW_INSERT, 1, img, &err), &err);
    ASSERT_RGB(kb_cv_image_pixel(img, (int)px, (int)py), kb_render_colormap(1), 1);
    kb_renderer_destroy(&r);
    kb_cv_image_destroy(&img);
    assert_int_equal(kb_alloc_live(), live);
}

/* Only the medial half of the insert carries pressure: the face order of
 * the field (reversed on purpose) must land on the right triangles. */
static void test_pressure_on_the_right_faces(void **state)
{
    (void)state;
    kb_error err = {0};
    char dir[600];
    fixture_path(dir, sizeof dir, "medial");
    kb_render_desc d = {.width = 640, .height = 360, .pressure_scale_MPa = 10};
    kb_renderer *r = NULL;
    KB_ASSERT_OK(kb_renderer_create(dir, &d, &r, &err), &err);
    kb_cv_image *img = NULL;
    KB_ASSERT_OK(kb_cv_image_create(640, 360, (kb_rgb){0, 0, 0}, &img, &err), &err);
    KB_ASSERT_OK(kb_renderer_draw(r, KB_VIEW_INSERT, 0, img, &err), &err);
    double mx, my, lx, ly;
    KB_ASSERT_OK(kb_renderer_project(r, KB_VIEW_INSERT, 0, KB_BODY_INSERT, 0, (double[3]){-12, 12, 0}, &mx, &my, &err), &err);
    KB_ASSERT_OK(kb_renderer_project(r, KB_VIEW_INSERT, 0, KB_BODY_INSERT, 0, (double[3]){12, 12, 0}, &lx, &ly, &err), &err);
    /* medial (left of the image: lateral is right) */
    assert_true(mx < lx);
    ASSERT_RGB(kb_cv_image_pixel(img, (int)mx, (int)my), kb_render_colormap(1), 1);
    /* lateral: the lit polyethylene of the base image, not a colormap colour */
    kb_rgb lat = kb_cv_image_pixel(img, (int)lx, (int)ly);
    ASSERT_RGB(lat, kb_cv_image_pixel(r->stat[KB_VIEW_INSERT].base, (int)lx, (int)ly), 0);
    assert_true(lat.r > 150 && abs(lat.r - lat.g) < 20 && abs(lat.g - lat.b) < 30);
    kb_renderer_destroy(&r);
    kb_cv_image_destroy(&img);
}

/* Coverage-weighted centroid of a tracking sprite (premultiplied RGBA). */
static void sprite_centroid(const kb__frame_data *fd, int k, double *cx, double *cy)
{
    size_t off = 0;
    for (int i = 0; i < k; i++)
        off += (size_t)fd->rect[i][2] * fd->rect[i][3] * 4;
    const int *rc = fd->rect[k];
    double sw = 0, sx = 0, sy = 0;
    for (int y = 0; y < rc[3]; y++)
        for (int x = 0; x < rc[2]; x++) {
            double a = fd->rgba[off + 4 * ((size_t)y * rc[2] + x) + 3] / 255.0;
            sw += a;
            sx += a * (rc[0] + x + 0.5);
            sy += a * (rc[1] + (rc[3] - 1 - y) + 0.5); /* rows are bottom-up */
        }
    *cx = sw > 0 ? sx / sw : -1;
    *cy = sw > 0 ? sy / sw : -1;
}

static void test_patella_moves(void **state)
{
    (void)state;
    kb_error err = {0};
    char dir[600];
    fixture_path(dir, sizeof dir, "uniform");
    kb_render_desc d = {.width = 640, .height = 360};
    kb_renderer *r = NULL;
    KB_ASSERT_OK(kb_renderer_create(dir, &d, &r, &err), &err);
    const kb__camera *ant = &r->cam[KB_VIEW_TRACKING][0], *sky = &r->cam[KB_VIEW_TRACKING][1];
    assert_true(ant->mm_per_px > 0);
    kb__frame_data fd = {0};
    fd.rgba = kb_malloc((size_t)640 * 360 * 4);
    double c0[2][2], c5[2][2];
    KB_ASSERT_OK(kb__gl_frame(r, KB_VIEW_TRACKING, 0, &fd, &err), &err);
    assert_int_equal(fd.n_rects, 2);
    sprite_centroid(&fd, 0, &c0[0][0], &c0[0][1]);
    sprite_centroid(&fd, 1, &c0[1][0], &c0[1][1]);
    KB_ASSERT_OK(kb__gl_frame(r, KB_VIEW_TRACKING, 5, &fd, &err), &err);
    assert_int_equal(fd.n_rects, 2);
    sprite_centroid(&fd, 0, &c5[0][0], &c5[0][1]);
    sprite_centroid(&fd, 1, &c5[1][0], &c5[1][1]);
    /* 20 mm lateral: in both panels lateral is the viewer's left, the height stays */
    double shift_px = (patella_x(5) - patella_x(0)) / ant->mm_per_px;
    KB_ASSERT_NEAR(c5[0][0] - c0[0][0], -shift_px, 1.0);
    KB_ASSERT_NEAR(c5[0][1] - c0[0][1], 0, 0.5);
    KB_ASSERT_NEAR(c5[1][0] - c0[1][0], -(patella_x(5) - patella_x(0)) / sky->mm_per_px, 1.0);
    KB_ASSERT_NEAR(c5[1][1] - c0[1][1], 0, 0.5);
    /* the image agrees with the projection of the patella's box centre */
    double p0x, p0y, p5x, p5y, centre[3] = {0, -4, 0};
    KB_ASSERT_OK(kb_renderer_project(r, KB_VIEW_TRACKING, 0, KB_BODY_PATELLA, 0, centre, &p0x, &p0y, &err), &err);
    KB_ASSERT_OK(kb_renderer_project(r, KB_VIEW_TRACKING, 0, KB_BODY_PATELLA, 5, centre, &p5x, &p5y, &err), &err);
    KB_ASSERT_NEAR(c0[0][0], p0x, 1.0);
    KB_ASSERT_NEAR(c5[0][0], p5x, 1.0);
    KB_ASSERT_NEAR(c5[0][1], p5y, 1.0);
    /* in the composed frame the patella is at its new place and gone from the old one
       (looked at off the path line, which joins the two centres) */
    kb_cv_image *img = NULL;
    KB_ASSERT_OK(kb_cv_image_create(640, 360, (kb_rgb){0, 0, 0}, &img, &err), &err);
    KB_ASSERT_OK(kb_renderer_draw(r, KB_VIEW_TRACKING, 5, img, &err), &err);
    kb_cv_image *base = r->stat[KB_VIEW_TRACKING].base;
    int off = (int)(4 / ant->mm_per_px);
    kb_rgb at_new = kb_cv_image_pixel(img, (int)p5x, (int)p5y - off);
    kb_rgb at_old = kb_cv_image_pixel(img, (int)p0x, (int)p0y - off);
    assert_false(near_rgb(at_new, kb_cv_image_pixel(base, (int)p5x, (int)p5y - off), 10));
    ASSERT_RGB(at_old, kb_cv_image_pixel(base, (int)p0x, (int)p0y - off), 0);
    kb_free(fd.rgba);
    kb_cv_image_destroy(&img);
    kb_renderer_destroy(&r);
}

static void test_every_view_draws(void **state)
{
    (void)state;
    kb_error err = {0};
    char dir[600];
    fixture_path(dir, sizeof dir, "uniform");
    kb_render_desc d = {.width = 320, .height = 240};
    kb_renderer *r = NULL;
    KB_ASSERT_OK(kb_renderer_create(dir, &d, &r, &err), &err);
    /* a rigid run: every view but vonmises */
    assert_int_equal(kb_renderer_views(r), KB_VIEW_ALL & ~KB_VIEW_BIT(KB_VIEW_VONMISES));
    kb_cv_image *img = NULL;
    KB_ASSERT_OK(kb_cv_image_create(320, 240, (kb_rgb){0, 0, 0}, &img, &err), &err);
    for (int v = 0; v < KB_VIEW_COUNT; v++) {
        if (v == KB_VIEW_VONMISES) {
            KB_ASSERT_STATUS(kb_renderer_draw(r, v, 3, img, &err), KB_EINPUT, &err);
            KB_ASSERT_CONTAINS(err.message, "vonmises");
            kb_error_clear(&err);
            continue;
        }
        KB_ASSERT_OK(kb_renderer_draw(r, v, 3, img, &err), &err);
        /* something other than background in the middle of the first panel */
        const kb__camera *c = &r->cam[v][0];
        int other = 0;
        for (int y = c->y; y < c->y + c->h; y += 4)
            for (int x = c->x; x < c->x + c->w; x += 4)
                other += !near_rgb(kb_cv_image_pixel(img, x, y), kb__background, 8);
        assert_true(other > 20);
    }
    /* wrong sizes, steps, views */
    kb_cv_image *small = NULL;
    KB_ASSERT_OK(kb_cv_image_create(100, 100, (kb_rgb){0, 0, 0}, &small, &err), &err);
    KB_ASSERT_STATUS(kb_renderer_draw(r, KB_VIEW_INSERT, 0, small, &err), KB_EINPUT, &err);
    KB_ASSERT_CONTAINS(err.message, "100x100");
    kb_error_clear(&err);
    KB_ASSERT_STATUS(kb_renderer_draw(r, KB_VIEW_INSERT, 6, img, &err), KB_EINPUT, &err);
    KB_ASSERT_CONTAINS(err.message, "0..5");
    kb_error_clear(&err);
    KB_ASSERT_STATUS(kb_renderer_draw(r, 7, 0, img, &err), KB_EINPUT, &err);
    kb_cv_image_destroy(&small);
    kb_cv_image_destroy(&img);
    kb_renderer_destroy(&r);
}

/* The overview camera follows the knee: a femur (a 50 x 30 x 38 mm box)
 * flexing 0..120 deg (1 deg per step) about x through (0, 0, 25) with the
 * patella riding on it. At 0 and 120 deg every corner of the femur and the
 * patella and every insert vertex projects inside the panel, and the
 * implant's projected box fills at least 80 % of the panel's width or
 * height (measured 0.88 and 0.92 of the height; step 0's camera kept for
 * every step loses the flexed femur: 1.24 of the height at 120 deg); the
 * frame drawn by GL has the femur's colour at its projected centre (the GL
 * camera is the projected one); the fixed insert's projected centre moves
 * smoothly (second difference < 0.4 px at 640 x 360; 0.29 measured, 0.74
 * without the smoothing). With a tray mesh in the state, the reader gives
 * it back and a pixel on it outside the parametric tray's footprint has
 * the tray's grey-blue instead of the background. */
/* The lit titanium tray (150, 156, 168 shaded): a light grey with a little
 * more blue than red, not the background, a tube's colormap or the bone. */
static int tray_grey(kb_rgb c)
{
    return c.r > 80 && c.b > c.r && c.b - c.r < 40 && abs((int)c.g - (int)c.r) < 15;
}

static void implant_extent(kb_renderer *r, int step, const kb__camera *panel, double *fill_w,
                           double *fill_h, int *inside)
{
    kb_error err = {0};
    double x0 = 1e9, x1 = -1e9, y0 = 1e9, y1 = -1e9;
    *inside = 1;
    const double *boxes[3] = {femur_v, patella_v, insert_v};
    int bodies[3] = {KB_BODY_FEMUR, KB_BODY_PATELLA, KB_BODY_INSERT};
    for (int b = 0; b < 3; b++) {
        int n = b == 2 ? (GRID + 1) * (GRID + 1) : 8;
        for (int i = 0; i < n; i++) {
            double px, py;
            KB_ASSERT_OK(kb_renderer_project(r, KB_VIEW_OVERVIEW, 0, bodies[b], step, boxes[b] + 3 * i,
                                             &px, &py, &err), &err);
            *inside &= px >= panel->x && px <= panel->x + panel->w && py >= panel->y &&
                       py <= panel->y + panel->h;
            x0 = fmin(x0, px);
            x1 = fmax(x1, px);
            y0 = fmin(y0, py);
            y1 = fmax(y1, py);
        }
    }
    *fill_w = (x1 - x0) / panel->w;
    *fill_h = (y1 - y0) / panel->h;
}

static void test_overview_follows_flexion(void **state)
{
    (void)state;
    kb_error err = {0};
    char dir[600];
    fixture_path(dir, sizeof dir, "flexion");
    fixture_opts o = {121, 120, 1, 1, PRESSURE_UNIFORM, 10, 0, NULL, 1.0, 0};
    assert_int_equal(write_fixture(dir, &o), 0);
    kb_render_desc d = {.width = 640, .height = 360, .views = KB_VIEW_BIT(KB_VIEW_OVERVIEW)};
    kb_renderer *r = NULL;
    KB_ASSERT_OK(kb_renderer_create(dir, &d, &r, &err), &err);
    const kb__camera panel = r->cam[KB_VIEW_OVERVIEW][0];
    kb_cv_image *img = NULL;
    KB_ASSERT_OK(kb_cv_image_create(640, 360, (kb_rgb){0, 0, 0}, &img, &err), &err);
    int steps[2] = {0, 120};
    for (int k = 0; k < 2; k++) {
        double fw, fh;
        int inside;
        implant_extent(r, steps[k], &panel, &fw, &fh, &inside);
        print_message("step %d (flexion %g deg): implant inside %d, fills %.3f of the width, %.3f "
                      "of the height\n", steps[k], 1.0 * steps[k], inside, fw, fh);
        assert_int_equal(inside, 1);
        assert_true(fmax(fw, fh) >= 0.80);
        KB_ASSERT_OK(kb_renderer_draw(r, KB_VIEW_OVERVIEW, steps[k], img, &err), &err);
        double centre[3] = {0, 0, 21}, px, py; /* the femur box's middle (F) */
        KB_ASSERT_OK(kb_renderer_project(r, KB_VIEW_OVERVIEW, 0, KB_BODY_FEMUR, steps[k], centre, &px,
                                         &py, &err), &err);
        kb_rgb c = kb_cv_image_pixel(img, (int)lround(px), (int)lround(py));
        print_message("  femur centre at (%.1f, %.1f): %d %d %d\n", px, py, c.r, c.g, c.b);
        assert_false(near_rgb(c, kb__background, 40));
        assert_true(c.b >= c.r); /* CoCr grey-blue, not the bone's warm tone */
    }
    double prev[2][2] = {{0}}, worst = 0, move = 0;
    for (int s = 0; s < 121; s++) {
        double mid[3] = {0, 0, 0}, p[2];
        KB_ASSERT_OK(kb_renderer_project(r, KB_VIEW_OVERVIEW, 0, KB_BODY_INSERT, s, mid, &p[0], &p[1],
                                         &err), &err);
        if (s >= 1)
            move = fmax(move, hypot(p[0] - prev[1][0], p[1] - prev[1][1]));
        if (s >= 2)
            worst = fmax(worst, hypot(p[0] - 2 * prev[1][0] + prev[0][0], p[1] - 2 * prev[1][1] + prev[0][1]));
        memcpy(prev[0], prev[1], sizeof prev[0]);
        memcpy(prev[1], p, sizeof p);
    }
    print_message("the insert's projected centre: largest step %.3f px, largest second difference %.3f px\n",
                  move, worst);
    assert_true(worst < 0.4);
    kb_renderer_destroy(&r);

    /* the tray mesh: the state has it, the overview draws it */
    fixture_path(dir, sizeof dir, "flexion_tray");
    o.with_tray = 1;
    assert_int_equal(write_fixture(dir, &o), 0);
    kb_state_reader *rd = NULL;
    KB_ASSERT_OK(kb_state_reader_open(dir, &rd, &err), &err);
    const kb_run_info *info = kb_state_reader_info(rd);
    assert_int_equal(info->tray.n_vertices, 8);
    assert_int_equal(info->tray.n_triangles, 12);
    assert_memory_equal(info->tray.vertices, tray_v, sizeof tray_v);
    kb_state_reader_destroy(&rd);
    kb_rgb seen[2];
    for (int t = 0; t < 2; t++) {
        fixture_path(dir, sizeof dir, t ? "flexion_tray" : "flexion");
        KB_ASSERT_OK(kb_renderer_create(dir, &d, &r, &err), &err);
        KB_ASSERT_OK(kb_renderer_draw(r, KB_VIEW_OVERVIEW, 0, img, &err), &err);
        double p[3] = {-30, 12, -2}, px, py; /* on the tray's top, medial of the insert */
        KB_ASSERT_OK(kb_renderer_project(r, KB_VIEW_OVERVIEW, 0, KB_BODY_INSERT, 0, p, &px, &py, &err),
                     &err);
        seen[t] = kb_cv_image_pixel(img, (int)lround(px), (int)lround(py));
        print_message("%s: pixel at (%.1f, %.1f): %d %d %d\n", t ? "tray mesh" : "parametric tray", px,
                      py, seen[t].r, seen[t].g, seen[t].b);
        kb_renderer_destroy(&r);
    }
    assert_true(near_rgb(seen[0], kb__background, 6));
    assert_true(tray_grey(seen[1]));
    kb_cv_image_destroy(&img);
}

/* Decimation keeps the two sides of a thin shell apart: a 40 x 40 mm slab
 * 2 mm thick (its top grid facing +z at z = 2, its bottom facing -z at
 * z = 0, 1,600 triangles) decimated to about 200 triangles (cells of
 * several mm, wider than the slab) still has every +z-facing triangle on
 * the top and every -z-facing one on the bottom (plain vertex clustering
 * merges both sides at z = 1). */
static void test_decimation_keeps_shell_sides(void **state)
{
    (void)state;
    enum { N = 20, NV = (N + 1) * (N + 1) };
    static double v[2 * NV * 3];
    static int32_t t[2 * 2 * N * N * 3];
    size_t k = 0;
    for (int side = 0; side < 2; side++)
        for (int j = 0; j <= N; j++)
            for (int i = 0; i <= N; i++) {
                double *p = v + 3 * (side * NV + j * (N + 1) + i);
                p[0] = 2.0 * i - 20;
                p[1] = 2.0 * j - 20;
                p[2] = side ? 0 : 2;
            }
    for (int side = 0; side < 2; side++)
        for (int j = 0; j < N; j++)
            for (int i = 0; i < N; i++) {
                int32_t a = side * NV + j * (N + 1) + i, b = a + 1, c = a + N + 1, d = c + 1;
                int32_t q[6] = {a, b, d, a, d, c}; /* counter-clockwise from above */
                for (int e = 0; e < 6; e += 3) {
                    t[k++] = q[e];
                    t[k++] = side ? q[e + 2] : q[e + 1]; /* the bottom faces down */
                    t[k++] = side ? q[e + 1] : q[e + 2];
                }
            }
    kb_state_mesh m = {2 * NV, k / 3, v, t};
    kb__dmesh d;
    kb_error err = {0};
    KB_ASSERT_OK(kb__dmesh_build(&m, NULL, 0, 200, &d, &err), &err);
    print_message("%zu triangles after decimation\n", d.n_triangles);
    assert_true(d.n_triangles >= 60 && d.n_triangles <= 400);
    size_t up = 0, down = 0;
    double worst = 0;
    for (size_t f = 0; f < d.n_triangles; f++)
        for (int c = 0; c < 3; c++) {
            float nz = d.normals[9 * f + 3 * c + 2], z = d.positions[9 * f + 3 * c + 2];
            if (nz > 0.9f) {
                up++;
                worst = fmax(worst, fabs(z - 2.0));
            } else if (nz < -0.9f) {
                down++;
                worst = fmax(worst, fabs(z));
            }
        }
    print_message("%zu corners facing up, %zu down, farthest from their side %.3f mm\n", up, down, worst);
    assert_true(up > 90 && down > 90);
    assert_true(worst < 0.05);
    kb__dmesh_free(&d);
}

/* Back faces are culled only on meshes that are closed and wound outwards:
 * a tetrahedron wound outwards is, the same inverted or with a face
 * missing is not. */
static void test_closed_outward(void **state)
{
    (void)state;
    const double v[12] = {0, 0, 0, 10, 0, 0, 0, 10, 0, 0, 0, 10};
    const int32_t out[12] = {0, 2, 1, 0, 1, 3, 0, 3, 2, 1, 2, 3};
    const int32_t in[12] = {0, 1, 2, 0, 3, 1, 0, 2, 3, 1, 3, 2};
    assert_int_equal(kb__mesh_closed_outward(&(kb_state_mesh){4, 4, v, out}), 1);
    assert_int_equal(kb__mesh_closed_outward(&(kb_state_mesh){4, 4, v, in}), 0);
    assert_int_equal(kb__mesh_closed_outward(&(kb_state_mesh){4, 3, v, out}), 0);
}

/* ------------------------------------------------------------ whole runs */

static int probe(const char *path, char *codec, int *w, int *h, int *frames)
{
    char cmd[1200];
    snprintf(cmd, sizeof cmd,
             "ffprobe -v error -count_frames -select_streams v:0 -show_entries "
             "stream=codec_name,width,height,nb_read_frames -of csv=p=0 '%s'",
             path);
    FILE *p = popen(cmd, "r");
    if (!p)
        return -1;
    char line[256] = "";
    char *got = fgets(line, sizeof line, p);
    int st = pclose(p);
    if (!got || st != 0)
        return -1;
    char *c = strtok(line, ",");
    snprintf(codec, 16, "%s", c ? c : "");
    *w = atoi(strtok(NULL, ","));
    *h = atoi(strtok(NULL, ","));
    *frames = atoi(strtok(NULL, ","));
    return 0;
}

static void test_videos_and_manifest(void **state)
{
    (void)state;
    kb_error err = {0};
    char dir[600], path[800];
    fixture_path(dir, sizeof dir, "uniform");
    kb_render_desc d = {.width = 320, .height = 240, .fps = 10, .stride = 1, .every = 2, .quiet_progress = 1};
    kb_render_summary sum;
    KB_ASSERT_OK(kb_render_run(dir, &d, &sum, &err), &err);
    assert_int_equal(sum.n_videos, 4);
    assert_int_equal(sum.frames_per_view, 6);
    assert_int_equal(sum.complete, 1);
    assert_int_equal(sum.steps_available, 6);
    assert_string_equal(sum.codec, "h264");
    /* 3 tags (peak_pf at 3, peak_tf at 2, max_flexion at 5) + every 2 (0, 2, 4), 4 views */
    assert_int_equal(sum.n_keyframes, 4 * 6);
    const char *views[] = {"insert", "patella", "tracking", "overview"};
    for (int v = 0; v < 4; v++) {
        snprintf(path, sizeof path, "%s/render/%s.mp4", dir, views[v]);
        char codec[16];
        int w, h, n;
        assert_int_equal(probe(path, codec, &w, &h, &n), 0);
        assert_string_equal(codec, "h264");
        assert_int_equal(w, 320);
        assert_int_equal(h, 240);
        assert_int_equal(n, 6);
        const char *tags[] = {"peak_pf", "peak_tf", "max_flexion", "step0000", "step0002", "step0004"};
        for (int t = 0; t < 6; t++) {
            snprintf(path, sizeof path, "%s/render/keyframe_%s_%s.png", dir, views[v], tags[t]);
            assert_int_equal(kb_path_exists(path), 1);
        }
    }
    /* the key frame of the peak tf force shows step 2 (its image differs from step 3's) */
    kb_cv_image *a = NULL, *b = NULL;
    snprintf(path, sizeof path, "%s/render/keyframe_tracking_peak_tf.png", dir);
    KB_ASSERT_OK(kb_cv_image_read(path, &a, &err), &err);
    snprintf(path, sizeof path, "%s/render/keyframe_tracking_step0002.png", dir);
    KB_ASSERT_OK(kb_cv_image_read(path, &b, &err), &err);
    for (int y = 0; y < 240; y += 3)
        for (int x = 0; x < 320; x += 3)
            ASSERT_RGB(kb_cv_image_pixel(a, x, y), kb_cv_image_pixel(b, x, y), 0);
    kb_cv_image_destroy(&a);
    kb_cv_image_destroy(&b);

    /* manifest: header, every file listed once, paths relative to the run dir */
    snprintf(path, sizeof path, "%s/render/manifest.csv", dir);
    char *text = NULL;
    KB_ASSERT_OK(kb_read_file(path, &text, NULL, &err), &err);
    assert_int_equal(strncmp(text, "kind,view,tag,step,flexion_deg,path\n", 36), 0);
    KB_ASSERT_CONTAINS(text, "video,insert,,,,render/insert.mp4\n");
    KB_ASSERT_CONTAINS(text, "keyframe,patella,peak_pf,3,30,render/keyframe_patella_peak_pf.png\n");
    KB_ASSERT_CONTAINS(text, "keyframe,overview,max_flexion,5,60,render/keyframe_overview_max_flexion.png\n");
    int lines = 0;
    for (char *line = strtok(text, "\n"); line; line = strtok(NULL, "\n")) {
        if (lines++ == 0)
            continue;
        const char *rel = strrchr(line, ',') + 1;
        snprintf(path, sizeof path, "%s/%s", dir, rel);
        if (!kb_path_exists(path)) {
            print_error("manifest lists %s, which does not exist\n", rel);
            fail();
        }
    }
    assert_int_equal(lines, 1 + 4 + 24);
    kb_free(text);
    snprintf(path, sizeof path, "%s/render", dir);
    assert_int_equal(count_entries(path, "."), 2); /* only . and .. : no temporaries */
    assert_int_equal(count_entries(dir, "render.tmp"), 0);

    /* rendering again replaces render/ as a whole */
    d.every = 0;
    d.views = KB_VIEW_BIT(KB_VIEW_INSERT);
    KB_ASSERT_OK(kb_render_run(dir, &d, &sum, &err), &err);
    snprintf(path, sizeof path, "%s/render/patella.mp4", dir);
    assert_int_equal(kb_path_exists(path), 0);
    snprintf(path, sizeof path, "%s/render/insert.mp4", dir);
    assert_int_equal(kb_path_exists(path), 1);
}

static void test_incomplete_and_no_patella(void **state)
{
    (void)state;
    kb_error err = {0};
    char dir[600], path[800];
    /* the writer destroyed after 4 of 11 planned rows: complete = 0 */
    fixture_path(dir, sizeof dir, "incomplete");
    fixture_opts inc = {4, 10, 0, 1, PRESSURE_UNIFORM, 8, 0, NULL, 0, 0};
    assert_int_equal(write_fixture(dir, &inc), 0);
    kb_render_desc d = {.width = 320, .height = 240, .stride = 1, .quiet_progress = 1};
    kb_render_summary sum;
    KB_ASSERT_OK(kb_render_run(dir, &d, &sum, &err), &err);
    assert_int_equal(sum.complete, 0);
    assert_int_equal(sum.steps_available, 4);
    assert_int_equal(sum.steps_planned, 11);
    assert_int_equal(sum.frames_per_view, 4);
    char codec[16];
    int w, h, n;
    snprintf(path, sizeof path, "%s/render/overview.mp4", dir);
    assert_int_equal(probe(path, codec, &w, &h, &n), 0);
    assert_int_equal(n, 4);
    /* the automatic stride follows the planned cycle: 10 steps stay under 301 frames */
    d.stride = 0;
    kb_renderer *r = NULL;
    KB_ASSERT_OK(kb_renderer_create(dir, &d, &r, &err), &err);
    assert_int_equal(r->desc.stride, 1);
    kb_renderer_destroy(&r);

    /* no patella: insert and overview only */
    fixture_path(dir, sizeof dir, "nopatella");
    fixture_opts np = {3, 2, 1, 0, PRESSURE_UNIFORM, 8, 0, NULL, 0, 0};
    assert_int_equal(write_fixture(dir, &np), 0);
    KB_ASSERT_OK(kb_render_run(dir, &d, &sum, &err), &err);
    assert_int_equal(sum.views, KB_VIEW_BIT(KB_VIEW_INSERT) | KB_VIEW_BIT(KB_VIEW_OVERVIEW));
    assert_int_equal(sum.n_videos, 2);
    snprintf(path, sizeof path, "%s/render/patella.mp4", dir);
    assert_int_equal(kb_path_exists(path), 0);
    snprintf(path, sizeof path, "%s/render/tracking.mp4", dir);
    assert_int_equal(kb_path_exists(path), 0);
    snprintf(path, sizeof path, "%s/render/keyframe_insert_peak_pf.png", dir);
    assert_int_equal(kb_path_exists(path), 0); /* no patellofemoral force to peak */
    d.views = KB_VIEW_BIT(KB_VIEW_PATELLA) | KB_VIEW_BIT(KB_VIEW_TRACKING);
    KB_ASSERT_STATUS(kb_render_run(dir, &d, &sum, &err), KB_EINPUT, &err);
    KB_ASSERT_CONTAINS(err.message, "no patella");
}

/* ------------------------------------------------------------ failures */

/* After a failed render: no render/ (or the earlier one untouched), no temporaries. */
static void assert_nothing_left(const char *dir, int had_render)
{
    char path[800];
    snprintf(path, sizeof path, "%s/render", dir);
    if (had_render) {
        snprintf(path, sizeof path, "%s/render/marker", dir);
        assert_int_equal(kb_path_exists(path), 1);
    } else {
        assert_int_equal(kb_path_exists(path), 0);
    }
    assert_int_equal(count_entries(dir, "render.tmp"), 0);
    assert_int_equal(count_entries(dir, "render.old"), 0);
}

static void test_failures(void **state)
{
    (void)state;
    kb_error err = {0};
    char dir[600], path[800];
    kb_render_desc d = {.width = 320, .height = 240, .quiet_progress = 1};

    /* missing state */
    fixture_path(dir, sizeof dir, "missing");
    KB_ASSERT_STATUS(kb_render_run(dir, &d, NULL, &err), KB_EINPUT, &err);
    KB_ASSERT_CONTAINS(err.message, "missing");
    assert_int_equal(kb_path_exists(dir), 0);

    /* corrupt state */
    fixture_path(dir, sizeof dir, "corrupt");
    KB_ASSERT_OK(kb_mkdir_p(dir, &err), &err);
    snprintf(path, sizeof path, "%s/state.h5", dir);
    KB_ASSERT_OK(kb_write_file(path, "this is not an HDF5 file\n", 25, &err), &err);
    kb_error_clear(&err);
    KB_ASSERT_STATUS(kb_render_run(dir, &d, NULL, &err), KB_EINPUT, &err);
    KB_ASSERT_CONTAINS(err.message, "state.h5");
    assert_nothing_left(dir, 0);

    /* a good state with an earlier render/ that must survive every failure below */
    fixture_path(dir, sizeof dir, "medial");
    snprintf(path, sizeof path, "%s/render", dir);
    KB_ASSERT_OK(kb_mkdir_p(path, &err), &err);
    snprintf(path, sizeof path, "%s/render/marker", dir);
    KB_ASSERT_OK(kb_write_file(path, "old", 3, &err), &err);

    /* bad GALLIUM_DRIVER: refused before OSMesa is touched */
    setenv("GALLIUM_DRIVER", "zink", 1);
    kb_error_clear(&err);
    KB_ASSERT_STATUS(kb_render_run(dir, &d, NULL, &err), KB_EINPUT, &err);
    KB_ASSERT_CONTAINS(err.message, "GALLIUM_DRIVER=zink");
    KB_ASSERT_CONTAINS(err.message, "llvmpipe");
    assert_nothing_left(dir, 1);
    setenv("GALLIUM_DRIVER", "softpipe", 1);
    KB_ASSERT_OK(kb_render_check_environment(&err), &err);
    setenv("GALLIUM_DRIVER", "llvmpipe", 1);
    KB_ASSERT_OK(kb_render_check_environment(&err), &err);
    unsetenv("GALLIUM_DRIVER");

    /* missing font */
    d.font_path = "/no/such/font.ttf";
    kb_error_clear(&err);
    KB_ASSERT_STATUS(kb_render_run(dir, &d, NULL, &err), KB_EINPUT, &err);
    KB_ASSERT_CONTAINS(err.message, "/no/such/font.ttf");
    assert_nothing_left(dir, 1);
    d.font_path = NULL;

    /* bad options */
    kb_render_desc bad = d;
    bad.width = 321;
    kb_error_clear(&err);
    KB_ASSERT_STATUS(kb_render_run(dir, &bad, NULL, &err), KB_EINPUT, &err);
    KB_ASSERT_CONTAINS(err.message, "321x240");
    bad = d;
    bad.fps = -1;
    kb_error_clear(&err);
    KB_ASSERT_STATUS(kb_render_run(dir, &bad, NULL, &err), KB_EINPUT, &err);
    assert_nothing_left(dir, 1);

    /* view names */
    unsigned mask = 0;
    KB_ASSERT_OK(kb_render_parse_views("insert,patella,overview", &mask, &err), &err);
    assert_int_equal(mask, KB_VIEW_BIT(KB_VIEW_INSERT) | KB_VIEW_BIT(KB_VIEW_PATELLA) | KB_VIEW_BIT(KB_VIEW_OVERVIEW));
    KB_ASSERT_OK(kb_render_parse_views("all", &mask, &err), &err);
    assert_int_equal(mask, 0); /* every view the run has */
    KB_ASSERT_OK(kb_render_parse_views("insert,all", &mask, &err), &err);
    assert_int_equal(mask, 0);
    KB_ASSERT_OK(kb_render_parse_views("vonmises,insert", &mask, &err), &err);
    assert_int_equal(mask, KB_VIEW_BIT(KB_VIEW_VONMISES) | KB_VIEW_BIT(KB_VIEW_INSERT));
    assert_string_equal(kb_render_view_name(KB_VIEW_VONMISES), "vonmises");
    KB_ASSERT_STATUS(kb_render_parse_views("insert,knee", &mask, &err), KB_EINPUT, &err);
    KB_ASSERT_CONTAINS(err.message, "'knee'");
}

/* ------------------------------------------------------------ smooth pressure, iso-lines */

/* A Hertz patch on a fine flat insert (80 x 80 cells of 0.5 mm over
 * 40 x 40 mm): face pressure p0 sqrt(1 - r^2 / a^2) at the face centroid,
 * a = 12 mm, p0 = 20 MPa, no patella, two steps. */
enum { HGRID = 80, H_TRI = 2 * HGRID * HGRID };
static const double hertz_a = 12, hertz_p0 = 20;

/* A two-step state of a flat insert (nv vertices v, nt triangles tri, all
 * pressure faces in mesh order) with face pressure p, no patella. */
static int write_plate_fixture(const char *dir, const double *v, int nv, const int32_t *tri, int nt,
                               const float *p)
{
    kb_error err = {0};
    int32_t *faces = malloc(sizeof(int32_t) * nt);
    for (int k = 0; k < nt; k++)
        faces[k] = k;
    box((double[3]){-25, -15, 2}, (double[3]){25, 15, 40}, femur_v);
    kb_remove_tree(dir, &err);
    if (kb_mkdir_p(dir, &err))
        return 1;
    kb_run_info in = {0};
    in.program_version = "0.1.0-test";
    in.git_revision = "test";
    in.study_name = "hertz fixture";
    in.study_text = "name: hertz fixture\n";
    in.cycle_name = "hertz";
    in.load_source = "built-in synthetic";
    in.synthetic = 1;
    in.body_weight_N = 700;
    in.n_steps = 1;
    in.mesh[KB_BODY_FEMUR] = (kb_state_mesh){8, 12, femur_v, box_tri};
    in.mesh[KB_BODY_INSERT] = (kb_state_mesh){(size_t)nv, (size_t)nt, v, tri};
    in.n_insert_faces = (size_t)nt;
    in.insert_faces = faces;
    kb_state_writer *w = NULL;
    if (kb_state_writer_create(dir, &in, &w, &err)) {
        print_error("%s\n", err.message);
        free(faces);
        return 1;
    }
    for (int s = 0; s < 2; s++) {
        kb_step_state st;
        memset(&st, 0, sizeof st);
        st.step = s;
        st.reason = KB_STEP_CONVERGED;
        st.cycle_pct = 100.0 * s;
        for (int k = 0; k < 9; k += 4)
            st.femur_R[k] = st.patella_R[k] = 1;
        st.F_tf[2] = -1000;
        st.insert_pressure_MPa = p;
        if (kb_state_writer_append(w, &st, &err)) {
            print_error("%s\n", err.message);
            free(faces);
            return 1;
        }
    }
    int rc = kb_state_writer_finish(w, 1, 1.0, &err) ? 1 : 0;
    kb_state_writer_destroy(&w);
    free(faces);
    return rc;
}

/* The centroid of triangle k. */
static void centroid(const double *v, const int32_t *tri, int k, double *cx, double *cy)
{
    const int32_t *f = tri + 3 * k;
    *cx = *cy = 0;
    for (int c = 0; c < 3; c++) {
        *cx += v[3 * f[c]] / 3;
        *cy += v[3 * f[c] + 1] / 3;
    }
}

static int write_hertz_fixture(const char *dir)
{
    static double v[(HGRID + 1) * (HGRID + 1) * 3];
    static int32_t tri[H_TRI * 3];
    static float p[H_TRI];
    build_plate(HGRID, v, tri);
    for (int k = 0; k < H_TRI; k++) {
        double cx, cy;
        centroid(v, tri, k, &cx, &cy);
        double rr = (cx * cx + cy * cy) / (hertz_a * hertz_a);
        p[k] = rr < 1 ? (float)(hertz_p0 * sqrt(1 - rr)) : 0.0f;
    }
    return write_plate_fixture(dir, v, (HGRID + 1) * (HGRID + 1), tri, H_TRI, p);
}

static double lum(kb_rgb c) { return (0.2126 * c.r + 0.7152 * c.g + 0.0722 * c.b) / 255.0; }

/* The pressure is drawn smoothly and crossed by iso-lines at every 5 MPa
 * (the bar's tick step for a 20 MPa scale): along rays from the patch's
 * centre the 10 and 15 MPa lines (dark: on the light part of viridis) are
 * the darkest pixels near their analytic radii a sqrt(1 - (L / p0)^2)
 * (10.39 and 7.94 mm), the 5 MPa line (light, on the dark part) the
 * brightest near 11.62 mm; the patch ends at r = a (the base colour
 * outside); between the lines the colour follows p(r) (no flat faces: two
 * pixels 0.25 mm apart inside one 0.5 mm face differ as the field does). */
static void test_hertz_iso_lines(void **state)
{
    (void)state;
    kb_error err = {0};
    char dir[600];
    fixture_path(dir, sizeof dir, "hertz");
    assert_int_equal(write_hertz_fixture(dir), 0);
    kb_render_desc d = {.width = 1280, .height = 720, .pressure_scale_MPa = 20,
                        .views = KB_VIEW_BIT(KB_VIEW_INSERT)};
    kb_renderer *r = NULL;
    KB_ASSERT_OK(kb_renderer_create(dir, &d, &r, &err), &err);
    kb_cv_image *img = NULL;
    KB_ASSERT_OK(kb_cv_image_create(1280, 720, (kb_rgb){0, 0, 0}, &img, &err), &err);
    KB_ASSERT_OK(kb_renderer_draw(r, KB_VIEW_INSERT, 1, img, &err), &err);
    assert_int_equal(r->stat[KB_VIEW_INSERT].resampled, 0); /* a regular mesh keeps vertex values */
    const kb__camera *cam = &r->cam[KB_VIEW_INSERT][0];
    double mmpp = cam->mm_per_px;
    assert_true(mmpp > 0 && mmpp < 0.12); /* at least 8 pixels per mm */
    double cx, cy;
    KB_ASSERT_OK(kb_renderer_project(r, KB_VIEW_INSERT, 0, KB_BODY_INSERT, 1, (double[3]){0, 0, 0}, &cx, &cy, &err), &err);
    const double levels[3] = {5, 10, 15};
    /* rays off the horizontal (the labels sit at the patch's left and right ends) */
    const double angles_deg[6] = {45, 90, 135, 225, 270, 315};
    for (int a = 0; a < 6; a++) {
        double ux = cos(angles_deg[a] * M_PI / 180), uy = sin(angles_deg[a] * M_PI / 180);
        /* the colour at radius rho (mm) along the ray, bilinear-free: nearest pixel */
#define AT(rho) kb_cv_image_pixel(img, (int)floor(cx + (rho) / mmpp * ux), (int)floor(cy + (rho) / mmpp * uy))
        for (int l = 0; l < 3; l++) {
            double R = hertz_a * sqrt(1 - pow(levels[l] / hertz_p0, 2));
            int dark = l > 0;
            double best_rho = 0, best = dark ? 1e9 : -1e9;
            /* within the patch (the lit polyethylene outside is lighter than any line) */
            for (double rho = R - 0.8; rho <= fmin(R + 0.8, hertz_a - 0.15); rho += 0.25 * mmpp) {
                double y = lum(AT(rho));
                if (dark ? y < best : y > best) {
                    best = y;
                    best_rho = rho;
                }
            }
            if (fabs(best_rho - R) > 0.3)
                print_error("ray %g deg, level %g MPa: line at %.3f mm, analytic %.3f mm\n",
                            angles_deg[a], levels[l], best_rho, R);
            KB_ASSERT_NEAR(best_rho, R, 0.3);
            /* and it is a line: clearly darker (lighter) than the field 0.3 mm to either side */
            double side = 0.5 * (lum(AT(best_rho - 0.3)) + lum(AT(fmin(best_rho + 0.3, hertz_a - 0.1))));
            assert_true(dark ? best < side - 0.08 : best > side + 0.08);
        }
        /* the patch's outline at r = a: coloured inside, the lit polyethylene outside */
        kb_rgb base_in = kb_cv_image_pixel(r->stat[KB_VIEW_INSERT].base, (int)floor(cx + 11.6 / mmpp * ux),
                                           (int)floor(cy + 11.6 / mmpp * uy));
        assert_false(near_rgb(AT(11.65), base_in, 20));
        double edge = 0;
        for (double rho = 11; rho <= 13; rho += 0.25 * mmpp) {
            int px = (int)floor(cx + rho / mmpp * ux), py = (int)floor(cy + rho / mmpp * uy);
            if (near_rgb(kb_cv_image_pixel(img, px, py), kb_cv_image_pixel(r->stat[KB_VIEW_INSERT].base, px, py), 2)) {
                edge = rho;
                break;
            }
        }
        KB_ASSERT_NEAR(edge, hertz_a, 0.4);
        /* smooth, not flat per face: inside one face (r 3.0 .. 3.25 mm) the colour follows p(r) */
        kb_rgb c0 = AT(2.0), c1 = AT(6.0);
        KB_ASSERT_NEAR(lum(c0) - lum(c1), lum(kb_render_colormap(sqrt(1 - 4.0 / 144))) -
                                              lum(kb_render_colormap(sqrt(1 - 36.0 / 144))), 0.03);
#undef AT
    }
    kb_renderer_destroy(&r);
    kb_cv_image_destroy(&img);
}

/* An uneven (CAD-like) triangulation: the 40 x 40 mm plate in 80 columns of
 * 0.5 mm and six rows of 5 to 9 mm, each cell two triangles (diagonals
 * alternating): every face a sliver 10 to 18 times longer than it is high.
 * Face pressure at the centroid p0 (1 - r^2 / a^2) (an elastic foundation
 * pressed by a sphere), a = 12 mm, p0 = 20 MPa. The view resamples the
 * field (kb__field_uneven). Every degree round the centre the patch's
 * outline lies within 1.3 mm (16 px) of r = a, with no teeth (its radius's
 * second difference from degree to degree <= 0.75 mm), and along 24 rays
 * the 10 MPa iso-line lies within 0.75 mm of a / sqrt(2) = 8.49 mm
 * (measured: 1.18 mm, 0.50 mm, 0.56 mm). The data limits it: the centroid
 * rows are 2 to 6 mm apart across the slivers. With the vertex values of
 * the regular meshes the outline is a saw (2.52 mm off, second difference
 * 3.70 mm) and the 10 MPa line is not within 1.2 mm of its radius. */
enum { SCOL = 80, SROW = 6, S_TRI = 2 * SCOL * SROW };
static const double sliver_row_mm[SROW] = {5, 9, 6, 8, 7, 5};

static void test_sliver_outline(void **state)
{
    (void)state;
    kb_error err = {0};
    static double v[(SCOL + 1) * (SROW + 1) * 3];
    static int32_t tri[S_TRI * 3];
    static float p[S_TRI];
    double y = -20;
    for (int j = 0; j <= SROW; j++) {
        for (int i = 0; i <= SCOL; i++) {
            double *q = v + 3 * (j * (SCOL + 1) + i);
            q[0] = -20 + 0.5 * i;
            q[1] = y;
            q[2] = 0;
        }
        if (j < SROW)
            y += sliver_row_mm[j];
    }
    int t = 0;
    for (int j = 0; j < SROW; j++)
        for (int i = 0; i < SCOL; i++) {
            int a = j * (SCOL + 1) + i, b = a + 1, c = a + SCOL + 1, d = c + 1;
            int32_t *f = tri + 6 * t++;
            if ((i + j) % 2) {
                f[0] = a, f[1] = b, f[2] = d;
                f[3] = a, f[4] = d, f[5] = c;
            } else {
                f[0] = a, f[1] = b, f[2] = c;
                f[3] = b, f[4] = d, f[5] = c;
            }
        }
    const double a = 12, p0 = 20;
    for (int k = 0; k < S_TRI; k++) {
        double cx, cy;
        centroid(v, tri, k, &cx, &cy);
        double rr = (cx * cx + cy * cy) / (a * a);
        p[k] = rr < 1 ? (float)(p0 * (1 - rr)) : 0.0f;
    }
    int32_t faces[S_TRI];
    for (int k = 0; k < S_TRI; k++)
        faces[k] = k;
    assert_int_equal(kb__field_uneven(v, tri, faces, S_TRI), 1);
    char dir[600];
    fixture_path(dir, sizeof dir, "slivers");
    assert_int_equal(write_plate_fixture(dir, v, (SCOL + 1) * (SROW + 1), tri, S_TRI, p), 0);
    kb_render_desc d = {.width = 1280, .height = 720, .pressure_scale_MPa = 20,
                        .views = KB_VIEW_BIT(KB_VIEW_INSERT)};
    kb_renderer *r = NULL;
    KB_ASSERT_OK(kb_renderer_create(dir, &d, &r, &err), &err);
    assert_int_equal(r->stat[KB_VIEW_INSERT].resampled, 1);
    kb_cv_image *img = NULL;
    KB_ASSERT_OK(kb_cv_image_create(1280, 720, (kb_rgb){0, 0, 0}, &img, &err), &err);
    KB_ASSERT_OK(kb_renderer_draw(r, KB_VIEW_INSERT, 1, img, &err), &err);
    double mmpp = r->cam[KB_VIEW_INSERT][0].mm_per_px, cx, cy;
    assert_true(mmpp > 0 && mmpp < 0.12);
    KB_ASSERT_OK(kb_renderer_project(r, KB_VIEW_INSERT, 0, KB_BODY_INSERT, 1, (double[3]){0, 0, 0}, &cx, &cy, &err), &err);
    const kb_cv_image *base = r->stat[KB_VIEW_INSERT].base;
    double worst_edge = 0, worst_line = 0, R10 = a * sqrt(0.5), edge[360], worst_bend = 0;
    /* the outline: the first pixel outwards that shows the polyethylene, every degree */
    for (int deg = 0; deg < 360; deg++) {
        double ux = cos(deg * M_PI / 180), uy = sin(deg * M_PI / 180);
        edge[deg] = 0;
        for (double rho = 9; rho <= 15; rho += 0.25 * mmpp) {
            int px = (int)floor(cx + rho / mmpp * ux), py = (int)floor(cy + rho / mmpp * uy);
            if (near_rgb(kb_cv_image_pixel(img, px, py), kb_cv_image_pixel(base, px, py), 2)) {
                edge[deg] = rho;
                break;
            }
        }
        worst_edge = fmax(worst_edge, fabs(edge[deg] - a));
    }
    /* clean: no teeth (the radius's second difference over 1 degree = 0.21 mm of arc) */
    for (int deg = 0; deg < 360; deg++)
        worst_bend = fmax(worst_bend, fabs(edge[(deg + 1) % 360] - 2 * edge[deg] + edge[(deg + 359) % 360]));
    for (int ray = 0; ray < 24; ray++) {
        double ux = cos(ray * M_PI / 12), uy = sin(ray * M_PI / 12);
        /* the 10 MPa line (dark on viridis(0.5)): the darkest pixel near it */
        double line = 0, best = 1e9;
        for (double rho = R10 - 1.2; rho <= R10 + 1.2; rho += 0.25 * mmpp) {
            double l = lum(kb_cv_image_pixel(img, (int)floor(cx + rho / mmpp * ux), (int)floor(cy + rho / mmpp * uy)));
            if (l < best) {
                best = l;
                line = rho;
            }
        }
        worst_line = fmax(worst_line, fabs(line - R10));
    }
    print_message("slivers: outline within %.3f mm of r = a, its radius's second difference per degree at most "
                  "%.3f mm; 10 MPa line within %.3f mm (%.3f mm/px)\n", worst_edge, worst_bend, worst_line, mmpp);
    KB_ASSERT_NEAR(worst_edge, 0, 1.3);
    KB_ASSERT_NEAR(worst_bend, 0, 0.75);
    KB_ASSERT_NEAR(worst_line, 0, 0.75);
    kb_renderer_destroy(&r);
    kb_cv_image_destroy(&img);
}

/* ------------------------------------------------------------ compare */

/* Run A has 10 MPa on the insert, run B 5 MPa (same meshes): on the one
 * shared scale (10 MPa, the larger peak) A's insert centre is viridis(1) and
 * B's viridis(0.5) (each on its own peak both would be viridis(1)); the
 * difference quarter shows +5 MPa = the top of its symmetric scale (the
 * diverging map's red end); videos, key frames and the manifest are there;
 * views not in both runs are refused and leave nothing. */
static void test_compare(void **state)
{
    (void)state;
    kb_error err = {0};
    char a[600], b[600], out[700], path[800];
    fixture_path(a, sizeof a, "uniform");
    fixture_path(b, sizeof b, "uniform5");
    fixture_opts o = {6, 5, 1, 1, PRESSURE_UNIFORM, 5, 0, "name: half pressure\n", 0, 0};
    assert_int_equal(write_fixture(b, &o), 0);
    snprintf(out, sizeof out, "%s/cmp", root);
    kb_render_desc d = {.width = 1280, .height = 720, .views = KB_VIEW_BIT(KB_VIEW_INSERT) | KB_VIEW_BIT(KB_VIEW_TRACKING),
                        .quiet_progress = 1};
    kb_render_summary sum;
    KB_ASSERT_OK(kb_render_compare(a, b, &d, out, 0, &sum, &err), &err);
    KB_ASSERT_NEAR(sum.pressure_scale_MPa, 10, 1e-6);
    assert_int_equal(sum.n_videos, 2);
    assert_int_equal(sum.n_keyframes, 4); /* peak TF and peak PF of two views */
    snprintf(path, sizeof path, "%s/compare_insert.mp4", out);
    char codec[16];
    int w = 0, h = 0, frames = 0;
    assert_int_equal(probe(path, codec, &w, &h, &frames), 0);
    assert_int_equal(w, 1280);
    assert_int_equal(h, 720);
    assert_int_equal(frames, 6);
    snprintf(path, sizeof path, "%s/manifest.csv", out);
    size_t n = 0;
    char *man = NULL;
    KB_ASSERT_OK(kb_read_file(path, &man, &n, &err), &err);
    KB_ASSERT_CONTAINS(man, "video,insert,,,,compare_insert.mp4");
    KB_ASSERT_CONTAINS(man, "keyframe,insert,peak_tf,2,");
    kb_free(man);
    /* the pixels: where the insert centre is in a 640 x 360 half */
    kb_render_desc hd = {.width = 640, .height = 360};
    kb_renderer *r = NULL;
    KB_ASSERT_OK(kb_renderer_create(a, &hd, &r, &err), &err);
    double px, py;
    KB_ASSERT_OK(kb_renderer_project(r, KB_VIEW_INSERT, 0, KB_BODY_INSERT, 2, (double[3]){0, 0, 0}, &px, &py, &err), &err);
    kb_renderer_destroy(&r);
    kb_cv_image *img = NULL;
    snprintf(path, sizeof path, "%s/compare_insert_peak_tf.png", out);
    KB_ASSERT_OK(kb_cv_image_read(path, &img, &err), &err);
    ASSERT_RGB(kb_cv_image_pixel(img, (int)px, (int)py), kb_render_colormap(1), 2);
    ASSERT_RGB(kb_cv_image_pixel(img, 640 + (int)px, (int)py), kb_render_colormap(0.5), 2);
    const unsigned char(*dv)[3] = kb__render_diverging();
    ASSERT_RGB(kb_cv_image_pixel(img, (int)px, 360 + (int)py), ((kb_rgb){dv[255][0], dv[255][1], dv[255][2]}), 2);
    /* the two halves' colour bars are the same scale: the same pixels */
    for (int y = 0; y < 360; y += 7)
        for (int x = 540; x < 640; x += 3)
            if (y < 300) /* above the footer, which names each run */
                ASSERT_RGB(kb_cv_image_pixel(img, 640 + x, y), kb_cv_image_pixel(img, x, y), 0);
    kb_cv_image_destroy(&img);
    /* an existing output is not replaced without force; with force it is */
    kb_error_clear(&err);
    KB_ASSERT_STATUS(kb_render_compare(a, b, &d, out, 0, &sum, &err), KB_EINPUT, &err);
    /* a view one run lacks (vonmises of rigid runs) */
    char out2[700];
    snprintf(out2, sizeof out2, "%s/cmp2", root);
    d.views = KB_VIEW_BIT(KB_VIEW_VONMISES);
    kb_error_clear(&err);
    KB_ASSERT_STATUS(kb_render_compare(a, b, &d, out2, 0, &sum, &err), KB_EINPUT, &err);
    assert_int_equal(kb_path_exists(out2), 0);
    assert_int_equal(count_entries(root, "cmp2"), 0);
    assert_int_equal(count_entries(root, ".cmp2"), 0);
}

/* The study montage: two runs (10 and 5 MPa on the insert) on one scale
 * (10 MPa): tile 0's insert centre is viridis(1), tile 1's viridis(0.5);
 * the tiles are 320 x 180 under a 22-pixel label row. */
static void test_montage(void **state)
{
    (void)state;
    kb_error err = {0};
    char a[600], b[600], png[700];
    fixture_path(a, sizeof a, "uniform");
    fixture_path(b, sizeof b, "uniform5");
    fixture_opts o = {6, 5, 1, 1, PRESSURE_UNIFORM, 5, 0, "name: half pressure\n", 0, 0};
    if (!kb_path_exists(b))
        assert_int_equal(write_fixture(b, &o), 0);
    snprintf(png, sizeof png, "%s/montage.png", root);
    const char *dirs[2] = {a, b}, *labels[2] = {"member-000", "member-001"};
    kb_render_montage_info info;
    KB_ASSERT_OK(kb_render_montage(dirs, labels, 2, 0, png, &info, &err), &err);
    KB_ASSERT_NEAR(info.scale_MPa, 10, 1e-6);
    assert_int_equal(info.width, 640);
    assert_int_equal(info.height, 180 + 22);
    assert_int_equal(info.first_step, 2); /* the fixture's peak TF */
    kb_render_desc hd = {.width = 640, .height = 360};
    kb_renderer *r = NULL;
    KB_ASSERT_OK(kb_renderer_create(a, &hd, &r, &err), &err);
    double px, py;
    KB_ASSERT_OK(kb_renderer_project(r, KB_VIEW_INSERT, 0, KB_BODY_INSERT, 2, (double[3]){0, 0, 0}, &px, &py, &err), &err);
    kb_renderer_destroy(&r);
    kb_cv_image *img = NULL;
    KB_ASSERT_OK(kb_cv_image_read(png, &img, &err), &err);
    int x = (int)(px / 2), y = 22 + (int)(py / 2);
    ASSERT_RGB(kb_cv_image_pixel(img, x, y), kb_render_colormap(1), 2);
    ASSERT_RGB(kb_cv_image_pixel(img, 320 + x, y), kb_render_colormap(0.5), 2);
    kb_cv_image_destroy(&img);
    /* a missing state names it */
    const char *bad[2] = {a, "/no/such/run"};
    KB_ASSERT_STATUS(kb_render_montage(bad, NULL, 2, 0, png, NULL, &err), KB_EINPUT, &err);
    KB_ASSERT_CONTAINS(err.message, "/no/such/run");
}

/* An encoder thread that cannot start: the message carries pthread_create's
 * returned error number (EAGAIN here), not errno (which pthread_create does
 * not set: it is 0 below); nothing is left behind and the old render/ stays. */
static int failing_thread_create(pthread_t *t, const pthread_attr_t *a, void *(*fn)(void *), void *arg)
{
    (void)t, (void)a, (void)fn, (void)arg;
    errno = 0;
    return EAGAIN;
}

static void test_thread_start_failure(void **state)
{
    (void)state;
    kb_error err = {0};
    char dir[600], path[800];
    fixture_path(dir, sizeof dir, "medial");
    snprintf(path, sizeof path, "%s/render", dir);
    KB_ASSERT_OK(kb_mkdir_p(path, &err), &err);
    snprintf(path, sizeof path, "%s/render/marker", dir);
    KB_ASSERT_OK(kb_write_file(path, "old", 3, &err), &err);
    kb_render_desc d = {.width = 320, .height = 240, .quiet_progress = 1, .no_video = 1,
                        .views = KB_VIEW_BIT(KB_VIEW_INSERT)};
    kb__thread_create_fn saved = kb__render_thread_create;
    kb__render_thread_create = failing_thread_create;
    int rc = kb_render_run(dir, &d, NULL, &err);
    kb__render_thread_create = saved;
    KB_ASSERT_STATUS(rc, KB_EFAIL, &err);
    KB_ASSERT_CONTAINS(err.message, "encoder thread of view insert");
    KB_ASSERT_CONTAINS(err.message, strerror(EAGAIN));
    assert_null(strstr(err.message, strerror(0)));
    assert_nothing_left(dir, 1);
}

/* The button has its own colour scale, the run's peak on the button: the
 * uniform fixture has 10 MPa on the insert and 5 MPa on the button, so the
 * button's pressure face is the colormap's top (not its middle, as with the
 * insert's 10 MPa as the scale) and the insert's centre is the top too. */
static void test_button_scale_is_its_own(void **state)
{
    (void)state;
    kb_error err = {0};
    char dir[600];
    fixture_path(dir, sizeof dir, "uniform");
    kb_render_desc d = {.width = 640, .height = 360};
    kb_renderer *r = NULL;
    KB_ASSERT_OK(kb_renderer_create(dir, &d, &r, &err), &err);
    KB_ASSERT_NEAR(kb_renderer_pressure_scale(r), 10, 1e-6);
    KB_ASSERT_NEAR(r->patella_scale_MPa, 5, 1e-6);
    kb_cv_image *img = NULL;
    KB_ASSERT_OK(kb_cv_image_create(640, 360, (kb_rgb){0, 0, 0}, &img, &err), &err);
    KB_ASSERT_OK(kb_renderer_draw(r, KB_VIEW_PATELLA, 1, img, &err), &err);
    double px, py;
    KB_ASSERT_OK(kb_renderer_project(r, KB_VIEW_PATELLA, 0, KB_BODY_PATELLA, 1, (double[3]){0, -8, 0},
                                     &px, &py, &err), &err);
    for (int dy = -6; dy <= 6; dy += 6)
        for (int dx = -6; dx <= 6; dx += 6)
            ASSERT_RGB(kb_cv_image_pixel(img, (int)px + dx, (int)py + dy), kb_render_colormap(1), 2);
    /* the bar's top label is the button's 5 MPa: the bar is viridis(1) at the top */
    ASSERT_RGB(kb_cv_image_pixel(img, r->bar_x + r->bar_w / 2, r->bar_y + 2), kb_render_colormap(1), 6);
    KB_ASSERT_OK(kb_renderer_draw(r, KB_VIEW_INSERT, 1, img, &err), &err);
    KB_ASSERT_OK(kb_renderer_project(r, KB_VIEW_INSERT, 0, KB_BODY_INSERT, 1, (double[3]){0, 0, 0},
                                     &px, &py, &err), &err);
    ASSERT_RGB(kb_cv_image_pixel(img, (int)px, (int)py), kb_render_colormap(1), 1);
    /* with one given scale (20 MPa) for both surfaces the button is at a quarter */
    kb_renderer_destroy(&r);
    d.pressure_scale_MPa = 20;
    KB_ASSERT_OK(kb_renderer_create(dir, &d, &r, &err), &err);
    KB_ASSERT_OK(kb_renderer_draw(r, KB_VIEW_PATELLA, 1, img, &err), &err);
    KB_ASSERT_OK(kb_renderer_project(r, KB_VIEW_PATELLA, 0, KB_BODY_PATELLA, 1, (double[3]){0, -8, 0},
                                     &px, &py, &err), &err);
    ASSERT_RGB(kb_cv_image_pixel(img, (int)px, (int)py), kb_render_colormap(0.25), 2);
    kb_renderer_destroy(&r);
    kb_cv_image_destroy(&img);
}

/* ------------------------------------------------------------ von Mises (deformable runs) */

/* A uniform 12 MPa von Mises field of a run whose peak is 16 MPa: the insert
 * centre is plasma(0.75), plasma(1) at the peak step; the bar runs plasma(0)
 * to plasma(1) with the 14 MPa yield of the study marked; the insert view
 * still shows the pressure. */
static void test_von_mises_view(void **state)
{
    (void)state;
    kb_error err = {0};
    char dir[600];
    fixture_path(dir, sizeof dir, "deformable");
    long live = kb_alloc_live();
    kb_render_desc d = {.width = 640, .height = 360, .pressure_scale_MPa = 20};
    kb_renderer *r = NULL;
    KB_ASSERT_OK(kb_renderer_create(dir, &d, &r, &err), &err);
    assert_int_equal(kb_renderer_views(r), KB_VIEW_ALL); /* vonmises included by default */
    KB_ASSERT_NEAR(kb_renderer_von_mises_scale(r), 16, 1e-5);
    KB_ASSERT_NEAR(kb_renderer_yield_stress(r), 14, 0);
    KB_ASSERT_NEAR(kb_renderer_pressure_scale(r), 20, 0); /* --pressure-scale is not the stress's */
    kb_cv_image *img = NULL, *ins = NULL;
    KB_ASSERT_OK(kb_cv_image_create(640, 360, (kb_rgb){0, 0, 0}, &img, &err), &err);
    KB_ASSERT_OK(kb_cv_image_create(640, 360, (kb_rgb){0, 0, 0}, &ins, &err), &err);
    KB_ASSERT_OK(kb_renderer_draw(r, KB_VIEW_VONMISES, 1, img, &err), &err);
    KB_ASSERT_OK(kb_renderer_draw(r, KB_VIEW_INSERT, 1, ins, &err), &err);
    double px, py, qx, qy;
    KB_ASSERT_OK(kb_renderer_project(r, KB_VIEW_VONMISES, 0, KB_BODY_INSERT, 1, (double[3]){0, 0, 0}, &px, &py, &err), &err);
    KB_ASSERT_OK(kb_renderer_project(r, KB_VIEW_INSERT, 0, KB_BODY_INSERT, 1, (double[3]){0, 0, 0}, &qx, &qy, &err), &err);
    KB_ASSERT_NEAR(px, qx, 0); /* the insert view's camera */
    KB_ASSERT_NEAR(py, qy, 0);
    kb_rgb want = kb_render_stress_colormap(0.75);
    assert_true(near_rgb(want, kb_render_force_colormap(0.75), 0)); /* plasma */
    assert_true(near_rgb(want, (kb_rgb){248, 149, 64}, 3));         /* plasma(0.75) */
    for (int dy = -20; dy <= 20; dy += 10)
        for (int dx = -20; dx <= 20; dx += 10)
            ASSERT_RGB(kb_cv_image_pixel(img, (int)px + dx, (int)py + dy), want, 1);
    /* the insert view of the same run: pressure 10 of 20 MPa in viridis, as before */
    ASSERT_RGB(kb_cv_image_pixel(ins, (int)px, (int)py), kb_render_colormap(0.5), 1);
    /* outside the insert: background, as in the insert view */
    const kb__camera *cam = &r->cam[KB_VIEW_VONMISES][0];
    ASSERT_RGB(kb_cv_image_pixel(img, cam->x + 3, cam->y + 3), kb__background, 0);
    double ex, ey;
    KB_ASSERT_OK(kb_renderer_project(r, KB_VIEW_VONMISES, 0, KB_BODY_INSERT, 1, (double[3]){-24, 10, 0}, &ex, &ey, &err), &err);
    ASSERT_RGB(kb_cv_image_pixel(img, (int)ex, (int)ey), kb__background, 0);
    /* the colour bar: plasma from 0 at the bottom to 1 at the top */
    int bx = r->bar_x + r->bar_w / 2;
    ASSERT_RGB(kb_cv_image_pixel(img, bx, r->bar_y + 2), kb_render_stress_colormap(1), 6);
    ASSERT_RGB(kb_cv_image_pixel(img, bx, r->bar_y + r->bar_h - 3), kb_render_stress_colormap(0), 6);
    ASSERT_RGB(kb_cv_image_pixel(img, bx, r->bar_y + r->bar_h / 2), kb_render_stress_colormap(0.5), 6);
    /* the yield mark: a light line across the bar at 14 of 16 MPa, plasma 4 px above and below */
    int ym = (int)lround(r->bar_y + r->bar_h * (1 - 14.0 / 16.0));
    kb_rgb mark = kb_cv_image_pixel(img, bx, ym);
    assert_true(mark.r > 200 && mark.g > 200 && mark.b > 200);
    ASSERT_RGB(kb_cv_image_pixel(img, bx, ym - 4), kb_render_stress_colormap((14.0 + 4 * 16.0 / r->bar_h) / 16), 6);
    ASSERT_RGB(kb_cv_image_pixel(img, bx, ym + 4), kb_render_stress_colormap((14.0 - 4 * 16.0 / r->bar_h) / 16), 6);
    /* the pressure bar of the insert view has no such mark */
    ASSERT_RGB(kb_cv_image_pixel(ins, bx, ym), kb_render_colormap(14.0 / 16), 6);
    /* the peak step is the top of the scale; the frame is the static layer, recoloured */
    KB_ASSERT_OK(kb_renderer_draw(r, KB_VIEW_VONMISES, VM_PEAK_STEP, img, &err), &err);
    ASSERT_RGB(kb_cv_image_pixel(img, (int)px, (int)py), kb_render_stress_colormap(1), 1);
    kb__frame_data fd = {0};
    KB_ASSERT_OK(kb__gl_frame(r, KB_VIEW_VONMISES, 2, &fd, &err), &err);
    assert_int_equal(fd.n_rects, 0); /* no GL work per frame */
    /* only vonmises asked for: drawn on its own (no insert layer to copy) */
    kb_renderer_destroy(&r);
    d.views = KB_VIEW_BIT(KB_VIEW_VONMISES);
    KB_ASSERT_OK(kb_renderer_create(dir, &d, &r, &err), &err);
    assert_int_equal(kb_renderer_views(r), KB_VIEW_BIT(KB_VIEW_VONMISES));
    KB_ASSERT_OK(kb_renderer_draw(r, KB_VIEW_VONMISES, 1, img, &err), &err);
    ASSERT_RGB(kb_cv_image_pixel(img, (int)px, (int)py), want, 1);
    ASSERT_RGB(kb_cv_image_pixel(img, bx, r->bar_y + 2), kb_render_stress_colormap(1), 6);
    kb_renderer_destroy(&r);
    kb_cv_image_destroy(&img);
    kb_cv_image_destroy(&ins);
    assert_int_equal(kb_alloc_live(), live);
}

/* The yield stress comes from the study text's materials.pe_yield_stress_MPa. */
static void test_yield_from_study(void **state)
{
    (void)state;
    KB_ASSERT_NEAR(kb__yield_stress_from_study("materials:\n  pe_yield_stress_MPa: 14\n"), 14, 0);
    KB_ASSERT_NEAR(kb__yield_stress_from_study("materials:\n  pe_yield_stress_MPa: 22.5   # MPa\n"), 22.5, 0);
    KB_ASSERT_NEAR(kb__yield_stress_from_study("pe_yield_stress_MPa : 30\n"), 30, 0);
    /* absent, commented out, another key, not a positive number: the 25 MPa default */
    KB_ASSERT_NEAR(kb__yield_stress_from_study(NULL), 25, 0);
    KB_ASSERT_NEAR(kb__yield_stress_from_study("name: x\n"), 25, 0);
    KB_ASSERT_NEAR(kb__yield_stress_from_study("# pe_yield_stress_MPa: 30\n"), 25, 0);
    KB_ASSERT_NEAR(kb__yield_stress_from_study("  my_pe_yield_stress_MPa: 30\n"), 25, 0);
    KB_ASSERT_NEAR(kb__yield_stress_from_study("  pe_yield_stress_MPa: -3\n"), 25, 0);
    KB_ASSERT_NEAR(kb__yield_stress_from_study("  pe_yield_stress_MPa: soft\n"), 25, 0);
    /* a deformable run without the key: 25 MPa, above its 16 MPa scale */
    kb_error err = {0};
    char dir[600];
    fixture_path(dir, sizeof dir, "deformable-default");
    fixture_opts f = {2, 1, 1, 0, PRESSURE_UNIFORM, 10, 12, NULL, 0, 0};
    assert_int_equal(write_fixture(dir, &f), 0);
    kb_render_desc d = {.width = 320, .height = 240, .views = KB_VIEW_BIT(KB_VIEW_VONMISES)};
    kb_renderer *r = NULL;
    KB_ASSERT_OK(kb_renderer_create(dir, &d, &r, &err), &err);
    KB_ASSERT_NEAR(kb_renderer_yield_stress(r), KB__DEFAULT_YIELD_MPA, 0);
    KB_ASSERT_NEAR(kb_renderer_von_mises_scale(r), 12, 1e-5); /* no step 4: the peak is 12 */
    kb_renderer_destroy(&r);
}

/* vonmises of a rigid run is an input error naming the view; "all" leaves it out. */
static void test_von_mises_rigid(void **state)
{
    (void)state;
    kb_error err = {0};
    char dir[600];
    fixture_path(dir, sizeof dir, "uniform");
    kb_render_desc d = {.width = 320, .height = 240, .quiet_progress = 1};
    kb_renderer *r = NULL;
    d.views = KB_VIEW_BIT(KB_VIEW_VONMISES);
    KB_ASSERT_STATUS(kb_renderer_create(dir, &d, &r, &err), KB_EINPUT, &err);
    assert_null(r);
    KB_ASSERT_CONTAINS(err.message, "'vonmises'");
    KB_ASSERT_CONTAINS(err.message, "rigid");
    KB_ASSERT_CONTAINS(err.message, "solver.mode: deformable");
    /* also together with views the run has, and through kb_render_run (nothing written) */
    kb_error_clear(&err);
    d.views |= KB_VIEW_BIT(KB_VIEW_INSERT);
    KB_ASSERT_STATUS(kb_render_run(dir, &d, NULL, &err), KB_EINPUT, &err);
    KB_ASSERT_CONTAINS(err.message, "rigid");
    assert_int_equal(count_entries(dir, "render.tmp"), 0);
    unsigned mask = 1;
    KB_ASSERT_OK(kb_render_parse_views("all", &mask, &err), &err);
    d.views = mask;
    KB_ASSERT_OK(kb_renderer_create(dir, &d, &r, &err), &err);
    assert_int_equal(kb_renderer_views(r), KB_VIEW_ALL & ~KB_VIEW_BIT(KB_VIEW_VONMISES));
    KB_ASSERT_NEAR(kb_renderer_von_mises_scale(r), 0, 0);
    kb_renderer_destroy(&r);
}

/* The whole run of a deformable state: five videos, vonmises.mp4 with a
 * frame per step, its key frames (pixels as drawn) and manifest lines. */
static void test_von_mises_video(void **state)
{
    (void)state;
    kb_error err = {0};
    char dir[600], path[800];
    fixture_path(dir, sizeof dir, "deformable");
    kb_render_desc d = {.width = 320, .height = 240, .fps = 10, .stride = 1, .quiet_progress = 1};
    kb_render_summary sum;
    KB_ASSERT_OK(kb_render_run(dir, &d, &sum, &err), &err);
    assert_int_equal(sum.views, KB_VIEW_ALL);
    assert_int_equal(sum.n_videos, 5);
    assert_int_equal(sum.frames_per_view, 6);
    assert_int_equal(sum.n_keyframes, 5 * 3);
    KB_ASSERT_NEAR(sum.von_mises_scale_MPa, 16, 1e-5);
    KB_ASSERT_NEAR(sum.yield_stress_MPa, 14, 0);
    snprintf(path, sizeof path, "%s/render/vonmises.mp4", dir);
    char codec[16];
    int w, h, n;
    assert_int_equal(probe(path, codec, &w, &h, &n), 0);
    assert_string_equal(codec, "h264");
    assert_int_equal(w, 320);
    assert_int_equal(h, 240);
    assert_int_equal(n, 6);
    /* the peak_tf key frame is step 2 (von Mises 12 of 16): plasma(0.75) at the insert centre */
    kb_renderer *r = NULL;
    KB_ASSERT_OK(kb_renderer_create(dir, &d, &r, &err), &err);
    double px, py;
    KB_ASSERT_OK(kb_renderer_project(r, KB_VIEW_VONMISES, 0, KB_BODY_INSERT, 2, (double[3]){0, 0, 0}, &px, &py, &err), &err);
    kb_renderer_destroy(&r);
    kb_cv_image *img = NULL;
    snprintf(path, sizeof path, "%s/render/keyframe_vonmises_peak_tf.png", dir);
    KB_ASSERT_OK(kb_cv_image_read(path, &img, &err), &err);
    ASSERT_RGB(kb_cv_image_pixel(img, (int)px, (int)py), kb_render_stress_colormap(0.75), 1);
    kb_cv_image_destroy(&img);
    snprintf(path, sizeof path, "%s/render/manifest.csv", dir);
    char *text = NULL;
    KB_ASSERT_OK(kb_read_file(path, &text, NULL, &err), &err);
    KB_ASSERT_CONTAINS(text, "video,overview,,,,render/overview.mp4\nvideo,vonmises,,,,render/vonmises.mp4\n");
    KB_ASSERT_CONTAINS(text, "keyframe,vonmises,peak_pf,3,30,render/keyframe_vonmises_peak_pf.png\n");
    KB_ASSERT_CONTAINS(text, "keyframe,vonmises,peak_tf,2,20,render/keyframe_vonmises_peak_tf.png\n");
    KB_ASSERT_CONTAINS(text, "keyframe,vonmises,max_flexion,5,60,render/keyframe_vonmises_max_flexion.png\n");
    kb_free(text);
}

/* The command line: exit codes and messages. */
static int run_cli(const char *args, const char *env, char *out, size_t n)
{
    char cmd[4200];
    snprintf(cmd, sizeof cmd, "%s '%s' %s 2>&1", env ? env : "", kneebench_exe, args);
    FILE *p = popen(cmd, "r");
    if (!p)
        return -1;
    size_t k = fread(out, 1, n - 1, p);
    out[k] = '\0';
    int st = pclose(p);
    return WIFEXITED(st) ? WEXITSTATUS(st) : -1;
}

/* A real run with a tray mesh (slow-ish: builds the parametric implant and
 * solves 40 steps, about 6-10 s): `kneebench run` with design.tray (a box
 * 88 x 52 x 3 mm, wider than the 72 x 48 mm insert, in a file next to the
 * study, moved 10 mm down by its pose) stores it as /mesh/tray in T with the
 * pose applied, and the overview has the tray's grey-blue on its front face
 * outside the insert's footprint. */
static void test_tray_run(void **state)
{
    (void)state;
    if (!kneebench_exe) {
        skip();
        return;
    }
    char dir[600], path[700], args[2000], out[8192];
    fixture_path(dir, sizeof dir, "tray_run");
    kb_error err = {0};
    KB_ASSERT_OK(kb_mkdir_p(dir, &err), &err);
    snprintf(path, sizeof path, "%s/tray.stl", dir);
    FILE *f = fopen(path, "w");
    assert_non_null(f);
    const double lo[3] = {-44, -26, -2}, hi[3] = {44, 26, 1};
    /* corner c: x = hi if c & 1, y if c & 2, z if c & 4; quads wound outwards */
    static const int quads[6][4] = {{0, 2, 3, 1}, {4, 5, 7, 6}, {0, 1, 5, 4},
                                    {2, 6, 7, 3}, {0, 4, 6, 2}, {1, 3, 7, 5}};
    fprintf(f, "solid tray\n");
    for (int q = 0; q < 6; q++)
        for (int t = 0; t < 2; t++) {
            int c3[3] = {quads[q][0], quads[q][1 + t], quads[q][2 + t]};
            fprintf(f, " facet normal 0 0 0\n  outer loop\n");
            for (int k = 0; k < 3; k++)
                fprintf(f, "   vertex %g %g %g\n", c3[k] & 1 ? hi[0] : lo[0], c3[k] & 2 ? hi[1] : lo[1],
                        c3[k] & 4 ? hi[2] : lo[2]);
            fprintf(f, "  endloop\n endfacet\n");
        }
    fprintf(f, "endsolid tray\n");
    fclose(f);
    snprintf(path, sizeof path, "%s/study.yaml", dir);
    f = fopen(path, "w");
    assert_non_null(f);
    fprintf(f, "name: tray-run\ndesign:\n  tray:\n    file: tray.stl\n    translation_mm: [0, 0, -10]\n"
               "loads:\n  steps: 40\n");
    fclose(f);
    snprintf(args, sizeof args, "run '%s' --cycle kneebend --out '%s/out' --no-render -q", path, dir);
    int rc = run_cli(args, NULL, out, sizeof out);
    if (rc != 0)
        print_error("%s\n", out);
    assert_int_equal(rc, 0);
    snprintf(path, sizeof path, "%s/out/kneebend", dir);
    kb_state_reader *rd = NULL;
    KB_ASSERT_OK(kb_state_reader_open(path, &rd, &err), &err);
    const kb_state_mesh *tray = &kb_state_reader_info(rd)->tray;
    assert_int_equal(tray->n_vertices, 8);
    assert_int_equal(tray->n_triangles, 12);
    double zlo = 1e9, zhi = -1e9, xhi = -1e9;
    for (size_t i = 0; i < tray->n_vertices; i++) {
        zlo = fmin(zlo, tray->vertices[3 * i + 2]);
        zhi = fmax(zhi, tray->vertices[3 * i + 2]);
        xhi = fmax(xhi, tray->vertices[3 * i]);
    }
    KB_ASSERT_NEAR(zlo, -12, 1e-9);
    KB_ASSERT_NEAR(zhi, -9, 1e-9);
    KB_ASSERT_NEAR(xhi, 44, 1e-9);
    kb_state_reader_destroy(&rd);

    kb_render_desc d = {.width = 640, .height = 360, .views = KB_VIEW_BIT(KB_VIEW_OVERVIEW)};
    kb_renderer *r = NULL;
    KB_ASSERT_OK(kb_renderer_create(path, &d, &r, &err), &err);
    kb_cv_image *img = NULL;
    KB_ASSERT_OK(kb_cv_image_create(640, 360, (kb_rgb){0, 0, 0}, &img, &err), &err);
    KB_ASSERT_OK(kb_renderer_draw(r, KB_VIEW_OVERVIEW, 0, img, &err), &err);
    double p[3] = {41, 26, -10.5}, px, py; /* the tray's front face, lateral of the insert */
    KB_ASSERT_OK(kb_renderer_project(r, KB_VIEW_OVERVIEW, 0, KB_BODY_INSERT, 0, p, &px, &py, &err), &err);
    kb_rgb c = kb_cv_image_pixel(img, (int)lround(px), (int)lround(py));
    print_message("tray front face at (%.1f, %.1f): %d %d %d\n", px, py, c.r, c.g, c.b);
    assert_true(tray_grey(c));
    kb_cv_image_destroy(&img);
    kb_renderer_destroy(&r);
}

static void test_command_line(void **state)
{
    (void)state;
    if (!kneebench_exe) {
        skip();
        return;
    }
    char dir[600], args[1200], out[8192];
    fixture_path(dir, sizeof dir, "nopatella");
    snprintf(args, sizeof args, "render '%s' --size 320x240 --views insert --every 1 --fps 12 --pressure-scale 20", dir);
    int rc = run_cli(args, NULL, out, sizeof out);
    if (rc != 0)
        print_error("%s\n", out);
    assert_int_equal(rc, 0);
    KB_ASSERT_CONTAINS(out, "1 video (h264, 3 frames each)");

    rc = run_cli(args, "GALLIUM_DRIVER=zink", out, sizeof out);
    assert_int_equal(rc, 2);
    KB_ASSERT_CONTAINS(out, "GALLIUM_DRIVER=zink");

    snprintf(args, sizeof args, "render '%s/missing-run'", root);
    assert_int_equal(run_cli(args, NULL, out, sizeof out), 2);
    KB_ASSERT_CONTAINS(out, "missing-run");

    snprintf(args, sizeof args, "render '%s' --size 3x", dir);
    assert_int_equal(run_cli(args, NULL, out, sizeof out), 2);
    KB_ASSERT_CONTAINS(out, "--size");
    snprintf(args, sizeof args, "render '%s' --views knee", dir);
    assert_int_equal(run_cli(args, NULL, out, sizeof out), 2);
    KB_ASSERT_CONTAINS(out, "knee");
    snprintf(args, sizeof args, "render '%s' --font /no/such.ttf", dir);
    assert_int_equal(run_cli(args, NULL, out, sizeof out), 2);
    KB_ASSERT_CONTAINS(out, "/no/such.ttf");
    snprintf(args, sizeof args, "render '%s' --views vonmises", dir);
    assert_int_equal(run_cli(args, NULL, out, sizeof out), 2);
    KB_ASSERT_CONTAINS(out, "'vonmises'");
    KB_ASSERT_CONTAINS(out, "rigid");
    assert_int_equal(run_cli("render --help", NULL, out, sizeof out), 0);
    KB_ASSERT_CONTAINS(out, "vonmises");
    KB_ASSERT_CONTAINS(out, "--pressure-scale MPa");
    KB_ASSERT_CONTAINS(out, "frames per second");
}

/* manifest.csv rows (render and render --compare write through
 * kb__manifest_row): the old layout byte for byte, and a tag or path with a
 * comma or quote reads back unchanged. */
static void test_manifest_rows(void **state)
{
    (void)state;
    char path[] = "/tmp/kb_test_manifest_XXXXXX";
    int fd = mkstemp(path);
    assert_true(fd >= 0);
    FILE *f = fdopen(fd, "w");
    kb_csv_writer w;
    kb_csv_writer_init(&w, f);
    kb_error err = {0};
    KB_ASSERT_OK(kb__manifest_header(&w, path, &err), &err);
    KB_ASSERT_OK(kb__manifest_row(&w, "video", "overview", NULL, -1, NAN, "render/overview.mp4",
                                  path, &err), &err);
    KB_ASSERT_OK(kb__manifest_row(&w, "keyframe", "overview", "peak_tf", 12, 61.2345678,
                                  "render/k.png", path, &err), &err);
    KB_ASSERT_OK(kb__manifest_row(&w, "keyframe", "top", "a,\"b\"", 3, 0.5, "x,y.png", path, &err),
                 &err);
    fclose(f);
    char *text = NULL;
    size_t len = 0;
    KB_ASSERT_OK(kb_read_file(path, &text, &len, &err), &err);
    assert_string_equal(text, "kind,view,tag,step,flexion_deg,path\n"
                              "video,overview,,,,render/overview.mp4\n"
                              "keyframe,overview,peak_tf,12,61.2346,render/k.png\n"
                              "keyframe,top,\"a,\"\"b\"\"\",3,0.5,\"x,y.png\"\n");
    kb_free(text);
    kb_csv_reader *r = NULL;
    KB_ASSERT_OK(kb_csv_open(path, NULL, &r, &err), &err);
    int kind;
    for (int i = 0; i < 4; i++)
        KB_ASSERT_OK(kb_csv_next(r, &kind, &err), &err);
    assert_int_equal(kb_csv_n_fields(r), 6);
    assert_string_equal(kb_csv_field(r, 2), "a,\"b\"");
    assert_string_equal(kb_csv_field(r, 5), "x,y.png");
    kb_csv_close(&r);
    unlink(path);
}

int main(int argc, char **argv)
{
    if (argc > 1)
        kneebench_exe = argv[1];
    if (getenv("KB_TEST_FILTER")) /* e.g. KB_TEST_FILTER='test_sliver*': some of the tests */
        cmocka_set_test_filter(getenv("KB_TEST_FILTER"));
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_uniform_pressure_colour),
        cmocka_unit_test(test_pressure_on_the_right_faces),
        cmocka_unit_test(test_patella_moves),
        cmocka_unit_test(test_every_view_draws),
        cmocka_unit_test(test_overview_follows_flexion),
        cmocka_unit_test(test_decimation_keeps_shell_sides),
        cmocka_unit_test(test_closed_outward),
        cmocka_unit_test(test_videos_and_manifest),
        cmocka_unit_test(test_manifest_rows),
        cmocka_unit_test(test_incomplete_and_no_patella),
        cmocka_unit_test(test_von_mises_view),
        cmocka_unit_test(test_yield_from_study),
        cmocka_unit_test(test_von_mises_rigid),
        cmocka_unit_test(test_von_mises_video),
        cmocka_unit_test(test_failures),
        cmocka_unit_test(test_thread_start_failure),
        cmocka_unit_test(test_hertz_iso_lines),
        cmocka_unit_test(test_sliver_outline),
        cmocka_unit_test(test_compare),
        cmocka_unit_test(test_montage),
        cmocka_unit_test(test_button_scale_is_its_own),
        cmocka_unit_test(test_command_line),
        cmocka_unit_test(test_tray_run),
    };
    return cmocka_run_group_tests(tests, setup, teardown);
}
