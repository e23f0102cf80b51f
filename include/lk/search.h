/*
 * Topology design (PAPER.md section 4.1): "remove one motor, add a link". For a joint
 * motor to remove and a pair of components (a, b), find material points q_a, q_b whose
 * world distance varies least over the current motion (Eq. 2-3), kept away from a
 * degenerate triangle (q_b, motor, q_a) by the area term (Eq. 4); then validate each
 * distinct minimum by simulating the modified assembly through the whole cycle.
 *
 * The work splits so that callers can spread it over threads: lk_search_new() simulates
 * the assembly once; lk_search_minima() handles one pair and lk_search_validate() one
 * minimum, both reading the search read-only (safe from any thread at once); the
 * results depend only on the seed and the pair, never on the thread that computed them.
 * The search itself starts no threads.
 *
 * Layer: core, liblk.a.
 */
#ifndef LK_SEARCH_H
#define LK_SEARCH_H

#include <stdint.h>

#include "lk/assembly.h"
#include "lk/solve.h"

struct lk_search_options {
    int starts;         /* Newton starts per pair, a space-filling set (default 64) */
    uint64_t seed;      /* the set's random shift derives from (seed, a, b) */
    int max_per_pair;   /* distinct minima kept per pair, exact links first (default 32) */
    double area_weight; /* weight of Eq. 4 against the normalised Eq. 3 (default 1e-3) */
    double max_reach;   /* reach limit (lk/reach.h, units of L0): candidates beyond it
                           rank after the others, with the reason (default 1; <= 0: none) */
};

/* Most distinct minima one pair can yield (max_per_pair is capped to it). */
#define LK_SEARCH_MAX_MINIMA 64

/* A local minimum of the candidate objective for one pair. */
struct lk_minimum {
    int a, b;
    double qa[2], qb[2]; /* local points, file units */
    double length;       /* sqrt(l_ab), Eq. 2, file units */
    double variance;     /* delta_ab / l_ab^2: relative variance of the squared distance */
    int exact;           /* variance zero to rounding: the motion has this rigid link */
    double objective;    /* the minimised value (normalised units) */
    int iterations;
};

/* A validated candidate: the modified assembly and its motion. */
struct lk_candidate {
    int motor; /* index in the source assembly */
    struct lk_minimum min;
    int valid;
    double marker_rms, marker_max; /* against the target, divided by L0 */
    double state_rms;              /* RMS of angle and (position / L0) state errors */
    double sigma_min_min;
    double reach, reach_rms;       /* units of L0 (lk/reach.h) */
    int within_reach;              /* reach <= the search's max_reach */
    char reason[160]; /* why it is not valid, or why it ranks last (beyond reach) */
    struct lk_assembly assembly; /* motor removed, link added, target carried over */
    struct lk_motion motion;
};

struct lk_search;

/*
 * Prepare a search on `a` (borrowed; must outlive the search) for removing motor `motor`:
 * simulates the current motion and fixes the target (the assembly's `target`, else its
 * own motion). Fails with LK_EINVAL for the phase driver or a geared crank, LK_ESTATE
 * when `a` does not simulate validly. Caller frees with lk_search_free().
 */
struct lk_search *lk_search_new(const struct lk_assembly *a, int motor, struct lk_error *err);
void lk_search_free(struct lk_search *s);

/*
 * Whether a link between components `a` and `b` can take over motor's job: the new
 * link must couple the part the motor drove to the rest, i.e. a and b must move
 * relative to each other when the motor turns with every other constraint held.
 * Returns 1, or 0 with the reason in `why` (size n, may be NULL).
 */
int lk_search_pair_ok(const struct lk_search *s, int a, int b, char *why, size_t n);

/* All pairs (a < b) that can replace the motor, into pairs[2k], pairs[2k+1]; count. */
int lk_search_pairs(const struct lk_search *s, int *pairs, int max);

