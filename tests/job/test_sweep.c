/* test_sweep.c - the sweep section (job/kb_sweep.h): parsing, grid and
 * Latin-hypercube members, key-path application and its errors with
 * file:line, the resolved-study hash, the study loader ignoring `sweep:`,
 * and implant sharing (landmarks of a view equal a fresh implant's). */
#define _POSIX_C_SOURCE 200809L
#include <inttypes.h>
#include <stdlib.h>
#include <unistd.h>

#include "kb_test.h"

#include "kb_geometry.h"
#include "kb_study.h"
#include "kb_sweep.h"
#include "kb_util.h"

/* Recorded hashes (test_hash_recorded). */
#define KNEEBENCH_FNV 0xdf13fd3c6fb3b8f0ULL
#define DEFAULTS_HASH 0xd58fbbd77d23a251ULL

static kb_sweep *parse_ok(const char *text)
{
    kb_sweep *sw = NULL;
    kb_error err = {0};
    KB_ASSERT_OK(kb_sweep_parse("t.yaml", text, strlen(text), &sw, &err), &err);
    assert_non_null(sw);
    return sw;
}

static void parse_fails(const char *text, const char *msg1, const char *msg2)
{
    kb_sweep *sw = NULL;
    kb_error err = {0};
    KB_ASSERT_STATUS(kb_sweep_parse("t.yaml", text, strlen(text), &sw, &err), KB_EINPUT, &err);
    assert_null(sw);
    KB_ASSERT_CONTAINS(err.message, msg1);
    KB_ASSERT_CONTAINS(err.message, msg2);
}

static const char patella_text[] =
    "name: p\n"
    "sweep:\n"
    "  grid:\n"
    "    soft_tissue.patellar_tendon_stiffness_N_per_mm: [300, 500, 1000, 2000]\n"
    "    soft_tissue.patella_height_offset_mm: {from: -6, to: 6, step: 2}\n";

static void test_grid(void **state)
{
    (void)state;
    kb_sweep *sw = parse_ok(patella_text);
    assert_int_equal(kb_sweep_members(sw), 28);
    assert_int_equal(kb_sweep_params(sw), 2);
    assert_string_equal(kb_sweep_param_path(sw, 0), "soft_tissue.patellar_tendon_stiffness_N_per_mm");
    /* the first parameter slowest, the last fastest */
    KB_ASSERT_NEAR(kb_sweep_value(sw, 0, 0), 300, 0);
    KB_ASSERT_NEAR(kb_sweep_value(sw, 0, 1), -6, 0);
    KB_ASSERT_NEAR(kb_sweep_value(sw, 3, 1), 0, 0);
    assert_false(signbit(kb_sweep_value(sw, 3, 1))); /* 0, not -0 */
    KB_ASSERT_NEAR(kb_sweep_value(sw, 6, 1), 6, 0);
    KB_ASSERT_NEAR(kb_sweep_value(sw, 7, 0), 500, 0);
    KB_ASSERT_NEAR(kb_sweep_value(sw, 7, 1), -6, 0);
    KB_ASSERT_NEAR(kb_sweep_value(sw, 27, 0), 2000, 0);
    KB_ASSERT_NEAR(kb_sweep_value(sw, 27, 1), 6, 0);
    /* every combination exactly once */
    int seen[4][7] = {{0}};
    const double k[4] = {300, 500, 1000, 2000};
    for (int i = 0; i < 28; i++) {
        int a = -1, b = (int)lround((kb_sweep_value(sw, i, 1) + 6) / 2);
        for (int q = 0; q < 4; q++)
            if (kb_sweep_value(sw, i, 0) == k[q])
                a = q;
        assert_true(a >= 0 && b >= 0 && b < 7);
        seen[a][b]++;
    }
    for (int a = 0; a < 4; a++)
        for (int b = 0; b < 7; b++)
            assert_int_equal(seen[a][b], 1);
    kb_study s;
    kb_error err = {0};
    KB_ASSERT_OK(kb_sweep_member(sw, 9, &s, &err), &err);
    KB_ASSERT_NEAR(s.soft_tissue.patellar_tendon_stiffness_N_per_mm, 500, 0);
    KB_ASSERT_NEAR(s.soft_tissue.patella_height_offset_mm, -2, 0);
    assert_string_equal(s.name, "default-009"); /* parse only: the default base study */
    kb_sweep_destroy(&sw);
    assert_null(sw);
    kb_sweep_destroy(&sw); /* NULL-safe */
}

