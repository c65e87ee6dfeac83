/* kb_job_sweep.c - the sweep engine (kb_job.h, kb_job_sweep_run): member
 * studies and their hashes, member.txt, the fork pool of members sharing
 * their design's implant, resume, summary.csv, MPI ranks, the study report. */
#define _POSIX_C_SOURCE 200809L
#include "kb_job.h"

#include <errno.h>
#include <fcntl.h>
#include <inttypes.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#ifdef KB_HAVE_MPI
#include <mpi.h>
#endif

#include "kb_csv.h"
#include "kb_geometry.h"
#include "kb_log.h"
#include "kb_metrics.h"
#include "kb_pool.h"
#include "kb_render.h"
#include "kb_report_study.h"
#include "kb_state.h"
#include "kb_util.h"

static const char *const status_names[KB_MEMBER_STATUS_COUNT] = {
    "pending", "ok", "not-converged", "invalid", "failed"};

const char *kb_member_status_name(kb_member_status s)
{
    return s >= 0 && s < KB_MEMBER_STATUS_COUNT ? status_names[s] : "failed";
}

static int status_from_name(const char *s)
{
    for (int i = 0; i < KB_MEMBER_STATUS_COUNT; i++)
        if (strcmp(s, status_names[i]) == 0)
            return i;
    return KB_MEMBER_FAILED;
}

/* What one cycle of a member gave (member.txt): its run counts and the
 * cycle metrics (kb_metrics.h) of the member's own solve. */
typedef struct cycle_result {
    char cycle[KB_NAME_MAX];
    int complete, steps, converged, with_patella;
    double wall_s;
    double metric[KB_METRIC_COUNT];
    int have_metrics;          /* 0: member.txt of an older build: read the state */
} cycle_result;

typedef struct member {
    int status;
    char reason[KB_ERROR_MSG_MAX];
    uint64_t hash;
    int valid;                /* the member study could be made */
    int group;                /* implant group (index of its first member) */
    int to_run;
    int n_cycles;
    cycle_result cycles[KB_MAX_CYCLES];
} member;

typedef struct sweep_ctx {
    const char *study_path;
    char dir[KB_PATH_MAX];
    kb_sweep *sw;
    int n;
    member *m;
    kb_study *studies;        /* n member studies (valid ones) */
    int jobs, render, force;
    int rank, ranks;
    const kb_implant *shared; /* the implant of the member being started */
} sweep_ctx;

/* ================================================================ member.txt */

static void member_dir(const sweep_ctx *c, int i, char *buf, size_t size)
{
    snprintf(buf, size, "%s/member-%03d", c->dir, i);
}

static int write_member_file(const sweep_ctx *c, int i, const member *m, kb_error *err)
{
    char d[KB_PATH_MAX + 64], path[KB_PATH_MAX + 96], tmp[KB_PATH_MAX + 128];
    member_dir(c, i, d, sizeof d);
    KB_CALL(kb_mkdir_p(d, err));
    snprintf(path, sizeof path, "%s/member.txt", d);
    snprintf(tmp, sizeof tmp, "%s/.member.txt.%ld", d, (long)getpid());
    FILE *f = fopen(tmp, "w");
    KB_CHECK(err, f, KB_EFAIL, "%s: cannot write: %s", tmp, strerror(errno));
    char reason[KB_ERROR_MSG_MAX];
    snprintf(reason, sizeof reason, "%s", m->reason);
    for (char *p = reason; *p; p++)
        if (*p == '\n' || *p == '\r')
            *p = ' ';
    fprintf(f, "# kneebench sweep member (written by kneebench %s)\n", kb_version());
    fprintf(f, "member %d\nhash %016" PRIx64 "\nstatus %s\nreason %s\ncycles %d\n", i,
            m->valid ? m->hash : 0, status_names[m->status], reason, m->n_cycles);
    /* one "run" line per cycle, then its metrics by name (NaN as "nan") */
    for (int k = 0; k < m->n_cycles; k++) {
        const cycle_result *r = &m->cycles[k];
        fprintf(f, "run %s %d %d %d %d %.17g\n", r->cycle, r->complete, r->steps, r->converged,
                r->with_patella, r->wall_s);
        for (int q = 0; q < KB_METRIC_COUNT; q++)
            fprintf(f, "metric %s %s %.17g\n", r->cycle, kb_metric_def_of(q)->name, r->metric[q]);
    }
    int bad = ferror(f);
    bad |= fclose(f) != 0;
    if (bad || rename(tmp, path) != 0) {
        unlink(tmp);
        KB_FAIL(err, KB_EFAIL, "%s: cannot write: %s", path, strerror(errno));
    }
    return KB_OK;
}

