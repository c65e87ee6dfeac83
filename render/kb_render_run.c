/* kb_render_run.c - a whole run directory: the job loop, one encoder thread
 * per view, key frames, the manifest and the atomic render/ directory.
 *
 * The calling thread owns the OSMesa context and only draws and reads back
 * (into a slot of the view's ring); each view's worker thread turns the
 * pixels into an image, draws the overlays, writes key frames and feeds
 * its video writer. So drawing, overlays and H.264 encoding of the views
 * overlap on the machine's cores.
 */
#define _POSIX_C_SOURCE 200809L
#include <errno.h>
#include <math.h>
#include <pthread.h>
#include <stdatomic.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "kb_csv.h"
#include "kb_log.h"
#include "kb_render_internal.h"
#include "kb_util.h"

kb__thread_create_fn kb__render_thread_create = pthread_create;

enum { N_SLOTS = 3 };
enum { TAG_PEAK_PF = 1, TAG_PEAK_TF = 2, TAG_MAX_FLEXION = 4, TAG_EVERY = 8 };

typedef struct job {
    int step;
    int to_video;
    unsigned tags;
    kb__frame_data fd;
} job;

typedef struct entry {
    char tag[16];
    int step;
    double flexion_deg;
    char path[64]; /* relative to the run directory */
} entry;

typedef struct worker {
    kb_renderer *r;
    int view;
    const char *tmp_dir;
    kb_cv_video *video;
    kb_cv_font *font;
    kb_cv_image *img;
    pthread_t thread;
    int started;
    pthread_mutex_t mu;
    pthread_cond_t filled, freed;
    job slots[N_SLOTS];
    int head, count, stop;
    atomic_int failed;
    kb_error err;
    entry *entries;
    size_t n_entries, cap_entries;
    long frames;
    char video_name[64]; /* "<view>.mp4" or "<view>.webm" */
    int video_done;      /* closed and renamed */
} worker;

static const char *tag_name(unsigned tag)
{
    switch (tag) {
    case TAG_PEAK_PF: return "peak_pf";
    case TAG_PEAK_TF: return "peak_tf";
    case TAG_MAX_FLEXION: return "max_flexion";
    default: return "";
    }
}

static int add_entry(worker *w, const char *tag, int step, kb_error *err)
{
    if (w->n_entries == w->cap_entries) {
        size_t cap = w->cap_entries ? 2 * w->cap_entries : 16;
        entry *e = kb_realloc(w->entries, cap * sizeof *e);
        KB_CHECK(err, e != NULL, KB_EFAIL, "render: out of memory");
        w->entries = e;
        w->cap_entries = cap;
    }
    entry *e = &w->entries[w->n_entries++];
    snprintf(e->tag, sizeof e->tag, "%s", tag);
    e->step = step;
    e->flexion_deg = w->r->steps[step].flexion_deg;
    snprintf(e->path, sizeof e->path, "render/keyframe_%s_%s.png", kb_render_view_name(w->view), tag);
    return KB_OK;
}

static int process(worker *w, const job *j, kb_error *err)
{
    KB_CALL(kb__compose(w->r, w->view, j->step, &j->fd, w->font, w->img, err));
    /* A step with several tags (the knee bend's peak TF is its largest
     * flexion) is encoded once and its file copied: a PNG costs about 40 ms
     * of CPU, whatever the compression level (libpng's filter search). */
    char first[4200] = "";
    for (unsigned t = 1; t <= TAG_EVERY; t <<= 1) {
        if (!(j->tags & t))
            continue;
        char tag[16], path[4200];
        if (t == TAG_EVERY)
            snprintf(tag, sizeof tag, "step%04d", j->step);
        else
            snprintf(tag, sizeof tag, "%s", tag_name(t));
        snprintf(path, sizeof path, "%s/keyframe_%s_%s.png", w->tmp_dir, kb_render_view_name(w->view), tag);
        if (!first[0]) {
            KB_CALL(kb_cv_image_write_png(w->img, path, err));
            snprintf(first, sizeof first, "%s", path);
        } else {
            char *png = NULL;
            size_t n = 0;
            KB_CALL(kb_read_file(first, &png, &n, err));
            int rc = kb_write_file(path, png, n, err);
            kb_free(png);
            KB_CALL(rc);
        }
        KB_CALL(add_entry(w, tag, j->step, err));
    }
    if (j->to_video && w->video) {
        KB_CALL(kb_cv_video_write(w->video, w->img, err));
        w->frames++;
    }
    return KB_OK;
}

