/* test_state.c - the state file: write a small run and read it back field by
 * field, interrupted runs, timeseries.csv, state.xdmf, bad input files. */
#define _XOPEN_SOURCE 700
#include "kb_test.h"

#include <fcntl.h>
#include <stdlib.h>
#include <sys/stat.h>
#include <unistd.h>

#include <hdf5.h>

#include "kb_csv.h"
#include "kb_error.h"
#include "kb_state.h"
#include "kb_util.h"

/* ------------------------------------------------------------ fixtures */

static const double femur_v[] = {0, 0, 0, 10, 0, 0, 0, 10, 0, 0, 0, 10};
static const int32_t femur_tri[] = {0, 1, 2, 0, 1, 3, 0, 2, 3, 1, 2, 3};
static const double insert_v[] = {-20, -20, 0, 20, -20, 0, 20, 20, 0, -20, 20, 0, 0, 0, -5};
static const int32_t insert_tri[] = {0, 1, 2, 0, 2, 3, 0, 1, 4, 1, 2, 4};
static const int32_t insert_faces[] = {1, 0}; /* not in triangle order on purpose */
static const double patella_v[] = {0, 0, 0, 5, 0, 0, 0, 5, 0};
static const int32_t patella_tri[] = {0, 1, 2};
static const int32_t patella_faces[] = {0};
#define N_INSERT_FACES 2
#define N_PATELLA_FACES 1
#define N_ROWS 5

static const char *const required_header =
    "step,time_s,cycle_pct,flexion_deg,converged,iterations,residual,F_tf_x_N,F_tf_y_N,F_tf_z_N,"
    "F_tf_medial_N,F_tf_lateral_N,FB_x_N,FB_y_N,FB_z_N,M_x_Nm,M_y_Nm,M_z_Nm,Mref_x_Nm,Mref_y_Nm,"
    "Mref_z_Nm,F_pf_N,rollback_lowest_medial_mm,rollback_lowest_lateral_mm,femoral_rotation_deg,"
    "tibia_x_mm,tibia_y_mm,"
    "tibia_z_mm,patella_flexion_deg,patella_spin_deg,patella_tilt_deg,patella_shift_mm,"
    "F_patellar_tendon_N,F_quadriceps_N,F_mcl_N,F_lcl_N,Fr_x_N,Fr_y_N,Fr_z_N,area_medial_mm2,"
    "area_lateral_mm2,area_pf_mm2,p_max_medial_MPa,p_max_lateral_MPa,p_max_pf_MPa";

static int xdmf_every = 0; /* kb_run_info.xdmf_every of the runs written */
static int with_tray = 0;  /* 1: the runs written have a tray mesh (the insert's shape) */

static kb_run_info make_info(int with_patella)
{
    kb_run_info in = {0};
    in.xdmf_every = xdmf_every;
    in.program_version = "0.1.0-test";
    in.git_revision = "abc123def456";
    in.study_name = "unit study";
    in.study_text = "name: unit study\nfriction: 0.04\n";
    in.cycle_name = "level walking";
    in.load_source = "built-in synthetic";
    in.load_hash = 0x0123456789abcdefULL;
    in.synthetic = 1;
    in.with_patella = with_patella;
    in.body_weight_N = 750.5;
    in.n_steps = N_ROWS - 1;
    in.mesh[KB_BODY_FEMUR] = (kb_state_mesh){4, 4, femur_v, femur_tri};
    in.mesh[KB_BODY_INSERT] = (kb_state_mesh){5, 4, insert_v, insert_tri};
    in.n_insert_faces = N_INSERT_FACES;
    in.insert_faces = insert_faces;
    if (with_tray)
        in.tray = (kb_state_mesh){5, 4, insert_v, insert_tri};
    if (with_patella) {
        in.mesh[KB_BODY_PATELLA] = (kb_state_mesh){3, 1, patella_v, patella_tri};
        in.n_patella_faces = N_PATELLA_FACES;
        in.patella_faces = patella_faces;
    }
    return in;
}

/* Every double field of kb_step_state with its length. */
#define STEP_DOUBLES(X)                                                                    \
    X(time_s, 1) X(cycle_pct, 1) X(flexion_deg, 1) X(residual, 1) X(unknowns, 12)           \
    X(femur_R, 9) X(femur_t, 3) X(patella_R, 9) X(patella_t, 3)                             \
    X(ap_flexion_axis_mm, 1) X(rollback_lowest_medial_mm, 1) X(rollback_lowest_lateral_mm, 1) \
    X(femoral_rotation_deg, 1) X(tibial_rotation_deg, 1) X(varus_valgus_deg, 1) X(tibia_mm, 3) \
    X(patella_flexion_deg, 1) X(patella_spin_deg, 1) X(patella_tilt_deg, 1)                 \
    X(patella_shift_mm, 1) X(patella_flexion_change_deg, 1) X(patella_spin_change_deg, 1)   \
    X(patella_tilt_change_deg, 1) X(patella_shift_change_mm, 1) X(F_tf, 3) X(F_tf_medial, 3) X(F_tf_lateral, 3) X(FB, 3) X(M, 3) \
    X(Mref, 3) X(F_pf, 3) X(F_patellar_tendon, 1) X(F_quadriceps, 1) X(F_mcl, 1)            \
    X(F_lcl, 1) X(Fr, 3) X(FG, 1) X(reaction_moment_tibia_Nm, 3)                            \
    X(reaction_flexion_moment_Nm, 1) X(area_mm2, 3) X(p_max_MPa, 3) X(p_mean_MPa, 3)        \
    X(cop_mm, 9)

static const int reasons[N_ROWS] = {KB_STEP_CONVERGED, KB_STEP_NOT_SOLVED,
                                    KB_STEP_MAX_ITERATIONS, KB_STEP_DIVERGED, KB_STEP_SINGULAR};

/* Distinct values that need all 17 digits, different in every field and step. */
static double value(int step, int k)
{
    return (step + 1) * 1000.0 + k + 1.0 / (k + 3) - (k % 2 ? 2000.0 : 0.0);
}

static float insert_p(int step, int f) { return 10.0f * step + f + 0.25f; }
static float patella_p(int step, int f) { return 3.0f * step + f + 0.125f; }

typedef struct step_data {
    kb_step_state s;
    float insert[N_INSERT_FACES], patella[N_PATELLA_FACES];
} step_data;

/* The insert volume of a deformable run: two hexahedra side by side (a
 * 2 x 1 x 1 block of 12 nodes, VTK order). */
static const double volume_nodes[] = {0, 0, 0, 1, 0, 0, 1, 1, 0, 0, 1, 0, 0, 0, 1, 1, 0, 1,
                                      1, 1, 1, 0, 1, 1, 2, 0, 0, 2, 1, 0, 2, 0, 1, 2, 1, 1};
static const int32_t volume_hexahedra[] = {0, 1, 2, 3, 4, 5, 6, 7, 1, 8, 9, 2, 5, 10, 11, 6};
#define N_VOLUME_NODES 12
#define N_VOLUME_ELEMENTS 2
static float face_vm(int step, int f) { return 20.0f * step + f + 0.5f; }
static float face_eqps(int step, int f) { return 0.001f * step * (f + 1); }
static float volume_u(int step, int k) { return 0.01f * step + 0.001f * k; }
static float volume_vm(int step, int e) { return 7.0f * step + e; }

static void fill_step(step_data *d, int i, int with_patella);

