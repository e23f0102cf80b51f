/*
 * Global optimization runs: CMA-ES ask and tell, the population spread over worker
 * threads, progress and a checkpoint per generation.
 *
 * DESIGN
 *  - Threads: per generation the caller's thread and up to 63 more, started and joined
 *    within eval_population(); one evaluator each, rows handed out by an atomic counter,
 *    so the values do not depend on which thread computed them.
 *  - The callbacks (progress, checkpoint) run on the caller's thread, between
 *    generations.
 *
 * Checkpoint blob: "LKOR" magic, version, the fingerprint of the mechanism and the
 * dimension, the best terms so far, then the CMA-ES state blob (lk_cmaes_save()).
 */
#include <math.h>
#include <pthread.h>
#include <stdatomic.h>
#include <stdlib.h>
#include <string.h>

#include "lk/cmaes.h"
#include "lk/io.h"
#include "lk/optrun.h"
#include "lk/rng.h"

void lk_optrun_defaults(struct lk_optrun_options *o)
{
    memset(o, 0, sizeof *o);
    o->evals = 2000;
    o->seed = 1;
    o->threads = 1;
    o->sigma0 = 0.05;
    lk_objective_defaults(&o->weights);
}

struct pool {
    struct lk_evaluator **ev;
    const double *pop;
    double *fit;
    struct lk_objective_terms *terms;
    double *poses; /* lambda x n_comps x 3: each row's pose at t = 0, when valid */
    int dim, lambda, n3;
    atomic_int next;
    atomic_int failed;
};

struct slot {
    struct pool *p;
    int id;
};

static void *eval_worker(void *arg)
{
    struct slot *s = arg;
    struct pool *p = s->p;
    for (;;) {
        int k = atomic_fetch_add(&p->next, 1);
        if (k >= p->lambda)
            return NULL;
        if (lk_evaluate(p->ev[s->id], p->pop + (size_t)k * p->dim, &p->terms[k]) != 0)
            atomic_store(&p->failed, 1);
        p->fit[k] = p->terms[k].total;
        const struct lk_motion *m = lk_evaluator_motion(p->ev[s->id]);
        if (p->poses && p->terms[k].valid && m->solved > 0)
            memcpy(p->poses + (size_t)k * p->n3, m->states, (size_t)p->n3 * sizeof(double));
    }
}

static void eval_population(struct pool *p, int threads)
{
    pthread_t tid[64];
    struct slot slots[64];
    int started = 0;
    atomic_store(&p->next, 0);
    for (int t = 1; t < threads && t < 64; t++) {
        slots[t] = (struct slot){p, t};
        if (pthread_create(&tid[started], NULL, eval_worker, &slots[t]) == 0)
            started++;
    }
    slots[0] = (struct slot){p, 0};
    eval_worker(&slots[0]);
    for (int t = 0; t < started; t++)
        pthread_join(tid[t], NULL);
}

/*
 * The starting step size. Tightly coupled mechanisms (lanternino) lock for nearly every
 * pin moved by 5% of L, and a CMA-ES whose whole first population is penalised learns
 * nothing. So a probe of PROBE_N Gaussian points (own seeded generator, evaluated like a
 * population, so independent of threads) halves sigma until at least half of them move
 * validly, down to PROBE_MIN. The probe's evaluations are not counted in the budget.
 */
#define PROBE_N 16
#define PROBE_MIN 1e-4

/* A standard normal deviate by Box-Muller from two splitmix64 draws of `st`. */
static double probe_normal(uint64_t *st)
{
    double u1, u2;
    do {
        u1 = lk_splitmix64_unit(st);
        u2 = lk_splitmix64_unit(st);
    } while (u1 <= 0);
    return sqrt(-2 * log(u1)) * cos(2 * M_PI * u2);
}

