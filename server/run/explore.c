/*
 * Global design search (lk/explore.h): the topology beam, then rounds of successive
 * halving over CMA-ES runs, one task per surviving topology and round.
 *
 * DESIGN: a round's tasks are handed to `threads` workers by an atomic counter; each
 * task is a single-threaded lk_optrun() that continues its topology from the checkpoint
 * its previous round left, so its result depends on nothing but its topology, budget,
 * seed and checkpoint. The calling thread waits for the round, then reports the tasks
 * in topology order and picks the survivors: the same plan on one thread or many gives
 * the same result.
 */
#include <math.h>
#include <pthread.h>
#include <stdatomic.h>
#include <stdlib.h>
#include <string.h>

#include "lk/explore.h"
#include "lk/rng.h"

void lk_explore_defaults(struct lk_explore_options *o)
{
    memset(o, 0, sizeof *o);
    o->evals = 100000;
    o->topologies = 16;
    o->per_motor = 4;
    o->restarts = 8;
    o->threads = 1;
    o->seed = 1;
    lk_objective_defaults(&o->weights);
    lk_search_defaults(&o->search);
}

long long lk_explore_evals_for(const struct lk_assembly *input, double seconds)
{
    /* A finished mechanism has about one component more per joint motor it replaced; an
     * evaluation (assembly on the branch, the cycle, sigma_min by Lanczos, reach) costs
     * about 2 n microseconds a sample (measured: 6 components 10, 8 16, 20 40). */
    int n = input->n_comps + lk_assembly_joint_motors(input);
    double per = input->samples * 2.0 * n * 1e-6;
    double evals = seconds * 2 / per;
    return evals < 1 ? 1 : (long long)evals;
}

/* ---------------------------------------------------------------- the plan */

/* The least budget a topology gets in round 0: CMA-ES needs a few hundred generations of
 * its default population to leave a design's first basin. */
#define MIN_TASK_EVALS 2000

int lk_explore_rounds(int topologies)
{
    int r = 1;
    for (int k = 1; k < topologies; k *= 2)
        r++;
    return r;
}

int lk_explore_alive(int topologies, int round)
{
    int a = topologies;
    for (int r = 0; r < round && a > 1; r++)
        a = (a + 1) / 2;
    return a;
}

long long lk_explore_task_budget(long long evals, int topologies, int round)
{
    int R = lk_explore_rounds(topologies);
    long long total = 0;
    for (int r = 0; r <= round; r++)
        total += evals / R / lk_explore_alive(topologies, r);
    return total > 0 ? total : 1;
}

uint64_t lk_explore_task_seed(uint64_t seed, int topology)
{
    uint64_t s = seed ^ (0x9E3779B97F4A7C15ull * (uint64_t)(topology + 1));
    return lk_splitmix64(&s);
}

void lk_explore_task_options(const struct lk_explore_options *opt, int topology, int round,
                             struct lk_optrun_options *out)
{
    lk_optrun_defaults(out);
    out->evals = lk_explore_task_budget(opt->evals, opt->topologies, round);
    out->seed = lk_explore_task_seed(opt->seed, topology);
    out->threads = 1;
    out->restarts = opt->restarts;
    out->weights = opt->weights;
}

struct ranked {
    int t;
    double f;
};

static int cmp_ranked(const void *x, const void *y)
{
    const struct ranked *p = x, *q = y;
    if (p->f != q->f)
        return p->f < q->f ? -1 : 1;
    return p->t - q->t;
}

int lk_explore_select(int topologies, int round, int *alive, int n, const double *total)
{
    struct ranked r[256];
    if (n > 256)
        n = 256;
    for (int i = 0; i < n; i++)
        r[i] = (struct ranked){alive[i], isnan(total[alive[i]]) ? INFINITY : total[alive[i]]};
    qsort(r, (size_t)n, sizeof *r, cmp_ranked);
    int keep = lk_explore_alive(topologies, round + 1);
    if (keep > n)
        keep = n;
    for (int i = 0; i < keep; i++)
        alive[i] = r[i].t;
    return keep;
}

/* ---------------------------------------------------------------- the tasks */

