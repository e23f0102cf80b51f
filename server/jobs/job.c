/*
 * The job pool: a libuv loop on a thread of its own picks runnable optimization jobs
 * and runs each on libuv's thread pool as a CMA-ES run (lk/optrun.h), writing progress
 * and a checkpoint per generation and the result as a new step. With the Slurm executor
 * the same loop runs slurm.c's rounds instead, and batch runs on the cluster write
 * through the API what the workers write here.
 *
 * DESIGN
 *  - Threads. libmicrohttpd threads only call job_wake() (uv_async_send). The loop
 *    thread picks jobs and queues them with uv_queue_work(); completion comes back in
 *    after_work() on the loop thread. A one-second timer picks up not_before times and
 *    leases that expired. The pool is sized by --workers (UV_THREADPOOL_SIZE).
 *  - Leases. store_job_pick() takes a job and increments its lease token, the fencing
 *    token every later write of the run carries (WHERE lease_token = ?). A run whose
 *    write changes nothing has lost its job and stops without writing again. The
 *    picker never takes a job this process leased itself, so a slow generation cannot
 *    make it run twice here; a lease held by a process that is gone (kill -9) is
 *    expired at start so the job resumes at once.
 *  - Checkpoints. After every generation the run writes its progress and the optimizer
 *    state in one UPDATE; a restarted run rebuilds CMA-ES from that blob and continues
 *    bit-identically, so the result equals an uninterrupted run with the same seed.
 *  - Workers do not fail: an error ends the job as 'failed' with its message. Cancel
 *    and pause requests are read back with each progress write and honoured after the
 *    generation; on shutdown runs stop the same way and give their jobs back as
 *    'queued'.
 *  - Executors. With --executor slurm, the loop's wake-ups and its timer queue one
 *    slurm_exec_tick() at a time on the thread pool (it blocks on Slurm's commands);
 *    picking, leases and fencing are the same, the run itself is a batch job
 *    (slurm.c's DESIGN).
 *
 * Thread-safety: job_pool_start()/job_pool_stop() from the main thread; job_wake() and
 * job_pool_wake() from any thread.
 */
#include <errno.h>
#include <math.h>
#include <signal.h>
#include <stdatomic.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

#include <jansson.h>
#include <uv.h>

#include "jobs/job.h"
#include "lk/io.h"
#include "lk/log.h"
#include "lk/optrun.h"
#include "store/store.h"

#define LEASE_S JOB_LEASE_S

struct job_run {
    uv_work_t req;
    struct job_pool *pool;
    int64_t job, token;
    void *blob; /* last checkpoint from the optimizer */
    size_t blob_len;
    char *progress; /* last progress written (JSON text), for its history */
    int lost, cancel, pause, shutdown;
};

struct job_pool {
    struct job_config cfg;
    uv_loop_t loop;
    uv_async_t wake, stop;
    uv_timer_t timer;
    uv_thread_t thread;
    int running; /* runs on the thread pool (local), or the Slurm round in flight */
    atomic_int stopping;
    char owner[128];
    struct slurm_exec *slurm; /* the Slurm executor, or NULL for the local one */
    uv_work_t tick;
    int tick_busy, tick_again;
};

static struct job_pool *active; /* the one pool of this process, for job_wake() */

/* ---------------------------------------------------------------- one run */

static json_t *terms_json(const struct lk_objective_terms *t)
{
    return json_pack("{s:f,s:f,s:f,s:f,s:f,s:b}", "total", t->total, "marker", t->marker,
                     "state", t->state, "joint", t->joint, "singular", t->singular, "valid",
                     t->valid);
}

static json_t *num(double x)
{
    return isfinite(x) ? json_real(x) : json_null();
}

/* At most this many points in a job's progress history; older halves are thinned. */
#define HISTORY_MAX 400

