/* kb_report_study.h - the study report of a parameter sweep: the
 * paper's patella study (Figs. 8-11) redrawn from this model's results, a
 * sensitivity table, links to the member runs and, per trend the seed paper
 * reports (docs/model.md section 9), a sentence saying whether this model
 * reproduces it.
 *
 * What it reads (and nothing else; it never calls solver code):
 *   DIR/summary.csv   written by `kneebench sweep` (docs/sweep.md): header
 *                     `member,status,<swept key paths>,<metrics>,reason`;
 *                     with several cycles the metric columns are prefixed
 *                     with the cycle (`kneebend.peak_pf_N`): the knee bend's
 *                     are used, else the first cycle's;
 *   DIR/member-NNN/<cycle>/state.h5   of the first member that has one, for
 *                     the synthetic flag (state/kb_state.h);
 *   the templates     study.html and report.css, built in from templates/
 *                     (kb_report_desc.template_dir overrides them when it
 *                     holds a study.html).
 * Only members with status `ok` enter the charts, the table and the trends.
 *
 * What it writes into DIR:
 *   DIR/study.html    opens from file:// without network; links to the
 *                     member runs by relative paths (member-NNN/<cycle>/);
 *   DIR/study_assets/ report.css and the bar charts (PNG);
 *   DIR/study.pdf     the same on A4 (unless desc->no_pdf).
 * Built in DIR/.study.tmp-<pid> and moved into place when complete (the
 * old study.html removed first, the new one moved last); a failure leaves
 * no new file and an earlier study report as it was.
 *
 * Honesty rules as in kb_report.h: when the members' loads are flagged
 * synthetic every page says so (HTML banner, PDF first page and footer),
 * and nothing is called a validation: the trend sentences compare this
 * model with the paper's reported trends.
 *
 * Units: as in the key names and metric names (deg, mm, N, N/mm). */
#ifndef KB_REPORT_STUDY_H
#define KB_REPORT_STUDY_H

#include "kb_error.h"
#include "kb_report.h"

/* The two keys of the paper's study. */
#define KB_STUDY_KEY_HEIGHT "soft_tissue.patella_height_offset_mm"
#define KB_STUDY_KEY_STIFFNESS "soft_tissue.patellar_tendon_stiffness_N_per_mm"

#define KB_STUDY_MAX_KEYS 16
#define KB_STUDY_N_METRICS 4 /* peak patellar flexion, spin, tilt, shift */
#define KB_STUDY_N_TRENDS 6

/* The rows of summary.csv the report uses (status ok), as numbers.
 * key_value[i * n_keys + j] is key j in row i; metric[i * 4 + q] is the
 * signed peak of metric q (flexion, spin, tilt deg; shift mm), NaN when
 * empty. member[i] is the member index, run_dir[i] the member's run
 * directory relative to the sweep directory ("" when none was found). */
typedef struct kb_study_table {
    int n_rows, n_keys;
    int n_members;                 /* all rows of summary.csv, any status */
    char key[KB_STUDY_MAX_KEYS][160];
    char cycle[64];                /* cycle of the metric columns ("" = unprefixed) */
    int *member;
    double *key_value;
    double *metric;
    char (*run_dir)[96];
} kb_study_table;

/* Reads summary.csv (path) into t (zeroed first). run directories are
 * looked up next to it. Fails with KB_EINPUT naming the file and line for
 * a missing file, a header without member/status/reason or without the
 * four patella metric columns, or a row with the wrong number of fields. */
int kb_study_table_read(const char *path, kb_study_table *t, kb_error *err);

/* Releases the arrays of t (not t itself); safe on a zeroed table. */
void kb_study_table_free(kb_study_table *t);

/* Whether this model shows a trend the paper reports. */
typedef enum kb_trend_verdict {
    KB_TREND_NOT_ASSESSABLE = -1, /* the keys it needs were not swept (or too few values) */
    KB_TREND_NOT_REPRODUCED = 0,
    KB_TREND_REPRODUCED = 1
} kb_trend_verdict;

typedef struct kb_study_trend {
    const char *paper;          /* the paper's statement (static text) */
    kb_trend_verdict verdict;
    char sentence[640];         /* one plain sentence, with the numbers */
} kb_study_trend;

/* The paper's trends, in order: |flexion| falls with a softer tendon; with a
 * more proximal patella (alta); |spin| rises with a softer tendon; with a
 * more proximal patella; |tilt| shows no clear trend (with either key);
 * |tilt| and |shift| are smallest for a central patella. A trend of metric
 * m with key k is judged on the main effect (the mean of |m| at each value
 * of k over the other keys): "rises" / "falls" when the Pearson correlation
 * of those means with the key values is >= 0.7 / <= -0.7 and their range
 * is at least 0.05 (deg or mm), else "no clear trend". Central patella:
 * the mean of |m| is smallest at the swept height closest to 0, which must
 * lie strictly between the lowest and highest height. Never fails. */
void kb_study_trends(const kb_study_table *t, kb_study_trend trends[KB_STUDY_N_TRENDS]);

/* Builds the study report of the sweep directory sweep_dir (see the header
 * comment). desc: the options of kb_report_desc (template_dir, font_dir,
 * command_line, creation_time, no_pdf; NULL = defaults). res (may be NULL)
 * receives html_path, pdf_path, assets_dir, n_runs (members reported),
 * n_plots, pdf_pages and any_synthetic. Fails with KB_EINPUT for a missing
 * or malformed summary.csv, no member with status ok, a bad template or a
 * missing font; KB_EFAIL for I/O. */
int kb_report_study_build(const char *sweep_dir, const kb_report_desc *desc,
                          kb_report_result *res, kb_error *err);

#endif
