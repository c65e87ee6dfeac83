/* kb_report_internal.h - the parts of report/ shared between its files and
 * its tests: a byte buffer, nice axis ticks, the template engine, the plot
 * engine, and the report's data model (runs, metrics, summary rows). None of
 * it is public API; names carry the kb__ prefix. */
#ifndef KB_REPORT_INTERNAL_H
#define KB_REPORT_INTERNAL_H

#include <stdint.h>
#include <stdio.h>

#include <cairo.h>

#include "kb_report.h"
#include "kb_metrics.h"
#include "kb_state.h"

/* ------------------------------------------------------------ buffer */

/* A growable NUL-terminated byte buffer (zero value = empty). An allocation
 * failure makes the buffer sticky-failed: later appends do nothing and
 * failed stays 1, so a writer checks once at the end. */
typedef struct kb__buf {
    char *data;
    size_t len, cap;
    int failed;
} kb__buf;

void kb__buf_append(kb__buf *b, const char *s, size_t n);
void kb__buf_puts(kb__buf *b, const char *s);
void kb__buf_printf(kb__buf *b, const char *fmt, ...) __attribute__((format(printf, 2, 3)));
void kb__buf_free(kb__buf *b);

/* Appends s with the five HTML special characters escaped
 * (& < > " ' -> &amp; &lt; &gt; &quot; &#39;). */
void kb__html_escape(kb__buf *b, const char *s);

/* ------------------------------------------------------------ ticks */

#define KB__TICKS_MAX 24

/* Axis ticks: n values v[0..n) from lo to hi (the axis limits, which the
 * ticks include at both ends for a linear axis), spaced by step; decimals is
 * how many digits after the point print every tick exactly. For a log axis
 * (log = 1) the values are powers of ten and step is the decade factor. */
typedef struct kb__ticks {
    double lo, hi, step;
    int n, decimals, log;
    double v[KB__TICKS_MAX];
} kb__ticks;

/* Linear ticks at 1, 2, 5 x 10^k covering [data_lo, data_hi] with about
 * target (2..10) intervals. Equal limits widen to a unit-sized interval
 * around the value; non-finite limits give 0..1. Never fails. */
void kb__nice_ticks(double data_lo, double data_hi, int target, kb__ticks *t);

/* Logarithmic ticks at whole decades covering [data_lo, data_hi] (both > 0;
 * non-positive or non-finite limits give 1e-3..1). At most KB__TICKS_MAX
 * decades: wider ranges keep every second or third decade. */
void kb__log_ticks(double data_lo, double data_hi, kb__ticks *t);

/* Prints tick value v with the ticks' decimals ("20", "0.5", "-2.5", "1e-06"
 * for log axes); a value within 1e-9 step of zero prints "0". */
void kb__format_tick(const kb__ticks *t, double v, char *buf, size_t size);

/* ------------------------------------------------------------ templates */

/* A template context: a dictionary of named values and named sections, each
 * section a list of child contexts. Lookup of a name walks from the current
 * context up through its parents (mustache semantics), so a section item
 * sees the names of the enclosing contexts.
 *
 * Template syntax (templates/report.html):
 *   {{name}}            the value, HTML-escaped;
 *   {{#name}}...{{/name}} repeated once per item of section name (0 times
 *                       for an empty section);
 *   {{^name}}...{{/name}} rendered once if section name is empty;
 *   {{! comment }}      dropped.
 * Every referenced name must be defined (value or section, possibly empty):
 * an unknown name, an unclosed or mismatched section is an error naming the
 * template and its line. Setters copy their strings; an allocation failure
 * is remembered by the root context and reported by kb__tpl_render. */
typedef struct kb__tpl kb__tpl;