/*
 * Distinct local minima for pair (a, b): Newton from a space-filling set of starts (a
 * shifted Halton sequence over the region within reach of each component), each
 * minimum polished on the variance alone, duplicates merged; exact links (zero
 * variance) first, then by objective. Trivial ones (an existing link, a zero-length
 * link) and ones far outside the character are dropped. Returns the count written to
 * `out` (at most `max` and the options' max_per_pair), or a negative code.
 */
int lk_search_minima(const struct lk_search *s, int a, int b,
                     const struct lk_search_options *opt, struct lk_minimum *out, int max);

/*
 * Build the modified assembly for minimum `m` and simulate it; measure its motion
 * error, sigma_min and reach against the search's target (`opt` may be NULL: defaults,
 * for the reach limit). Fills `out` (caller releases with lk_candidate_release()) even
 * when the candidate is not valid; returns 0 or LK_ENOMEM.
 */
int lk_search_validate(const struct lk_search *s, const struct lk_search_options *opt,
                       const struct lk_minimum *m, struct lk_candidate *out);

void lk_candidate_release(struct lk_candidate *c);

/* A ranked list of candidates for one motor, as a candidate search returns it (the
 * threaded search of lk/candidates.h, the auto-design callback of lk/beam.h). */
struct lk_candidates {
    int n;       /* items kept (at most `count`), best first */
    int minima;  /* distinct minima found over all pairs */
    int valid;   /* how many of those validated */
    int pairs;   /* pairs searched */
    struct lk_candidate *items;
};

/* Release every item and the array; `c` is left empty. */
void lk_candidates_release(struct lk_candidates *c);

/* Ranking: valid first, then within reach, then marker_rms, state_rms, larger
 * sigma_min_min; qsort order. */
int lk_candidate_compare(const void *x, const void *y);

/* Default options filled in. */
void lk_search_defaults(struct lk_search_options *opt);

/* The assembly and motion the search works on (borrowed). */
const struct lk_motion *lk_search_motion(const struct lk_search *s);
const struct lk_target *lk_search_target(const struct lk_search *s);

/*
 * Build the modified assembly: remove motor `motor` from `src` and join `a` at `qa` and
 * `b` at `qb` by a new link of the given length (role link). `target` (may be NULL) is
 * copied in as the result's target. `dst` is uninitialised. 0 or LK_ENOMEM/LK_EINVAL.
 */
int lk_replace_motor(const struct lk_assembly *src, int motor, int a, const double qa[2],
                     int b, const double qb[2], double length, const struct lk_target *target,
                     struct lk_assembly *dst);

/*
 * Add an auxiliary dyad: two links joined at world point `joint` (at t = 0), the first
 * pinned to component `a` at local `qa`, the second to `b` at `qb`. `optimize` says
 * whether global optimization may move their pins. Returns 0 or a negative code (with
 * `err`) for bad indices or a degenerate dyad (a link of zero length).
 */
int lk_add_auxiliary(struct lk_assembly *as, int a, const double qa[2], int b,
                     const double qb[2], const double joint[2], int optimize,
                     struct lk_error *err);

/* Default joint for lk_add_auxiliary(): the apex of a right isosceles triangle over the
 * two attachment points at t = 0, on the side away from the assembly's pin centroid. */
void lk_auxiliary_default_joint(const struct lk_assembly *as, int a, const double qa[2],
                                int b, const double qb[2], double joint[2]);

/*
 * Add a crank geared to the phase driver (PAPER.md 6.1, Lanternino): a component of
 * role driver pinned to component `on` at local `q`, turned by a speed motor at `speed`
 * times the input (1, -1, 2, ...) from phase `offset`, drawn with the given length.
 * Later links may take their motion from it. 0 or a negative code with `err`.
 */
int lk_add_crank(struct lk_assembly *as, int on, const double q[2], double speed,
                 double offset, double length, struct lk_error *err);

#endif