/* Reads DIR/member-NNN/member.txt into m (status KB_MEMBER_PENDING when absent). */
static void read_member_file(const sweep_ctx *c, int i, member *m, uint64_t *hash)
{
    char d[KB_PATH_MAX + 64], path[KB_PATH_MAX + 96], line[KB_ERROR_MSG_MAX + 64];
    member_dir(c, i, d, sizeof d);
    snprintf(path, sizeof path, "%s/member.txt", d);
    *hash = 0;
    m->status = KB_MEMBER_PENDING;
    m->n_cycles = 0;
    FILE *f = fopen(path, "r");
    if (!f)
        return;
    while (fgets(line, sizeof line, f)) {
        line[strcspn(line, "\n")] = '\0';
        char word[32];
        if (sscanf(line, "hash %" SCNx64, hash) == 1)
            continue;
        if (sscanf(line, "status %31s", word) == 1) {
            m->status = status_from_name(word);
            continue;
        }
        if (strncmp(line, "reason ", 7) == 0) {
            snprintf(m->reason, sizeof m->reason, "%.*s", (int)sizeof m->reason - 1, line + 7);
            continue;
        }
        cycle_result r;
        memset(&r, 0, sizeof r);
        char cyc[64], name[96], val[64];
        if (sscanf(line, "metric %63s %95s %63s", cyc, name, val) == 3) {
            /* a metric of the last run line of that cycle; unknown names
             * (a newer build) are ignored */
            int q = kb_metric_find(name);
            cycle_result *last = m->n_cycles > 0 ? &m->cycles[m->n_cycles - 1] : NULL;
            if (q >= 0 && last && strcmp(last->cycle, cyc) == 0) {
                last->metric[q] = strtod(val, NULL);
                last->have_metrics = 1;
            }
            continue;
        }
        double old[13];
        int got = 0, is_old = 0;
        if (m->n_cycles < KB_MAX_CYCLES) {
            got = sscanf(line, "run %63s %d %d %d %d %lf", r.cycle, &r.complete, &r.steps,
                         &r.converged, &r.with_patella, &r.wall_s);
            if (got != 6) { /* the fixed-field line of older builds: counts and wall time */
                got = sscanf(line, "cycle %63s %d %d %d %d %lf %lf %lf %lf %lf %lf %lf %lf %lf",
                             r.cycle, &r.complete, &r.steps, &r.converged, &r.with_patella,
                             &old[0], &old[1], &old[2], &old[3], &old[4], &old[5], &old[6],
                             &old[7], &r.wall_s);
                is_old = got == 14;
            }
        }
        if (got == 6 || is_old) {
            for (int q = 0; q < KB_METRIC_COUNT; q++)
                r.metric[q] = NAN;
            m->cycles[m->n_cycles++] = r;
        }
    }
    fclose(f);
}

/* Member i as recorded on disk; a member.txt of a different study (another
 * hash) counts as pending. */
static void member_on_disk(const sweep_ctx *c, int i, member *m)
{
    uint64_t h;
    memset(m, 0, sizeof *m);
    read_member_file(c, i, m, &h);
    if (c->m[i].valid && m->status != KB_MEMBER_PENDING && h != c->m[i].hash) {
        memset(m, 0, sizeof *m);
        snprintf(m->reason, sizeof m->reason, "not run yet (member.txt is from a different study)");
    }
}

/* ================================================================ one member (child) */