/* A new empty root context (KB_EFAIL when out of memory). */
int kb__tpl_create(kb__tpl **out, kb_error *err);
/* Releases a root context and everything below it; NULL-safe, sets NULL. */
void kb__tpl_destroy(kb__tpl **c);
/* Sets (or replaces) value name (NULL value = ""); _setf formats it. */
void kb__tpl_set(kb__tpl *c, const char *name, const char *value);
void kb__tpl_setf(kb__tpl *c, const char *name, const char *fmt, ...)
    __attribute__((format(printf, 3, 4)));
/* Declares section name (empty until items are added); idempotent. */
void kb__tpl_section(kb__tpl *c, const char *name);
/* Appends a new empty item to section name (declaring it) and returns it
 * (owned by c), or NULL when out of memory (then recorded). */
kb__tpl *kb__tpl_add(kb__tpl *c, const char *name);
/* A boolean section: one empty item when on, none otherwise. */
void kb__tpl_flag(kb__tpl *c, const char *name, int on);

/* Renders template text (len bytes, NUL-terminated; tpl_name for messages) with context c,
 * appending to out. KB_EINPUT for template errors, KB_EFAIL when out of
 * memory. */
int kb__tpl_render(const char *text, size_t len, const char *tpl_name, const kb__tpl *c,
                   kb__buf *out, kb_error *err);

/* The template files built into the library from templates/ (NUL-terminated). */
extern const char kb__builtin_report_html[];
extern const char kb__builtin_report_css[];

/* ------------------------------------------------------------ plots */

#define KB__PLOT_MAX_SERIES 8
#define KB__PLOT_MAX_BANDS 2
#define KB__PLOT_MAX_PANELS 6

/* One line of a panel: n points (x[i], y[i]); a NaN point breaks the line.
 * style: 0 solid, 1 dashed, 2 markers only (dots), 3 a filled box in the
 * legend only (the key of a bar colour; give n = 0). */
typedef struct kb__series {
    const double *x, *y;
    int n;
    int colour;          /* index into the palette (0..7) */
    int style;
    const char *label;   /* legend text; NULL = not in the legend */
} kb__series;

/* A shaded horizontal band y0..y1 with a legend label (e.g. an in-vivo range). */
typedef struct kb__band {
    double y0, y1;
    const char *label;
} kb__band;

/* Grouped bars (the study report's Figs. 8-11): n_groups categories along
 * x, labelled group_labels[g] under the axis (group_title, may be NULL, is
 * the x label), n_bars side by side in each, bar b in palette colour b;
 * values[g * n_bars + b], NaN = no bar. The y range includes 0. The legend
 * comes from the panel's series (style 3, n = 0). */
typedef struct kb__bars {
    int n_groups, n_bars;
    const char *const *group_labels;
    const double *values;
} kb__bars;

/* One axes box. x_lo/x_hi with fix_x = 1 fix the x range (before ticks);
 * log_y = 1 uses a logarithmic y axis (non-positive values are dropped).
 * note: a line of text under the title (e.g. metrics), may be NULL. */
typedef struct kb__panel {
    const char *title, *note, *xlabel, *ylabel;
    kb__series series[KB__PLOT_MAX_SERIES];
    int n_series;
    kb__band bands[KB__PLOT_MAX_BANDS];
    int n_bands;
    int fix_x, log_y, zero_y;   /* zero_y: the y range includes 0 */
    double x_lo, x_hi;
    const kb__bars *bars;       /* non-NULL: a grouped bar chart (series give the legend) */
} kb__panel;

/* A figure: panels in a grid of cols columns in a width x height pixel box
 * (16..16384 each way). banner (may be NULL) is printed in red in the top
 * right corner (the SYNTHETIC mark). */
typedef struct kb__figure {
    const kb__panel *panels;
    int n_panels, cols;
    int width, height;
    const char *banner;
} kb__figure;

/* Drawing resources shared by all figures (one font face). */
typedef struct kb__plotter {
    cairo_font_face_t *face;
} kb__plotter;

/* Loads the TrueType font at font_path (NULL = DejaVu Sans); KB_EINPUT if it
 * is missing or not a TrueType file. */
