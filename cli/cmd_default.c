/* cmd_default.c - `kneebench` with no command: the default job.
 *
 * Solves the knee bend, sit down and stand up cycles of the built-in study
 * (SYNTHETIC loads), runs the quick verification, renders every cycle and
 * writes the report: out/default/{kneebend,sitdown,standup}/,
 * out/default/verify.csv, out/default/report.html (+ assets/) and
 * out/default/report.pdf.
 *
 * The solves and the verification run as forked processes, two at a time
 * (kb_job_default_solve, job/kb_job.h; this is a 2-core machine and the
 * serial HDF5 library is not thread-safe); they share the implant built
 * once before the fork. The job directory is assembled in a temporary directory and replaces an
 * earlier out/default only when every cycle is solved; rendering and the
 * report then work in place, each atomically. */
#define _POSIX_C_SOURCE 200809L
#include <stdio.h>

#include "kb_cli.h"
#include "kb_job.h"
#include "kb_loads.h"
#include "kb_log.h"
#include "kb_render.h"
#include "kb_report.h"
#include "kb_run.h"
#include "kb_study.h"
#include "kb_util.h"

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

static void print_implant(const kb_study *study, double seconds, void *ctx)
{
    (void)ctx;
    printf("  implant %s built in %.1f s (meshes and femoral distance field)\n", study->design.name,
           seconds);
}

static void print_task(const kb_job_task *t, void *ctx)
{
    (void)ctx;
    double s = t->seconds;
    if (t->is_verify) {
        if (t->status == KB_OK)
            printf("  verify --quick   %s (%.1f s) -> " JOB_DIR "/verify.csv%s\n",
                   t->verify_passed ? "all checks passed" : "SOME CHECKS FAILED", s,
                   t->kneebend_reused ? " (knee bend checks from this job's solve)" : "");
        else
            printf("  verify --quick   could not run: %s\n", t->err.message);
        return;
    }
    const kb_cycle_summary *c = &t->sum;
    double pf = c->metrics.value[KB_METRIC_PEAK_PF_N];
    if ((t->status == KB_OK || t->status == KB_ENOCONV) && c->with_patella)
        printf("  %-10s %d/%d steps converged, peak PF %.0f N (%.2f BW), %.1f s\n", c->cycle,
               c->converged, c->steps, pf, pf / c->body_weight_N, s);
    else if (t->status == KB_OK || t->status == KB_ENOCONV)
        printf("  %-10s %d/%d steps converged (no-patella model), %.1f s\n", c->cycle,
               c->converged, c->steps, s);
    else
        printf("  %-10s failed: %s\n", kb_cycle_name(t->spec.kind), t->err.message);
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
    kb_job_default_hooks hooks = {.implant_built = print_implant, .task_done = print_task};
    int rc = kb_job_default_solve(&study, od.tmp_path, MAX_PARALLEL, &hooks, sums, &n_sums,
                                  &t_build, err);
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
