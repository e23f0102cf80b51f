/*
 * The job pool: worker threads that run queued optimization jobs (CMA-ES on a design
 * step) and record their progress, checkpoints and results in the jobs table, or, with
 * the Slurm executor, batch runs on a cluster that do the same through the API
 * (jobs/slurm.h). The design (threads, leases, checkpoints) is described at the top of
 * job.c.
 *
 * Thread-safety: job_pool_start/stop from the main thread only; job_pool_wake and
 * job_wake from any.
 */
#ifndef LK_JOB_H
#define LK_JOB_H

#include <jansson.h>

#include "jobs/slurm.h"

/* Seconds a lease lasts without a progress write (or, for a batch run, an extension). */
#define JOB_LEASE_S 120

struct job_pool;

enum job_executor {
    JOB_EXECUTOR_LOCAL = 0, /* CMA-ES in the pool's worker threads */
    JOB_EXECUTOR_SLURM,     /* sbatch per job (jobs/slurm.h) */
};

struct job_config {
    int workers; /* worker threads (local executor) */
    enum job_executor executor;
    struct slurm_config slurm; /* for JOB_EXECUTOR_SLURM; its strings are copied */
};

/* Start the pool: jobs left by a dead process are resumed. NULL on failure. */
struct job_pool *job_pool_start(const struct job_config *cfg);

/* Ask the pool to look for runnable jobs; safe from any thread. */
void job_pool_wake(struct job_pool *pool);

/*
 * Progress JSON text for the jobs table: `progress` (borrowed) plus a "history" of
 * [generation, evaluations, best, marker_rms, sigma_min_min] points carried over from
 * the `previous` progress text (may be NULL) with this one appended, thinned to at most
 * a few hundred points. Caller frees; NULL when out of memory.
 */
char *job_progress_text(const json_t *progress, const char *previous);

/* Wake the running pool of this process, if any; safe from any thread. */
void job_wake(void);

/* Stop: no new jobs, running ones checkpoint and release their lease (batch runs go on,
 * for the next daemon to adopt). Frees `pool`. */
void job_pool_stop(struct job_pool *pool);

#endif
