/* test_study.c - study files: defaults, round trips, partial files, path
 * resolution and the exact message of every kind of bad input. */
#define _XOPEN_SOURCE 700
#include "kb_test.h"

#include <limits.h>
#include <stdlib.h>
#include <unistd.h>

#include "kb_study.h"
#include "kb_study_schema.h"
#include "kb_util.h"

#define STUDY_DIR KB_SOURCE_DIR "/tests/data/study/"

/* Writes s (or the commented defaults when s is NULL) to a fresh temporary
 * file whose name is returned in path[64]. */
static void write_temp(const kb_study *s, char *path)
{
    strcpy(path, "/tmp/kb_test_study_XXXXXX");
    int fd = mkstemp(path);
    assert_true(fd >= 0);
    FILE *f = fdopen(fd, "w");
    assert_non_null(f);
    kb_error err = {0};
    if (s)
        KB_ASSERT_OK(kb_study_write(s, f, &err), &err);
    else
        KB_ASSERT_OK(kb_study_write_defaults(f, &err), &err);
    assert_int_equal(fclose(f), 0);
}

/* The text kb_study_write gives for s (caller frees with free()). */
static char *study_text(const kb_study *s)
{
    char *buf = NULL;
    size_t len = 0;
    FILE *f = open_memstream(&buf, &len);
    assert_non_null(f);
    kb_error err = {0};
    KB_ASSERT_OK(kb_study_write(s, f, &err), &err);
    fclose(f);
    return buf;
}

/* a and b are identical apart from source_path: the written texts are
 * compared first (a readable diff), then every byte. */
static void assert_same_study(const kb_study *a, const kb_study *b)
{
    kb_study x = *a, y = *b;
    memset(x.source_path, 0, sizeof x.source_path);
    memset(y.source_path, 0, sizeof y.source_path);
    char *ta = study_text(&x), *tb = study_text(&y);
    assert_string_equal(ta, tb);
    free(ta);
    free(tb);
    assert_memory_equal(&x, &y, sizeof x);
}

/* Writing s and loading it back gives the same study (assert_same_study). */
static void assert_round_trip(const kb_study *s)
{
    char tmp[64];
    kb_study back;
    kb_error err = {0};
    write_temp(s, tmp);
    KB_ASSERT_OK(kb_study_load(tmp, &back, &err), &err);
    assert_same_study(s, &back);
    unlink(tmp);
}

static void test_defaults_valid(void **state)
{
    (void)state;
    kb_study s;
    kb_error err = {0};
    kb_study_defaults(&s);
    KB_ASSERT_OK(kb_study_validate(&s, &err), &err);
    assert_string_equal(s.source_path, "");

    /* a defaults-built study has no file: the message just names the key */
    s.materials.friction = -1;
    KB_ASSERT_STATUS(kb_study_validate(&s, &err), KB_EINPUT, &err);
    assert_string_equal(err.message, "key 'materials.friction': value -1: expected a number >= 0");
    kb_error_clear(&err);
    kb_study_defaults(&s);
    s.materials.pe_poisson_ratio = NAN;
    KB_ASSERT_STATUS(kb_study_validate(&s, &err), KB_EINPUT, &err);
    assert_string_equal(err.message,
                        "key 'materials.pe_poisson_ratio': value nan: expected a number in [0, 0.5)");
    kb_error_clear(&err);
    kb_study_defaults(&s);
    s.loads.cycles[1].kind = (kb_cycle_kind)42;
    KB_ASSERT_STATUS(kb_study_validate(&s, &err), KB_EINPUT, &err);
    KB_ASSERT_CONTAINS(err.message, "key 'loads.cycles[1].cycle': value 42: expected one of kneebend");

    /* the writer refuses an invalid study instead of writing unloadable YAML */
    kb_error_clear(&err);
    FILE *f = fopen("/dev/null", "w");
    KB_ASSERT_STATUS(kb_study_write(&s, f, &err), KB_EINPUT, &err);
    fclose(f);
}

