/* cmd_default.c - `kneebench` with no command: the default job.
 *
 * Until the solver converges through every shipped cycle (issue 3), the
 * default job runs the parts of the pipeline that are complete: it writes
 * the built-in SYNTHETIC load cycles and the default implant's meshes to
 * out/default/, replacing an earlier default job only once the new one is
 * complete. */
#include <stdio.h>
#include <math.h>
#include <string.h>

#include "kb_cli.h"
#include "kb_geometry.h"
#include "kb_loads.h"
#include "kb_log.h"
#include "kb_study.h"
#include "kb_util.h"

static const char help[] =
    "Usage: kneebench [--quiet|--verbose]\n\n"
    "The default job on the built-in study: writes the six built-in load cycles\n"
    "(SYNTHETIC stand-ins shaped after published peaks, not measured data) to\n"
    "out/default/loads/<cycle>.csv and the generic ultra-congruent implant's meshes\n"
    "(femur, insert, patella; STL, mm) to out/default/geometry/. The previous default\n"
    "job is replaced only once the new one is complete.\n"
    "Run 'kneebench --help' for all commands.\n";

static int write_default_job(const char *dir, const char *shown, kb_error *err)
{
    char sub[4200], path[4300];
    snprintf(sub, sizeof sub, "%s/loads", dir);
    KB_CALL(kb_mkdir_p(sub, err));
    for (int k = 0; k < KB_CYCLE_COUNT; k++) {
        kb_load_cycle c = {0};
        KB_CALL(kb_load_cycle_synth((kb_cycle_kind)k, 601, &c, err));
        snprintf(path, sizeof path, "%s/%s.csv", sub, kb_cycle_name((kb_cycle_kind)k));
        int rc = kb_load_cycle_write_csv(&c, path, err);
        double peak = 0.0;
        for (size_t i = 0; i < c.n; i++) {
            const double *f = c.force_N + 3 * i;
            double r = f[0] * f[0] + f[1] * f[1] + f[2] * f[2];
            if (r > peak)
                peak = r;
        }
        if (rc == KB_OK)
            printf("  %-11s %zu samples, peak |F| %6.0f N (%3.0f %%BW)  -> %s/loads/%s.csv\n", c.name,
                   c.n, sqrt(peak), 100.0 * sqrt(peak) / c.body_weight_N, shown, c.name);
        kb_load_cycle_free(&c);
        KB_CALL(rc);
    }
    kb_study study;
    kb_study_defaults(&study);
    kb_implant *imp = NULL;
    KB_CALL(kb_implant_create(&study, &imp, err));
    snprintf(sub, sizeof sub, "%s/geometry", dir);
    int rc = kb_mkdir_p(sub, err);
    if (rc == KB_OK)
        rc = kb_implant_export(imp, sub, "stl", err);
    if (rc == KB_OK)
        printf("  implant %s: femur %zu, insert %zu, patella %zu triangles -> %s/geometry/\n",
               study.design.name, imp->femur.n_triangles, imp->insert.n_triangles,
               imp->patella.n_triangles, shown);
    kb_implant_destroy(&imp);
    return rc;
}

int kb_cmd_default(int argc, char **argv, kb_error *err)
{
    static const struct option longopts[] = {KB_CLI_COMMON_LONGOPTS, {NULL, 0, NULL, 0}};
    int opt;
    optind = 1;
    while ((opt = getopt_long(argc, argv, KB_CLI_COMMON_SHORTOPTS, longopts, NULL)) != -1) {
        int common = kb_cli_common_option(opt);
        if (common == KB_CLI_HELP) {
            kb_cli_print_help(help);
            return KB_OK;
        }
        if (common != KB_CLI_HANDLED)
            return kb_cli_usage_error(err, "kneebench", "unknown option (commands come first)");
    }
    if (optind < argc)
        return kb_cli_usage_error(err, "kneebench", "unknown command '%s'", argv[optind]);
    kb_outdir od;
    KB_CALL(kb_outdir_begin(&od, "out/default", 1, err));
    printf("kneebench default job (built-in study)\n");
    int rc = write_default_job(od.tmp_path, "out/default", err);
    if (rc == KB_OK)
        rc = kb_outdir_commit(&od, err);
    kb_outdir_abort(&od);
    if (rc == KB_OK)
        printf("\nWrote out/default/. The load cycles are a " KB_SYNTHETIC_NOTICE ".\n"
               "Next: 'kneebench run --help' (solver, in progress), 'kneebench config --defaults'.\n");
    return rc;
}