struct slot {
    struct lk_assembly design;  /* the topology as the beam built it */
    char *description;
    void *blob;                 /* its checkpoint after the last round, or NULL */
    size_t blob_len;
    struct lk_optrun_result res; /* its last round's result */
    int have, rounds, rc;
    struct lk_error err;
};

struct work {
    const struct lk_explore_options *opt;
    struct slot *slots;
    const int *alive;
    int n_alive, round;
    atomic_int next;
};

struct ck {
    struct slot *s;
    void *blob;
    size_t len;
    int nomem;
};

static void keep_blob(void *ctx, const void *blob, size_t n)
{
    struct ck *c = ctx;
    void *b = realloc(c->blob, n);
    if (!b) {
        c->nomem = 1;
        return;
    }
    memcpy(b, blob, n);
    c->blob = b;
    c->len = n;
}

static void run_task(struct work *w, int topology)
{
    struct slot *s = &w->slots[topology];
    struct lk_optrun_options o;
    lk_explore_task_options(w->opt, topology, w->round, &o);
    struct ck c = {.s = s};
    o.checkpoint = keep_blob;
    o.ctx = &c;
    o.resume = s->blob;
    o.resume_len = s->blob_len;
    struct lk_optrun_result r;
    int rc = lk_optrun(&s->design, NULL, &o, &r, &s->err);
    if (rc == 0 && c.nomem) {
        lk_optrun_result_release(&r);
        rc = lk_error_set(&s->err, LK_ENOMEM, -1, NULL, "out of memory");
    }
    if (rc) {
        free(c.blob);
        s->rc = rc;
        return;
    }
    if (s->have)
        lk_optrun_result_release(&s->res);
    if (c.blob) {
        free(s->blob);
        s->blob = c.blob;
        s->blob_len = c.len;
    }
    s->res = r;
    s->have = 1;
    s->rounds++;
}

static void *worker(void *arg)
{
    struct work *w = arg;
    for (;;) {
        int k = atomic_fetch_add(&w->next, 1);
        if (k >= w->n_alive)
            return NULL;
        run_task(w, w->alive[k]);
    }
}

static void run_round(struct work *w, int threads)
{
    pthread_t tid[64];
    int started = 0;
    atomic_store(&w->next, 0);
    for (int t = 1; t < threads && t < 64 && t < w->n_alive; t++)
        if (pthread_create(&tid[started], NULL, worker, w) == 0)
            started++;
    worker(w);
    for (int t = 0; t < started; t++)
        pthread_join(tid[t], NULL);
}

/* ---------------------------------------------------------------- the search */

void lk_explore_result_release(struct lk_explore_result *r)
{
    for (int i = 0; i < r->n; i++) {
        lk_assembly_release(&r->alt[i].assembly);
        free(r->alt[i].description);
    }
    free(r->alt);
    memset(r, 0, sizeof *r);
}

static int cmp_alt(const void *x, const void *y)
{
    const struct lk_explore_alternative *p = x, *q = y;
    double a = p->after.total, b = q->after.total;
    if (a != b)
        return a < b ? -1 : 1;
    return p->topology - q->topology;
}

int lk_explore(const struct lk_assembly *input, const struct lk_explore_options *opt,
               struct lk_explore_result *res, struct lk_error *err)
{
    memset(res, 0, sizeof *res);
    lk_error_clear(err);
    int K = opt->topologies > 0 ? opt->topologies : 16;
    if (K > 256)
        K = 256;
    int threads = opt->threads > 0 ? opt->threads : 1;
    struct lk_explore_options o = *opt;
    o.topologies = K;
    o.search.max_reach = o.weights.max_reach;