int kb__plotter_open(kb__plotter *p, const char *font_path, kb_error *err);
/* Releases the font; safe on a zeroed or closed plotter. */
void kb__plotter_close(kb__plotter *p);

/* Draws the figure onto cr as vectors (paths, glyph outlines), in the
 * figure's pixel box at cr's origin: (0, 0) top left, (width, height) bottom
 * right. cr's state is restored. KB_EINPUT for no panels, more than
 * KB__PLOT_MAX_PANELS, a size out of range or panels too small for their
 * axes; KB_EFAIL when cairo fails. */
int kb__plot_draw(kb__plotter *p, const kb__figure *f, cairo_t *cr, kb_error *err);

/* Records the figure as a cairo recording surface of extents width x height
 * (the caller destroys it with cairo_surface_destroy). Replayed into a PDF
 * context it stays vector paths. */
int kb__plot_record(kb__plotter *p, const kb__figure *f, cairo_surface_t **out, kb_error *err);

/* Draws the figure into the file at path, the format from its extension:
 * .svg (vectors, CSS px), .pdf (vectors, one page) or .png (raster at one
 * pixel per unit). KB_EINPUT for another extension or the errors of
 * kb__plot_draw, KB_EFAIL when writing fails. Equal figures give equal bytes. */
int kb__plot_write(kb__plotter *p, const kb__figure *f, const char *path, kb_error *err);

/* An sRGB colour, 0..255 per channel. */
typedef struct kb__rgb {
    uint8_t r, g, b;
} kb__rgb;

/* The palette (colour-blind safe, Okabe-Ito order). */
kb__rgb kb__palette(int i);

/* A cairo font face for exactly the TrueType file at path (no fontconfig
 * substitution); KB_EINPUT when it is missing or not TrueType. The caller
 * destroys it with cairo_font_face_destroy. */
int kb__font_face_open(const char *path, cairo_font_face_t **out, kb_error *err);

/* ------------------------------------------------------------ data model */

/* One rendered file listed in render/manifest.csv. */
typedef struct kb__media {
    int is_video;
    char view[32], tag[32];
    int step;
    double flexion_deg;
    char src[KB_REPORT_PATH_MAX + 64];   /* path to the file in the run directory */
    char rel[256];                        /* path in the report: assets/<run>/<file> */
    char mime[16];                        /* video/mp4, video/webm, image/png */
} kb__media;

/* What a run's rows say, computed once when the run is added: the cycle
 * metrics (kb_metrics.h, the one definition shared with the run summary and
 * the sweep) and the report's own run statistics. Flexion values are deg,
 * forces N. NaN = not available. */
typedef struct kb__metrics {
    int n;                                  /* converged rows used */
    kb_metrics k;                           /* the cycle metrics */
    double min_flexion;
    double mean_iterations;
    int max_iterations;
    double max_residual;
    int reason_count[5];                    /* index reason + 3 (-3..1) */
    double max_area[3], max_pmax[3];
    double max_tendon_N, max_quadriceps_N, max_mcl_N, max_lcl_N;
} kb__metrics;

/* Value and flexion of cycle metric KB_METRIC_<id> of a kb__metrics *m. */
#define KB__MV(m, id) ((m)->k.value[KB_METRIC_##id])
#define KB__MF(m, id) ((m)->k.flexion_deg[KB_METRIC_##id])

