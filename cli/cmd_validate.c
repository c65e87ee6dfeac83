/* cmd_validate.c - `kneebench validate`: the MEASURED Grand Challenge trials
 * end to end (convert the raw eTibia files, solve the example studies at the
 * subject's body weight, render, report) and the validation table printed
 * from the reports' assets/validation.csv. docs/validation.md. */
#define _XOPEN_SOURCE 700
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "kb_cli.h"
#include "kb_loads.h"
#include "kb_log.h"
#include "kb_report.h"
#include "kb_run.h"
#include "kb_study.h"
#include "kb_util.h"

static const char help[] =
    "Usage: kneebench validate [--out DIR] [--trial squat|chairrise|all] [--steps N]\n"
    "                          [--no-render] [--force] [--data DIR] [--examples DIR]\n"
    "                          [--design STUDY.yaml]\n\n"
    "Validates the model against MEASURED in-vivo loads: the Grand Challenge eTibia subject\n"
    "JW (data/gc4/). For each trial it converts the raw knee-forces file into one load file\n"
    "per repetition (DIR/<trial>/loads/, 'kneebench loads convert --format etibia'), solves\n"
    "the example study (examples/gc4-squat.yaml, examples/gc4-chairrise.yaml) at the\n"
    "subject's body weight into DIR/<trial>/<repetition>/, renders it, writes the report\n"
    "(DIR/<trial>/report.html, report.pdf, assets/validation.csv) and prints the validation\n"
    "table: predicted against measured medial and lateral axial forces per repetition and\n"
    "pooled (RMSE, peak error, Pearson r, medial share at the measured peak).\n\n"
    "Options:\n"
    "  -o, --out DIR       output directory (default out/validate)\n"
    "  -t, --trial NAME    squat, chairrise or all (default)\n"
    "  -n, --steps N       load steps per cycle (default the study's loads.steps, 600)\n"
    "      --no-render     do not render videos and key frames\n"
    "  -f, --force         replace an earlier DIR/<trial>\n"
    "      --data DIR      the Grand Challenge files (default data/gc4)\n"
    "      --examples DIR  the example studies (default examples)\n"
    "      --design FILE   take the implant (the design block) from this study instead of\n"
    "                      the examples' (the subject's own implant meshes, design.from:\n"
    "                      gc4-implant.yaml), e.g. examples/default.yaml: the built-in\n"
    "                      parametric design; the report and table then name that design\n\n"
    "Run it from the source tree (the defaults are relative to it). docs/validation.md shows\n"
    "and discusses the table.\n";

/* The trials: raw file in the data directory, example study, cycles it gives. */
typedef struct trial {
    const char *name, *file, *example;
    kb_cycle_kind kinds[2];
    int n_kinds;
} trial;

static const trial trials[] = {
    {"squat", "jw_2legsquat1_knee_forces.csv", "gc4-squat.yaml", {KB_CYCLE_KNEEBEND}, 1},
    {"chairrise", "jw_chairrise1_knee_forces.csv", "gc4-chairrise.yaml",
     {KB_CYCLE_STANDUP, KB_CYCLE_SITDOWN}, 2},
};
#define N_TRIALS ((int)(sizeof trials / sizeof trials[0]))

