/*
 * The local executor (--executor local): each job the table gives it runs in one of the
 * daemon's worker threads, libuv's thread pool sized by --workers, as the job kind's
 * local run (optimize.c).
 *
 * DESIGN: submit() queues the run with uv_queue_work() on the table's loop, whose
 * thread calls every op; the run's completion comes back on that thread, which frees
 * it and tells the table (env.ended) that a worker is free. Leases are kept by the
 * run's progress writes; cancel and pause requests are read back with them.
 *
 * Thread-safety: ops on the table's loop thread only (not blocking).
 */
#include <stdio.h>
#include <stdlib.h>

#include "jobs/executor.h"
#include "jobs/job.h"
#include "lk/log.h"
#include "store/store.h"

struct local {
    struct job_executor base;
    struct job_env env;
    int workers, running;
};

struct local_run {
    uv_work_t req;
    struct local *ex;
    int64_t job, token;
};

static void run_work(uv_work_t *req)
{
    struct local_run *r = req->data;
    job_optimize_run(r->job, r->token, &r->ex->env);
}

static void run_done(uv_work_t *req, int status)
{
    (void)status;
    struct local_run *r = req->data;
    struct local *ex = r->ex;
    free(r);
    ex->running--;
    ex->env.ended(&ex->env);
}

static int local_attach(struct job_executor *base, const struct job_env *env)
{
    struct local *ex = (struct local *)base;
    ex->env = *env;
    /* libuv sizes its pool when the first work is queued, after this. */
    char num[16];
    snprintf(num, sizeof num, "%d", ex->workers > 1024 ? 1024 : ex->workers);
    return setenv("UV_THREADPOOL_SIZE", num, 1) == 0 ? 0 : -1;
}

static int local_poll(struct job_executor *base, int stopping)
{
    (void)base, (void)stopping;
    return 0; /* runs watch themselves, at every progress write */
}

static int local_room(struct job_executor *base)
{
    struct local *ex = (struct local *)base;
    return ex->workers - ex->running;
}

static int local_submit(struct job_executor *base, int64_t job, int64_t token)
{
    struct local *ex = (struct local *)base;
    struct local_run *r = calloc(1, sizeof *r);
    if (r) {
        r->ex = ex;
        r->job = job;
        r->token = token;
        r->req.data = r;
    }
    if (!r || uv_queue_work(ex->env.loop, &r->req, run_work, run_done) != 0) {
        /* Give it back; the table's timer tries again. */
        store_job_finish(job, token, "queued", NULL, NULL, NULL, NULL, NULL, NULL);
        free(r);
        return -1;
    }
    ex->running++;
    lk_log(LK_LOG_INFO, "jobs", "job %lld started (lease %lld)", (long long)job,
           (long long)token);
    return 0;
}

static int local_running(struct job_executor *base)
{
    return ((struct local *)base)->running;
}

static void local_free(struct job_executor *base)
{
    free(base);
}

static const struct job_executor_ops local_ops = {
    .name = "local", .blocking = 0, .attach = local_attach, .poll = local_poll,
    .room = local_room, .submit = local_submit, .running = local_running,
    .free = local_free};

struct job_executor *job_local_new(int workers)
{
    struct local *ex = calloc(1, sizeof *ex);
    if (!ex)
        return NULL;
    ex->base.ops = &local_ops;
    ex->workers = workers < 1 ? 1 : workers;
    return &ex->base;
}
