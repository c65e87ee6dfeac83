/* kb_csv.h - the one CSV reader and writer of kneebench.
 *
 * Every CSV file kneebench reads or writes (load files, timeseries.csv,
 * verify.csv, render/manifest.csv, a sweep's summary.csv) follows one set of
 * rules, those of RFC 4180 with three allowances for files made by hand or by
 * spreadsheets:
 *   - a field is either bare (no double quote in it) or enclosed in double
 *     quotes; inside quotes the delimiter, line breaks and "" (one literal
 *     quote) may appear. A quote inside a bare field, text after a closing
 *     quote or a quote left open at the end of the file is an error;
 *   - lines end in LF or CR LF; a UTF-8 byte order mark at the start of the
 *     file is skipped; a NUL byte anywhere is an error (not a text file);
 *   - with kb_csv_options.comment = '#', a line whose first non-blank
 *     character is '#' is a comment (handed to the caller, not split), and
 *     lines holding only blanks are skipped.
 * Bare fields are trimmed of blanks (space, TAB) at both ends unless TAB is
 * the delimiter, in which case only spaces are trimmed; quoted fields are
 * kept as written.
 *
 * Numbers: kb_csv_parse_double accepts plain decimal notation only
 * ([sign] digits [. digits] [e [sign] digits], optionally with a decimal
 * comma) and a finite result; hex floats, inf, nan, "1.5x" and overflow are
 * refused.
 *
 * Reading:
 *   kb_csv_reader *r = NULL;
 *   KB_CALL(kb_csv_open(path, &(kb_csv_options){.comment = '#'}, &r, err));
 *   int kind;
 *   while ((rc = kb_csv_next(r, &kind, err)) == KB_OK && kind != KB_CSV_END) {
 *       if (kind == KB_CSV_COMMENT) { ... kb_csv_comment(r) ... continue; }
 *       for (int i = 0; i < kb_csv_n_fields(r); i++) ... kb_csv_field(r, i) ...
 *   }
 *   kb_csv_close(&r);
 * Messages from the reader start with "path:line:" where line is the
 * 1-based line on which the record starts.
 *
 * Writing (streams to a caller-owned FILE*):
 *   kb_csv_writer w;
 *   kb_csv_writer_init(&w, f);
 *   kb_csv_put_text(&w, "member"); kb_csv_put_double(&w, 1.5);
 *   KB_CALL(kb_csv_end_row(&w, path, err));
 * A text field is quoted when it holds the delimiter, a quote, a line break,
 * a leading '#' or byte order mark, or blanks at either end, so that
 * kb_csv_next gives back exactly the text that was put.
 */
#ifndef KB_CSV_H
#define KB_CSV_H

#include <stddef.h>
#include <stdio.h>

#include "kb_error.h"

/* Largest number of fields in one record (more is an error naming the
 * line). */
#define KB_CSV_MAX_FIELDS 4096

/* What kb_csv_next found. */
enum kb_csv_kind {
    KB_CSV_END = 0,     /* end of the input; no record */
    KB_CSV_ROW = 1,     /* a record: kb_csv_n_fields / kb_csv_field */
    KB_CSV_COMMENT = 2  /* a comment line: kb_csv_comment */
};

/* Reader options; the zero value means: delimiter ',', no comments. */
typedef struct kb_csv_options {
    /* ',' ';' or '\t'; 0 means ','. KB_CSV_SNIFF means: taken from the first
     * record (the header row): ',' if it holds one outside quotes, else ';',
     * else TAB, else ','. */
    char delimiter;
    /* '#' to hand comment lines to the caller; 0 means no comments (a '#'
     * then starts an ordinary field). */
    char comment;
} kb_csv_options;

#define KB_CSV_SNIFF ((char)1)

typedef struct kb_csv_reader kb_csv_reader;

/* Opens the file at path and reads it whole. Fails with KB_EINPUT when it
 * cannot be opened or holds a NUL byte, KB_EFAIL when out of memory. opt may
 * be NULL (defaults). *out is owned by the caller: kb_csv_close. */
int kb_csv_open(const char *path, const kb_csv_options *opt, kb_csv_reader **out, kb_error *err);

/* Same on text[0..len) already in memory (copied; the caller keeps text).
 * name is used in messages in place of a path. */