static int study_cycles(const kb_study *s, kb_cycle_spec *specs)
{
    if (s->loads.n_cycles > 0) {
        memcpy(specs, s->loads.cycles, (size_t)s->loads.n_cycles * sizeof *specs);
        return s->loads.n_cycles;
    }
    for (int k = 0; k < 3; k++) {
        memset(&specs[k], 0, sizeof specs[k]);
        specs[k].kind = (kb_cycle_kind)k;
        snprintf(specs[k].sheet, sizeof specs[k].sheet, "Dat_HIGH100");
    }
    return 3;
}

/* Solves member i on the shared implant; fills m (status, cycles). */
static void run_member(const sweep_ctx *c, int i, const kb_implant *shared, member *m)
{
    const kb_study *s = &c->studies[i];
    char d[KB_PATH_MAX + 64];
    member_dir(c, i, d, sizeof d);
    kb_error err = {0};
    kb_implant view;
    m->n_cycles = 0;
    int rc = kb_sweep_implant_view(shared, s, &view, &err);
    kb_cycle_spec specs[KB_MAX_CYCLES];
    int n = rc == KB_OK ? study_cycles(s, specs) : 0;
    for (int k = 0; k < n && rc == KB_OK; k++) {
        kb_run_options opt = {.out_dir = d, .force = 1, .quiet_progress = 1, .write_state = 1};
        kb_cycle_summary sum;
        kb_error e = {0};
        int r = kb_run_cycle(s, &view, &specs[k], &opt, &sum, &e);
        if (r == KB_OK || r == KB_ENOCONV) {
            cycle_result *cr = &m->cycles[m->n_cycles++];
            snprintf(cr->cycle, sizeof cr->cycle, "%s", sum.cycle);
            cr->complete = sum.complete;
            cr->steps = sum.steps;
            cr->converged = sum.converged;
            cr->with_patella = sum.with_patella;
            cr->wall_s = sum.wall_s;
            memcpy(cr->metric, sum.metrics.value, sizeof cr->metric);
            cr->have_metrics = 1;
        }
        if (r == KB_ENOCONV && m->status != KB_MEMBER_FAILED) {
            m->status = KB_MEMBER_NOCONV;
            snprintf(m->reason, sizeof m->reason,
                     "%s: step %d did not converge (%d of %d steps converged)", sum.cycle,
                     sum.failed_step, sum.converged, sum.steps);
        } else if (r != KB_OK && r != KB_ENOCONV) {
            rc = r;
            err = e;
        } else if (r == KB_OK && c->render) {
            kb_render_desc rd = {.width = s->outputs.video_width,
                                 .height = s->outputs.video_height,
                                 .fps = s->outputs.video_fps,
                                 .pressure_scale_MPa = s->outputs.pressure_scale_MPa,
                                 .quiet_progress = 1};
            r = kb_render_run(sum.dir, &rd, NULL, &e);
            if (r != KB_OK) {
                rc = r;
                err = e;
            }
        }
    }
    if (rc != KB_OK) {
        m->status = KB_MEMBER_FAILED;
        snprintf(m->reason, sizeof m->reason, "%s", err.message);
    } else if (m->status != KB_MEMBER_NOCONV) {
        m->status = KB_MEMBER_OK;
        m->reason[0] = '\0';
    }
}

/* A member in its worker process (kb_pool_work): a fresh member directory,
 * the messages into its log.txt, the solve, member.txt. The exit status is
 * KB_OK, or KB_EFAIL when member.txt could not be written. */
static int member_work(void *ctx, int i, void *result)
{
    (void)result;
    const sweep_ctx *c = ctx;
    member m = c->m[i];
    char d[KB_PATH_MAX + 64], log[KB_PATH_MAX + 96];
    member_dir(c, i, d, sizeof d);
    kb_error err = {0};
    /* a fresh member directory: nothing of an interrupted earlier attempt */
    if (kb_path_exists(d) && kb_remove_tree(d, &err) != KB_OK)
        return KB_EFAIL;
    if (kb_mkdir_p(d, &err) != KB_OK)
        return KB_EFAIL;
    snprintf(log, sizeof log, "%s/log.txt", d);
    int fd = open(log, O_WRONLY | O_CREAT | O_TRUNC, 0644);
    if (fd >= 0) {
        dup2(fd, STDOUT_FILENO);
        dup2(fd, STDERR_FILENO);
        close(fd);
    }
    kb_log_set_level(KB_LOG_INFO);
    run_member(c, i, c->shared, &m);
    if (m.status != KB_MEMBER_OK)
        kb_log_error("member %d: %s: %s", i, status_names[m.status], m.reason);
    fflush(stdout);
    fflush(stderr);
    if (write_member_file(c, i, &m, &err) != KB_OK)
        return KB_EFAIL;
    return KB_OK;
}

