/*
 * Service endpoints: the health check and Prometheus metrics (the OpenAPI document is
 * served beside the route table, http_routes.c).
 */
#include <stdlib.h>

#include "http/handlers.h"
#include "http/http_metrics.h"
#include "store/store.h"

int http_h_healthz(struct http_request *rq)
{
    int v = store_schema_version();
    if (v < 0)
        return http_error(rq, 503, "unavailable", "the database is not available");
    return http_json(rq, 200,
                     json_pack("{s:s, s:i}", "status", "ok", "schema_version", v));
}

int http_h_metrics(struct http_request *rq)
{
    size_t len = 0;
    char *text = http_metrics_text(&len);
    if (!text)
        return http_internal(rq, "metrics");
    return http_take_text(rq, 200, "text/plain; version=0.0.4; charset=utf-8", text, len);
}
