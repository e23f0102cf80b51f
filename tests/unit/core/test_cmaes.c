/*
 * Tests of the CMA-ES optimizer (server/core/cmaes.c): evaluation counts on sphere,
 * Rosenbrock and a rotated ellipsoid against an independent CMA-ES (python3-cmaes, the
 * figures of cmaes_reference.h, measured by cmaes_reference.py: median over 10 seeds
 * within 15%), determinism and reentrancy, save/load continuation (bit-identical
 * populations, also between ask and tell and across IPOP restarts), rejection of
 * corrupted and truncated blobs, bounds, stop reasons, IPOP and parameter checks. Seeds
 * are fixed; tolerances are stated where used. The problems are cmaes_functions.c's.
 */
#include <stdint.h>
#include <stdlib.h>

#include "../test.h"
#include "cmaes_functions.h"
#include "lk/cmaes.h"
#include "lk/err.h"

#define MAXN CMAES_FN_MAXN

static double constant(const struct cmaes_problem *o, const double *x)
{
    (void)o;
    (void)x;
    return 1.0;
}

/* ================================================================================== */
/* Performance against the reference                                                  */
/* ================================================================================== */

/* For every dimension of `name` in cmaes_reference.h: the median evaluations to f < 1e-10
 * over 10 seeds within 15% of the reference's. */
static int evals_match_reference(const char *name)
{
    int cases = 0;
    for (int i = 0; i < cmaes_n_cases; i++) {
        const struct cmaes_case *k = &cmaes_cases[i];
        if (strcmp(k->name, name) != 0)
            continue;
        struct cmaes_problem o;
        double evals[10];
        cmaes_problem_setup(&o, k->n);
        for (int s = 0; s < 10; s++) {
            int why;
            double best;
            evals[s] = cmaes_fn_evals_to_target(k->fn, &o, k->x0, 1000 + (uint64_t)s, &why,
                                                &best);
            if (evals[s] < 0)
                TEST_FAIL("%s %d-D, seed %d: stopped with %s, f %g", name, k->n, s,
                          lk_cmaes_stop_name(why), best);
        }
        double med = cmaes_fn_median(evals, 10);
        printf("  %s %d-D: median %.0f evaluations, reference %d, ratio %.3f\n", name, k->n,
               med, k->reference, med / k->reference);
        ASSERT_NEAR(med / k->reference, 1.0, 0.15);
        cases++;
    }
    ASSERT_EQ(cases, 3); /* 10, 20 and 40 dimensions */
    return 0;
}

TEST(cmaes_sphere_evaluations)
{
    return evals_match_reference("sphere");
}

TEST(cmaes_rosenbrock_evaluations)
{
    return evals_match_reference("rosenbrock");
}

TEST(cmaes_ellipsoid_evaluations)
{
    return evals_match_reference("ellipsoid");
}

/*
 * Set up `o` for `n` dimensions and initialise `c` from `x0v` in every coordinate, with
 * the fields that `p` sets (seed, bounds, stop criteria; sigma0 0.5 unless set).
 */
static int start(struct lk_cmaes *c, struct cmaes_problem *o, int n, double x0v,
                 struct lk_cmaes_params p)
{
    double x0[MAXN];
    for (int i = 0; i < n; i++)
        x0[i] = x0v;
    p.dim = n;
    p.x0 = x0;
    p.sigma0 = p.sigma0 > 0 ? p.sigma0 : 0.5;
    cmaes_problem_setup(o, n);
    return lk_cmaes_init(c, &p);
}

/* ================================================================================== */
/* Determinism and serialisation                                                      */
/* ================================================================================== */