/* ================================================================ scheduling */

static int default_jobs(int ranks)
{
    long cores = sysconf(_SC_NPROCESSORS_ONLN);
    int local = 1;
    const char *ls = getenv("OMPI_COMM_WORLD_LOCAL_SIZE");
    if (ranks > 1 && ls && atoi(ls) > 0)
        local = atoi(ls);
    long j = cores > 0 ? cores / local : 1;
    return j < 1 ? 1 : (int)j;
}

/* Prepares every member: its study, hash, implant group, and whether this
 * process has to run it (mine: this rank's or --member's, not complete). */
static int prepare(sweep_ctx *c, int only, int *n_mine, kb_error *err)
{
    *n_mine = 0;
    for (int i = 0; i < c->n; i++) {
        member *m = &c->m[i];
        kb_error e = {0};
        int mine = only >= 0 ? i == only : i % c->ranks == c->rank;
        m->group = i;
        if (kb_sweep_member(c->sw, i, &c->studies[i], &e) != KB_OK) {
            m->valid = 0;
            m->status = KB_MEMBER_INVALID;
            snprintf(m->reason, sizeof m->reason, "%s", e.message);
            if (mine) {
                (*n_mine)++;
                KB_CALL(write_member_file(c, i, m, err));
            }
            continue;
        }
        c->studies[i].outputs.render = c->render;
        m->valid = 1;
        KB_CALL(kb_sweep_study_hash(&c->studies[i], &m->hash, err));
        for (int k = 0; k < i; k++)
            if (c->m[k].valid && c->m[k].group == k &&
                kb_sweep_same_design(&c->studies[k], &c->studies[i])) {
                m->group = k;
                break;
            }
        if (!mine)
            continue;
        (*n_mine)++;
        uint64_t old_hash;
        member old;
        memset(&old, 0, sizeof old);
        read_member_file(c, i, &old, &old_hash);
        if (!c->force && old_hash == m->hash && (old.status == KB_MEMBER_OK || old.status == KB_MEMBER_NOCONV)) {
            *m = (member){.status = old.status, .valid = 1, .hash = m->hash, .group = m->group};
            snprintf(m->reason, sizeof m->reason, "%s", old.reason);
            continue;
        }
        m->to_run = 1;
    }
    return KB_OK;
}

/* Waits for one member's worker; records its result from its member.txt.
 * Returns the member, or -1 when waiting failed. */
static int finish_member(sweep_ctx *c, kb_pool *pool)
{
    kb_pool_done done;
    kb_error e = {0};
    if (kb_pool_wait(pool, &done, NULL, &e) != KB_OK)
        return -1;
    int i = done.task, ws = done.wait_status;
    member *m = &c->m[i];
    uint64_t h;
    member got;
    memset(&got, 0, sizeof got);
    read_member_file(c, i, &got, &h);
    if (got.status == KB_MEMBER_PENDING || h != m->hash) {
        m->status = KB_MEMBER_FAILED;
        if (WIFSIGNALED(ws))
            snprintf(m->reason, sizeof m->reason, "the member process was killed by signal %d",
                     WTERMSIG(ws));
        else
            snprintf(m->reason, sizeof m->reason,
                     "the member process ended (exit status %d) without a result",
                     WIFEXITED(ws) ? WEXITSTATUS(ws) : -1);
        write_member_file(c, i, m, &e);
    } else {
        m->status = got.status;
        snprintf(m->reason, sizeof m->reason, "%s", got.reason);
    }
    return i;
}

static void progress_note(const sweep_ctx *c, char *buf, size_t size)
{
    int ok = 0, bad = 0;
    for (int i = 0; i < c->n; i++) {
        if (c->m[i].status == KB_MEMBER_OK)
            ok++;
        else if (c->m[i].status != KB_MEMBER_PENDING && (c->m[i].to_run || c->m[i].status == KB_MEMBER_INVALID))
            bad++;
    }
    snprintf(buf, size, "%d ok, %d failed", ok, bad);
}

