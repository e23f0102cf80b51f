/*
 * The job pool: worker threads that run queued optimization jobs (CMA-ES on a design
 * step) and record their progress, checkpoints and results in the jobs table. The
 * design (threads, leases, checkpoints) is described at the top of job.c.
 *
 * Thread-safety: job_pool_start/stop from the main thread only; job_pool_wake and
 * job_wake from any.
 */
#ifndef LK_JOB_H
#define LK_JOB_H

struct job_pool;

struct job_config {
    int workers; /* worker threads */
};

/* Start the pool: jobs left by a dead process are resumed. NULL on failure. */
struct job_pool *job_pool_start(const struct job_config *cfg);

/* Ask the pool to look for runnable jobs; safe from any thread. */
void job_pool_wake(struct job_pool *pool);

/* Wake the running pool of this process, if any; safe from any thread. */
void job_wake(void);

/* Stop: no new jobs, running ones checkpoint and release their lease. Frees `pool`. */
void job_pool_stop(struct job_pool *pool);

#endif
