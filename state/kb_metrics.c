/* kb_metrics.c - the cycle summary numbers from the per-step state rows: the
 * definition table and its evaluation (kb_metrics.h). */
#include "kb_metrics.h"

#include <math.h>
#include <string.h>

static double norm3(const double v[3]) { return sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]); }

/* ------------------------------------------------------------ per-row quantities */

static double q_pf(const kb_step_state *s) { return norm3(s->F_pf); }
static double q_tf(const kb_step_state *s) { return norm3(s->F_tf); }
static double q_medial_share(const kb_step_state *s)
{
    double fm = norm3(s->F_tf_medial), fl = norm3(s->F_tf_lateral);
    return fm + fl > 0 ? 100.0 * fm / (fm + fl) : NAN;
}
static double q_ap_axis(const kb_step_state *s) { return s->ap_flexion_axis_mm; }
static double q_rollback_med(const kb_step_state *s) { return s->rollback_lowest_medial_mm; }
static double q_rollback_lat(const kb_step_state *s) { return s->rollback_lowest_lateral_mm; }
static double q_tib_rot(const kb_step_state *s) { return s->tibial_rotation_deg; }
static double q_pat_flex(const kb_step_state *s) { return s->patella_flexion_deg; }
static double q_pat_spin(const kb_step_state *s) { return s->patella_spin_deg; }
static double q_pat_tilt(const kb_step_state *s) { return s->patella_tilt_deg; }
static double q_pat_shift(const kb_step_state *s) { return s->patella_shift_mm; }
static double q_pat_flex_d(const kb_step_state *s) { return s->patella_flexion_change_deg; }
static double q_pat_spin_d(const kb_step_state *s) { return s->patella_spin_change_deg; }
static double q_pat_tilt_d(const kb_step_state *s) { return s->patella_tilt_change_deg; }
static double q_pat_shift_d(const kb_step_state *s) { return s->patella_shift_change_mm; }
static double q_flexion(const kb_step_state *s) { return s->flexion_deg; }

typedef enum reduction { R_MAX, R_MAXABS, R_AT, R_CROSSING, R_MOMENT } reduction;
enum { H_WHOLE, H_DOWNWARD };
enum { M_RMSE, M_NRMSE, M_R };

/* The one table: a metric's public definition and how it is evaluated. */
typedef struct metric_row {
    kb_metric_def def;
    reduction red;
    int half;
    int patella;                      /* NaN without a patella */
    double (*q)(const kb_step_state *);
    int at;                           /* R_AT: the metric whose row is used */
    int axis, stat;                   /* R_MOMENT: axis 0..2, M_* */
} metric_row;

#define DEF(name, unit, half, red, formula) {name, unit, half, red, formula}
#define MOMENT(id, name, unit, ax, st, what)                                                     \
    [id] = {DEF(name, unit, "whole", "moment", what), R_MOMENT, H_WHOLE, 0, NULL, 0, ax, st}

