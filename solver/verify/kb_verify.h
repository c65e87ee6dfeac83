/* kb_verify.h - `kneebench verify`: the model's verification suite.
 *
 * Each check compares the solver with an analytic solution or an identity
 * and states its tolerance: elastic-foundation sphere-on-flat (linear and
 * nonlinear law), analytic Jacobian against central finite differences,
 * equilibrium identity F_tf == FB, mirror symmetry, mesh convergence, and
 * (reported, not judged) the coupled versus lagged load split. */
#ifndef KB_VERIFY_H
#define KB_VERIFY_H

#include <stdio.h>

#include "kb_error.h"
#include "kb_geometry.h"
#include "kb_study.h"

#define KB_VERIFY_MAX 16

typedef struct kb_verify_check {
    char name[64];
    char measured[160];   /* what was measured, with units */
    char tolerance[64];   /* the pass criterion */
    int judged;           /* 0: reported only */
    int passed;
} kb_verify_check;

typedef struct kb_verify_report {
    int n;
    kb_verify_check checks[KB_VERIFY_MAX];
    int all_passed;
} kb_verify_report;

/* Options: quick = 1 skips the mesh-convergence run (for quick checks).
 * kneebend (optional): the summary of a knee bend of this study solved
 * already (e.g. by the default job): the convergence and equilibrium checks
 * use it instead of solving again, and the lagged-split comparison (a
 * second solve, reported only) is left out. implant (optional): the
 * study's implant, built already (it is only read). */
struct kb_cycle_summary;
typedef struct kb_verify_options {
    int quick;
    const struct kb_cycle_summary *kneebend;
    const kb_implant *implant;   /* optional: the study's implant built already */
} kb_verify_options;

/* Runs every check on the study's design (the synthetic knee bend is the
 * load case). Fills the report; returns KB_OK even when a check fails
 * (report->all_passed says), or an error status if a check could not run. */
int kb_verify_run(const kb_study *study, const kb_verify_options *opt, kb_verify_report *report,
                  kb_error *err);

/* Prints the report as a table. */
void kb_verify_print(const kb_verify_report *r, FILE *out);

/* Writes the report as CSV to path (replacing it atomically): header
 * `check,measured,tolerance,judged,passed`, one row per check, text fields
 * quoted, judged/passed 0 or 1. This is what report/ reads as verify.csv. */
int kb_verify_write_csv(const kb_verify_report *r, const char *path, kb_error *err);

#endif
