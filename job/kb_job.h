/* kb_job.h - jobs: work above the stages that the command line only calls.
 *
 *   kb_job_sweep_run      a parameter study (`kneebench sweep`): the members
 *                         of a sweep (job/kb_sweep.h) solved in a fork pool,
 *                         member files, resume, summary.csv, MPI ranks, and
 *                         the study report.
 *   kb_job_default_run    the default job (`kneebench` with no command): its
 *                         solves and quick verification in a fork pool
 *                         (kb_job_default_solve), render, report.
 *
 * Both run their tasks through one fork pool (job/kb_pool.h): workers are
 * forked processes sharing the implant the parent built before the fork,
 * and they die with the parent. Jobs print nothing themselves except
 * through kb_log (progress and warnings on stderr); what they did comes
 * back in a result struct (or a callback) for the caller to print. */
#ifndef KB_JOB_H
#define KB_JOB_H

#include <stdint.h>

#include "kb_error.h"
#include "kb_render.h"
#include "kb_report.h"
#include "kb_run.h"
#include "kb_study.h"
#include "kb_sweep.h"

/* ================================================================ sweep
 *
 * The members of the study file's `sweep:` section are solved in forked
 * processes, jobs at a time, each into DIR/member-NNN/<cycle>/ (the usual
 * run directories, kb_run_cycle with write_state = 1). The implant is built
 * once per distinct design in the parent before the fork and shared by its
 * members; a member whose patella height, Q angle or quadriceps tendon
 * thickness differs gets its own landmarks (kb_sweep_implant_view).
 *
 * Each member ends with DIR/member-NNN/member.txt (written last,
 * atomically): the hash of its resolved study (kb_sweep_study_hash), its
 * status and reason, and the solver's per-cycle summary. A re-run skips
 * members whose member.txt has the same hash and a final status (ok or
 * not-converged); force re-runs them. A member's messages go to
 * DIR/member-NNN/log.txt.
 *
 * DIR/summary.csv is then written from what is on disk (member.txt and the
 * members' state.h5 through the state reader), so a resumed study, a Slurm
 * job array (member >= 0 per task) and MPI ranks all give the same table.
 *
 * MPI (built with KB_HAVE_MPI when CMake finds MPI; the job initialises MPI
 * when it runs under mpirun and finalises it before it returns): member i
 * runs on rank i % R, each rank forking jobs processes (default: the cores
 * divided among the ranks of the node); rank 0 writes summary.csv after all
 * ranks are done.
 *
 * Then (rank 0, unless no_report, when a member is ok) the study report:
 * DIR/study.html, DIR/study_assets/, DIR/study.pdf (report/kb_report_study.h).
 * A failed report is logged and makes the status KB_EFAIL only when the
 * members themselves all succeeded. */

/* Member status in member.txt and summary.csv. */
typedef enum kb_member_status {
    KB_MEMBER_PENDING = 0,   /* not run (yet) */
    KB_MEMBER_OK,
    KB_MEMBER_NOCONV,        /* a step did not converge */
    KB_MEMBER_INVALID,       /* a swept value the key does not allow, or its implant */
    KB_MEMBER_FAILED,        /* anything else (the reason says what) */
    KB_MEMBER_STATUS_COUNT
} kb_member_status;

/* "pending", "ok", "not-converged", "invalid", "failed". */
const char *kb_member_status_name(kb_member_status s);

typedef struct kb_job_sweep_options {
    const char *study_path;  /* the study file (in the report's command line) */
    const char *out_dir;     /* NULL: the study's outputs.dir, else out/<name> */
    int jobs;                /* worker processes per rank; 0: the cores (per rank) */
    int member;              /* -1: every member (of this rank); else only this one, no summary */
    int render;              /* render every member's videos */
    int force;               /* re-run members that are complete */
    int no_report;           /* no study report */
} kb_job_sweep_options;

typedef struct kb_job_sweep_result {
    char dir[KB_PATH_MAX];               /* the study directory */
    int rank, ranks;                     /* this process's MPI rank and the count (0, 1 without) */
    int n_members;
    double wall_s;                       /* wall time of solving the members */
    /* member >= 0: that member's outcome (have_member 1 once it was run or skipped) */
    int have_member;
    kb_member_status member_status;
    char member_reason[KB_ERROR_MSG_MAX];
    /* member < 0 on rank 0: the summary and the counts by status */
    int have_summary;
    char summary_path[KB_PATH_MAX + 96];
    int counts[KB_MEMBER_STATUS_COUNT];
    /* the study report (have_report 1 when it was written) */
    int have_report, any_synthetic;
    char html_path[KB_REPORT_PATH_MAX + 16], pdf_path[KB_REPORT_PATH_MAX + 16];
} kb_job_sweep_result;