/* Writes a deformable run of N_ROWS steps with snapshot stride 2 (steps 0,
 * 2, 4); step 1 passes no von Mises field (zeros on read). */
static void write_deformable_run(const char *dir)
{
    kb_error err = {0};
    kb_run_info info = make_info(1);
    info.xdmf_every = 2;
    info.insert_volume = (kb_state_volume){N_VOLUME_NODES, N_VOLUME_ELEMENTS, volume_nodes,
                                           volume_hexahedra};
    kb_state_writer *w = NULL;
    KB_ASSERT_OK(kb_state_writer_create(dir, &info, &w, &err), &err);
    for (int i = 0; i < N_ROWS; i++) {
        step_data d;
        fill_step(&d, i, 1);
        float vm[N_INSERT_FACES], eq[N_INSERT_FACES], u[3 * N_VOLUME_NODES];
        float evm[N_VOLUME_ELEMENTS], eeq[N_VOLUME_ELEMENTS];
        for (int f = 0; f < N_INSERT_FACES; f++) {
            vm[f] = face_vm(i, f);
            eq[f] = face_eqps(i, f);
        }
        for (int k = 0; k < 3 * N_VOLUME_NODES; k++)
            u[k] = volume_u(i, k);
        for (int e = 0; e < N_VOLUME_ELEMENTS; e++) {
            evm[e] = volume_vm(i, e);
            eeq[e] = 0.5f * e;
        }
        d.s.insert_von_mises_MPa = i == 1 ? NULL : vm;
        d.s.insert_eqps = eq;
        d.s.volume_displacement_mm = u;
        d.s.volume_von_mises_MPa = evm;
        d.s.volume_eqps = eeq;
        KB_ASSERT_OK(kb_state_writer_append(w, &d.s, &err), &err);
    }
    KB_ASSERT_OK(kb_state_writer_finish(w, 1, 3.0, &err), &err);
    kb_state_writer_destroy(&w);
}

/* Step 3 passes no patella field: it must read back as zeros. */
static void fill_step(step_data *d, int i, int with_patella)
{
    memset(d, 0, sizeof *d);
    kb_step_state *s = &d->s;
    s->step = i;
    s->reason = reasons[i % N_ROWS];
    s->iterations = 10 + i;
    s->tendon_clamped = i % 2;
    s->relaxed = (i + 1) % 2;
    int k = 0;
#define FILL(name, n)                                              \
    for (int j = 0; j < (n); j++)                                  \
        ((double *)(void *)&s->name)[j] = value(i, k++);
    STEP_DOUBLES(FILL)
#undef FILL
    for (int f = 0; f < N_INSERT_FACES; f++)
        d->insert[f] = insert_p(i, f);
    for (int f = 0; f < N_PATELLA_FACES; f++)
        d->patella[f] = patella_p(i, f);
    s->insert_pressure_MPa = d->insert;
    s->patella_pressure_MPa = (i == 3 || !with_patella) ? NULL : d->patella;
}

