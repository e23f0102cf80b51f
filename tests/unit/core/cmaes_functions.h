/*
 * Test problems of the CMA-ES tests (tests/unit/core/test_cmaes.c) and benchmarks
 * (bench/bench_cmaes.c): sphere, shifted sphere, Rosenbrock and a rotated ellipsoid, the
 * run to a target that both measure, and the reference evaluation counts of an
 * independent CMA-ES on the same problems (cmaes_reference.h, which
 * tests/unit/core/cmaes_reference.py writes). Not thread-safe: a problem is set up once,
 * then read.
 */
#ifndef LK_TEST_CMAES_FUNCTIONS_H
#define LK_TEST_CMAES_FUNCTIONS_H

#include <stdint.h>

#include "lk/cmaes.h"

#define CMAES_FN_MAXN 40

struct cmaes_problem {
    int n;
    double shift[CMAES_FN_MAXN]; /* optimum of cmaes_fn_sphere_shift */
    double rot[CMAES_FN_MAXN * CMAES_FN_MAXN];
    double scale[CMAES_FN_MAXN];
};

typedef double (*cmaes_fn)(const struct cmaes_problem *o, const double *x);

double cmaes_fn_sphere(const struct cmaes_problem *o, const double *x);
double cmaes_fn_sphere_shift(const struct cmaes_problem *o, const double *x);
double cmaes_fn_rosenbrock(const struct cmaes_problem *o, const double *x);
/* f(x) = sum 1e6^((i-1)/(n-1)) y_i^2, y = R x. */
double cmaes_fn_ellipsoid(const struct cmaes_problem *o, const double *x);

/* `o` for dimension `n`: no shift, and a random rotation from a fixed seed (Gram-Schmidt
 * on a Gaussian matrix, as cmaes_reference.py builds it). */
void cmaes_problem_setup(struct cmaes_problem *o, int n);

/* Parameters of `n` dimensions from x0 (borrowed), sigma0 0.5, `seed`, all else default. */
void cmaes_fn_params(struct lk_cmaes_params *p, int n, const double *x0, uint64_t seed);

/* One generation: ask, evaluate into `fit`, tell. The tell() code (or ask()'s). */
int cmaes_fn_generation(struct lk_cmaes *c, cmaes_fn fn, const struct cmaes_problem *o,
                        double *pop, double *fit);

/* Run until a stop; the reason, -1 on an API failure. */
int cmaes_fn_run(struct lk_cmaes *c, cmaes_fn fn, const struct cmaes_problem *o);

/*
 * Evaluations of one run to f < 1e-10 (the default population, sigma0 0.5, x0 = `x0v`
 * everywhere, up to 9 IPOP restarts), or -1 when it stopped otherwise; the stop reason
 * goes to `*stop` (may be NULL), the best value to `*best` (may be NULL).
 */
double cmaes_fn_evals_to_target(cmaes_fn fn, const struct cmaes_problem *o, double x0v,
                                uint64_t seed, int *stop, double *best);

/* The median of `k` values (sorts `v`). */
double cmaes_fn_median(double *v, int k);

/* The problems with a reference count (cmaes_reference.h), in its order. */
struct cmaes_case {
    const char *name;
    cmaes_fn fn;
    int n;
    double x0;
    int reference; /* median evaluations of the reference CMA-ES */
};
extern const struct cmaes_case cmaes_cases[];
extern const int cmaes_n_cases;

#endif
