/*
 * JSON bodies in (http_request.h): the strict body parser the dispatcher runs on every
 * body, the shape check against the route's schema, and the helpers handlers read body
 * members with.
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "http/http_request.h"
#include "lk/io.h"

/* ------------------------------------------------------------------------------------ */
/* Parsing                                                                              */
/* ------------------------------------------------------------------------------------ */

json_t *http_json_parse(const char *text, size_t len, const char **code, char *msg,
                        size_t msgn)
{
    if (lk_io_json_depth(text, len, HTTP_MAX_DEPTH, NULL, NULL) > HTTP_MAX_DEPTH) {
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

/* Each member type: its name in messages and the JSON types it takes. */
#define T(json_type) (1u << (json_type))
static const struct {
    const char *name;
    unsigned types;
} ftypes[] = {
    [HTTP_F_STRING] = {"a string", T(JSON_STRING)},
    [HTTP_F_INT] = {"an integer", T(JSON_INTEGER)},
    [HTTP_F_NUMBER] = {"a number", T(JSON_INTEGER) | T(JSON_REAL)},
    [HTTP_F_BOOL] = {"a boolean", T(JSON_TRUE) | T(JSON_FALSE)},
    [HTTP_F_OBJECT] = {"an object", T(JSON_OBJECT)},
    [HTTP_F_ARRAY] = {"an array", T(JSON_ARRAY)},
    [HTTP_F_ID] = {"an id string", T(JSON_STRING)},
};
#undef T

static int type_ok(enum http_ftype t, const json_t *v)
{
    return (ftypes[t].types >> json_typeof(v)) & 1u;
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
                                    f->name, ftypes[f->type].name);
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
