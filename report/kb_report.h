/* kb_report.h - the validation report of one run or of a whole job: plots,
 * a self-contained HTML folder filled from templates/, and an A4 PDF.
 *
 * What it reads (and nothing else; it never calls solver code):
 *   <run>/state.h5              through the state reader (state/kb_state.h);
 *   <run>/INCOMPLETE            the solver's note on a run that stopped early;
 *   <run>/render/manifest.csv   rendered videos and key frames, header
 *                               `kind,view,tag,step,flexion_deg,path` (path
 *                               relative to the run directory), optional;
 *   <job>/verify.csv            `check,measured,tolerance,judged,passed`,
 *                               optional (the verification table);
 *   <job>/rigid/<run>/state.h5  for a deformable run (solver.mode:
 *                               deformable): the rigid baseline of the same
 *                               study and cycle, optional (or the runs of
 *                               kb_report_desc.rigid_dir); fills the section
 *                               "Rigid vs deformable insert";
 *   the templates               report.html and report.css: the copies built
 *                               into the library from templates/, or the files
 *                               of kb_report_desc.template_dir.
 *
 * What it writes, into an output directory OUT (by default the run or job
 * directory itself):
 *   OUT/report.html   the report, opens from file:// without network;
 *   OUT/assets/       everything report.html references: report.css, the
 *                     plots (PNG), the videos and key frames (hard links to,
 *                     or copies of, the run's render/ files);
 *   OUT/report.pdf    the same content on A4 with embedded DejaVu fonts,
 *                     page numbers and key frames in place of videos.
 * The three are built in a hidden temporary directory OUT/.report.tmp-<pid>
 * and moved into place only when all of them are complete; an earlier
 * report (a report is derived data: it is always regenerated) is replaced
 * only then, report.html last, so a report.html never sits beside assets of
 * a different build. A failure leaves no new file, removes the temporary
 * directory and leaves an earlier report as it was.
 *
 * Honesty rules: a run whose state is flagged synthetic gets a banner saying
 * so on the first page of the HTML and of the PDF, and its comparisons are
 * called plausibility checks, never validation. An incomplete run (state
 * `complete` = 0 or an INCOMPLETE file) is reported with what converged and
 * a prominent note on the first page. A run without render/ says "not
 * rendered" and the report still builds.
 *
 * Lifecycle: kb_report_create / kb_report_add_run or kb_report_add_job /
 * kb_report_write / kb_report_destroy(&r). kb_report_build does all of it for
 * a directory (a run or a job). Units: mm, N, Nm, deg, MPa, s, as in the
 * state file.
 */
#ifndef KB_REPORT_H
#define KB_REPORT_H

#include <stddef.h>

#include "kb_error.h"

/* Longest path the report stores. */
#define KB_REPORT_PATH_MAX 4096

/* Most runs one report holds. */
#define KB_REPORT_MAX_RUNS 16

/* A wall time the caller measured (e.g. the default job's solve and render
 * times), listed in the solver-statistics section. label is copied. */
typedef struct kb_report_timing {
    const char *label;
    double seconds;
} kb_report_timing;

/* Options of a report. The zero value means: built-in templates, DejaVu Sans
 * from fonts-dejavu-core, HTML and PDF, creation date from SOURCE_DATE_EPOCH
 * or else the current time. Strings are copied by kb_report_create. */
typedef struct kb_report_desc {
    const char *template_dir;   /* directory with report.html and report.css; NULL = built in */
    const char *font_dir;       /* directory with DejaVuSans.ttf and DejaVuSans-Bold.ttf;
                                   NULL = /usr/share/fonts/truetype/dejavu */
    const char *command_line;   /* shown under "Reproducibility"; NULL = not shown */
    long long creation_time;    /* seconds since 1970 (UTC) printed in the report and in the
                                   PDF's CreationDate; 0 = $SOURCE_DATE_EPOCH, else now */
    int no_pdf;                 /* 1: write report.html and assets/ only */
    const kb_report_timing *timings; /* optional, n_timings entries */
    int n_timings;
    /* The rigid baselines of deformable runs: a run directory (state.h5),
     * or a job directory holding <run>/ (the run directory's name, else its
     * cycle name). NULL = <parent of each run>/rigid/<run> (else
     * .../rigid/<cycle>), i.e.
     * <job>/rigid/<cycle>/ as `kneebench run` writes it for a deformable
     * study. A missing, unreadable or mismatched baseline (another cycle,
     * another number of steps, other loads, itself deformable) is no error:
     * the section says why the comparison is absent. Only a rigid_dir that
     * is not a directory fails (kb_report_create, KB_EINPUT). */
    const char *rigid_dir;
    /* The study report's montage (every member's insert pressure at its
     * peak TF step on one colour scale) drawn into png_path: report/ does
     * not render, so the caller passes the renderer's
     * kb_render_study_montage (render/kb_render.h). NULL = no montage. A
     * failure is no error: the report says why the montage is absent. */
    int (*montage)(const char *const *run_dirs, const char *const *labels, int n, const char *png_path,
                   kb_error *err);
} kb_report_desc;

