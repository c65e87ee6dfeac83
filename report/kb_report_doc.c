/* kb_report_doc.c - the report's wording and the summary rows: key results
 * against literature targets (docs/model.md section 9), each with a mark and its
 * source. Shared by the HTML and the PDF so both say the same. */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "kb_cycles.h"
#include "kb_report_internal.h"

const char kb__synthetic_banner[] =
    "synthetic stand-in shaped after published peaks, not measured data. "
    "The comparisons in this report check plausibility only; they are not a validation.";

const char *kb__report_title(const kb__doc *d)
{
    return d->any_synthetic ? "kneebench plausibility report (SYNTHETIC loads)"
                            : "kneebench validation report";
}

const char *kb__metrics_title(const kb__doc *d)
{
    return d->any_synthetic ? "Comparison metrics (not a validation: synthetic loads)"
                            : "Validation metrics";
}

const char *kb__section_title(const kb__doc *d, int section)
{
    switch (section) {
    case KB__SEC_SUMMARY: return "Summary";
    case KB__SEC_MODEL: return "Model and parameters";
    case KB__SEC_LOADS: return "Load data and provenance";
    case KB__SEC_RESULTS: return "Results per cycle";
    case KB__SEC_METRICS: return kb__metrics_title(d);
    case KB__SEC_RIGID: return "Rigid vs deformable insert";
    case KB__SEC_VALIDATION: return "Validation against measured in-vivo forces";
    case KB__SEC_VERIFY: return "Verification";
    case KB__SEC_SOLVER: return "Solver statistics and wall times";
    case KB__SEC_REPRO: return "Reproducibility";
    default: return "";
    }
}

int kb__section_number(const kb__doc *d, int section)
{
    int n = section + 1;
    if (section > KB__SEC_RIGID && !d->has_rigid)
        n--;
    if (section > KB__SEC_VALIDATION && !d->has_validation)
        n--;
    return n;
}

const char *kb__mark_name(int mark)
{
    return mark == KB__MARK_PASS ? "PASS" : mark == KB__MARK_WARN ? "WARN" : "n/a";
}

void kb__run_status(const kb__run *run, char *buf, size_t size)
{
    int planned = run->n_steps + 1;
    if (run->complete && !run->has_incomplete_file && run->m.n == planned) {
        buf[0] = '\0';
        return;
    }
    int n = snprintf(buf, size, "INCOMPLETE: %d of %d steps converged", run->m.n, planned);
    if (n > 0 && (size_t)n < size && run->rows > 0)
        n += snprintf(buf + n, size - (size_t)n, " (steps 0..%d)", run->rows - 1);
    if (n > 0 && (size_t)n < size && run->incomplete_note[0])
        snprintf(buf + n, size - (size_t)n, "; solver: %s", run->incomplete_note);
}

const char *kb__view_title(const char *view)
{
    if (!strcmp(view, "insert")) return "insert contact pressure";
    if (!strcmp(view, "patella")) return "patella contact pressure";
    if (!strcmp(view, "tracking")) return "patella tracking";
    if (!strcmp(view, "overview")) return "knee overview";
    if (!strcmp(view, "vonmises")) return "insert von Mises stress";
    return view;
}

const char *kb__tag_title(const char *tag)
{
    if (!strcmp(tag, "peak_pf")) return "peak PF force";
    if (!strcmp(tag, "peak_tf")) return "peak TF force";
    if (!strcmp(tag, "max_flexion")) return "maximum flexion";
    return tag;
}

/* ------------------------------------------------------------ targets */

static double vnorm(const double v[3]) { return sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]); }

/* Medial and lateral TF force at the first row on the way up where flexion
 * reaches deg (interpolated); 0 when that flexion was not reached. */
static int forces_at_flexion(const kb__run *run, double deg, double *fm, double *fl)
{
    const kb__metrics *m = &run->m;
    int prev = -1;
    for (int i = 0; i <= m->k.i_max_flexion; i++) {
        const kb_step_state *s = &run->steps[i];
        if (s->reason <= 0)
            continue;
        if (s->flexion_deg >= deg) {
            double m1 = vnorm(s->F_tf_medial), l1 = vnorm(s->F_tf_lateral);
            if (prev < 0 || s->flexion_deg == run->steps[prev].flexion_deg) {
                *fm = m1;
                *fl = l1;
            } else {
                const kb_step_state *a = &run->steps[prev];
                double t = (deg - a->flexion_deg) / (s->flexion_deg - a->flexion_deg);
                *fm = vnorm(a->F_tf_medial) + t * (m1 - vnorm(a->F_tf_medial));
                *fl = vnorm(a->F_tf_lateral) + t * (l1 - vnorm(a->F_tf_lateral));
            }
            return 1;
        }
        prev = i;
    }
    return 0;
}