static void *worker_main(void *arg)
{
    worker *w = arg;
    for (;;) {
        pthread_mutex_lock(&w->mu);
        while (w->count == 0 && !w->stop)
            pthread_cond_wait(&w->filled, &w->mu);
        if (w->count == 0 && w->stop) {
            pthread_mutex_unlock(&w->mu);
            break;
        }
        job j = w->slots[w->head];
        pthread_mutex_unlock(&w->mu);
        if (!atomic_load(&w->failed)) {
            kb_error e = {0};
            if (process(w, &j, &e)) {
                w->err = e;
                atomic_store(&w->failed, 1);
            }
        }
        pthread_mutex_lock(&w->mu);
        w->head = (w->head + 1) % N_SLOTS;
        w->count--;
        pthread_cond_signal(&w->freed);
        pthread_mutex_unlock(&w->mu);
    }
    return NULL;
}

/* The buffer of the next free slot (waits for the worker). */
static job *acquire(worker *w)
{
    pthread_mutex_lock(&w->mu);
    while (w->count == N_SLOTS)
        pthread_cond_wait(&w->freed, &w->mu);
    job *j = &w->slots[(w->head + w->count) % N_SLOTS];
    pthread_mutex_unlock(&w->mu);
    return j;
}

static void submit(worker *w)
{
    pthread_mutex_lock(&w->mu);
    w->count++;
    pthread_cond_signal(&w->filled);
    pthread_mutex_unlock(&w->mu);
}

static void worker_stop(worker *w)
{
    if (!w->started)
        return;
    pthread_mutex_lock(&w->mu);
    w->stop = 1;
    pthread_cond_signal(&w->filled);
    pthread_mutex_unlock(&w->mu);
    pthread_join(w->thread, NULL);
    w->started = 0;
}

static void worker_free(worker *w)
{
    worker_stop(w);
    kb_cv_video_abort(&w->video);
    kb_cv_font_destroy(&w->font);
    kb_cv_image_destroy(&w->img);
    for (int i = 0; i < N_SLOTS; i++)
        kb_free(w->slots[i].fd.rgba);
    kb_free(w->entries);
    pthread_mutex_destroy(&w->mu);
    pthread_cond_destroy(&w->filled);
    pthread_cond_destroy(&w->freed);
}

static int worker_init(worker *w, kb_renderer *r, int view, const char *tmp_dir, kb_error *err)
{
    memset(w, 0, sizeof *w);
    w->r = r;
    w->view = view;
    w->tmp_dir = tmp_dir;
    pthread_mutex_init(&w->mu, NULL);
    pthread_cond_init(&w->filled, NULL);
    pthread_cond_init(&w->freed, NULL);
    for (int i = 0; i < N_SLOTS; i++) {
        /* the recoloured views need no pixels from GL */
        if (kb__view_recoloured(view))
            continue;
        w->slots[i].fd.rgba = kb_malloc((size_t)r->width * r->height * 4);
        KB_CHECK(err, w->slots[i].fd.rgba != NULL, KB_EFAIL, "render: out of memory");
    }
    KB_CALL(kb_cv_font_open(r->desc.font_path, &w->font, err));
    KB_CALL(kb_cv_image_create(r->width, r->height, kb__background, &w->img, err));
    if (!r->desc.no_video) {
        char stem[4200];
        snprintf(stem, sizeof stem, "%s/%s", tmp_dir, kb_render_view_name(view));
        kb_cv_video_desc vd = {r->width, r->height, r->desc.fps, 1};
        KB_CALL(kb_cv_video_open(stem, &vd, &w->video, err));
        const char *p = kb_cv_video_path(w->video), *slash = strrchr(p, '/');
        snprintf(w->video_name, sizeof w->video_name, "%s", slash ? slash + 1 : p);
    }
    /* pthread_create returns its error number; it does not set errno */
    int e = kb__render_thread_create(&w->thread, NULL, worker_main, w);
    KB_CHECK(err, e == 0, KB_EFAIL, "render: cannot start the encoder thread of view %s: %s (%d)",
             kb_render_view_name(view), strerror(e), e);
    w->started = 1;
    return KB_OK;
}

