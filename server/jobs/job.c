/*
 * The job pool skeleton: configuration and lifetime only. See job.h for the design the
 * runner follows; TODO(lead): the libuv loop, leases and the CMA-ES workers.
 */
#include <stdlib.h>

#include "jobs/job.h"

struct job_pool {
    struct job_config cfg;
};

struct job_pool *job_pool_start(const struct job_config *cfg)
{
    struct job_pool *pool = calloc(1, sizeof *pool);
    if (pool)
        pool->cfg = *cfg;
    return pool;
}

void job_pool_wake(struct job_pool *pool)
{
    (void)pool;
}

void job_pool_stop(struct job_pool *pool)
{
    free(pool);
}