static void expect_step_equal(const kb_step_state *got, const kb_step_state *want, int with_patella)
{
    assert_int_equal(got->step, want->step);
    assert_int_equal(got->reason, want->reason);
    assert_int_equal(got->iterations, want->iterations);
    assert_int_equal(got->tendon_clamped, want->tendon_clamped);
    assert_int_equal(got->relaxed, want->relaxed);
#define SAME(name, n)                                                                  \
    for (int j = 0; j < (n); j++) {                                                    \
        double g = ((const double *)(const void *)&got->name)[j];                      \
        double w = ((const double *)(const void *)&want->name)[j];                     \
        if (g != w) {                                                                  \
            print_error("step %d %s[%d] = %.17g, expected %.17g\n", want->step, #name, j, g, w); \
            fail();                                                                    \
        }                                                                              \
    }
    STEP_DOUBLES(SAME)
#undef SAME
    assert_non_null(got->insert_pressure_MPa);
    for (int f = 0; f < N_INSERT_FACES; f++)
        KB_ASSERT_NEAR(got->insert_pressure_MPa[f], insert_p(want->step, f), 1e-6);
    if (!with_patella) {
        assert_null(got->patella_pressure_MPa);
        return;
    }
    assert_non_null(got->patella_pressure_MPa);
    for (int f = 0; f < N_PATELLA_FACES; f++)
        KB_ASSERT_NEAR(got->patella_pressure_MPa[f], want->step == 3 ? 0.0f : patella_p(want->step, f),
                       1e-6);
}

static void make_dir(char *buf, size_t size)
{
    snprintf(buf, size, "/tmp/kb_test_state_XXXXXX");
    assert_non_null(mkdtemp(buf));
}

static void remove_dir(const char *dir)
{
    kb_error err = {0};
    KB_ASSERT_OK(kb_remove_tree(dir, &err), &err);
}

/* Writes n_append steps of a run; finishes it when finish is set. */
static void write_run(const char *dir, int with_patella, int n_append, int finish)
{
    kb_error err = {0};
    kb_run_info info = make_info(with_patella);
    kb_state_writer *w = NULL;
    KB_ASSERT_OK(kb_state_writer_create(dir, &info, &w, &err), &err);
    for (int i = 0; i < n_append; i++) {
        step_data d;
        fill_step(&d, i, with_patella);
        KB_ASSERT_OK(kb_state_writer_append(w, &d.s, &err), &err);
    }
    if (finish)
        KB_ASSERT_OK(kb_state_writer_finish(w, 1, 12.5, &err), &err);
    kb_state_writer_destroy(&w);
    assert_null(w);
    kb_state_writer_destroy(&w); /* NULL is fine */
}

static void expect_no_open_hdf5_objects(void)
{
    assert_int_equal(H5Fget_obj_count(H5F_OBJ_ALL, H5F_OBJ_ALL), 0);
}

static void expect_mesh_equal(const kb_state_mesh *got, const kb_state_mesh *want)
{
    assert_int_equal(got->n_vertices, want->n_vertices);
    assert_int_equal(got->n_triangles, want->n_triangles);
    if (want->n_vertices)
        assert_memory_equal(got->vertices, want->vertices, 3 * want->n_vertices * sizeof(double));
    if (want->n_triangles)
        assert_memory_equal(got->triangles, want->triangles, 3 * want->n_triangles * sizeof(int32_t));
}

static void expect_info_equal(const kb_run_info *got, const kb_run_info *want)
{
    assert_string_equal(got->program_version, want->program_version);
    assert_string_equal(got->git_revision, want->git_revision);
    assert_string_equal(got->study_name, want->study_name);
    assert_string_equal(got->study_text, want->study_text);
    assert_string_equal(got->cycle_name, want->cycle_name);
    assert_string_equal(got->load_source, want->load_source);
    assert_true(got->load_hash == want->load_hash);
    assert_int_equal(got->synthetic, want->synthetic);
    assert_int_equal(got->with_patella, want->with_patella);
    assert_true(got->body_weight_N == want->body_weight_N);
    assert_int_equal(got->n_steps, want->n_steps);
    for (int b = 0; b < KB_BODY_COUNT; b++)
        expect_mesh_equal(&got->mesh[b], &want->mesh[b]);
    assert_int_equal(got->n_insert_faces, want->n_insert_faces);
    assert_memory_equal(got->insert_faces, want->insert_faces, want->n_insert_faces * sizeof(int32_t));
    assert_int_equal(got->n_patella_faces, want->n_patella_faces);
    if (want->n_patella_faces)
        assert_memory_equal(got->patella_faces, want->patella_faces,
                            want->n_patella_faces * sizeof(int32_t));
}

/* ------------------------------------------------------------ round trip */

static void round_trip(int with_patella)
{
    long live = kb_alloc_live();
    char dir[64];
    make_dir(dir, sizeof dir);
    write_run(dir, with_patella, N_ROWS, 1);

    kb_error err = {0};
    kb_state_reader *r = NULL;
    KB_ASSERT_OK(kb_state_reader_open(dir, &r, &err), &err);
    kb_run_info want = make_info(with_patella);
    expect_info_equal(kb_state_reader_info(r), &want);
    assert_int_equal(kb_state_reader_steps(r), N_ROWS);
    assert_int_equal(kb_state_reader_complete(r), 1);
    assert_true(kb_state_reader_wall_time(r) == 12.5);
    for (int i = N_ROWS - 1; i >= 0; i--) { /* any order */
        step_data d;
        kb_step_state got;
        fill_step(&d, i, with_patella);
        KB_ASSERT_OK(kb_state_reader_read_step(r, i, &got, &err), &err);
        expect_step_equal(&got, &d.s, with_patella);
    }
    /* the bulk read gives the same per-step quantities, without fields */
    kb_step_state bulk[N_ROWS - 1];
    KB_ASSERT_OK(kb_state_reader_read_steps(r, 1, N_ROWS - 1, bulk, &err), &err);
    for (int i = 1; i < N_ROWS; i++) {
        step_data d;
        fill_step(&d, i, with_patella);
        kb_step_state *b = &bulk[i - 1];
        assert_null(b->insert_pressure_MPa);
        assert_null(b->patella_pressure_MPa);
        b->insert_pressure_MPa = d.s.insert_pressure_MPa; /* compare the rest */
        kb_step_state one;
        KB_ASSERT_OK(kb_state_reader_read_step(r, i, &one, &err), &err);
        b->insert_pressure_MPa = one.insert_pressure_MPa;
        b->patella_pressure_MPa = one.patella_pressure_MPa;
        expect_step_equal(b, &d.s, with_patella);
    }
    KB_ASSERT_STATUS(kb_state_reader_read_steps(r, 2, N_ROWS - 1, bulk, &err), KB_EINPUT, &err);
    KB_ASSERT_CONTAINS(err.message, "steps 2..5 out of range");
    kb_error_clear(&err);
    kb_step_state got;
    KB_ASSERT_STATUS(kb_state_reader_read_step(r, N_ROWS, &got, &err), KB_EINPUT, &err);
    KB_ASSERT_CONTAINS(err.message, "step 5 out of range");
    KB_ASSERT_CONTAINS(err.message, dir);
    kb_state_reader_destroy(&r);
    assert_null(r);
    kb_state_reader_destroy(&r);
    expect_no_open_hdf5_objects();
    remove_dir(dir);
    assert_int_equal(kb_alloc_live(), live);
}

static void test_round_trip(void **state)
{
    (void)state;
    round_trip(1);
}

static void test_round_trip_without_patella(void **state)
{
    (void)state;
    round_trip(0);
}

/* Reading by file path gives the same as by directory, and the root
 * attributes carry the provenance as documented. */
static void test_root_attributes(void **state)
{
    (void)state;
    char dir[64], path[128], text[128];
    make_dir(dir, sizeof dir);
    write_run(dir, 1, N_ROWS, 1);
    snprintf(path, sizeof path, "%s/state.h5", dir);
    hid_t f = H5Fopen(path, H5F_ACC_RDONLY, H5P_DEFAULT);
    assert_true(f >= 0);
    hid_t a = H5Aopen(f, "load_hash", H5P_DEFAULT), t = H5Aget_type(a);
    assert_int_equal(H5Tget_size(t), 17);
    H5Aread(a, t, text);
    assert_string_equal(text, "0123456789abcdef");
    H5Tclose(t);
    H5Aclose(a);
    a = H5Aopen(f, "notice", H5P_DEFAULT);
    t = H5Aget_type(a);
    H5Aread(a, t, text);
    assert_string_equal(text, "SYNTHETIC stand-in loads shaped after published peaks, not measured data");
    H5Tclose(t);
    H5Aclose(a);
    hid_t d = H5Dopen2(f, "/steps/M", H5P_DEFAULT);
    a = H5Aopen(d, "units", H5P_DEFAULT);
    t = H5Aget_type(a);
    H5Aread(a, t, text);
    assert_string_equal(text, "Nm");
    H5Tclose(t);
    H5Aclose(a);
    H5Dclose(d);
    /* the pressure fields: one step per chunk, float32 */
    d = H5Dopen2(f, "/fields/insert_pressure", H5P_DEFAULT);
    hid_t dcpl = H5Dget_create_plist(d);
    hsize_t chunk[2];
    assert_int_equal(H5Pget_chunk(dcpl, 2, chunk), 2);
    assert_int_equal(chunk[0], 1);
    assert_int_equal(chunk[1], N_INSERT_FACES);
    assert_int_equal(H5Pget_nfilters(dcpl), 2);
    t = H5Dget_type(d);
    assert_true(H5Tequal(t, H5T_IEEE_F32LE) > 0);
    H5Tclose(t);
    H5Pclose(dcpl);
    H5Dclose(d);
    H5Fclose(f);

    kb_error err = {0};
    kb_state_reader *r = NULL;
    KB_ASSERT_OK(kb_state_reader_open(path, &r, &err), &err);
    assert_int_equal(kb_state_reader_steps(r), N_ROWS);
    kb_state_reader_destroy(&r);
    remove_dir(dir);
}

/* ------------------------------------------------------------ interrupted */

static void test_interrupted_run(void **state)
{
    (void)state;
    long live = kb_alloc_live();
    char dir[64], xdmf[128];
    make_dir(dir, sizeof dir);
    write_run(dir, 1, 3, 0); /* destroyed without finish after 3 of 5 rows */

    kb_error err = {0};
    kb_state_reader *r = NULL;
    KB_ASSERT_OK(kb_state_reader_open(dir, &r, &err), &err);
    assert_int_equal(kb_state_reader_complete(r), 0);
    assert_int_equal(kb_state_reader_steps(r), 3);
    assert_int_equal(kb_state_reader_info(r)->n_steps, N_ROWS - 1);
    for (int i = 0; i < 3; i++) {
        step_data d;
        kb_step_state got;
        fill_step(&d, i, 1);
        KB_ASSERT_OK(kb_state_reader_read_step(r, i, &got, &err), &err);
        expect_step_equal(&got, &d.s, 1);
    }
    kb_step_state got;
    KB_ASSERT_STATUS(kb_state_reader_read_step(r, 3, &got, &err), KB_EINPUT, &err);
    KB_ASSERT_CONTAINS(err.message, "3 steps written");
    kb_state_reader_destroy(&r);
    snprintf(xdmf, sizeof xdmf, "%s/state.xdmf", dir);
    assert_false(kb_path_exists(xdmf)); /* written at finish only */
    expect_no_open_hdf5_objects();
    remove_dir(dir);
    assert_int_equal(kb_alloc_live(), live);
}

static void test_writer_rejects_bad_input(void **state)
{
    (void)state;
    long live = kb_alloc_live();
    char dir[64], missing[128];
    make_dir(dir, sizeof dir);
    kb_error err = {0};
    kb_run_info info = make_info(1);
    kb_state_writer *w = NULL;

    snprintf(missing, sizeof missing, "%s/no/such/dir", dir);
    KB_ASSERT_STATUS(kb_state_writer_create(missing, &info, &w, &err), KB_EINPUT, &err);
    KB_ASSERT_CONTAINS(err.message, missing);
    assert_null(w);
    kb_error_clear(&err);

    int32_t bad_faces[] = {0, 4};
    info.insert_faces = bad_faces;
    KB_ASSERT_STATUS(kb_state_writer_create(dir, &info, &w, &err), KB_EINPUT, &err);
    KB_ASSERT_CONTAINS(err.message, "insert pressure face 1 is triangle 4, expected 0..3");
    kb_error_clear(&err);
    info.insert_faces = insert_faces;

    KB_ASSERT_OK(kb_state_writer_create(dir, &info, &w, &err), &err);
    step_data d;
    fill_step(&d, 1, 1);
    KB_ASSERT_STATUS(kb_state_writer_append(w, &d.s, &err), KB_EINPUT, &err);
    KB_ASSERT_CONTAINS(err.message, "step 1 appended, expected step 0");
    kb_error_clear(&err);
    for (int i = 0; i < N_ROWS; i++) {
        fill_step(&d, i, 1);
        KB_ASSERT_OK(kb_state_writer_append(w, &d.s, &err), &err);
    }
    fill_step(&d, N_ROWS, 1);
    KB_ASSERT_STATUS(kb_state_writer_append(w, &d.s, &err), KB_EINPUT, &err);
    KB_ASSERT_CONTAINS(err.message, "beyond the 4 planned steps");
    kb_error_clear(&err);
    KB_ASSERT_OK(kb_state_writer_finish(w, 0, 1.0, &err), &err);
    KB_ASSERT_STATUS(kb_state_writer_finish(w, 0, 1.0, &err), KB_EINPUT, &err);
    kb_state_writer_destroy(&w);
    expect_no_open_hdf5_objects();
    remove_dir(dir);
    assert_int_equal(kb_alloc_live(), live);
}

/* ------------------------------------------------------------ CSV */

static int column(char names[][64], int n, const char *name)
{
    for (int c = 0; c < n; c++)
        if (strcmp(names[c], name) == 0)
            return c;
    print_error("column %s not in timeseries.csv\n", name);
    fail();
    return -1;
}

static double norm3(const double *v) { return sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]); }

