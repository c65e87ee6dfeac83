/* kb_report_compare.c - a deformable run against its rigid baseline (the
 * same study and cycle solved with the rigid PE insert): finding and
 * checking the baseline, the differences the paper reports (moment curves,
 * peak PF force) plus contact areas and pressures, and the rows both
 * writers print. The baseline is read like any run (kb__run_load); a
 * missing or mismatched one is a reason printed in the report, not an
 * error. */
#define _POSIX_C_SOURCE 200809L
#include <math.h>
#include <stdio.h>
#include <string.h>
#include <sys/stat.h>

#include "kb_report_internal.h"
#include "kb_util.h"

static double vnorm(const double v[3]) { return sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]); }

static int has_state(const char *dir)
{
    char path[KB_REPORT_PATH_MAX + 340];
    struct stat st;
    snprintf(path, sizeof path, "%s/state.h5", dir);
    return stat(path, &st) == 0 && S_ISREG(st.st_mode);
}

/* ------------------------------------------------------------ numbers */

static int judge(double value, double limit, int partial)
{
    if (!isfinite(value))
        return KB__MARK_NA;
    return partial || fabs(value) > limit ? KB__MARK_WARN : KB__MARK_PASS;
}

static double pct_change(double rigid, double deformable)
{
    return rigid > 0 ? 100.0 * (deformable - rigid) / rigid : NAN;
}

void kb__compare_compute(const kb_step_state *rg, const kb_step_state *df, int n, int n_planned,
                         int with_patella, kb__compare *c)
{
    double lo[3], hi[3], dlo[3], dhi[3], sdd[3] = {0, 0, 0}, maxd[3] = {0, 0, 0};
    double pf_r = 0, pf_d = 0;
    int used = 0;
    for (int k = 0; k < 3; k++) {
        lo[k] = dlo[k] = INFINITY;
        hi[k] = dhi[k] = -INFINITY;
        c->area_rigid[k] = c->area_deformable[k] = 0.0;
        c->pmax_rigid[k] = c->pmax_deformable[k] = 0.0;
    }
    for (int i = 0; i < n; i++) {
        const kb_step_state *a = &rg[i], *b = &df[i];
        if (a->reason <= 0 || b->reason <= 0)
            continue;
        used++;
        for (int k = 0; k < 3; k++) {
            double d = b->M[k] - a->M[k];
            sdd[k] += d * d;
            maxd[k] = fmax(maxd[k], fabs(d));
            lo[k] = fmin(lo[k], a->M[k]);
            hi[k] = fmax(hi[k], a->M[k]);
            dlo[k] = fmin(dlo[k], b->M[k]);
            dhi[k] = fmax(dhi[k], b->M[k]);
            c->area_rigid[k] = fmax(c->area_rigid[k], a->area_mm2[k]);
            c->area_deformable[k] = fmax(c->area_deformable[k], b->area_mm2[k]);
            c->pmax_rigid[k] = fmax(c->pmax_rigid[k], a->p_max_MPa[k]);
            c->pmax_deformable[k] = fmax(c->pmax_deformable[k], b->p_max_MPa[k]);
        }
        pf_r = fmax(pf_r, vnorm(a->F_pf));
        pf_d = fmax(pf_d, vnorm(b->F_pf));
    }
    c->n_compared = used;
    c->n_planned = n_planned;
    const int partial = used < n_planned;
    for (int k = 0; k < 3; k++) {
        double range = hi[k] - lo[k];
        c->range_Nm[k] = used > 0 ? range : NAN;
        c->range_deformable_Nm[k] = used > 0 ? dhi[k] - dlo[k] : NAN;
        c->rms_pct[k] = used > 0 && range > 0 ? 100.0 * sqrt(sdd[k] / used) / range : NAN;
        c->max_pct[k] = used > 0 && range > 0 ? 100.0 * maxd[k] / range : NAN;
        c->moment_mark[k] = judge(c->max_pct[k], KB__RIGID_MOMENT_PCT, partial);
        if (used == 0) {
            c->area_rigid[k] = c->area_deformable[k] = NAN;
            c->pmax_rigid[k] = c->pmax_deformable[k] = NAN;
        }
        c->area_pct[k] = pct_change(c->area_rigid[k], c->area_deformable[k]);
        c->pmax_pct[k] = pct_change(c->pmax_rigid[k], c->pmax_deformable[k]);
    }
    c->pf_rigid_N = c->pf_deformable_N = c->pf_diff_N = NAN;
    if (with_patella && used > 0) {
        c->pf_rigid_N = pf_r;
        c->pf_deformable_N = pf_d;
        c->pf_diff_N = pf_d - pf_r;
    }
    c->pf_mark = judge(c->pf_diff_N, KB__RIGID_PF_N, partial);
}

