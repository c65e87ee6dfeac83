/* kb_metrics.h - the cycle summary numbers: one definition of every number
 * that summarises a cycle (peaks, medial share, AP translation, rotation,
 * patellar peaks, moment agreement), computed from the per-step state rows.
 * The run summary (solver/model/kb_run.c), the report (report/) and the
 * sweep summary (job/) all take their numbers from here, so a metric has
 * one name, one unit, one formula and one half of the cycle everywhere.
 *
 * The definitions are the table kb_metric_table (kb_metrics.c), documented
 * in docs/model.md ("Cycle metrics"); the names are the sweep's summary.csv
 * column names and carry the unit.
 *
 * Which rows count: only converged rows (reason > 0), in step order.
 * Halves of the cycle:
 *   whole     every converged row;
 *   downward  the converged rows from the first one up to the first row
 *             where flexion reaches its maximum over the converged rows
 *             (the way down into the bend of a knee bend; a cycle that
 *             starts at its deepest flexion has a downward half of one row).
 * Reductions:
 *   max       the largest value;
 *   maxabs    the signed value with the largest magnitude (the first one
 *             on ties);
 *   at        the value at the row where another metric's extremum was
 *             taken (medial share at the peak TF force).
 * NaN means undefined: no converged rows, no patella (patellar metrics and
 * the PF force), fewer than 2 rows (moment statistics), no crossing.
 */
#ifndef KB_METRICS_H
#define KB_METRICS_H

#include "kb_state.h"

typedef enum kb_metric_id {
    KB_METRIC_PEAK_PF_N,
    KB_METRIC_PEAK_TF_N,
    KB_METRIC_MEDIAL_SHARE_AT_PEAK_TF_PCT,
    KB_METRIC_ML_EQUAL_FLEXION_DEG,
    KB_METRIC_MAX_AP_FLEXION_AXIS_MM,
    KB_METRIC_MAX_ROLLBACK_MEDIAL_MM,
    KB_METRIC_MAX_ROLLBACK_LATERAL_MM,
    KB_METRIC_MAX_TIBIAL_ROTATION_DEG,
    KB_METRIC_PEAK_PATELLA_FLEXION_DEG,
    KB_METRIC_PEAK_PATELLA_SPIN_DEG,
    KB_METRIC_PEAK_PATELLA_TILT_DEG,
    KB_METRIC_PEAK_PATELLA_SHIFT_MM,
    KB_METRIC_PEAK_PATELLA_FLEXION_CHANGE_DEG,
    KB_METRIC_PEAK_PATELLA_SPIN_CHANGE_DEG,
    KB_METRIC_PEAK_PATELLA_TILT_CHANGE_DEG,
    KB_METRIC_PEAK_PATELLA_SHIFT_CHANGE_MM,
    KB_METRIC_MAX_FLEXION_DEG,
    KB_METRIC_MOMENT_RMSE_X_NM,
    KB_METRIC_MOMENT_RMSE_Y_NM,
    KB_METRIC_MOMENT_RMSE_Z_NM,
    KB_METRIC_MOMENT_NRMSE_X_PCT,
    KB_METRIC_MOMENT_NRMSE_Y_PCT,
    KB_METRIC_MOMENT_NRMSE_Z_PCT,
    KB_METRIC_MOMENT_R_X,
    KB_METRIC_MOMENT_R_Y,
    KB_METRIC_MOMENT_R_Z,
    KB_METRIC_COUNT
} kb_metric_id;

/* One row of the definition table. All strings are static. */
typedef struct kb_metric_def {
    const char *name;       /* column name with the unit, e.g. "peak_pf_N" */
    const char *unit;       /* "N", "mm", "deg", "%", "Nm", "1" */
    const char *half;       /* "whole" or "downward" */
    const char *reduction;  /* "max", "maxabs", "at", "crossing", "moment" */
    const char *formula;    /* one sentence: what is reduced */
} kb_metric_def;

/* The definition of metric id (0 .. KB_METRIC_COUNT - 1); NULL out of range. */
const kb_metric_def *kb_metric_def_of(int id);

/* The id of a metric by its name, or -1. */
int kb_metric_find(const char *name);

/* The numbers of one cycle. */
typedef struct kb_metrics {
    double value[KB_METRIC_COUNT];
    double flexion_deg[KB_METRIC_COUNT]; /* flexion of the row where the value was
                                            taken (NaN for the moment statistics and
                                            undefined values) */
    int row[KB_METRIC_COUNT];            /* index into the rows passed, -1 if none */
    int n_used;                          /* converged rows */
    int i_max_flexion;                   /* last row of the downward half, -1 if none */
} kb_metrics;

/* Computes every metric of rows[0 .. n-1] (step order, any mix of converged
 * and failed rows). with_patella = 0 leaves the PF force and the patellar
 * metrics NaN. Never fails; rows may be NULL when n is 0. */
void kb_metrics_compute(const kb_step_state *rows, int n, int with_patella, kb_metrics *out);

/* The tibial moment statistics of the simulated M against the load file's
 * Mref over n pairs (population formulas): RMSE (Nm), RMSE in % of the
 * reference range max - min, Pearson r. NaN where undefined (n < 2, a zero
 * range or variance). sim and ref are read at sim[i * stride]. */
void kb_metrics_moment_stats(const double *sim, const double *ref, int n, int stride,
                             double *rmse, double *nrmse_pct, double *r);

#endif
