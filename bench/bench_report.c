/* bench_report.c - time of report generation. Without arguments it writes a
 * job like the default one (knee bend, sit down, stand up; 600 steps each;
 * rendered: 3 videos and 9 key frames per cycle) into a temporary directory
 * and reports it; with a job or run directory it reports that one (into a
 * temporary directory, the input is not touched). Prints the breakdown
 * (reading the states, plots, HTML, PDF) of the best of N repeats.
 *
 *   bench/bench_report [DIR] [--repeats N]  */
#define _POSIX_C_SOURCE 200809L
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "kb_log.h"
#include "kb_report.h"
#include "kb_util.h"
#include "report_fixture.h"

static long file_size(const char *path)
{
    struct stat st;
    return stat(path, &st) == 0 ? (long)st.st_size : -1;
}

int main(int argc, char **argv)
{
    const char *dir = NULL;
    int repeats = 3;
    for (int i = 1; i < argc; i++) {
        if (!strcmp(argv[i], "--repeats") && i + 1 < argc)
            repeats = atoi(argv[++i]);
        else
            dir = argv[i];
    }
    if (repeats < 1)
        repeats = 1;
    kb_log_set_level(KB_LOG_ERROR);
    kb_error err = {0};
    char tmp[256], job[300], out[300];
    snprintf(tmp, sizeof tmp, "/tmp/kb-bench-report-%ld", (long)getpid());
    snprintf(job, sizeof job, "%s/job", tmp);
    snprintf(out, sizeof out, "%s/out", tmp);
    int rc = kb_mkdir_p(out, &err);
    double t_fixture = 0.0;
    if (rc == KB_OK && !dir) {
        double t0 = kb_now();
        static const char *const cycles[3] = {"kneebend", "sitdown", "standup"};
        for (int c = 0; c < 3 && rc == KB_OK; c++) {
            char run[400];
            snprintf(run, sizeof run, "%s/%s", job, cycles[c]);
            fixture_desc fd = {.cycle = cycles[c], .n_steps = 600, .synthetic = 1, .render = 1,
                               .n_videos = 3, .study_name = "default"};
            rc = fixture_write_run(run, &fd, &err);
        }
        if (rc == KB_OK)
            rc = fixture_write_verify(job, &err);
        dir = job;
        t_fixture = kb_now() - t0;
    }
    if (rc) {
        fprintf(stderr, "bench_report: %s\n", err.message);
        kb_remove_tree(tmp, NULL);
        return 1;
    }
    printf("kneebench report benchmark: %s%s\n", dir,
           dir == job ? " (3 synthetic 600-step cycles with render media, written by the fixture)" : "");
    if (t_fixture > 0)
        printf("  fixture written in %.2f s (not part of the figures)\n", t_fixture);
    kb_report_result best = {0}, res;
    best.total_s = 1e30;
    for (int r = 0; r < repeats; r++) {
        kb_report_desc desc = {.creation_time = 1700000000};
        rc = kb_report_build(dir, &desc, out, &res, &err);
        if (rc) {
            fprintf(stderr, "bench_report: %s\n", err.message);
            kb_remove_tree(tmp, NULL);
            return 1;
        }
        if (res.total_s < best.total_s)
            best = res;
    }
    printf("  runs %d, plots %d, media files linked %d, PDF pages %d\n", best.n_runs, best.n_plots,
           best.n_media, best.pdf_pages);
    printf("  best of %d: total %.3f s\n", repeats, best.total_s);
    printf("    read states            %.3f s\n", best.load_s);
    printf("    plots (SVG + recording) %.3f s  (%.1f ms per plot)\n", best.plots_s,
           best.n_plots ? 1000.0 * best.plots_s / best.n_plots : 0.0);
    printf("    report.html            %.3f s\n", best.html_s);
    printf("    report.pdf             %.3f s\n", best.pdf_s);
    printf("    media links, commit    %.3f s\n",
           best.total_s - best.load_s - best.plots_s - best.html_s - best.pdf_s);
    printf("  sizes: report.html %ld bytes, report.pdf %ld bytes\n", file_size(best.html_path),
           file_size(best.pdf_path));
    kb_remove_tree(tmp, NULL);
    return 0;
}