/* Two objects with one seed, run interleaved with a third: identical sequences. */
TEST(cmaes_deterministic)
{
    struct cmaes_problem o;
    struct lk_cmaes a, b, other;
    struct lk_cmaes_params p;
    double x0[8], pa[8 * 16], pb[8 * 16], po[8 * 16], fa[16], fb[16];
    cmaes_problem_setup(&o, 8);
    for (int i = 0; i < 8; i++)
        x0[i] = 0.3 * i - 1.0;
    cmaes_fn_params(&p, 8, x0, 42);
    ASSERT_EQ(lk_cmaes_init(&a, &p), 0);
    ASSERT_EQ(lk_cmaes_init(&b, &p), 0);
    p.seed = 43;
    ASSERT_EQ(lk_cmaes_init(&other, &p), 0);
    int lam = lk_cmaes_lambda(&a), differ = 0;
    for (int g = 0; g < 200; g++) {
        ASSERT_EQ(lk_cmaes_ask(&a, pa), 0);
        ASSERT_EQ(lk_cmaes_ask(&other, po), 0);
        ASSERT_EQ(lk_cmaes_ask(&b, pb), 0);
        ASSERT(memcmp(pa, pb, sizeof(double) * 8 * lam) == 0);
        differ |= memcmp(pa, po, sizeof(double) * 8 * lam) != 0;
        /* evaluate b's population in reverse order, as another thread might */
        for (int k = lam - 1; k >= 0; k--)
            fb[k] = cmaes_fn_ellipsoid(&o, pb + 8 * k);
        for (int k = 0; k < lam; k++)
            fa[k] = cmaes_fn_ellipsoid(&o, pa + 8 * k);
        ASSERT_EQ(lk_cmaes_tell(&a, fa), 0);
        ASSERT_EQ(lk_cmaes_tell(&b, fb), 0);
        for (int k = 0; k < lam; k++)
            fa[k] = cmaes_fn_rosenbrock(&o, po + 8 * k);
        ASSERT_EQ(lk_cmaes_tell(&other, fa), 0);
    }
    ASSERT(differ);
    ASSERT(lk_cmaes_best_f(&a) == lk_cmaes_best_f(&b));
    ASSERT(lk_cmaes_sigma(&a) == lk_cmaes_sigma(&b));
    ASSERT(memcmp(lk_cmaes_best_x(&a), lk_cmaes_best_x(&b), sizeof x0) == 0);
    /* and it optimizes: 200 generations take the ellipsoid down by more than 1e-6 */
    ASSERT_LT(lk_cmaes_best_f(&a), 1e-6 * cmaes_fn_ellipsoid(&o, x0));
    lk_cmaes_release(&a);
    lk_cmaes_release(&b);
    lk_cmaes_release(&other);
    return 0;
}

/* Save into a fresh buffer and load into a fresh object initialised differently. */
static int roundtrip(const struct lk_cmaes *from, struct lk_cmaes *to, int n)
{
    size_t size = lk_cmaes_state_size(from);
    unsigned char *buf = malloc(size);
    double x0[MAXN];
    struct lk_cmaes_params p;
    for (int i = 0; i < n; i++)
        x0[i] = 0.25;
    cmaes_fn_params(&p, n, x0, 999);
    p.lambda = 5;
    int rc = buf ? lk_cmaes_save(from, buf, size) : LK_ENOMEM;
    if (rc == 0)
        rc = lk_cmaes_init(to, &p);
    if (rc == 0)
        rc = lk_cmaes_load(to, buf, size);
    free(buf);
    return rc;
}

/* Compare next `gens` populations of `a` (continuing) and `b` (restored) bitwise, then
 * release both. */
static int same_future(struct lk_cmaes *a, struct lk_cmaes *b, cmaes_fn fn,
                       const struct cmaes_problem *o, int gens)
{
    int n = lk_cmaes_dim(a), cap = lk_cmaes_max_lambda(a);
    double *pa = calloc((size_t)cap * n, sizeof *pa),
           *pb = calloc((size_t)cap * n, sizeof *pb);
    double *fit = calloc((size_t)cap, sizeof *fit);
    int ok = pa && pb && fit;
    for (int g = 0; ok && g < gens && !lk_cmaes_stop(a); g++) {
        int lam = lk_cmaes_lambda(a);
        ok = lam == lk_cmaes_lambda(b) && lk_cmaes_ask(a, pa) == 0 &&
             lk_cmaes_ask(b, pb) == 0 && memcmp(pa, pb, sizeof *pa * lam * n) == 0;
        for (int k = 0; ok && k < lam; k++)
            fit[k] = fn(o, pa + (size_t)k * n);
        ok = ok && lk_cmaes_tell(a, fit) == 0 && lk_cmaes_tell(b, fit) == 0;
        ok = ok && lk_cmaes_sigma(a) == lk_cmaes_sigma(b) &&
             lk_cmaes_stop(a) == lk_cmaes_stop(b) &&
             lk_cmaes_evaluations(a) == lk_cmaes_evaluations(b);
    }
    free(pa);
    free(pb);
    free(fit);
    lk_cmaes_release(a);
    lk_cmaes_release(b);
    return ok;
}