static void test_csv(void **state)
{
    (void)state;
    char dir[64], path[128];
    make_dir(dir, sizeof dir);
    write_run(dir, 1, N_ROWS, 1);
    snprintf(path, sizeof path, "%s/timeseries.csv", dir);
    kb_error err = {0};
    char *text = NULL;
    KB_ASSERT_OK(kb_read_file(path, &text, NULL, &err), &err);
    assert_true(text[0] == '#');
    KB_ASSERT_CONTAINS(text, "level walking");
    KB_ASSERT_CONTAINS(text, "unit study");
    KB_ASSERT_CONTAINS(text, "0.1.0-test");
    KB_ASSERT_CONTAINS(text, "SYNTHETIC stand-in loads");
    assert_int_equal(strncmp(strchr(text, '\n') + 1, required_header, strlen(required_header)), 0);
    assert_true(strchr(text, '\n')[1 + strlen(required_header)] == ',');
    kb_free(text);

    /* read back with the CSV module: one comment, the names, N_ROWS rows */
    kb_csv_reader *r = NULL;
    KB_ASSERT_OK(kb_csv_open(path, &(kb_csv_options){.comment = '#'}, &r, &err), &err);
    int kind, n_cols = 0, n_rows = 0;
    static char names[256][64], values[256][64];
    while (kb_csv_next(r, &kind, &err) == KB_OK && kind != KB_CSV_END) {
        if (kind == KB_CSV_COMMENT) {
            assert_int_equal(kb_csv_line(r), 1);
            continue;
        }
        assert_true(kb_csv_n_fields(r) <= 256);
        if (kb_csv_line(r) == 2) {
            n_cols = kb_csv_n_fields(r);
            for (int c = 0; c < n_cols; c++)
                snprintf(names[c], sizeof names[c], "%s", kb_csv_field(r, c));
            continue;
        }
        assert_int_equal(kb_csv_n_fields(r), n_cols);
        if (n_rows++ == 2) /* step 2 */
            for (int c = 0; c < n_cols; c++)
                snprintf(values[c], sizeof values[c], "%s", kb_csv_field(r, c));
    }
    assert_int_equal(err.status, KB_OK);
    assert_int_equal(n_rows, N_ROWS);
    kb_csv_close(&r);
    step_data d;
    fill_step(&d, 2, 1);
    const kb_step_state *s = &d.s;
    struct { const char *name; double want; } checks[] = {
        {"step", 2}, {"time_s", s->time_s}, {"converged", 0}, {"iterations", 12},
        {"residual", s->residual}, {"F_tf_z_N", s->F_tf[2]},
        {"F_tf_medial_N", norm3(s->F_tf_medial)}, {"F_tf_lateral_N", norm3(s->F_tf_lateral)},
        {"Mref_y_Nm", s->Mref[1]}, {"F_pf_N", norm3(s->F_pf)}, {"tibia_z_mm", s->tibia_mm[2]},
        {"patella_shift_mm", s->patella_shift_mm}, {"F_lcl_N", s->F_lcl}, {"Fr_x_N", s->Fr[0]},
        {"area_pf_mm2", s->area_mm2[2]}, {"p_max_pf_MPa", s->p_max_MPa[2]},
        {"p_mean_lateral_MPa", s->p_mean_MPa[1]}, {"cop_pf_z_mm", s->cop_mm[2][2]},
        {"cop_medial_y_mm", s->cop_mm[0][1]}, {"FG_N", s->FG}, {"tendon_clamped", 0}, {"relaxed", 1},
        {"varus_valgus_deg", s->varus_valgus_deg}, {"u_quadriceps_N", s->unknowns[11]},
        {"reaction_flexion_moment_Nm", s->reaction_flexion_moment_Nm},
    };
    for (size_t k = 0; k < sizeof checks / sizeof checks[0]; k++) {
        double got = NAN;
        assert_true(kb_csv_parse_double(values[column(names, n_cols, checks[k].name)], 0, &got));
        if (checks[k].want == 0)
            KB_ASSERT_NEAR(got, 0, 0);
        else
            KB_ASSERT_REL(got, checks[k].want, 1e-13);
    }
    assert_string_equal(values[column(names, n_cols, "reason")], "max-iterations");
    remove_dir(dir);
}

/* ------------------------------------------------------------ XDMF */

/* A small well-formedness check: tags nest and close, attributes are quoted. */
static void expect_well_formed(const char *xml)
{
    const char *stack[64];
    size_t len[64];
    int depth = 0, seen_root = 0;
    for (const char *p = strchr(xml, '<'); p; p = strchr(p, '<')) {
        const char *end = p + 1;
        for (char quote = 0; *end && (quote || *end != '>'); end++)
            if (*end == '"' || *end == '\'')
                quote = quote == *end ? 0 : quote ? quote : *end;
        assert_true(*end == '>');
        if (p[1] == '?' || p[1] == '!') {
            p = end;
            continue;
        }
        const char *name = p + (p[1] == '/' ? 2 : 1);
        size_t n = strcspn(name, " \t\n/>");
        if (p[1] == '/') {
            assert_true(depth > 0);
            depth--;
            assert_true(len[depth] == n && strncmp(stack[depth], name, n) == 0);
        } else if (end[-1] != '/') {
            assert_true(depth < 64);
            assert_true(depth > 0 || !seen_root);
            seen_root = 1;
            stack[depth] = name;
            len[depth++] = n;
        }
        p = end;
    }
    assert_int_equal(depth, 0);
    assert_true(seen_root);
}