typedef struct kb__run {
    char dir[KB_REPORT_PATH_MAX];
    char id[64];                 /* file-name-safe label, unique in the report */
    char *program_version, *git_revision, *study_name, *study_text, *cycle, *load_source;
    uint64_t load_hash, study_hash;
    int synthetic, with_patella, n_steps, rows, complete, has_incomplete_file;
    int measured;                /* loads MEASURED in vivo */
    char *load_provenance;       /* the load file's provenance ("" if none) */
    char unmeasured[128];        /* channels not measured, "Fx_N Fy_N Mx_Nm Mz_Nm" */
    char fill_note[512];         /* how the load file filled them */
    double body_weight_N, wall_time_s;
    char incomplete_note[512];
    kb_step_state *steps;        /* rows entries, field pointers NULL */
    int manifest_present;
    kb__media *media;
    int n_media;
    kb__metrics m;
    /* deformable runs (solver.mode: deformable): the insert volume's element
     * count (0 = rigid run) and, over the converged rows, the largest
     * per-face von Mises stress (MPa) and equivalent plastic strain (1) with
     * the flexion (deg) where each occurs; NaN for a rigid run */
    size_t insert_elements;
    double peak_von_mises_MPa, peak_von_mises_flexion;
    double max_eqps, max_eqps_flexion;
} kb__run;

/* Reads a run (state, INCOMPLETE, manifest) into a new kb__run, computing
 * its metrics. KB_EINPUT for a bad state or manifest (file and line). */
int kb__run_load(const char *dir, kb__run **out, kb_error *err);
/* Releases a run; accepts NULL and sets *run to NULL. */
void kb__run_free(kb__run **run);

/* Computes the metrics of rows 0..n-1 of a run (used by kb__run_load and
 * tests); with_patella 0 leaves the PF and patellar metrics NaN. */
void kb__metrics_compute(const kb_step_state *rows, int n, int with_patella, kb__metrics *m);

/* One row of the verification table. */
typedef struct kb__verify_row {
    char check[160], measured[64], tolerance[64];
    int judged, passed;
} kb__verify_row;

/* Reads verify.csv into a new array (caller kb_free's it). KB_EINPUT with
 * file and line for a bad header or row. */
int kb__verify_read(const char *path, kb__verify_row **rows, int *n, kb_error *err);

/* One study parameter as printed: dotted key path, value, unit. */
typedef struct kb__param {
    char key[160], value[256], unit[16];
} kb__param;

/* Flattens a study's YAML text into parameters (units from the key names).
 * KB_EINPUT for YAML that does not parse. */
int kb__params_parse(const char *yaml, kb__param **params, int *n, kb_error *err);

/* Summary rows: a key result against a literature target. */
enum { KB__MARK_NA = -1, KB__MARK_WARN = 0, KB__MARK_PASS = 1 };

typedef struct kb__target {
    char quantity[96], cycle[48], value[96], target[96], criterion[96], source[128], note[96];
    int mark;
} kb__target;

/* Appends the summary rows of one run to rows (capacity cap); returns how
 * many were added. */
int kb__targets_for_run(const kb__run *run, kb__target *rows, int cap);

/* "PASS", "WARN" or "n/a". */
const char *kb__mark_name(int mark);

/* ------------------------------------------------------------ rigid vs deformable */

/* The paper's rigid-vs-deformable agreement (docs/model.md section 7): a rigid PE
 * changed the moment curves by < 4 % and the peak PF force by 42 N. */
#define KB__RIGID_MOMENT_PCT 4.0
#define KB__RIGID_PF_N 42.0

enum { KB__CMP_NONE = 0, KB__CMP_OK = 1, KB__CMP_ABSENT = 2 };

/* A deformable run against its rigid baseline, step by step over the rows
 * where both converged. Moment differences are % of the rigid curve's range
 * (max - min over those rows): rms_pct = 100 sqrt(mean (M_def - M_rig)^2) /
 * range, max_pct = 100 max |M_def - M_rig| / range. Peaks (PF force N,
 * contact area mm², peak pressure MPa per compartment medial, lateral, PF)
 * are over the same rows; *_pct = 100 (def - rig) / rig. NaN = undefined
 * (zero range, zero rigid value, no patella). */
