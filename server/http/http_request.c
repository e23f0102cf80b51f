/*
 * The request API (http_request.h), but for the JSON body parser: path parameters,
 * headers and query arguments, response headers, the answers (JSON, text, 204), the one
 * error helper every handler answers errors with, ids and times as JSON, and the
 * method names of the route table.
 */
#include <microhttpd.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

#include "http/http_log.h"
#include "http/http_request.h"
#include "store/store.h"
#include "lk/log.h"

/* ------------------------------------------------------------------------------------ */
/* Methods                                                                              */
/* ------------------------------------------------------------------------------------ */

static const struct {
    enum http_method method;
    const char *name;
} methods[] = {
    {HTTP_GET, "GET"},       {HTTP_POST, "POST"}, {HTTP_PATCH, "PATCH"},
    {HTTP_DELETE, "DELETE"}, {HTTP_PUT, "PUT"},
};
#define N_METHODS ((int)(sizeof methods / sizeof methods[0]))

const char *http_method_name(enum http_method m)
{
    for (int i = 0; i < N_METHODS; i++)
        if (methods[i].method == m)
            return methods[i].name;
    return "?";
}

enum http_method http_method_parse(const char *m)
{
    if (strcmp(m, "HEAD") == 0)
        return HTTP_GET;
    for (int i = 0; i < N_METHODS; i++)
        if (strcmp(m, methods[i].name) == 0)
            return methods[i].method;
    return 0;
}

/* ------------------------------------------------------------------------------------ */
/* Request accessors                                                                    */
/* ------------------------------------------------------------------------------------ */

const char *http_param(const struct http_request *rq, const char *name)
{
    for (int i = 0; i < rq->nparams; i++)
        if (strcmp(rq->pnames[i], name) == 0)
            return rq->pvals[i];
    return NULL;
}

int http_param_id(struct http_request *rq, const char *name, const char *what,
                  int64_t *out)
{
    const char *v = http_param(rq, name);
    if (v && http_parse_id(v, out) == 0)
        return 0;
    return http_error(rq, 404, "not_found", "%s '%s' not found", what, v ? v : "");
}

const char *http_header(const struct http_request *rq, const char *name)
{
    return MHD_lookup_connection_value(rq->conn, MHD_HEADER_KIND, name);
}

const char *http_query(const struct http_request *rq, const char *name)
{
    return MHD_lookup_connection_value(rq->conn, MHD_GET_ARGUMENT_KIND, name);
}

const char *http_cookie(const struct http_request *rq, const char *name)
{
    return MHD_lookup_connection_value(rq->conn, MHD_COOKIE_KIND, name);
}

void http_add_header(struct http_request *rq, const char *name, const char *value)
{
    if (rq->n_headers >= HTTP_MAX_HEADERS)
        return;
    char *v = strdup(value);
    if (!v) {
        rq->incomplete = 1;
        return;
    }
    rq->headers[rq->n_headers].name = name;
    rq->headers[rq->n_headers].value = v;
    rq->n_headers++;
}

int64_t http_now_ns(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (int64_t)ts.tv_sec * 1000000000 + ts.tv_nsec;
}

/* ------------------------------------------------------------------------------------ */
/* Answers                                                                              */
/* ------------------------------------------------------------------------------------ */

void http_answer_reset(struct http_request *rq)
{
    json_decref(rq->resp);
    rq->resp = NULL;
    free(rq->resp_text);
    rq->resp_text = NULL;
    rq->resp_len = 0;
    if (rq->resp_fd >= 0)
        close(rq->resp_fd);
    rq->resp_fd = -1;
}

int http_json(struct http_request *rq, int status, json_t *body)
{
    http_answer_reset(rq);
    rq->status = status;
    if (!body) {
        lk_log(LK_LOG_ERROR, "http", "out of memory building a response");
        rq->status = 500;
        rq->resp_text =
            strdup("{\"error\":{\"code\":\"internal\",\"message\":\"out of memory\"}}");
        rq->resp_len = rq->resp_text ? strlen(rq->resp_text) : 0;
        rq->content_type = "application/json";
        return status;
    }
    rq->resp = body;
    rq->content_type = "application/json";
    return status;
}

int http_take_text(struct http_request *rq, int status, const char *ctype, char *text,
                   size_t len)
{
    http_answer_reset(rq);
    rq->status = status;
    rq->resp_text = text;
    rq->resp_len = len;
    rq->content_type = ctype;
    return status;
}

int http_text(struct http_request *rq, int status, const char *ctype, const char *text,
              size_t len)
{
    char *copy = malloc(len + 1);
    if (!copy)
        return http_internal(rq, "out of memory");
    memcpy(copy, text, len);
    copy[len] = '\0';
    return http_take_text(rq, status, ctype, copy, len);
}