int kb_csv_open_text(const char *name, const char *text, size_t len, const kb_csv_options *opt,
                     kb_csv_reader **out, kb_error *err);

/* Reads the next record or comment line and sets *kind (enum kb_csv_kind).
 * Fails with KB_EINPUT (message "path:line: ...") on a malformed record:
 * a stray or unterminated quote, text after a closing quote, more than
 * KB_CSV_MAX_FIELDS fields. Fields and comment stay valid until the next
 * call. */
int kb_csv_next(kb_csv_reader *r, int *kind, kb_error *err);

/* Fields of the current record (KB_CSV_ROW): their count (>= 1; an empty
 * line inside the data gives one empty field unless comments are on, where
 * blank lines are skipped) and field i (0-based, NUL-terminated, "" when i is
 * out of range). */
int kb_csv_n_fields(const kb_csv_reader *r);
const char *kb_csv_field(const kb_csv_reader *r, int i);

/* Text of the current comment line after the comment character, with
 * leading blanks and further comment characters removed. */
const char *kb_csv_comment(const kb_csv_reader *r);

/* 1-based line on which the current record or comment starts. */
long kb_csv_line(const kb_csv_reader *r);

/* Path (or name) given at open, for messages. */
const char *kb_csv_path(const kb_csv_reader *r);

/* Delimiter in use (after sniffing, once the first record is read). */
char kb_csv_delimiter(const kb_csv_reader *r);

/* 64-bit hash (kb_hash64, KB_HASH64_SEED) of the whole input as read,
 * for provenance. */
unsigned long long kb_csv_hash(const kb_csv_reader *r);

/* Frees the reader and sets *r to NULL. Accepts NULL and *r == NULL. */
void kb_csv_close(kb_csv_reader **r);

/* Parses field as a plain decimal number (see the header comment) into
 * *value. decimal_comma: a ',' is taken as the decimal point. Blanks around
 * the number are allowed. Returns 1 on success, 0 otherwise (value left
 * untouched). */
int kb_csv_parse_double(const char *field, int decimal_comma, double *value);

/* Parses field as a decimal integer in [min, max]. Returns 1 on success. */
int kb_csv_parse_long(const char *field, long min, long max, long *value);

/* ------------------------------------------------------------ writer */

/* Plain data: a row in progress on a caller-owned FILE*. */
typedef struct kb_csv_writer {
    FILE *f;
    char delimiter; /* ',' after init */
    int n_fields;   /* fields put on the current row */
} kb_csv_writer;

/* Starts writing rows to f with delimiter ','. */
void kb_csv_writer_init(kb_csv_writer *w, FILE *f);

/* Puts one field on the current row: text (quoted when needed; NULL is an
 * empty field), a double as %.15g (nan and inf as "nan", "inf", "-inf"), an
 * integer. */
void kb_csv_put_text(kb_csv_writer *w, const char *text);
void kb_csv_put_double(kb_csv_writer *w, double value);
void kb_csv_put_long(kb_csv_writer *w, long value);

/* Puts text as a field always enclosed in double quotes ("" for a quote),
 * even when it would not need them; for files whose existing layout quotes
 * every free-text column (verify.csv, summary.csv's reason). NULL is "". */
void kb_csv_put_quoted(kb_csv_writer *w, const char *text);

/* Puts value formatted by fmt, a printf format holding exactly one double
 * conversion (e.g. "%.4f", "%.6g") and nothing else, for writers whose
 * files fix a precision other than kb_csv_put_double's %.15g. nan and inf
 * are written as by kb_csv_put_double. Text longer than 63 characters is
 * cut (no such format is used). */
void kb_csv_put_number_fmt(kb_csv_writer *w, const char *fmt, double value);

/* Writes "# " and text as one comment line (line breaks flattened to
 * spaces). Call between rows only. */
void kb_csv_put_comment(kb_csv_writer *w, const char *text);

/* Ends the current row with LF and flushes it (so an interrupted run keeps
 * the rows written so far). Fails with KB_EFAIL naming path and errno's text
 * when the stream has a write error (a full disk). */
int kb_csv_end_row(kb_csv_writer *w, const char *path, kb_error *err);

#endif
