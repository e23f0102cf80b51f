/*
 * Tests of the automatic design's beam search (server/core/design_beam.c) through its
 * searcher interface: with the run layer's candidate search plugged in it is
 * lk_design_auto(), and a searcher's failures end or skip steps as the header says.
 */
#include <string.h>

#include "../test.h"
#include "fixtures.h"
#include "lk/candidates.h"
#include "lk/design.h"

struct counting {
    const struct lk_search_options *search;
    int calls, fail_with;
};

static int counting_search(void *ctx, const struct lk_assembly *a, int motor, int count,
                           struct lk_candidates *out)
{
    struct counting *c = ctx;
    c->calls++;
    if (c->fail_with) {
        memset(out, 0, sizeof *out);
        return c->fail_with;
    }
    return lk_candidates_search(a, motor, -1, -1, c->search, 1, count, out, NULL);
}

static void count_steps(void *ctx, int step, double marker_rms, const char *log)
{
    int *steps = ctx;
    (void)marker_rms;
    (void)log;
    *steps = step;
}

/* One thread through the interface gives lk_design_auto()'s design on two. */
TEST(design_beam_matches_design_auto)
{
    struct lk_assembly a;
    ASSERT_EQ(fx_character(&a, "satyr-leg.json"), 0);
    struct lk_design_options opt;
    lk_design_defaults(&opt);
    opt.beam = 2;
    opt.threads = 2;
    struct lk_design_result want, got;
    struct lk_error err;
    ASSERT_EQ(lk_design_auto(&a, &opt, &want, &err), 0);

    struct counting c = {.search = &opt.search};
    int steps = 0;
    struct lk_design_beam_options bo = {.beam = 2,
                                        .per_motor = opt.per_motor,
                                        .progress = count_steps,
                                        .progress_ctx = &steps};
    struct lk_design_searcher s = {.search = counting_search, .ctx = &c};
    ASSERT_EQ(lk_design_beam(&a, &bo, &s, &got, &err), 0);
    ASSERT_EQ(got.steps, want.steps);
    ASSERT_EQ(steps, got.steps);
    ASSERT_EQ(lk_assembly_joint_motors(&got.assembly), 0);
    ASSERT_STR_EQ(got.log, want.log);
    ASSERT_NEAR(got.marker_rms, want.marker_rms, 0);
    ASSERT_NEAR(got.sigma_min_min, want.sigma_min_min, 0);
    /* Step 1 searches each of the three joint motors once; later steps more. */
    ASSERT(c.calls > 3);
    lk_design_result_release(&want);
    lk_design_result_release(&got);
    lk_assembly_release(&a);
    return 0;
}

/* A searcher that fails: LK_ENOMEM ends the design, anything else skips the motor (and
 * with every motor skipped, the step has nothing to keep). */
TEST(design_beam_searcher_failures)
{
    struct lk_assembly a;
    ASSERT_EQ(fx_character(&a, "satyr-leg.json"), 0);
    struct lk_design_beam_options bo = {.beam = 2, .per_motor = 2};
    struct counting c = {.fail_with = LK_ESTATE};
    struct lk_design_searcher s = {.search = counting_search, .ctx = &c};
    struct lk_design_result res;
    struct lk_error err;
    ASSERT_EQ(lk_design_beam(&a, &bo, &s, &res, &err), LK_ESTATE);
    ASSERT_CONTAINS(err.text, "step 1: no motor of any design in the beam");
    ASSERT_EQ(c.calls, lk_assembly_joint_motors(&a));
    ASSERT(res.log == NULL);

    c = (struct counting){.fail_with = LK_ENOMEM};
    ASSERT_EQ(lk_design_beam(&a, &bo, &s, &res, &err), LK_ENOMEM);
    ASSERT_EQ(c.calls, 1);
    lk_assembly_release(&a);
    return 0;
}