static const metric_row table[KB_METRIC_COUNT] = {
    [KB_METRIC_PEAK_PF_N] = {DEF("peak_pf_N", "N", "whole", "max",
                                 "norm of F_pf, the patellofemoral contact force on the button"),
                             R_MAX, H_WHOLE, 1, q_pf, 0, 0, 0},
    [KB_METRIC_PEAK_TF_N] = {DEF("peak_tf_N", "N", "whole", "max",
                                 "norm of F_tf, the total tibiofemoral contact force on the insert"),
                             R_MAX, H_WHOLE, 0, q_tf, 0, 0, 0},
    [KB_METRIC_MEDIAL_SHARE_AT_PEAK_TF_PCT] =
        {DEF("medial_share_at_peak_tf_pct", "%", "whole", "at",
             "100 Fm / (Fm + Fl) at the row of peak_tf_N, Fm and Fl the norms of "
             "F_tf_medial and F_tf_lateral"),
         R_AT, H_WHOLE, 0, q_medial_share, KB_METRIC_PEAK_TF_N, 0, 0},
    [KB_METRIC_ML_EQUAL_FLEXION_DEG] =
        {DEF("ml_equal_flexion_deg", "deg", "downward", "crossing",
             "the flexion where Fm - Fl (norms) first falls from > 0 to <= 0, linear "
             "between the two rows"),
         R_CROSSING, H_DOWNWARD, 0, q_flexion, 0, 0, 0},
    [KB_METRIC_MAX_AP_FLEXION_AXIS_MM] =
        {DEF("max_ap_flexion_axis_mm", "mm", "whole", "max",
             "ap_flexion_axis_mm: the femoral flexion axis relative to the tibia along tibial y, "
             "+ posterior (the seed paper's AP translation)"),
         R_MAX, H_WHOLE, 0, q_ap_axis, 0, 0, 0},
    [KB_METRIC_MAX_ROLLBACK_MEDIAL_MM] =
        {DEF("max_rollback_medial_mm", "mm", "whole", "max",
             "rollback_lowest_medial_mm: AP of the medial condyle's lowest point, + posterior"),
         R_MAX, H_WHOLE, 0, q_rollback_med, 0, 0, 0},
    [KB_METRIC_MAX_ROLLBACK_LATERAL_MM] =
        {DEF("max_rollback_lateral_mm", "mm", "whole", "max",
             "rollback_lowest_lateral_mm: AP of the lateral condyle's lowest point, + posterior"),
         R_MAX, H_WHOLE, 0, q_rollback_lat, 0, 0, 0},
    [KB_METRIC_MAX_TIBIAL_ROTATION_DEG] =
        {DEF("max_tibial_rotation_deg", "deg", "whole", "maxabs",
             "tibial_rotation_deg: minus the femoral rotation about tibial z (the seed paper's sign)"),
         R_MAXABS, H_WHOLE, 0, q_tib_rot, 0, 0, 0},
    [KB_METRIC_PEAK_PATELLA_FLEXION_DEG] =
        {DEF("peak_patella_flexion_deg", "deg", "downward", "maxabs",
             "patella_flexion_deg: cardan flexion of the patella relative to the femur, from the "
             "neutral pose"),
         R_MAXABS, H_DOWNWARD, 1, q_pat_flex, 0, 0, 0},
    [KB_METRIC_PEAK_PATELLA_SPIN_DEG] =
        {DEF("peak_patella_spin_deg", "deg", "downward", "maxabs",
             "patella_spin_deg (+ proximal tip lateral), from the neutral pose"),
         R_MAXABS, H_DOWNWARD, 1, q_pat_spin, 0, 0, 0},
    [KB_METRIC_PEAK_PATELLA_TILT_DEG] =
        {DEF("peak_patella_tilt_deg", "deg", "downward", "maxabs",
             "patella_tilt_deg (+ medial), from the neutral pose"),
         R_MAXABS, H_DOWNWARD, 1, q_pat_tilt, 0, 0, 0},
    [KB_METRIC_PEAK_PATELLA_SHIFT_MM] =
        {DEF("peak_patella_shift_mm", "mm", "downward", "maxabs",
             "patella_shift_mm (+ lateral along the femoral flexion axis), from the neutral pose"),
         R_MAXABS, H_DOWNWARD, 1, q_pat_shift, 0, 0, 0},
    [KB_METRIC_PEAK_PATELLA_FLEXION_CHANGE_DEG] =
        {DEF("peak_patella_flexion_change_deg", "deg", "downward", "maxabs",
             "patella_flexion_change_deg: patella_flexion_deg minus its value in the loaded "
             "extension pose"),
         R_MAXABS, H_DOWNWARD, 1, q_pat_flex_d, 0, 0, 0},
    [KB_METRIC_PEAK_PATELLA_SPIN_CHANGE_DEG] =
        {DEF("peak_patella_spin_change_deg", "deg", "downward", "maxabs",
             "patella_spin_change_deg: spin minus its value in the loaded extension pose"),
         R_MAXABS, H_DOWNWARD, 1, q_pat_spin_d, 0, 0, 0},
    [KB_METRIC_PEAK_PATELLA_TILT_CHANGE_DEG] =
        {DEF("peak_patella_tilt_change_deg", "deg", "downward", "maxabs",
             "patella_tilt_change_deg: tilt minus its value in the loaded extension pose"),
         R_MAXABS, H_DOWNWARD, 1, q_pat_tilt_d, 0, 0, 0},
    [KB_METRIC_PEAK_PATELLA_SHIFT_CHANGE_MM] =
        {DEF("peak_patella_shift_change_mm", "mm", "downward", "maxabs",
             "patella_shift_change_mm: shift minus its value in the loaded extension pose"),
         R_MAXABS, H_DOWNWARD, 1, q_pat_shift_d, 0, 0, 0},
    [KB_METRIC_MAX_FLEXION_DEG] = {DEF("max_flexion_deg", "deg", "whole", "max",
                                       "flexion_deg (its first maximum ends the downward half)"),
                                   R_MAX, H_WHOLE, 0, q_flexion, 0, 0, 0},
    MOMENT(KB_METRIC_MOMENT_RMSE_X_NM, "moment_rmse_x_Nm", "Nm", 0, M_RMSE,
           "RMSE of M_x against the load file's Mref_x"),
    MOMENT(KB_METRIC_MOMENT_RMSE_Y_NM, "moment_rmse_y_Nm", "Nm", 1, M_RMSE,
           "RMSE of M_y against the load file's Mref_y"),
    MOMENT(KB_METRIC_MOMENT_RMSE_Z_NM, "moment_rmse_z_Nm", "Nm", 2, M_RMSE,
           "RMSE of M_z against the load file's Mref_z"),
    MOMENT(KB_METRIC_MOMENT_NRMSE_X_PCT, "moment_nrmse_x_pct", "%", 0, M_NRMSE,
           "100 RMSE / (max - min of Mref_x)"),
    MOMENT(KB_METRIC_MOMENT_NRMSE_Y_PCT, "moment_nrmse_y_pct", "%", 1, M_NRMSE,
           "100 RMSE / (max - min of Mref_y)"),
    MOMENT(KB_METRIC_MOMENT_NRMSE_Z_PCT, "moment_nrmse_z_pct", "%", 2, M_NRMSE,
           "100 RMSE / (max - min of Mref_z)"),
    MOMENT(KB_METRIC_MOMENT_R_X, "moment_r_x", "1", 0, M_R, "Pearson r of M_x and Mref_x"),
    MOMENT(KB_METRIC_MOMENT_R_Y, "moment_r_y", "1", 1, M_R, "Pearson r of M_y and Mref_y"),
    MOMENT(KB_METRIC_MOMENT_R_Z, "moment_r_z", "1", 2, M_R, "Pearson r of M_z and Mref_z"),
};

