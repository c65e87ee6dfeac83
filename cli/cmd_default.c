/* cmd_default.c - `kneebench` with no command: the default job.
 *
 * Solves the knee bend, sit down and stand up cycles of the built-in study
 * (SYNTHETIC loads), runs the quick verification, renders every cycle and
 * writes the report: out/default/{kneebend,sitdown,standup}/,
 * out/default/verify.csv, out/default/report.html (+ assets/) and
 * out/default/report.pdf.
 *
 * The solves and the verification run as forked processes, two at a time
 * (this is a 2-core machine and the serial HDF5 library is not
 * thread-safe); they share the implant built once before the fork. The
 * job directory is assembled in a temporary directory and replaces an
 * earlier out/default only when every cycle is solved; rendering and the
 * report then work in place, each atomically. */
#define _POSIX_C_SOURCE 200809L
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/wait.h>
#include <unistd.h>

#include "kb_cli.h"
#include "kb_geometry.h"
#include "kb_loads.h"
#include "kb_log.h"
#include "kb_render.h"
#include "kb_report.h"
#include "kb_run.h"
#include "kb_study.h"
#include "kb_util.h"
#include "kb_verify.h"

#define JOB_DIR "out/default"
#define MAX_PARALLEL 2

static const char help[] =
    "Usage: kneebench [--no-render] [--quiet|--verbose]\n\n"
    "The default job on the built-in study (generic ultra-congruent implant, the\n"
    "defaults of 'kneebench config --defaults'):\n"
    "  1. solves the knee bend, sit down and stand up cycles (601 steps each) and\n"
    "     writes out/default/<cycle>/ (state.h5, state.xdmf, timeseries.csv);\n"
    "  2. runs the quick verification ('kneebench verify --quick') into\n"
    "     out/default/verify.csv;\n"
    "  3. renders each cycle (videos and key frames in out/default/<cycle>/render/);\n"
    "  4. writes out/default/report.html (with assets/) and out/default/report.pdf,\n"
    "     and prints their paths and where the time went.\n"
    "The load cycles are SYNTHETIC stand-ins shaped after published peaks, not\n"
    "measured data: the report says so on its first page and compares nothing as a\n"
    "validation. An earlier out/default is replaced only once every cycle is solved.\n\n"
    "Options:\n"
    "      --no-render   skip step 3 (the report then says 'not rendered')\n\n"
    "Run 'kneebench --help' for all commands, 'kneebench run --help' for your own studies.\n";

/* One forked task: a cycle solve or the verification. */
typedef struct task {
    int is_verify;
    kb_cycle_spec spec;
    pid_t pid;
    int fd;                     /* read end of the result pipe */
    double t_start, t_end;
    int status;                 /* kb status of the task */
    kb_cycle_summary sum;
    kb_error err;
    int verify_passed;
    const kb_cycle_summary *kneebend; /* verify: the knee bend solved already, or NULL */
} task;

/* What a child sends back through its pipe. */
typedef struct task_result {
    int status;
    kb_error err;
    kb_cycle_summary sum;
    int verify_passed;
} task_result;

static void write_all(int fd, const void *buf, size_t len)
{
    const char *p = buf;
    while (len > 0) {
        ssize_t w = write(fd, p, len);
        if (w < 0 && errno == EINTR)
            continue;
        if (w <= 0)
            return;
        p += w;
        len -= (size_t)w;
    }
}

static void run_child(const task *t, const kb_study *study, const kb_implant *imp, const char *dir,
                      int fd)
{
    task_result res;
    memset(&res, 0, sizeof res);
    if (t->is_verify) {
        kb_verify_options vo = {.quick = 1, .kneebend = t->kneebend, .implant = imp};
        kb_verify_report rep;
        res.status = kb_verify_run(study, &vo, &rep, &res.err);
        if (res.status == KB_OK) {
            char path[4200];
            snprintf(path, sizeof path, "%s/verify.csv", dir);
            res.status = kb_verify_write_csv(&rep, path, &res.err);
            res.verify_passed = rep.all_passed;
        }
    } else {
        kb_run_options opt = {.out_dir = dir, .force = 1, .quiet_progress = 1, .write_state = 1};
        res.status = kb_run_cycle(study, imp, &t->spec, &opt, &res.sum, &res.err);
    }
    write_all(fd, &res, sizeof res);
    close(fd);
}

static int start_task(task *t, const kb_study *study, const kb_implant *imp, const char *dir,
                      kb_error *err)
{
    int fds[2];
    KB_CHECK(err, pipe(fds) == 0, KB_EFAIL, "cannot create a pipe: %s", strerror(errno));
    fflush(stdout);
    fflush(stderr);
    pid_t pid = fork();
    if (pid < 0) {
        close(fds[0]);
        close(fds[1]);
        KB_FAIL(err, KB_EFAIL, "cannot fork: %s", strerror(errno));
    }
    if (pid == 0) {
        close(fds[0]);
        kb_log_set_level(KB_LOG_WARN);
        run_child(t, study, imp, dir, fds[1]);
        _exit(0);
    }
    close(fds[1]);
    t->pid = pid;
    t->fd = fds[0];
    t->t_start = kb_now();
    return KB_OK;
}

