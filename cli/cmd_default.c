/* cmd_default.c - `kneebench` with no command: the default job. Solves the
 * knee bend, sit down and stand up cycles of the built-in study into
 * out/default/ (replacing an earlier default job only once the new one is
 * complete) and prints the summary. */
#include <stdio.h>
#include <string.h>

#include "kb_cli.h"
#include "kb_log.h"
#include "kb_run.h"
#include "kb_study.h"

static const char help[] =
    "Usage: kneebench [--quiet|--verbose]\n\n"
    "The default job: builds the generic ultra-congruent implant, solves the built-in\n"
    "knee bend, sit down and stand up cycles (SYNTHETIC loads) and writes the states to\n"
    "out/default/<cycle>/ (state.h5, state.xdmf, timeseries.csv), replacing the\n"
    "previous default job once the new results are complete.\n"
    "Run 'kneebench --help' for all commands.\n";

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
    kb_study study;
    kb_study_defaults(&study);
    kb_cycle_summary sums[KB_CYCLE_COUNT + KB_MAX_CYCLES];
    int n = 0;
    int rc = kb__run_study(&study, NULL, "out/default", 1, sums, &n, err);
    if (n > 0)
        kb_run_print_summary(sums, n);
    if (rc == KB_OK)
        printf("\nResults: out/default/<cycle>/timeseries.csv, state.h5, state.xdmf\n");
    return rc;
}
