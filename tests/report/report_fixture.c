/* report_fixture.c - see report_fixture.h. */
#define _POSIX_C_SOURCE 200809L
#include "report_fixture.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

#include "kb_cv.h"
#include "kb_state.h"
#include "kb_util.h"

#define PI 3.14159265358979323846

static const double femur_v[] = {0, 0, 0, 10, 0, 0, 0, 10, 0, 0, 0, 10};
static const int32_t femur_tri[] = {0, 1, 2, 0, 1, 3, 0, 2, 3, 1, 2, 3};
static const double insert_v[] = {-20, -20, 0, 20, -20, 0, 20, 20, 0, -20, 20, 0};
static const int32_t insert_tri[] = {0, 1, 2, 0, 2, 3};
static const int32_t insert_faces[] = {0, 1};
static const double patella_v[] = {0, 0, 0, 5, 0, 0, 0, 5, 0};
static const int32_t patella_tri[] = {0, 1, 2};
static const int32_t patella_faces[] = {0};

/* the insert volume of a deformable run: one hexahedron under the insert */
static const double volume_nodes[] = {-20, -20, -9, 20, -20, -9, 20, 20, -9, -20, 20, -9,
                                      -20, -20, 0,  20, -20, 0,  20, 20, 0,  -20, 20, 0};
static const int32_t volume_hexahedra[] = {0, 1, 2, 3, 4, 5, 6, 7};

static const char study_yaml[] =
    "name: \"%s\"\n"
    "design:\n"
    "  name: \"fixture-uc\"\n"
    "  femur:\n"
    "    file: \"\"\n"
    "    translation_mm: [0, 0, 1.5]\n"
    "materials:\n"
    "  pe_youngs_modulus_MPa: " FIXTURE_MODULUS_MPA "\n"
    "  contact_law: linear\n"
    "  friction: 0.05\n"
    "soft_tissue:\n"
    "  patellar_tendon_stiffness_N_per_mm: 500\n"
    "loads:\n"
    "  cycles:\n"
    "    - cycle: %s\n"
    "      sheet: \"Dat_HIGH100\"\n"
    "  ground_reaction_N: 490.5\n"
    "  steps: %d\n"
    "%s";

void fixture_moments(int i, int n, double M[3])
{
    double t = (double)i / n;
    M[0] = 4.0 * sin(2 * PI * t) + 1.0 + 0.5;
    M[1] = -6.0 * sin(PI * t) - 0.25;
    M[2] = 2.0 * cos(2 * PI * t) + 1.0;
}

/* The deformable run's changes to a rigid step (report_fixture.h). */
static void make_deformable(kb_step_state *s, int i, int n, int with_patella, float vm[2], float eq[2])
{
    double t = (double)i / n, sp = sin(PI * t);
    s->M[0] += FIXTURE_DEF_MX_OFFSET_NM;
    s->M[1] *= FIXTURE_DEF_MY_SCALE;
    s->M[2] *= FIXTURE_DEF_MZ_SCALE;
    if (with_patella)
        s->F_pf[2] += FIXTURE_DEF_PF_EXTRA_N * sp * sp;
    for (int k = 0; k < 3; k++) {
        s->area_mm2[k] *= FIXTURE_DEF_AREA_SCALE;
        s->p_max_MPa[k] *= FIXTURE_DEF_PMAX_SCALE;
    }
    for (int f = 0; f < 2; f++) {
        vm[f] = (float)((18 + 4 * f) * sp);
        eq[f] = (float)(0.002 * (f + 1) * sp * sp);
    }
    s->insert_von_mises_MPa = vm;
    s->insert_eqps = eq;
}

