/*
 * The route table of linkaged (http_routes.c): every endpoint with its method, path
 * pattern, handler, body limit, authentication and body shape; the matcher the server
 * loop routes with; the table's self-check; and the OpenAPI document generated from it.
 * The loop uses the table, the table points at the handlers (handlers.h); nothing below
 * the table refers to it.
 *
 * Thread-safety: the table is constant; every function is safe from any thread.
 */
#ifndef LK_HTTP_ROUTES_H
#define LK_HTTP_ROUTES_H

#include <jansson.h>
#include <stddef.h>

#include "http/http_request.h"

enum http_auth {
    HTTP_AUTH_NONE = 0, /* no credentials needed, none looked at */
    HTTP_AUTH_USER,     /* a valid session or API token; 401 otherwise */
    HTTP_AUTH_JOB,      /* the token of that job's current batch run (lkj_...); 401 */
};

/* A handler returns the HTTP status it answered with (http_json(), http_error()...). */
typedef int (*http_handler)(struct http_request *rq);

struct http_route {
    enum http_method method;
    const char *pattern; /* "/api/v1/teams/{team}/members/{user}" */
    http_handler handler;
    size_t body_limit; /* bytes; 0: the request must not carry a body */
    enum http_auth auth;
    /* The body's shape, checked before the handler runs (NULL: no body). */
    const struct http_schema *body;
    /* OpenAPI: summary, tag, success status, and the further statuses the route can
     * answer with besides those every route of its kind has ("404,409"). */
    const char *summary;
    const char *tag;
    int success;
    const char *errors;
};

/* The table; `http_n_routes` entries. */
extern const struct http_route http_routes[];
extern const int http_n_routes;

/*
 * Match `method`/`path` against the table (HEAD matches GET routes). Returns the route
 * index and fills `vals` (pointers into `buf`, which receives a copy of `path`) and
 * `names`; -1 when no pattern matches the path, -2 when one matches but not for this
 * method (then `allow` holds the allowed methods as a mask).
 */
int http_route_match(const char *method, const char *path, char *buf, size_t bufn,
                     char names[HTTP_MAX_PARAMS][24], char *vals[HTTP_MAX_PARAMS],
                     int *nparams, unsigned *allow);

/*
 * Consistency of the route table: every pattern well-formed, no two routes with one
 * method and path, every route documented. Returns 0 or -1 with a message in `err`.
 */
int http_routes_check(char *err, size_t errn);

/* The OpenAPI 3.1 document built from the route table (caller decrefs); GET
 * /api/openapi.json serves it. */
json_t *http_openapi(void);

#endif