typedef struct kb__compare {
    int status;                      /* KB__CMP_OK, or KB__CMP_ABSENT with why */
    char why[KB_REPORT_PATH_MAX + 512];
    char rigid_dir[KB_REPORT_PATH_MAX + 300];   /* the baseline looked for / used */
    kb__run *rigid;                  /* the baseline (owned), NULL when absent */
    int n_compared, n_planned;       /* rows compared of n_steps + 1 */
    double range_Nm[3], range_deformable_Nm[3];   /* max - min of each moment curve */
    double rms_pct[3], max_pct[3];
    double pf_rigid_N, pf_deformable_N, pf_diff_N;     /* diff = deformable - rigid */
    double area_rigid[3], area_deformable[3], area_pct[3];
    double pmax_rigid[3], pmax_deformable[3], pmax_pct[3];
    int moment_mark[3], pf_mark;     /* KB__MARK_*: against the paper's figures */
} kb__compare;

/* Fills c's numbers and marks from the rows of the two runs (same n rows,
 * step i in row i); the marks are WARN when fewer than n_planned rows were
 * compared (an incomplete run) and n/a when undefined. with_patella = 0
 * leaves the PF force n/a. Leaves status, why, rigid_dir and rigid alone. */
void kb__compare_compute(const kb_step_state *rigid, const kb_step_state *deformable, int n,
                         int n_planned, int with_patella, kb__compare *c);

/* Finds, reads and checks the rigid baseline of run (rigid_dir as in
 * kb_report_desc, "" = default) into a new *out: KB__CMP_OK with the
 * numbers, KB__CMP_ABSENT with the reason (missing, unreadable, another
 * cycle, another number of steps, other loads, itself deformable, or the
 * run is rigid while rigid_dir was given), or *out = NULL for a rigid run
 * without rigid_dir (nothing to compare). Fails only when out of memory. */
int kb__compare_load(const kb__run *run, const char *rigid_dir, kb__compare **out, kb_error *err);
/* Releases a comparison and its baseline; NULL-safe, sets *c to NULL. */
void kb__compare_free(kb__compare **c);

/* One printed row of a comparison table (HTML and PDF print the same). */
typedef struct kb__compare_row {
    char quantity[96], rigid[96], deformable[96], difference[128], criterion[128];
    int mark;
} kb__compare_row;

/* The table rows of one comparison (status OK); returns the count (<= cap). */
int kb__compare_rows(const kb__compare *c, const kb__run *deformable, kb__compare_row *rows,
                     int cap);
/* "61 of 61 steps compared (both converged)" and the like. */
void kb__compare_extent(const kb__compare *c, char *buf, size_t size);
/* The section's introduction (names the paper's figures and docs/model.md) and
 * the notice printed when the compared loads are synthetic. */
const char *kb__compare_intro(void);
extern const char kb__compare_synthetic_note[];

/* ------------------------------------------------------------ validation (measured loads) */

/* 1 when moment axis k (0 x, 1 y, 2 z) of the run's load file was not
 * measured (its column is a fill): it is shown as "not measured", never
 * compared. */
int kb__moment_unmeasured(const kb__run *run, int k);

/* What moment axis k of the run is compared with, for the tables and plot
 * notes: kb__moment_reference for synthetic and plain files; for MEASURED
 * files "not measured ..." (a fill) or, for a frontal moment the load file
 * derives from the measured split, that. */
const char *kb__moment_reference_axis(const kb__run *run, int k);

/* Predicted against measured axial compartment forces over converged rows
 * with a measurement (F_tf_*_measured_N finite). Predicted = the axial
 * component of the contact force on the insert, -F_tf_medial[2] and
 * -F_tf_lateral[2] (N, compression positive). [0] medial, [1] lateral.
 * RMSE (N) and Pearson r (population formulas) over the rows; peak error =
 * largest predicted minus largest measured force (N, signed); medial share
 * (%) of predicted and of measured at the row of the largest measured total
 * (medial + lateral). The frontal-plane moment: predicted M_y against
 * My_measured_Nm (RMSE Nm, r), NaN when the run has none. NaN = undefined. */
