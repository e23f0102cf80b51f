/*
 * JSON in and out of requests: the strict body parser, the body shape check, the response
 * helpers and the one error helper every handler answers errors with.
 */
#include <ctype.h>
#include <errno.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "http/http.h"
#include "lk/io.h"
#include "lk/log.h"
#include "store/store.h"

/* ------------------------------------------------------------------------------------ */
/* Responses                                                                            */
/* ------------------------------------------------------------------------------------ */

static void clear_body(struct http_request *rq)
{
    json_decref(rq->resp);
    rq->resp = NULL;
    free(rq->resp_text);
    rq->resp_text = NULL;
    rq->resp_len = 0;
}

int http_json(struct http_request *rq, int status, json_t *body)
{
    clear_body(rq);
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

int http_text(struct http_request *rq, int status, const char *ctype, const char *text,
              size_t len)
{
    clear_body(rq);
    rq->status = status;
    rq->resp_text = malloc(len + 1);
    if (!rq->resp_text)
        return http_internal(rq, "out of memory");
    memcpy(rq->resp_text, text, len);
    rq->resp_text[len] = '\0';
    rq->resp_len = len;
    rq->content_type = ctype;
    return status;
}

int http_no_content(struct http_request *rq)
{
    clear_body(rq);
    rq->status = 204;
    rq->content_type = NULL;
    return 204;
}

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
    lk_log(LK_LOG_ERROR, "http", "%s %s: internal error (%s)", rq->method,
           rq->route_label, what);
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

/* ------------------------------------------------------------------------------------ */
/* Parsing                                                                              */
/* ------------------------------------------------------------------------------------ */

int http_json_depth(const char *text, size_t len, int cap)
{
    int depth = 0, max = 0, in_str = 0;
    for (size_t i = 0; i < len; i++) {
        char c = text[i];
        if (in_str) {
            if (c == '\\')
                i++;
            else if (c == '"')
                in_str = 0;
            continue;
        }
        if (c == '"') {
            in_str = 1;
        } else if (c == '{' || c == '[') {
            if (++depth > max) {
                max = depth;
                if (max > cap)
                    return max;
            }
        } else if (c == '}' || c == ']') {
            depth--;
        }
    }
    return max;
}

json_t *http_json_parse(const char *text, size_t len, const char **code, char *msg,
                        size_t msgn)
{
    int depth = http_json_depth(text, len, HTTP_MAX_DEPTH);
    if (depth > HTTP_MAX_DEPTH) {
        *code = "too_deep";
        snprintf(msg, msgn, "JSON nesting is deeper than %d levels", HTTP_MAX_DEPTH);
        return NULL;
    }
    json_error_t jerr;
    unsigned long failures = lk_io_json_failures();
    json_t *root = json_loadb(text, len, JSON_REJECT_DUPLICATES | JSON_DECODE_ANY, &jerr);
    if (lk_io_json_failures() != failures ||
        (!root && json_error_code(&jerr) == json_error_out_of_memory)) {
        /* Not the client's fault (the caller answers 500); jansson may even have
         * returned a document with a string cut short. */
        json_decref(root);
        *code = "out_of_memory";
        snprintf(msg, msgn, "out of memory");
        return NULL;
    }
    if (!root) {
        switch (json_error_code(&jerr)) {
        case json_error_duplicate_key:
            *code = "duplicate_key";
            break;
        case json_error_numeric_overflow:
            *code = "number_out_of_range";
            break;
        case json_error_null_character:
        case json_error_null_byte_in_key:
            *code = "nul_character";
            break;
        case json_error_invalid_utf8:
            *code = "invalid_utf8";
            break;
        case json_error_stack_overflow:
            *code = "too_deep";
            break;
        default:
            *code = "invalid_json";
            break;
        }
        if (strcmp(*code, "nul_character") == 0)
            snprintf(msg, msgn,
                     "invalid JSON at line %d, column %d: \\u0000 is not allowed",
                     jerr.line, jerr.column);
        else
            snprintf(msg, msgn, "invalid JSON at line %d, column %d: %s", jerr.line,
                     jerr.column, jerr.text);
        return NULL;
    }
    if (!json_is_object(root)) {
        json_decref(root);
        *code = "invalid_body";
        snprintf(msg, msgn, "the body must be a JSON object");
        return NULL;
    }
    return root;
}

/* ------------------------------------------------------------------------------------ */
/* Shape                                                                                */
/* ------------------------------------------------------------------------------------ */

static const char *type_name(enum http_ftype t)
{
    switch (t) {
    case HTTP_F_STRING:
        return "a string";
    case HTTP_F_ID:
        return "an id string";
    case HTTP_F_INT:
        return "an integer";
    case HTTP_F_NUMBER:
        return "a number";
    case HTTP_F_BOOL:
        return "a boolean";
    case HTTP_F_OBJECT:
        return "an object";
    case HTTP_F_ARRAY:
        return "an array";
    }
    return "?";
}

static int type_ok(enum http_ftype t, const json_t *v)
{
    switch (t) {
    case HTTP_F_STRING:
    case HTTP_F_ID:
        return json_is_string(v);
    case HTTP_F_INT:
        return json_is_integer(v);
    case HTTP_F_NUMBER:
        return json_is_number(v);
    case HTTP_F_BOOL:
        return json_is_boolean(v);
    case HTTP_F_OBJECT:
        return json_is_object(v);
    case HTTP_F_ARRAY:
        return json_is_array(v);
    }
    return 0;
}

int http_check_body(struct http_request *rq, const struct http_schema *schema)
{
    const json_t *body = rq->json;
    const char *key;
    json_t *v;
    json_object_foreach((json_t *)body, key, v)
    {
        int known = 0;
        for (int i = 0; i < schema->n; i++)
            if (strcmp(schema->fields[i].name, key) == 0)
                known = 1;
        if (!known)
            return http_error_field(rq, 400, "unknown_field", key, "unknown field '%s'",
                                    key);
    }
    for (int i = 0; i < schema->n; i++) {
        const struct http_field *f = &schema->fields[i];
        v = json_object_get(body, f->name);
        if (!v || json_is_null(v)) {
            if (f->required)
                return http_error_field(rq, 400, "missing_field", f->name,
                                        "missing field '%s'", f->name);
            continue;
        }
        if (!type_ok(f->type, v))
            return http_error_field(rq, 400, "wrong_type", f->name, "'%s' must be %s",
                                    f->name, type_name(f->type));
    }
    return 0;
}

json_t *http_body(const struct http_request *rq, const char *name)
{
    json_t *v = rq->json ? json_object_get(rq->json, name) : NULL;
    return json_is_null(v) ? NULL : v;
}

int http_check_string(struct http_request *rq, const char *name, const char *s,
                      size_t min, size_t max)
{
    size_t n = strlen(s);
    if (n < min && min == 1)
        return http_error_field(rq, 422, "invalid_field", name, "'%s' must not be empty",
                                name);
    if (n < min)
        return http_error_field(rq, 422, "invalid_field", name,
                                "'%s' must be at least %zu bytes", name, min);
    if (n > max)
        return http_error_field(rq, 422, "invalid_field", name,
                                "'%s' must be at most %zu bytes", name, max);
    for (const unsigned char *p = (const unsigned char *)s; *p; p++)
        if (*p < 0x20 || *p == 0x7f)
            return http_error_field(rq, 422, "invalid_field", name,
                                    "'%s' must not contain control characters", name);
    return 0;
}
