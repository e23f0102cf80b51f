/*
 * Benchmarks of topology design and global optimization: candidate search times (the
 * paper: under 10 s for six candidates on its Satyr leg, about 0.1 s per minimisation),
 * automatic design of every shared character, objective evaluations per second, the
 * balance of the objective's terms, end-to-end design and optimization, and robustness
 * with and without E_singular (Fig. 11).
 *
 * LK_BENCH_QUICK=1 shortens the optimization budgets (for a smoke run).
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "bench.h"
#include "lk/candidates.h"
#include "lk/design.h"
#include "lk/io.h"
#include "lk/optrun.h"

static const char *const CHARACTERS[] = {"satyr-leg", "arm-wave",    "dragon-wing",
                                         "dragon-tail", "dragon-neck", "lanternino"};
#define N_CHARACTERS (sizeof CHARACTERS / sizeof *CHARACTERS)

static int load(const char *name, struct lk_assembly *a)
{
    char path[512];
    struct lk_error err;
    snprintf(path, sizeof path, "%s/characters/%s.json", bench_shared_dir(), name);
    if (lk_io_read_assembly_file(path, a, &err)) {
        printf("  cannot load %s: %s\n", path, err.text);
        return -1;
    }
    return 0;
}

static int cmp_d(const void *x, const void *y)
{
    double a = *(const double *)x, b = *(const double *)y;
    return (a > b) - (a < b);
}

static double median(double *v, int n)
{
    qsort(v, (size_t)n, sizeof *v, cmp_d);
    return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

static int quick(void)
{
    const char *q = getenv("LK_BENCH_QUICK");
    return q && *q && strcmp(q, "0") != 0;
}

BENCH(design_candidates)
{
    printf("  time to six validated candidates per motor (all pairs), median of 5 runs\n");
    printf("  %-12s %-14s %6s %6s %8s %10s %10s\n", "character", "motor", "pairs", "valid",
           "minima", "1 thr ms", "2 thr ms");
    const char *names[] = {"satyr-leg", "lanternino"};
    double worst_satyr = 0;
    for (int f = 0; f < 2; f++) {
        struct lk_assembly a;
        if (load(names[f], &a))
            continue;
        for (int m = 0; m < a.n_motors; m++) {
            if (a.motors[m].kind != LK_MOTOR_ANGLES)
                continue;
            double t[2][5];
            struct lk_candidates cs = {0};
            for (int th = 0; th < 2; th++)
                for (int r = 0; r < 5; r++) {
                    struct lk_error err;
                    lk_candidates_release(&cs);
                    double t0 = bench_now();
                    lk_candidates_search(&a, m, -1, -1, NULL, th + 1, 6, &cs, &err);
                    t[th][r] = (bench_now() - t0) * 1e3;
                }
            double t1 = median(t[0], 5), t2 = median(t[1], 5);
            if (f == 0)
                worst_satyr = fmax(worst_satyr, fmin(t1, t2));
            printf("  %-12s %-14s %6d %6d %8d %10.1f %10.1f\n", names[f], a.motors[m].id,
                   cs.pairs, cs.valid, cs.minima, t1, t2);
            lk_candidates_release(&cs);
        }
        lk_assembly_release(&a);
    }
    /* One minimisation: a pair's starts, timed, divided. */
    struct lk_assembly a;
    if (load("satyr-leg", &a) == 0) {
        struct lk_error err;
        struct lk_search *s = lk_search_new(&a, lk_assembly_find_motor(&a, "thigh-joint"), &err);
        struct lk_search_options opt;
        lk_search_defaults(&opt);
        opt.starts = 200;
        struct lk_minimum mins[32];
        double t0 = bench_now();
        lk_search_minima(s, lk_assembly_find_component(&a, "crank"),
                         lk_assembly_find_component(&a, "shin"), &opt, mins, 32);
        double per = (bench_now() - t0) * 1e3 / opt.starts;
        printf("  one minimisation (Newton from one start, with polish): %.3f ms; paper ~100 "
               "ms (ratio %.0fx); target < 0.2 ms: %s\n",
               per, 100 / per, per < 0.2 ? "met" : "NOT met");
        lk_search_free(s);
        lk_assembly_release(&a);
    }
    printf("  six candidates on satyr-leg: worst motor %.1f ms; paper < 10 s (ratio %.0fx); "
           "target < 50 ms: %s\n",
           worst_satyr, 1e4 / worst_satyr, worst_satyr < 50 ? "met" : "NOT met");
}