const kb_metric_def *kb_metric_def_of(int id)
{
    return id >= 0 && id < KB_METRIC_COUNT ? &table[id].def : NULL;
}

int kb_metric_find(const char *name)
{
    for (int i = 0; name && i < KB_METRIC_COUNT; i++)
        if (strcmp(table[i].def.name, name) == 0)
            return i;
    return -1;
}

/* ------------------------------------------------------------ evaluation */

/* Running sums of (simulated, reference) pairs; population formulas. */
typedef struct pair_sums {
    double n, sx, sy, sxx, syy, sxy, sdd, ymin, ymax;
} pair_sums;

static void pair_add(pair_sums *p, double x, double y)
{
    if (p->n == 0)
        p->ymin = p->ymax = y;
    p->n += 1;
    p->sx += x;
    p->sy += y;
    p->sxx += x * x;
    p->syy += y * y;
    p->sxy += x * y;
    p->sdd += (x - y) * (x - y);
    p->ymin = fmin(p->ymin, y);
    p->ymax = fmax(p->ymax, y);
}

static void pair_finish(const pair_sums *p, double out[3])
{
    out[M_RMSE] = out[M_NRMSE] = out[M_R] = NAN;
    if (p->n < 2)
        return;
    double mx = p->sx / p->n, my = p->sy / p->n;
    double vx = p->sxx / p->n - mx * mx, vy = p->syy / p->n - my * my;
    double cov = p->sxy / p->n - mx * my;
    out[M_RMSE] = sqrt(p->sdd / p->n);
    if (p->ymax - p->ymin > 0)
        out[M_NRMSE] = 100.0 * out[M_RMSE] / (p->ymax - p->ymin);
    if (vx > 0 && vy > 0)
        out[M_R] = cov / sqrt(vx * vy);
}

