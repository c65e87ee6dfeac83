/* kb_report_html.c - report.html: builds the template context from the
 * report's data and fills templates/report.html with it. This file writes no
 * markup of its own: every tag comes from the template. */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "kb_report_internal.h"
#include "kb_util.h"

static void hex16(uint64_t v, char buf[17]) { snprintf(buf, 17, "%016llx", (unsigned long long)v); }

static const char *mark_class(int mark)
{
    return mark == KB__MARK_PASS ? "pass" : mark == KB__MARK_WARN ? "warn" : "na";
}

static void fill_run(const kb__doc *d, int ri, kb__tpl *c, int *figure_no)
{
    const kb__run *run = d->r->runs[ri];
    const kb__metrics *m = &run->m;
    char buf[512], st[256], hash[17];
    kb__run_status(run, st, sizeof st);
    kb__tpl_set(c, "id", run->id);
    kb__tpl_setf(c, "index", "%d", ri + 1);
    kb__tpl_set(c, "cycle", run->cycle);
    kb__tpl_set(c, "dir", run->dir);
    kb__tpl_set(c, "study_name", run->study_name);
    kb__tpl_set(c, "status", st[0] ? st : "complete");
    kb__tpl_flag(c, "incomplete_run", st[0] != '\0');
    kb__tpl_flag(c, "synthetic_run", run->synthetic);
    kb__tpl_set(c, "synthetic_class", run->synthetic ? "synthetic" : "measured");
    kb__tpl_set(c, "load_source", run->load_source);
    hex16(run->load_hash, hash);
    kb__tpl_set(c, "load_hash", hash);
    hex16(run->study_hash, hash);
    kb__tpl_set(c, "study_hash", hash);
    kb__tpl_set(c, "load_kind", kb__load_kind(run));
    kb__tpl_set(c, "model_kind", kb__model_kind(run));
    kb__tpl_setf(c, "body_weight", "%.1f N", run->body_weight_N);
    kb__tpl_setf(c, "planned_steps", "%d", run->n_steps + 1);
    kb__tpl_setf(c, "converged_steps", "%d", m->n);
    kb__flexion_range(run, buf, sizeof buf);
    kb__tpl_set(c, "flexion_range", buf);
    kb__tpl_set(c, "program_version", run->program_version);
    kb__tpl_set(c, "git_revision", run->git_revision);
    kb__run_rerun(run, buf, sizeof buf);
    kb__tpl_set(c, "rerun", buf);

    kb__kv kv[16];
    int nkv = kb__run_key_values(run, kv, 16);
    kb__tpl_section(c, "key_values");
    for (int i = 0; i < nkv; i++) {
        kb__tpl *it = kb__tpl_add(c, "key_values");
        if (!it)
            return;
        kb__tpl_set(it, "name", kv[i].name);
        kb__tpl_set(it, "value", kv[i].value);
    }

    kb__tpl_section(c, "plots");
    for (int i = 0; i < d->n_plots[ri]; i++) {
        const kb__plot_file *p = &d->plots[ri][i];
        kb__tpl *it = kb__tpl_add(c, "plots");
        if (!it)
            return;
        kb__tpl_set(it, "src", p->rel);
        kb__tpl_set(it, "caption", p->caption);
        kb__tpl_setf(it, "width", "%d", p->width);
        kb__tpl_setf(it, "height", "%d", p->height);
        kb__tpl_setf(it, "number", "%d", ++*figure_no);
    }

    kb__tpl_flag(c, "rendered", run->manifest_present);
    kb__tpl_set(c, "not_rendered", kb__not_rendered);
    kb__tpl_section(c, "videos");
    kb__tpl_section(c, "keyframes");
    for (int i = 0; i < run->n_media; i++) {
        const kb__media *md = &run->media[i];
        kb__tpl *it = kb__tpl_add(c, md->is_video ? "videos" : "keyframes");
        if (!it)
            return;
        kb__tpl_set(it, "src", md->rel);
        kb__tpl_set(it, "mime", md->mime);
        kb__tpl_set(it, "view", md->view);
        kb__tpl_set(it, "view_title", kb__view_title(md->view));
        kb__tpl_set(it, "tag_title", md->tag[0] ? kb__tag_title(md->tag) : "frame");
        kb__tpl_setf(it, "step", "%d", md->step);
        kb__fmt(buf, sizeof buf, md->flexion_deg, 1, "deg flexion");
        kb__tpl_set(it, "flexion", buf);
        kb__tpl_set(it, "codec", !strcmp(md->mime, "video/webm") ? "VP8 WebM" : "H.264 MP4");
        if (md->is_video) {
            /* poster: the view's key frame at maximum flexion, else its first */
            const kb__media *poster = NULL;
            for (int k = 0; k < run->n_media; k++) {
                const kb__media *o = &run->media[k];
                if (o->is_video || strcmp(o->view, md->view))
                    continue;
                if (!poster || !strcmp(o->tag, "max_flexion"))
                    poster = o;
            }
            kb__tpl_flag(it, "has_poster", poster != NULL);
            kb__tpl_set(it, "poster", poster ? poster->rel : "");
        }
    }

    static const char *const axis[3] = {"Mx", "My", "Mz"};
    kb__tpl_section(c, "axes");
    for (int k = 0; k < 3; k++) {
        kb__tpl *it = kb__tpl_add(c, "axes");
        if (!it)
            return;
        kb__tpl_set(it, "axis", axis[k]);
        kb__fmt(buf, sizeof buf, m->k.value[KB_METRIC_MOMENT_RMSE_X_NM + k], 2, "Nm");
        kb__tpl_set(it, "rmse", kb__moment_unmeasured(run, k) ? "not measured" : buf);
        kb__fmt(buf, sizeof buf, m->k.value[KB_METRIC_MOMENT_NRMSE_X_PCT + k], 1, "%");
        kb__tpl_set(it, "nrmse", kb__moment_unmeasured(run, k) ? "not measured" : buf);
        kb__fmt(buf, sizeof buf, m->k.value[KB_METRIC_MOMENT_R_X + k], 3, NULL);
        kb__tpl_set(it, "r", kb__moment_unmeasured(run, k) ? "not measured" : buf);
        kb__tpl_set(it, "moment_reference", kb__moment_reference_axis(run, k));
    }

    kb__fmt(buf, sizeof buf, m->mean_iterations, 1, NULL);
    kb__tpl_set(c, "mean_iterations", buf);
    kb__tpl_setf(c, "max_iterations", "%d", m->max_iterations);
    if (isfinite(m->max_residual))
        kb__tpl_setf(c, "max_residual", "%.3g N", m->max_residual);
    else
        kb__tpl_set(c, "max_residual", "n/a");
    kb__run_reasons(run, buf, sizeof buf);
    kb__tpl_set(c, "reasons", buf);
    kb__tpl_setf(c, "wall_time", "%.1f s", run->wall_time_s);
}