TEST(cmaes_save_load_after_tell)
{
    struct cmaes_problem o;
    struct lk_cmaes a, b;
    double pop[12 * 32], fit[32];
    ASSERT_EQ(start(&a, &o, 12, 0.5, (struct lk_cmaes_params){.seed = 7}), 0);
    for (int g = 0; g < 37; g++)
        ASSERT_EQ(cmaes_fn_generation(&a, cmaes_fn_ellipsoid, &o, pop, fit), 0);
    ASSERT_EQ(roundtrip(&a, &b, 12), 0);
    ASSERT_EQ(lk_cmaes_generation(&b), 37);
    ASSERT_EQ(lk_cmaes_lambda(&b), lk_cmaes_lambda(&a));
    ASSERT(lk_cmaes_best_f(&a) == lk_cmaes_best_f(&b));
    /* 60 generations span several lazy eigendecompositions */
    ASSERT(same_future(&a, &b, cmaes_fn_ellipsoid, &o, 60));
    return 0;
}

TEST(cmaes_save_load_between_ask_and_tell)
{
    struct cmaes_problem o;
    struct lk_cmaes a, b;
    double pa[6 * 32], pb[6 * 32], fit[32];
    /* odd lambda * dim: a spare normal deviate is pending in the RNG */
    ASSERT_EQ(start(&a, &o, 6, 0.0, (struct lk_cmaes_params){.seed = 11, .lambda = 9}), 0);
    for (int g = 0; g < 23; g++)
        ASSERT_EQ(cmaes_fn_generation(&a, cmaes_fn_rosenbrock, &o, pa, fit), 0);
    ASSERT_EQ(lk_cmaes_ask(&a, pa), 0);
    ASSERT_EQ(roundtrip(&a, &b, 6), 0);
    ASSERT_EQ(lk_cmaes_ask(&b, pb), 0);
    ASSERT(memcmp(pa, pb, sizeof(double) * 6 * 9) == 0);
    ASSERT_EQ(lk_cmaes_ask(&a, pa), 0); /* asking again repeats the population */
    ASSERT(memcmp(pa, pb, sizeof(double) * 6 * 9) == 0);
    for (int k = 0; k < 9; k++)
        fit[k] = cmaes_fn_rosenbrock(&o, pa + 6 * k);
    ASSERT_EQ(lk_cmaes_tell(&a, fit), 0);
    ASSERT_EQ(lk_cmaes_tell(&b, fit), 0);
    ASSERT(same_future(&a, &b, cmaes_fn_rosenbrock, &o, 40));
    return 0;
}

/*
 * A bounded run with IPOP restarts, one copy restored from a blob every generation (at
 * alternating points: after tell, between ask and tell), the other uninterrupted.
 */
