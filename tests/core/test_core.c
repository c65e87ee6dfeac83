#define _XOPEN_SOURCE 700
#include "kb_test.h"

#include <stdlib.h>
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
        cmocka_unit_test(test_hash),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
