/*
 * Benchmark registry: BENCH(name) defines a benchmark that registers itself; the runner
 * (bench/main.c) runs them all, or those whose names contain an argument, each printing
 * its own figures and ratios against the peers it measures in the same run.
 */
#ifndef LK_BENCH_H
#define LK_BENCH_H

#include <stdio.h>
#include <time.h>

typedef void (*bench_fn)(void);
void bench_register(const char *name, bench_fn fn);
const char *bench_shared_dir(void);

/* Monotonic time in seconds. */
static inline double bench_now(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + (double)ts.tv_nsec * 1e-9;
}

#define BENCH(name)                                                                     \
    static void bench_##name(void);                                                     \
    __attribute__((constructor)) static void bench_reg_##name(void)                     \
    {                                                                                   \
        bench_register(#name, bench_##name);                                            \
    }                                                                                   \
    static void bench_##name(void)

#endif