BENCH(design_auto)
{
    printf("  linkage design --auto (beam 3, 2 threads) on every shared character\n");
    printf("  %-12s %6s %6s %10s %12s %14s\n", "character", "steps", "comps", "seconds",
           "marker_rms", "sigma_min_min");
    for (size_t f = 0; f < N_CHARACTERS; f++) {
        struct lk_assembly a;
        if (load(CHARACTERS[f], &a))
            continue;
        struct lk_design_options opt;
        lk_design_defaults(&opt);
        opt.threads = 2;
        struct lk_design_result r;
        struct lk_error err;
        double t0 = bench_now();
        int rc = lk_design_auto(&a, &opt, &r, &err);
        double dt = bench_now() - t0;
        if (rc)
            printf("  %-12s failed: %s\n", CHARACTERS[f], err.text);
        else
            printf("  %-12s %6d %6d %10.2f %12.4g %14.4g\n", CHARACTERS[f], r.steps,
                   r.assembly.n_comps, dt, r.marker_rms, r.sigma_min_min);
        lk_design_result_release(&r);
        lk_assembly_release(&a);
    }
}

/* Auto-designed mechanism of a character (beam 2 to keep the benchmark short). */
static int mechanism(const char *name, struct lk_assembly *out)
{
    struct lk_assembly a;
    if (load(name, &a))
        return -1;
    struct lk_design_options opt;
    lk_design_defaults(&opt);
    opt.threads = 2;
    opt.beam = 2;
    struct lk_design_result r;
    struct lk_error err;
    int rc = lk_design_auto(&a, &opt, &r, &err);
    lk_assembly_release(&a);
    if (rc)
        return -1;
    *out = r.assembly;
    lk_assembly_init(&r.assembly);
    lk_design_result_release(&r);
    return 0;
}

static int no_progress(void *ctx, const struct lk_optrun_progress *p)
{
    (void)ctx;
    (void)p;
    return 0;
}

BENCH(optimize_evaluations)
{
    printf("  objective evaluations per second (one simulation each) and the terms'\n"
           "  balance at the topology-design result (weighted: 100 marker, 100 state,\n"
           "  500 joint, 1 singular)\n");
    printf("  %-12s %5s %5s %9s %9s %9s %9s %9s %9s\n", "character", "comps", "dim",
           "1 thr/s", "2 thr/s", "marker", "state", "joint", "singular");
    for (size_t f = 0; f < N_CHARACTERS; f++) {
        struct lk_assembly m;
        if (mechanism(CHARACTERS[f], &m))
            continue;
        double rate[2];
        struct lk_optrun_result r = {0};
        for (int th = 0; th < 2; th++) {
            struct lk_optrun_options opt;
            lk_optrun_defaults(&opt);
            opt.evals = quick() ? 100 : 400;
            opt.threads = th + 1;
            opt.progress = no_progress;
            struct lk_error err;
            lk_optrun_result_release(&r);
            double t0 = bench_now();
            lk_optrun(&m, NULL, &opt, &r, &err);
            rate[th] = r.evaluations / (bench_now() - t0);
        }
        struct lk_design_space sp;
        struct lk_error err;
        lk_design_space_init(&sp, &m, m.target.characteristic_length, &err);
        const struct lk_objective_terms *t = &r.before;
        printf("  %-12s %5d %5d %9.0f %9.0f %9.3g %9.3g %9.3g %9.3g\n", CHARACTERS[f],
               m.n_comps, sp.n, rate[0], rate[1], 100 * t->marker, 100 * t->state,
               500 * t->joint, t->singular);
        lk_design_space_release(&sp);
        lk_optrun_result_release(&r);
        lk_assembly_release(&m);
    }
}