static unsigned key_tags(const kb_renderer *r, int step)
{
    unsigned t = 0;
    if (r->info->with_patella && step == r->step_peak_pf)
        t |= TAG_PEAK_PF;
    if (step == r->step_peak_tf)
        t |= TAG_PEAK_TF;
    if (step == r->step_max_flexion)
        t |= TAG_MAX_FLEXION;
    if (r->desc.every > 0 && step % r->desc.every == 0)
        t |= TAG_EVERY;
    return t;
}

int kb__manifest_header(kb_csv_writer *w, const char *path, kb_error *err)
{
    const char *head[] = {"kind", "view", "tag", "step", "flexion_deg", "path"};
    for (int k = 0; k < 6; k++)
        kb_csv_put_text(w, head[k]);
    return kb_csv_end_row(w, path, err);
}

int kb__manifest_row(kb_csv_writer *w, const char *kind, const char *view, const char *tag, int step,
                     double flexion_deg, const char *file, const char *path, kb_error *err)
{
    kb_csv_put_text(w, kind);
    kb_csv_put_text(w, view);
    kb_csv_put_text(w, tag);
    if (step >= 0) {
        kb_csv_put_long(w, step);
        kb_csv_put_number_fmt(w, "%.6g", flexion_deg);
    } else {
        kb_csv_put_text(w, NULL);
        kb_csv_put_text(w, NULL);
    }
    kb_csv_put_text(w, file);
    return kb_csv_end_row(w, path, err);
}

static int write_manifest(const char *tmp_dir, worker *ws, int n, kb_error *err)
{
    char path[4200];
    snprintf(path, sizeof path, "%s/manifest.csv", tmp_dir);
    FILE *f = fopen(path, "w");
    KB_CHECK(err, f != NULL, KB_EFAIL, "%s: cannot write: %s", path, strerror(errno));
    kb_csv_writer w;
    kb_csv_writer_init(&w, f);
    int rc = kb__manifest_header(&w, path, err);
    char rel[300];
    for (int i = 0; i < n && rc == KB_OK; i++)
        if (ws[i].video_done) {
            snprintf(rel, sizeof rel, "render/%.*s", (int)sizeof ws[i].video_name, ws[i].video_name);
            rc = kb__manifest_row(&w, "video", kb_render_view_name(ws[i].view), NULL, -1, NAN,
                                         rel, path, err);
        }
    for (int i = 0; i < n && rc == KB_OK; i++)
        for (size_t k = 0; k < ws[i].n_entries && rc == KB_OK; k++) {
            const entry *e = &ws[i].entries[k];
            rc = kb__manifest_row(&w, "keyframe", kb_render_view_name(ws[i].view), e->tag,
                                         e->step, e->flexion_deg, e->path, path, err);
        }
    if (rc != KB_OK) {
        fclose(f);
        return rc;
    }
    int bad = ferror(f);
    bad |= fclose(f) != 0;
    KB_CHECK(err, !bad, KB_EFAIL, "%s: write failed", path);
    return KB_OK;
}