/* Runs this process's members, jobs at a time. */
static int run_members(sweep_ctx *c, int n_mine, int quiet_bar, kb_error *err)
{
    int *queue = kb_calloc((size_t)c->n + 1, sizeof *queue);
    KB_CHECK(err, queue, KB_EFAIL, "sweep: out of memory");
    int nq = 0;
    /* members of one design consecutively, so that one implant lives at a time */
    for (int g = 0; g < c->n; g++)
        for (int i = g; i < c->n; i++)
            if (c->m[i].to_run && c->m[i].group == g)
                queue[nq++] = i;
    kb_progress bar;
    kb_progress_begin(&bar, "sweep members", (size_t)n_mine);
    if (quiet_bar)
        bar.enabled = 0;
    size_t done = (size_t)(n_mine - nq);
    char note[64];
    progress_note(c, note, sizeof note);
    kb_progress_update(&bar, done, note);
    kb_pool *pool = NULL;
    int rc = kb_pool_create(c->jobs, 0, &pool, err);
    if (rc != KB_OK) {
        kb_free(queue);
        return rc;
    }
    kb_implant *imp = NULL;
    int imp_group = -1, next = 0;
    while (next < nq || kb_pool_running(pool) > 0) {
        while (rc == KB_OK && next < nq && kb_pool_has_room(pool)) {
            int i = queue[next];
            if (c->m[i].group != imp_group) {
                kb_implant_destroy(&imp);
                imp_group = c->m[i].group;
                kb_error e = {0};
                int r = kb_implant_create(&c->studies[i], &imp, &e);
                if (r != KB_OK) { /* every member of this design fails with the reason */
                    for (int k = next; k < nq && c->m[queue[k]].group == imp_group; k++) {
                        member *m = &c->m[queue[k]];
                        m->status = r == KB_EINPUT ? KB_MEMBER_INVALID : KB_MEMBER_FAILED;
                        snprintf(m->reason, sizeof m->reason, "implant: %.*s", (int)sizeof m->reason - 16, e.message);
                        kb_error we = {0};
                        write_member_file(c, queue[k], m, &we);
                        next++;
                        done++;
                    }
                    imp_group = -1;
                    progress_note(c, note, sizeof note);
                    kb_progress_update(&bar, done, note);
                    continue;
                }
            }
            c->shared = imp;
            rc = kb_pool_start(pool, i, member_work, c, err);
            if (rc != KB_OK)
                break;
            next++;
            /* the children keep their copy; the parent's is no longer needed */
            if (next >= nq || c->m[queue[next]].group != imp_group) {
                kb_implant_destroy(&imp);
                imp_group = -1;
            }
        }
        if (kb_pool_running(pool) == 0)
            break;
        int i = finish_member(c, pool);
        if (i < 0)
            break;
        done++;
        progress_note(c, note, sizeof note);
        kb_progress_update(&bar, done, note);
        if (c->m[i].status != KB_MEMBER_OK)
            kb_log_warn("member %d: %s: %s", i, status_names[c->m[i].status], c->m[i].reason);
    }
    kb_implant_destroy(&imp);
    kb_pool_destroy(&pool);
    kb_progress_end(&bar);
    kb_free(queue);
    return rc;
}

/* ================================================================ summary.csv */

/* The cycle metrics of a member's run read back from its state, for a
 * member.txt of an older build that did not record them. NaN where the
 * state cannot be read. */
static void metrics_from_state(const char *run_dir, double metric[KB_METRIC_COUNT])
{
    for (int q = 0; q < KB_METRIC_COUNT; q++)
        metric[q] = NAN;
    kb_state_reader *r = NULL;
    kb_error e = {0};
    if (kb_state_reader_open(run_dir, &r, &e) != KB_OK)
        return;
    int n = kb_state_reader_steps(r);
    kb_step_state *rows = n > 0 ? kb_calloc((size_t)n, sizeof *rows) : NULL;
    if (rows && kb_state_reader_read_steps(r, 0, n, rows, &e) == KB_OK) {
        kb_metrics km;
        kb_metrics_compute(rows, n, kb_state_reader_info(r)->with_patella, &km);
        memcpy(metric, km.value, sizeof km.value);
    }
    kb_free(rows);
    kb_state_reader_destroy(&r);
}