/* ------------------------------------------------------------ the baseline */

/* The run directory's name and its parent ("." for a bare name). */
static void split_dir(const char *dir, char *parent, size_t psize, char *base, size_t bsize)
{
    char tmp[KB_REPORT_PATH_MAX];
    snprintf(tmp, sizeof tmp, "%s", dir);
    size_t L = strlen(tmp);
    while (L > 1 && tmp[L - 1] == '/')
        tmp[--L] = '\0';
    char *slash = strrchr(tmp, '/');
    if (!slash) {
        snprintf(parent, psize, ".");
        snprintf(base, bsize, "%s", tmp);
    } else {
        snprintf(base, bsize, "%s", slash + 1);
        if (slash == tmp)
            snprintf(parent, psize, "/");
        else {
            *slash = '\0';
            snprintf(parent, psize, "%s", tmp);
        }
    }
}

static void hex16(uint64_t v, char buf[17]) { snprintf(buf, 17, "%016llx", (unsigned long long)v); }

/* Why the loaded baseline cannot be compared with run, or "" when it can. */
static void mismatch(const kb__run *run, const kb__run *rigid, char *why, size_t size)
{
    why[0] = '\0';
    if (rigid->insert_elements > 0)
        snprintf(why, size,
                 "the baseline %s is itself a deformable run (insert volume of %zu elements); "
                 "expected the rigid solution of the same study",
                 rigid->dir, rigid->insert_elements);
    else if (strcmp(rigid->cycle, run->cycle))
        snprintf(why, size,
                 "the baseline %s is of cycle '%s', this run of cycle '%s': the curves cannot be "
                 "compared",
                 rigid->dir, rigid->cycle, run->cycle);
    else if (rigid->n_steps != run->n_steps)
        snprintf(why, size,
                 "the baseline %s has %d planned steps, this run %d: the curves cannot be "
                 "compared step by step (solve both with the same loads.steps)",
                 rigid->dir, rigid->n_steps, run->n_steps);
    else if (rigid->load_hash != run->load_hash) {
        char a[17], b[17];
        hex16(rigid->load_hash, a);
        hex16(run->load_hash, b);
        snprintf(why, size,
                 "the baseline %s was solved with other loads (load hash %s, this run %s)",
                 rigid->dir, a, b);
    }
}

int kb__compare_load(const kb__run *run, const char *rigid_dir, kb__compare **out, kb_error *err)
{
    *out = NULL;
    const int given = rigid_dir && rigid_dir[0];
    if (run->insert_elements == 0 && !given)
        return KB_OK;
    kb__compare *c = kb_calloc(1, sizeof *c);
    KB_CHECK(err, c != NULL, KB_EFAIL, "report: out of memory");
    c->status = KB__CMP_ABSENT;
    c->n_planned = run->n_steps + 1;
    *out = c;
    if (run->insert_elements == 0) {
        snprintf(c->why, sizeof c->why,
                 "%s is a rigid run (its state has no insert volume): there is no deformable "
                 "solution to compare with the rigid baseline %s",
                 run->dir, rigid_dir);
        snprintf(c->rigid_dir, sizeof c->rigid_dir, "%s", rigid_dir);
        return KB_OK;
    }
    char parent[KB_REPORT_PATH_MAX], base[256], cand[KB_REPORT_PATH_MAX + 300];
    split_dir(run->dir, parent, sizeof parent, base, sizeof base);
    if (given) {
        char by_name[KB_REPORT_PATH_MAX + 300], by_cycle[KB_REPORT_PATH_MAX + 300];
        snprintf(by_name, sizeof by_name, "%s/%s", rigid_dir, base);
        snprintf(by_cycle, sizeof by_cycle, "%s/%s", rigid_dir, run->cycle);
        if (has_state(rigid_dir))
            snprintf(cand, sizeof cand, "%s", rigid_dir);
        else if (has_state(by_name))
            snprintf(cand, sizeof cand, "%s", by_name);
        else if (has_state(by_cycle))
            snprintf(cand, sizeof cand, "%s", by_cycle);
        else {
            snprintf(c->rigid_dir, sizeof c->rigid_dir, "%s", rigid_dir);
            snprintf(c->why, sizeof c->why,
                     "no rigid baseline for cycle %s in %s: none of %s/state.h5, %s/state.h5 "
                     "exists",
                     run->cycle, rigid_dir, rigid_dir, by_name);
            return KB_OK;
        }
    } else {
        char by_cycle[KB_REPORT_PATH_MAX + 300];
        snprintf(cand, sizeof cand, "%s/rigid/%s", parent, base);
        snprintf(by_cycle, sizeof by_cycle, "%s/rigid/%s", parent, run->cycle);
        if (!has_state(cand) && has_state(by_cycle))
            snprintf(cand, sizeof cand, "%s", by_cycle);
        if (!has_state(cand)) {
            snprintf(c->rigid_dir, sizeof c->rigid_dir, "%s", cand);
            snprintf(c->why, sizeof c->why,
                     "no rigid baseline: %s/state.h5 does not exist ('kneebench run' of a "
                     "deformable study writes the rigid solution there; or give "
                     "'kneebench report DIR --rigid RIGID_DIR')",
                     cand);
            return KB_OK;
        }
    }
    snprintf(c->rigid_dir, sizeof c->rigid_dir, "%s", cand);
    kb_error local = {0};
    if (kb__run_load(cand, &c->rigid, &local) != KB_OK) {
        snprintf(c->why, sizeof c->why, "cannot read the rigid baseline: %s", local.message);
        return KB_OK;
    }
    mismatch(run, c->rigid, c->why, sizeof c->why);
    int n = run->rows < c->rigid->rows ? run->rows : c->rigid->rows;
    if (!c->why[0]) {
        kb__compare_compute(c->rigid->steps, run->steps, n, run->n_steps + 1, run->with_patella, c);
        if (c->n_compared == 0)
            snprintf(c->why, sizeof c->why,
                     "no step converged in both the run and its rigid baseline %s", cand);
    }
    if (c->why[0]) {
        kb__run_free(&c->rigid);
        return KB_OK;
    }
    c->status = KB__CMP_OK;
    return KB_OK;
}