BENCH(optimize_end_to_end)
{
    long long budget_small = quick() ? 600 : 12000, budget_big = quick() ? 300 : 3000;
    printf("  design --auto then optimize (2 threads; %lld evaluations, %lld for "
           "lanternino)\n",
           budget_small, budget_big);
    printf("  %-12s %8s %10s %10s %10s %10s %9s %8s\n", "character", "evals", "rms before",
           "rms after", "sig before", "sig after", "seconds", "evals/s");
    for (size_t f = 0; f < N_CHARACTERS; f++) {
        struct lk_assembly m;
        double t0 = bench_now();
        if (mechanism(CHARACTERS[f], &m))
            continue;
        double tdesign = bench_now() - t0;
        struct lk_optrun_options opt;
        lk_optrun_defaults(&opt);
        int big = strcmp(CHARACTERS[f], "lanternino") == 0;
        opt.evals = big ? budget_big : budget_small;
        opt.threads = 2;
        struct lk_optrun_result r;
        struct lk_error err;
        double t1 = bench_now();
        if (lk_optrun(&m, NULL, &opt, &r, &err)) {
            printf("  %-12s failed: %s\n", CHARACTERS[f], err.text);
            lk_assembly_release(&m);
            continue;
        }
        double topt = bench_now() - t1;
        printf("  %-12s %8lld %10.4g %10.4g %10.4g %10.4g %9.1f %8.0f  (%s; design %.1f s)\n",
               CHARACTERS[f], r.evaluations, r.before.marker_rms, r.after.marker_rms,
               r.before.sigma_min_min, r.after.sigma_min_min, tdesign + topt,
               r.evaluations / topt, r.stop, tdesign);
        lk_optrun_result_release(&r);
        lk_assembly_release(&m);
    }
    printf("  targets: satyr-leg class converged in < 60 s on two cores; lanternino class\n"
           "  < 15 min (projected from its evaluation rate for a 100000-evaluation run)\n");
}

BENCH(optimize_robustness)
{
    const char *name = "satyr-leg";
    long long evals = quick() ? 600 : 8000;
    printf("  %s: optimize with and without E_singular (%lld evaluations each), then\n"
           "  perturb every pin by U[-T, T] (200 trials) and count failures\n",
           name, evals);
    struct lk_assembly m;
    if (mechanism(name, &m))
        return;
    printf("  %-18s %10s %10s %8s %8s %8s %8s %10s\n", "objective", "marker_rms", "sigma_min",
           "T/L0", "locked", "flipped", "drift p95", "fail %");
    for (int with = 1; with >= 0; with--) {
        struct lk_optrun_options opt;
        lk_optrun_defaults(&opt);
        opt.evals = evals;
        opt.threads = 2;
        if (!with)
            opt.weights.singular = 0;
        struct lk_optrun_result r;
        struct lk_error err;
        if (lk_optrun(&m, NULL, &opt, &r, &err))
            continue;
        double L = r.assembly.target.characteristic_length;
        for (int k = 0; k < 3; k++) {
            double tl = (k == 0 ? 0.002 : k == 1 ? 0.005 : 0.01);
            struct lk_robustness rb;
            lk_robustness(&r.assembly, tl * L, 200, 7, &rb, NULL, NULL, &err);
            printf("  %-18s %10.4g %10.4g %8.3f %8d %8d %8.4f %10.1f\n",
                   with ? "motion + singular" : "motion only", r.after.marker_rms,
                   r.after.sigma_min_min, tl, rb.locked, rb.flipped, rb.drift_p95,
                   100.0 * rb.failure_share);
        }
        lk_optrun_result_release(&r);
    }
    lk_assembly_release(&m);
}