static const char lhs_text[] = "sweep:\n"
                               "  latin_hypercube:\n"
                               "    samples: 10\n"
                               "    seed: 42\n"
                               "    ranges:\n"
                               "      materials.friction: [0, 0.1]\n"
                               "      soft_tissue.patella_height_offset_mm: [-6, 6]\n";

static void test_latin_hypercube(void **state)
{
    (void)state;
    kb_sweep *sw = parse_ok(lhs_text);
    assert_int_equal(kb_sweep_members(sw), 10);
    const double lo[2] = {0, -6}, hi[2] = {0.1, 6};
    for (int j = 0; j < 2; j++) {
        int strata[10] = {0};
        for (int i = 0; i < 10; i++) {
            double v = kb_sweep_value(sw, i, j);
            KB_ASSERT_RANGE(v, lo[j], hi[j]);
            int s = (int)floor((v - lo[j]) / (hi[j] - lo[j]) * 10);
            assert_true(s >= 0 && s < 10);
            strata[s]++;
        }
        for (int s = 0; s < 10; s++)
            assert_int_equal(strata[s], 1); /* one sample per stratum and parameter */
    }
    /* reproducible from the seed; another seed gives other samples */
    kb_sweep *again = parse_ok(lhs_text);
    for (int i = 0; i < 10; i++)
        for (int j = 0; j < 2; j++)
            assert_true(kb_sweep_value(sw, i, j) == kb_sweep_value(again, i, j));
    char other[sizeof lhs_text + 8];
    snprintf(other, sizeof other, "%s", lhs_text);
    char *p = strstr(other, "seed: 42");
    memcpy(p, "seed: 43", 8);
    kb_sweep *diff = parse_ok(other);
    int differ = 0;
    for (int i = 0; i < 10; i++)
        differ += kb_sweep_value(sw, i, 0) != kb_sweep_value(diff, i, 0);
    assert_true(differ > 0);
    kb_sweep_destroy(&sw);
    kb_sweep_destroy(&again);
    kb_sweep_destroy(&diff);
    /* grid x samples */
    const char both[] = "sweep:\n"
                        "  grid:\n"
                        "    loads.steps: [20, 40]\n"
                        "  latin_hypercube:\n"
                        "    samples: 3\n"
                        "    ranges:\n"
                        "      materials.friction: [0, 0.1]\n";
    sw = parse_ok(both);
    assert_int_equal(kb_sweep_members(sw), 6);
    KB_ASSERT_NEAR(kb_sweep_value(sw, 2, 0), 20, 0);
    KB_ASSERT_NEAR(kb_sweep_value(sw, 3, 0), 40, 0);
    assert_true(kb_sweep_value(sw, 0, 1) == kb_sweep_value(sw, 3, 1));
    kb_sweep_destroy(&sw);
}

