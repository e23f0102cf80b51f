/*
 * The optimization job: a CMA-ES run (lk/optrun.h) on the job's design step that
 * writes its progress and a checkpoint after every generation and its result as a new
 * step, fenced by the lease token; and the progress text with its history, which the
 * batch runs of the Slurm executor post through the API too.
 *
 * DESIGN
 *  - Checkpoints. After every generation the run writes its progress and the optimizer
 *    state in one UPDATE; a restarted run rebuilds CMA-ES from that blob and continues
 *    bit-identically, so the result equals an uninterrupted run with the same seed.
 *  - A run whose progress write changes nothing has lost its lease and stops without
 *    writing again.
 *  - Runs do not fail: an error ends the job as 'failed' with its message. Cancel and
 *    pause requests are read back with each progress write and honoured after the
 *    generation; on shutdown runs stop the same way and give their jobs back as
 *    'queued'.
 *
 * Thread-safety: a run touches only its own state and the store; any thread.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include <jansson.h>

#include "jobs/executor.h"
#include "jobs/job.h"
#include "lk/io.h"
#include "lk/log.h"
#include "lk/optrun.h"
#include "store/store.h"

struct job_run {
    const struct job_env *env;
    int64_t job, token;
    char *progress; /* last progress written (JSON text), for its history */
    int lost, cancel, pause, shutdown;
};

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
    json_t *o = lk_io_optrun_progress_to_json(p);
    char *text = o ? job_progress_text(o, r->progress) : NULL;
    json_decref(o);
    int cancel = 0, pause = 0;
    int rc = text ? store_job_progress(r->job, r->token, text, p->checkpoint,
                                       p->checkpoint_len,
                                       (int64_t)time(NULL), r->env->lease_s, &cancel,
                                       &pause)
                  : STORE_ERROR;
    free(r->progress);
    r->progress = text; /* the history goes on from here */
    if (rc == STORE_CONFLICT) {
        r->lost = 1;
        return 1;
    }
    r->cancel = cancel;
    r->pause = pause;
    r->shutdown = atomic_load(r->env->stopping);
    return cancel || pause || r->shutdown;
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

/* The run of job `r->job`, read from the store, to its end. */
static void run(struct job_run *r)
{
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
        json_t *sum = lk_io_optrun_summary_to_json(&res, r->job, j.seed);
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

void job_optimize_run(int64_t job, int64_t token, const struct job_env *env)
{
    struct job_run r = {.env = env, .job = job, .token = token};
    run(&r);
    free(r.progress);
}