/* What kb_report_write produced: absolute or caller-relative paths as given,
 * and where the time went (s). */
typedef struct kb_report_result {
    char html_path[KB_REPORT_PATH_MAX + 16];
    char pdf_path[KB_REPORT_PATH_MAX + 16];    /* "" with no_pdf */
    char assets_dir[KB_REPORT_PATH_MAX + 16];
    int n_runs;
    int n_plots;                 /* PNG plots drawn */
    int n_media;                 /* videos and key frames copied */
    int pdf_pages;               /* 0 with no_pdf */
    int any_synthetic;           /* 1 if a run is flagged synthetic */
    int any_incomplete;          /* 1 if a run did not converge through every step */
    int n_rigid_compared;        /* deformable runs compared with their rigid baseline */
    int n_rigid_absent;          /* deformable runs (or, with rigid_dir, rigid runs) without
                                    a usable baseline: the report says why */
    double load_s, plots_s, html_s, pdf_s, total_s;
} kb_report_result;

typedef struct kb_report kb_report;

/* Creates an empty report with the options of desc (NULL = all defaults).
 * Fails with KB_EFAIL only when out of memory. */
int kb_report_create(const kb_report_desc *desc, kb_report **out, kb_error *err);

/* Adds the run in run_dir: reads its state.h5 (every row written so far),
 * its INCOMPLETE note and render/manifest.csv if present, and for a
 * deformable run its rigid baseline (kb_report_desc.rigid_dir; a missing or
 * mismatched one is reported, not an error). Runs appear in the
 * report in the order they are added. Fails with KB_EINPUT for a missing or
 * unreadable state (message from the state reader), a corrupt manifest
 * (file and line), more than KB_REPORT_MAX_RUNS runs, or a media file the
 * manifest lists that is missing. */
int kb_report_add_run(kb_report *r, const char *run_dir, kb_error *err);

/* Adds every run directory directly inside job_dir (a subdirectory holding
 * state.h5), in pipeline order (kneebend, sitdown, standup, walking,
 * stairsup, stairsdown, then others by name), and reads job_dir/verify.csv
 * if present. Fails with KB_EINPUT when job_dir holds no run. */
int kb_report_add_job(kb_report *r, const char *job_dir, kb_error *err);

/* Reads a verification table (`check,measured,tolerance,judged,passed`).
 * Without one the report says that verify was not run. KB_EINPUT with file
 * and line for a malformed file. */
int kb_report_set_verify(kb_report *r, const char *verify_csv, kb_error *err);

/* Draws the plots and writes out_dir/report.html, out_dir/assets/ and
 * out_dir/report.pdf (see the header comment for atomicity). out_dir must
 * exist. res (may be NULL) receives the paths and timings. Fails with
 * KB_EINPUT without runs, for a bad template (file, line, placeholder) or a
 * missing font; KB_EFAIL for I/O. */
int kb_report_write(kb_report *r, const char *out_dir, kb_report_result *res, kb_error *err);

/* Releases the report. Accepts NULL and sets *r to NULL. */
void kb_report_destroy(kb_report **r);

/* The whole thing for one directory: dir is a run (it holds state.h5) or a
 * job (its subdirectories do); the report goes to out_dir (NULL = dir).
 * For the default job: kb_report_build("out/default", &desc, NULL, &res, &err)
 * gives out/default/report.html, out/default/assets/, out/default/report.pdf. */
int kb_report_build(const char *dir, const kb_report_desc *desc, const char *out_dir,
                    kb_report_result *res, kb_error *err);

#endif