static void test_parse_errors(void **state)
{
    (void)state;
    parse_fails("name: x\n", "t.yaml: no 'sweep:' section", "grid");
    parse_fails("sweep:\n  grid:\n    materials.frction: [1]\n", "t.yaml:3:",
                "'sweep.materials.frction': not a study key");
    parse_fails("sweep:\n  grid:\n    design.name: [1]\n", "t.yaml:3:", "not a numeric key");
    parse_fails("sweep:\n  grid:\n    materials.friction: [0.1, abc]\n", "t.yaml:3:",
                "value abc: expected a number");
    parse_fails("sweep:\n  grid:\n    materials.friction: []\n", "t.yaml:3:", "empty list");
    parse_fails("sweep:\n  grid:\n    materials.friction: 0.1\n", "t.yaml:3:",
                "expected a list of values");
    parse_fails("sweep:\n  grid:\n    materials.friction: {from: 0, to: 1, step: -1}\n",
                "t.yaml:3:", "non-zero step");
    parse_fails("sweep:\n  grid:\n    materials.friction: [0]\n"
                "  latin_hypercube:\n    samples: 2\n    ranges:\n      materials.friction: [0, 1]\n",
                "t.yaml:7:", "swept twice (first on line 3)");
    parse_fails("sweep:\n  latin_hypercube:\n    samples: 2.5\n    ranges:\n      materials.friction: [0, 1]\n",
                "t.yaml:3:", "expected an integer");
    parse_fails("sweep:\n  latin_hypercube:\n    samples: 2\n    ranges:\n      materials.friction: [1, 0]\n",
                "t.yaml:5:", "expected low < high");
    parse_fails("sweep:\n  latin_hypercube:\n    samples: 2\n", "t.yaml:3:", "ranges");
    parse_fails("sweep:\n  grd: {}\n", "t.yaml:2:", "unknown key; allowed in 'sweep'");
    parse_fails("sweep: [1, 2]\n", "t.yaml:1:", "expected a mapping");
}

static void test_set_value(void **state)
{
    (void)state;
    kb_study s;
    kb_study_defaults(&s);
    kb_error err = {0};
    KB_ASSERT_OK(kb_sweep_set_value(&s, "materials.friction", 0.2, "f.yaml", 4, &err), &err);
    KB_ASSERT_NEAR(s.materials.friction, 0.2, 0);
    KB_ASSERT_OK(kb_sweep_set_value(&s, "loads.steps", 42, NULL, 0, &err), &err);
    assert_int_equal(s.loads.steps, 42);
    KB_ASSERT_OK(kb_sweep_set_value(&s, "design.parametric.distal_radius_mm", 36, NULL, 0, &err),
                 &err);
    KB_ASSERT_NEAR(s.design.parametric.distal_radius_mm, 36, 0);
    struct {
        const char *key;
        double v;
        const char *m1, *m2;
    } bad[] = {
        {"materials.friction", -0.1, "f.yaml:7: key 'materials.friction': value -0.1", "expected a number >= 0"},
        {"soft_tissue.patella_height_offset_mm", 25, "value 25", "in [-20, 20]"},
        {"materials.pe_poisson_ratio", 0.5, "value 0.5", "in [0, 0.5)"},
        {"loads.steps", 10.5, "value 10.5", "an integer in [10, 1000000]"},
        {"loads.steps", 5, "value 5", "an integer in [10, 1000000]"},
        {"materials.friction", NAN, "value nan", "expected"},
        {"materials.nosuch", 1, "key 'materials.nosuch': unknown key", "numeric study key"},
        {"solver.mode", 1, "not a numeric key", "numeric study key"},
    };
    for (size_t i = 0; i < sizeof bad / sizeof bad[0]; i++) {
        kb_study before = s;
        kb_error e = {0};
        KB_ASSERT_STATUS(kb_sweep_set_value(&s, bad[i].key, bad[i].v, "f.yaml", 7, &e), KB_EINPUT,
                         &e);
        KB_ASSERT_CONTAINS(e.message, "f.yaml:7: ");
        KB_ASSERT_CONTAINS(e.message, bad[i].m1);
        KB_ASSERT_CONTAINS(e.message, bad[i].m2);
        assert_memory_equal(&before, &s, sizeof s); /* unchanged */
    }
}

