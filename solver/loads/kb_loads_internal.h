/* kb_loads_internal.h - what the load-cycle readers share (not a public contract).
 *
 * Every reader (CSV, AKF, xlsx) parses its file into a kb__load_raw: the
 * samples in the file's own units plus, for each sample, the line (text) or
 * row (xlsx) it came from and the names of the time and flexion columns, so
 * that kb__load_raw_finish can validate them with messages that name file,
 * line and column, then convert units, scale to the target body weight and
 * mirror left knees into a kb_load_cycle.
 */
#ifndef KB_LOADS_INTERNAL_H
#define KB_LOADS_INTERNAL_H

#include <stddef.h>
#include <stdint.h>

#include "kb_loads.h"

#define KB__DEFAULT_BODY_WEIGHT_N 981.0
#define KB__MIN_SAMPLES 11
#define KB__FLEXION_MIN_DEG (-10.0)
#define KB__FLEXION_MAX_DEG 160.0
/* A body weight stated in a load file (N): outside this range it is a typo. */
#define KB__BODY_WEIGHT_MIN_N 50.0
#define KB__BODY_WEIGHT_MAX_N 5000.0
/* Largest |value| of a time, force or moment sample in the file's units
 * (1e6 N is a hundred tonnes): beyond it the file is damaged. */
#define KB__SAMPLE_ABS_MAX 1e6

/* Units of the force and moment columns of a file. */
typedef enum kb__force_unit { KB__FORCE_N = 0, KB__FORCE_KN, KB__FORCE_PCTBW } kb__force_unit;
typedef enum kb__moment_unit { KB__MOMENT_NM = 0, KB__MOMENT_NMM, KB__MOMENT_PCTBWM } kb__moment_unit;

typedef struct kb__load_raw {
    char path[KB_PATH_MAX];
    char sheet[KB_NAME_MAX];       /* xlsx: the sheet read; then positions are "rows" */
    size_t n, cap;
    double *time;                  /* seconds, or cycle % when time_is_pct */
    double *pct;                   /* cycle % given next to time_s (NAN = absent) */
    double *flexion_deg;
    double *force;                 /* n x 3, file units */
    double *moment;                /* n x 3, file units (zeros when has_moments is 0) */
    long *line;                    /* line or row of each sample (1-based) */
    double *ref;                   /* n x 2: F_medial_measured_N, F_lateral_measured_N (NAN = none) */
    int has_ref;                   /* the file has both reference columns */
    int measured;                  /* the header says MEASURED */
    unsigned unmeasured;           /* "# not_measured:" channels (KB_CHANNEL_* bits) */
    char fill_note[512];           /* "# filled:" */
    long header_line;              /* line or row of the column names */
    int time_is_pct;
    int has_moments;
    kb__force_unit force_unit;
    kb__moment_unit moment_unit;
    char time_col[96];             /* e.g. "column 1 'time_s'" or "column A 'Time [s]'" */
    char flexion_col[96];
    double source_body_weight_N;   /* 0 = not stated in the file */
    char side[8];                  /* side stated in the file: "", "left" or "right" */
    char name[KB_NAME_MAX];        /* cycle name stated in the file, "" if none */
    char provenance[1024];
    int synthetic;
    uint64_t hash;                 /* kb_hash64 of the file bytes */
} kb__load_raw;

/* Zeroes raw and records the path. */
void kb__load_raw_init(kb__load_raw *raw, const char *path);

/* Appends one sample (force and moment may be NULL = zeros; pct NAN when
 * the file gives no cycle % besides the time). */
int kb__load_raw_push(kb__load_raw *raw, long line, double time, double pct, double flexion_deg,
                      const double force[3], const double moment[3], kb_error *err);

/* Releases the arrays. Accepts a zeroed struct. */
void kb__load_raw_free(kb__load_raw *raw);

/* "path:LINE" for text files, "path: sheet 'S' row ROW" for workbooks,
 * written into buf (returns buf). */
const char *kb__load_raw_where(const kb__load_raw *raw, long line, char *buf, size_t size);

/* Validates raw (sample count, monotonic time, flexion range), converts it
 * to N / Nm at the target body weight, mirrors a left knee and fills out
 * (which the caller later frees with kb_load_cycle_free). */
int kb__load_raw_finish(kb__load_raw *raw, const kb_load_options *opt, kb_load_cycle *out,
                        kb_error *err);

/* Parses a whole token as a finite plain decimal number (kb_csv_parse_double:
 * no hex floats, inf or nan). A decimal comma is accepted when decimal_comma
 * is set. Returns 1 on success. Leading/trailing blanks are ignored. */
int kb__parse_number(const char *token, int decimal_comma, double *value);

/* Lower-cases s into buf (ASCII only). */
void kb__lower(const char *s, char *buf, size_t size);

/* The side encoded in an OrthoLoad-style file name ("K1L_KneeBend.xlsx" ->
 * "left", "K3R_..." -> "right"), or "" when the name has no such pattern. */
const char *kb__side_from_file_name(const char *path);

/* Reads a flexion CSV (time_s or cycle_pct, flexion_deg) and interpolates
 * it onto raw's times (for AKF, which has no flexion column). */
int kb__load_flexion_file(const char *flexion_path, kb__load_raw *raw, kb_error *err);

/* The readers. Each fills raw (kb__load_raw_init already called). */
int kb__load_read_csv(const char *path, const kb_load_options *opt, kb__load_raw *raw, kb_error *err);
int kb__load_read_akf(const char *path, const kb_load_options *opt, kb__load_raw *raw, kb_error *err);
int kb__load_read_xlsx(const char *path, const kb_load_options *opt, kb__load_raw *raw, kb_error *err);

/* The KB_CHANNEL_* bits of the column names (Fx_N ... Mz_Nm) listed in names. */
unsigned kb__load_channel_mask(const char *names);

/* Allocates the arrays of a cycle with n samples (zeroed). */
int kb__load_cycle_alloc(kb_load_cycle *c, size_t n, kb_error *err);

#endif