char *job_progress_text(const json_t *progress, const char *previous)
{
    json_t *o = json_deep_copy(progress);
    json_t *prev = previous ? json_loads(previous, 0, NULL) : NULL;
    json_t *hist = json_object_get(prev, "history");
    hist = json_is_array(hist) ? json_deep_copy(hist) : json_array();
    if (!o || !hist) {
        json_decref(o);
        json_decref(prev);
        json_decref(hist);
        return NULL;
    }
    json_object_del(o, "history");
    json_array_append_new(hist, json_pack("[O,O,O,O,O]", json_object_get(o, "generation"),
                                          json_object_get(o, "evaluations"),
                                          json_object_get(o, "best"),
                                          json_object_get(o, "marker_rms"),
                                          json_object_get(o, "sigma_min_min")));
    if (json_array_size(hist) > HISTORY_MAX) /* keep every other point, and the last */
        for (size_t i = 1; i + 1 < json_array_size(hist); i++)
            json_array_remove(hist, i);
    json_object_set_new(o, "history", hist);
    char *text = json_dumps(o, JSON_COMPACT);
    json_decref(o);
    json_decref(prev);
    return text;
}

static int on_progress(void *ctx, const struct lk_optrun_progress *p)
{
    struct job_run *r = ctx;
    json_t *o = json_pack("{s:I,s:I,s:o,s:o,s:o,s:o,s:o,s:o}", "generation",
                          (json_int_t)p->generation, "evaluations", (json_int_t)p->evaluations,
                          "best", num(p->best), "mean", num(p->mean), "sigma", num(p->sigma),
                          "marker_rms", num(p->terms.marker_rms), "sigma_min_min",
                          num(p->terms.sigma_min_min), "terms", terms_json(&p->terms));
    char *text = o ? job_progress_text(o, r->progress) : NULL;
    json_decref(o);
    int cancel = 0, pause = 0;
    int rc = text ? store_job_progress(r->job, r->token, text, r->blob, r->blob_len,
                                       (int64_t)time(NULL), LEASE_S, &cancel, &pause)
                  : STORE_ERROR;
    free(r->progress);
    r->progress = text; /* the history goes on from here */
    if (rc == STORE_CONFLICT) {
        r->lost = 1;
        return 1;
    }
    r->cancel = cancel;
    r->pause = pause;
    r->shutdown = atomic_load(&r->pool->stopping);
    return cancel || pause || r->shutdown;
}

static void on_checkpoint(void *ctx, const void *blob, size_t n)
{
    struct job_run *r = ctx;
    void *copy = malloc(n);
    if (!copy)
        return; /* keep the previous one */
    memcpy(copy, blob, n);
    free(r->blob);
    r->blob = copy;
    r->blob_len = n;
}

static void finish(struct job_run *r, const char *state, const char *error,
                   const char *assembly, const char *summary)
{
    int64_t step = 0;
    int rc = store_job_finish(r->job, r->token, state, NULL, error, assembly,
                              assembly ? "[]" : NULL, summary, &step);
    if (rc == STORE_CONFLICT)
        lk_log(LK_LOG_WARN, "jobs", "job %lld: lease lost before it could finish as %s",
               (long long)r->job, state);
    else if (rc != STORE_OK)
        lk_log(LK_LOG_ERROR, "jobs", "job %lld: could not record its end (%s)",
               (long long)r->job, state);
    else
        lk_log(LK_LOG_INFO, "jobs", "job %lld %s%s%s", (long long)r->job, state,
               error ? ": " : "", error ? error : "");
}

