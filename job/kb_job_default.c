/* kb_job_default.c - the default job (kb_job.h): its solves and quick
 * verification in the fork pool (kb_job_default_solve), and the whole job
 * around them (kb_job_default_run: atomic job directory, render, report). */
#define _POSIX_C_SOURCE 200809L
#include "kb_job.h"

#include <stdio.h>
#include <string.h>

#include "kb_geometry.h"
#include "kb_log.h"
#include "kb_pool.h"
#include "kb_render.h"
#include "kb_util.h"
#include "kb_verify.h"

/* What a worker sends back through its pipe. */
typedef struct task_result {
    int status;
    kb_error err;
    kb_cycle_summary sum;
    int verify_passed;
} task_result;

typedef struct default_ctx {
    const kb_study *study;
    const kb_implant *imp;
    const char *dir;
    kb_job_task *tasks;
    const kb_cycle_summary *kneebend; /* for the verification: the knee bend solved, or NULL */
} default_ctx;

/* One task in its worker (kb_pool_work). */
static int task_work(void *ctx, int i, void *result)
{
    const default_ctx *c = ctx;
    const kb_job_task *t = &c->tasks[i];
    task_result *res = result;
    kb_log_set_level(KB_LOG_WARN);
    if (t->is_verify) {
        kb_verify_options vo = {.quick = 1, .kneebend = c->kneebend, .implant = c->imp};
        kb_verify_report rep;
        res->status = kb_verify_run(c->study, &vo, &rep, &res->err);
        if (res->status == KB_OK) {
            char path[KB_PATH_MAX + 64];
            snprintf(path, sizeof path, "%s/verify.csv", c->dir);
            res->status = kb_verify_write_csv(&rep, path, &res->err);
            res->verify_passed = rep.all_passed;
        }
    } else {
        kb_run_options opt = {.out_dir = c->dir, .force = 1, .quiet_progress = 1, .write_state = 1};
        res->status = kb_run_cycle(c->study, c->imp, &t->spec, &opt, &res->sum, &res->err);
    }
    return 0;
}

/* The verification's knee bend: a knee bend this job solved already. */
static const kb_cycle_summary *solved_kneebend(const kb_job_task *tasks, const int *finished,
                                               int n)
{
    for (int i = 0; i < n; i++)
        if (!tasks[i].is_verify && tasks[i].spec.kind == KB_CYCLE_KNEEBEND && finished[i] &&
            tasks[i].status == KB_OK)
            return &tasks[i].sum;
    return NULL;
}

int kb_job_default_solve(const kb_study *study, const char *dir, int jobs,
                         const kb_job_default_hooks *hooks, kb_cycle_summary *sums, int *n_sums,
                         double *t_build, kb_error *err)
{
    static const kb_job_default_hooks none = {0};
    if (!hooks)
        hooks = &none;
    *n_sums = 0;
    double t0 = kb_now();
    kb_implant *imp = NULL;
    KB_CALL(kb_implant_create(study, &imp, err));
    *t_build = kb_now() - t0;
    if (hooks->implant_built)
        hooks->implant_built(study, *t_build, hooks->ctx);
    kb_pool *pool = NULL;
    int rc = kb_pool_create(jobs, sizeof(task_result), &pool, err);
    if (rc != KB_OK) {
        kb_implant_destroy(&imp);
        return rc;
    }
    kb_job_task tasks[KB_MAX_CYCLES + 1];
    int finished[KB_MAX_CYCLES + 1] = {0};
    int n = 0;
    memset(tasks, 0, sizeof tasks);
    for (int i = 0; i < study->loads.n_cycles && n < KB_MAX_CYCLES; i++)
        tasks[n++].spec = study->loads.cycles[i];
    tasks[n++].is_verify = 1;
    default_ctx c = {.study = study, .imp = imp, .dir = dir, .tasks = tasks};
    int next = 0;
    while (next < n || kb_pool_running(pool) > 0) {
        while (rc == KB_OK && next < n && kb_pool_has_room(pool)) {
            if (tasks[next].is_verify) {
                c.kneebend = solved_kneebend(tasks, finished, next);
                tasks[next].kneebend_reused = c.kneebend != NULL;
            }
            rc = kb_pool_start(pool, next, task_work, &c, err);
            if (rc == KB_OK)
                next++;
        }
        if (kb_pool_running(pool) == 0)
            break;
        kb_pool_done done;
        task_result res;
        kb_error werr = {0};
        if (kb_pool_wait(pool, &done, &res, &werr) != KB_OK)
            break;
        kb_job_task *t = &tasks[done.task];
        finished[done.task] = 1;
        t->seconds = done.seconds;
        if (!done.have_result) {
            t->status = KB_EFAIL;
            kb_error_set(&t->err, KB_EFAIL, __FILE__, __LINE__,
                         "%s: the worker process ended without a result (exit status %d)",
                         t->is_verify ? "verify" : kb_cycle_name(t->spec.kind),
                         done.wait_status);
        } else {
            t->status = res.status;
            t->err = res.err;
            t->sum = res.sum;
            t->verify_passed = res.verify_passed;
        }
        if (hooks->task_done)
            hooks->task_done(t, hooks->ctx);
    }
    kb_pool_destroy(&pool);
    kb_implant_destroy(&imp);
    KB_CALL(rc);
    for (int i = 0; i < n; i++) {
        kb_job_task *t = &tasks[i];
        if (!t->is_verify && (t->status == KB_OK || t->status == KB_ENOCONV))
            sums[(*n_sums)++] = t->sum;
        /* a cycle that did not converge is reported (KB_ENOCONV at the end);
         * any other failure of a cycle stops the job */
        if (t->status != KB_OK && t->status != KB_ENOCONV && !t->is_verify) {
            *err = t->err;
            return t->status;
        }
    }
    for (int i = 0; i < n; i++)
        if (!tasks[i].is_verify && tasks[i].status == KB_ENOCONV) {
            *err = tasks[i].err;
            return KB_ENOCONV;
        }
    return KB_OK;
}