static void fill_step(kb_step_state *s, int i, int n, double peak_pf)
{
    memset(s, 0, sizeof *s);
    double t = (double)i / n, sp = sin(PI * t);
    s->step = i;
    s->time_s = 0.01 * i;
    s->cycle_pct = 100.0 * t;
    s->flexion_deg = 98.0 * sp;
    s->reason = KB_STEP_CONVERGED;
    s->iterations = 3 + i % 4;
    s->residual = 1e-3 * (1 + i % 5);
    s->femur_R[0] = s->femur_R[4] = s->femur_R[8] = 1.0;
    s->patella_R[0] = s->patella_R[4] = s->patella_R[8] = 1.0;
    s->Mref[0] = 4.0 * sin(2 * PI * t) + 1.0;
    s->Mref[1] = -6.0 * sp;
    s->Mref[2] = 2.0 * cos(2 * PI * t);
    s->M[0] = s->Mref[0] + 0.5;
    s->M[1] = s->Mref[1] - 0.25;
    s->M[2] = s->Mref[2] + 1.0;
    double fm = 800 + 600 * sp, fl = 400 + 1400 * sp;
    s->F_tf_medial[2] = -fm;
    s->F_tf_lateral[2] = -fl;
    s->F_tf[2] = -(fm + fl);
    s->FB[2] = s->F_tf[2];
    s->F_pf[2] = peak_pf * sp * sp;
    s->rollback_lowest_medial_mm = 5.0 * sp;
    s->rollback_lowest_lateral_mm = 9.0 * sp;
    s->ap_flexion_axis_mm = 12.0 * sp;
    s->femoral_rotation_deg = -6.0 * sp;
    s->tibial_rotation_deg = 6.0 * sp;
    /* neutral-pose kinematics seated at extension (the offsets), their
     * change from there */
    s->patella_flexion_deg = -3.0 - 10.0 * sp;
    s->patella_spin_deg = 1.0 + 4.0 * sp;
    s->patella_tilt_deg = 8.0 + 3.5 * sp;
    s->patella_shift_mm = 2.0 + 0.5 * sp;
    s->patella_flexion_change_deg = -10.0 * sp;
    s->patella_spin_change_deg = 4.0 * sp;
    s->patella_tilt_change_deg = 3.5 * sp;
    s->patella_shift_change_mm = 0.5 * sp;
    s->F_patellar_tendon = 0.6 * peak_pf * sp * sp;
    s->F_quadriceps = 0.9 * peak_pf * sp * sp;
    s->F_mcl = 150 + 50 * sp;
    s->F_lcl = 120 + 30 * sp;
    for (int k = 0; k < 3; k++) {
        s->area_mm2[k] = 100 + 50 * k + 80 * sp;
        s->p_max_MPa[k] = 10 + 5 * k + 12 * sp;
        s->p_mean_MPa[k] = 0.4 * s->p_max_MPa[k];
    }
}

static int write_png(const char *path, kb_rgb c, kb_error *err)
{
    kb_cv_image *img = NULL;
    KB_CALL(kb_cv_image_create(320, 180, c, &img, err));
    kb_cv_rect(img, 100, 50, 220, 130, (kb_rgb){255, 255, 255}, -1);
    int rc = kb_cv_image_write_png(img, path, err);
    kb_cv_image_destroy(&img);
    return rc;
}

static int write_video(const char *stem, kb_error *err)
{
    kb_cv_video_desc vd = {320, 180, 30, 0};
    kb_cv_video *v = NULL;
    kb_cv_image *frame = NULL;
    KB_CALL(kb_cv_video_open(stem, &vd, &v, err));
    int rc = kb_cv_image_create(320, 180, (kb_rgb){20, 20, 60}, &frame, err);
    for (int f = 0; f < 45 && rc == KB_OK; f++) {
        kb_cv_image_clear(frame, (kb_rgb){20, 20, 60});
        kb_cv_circle(frame, 20 + 6 * f, 90, 16, (kb_rgb){250, 200, 0}, -1);
        rc = kb_cv_video_write(v, frame, err);
    }
    kb_cv_image_destroy(&frame);
    if (rc) {
        kb_cv_video_abort(&v);
        return rc;
    }
    return kb_cv_video_close(&v, err);
}

static int write_render(const char *dir, const fixture_desc *d, int n_steps, kb_error *err)
{
    char rdir[4200], path[4400], line[512];
    snprintf(rdir, sizeof rdir, "%s/render", dir);
    KB_CALL(kb_mkdir_p(rdir, err));
    char manifest[8192];
    size_t len = (size_t)snprintf(manifest, sizeof manifest, "kind,view,tag,step,flexion_deg,path\n");
    static const char *const views[3] = {"insert", "patella", "overview"};
    static const char *const tags[3] = {"peak_pf", "peak_tf", "max_flexion"};
    int nv = d->n_videos > 0 ? d->n_videos : 2;
    for (int v = 0; v < nv && v < 3; v++) {
        char stem[4300];
        snprintf(stem, sizeof stem, "%s/%s", rdir, views[v]);
        KB_CALL(write_video(stem, err));
        snprintf(line, sizeof line, "video,%s,,,,render/%s.mp4\n", views[v], views[v]);
        len += (size_t)snprintf(manifest + len, sizeof manifest - len, "%s", line);
        for (int k = 0; k < 3; k++) {
            snprintf(path, sizeof path, "%s/keyframe_%s_%s.png", rdir, views[v], tags[k]);
            KB_CALL(write_png(path, (kb_rgb){(uint8_t)(60 * v), (uint8_t)(80 * k), 120}, err));
            int step = n_steps / 2;
            snprintf(line, sizeof line, "keyframe,%s,%s,%d,%.1f,render/keyframe_%s_%s.png\n", views[v],
                     tags[k], step, 98.0, views[v], tags[k]);
            len += (size_t)snprintf(manifest + len, sizeof manifest - len, "%s", line);
        }
    }
    snprintf(path, sizeof path, "%s/manifest.csv", rdir);
    return kb_write_file(path, manifest, len, err);
}