TEST(cmaes_save_load_every_generation)
{
    struct cmaes_problem o;
    struct lk_cmaes a, b;
    struct lk_cmaes_params p;
    double x0[5], lo[5], hi[5];
    cmaes_problem_setup(&o, 5);
    for (int i = 0; i < 5; i++) {
        x0[i] = 0.5;
        lo[i] = -1.0;
        hi[i] = 1.0;
        o.shift[i] = i < 2 ? 2.0 : 0.1 * i; /* two coordinates end on the bound */
    }
    cmaes_fn_params(&p, 5, x0, 5);
    p.lower = lo;
    p.upper = hi;
    p.tolx = 1e-6;
    p.ipop_restarts = 2;
    ASSERT_EQ(lk_cmaes_init(&a, &p), 0);
    ASSERT_EQ(lk_cmaes_init(&b, &p), 0);
    int cap = lk_cmaes_max_lambda(&a);
    double *pa = malloc(sizeof *pa * 5 * cap), *pb = malloc(sizeof *pb * 5 * cap);
    double *fit = malloc(sizeof *fit * cap);
    ASSERT(pa && pb && fit);
    int gens = 0;
    while (!lk_cmaes_stop(&a)) {
        struct lk_cmaes t;
        int lam = lk_cmaes_lambda(&a);
        ASSERT_EQ(lk_cmaes_ask(&a, pa), 0);
        if (gens % 2) {
            ASSERT_EQ(lk_cmaes_ask(&b, pb), 0);
            ASSERT_EQ(roundtrip(&b, &t, 5), 0);
        } else {
            ASSERT_EQ(roundtrip(&b, &t, 5), 0);
            ASSERT_EQ(lk_cmaes_ask(&t, pb), 0);
        }
        lk_cmaes_release(&b);
        b = t;
        ASSERT_EQ(lk_cmaes_lambda(&b), lam);
        ASSERT(memcmp(pa, pb, sizeof *pa * 5 * lam) == 0);
        for (int k = 0; k < lam; k++)
            fit[k] = cmaes_fn_sphere_shift(&o, pa + 5 * k);
        ASSERT_EQ(lk_cmaes_tell(&a, fit), 0);
        ASSERT_EQ(lk_cmaes_tell(&b, fit), 0);
        gens++;
    }
    ASSERT_EQ(lk_cmaes_stop(&b), lk_cmaes_stop(&a));
    ASSERT_EQ(lk_cmaes_restarts(&a), 2);
    ASSERT(lk_cmaes_best_f(&a) == lk_cmaes_best_f(&b));
    ASSERT(memcmp(lk_cmaes_best_x(&a), lk_cmaes_best_x(&b), sizeof x0) == 0);
    free(pa);
    free(pb);
    free(fit);
    lk_cmaes_release(&a);
    lk_cmaes_release(&b);
    return 0;
}

static uint64_t fnv1a(const unsigned char *p, size_t n)
{
    uint64_t h = 0xcbf29ce484222325ULL;
    for (size_t i = 0; i < n; i++)
        if (i < 24 || i >= 32)
            h = (h ^ p[i]) * 0x100000001b3ULL;
    return h;
}

/* Store a fresh checksum, so that a deliberate edit reaches the content checks. */
static void reseal(unsigned char *p, size_t n)
{
    uint64_t h = fnv1a(p, n);
    for (int i = 0; i < 8; i++)
        p[24 + i] = (unsigned char)(h >> (8 * i));
}

