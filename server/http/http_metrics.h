/*
 * Request metrics in the Prometheus text format (http_metrics.c): the server loop counts
 * every finished request, GET /metrics (http_service.c) reads them. Safe from any
 * thread; recording takes no lock.
 */
#ifndef LK_HTTP_METRICS_H
#define LK_HTTP_METRICS_H

#include <stddef.h>

/*
 * Count one finished request of route index `route` (-1: unrouted, -2: a static file)
 * with its labels: `method` and `pattern` (static strings; for a route, its method and
 * path pattern, the same on every call).
 */
void http_metrics_record(int route, const char *method, const char *pattern, int status,
                         double seconds);
/* The Prometheus text exposition (caller frees), or NULL when out of memory. */
char *http_metrics_text(size_t *len);

#endif
