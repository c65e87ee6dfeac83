#define _XOPEN_SOURCE 700
#include "kb_test.h"

#include <stdlib.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#include "kb_error.h"
#include "kb_util.h"

static int fails_with_context(kb_error *err)
{
    KB_CHECK(err, 0, KB_EINPUT, "study.yaml:3: key 'friction': value -1 is below 0");
    return KB_OK;
}

static int outer(kb_error *err)
{
    int rc = fails_with_context(err);
    if (rc)
        return kb_error_set(err, rc, __FILE__, __LINE__, "while loading");
    return KB_OK;
}

static void test_error_chain(void **state)
{
    (void)state;
    kb_error err = {0};
    KB_ASSERT_STATUS(outer(&err), KB_EINPUT, &err);
    assert_string_equal(err.message, "while loading: study.yaml:3: key 'friction': value -1 is below 0");
    assert_int_equal(err.status, KB_EINPUT);
    assert_non_null(err.src_file);
    kb_error_clear(&err);
    assert_int_equal(err.status, KB_OK);
    assert_string_equal(kb_status_name(KB_ENOCONV), "not converged");
}

static void test_alloc_count(void **state)
{
    (void)state;
    long before = kb_alloc_live();
    void *a = kb_malloc(10), *b = kb_calloc(3, 4);
    assert_int_equal(kb_alloc_live(), before + 2);
    a = kb_realloc(a, 1000);
    kb_free(a);
    kb_free(b);
    kb_free(NULL);
    assert_int_equal(kb_alloc_live(), before);
}

static void test_outdir_atomic(void **state)
{
    (void)state;
    char base[] = "/tmp/kb_test_outdir_XXXXXX";
    assert_non_null(mkdtemp(base));
    char final[512], file[8192];
    snprintf(final, sizeof final, "%s/run", base);
    kb_error err = {0};
    kb_outdir o;
    KB_ASSERT_OK(kb_outdir_begin(&o, final, 0, &err), &err);
    assert_false(kb_path_exists(final));
    snprintf(file, sizeof file, "%s/a.txt", o.tmp_path);
    KB_ASSERT_OK(kb_write_file(file, "one", 3, &err), &err);
    KB_ASSERT_OK(kb_outdir_commit(&o, &err), &err);
    assert_true(kb_path_exists(final));

    /* A second run without force is refused and leaves the first intact. */
    KB_ASSERT_STATUS(kb_outdir_begin(&o, final, 0, &err), KB_EINPUT, &err);
    KB_ASSERT_CONTAINS(err.message, "--force");
    kb_error_clear(&err);

    /* An aborted forced run leaves the old result untouched. */
    KB_ASSERT_OK(kb_outdir_begin(&o, final, 1, &err), &err);
    kb_outdir_abort(&o);
    assert_false(kb_path_exists(o.tmp_path));
    snprintf(file, sizeof file, "%s/a.txt", final);
    char *text = NULL;
    KB_ASSERT_OK(kb_read_file(file, &text, NULL, &err), &err);
    assert_string_equal(text, "one");
    kb_free(text);

    /* A committed forced run replaces it. */
    KB_ASSERT_OK(kb_outdir_begin(&o, final, 1, &err), &err);
    snprintf(file, sizeof file, "%s/b.txt", o.tmp_path);
    KB_ASSERT_OK(kb_write_file(file, "two", 3, &err), &err);
    KB_ASSERT_OK(kb_outdir_commit(&o, &err), &err);
    snprintf(file, sizeof file, "%s/a.txt", final);
    assert_false(kb_path_exists(file));
    KB_ASSERT_OK(kb_remove_tree(base, &err), &err);
}

/* A pid that no longer runs: a child that has exited and been reaped. */
static long dead_pid(void)
{
    pid_t p = fork();
    if (p == 0)
        _exit(0);
    waitpid(p, NULL, 0);
    return (long)p;
}

/* Claims: a second writer of the same directory is refused while the first
 * holds it, the directory is never replaced behind a run's back, and the
 * leftovers of killed runs are removed (those of live processes kept). */
