/* test_pool.c - the fork pool (job/kb_pool.h): results and exit statuses
 * come back to the right task, never more than `jobs` workers at a time, a
 * worker that dies has no result, workers die with their parent (even when
 * the parent is killed with SIGKILL), and kb_pool_destroy stops the workers
 * still running. */
#define _GNU_SOURCE
#include <errno.h>
#include <signal.h>
#include <stdlib.h>
#include <sys/prctl.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#include "kb_test.h"

#include "kb_pool.h"

typedef struct result {
    int task, square;
    pid_t pid;
} result;

static int square_work(void *ctx, int task, void *out)
{
    (void)ctx;
    result *r = out;
    r->task = task;
    r->square = task * task;
    r->pid = getpid();
    return task + 10; /* the exit status */
}

static void test_results(void **state)
{
    (void)state;
    kb_pool *pool = NULL;
    kb_error err = {0};
    KB_ASSERT_OK(kb_pool_create(2, sizeof(result), &pool, &err), &err);
    int seen[7] = {0}, next = 0, max_running = 0;
    while (next < 7 || kb_pool_running(pool) > 0) {
        while (next < 7 && kb_pool_has_room(pool))
            KB_ASSERT_OK(kb_pool_start(pool, next++, square_work, NULL, &err), &err);
        if (kb_pool_running(pool) > max_running)
            max_running = kb_pool_running(pool);
        /* full: starting another fails and starts nothing */
        if (!kb_pool_has_room(pool)) {
            kb_error e = {0};
            KB_ASSERT_STATUS(kb_pool_start(pool, 99, square_work, NULL, &e), KB_EFAIL, &e);
            assert_int_equal(kb_pool_running(pool), 2);
        }
        kb_pool_done d;
        result r;
        KB_ASSERT_OK(kb_pool_wait(pool, &d, &r, &err), &err);
        assert_true(d.task >= 0 && d.task < 7);
        assert_true(d.have_result);
        assert_int_equal(r.task, d.task);
        assert_int_equal(r.square, d.task * d.task);
        assert_int_equal(r.pid, d.pid);
        assert_true(WIFEXITED(d.wait_status));
        assert_int_equal(WEXITSTATUS(d.wait_status), d.task + 10);
        assert_true(d.seconds >= 0.0 && d.seconds < 60.0);
        seen[d.task]++;
    }
    assert_int_equal(max_running, 2);
    for (int i = 0; i < 7; i++)
        assert_int_equal(seen[i], 1);
    /* nothing running: waiting is an error, not a hang */
    kb_pool_done d;
    result r;
    kb_error e = {0};
    KB_ASSERT_STATUS(kb_pool_wait(pool, &d, &r, &e), KB_EFAIL, &e);
    kb_pool_destroy(&pool);
    assert_null(pool);
    kb_pool_destroy(&pool);
    kb_pool_destroy(NULL);
    /* bad sizes */
    kb_error e1 = {0}, e2 = {0};
    KB_ASSERT_STATUS(kb_pool_create(0, 0, &pool, &e1), KB_EINPUT, &e1);
    KB_ASSERT_STATUS(kb_pool_create(2, 1 << 20, &pool, &e2), KB_EINPUT, &e2);
    assert_null(pool);
}

static int crash_work(void *ctx, int task, void *out)
{
    (void)ctx;
    (void)task;
    (void)out;
    raise(SIGKILL);
    return 0;
}

static void test_worker_dies(void **state)
{
    (void)state;
    kb_pool *pool = NULL;
    kb_error err = {0};
    KB_ASSERT_OK(kb_pool_create(1, sizeof(result), &pool, &err), &err);
    KB_ASSERT_OK(kb_pool_start(pool, 3, crash_work, NULL, &err), &err);
    kb_pool_done d;
    result r;
    memset(&r, 0x55, sizeof r);
    KB_ASSERT_OK(kb_pool_wait(pool, &d, &r, &err), &err);
    assert_int_equal(d.task, 3);
    assert_false(d.have_result);
    assert_true(WIFSIGNALED(d.wait_status));
    assert_int_equal(WTERMSIG(d.wait_status), SIGKILL);
    assert_int_equal(r.task, 0); /* zeroed, not stale */
    assert_int_equal(r.square, 0);
    kb_pool_destroy(&pool);
}