static void test_defaults_file_round_trip(void **state)
{
    (void)state;
    long live = kb_alloc_live();
    char path[64];
    write_temp(NULL, path);

    char *text = NULL;
    kb_error err = {0};
    KB_ASSERT_OK(kb_read_file(path, &text, NULL, &err), &err);
    KB_ASSERT_CONTAINS(text, "\n  friction: 0.05                            # Coulomb coefficient, >= 0\n");
    KB_ASSERT_CONTAINS(text, "# UHMWPE Poisson's ratio nu, in [0, 0.5)");
    KB_ASSERT_CONTAINS(text, "  contact_law: linear");
    KB_ASSERT_CONTAINS(text, "    - cycle: kneebend");
    KB_ASSERT_CONTAINS(text, "  render: true");
    kb_free(text);

    kb_study loaded, defaults;
    KB_ASSERT_OK(kb_study_load(path, &loaded, &err), &err);
    assert_string_equal(loaded.source_path, path);
    kb_study_defaults(&defaults);
    assert_same_study(&loaded, &defaults);
    unlink(path);
    assert_int_equal(kb_alloc_live(), live);
}

static void test_partial_file(void **state)
{
    (void)state;
    long live = kb_alloc_live();
    kb_study s, d;
    kb_error err = {0};
    const char *path = STUDY_DIR "good-partial.yaml";
    KB_ASSERT_OK(kb_study_load(path, &s, &err), &err);
    kb_study_defaults(&d);
    assert_string_equal(s.source_path, path);
    assert_string_equal(s.name, "partial-test");
    /* present keys are literal, also when zero or false */
    KB_ASSERT_NEAR(s.materials.friction, 0.0, 0.0);
    assert_int_equal(s.outputs.render, 0);
    assert_int_equal(s.materials.contact_law, KB_CONTACT_NONLINEAR);
    KB_ASSERT_NEAR(s.soft_tissue.patellar_tendon_stiffness_N_per_mm, 1000.0, 0.0);
    KB_ASSERT_NEAR(s.soft_tissue.patella_height_offset_mm, 4.0, 0.0);
    assert_int_equal(s.loads.steps, 120);
    assert_int_equal(s.solver.mode, KB_MODE_DEFORMABLE);
    assert_int_equal(s.outputs.video_width, 640);
    assert_int_equal(s.outputs.video_height, 480);
    /* absent keys keep their defaults */
    KB_ASSERT_NEAR(s.materials.pe_youngs_modulus_MPa, 600.0, 0.0);
    KB_ASSERT_NEAR(s.soft_tissue.collateral_stiffness_N_per_mm, 60.0, 0.0);
    assert_int_equal(s.solver.load_split, KB_SPLIT_COUPLED);
    assert_int_equal(s.outputs.video_fps, 30);
    assert_string_equal(s.design.name, d.design.name);
    assert_memory_equal(&s.design.parametric, &d.design.parametric, sizeof d.design.parametric);
    /* cycles: the list replaces the default three; absent cycle keys default */
    assert_int_equal(s.loads.n_cycles, 2);
    assert_int_equal(s.loads.cycles[0].kind, KB_CYCLE_WALKING);
    assert_string_equal(s.loads.cycles[0].side, "left");
    KB_ASSERT_NEAR(s.loads.cycles[0].body_weight_N, 750.0, 0.0);
    assert_string_equal(s.loads.cycles[0].sheet, "Dat_HIGH100");
    assert_int_equal(s.loads.cycles[1].kind, KB_CYCLE_STANDUP);
    assert_string_equal(s.loads.cycles[1].file, "");
    assert_string_equal(s.loads.cycles[1].sheet, "Dat_HIGH100");
    /* relative load paths are resolved against the study file's directory */
    char dir[PATH_MAX], expected[PATH_MAX + 64];
    assert_non_null(realpath(STUDY_DIR, dir));
    snprintf(expected, sizeof expected, "%s/loads/walking.txt", dir);
    assert_string_equal(s.loads.cycles[0].file, expected);

    /* write -> load gives the same study (paths are absolute by now) */
    assert_round_trip(&s);
    assert_int_equal(kb_alloc_live(), live);
}

