/* kb_pool.c - the fork pool (kb_pool.h): fork, a result pipe per worker,
 * death with the parent (PR_SET_PDEATHSIG + getppid), reaping. */
#define _GNU_SOURCE
#include "kb_pool.h"

#include <errno.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/prctl.h>
#include <sys/wait.h>
#include <unistd.h>

#include "kb_log.h"
#include "kb_util.h"

/* A pipe holds 64 KiB on Linux; a worker writes its result before it exits
 * and the parent reads it after reaping, so a result must fit. */
#define KB_POOL_MAX_RESULT 65536

typedef struct worker {
    pid_t pid;      /* 0: free slot */
    int fd;         /* read end of the result pipe, -1 without results */
    int task;
    double t_start;
} worker;

struct kb_pool {
    int jobs, running;
    size_t result_size;
    worker *w;
};

int kb_pool_create(int jobs, size_t result_size, kb_pool **out, kb_error *err)
{
    *out = NULL;
    KB_CHECK(err, jobs >= 1 && jobs <= KB_POOL_MAX_JOBS, KB_EINPUT,
             "pool: %d jobs: expected 1 .. %d", jobs, KB_POOL_MAX_JOBS);
    KB_CHECK(err, result_size <= KB_POOL_MAX_RESULT, KB_EINPUT,
             "pool: result of %zu bytes: expected at most %d (one pipe buffer)", result_size,
             KB_POOL_MAX_RESULT);
    kb_pool *p = kb_calloc(1, sizeof *p);
    worker *w = kb_calloc((size_t)jobs, sizeof *w);
    if (!p || !w) {
        kb_free(p);
        kb_free(w);
        KB_FAIL(err, KB_EFAIL, "pool: out of memory");
    }
    p->jobs = jobs;
    p->result_size = result_size;
    p->w = w;
    for (int i = 0; i < jobs; i++)
        w[i].fd = -1;
    *out = p;
    return KB_OK;
}

void kb_pool_destroy(kb_pool **pool)
{
    if (!pool || !*pool)
        return;
    kb_pool *p = *pool;
    for (int i = 0; i < p->jobs; i++) {
        worker *w = &p->w[i];
        if (w->pid > 0) {
            kill(w->pid, SIGKILL);
            while (waitpid(w->pid, NULL, 0) < 0 && errno == EINTR)
                ;
        }
        if (w->fd >= 0)
            close(w->fd);
    }
    kb_free(p->w);
    kb_free(p);
    *pool = NULL;
}

int kb_pool_running(const kb_pool *pool) { return pool->running; }

int kb_pool_has_room(const kb_pool *pool) { return pool->running < pool->jobs; }

static void write_all(int fd, const void *buf, size_t len)
{
    const char *p = buf;
    while (len > 0) {
        ssize_t n = write(fd, p, len);
        if (n < 0 && errno == EINTR)
            continue;
        if (n <= 0)
            return;
        p += n;
        len -= (size_t)n;
    }
}

/* In the worker: never returns. */
static void worker_main(kb_pool *p, pid_t parent, int fd, int task, kb_pool_work work, void *ctx)
{
    /* die with the parent; a parent that died before the prctl is seen by
     * getppid (the worker was re-parented) */
    if (prctl(PR_SET_PDEATHSIG, SIGKILL) != 0 || getppid() != parent)
        _exit(127);
    for (int i = 0; i < p->jobs; i++) /* the other workers' pipes are not ours */
        if (p->w[i].fd >= 0)
            close(p->w[i].fd);
    void *result = NULL;
    if (p->result_size > 0) {
        result = calloc(1, p->result_size);
        if (!result)
            _exit(126);
    }
    int code = work(ctx, task, result);
    if (result) {
        write_all(fd, result, p->result_size);
        close(fd);
    }
    _exit(code < 0 || code > 125 ? 125 : code);
}

int kb_pool_start(kb_pool *pool, int task, kb_pool_work work, void *ctx, kb_error *err)
{
    KB_CHECK(err, kb_pool_has_room(pool), KB_EFAIL, "pool: all %d workers are busy", pool->jobs);
    int slot = 0;
    while (pool->w[slot].pid > 0)
        slot++;
    int fds[2] = {-1, -1};
    if (pool->result_size > 0)
        KB_CHECK(err, pipe(fds) == 0, KB_EFAIL, "pool: cannot create a pipe: %s",
                 strerror(errno));
    fflush(stdout);
    fflush(stderr);
    pid_t parent = getpid();
    pid_t pid = fork();
    if (pid < 0) {
        int e = errno;
        if (fds[0] >= 0) {
            close(fds[0]);
            close(fds[1]);
        }
        KB_FAIL(err, KB_EFAIL, "pool: cannot fork: %s", strerror(e));
    }
    if (pid == 0) {
        if (fds[0] >= 0)
            close(fds[0]);
        worker_main(pool, parent, fds[1], task, work, ctx); /* never returns */
    }
    if (fds[1] >= 0)
        close(fds[1]);
    worker *w = &pool->w[slot];
    w->pid = pid;
    w->fd = fds[0];
    w->task = task;
    w->t_start = kb_now();
    pool->running++;
    return KB_OK;
}

int kb_pool_wait(kb_pool *pool, kb_pool_done *done, void *result, kb_error *err)
{
    memset(done, 0, sizeof *done);
    KB_CHECK(err, pool->running > 0, KB_EFAIL, "pool: no worker is running");
    for (;;) {
        int ws = 0;
        pid_t pid = waitpid(-1, &ws, 0);
        if (pid < 0 && errno == EINTR)
            continue;
        KB_CHECK(err, pid > 0, KB_EFAIL, "pool: waiting for a worker failed: %s",
                 strerror(errno));
        worker *w = NULL;
        for (int i = 0; i < pool->jobs; i++)
            if (pool->w[i].pid == pid)
                w = &pool->w[i];
        if (!w)
            continue; /* not one of ours */
        done->task = w->task;
        done->pid = pid;
        done->wait_status = ws;
        done->seconds = kb_now() - w->t_start;
        if (w->fd >= 0) {
            size_t got = 0;
            char *buf = result;
            while (got < pool->result_size) {
                ssize_t r = read(w->fd, buf + got, pool->result_size - got);
                if (r < 0 && errno == EINTR)
                    continue;
                if (r <= 0)
                    break;
                got += (size_t)r;
            }
            close(w->fd);
            done->have_result = got == pool->result_size;
            if (!done->have_result)
                memset(result, 0, pool->result_size);
        }
        w->pid = 0;
        w->fd = -1;
        pool->running--;
        return KB_OK;
    }
}