/* Runs sweep sw (from kb_sweep_load of opt->study_path) as described above
 * and fills res (zeroed first; the fields are set as far as the job got).
 * Returns KB_OK when every member is ok (and the report, if asked for, was
 * written); else, in this order, KB_EFAIL "sweep: N of M members failed
 * (reasons in SUMMARY)" (failed or still pending), KB_EINPUT (a member has
 * an invalid value), KB_ENOCONV (a member did not converge), KB_EFAIL (the
 * study report failed). With opt->member >= 0 (0 .. members-1, else
 * KB_EINPUT) the status is that member's (KB_OK, KB_ENOCONV, KB_EINPUT,
 * KB_EFAIL "sweep: member I: REASON"). Failing to create the directory,
 * to fork, or to write member.txt or summary.csv is KB_EFAIL and leaves
 * no summary. Ranks other than 0 return KB_OK once their members are done
 * (or the worst status of any rank's members loop). */
int kb_job_sweep_run(kb_sweep *sw, const kb_job_sweep_options *opt, kb_job_sweep_result *res,
                     kb_error *err);

/* Whether this build runs sweeps under MPI (KB_HAVE_MPI). */
int kb_job_sweep_has_mpi(void);

/* ================================================================ default job
 *
 * The solves of the study's cycles (study->loads.cycles) and the quick
 * verification
 * (kb_verify_run with quick = 1, into DIR/verify.csv) as forked tasks,
 * jobs at a time, sharing one implant built before the fork. The
 * verification starts after the cycles and, when the knee bend was solved
 * already (status KB_OK), takes its knee-bend checks from that solve. */

/* One task of the default job, as finished. */
typedef struct kb_job_task {
    int is_verify;               /* 0: a cycle solve, 1: the verification */
    kb_cycle_spec spec;          /* the cycle (solves) */
    int status;                  /* kb status of the task (KB_ENOCONV: a step did not converge) */
    kb_error err;                /* its message when status != KB_OK */
    kb_cycle_summary sum;        /* solves: kb_run_cycle's summary */
    int verify_passed;           /* verification: every check passed */
    int kneebend_reused;         /* verification: the knee bend checks from this job's solve */
    double seconds;              /* wall time of the task */
} kb_job_task;

/* What the default job tells its caller while it runs (any may be NULL). */
typedef struct kb_job_default_hooks {
    void (*implant_built)(const kb_study *study, double seconds, void *ctx);
    void (*task_done)(const kb_job_task *task, void *ctx);
    /* kb_job_default_run only: */
    void (*solved)(const kb_cycle_summary *sums, int n, void *ctx); /* the job directory is in place */
    void (*render_begin)(void *ctx);
    void (*rendered)(const kb_cycle_summary *cycle, const kb_render_summary *r, void *ctx);
    void (*report_begin)(void *ctx);
    void *ctx;
} kb_job_default_hooks;

/* Builds the implant of study, then solves study->loads.cycles (at most
 * KB_MAX_CYCLES) into dir/<cycle>/ (kb_run_cycle, write_state = 1, force)
 * and runs the quick verification into dir/verify.csv, jobs (1 ..) tasks at
 * a time. sums (KB_MAX_CYCLES) get the summaries of the cycles that were
 * solved (KB_OK or KB_ENOCONV) in the study's order, n_sums their count;
 * t_build the seconds spent building the implant. Returns KB_OK; the first
 * failing cycle's status and message (a solve that failed otherwise than
 * by not converging: the job stops being useful); KB_ENOCONV with the first
 * not-converged cycle's message; or the implant's or the pool's failure.
 * A failed verification is reported through its task, not the status. */
int kb_job_default_solve(const kb_study *study, const char *dir, int jobs,
                         const kb_job_default_hooks *hooks, kb_cycle_summary *sums, int *n_sums,
                         double *t_build, kb_error *err);

/* What kb_job_default_run did. */
typedef struct kb_job_default_result {
    kb_cycle_summary sums[KB_MAX_CYCLES]; /* dir names the job directory's cycle */
    int n_sums;
    double t_build_s, t_solve_s, t_render_s, t_report_s; /* wall time of each stage */
    kb_report_result report;              /* paths and page count of the report */
} kb_job_default_result;

/* The whole default job into dir (`kneebench` writes out/default):
 *   1-2. kb_job_default_solve into a temporary directory that replaces an
 *        earlier dir only when every cycle was solved (KB_OK or KB_ENOCONV;
 *        any other failure leaves the earlier dir untouched);
 *   3.   with render, every cycle rendered (kb_render_run with the study's
 *        video settings; the OSMesa environment is checked before step 1);
 *   4.   the report of dir (kb_report_build, its timings those of 1-3).
 * res is zeroed first and filled as far as the job got. Returns KB_OK;
 * KB_ENOCONV "a cycle did not converge at every step (see the table and the
 * report)" when a cycle did not converge (after rendering and the report,
 * which say so); or the first failure's status and message. */
int kb_job_default_run(const kb_study *study, const char *dir, int render, int jobs,
                       const kb_job_default_hooks *hooks, kb_job_default_result *res,
                       kb_error *err);

#endif