TEST(cmaes_blob_rejects_corruption)
{
    struct cmaes_problem o;
    struct lk_cmaes a, b;
    struct lk_cmaes_params p;
    double x0[3] = {1.0, 2.0, 3.0}, pop[3 * 16], ref[3 * 16], fit[16];
    cmaes_problem_setup(&o, 3);
    cmaes_fn_params(&p, 3, x0, 3);
    ASSERT_EQ(lk_cmaes_init(&a, &p), 0);
    for (int g = 0; g < 15; g++)
        ASSERT_EQ(cmaes_fn_generation(&a, cmaes_fn_sphere, &o, pop, fit), 0);
    size_t size = lk_cmaes_state_size(&a);
    unsigned char *blob = malloc(size + 1), *bad = malloc(size + 1);
    ASSERT(blob && bad);
    ASSERT_EQ(lk_cmaes_save(&a, blob, size - 1), LK_ERANGE);
    ASSERT_EQ(lk_cmaes_save(&a, blob, size), 0);

    p.seed = 77;
    ASSERT_EQ(lk_cmaes_init(&b, &p), 0);
    /* every single-byte change, in two patterns */
    for (size_t i = 0; i < size; i++) {
        for (int pat = 0; pat < 2; pat++) {
            memcpy(bad, blob, size);
            bad[i] ^= pat ? 0xff : 0x01;
            int rc = lk_cmaes_load(&b, bad, size);
            if (rc != LK_EFORMAT)
                TEST_FAIL("byte %zu ^ %s: load returned %d", i, pat ? "ff" : "01", rc);
        }
    }
    /* truncation and trailing bytes */
    for (size_t k = 0; k < size; k++)
        ASSERT_EQ(lk_cmaes_load(&b, blob, k), LK_EFORMAT);
    memcpy(bad, blob, size);
    bad[size] = 0;
    ASSERT_EQ(lk_cmaes_load(&b, bad, size + 1), LK_EFORMAT);
    /* well-sealed but wrong version, inconsistent lambda, NaN sigma */
    memcpy(bad, blob, size);
    bad[8] = 2;
    reseal(bad, size);
    ASSERT_EQ(lk_cmaes_load(&b, bad, size), LK_EFORMAT);
    memcpy(bad, blob, size);
    bad[32 + 8] ^= 1; /* lambda no longer lambda0 << restarts */
    reseal(bad, size);
    ASSERT_EQ(lk_cmaes_load(&b, bad, size), LK_EFORMAT);
    memcpy(bad, blob, size);
    memset(bad + 32 + 20 * 8 + 8, 0xff, 8); /* sigma := NaN */
    reseal(bad, size);
    ASSERT_EQ(lk_cmaes_load(&b, bad, size), LK_EFORMAT);
    memcpy(bad, blob, size);
    reseal(bad, size);
    ASSERT_EQ(lk_cmaes_load(&b, bad, size), 0); /* the resealing itself is sound */

    /* a blob of another dimension */
    struct lk_cmaes d4;
    double x4[4] = {0};
    cmaes_fn_params(&p, 4, x4, 3);
    ASSERT_EQ(lk_cmaes_init(&d4, &p), 0);
    ASSERT_EQ(lk_cmaes_load(&d4, blob, size), LK_EINVAL);
    lk_cmaes_release(&d4);

    /* failed loads left `b` alone: it still matches a fresh object of seed 77 */
    struct lk_cmaes fresh;
    cmaes_fn_params(&p, 3, x0, 77);
    ASSERT_EQ(lk_cmaes_init(&fresh, &p), 0);
    lk_cmaes_release(&b);
    ASSERT_EQ(lk_cmaes_init(&b, &p), 0);
    for (size_t i = 32; i < size; i += 7) {
        memcpy(bad, blob, size);
        bad[i] ^= 0x10;
        ASSERT_EQ(lk_cmaes_load(&b, bad, size), LK_EFORMAT);
    }
    ASSERT_EQ(lk_cmaes_ask(&b, pop), 0);
    ASSERT_EQ(lk_cmaes_ask(&fresh, ref), 0);
    ASSERT(memcmp(pop, ref, sizeof(double) * 3 * lk_cmaes_lambda(&b)) == 0);
    /* and the intact blob loads */
    ASSERT_EQ(lk_cmaes_load(&b, blob, size), 0);
    free(blob);
    free(bad);
    lk_cmaes_release(&fresh);
    ASSERT(same_future(&a, &b, cmaes_fn_sphere, &o, 10));
    return 0;
}

/* ================================================================================== */
/* Bounds                                                                             */
/* ================================================================================== */

/* Run a shifted sphere in a box; every candidate must lie within it. */
static int bounded_run(struct lk_cmaes *c, const struct cmaes_problem *o, const double *lo,
                       const double *hi, int *outside)
{
    int n = lk_cmaes_dim(c);
    double pop[MAXN * 64], fit[64];
    *outside = 0;
    while (!lk_cmaes_stop(c)) {
        int lam = lk_cmaes_lambda(c);
        if (lam > 64 || lk_cmaes_ask(c, pop))
            return -1;
        for (int k = 0; k < lam; k++) {
            for (int i = 0; i < n; i++) {
                double v = pop[k * n + i];
                *outside += (lo && v < lo[i]) || (hi && v > hi[i]) || !isfinite(v);
            }
            fit[k] = cmaes_fn_sphere_shift(o, pop + (size_t)k * n);
        }
        if (lk_cmaes_tell(c, fit))
            return -1;
    }
    return lk_cmaes_stop(c);
}

