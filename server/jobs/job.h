/*
 * The job table: a loop that picks queued optimization jobs, takes their leases and
 * hands them to an executor, which runs them (jobs/executor.h): the local one in the
 * daemon's worker threads (job_local_new), or the Slurm one as batch runs on a cluster
 * that do the same through the API (jobs/slurm.h). The design (threads, leases) is
 * described at the top of job.c.
 *
 * Thread-safety: job_pool_start/stop from the main thread only; job_pool_wake and
 * job_wake from any.
 */
#ifndef LK_JOB_H
#define LK_JOB_H

#include <jansson.h>

/* Seconds a lease lasts without a progress write (or, for a batch run, an extension). */
#define JOB_LEASE_S 120

struct job_pool;
struct job_executor;

/* The local executor: jobs run in `workers` threads of the daemon (local.c). NULL when
 * out of memory. */
struct job_executor *job_local_new(int workers);

/* Start the table with executor `ex` (taken over, freed by job_pool_stop(), or here on
 * failure): jobs left by a dead process are resumed. NULL on failure. */
struct job_pool *job_pool_start(struct job_executor *ex);

/* Ask the pool to look for runnable jobs; safe from any thread. */
void job_pool_wake(struct job_pool *pool);

/*
 * Progress JSON text for the jobs table (optimize.c): `progress` (borrowed) plus a
 * "history" of [generation, evaluations, best, marker_rms, sigma_min_min] points
 * carried over from the `previous` progress text (may be NULL) with this one appended,
 * thinned to at most a few hundred points. Caller frees; NULL when out of memory.
 */
char *job_progress_text(const json_t *progress, const char *previous);

/* Wake the running pool of this process, if any; safe from any thread. */
void job_wake(void);

/* Stop: no new jobs, running ones checkpoint and release their lease (batch runs go on,
 * for the next daemon to adopt). Frees `pool` and its executor. */
void job_pool_stop(struct job_pool *pool);

#endif