static void test_outdir_claim(void **state)
{
    (void)state;
    char base[] = "/tmp/kb_test_claim_XXXXXX";
    assert_non_null(mkdtemp(base));
    char final[512], path[1024];
    snprintf(final, sizeof final, "%s/run", base);
    kb_error err = {0};
    kb_outdir a, b;
    KB_ASSERT_OK(kb_outdir_begin(&a, final, 0, &err), &err);
    KB_ASSERT_STATUS(kb_outdir_begin(&b, final, 1, &err), KB_EINPUT, &err);
    char expect[128];
    snprintf(expect, sizeof expect, "is being written by process %ld", (long)getpid());
    KB_ASSERT_CONTAINS(err.message, expect);
    kb_error_clear(&err);
    KB_ASSERT_OK(kb_outdir_commit(&a, &err), &err);
    snprintf(path, sizeof path, "%s.lock", final);
    assert_false(kb_path_exists(path)); /* released */
    KB_ASSERT_STATUS(kb_outdir_begin(&b, final, 0, &err), KB_EINPUT, &err);
    KB_ASSERT_CONTAINS(err.message, "already exists");
    kb_error_clear(&err);

    /* something else creates the directory while a run works: kept apart */
    char other[600];
    snprintf(other, sizeof other, "%s/other", base);
    KB_ASSERT_OK(kb_outdir_begin(&a, other, 0, &err), &err);
    KB_ASSERT_OK(kb_mkdir_p(other, &err), &err);
    KB_ASSERT_STATUS(kb_outdir_commit(&a, &err), KB_EINPUT, &err);
    KB_ASSERT_CONTAINS(err.message, "it already exists); they are kept in");
    assert_true(kb_path_exists(a.tmp_path));
    kb_outdir_abort(&a); /* no longer active: keeps the results */
    assert_true(kb_path_exists(a.tmp_path));
    kb_error_clear(&err);

    /* leftovers of a killed run (dead pid) go, a live process's stay */
    long dead = dead_pid();
    char stale[700], live[700], lock[700], unrelated[700];
    snprintf(stale, sizeof stale, "%s/cycle.tmp-%ld", base, dead);
    snprintf(live, sizeof live, "%s/cycle.tmp-%ld", base, (long)getppid());
    snprintf(lock, sizeof lock, "%s/cycle.lock", base);
    snprintf(unrelated, sizeof unrelated, "%s/other.tmp-%ld", base, dead);
    KB_ASSERT_OK(kb_mkdir_p(stale, &err), &err);
    KB_ASSERT_OK(kb_mkdir_p(live, &err), &err);
    KB_ASSERT_OK(kb_mkdir_p(unrelated, &err), &err);
    char pid_text[32];
    snprintf(pid_text, sizeof pid_text, "%ld\n", dead);
    KB_ASSERT_OK(kb_write_file(lock, pid_text, strlen(pid_text), &err), &err);
    assert_true(kb_is_temporary_name("cycle.tmp-12") && kb_is_temporary_name(".report.tmp-3") &&
                kb_is_temporary_name("x.lock") && !kb_is_temporary_name("kneebend") &&
                !kb_is_temporary_name("a.tmp-") && !kb_is_temporary_name("a.tmp-1x"));
    snprintf(path, sizeof path, "%s/cycle", base);
    KB_ASSERT_OK(kb_outdir_begin(&a, path, 0, &err), &err); /* takes over the dead lock */
    assert_false(kb_path_exists(stale));
    assert_true(kb_path_exists(live));
    assert_true(kb_path_exists(unrelated)); /* another name: not this run's to judge */
    kb_outdir_abort(&a);
    assert_false(kb_path_exists(lock));
    KB_ASSERT_OK(kb_remove_tree(base, &err), &err);
}

/* Two processes start writing the same directory at once: exactly one
 * writes it, the other is refused with KB_EINPUT before it starts work. */
static void test_outdir_race(void **state)
{
    (void)state;
    char base[] = "/tmp/kb_test_race_XXXXXX";
    assert_non_null(mkdtemp(base));
    char final[512];
    snprintf(final, sizeof final, "%s/run", base);
    int go[2];
    assert_int_equal(pipe(go), 0);
    pid_t kids[2];
    for (int k = 0; k < 2; k++) {
        kids[k] = fork();
        if (kids[k] == 0) {
            char c;
            close(go[1]);
            if (read(go[0], &c, 1) != 0)
                _exit(9);
            kb_error err = {0};
            kb_outdir o;
            int rc = kb_outdir_begin(&o, final, 0, &err);
            if (rc == KB_OK) {
                char file[8200];
                snprintf(file, sizeof file, "%s/who.txt", o.tmp_path);
                nanosleep(&(struct timespec){0, 50000000L}, NULL); /* the work */
                rc = kb_write_file(file, k ? "1" : "0", 1, &err);
                if (rc == KB_OK)
                    rc = kb_outdir_commit(&o, &err);
            }
            _exit(rc);
        }
    }
    close(go[0]);
    close(go[1]); /* both start now */
    int status[2], ok = 0, refused = 0;
    for (int k = 0; k < 2; k++) {
        waitpid(kids[k], &status[k], 0);
        assert_true(WIFEXITED(status[k]));
        ok += WEXITSTATUS(status[k]) == KB_OK;
        refused += WEXITSTATUS(status[k]) == KB_EINPUT;
    }
    assert_int_equal(ok, 1);
    assert_int_equal(refused, 1);
    char file[600], *text = NULL;
    snprintf(file, sizeof file, "%s/who.txt", final);
    kb_error err = {0};
    KB_ASSERT_OK(kb_read_file(file, &text, NULL, &err), &err);
    int winner = WEXITSTATUS(status[0]) == KB_OK ? 0 : 1;
    assert_int_equal(text[0] - '0', winner);
    kb_free(text);
    KB_ASSERT_OK(kb_remove_tree(base, &err), &err);
}

static void test_hash(void **state)
{
    (void)state;
    /* FNV-1a 64 reference value for "a". */
    assert_true(kb_hash64("a", 1, KB_HASH64_SEED) == 0xaf63dc4c8601ec8cULL);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_error_chain),
        cmocka_unit_test(test_alloc_count),
        cmocka_unit_test(test_outdir_atomic),
        cmocka_unit_test(test_outdir_claim),
        cmocka_unit_test(test_outdir_race),
        cmocka_unit_test(test_hash),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
