/*
 * Test problems and runs shared by the CMA-ES tests and benchmarks (cmaes_functions.h).
 */
#include <cblas.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "cmaes_functions.h"
#include "cmaes_reference.h"

double cmaes_fn_sphere(const struct cmaes_problem *o, const double *x)
{
    return cblas_ddot(o->n, x, 1, x, 1);
}

double cmaes_fn_sphere_shift(const struct cmaes_problem *o, const double *x)
{
    double s = 0.0;
    for (int i = 0; i < o->n; i++)
        s += (x[i] - o->shift[i]) * (x[i] - o->shift[i]);
    return s;
}

double cmaes_fn_rosenbrock(const struct cmaes_problem *o, const double *x)
{
    double s = 0.0;
    for (int i = 0; i + 1 < o->n; i++) {
        double a = x[i + 1] - x[i] * x[i], b = 1.0 - x[i];
        s += 100.0 * a * a + b * b;
    }
    return s;
}

double cmaes_fn_ellipsoid(const struct cmaes_problem *o, const double *x)
{
    double y[CMAES_FN_MAXN], s = 0.0;
    cblas_dgemv(CblasRowMajor, CblasNoTrans, o->n, o->n, 1.0, o->rot, o->n, x, 1, 0.0, y, 1);
    for (int i = 0; i < o->n; i++)
        s += o->scale[i] * y[i] * y[i];
    return s;
}

/* Knuth's MMIX LCG, 53 high bits in (0, 1): any fixed generator does for a rotation. */
static double lcg_uniform(uint64_t *s)
{
    *s = *s * 6364136223846793005ULL + 1442695040888963407ULL;
    return ((double)(*s >> 11) + 0.5) * 0x1p-53;
}

void cmaes_problem_setup(struct cmaes_problem *o, int n)
{
    memset(o, 0, sizeof *o);
    o->n = n;
    uint64_t s = 20240611;
    for (int i = 0; i < n * n; i++) {
        double u = lcg_uniform(&s), v = lcg_uniform(&s);
        o->rot[i] = sqrt(-2.0 * log(u)) * cos(6.283185307179586 * v);
    }
    for (int i = 0; i < n; i++) {
        double *r = o->rot + (size_t)i * n;
        for (int k = 0; k < i; k++)
            cblas_daxpy(n, -cblas_ddot(n, r, 1, o->rot + (size_t)k * n, 1),
                        o->rot + (size_t)k * n, 1, r, 1);
        cblas_dscal(n, 1.0 / cblas_dnrm2(n, r, 1), r, 1);
        o->scale[i] = n > 1 ? pow(1e6, (double)i / (n - 1)) : 1.0;
    }
}

void cmaes_fn_params(struct lk_cmaes_params *p, int n, const double *x0, uint64_t seed)
{
    memset(p, 0, sizeof *p);
    p->dim = n;
    p->x0 = x0;
    p->sigma0 = 0.5;
    p->seed = seed;
}

int cmaes_fn_generation(struct lk_cmaes *c, cmaes_fn fn, const struct cmaes_problem *o,
                        double *pop, double *fit)
{
    int rc = lk_cmaes_ask(c, pop);
    if (rc)
        return rc;
    int lam = lk_cmaes_lambda(c), n = lk_cmaes_dim(c);
    for (int k = 0; k < lam; k++)
        fit[k] = fn(o, pop + (size_t)k * n);
    return lk_cmaes_tell(c, fit);
}

int cmaes_fn_run(struct lk_cmaes *c, cmaes_fn fn, const struct cmaes_problem *o)
{
    int cap = lk_cmaes_max_lambda(c), n = lk_cmaes_dim(c);
    double *pop = malloc(sizeof *pop * (size_t)cap * n), *fit = malloc(sizeof *fit * cap);
    int why = -1;
    if (pop && fit) {
        while (!lk_cmaes_stop(c))
            if (cmaes_fn_generation(c, fn, o, pop, fit))
                break;
        why = lk_cmaes_stop(c) ? lk_cmaes_stop(c) : -1;
    }
    free(pop);
    free(fit);
    return why;
}

double cmaes_fn_evals_to_target(cmaes_fn fn, const struct cmaes_problem *o, double x0v,
                                uint64_t seed, int *stop, double *best)
{
    struct lk_cmaes c;
    struct lk_cmaes_params p;
    double x0[CMAES_FN_MAXN];
    for (int i = 0; i < o->n; i++)
        x0[i] = x0v;
    cmaes_fn_params(&p, o->n, x0, seed);
    p.flags = LK_CMAES_FTARGET;
    p.ftarget = 1e-10;
    p.ipop_restarts = 9;
    if (lk_cmaes_init(&c, &p))
        return -1;
    int why = cmaes_fn_run(&c, fn, o);
    double evals = (double)lk_cmaes_evaluations(&c), f = lk_cmaes_best_f(&c);
    lk_cmaes_release(&c);
    if (stop)
        *stop = why;
    if (best)
        *best = f;
    return why == LK_CMAES_TARGET && f <= 1e-10 ? evals : -1;
}

static int by_value(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

double cmaes_fn_median(double *v, int k)
{
    qsort(v, (size_t)k, sizeof *v, by_value);
    return k % 2 ? v[k / 2] : 0.5 * (v[k / 2 - 1] + v[k / 2]);
}

#define CASE(fn, n, x0, evals) {#fn, cmaes_fn_##fn, n, x0, evals},
const struct cmaes_case cmaes_cases[] = {CMAES_REFERENCE(CASE)};
const int cmaes_n_cases = sizeof cmaes_cases / sizeof cmaes_cases[0];
