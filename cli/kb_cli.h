/* kb_cli.h - the command line: one program, one function per subcommand.
 *
 * A subcommand is `int kb_cmd_NAME(int argc, char **argv, kb_error *err)`:
 * argv[0] is the subcommand name, it parses its own options with
 * getopt_long (always accepting -h/--help, -q/--quiet, -v/--verbose through
 * kb_cli_common_option), does its work by calling the stages, and returns a
 * status (KB_OK, KB_EFAIL, KB_EINPUT, KB_ENOCONV) that main turns into the
 * exit code after printing err->message. Subcommands never call exit().
 */
#ifndef KB_CLI_H
#define KB_CLI_H

#include <getopt.h>

#include "kb_error.h"

/* Long options every subcommand accepts; append them to its own table. */
#define KB_CLI_COMMON_LONGOPTS                     \
    {"help", no_argument, NULL, 'h'},              \
    {"quiet", no_argument, NULL, 'q'},             \
    {"verbose", no_argument, NULL, 'v'}

#define KB_CLI_COMMON_SHORTOPTS "hqv"

/* The help block describing the common options and exit codes, appended to
 * every subcommand's --help. */
extern const char kb_cli_common_help[];

/* Result of kb_cli_common_option. */
enum { KB_CLI_NOT_COMMON = 0, KB_CLI_HANDLED = 1, KB_CLI_HELP = 2 };

/* Handles -q/-v (sets the log level) and reports -h. Returns KB_CLI_HELP
 * when help was asked for, KB_CLI_HANDLED for -q/-v, KB_CLI_NOT_COMMON
 * otherwise. */
int kb_cli_common_option(int opt);

/* Prints usage text (plus kb_cli_common_help) to stdout. */
void kb_cli_print_help(const char *text);

/* Records a usage error: "<cmd>: <message>; see 'kneebench <cmd> --help'". */
int kb_cli_usage_error(kb_error *err, const char *cmd, const char *fmt, ...)
    __attribute__((format(printf, 3, 4)));

/* Subcommands. */
int kb_cmd_config(int argc, char **argv, kb_error *err);
int kb_cmd_loads(int argc, char **argv, kb_error *err);
int kb_cmd_geometry(int argc, char **argv, kb_error *err);
int kb_cmd_run(int argc, char **argv, kb_error *err);
int kb_cmd_verify(int argc, char **argv, kb_error *err);
int kb_cmd_render(int argc, char **argv, kb_error *err);
int kb_cmd_report(int argc, char **argv, kb_error *err);
int kb_cmd_sweep(int argc, char **argv, kb_error *err);
int kb_cmd_default(int argc, char **argv, kb_error *err);
int kb_cmd_validate(int argc, char **argv, kb_error *err);

/* Solves the cycles of a study (cycle: NULL = the study's, "all", or one
 * name) into out (NULL = study outputs.dir or out/<name>); fills up to
 * KB_CYCLE_COUNT + KB_MAX_CYCLES summaries. Shared by run and the default job. */
struct kb_cycle_summary;
struct kb_study;
int kb__run_study(const struct kb_study *study, const char *cycle, const char *out, int force,
                  struct kb_cycle_summary *sums, int *n_sums, kb_error *err);

/* Renders the n cycle directories of sums (render/ in each) with the study's
 * outputs settings; the first failure is returned, later ones logged. */
int kb__render_runs(const struct kb_study *study, const struct kb_cycle_summary *sums, int n,
                    kb_error *err);

#endif
