/*
 * The job pool: worker threads that run queued optimization jobs (CMA-ES on a design
 * step) and record their progress, checkpoints and results in the jobs table.
 *
 * DESIGN (to be implemented by the runner; only the start/stop skeleton exists):
 *  - A libuv loop runs on a thread of its own. libmicrohttpd threads never call libuv
 *    except uv_async_send() (job_pool_wake()), which makes the loop look for runnable
 *    jobs. A uv_timer also wakes it for not_before times and lease renewals.
 *  - The loop picks runnable jobs (state 'queued' or 'running' with an expired lease,
 *    not_before <= now), fairly across teams: the team with the fewest running jobs
 *    first, then priority, then age. It takes a lease in one UPDATE:
 *      UPDATE jobs SET state='running', lease_owner=?, lease_token=lease_token+1,
 *             lease_expires=? WHERE id=? AND lease_token=?
 *    and hands the job to uv_queue_work(); the new lease_token is the fencing token.
 *  - A worker (work_cb, on libuv's thread pool, sized by --workers via
 *    UV_THREADPOOL_SIZE) opens its own sqlite3 connection (store_db()), rebuilds the
 *    optimizer from the checkpoint blob (or from the seed), runs generations, and after
 *    each one writes progress + checkpoint with WHERE id=? AND lease_token=?; zero rows
 *    changed means the lease was lost and the worker stops without writing. It checks
 *    cancel_requested / pause_requested between generations.
 *  - Workers do not fail: errors are recorded in the job (state 'failed', error). The
 *    result step is added with store_step_add() as a new step whose parent is the job's
 *    step, and recorded in result_step; completion arrives in after_work_cb on the loop
 *    thread, which picks the next job.
 *  - On shutdown the loop stops taking jobs, asks workers to stop after their current
 *    generation (their checkpoint is then written), and releases the leases (state back
 *    to 'queued'), so a restart resumes every job from its last checkpoint; after
 *    kill -9 the leases simply expire.
 *
 * Thread-safety: job_pool_start/stop from the main thread only; job_pool_wake from any.
 */
#ifndef LK_JOB_H
#define LK_JOB_H

struct job_pool;

struct job_config {
    int workers; /* worker threads */
};

/* Start the pool (no jobs run yet in this build). NULL on failure. */
struct job_pool *job_pool_start(const struct job_config *cfg);

/* Ask the pool to look for runnable jobs; safe from any thread. */
void job_pool_wake(struct job_pool *pool);

/* Stop: no new jobs, running ones checkpoint and release their lease. Frees `pool`. */
void job_pool_stop(struct job_pool *pool);

#endif