static void test_mesh_file(void **state)
{
    (void)state;
    kb_study s;
    kb_error err = {0};
    KB_ASSERT_OK(kb_study_load(STUDY_DIR "good-meshes.yaml", &s, &err), &err);
    char dir[PATH_MAX], expected[PATH_MAX + 64];
    assert_non_null(realpath(STUDY_DIR, dir));
    snprintf(expected, sizeof expected, "%s/meshes/femur.stl", dir);
    assert_string_equal(s.design.femur.file, expected);
    assert_string_equal(s.design.femur.units, "m");
    KB_ASSERT_NEAR(s.design.femur.translation_mm[0], 1.5, 0.0);
    KB_ASSERT_NEAR(s.design.femur.translation_mm[1], -2.0, 0.0);
    KB_ASSERT_NEAR(s.design.femur.translation_mm[2], 0.25, 0.0);
    KB_ASSERT_NEAR(s.design.femur.rotation_deg[2], 90.0, 0.0);
    assert_string_equal(s.design.insert.file, "/abs/insert.stl"); /* absolute: kept */
    assert_string_equal(s.design.insert.units, "mm");
    assert_string_equal(s.design.patella.file, ""); /* parametric */
    KB_ASSERT_NEAR(s.design.landmarks.rotation_centre_mm[2], 35.0, 0.0);
    KB_ASSERT_NEAR(s.design.landmarks.mcl_femur_mm[0], -40.0, 0.0);
    KB_ASSERT_NEAR(s.design.landmarks.lcl_femur_mm[0], 40.0, 0.0);
    /* landmarks the file does not give stay NAN: found by their rules */
    assert_true(isnan(s.design.landmarks.mcl_tibia_mm[0]) && isnan(s.design.landmarks.patella_centre_mm[2]));
    assert_int_equal(s.loads.n_cycles, 3);

    assert_round_trip(&s);
}

static void test_strings_round_trip(void **state)
{
    (void)state;
    kb_study s, back;
    kb_error err = {0};
    kb_study_defaults(&s);
    strcpy(s.design.name, "a \"quoted\" \\ name: #1");
    strcpy(s.outputs.dir, "/tmp/out dir/with spaces");
    strcpy(s.loads.cycles[2].side, "right");
    s.materials.friction = 0.1 + 0.2; /* needs 17 digits to round-trip */
    s.outputs.render = 0;
    char tmp[64];
    write_temp(&s, tmp);
    KB_ASSERT_OK(kb_study_load(tmp, &back, &err), &err);
    assert_string_equal(back.design.name, s.design.name);
    assert_true(back.materials.friction == s.materials.friction);
    assert_same_study(&s, &back);
    unlink(tmp);
}

/* Every bad fixture fails with KB_EINPUT and exactly this message after "PATH". */
static const struct bad_case {
    const char *file;
    const char *message;
} bad_cases[] = {
    {"bad-friction.yaml", ":3: key 'materials.friction': value -0.1: expected a number >= 0"},
    {"bad-unknown-key.yaml",
     ":3: key 'materials.frction': unknown key; allowed in 'materials': pe_youngs_modulus_MPa, "
     "pe_poisson_ratio, pe_yield_stress_MPa, pe_tangent_modulus_MPa, contact_law, friction"},
    {"bad-unknown-section.yaml",
     ":2: key 'material': unknown key; allowed at the top level: name, design, materials, "
     "soft_tissue, loads, solver, outputs"},
    {"bad-poisson.yaml", ":2: key 'materials.pe_poisson_ratio': value 0.5: expected a number in [0, 0.5)"},
    {"bad-modulus.yaml", ":2: key 'materials.pe_youngs_modulus_MPa': value 0: expected a number > 0"},
    {"bad-stiffness.yaml",
     ":2: key 'soft_tissue.collateral_stiffness_N_per_mm': value -5: expected a number >= 0"},
    {"bad-conformity.yaml",
     ":3: key 'design.parametric.sagittal_conformity': value 1.2: expected a number in (0, 1]"},
    {"bad-nan.yaml", ":2: key 'materials.friction': value nan: expected a number >= 0"},
    {"bad-type.yaml", ":2: key 'materials.friction': value abc: expected a number >= 0"},
    {"bad-steps.yaml", ":2: key 'loads.steps': value 5: expected an integer in [10, 1000000]"},
    {"bad-cycle.yaml",
     ":4: key 'loads.cycles[1].cycle': value jogging: expected one of kneebend, sitdown, standup, "
     "walking, stairsup, stairsdown"},
    {"bad-cycle-missing.yaml",
     ":3: key 'loads.cycles[0]': missing key 'cycle': expected one of kneebend, sitdown, standup, "
     "walking, stairsup, stairsdown"},
    {"bad-enum.yaml", ":2: key 'solver.mode': value fast: expected one of rigid, deformable"},
    {"bad-units.yaml", ":3: key 'design.femur.units': value \"cm\": expected one of \"mm\", \"m\""},
    {"bad-vec3.yaml",
     ":3: key 'design.femur.translation_mm': 2 numbers: expected a sequence of 3 finite numbers "
     "[x, y, z]"},
    {"bad-section-scalar.yaml",
     ":1: key 'materials': found a scalar: expected a mapping with keys pe_youngs_modulus_MPa, "
     "pe_poisson_ratio, pe_yield_stress_MPa, pe_tangent_modulus_MPa, contact_law, friction"},
    {"bad-duplicate.yaml", ":3: key 'materials.friction': given twice (first on line 2)"},
    {"bad-syntax.yaml",
     ":4: YAML syntax error: found unexpected end of stream (while scanning a quoted scalar "
     "started on line 1)"},
    {"bad-two-documents.yaml", ":3: a second YAML document: a study file holds exactly one"},
    {"bad-toplevel-sequence.yaml",
     ":1: found a sequence at the top level: expected a mapping of study keys (name, design, "
     "materials, soft_tissue, loads, solver, outputs)"},
    {"bad-odd-width.yaml",
     ":2: key 'outputs.video_width': value 1281: expected an even number of pixels (H.264 needs "
     "even frame sizes)"},
    {"bad-empty-sheet.yaml",
     ":4: key 'loads.cycles[0].sheet': value \"\": expected a non-empty string of at most 63 bytes"},
    {"bad-name.yaml",
     ":1: key 'name': value \"my study\": expected letters, digits, '-', '_' or '.' (it names the "
     "output directory)"},
    {"bad-dome.yaml",
     ":3: key 'design.parametric.patella_dome_radius_mm': value 22: expected a number >= "
     "patella_diameter_mm / 2 (25)"},
    {"empty.yaml",
     ": the study file is empty: expected a mapping of study keys (name, design, materials, "
     "soft_tissue, loads, solver, outputs); 'kneebench config --defaults' prints every key"},
    {"comments-only.yaml",
     ": the study file is empty: expected a mapping of study keys (name, design, materials, "
     "soft_tissue, loads, solver, outputs); 'kneebench config --defaults' prints every key"},
    {"does-not-exist.yaml", ": cannot open: No such file or directory"},
};