/* Prints the report's validation.csv as a table. */
static int print_table(const char *trial_dir, const char *trial_name, kb_error *err)
{
    char path[KB_PATH_MAX + 64];
    snprintf(path, sizeof path, "%s/assets/validation.csv", trial_dir);
    char *text = NULL;
    KB_CALL(kb_read_file(path, &text, NULL, err));
    printf("\nValidation, %s (MEASURED in vivo, subject JW; N and subject BW):\n", trial_name);
    printf("%-10s %-12s %5s %17s %17s %9s %9s %7s %7s %15s %16s %12s %7s\n", "cycle", "run",
           "steps", "RMSE med. N (BW)", "RMSE lat. N (BW)", "peak med", "peak lat", "r med",
           "r lat", "med.share p/m", "meas. peak N", "equal split", "relaxed");
    int rows = 0;
    for (char *line = strtok(text, "\n"); line; line = strtok(NULL, "\n")) {
        if (line[0] == '#' || !strncmp(line, "group,", 6))
            continue;
        char *f[24];
        int n = 0;
        for (char *p = line; n < 24;) {
            f[n++] = p;
            char *c = strchr(p, ',');
            if (!c)
                break;
            *c = '\0';
            p = c + 1;
        }
        if (n < 17)
            continue;
        double bw = atof(f[3]);
        char rm[2][32], pk[2][32], sh[32], tot[32];
        for (int k = 0; k < 2; k++) {
            snprintf(rm[k], sizeof rm[k], "%.0f (%.2f)", atof(f[4 + k]), atof(f[4 + k]) / bw);
            snprintf(pk[k], sizeof pk[k], "%+.0f", atof(f[6 + k]));
        }
        snprintf(sh, sizeof sh, "%.0f%% / %.0f%%", atof(f[10]), atof(f[11]));
        snprintf(tot, sizeof tot, "%.0f (%.2f BW)", atof(f[12]), atof(f[12]) / bw);
        char eq[32];
        snprintf(eq, sizeof eq, "%.0f (%.2f)", atof(f[16]), atof(f[16]) / bw);
        printf("%-10s %-12s %5s %17s %17s %9s %9s %7.2f %7.2f %15s %16s %12s %7s\n", f[0], f[1],
               f[2], rm[0], rm[1], pk[0], pk[1], atof(f[8]), atof(f[9]), sh, tot, eq,
               n > 17 ? f[17] : "-");
        rows++;
    }
    kb_free(text);
    KB_CHECK(err, rows > 0, KB_EFAIL, "%s: no validation rows", path);
    printf("(predicted = axial contact force per compartment; measured = eTibia split; peak = predicted\n"
           " minus measured peak, N; med.share at the measured peak total, predicted / measured;\n"
           " equal split: RMSE N (BW) of predicting total / 2 per compartment, the baseline to beat;\n"
           " relaxed: steps solved by pseudo-time relaxation, where the path jumped; the report lists them)\n");
    return KB_OK;
}

static int run_trial(const trial *t, const char *data, const char *examples, const char *design,
                     const char *out, int steps, int render, int force, kb_error *err)
{
    char dir[KB_PATH_MAX], loads[KB_PATH_MAX + 16], raw[KB_PATH_MAX + 64], yaml[KB_PATH_MAX + 64];
    snprintf(dir, sizeof dir, "%s/gc4-%s", out, t->name);
    snprintf(loads, sizeof loads, "%s/loads", dir);
    snprintf(raw, sizeof raw, "%s/%s", data, t->file);
    snprintf(yaml, sizeof yaml, "%s/%s", examples, t->example);
    KB_CHECK(err, force || !kb_path_exists(dir), KB_EINPUT,
             "%s exists (an earlier validation): pass --force to replace it", dir);
    kb_study study;
    KB_CALL(kb_study_load(yaml, &study, err));
    if (steps > 0)
        study.loads.steps = steps;
    if (design) { /* the loader's design.from code: one way to take a design from a file */
        KB_CALL(kb_study_load_design(design, &study.design, err));
        kb_log_info("%s: implant '%s' from %s", t->name, study.design.name, design);
    }
    /* 1. convert */
    for (int k = 0; k < t->n_kinds; k++) {
        int n = 0;
        KB_CALL(kb_etibia_convert(raw, t->kinds[k], 0.0, 0.0, loads, 1, &n, err));
    }
    /* the study's load files are the conversion's: same names, in dir/loads */
    for (int i = 0; i < study.loads.n_cycles; i++) {
        kb_cycle_spec *c = &study.loads.cycles[i];
        const char *base = strrchr(c->file, '/');
        base = base ? base + 1 : c->file;
        char file[KB_PATH_MAX + 64];
        snprintf(file, sizeof file, "%s/%s", loads, base);
        KB_CHECK(err, c->file[0] && kb_path_exists(file), KB_EINPUT,
                 "%s: loads.cycles[%d].file '%s': the conversion of %s wrote no %s", yaml, i,
                 c->file, raw, file);
        KB_CHECK(err, strlen(file) < sizeof c->file, KB_EINPUT, "path too long: %s", file);
        snprintf(c->file, sizeof c->file, "%s", file);
    }
    /* 2. solve */
    kb_cycle_summary sums[KB_CYCLE_COUNT + KB_MAX_CYCLES];
    int n = 0;
    int rc = kb__run_study(&study, NULL, dir, 1, sums, &n, err);
    if (n > 0)
        kb_run_print_summary(sums, n);
    if (rc != KB_OK && rc != KB_ENOCONV)
        return rc;
    int solve_rc = rc;
    /* 3. render */
    if (render && study.outputs.render)
        KB_CALL(kb__render_runs(&study, sums, n, err));
    /* 4. report, then the table */
    kb_report_desc desc = {0};
    kb_report_result res;
    KB_CALL(kb_report_build(dir, &desc, NULL, &res, err));
    kb_log_info("%s: %s", t->name, res.html_path);
    KB_CALL(print_table(dir, t->name, err));
    if (solve_rc != KB_OK)
        return kb_error_set(err, solve_rc, __FILE__, __LINE__,
                            "%s: a cycle did not converge; the report shows what converged", t->name);
    return KB_OK;
}

