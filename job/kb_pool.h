/* kb_pool.h - a fork pool: tasks run in forked worker processes, a bounded
 * number at a time. Used by the sweep (job/kb_job.h, kb_job_sweep_run) and
 * by the default job (kb_job_default_solve).
 *
 * Processes, not threads: the serial HDF5 library is not thread-safe, and a
 * worker that crashes takes only its own task with it. What the parent built
 * before kb_pool_start (an implant, a study table) is shared with the worker
 * copy-on-write; nothing the worker changes comes back except its result.
 *
 * A worker runs work(ctx, task, result) and exits with the value it returns
 * (0 .. 125). When the pool was created with result_size > 0 the worker's
 * result buffer (result_size bytes, zeroed before work runs) is sent back
 * through a pipe and kb_pool_wait copies it out; a worker that dies before
 * it has sent all of it has no result (kb_pool_done.have_result = 0) and
 * its wait status says why.
 *
 * Workers die with the parent: each worker asks the kernel for SIGKILL when
 * the parent process dies (prctl PR_SET_PDEATHSIG; Linux) and then checks
 * that the parent is still the one that forked it (getppid), so a parent
 * killed even by SIGKILL, between the fork and the prctl included, leaves no
 * worker running. The death signal follows the thread that forked: call
 * kb_pool_start from the thread that lives as long as the pool (the main
 * thread in kneebench). kb_pool_destroy stops (SIGKILL) and reaps workers
 * still running, so an early return of the parent does not leave them
 * behind either.
 *
 * The pool is single-threaded: one pool per process, used from one thread,
 * and its caller must not reap children itself (wait()) while the pool has
 * workers running.
 *
 * Lifecycle: kb_pool_create / kb_pool_start, kb_pool_wait ... /
 * kb_pool_destroy(&pool). */
#ifndef KB_POOL_H
#define KB_POOL_H

#include <stddef.h>
#include <sys/types.h>

#include "kb_error.h"

#define KB_POOL_MAX_JOBS 1024

typedef struct kb_pool kb_pool;

/* The work of one task in a worker process: fills result (result_size
 * bytes, zeroed; NULL when the pool has no results) and returns the
 * worker's exit status (0 .. 125). It must not return to the caller's code
 * in any other way (no longjmp); it may call _exit itself. */
typedef int (*kb_pool_work)(void *ctx, int task, void *result);

/* A finished task, from kb_pool_wait. */
typedef struct kb_pool_done {
    int task;           /* the task number given to kb_pool_start */
    pid_t pid;          /* its worker process */
    int wait_status;    /* as from waitpid (WIFEXITED, WEXITSTATUS, WIFSIGNALED ...) */
    int have_result;    /* 1: the whole result arrived; 0: none (result left zeroed) */
    double seconds;     /* wall time from kb_pool_start to the end of the worker */
} kb_pool_done;

/* Creates a pool running at most jobs (1 .. KB_POOL_MAX_JOBS) workers at a
 * time whose results have result_size bytes (0: no results). Fails with
 * KB_EINPUT for a jobs value out of range, KB_EFAIL out of memory. */
int kb_pool_create(int jobs, size_t result_size, kb_pool **out, kb_error *err);

/* Stops (SIGKILL) and reaps the workers still running and releases the
 * pool; accepts NULL and *pool == NULL, sets *pool to NULL. */
void kb_pool_destroy(kb_pool **pool);

/* Number of workers running, and 1 when another may start (running < jobs). */
int kb_pool_running(const kb_pool *pool);
int kb_pool_has_room(const kb_pool *pool);

/* Forks a worker for task (any int the caller uses to find it again) that
 * runs work(ctx, task, result). stdout and stderr are flushed first so the
 * worker does not repeat buffered output. Fails with KB_EFAIL when the pool
 * is full (kb_pool_has_room is 0) or fork/pipe fail (the message says
 * which, with strerror); nothing is started then. */
int kb_pool_start(kb_pool *pool, int task, kb_pool_work work, void *ctx, kb_error *err);

/* Waits for any running worker to end (retrying on EINTR), reaps it and
 * fills done and, when the pool has results, result (result_size bytes).
 * Returns KB_OK, or KB_EFAIL when no worker is running or waiting failed. */
int kb_pool_wait(kb_pool *pool, kb_pool_done *done, void *result, kb_error *err);

#endif
