/*
 * The access log: one line per finished request (method, path, route, status, duration,
 * user, client) through the common logger (lk/log.h), which also carries the HTTP
 * layer's other messages. Safe from any thread.
 */
#include "http/http_log.h"
#include "http/http_request.h"
#include "lk/log.h"

void http_log_request(const struct http_request *rq, double seconds)
{
    if (!lk_log_enabled(LK_LOG_INFO))
        return;
    json_t *f = json_object();
    json_object_set_new(f, "method",
                        lk_log_string(rq->log_method, sizeof rq->log_method));
    json_object_set_new(f, "path", lk_log_string(rq->log_path, sizeof rq->log_path));
    json_object_set_new(f, "route", json_string(rq->route_label));
    json_object_set_new(f, "status", json_integer(rq->status));
    json_object_set_new(f, "duration_ms", json_real(seconds * 1e3));
    json_object_set_new(f, "user", rq->user_id ? json_sprintf("%lld", (long long)rq->user_id)
                                               : json_null());
    json_object_set_new(f, "ip", json_string(rq->ip));
    lk_log_fields(LK_LOG_INFO, "http", "request", f);
}
