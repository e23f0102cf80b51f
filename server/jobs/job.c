/*
 * The job table: a libuv loop on a thread of its own picks runnable jobs, takes their
 * leases and hands them to the executor (jobs/executor.h), which runs them: in worker
 * threads (local.c) or as Slurm batch runs (slurm.c). The loop knows no executor and no
 * job kind; it only calls the executor's ops.
 *
 * DESIGN
 *  - Threads. libmicrohttpd threads only call job_wake() (uv_async_send). A wake-up, a
 *    one-second timer (not_before times, expired leases) and the end of a run each
 *    start a round: the executor's poll, then store_job_pick() while it has room,
 *    handing each job to its submit op. An executor whose ops do not block (local)
 *    has its rounds on the loop thread; one whose ops block on commands (Slurm) has
 *    them on libuv's thread pool, one at a time, a round asked for meanwhile running
 *    right after.
 *  - Leases. store_job_pick() takes a job and increments its lease token, the fencing
 *    token every later write of the run carries (WHERE lease_token = ?). A run whose
 *    write changes nothing has lost its job and stops without writing again. The
 *    picker never takes a job this process leased itself, so a slow generation cannot
 *    make it run twice here; a lease held by a process that is gone (kill -9) is
 *    expired at start so the job resumes at once.
 *  - Stopping. No more rounds start; runs on the loop stop after their generation and
 *    give their jobs back as 'queued'; when none is left the loop ends and the leases
 *    still held are released (a Slurm batch run's for the next daemon to adopt).
 *
 * Thread-safety: job_pool_start()/job_pool_stop() from the main thread; job_wake() and
 * job_pool_wake() from any thread.
 */
#include <errno.h>
#include <signal.h>
#include <stdatomic.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

#include <uv.h>

#include "jobs/executor.h"
#include "jobs/job.h"
#include "lk/log.h"
#include "store/store.h"

#define LEASE_S JOB_LEASE_S

struct job_pool {
    struct job_executor *ex;
    struct job_env env;
    uv_loop_t loop;
    uv_async_t wake, stop;
    uv_timer_t timer;
    uv_thread_t thread;
    atomic_int stopping;
    char owner[128];
    uv_work_t round; /* the round on the thread pool (a blocking executor) */
    int round_busy, round_again;
};

static struct job_pool *active; /* the one pool of this process, for job_wake() */

/* ---------------------------------------------------------------- rounds */

/* One round: the executor watches its runs, then takes runnable jobs while it has room.
 */
static void pick(struct job_pool *p)
{
    struct job_executor *ex = p->ex;
    int stopping = atomic_load(&p->stopping);
    if (ex->ops->poll(ex, stopping) != 0 || stopping)
        return;
    while (!atomic_load(&p->stopping) && ex->ops->room(ex) > 0) {
        int64_t job, token;
        if (store_job_pick((int64_t)time(NULL), p->owner, LEASE_S, &job, &token) !=
            STORE_OK)
            return;
        if (ex->ops->submit(ex, job, token) != 0)
            return;
    }
}

/* End the loop once nothing of the pool runs on it any more. */
static void stop_if_idle(struct job_pool *p)
{
    if (!p->round_busy && p->ex->ops->running(p->ex) == 0)
        uv_stop(&p->loop);
}

static void schedule(struct job_pool *p);

static void round_work(uv_work_t *req)
{
    pick(req->data);
}

static void round_done(uv_work_t *req, int status)
{
    (void)status;
    struct job_pool *p = req->data;
    p->round_busy = 0;
    if (atomic_load(&p->stopping))
        stop_if_idle(p);
    else if (p->round_again)
        schedule(p);
}

/* A round now: here, or on the thread pool (right after the one in flight). */
static void schedule(struct job_pool *p)
{
    if (atomic_load(&p->stopping))
        return;
    if (!p->ex->ops->blocking) {
        pick(p);
        return;
    }
    if (p->round_busy) {
        p->round_again = 1;
        return;
    }
    p->round_again = 0;
    p->round.data = p;
    if (uv_queue_work(&p->loop, &p->round, round_work, round_done) == 0)
        p->round_busy = 1;
}