/* Every HDF DataItem names an existing dataset with the declared dimensions
 * (for a hyperslab "path|start:stride:count:dims", the dims after the last colon). */
static int expect_references_exist(const char *xml, hid_t file)
{
    int refs = 0;
    const char *marker = "Format=\"HDF\">state.h5:";
    for (const char *p = strstr(xml, marker); p; p = strstr(p + 1, marker)) {
        char path[256], dims[128], want[128] = "";
        const char *ds = p + strlen(marker);
        size_t n = strcspn(ds, "<|");
        assert_true(n < sizeof path);
        memcpy(path, ds, n);
        path[n] = '\0';
        const char *dim;
        if (ds[n] == '|') { /* path|start:stride:count:dataset dims */
            dim = ds + n;
            for (int colons = 0; colons < 3; dim++)
                colons += *dim == ':';
            n = strcspn(dim, "<");
        } else {
            const char *tag = p;
            while (tag > xml && *tag != '<')
                tag--;
            dim = strstr(tag, "Dimensions=\"");
            assert_true(dim && dim < p);
            dim += strlen("Dimensions=\"");
            n = strcspn(dim, "\"");
        }
        memcpy(dims, dim, n);
        dims[n] = '\0';
        if (H5Lexists(file, path, H5P_DEFAULT) <= 0) {
            print_error("state.xdmf references %s, not in state.h5\n", path);
            fail();
        }
        hid_t d = H5Dopen2(file, path, H5P_DEFAULT), space = H5Dget_space(d);
        hsize_t shape[3];
        int rank = H5Sget_simple_extent_dims(space, shape, NULL);
        for (int k = 0; k < rank; k++)
            snprintf(want + strlen(want), sizeof want - strlen(want), "%s%llu", k ? " " : "",
                     (unsigned long long)shape[k]);
        assert_string_equal(dims, want);
        H5Sclose(space);
        H5Dclose(d);
        refs++;
    }
    return refs;
}

static int count(const char *text, const char *sub)
{
    int n = 0;
    for (const char *p = strstr(text, sub); p; p = strstr(p + 1, sub))
        n++;
    return n;
}

/* /xdmf/femur_vertices[2] is the femur mesh moved by the pose of step 2. */
static void expect_moved_femur(hid_t file)
{
    step_data d;
    fill_step(&d, 2, 1);
    float moved[4 * 3];
    hsize_t start[3] = {2, 0, 0}, cnt[3] = {1, 4, 3};
    hid_t ds = H5Dopen2(file, "/xdmf/femur_vertices", H5P_DEFAULT), space = H5Dget_space(ds);
    hid_t mem = H5Screate_simple(3, cnt, NULL);
    H5Sselect_hyperslab(space, H5S_SELECT_SET, start, NULL, cnt, NULL);
    assert_true(H5Dread(ds, H5T_NATIVE_FLOAT, mem, space, H5P_DEFAULT, moved) >= 0);
    for (int v = 0; v < 4; v++)
        for (int i = 0; i < 3; i++) {
            const double *R = d.s.femur_R, *x = femur_v + 3 * v;
            double want = R[3 * i] * x[0] + R[3 * i + 1] * x[1] + R[3 * i + 2] * x[2] + d.s.femur_t[i];
            KB_ASSERT_REL(moved[3 * v + i], want, 1e-6);
        }
    H5Sclose(mem);
    H5Sclose(space);
    H5Dclose(ds);
}

static void check_xdmf(int with_patella)
{
    char dir[64], path[128], h5[128], cmd[300];
    make_dir(dir, sizeof dir);
    write_run(dir, with_patella, N_ROWS, 1);
    snprintf(path, sizeof path, "%s/state.xdmf", dir);
    snprintf(h5, sizeof h5, "%s/state.h5", dir);
    kb_error err = {0};
    char *xml = NULL;
    KB_ASSERT_OK(kb_read_file(path, &xml, NULL, &err), &err);
    expect_well_formed(xml);
    if (system("command -v xmllint > /dev/null 2>&1") == 0) {
        snprintf(cmd, sizeof cmd, "xmllint --noout '%s'", path);
        assert_int_equal(system(cmd), 0);
    }
    KB_ASSERT_CONTAINS(xml, "<Xdmf xmlns:xi=\"http://www.w3.org/2001/XInclude\" Version=\"3.0\">");
    /* one temporal collection holding per snapshot an unnamed spatial
     * collection (the time) with the blocks' grids, named by the block, in
     * the documented order */
    const int n_blocks = with_patella ? 4 : 3;
    assert_int_equal(count(xml, "CollectionType=\"Temporal\""), 1);
    KB_ASSERT_CONTAINS(xml, "<Grid Name=\"bodies\" GridType=\"Collection\" CollectionType=\"Temporal\">\n"
                            "<Grid GridType=\"Collection\" CollectionType=\"Spatial\">\n<Time Value=");
    assert_int_equal(count(xml, "<Grid GridType=\"Collection\" CollectionType=\"Spatial\">\n<Time Value="), N_ROWS);
    assert_int_equal(count(xml, "CollectionType=\"Spatial\""), N_ROWS);
    assert_int_equal(count(xml, "<Time Value="), N_ROWS);
    for (const char *snap = strstr(xml, "CollectionType=\"Spatial\""); snap;
         snap = strstr(snap + 1, "CollectionType=\"Spatial\"")) {
        const char *next = strstr(snap + 1, "CollectionType=\"Spatial\"");
        const char *femur = strstr(snap, "<Grid Name=\"femur\" GridType=\"Uniform\">");
        const char *contact = strstr(snap, "<Grid Name=\"insert_contact\" GridType=\"Uniform\">");
        const char *insert = strstr(snap, "<Grid Name=\"insert\" GridType=\"Uniform\">");
        const char *patella = strstr(snap, "<Grid Name=\"patella_contact\" GridType=\"Uniform\">");
        assert_true(femur && contact && insert && femur < contact && contact < insert);
        assert_true(!next || insert < next);
        if (with_patella)
            assert_true(patella && insert < patella && (!next || patella < next));
    }
    assert_int_equal(count(xml, "<Grid Name=\"femur\" GridType=\"Uniform\">"), N_ROWS);
    assert_int_equal(count(xml, "<Grid Name=\"insert_contact\" GridType=\"Uniform\">"), N_ROWS);
    assert_int_equal(count(xml, "<Grid Name=\"insert\" GridType=\"Uniform\">"), N_ROWS);
    /* the patella's only triangle carries pressure: no second patella grid */
    assert_int_equal(count(xml, "<Grid Name=\"patella_contact\" GridType=\"Uniform\">"), with_patella ? N_ROWS : 0);
    assert_int_equal(count(xml, "<Grid Name=\"patella\""), 0);
    assert_int_equal(count(xml, "Center=\"Cell\""), (with_patella ? 2 : 1) * N_ROWS);
    hid_t file = H5Fopen(h5, H5F_ACC_RDONLY, H5P_DEFAULT);
    assert_true(file >= 0);
    int refs = expect_references_exist(xml, file);
    assert_int_equal(refs, (with_patella ? 10 : 7) * N_ROWS);
    kb_free(xml);

    /* state-xdmf2.xmf: the same blocks, one temporal collection per block,
     * in the documented order, with the grids (and times) straight in them
     * and every row an explicit HyperSlab of an existing dataset */
    snprintf(path, sizeof path, "%s/state-xdmf2.xmf", dir);
    KB_ASSERT_OK(kb_read_file(path, &xml, NULL, &err), &err);
    expect_well_formed(xml);
    KB_ASSERT_CONTAINS(xml, "Version=\"2.0\">");
    assert_int_equal(count(xml, "CollectionType=\"Temporal\""), n_blocks);
    const char *femur = strstr(xml, "<Grid Name=\"femur\" GridType=\"Collection\" CollectionType=\"Temporal\">");
    const char *contact = strstr(xml, "<Grid Name=\"insert_contact\" GridType=\"Collection\" CollectionType=\"Temporal\">");
    const char *insert = strstr(xml, "<Grid Name=\"insert\" GridType=\"Collection\" CollectionType=\"Temporal\">");
    assert_true(femur && contact && insert && femur < contact && contact < insert);
    assert_int_equal(count(xml, "CollectionType=\"Spatial\""), 0);
    assert_int_equal(count(xml, "<Time Value="), n_blocks * N_ROWS);
    assert_int_equal(count(xml, "<Grid Name=\"femur\" GridType=\"Uniform\">"), N_ROWS);
    assert_int_equal(count(xml, "|"), 0);
    /* moved vertices (femur, patella_contact) and pressure (insert_contact, patella_contact) per snapshot */
    assert_int_equal(count(xml, "ItemType=\"HyperSlab\""), (with_patella ? 4 : 2) * N_ROWS);
    char slab[256];
    snprintf(slab, sizeof slab, "<DataItem Dimensions=\"3 3\" Format=\"XML\">2 0 0 1 1 1 1 4 3</DataItem>\n"
             "<DataItem Dimensions=\"%d 4 3\" NumberType=\"Float\" Precision=\"4\" Format=\"HDF\">"
             "state.h5:/xdmf/femur_vertices</DataItem>", N_ROWS);
    KB_ASSERT_CONTAINS(xml, slab);
    assert_int_equal(expect_references_exist(xml, file), refs);
    expect_moved_femur(file);
    H5Fclose(file);
    kb_free(xml);
    remove_dir(dir);
}