#define KB__VAL_RELAXED_LISTED 3
typedef struct kb__val_stats {
    int n;                                   /* rows compared */
    double rmse_N[2], r[2], peak_pred_N[2], peak_meas_N[2], peak_err_N[2];
    double share_pred_pct, share_meas_pct;   /* medial share at the measured peak */
    double peak_total_N, peak_flexion_deg;   /* measured peak total and its flexion */
    double my_rmse_Nm, my_r;
    double rmse_equal_N;                     /* RMSE of the naive equal split (total / 2) against
                                                the measured medial force: what a model must beat */
    int relaxed;                             /* compared rows solved by pseudo-time relaxation
                                                (kb_step_state.relaxed): where the path jumped */
    int relaxed_step[KB__VAL_RELAXED_LISTED]; /* one run: the step numbers of its first ones */
} kb__val_stats;

/* Statistics of the rows of n_runs runs pooled (one run: that run alone). */
void kb__validation_stats(const kb__run *const *runs, int n_runs, kb__val_stats *s);

/* The measured runs of the report grouped by cycle (the repetitions of one
 * trial), in order of first appearance: group g holds runs[members[g][k]]. */
#define KB__VAL_MAX_GROUPS 6
typedef struct kb__val_groups {
    int n;
    char cycle[KB__VAL_MAX_GROUPS][48];
    int n_members[KB__VAL_MAX_GROUPS];
    int members[KB__VAL_MAX_GROUPS][KB_REPORT_MAX_RUNS];
} kb__val_groups;
void kb__validation_groups(const kb_report *r, kb__val_groups *g);

/* One printed row of the validation table (a repetition or a pooled group). */
typedef struct kb__val_row {
    char what[96], n[16], rmse[2][48], peak[2][64], r[2][16], share[48], total[64], my[48];
    char equal[48];
    char relaxed[64];                        /* "0", "1 (step 217)", "2 (steps 236, 248)" */
} kb__val_row;
/* Formats s (bw_N: the subject's body weight for the BW figures). */
void kb__validation_row(const char *what, const kb__val_stats *s, double bw_N, kb__val_row *row);

/* Writes dir/validation.csv (one row per measured run and one pooled row
 * per group; numbers in N, Nm, %, 1). Nothing when no run is measured. */
int kb__validation_csv(const kb_report *r, const char *dir, kb_error *err);

/* The section's introduction and its wording of the unmeasured channels. */
const char *kb__validation_intro(void);

/* The report handle. */
struct kb_report {
    char template_dir[KB_REPORT_PATH_MAX];
    char font_dir[KB_REPORT_PATH_MAX];
    char *command_line;
    long long creation_time;
    int no_pdf;
    kb_report_timing *timings;
    int n_timings;
    kb__run *runs[KB_REPORT_MAX_RUNS];
    int n_runs;
    int verify_present;
    char verify_path[KB_REPORT_PATH_MAX];
    kb__verify_row *verify;
    int n_verify;
    double load_s;                 /* time spent reading runs (s) */
    char rigid_dir[KB_REPORT_PATH_MAX];   /* kb_report_desc.rigid_dir, "" = default */
    kb__compare *compare[KB_REPORT_MAX_RUNS];   /* per run; NULL = nothing to compare */
};

/* One figure as written for a run: assets-relative path, caption, size (px)
 * and the recording the PDF draws (owned here: kb__plot_file_clear). */
typedef struct kb__plot_file {
    char rel[256];
    char caption[256];
    int width, height;
    cairo_surface_t *vector;   /* the recorded figure (the PDF draws it); NULL = only the file */
} kb__plot_file;

/* Destroys pf->vector (safe when NULL) and sets it to NULL. */
void kb__plot_file_clear(kb__plot_file *pf);

#define KB__MAX_PLOTS 8