static void work(uv_work_t *req)
{
    struct job_run *r = req->data;
    struct store_job j;
    struct store_step st = {0};
    struct lk_assembly a;
    struct lk_error err;
    lk_assembly_init(&a);
    if (store_job_get(r->job, 0, 1, &j) != STORE_OK) {
        finish(r, "failed", "the job could not be read", NULL, NULL);
        return;
    }
    r->progress = j.progress ? strdup(j.progress) : NULL; /* a resumed run's history */
    if (store_step_get(j.design_id, j.step_id, 1, &st) != STORE_OK || !st.assembly) {
        finish(r, "failed", "the job's design step no longer exists", NULL, NULL);
        goto out;
    }
    if (lk_io_read_assembly(st.assembly, strlen(st.assembly), &a, &err) != 0) {
        char msg[320];
        snprintf(msg, sizeof msg, "the step's assembly does not read: %s: %s", err.path,
                 err.text);
        finish(r, "failed", msg, NULL, NULL);
        goto out;
    }
    struct lk_optrun_options opt;
    lk_optrun_defaults(&opt);
    opt.evals = j.evals;
    opt.seed = (uint64_t)j.seed;
    opt.threads = 1; /* the pool's workers are the parallelism */
    opt.progress = on_progress;
    opt.checkpoint = on_checkpoint;
    opt.ctx = r;
    opt.resume = j.checkpoint;
    opt.resume_len = j.checkpoint_len;
    struct lk_optrun_result res;
    if (lk_optrun(&a, NULL, &opt, &res, &err) != 0) {
        finish(r, "failed", err.text, NULL, NULL);
        goto out;
    }
    if (r->lost) {
        lk_log(LK_LOG_WARN, "jobs", "job %lld: lease lost; stopping without writing",
               (long long)r->job);
    } else if (r->cancel) {
        finish(r, "cancelled", NULL, NULL, NULL);
    } else if (r->pause) {
        finish(r, "paused", NULL, NULL, NULL);
    } else if (r->shutdown && res.canceled) {
        finish(r, "queued", NULL, NULL, NULL);
    } else {
        char *text = lk_io_write_assembly(&res.assembly);
        json_t *sum = json_pack("{s:s,s:I,s:I,s:I,s:s,s:o,s:o,s:o,s:o,s:o,s:o}", "kind",
                                "optimize", "job", (json_int_t)r->job, "evaluations",
                                (json_int_t)res.evaluations, "seed", (json_int_t)j.seed,
                                "stop", res.stop, "before", terms_json(&res.before), "after",
                                terms_json(&res.after), "marker_rms_before",
                                num(res.before.marker_rms), "marker_rms_after",
                                num(res.after.marker_rms), "sigma_min_min_before",
                                num(res.before.sigma_min_min), "sigma_min_min_after",
                                num(res.after.sigma_min_min));
        char *stext = sum ? json_dumps(sum, JSON_COMPACT | JSON_PRESERVE_ORDER) : NULL;
        if (text && stext)
            finish(r, "done", NULL, text, stext);
        else
            finish(r, "failed", "out of memory writing the result", NULL, NULL);
        free(text);
        free(stext);
        json_decref(sum);
    }
    lk_optrun_result_release(&res);
out:
    lk_assembly_release(&a);
    store_step_release(&st);
    store_job_release(&j);
}

/* ---------------------------------------------------------------- the loop */

static void schedule(struct job_pool *p);

static void after_work(uv_work_t *req, int status)
{
    (void)status;
    struct job_run *r = req->data;
    struct job_pool *p = r->pool;
    free(r->blob);
    free(r->progress);
    free(r);
    p->running--;
    if (atomic_load(&p->stopping)) {
        if (p->running == 0)
            uv_stop(&p->loop);
        return;
    }
    schedule(p);
}

/* ---------------------------------------------------------------- the Slurm executor */

/* One Slurm round at a time runs on the pool (it blocks on sbatch, squeue...). */
static void tick_work(uv_work_t *req)
{
    struct job_pool *p = req->data;
    slurm_exec_tick(p->slurm, atomic_load(&p->stopping));
}

static void kick(struct job_pool *p);

static void tick_done(uv_work_t *req, int status)
{
    (void)status;
    struct job_pool *p = req->data;
    p->tick_busy = 0;
    p->running--;
    if (atomic_load(&p->stopping)) {
        if (p->running == 0)
            uv_stop(&p->loop);
        return;
    }
    if (p->tick_again)
        kick(p);
}

/* Run a round now, or right after the one in flight. */
static void kick(struct job_pool *p)
{
    if (p->tick_busy) {
        p->tick_again = 1;
        return;
    }
    p->tick_again = 0;
    p->tick.data = p;
    if (uv_queue_work(&p->loop, &p->tick, tick_work, tick_done) == 0) {
        p->tick_busy = 1;
        p->running++;
    }
}