int fixture_write_run(const char *dir, const fixture_desc *d, kb_error *err)
{
    const int n = d->n_steps > 0 ? d->n_steps : 60;
    const int rows = d->rows < 0 ? 0 : d->rows > 0 && d->rows <= n + 1 ? d->rows : n + 1;
    const char *cycle = d->cycle ? d->cycle : "kneebend";
    const double peak = d->peak_pf_N > 0 ? d->peak_pf_N : 2701.0;
    KB_CALL(kb_mkdir_p(dir, err));
    char study[2048];
    snprintf(study, sizeof study, study_yaml, d->study_name ? d->study_name : "fixture", cycle, n,
             d->deformable ? "solver:\n  mode: deformable\n" : "");
    kb_run_info in = {0};
    in.program_version = "0.1.0-fixture";
    in.git_revision = "f1x7u2e0ab12";
    in.study_name = d->study_name ? d->study_name : "fixture";
    in.study_text = study;
    in.cycle_name = cycle;
    in.load_source = d->synthetic ? "built-in synthetic" : "tests/K9L_KneeBend.xlsx";
    in.load_hash = 0x00c0ffee12345678ULL;
    in.synthetic = d->synthetic;
    in.measured = d->measured;
    if (d->measured) {
        in.load_provenance = "fixture: MEASURED in vivo, subject FX";
        in.unmeasured = "Fx_N Fy_N Mx_Nm Mz_Nm";
        in.fill_note = "fixture fill";
    }
    in.with_patella = !d->no_patella;
    in.body_weight_N = d->body_weight_N > 0 ? d->body_weight_N : 981.0;
    in.n_steps = n;
    in.mesh[KB_BODY_FEMUR] = (kb_state_mesh){4, 4, femur_v, femur_tri};
    in.mesh[KB_BODY_INSERT] = (kb_state_mesh){4, 2, insert_v, insert_tri};
    in.n_insert_faces = 2;
    in.insert_faces = insert_faces;
    if (!d->no_patella) {
        in.mesh[KB_BODY_PATELLA] = (kb_state_mesh){3, 1, patella_v, patella_tri};
        in.n_patella_faces = 1;
        in.patella_faces = patella_faces;
    }
    if (d->deformable)
        in.insert_volume = (kb_state_volume){8, 1, volume_nodes, volume_hexahedra};
    kb_state_writer *w = NULL;
    KB_CALL(kb_state_writer_create(dir, &in, &w, err));
    int rc = KB_OK;
    for (int i = 0; i < rows && rc == KB_OK; i++) {
        kb_step_state s;
        float vm[2], eq[2];
        fill_step(&s, i, n, d->no_patella ? 0.0 : peak);
        if (d->deformable)
            make_deformable(&s, i, n, !d->no_patella, vm, eq);
        rc = kb_state_writer_append(w, &s, err);
    }
    if (rc == KB_OK)
        rc = kb_state_writer_finish(w, rows == n + 1, 12.5, err);
    kb_state_writer_destroy(&w);
    KB_CALL(rc);
    if (rows < n + 1) {
        char path[4200], text[200];
        snprintf(path, sizeof path, "%s/INCOMPLETE", dir);
        int len = snprintf(text, sizeof text,
                           "step %d did not converge (max-iterations); the state holds steps 0..%d only\n",
                           rows, rows - 1);
        KB_CALL(kb_write_file(path, text, (size_t)len, err));
    }
    if (d->render)
        KB_CALL(write_render(dir, d, n, err));
    return KB_OK;
}

int fixture_write_verify(const char *dir, kb_error *err)
{
    static const char text[] =
        "check,measured,tolerance,judged,passed\n"
        "elastic foundation: force error,0.31 %,1 %,1,1\n"
        "\"Jacobian vs finite differences, max rel. error\",2.1e-06,1e-05,1,1\n"
        "knee bend converges,412 of 601 steps,all steps,1,0\n"
        "lagged vs coupled load split,3.2 N,reported,0,0\n";
    char path[4200];
    KB_CALL(kb_mkdir_p(dir, err));
    snprintf(path, sizeof path, "%s/verify.csv", dir);
    return kb_write_file(path, text, sizeof text - 1, err);
}
