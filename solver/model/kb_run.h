/* kb_run.h - one solver run of a study: every requested cycle solved step by
 * step and written as a state directory (state.h5, state.xdmf,
 * timeseries.csv) through an atomic output directory.
 *
 * Layout: <out>/<cycle>/ per cycle. A cycle directory appears only when its
 * run finished: complete (every step converged) or, after a non-converged
 * step, with what converged, the state's `complete` attribute 0 and a file
 * INCOMPLETE naming the failed step. An existing directory is never
 * replaced without force. */
#ifndef KB_RUN_H
#define KB_RUN_H

#include "kb_error.h"
#include "kb_geometry.h"
#include "kb_metrics.h"
#include "kb_model.h"
#include "kb_study.h"

/* Results of one cycle, for the summary table, verify and sweeps. */
typedef struct kb_cycle_summary {
    char cycle[KB_NAME_MAX];
    char dir[KB_PATH_MAX];
    int synthetic;
    int measured;                 /* loads MEASURED in vivo */
    unsigned unmeasured;          /* KB_CHANNEL_* bits not measured: their moment stats are NaN */
    int with_patella;
    int steps;                    /* steps attempted (rows incl. step 0) */
    int converged;                /* rows that converged */
    int complete;
    int failed_step;              /* -1 when complete */
    double wall_s;
    double body_weight_N;
    /* the cycle summary numbers of the converged steps (kb_metrics.h: one
     * definition each, shared with the report and the sweep) */
    kb_metrics metrics;
    double max_equilibrium_error_N; /* max |F_tf - FB| over converged steps */
    double solve_s, write_s;      /* wall time in the solver and in writing the state */
    kb_model_counters counters;   /* the solver's work (kb_model.h) */
    double mean_iterations;
    int clamped_steps;
    int relaxed_steps;            /* steps solved by pseudo-time relaxation (kb_step_state.relaxed) */
} kb_cycle_summary;

/* Options of kb_run_cycle. */
typedef struct kb_run_options {
    const char *out_dir;          /* parent directory (required) */
    int force;                    /* replace an existing cycle directory */
    int quiet_progress;           /* no progress bar */
    int write_state;              /* 0: solve only (verify), 1: write the state directory */
    double *moments_Nm;           /* optional, (steps + 1) x 3: simulated tibial moments */
} kb_run_options;

/* Solves cycle spec of the study on the implant. Returns KB_OK, KB_ENOCONV
 * (a step did not converge: what converged was written, marked incomplete),
 * or an error status. The summary is filled in every case that got as far
 * as solving. */
int kb_run_cycle(const kb_study *study, const kb_implant *implant, const kb_cycle_spec *spec,
                 const kb_run_options *opt, kb_cycle_summary *summary, kb_error *err);

/* Prints the summary table of n cycles to stdout (with the synthetic
 * warning when any is flagged). */
void kb_run_print_summary(const kb_cycle_summary *s, int n);

#endif