/* The "Rigid vs deformable insert" section: one item per run with a
 * comparison (made or absent). */
static void fill_compare(const kb__doc *d, kb__tpl *root, int *figure_no)
{
    const kb_report *r = d->r;
    char buf[512];
    kb__tpl_flag(root, "has_rigid", d->has_rigid);
    kb__tpl_set(root, "rigid_intro", kb__compare_intro());
    kb__tpl_flag(root, "rigid_synthetic", d->rigid_synthetic);
    kb__tpl_set(root, "rigid_synthetic_note", kb__compare_synthetic_note);
    kb__tpl_section(root, "comparisons");
    int index = 0;
    for (int i = 0; i < r->n_runs; i++) {
        const kb__compare *c = r->compare[i];
        const kb__run *run = r->runs[i];
        if (!c)
            continue;
        kb__tpl *it = kb__tpl_add(root, "comparisons");
        if (!it)
            return;
        kb__tpl_set(it, "id", run->id);
        kb__tpl_setf(it, "index", "%d", ++index);
        kb__tpl_set(it, "cycle", run->cycle);
        kb__tpl_set(it, "dir", run->dir);
        kb__tpl_set(it, "rigid_dir", c->rigid_dir);
        kb__tpl_flag(it, "compared", c->status == KB__CMP_OK);
        kb__tpl_set(it, "absent", c->why);
        kb__compare_extent(c, buf, sizeof buf);
        kb__tpl_set(it, "extent", buf);
        kb__tpl_section(it, "rows");
        kb__compare_row rows[24];
        int n = c->status == KB__CMP_OK ? kb__compare_rows(c, run, rows, 24) : 0;
        for (int k = 0; k < n; k++) {
            kb__tpl *ri = kb__tpl_add(it, "rows");
            if (!ri)
                return;
            kb__tpl_set(ri, "quantity", rows[k].quantity);
            kb__tpl_set(ri, "rigid", rows[k].rigid);
            kb__tpl_set(ri, "deformable", rows[k].deformable);
            kb__tpl_set(ri, "difference", rows[k].difference);
            kb__tpl_set(ri, "criterion", rows[k].criterion);
            kb__tpl_set(ri, "mark", kb__mark_name(rows[k].mark));
            kb__tpl_set(ri, "mark_class", mark_class(rows[k].mark));
        }
        const kb__plot_file *p = &d->compare_plot[i];
        kb__tpl_section(it, "plot");
        if (d->has_compare_plot[i]) {
            kb__tpl *pi = kb__tpl_add(it, "plot");
            if (!pi)
                return;
            kb__tpl_set(pi, "src", p->rel);
            kb__tpl_set(pi, "caption", p->caption);
            kb__tpl_setf(pi, "width", "%d", p->width);
            kb__tpl_setf(pi, "height", "%d", p->height);
            kb__tpl_setf(pi, "number", "%d", ++*figure_no);
        }
    }
}

