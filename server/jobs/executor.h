/*
 * The executor interface: how the job table (job.c) hands its jobs to whatever runs
 * them. The table picks runnable jobs and takes their leases; an executor starts the
 * run of each job it is given, watches it, honours its cancel and pause requests and
 * ends it in the store (store_job_finish), all fenced by the lease token. Two exist:
 *  - local (local.c): each job runs in one of the daemon's worker threads, as the job
 *    kind's local run (optimize.c's job_optimize_run for optimization jobs);
 *  - slurm (slurm.c): each job is submitted as a batch run on a cluster.
 * Executors never call the table by name; what they need of it is in struct job_env.
 * Another executor is a struct job_executor_ops and a constructor main.c can call; the
 * table's loop does not change.
 *
 * Thread-safety: the table calls the ops of its executor from one thread at a time:
 * the loop thread when the executor's ops do not block, else one thread-pool thread at
 * a time (`blocking`). `attach` and `free` come from the thread that starts and stops
 * the table.
 */
#ifndef LK_JOBS_EXECUTOR_H
#define LK_JOBS_EXECUTOR_H

#include <stdatomic.h>
#include <stdint.h>
#include <uv.h>

/* What the job table gives its executor; valid from `attach` until `free`. */
struct job_env {
    uv_loop_t *loop;            /* the table's loop; an executor whose ops do not block
                                   may queue work on it from its ops */
    const char *owner;          /* the lease owner of this process */
    int lease_s;                /* seconds a lease lasts without being extended */
    const atomic_int *stopping; /* set when the table stops: runs give their jobs back */
    /* A run the executor started on `loop` has ended (call on the loop thread): the
     * table picks again, or finishes stopping when none is left. */
    void (*ended)(const struct job_env *env);
    void *ctx; /* the table's, for `ended` */
};

struct job_executor;

struct job_executor_ops {
    const char *name; /* "local", "slurm" */
    int blocking;     /* its ops block (they run commands): call them off the loop */
    /* Take the table's `env` (copied), before any other op. 0, or -1 on failure. */
    int (*attach)(struct job_executor *ex, const struct job_env *env);
    /* Once a round, before picking: watch the runs in flight (leases, cancel and pause
     * requests, runs that died), also while `stopping`. Nonzero: pick nothing now. */
    int (*poll)(struct job_executor *ex, int stopping);
    /* How many more jobs it takes now. */
    int (*room)(struct job_executor *ex);
    /* Start job `job`, leased with `token`. 0: the run is the executor's, which ends it
     * in the store; -1: it could not start, and gave the job back ('queued'). */
    int (*submit)(struct job_executor *ex, int64_t job, int64_t token);
    /* Runs in flight on the table's loop (the table stops when none is left). */
    int (*running)(struct job_executor *ex);
    /* Free it; runs of its own outside the daemon (batch runs) go on. */
    void (*free)(struct job_executor *ex);
};

/* The base of every executor, its first member. */
struct job_executor {
    const struct job_executor_ops *ops;
};

/* ------------------------------------------------------------------------------------ */
/* Job kinds: what a job does when it runs in the daemon                                */
/* ------------------------------------------------------------------------------------ */

/*
 * An optimization job (optimize.c): CMA-ES on the job's design step, in the calling
 * thread, writing progress and a checkpoint per generation and the result as a new
 * step, fenced by `token`; it stops after a generation on a cancel or pause request,
 * or with the job given back when `env->stopping` is set. Never fails: an error ends
 * the job as 'failed' with its message.
 */
void job_optimize_run(int64_t job, int64_t token, const struct job_env *env);

#endif
