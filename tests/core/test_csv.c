/* test_csv.c - the CSV module: quoting rules, comments, BOM, malformed
 * records with their line numbers, strict numbers, and writer -> reader
 * round trips. */
#define _XOPEN_SOURCE 700
#include "kb_test.h"

#include <stdlib.h>
#include <unistd.h>

#include "kb_csv.h"
#include "kb_util.h"

/* Reads text and joins every record as "f1|f2|...;" (comments as "#text;"). */
static int slurp(const char *text, const kb_csv_options *opt, char *out, size_t size, kb_error *err)
{
    kb_csv_reader *r = NULL;
    KB_CALL(kb_csv_open_text("t.csv", text, strlen(text), opt, &r, err));
    out[0] = '\0';
    int kind, rc;
    while ((rc = kb_csv_next(r, &kind, err)) == KB_OK && kind != KB_CSV_END) {
        size_t n = strlen(out);
        if (kind == KB_CSV_COMMENT) {
            snprintf(out + n, size - n, "#%s@%ld;", kb_csv_comment(r), kb_csv_line(r));
            continue;
        }
        for (int i = 0; i < kb_csv_n_fields(r); i++) {
            n = strlen(out);
            snprintf(out + n, size - n, "%s%s", i ? "|" : "", kb_csv_field(r, i));
        }
        n = strlen(out);
        snprintf(out + n, size - n, "@%ld;", kb_csv_line(r));
    }
    kb_csv_close(&r);
    assert_null(r);
    return rc;
}

static void test_quoting(void **state)
{
    (void)state;
    kb_error err = {0};
    char out[512];
    long live = kb_alloc_live();
    KB_ASSERT_OK(slurp("a,b,c\n1,\"x,y\",\"say \"\"hi\"\"\"\n", NULL, out, sizeof out, &err), &err);
    assert_string_equal(out, "a|b|c@1;1|x,y|say \"hi\"@2;");
    /* a line break inside quotes: the record starts on line 2, the next on 4 */
    KB_ASSERT_OK(slurp("h\r\n\"two\nlines\"\r\nlast", NULL, out, sizeof out, &err), &err);
    assert_string_equal(out, "h@1;two\nlines@2;last@4;");
    /* blanks around bare and quoted fields are dropped; empty fields kept */
    KB_ASSERT_OK(slurp(" a , \"b \" ,,\n", NULL, out, sizeof out, &err), &err);
    assert_string_equal(out, "a|b ||@1;");
    assert_int_equal(kb_alloc_live(), live);
}

static void test_comments_bom_sniff(void **state)
{
    (void)state;
    kb_error err = {0};
    char out[512];
    kb_csv_options opt = {.delimiter = KB_CSV_SNIFF, .comment = '#'};
    KB_ASSERT_OK(slurp("\xef\xbb\xbf# side: left\n\n  ## cycle: x \ntime_s;Fz_N\n1,5;2\n", &opt, out,
                       sizeof out, &err),
                 &err);
    assert_string_equal(out, "#side: left@1;#cycle: x@3;time_s|Fz_N@4;1,5|2@5;");
    /* TAB as delimiter keeps the tabs as separators and trims spaces only */
    KB_ASSERT_OK(slurp("a\tb\n 1 \t\t3\n", &opt, out, sizeof out, &err), &err);
    assert_string_equal(out, "a|b@1;1||3@2;");
    /* without comments a '#' is data */
    KB_ASSERT_OK(slurp("#a,b\n", NULL, out, sizeof out, &err), &err);
    assert_string_equal(out, "#a|b@1;");
}