void kb_metrics_moment_stats(const double *sim, const double *ref, int n, int stride,
                             double *rmse, double *nrmse_pct, double *r)
{
    pair_sums p = {0};
    for (int i = 0; i < n; i++)
        pair_add(&p, sim[(size_t)i * stride], ref[(size_t)i * stride]);
    double out[3];
    pair_finish(&p, out);
    *rmse = out[M_RMSE];
    *nrmse_pct = out[M_NRMSE];
    *r = out[M_R];
}

/* Moment statistics of one axis over the converged rows. */
static void moment_axis(const kb_step_state *rows, int n, int axis, double out[3])
{
    pair_sums p = {0};
    for (int i = 0; i < n; i++)
        if (rows[i].reason > 0)
            pair_add(&p, rows[i].M[axis], rows[i].Mref[axis]);
    pair_finish(&p, out);
}

static double diff_ml(const kb_step_state *s)
{
    return norm3(s->F_tf_medial) - norm3(s->F_tf_lateral);
}

static void eval_one(const kb_step_state *rows, int n, int last_down, int id, kb_metrics *o)
{
    const metric_row *t = &table[id];
    int end = t->half == H_DOWNWARD ? last_down : n - 1;
    if (t->red == R_MAX || t->red == R_MAXABS) {
        double best = NAN;
        for (int i = 0; i <= end; i++) {
            if (rows[i].reason <= 0)
                continue;
            double v = t->q(&rows[i]);
            if (!isfinite(v))
                continue;
            double key = t->red == R_MAXABS ? fabs(v) : v;
            if (o->row[id] < 0 || key > best) {
                best = key;
                o->row[id] = i;
                o->value[id] = v;
            }
        }
    } else if (t->red == R_CROSSING) {
        int prev = -1;
        for (int i = 0; i <= end && o->row[id] < 0; i++) {
            if (rows[i].reason <= 0)
                continue;
            if (prev >= 0) {
                double da = diff_ml(&rows[prev]), db = diff_ml(&rows[i]);
                if (da > 0 && db <= 0) {
                    double f = da / (da - db);
                    o->value[id] = rows[prev].flexion_deg +
                                   f * (rows[i].flexion_deg - rows[prev].flexion_deg);
                    o->row[id] = i;
                }
            }
            prev = i;
        }
        if (o->row[id] >= 0)
            o->flexion_deg[id] = o->value[id];
        return;
    }
    if (o->row[id] >= 0)
        o->flexion_deg[id] = rows[o->row[id]].flexion_deg;
}

void kb_metrics_compute(const kb_step_state *rows, int n, int with_patella, kb_metrics *o)
{
    for (int id = 0; id < KB_METRIC_COUNT; id++) {
        o->value[id] = o->flexion_deg[id] = NAN;
        o->row[id] = -1;
    }
    o->n_used = 0;
    o->i_max_flexion = -1;
    if (!rows)
        n = 0;
    for (int i = 0; i < n; i++) {
        if (rows[i].reason <= 0)
            continue;
        o->n_used++;
        if (o->i_max_flexion < 0 || rows[i].flexion_deg > rows[o->i_max_flexion].flexion_deg)
            o->i_max_flexion = i;
    }
    /* plain reductions first: R_AT reads the row of another metric */
    for (int id = 0; id < KB_METRIC_COUNT; id++) {
        const metric_row *t = &table[id];
        if (t->red == R_AT || t->red == R_MOMENT || (t->patella && !with_patella))
            continue;
        eval_one(rows, n, o->i_max_flexion, id, o);
    }
    for (int id = 0; id < KB_METRIC_COUNT; id++) {
        const metric_row *t = &table[id];
        if (t->red != R_AT || (t->patella && !with_patella) || o->row[t->at] < 0)
            continue;
        o->row[id] = o->row[t->at];
        o->value[id] = t->q(&rows[o->row[id]]);
        o->flexion_deg[id] = rows[o->row[id]].flexion_deg;
    }
    double ms[3][3];
    for (int k = 0; k < 3; k++)
        moment_axis(rows, n, k, ms[k]);
    for (int id = 0; id < KB_METRIC_COUNT; id++)
        if (table[id].red == R_MOMENT)
            o->value[id] = ms[table[id].axis][table[id].stat];
}