/* A worker that tells the test its pid through fd and then waits forever. */
static int sleep_work(void *ctx, int task, void *out)
{
    (void)task;
    (void)out;
    int fd = *(const int *)ctx;
    pid_t me = getpid();
    if (write(fd, &me, sizeof me) != (ssize_t)sizeof me)
        return 1;
    for (;;)
        pause();
}

/* Waits (at most 10 s) for pid, a child of this process, to end; returns its
 * wait status, or -1 when it still runs (it is killed then). */
static int reap_within(pid_t pid)
{
    for (int i = 0; i < 1000; i++) {
        int ws = 0;
        pid_t r = waitpid(pid, &ws, WNOHANG);
        if (r == pid)
            return ws;
        struct timespec ts = {0, 10 * 1000 * 1000};
        nanosleep(&ts, NULL);
    }
    kill(pid, SIGKILL);
    waitpid(pid, NULL, 0);
    return -1;
}

/* The parent of two running workers is killed with SIGKILL (no handler, no
 * cleanup can run): both workers die too. This process is a subreaper, so
 * the orphaned workers become its children and their end can be waited for
 * and its cause checked. */
static void test_workers_die_with_parent(void **state)
{
    (void)state;
    assert_int_equal(prctl(PR_SET_CHILD_SUBREAPER, 1), 0);
    int fds[2];
    assert_int_equal(pipe(fds), 0);
    pid_t parent = fork();
    assert_true(parent >= 0);
    if (parent == 0) { /* the pool's parent */
        close(fds[0]);
        kb_pool *pool = NULL;
        kb_error err = {0};
        if (kb_pool_create(2, 0, &pool, &err) != KB_OK)
            _exit(1);
        for (int i = 0; i < 2; i++)
            if (kb_pool_start(pool, i, sleep_work, &fds[1], &err) != KB_OK)
                _exit(1);
        for (;;)
            pause();
    }
    close(fds[1]);
    pid_t workers[2];
    for (int i = 0; i < 2; i++)
        assert_int_equal(read(fds[0], &workers[i], sizeof workers[i]), (ssize_t)sizeof workers[i]);
    close(fds[0]);
    for (int i = 0; i < 2; i++)
        assert_int_equal(kill(workers[i], 0), 0); /* running */
    assert_int_equal(kill(parent, SIGKILL), 0);
    int ws = 0;
    assert_int_equal(waitpid(parent, &ws, 0), parent);
    assert_true(WIFSIGNALED(ws));
    for (int i = 0; i < 2; i++) {
        int w = reap_within(workers[i]);
        if (w == -1)
            fail_msg("worker %d (pid %ld) still ran 10 s after its parent was killed", i,
                     (long)workers[i]);
        assert_true(WIFSIGNALED(w));
        assert_int_equal(WTERMSIG(w), SIGKILL);
    }
    assert_int_equal(prctl(PR_SET_CHILD_SUBREAPER, 0), 0);
}

/* kb_pool_destroy with workers running stops and reaps them. */
static void test_destroy_stops_workers(void **state)
{
    (void)state;
    int fds[2];
    assert_int_equal(pipe(fds), 0);
    kb_pool *pool = NULL;
    kb_error err = {0};
    KB_ASSERT_OK(kb_pool_create(1, 0, &pool, &err), &err);
    KB_ASSERT_OK(kb_pool_start(pool, 0, sleep_work, &fds[1], &err), &err);
    pid_t w;
    assert_int_equal(read(fds[0], &w, sizeof w), (ssize_t)sizeof w);
    close(fds[0]);
    close(fds[1]);
    assert_int_equal(kill(w, 0), 0);
    kb_pool_destroy(&pool);
    errno = 0;
    assert_int_equal(kill(w, 0), -1); /* gone and reaped: no zombie left */
    assert_int_equal(errno, ESRCH);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_results),
        cmocka_unit_test(test_worker_dies),
        cmocka_unit_test(test_workers_die_with_parent),
        cmocka_unit_test(test_destroy_stops_workers),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