TEST(cmaes_bounds_box)
{
    struct cmaes_problem o;
    struct lk_cmaes c;
    double lo[8], hi[8], shift[8], fopt = 0.0;
    for (int i = 0; i < 8; i++) {
        lo[i] = -1.0 - i;
        hi[i] = 0.5 + 0.25 * i;
        shift[i] = i % 3 == 0 ? -20.0 : i % 3 == 1 ? 20.0 : 0.1; /* 6 on a bound */
        double proj = fmin(fmax(shift[i], lo[i]), hi[i]);
        fopt += (proj - shift[i]) * (proj - shift[i]);
    }
    ASSERT_EQ(start(&c, &o, 8, 0.0,
                    (struct lk_cmaes_params){.seed = 21, .sigma0 = 2.0, .lower = lo,
                                             .upper = hi, .flags = LK_CMAES_FTARGET,
                                             .ftarget = fopt + 1e-9, .max_evals = 40000}),
              0);
    memcpy(o.shift, shift, sizeof shift);
    int outside;
    ASSERT_EQ(bounded_run(&c, &o, lo, hi, &outside), LK_CMAES_TARGET);
    ASSERT_EQ(outside, 0);
    const double *x = lk_cmaes_best_x(&c);
    for (int i = 0; i < 8; i++) {
        double proj = fmin(fmax(o.shift[i], lo[i]), hi[i]);
        /* f - fopt <= 1e-9: 2 |shift - bound| dx on a bound, dx^2 inside */
        ASSERT_NEAR(x[i], proj, proj == o.shift[i] ? 1e-4 : 1e-9);
        ASSERT(x[i] >= lo[i] && x[i] <= hi[i]);
    }
    ASSERT_LT(lk_cmaes_evaluations(&c), 10000);
    lk_cmaes_release(&c);
    return 0;
}

/* Lower bounds only (upper +inf), the optimum on them; plus x0 on a bound. */
TEST(cmaes_bounds_one_sided)
{
    struct cmaes_problem o;
    struct lk_cmaes c;
    const double x0[4] = {3.0, 2.0, 1.0, 1.0}, lo[4] = {1.0, 1.0, -5.0, 1.0};
    const double shift[4] = {-3.0, 0.0, 2.0, 4.0}, fopt = 16.0 + 1.0;
    cmaes_problem_setup(&o, 4);
    memcpy(o.shift, shift, sizeof shift);
    /* no upper bounds: p.upper NULL is +inf */
    struct lk_cmaes_params p = {.dim = 4, .x0 = x0, .sigma0 = 0.5, .seed = 8, .lower = lo,
                                .flags = LK_CMAES_FTARGET, .ftarget = fopt + 1e-10,
                                .max_evals = 20000};
    ASSERT_EQ(lk_cmaes_init(&c, &p), 0);
    int outside;
    ASSERT_EQ(bounded_run(&c, &o, lo, NULL, &outside), LK_CMAES_TARGET);
    ASSERT_EQ(outside, 0);
    const double *x = lk_cmaes_best_x(&c);
    ASSERT_NEAR(x[0], 1.0, 1e-6);
    ASSERT_NEAR(x[1], 1.0, 1e-6);
    ASSERT_NEAR(x[2], 2.0, 1e-4);
    ASSERT_NEAR(x[3], 4.0, 1e-4);
    lk_cmaes_release(&c);
    return 0;
}

/* ================================================================================== */
/* Stopping, IPOP, API                                                                */
/* ================================================================================== */

/* start(), then run `fn` to its stop: the reason, or -1. `c` stays for the test to inspect
 * and release. */
static int stop_run(struct lk_cmaes *c, cmaes_fn fn, int n, double x0v,
                    struct lk_cmaes_params p)
{
    struct cmaes_problem o;
    return start(c, &o, n, x0v, p) ? -1 : cmaes_fn_run(c, fn, &o);
}

TEST(cmaes_stop_maxevals)
{
    struct lk_cmaes c;
    ASSERT_EQ(stop_run(&c, cmaes_fn_rosenbrock, 10, 0.5,
                       (struct lk_cmaes_params){.seed = 1, .max_evals = 505}),
              LK_CMAES_MAXEVALS);
    ASSERT_EQ(lk_cmaes_lambda(&c), 10);
    ASSERT_EQ(lk_cmaes_evaluations(&c), 510); /* whole generations: first >= 505 */
    ASSERT_EQ(lk_cmaes_generation(&c), 51);
    double pop[100], fit[10] = {0};
    ASSERT_EQ(lk_cmaes_ask(&c, pop), LK_ESTATE);
    ASSERT_EQ(lk_cmaes_tell(&c, fit), LK_ESTATE);
    lk_cmaes_release(&c);
    return 0;
}