typedef struct rows {
    kb__target *v;
    int n, cap;
    const kb__run *run;
    int partial;
} rows;

static kb__target *row_add(rows *r, const char *quantity, const char *source)
{
    if (r->n >= r->cap)
        return NULL;
    kb__target *t = &r->v[r->n++];
    memset(t, 0, sizeof *t);
    snprintf(t->quantity, sizeof t->quantity, "%s", quantity);
    snprintf(t->cycle, sizeof t->cycle, "%s", r->run->cycle);
    snprintf(t->source, sizeof t->source, "%s", source);
    t->mark = KB__MARK_NA;
    return t;
}

/* Sets the mark from a pass condition, demoted to WARN for an incomplete run
 * (a peak of part of the cycle is not the cycle's peak). */
static void judge(rows *r, kb__target *t, int ok)
{
    t->mark = ok ? KB__MARK_PASS : KB__MARK_WARN;
    if (r->partial) {
        t->mark = KB__MARK_WARN;
        snprintf(t->note, sizeof t->note, "incomplete run: steps 0..%d only", r->run->rows - 1);
    }
}

/* A MEASURED run is one subject at its own body weight and activity: a figure
 * in N from the seed paper (its standardized HIGH100 loads at 100 kg) is not a
 * target for it. The row keeps the values, converted to BW on both sides, and
 * gets no mark. */
static void not_comparable(kb__target *t)
{
    t->mark = KB__MARK_NA;
    snprintf(t->note, sizeof t->note, "measured subject: seed paper is HIGH100 at 100 kg");
}

static const char src_trepczynski[] = "Trepczynski et al. 2012 (in vivo, squat)";
static const char src_kutzner[] = "Kutzner et al. 2017 (in vivo, 42 +- 8 %)";
static const char src_paper[] = "seed paper, HIGH100 knee bend (their implant)";
/* The seed paper's loads: the HIGH100 standardized cycles at 100 kg. */
#define KB__PAPER_BW_N 981.0