int http_file(struct http_request *rq, int fd, uint64_t size, const char *ctype)
{
    http_answer_reset(rq);
    rq->status = 200;
    rq->resp_fd = fd;
    rq->resp_fd_size = size;
    rq->content_type = ctype;
    return 200;
}

int http_list(struct http_request *rq, const char *key, json_t *list, int rc,
              const char *what)
{
    if (!list || rc != 0) {
        json_decref(list);
        return http_internal(rq, what);
    }
    return http_json(rq, 200, json_pack("{s:o}", key, list));
}

int http_no_content(struct http_request *rq)
{
    http_answer_reset(rq);
    rq->status = 204;
    rq->content_type = NULL;
    return 204;
}

/* ------------------------------------------------------------------------------------ */
/* Errors                                                                               */
/* ------------------------------------------------------------------------------------ */

/* Replace control characters and cut invalid UTF-8 so the text is safe to echo. */
static void sanitize(char *s)
{
    unsigned char *p = (unsigned char *)s;
    while (*p) {
        if (*p < 0x20 || *p == 0x7f) {
            *p++ = '?';
            continue;
        }
        if (*p < 0x80) {
            p++;
            continue;
        }
        int n = (*p & 0xe0) == 0xc0   ? 1
                : (*p & 0xf0) == 0xe0 ? 2
                : (*p & 0xf8) == 0xf0 ? 3
                                      : -1;
        int ok = n > 0;
        for (int i = 1; ok && i <= n; i++)
            if ((p[i] & 0xc0) != 0x80)
                ok = 0;
        if (!ok) {
            *p++ = '?';
            continue;
        }
        p += n + 1;
    }
}

static int verror(struct http_request *rq, int status, const char *code,
                  const char *field, const char *fmt, va_list ap)
{
    char msg[300], fld[64];
    vsnprintf(msg, sizeof msg, fmt, ap);
    sanitize(msg);
    json_t *err = json_pack("{s:s, s:s}", "code", code, "message", msg);
    if (!err) {
        /* Not valid UTF-8 after all (overlong forms...): keep ASCII only. */
        for (unsigned char *p = (unsigned char *)msg; *p; p++)
            if (*p >= 0x80)
                *p = '?';
        err = json_pack("{s:s, s:s}", "code", code, "message", msg);
    }
    if (err && field) {
        snprintf(fld, sizeof fld, "%s", field);
        sanitize(fld);
        json_t *f = json_string(fld);
        json_object_set_new(err, "field", f ? f : json_string("?"));
    }
    return http_json(rq, status, json_pack("{s:o*}", "error", err));
}

int http_error(struct http_request *rq, int status, const char *code, const char *fmt,
               ...)
{
    va_list ap;
    va_start(ap, fmt);
    verror(rq, status, code, NULL, fmt, ap);
    va_end(ap);
    return status;
}

int http_error_field(struct http_request *rq, int status, const char *code,
                     const char *field, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    verror(rq, status, code, field, fmt, ap);
    va_end(ap);
    return status;
}

int http_internal(struct http_request *rq, const char *what)
{
    if (store_unwritable()) {
        lk_log(LK_LOG_ERROR, "http", "%s %s: storage refuses writes (%s)", rq->method,
                 rq->route_label, what);
        http_add_header(rq, "Retry-After", "60");
        return http_error(rq, 503, "storage_unavailable",
                          "the database cannot take changes right now (disk full or "
                          "read-only); nothing was changed, and reading still works");
    }
    lk_log(LK_LOG_ERROR, "http", "%s %s: internal error (%s)", rq->method, rq->route_label,
             what);
    return http_error(rq, 500, "internal", "internal error");
}

static _Thread_local unsigned long json_mark;

void http_json_mark(void)
{
    json_mark = lk_io_json_failures();
}

int http_json_incomplete(void)
{
    return lk_io_json_failures() != json_mark;
}

/* ------------------------------------------------------------------------------------ */
/* Ids and times                                                                        */
/* ------------------------------------------------------------------------------------ */

json_t *http_time_json(int64_t t)
{
    char buf[32];
    time_t tt = (time_t)t;
    struct tm tm;
    gmtime_r(&tt, &tm);
    strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", &tm);
    return json_string(buf);
}

json_t *http_id_json(int64_t id)
{
    char buf[24];
    snprintf(buf, sizeof buf, "%lld", (long long)id);
    return json_string(buf);
}

int http_parse_id(const char *s, int64_t *out)
{
    if (!s || *s < '1' || *s > '9' || strlen(s) > 18)
        return -1;
    int64_t v = 0;
    for (const char *p = s; *p; p++) {
        if (*p < '0' || *p > '9')
            return -1;
        v = v * 10 + (*p - '0');
    }
    *out = v;
    return 0;
}