/* ---------------------------------------------------------------- picking */

static void schedule(struct job_pool *p)
{
    if (p->slurm) {
        if (!atomic_load(&p->stopping))
            kick(p);
        return;
    }
    while (!atomic_load(&p->stopping) && p->running < p->cfg.workers) {
        int64_t job, token;
        int rc = store_job_pick((int64_t)time(NULL), p->owner, LEASE_S, &job, &token);
        if (rc != STORE_OK)
            return;
        struct job_run *r = calloc(1, sizeof *r);
        if (!r) {
            /* Give it back; the timer tries again. */
            store_job_finish(job, token, "queued", NULL, NULL, NULL, NULL, NULL, NULL);
            return;
        }
        r->pool = p;
        r->job = job;
        r->token = token;
        r->req.data = r;
        if (uv_queue_work(&p->loop, &r->req, work, after_work) != 0) {
            store_job_finish(job, token, "queued", NULL, NULL, NULL, NULL, NULL, NULL);
            free(r);
            return;
        }
        p->running++;
        lk_log(LK_LOG_INFO, "jobs", "job %lld started (lease %lld)", (long long)job,
               (long long)token);
    }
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
    if (p->running == 0)
        uv_stop(&p->loop);
}

static void loop_main(void *arg)
{
    struct job_pool *p = arg;
    schedule(p);
    uv_run(&p->loop, UV_RUN_DEFAULT);
}

static void close_cb(uv_handle_t *h)
{
    (void)h;
}

/* Whether lease `owner` ("host:pid:random") is of a process of `host` that is gone
 * (kill -9, a crash): its job then resumes without waiting out the lease. */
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

struct job_pool *job_pool_start(const struct job_config *cfg)
{
    struct job_pool *p = calloc(1, sizeof *p);
    if (!p)
        return NULL;
    p->cfg = *cfg;
    if (p->cfg.workers < 1)
        p->cfg.workers = 1;
    char num[16];
    snprintf(num, sizeof num, "%d", p->cfg.workers > 1024 ? 1024 : p->cfg.workers);
    setenv("UV_THREADPOOL_SIZE", num, 1);
    char host[64] = "localhost";
    gethostname(host, sizeof host - 1);
    for (char *c = host; *c; c++)
        if (*c == ':')
            *c = '-';
    unsigned rnd = 0;
    store_random(&rnd, sizeof rnd);
    snprintf(p->owner, sizeof p->owner, "%s:%ld:%08x", host, (long)getpid(), rnd);
    store_job_reclaim(owner_gone, host);
    if (p->cfg.executor == JOB_EXECUTOR_SLURM &&
        !(p->slurm = slurm_exec_new(&p->cfg.slurm, p->owner, LEASE_S)))
        goto fail;
    if (uv_loop_init(&p->loop) != 0)
        goto fail;
    uv_async_init(&p->loop, &p->wake, on_wake);
    uv_async_init(&p->loop, &p->stop, on_stop);
    uv_timer_init(&p->loop, &p->timer);
    p->wake.data = p->stop.data = p->timer.data = p;
    uv_timer_start(&p->timer, on_timer, 1000, 1000);
    if (uv_thread_create(&p->thread, loop_main, p) != 0) {
        uv_close((uv_handle_t *)&p->wake, close_cb);
        uv_close((uv_handle_t *)&p->stop, close_cb);
        uv_close((uv_handle_t *)&p->timer, close_cb);
        uv_run(&p->loop, UV_RUN_DEFAULT);
        uv_loop_close(&p->loop);
        goto fail;
    }
    active = p;
    return p;
fail:
    slurm_exec_free(p->slurm);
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
    uv_close((uv_handle_t *)&p->wake, close_cb);
    uv_close((uv_handle_t *)&p->stop, close_cb);
    uv_close((uv_handle_t *)&p->timer, close_cb);
    uv_run(&p->loop, UV_RUN_DEFAULT);
    uv_loop_close(&p->loop);
    store_job_release_leases(p->owner);
    slurm_exec_free(p->slurm);
    free(p);
}