int kb__targets_for_run(const kb__run *run, kb__target *out, int cap)
{
    rows r = {out, 0, cap, run, 0};
    const kb__metrics *m = &run->m;
    char st[256];
    kb__run_status(run, st, sizeof st);
    r.partial = st[0] != '\0';
    const int ci = kb_cycle_index(run->cycle);
    const kb_cycle_info *cycle = ci >= 0 ? &kb_cycle_table[ci] : NULL; /* core/kb_cycles.h */
    const int squat = cycle && cycle->has_patella;
    const double bw = run->body_weight_N > 0 ? run->body_weight_N : NAN;
    kb__target *t;

    if (run->with_patella && squat && (t = row_add(&r, "Peak patellofemoral force", src_trepczynski))) {
        if (m->n > 0 && KB__MV(m, PEAK_PF_N) > 0) {
            double v = KB__MV(m, PEAK_PF_N) / bw;
            snprintf(t->value, sizeof t->value, "%.0f N = %.2f BW at %.1f deg", KB__MV(m, PEAK_PF_N), v,
                     KB__MF(m, PEAK_PF_N));
            judge(&r, t, v >= 2.6 && v <= 3.7);
        } else {
            snprintf(t->value, sizeof t->value, "n/a");
        }
        snprintf(t->target, sizeof t->target, "2.6-3.7 BW");
        snprintf(t->criterion, sizeof t->criterion, "inside the in-vivo squat band");
    }
    if (run->with_patella && squat && cycle->paper_peak_pf_N > 0 &&
        (t = row_add(&r, "Peak PF force (seed paper)", src_paper))) {
        double ref = cycle->paper_peak_pf_N, at = cycle->paper_peak_pf_flexion_deg;
        snprintf(t->source, sizeof t->source, "seed paper, HIGH100 %s (their implant)", run->cycle);
        if (m->n > 0 && KB__MV(m, PEAK_PF_N) > 0) {
            if (run->measured) {
                snprintf(t->value, sizeof t->value, "%.0f N = %.2f BW at %.1f deg", KB__MV(m, PEAK_PF_N),
                         KB__MV(m, PEAK_PF_N) / bw, KB__MF(m, PEAK_PF_N));
                not_comparable(t);
            } else {
                snprintf(t->value, sizeof t->value, "%.0f N at %.1f deg", KB__MV(m, PEAK_PF_N), KB__MF(m, PEAK_PF_N));
                judge(&r, t, fabs(KB__MV(m, PEAK_PF_N) - ref) <= 0.25 * ref);
            }
        } else {
            snprintf(t->value, sizeof t->value, "n/a");
        }
        if (run->measured)
            snprintf(t->target, sizeof t->target, "%.0f N = %.2f BW at %.1f deg", ref, ref / KB__PAPER_BW_N, at);
        else
            snprintf(t->target, sizeof t->target, "%.0f N at %.1f deg", ref, at);
        snprintf(t->criterion, sizeof t->criterion, "within +-25 %%");
    }
    if ((t = row_add(&r, "Medial share of the TF force at its peak", src_kutzner))) {
        if (isfinite(KB__MV(m, MEDIAL_SHARE_AT_PEAK_TF_PCT))) {
            snprintf(t->value, sizeof t->value, "%.0f %% (peak %.0f N at %.1f deg)",
                     KB__MV(m, MEDIAL_SHARE_AT_PEAK_TF_PCT), KB__MV(m, PEAK_TF_N), KB__MF(m, PEAK_TF_N));
            judge(&r, t, KB__MV(m, MEDIAL_SHARE_AT_PEAK_TF_PCT) >= 34 && KB__MV(m, MEDIAL_SHARE_AT_PEAK_TF_PCT) <= 50);
        } else {
            snprintf(t->value, sizeof t->value, "n/a");
        }
        snprintf(t->target, sizeof t->target, "42 %%");
        snprintf(t->criterion, sizeof t->criterion, "within one SD: 34-50 %%");
    }
    if (strcmp(run->cycle, "kneebend"))
        return r.n;

    static const double at_deg[3] = {30, 60, 90};
    static const double med_ref[3] = {999, 1310, 1373}, lat_ref[3] = {478, 950, 1700};
    for (int k = 0; k < 3; k++) {
        char q[96];
        snprintf(q, sizeof q, "TF force medial / lateral at %.0f deg", at_deg[k]);
        if (!(t = row_add(&r, q, src_paper)))
            break;
        double fm, fl;
        if (run->measured)
            snprintf(t->target, sizeof t->target, "%.0f / %.0f N = %.2f / %.2f BW", med_ref[k], lat_ref[k],
                     med_ref[k] / KB__PAPER_BW_N, lat_ref[k] / KB__PAPER_BW_N);
        else
            snprintf(t->target, sizeof t->target, "%.0f / %.0f N", med_ref[k], lat_ref[k]);
        snprintf(t->criterion, sizeof t->criterion, "same dominant compartment (%s)",
                 med_ref[k] > lat_ref[k] ? "medial" : "lateral");
        if (forces_at_flexion(run, at_deg[k], &fm, &fl)) {
            if (run->measured) {
                snprintf(t->value, sizeof t->value, "%.0f / %.0f N = %.2f / %.2f BW", fm, fl, fm / bw, fl / bw);
                not_comparable(t);
            } else {
                snprintf(t->value, sizeof t->value, "%.0f / %.0f N", fm, fl);
                judge(&r, t, (fm > fl) == (med_ref[k] > lat_ref[k]));
            }
        } else {
            snprintf(t->value, sizeof t->value, "not reached");
        }
    }
    if ((t = row_add(&r, "Flexion where medial = lateral TF force", src_paper))) {
        snprintf(t->target, sizeof t->target, "75 deg (varus-valgus moment changes sign)");
        snprintf(t->criterion, sizeof t->criterion, "within +-15 deg");
        if (isfinite(KB__MV(m, ML_EQUAL_FLEXION_DEG))) {
            snprintf(t->value, sizeof t->value, "%.1f deg", KB__MV(m, ML_EQUAL_FLEXION_DEG));
            judge(&r, t, fabs(KB__MV(m, ML_EQUAL_FLEXION_DEG) - 75.0) <= 15.0);
        } else {
            snprintf(t->value, sizeof t->value, "no crossing%s", r.partial ? " (not reached)" : "");
            if (!r.partial)
                t->mark = KB__MARK_WARN;
        }
    }
    if ((t = row_add(&r, "Maximum femoral AP translation (flexion axis)", src_paper))) {
        snprintf(t->target, sizeof t->target, "16 mm at 98.1 deg");
        snprintf(t->criterion, sizeof t->criterion, "within +-50 %%");
        if (isfinite(KB__MV(m, MAX_AP_FLEXION_AXIS_MM))) {
            snprintf(t->value, sizeof t->value, "%.1f mm at %.1f deg",
                     KB__MV(m, MAX_AP_FLEXION_AXIS_MM), KB__MF(m, MAX_AP_FLEXION_AXIS_MM));
            judge(&r, t, fabs(KB__MV(m, MAX_AP_FLEXION_AXIS_MM) - 16.0) <= 8.0);
        } else {
            snprintf(t->value, sizeof t->value, "n/a");
        }
    }
    if ((t = row_add(&r, "Maximum tibial rotation", src_paper))) {
        snprintf(t->target, sizeof t->target, "8 deg at 93.6 deg");
        snprintf(t->criterion, sizeof t->criterion, "|value| within +-50 %%");
        if (isfinite(KB__MV(m, MAX_TIBIAL_ROTATION_DEG))) {
            snprintf(t->value, sizeof t->value, "%.1f deg at %.1f deg", KB__MV(m, MAX_TIBIAL_ROTATION_DEG),
                     KB__MF(m, MAX_TIBIAL_ROTATION_DEG));
            judge(&r, t, fabs(fabs(KB__MV(m, MAX_TIBIAL_ROTATION_DEG)) - 8.0) <= 4.0);
        } else {
            snprintf(t->value, sizeof t->value, "n/a");
        }
    }
    if (!run->with_patella)
        return r.n;
    /* the seed paper's patellar peaks are responses to flexing: compared with
     * the change from the loaded extension pose, not with the seated pose */
    static const struct {
        const char *q, *unit;
        double lo, hi;
        int id;
    } pat[3] = {{"Peak |patellar spin change|, flexing", "deg", 3.64, 5.26,
                 KB_METRIC_PEAK_PATELLA_SPIN_CHANGE_DEG},
                {"Peak |patellar tilt change|, flexing", "deg", 3.35, 3.68,
                 KB_METRIC_PEAK_PATELLA_TILT_CHANGE_DEG},
                {"Peak |patellar shift change|, flexing", "mm", 0.27, 0.75,
                 KB_METRIC_PEAK_PATELLA_SHIFT_CHANGE_MM}};
    for (int k = 0; k < 3; k++) {
        if (!(t = row_add(&r, pat[k].q, "seed paper, patella sweep (their implant)")))
            break;
        snprintf(t->target, sizeof t->target, "%.2f-%.2f %s", pat[k].lo, pat[k].hi, pat[k].unit);
        snprintf(t->criterion, sizeof t->criterion, "within half to 1.5 times the sweep range");
        double v = fabs(m->k.value[pat[k].id]);
        if (isfinite(v)) {
            snprintf(t->value, sizeof t->value, "%.2f %s at %.1f deg", v, pat[k].unit,
                     m->k.flexion_deg[pat[k].id]);
            judge(&r, t, v >= 0.5 * pat[k].lo && v <= 1.5 * pat[k].hi);
        } else {
            snprintf(t->value, sizeof t->value, "n/a");
        }
    }
    return r.n;
}

