/*
 * Authorization (http_access.h): the cross-site check on cookie writes, the role a
 * change needs, and the loaders that make an object outside the caller's teams look like
 * one that does not exist. The store applies the membership in the same query that
 * reads the object (store_*_get with the caller's id), so there is no window between
 * the check and the read.
 */
#include <stdio.h>
#include <string.h>

#include "http/http_access.h"

/* ------------------------------------------------------------------------------------ */
/* Cross-site requests                                                                  */
/* ------------------------------------------------------------------------------------ */

static int is_unsafe(const char *method)
{
    return strcmp(method, "GET") != 0 && strcmp(method, "HEAD") != 0 &&
           strcmp(method, "OPTIONS") != 0;
}

/*
 * The request must carry X-Requested-With (a header no cross-site form or simple request
 * can set, and which a cross-origin script can set only after a CORS preflight that we
 * never grant), and Origin / Sec-Fetch-Site, when present, must say same origin.
 */
int http_csrf_check(struct http_request *rq)
{
    if (rq->cred != HTTP_CRED_COOKIE || !is_unsafe(rq->method))
        return 0;
    const char *xrw = http_header(rq, "X-Requested-With");
    if (!xrw || !*xrw)
        return http_error(rq, 403, "csrf",
                          "cookie-authenticated writes need the X-Requested-With header");
    const char *site = http_header(rq, "Sec-Fetch-Site");
    if (site && strcmp(site, "same-origin") != 0 && strcmp(site, "none") != 0)
        return http_error(rq, 403, "csrf", "cross-site request refused");
    const char *origin = http_header(rq, "Origin");
    const char *host = http_header(rq, "Host");
    if (origin && strcmp(origin, "null") != 0) {
        const char *o = origin;
        if (strncmp(o, "http://", 7) == 0)
            o += 7;
        else if (strncmp(o, "https://", 8) == 0)
            o += 8;
        else
            o = NULL;
        if (!o || !host || strcmp(o, host) != 0)
            return http_error(rq, 403, "csrf", "cross-origin request refused");
    } else if (origin) {
        return http_error(rq, 403, "csrf", "cross-origin request refused");
    }
    return 0;
}

/* ------------------------------------------------------------------------------------ */
/* Roles                                                                                */
/* ------------------------------------------------------------------------------------ */

int http_forbidden(struct http_request *rq, const char *need)
{
    return http_error(rq, 403, "forbidden", "this needs the %s role in the team", need);
}

int http_require_role(struct http_request *rq, enum store_role have,
                      enum store_role need)
{
    return have >= need ? 0 : http_forbidden(rq, store_role_name(need));
}

/* ------------------------------------------------------------------------------------ */
/* Objects as the caller sees them                                                      */
/* ------------------------------------------------------------------------------------ */

/* After the store's read `rc` of the `kind` with id `id`: 0, or the 404 (unknown or not
 * visible to the caller) or 500 answered. */
static int loaded(struct http_request *rq, const char *kind, int64_t id, int rc)
{
    char what[32];
    if (rc == STORE_NOTFOUND)
        return http_error(rq, 404, "not_found", "%s '%lld' not found", kind,
                          (long long)id);
    if (rc == STORE_OK)
        return 0;
    snprintf(what, sizeof what, "%s get", kind);
    return http_internal(rq, what);
}

/*
 * http_<kind>_load(): the id in path parameter `kind`, then the store's read of that
 * object as the caller sees it (`get` with the arguments `...` between the user and the
 * output).
 */
#define LOADER(kind, type, get, ...)                                                     \
    int http_##kind##_load(struct http_request *rq, type *out)                           \
    {                                                                                    \
        int64_t id;                                                                      \
        if (http_param_id(rq, #kind, #kind, &id) != 0)                                   \
            return rq->status;                                                           \
        return loaded(rq, #kind, id, get(id, rq->user_id, __VA_ARGS__ out));             \
    }

LOADER(team, struct store_team, store_team_get, )
LOADER(project, struct store_project, store_project_get, )
LOADER(design, struct store_design, store_design_get, )
LOADER(job, struct store_job, store_job_get, 0, )