static void test_xdmf(void **state)
{
    (void)state;
    check_xdmf(1);
}

static void test_xdmf_without_patella(void **state)
{
    (void)state;
    check_xdmf(0);
}

/* A run with a tray mesh: both XDMF files end with a static `tray` block
 * (its triangles on its vertices, /mesh/tray, the same at every time), as
 * one more grid of every snapshot in state.xdmf and as one more temporal
 * collection in state-xdmf2.xmf; every reference exists with its shape. */
static void test_xdmf_tray(void **state)
{
    (void)state;
    char dir[64], path[128], h5[128];
    make_dir(dir, sizeof dir);
    with_tray = 1;
    write_run(dir, 1, N_ROWS, 1);
    with_tray = 0;
    snprintf(h5, sizeof h5, "%s/state.h5", dir);
    hid_t file = H5Fopen(h5, H5F_ACC_RDONLY, H5P_DEFAULT);
    assert_true(file >= 0);
    kb_error err = {0};
    char *xml = NULL;
    snprintf(path, sizeof path, "%s/state.xdmf", dir);
    KB_ASSERT_OK(kb_read_file(path, &xml, NULL, &err), &err);
    expect_well_formed(xml);
    assert_int_equal(count(xml, "<Grid Name=\"tray\" GridType=\"Uniform\">"), N_ROWS);
    for (const char *snap = strstr(xml, "CollectionType=\"Spatial\""); snap;
         snap = strstr(snap + 1, "CollectionType=\"Spatial\"")) {
        const char *next = strstr(snap + 1, "CollectionType=\"Spatial\"");
        const char *patella = strstr(snap, "<Grid Name=\"patella_contact\"");
        const char *tray = strstr(snap, "<Grid Name=\"tray\"");
        assert_true(patella && tray && patella < tray && (!next || tray < next)); /* last block */
    }
    assert_int_equal(count(xml, "state.h5:/mesh/tray/triangles</DataItem>"), N_ROWS);
    assert_int_equal(count(xml, "state.h5:/mesh/tray/vertices</DataItem>"), N_ROWS);
    assert_int_equal(expect_references_exist(xml, file), 12 * N_ROWS); /* 10 without the tray */
    kb_free(xml);
    snprintf(path, sizeof path, "%s/state-xdmf2.xmf", dir);
    KB_ASSERT_OK(kb_read_file(path, &xml, NULL, &err), &err);
    expect_well_formed(xml);
    assert_int_equal(count(xml, "CollectionType=\"Temporal\""), 5);
    const char *coll = strstr(xml, "<Grid Name=\"tray\" GridType=\"Collection\" CollectionType=\"Temporal\">");
    assert_non_null(coll);
    assert_int_equal(count(coll, "<Grid Name=\"tray\" GridType=\"Uniform\">"), N_ROWS);
    assert_int_equal(expect_references_exist(xml, file), 12 * N_ROWS);
    kb_free(xml);
    H5Fclose(file);
    remove_dir(dir);
}

/* A deformable run: the reader returns the volume mesh and the per-face von
 * Mises and plastic strain of every step; the volume fields are stored at
 * the snapshots; the XDMF has one hexahedral grid per snapshot and every
 * reference exists with its shape. A rigid run reads back no such fields. */