int kb_render_run(const char *run_dir, const kb_render_desc *desc, kb_render_summary *sum,
                  kb_error *err)
{
    kb_render_summary local;
    if (!sum)
        sum = &local;
    memset(sum, 0, sizeof *sum);
    double t0 = kb_now();
    kb_renderer *r = NULL;
    KB_CALL(kb_renderer_create(run_dir, desc, &r, err));
    const kb_run_info *info = r->info;
    sum->steps_planned = info->n_steps + 1;
    sum->steps_available = r->n_steps;
    sum->complete = r->complete;
    sum->views = r->views;
    sum->pressure_scale_MPa = r->pressure_scale_MPa;
    sum->patella_scale_MPa = r->patella_scale_MPa;
    sum->force_scale_N = r->force_scale_N;
    sum->von_mises_scale_MPa = kb_renderer_von_mises_scale(r);
    sum->yield_stress_MPa = kb_renderer_yield_stress(r);
    sum->stride = r->desc.stride;
    if (!r->complete || r->n_steps < info->n_steps + 1)
        kb_log_warn("%s: incomplete run: rendering the %d steps present of %d planned", run_dir,
                    r->n_steps, info->n_steps + 1);

    char final_dir[sizeof sum->dir];
    if (snprintf(final_dir, sizeof final_dir, "%s/render", run_dir) >= (int)sizeof final_dir) {
        kb_renderer_destroy(&r);
        KB_FAIL(err, KB_EINPUT, "%s: path too long", run_dir);
    }
    kb_outdir od;
    int rc = kb_outdir_begin(&od, final_dir, 1, err);
    if (rc) {
        kb_renderer_destroy(&r);
        return rc;
    }
    worker ws[KB_VIEW_COUNT];
    int nw = 0;
    memset(ws, 0, sizeof ws);
    for (int v = 0; v < KB_VIEW_COUNT && rc == KB_OK; v++)
        if (r->views & KB_VIEW_BIT(v)) {
            rc = worker_init(&ws[nw], r, v, od.tmp_path, err);
            nw++;
        }
    int n_jobs = 0;
    for (int s = 0; s < r->n_steps; s++)
        if ((!r->desc.no_video && s % r->desc.stride == 0) || key_tags(r, s))
            n_jobs++;
    kb_progress bar;
    char label[64];
    snprintf(label, sizeof label, "%.40s frames", info->cycle_name);
    if (!r->desc.quiet_progress)
        kb_progress_begin(&bar, label, (size_t)n_jobs * nw);
    size_t done = 0;
    for (int s = 0; s < r->n_steps && rc == KB_OK; s++) {
        int to_video = !r->desc.no_video && s % r->desc.stride == 0;
        unsigned tags = key_tags(r, s);
        if (!to_video && !tags)
            continue;
        for (int i = 0; i < nw && rc == KB_OK; i++) {
            if (atomic_load(&ws[i].failed)) {
                *err = ws[i].err;
                rc = err->status ? err->status : KB_EFAIL;
                break;
            }
            job *j = acquire(&ws[i]);
            j->step = s;
            j->to_video = to_video;
            j->tags = tags;
            rc = kb__gl_frame(r, ws[i].view, s, &j->fd, err);
            if (rc == KB_OK)
                submit(&ws[i]);
            done++;
        }
        if (!r->desc.quiet_progress) {
            char note[48];
            snprintf(note, sizeof note, "step %d, %.1f deg", s, r->steps[s].flexion_deg);
            kb_progress_update(&bar, done, note);
        }
    }
    for (int i = 0; i < nw; i++) {
        worker_stop(&ws[i]);
        if (rc == KB_OK && atomic_load(&ws[i].failed)) {
            *err = ws[i].err;
            rc = err->status ? err->status : KB_EFAIL;
        }
    }
    if (!r->desc.quiet_progress)
        kb_progress_end(&bar);
    /* close the videos (each renamed to its final name in the temporary directory) */
    for (int i = 0; i < nw && rc == KB_OK; i++)
        if (ws[i].video) {
            snprintf(sum->codec, sizeof sum->codec, "%s", kb_cv_video_codec(ws[i].video));
            sum->frames_per_view = (int)ws[i].frames;
            rc = kb_cv_video_close(&ws[i].video, err);
            if (rc == KB_OK) {
                ws[i].video_done = 1;
                sum->n_videos++;
            }
        }
    if (rc == KB_OK) {
        for (int i = 0; i < nw; i++)
            sum->n_keyframes += (int)ws[i].n_entries;
        rc = write_manifest(od.tmp_path, ws, nw, err);
    }
    if (rc == KB_OK)
        rc = kb_outdir_commit(&od, err);
    for (int i = 0; i < nw; i++)
        worker_free(&ws[i]);
    if (rc != KB_OK)
        kb_outdir_abort(&od);
    sum->seconds = kb_now() - t0;
    long frames = (long)n_jobs * nw;
    sum->frames_per_second = sum->seconds > 0 ? frames / sum->seconds : 0;
    snprintf(sum->dir, sizeof sum->dir, "%s", final_dir);
    kb_renderer_destroy(&r);
    return rc;
}
