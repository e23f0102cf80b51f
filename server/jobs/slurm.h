/*
 * The Slurm executor of the job table (--executor slurm, jobs/executor.h): instead of
 * running CMA-ES in a worker thread, each job the table leases is submitted with sbatch
 * as a `linkage job-run` batch run that fetches its spec from the daemon's API, posts
 * progress and a checkpoint after every generation and posts its result
 * (server/cli/cmd_jobrun.c). The daemon side, here, submits, watches the batch runs
 * with squeue, cancels them with scancel, and resubmits a run that died from the job's
 * last checkpoint. The design is described at the top of slurm.c.
 *
 * Thread-safety: its ops block (they run Slurm's commands); the table calls them from
 * one thread-pool thread at a time.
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

struct job_executor;

/* A Slurm executor for job_pool_start(); the strings of `cfg` are copied. NULL when out
 * of memory. */
struct job_executor *slurm_exec_new(const struct slurm_config *cfg);

#endif