static void test_deformable_fields(void **state)
{
    (void)state;
    char dir[64], path[128], h5[128];
    make_dir(dir, sizeof dir);
    write_deformable_run(dir);
    kb_error err = {0};
    kb_state_reader *r = NULL;
    KB_ASSERT_OK(kb_state_reader_open(dir, &r, &err), &err);
    const kb_run_info *info = kb_state_reader_info(r);
    assert_int_equal(info->insert_volume.n_nodes, N_VOLUME_NODES);
    assert_int_equal(info->insert_volume.n_elements, N_VOLUME_ELEMENTS);
    assert_memory_equal(info->insert_volume.nodes, volume_nodes, sizeof volume_nodes);
    assert_memory_equal(info->insert_volume.hexahedra, volume_hexahedra, sizeof volume_hexahedra);
    for (int i = 0; i < N_ROWS; i++) {
        kb_step_state s;
        KB_ASSERT_OK(kb_state_reader_read_step(r, i, &s, &err), &err);
        assert_non_null(s.insert_von_mises_MPa);
        assert_non_null(s.insert_eqps);
        assert_null(s.volume_displacement_mm);
        for (int f = 0; f < N_INSERT_FACES; f++) {
            KB_ASSERT_NEAR(s.insert_von_mises_MPa[f], i == 1 ? 0.0f : face_vm(i, f), 1e-6);
            KB_ASSERT_NEAR(s.insert_eqps[f], face_eqps(i, f), 1e-9);
        }
    }
    kb_state_reader_destroy(&r);

    snprintf(h5, sizeof h5, "%s/state.h5", dir);
    hid_t file = H5Fopen(h5, H5F_ACC_RDONLY, H5P_DEFAULT);
    assert_true(file >= 0);
    /* snapshot 1 is step 2: its displacement and element von Mises */
    float u[3 * N_VOLUME_NODES], vm[N_VOLUME_ELEMENTS];
    hsize_t start[3] = {1, 0, 0}, cnt_u[3] = {1, N_VOLUME_NODES, 3}, cnt_e[2] = {1, N_VOLUME_ELEMENTS};
    hid_t ds = H5Dopen2(file, "/fields/insert_volume/displacement", H5P_DEFAULT);
    hid_t sp = H5Dget_space(ds), mem = H5Screate_simple(3, cnt_u, NULL);
    hsize_t shape[3];
    H5Sget_simple_extent_dims(sp, shape, NULL);
    assert_int_equal(shape[0], 3);
    H5Sselect_hyperslab(sp, H5S_SELECT_SET, start, NULL, cnt_u, NULL);
    assert_true(H5Dread(ds, H5T_NATIVE_FLOAT, mem, sp, H5P_DEFAULT, u) >= 0);
    for (int k = 0; k < 3 * N_VOLUME_NODES; k++)
        KB_ASSERT_NEAR(u[k], volume_u(2, k), 1e-7);
    H5Sclose(mem);
    H5Sclose(sp);
    H5Dclose(ds);
    ds = H5Dopen2(file, "/fields/insert_volume/von_mises", H5P_DEFAULT);
    sp = H5Dget_space(ds);
    mem = H5Screate_simple(2, cnt_e, NULL);
    H5Sselect_hyperslab(sp, H5S_SELECT_SET, start, NULL, cnt_e, NULL);
    assert_true(H5Dread(ds, H5T_NATIVE_FLOAT, mem, sp, H5P_DEFAULT, vm) >= 0);
    for (int e = 0; e < N_VOLUME_ELEMENTS; e++)
        KB_ASSERT_NEAR(vm[e], volume_vm(2, e), 1e-6);
    H5Sclose(mem);
    H5Sclose(sp);
    H5Dclose(ds);

    snprintf(path, sizeof path, "%s/state.xdmf", dir);
    char *xml = NULL;
    KB_ASSERT_OK(kb_read_file(path, &xml, NULL, &err), &err);
    expect_well_formed(xml);
    /* femur, insert_contact, insert, patella_contact and the volume in each of
     * the 3 snapshots, the volume last */
    assert_int_equal(count(xml, "CollectionType=\"Temporal\""), 1);
    assert_int_equal(count(xml, "<Time Value="), 3);
    assert_int_equal(count(xml, "<Grid Name=\"insert_volume\" GridType=\"Uniform\">"), 3);
    assert_int_equal(count(xml, "<Grid Name=\"insert_volume\" GridType=\"Uniform\">\n"
                                "<Topology TopologyType=\"Hexahedron\""), 3);
    assert_int_equal(count(xml, "<Grid Name=\"insert_volume\" GridType=\"Uniform\">\n"
                                "<Topology TopologyType=\"Hexahedron\" NumberOfElements=\"2\">\n"
                                "<DataItem Dimensions=\"2 8\" NumberType=\"Int\" Precision=\"4\" Format=\"HDF\">"
                                "state.h5:/mesh/insert_volume/hexahedra</DataItem>\n"), 3);
    for (const char *vol = strstr(xml, "<Grid Name=\"insert_volume\""); vol;
         vol = strstr(vol + 1, "<Grid Name=\"insert_volume\"")) {
        const char *end = strstr(vol, "</Grid>\n</Grid>\n"); /* the volume closes its snapshot */
        assert_non_null(end);
        assert_true(!strstr(vol + 1, "<Grid Name=") || strstr(vol + 1, "<Grid Name=") > end);
    }
    assert_int_equal(count(xml, "TopologyType=\"Hexahedron\" NumberOfElements=\"2\""), 3);
    assert_int_equal(count(xml, "Name=\"displacement_mm\" AttributeType=\"Vector\" Center=\"Node\""), 3);
    assert_int_equal(count(xml, "<Attribute Name=\"von_mises_MPa\""), 6); /* volume + insert_contact */
    KB_ASSERT_CONTAINS(xml, "/fields/insert_volume/displacement|2 0 0:1 1 1:1 12 3:3 12 3");
    KB_ASSERT_CONTAINS(xml, "/fields/insert_von_mises|4 0:1 1:1 2:5 2");
    /* per snapshot: the 10 references of a rigid run, 2 face fields, 5 of the volume grid */
    assert_int_equal(expect_references_exist(xml, file), (10 + 2 + 5) * 3);
    H5Fclose(file);
    kb_free(xml);
    remove_dir(dir);

    /* a rigid run has no such fields */
    make_dir(dir, sizeof dir);
    write_run(dir, 1, N_ROWS, 1);
    KB_ASSERT_OK(kb_state_reader_open(dir, &r, &err), &err);
    assert_int_equal(kb_state_reader_info(r)->insert_volume.n_elements, 0);
    kb_step_state s;
    KB_ASSERT_OK(kb_state_reader_read_step(r, 0, &s, &err), &err);
    assert_null(s.insert_von_mises_MPa);
    assert_null(s.insert_eqps);
    kb_state_reader_destroy(&r);
    remove_dir(dir);
}

/* A volume element naming a node that does not exist is refused. */
static void test_deformable_bad_volume(void **state)
{
    (void)state;
    char dir[64];
    make_dir(dir, sizeof dir);
    kb_error err = {0};
    kb_run_info info = make_info(1);
    int32_t bad[16];
    memcpy(bad, volume_hexahedra, sizeof bad);
    bad[13] = 12;
    info.insert_volume = (kb_state_volume){N_VOLUME_NODES, N_VOLUME_ELEMENTS, volume_nodes, bad};
    kb_state_writer *w = NULL;
    assert_int_equal(kb_state_writer_create(dir, &info, &w, &err), KB_EINPUT);
    assert_null(w);
    KB_ASSERT_CONTAINS(err.message, "insert volume element 1 references node 12, expected 0..11");
    remove_dir(dir);
}

/* With a snapshot stride of 3 over steps 0..4 the XDMF shows steps 0, 3 and
 * the last (4): three times, moved meshes stored for those only, each time
 * picking its own step's pressure row and time. */