int kb_cmd_validate(int argc, char **argv, kb_error *err)
{
    static const struct option longopts[] = {
        {"out", required_argument, NULL, 'o'},
        {"trial", required_argument, NULL, 't'},
        {"steps", required_argument, NULL, 'n'},
        {"no-render", no_argument, NULL, 'R'},
        {"force", no_argument, NULL, 'f'},
        {"data", required_argument, NULL, 'D'},
        {"examples", required_argument, NULL, 'E'},
        {"design", required_argument, NULL, 'G'},
        KB_CLI_COMMON_LONGOPTS,
        {NULL, 0, NULL, 0},
    };
    const char *out = "out/validate", *which = "all", *data = "data/gc4", *examples = "examples";
    const char *design = NULL;
    int steps = 0, render = 1, force = 0, opt;
    optind = 1;
    while ((opt = kb_cli_next_option(argc, argv, "o:t:n:f", longopts, help)) != -1) {
        if (opt == KB_CLI_HELPED)
            return KB_OK;
        char *end = NULL;
        switch (opt) {
        case 'o': out = optarg; break;
        case 't': which = optarg; break;
        case 'n':
            steps = (int)strtol(optarg, &end, 10);
            if (!end || *end || steps < 10 || steps > 100000)
                return kb_cli_usage_error(err, "validate", "--steps '%s': expected a whole number "
                                                           "of at least 10", optarg);
            break;
        case 'R': render = 0; break;
        case 'f': force = 1; break;
        case 'D': data = optarg; break;
        case 'E': examples = optarg; break;
        case 'G': design = optarg; break;
        default: return kb_cli_usage_error(err, "validate", "unknown option");
        }
    }
    if (optind < argc)
        return kb_cli_usage_error(err, "validate", "unexpected argument '%s'", argv[optind]);
    int any = 0;
    for (int i = 0; i < N_TRIALS; i++)
        any |= !strcmp(which, "all") || !strcmp(which, trials[i].name);
    if (!any)
        return kb_cli_usage_error(err, "validate", "--trial '%s': expected squat, chairrise or all",
                                  which);
    KB_CALL(kb_mkdir_p(out, err));
    for (int i = 0; i < N_TRIALS; i++)
        if (!strcmp(which, "all") || !strcmp(which, trials[i].name))
            KB_CALL(run_trial(&trials[i], data, examples, design, out, steps, render, force, err));
    return KB_OK;
}