/* A metric or run figure: %.6g, empty when not finite (not computed). */
static void csv_number(kb_csv_writer *w, double v)
{
    if (isfinite(v))
        kb_csv_put_number_fmt(w, "%.6g", v);
    else
        kb_csv_put_text(w, NULL);
}

/* summary.csv has, per cycle, every cycle metric of the metrics table
 * (kb_metrics.h: one definition each, names with units) and these run
 * columns. */
static const char *const run_columns[] = {"steps_converged", "steps", "wall_s"};
#define N_COLUMNS (KB_METRIC_COUNT + (int)(sizeof run_columns / sizeof run_columns[0]))

static const char *column_name(int q)
{
    return q < KB_METRIC_COUNT ? kb_metric_def_of(q)->name : run_columns[q - KB_METRIC_COUNT];
}

static int write_summary(sweep_ctx *c, char *path, size_t size, kb_error *err)
{
    kb_cycle_spec specs[KB_MAX_CYCLES];
    int nc = study_cycles(kb_sweep_base(c->sw), specs);
    char tmp[KB_PATH_MAX + 128];
    snprintf(path, size, "%s/summary.csv", c->dir);
    snprintf(tmp, sizeof tmp, "%s/.summary.csv.%ld", c->dir, (long)getpid());
    FILE *f = fopen(tmp, "w");
    KB_CHECK(err, f, KB_EFAIL, "%s: cannot write: %s", tmp, strerror(errno));
    kb_csv_writer w;
    kb_csv_writer_init(&w, f);
    kb_csv_put_text(&w, "member");
    kb_csv_put_text(&w, "status");
    for (int j = 0; j < kb_sweep_params(c->sw); j++)
        kb_csv_put_text(&w, kb_sweep_param_path(c->sw, j));
    char name[256];
    for (int k = 0; k < nc; k++)
        for (int q = 0; q < N_COLUMNS; q++) {
            if (nc > 1)
                snprintf(name, sizeof name, "%s.%s", kb_cycle_name(specs[k].kind), column_name(q));
            else
                snprintf(name, sizeof name, "%s", column_name(q));
            kb_csv_put_text(&w, name);
        }
    kb_csv_put_text(&w, "reason");
    int rc = kb_csv_end_row(&w, tmp, err);
    for (int i = 0; i < c->n && rc == KB_OK; i++) {
        member m;
        member_on_disk(c, i, &m);
        kb_csv_put_long(&w, i);
        kb_csv_put_text(&w, status_names[m.status]);
        for (int j = 0; j < kb_sweep_params(c->sw); j++)
            kb_csv_put_number_fmt(&w, "%.10g", kb_sweep_value(c->sw, i, j));
        for (int k = 0; k < nc; k++) {
            const char *cname = kb_cycle_name(specs[k].kind);
            const cycle_result *r = NULL;
            for (int q = 0; q < m.n_cycles; q++)
                if (strcmp(m.cycles[q].cycle, cname) == 0)
                    r = &m.cycles[q];
            if (!r) {
                for (int q = 0; q < N_COLUMNS; q++)
                    kb_csv_put_text(&w, NULL);
                continue;
            }
            double metric[KB_METRIC_COUNT];
            if (r->have_metrics) { /* computed by the member from the steps it wrote */
                memcpy(metric, r->metric, sizeof metric);
            } else {
                char run[KB_PATH_MAX + 96];
                snprintf(run, sizeof run, "%s/member-%03d/%s", c->dir, i, cname);
                metrics_from_state(run, metric);
            }
            for (int q = 0; q < KB_METRIC_COUNT; q++)
                csv_number(&w, metric[q]);
            kb_csv_put_long(&w, r->converged);
            kb_csv_put_long(&w, r->steps);
            csv_number(&w, r->wall_s);
        }
        /* the reason: always quoted, one line (line breaks as spaces) */
        char reason[sizeof m.reason];
        snprintf(reason, sizeof reason, "%s", m.reason);
        for (char *p = reason; *p; p++)
            if (*p == '\n')
                *p = ' ';
        kb_csv_put_quoted(&w, reason);
        rc = kb_csv_end_row(&w, tmp, err);
    }
    if (rc != KB_OK) {
        fclose(f);
        unlink(tmp);
        return rc;
    }
    int bad = ferror(f);
    bad |= fclose(f) != 0;
    if (bad || rename(tmp, path) != 0) {
        unlink(tmp);
        KB_FAIL(err, KB_EFAIL, "%s: cannot write: %s", path, strerror(errno));
    }
    return KB_OK;
}

