/*
 * The Slurm executor of the job pool (--executor slurm): instead of running CMA-ES in a
 * worker thread, each leased job is submitted with sbatch as a `linkage job-run` batch
 * run that fetches its spec from the daemon's API, posts progress and a checkpoint after
 * every generation and posts its result (server/cli/cmd_jobrun.c). The daemon side,
 * here, submits, watches the batch runs with squeue, cancels them with scancel, and
 * resubmits a run that died from the job's last checkpoint. The design is described at
 * the top of slurm.c.
 *
 * Thread-safety: not thread-safe. job.c calls slurm_exec_tick() from one libuv pool
 * thread at a time, and slurm_exec_new()/slurm_exec_free() from the main thread.
 */
#ifndef LK_SLURM_H
#define LK_SLURM_H

#include <stddef.h>

struct slurm_config {
    const char *partition; /* NULL or "": the cluster's default partition */
    const char *api_url;   /* how batch runs reach the daemon: "http://host:port" */
    const char *sbatch;    /* "sbatch" (from PATH) or a path; squeue, scancel and
                              scontrol are taken from the same directory */
    const char *linkage;   /* the linkage program, as the compute nodes see it */
    int cpus;              /* --cpus-per-task of each batch run (its lk_optrun threads) */
    int max_jobs;          /* batch runs in flight at most */
    int poll_s;            /* squeue every poll_s seconds */
};

struct slurm_exec;

/*
 * A Slurm executor for the pool whose leases are taken as `owner` for `lease_s` seconds.
 * The strings of `cfg` are copied. NULL when out of memory.
 */
struct slurm_exec *slurm_exec_new(const struct slurm_config *cfg, const char *owner,
                                  int lease_s);

/*
 * One round, blocking (it runs Slurm's commands): adopt batch runs left by a daemon that
 * stopped, honour cancel and pause requests with scancel, keep the leases of live runs,
 * resubmit the runs squeue no longer knows, and, unless `stopping`, lease and submit
 * runnable jobs up to the limit.
 */
void slurm_exec_tick(struct slurm_exec *s, int stopping);

/* Free `s`; batch runs in flight go on (the next daemon adopts them). */
void slurm_exec_free(struct slurm_exec *s);

#endif