    /* The topologies: the final beam of the motor-replacement search. */
    struct lk_design_options d;
    lk_design_defaults(&d);
    d.beam = K;
    d.per_motor = o.per_motor > 0 ? o.per_motor : 4;
    d.threads = threads;
    d.search = o.search;
    d.search.seed = o.seed;
    struct lk_design_result dr;
    int rc = lk_design_auto(input, &d, &dr, err);
    if (rc)
        return rc;
    int n = dr.n_final;
    /* Fewer topologies rather than round-0 tasks too short to show what one can do. */
    while (n > 1 && o.evals / lk_explore_rounds(n) / n < MIN_TASK_EVALS)
        n--;
    o.topologies = n;
    struct slot *slots = calloc((size_t)n + 1, sizeof *slots);
    int *alive = malloc(((size_t)n + 1) * sizeof *alive);
    double *total = malloc(((size_t)n + 1) * sizeof *total);
    if (!slots || !alive || !total) {
        rc = lk_error_set(err, LK_ENOMEM, -1, NULL, "out of memory");
        goto out;
    }
    for (int i = 0; i < n; i++) {
        slots[i].design = dr.final[i].assembly;
        lk_assembly_init(&dr.final[i].assembly);
        slots[i].description = dr.final[i].log;
        dr.final[i].log = NULL;
        alive[i] = i;
        total[i] = INFINITY;
    }
    int R = lk_explore_rounds(n), n_alive = n;
    res->topologies = n;
    res->rounds = R;
    if (o.progress) {
        struct lk_explore_event ev = {.kind = LK_EXPLORE_TOPOLOGIES, .rounds = R,
                                      .topologies = n, .alive = n};
        o.progress(o.ctx, &ev);
    }
    struct work w = {.opt = &o, .slots = slots, .alive = alive};
    for (int r = 0; r < R && n_alive > 0; r++) {
        if (o.cancel && o.cancel(o.ctx)) {
            res->canceled = 1;
            break;
        }
        w.round = r;
        w.n_alive = n_alive;
        run_round(&w, threads);
        for (int i = 0; i < n_alive; i++) {
            struct slot *s = &slots[alive[i]];
            if (s->rc == LK_ENOMEM) {
                rc = lk_error_set(err, LK_ENOMEM, -1, NULL, "out of memory");
                goto out;
            }
            total[alive[i]] = s->have ? s->res.after.total : INFINITY;
            if (o.progress && s->have) {
                struct lk_explore_event ev = {.kind = LK_EXPLORE_TASK, .round = r, .rounds = R,
                                              .topology = alive[i], .topologies = n,
                                              .alive = n_alive,
                                              .evaluations = s->res.evaluations,
                                              .best = s->res.after,
                                              .description = s->description};
                o.progress(o.ctx, &ev);
            }
        }
        n_alive = r + 1 < R ? lk_explore_select(n, r, alive, n_alive, total) : n_alive;
        if (o.progress) {
            struct lk_explore_event ev = {.kind = LK_EXPLORE_ROUND, .round = r, .rounds = R,
                                          .topologies = n, .alive = n_alive};
            ev.best.total = INFINITY;
            for (int t = 0; t < n; t++)
                if (slots[t].have) {
                    ev.evaluations += slots[t].res.evaluations;
                    if (slots[t].res.after.total < ev.best.total)
                        ev.best = slots[t].res.after;
                }
            o.progress(o.ctx, &ev);
        }
    }
    /* Every topology that ran is an alternative; the best after optimization wins. */
    res->alt = calloc((size_t)n + 1, sizeof *res->alt);
    if (!res->alt) {
        rc = lk_error_set(err, LK_ENOMEM, -1, NULL, "out of memory");
        goto out;
    }
    for (int t = 0; t < n; t++) {
        struct slot *s = &slots[t];
        if (!s->have)
            continue;
        struct lk_explore_alternative *a = &res->alt[res->n++];
        a->assembly = s->res.assembly;
        lk_assembly_init(&s->res.assembly);
        a->description = s->description;
        s->description = NULL;
        a->before = s->res.before;
        a->after = s->res.after;
        a->evaluations = s->res.evaluations;
        a->rounds = s->rounds;
        a->topology = t;
        res->evaluations += s->res.evaluations;
    }
    qsort(res->alt, (size_t)res->n, sizeof *res->alt, cmp_alt);
    if (res->n == 0) {
        rc = lk_error_set(err, LK_ESTATE, -1, NULL,
                          "no topology could be optimized (%s)",
                          slots[0].err.text[0] ? slots[0].err.text : "no result");
        lk_explore_result_release(res);
    }
out:
    for (int t = 0; slots && t < n; t++) {
        lk_assembly_release(&slots[t].design);
        free(slots[t].description);
        free(slots[t].blob);
        if (slots[t].have)
            lk_optrun_result_release(&slots[t].res);
    }
    free(slots);
    free(alive);
    free(total);
    lk_design_result_release(&dr);
    return rc;
}