void kb__compare_free(kb__compare **c)
{
    if (!c || !*c)
        return;
    kb__run_free(&(*c)->rigid);
    kb_free(*c);
    *c = NULL;
}

/* ------------------------------------------------------------ wording */

const char kb__compare_synthetic_note[] =
    "The loads are SYNTHETIC stand-ins: this is a model-to-model comparison (the rigid against "
    "the deformable insert under the same made-up loads), not a validation.";

const char *kb__compare_intro(void)
{
    return "The same study and load cycle solved twice: with the rigid PE insert of the "
           "elastic-foundation contact model (the baseline) and with the deformable "
           "finite-element insert (solver.mode: deformable). Moment differences are the RMS and "
           "the largest pointwise difference of the tibial moment curves, in % of the rigid "
           "curve's range, over the steps where both runs converged; peaks are over the same "
           "steps. The marks use the paper's rigid-vs-deformable agreement as the criterion: its "
           "rigid PE changed the moment curves by < 4 % and the peak PF force by 42 N against "
           "the deformable insert (seed paper; docs/model.md section 7). PASS: within that agreement; "
           "WARN: outside it, or an incomplete run (a reason to look, not a verdict); n/a: "
           "reported only (the paper gives no figure).";
}

void kb__compare_extent(const kb__compare *c, char *buf, size_t size)
{
    if (c->n_compared == c->n_planned)
        snprintf(buf, size, "%d of %d steps compared (both runs converged at every step)",
                 c->n_compared, c->n_planned);
    else
        snprintf(buf, size,
                 "%d of %d steps compared (the steps where both runs converged; an incomplete "
                 "comparison is never a PASS)",
                 c->n_compared, c->n_planned);
}

static kb__compare_row *row_add(kb__compare_row *rows, int *n, int cap, const char *quantity)
{
    if (*n >= cap)
        return NULL;
    kb__compare_row *r = &rows[(*n)++];
    memset(r, 0, sizeof *r);
    snprintf(r->quantity, sizeof r->quantity, "%s", quantity);
    r->mark = KB__MARK_NA;
    return r;
}

static void fmt_signed(char *buf, size_t size, double v, int decimals, const char *unit)
{
    if (!isfinite(v)) {
        snprintf(buf, size, "n/a");
        return;
    }
    if (fabs(v) < 0.5 * pow(10.0, -decimals))
        v = 0.0;
    snprintf(buf, size, "%+.*f %s", decimals, v, unit);
}

