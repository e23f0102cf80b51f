/*
 * Tests of an optimization run's records (server/run/optrun.c, server/io/optimize_json.c):
 * each generation's progress carries the checkpoint the callback gets, a run resumed from
 * a checkpoint taken from the progress alone ends where the uninterrupted run ends, and
 * the records' JSON is the documented one.
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "../core/fixtures.h"
#include "../test.h"
#include "lk/design.h"
#include "lk/io.h"
#include "lk/optrun.h"

/* satyr-leg with its motors replaced: a mechanism with a design space. */
static int mechanism(struct lk_assembly *out)
{
    struct lk_assembly in;
    struct lk_design_options o;
    struct lk_design_result r;
    lk_design_defaults(&o);
    o.beam = o.per_motor = 1;
    int rc = fx_character(&in, "satyr-leg.json") ? -1 : lk_design_auto(&in, &o, &r, NULL);
    lk_assembly_release(&in);
    if (rc)
        return rc;
    *out = r.assembly;
    lk_assembly_init(&r.assembly);
    lk_design_result_release(&r);
    return 0;
}

struct watch {
    void *blob; /* the last blob the checkpoint callback got */
    size_t len;
    int generations, same, stop_at;
    long long first; /* the generation of the first progress */
    void *kept; /* the progress's checkpoint at generation `stop_at` */
    size_t kept_len;
};

/* A copy of `n` bytes at `src` into *dst (freed first), *dst_len = n. */
static void keep(void **dst, size_t *dst_len, const void *src, size_t n)
{
    free(*dst);
    *dst = malloc(n);
    memcpy(*dst, src, n);
    *dst_len = n;
}

static void on_checkpoint(void *ctx, const void *blob, size_t n)
{
    struct watch *w = ctx;
    keep(&w->blob, &w->len, blob, n);
}

static int on_progress(void *ctx, const struct lk_optrun_progress *p)
{
    struct watch *w = ctx;
    if (w->generations++ == 0)
        w->first = p->generation;
    if (w->blob && p->checkpoint && p->checkpoint_len == w->len &&
        memcmp(p->checkpoint, w->blob, w->len) == 0)
        w->same++;
    if (p->generation != w->stop_at || !p->checkpoint)
        return 0;
    keep(&w->kept, &w->kept_len, p->checkpoint, p->checkpoint_len);
    return 1;
}

TEST(optrun_progress_carries_the_checkpoint)
{
    struct lk_assembly a;
    ASSERT_EQ(mechanism(&a), 0);
    struct lk_optrun_options opt;
    lk_optrun_defaults(&opt);
    opt.evals = 120;
    opt.seed = 5;
    struct lk_optrun_result full, part, rest;
    struct lk_error err;
    ASSERT_EQ(lk_optrun(&a, NULL, &opt, &full, &err), 0);

    /* Both callbacks: every progress carries the blob the checkpoint callback just got. */
    struct watch w = {.stop_at = -1};
    opt.progress = on_progress;
    opt.checkpoint = on_checkpoint;
    opt.ctx = &w;
    ASSERT_EQ(lk_optrun(&a, NULL, &opt, &part, &err), 0);
    ASSERT(w.generations > 3);
    ASSERT_EQ(w.same, w.generations);
    ASSERT_EQ(part.evaluations, full.evaluations);
    ASSERT_NEAR(part.after.total, full.after.total, 0);
    lk_optrun_result_release(&part);
    free(w.blob);

    /* Progress alone: stop after generation 3 with its checkpoint, resume from it. */
    w = (struct watch){.stop_at = 3};
    opt.checkpoint = NULL;
    ASSERT_EQ(lk_optrun(&a, NULL, &opt, &part, &err), 0);
    ASSERT(part.canceled);
    ASSERT(w.kept);
    ASSERT_EQ(w.generations, 3);
    struct watch w2 = {.stop_at = -1};
    opt.ctx = &w2;
    opt.resume = w.kept;
    opt.resume_len = w.kept_len;
    ASSERT_EQ(lk_optrun(&a, NULL, &opt, &rest, &err), 0);
    ASSERT_EQ(w2.first, 4); /* it goes on after generation 3 */
    ASSERT_EQ(rest.evaluations, full.evaluations);
    ASSERT_EQ(rest.generations, full.generations);
    ASSERT_NEAR(rest.after.total, full.after.total, 0);
    ASSERT_NEAR(rest.after.marker_rms, full.after.marker_rms, 0);
    free(w.kept);
    lk_optrun_result_release(&part);
    lk_optrun_result_release(&rest);
    lk_optrun_result_release(&full);
    lk_assembly_release(&a);
    return 0;
}

TEST(optrun_records_as_json)
{
    struct lk_optrun_progress p = {.generation = 7,
                                   .evaluations = 70,
                                   .best = 1.5,
                                   .mean = NAN,
                                   .sigma = 0.25,
                                   .terms = {.total = 1.5,
                                             .marker = 0.5,
                                             .state = 0.25,
                                             .joint = INFINITY,
                                             .singular = 0.125,
                                             .valid = 1,
                                             .marker_rms = 0.75,
                                             .sigma_min_min = 0.0625}};
    json_t *o = lk_io_optrun_progress_to_json(&p);
    ASSERT(o);
    char *text = json_dumps(o, JSON_COMPACT | JSON_PRESERVE_ORDER);
    ASSERT_STR_EQ(text, "{\"generation\":7,\"evaluations\":70,\"best\":1.5,\"mean\":null,"
                        "\"sigma\":0.25,\"marker_rms\":0.75,\"sigma_min_min\":0.0625,"
                        "\"terms\":{\"total\":1.5,\"marker\":0.5,\"state\":0.25,"
                        "\"joint\":null,\"singular\":0.125,\"valid\":true}}");
    free(text);
    json_decref(o);

    struct lk_optrun_result r = {.before = p.terms,
                                 .after = p.terms,
                                 .evaluations = 70,
                                 .stop = "maxevals"};
    r.after.valid = 0;
    o = lk_io_optrun_summary_to_json(&r, 12, 3);
    ASSERT(o);
    text = json_dumps(o, JSON_COMPACT | JSON_PRESERVE_ORDER);
    ASSERT_STR_EQ(text, "{\"kind\":\"optimize\",\"job\":12,\"evaluations\":70,\"seed\":3,"
                        "\"stop\":\"maxevals\",\"before\":{\"total\":1.5,\"marker\":0.5,"
                        "\"state\":0.25,\"joint\":null,\"singular\":0.125,\"valid\":true},"
                        "\"after\":{\"total\":1.5,\"marker\":0.5,\"state\":0.25,"
                        "\"joint\":null,\"singular\":0.125,\"valid\":false},"
                        "\"marker_rms_before\":0.75,\"marker_rms_after\":0.75,"
                        "\"sigma_min_min_before\":0.0625,\"sigma_min_min_after\":0.0625}");
    free(text);
    json_decref(o);
    return 0;
}
