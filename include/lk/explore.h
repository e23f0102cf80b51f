/*
 * Global design search (run layer, liblkrun.a): the whole pipeline from a character to
 * the best mechanism for it. A beam over motor replacements (lk/design.h) gives up to K
 * complete topologies; each is optimized by CMA-ES with IPOP restarts (lk/optrun.h) in
 * rounds of successive halving: every round gives each surviving topology the same
 * budget, continues it from its checkpoint, and keeps the better half by objective
 * (feasible designs, within the sigma floor and the reach limit, first), until one is
 * left. The mechanism that is best after optimization wins; every topology's result is
 * kept as an alternative.
 *
 * A round's tasks are independent (one topology, its budget, its seed and its
 * checkpoint) and deterministic, so they can run on any number of threads, or as the
 * tasks of a batch array, and give the same result: lk_explore() runs them on threads;
 * the functions below it let another executor run the same plan.
 *
 * Thread-safety: safe from any thread on distinct arguments; starts and joins its own
 * workers within the call; the callbacks run on the calling thread.
 */
#ifndef LK_EXPLORE_H
#define LK_EXPLORE_H

#include <stddef.h>
#include <stdint.h>

#include "lk/design.h"
#include "lk/optrun.h"

/* What a progress callback is told. */
enum lk_explore_event_kind {
    LK_EXPLORE_TOPOLOGIES, /* the beam is done: `topologies` complete designs */
    LK_EXPLORE_TASK,       /* one topology finished its task of round `round` */
    LK_EXPLORE_ROUND,      /* round `round` is done; `alive` topologies go on */
};

struct lk_explore_event {
    enum lk_explore_event_kind kind;
    int round, rounds;
    int topology, topologies, alive;
    long long evaluations;               /* of this topology so far (TASK) or all (ROUND) */
    struct lk_objective_terms best;      /* of this topology (TASK) or overall (ROUND) */
    const char *description;             /* the topology's steps (TASK; borrowed) */
};

struct lk_explore_options {
    long long evals;   /* optimization budget over all topologies and rounds */
    int topologies;    /* complete topologies to optimize, K (default 16) */
    int per_motor;     /* candidates tried per motor in the beam (default 4) */
    int restarts;      /* IPOP restarts per topology (default 8) */
    int threads;       /* default 1 */
    uint64_t seed;     /* default 1 */
    struct lk_objective_weights weights; /* with the sigma floor and the reach limit */
    struct lk_search_options search;     /* its max_reach follows weights.max_reach */
    void (*progress)(void *ctx, const struct lk_explore_event *ev);
    /* Checked between tasks: non-zero stops the search after the current round's running
     * tasks; the result then holds what was reached. */
    int (*cancel)(void *ctx);
    void *ctx;
};

void lk_explore_defaults(struct lk_explore_options *o);

/*
 * The evaluation budget that `seconds` buy for `input` on two threads at this solver's
 * nominal speed (a fixed cost model: an evaluation of a cycle of N samples of an
 * n-component mechanism costs about 2 N n microseconds), so that a budget in seconds still gives
 * the same result on any machine and any number of threads; more threads finish sooner.
 */
long long lk_explore_evals_for(const struct lk_assembly *input, double seconds);

/* One topology's outcome. */
struct lk_explore_alternative {
    struct lk_assembly assembly;           /* optimized */
    char *description;                     /* the motor replacements that built it */
    struct lk_objective_terms before, after;
    long long evaluations;
    int rounds;                            /* rounds it took part in */
    int topology;                          /* its index in the beam's order */
};

struct lk_explore_result {
    int n;                                 /* alternatives, best first */
    struct lk_explore_alternative *alt;
    int topologies, rounds;
    long long evaluations;
    int canceled;
};

/* Run the whole search. 0, or a negative code with `err`. Release with
 * lk_explore_result_release(). */
int lk_explore(const struct lk_assembly *input, const struct lk_explore_options *opt,
               struct lk_explore_result *res, struct lk_error *err);
void lk_explore_result_release(struct lk_explore_result *r);

/* ---------------------------------------------------------------- the plan, for executors */

/* Rounds of successive halving for K topologies: 1 + ceil(log2 K). */
int lk_explore_rounds(int topologies);
/* Topologies alive in round r (0-based): ceil(K / 2^r). */
int lk_explore_alive(int topologies, int round);
/* The cumulative evaluation budget of a task of round r: each round spends about evals
 * / rounds, shared by the topologies alive in it. */
long long lk_explore_task_budget(long long evals, int topologies, int round);
/* The seed of topology t's optimization (the same in every round: a continuation). */
uint64_t lk_explore_task_seed(uint64_t seed, int topology);
/* The optimization options of one task (threads 1; the caller sets resume/callbacks). */
void lk_explore_task_options(const struct lk_explore_options *opt, int topology, int round,
                             struct lk_optrun_options *out);
/*
 * The survivors of a round: of the `n` topologies `alive` (indices) with their objective
 * `total` (indexed by topology), the best lk_explore_alive(K, round + 1), ties by index,
 * written back into `alive` in that order. Returns their count.
 */
int lk_explore_select(int topologies, int round, int *alive, int n, const double *total);

#endif
