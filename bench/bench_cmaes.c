/*
 * Benchmarks of the CMA-ES optimizer (server/core/cmaes.c). cmaes_functions: evaluations
 * and seconds per run to f < 1e-10 on sphere, Rosenbrock and a rotated ellipsoid in
 * 10/20/40-D (median of 10 seeds), against the reference CMA-ES measured on this machine.
 * cmaes_overhead: the optimizer's own cost in microseconds per generation with a trivial
 * objective, against the reference C implementation (about 4 / 10 / 35 us). Both print
 * our figure, the reference figure and the ratio. The overhead is measured twice: with
 * OpenBLAS as the process configured it, and with OpenBLAS held to one thread (restored
 * afterwards), since LAPACK's tridiagonalisation inside dsyevd runs threaded level-2
 * BLAS whose hand-offs cost more than the arithmetic at these sizes.
 */
#include <cblas.h>
#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "bench.h"
#include "lk/cmaes.h"

#define MAXN 40
#define SEEDS 10

struct objective {
    int n;
    double rot[MAXN * MAXN];
    double scale[MAXN];
};

typedef double (*objective_fn)(const struct objective *o, const double *x);

static double sphere(const struct objective *o, const double *x)
{
    double s = 0.0;
    for (int i = 0; i < o->n; i++)
        s += x[i] * x[i];
    return s;
}

static double rosenbrock(const struct objective *o, const double *x)
{
    double s = 0.0;
    for (int i = 0; i + 1 < o->n; i++) {
        double a = x[i + 1] - x[i] * x[i], b = 1.0 - x[i];
        s += 100.0 * a * a + b * b;
    }
    return s;
}

/* f(x) = sum 1e6^((i-1)/(n-1)) y_i^2, y = R x. */
static double ellipsoid(const struct objective *o, const double *x)
{
    double s = 0.0;
    for (int i = 0; i < o->n; i++) {
        const double *r = o->rot + (size_t)i * o->n;
        double y = 0.0;
        for (int j = 0; j < o->n; j++)
            y += r[j] * x[j];
        s += o->scale[i] * y * y;
    }
    return s;
}

static uint64_t bench_rng(uint64_t *s)
{
    uint64_t z = (*s += 0x9e3779b97f4a7c15ULL);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
    return z ^ (z >> 31);
}

/* A random rotation from a fixed seed: Gram-Schmidt on a Gaussian matrix. */
static void objective_setup(struct objective *o, int n)
{
    memset(o, 0, sizeof *o);
    o->n = n;
    uint64_t s = 20240611;
    for (int i = 0; i < n * n; i++) {
        double u = ((double)(bench_rng(&s) >> 11) + 0.5) * 0x1p-53;
        double v = (double)(bench_rng(&s) >> 11) * 0x1p-53;
        o->rot[i] = sqrt(-2.0 * log(u)) * cos(6.283185307179586 * v);
    }
    for (int i = 0; i < n; i++) {
        double *r = o->rot + (size_t)i * n;
        for (int k = 0; k < i; k++) {
            const double *q = o->rot + (size_t)k * n;
            double d = 0.0;
            for (int j = 0; j < n; j++)
                d += r[j] * q[j];
            for (int j = 0; j < n; j++)
                r[j] -= d * q[j];
        }
        double len = 0.0;
        for (int j = 0; j < n; j++)
            len += r[j] * r[j];
        len = sqrt(len);
        for (int j = 0; j < n; j++)
            r[j] /= len;
        o->scale[i] = pow(1e6, (double)i / (n - 1));
    }
}