/* A member with a bad value fails alone, naming the line of the value. */
static void test_member_errors(void **state)
{
    (void)state;
    const char text[] = "sweep:\n"
                        "  grid:\n"
                        "    soft_tissue.patella_height_offset_mm:\n"
                        "      - 0\n"
                        "      - 30\n"
                        "    materials.pe_poisson_ratio: [0.3, 0.46]\n";
    kb_sweep *sw = parse_ok(text);
    assert_int_equal(kb_sweep_members(sw), 4);
    kb_study s;
    kb_error err = {0};
    KB_ASSERT_OK(kb_sweep_member(sw, 0, &s, &err), &err);
    KB_ASSERT_OK(kb_sweep_member(sw, 1, &s, &err), &err);
    KB_ASSERT_NEAR(s.materials.pe_poisson_ratio, 0.46, 0);
    for (int i = 2; i < 4; i++) {
        kb_error e = {0};
        KB_ASSERT_STATUS(kb_sweep_member(sw, i, &s, &e), KB_EINPUT, &e);
        KB_ASSERT_CONTAINS(e.message,
                           "t.yaml:5: key 'soft_tissue.patella_height_offset_mm': value 30");
    }
    kb_error e = {0};
    KB_ASSERT_STATUS(kb_sweep_member(sw, 4, &s, &e), KB_EINPUT, &e);
    kb_sweep_destroy(&sw);
}

static void test_hash(void **state)
{
    (void)state;
    kb_study a, b;
    kb_study_defaults(&a);
    b = a;
    uint64_t ha, hb;
    kb_error err = {0};
    KB_ASSERT_OK(kb_sweep_study_hash(&a, &ha, &err), &err);
    /* where it is written, its name and source do not count */
    snprintf(b.outputs.dir, sizeof b.outputs.dir, "somewhere/else");
    snprintf(b.name, sizeof b.name, "other-name");
    snprintf(b.source_path, sizeof b.source_path, "/x/y.yaml");
    KB_ASSERT_OK(kb_sweep_study_hash(&b, &hb, &err), &err);
    assert_true(ha == hb);
    /* any configuration change does */
    b.soft_tissue.patellar_tendon_stiffness_N_per_mm = 500.0000001;
    KB_ASSERT_OK(kb_sweep_study_hash(&b, &hb, &err), &err);
    assert_true(ha != hb);
    /* a '#' inside a quoted value is part of the value, not a comment */
    kb_study c = a, d = a;
    snprintf(c.design.name, sizeof c.design.name, "uc#1");
    snprintf(d.design.name, sizeof d.design.name, "uc#2");
    uint64_t hc, hd;
    KB_ASSERT_OK(kb_sweep_study_hash(&c, &hc, &err), &err);
    KB_ASSERT_OK(kb_sweep_study_hash(&d, &hd, &err), &err);
    assert_true(hc != hd && hc != ha);
    uint64_t again;
    KB_ASSERT_OK(kb_sweep_study_hash(&a, &again, &err), &err);
    assert_true(again == ha);
}

/* The hash is the same number in every build, run and machine: FNV-1a 64 of
 * a fixed text equals the value computed independently (Python:
 * h = 0xcbf29ce484222325; for b in data: h = ((h ^ b) * 0x100000001b3) % 2**64),
 * and the defaults' hash equals the value recorded when the key table last
 * changed. That value was computed independently too: the same FNV-1a of
 * `kneebench config --defaults` with the name line set to
 * name: "sweep-member" and the comments, trailing blanks and empty lines
 * dropped (docs/sweep.md, "Resume"). When a key is added, renamed or moved,
 * or a default or the number format changes, this fails: every resumed
 * sweep then re-runs its members; record the new value (printed). */
static void test_hash_recorded(void **state)
{
    (void)state;
    assert_true(kb_hash64("", 0, KB_HASH64_SEED) == 0xcbf29ce484222325ULL);
    assert_true(kb_hash64("kneebench", 9, KB_HASH64_SEED) == KNEEBENCH_FNV);
    kb_study s;
    kb_study_defaults(&s);
    uint64_t h;
    kb_error err = {0};
    KB_ASSERT_OK(kb_sweep_study_hash(&s, &h, &err), &err);
    if (h != DEFAULTS_HASH)
        fail_msg("hash of the default study %016" PRIx64 ", recorded %016" PRIx64
                 ": the resolved study text changed (a key, its order, a default or the "
                 "number format): resumed sweeps re-run every member; if that is intended, "
                 "record the new value",
                 h, (uint64_t)DEFAULTS_HASH);
}