int kb_job_default_run(const kb_study *study, const char *dir, int render, int jobs,
                       const kb_job_default_hooks *hooks, kb_job_default_result *res,
                       kb_error *err)
{
    static const kb_job_default_hooks none = {0};
    if (!hooks)
        hooks = &none;
    memset(res, 0, sizeof *res);
    if (render)
        KB_CALL(kb_render_check_environment(err));
    char parent[KB_PATH_MAX];
    snprintf(parent, sizeof parent, "%s", dir);
    char *slash = strrchr(parent, '/');
    if (slash && slash != parent) {
        *slash = '\0';
        KB_CALL(kb_mkdir_p(parent, err));
    }
    /* 1-2: solve and verify into a temporary job directory */
    double t0 = kb_now();
    kb_outdir od;
    KB_CALL(kb_outdir_begin(&od, dir, 1, err));
    int rc = kb_job_default_solve(study, od.tmp_path, jobs, hooks, res->sums, &res->n_sums,
                                  &res->t_build_s, err);
    if (rc == KB_OK || rc == KB_ENOCONV) {
        kb_error cerr = {0};
        int c = kb_outdir_commit(&od, &cerr);
        if (c != KB_OK) {
            kb_outdir_abort(&od);
            *err = cerr;
            return c;
        }
    }
    kb_outdir_abort(&od);
    if (rc != KB_OK && rc != KB_ENOCONV)
        return rc;
    int solve_rc = rc;
    res->t_solve_s = kb_now() - t0 - res->t_build_s;
    /* the summaries name the temporary directory: point them at the job */
    for (int i = 0; i < res->n_sums; i++)
        snprintf(res->sums[i].dir, sizeof res->sums[i].dir, "%.*s/%s", KB_PATH_MAX - KB_NAME_MAX - 2,
                 dir, res->sums[i].cycle);
    if (hooks->solved)
        hooks->solved(res->sums, res->n_sums, hooks->ctx);

    /* 3: render */
    if (render) {
        if (hooks->render_begin)
            hooks->render_begin(hooks->ctx);
        double tr = kb_now();
        for (int i = 0; i < res->n_sums; i++) {
            kb_render_desc rd = {.width = study->outputs.video_width,
                                 .height = study->outputs.video_height,
                                 .fps = study->outputs.video_fps,
                                 .pressure_scale_MPa = study->outputs.pressure_scale_MPa};
            kb_render_summary rs;
            KB_CALL(kb_render_run(res->sums[i].dir, &rd, &rs, err));
            if (hooks->rendered)
                hooks->rendered(&res->sums[i], &rs, hooks->ctx);
        }
        res->t_render_s = kb_now() - tr;
    }

    /* 4: report */
    double t_report0 = kb_now();
    char solve_title[64];
    snprintf(solve_title, sizeof solve_title, "solve + verify (%d processes)", jobs);
    kb_report_timing timings[3] = {
        {"implant build (meshes, distance field)", res->t_build_s},
        {solve_title, res->t_solve_s},
        {"render", res->t_render_s},
    };
    kb_report_desc desc = {.command_line = "kneebench", .timings = timings, .n_timings = 3};
    if (hooks->report_begin)
        hooks->report_begin(hooks->ctx);
    KB_CALL(kb_report_build(dir, &desc, NULL, &res->report, err));
    res->t_report_s = kb_now() - t_report0;
    if (solve_rc == KB_ENOCONV)
        return kb_error_set(err, KB_ENOCONV, __FILE__, __LINE__,
                            "a cycle did not converge at every step (see the table and the report)");
    return KB_OK;
}
