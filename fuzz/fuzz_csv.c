/* fuzz_csv.c - the CSV module (core/kb_csv): any input either fails with a
 * message or gives records that, written back with the CSV writer and read
 * again, are the same fields (the round trip the module promises). */
#define _XOPEN_SOURCE 700
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "kb_csv.h"
#include "kb_fuzz.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    kb_error err = {0};
    kb_csv_reader *r = NULL;
    kb_csv_options opt = {.delimiter = size && data[0] & 1 ? KB_CSV_SNIFF : 0,
                          .comment = size && data[0] & 2 ? '#' : 0};
    if (kb_csv_open_text("fuzz.csv", (const char *)data, size, &opt, &r, &err) != KB_OK)
        return 0;
    char *out = NULL;
    size_t out_len = 0;
    FILE *f = open_memstream(&out, &out_len);
    kb_csv_writer w;
    kb_csv_writer_init(&w, f);
    int kind, rows = 0;
    while (kb_csv_next(r, &kind, &err) == KB_OK && kind == KB_CSV_ROW) {
        if (kb_csv_delimiter(r) != ',')
            break; /* the writer writes ',' only */
        for (int i = 0; i < kb_csv_n_fields(r); i++) {
            double v;
            kb_csv_parse_double(kb_csv_field(r, i), 1, &v);
            kb_csv_put_text(&w, kb_csv_field(r, i));
        }
        kb_csv_end_row(&w, "memory", &err);
        rows++;
    }
    fclose(f);
    /* read the written rows back and compare field by field */
    kb_csv_reader *again = NULL;
    kb_csv_reader *first = NULL;
    kb_error e2 = {0};
    if (kb_csv_open_text("again.csv", out, out_len, NULL, &again, &e2) != KB_OK ||
        kb_csv_open_text("fuzz.csv", (const char *)data, size, &opt, &first, &e2) != KB_OK)
        abort();
    for (int k = 0; k < rows; k++) {
        int k1, k2;
        do {
            if (kb_csv_next(first, &k1, &e2) != KB_OK)
                abort();
        } while (k1 == KB_CSV_COMMENT);
        if (kb_csv_next(again, &k2, &e2) != KB_OK || k1 != KB_CSV_ROW || k2 != KB_CSV_ROW)
            abort();
        if (kb_csv_n_fields(first) != kb_csv_n_fields(again))
            abort();
        for (int i = 0; i < kb_csv_n_fields(first); i++)
            if (strcmp(kb_csv_field(first, i), kb_csv_field(again, i)) != 0)
                abort();
    }
    kb_csv_close(&again);
    kb_csv_close(&first);
    kb_csv_close(&r);
    free(out);
    return 0;
}
