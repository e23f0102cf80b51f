/*
 * A global optimization run as the programs drive it (run layer, liblkrun.a): CMA-ES
 * (lk/cmaes.h) over a mechanism's design space (lk/optimize.h), the population evaluated
 * on `threads` worker threads with an evaluator each, progress reported and the optimizer
 * state checkpointed every generation, resumable from a checkpoint with a bit-identical
 * continuation. The same seed gives the same result whatever the number of threads. The
 * records of a run (struct lk_optrun_progress, struct lk_optrun_result) are the core's
 * (lk/optimize.h), so that io can write them (lk/io.h).
 *
 * Thread-safety: safe from any thread on distinct arguments; starts and joins its own
 * workers within lk_optrun(). The callbacks run on the calling thread.
 */
#ifndef LK_OPTRUN_H
#define LK_OPTRUN_H

#include <stddef.h>
#include <stdint.h>

#include "lk/optimize.h"

struct lk_optrun_options {
    long long evals;   /* evaluation budget (default 2000) */
    uint64_t seed;
    int threads;       /* default 1 */
    double sigma0;     /* in units of L0 (default 0.05) */
    int lambda;        /* 0: CMA-ES default */
    int restarts;      /* IPOP restarts (population doubled each time), default 0 */
    struct lk_objective_weights weights;
    /* Per generation, with its checkpoint; return non-zero to stop after it (like a
     * cancel). */
    int (*progress)(void *ctx, const struct lk_optrun_progress *p);
    /* Per generation, before `progress`: the checkpoint blob (borrowed for the call). */
    void (*checkpoint)(void *ctx, const void *blob, size_t n);
    void *ctx;
    const void *resume; /* a blob from `checkpoint`, or NULL */
    size_t resume_len;
};

void lk_optrun_defaults(struct lk_optrun_options *o);

/*
 * Optimize `mech` against `target` (the mechanism's own target when NULL). Returns 0, or
 * a negative code with `err` (nothing to optimize, a checkpoint that does not belong to
 * this mechanism, LK_ENOMEM). The progress and the result are the core's records
 * (lk/optimize.h); release the result with lk_optrun_result_release().
 */
int lk_optrun(const struct lk_assembly *mech, const struct lk_target *target,
              const struct lk_optrun_options *opt, struct lk_optrun_result *res,
              struct lk_error *err);

#endif