static void test_xdmf_snapshot_stride(void **state)
{
    (void)state;
    char dir[64], path[128], h5[128];
    make_dir(dir, sizeof dir);
    xdmf_every = 3;
    write_run(dir, 1, N_ROWS, 1);
    xdmf_every = 0;
    snprintf(path, sizeof path, "%s/state.xdmf", dir);
    snprintf(h5, sizeof h5, "%s/state.h5", dir);
    kb_error err = {0};
    char *xml = NULL;
    KB_ASSERT_OK(kb_read_file(path, &xml, NULL, &err), &err);
    expect_well_formed(xml);
    assert_int_equal(count(xml, "<Time Value="), 3); /* 3 snapshots */
    const int want_steps[3] = {0, 3, 4};
    for (int k = 0; k < 3; k++) {
        step_data d;
        fill_step(&d, want_steps[k], 1);
        char tag[96], vrow[96], prow[96];
        snprintf(tag, sizeof tag, "CollectionType=\"Spatial\">\n<Time Value=\"%.17g\"/>", d.s.time_s);
        snprintf(vrow, sizeof vrow, "/xdmf/femur_vertices|%d 0 0:1 1 1:1 4 3:3 4 3", k);
        snprintf(prow, sizeof prow, "/fields/insert_pressure|%d 0:1 1:1 %d:%d %d", want_steps[k],
                 N_INSERT_FACES, N_ROWS, N_INSERT_FACES);
        /* snapshot k: its time, then its femur row and its step's pressure row
         * before the next snapshot */
        const char *snap = strstr(xml, tag);
        assert_non_null(snap);
        const char *next = strstr(snap + 1, "CollectionType=\"Spatial\"");
        const char *v = strstr(snap, vrow), *pr = strstr(snap, prow);
        assert_true(v && pr && (!next || (v < next && pr < next)));
    }
    hid_t file = H5Fopen(h5, H5F_ACC_RDONLY, H5P_DEFAULT);
    assert_true(file >= 0);
    assert_int_equal(expect_references_exist(xml, file), 10 * 3);
    int steps[3] = {-1, -1, -1};
    hid_t ds = H5Dopen2(file, "/xdmf/snapshot_steps", H5P_DEFAULT);
    assert_true(ds >= 0);
    assert_true(H5Dread(ds, H5T_NATIVE_INT, H5S_ALL, H5S_ALL, H5P_DEFAULT, steps) >= 0);
    H5Dclose(ds);
    assert_memory_equal(steps, want_steps, sizeof steps);
    /* snapshot row 1 is the femur moved by step 3's pose */
    step_data d;
    fill_step(&d, 3, 1);
    float moved[4 * 3];
    hsize_t start[3] = {1, 0, 0}, cnt[3] = {1, 4, 3};
    ds = H5Dopen2(file, "/xdmf/femur_vertices", H5P_DEFAULT);
    hid_t space = H5Dget_space(ds), mem = H5Screate_simple(3, cnt, NULL);
    hsize_t shape[3];
    H5Sget_simple_extent_dims(space, shape, NULL);
    assert_int_equal(shape[0], 3);
    H5Sselect_hyperslab(space, H5S_SELECT_SET, start, NULL, cnt, NULL);
    assert_true(H5Dread(ds, H5T_NATIVE_FLOAT, mem, space, H5P_DEFAULT, moved) >= 0);
    for (int v = 0; v < 4; v++)
        for (int i = 0; i < 3; i++) {
            const double *R = d.s.femur_R, *x = femur_v + 3 * v;
            double want = R[3 * i] * x[0] + R[3 * i + 1] * x[1] + R[3 * i + 2] * x[2] + d.s.femur_t[i];
            KB_ASSERT_REL(moved[3 * v + i], want, 1e-6);
        }
    H5Sclose(mem);
    H5Sclose(space);
    H5Dclose(ds);
    H5Fclose(file);
    kb_free(xml);
    remove_dir(dir);
}

/* ------------------------------------------------------------ bad files */

typedef struct captured_stderr {
    int saved;
    char path[128];
} captured_stderr;

static void capture_stderr(captured_stderr *c, const char *dir)
{
    snprintf(c->path, sizeof c->path, "%s/stderr.txt", dir);
    fflush(stderr);
    c->saved = dup(2);
    int fd = open(c->path, O_WRONLY | O_CREAT | O_TRUNC, 0600);
    assert_true(c->saved >= 0 && fd >= 0);
    dup2(fd, 2);
    close(fd);
}

/* Restores stderr and asserts that nothing was printed to it. */
static void expect_stderr_empty(captured_stderr *c)
{
    fflush(stderr);
    dup2(c->saved, 2);
    close(c->saved);
    struct stat st;
    assert_int_equal(stat(c->path, &st), 0);
    if (st.st_size != 0) {
        kb_error err = {0};
        char *text = NULL;
        kb_read_file(c->path, &text, NULL, &err);
        print_error("stderr was not empty:\n%s\n", text ? text : "");
        kb_free(text);
        fail();
    }
}

static void expect_open_fails(const char *path, const char *what)
{
    kb_error err = {0};
    kb_state_reader *r = NULL;
    KB_ASSERT_STATUS(kb_state_reader_open(path, &r, &err), KB_EINPUT, &err);
    assert_null(r);
    KB_ASSERT_CONTAINS(err.message, what);
}

static void test_bad_files(void **state)
{
    (void)state;
    long live = kb_alloc_live();
    char dir[64], path[256], sub[128];
    make_dir(dir, sizeof dir);
    captured_stderr cap;
    capture_stderr(&cap, dir);

    /* missing file */
    snprintf(path, sizeof path, "%s/missing/state.h5", dir);
    expect_open_fails(path, path);
    expect_open_fails(path, "No such file");

    /* random bytes named state.h5, opened by directory */
    snprintf(sub, sizeof sub, "%s/corrupt", dir);
    mkdir(sub, 0700);
    snprintf(path, sizeof path, "%s/state.h5", sub);
    unsigned char junk[4096];
    srand(7);
    for (size_t i = 0; i < sizeof junk; i++)
        junk[i] = (unsigned char)rand();
    kb_error err = {0};
    KB_ASSERT_OK(kb_write_file(path, junk, sizeof junk, &err), &err);
    expect_open_fails(sub, path);
    expect_open_fails(sub, "not an HDF5 file");

    /* an HDF5 file that is not a state file */
    snprintf(path, sizeof path, "%s/other.h5", dir);
    hid_t f = H5Fcreate(path, H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT);
    H5Fclose(f);
    expect_open_fails(path, path);
    expect_open_fails(path, "missing attribute 'format'");

    /* a state file with a dataset removed */
    snprintf(sub, sizeof sub, "%s/cut", dir);
    mkdir(sub, 0700);
    write_run(sub, 1, 2, 0);
    snprintf(path, sizeof path, "%s/state.h5", sub);
    f = H5Fopen(path, H5F_ACC_RDWR, H5P_DEFAULT);
    assert_true(H5Ldelete(f, "/steps/F_pf", H5P_DEFAULT) >= 0);
    H5Fclose(f);
    expect_open_fails(path, path);
    expect_open_fails(path, "missing dataset /steps/F_pf");

    expect_stderr_empty(&cap);
    expect_no_open_hdf5_objects();
    remove_dir(dir);
    assert_int_equal(kb_alloc_live(), live);
}

static void test_reason_names(void **state)
{
    (void)state;
    assert_string_equal(kb_step_reason_name(KB_STEP_CONVERGED), "converged");
    assert_string_equal(kb_step_reason_name(KB_STEP_NOT_SOLVED), "not-solved");
    assert_string_equal(kb_step_reason_name(KB_STEP_MAX_ITERATIONS), "max-iterations");
    assert_string_equal(kb_step_reason_name(KB_STEP_DIVERGED), "diverged");
    assert_string_equal(kb_step_reason_name(KB_STEP_SINGULAR), "singular");
    assert_string_equal(kb_step_reason_name(42), "unknown");
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_round_trip),
        cmocka_unit_test(test_round_trip_without_patella),
        cmocka_unit_test(test_root_attributes),
        cmocka_unit_test(test_interrupted_run),
        cmocka_unit_test(test_writer_rejects_bad_input),
        cmocka_unit_test(test_csv),
        cmocka_unit_test(test_xdmf),
        cmocka_unit_test(test_xdmf_without_patella),
        cmocka_unit_test(test_xdmf_tray),
        cmocka_unit_test(test_xdmf_snapshot_stride),
        cmocka_unit_test(test_deformable_fields),
        cmocka_unit_test(test_deformable_bad_volume),
        cmocka_unit_test(test_bad_files),
        cmocka_unit_test(test_reason_names),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
