/*
 * Request metrics in the Prometheus text format: a counter of requests by route and
 * status, and a latency histogram by route. Counters are atomics in fixed arrays indexed
 * by route and by a small table of statuses, so recording takes no lock. A route's labels
 * come with its records (the loop passes them), so that the metrics need not know the
 * route table. Queue depth and running jobs come from the store when /metrics is read.
 */
#include <stdarg.h>
#include <stdatomic.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "http/http_metrics.h"
#include "store/store.h"

#define MAX_ROUTES 64
#define N_EXTRA    2 /* "unmatched" and "static" */

static const int statuses[] = {200, 201, 202, 204, 206, 304, 400, 401, 403, 404, 405,
                               409, 413, 414, 415, 422, 429, 500, 501, 503, 0};
#define N_STATUS ((int)(sizeof statuses / sizeof statuses[0])) /* last: other */

static const double buckets[] = {0.001, 0.0025, 0.005, 0.01, 0.025, 0.05, 0.1,
                                 0.25,  0.5,    1,     2.5,  5,     10};
#define N_BUCKETS ((int)(sizeof buckets / sizeof buckets[0]))

static atomic_ullong counts[MAX_ROUTES + N_EXTRA][N_STATUS];
static atomic_ullong hist[MAX_ROUTES + N_EXTRA][N_BUCKETS + 1];
static atomic_ullong sum_us[MAX_ROUTES + N_EXTRA];

/* The labels of each route slot, set by its first record (NULL: never recorded). */
static _Atomic(const char *) route_method[MAX_ROUTES], route_pattern[MAX_ROUTES];

static int slot(int route)
{
    if (route >= 0 && route < MAX_ROUTES)
        return route;
    return route == -2 ? MAX_ROUTES + 1 : MAX_ROUTES;
}

static const char *label(int s)
{
    if (s < MAX_ROUTES)
        return atomic_load_explicit(&route_pattern[s], memory_order_acquire);
    return s == MAX_ROUTES ? "unmatched" : "static";
}

static const char *method_of(int s)
{
    return s < MAX_ROUTES ? atomic_load_explicit(&route_method[s], memory_order_acquire)
                          : "any";
}

void http_metrics_record(int route, const char *method, const char *pattern, int status,
                         double seconds)
{
    int r = slot(route), k = N_STATUS - 1;
    if (r < MAX_ROUTES) {
        atomic_store_explicit(&route_method[r], method, memory_order_release);
        atomic_store_explicit(&route_pattern[r], pattern, memory_order_release);
    }
    for (int i = 0; i < N_STATUS - 1; i++)
        if (statuses[i] == status)
            k = i;
    atomic_fetch_add_explicit(&counts[r][k], 1, memory_order_relaxed);
    int b = N_BUCKETS;
    for (int i = 0; i < N_BUCKETS; i++)
        if (seconds <= buckets[i]) {
            b = i;
            break;
        }
    atomic_fetch_add_explicit(&hist[r][b], 1, memory_order_relaxed);
    atomic_fetch_add_explicit(&sum_us[r], (unsigned long long)(seconds * 1e6),
                              memory_order_relaxed);
}

struct buf {
    char *p;
    size_t len, cap;
    int failed;
};

static void put(struct buf *b, const char *fmt, ...)
    __attribute__((format(printf, 2, 3)));

static void put(struct buf *b, const char *fmt, ...)
{
    if (b->failed)
        return;
    for (;;) {
        va_list ap;
        va_start(ap, fmt);
        int n = vsnprintf(b->p + b->len, b->cap - b->len, fmt, ap);
        va_end(ap);
        if (n < 0) {
            b->failed = 1;
            return;
        }
        if ((size_t)n < b->cap - b->len) {
            b->len += (size_t)n;
            return;
        }
        size_t cap = b->cap * 2 + (size_t)n;
        char *np = realloc(b->p, cap);
        if (!np) {
            b->failed = 1;
            return;
        }
        b->p = np;
        b->cap = cap;
    }
}

char *http_metrics_text(size_t *len)
{
    struct buf b = {malloc(16384), 0, 16384, 0};
    if (!b.p)
        return NULL;
    b.p[0] = '\0';
    put(&b, "# HELP linkaged_http_requests_total HTTP requests by route and status.\n"
            "# TYPE linkaged_http_requests_total counter\n");
    for (int s = 0; s < MAX_ROUTES + N_EXTRA; s++) {
        if (!label(s) || !method_of(s))
            continue; /* a route never recorded */
        for (int k = 0; k < N_STATUS; k++) {
            unsigned long long c =
                atomic_load_explicit(&counts[s][k], memory_order_relaxed);
            if (!c)
                continue;
            if (k == N_STATUS - 1)
                put(&b,
                    "linkaged_http_requests_total{method=\"%s\",route=\"%s\",status="
                    "\"other\"} "
                    "%llu\n",
                    method_of(s), label(s), c);
            else
                put(&b,
                    "linkaged_http_requests_total{method=\"%s\",route=\"%s\",status=\"%"
                    "d\"} "
                    "%llu\n",
                    method_of(s), label(s), statuses[k], c);
        }
    }
    put(&b, "# HELP linkaged_http_request_duration_seconds Request latency by route.\n"
            "# TYPE linkaged_http_request_duration_seconds histogram\n");
    for (int s = 0; s < MAX_ROUTES + N_EXTRA; s++) {
        if (!label(s) || !method_of(s))
            continue; /* a route never recorded */
        unsigned long long cum = 0, h[N_BUCKETS + 1];
        for (int i = 0; i <= N_BUCKETS; i++)
            h[i] = atomic_load_explicit(&hist[s][i], memory_order_relaxed);
        unsigned long long total = 0;
        for (int i = 0; i <= N_BUCKETS; i++)
            total += h[i];
        if (!total)
            continue;
        for (int i = 0; i < N_BUCKETS; i++) {
            cum += h[i];
            put(&b,
                "linkaged_http_request_duration_seconds_bucket{method=\"%s\",route=\"%"
                "s\","
                "le=\"%g\"} %llu\n",
                method_of(s), label(s), buckets[i], cum);
        }
        put(&b,
            "linkaged_http_request_duration_seconds_bucket{method=\"%s\",route=\"%s\","
            "le=\"+Inf\"} %llu\n",
            method_of(s), label(s), total);
        put(&b,
            "linkaged_http_request_duration_seconds_sum{method=\"%s\",route=\"%s\"} "
            "%.6f\n",
            method_of(s), label(s),
            (double)atomic_load_explicit(&sum_us[s], memory_order_relaxed) / 1e6);
        put(&b,
            "linkaged_http_request_duration_seconds_count{method=\"%s\",route=\"%s\"} "
            "%llu\n",
            method_of(s), label(s), total);
    }
    int64_t queued, running;
    store_job_counts(&queued, &running);
    put(&b,
        "# HELP linkaged_jobs_queued Optimization jobs waiting to run.\n"
        "# TYPE linkaged_jobs_queued gauge\nlinkaged_jobs_queued %lld\n"
        "# HELP linkaged_jobs_running Optimization jobs running now.\n"
        "# TYPE linkaged_jobs_running gauge\nlinkaged_jobs_running %lld\n",
        (long long)queued, (long long)running);
    if (b.failed) {
        free(b.p);
        return NULL;
    }
    *len = b.len;
    return b.p;
}
