/*
 * Benchmarks of the CMA-ES optimizer (server/core/cmaes.c). cmaes_functions: evaluations
 * and seconds per run to f < 1e-10 on sphere, Rosenbrock and a rotated ellipsoid in
 * 10/20/40-D (median of 10 seeds), against the reference counts of an independent CMA-ES
 * (python3-cmaes; tests/unit/core/cmaes_reference.h, written by cmaes_reference.py, not
 * measured in this run). cmaes_overhead: the optimizer's own cost in microseconds per
 * generation with a trivial objective, against per-generation figures of the C reference
 * implementation of CMA-ES measured once on this machine (about 4 / 10 / 35 us), not in
 * this run. Both print our figure, the reference figure and the ratio. The overhead is
 * measured twice: with OpenBLAS as the process configured it, and with OpenBLAS held to
 * one thread (restored afterwards), since LAPACK's tridiagonalisation inside dsyevd runs
 * threaded level-2 BLAS whose hand-offs cost more than the arithmetic at these sizes.
 * The problems are those of the unit tests (tests/unit/core/cmaes_functions.c).
 */
#include <cblas.h>
#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "../tests/unit/core/cmaes_functions.h"
#include "bench.h"
#include "lk/cmaes.h"

#define MAXN CMAES_FN_MAXN
#define SEEDS 10

BENCH(cmaes_functions)
{
    printf("  median of %d seeds to f < 1e-10, sigma0 0.5, default lambda; reference: "
           "python3-cmaes,\n  counts of cmaes_reference.h (measured by cmaes_reference.py, "
           "not in this run)\n",
           SEEDS);
    printf("  %-12s %4s %10s %10s %7s %10s %6s\n", "function", "dim", "evals",
           "reference", "ratio", "s/run", "failed");
    for (int i = 0; i < cmaes_n_cases; i++) {
        const struct cmaes_case *k = &cmaes_cases[i];
        struct cmaes_problem o;
        double evals[SEEDS], secs[SEEDS];
        int ok = 0, failed = 0;
        cmaes_problem_setup(&o, k->n);
        for (int s = 0; s < SEEDS; s++) {
            double t = bench_now();
            double e = cmaes_fn_evals_to_target(k->fn, &o, k->x0, 1000 + (uint64_t)s, NULL,
                                                NULL);
            if (e < 0) {
                failed++;
                continue;
            }
            evals[ok] = e;
            secs[ok++] = bench_now() - t;
        }
        double me = ok ? cmaes_fn_median(evals, ok) : NAN;
        double ms = ok ? cmaes_fn_median(secs, ok) : NAN;
        printf("  %-12s %4d %10.0f %10d %7.3f %10.4f %6d\n", k->name, k->n, me, k->reference,
               me / k->reference, ms, failed);
    }
}

/* Microseconds per generation on the sphere, runs restarted at f < 1e-30. */
static double overhead(int n, double min_seconds)
{
    struct cmaes_problem o;
    double x0[MAXN], pop[MAXN * 64], fit[64], spent = 0.0;
    long long gens = 0;
    cmaes_problem_setup(&o, n);
    for (int i = 0; i < n; i++)
        x0[i] = 0.5;
    for (uint64_t seed = 1; spent < min_seconds; seed++) {
        struct lk_cmaes c;
        struct lk_cmaes_params p;
        cmaes_fn_params(&p, n, x0, seed);
        p.flags = LK_CMAES_FTARGET;
        p.ftarget = 1e-30;
        p.tolx = -1.0;
        p.tolfun = -1.0;
        if (lk_cmaes_init(&c, &p) || lk_cmaes_lambda(&c) > 64)
            return NAN;
        double t0 = bench_now();
        while (!lk_cmaes_stop(&c))
            cmaes_fn_generation(&c, cmaes_fn_sphere, &o, pop, fit);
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
    printf("  us per generation, sphere (ask + evaluate + tell); reference: the C CMA-ES, "
           "figures\n  measured once on this machine, not in this run\n");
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
            printf("  %4d %-22s %10.2f %10.0f %7.3f  (reference measured once, not in this "
                   "run)\n",
                   dims[i], label, us, ref[i], us / ref[i]);
        }
    }
    openblas_set_num_threads(threads);
}