static int by_value(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

static double median(double *v, int k)
{
    qsort(v, (size_t)k, sizeof *v, by_value);
    return k % 2 ? v[k / 2] : 0.5 * (v[k / 2 - 1] + v[k / 2]);
}

/* One run to f < 1e-10; evaluations, or -1 if it stopped otherwise. */
static double run_to_target(objective_fn fn, const struct objective *o, double x0v,
                            uint64_t seed, double *seconds)
{
    struct lk_cmaes c;
    struct lk_cmaes_params p;
    double x0[MAXN];
    for (int i = 0; i < o->n; i++)
        x0[i] = x0v;
    memset(&p, 0, sizeof p);
    p.dim = o->n;
    p.x0 = x0;
    p.sigma0 = 0.5;
    p.seed = seed;
    p.flags = LK_CMAES_FTARGET;
    p.ftarget = 1e-10;
    p.ipop_restarts = 9;
    double t0 = bench_now();
    if (lk_cmaes_init(&c, &p))
        return -1;
    int cap = lk_cmaes_max_lambda(&c), n = o->n;
    double *pop = malloc(sizeof *pop * (size_t)cap * n), *fit = malloc(sizeof *fit * cap);
    double evals = -1;
    if (pop && fit) {
        while (!lk_cmaes_stop(&c)) {
            int lam = lk_cmaes_lambda(&c);
            if (lk_cmaes_ask(&c, pop))
                break;
            for (int k = 0; k < lam; k++)
                fit[k] = fn(o, pop + (size_t)k * n);
            if (lk_cmaes_tell(&c, fit))
                break;
        }
        if (lk_cmaes_stop(&c) == LK_CMAES_TARGET)
            evals = (double)lk_cmaes_evaluations(&c);
    }
    *seconds = bench_now() - t0;
    free(pop);
    free(fit);
    lk_cmaes_release(&c);
    return evals;
}

BENCH(cmaes_functions)
{
    static const struct {
        const char *name;
        objective_fn fn;
        double x0;
        int n, ref;
    } cases[] = {
        {"sphere", sphere, 0.5, 10, 1570},
        {"sphere", sphere, 0.5, 20, 2920},
        {"sphere", sphere, 0.5, 40, 5510},
        {"rosenbrock", rosenbrock, 0.0, 10, 5110},
        {"rosenbrock", rosenbrock, 0.0, 20, 16700},
        {"rosenbrock", rosenbrock, 0.0, 40, 61400},
        {"ellipsoid", ellipsoid, 0.5, 10, 4270},
        {"ellipsoid", ellipsoid, 0.5, 20, 13200},
        {"ellipsoid", ellipsoid, 0.5, 40, 48700},
    };
    printf("  median of %d seeds to f < 1e-10, sigma0 0.5, default lambda\n", SEEDS);
    printf("  %-12s %4s %10s %10s %7s %10s %6s\n", "function", "dim", "evals",
           "reference", "ratio", "s/run", "failed");
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        struct objective o;
        double evals[SEEDS], secs[SEEDS];
        int ok = 0, failed = 0;
        objective_setup(&o, cases[i].n);
        for (int s = 0; s < SEEDS; s++) {
            double t,
                e = run_to_target(cases[i].fn, &o, cases[i].x0, 1000 + (uint64_t)s, &t);
            if (e < 0) {
                failed++;
                continue;
            }
            evals[ok] = e;
            secs[ok++] = t;
        }
        double me = ok ? median(evals, ok) : NAN, ms = ok ? median(secs, ok) : NAN;
        printf("  %-12s %4d %10.0f %10d %7.3f %10.4f %6d\n", cases[i].name, cases[i].n,
               me, cases[i].ref, me / cases[i].ref, ms, failed);
    }
}

/* Microseconds per generation on the sphere, runs restarted at f < 1e-30. */
static double overhead(int n, double min_seconds)
{
    struct objective o;
    double x0[MAXN], pop[MAXN * 64], fit[64], spent = 0.0;
    long long gens = 0;
    objective_setup(&o, n);
    for (int i = 0; i < n; i++)
        x0[i] = 0.5;
    for (uint64_t seed = 1; spent < min_seconds; seed++) {
        struct lk_cmaes c;
        struct lk_cmaes_params p;
        memset(&p, 0, sizeof p);
        p.dim = n;
        p.x0 = x0;
        p.sigma0 = 0.5;
        p.seed = seed;
        p.flags = LK_CMAES_FTARGET;
        p.ftarget = 1e-30;
        p.tolx = -1.0;
        p.tolfun = -1.0;
        if (lk_cmaes_init(&c, &p) || lk_cmaes_lambda(&c) > 64)
            return NAN;
        int lam = lk_cmaes_lambda(&c);
        double t0 = bench_now();
        while (!lk_cmaes_stop(&c)) {
            lk_cmaes_ask(&c, pop);
            for (int k = 0; k < lam; k++)
                fit[k] = sphere(&o, pop + (size_t)k * n);
            lk_cmaes_tell(&c, fit);
        }
        spent += bench_now() - t0;
        gens += lk_cmaes_generation(&c);
        lk_cmaes_release(&c);
    }
    return spent / (double)gens * 1e6;
}

BENCH(cmaes_overhead)
{
    static const int dims[] = {10, 20, 40};
    static const double ref[] = {4.0, 10.0, 35.0};
    int threads = openblas_get_num_threads();
    printf("  us per generation, sphere (ask + evaluate + tell), reference: C CMA-ES\n");
    printf("  %4s %-22s %10s %10s %7s\n", "dim", "OpenBLAS", "us/gen", "reference",
           "ratio");
    for (int pass = 0; pass < 2; pass++) {
        if (pass == 1)
            openblas_set_num_threads(1);
        for (int i = 0; i < 3; i++) {
            double us = overhead(dims[i], 0.5);
            char label[32];
            snprintf(label, sizeof label, "%d thread%s%s", pass ? 1 : threads,
                     (pass ? 1 : threads) == 1 ? "" : "s", pass ? " (set)" : " (as is)");
            printf("  %4d %-22s %10.2f %10.0f %7.3f\n", dims[i], label, us, ref[i],
                   us / ref[i]);
        }
    }
    openblas_set_num_threads(threads);
}
