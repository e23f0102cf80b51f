/*
 * Automatic topology design as the programs run it (run layer, liblkrun.a): the core's
 * beam search (lk/design_beam.h) with the threaded candidate search (lk/candidates.h)
 * plugged in. Replaces every joint motor of an input character by a link and returns a
 * valid mechanism driven by the phase driver alone (and any cranks geared to it).
 *
 * Thread-safety: safe from any thread on distinct arguments; uses `threads` workers of
 * its own per candidate search. Deterministic for a given seed, whatever `threads`.
 */
#ifndef LK_DESIGN_H
#define LK_DESIGN_H

#include "lk/design_beam.h"
#include "lk/search.h"

struct lk_design_options {
    int beam;      /* designs kept after each step (W) */
    int per_motor; /* candidates tried per motor and design */
    int threads;
    struct lk_search_options search;
    /* Called after each step with the best design's error and its step log. */
    void (*progress)(void *ctx, int step, double marker_rms, const char *log);
    void *progress_ctx;
};

void lk_design_defaults(struct lk_design_options *o);

/* Run the loop on `input`. 0 or a negative code with `err`. Release with
 * lk_design_result_release() (lk/design_beam.h). */
int lk_design_auto(const struct lk_assembly *input, const struct lk_design_options *opt,
                   struct lk_design_result *res, struct lk_error *err);

#endif