/* kb_study_load reads a file with a sweep section (and ignores it), and
 * kb_sweep_load gives the members on top of the file's base study. */
static void test_load_file(void **state)
{
    (void)state;
    char dir[] = "/tmp/kb_test_sweep_XXXXXX";
    assert_non_null(mkdtemp(dir));
    char path[128];
    snprintf(path, sizeof path, "%s/study.yaml", dir);
    const char text[] = "name: pst\n"
                        "sweep:\n"
                        "  grid:\n"
                        "    soft_tissue.patella_height_offset_mm: [-2, 2]\n"
                        "loads:\n"
                        "  steps: 20\n";
    kb_error err = {0};
    KB_ASSERT_OK(kb_write_file(path, text, strlen(text), &err), &err);
    kb_study s;
    KB_ASSERT_OK(kb_study_load(path, &s, &err), &err);
    assert_int_equal(s.loads.steps, 20);
    kb_sweep *sw = NULL;
    KB_ASSERT_OK(kb_sweep_load(path, &sw, &err), &err);
    assert_int_equal(kb_sweep_members(sw), 2);
    assert_int_equal(kb_sweep_base(sw)->loads.steps, 20);
    KB_ASSERT_OK(kb_sweep_member(sw, 1, &s, &err), &err);
    assert_string_equal(s.name, "pst-001");
    KB_ASSERT_NEAR(s.soft_tissue.patella_height_offset_mm, 2, 0);
    assert_int_equal(s.loads.steps, 20);
    kb_sweep_destroy(&sw);
    /* an unknown key elsewhere is still an error for the study loader */
    const char bad[] = "sweep:\n  grid:\n    materials.friction: [0]\nmaterials:\n  frction: 1\n";
    KB_ASSERT_OK(kb_write_file(path, bad, strlen(bad), &err), &err);
    kb_error e = {0};
    KB_ASSERT_STATUS(kb_sweep_load(path, &sw, &e), KB_EINPUT, &e);
    KB_ASSERT_CONTAINS(e.message, ":5: key 'materials.frction': unknown key");
    unlink(path);
    rmdir(dir);
}

/* The landmarks of a shared implant's view equal those of an implant built
 * for the member itself (patella height and Q angle change only landmarks). */
static void test_implant_view(void **state)
{
    (void)state;
    kb_study base, member;
    kb_study_defaults(&base);
    member = base;
    member.soft_tissue.patella_height_offset_mm = 4;
    member.soft_tissue.quadriceps_q_angle_deg = 10;
    member.soft_tissue.patellar_tendon_stiffness_N_per_mm = 2000;
    assert_true(kb_sweep_same_design(&base, &member));
    kb_study other = base;
    other.design.parametric.distal_radius_mm = 36;
    assert_false(kb_sweep_same_design(&base, &other));
    kb_implant *shared = NULL, *own = NULL;
    kb_error err = {0};
    KB_ASSERT_OK(kb_implant_create(&base, &shared, &err), &err);
    KB_ASSERT_OK(kb_implant_create(&member, &own, &err), &err);
    kb_implant view;
    KB_ASSERT_OK(kb_sweep_implant_view(shared, &member, &view, &err), &err);
    assert_memory_equal(&view.landmarks, &own->landmarks, sizeof view.landmarks);
    assert_true(view.femur_distance == shared->femur_distance);
    assert_true(memcmp(&shared->landmarks, &own->landmarks, sizeof own->landmarks) != 0);
    kb_implant_destroy(&own);
    kb_implant_destroy(&shared);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_grid),         cmocka_unit_test(test_latin_hypercube),
        cmocka_unit_test(test_parse_errors), cmocka_unit_test(test_set_value),
        cmocka_unit_test(test_member_errors), cmocka_unit_test(test_hash), cmocka_unit_test(test_hash_recorded),
        cmocka_unit_test(test_load_file),    cmocka_unit_test(test_implant_view),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