/* Waits for any running task, records its result. Returns its index. */
static int finish_one(task *tasks, int n)
{
    int wstatus = 0;
    pid_t pid;
    do
        pid = wait(&wstatus);
    while (pid < 0 && errno == EINTR);
    for (int i = 0; i < n; i++) {
        task *t = &tasks[i];
        if (t->pid != pid || pid <= 0)
            continue;
        task_result res;
        memset(&res, 0, sizeof res);
        size_t got = 0;
        while (got < sizeof res) {
            ssize_t r = read(t->fd, (char *)&res + got, sizeof res - got);
            if (r < 0 && errno == EINTR)
                continue;
            if (r <= 0)
                break;
            got += (size_t)r;
        }
        close(t->fd);
        t->pid = 0;
        t->t_end = kb_now();
        if (got != sizeof res) {
            t->status = KB_EFAIL;
            kb_error_set(&t->err, KB_EFAIL, __FILE__, __LINE__,
                         "%s: the worker process ended without a result (exit status %d)",
                         t->is_verify ? "verify" : kb_cycle_name(t->spec.kind), wstatus);
        } else {
            t->status = res.status;
            t->err = res.err;
            t->sum = res.sum;
            t->verify_passed = res.verify_passed;
        }
        return i;
    }
    return -1;
}

static void print_task(const task *t)
{
    double s = t->t_end - t->t_start;
    if (t->is_verify) {
        if (t->status == KB_OK)
            printf("  verify --quick   %s (%.1f s) -> " JOB_DIR "/verify.csv%s\n",
                   t->verify_passed ? "all checks passed" : "SOME CHECKS FAILED", s,
                   t->kneebend ? " (knee bend checks from this job's solve)" : "");
        else
            printf("  verify --quick   could not run: %s\n", t->err.message);
        return;
    }
    const kb_cycle_summary *c = &t->sum;
    if (t->status == KB_OK || t->status == KB_ENOCONV)
        printf("  %-10s %d/%d steps converged, peak PF %.0f N (%.2f BW), %.1f s\n", c->cycle,
               c->converged, c->steps, c->peak_pf_N, c->peak_pf_N / c->body_weight_N, s);
    else
        printf("  %-10s failed: %s\n", kb_cycle_name(t->spec.kind), t->err.message);
}

/* Steps 1 and 2: the solves and the verification, into the temporary job
 * directory dir. Fills sums (n_sums) in pipeline order. */
static int solve_all(const kb_study *study, const char *dir, kb_cycle_summary *sums, int *n_sums,
                     double *t_build, kb_error *err)
{
    double t0 = kb_now();
    kb_implant *imp = NULL;
    KB_CALL(kb_implant_create(study, &imp, err));
    *t_build = kb_now() - t0;
    printf("  implant %s built in %.1f s (meshes and femoral distance field)\n", study->design.name,
           *t_build);
    task tasks[KB_MAX_CYCLES + 1];
    int n = 0;
    memset(tasks, 0, sizeof tasks);
    for (int i = 0; i < study->loads.n_cycles && n < KB_MAX_CYCLES; i++)
        tasks[n++].spec = study->loads.cycles[i];
    tasks[n++].is_verify = 1;
    int next = 0, running = 0, rc = KB_OK;
    while (next < n || running > 0) {
        while (rc == KB_OK && next < n && running < MAX_PARALLEL) {
            if (tasks[next].is_verify)
                for (int i = 0; i < next; i++)
                    if (!tasks[i].is_verify && tasks[i].spec.kind == KB_CYCLE_KNEEBEND &&
                        tasks[i].t_end > 0 && tasks[i].status == KB_OK)
                        tasks[next].kneebend = &tasks[i].sum;
            rc = start_task(&tasks[next], study, imp, dir, err);
            if (rc == KB_OK) {
                next++;
                running++;
            }
        }
        if (running == 0)
            break;
        int done = finish_one(tasks, n);
        if (done < 0)
            break;
        running--;
        print_task(&tasks[done]);
    }
    kb_implant_destroy(&imp);
    KB_CALL(rc);
    *n_sums = 0;
    for (int i = 0; i < n; i++) {
        task *t = &tasks[i];
        if (!t->is_verify && (t->status == KB_OK || t->status == KB_ENOCONV))
            sums[(*n_sums)++] = t->sum;
        /* a cycle that did not converge is reported (exit code 3 at the
         * end); any other failure of a cycle stops the job */
        if (t->status != KB_OK && t->status != KB_ENOCONV && !t->is_verify) {
            *err = t->err;
            return t->status;
        }
    }
    for (int i = 0; i < n; i++)
        if (!tasks[i].is_verify && tasks[i].status == KB_ENOCONV) {
            *err = tasks[i].err;
            return KB_ENOCONV;
        }
    return KB_OK;
}