static void test_malformed(void **state)
{
    (void)state;
    kb_error err = {0};
    char out[512];
    KB_ASSERT_STATUS(slurp("a,b\n1,\"open\n2,3\n", NULL, out, sizeof out, &err), KB_EINPUT, &err);
    KB_ASSERT_CONTAINS(err.message, "t.csv:4: a quoted field opened on line 2 is not closed");
    kb_error_clear(&err);
    KB_ASSERT_STATUS(slurp("a,b\n1,2\n3,\"x\"y\n", NULL, out, sizeof out, &err), KB_EINPUT, &err);
    KB_ASSERT_CONTAINS(err.message, "t.csv:3: field 2: text after the closing quote");
    kb_error_clear(&err);
    KB_ASSERT_STATUS(slurp("a,b\n5\" x,2\n", NULL, out, sizeof out, &err), KB_EINPUT, &err);
    KB_ASSERT_CONTAINS(err.message, "t.csv:2: field 1: a double quote inside an unquoted field");
    kb_error_clear(&err);
    kb_csv_reader *r = NULL;
    KB_ASSERT_STATUS(kb_csv_open_text("bin.csv", "a,b\nc\0d", 7, NULL, &r, &err), KB_EINPUT, &err);
    KB_ASSERT_CONTAINS(err.message, "bin.csv:2: a NUL byte (at byte 5)");
    assert_null(r);
    kb_error_clear(&err);
    /* too many fields */
    size_t n = 2 * KB_CSV_MAX_FIELDS + 2;
    char *wide = malloc(n + 1);
    for (size_t i = 0; i < n; i++)
        wide[i] = i % 2 ? ',' : '1';
    wide[n] = '\0';
    KB_ASSERT_STATUS(slurp(wide, NULL, out, sizeof out, &err), KB_EINPUT, &err);
    KB_ASSERT_CONTAINS(err.message, "t.csv:1: more than 4096 fields");
    free(wide);
}

static void test_numbers(void **state)
{
    (void)state;
    double v = -7;
    assert_true(kb_csv_parse_double(" -12.5e2 ", 0, &v));
    KB_ASSERT_NEAR(v, -1250.0, 0);
    assert_true(kb_csv_parse_double("13,05", 1, &v));
    KB_ASSERT_NEAR(v, 13.05, 1e-15);
    assert_true(kb_csv_parse_double(".5", 0, &v));
    KB_ASSERT_NEAR(v, 0.5, 0);
    assert_true(kb_csv_parse_double("1e300", 0, &v)); /* finite: range is the caller's rule */
    v = 42;
    static const char *const bad[] = {"13,05", "-0x1F126.685", "inf", "nan", "1e400", "", " ",
                                      "1.5x", "e5", "1e", "--1", "1.2.3", "0x10", "1e+"};
    for (size_t i = 0; i < sizeof bad / sizeof bad[0]; i++) {
        if (kb_csv_parse_double(bad[i], 0, &v))
            print_error("'%s' accepted as %g\n", bad[i], v), fail();
    }
    assert_true(v == 42); /* untouched */
    assert_false(kb_csv_parse_double("1,2,3", 1, &v));
    long l = 0;
    assert_true(kb_csv_parse_long(" 17 ", 0, 100, &l));
    assert_int_equal(l, 17);
    assert_false(kb_csv_parse_long("101", 0, 100, &l));
    assert_false(kb_csv_parse_long("99999999999999999999999", 0, 100, &l));
    assert_false(kb_csv_parse_long("1.0", 0, 100, &l));
    assert_false(kb_csv_parse_long("", 0, 100, &l));
}