static void test_bad_files(void **state)
{
    (void)state;
    long live = kb_alloc_live();
    for (size_t i = 0; i < sizeof bad_cases / sizeof bad_cases[0]; i++) {
        char path[512], expected[1024];
        snprintf(path, sizeof path, "%s%s", STUDY_DIR, bad_cases[i].file);
        snprintf(expected, sizeof expected, "%s%s", path, bad_cases[i].message);
        kb_study s;
        kb_error err = {0};
        KB_ASSERT_STATUS(kb_study_load(path, &s, &err), KB_EINPUT, &err);
        assert_string_equal(err.message, expected);
        assert_int_equal(kb_alloc_live(), live); /* failures release everything too */
    }
}

static void test_cycle_names(void **state)
{
    (void)state;
    kb_error err = {0};
    for (int i = 0; i < KB_CYCLE_COUNT; i++) {
        kb_cycle_kind k = KB_CYCLE_COUNT;
        KB_ASSERT_OK(kb_cycle_from_name(kb_cycle_name((kb_cycle_kind)i), &k, &err), &err);
        assert_int_equal(k, i);
    }
    assert_string_equal(kb_cycle_name(KB_CYCLE_STAIRSDOWN), "stairsdown");
    assert_string_equal(kb_cycle_name(KB_CYCLE_COUNT), "unknown");
    assert_true(kb_cycle_has_patella(KB_CYCLE_KNEEBEND));
    assert_true(kb_cycle_has_patella(KB_CYCLE_SITDOWN));
    assert_true(kb_cycle_has_patella(KB_CYCLE_STANDUP));
    assert_false(kb_cycle_has_patella(KB_CYCLE_WALKING));
    assert_false(kb_cycle_has_patella(KB_CYCLE_STAIRSUP));
    assert_false(kb_cycle_has_patella(KB_CYCLE_STAIRSDOWN));
    kb_cycle_kind k;
    KB_ASSERT_STATUS(kb_cycle_from_name("jogging", &k, &err), KB_EINPUT, &err);
    assert_string_equal(err.message, "unknown cycle 'jogging': expected one of kneebend, sitdown, "
                                     "standup, walking, stairsup, stairsdown");
}