/* ------------------------------------------------------------ shared strings */

const char kb__not_rendered[] =
    "Not rendered: this run has no render/manifest.csv (it was run with --no-render, or "
    "'kneebench render RUN_DIR' has not been run).";

const char kb__verify_missing[] =
    "Verify was not run for this job: there is no verify.csv (write one with "
    "'kneebench verify --out DIR').";

const char *kb__summary_intro(const kb__doc *d)
{
    if (d->all_synthetic)
        return "Key results against literature targets. The loads are SYNTHETIC stand-ins, so "
               "these marks say whether the machinery gives plausible numbers; they are not a "
               "validation. Values from the seed paper are for its implant, not this design.";
    if (d->any_synthetic)
        return "Key results against literature targets. Some runs use SYNTHETIC loads: their "
               "marks check plausibility only, not validity. Values from the seed paper are for "
               "its implant, not this design.";
    return "Key results against literature targets (in-vivo measurements and the seed paper). "
           "Values from the seed paper are for its implant, not this design: a WARN asks for a "
           "look, not a verdict.";
}

const char *kb__metrics_intro(const kb__doc *d)
{
    if (d->any_synthetic)
        return "Simulated tibial moments against the reference moments of the load file: RMSE, "
               "RMSE as a percentage of the reference range (nRMSE) and Pearson's r, per axis, "
               "over the converged steps. For SYNTHETIC loads the reference moments are made up "
               "from published shapes: these numbers test the pipeline and are NOT a validation.";
    return "Simulated tibial moments against the moments measured with the instrumented tibial "
           "tray (the validation of the model, as in the seed paper's Fig. 5): RMSE, RMSE as a "
           "percentage of the reference range (nRMSE) and Pearson's r, per axis, over the "
           "converged steps.";
}