static int probe_sigma(struct pool *pool, int threads, const double *x0, const double *lo,
                       const double *hi, int n, uint64_t seed, double *sigma)
{
    double *pts = malloc(sizeof(double) * PROBE_N * (size_t)n);
    double *fit = malloc(sizeof(double) * PROBE_N);
    struct lk_objective_terms *terms = malloc(sizeof *terms * PROBE_N);
    if (!pts || !fit || !terms) {
        free(pts);
        free(fit);
        free(terms);
        return LK_ENOMEM;
    }
    uint64_t st = seed ^ 0x70726f6265ull; /* "probe" */
    for (; *sigma > PROBE_MIN; *sigma *= 0.5) {
        for (int k = 0; k < PROBE_N; k++)
            for (int i = 0; i < n; i++) {
                double v = x0[i] + *sigma * probe_normal(&st);
                pts[(size_t)k * n + i] = fmin(hi[i], fmax(lo[i], v));
            }
        struct pool p = *pool;
        p.pop = pts;
        p.fit = fit;
        p.terms = terms;
        p.poses = NULL;
        p.lambda = PROBE_N;
        atomic_store(&p.failed, 0);
        eval_population(&p, threads);
        int valid = 0;
        for (int k = 0; k < PROBE_N; k++)
            valid += terms[k].valid;
        if (2 * valid >= PROBE_N)
            break;
    }
    free(pts);
    free(fit);
    free(terms);
    return 0;
}

#define MAGIC 0x524f4b4cu /* "LKOR" */
#define BLOB_VERSION 2
/* Blob: head, the reference parameters (dim doubles) and pose (n_comps x 3 doubles) the
 * evaluations assemble from, then the CMA-ES state. */
struct blob_head {
    uint32_t magic, version;
    uint64_t fingerprint;
    int32_t dim, n3;
    struct lk_objective_terms best;
};

/* Every evaluator follows x (the CMA-ES mean): the next evaluations assemble from it.
 * Deterministic: each evaluator does the same computation from the same reference. */
static void follow(struct pool *p, int threads, const double *x, double *ref_x)
{
    if (lk_evaluator_follow(p->ev[0], x) != 0)
        return;
    for (int t = 1; t < threads; t++)
        lk_evaluator_follow(p->ev[t], x);
    memcpy(ref_x, x, sizeof(double) * p->dim);
}

