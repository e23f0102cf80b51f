/*
 * libFuzzer harness for the daemon's route matcher (server/http/http_routes.c): the
 * input is "METHOD\nPATH" and goes to http_route_match() with the request's own buffer
 * size. A match must be a route of that method (HEAD counting as GET) whose pattern,
 * with the parameters put back, is the path again; every parameter is non-empty and
 * holds no '/'. A 405 answer (-2) must list only methods of routes whose pattern fits
 * the path, and never the one asked for. The route table's self-check and the OpenAPI
 * document are built once at start.
 */
#include <string.h>

#include "fuzz.h"
#include "http/http.h"

/* The pattern with its {parameters} replaced by `vals`, in `out`. */
static void expand(const char *pattern, char *const *vals, int np, char *out, size_t n)
{
    size_t k = 0;
    int i = 0;
    for (const char *p = pattern; *p && k + 1 < n;) {
        if (*p == '{') {
            FUZZ_CHECK(i < np, "pattern %s has more parameters than %d", pattern, np);
            for (const char *v = vals[i++]; *v && k + 1 < n; v++)
                out[k++] = *v;
            p = strchr(p, '}') + 1;
        } else {
            out[k++] = *p++;
        }
    }
    out[k] = '\0';
    FUZZ_CHECK(i == np, "pattern %s: %d parameters, matcher gave %d", pattern, i, np);
}

/* Does `path` fit `pattern`, ignoring methods? A plain reimplementation. */
static int fits(const char *pattern, const char *path)
{
    const char *p = pattern, *s = path;
    while (*p && *s) {
        if (*p == '{') {
            const char *e = strchr(s, '/');
            size_t n = e ? (size_t)(e - s) : strlen(s);
            if (n == 0)
                return 0;
            s += n;
            p = strchr(p, '}') + 1;
        } else if (*p++ != *s++) {
            return 0;
        }
    }
    return *p == '\0' && *s == '\0';
}

int LLVMFuzzerInitialize(int *argc, char ***argv)
{
    (void)argc;
    (void)argv;
    char err[256];
    FUZZ_CHECK(http_routes_check(err, sizeof err) == 0, "route table: %s", err);
    json_t *doc = http_openapi();
    FUZZ_CHECK(doc != NULL, "no OpenAPI document");
    json_decref(doc);
    return 0;
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    if (size > 2048)
        return 0;
    char in[2049];
    memcpy(in, data, size);
    in[size] = '\0';
    char *nl = memchr(in, '\n', size);
    if (!nl)
        return 0;
    *nl = '\0';
    const char *method = in, *path = nl + 1;

    /* The same buffer the request struct offers. */
    struct http_request rq;
    unsigned allow = 99;
    int idx = http_route_match(method, path, rq.pathbuf, sizeof rq.pathbuf, rq.pnames,
                               rq.pvals, &rq.nparams, &allow);
    FUZZ_CHECK(idx >= -2 && idx < http_n_routes, "index %d", idx);
    unsigned m = (unsigned)http_method_parse(method);
    if (idx >= 0) {
        const struct http_route *r = &http_routes[idx];
        FUZZ_CHECK((unsigned)r->method == m, "%s matched a %s route", method,
                   http_method_name(r->method));
        FUZZ_CHECK(rq.nparams >= 0 && rq.nparams <= HTTP_MAX_PARAMS, "%d params",
                   rq.nparams);
        for (int i = 0; i < rq.nparams; i++) {
            FUZZ_CHECK(rq.pvals[i] >= rq.pathbuf &&
                           rq.pvals[i] < rq.pathbuf + sizeof rq.pathbuf,
                       "parameter %d outside the buffer", i);
            FUZZ_CHECK(rq.pvals[i][0] != '\0' && !strchr(rq.pvals[i], '/'),
                       "parameter %d is '%s'", i, rq.pvals[i]);
            FUZZ_CHECK(memchr(rq.pnames[i], '\0', sizeof rq.pnames[i]) != NULL,
                       "name %d not terminated", i);
        }
        char back[1024];
        expand(r->pattern, rq.pvals, rq.nparams, back, sizeof back);
        FUZZ_CHECK(strcmp(back, path) == 0, "%s %s matched %s, which expands to %s",
                   method, path, r->pattern, back);
        for (int i = 0; i < idx; i++)
            FUZZ_CHECK(!((unsigned)http_routes[i].method == m &&
                         fits(http_routes[i].pattern, path)),
                       "%s %s: route %d (%s) fits too and comes first", method, path, i,
                       http_routes[i].pattern);
        /* What handlers look parameters up with. */
        for (int i = 0; i < rq.nparams; i++)
            FUZZ_CHECK(http_param(&rq, rq.pnames[i]) != NULL, "param %s", rq.pnames[i]);
    } else {
        unsigned want = 0;
        int any_same = 0;
        if (path[0] == '/' && strlen(path) < sizeof rq.pathbuf) {
            int segs = 1;
            for (const char *p = path + 1; *p; p++)
                segs += *p == '/';
            for (int i = 0; segs <= 12 && i < http_n_routes; i++)
                if (fits(http_routes[i].pattern, path)) {
                    want |= (unsigned)http_routes[i].method;
                    any_same |= (unsigned)http_routes[i].method == m;
                }
        }
        FUZZ_CHECK(!any_same, "%s %s: a route of this method fits but none matched",
                   method, path);
        if (idx == -2)
            FUZZ_CHECK(allow != 0 && (allow & m) == 0 && allow == want,
                       "405 for %s %s with allow %#x (expected %#x)", method, path, allow,
                       want);
        else
            FUZZ_CHECK(want == 0, "%s %s: 404 though routes %#x fit", method, path, want);
    }
    return 0;
}