/* ================================================================ command */

/* ================================================================ the job */

static int sweep_main(sweep_ctx *c, int only, int no_report, kb_job_sweep_result *res,
                      kb_error *err)
{
    int n_mine = 0, rc;
    KB_CALL(kb_mkdir_p(c->dir, err));
    KB_CALL(prepare(c, only, &n_mine, err));
    int n_skip = 0, n_run = 0, n_invalid = 0;
    for (int i = 0; i < c->n; i++) {
        if (!(only < 0 ? i % c->ranks == c->rank : i == only))
            continue;
        n_run += c->m[i].to_run;
        n_invalid += !c->m[i].valid;
        n_skip += !c->m[i].to_run && c->m[i].valid;
    }
    if (c->rank == 0)
        kb_log_info("sweep %s: %d members (%d to solve here, %d already complete, %d invalid), "
                    "%d jobs%s -> %s",
                    kb_sweep_base(c->sw)->name, c->n, n_run, n_skip, n_invalid, c->jobs,
                    c->ranks > 1 ? " per rank" : "", c->dir);
    double t0 = kb_now();
    rc = run_members(c, n_mine, c->rank != 0, err);
    res->wall_s = kb_now() - t0;
#ifdef KB_HAVE_MPI
    if (c->ranks > 1) {
        int mine = rc, worst = 0;
        MPI_Allreduce(&mine, &worst, 1, MPI_INT, MPI_MAX, MPI_COMM_WORLD);
        if (rc == KB_OK && worst != KB_OK)
            rc = kb_error_set(err, worst, __FILE__, __LINE__, "sweep: another rank failed");
    }
#endif
    KB_CALL(rc);
    if (only >= 0) {
        const member *m = &c->m[only];
        res->have_member = 1;
        res->member_status = (kb_member_status)m->status;
        snprintf(res->member_reason, sizeof res->member_reason, "%s", m->reason);
        int s = m->status;
        return s == KB_MEMBER_OK ? KB_OK
                                 : kb_error_set(err, s == KB_MEMBER_NOCONV ? KB_ENOCONV
                                                     : s == KB_MEMBER_INVALID ? KB_EINPUT
                                                                              : KB_EFAIL,
                                                __FILE__, __LINE__, "sweep: member %d: %s", only,
                                                m->reason);
    }
    if (c->rank != 0)
        return KB_OK;
    KB_CALL(write_summary(c, res->summary_path, sizeof res->summary_path, err));
    res->have_summary = 1;
    for (int i = 0; i < c->n; i++) {
        member m;
        member_on_disk(c, i, &m);
        res->counts[m.status]++;
    }
    const int *counts = res->counts;
    const char *summary = res->summary_path;
    int report_rc = KB_OK;
    if (!no_report && counts[KB_MEMBER_OK] > 0) {
        char command[2 * KB_PATH_MAX + 64];
        snprintf(command, sizeof command, "kneebench sweep %s --out %s", c->study_path, c->dir);
        kb_report_desc desc = {0};
        desc.command_line = command;
        desc.montage = kb_render_study_montage; /* every member's insert pressure at its peak TF */
        kb_report_result rr;
        kb_error rerr = {0};
        report_rc = kb_report_study_build(c->dir, &desc, &rr, &rerr);
        if (report_rc == KB_OK) {
            res->have_report = 1;
            res->any_synthetic = rr.any_synthetic;
            snprintf(res->html_path, sizeof res->html_path, "%s", rr.html_path);
            snprintf(res->pdf_path, sizeof res->pdf_path, "%s", rr.pdf_path);
        } else {
            kb_log_error("study report: %s", rerr.message);
        }
    } else if (!no_report) {
        kb_log_warn("no member ok: no study report");
    }
    if (counts[KB_MEMBER_FAILED] || counts[KB_MEMBER_PENDING])
        KB_FAIL(err, KB_EFAIL, "sweep: %d of %d members failed (reasons in %s)",
                counts[KB_MEMBER_FAILED] + counts[KB_MEMBER_PENDING], c->n, summary);
    if (counts[KB_MEMBER_INVALID])
        KB_FAIL(err, KB_EINPUT, "sweep: %d of %d members have an invalid value (reasons in %s)",
                counts[KB_MEMBER_INVALID], c->n, summary);
    if (counts[KB_MEMBER_NOCONV])
        KB_FAIL(err, KB_ENOCONV, "sweep: %d of %d members did not converge (reasons in %s)",
                counts[KB_MEMBER_NOCONV], c->n, summary);
    KB_CHECK(err, report_rc == KB_OK, KB_EFAIL, "sweep: the study report failed (see above)");
    return KB_OK;
}

