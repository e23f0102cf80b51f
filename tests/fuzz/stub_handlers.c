/*
 * Stand-ins for the handlers of http_teams.c, the design files and http_jobs.c (every
 * handler in handlers.h outside the files the harness links), which need a database and
 * worker threads. Each checks what the dispatcher promises a handler (the caller is
 * authenticated when the route says so, a cookie write passed the CSRF check, the body
 * has the route's shape), then does what the real handlers do first with the request
 * (path ids, string members, query arguments) through the real request API, and answers
 * the route's success status with a small JSON body.
 */
#include <string.h>

#include "fake_backend.h"
#include "fuzz.h"
#include "http/handlers.h"
#include "http/http_routes.h"
#include "store/store.h"

/* The body reached the handler with the route's shape: the real shape check, run again
 * on a scratch request, accepts it. */
static void check_shape(const struct http_request *rq, const struct http_schema *s)
{
    FUZZ_CHECK(json_is_object(rq->json), "handler of %s ran without a body object",
               rq->route_label);
    struct http_request probe;
    memset(&probe, 0, sizeof probe);
    probe.json = rq->json;
    probe.resp_fd = -1;
    probe.method = rq->method;
    probe.route_label = rq->route_label;
    int st = http_check_body(&probe, s);
    const json_t *e = json_object_get(probe.resp, "error");
    FUZZ_CHECK(st == 0, "%s: a body of the wrong shape reached the handler (%s: %s)",
               rq->route_label, json_string_value(json_object_get(e, "code")),
               json_string_value(json_object_get(e, "message")));
    http_answer_reset(&probe);
}

static int stub(struct http_request *rq)
{
    FUZZ_CHECK(rq->route >= 0 && rq->route < http_n_routes, "handler for route %d",
               rq->route);
    const struct http_route *r = &http_routes[rq->route];
    if (r->auth == HTTP_AUTH_USER)
        FUZZ_CHECK(rq->user_id == FAKE_USER_ID && rq->cred != HTTP_CRED_NONE,
                   "%s ran for user %lld", r->pattern, (long long)rq->user_id);
    if (rq->cred == HTTP_CRED_COOKIE && strcmp(rq->method, "GET") != 0 &&
        strcmp(rq->method, "HEAD") != 0) {
        const char *xrw = http_header(rq, "X-Requested-With");
        const char *site = http_header(rq, "Sec-Fetch-Site");
        FUZZ_CHECK(xrw && *xrw, "cookie %s %s without X-Requested-With", rq->method,
                   rq->url);
        FUZZ_CHECK(!site || !strcmp(site, "same-origin") || !strcmp(site, "none"),
                   "cookie %s with Sec-Fetch-Site %s", rq->method, site);
    }
    if (r->body)
        check_shape(rq, r->body);
    else
        FUZZ_CHECK(rq->json == NULL && rq->body_len == 0,
                   "%s: a body reached the handler", r->pattern);

    json_t *params = json_object();
    for (int i = 0; i < rq->nparams; i++) {
        int64_t id = 0;
        if (http_param_id(rq, rq->pnames[i], rq->pnames[i], &id) != 0) {
            json_decref(params);
            FUZZ_CHECK(rq->status == 404, "bad id answered %d", rq->status);
            return rq->status;
        }
        FUZZ_CHECK(id > 0, "id %lld", (long long)id);
        json_object_set_new(params, rq->pnames[i], http_id_json(id));
    }
    if (r->body)
        for (int i = 0; i < r->body->n; i++) {
            const struct http_field *f = &r->body->fields[i];
            json_t *v = http_body(rq, f->name);
            if (f->type == HTTP_F_STRING && v &&
                http_check_string(rq, f->name, json_string_value(v), 1, STORE_NAME_MAX) !=
                    0) {
                json_decref(params);
                return rq->status;
            }
            int64_t id;
            if (f->type == HTTP_F_ID && v &&
                http_parse_id(json_string_value(v), &id) != 0) {
                json_decref(params);
                return http_error_field(rq, 404, "not_found", f->name, "no such step");
            }
        }
    const char *fmt = http_query(rq, "format"), *design = http_query(rq, "design");
    int64_t did;
    if (design && http_parse_id(design, &did) != 0) {
        json_decref(params);
        return http_error(rq, 404, "not_found", "design '%s' not found", design);
    }
    if (fmt && strcmp(fmt, "json") != 0) {
        json_decref(params);
        return http_error_field(rq, 422, "invalid_field", "format",
                                "format '%s' is not supported", fmt);
    }
    if (r->success == 204) {
        json_decref(params);
        return http_no_content(rq);
    }
    return http_json(rq, r->success,
                     json_pack("{s:s, s:o}", "route", r->pattern, "params", params));
}

#define STUB(name)                                                                       \
    int name(struct http_request *rq)                                                    \
    {                                                                                    \
        return stub(rq);                                                                 \
    }

/* STUB(name) for every handler handlers.h declares that the harness does not link for
 * real: generated by tests/fuzz/Makefile, so that new routes need no edit here. */
#include "stub_list.inc"