void kb__mark_counts(const kb__doc *d, char *buf, size_t size)
{
    int c[3] = {0, 0, 0};
    for (int i = 0; i < d->n_targets; i++)
        c[d->targets[i].mark + 1]++;
    snprintf(buf, size, "%d PASS, %d WARN, %d n/a%s", c[2], c[1], c[0],
             d->any_synthetic ? " (plausibility marks on synthetic loads)" : "");
}

void kb__verify_summary(const kb_report *r, char *buf, size_t size)
{
    int judged = 0, passed = 0;
    for (int i = 0; i < r->n_verify; i++) {
        judged += r->verify[i].judged;
        passed += r->verify[i].judged && r->verify[i].passed;
    }
    snprintf(buf, size, "%d of %d judged checks passed; %d reported only", passed, judged,
             r->n_verify - judged);
}

const char *kb__moment_reference(const kb__run *run)
{
    return run->synthetic ? "SYNTHETIC load file: invented moment shapes, not a validation"
                          : "moments measured with the instrumented tray";
}

const char *kb__load_kind(const kb__run *run)
{
    return run->synthetic ? "SYNTHETIC stand-in" : "measured";
}

const char *kb__model_kind(const kb__run *run)
{
    return run->with_patella ? "with patella" : "no-patella model";
}

void kb__run_rerun(const kb__run *run, char *buf, size_t size)
{
    if (!strcmp(run->study_name, "default"))
        snprintf(buf, size, "kneebench run --cycle %s", run->cycle);
    else
        snprintf(buf, size, "kneebench run %s.yaml --cycle %s", run->study_name, run->cycle);
}

void kb__flexion_range(const kb__run *run, char *buf, size_t size)
{
    if (run->m.n == 0)
        snprintf(buf, size, "n/a");
    else
        snprintf(buf, size, "%.1f .. %.1f deg", run->m.min_flexion, KB__MV(&run->m, MAX_FLEXION_DEG));
}

void kb__run_reasons(const kb__run *run, char *buf, size_t size)
{
    static const int order[5] = {1, 0, -1, -2, -3};
    size_t len = 0;
    buf[0] = '\0';
    for (int k = 0; k < 5; k++) {
        int c = run->m.reason_count[order[k] + 3];
        if (!c)
            continue;
        int n = snprintf(buf + len, size - len, "%s%d %s", len ? ", " : "", c,
                         kb_step_reason_name(order[k]));
        if (n < 0 || (size_t)n >= size - len)
            break;
        len += (size_t)n;
    }
    if (!len)
        snprintf(buf, size, "no steps");
}