/* What the writers share: every string both the HTML and the PDF print. */
typedef struct kb__doc {
    const kb_report *r;
    char created[32];              /* "2024-01-01 00:00 UTC" */
    int any_synthetic, any_incomplete, all_synthetic;
    kb__target *targets;
    int n_targets;
    kb__plot_file plots[KB_REPORT_MAX_RUNS][KB__MAX_PLOTS];
    int n_plots[KB_REPORT_MAX_RUNS];
    kb__param *params[KB_REPORT_MAX_RUNS];   /* per run (runs sharing a study share rows) */
    int n_params[KB_REPORT_MAX_RUNS];
    int study_of[KB_REPORT_MAX_RUNS];        /* index of the first run with the same study */
    char font_regular[KB_REPORT_PATH_MAX + 32], font_bold[KB_REPORT_PATH_MAX + 32];
    int has_rigid;                 /* the "Rigid vs deformable insert" section is shown */
    int rigid_synthetic;           /* a compared run or its baseline has synthetic loads */
    kb__plot_file compare_plot[KB_REPORT_MAX_RUNS];   /* overlay of the moment curves */
    int has_compare_plot[KB_REPORT_MAX_RUNS];
    /* validation against measured loads (kb_report_validation.c) */
    int has_validation, any_measured;
    kb__val_groups val_groups;
    kb__plot_file val_plot[KB__VAL_MAX_GROUPS];       /* pooled predicted vs measured */
    kb__plot_file val_run_plot[KB_REPORT_MAX_RUNS];   /* per repetition */
    int has_val_run_plot[KB_REPORT_MAX_RUNS];
} kb__doc;

/* The validation figures (per measured run and per group) into assets/;
 * called by kb__figures_write. */
int kb__validation_figures(kb__doc *d, kb__plotter *pl, const char *assets_dir, kb_error *err);
/* The validation section of the HTML (values and sections of the template). */
void kb__validation_html(const kb__doc *d, kb__tpl *root, int *figure_no);
/* The validation section of the PDF and the MEASURED banner of its first page. */
typedef struct kb__pdfw kb__pdfw;
void kb__validation_pdf(kb__pdfw *p, const kb__doc *d, const char *dir, int *figure_no);
void kb__validation_pdf_banner(kb__pdfw *p, const kb__doc *d);
/* "MEASURED LOADS: ..." for the first page (runs and provenance), "" if none measured. */
void kb__measured_banner(const kb__doc *d, char *buf, size_t size);

/* Draws every plot of every run into dir/assets/<run id>/. */
int kb__figures_write(kb__doc *d, const char *assets_dir, kb_error *err);

/* Fills the template and writes dir/report.html and dir/assets/report.css. */
int kb__html_write(const kb__doc *d, const char *dir, kb_error *err);

/* Writes dir/report.pdf (reads the plots and key frames from dir/assets/);
 * *pages receives the page count. */
int kb__pdf_write(const kb__doc *d, const char *dir, int *pages, kb_error *err);

/* A PDF laid out by a caller (the study report) with the run report's page,
 * fonts, footer and styles: kb__pdf_render runs body twice (a layout pass
 * that paints nothing, then the drawing pass), so body must draw the same
 * content both times and use only the kb__pdfw_* calls. The footer carries
 * title and created, and the SYNTHETIC line when synthetic. Strings are
 * the caller's; widths are pt (scaled down to the text width if wider). */
typedef struct kb__pdfw kb__pdfw;
typedef struct kb__pdf_doc {
    const char *path, *font_regular, *font_bold, *title, *created;
    long long creation_time;
    int synthetic;
    void (*body)(kb__pdfw *p, void *ctx);
    void *ctx;
} kb__pdf_doc;
int kb__pdf_render(const kb__pdf_doc *doc, int *pages, kb_error *err);
void kb__pdfw_title(kb__pdfw *p, const char *title, const char *subtitle);
void kb__pdfw_heading(kb__pdfw *p, int level, const char *s);
void kb__pdfw_para(kb__pdfw *p, const char *s, double size, int muted);
void kb__pdfw_banner(kb__pdfw *p, const char *s, int amber);   /* red, or amber */
void kb__pdfw_table(kb__pdfw *p, int ncols, const double *width, const char *const *header,
                    const int *right, double size, const char *const *cells, int nrows);