int kb_job_sweep_has_mpi(void)
{
#ifdef KB_HAVE_MPI
    return 1;
#else
    return 0;
#endif
}

int kb_job_sweep_run(kb_sweep *sw, const kb_job_sweep_options *opt, kb_job_sweep_result *res,
                     kb_error *err)
{
    memset(res, 0, sizeof *res);
    sweep_ctx c;
    memset(&c, 0, sizeof c);
    c.ranks = 1;
    c.sw = sw;
    c.study_path = opt->study_path;
    c.jobs = opt->jobs;
    c.render = opt->render;
    c.force = opt->force;
    c.n = kb_sweep_members(sw);
    res->n_members = c.n;
    int only = opt->member;
    KB_CHECK(err, only < c.n, KB_EINPUT, "sweep: member %d: the study has members 0..%d", only,
             c.n - 1);
    KB_CHECK(err, c.jobs >= 0 && c.jobs <= KB_POOL_MAX_JOBS, KB_EINPUT,
             "sweep: %d jobs: expected 1 .. %d", c.jobs, KB_POOL_MAX_JOBS);
    const kb_study *b = kb_sweep_base(sw);
    if (opt->out_dir)
        snprintf(c.dir, sizeof c.dir, "%s", opt->out_dir);
    else if (b->outputs.dir[0])
        snprintf(c.dir, sizeof c.dir, "%s", b->outputs.dir);
    else
        snprintf(c.dir, sizeof c.dir, "out/%s", b->name);
    snprintf(res->dir, sizeof res->dir, "%s", c.dir);
#ifdef KB_HAVE_MPI
    int mpi = 0;
    if (getenv("OMPI_COMM_WORLD_SIZE") || getenv("PMI_SIZE") || getenv("PMIX_RANK")) {
        setenv("OMPI_MCA_mpi_warn_on_fork", "0", 0); /* children never call MPI */
        MPI_Init(NULL, NULL);
        MPI_Comm_rank(MPI_COMM_WORLD, &c.rank);
        MPI_Comm_size(MPI_COMM_WORLD, &c.ranks);
        mpi = 1;
    }
#endif
    res->rank = c.rank;
    res->ranks = c.ranks;
    if (!c.jobs)
        c.jobs = default_jobs(c.ranks);
    int rc = KB_OK;
    c.m = kb_calloc((size_t)c.n, sizeof *c.m);
    c.studies = kb_calloc((size_t)c.n, sizeof *c.studies);
    if (!c.m || !c.studies)
        rc = kb_error_set(err, KB_EFAIL, __FILE__, __LINE__, "sweep: out of memory");
    if (rc == KB_OK)
        rc = sweep_main(&c, only, opt->no_report, res, err);
    kb_free(c.m);
    kb_free(c.studies);
#ifdef KB_HAVE_MPI
    if (mpi) {
        MPI_Barrier(MPI_COMM_WORLD);
        MPI_Finalize();
    }
#endif
    return rc;
}