static int build_context(const kb__doc *d, kb__tpl *root)
{
    const kb_report *r = d->r;
    char buf[1024];
    kb__tpl_set(root, "title", kb__report_title(d));
    kb__tpl_set(root, "created", d->created);
    kb__tpl_set(root, "kb_version", kb_version());
    kb__tpl_set(root, "kb_git", kb_git_revision());
    kb__tpl_set(root, "css", "assets/report.css");
    static const char *const sec_names[KB__SEC_COUNT] = {
        "summary", "model", "loads", "results", "metrics", "rigid", "validation", "verify", "solver",
        "repro"};
    for (int s = 0; s < KB__SEC_COUNT; s++) {
        char name[32];
        snprintf(name, sizeof name, "sec_%s", sec_names[s]);
        kb__tpl_set(root, name, kb__section_title(d, s));
        snprintf(name, sizeof name, "no_%s", sec_names[s]);
        kb__tpl_setf(root, name, "%d", kb__section_number(d, s));
    }
    kb__run_list(r, 1, buf, sizeof buf);
    kb__tpl_set(root, "study_list", buf);
    kb__run_list(r, 0, buf, sizeof buf);
    kb__tpl_set(root, "cycle_list", buf);
    kb__tpl_setf(root, "n_runs", "%d", r->n_runs);

    kb__tpl_flag(root, "synthetic", d->any_synthetic);
    kb__tpl_set(root, "synthetic_banner", kb__synthetic_banner);
    kb__tpl_set(root, "synthetic_notice", "synthetic stand-in shaped after published peaks, not measured data");
    kb__tpl_section(root, "synthetic_runs");
    kb__tpl_flag(root, "incomplete", d->any_incomplete);
    kb__tpl_section(root, "incomplete_runs");
    for (int i = 0; i < r->n_runs; i++) {
        const kb__run *run = r->runs[i];
        char st[256];
        kb__run_status(run, st, sizeof st);
        if (run->synthetic) {
            kb__tpl *it = kb__tpl_add(root, "synthetic_runs");
            if (it)
                kb__tpl_set(it, "cycle", run->cycle);
        }
        if (st[0]) {
            kb__tpl *it = kb__tpl_add(root, "incomplete_runs");
            if (it) {
                kb__tpl_set(it, "cycle", run->cycle);
                kb__tpl_set(it, "status", st);
            }
        }
    }

    kb__tpl_set(root, "summary_intro", kb__summary_intro(d));
    kb__tpl_section(root, "targets");
    for (int i = 0; i < d->n_targets; i++) {
        const kb__target *t = &d->targets[i];
        kb__tpl *it = kb__tpl_add(root, "targets");
        if (!it)
            break;
        kb__tpl_set(it, "quantity", t->quantity);
        kb__tpl_set(it, "cycle", t->cycle);
        kb__tpl_set(it, "value", t->value);
        kb__tpl_set(it, "target", t->target);
        kb__tpl_set(it, "criterion", t->criterion);
        kb__tpl_set(it, "mark", kb__mark_name(t->mark));
        kb__tpl_set(it, "mark_class", mark_class(t->mark));
        kb__tpl_set(it, "source", t->source);
        kb__tpl_flag(it, "has_note", t->note[0] != '\0');
        kb__tpl_set(it, "note", t->note);
    }
    kb__mark_counts(d, buf, sizeof buf);
    kb__tpl_set(root, "mark_counts", buf);

    kb__tpl_section(root, "studies");
    for (int i = 0; i < r->n_runs; i++) {
        if (d->study_of[i] != i)
            continue;
        kb__tpl *it = kb__tpl_add(root, "studies");
        if (!it)
            break;
        char hash[17], cycles[512];
        size_t len = 0;
        cycles[0] = '\0';
        for (int k = 0; k < r->n_runs; k++)
            if (d->study_of[k] == i) {
                int n = snprintf(cycles + len, sizeof cycles - len, "%s%s", len ? ", " : "",
                                 r->runs[k]->cycle);
                if (n > 0 && (size_t)n < sizeof cycles - len)
                    len += (size_t)n;
            }
        hex16(r->runs[i]->study_hash, hash);
        kb__tpl_set(it, "study_name", r->runs[i]->study_name);
        kb__tpl_set(it, "study_hash", hash);
        kb__tpl_set(it, "cycles", cycles);
        kb__tpl_section(it, "params");
        for (int p = 0; p < d->n_params[i]; p++) {
            kb__tpl *pi = kb__tpl_add(it, "params");
            if (!pi)
                break;
            kb__tpl_set(pi, "key", d->params[i][p].key);
            kb__tpl_set(pi, "value", d->params[i][p].value);
            kb__tpl_set(pi, "unit", d->params[i][p].unit);
        }
    }

    int figure_no = 0;
    kb__tpl_section(root, "runs");
    for (int i = 0; i < r->n_runs; i++) {
        kb__tpl *it = kb__tpl_add(root, "runs");
        if (!it)
            break;
        fill_run(d, i, it, &figure_no);
    }

    kb__tpl_set(root, "metrics_intro", kb__metrics_intro(d));
    fill_compare(d, root, &figure_no);
    kb__validation_html(d, root, &figure_no);

    kb__tpl_flag(root, "verify_run", r->verify_present);
    kb__tpl_set(root, "verify_missing", kb__verify_missing);
    kb__tpl_set(root, "verify_path", r->verify_path);
    kb__verify_summary(r, buf, sizeof buf);
    kb__tpl_set(root, "verify_summary", buf);
    kb__tpl_section(root, "verify_rows");
    for (int i = 0; i < r->n_verify; i++) {
        const kb__verify_row *v = &r->verify[i];
        kb__tpl *it = kb__tpl_add(root, "verify_rows");
        if (!it)
            break;
        kb__tpl_set(it, "check", v->check);
        kb__tpl_set(it, "measured", v->measured);
        kb__tpl_set(it, "tolerance", v->tolerance);
        kb__tpl_set(it, "judged", v->judged ? "yes" : "reported");
        kb__tpl_set(it, "result", !v->judged ? "-" : v->passed ? "PASS" : "FAIL");
        kb__tpl_set(it, "result_class", !v->judged ? "na" : v->passed ? "pass" : "fail");
    }

    kb__tpl_flag(root, "has_timings", r->n_timings > 0);
    kb__tpl_section(root, "timings");
    for (int i = 0; i < r->n_timings; i++) {
        kb__tpl *it = kb__tpl_add(root, "timings");
        if (!it)
            break;
        kb__tpl_set(it, "label", r->timings[i].label);
        kb__tpl_setf(it, "seconds", "%.2f s", r->timings[i].seconds);
    }
    kb__tpl_flag(root, "has_command", r->command_line != NULL);
    kb__tpl_set(root, "command_line", r->command_line ? r->command_line : "");
    snprintf(buf, sizeof buf, "kneebench %s report, %s.%s", kb_version(), d->created,
             d->any_synthetic ? " SYNTHETIC loads: not a validation." : "");
    kb__tpl_set(root, "footer", buf);
    return KB_OK;
}