/* The shipped examples load (they are documentation that must not rot). */
static void test_examples_load(void **state)
{
    (void)state;
    static const char *const examples[] = {"default.yaml", "stiff-tendon.yaml",
                                           "nonlinear-contact.yaml", "imported-meshes.yaml"};
    for (size_t i = 0; i < sizeof examples / sizeof examples[0]; i++) {
        char path[512];
        snprintf(path, sizeof path, "%s/examples/%s", KB_SOURCE_DIR, examples[i]);
        kb_study s;
        kb_error err = {0};
        KB_ASSERT_OK(kb_study_load(path, &s, &err), &err);
        if (i == 0) {
            kb_study d;
            kb_study_defaults(&d);
            assert_same_study(&s, &d);
        }
        if (i == 1) {
            KB_ASSERT_NEAR(s.soft_tissue.patellar_tendon_stiffness_N_per_mm, 1000.0, 0.0);
            KB_ASSERT_NEAR(s.soft_tissue.patella_height_offset_mm, 4.0, 0.0);
        }
        if (i == 2)
            assert_int_equal(s.materials.contact_law, KB_CONTACT_NONLINEAR);
    }
    /* the MEASURED-load examples run the subject's own implant: the design
     * of gc4-implant.yaml, whole (design.from, no key of their own) */
    kb_design gc4;
    kb_error err = {0};
    KB_ASSERT_OK(kb_study_load_design(KB_SOURCE_DIR "/examples/gc4-implant.yaml", &gc4, &err), &err);
    assert_string_equal(gc4.name, "gc4-etibia");
    assert_non_null(strstr(gc4.femur.file, "data/gc4/Femoral_Component.stl"));
    static const char *const measured[] = {"gc4-squat.yaml", "gc4-chairrise.yaml"};
    for (size_t i = 0; i < 2; i++) {
        char path[512];
        snprintf(path, sizeof path, "%s/examples/%s", KB_SOURCE_DIR, measured[i]);
        kb_study s;
        KB_ASSERT_OK(kb_study_load(path, &s, &err), &err);
        assert_memory_equal(&s.design, &gc4, sizeof gc4);
        assert_true(s.loads.n_cycles == 4 + 4 * (int)i);
    }
}

/* design.from: the design block of another study file, the naming file's
 * own design keys over it; its mesh paths resolved against its own
 * directory, the naming file's against the naming file's; nothing outside
 * the design block taken; the loaded study stands alone (from is cleared,
 * the resolved study reloads equal). kb_study_load_design gives the same
 * design. */
static void test_design_from(void **state)
{
    (void)state;
    long live = kb_alloc_live();
    char dir[PATH_MAX], want[PATH_MAX + 64];
    assert_non_null(realpath(STUDY_DIR "from", dir));
    kb_study s, ref;
    kb_error err = {0};
    KB_ASSERT_OK(kb_study_load(STUDY_DIR "from/sub/good.yaml", &s, &err), &err);
    KB_ASSERT_OK(kb_study_load(STUDY_DIR "from/implant.yaml", &ref, &err), &err);
    assert_string_equal(s.name, "from-good");
    assert_string_equal(s.design.from, "");               /* applied */
    assert_string_equal(s.design.name, "own-name");       /* own key over the block */
    snprintf(want, sizeof want, "%s/meshes/femur.stl", dir); /* the block's, its directory */
    assert_string_equal(s.design.femur.file, want);
    assert_string_equal(s.design.femur.units, "mm");      /* own key over the block */
    assert_string_equal(ref.design.femur.units, "m");
    KB_ASSERT_NEAR(s.design.femur.translation_mm[0], 1.5, 0.0);
    KB_ASSERT_NEAR(s.design.femur.translation_mm[1], -2.0, 0.0);
    KB_ASSERT_NEAR(s.design.femur.translation_mm[2], 0.25, 0.0);
    assert_string_equal(s.design.insert.file, "/abs/insert.stl");
    snprintf(want, sizeof want, "%s/sub/meshes/patella.stl", dir); /* own, own directory */
    assert_string_equal(s.design.patella.file, want);
    KB_ASSERT_NEAR(s.design.landmarks.rotation_centre_mm[2], 35.0, 0.0);
    assert_true(isnan(s.design.landmarks.mcl_femur_mm[0]));
    KB_ASSERT_NEAR(ref.materials.friction, 0.2, 0.0);
    KB_ASSERT_NEAR(s.materials.friction, 0.05, 0.0);      /* only the design block */
    /* the block alone equals the block's file's design */
    kb_design d;
    memset(&d, 0xa5, sizeof d);
    KB_ASSERT_OK(kb_study_load_design(STUDY_DIR "from/implant.yaml", &d, &err), &err);
    assert_memory_equal(&d, &ref.design, sizeof d);
    /* with the two own keys put back, the design is the block's */
    kb_design mine = s.design;
    memcpy(mine.name, ref.design.name, sizeof mine.name);
    memcpy(mine.femur.units, ref.design.femur.units, sizeof mine.femur.units);
    memcpy(&mine.patella, &ref.design.patella, sizeof mine.patella);
    assert_memory_equal(&mine, &ref.design, sizeof mine);
    /* the resolved study needs no other file */
    assert_round_trip(&s);
    assert_int_equal(kb_alloc_live(), live);
}