TEST(cmaes_stop_tolx)
{
    struct lk_cmaes c;
    double m[6];
    /* tolfun off */
    ASSERT_EQ(stop_run(&c, cmaes_fn_sphere, 6, 1.0,
                       (struct lk_cmaes_params){.seed = 2, .tolx = 1e-7, .tolfun = -1.0}),
              LK_CMAES_TOLX);
    lk_cmaes_mean(&c, m);
    for (int i = 0; i < 6; i++)
        ASSERT_NEAR(m[i], 0.0, 1e-6); /* the steps are below 1e-7 */
    ASSERT_LT(lk_cmaes_best_f(&c), 1e-12);
    ASSERT_LT(lk_cmaes_evaluations(&c), 3000);
    lk_cmaes_release(&c);
    return 0;
}

TEST(cmaes_stop_target)
{
    struct lk_cmaes c;
    int why = stop_run(&c, cmaes_fn_sphere, 6, 1.0,
                       (struct lk_cmaes_params){.seed = 3, .flags = LK_CMAES_FTARGET,
                                                .ftarget = 1e-4});
    ASSERT_EQ(why, LK_CMAES_TARGET);
    ASSERT(lk_cmaes_best_f(&c) <= 1e-4);
    ASSERT_LT(1e-7, lk_cmaes_best_f(&c)); /* stopped in the generation it got there */
    lk_cmaes_release(&c);
    return 0;
}

TEST(cmaes_stop_tolfun)
{
    struct lk_cmaes c;
    ASSERT_EQ(stop_run(&c, constant, 5, 0.0, (struct lk_cmaes_params){.seed = 4}),
              LK_CMAES_TOLFUN);
    /* the history must be full: 10 + ceil(30 n / lambda) generations */
    ASSERT_EQ(lk_cmaes_generation(&c), 10 + (30 * 5 + 7) / 8);
    lk_cmaes_release(&c);
    return 0;
}

/* Condition 1e20: the covariance matrix hits the 1e14 limit. */
static double ill(const struct cmaes_problem *o, const double *x)
{
    double s = 0.0;
    for (int i = 0; i < o->n; i++)
        s += pow(1e20, (double)i / (o->n - 1)) * x[i] * x[i];
    return s;
}

TEST(cmaes_stop_condition)
{
    struct lk_cmaes c;
    int why = stop_run(&c, ill, 4, 1.0,
                       (struct lk_cmaes_params){.seed = 5, .tolx = -1.0, .tolfun = -1.0});
    lk_cmaes_release(&c);
    ASSERT_EQ(why, LK_CMAES_CONDITION);
    return 0;
}

TEST(cmaes_ipop_doubles_lambda)
{
    struct cmaes_problem o;
    struct lk_cmaes c;
    struct lk_cmaes_params p;
    double x0[10] = {0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5};
    cmaes_problem_setup(&o, 10);
    cmaes_fn_params(&p, 10, x0, 6);
    p.tolx = 1e-3;
    p.ipop_restarts = 3;
    ASSERT_EQ(lk_cmaes_init(&c, &p), 0);
    ASSERT_EQ(lk_cmaes_max_lambda(&c), 80);
    int cap = lk_cmaes_max_lambda(&c), seen[4] = {0}, lam_prev = 10;
    double *pop = malloc(sizeof *pop * (10 * (size_t)cap + 1)), fit[80];
    ASSERT(pop);
    while (!lk_cmaes_stop(&c)) {
        int lam = lk_cmaes_lambda(&c), r = lk_cmaes_restarts(&c);
        ASSERT_EQ(lam, 10 << r);
        ASSERT(lam >= lam_prev);
        lam_prev = lam;
        seen[r] = 1;
        pop[10 * lam] = -12345.0; /* ask writes lambda rows, no more */
        ASSERT_EQ(lk_cmaes_ask(&c, pop), 0);
        ASSERT(pop[10 * lam] == -12345.0);
        for (int k = 0; k < lam; k++)
            fit[k] = cmaes_fn_sphere(&o, pop + 10 * k);
        ASSERT_EQ(lk_cmaes_tell(&c, fit), 0);
    }
    ASSERT_EQ(lk_cmaes_stop(&c), LK_CMAES_TOLX);
    ASSERT_EQ(lk_cmaes_restarts(&c), 3);
    ASSERT_EQ(lk_cmaes_last_restart(&c), LK_CMAES_TOLX);
    ASSERT_EQ(lk_cmaes_lambda(&c), 80);
    ASSERT(seen[0] && seen[1] && seen[2] && seen[3]);
    free(pop);
    lk_cmaes_release(&c);
    return 0;
}

