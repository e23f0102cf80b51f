/*
 * Automatic topology design as the programs run it: the core's beam search
 * (server/core/design_beam.c) with the threaded candidate search (candidates.c) as its
 * searcher.
 */
#include "lk/candidates.h"
#include "lk/design.h"

void lk_design_defaults(struct lk_design_options *o)
{
    o->beam = 3;
    o->per_motor = 3;
    o->threads = 1;
    lk_search_defaults(&o->search);
    o->progress = NULL;
    o->progress_ctx = NULL;
}

/* Every pair of `motor`, on the options' threads. */
static int search(void *ctx, const struct lk_assembly *a, int motor, int count,
                  struct lk_candidates *out)
{
    const struct lk_design_options *opt = ctx;
    struct lk_error err;
    return lk_candidates_search(a, motor, -1, -1, &opt->search, opt->threads, count, out,
                                &err);
}

int lk_design_auto(const struct lk_assembly *input, const struct lk_design_options *opt,
                   struct lk_design_result *res, struct lk_error *err)
{
    struct lk_design_beam_options bo = {.beam = opt->beam,
                                        .per_motor = opt->per_motor,
                                        .progress = opt->progress,
                                        .progress_ctx = opt->progress_ctx};
    struct lk_design_searcher s = {.search = search, .ctx = (void *)opt};
    return lk_design_beam(input, &bo, &s, res, err);
}