/* The executor's env.ended: a run on the loop has ended. */
static void run_ended(const struct job_env *env)
{
    struct job_pool *p = env->ctx;
    if (atomic_load(&p->stopping))
        stop_if_idle(p);
    else
        schedule(p);
}

static void on_wake(uv_async_t *h)
{
    schedule(h->data);
}

static void on_timer(uv_timer_t *h)
{
    schedule(h->data);
}

static void on_stop(uv_async_t *h)
{
    struct job_pool *p = h->data;
    uv_timer_stop(&p->timer);
    stop_if_idle(p);
}

static void loop_main(void *arg)
{
    struct job_pool *p = arg;
    schedule(p);
    uv_run(&p->loop, UV_RUN_DEFAULT);
}

/* ---------------------------------------------------------------- lifetime */

static void close_cb(uv_handle_t *h)
{
    (void)h;
}

/* Whether lease `owner` ("host:pid:random") is of a process of `host` that is gone. */
static int owner_gone(void *host, int64_t job, const char *owner)
{
    char h[64];
    long pid = 0;
    if (sscanf(owner, "%63[^:]:%ld:", h, &pid) != 2 || strcmp(h, host) != 0 || pid <= 0 ||
        kill((pid_t)pid, 0) == 0 || errno != ESRCH)
        return 0;
    lk_log(LK_LOG_INFO, "jobs",
           "job %lld: its process is gone; resuming from its checkpoint", (long long)job);
    return 1;
}

/* Close the loop's handles and the loop (after its thread ended, or without one). */
static void close_loop(struct job_pool *p)
{
    uv_close((uv_handle_t *)&p->wake, close_cb);
    uv_close((uv_handle_t *)&p->stop, close_cb);
    uv_close((uv_handle_t *)&p->timer, close_cb);
    uv_run(&p->loop, UV_RUN_DEFAULT);
    uv_loop_close(&p->loop);
}

struct job_pool *job_pool_start(struct job_executor *ex)
{
    struct job_pool *p = calloc(1, sizeof *p);
    if (!p) {
        ex->ops->free(ex);
        return NULL;
    }
    p->ex = ex;
    char host[64] = "localhost";
    gethostname(host, sizeof host - 1);
    for (char *c = host; *c; c++)
        if (*c == ':')
            *c = '-';
    unsigned rnd = 0;
    store_random(&rnd, sizeof rnd);
    snprintf(p->owner, sizeof p->owner, "%s:%ld:%08x", host, (long)getpid(), rnd);
    store_job_reclaim(owner_gone, host);
    if (uv_loop_init(&p->loop) != 0)
        goto fail;
    p->env = (struct job_env){.loop = &p->loop,
                              .owner = p->owner,
                              .lease_s = LEASE_S,
                              .stopping = &p->stopping,
                              .ended = run_ended,
                              .ctx = p};
    uv_async_init(&p->loop, &p->wake, on_wake);
    uv_async_init(&p->loop, &p->stop, on_stop);
    uv_timer_init(&p->loop, &p->timer);
    p->wake.data = p->stop.data = p->timer.data = p;
    uv_timer_start(&p->timer, on_timer, 1000, 1000);
    if (ex->ops->attach(ex, &p->env) != 0 ||
        uv_thread_create(&p->thread, loop_main, p) != 0) {
        close_loop(p);
        goto fail;
    }
    active = p;
    return p;
fail:
    ex->ops->free(ex);
    free(p);
    return NULL;
}

void job_pool_wake(struct job_pool *p)
{
    if (p && !atomic_load(&p->stopping))
        uv_async_send(&p->wake);
}

void job_wake(void)
{
    job_pool_wake(active);
}

void job_pool_stop(struct job_pool *p)
{
    if (!p)
        return;
    atomic_store(&p->stopping, 1);
    uv_async_send(&p->stop);
    uv_thread_join(&p->thread);
    active = NULL;
    close_loop(p);
    store_job_release_leases(p->owner);
    p->ex->ops->free(p->ex);
    free(p);
}