/* Reads a template file from the report's template directory, or the
 * built-in copy. */
static int template_text(const kb_report *r, const char *name, const char *builtin, char **text,
                         const char **shown, char *path, size_t size, kb_error *err)
{
    if (r->template_dir[0]) {
        snprintf(path, size, "%s/%s", r->template_dir, name);
        *shown = path;
        return kb_read_file(path, text, NULL, err);
    }
    snprintf(path, size, "templates/%s (built in)", name);
    *shown = path;
    size_t n = strlen(builtin);
    *text = kb_malloc(n + 1);
    KB_CHECK(err, *text != NULL, KB_EFAIL, "report: out of memory");
    memcpy(*text, builtin, n + 1);
    return KB_OK;
}

int kb__html_write(const kb__doc *d, const char *dir, kb_error *err)
{
    char tpath[KB_REPORT_PATH_MAX + 64], out[KB_REPORT_PATH_MAX + 64];
    const char *shown = NULL;
    char *html = NULL, *css = NULL;
    kb__tpl *root = NULL;
    kb__buf page = {0};
    int rc = KB_OK;
    KB_CALL_GOTO(rc, done, template_text(d->r, "report.html", kb__builtin_report_html, &html, &shown,
                                         tpath, sizeof tpath, err));
    KB_CALL_GOTO(rc, done, kb__tpl_create(&root, err));
    build_context(d, root);
    KB_CALL_GOTO(rc, done, kb__tpl_render(html, strlen(html), shown, root, &page, err));
    snprintf(out, sizeof out, "%s/report.html", dir);
    KB_CALL_GOTO(rc, done, kb_write_file(out, page.data, page.len, err));
    KB_CALL_GOTO(rc, done, template_text(d->r, "report.css", kb__builtin_report_css, &css, &shown,
                                         tpath, sizeof tpath, err));
    snprintf(out, sizeof out, "%s/assets/report.css", dir);
    KB_CALL_GOTO(rc, done, kb_write_file(out, css, strlen(css), err));
done:
    kb__buf_free(&page);
    kb__tpl_destroy(&root);
    kb_free(html);
    kb_free(css);
    return rc;
}
