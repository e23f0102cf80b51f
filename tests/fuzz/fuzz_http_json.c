/*
 * libFuzzer harness for the JSON body path of the daemon: arbitrary bytes go to
 * http_json_parse() with its limits (depth, duplicate keys, NUL, number overflow,
 * UTF-8), and an accepted body is checked against the shape of every route that takes
 * one with http_check_body(), as the dispatcher does, then its string members go
 * through the helpers handlers use (http_check_string, http_parse_id,
 * http_normalise_email) and an "assembly" member through lk_io_assembly_from_json(),
 * as POST /api/v1/projects/{project}/designs does.
 *
 * Properties: a refusal names a known code (too_deep whenever the raw nesting is past
 * the limit); an accepted body is an object whose nesting is what the raw scan
 * (lk_io_json_depth) found, and that serialises and parses again to an equal value;
 * the shape check accepts exactly the bodies a plain reimplementation accepts, and its
 * 400 answers are well-formed JSON errors naming the field.
 */
#include <string.h>

#include "fuzz.h"
#include "http/http.h"
#include "lk/io.h"
#include "lk/log.h"
#include "store/store.h"

static const char *const codes[] = {
    "too_deep",     "duplicate_key", "number_out_of_range", "nul_character",
    "invalid_utf8", "invalid_json",  "invalid_body"};

int LLVMFuzzerInitialize(int *argc, char ***argv)
{
    (void)argc;
    (void)argv;
    lk_log_set_level(LK_LOG_ERROR);
    return 0;
}

/* Does member type `t` take `v`? Written from the JSON side, unlike http_json.c. */
static int takes(enum http_ftype t, const json_t *v)
{
    switch (json_typeof(v)) {
    case JSON_STRING:
        return t == HTTP_F_STRING || t == HTTP_F_ID;
    case JSON_INTEGER:
        return t == HTTP_F_INT || t == HTTP_F_NUMBER;
    case JSON_REAL:
        return t == HTTP_F_NUMBER;
    case JSON_TRUE:
    case JSON_FALSE:
        return t == HTTP_F_BOOL;
    case JSON_OBJECT:
        return t == HTTP_F_OBJECT;
    case JSON_ARRAY:
        return t == HTTP_F_ARRAY;
    default:
        return 0;
    }
}

/* Does `body` fit `s`? The rule of http_check_body, written out again. */
static int fits(const json_t *body, const struct http_schema *s)
{
    const char *key;
    json_t *v;
    json_object_foreach((json_t *)body, key, v)
    {
        const struct http_field *f = NULL;
        for (int i = 0; i < s->n; i++)
            if (strcmp(s->fields[i].name, key) == 0)
                f = &s->fields[i];
        if (!f || !(json_is_null(v) || takes(f->type, v)))
            return 0;
    }
    for (int i = 0; i < s->n; i++) {
        const json_t *v = json_object_get(body, s->fields[i].name);
        if (s->fields[i].required && (!v || json_is_null(v)))
            return 0;
    }
    return 1;
}

/* Nesting depth of a parsed value: what the raw scan must find in accepted text. */
static int tree_depth(const json_t *v)
{
    int deepest = 0;
    size_t i;
    const char *key;
    json_t *m;
    if (json_is_object(v))
        json_object_foreach((json_t *)v, key, m)
        {
            int d = tree_depth(m);
            deepest = d > deepest ? d : deepest;
        }
    else if (json_is_array(v))
        json_array_foreach(v, i, m)
        {
            int d = tree_depth(m);
            deepest = d > deepest ? d : deepest;
        }
    else
        return 0;
    return deepest + 1;
}

static void release(struct http_request *rq)
{
    http_answer_reset(rq);
    for (int i = 0; i < rq->n_headers; i++)
        free(rq->headers[i].value);
    rq->n_headers = 0;
}

static void init_request(struct http_request *rq, json_t *body)
{
    memset(rq, 0, sizeof *rq);
    rq->json = body;
    rq->resp_fd = -1;
    rq->route = -1;
    rq->method = "POST";
    rq->url = "/fuzz";
    rq->route_label = "fuzz";
}