/* Every design.from failure: KB_EINPUT, the naming file, the line of
 * design.from and its value, then what is wrong with the named file. */
static void test_design_from_errors(void **state)
{
    (void)state;
    long live = kb_alloc_live();
    char dir[PATH_MAX];
    assert_non_null(realpath(STUDY_DIR "from", dir));
    static const struct {
        const char *file, *value, *fmt; /* fmt: %1$s the from directory */
        int line;
    } cases[] = {
        {"bad-missing.yaml", "nosuch.yaml",
         "no such file %1$s/nosuch.yaml: expected a study file (relative to the directory of "
         STUDY_DIR "from/bad-missing.yaml)", 3},
        {"bad-no-block.yaml", "no-block.yaml",
         "%1$s/no-block.yaml has no design block: expected a study file with design keys (e.g. "
         "design.femur.file)", 4},
        {"bad-chain.yaml", "sub/good.yaml",
         "%1$s/sub/good.yaml:4 has a design.from of its own (\"../implant.yaml\", a chain): "
         "expected a study file whose design block is complete (design.from does not chain)", 2},
        {"bad-self.yaml", "bad-self.yaml",
         "%1$s/bad-self.yaml:2 has a design.from of its own (\"bad-self.yaml\", back to the "
         "first file: a cycle): expected a study file whose design block is complete "
         "(design.from does not chain)", 2},
        {"cycle-a.yaml", "cycle-b.yaml",
         "%1$s/cycle-b.yaml:3 has a design.from of its own (\"cycle-a.yaml\", back to the first "
         "file: a cycle): expected a study file whose design block is complete (design.from "
         "does not chain)", 2},
        {"bad-inner.yaml", "bad-ref.yaml",
         "%1$s/bad-ref.yaml:4: key 'design.femur.units': value \"cm\": expected one of \"mm\", "
         "\"m\"", 2},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        char path[512], what[1024], expected[2048];
        snprintf(path, sizeof path, STUDY_DIR "from/%s", cases[i].file);
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wformat-nonliteral"
        snprintf(what, sizeof what, cases[i].fmt, dir);
#pragma GCC diagnostic pop
        snprintf(expected, sizeof expected, "%s:%d: key 'design.from': value \"%s\": %s", path,
                 cases[i].line, cases[i].value, what);
        kb_study s;
        kb_design d;
        kb_error err = {0};
        KB_ASSERT_STATUS(kb_study_load(path, &s, &err), KB_EINPUT, &err);
        assert_string_equal(err.message, expected);
        kb_error_clear(&err);
        KB_ASSERT_STATUS(kb_study_load_design(path, &d, &err), KB_EINPUT, &err);
        assert_string_equal(err.message, expected);
        assert_int_equal(kb_alloc_live(), live); /* failures release everything too */
    }
}

/* A value of key f other than its default that the key allows (the cross
 * checks between keys included); into *text as YAML and at p in place. */