int kb_cmd_default(int argc, char **argv, kb_error *err)
{
    static const struct option longopts[] = {
        {"no-render", no_argument, NULL, 'R'},
        KB_CLI_COMMON_LONGOPTS,
        {NULL, 0, NULL, 0},
    };
    int opt, no_render = 0;
    optind = 1;
    while ((opt = getopt_long(argc, argv, KB_CLI_COMMON_SHORTOPTS, longopts, NULL)) != -1) {
        int common = kb_cli_common_option(opt);
        if (common == KB_CLI_HELP) {
            kb_cli_print_help(help);
            return KB_OK;
        }
        if (common == KB_CLI_HANDLED)
            continue;
        if (opt == 'R')
            no_render = 1;
        else
            return kb_cli_usage_error(err, "kneebench", "unknown option (commands come first)");
    }
    if (optind < argc)
        return kb_cli_usage_error(err, "kneebench", "unknown command '%s'", argv[optind]);

    double t0 = kb_now();
    kb_study study;
    kb_study_defaults(&study);
    printf("kneebench default job: built-in study, cycles kneebend, sitdown, standup\n"
           "(loads: %s)\n\n", KB_SYNTHETIC_NOTICE);
    if (!no_render)
        KB_CALL(kb_render_check_environment(err));
    KB_CALL(kb_mkdir_p("out", err));

    /* 1-2: solve and verify into a temporary job directory */
    kb_outdir od;
    KB_CALL(kb_outdir_begin(&od, JOB_DIR, 1, err));
    kb_cycle_summary sums[KB_MAX_CYCLES];
    int n_sums = 0;
    double t_build = 0.0;
    int rc = solve_all(&study, od.tmp_path, sums, &n_sums, &t_build, err);
    if (rc == KB_OK || rc == KB_ENOCONV) {
        kb_error cerr = {0};
        int c = kb_outdir_commit(&od, &cerr);
        if (c != KB_OK) {
            kb_outdir_abort(&od);
            *err = cerr;
            return c;
        }
    }
    kb_outdir_abort(&od);
    if (rc != KB_OK && rc != KB_ENOCONV)
        return rc;
    int solve_rc = rc;
    double t_solved = kb_now();
    /* the summaries name the temporary directory: point them at the job */
    for (int i = 0; i < n_sums; i++)
        snprintf(sums[i].dir, sizeof sums[i].dir, JOB_DIR "/%s", sums[i].cycle);
    printf("\n");
    kb_run_print_summary(sums, n_sums);

    /* 3: render */
    double t_render = 0.0;
    if (!no_render) {
        printf("\nrendering (OSMesa, H.264)\n");
        double tr = kb_now();
        for (int i = 0; i < n_sums; i++) {
            kb_render_desc rd = {.width = study.outputs.video_width,
                                 .height = study.outputs.video_height,
                                 .fps = study.outputs.video_fps,
                                 .pressure_scale_MPa = study.outputs.pressure_scale_MPa};
            kb_render_summary rs;
            KB_CALL(kb_render_run(sums[i].dir, &rd, &rs, err));
            printf("  %-10s %d videos, %d key frames, %.1f s (%.0f frames/s)\n", sums[i].cycle,
                   rs.n_videos, rs.n_keyframes, rs.seconds, rs.frames_per_second);
        }
        t_render = kb_now() - tr;
    }

    /* 4: report */
    double t_report0 = kb_now();
    kb_report_timing timings[4] = {
        {"implant build (meshes, distance field)", t_build},
        {"solve + verify (2 processes)", t_solved - t0 - t_build},
        {"render", t_render},
    };
    kb_report_desc desc = {.command_line = "kneebench", .timings = timings, .n_timings = 3};
    kb_report_result res;
    printf("\nwriting the report\n");
    KB_CALL(kb_report_build(JOB_DIR, &desc, NULL, &res, err));
    double t_report = kb_now() - t_report0;
    printf("\n  %s\n  %s (%d pages)\n", res.html_path, res.pdf_path, res.pdf_pages);
    printf("\ntime: implant %.1f s, solve + verify %.1f s, render %.1f s, report %.1f s; total %.1f s\n",
           t_build, t_solved - t0 - t_build, t_render, t_report, kb_now() - t0);
    printf("\nThe loads were a " KB_SYNTHETIC_NOTICE ": this is a plausibility report, "
           "not a validation.\n");
    if (solve_rc == KB_ENOCONV)
        return kb_error_set(err, KB_ENOCONV, __FILE__, __LINE__,
                            "a cycle did not converge at every step (see the table and the report)");
    return KB_OK;
}