int kb__compare_rows(const kb__compare *c, const kb__run *def, kb__compare_row *rows, int cap)
{
    int n = 0;
    kb__compare_row *r;
    static const char *const mq[3] = {"Mx moment curve (sagittal)", "My moment curve (frontal)",
                                      "Mz moment curve (axial)"};
    char a[32], b[32];
    for (int k = 0; k < 3; k++) {
        if (!(r = row_add(rows, &n, cap, mq[k])))
            return n;
        kb__fmt(a, sizeof a, c->range_Nm[k], 2, "Nm");
        snprintf(r->rigid, sizeof r->rigid, "range %s", a);
        kb__fmt(a, sizeof a, c->range_deformable_Nm[k], 2, "Nm");
        snprintf(r->deformable, sizeof r->deformable, "range %s", a);
        kb__fmt(a, sizeof a, c->rms_pct[k], 2, "%");
        kb__fmt(b, sizeof b, c->max_pct[k], 2, "%");
        snprintf(r->difference, sizeof r->difference, "RMS %s, max %s of the rigid range", a, b);
        snprintf(r->criterion, sizeof r->criterion,
                 "max <= %.0f %% of the range (paper: < 4 %%)", KB__RIGID_MOMENT_PCT);
        r->mark = c->moment_mark[k];
    }
    if (def->with_patella && (r = row_add(rows, &n, cap, "Peak PF force"))) {
        kb__fmt(r->rigid, sizeof r->rigid, c->pf_rigid_N, 0, "N");
        kb__fmt(r->deformable, sizeof r->deformable, c->pf_deformable_N, 0, "N");
        fmt_signed(r->difference, sizeof r->difference, c->pf_diff_N, 0, "N");
        snprintf(r->criterion, sizeof r->criterion, "|difference| <= %.0f N (paper: 42 N)",
                 KB__RIGID_PF_N);
        r->mark = c->pf_mark;
    }
    static const char *const comp[3] = {"medial", "lateral", "patellofemoral"};
    const int nc = def->with_patella ? 3 : 2;
    for (int k = 0; k < nc; k++) {
        char q[96];
        snprintf(q, sizeof q, "Contact area, %s (peak)", comp[k]);
        if (!(r = row_add(rows, &n, cap, q)))
            return n;
        kb__fmt(r->rigid, sizeof r->rigid, c->area_rigid[k], 0, "mm²");
        kb__fmt(r->deformable, sizeof r->deformable, c->area_deformable[k], 0, "mm²");
        fmt_signed(r->difference, sizeof r->difference, c->area_pct[k], 1, "%");
        snprintf(r->criterion, sizeof r->criterion, "reported (no figure in the paper)");
    }
    for (int k = 0; k < nc; k++) {
        char q[96];
        snprintf(q, sizeof q, "Peak contact pressure, %s", comp[k]);
        if (!(r = row_add(rows, &n, cap, q)))
            return n;
        kb__fmt(r->rigid, sizeof r->rigid, c->pmax_rigid[k], 1, "MPa");
        kb__fmt(r->deformable, sizeof r->deformable, c->pmax_deformable[k], 1, "MPa");
        fmt_signed(r->difference, sizeof r->difference, c->pmax_pct[k], 1, "%");
        snprintf(r->criterion, sizeof r->criterion, "reported (no figure in the paper)");
    }
    if ((r = row_add(rows, &n, cap, "Peak von Mises stress in the insert"))) {
        snprintf(r->rigid, sizeof r->rigid, "-");
        kb__fmt(a, sizeof a, def->peak_von_mises_MPa, 1, "MPa");
        kb__fmt(b, sizeof b, def->peak_von_mises_flexion, 1, "deg");
        if (isfinite(def->peak_von_mises_MPa))
            snprintf(r->deformable, sizeof r->deformable, "%s at %s", a, b);
        else
            snprintf(r->deformable, sizeof r->deformable, "%s", a);
        snprintf(r->difference, sizeof r->difference, "-");
        snprintf(r->criterion, sizeof r->criterion, "reported (deformable run, per-face fields)");
    }
    if ((r = row_add(rows, &n, cap, "Largest equivalent plastic strain"))) {
        snprintf(r->rigid, sizeof r->rigid, "-");
        kb__fmt(a, sizeof a, def->max_eqps, 4, NULL);
        kb__fmt(b, sizeof b, def->max_eqps_flexion, 1, "deg");
        if (isfinite(def->max_eqps) && def->max_eqps > 0)
            snprintf(r->deformable, sizeof r->deformable, "%s at %s", a, b);
        else
            snprintf(r->deformable, sizeof r->deformable, "%s", a);
        snprintf(r->difference, sizeof r->difference, "-");
        snprintf(r->criterion, sizeof r->criterion, "reported (0: the insert did not yield)");
    }
    return n;
}