static void check_error(struct http_request *rq, int status, const char *want_field)
{
    FUZZ_CHECK(rq->status == status && rq->resp, "status %d, answered %d", status,
               rq->status);
    char *text = json_dumps(rq->resp, JSON_COMPACT | JSON_ENSURE_ASCII);
    FUZZ_CHECK(text != NULL, "error body does not serialise");
    json_t *e = json_object_get(rq->resp, "error");
    const char *field = json_string_value(json_object_get(e, "field"));
    FUZZ_CHECK(json_string_value(json_object_get(e, "code")) &&
                   json_string_value(json_object_get(e, "message")),
               "error without code or message: %s", text);
    if (want_field)
        FUZZ_CHECK(field != NULL, "error without a field: %s", text);
    free(text);
}

static void check_schemas(json_t *body)
{
    for (int i = 0; i < http_n_routes; i++) {
        const struct http_schema *s = http_routes[i].body;
        if (!s)
            continue;
        struct http_request rq;
        init_request(&rq, body);
        int st = http_check_body(&rq, s);
        int want = fits(body, s);
        FUZZ_CHECK((st == 0) == want, "schema %s: check says %d, the rule says %s",
                   s->name, st, want ? "fits" : "does not fit");
        if (st != 0)
            check_error(&rq, 400, "field");
        release(&rq);
    }
}

static void check_members(json_t *body)
{
    const char *key;
    json_t *v;
    json_object_foreach(body, key, v)
    {
        struct http_request rq;
        init_request(&rq, body);
        if (json_is_string(v)) {
            const char *s = json_string_value(v);
            FUZZ_CHECK(strlen(s) == json_string_length(v), "a NUL inside member '%s'",
                       key);
            int st = http_check_string(&rq, key, s, 1, STORE_NAME_MAX);
            if (st)
                check_error(&rq, 422, "field");
            release(&rq);
            int64_t id;
            if (http_parse_id(s, &id) == 0)
                FUZZ_CHECK(id > 0, "id %lld from '%s'", (long long)id, s);
            char email[STORE_EMAIL_MAX + 1];
            if (http_normalise_email(s, email, sizeof email) == 0) {
                FUZZ_CHECK(strlen(email) == strlen(s) && strchr(email, '@'),
                           "email '%s' from '%s'", email, s);
                for (const char *p = email; *p; p++)
                    FUZZ_CHECK(!(*p >= 'A' && *p <= 'Z'), "upper case left in '%s'",
                               email);
            }
        }
        if (strcmp(key, "assembly") == 0) {
            struct lk_assembly a;
            struct lk_error err;
            if (lk_io_assembly_from_json(v, &a, &err) == 0) {
                json_t *doc = lk_io_assembly_to_json(&a);
                FUZZ_CHECK(doc != NULL, "assembly does not serialise");
                json_decref(doc);
                lk_assembly_release(&a);
            } else {
                FUZZ_CHECK(err.code < 0 && memchr(err.path, '\0', sizeof err.path),
                           "assembly error without a code");
            }
        }
    }
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    const char *code = NULL;
    char msg[200];
    msg[0] = 'x';
    json_t *body = http_json_parse((const char *)data, size, &code, msg, sizeof msg);
    int depth = lk_io_json_depth((const char *)data, size, HTTP_MAX_DEPTH, NULL, NULL);
    if (!body) {
        int known = 0;
        for (size_t i = 0; code && i < sizeof codes / sizeof codes[0]; i++)
            known |= strcmp(code, codes[i]) == 0;
        FUZZ_CHECK(known, "unknown refusal code %s", code ? code : "(null)");
        FUZZ_CHECK(memchr(msg, '\0', sizeof msg) != NULL, "message not terminated");
        if (depth > HTTP_MAX_DEPTH)
            FUZZ_CHECK(strcmp(code, "too_deep") == 0, "depth %d refused as %s", depth,
                       code);
        return 0;
    }
    FUZZ_CHECK(json_is_object(body), "accepted a non-object");
    FUZZ_CHECK(depth <= HTTP_MAX_DEPTH, "accepted nesting %d", depth);
    int nesting = tree_depth(body);
    FUZZ_CHECK(nesting == depth, "the raw scan found depth %d, the document has %d", depth,
               nesting);

    char *text = json_dumps(body, JSON_COMPACT | JSON_ENSURE_ASCII);
    FUZZ_CHECK(text != NULL, "accepted body does not serialise");
    json_t *again = http_json_parse(text, strlen(text), &code, msg, sizeof msg);
    FUZZ_CHECK(again != NULL, "serialised body refused (%s: %s): %s", code, msg, text);
    FUZZ_CHECK(json_equal(body, again), "serialised body differs: %s", text);
    json_decref(again);
    free(text);

    check_schemas(body);
    check_members(body);
    json_decref(body);
    return 0;
}