/* An image file scaled to the text width, with a caption (aspect h/w used when
 * the file is not a PNG). */
void kb__pdfw_figure(kb__pdfw *p, const char *path, double aspect_fallback, const char *caption);
/* A recorded plot (pf->vector, drawn as vectors; without one, the file at
 * pf->rel as an image) scaled to the text width, with a caption. */
void kb__pdfw_plot(kb__pdfw *p, const kb__plot_file *pf, const char *caption);
void kb__pdfw_page_break(kb__pdfw *p);

/* The study template built in from templates/study.html. */
extern const char kb__builtin_study_html[];

/* Shared wording. The banner follows a "SYNTHETIC LOADS:" lead-in. */
extern const char kb__synthetic_banner[];
const char *kb__report_title(const kb__doc *d);
const char *kb__metrics_title(const kb__doc *d);
/* Section titles, in order (HTML and PDF). KB__SEC_RIGID is shown only when
 * d->has_rigid; kb__section_number numbers the sections that are shown. */
enum { KB__SEC_SUMMARY, KB__SEC_MODEL, KB__SEC_LOADS, KB__SEC_RESULTS, KB__SEC_METRICS,
       KB__SEC_RIGID, KB__SEC_VALIDATION, KB__SEC_VERIFY, KB__SEC_SOLVER, KB__SEC_REPRO,
       KB__SEC_COUNT };
const char *kb__section_title(const kb__doc *d, int section);
int kb__section_number(const kb__doc *d, int section);
/* "187 of 601 steps converged (steps 0..186); stopped: <note>" or "" when complete. */
void kb__run_status(const kb__run *run, char *buf, size_t size);
/* Formats a double with decimals, "n/a" for NaN. */
void kb__fmt(char *buf, size_t size, double v, int decimals, const char *unit);
/* Titles of a render view ("insert contact pressure") and a key-frame tag
 * ("peak PF force"); unknown words are returned as they are. */
const char *kb__view_title(const char *view);
const char *kb__tag_title(const char *tag);


/* A name and a value as printed (key results of a run, timings). */
typedef struct kb__kv {
    char name[96], value[256];
} kb__kv;

/* Key results of one run, in print order; returns the count (<= cap). */
int kb__run_key_values(const kb__run *run, kb__kv *kv, int cap);
/* "600 converged, 1 max-iterations". */
void kb__run_reasons(const kb__run *run, char *buf, size_t size);
/* "SYNTHETIC stand-in" or "measured". */
const char *kb__load_kind(const kb__run *run);
/* What the simulated moments are compared with, said plainly for the cell
 * next to the RMSE / r numbers: the synthetic files' moments are invented. */
const char *kb__moment_reference(const kb__run *run);
/* "model with patella" / "no-patella model". */
const char *kb__model_kind(const kb__run *run);
/* The command that solves this run again. */
void kb__run_rerun(const kb__run *run, char *buf, size_t size);
/* "0.0 .. 98.0 deg". */
void kb__flexion_range(const kb__run *run, char *buf, size_t size);
/* Paragraphs both writers print. */
const char *kb__summary_intro(const kb__doc *d);
const char *kb__metrics_intro(const kb__doc *d);
extern const char kb__not_rendered[];
extern const char kb__verify_missing[];
/* Comma-separated distinct study names (studies = 1) or the cycles of the runs. */
void kb__run_list(const kb_report *r, int studies, char *buf, size_t size);
/* "12 PASS, 3 WARN, 2 n/a". */
void kb__mark_counts(const kb__doc *d, char *buf, size_t size);
/* "3 of 4 judged checks passed; 1 reported only". */
void kb__verify_summary(const kb_report *r, char *buf, size_t size);

#endif