static int other_value(const kb__field *f, char *text, size_t size, char *p)
{
    double v = f->def;
    switch (f->type) {
    case KB__DOUBLE:
    case KB__INT:
        if (f->lo_kind && f->hi_kind)
            v = 0.5 * (f->lo + f->hi) != f->def ? 0.5 * (f->lo + f->hi) : 0.25 * (f->lo + 3 * f->hi);
        else if (f->lo_kind && f->def > f->lo)
            v = 0.75 * f->def;
        else
            v = f->def + 1.5;
        if (f->type == KB__INT) {
            int i = (int)v;
            i -= i % 2; /* video sizes must be even */
            snprintf(text, size, "%d", i);
            memcpy(p, &i, sizeof i);
        } else {
            snprintf(text, size, "%.17g", v);
            memcpy(p, &v, sizeof v);
        }
        return 1;
    case KB__BOOL: {
        int i = !(int)f->def;
        snprintf(text, size, "%s", i ? "true" : "false");
        memcpy(p, &i, sizeof i);
        return 1;
    }
    case KB__ENUM: {
        int n = 0;
        while (f->names[n])
            n++;
        int i = ((int)f->def + 1) % n;
        snprintf(text, size, "%s", f->names[i]);
        memcpy(p, &i, sizeof i);
        return 1;
    }
    case KB__STRING: {
        if (strstr(f->path, ".file"))
            return 0; /* a mesh file needs a mesh and landmarks: test_mesh_file */
        if (!strcmp(f->path, "design.from"))
            return 0; /* names a study file, applied and cleared: test_design_from */
        const char *t = "k1";
        if (f->names)
            for (int i = 0; f->names[i]; i++)
                if (strcmp(f->names[i], f->def_str ? f->def_str : ""))
                    t = f->names[i];
        snprintf(text, size, "\"%s\"", t);
        memset(p, 0, f->size);
        snprintf(p, f->size, "%s", t);
        return 1;
    }
    case KB__VEC3: {
        const double x[3] = {1.5, -2.25, 3};
        snprintf(text, size, "[1.5, -2.25, 3]");
        memcpy(p, x, sizeof x);
        return 1;
    }
    case KB__CYCLES:
        return 0;
    }
    return 0;
}

/* Every key of the table, set alone in a study file to a value other than
 * its default, lands in exactly its own bytes of kb_study (the generated
 * libcyaml schema and the table agree): the loaded study equals the
 * defaults with that one member changed, byte for byte. */
static void test_every_key_loads(void **state)
{
    (void)state;
    assert_non_null(kb__study_cyaml_schema());
    int tested = 0;
    for (size_t i = 0; i < kb__study_field_count; i++) {
        const kb__field *f = &kb__study_fields[i];
        kb_study want;
        kb_study_defaults(&want);
        char value[64];
        if (!other_value(f, value, sizeof value, (char *)&want + f->offset))
            continue;
        /* the nested YAML of the dotted path */
        char yaml[512] = "", path[64];
        const char *key = f->path;
        int depth = 0;
        for (const char *dot; (dot = strchr(key, '.')); key = dot + 1, depth++)
            snprintf(yaml + strlen(yaml), sizeof yaml - strlen(yaml), "%*s%.*s:\n", 2 * depth, "",
                     (int)(dot - key), key);
        snprintf(yaml + strlen(yaml), sizeof yaml - strlen(yaml), "%*s%s: %s\n", 2 * depth, "",
                 key, value);
        strcpy(path, "/tmp/kb_test_key_XXXXXX");
        int fd = mkstemp(path);
        assert_true(fd >= 0);
        assert_int_equal(write(fd, yaml, strlen(yaml)), (ssize_t)strlen(yaml));
        close(fd);
        kb_study got;
        kb_error err = {0};
        int rc = kb_study_load(path, &got, &err);
        unlink(path);
        if (rc != KB_OK)
            fail_msg("key %s = %s: %s", f->path, value, err.message);
        memset(got.source_path, 0, sizeof got.source_path);
        if (memcmp(&got, &want, sizeof got) != 0)
            fail_msg("key %s = %s: the loaded study differs from the defaults elsewhere, or "
                     "the value did not land in its member", f->path, value);
        tested++;
    }
    assert_true(tested >= 60);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_defaults_valid),
        cmocka_unit_test(test_defaults_file_round_trip),
        cmocka_unit_test(test_partial_file),
        cmocka_unit_test(test_mesh_file),
        cmocka_unit_test(test_strings_round_trip),
        cmocka_unit_test(test_bad_files),
        cmocka_unit_test(test_cycle_names),
        cmocka_unit_test(test_examples_load),
        cmocka_unit_test(test_design_from),
        cmocka_unit_test(test_design_from_errors),
        cmocka_unit_test(test_every_key_loads),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