int kb__run_key_values(const kb__run *run, kb__kv *kv, int cap)
{
    const kb__metrics *m = &run->m;
    int n = 0;
    char a[64], b[64];
#define KV(NAME, ...)                                                        \
    do {                                                                     \
        if (n < cap) {                                                       \
            snprintf(kv[n].name, sizeof kv[n].name, "%s", NAME);             \
            snprintf(kv[n].value, sizeof kv[n].value, __VA_ARGS__);          \
            n++;                                                             \
        }                                                                    \
    } while (0)
    if (run->with_patella) {
        kb__fmt(a, sizeof a, KB__MV(m, PEAK_PF_N) > 0 ? KB__MV(m, PEAK_PF_N) : NAN, 0, "N");
        kb__fmt(b, sizeof b, KB__MV(m, PEAK_PF_N) > 0 ? KB__MV(m, PEAK_PF_N) / run->body_weight_N : NAN, 2, "BW");
        KV("peak patellofemoral force", "%s = %s at %.1f deg", a, b, KB__MF(m, PEAK_PF_N));
    }
    kb__fmt(a, sizeof a, KB__MV(m, PEAK_TF_N) > 0 ? KB__MV(m, PEAK_TF_N) : NAN, 0, "N");
    kb__fmt(b, sizeof b, KB__MV(m, MEDIAL_SHARE_AT_PEAK_TF_PCT), 0, "% medial");
    KV("peak tibiofemoral force", "%s at %.1f deg (%s)", a, KB__MF(m, PEAK_TF_N), b);
    kb__fmt(a, sizeof a, KB__MV(m, MAX_AP_FLEXION_AXIS_MM), 1, "mm");
    KV("max femoral AP translation (flexion axis, + posterior)", "%s at %.1f deg", a,
       KB__MF(m, MAX_AP_FLEXION_AXIS_MM));
    kb__fmt(a, sizeof a, KB__MV(m, MAX_ROLLBACK_MEDIAL_MM), 1, "mm");
    kb__fmt(b, sizeof b, KB__MV(m, MAX_ROLLBACK_LATERAL_MM), 1, "mm");
    KV("max rollback of the lowest condyle points (medial / lateral)", "%s / %s", a, b);
    kb__fmt(a, sizeof a, KB__MV(m, MAX_TIBIAL_ROTATION_DEG), 1, "deg");
    KV("max tibial rotation", "%s at %.1f deg", a, KB__MF(m, MAX_TIBIAL_ROTATION_DEG));
    kb__fmt(a, sizeof a, KB__MV(m, ML_EQUAL_FLEXION_DEG), 1, "deg");
    KV("medial = lateral TF force at", "%s", a);
    KV("max contact area (medial / lateral / PF)", "%.0f / %.0f / %.0f mm²", m->max_area[0],
       m->max_area[1], m->max_area[2]);
    KV("max peak pressure (medial / lateral / PF)", "%.1f / %.1f / %.1f MPa", m->max_pmax[0],
       m->max_pmax[1], m->max_pmax[2]);
    if (run->with_patella)
        KV("max patellar tendon / quadriceps force", "%.0f / %.0f N", m->max_tendon_N,
           m->max_quadriceps_N);
    if (run->with_patella) {
        char c[48], d[48];
        kb__fmt(a, sizeof a, KB__MV(m, PEAK_PATELLA_FLEXION_CHANGE_DEG), 1, "deg");
        kb__fmt(b, sizeof b, KB__MV(m, PEAK_PATELLA_SPIN_CHANGE_DEG), 2, "deg");
        kb__fmt(c, sizeof c, KB__MV(m, PEAK_PATELLA_TILT_CHANGE_DEG), 2, "deg");
        kb__fmt(d, sizeof d, KB__MV(m, PEAK_PATELLA_SHIFT_CHANGE_MM), 2, "mm");
        KV("patellar flexion / spin / tilt / shift, peak change from the loaded extension pose "
           "(flexing)", "%s / %s / %s / %s", a, b, c, d);
        kb__fmt(a, sizeof a, KB__MV(m, PEAK_PATELLA_FLEXION_DEG), 1, "deg");
        kb__fmt(b, sizeof b, KB__MV(m, PEAK_PATELLA_SPIN_DEG), 2, "deg");
        kb__fmt(c, sizeof c, KB__MV(m, PEAK_PATELLA_TILT_DEG), 2, "deg");
        kb__fmt(d, sizeof d, KB__MV(m, PEAK_PATELLA_SHIFT_MM), 2, "mm");
        KV("patellar flexion / spin / tilt / shift, peak from the neutral pose (flexing)",
           "%s / %s / %s / %s", a, b, c, d);
    }
    KV("max MCL / LCL force", "%.0f / %.0f N", m->max_mcl_N, m->max_lcl_N);
    if (run->insert_elements > 0) {
        kb__fmt(a, sizeof a, run->peak_von_mises_MPa, 1, "MPa");
        kb__fmt(b, sizeof b, run->max_eqps, 4, NULL);
        KV("deformable insert: peak von Mises stress / largest plastic strain", "%s / %s (%zu elements)",
           a, b, run->insert_elements);
    }
#undef KV
    return n;
}

void kb__run_list(const kb_report *r, int studies, char *buf, size_t size)
{
    size_t len = 0;
    buf[0] = '\0';
    for (int i = 0; i < r->n_runs; i++) {
        const char *s = studies ? r->runs[i]->study_name : r->runs[i]->cycle;
        int seen = 0;
        for (int k = 0; k < i && studies; k++)
            seen |= !strcmp(r->runs[k]->study_name, s);
        if (seen)
            continue;
        int n = snprintf(buf + len, size - len, "%s%s", len ? ", " : "", s);
        if (n < 0 || (size_t)n >= size - len)
            break;
        len += (size_t)n;
    }
}