int lk_optrun(const struct lk_assembly *mech, const struct lk_target *target,
              const struct lk_optrun_options *opt, struct lk_optrun_result *res,
              struct lk_error *err)
{
    memset(res, 0, sizeof *res);
    lk_assembly_init(&res->assembly);
    lk_error_clear(err);
    struct lk_target own = {0};
    struct lk_motion m0 = {0};
    if (!target) {
        if (mech->has_target) {
            target = &mech->target;
        } else {
            int rc = lk_simulate(mech, NULL, &m0, err);
            if (rc)
                return rc;
            rc = lk_target_from_motion(&own, mech, &m0);
            lk_motion_release(&m0);
            if (rc)
                return lk_error_set(err, LK_ESTATE, -1, NULL,
                                    "the mechanism has no target and does not move validly");
            target = &own;
        }
    }
    struct lk_design_space sp;
    int rc = lk_design_space_init(&sp, mech, target->characteristic_length, err);
    if (rc) {
        lk_target_release(&own);
        return rc;
    }
    int n = sp.n, threads = opt->threads > 0 ? opt->threads : 1, n3 = 3 * mech->n_comps;
    if (threads > 64)
        threads = 64;
    uint64_t fp = lk_assembly_fingerprint(mech);
    struct lk_cmaes cm;
    memset(&cm, 0, sizeof cm);
    double *x0 = malloc(sizeof(double) * n), *lo = malloc(sizeof(double) * n);
    double *hi = malloc(sizeof(double) * n), *best_x = malloc(sizeof(double) * n);
    double *mean = malloc(sizeof(double) * n), *ref_x = malloc(sizeof(double) * n);
    double *best_pose = malloc(sizeof(double) * n3);
    struct pool pool = {.dim = n, .n3 = n3};
    pool.ev = calloc((size_t)threads, sizeof *pool.ev);
    double *pop = NULL;
    void *blob = NULL;
    if (!x0 || !lo || !hi || !best_x || !mean || !ref_x || !best_pose || !pool.ev)
        goto nomem;
    lk_design_space_get(&sp, mech, x0);
    for (int i = 0; i < n; i++) {
        lo[i] = x0[i] - 1.0;
        hi[i] = x0[i] + 1.0;
        if (sp.params[i].coord == 2)
            lo[i] = fmax(0.02, fmin(lo[i], 0.5 * x0[i]));
    }
    for (int t = 0; t < threads; t++)
        if (!(pool.ev[t] = lk_evaluator_new(mech, target, &sp, &opt->weights, err)))
            goto fail;
    if ((rc = lk_evaluate(pool.ev[0], x0, &res->before)))
        goto nomem;
    /* The sigma_min floor never asks for more than the start has: an optimized design
     * ends at least as far from singular poses as it began, or at the floor. */
    struct lk_objective_weights w = opt->weights;
    if (res->before.valid && w.sigma_floor > res->before.sigma_min_min)
        w.sigma_floor = res->before.sigma_min_min;
    for (int t = 0; t < threads; t++)
        lk_evaluator_set_weights(pool.ev[t], &w);
    if ((rc = lk_evaluate(pool.ev[0], x0, &res->before)))
        goto nomem;
    res->sigma_floor = w.sigma_floor;
    /* The start's pose, before the probe evaluates other points on the same evaluator. */
    int have_pose = res->before.valid;
    if (have_pose)
        memcpy(best_pose, lk_evaluator_motion(pool.ev[0])->states, sizeof(double) * n3);
    double sigma0 = opt->sigma0 > 0 ? opt->sigma0 : 0.05;
    if (!opt->resume) {
        rc = probe_sigma(&pool, threads, x0, lo, hi, n, opt->seed, &sigma0);
        if (rc)
            goto nomem;
    }
    struct lk_cmaes_params cp = {.dim = n,
                                 .x0 = x0,
                                 .sigma0 = sigma0,
                                 .lambda = opt->lambda,
                                 .seed = opt->seed,
                                 .lower = lo,
                                 .upper = hi,
                                 .max_evals = opt->evals > 0 ? opt->evals : 2000,
                                 .ipop_restarts = opt->restarts};
    if ((rc = lk_cmaes_init(&cm, &cp))) {
        lk_error_set(err, rc, -1, NULL, "cannot start CMA-ES: %s", lk_strerror(rc));
        goto fail;
    }
    struct lk_objective_terms best = res->before;
    memcpy(best_x, x0, sizeof(double) * n);
    memcpy(ref_x, x0, sizeof(double) * n);
    if (opt->resume) {
        const struct blob_head *h = opt->resume;
        size_t extra = sizeof(double) * ((size_t)n + n3);
        if (opt->resume_len < sizeof *h || h->magic != MAGIC || h->version != BLOB_VERSION) {
            rc = lk_error_set(err, LK_EFORMAT, -1, NULL, "not a checkpoint of this program");
            goto fail;
        }
        if (h->fingerprint != fp || h->dim != n || h->n3 != n3 ||
            opt->resume_len < sizeof *h + extra) {
            rc = lk_error_set(err, LK_EINVAL, -1, NULL,
                              "the checkpoint belongs to another mechanism");
            goto fail;
        }
        const char *body = (const char *)opt->resume + sizeof *h;
        if ((rc = lk_cmaes_load(&cm, body + extra, opt->resume_len - sizeof *h - extra))) {
            lk_error_set(err, rc, -1, NULL, "the checkpoint is damaged (%s)", lk_strerror(rc));
            goto fail;
        }
        if (h->best.total < best.total) {
            best = h->best;
            memcpy(best_x, lk_cmaes_best_x(&cm), sizeof(double) * n);
        }
        /* A continuation may bring a larger budget than the saved run had. */
        if (opt->evals > lk_cmaes_max_evals(&cm) && lk_cmaes_max_evals(&cm) > 0)
            lk_cmaes_set_max_evals(&cm, opt->evals);
        /* The reference the saved run assembled from, so that it continues identically. */
        memcpy(ref_x, body, sizeof(double) * n);
        for (int t = 0; t < threads; t++)
            lk_evaluator_set_reference(pool.ev[t], ref_x,
                                       (const double *)(body + sizeof(double) * n));
    }
    int maxl = lk_cmaes_max_lambda(&cm);
    pop = malloc(sizeof(double) * (size_t)maxl * n);
    pool.fit = malloc(sizeof(double) * (size_t)maxl);
    pool.terms = malloc(sizeof *pool.terms * (size_t)maxl);
    pool.poses = malloc(sizeof(double) * (size_t)maxl * n3);
    if (!pop || !pool.fit || !pool.terms || !pool.poses)
        goto nomem;
    res->stop = "running";
    while (!lk_cmaes_stop(&cm)) {
        int lambda = lk_cmaes_lambda(&cm);
        if ((rc = lk_cmaes_ask(&cm, pop)))
            break;
        pool.pop = pop;
        pool.lambda = lambda;
        eval_population(&pool, threads);
        if (atomic_load(&pool.failed)) {
            rc = lk_error_set(err, LK_ENOMEM, -1, NULL, "out of memory during evaluation");
            goto fail;
        }
        double avg = 0;
        for (int k = 0; k < lambda; k++) {
            avg += pool.fit[k] / lambda;
            if (pool.fit[k] < best.total) {
                best = pool.terms[k];
                memcpy(best_x, pop + (size_t)k * n, sizeof(double) * n);
                memcpy(best_pose, pool.poses + (size_t)k * n3, sizeof(double) * n3);
                have_pose = 1;
            }
        }
        if ((rc = lk_cmaes_tell(&cm, pool.fit)) != 0 && rc != LK_ENOMEM)
            break;
        lk_cmaes_mean(&cm, mean);
        follow(&pool, threads, mean, ref_x);
        const void *ck = NULL;
        size_t ck_len = 0;
        if (opt->checkpoint || opt->progress) {
            size_t extra = sizeof(double) * ((size_t)n + n3);
            size_t bn = sizeof(struct blob_head) + extra + lk_cmaes_state_size(&cm);
            void *nb = realloc(blob, bn);
            if (!nb && opt->checkpoint)
                goto nomem;
            if (nb) {
                blob = nb;
                struct blob_head h = {.magic = MAGIC, .version = BLOB_VERSION,
                                      .fingerprint = fp, .dim = n, .n3 = n3, .best = best};
                char *b = blob;
                memcpy(b, &h, sizeof h);
                memcpy(b + sizeof h, ref_x, sizeof(double) * n);
                memcpy(b + sizeof h + sizeof(double) * n, lk_evaluator_reference(pool.ev[0]),
                       sizeof(double) * n3);
                if (lk_cmaes_save(&cm, b + sizeof h + extra, bn - sizeof h - extra) == 0) {
                    ck = blob;
                    ck_len = bn;
                }
            }
            if (ck && opt->checkpoint)
                opt->checkpoint(opt->ctx, ck, ck_len);
        }
        struct lk_optrun_progress pr = {.generation = lk_cmaes_generation(&cm),
                                        .evaluations = lk_cmaes_evaluations(&cm),
                                        .best = best.total,
                                        .mean = avg,
                                        .terms = best,
                                        .sigma = lk_cmaes_sigma(&cm),
                                        .checkpoint = ck,
                                        .checkpoint_len = ck_len};
        if (opt->progress && opt->progress(opt->ctx, &pr)) {
            res->canceled = 1;
            break;
        }
    }
    rc = 0;
    res->stop = res->canceled ? "canceled" : lk_cmaes_stop_name(lk_cmaes_stop(&cm));
    res->evaluations = lk_cmaes_evaluations(&cm);
    res->generations = lk_cmaes_generation(&cm);
    res->restarts = lk_cmaes_restarts(&cm);
    res->after = best;
    if ((rc = lk_assembly_copy(&res->assembly, mech)))
        goto nomem;
    lk_design_space_set(&sp, &res->assembly, best_x);
    /* Start the file at the optimized pose, on the branch it was evaluated on. */
    if (have_pose)
        for (int i = 0; i < res->assembly.n_comps; i++)
            memcpy(res->assembly.comps[i].state, best_pose + 3 * i, 3 * sizeof(double));
    if (target != &mech->target) {
        lk_target_release(&res->assembly.target);
        if ((rc = lk_target_copy(&res->assembly.target, target)))
            goto nomem;
        res->assembly.has_target = 1;
    }
    goto out;
nomem:
    rc = lk_error_set(err, LK_ENOMEM, -1, NULL, "out of memory");
fail:
    lk_optrun_result_release(res);
out:
    for (int t = 0; pool.ev && t < threads; t++)
        lk_evaluator_free(pool.ev[t]);
    free(pool.ev);
    free(pool.fit);
    free(pool.terms);
    free(pool.poses);
    free(pop);
    free(blob);
    free(x0);
    free(lo);
    free(hi);
    free(best_x);
    free(mean);
    free(ref_x);
    free(best_pose);
    lk_cmaes_release(&cm);
    lk_design_space_release(&sp);
    lk_target_release(&own);
    return rc;
}