/* NaN values rank last; the run still converges around them. */
static double half_nan(const struct cmaes_problem *o, const double *x)
{
    return x[0] > 0.8 ? NAN : cmaes_fn_sphere(o, x);
}

TEST(cmaes_nan_fitness)
{
    struct lk_cmaes c;
    int why = stop_run(&c, half_nan, 5, 1.0,
                       (struct lk_cmaes_params){.seed = 9, .flags = LK_CMAES_FTARGET,
                                                .ftarget = 1e-8, .max_evals = 20000});
    double best = lk_cmaes_best_f(&c);
    lk_cmaes_release(&c);
    ASSERT_EQ(why, LK_CMAES_TARGET);
    ASSERT(best <= 1e-8);
    return 0;
}

TEST(cmaes_api_errors)
{
    struct lk_cmaes c;
    struct lk_cmaes_params p;
    double x0[3] = {0, 0, 0}, lo[3] = {-1, -1, -1}, hi[3] = {1, 1, -1}, pop[64], fit[16];
    cmaes_fn_params(&p, 3, x0, 1);
    ASSERT_EQ(lk_cmaes_init(NULL, &p), LK_EINVAL);
    ASSERT_EQ(lk_cmaes_init(&c, NULL), LK_EINVAL);
    p.dim = 0;
    ASSERT_EQ(lk_cmaes_init(&c, &p), LK_EINVAL);
    p.dim = 3;
    p.sigma0 = 0.0;
    ASSERT_EQ(lk_cmaes_init(&c, &p), LK_EINVAL);
    p.sigma0 = NAN;
    ASSERT_EQ(lk_cmaes_init(&c, &p), LK_EINVAL);
    p.sigma0 = 1.0;
    p.lambda = 1;
    ASSERT_EQ(lk_cmaes_init(&c, &p), LK_EINVAL);
    p.lambda = 0;
    p.ipop_restarts = 31;
    ASSERT_EQ(lk_cmaes_init(&c, &p), LK_EINVAL);
    p.ipop_restarts = 0;
    p.lower = lo;
    p.upper = hi; /* hi[2] == lo[2] */
    ASSERT_EQ(lk_cmaes_init(&c, &p), LK_EINVAL);
    hi[2] = 1.0;
    x0[1] = 1.5;
    ASSERT_EQ(lk_cmaes_init(&c, &p), LK_ERANGE);
    x0[1] = 1.0; /* on the bound is fine */
    ASSERT_EQ(lk_cmaes_init(&c, &p), 0);
    ASSERT_EQ(lk_cmaes_lambda(&c), 7); /* 4 + floor(3 ln 3) */
    ASSERT(isinf(lk_cmaes_best_f(&c)));
    ASSERT(memcmp(lk_cmaes_best_x(&c), x0, sizeof x0) == 0);
    ASSERT_EQ(lk_cmaes_tell(&c, fit), LK_ESTATE);
    ASSERT_EQ(lk_cmaes_ask(&c, NULL), LK_EINVAL);
    ASSERT_EQ(lk_cmaes_ask(&c, pop), 0);
    ASSERT_EQ(lk_cmaes_tell(&c, NULL), LK_EINVAL);
    ASSERT_EQ(lk_cmaes_save(&c, NULL, 0), LK_EINVAL);
    ASSERT_EQ(lk_cmaes_load(&c, pop, 0), LK_EFORMAT);
    double mean[3];
    lk_cmaes_mean(&c, mean);
    ASSERT_NEAR(mean[0], 0.0, 1e-15);
    ASSERT_NEAR(mean[1], 1.0, 1e-12); /* x0 on the bound maps back onto it */
    ASSERT_STR_EQ(lk_cmaes_stop_name(LK_CMAES_TOLX), "tolx");
    ASSERT_STR_EQ(lk_cmaes_stop_name(99), "unknown");
    lk_cmaes_release(&c);
    lk_cmaes_release(&c); /* harmless twice */
    return 0;
}