static void test_writer_round_trip(void **state)
{
    (void)state;
    char path[] = "/tmp/kb_test_csv_XXXXXX";
    int fd = mkstemp(path);
    assert_true(fd >= 0);
    FILE *f = fdopen(fd, "w");
    kb_csv_writer w;
    kb_csv_writer_init(&w, f);
    kb_error err = {0};
    static const char *const texts[] = {"plain", "a,b", "say \"hi\"", " pad ", "#hash", "two\nlines",
                                        "", "cr\r"};
    const size_t nt = sizeof texts / sizeof texts[0];
    kb_csv_put_comment(&w, "kneebench\ntest");
    for (size_t i = 0; i < nt; i++)
        kb_csv_put_text(&w, texts[i]);
    KB_ASSERT_OK(kb_csv_end_row(&w, path, &err), &err);
    const double values[] = {0.1 + 0.2, -1e-300, 6.02214076e23, NAN, INFINITY, -INFINITY};
    for (size_t i = 0; i < 6; i++)
        kb_csv_put_double(&w, values[i]);
    kb_csv_put_long(&w, -42);
    KB_ASSERT_OK(kb_csv_end_row(&w, path, &err), &err);
    fclose(f);

    kb_csv_reader *r = NULL;
    KB_ASSERT_OK(kb_csv_open(path, &(kb_csv_options){.comment = '#'}, &r, &err), &err);
    int kind;
    KB_ASSERT_OK(kb_csv_next(r, &kind, &err), &err);
    assert_int_equal(kind, KB_CSV_COMMENT);
    assert_string_equal(kb_csv_comment(r), "kneebench test");
    KB_ASSERT_OK(kb_csv_next(r, &kind, &err), &err);
    assert_int_equal(kind, KB_CSV_ROW);
    assert_int_equal(kb_csv_n_fields(r), (int)nt);
    for (size_t i = 0; i < nt; i++)
        assert_string_equal(kb_csv_field(r, (int)i), texts[i]);
    KB_ASSERT_OK(kb_csv_next(r, &kind, &err), &err);
    assert_int_equal(kb_csv_line(r), 4);
    assert_int_equal(kb_csv_n_fields(r), 7);
    for (int i = 0; i < 3; i++) {
        double v;
        assert_true(kb_csv_parse_double(kb_csv_field(r, i), 0, &v));
        KB_ASSERT_REL(v, values[i], 1e-15); /* %.15g keeps 15 significant digits */
    }
    assert_string_equal(kb_csv_field(r, 3), "nan");
    assert_string_equal(kb_csv_field(r, 4), "inf");
    assert_string_equal(kb_csv_field(r, 5), "-inf");
    assert_string_equal(kb_csv_field(r, 6), "-42");
    assert_string_equal(kb_csv_field(r, 7), ""); /* out of range */
    KB_ASSERT_OK(kb_csv_next(r, &kind, &err), &err);
    assert_int_equal(kind, KB_CSV_END);
    kb_csv_close(&r);
    kb_csv_close(&r); /* twice is fine */
    unlink(path);
}

/* The helpers that keep older files' bytes: put_quoted always quotes,
 * put_number_fmt uses the given precision; both read back as put. */
static void test_writer_fixed_layouts(void **state)
{
    (void)state;
    char path[] = "/tmp/kb_test_csv_XXXXXX";
    int fd = mkstemp(path);
    assert_true(fd >= 0);
    FILE *f = fdopen(fd, "w");
    kb_csv_writer w;
    kb_csv_writer_init(&w, f);
    kb_error err = {0};
    kb_csv_put_quoted(&w, "plain");
    kb_csv_put_quoted(&w, "a,\"b\"");
    kb_csv_put_quoted(&w, NULL);
    kb_csv_put_number_fmt(&w, "%.4f", -1.23456);
    kb_csv_put_number_fmt(&w, "%.6g", 1234567.0);
    kb_csv_put_number_fmt(&w, "%.3f", NAN);
    KB_ASSERT_OK(kb_csv_end_row(&w, path, &err), &err);
    fclose(f);
    char *text = NULL;
    size_t len = 0;
    KB_ASSERT_OK(kb_read_file(path, &text, &len, &err), &err);
    assert_string_equal(text, "\"plain\",\"a,\"\"b\"\"\",\"\",-1.2346,1.23457e+06,nan\n");
    char got[256];
    KB_ASSERT_OK(slurp(text, NULL, got, sizeof got, &err), &err);
    assert_string_equal(got, "plain|a,\"b\"||-1.2346|1.23457e+06|nan@1;");
    kb_free(text);
    unlink(path);
}

static void test_full_disk(void **state)
{
    (void)state;
    FILE *f = fopen("/dev/full", "w");
    if (!f)
        skip();
    kb_csv_writer w;
    kb_csv_writer_init(&w, f);
    kb_csv_put_text(&w, "x");
    kb_error err = {0};
    KB_ASSERT_STATUS(kb_csv_end_row(&w, "/dev/full", &err), KB_EFAIL, &err);
    KB_ASSERT_CONTAINS(err.message, "/dev/full: write failed: No space left on device");
    fclose(f);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_quoting),        cmocka_unit_test(test_comments_bom_sniff),
        cmocka_unit_test(test_malformed),      cmocka_unit_test(test_numbers),
        cmocka_unit_test(test_writer_round_trip), cmocka_unit_test(test_full_disk),
        cmocka_unit_test(test_writer_fixed_layouts),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
