/*
 * Automatic topology design, the beam search (core, liblk.a): replace every joint motor
 * of an input character by a link, choosing the order and the candidates by a beam
 * search on the final motion error, and return a valid mechanism driven by the phase
 * driver alone (and any cranks geared to it). The candidate search is the caller's, an
 * interface struct, since the core starts no threads: the run layer's lk_design_auto()
 * (lk/design.h) plugs in the threaded search of lk/candidates.h.
 *
 * Thread-safety: safe from any thread on distinct arguments, when the searcher is; it
 * calls the searcher and the progress callback on the calling thread. Deterministic
 * when the searcher is.
 */
#ifndef LK_DESIGN_BEAM_H
#define LK_DESIGN_BEAM_H

#include "lk/search.h"

/*
 * The candidate search the beam calls for every open motor of every design it keeps:
 * search motor `motor` of `a` (borrowed for the call) over every pair that can replace
 * it and keep the best `count`, ranked as lk_candidate_compare() does. Returns 0 with
 * `out` filled (the beam takes the items it keeps and releases the list), or a negative
 * code: LK_ENOMEM ends the design, any other code skips that motor for that design.
 */
struct lk_design_searcher {
    int (*search)(void *ctx, const struct lk_assembly *a, int motor, int count,
                  struct lk_candidates *out);
    void *ctx;
};

struct lk_design_beam_options {
    int beam;      /* designs kept after each step (W); < 1 counts as 1 */
    int per_motor; /* candidates tried per motor and design; < 1 counts as 1 */
    /* Called after each step with the best design's error and its step log. */
    void (*progress)(void *ctx, int step, double marker_rms, const char *log);
    void *progress_ctx;
};

/* One complete design of the last beam. */
struct lk_design_final {
    struct lk_assembly assembly;
    double marker_rms, sigma_min_min;
    char *log; /* one line per step */
};

struct lk_design_result {
    struct lk_assembly assembly; /* the best design */
    int steps;
    double marker_rms, sigma_min_min;
    char *log; /* one line per step of the chosen design */
    /* Every design of the last beam, best first (the best again as final[0]): the
     * complete topologies a global search goes on with. */
    int n_final;
    struct lk_design_final *final;
};

/*
 * A motor whose search yields an exact link (lk_minimum.exact, motion error below
 * 1e-9 L0, within reach) takes that link alone: a motion made by a real mechanism is
 * rebuilt link by link, and the other motors of that design are not searched at that
 * step. Designs whose motion equals one already kept (marker error and sigma_min_min to
 * 1e-12) are dropped from the beam, so that the beam holds distinct designs.
 *
 * Run the loop on `input`: 0, or a negative code with `err` (the input does not move
 * validly, no design in the beam has a valid replacement at some step, LK_ENOMEM).
 * Release `res` with lk_design_result_release().
 */
int lk_design_beam(const struct lk_assembly *input, const struct lk_design_beam_options *opt,
                   const struct lk_design_searcher *search, struct lk_design_result *res,
                   struct lk_error *err);
void lk_design_result_release(struct lk_design_result *r);

#endif
