/*
 * The request API of linkaged's HTTP layer: what a handler reads from a request (path
 * parameters, headers, query arguments, the parsed JSON body) and how it answers (JSON,
 * text, 204, the one error helper). The server loop (http_server.c) fills a struct
 * http_request and serialises the answer; the handlers (handlers.h) use only what is
 * declared here, http_access.h and the small services beside it (http_log.h,
 * http_rate.h). Nothing here calls the loop, the route table or a handler.
 *
 * Implemented by http_request.c (accessors, answers, errors, ids and times) and
 * http_json.c (the strict body parser and the body shape check).
 *
 * Convention of every checking helper: it returns 0 when the request may go on,
 * otherwise the status of the error answer it has already written into the request.
 *
 * Thread-safety: a struct http_request belongs to the libmicrohttpd thread serving its
 * connection and is never shared; every function here is safe from any thread on
 * distinct requests.
 */
#ifndef LK_HTTP_REQUEST_H
#define LK_HTTP_REQUEST_H

#include <jansson.h>
#include <stddef.h>
#include <stdint.h>

#include "lk/io.h"

struct MHD_Connection;
struct http_server;

/* ------------------------------------------------------------------------------------ */
/* Methods                                                                              */
/* ------------------------------------------------------------------------------------ */

/* The methods routes are declared with, as a mask (http_routes.h). */
enum http_method {
    HTTP_GET = 1 << 0,
    HTTP_POST = 1 << 1,
    HTTP_PATCH = 1 << 2,
    HTTP_DELETE = 1 << 3,
    HTTP_PUT = 1 << 4,
};

/* "GET", "POST"... ("?" for anything else). */
const char *http_method_name(enum http_method m);
/* The method of request line text `m` (HEAD counts as GET); 0 for any other. */
enum http_method http_method_parse(const char *m);

/* ------------------------------------------------------------------------------------ */
/* Body shapes                                                                          */
/* ------------------------------------------------------------------------------------ */

/* A member of a request body object, as the route table declares it. */
enum http_ftype {
    HTTP_F_STRING,
    HTTP_F_INT,
    HTTP_F_NUMBER,
    HTTP_F_BOOL,
    HTTP_F_OBJECT,
    HTTP_F_ARRAY,
    HTTP_F_ID, /* a string holding an object id ("12") */
};

struct http_field {
    const char *name;
    enum http_ftype type;
    int required;
    const char *doc; /* OpenAPI description */
};

/* The shape of a request body: an object with exactly these members. */
struct http_schema {
    const char *name; /* OpenAPI component name */
    const struct http_field *fields;
    int n;
};

/* ------------------------------------------------------------------------------------ */
/* Requests                                                                             */
/* ------------------------------------------------------------------------------------ */

#define HTTP_MAX_PARAMS  4
#define HTTP_MAX_HEADERS 8

enum http_cred {
    HTTP_CRED_NONE = 0,
    HTTP_CRED_COOKIE, /* session cookie: unsafe methods need the CSRF header */
    HTTP_CRED_BEARER, /* Authorization: Bearer */
};

struct http_header {
    const char *name; /* static */
    char *value;      /* owned */
};

/*
 * One request, from its first access-handler call to the completion callback. The loop
 * fills the routing, body and client members; authentication fills the credentials;
 * the answer members are written through the functions below (a handler reads them
 * only to amend an error it has just answered).
 */
struct http_request {
    struct MHD_Connection *conn;
    struct http_server *srv;
    int route; /* index into the route table, -1 (none) or -2 (a static file) */
    const char *route_label;
    const char *method; /* libmicrohttpd's, valid while the request is served */
    const char *url;
    char log_method[16]; /* copies for the access log, written at completion */
    char log_path[256];
    char pathbuf[512];
    char pnames[HTTP_MAX_PARAMS][24];
    char *pvals[HTTP_MAX_PARAMS];
    int nparams;
    char ip[64];
    int64_t start_ns;

    /* Body: capped at the route's limit. */
    char *body;
    size_t body_len, body_cap, body_limit;
    int too_large;
    json_t *json; /* parsed body (objects only), owned */

    /* Credentials. */
    int64_t user_id; /* 0: anonymous */
    int64_t token_id;
    int token_kind; /* enum store_token_kind */
    enum http_cred cred;
    int authorised; /* credentials and CSRF checked on the first call, before the body */

    /* Response. */
    int status;
    json_t *resp;    /* owned; serialised when the handler returns */
    char *resp_text; /* owned; used when resp is NULL */
    size_t resp_len;
    const char *content_type;
    int resp_fd; /* static file, or -1 */
    uint64_t resp_fd_size;
    struct http_header headers[HTTP_MAX_HEADERS];
    int n_headers;
    int queued;
    int incomplete; /* a header could not be added (out of memory): a success is a 500 */
};

/* Path parameter `name` (borrowed), or NULL. */
const char *http_param(const struct http_request *rq, const char *name);

/*
 * Path parameter `name` as a positive id. Returns 0, or answers 404 "not_found" naming
 * `what` ("team") and returns 404: a malformed id is simply an unknown one.
 */
int http_param_id(struct http_request *rq, const char *name, const char *what,
                  int64_t *out);

/* Request header value (borrowed from libmicrohttpd), or NULL. */
const char *http_header(const struct http_request *rq, const char *name);
/* Query argument value (borrowed), or NULL. */
const char *http_query(const struct http_request *rq, const char *name);
/* Cookie value (borrowed), or NULL. */
const char *http_cookie(const struct http_request *rq, const char *name);

/* Add a response header; `value` is copied. At most HTTP_MAX_HEADERS. */
void http_add_header(struct http_request *rq, const char *name, const char *value);

/* Monotonic clock in nanoseconds. */
int64_t http_now_ns(void);

/* ------------------------------------------------------------------------------------ */
/* Answers                                                                              */
/* ------------------------------------------------------------------------------------ */

/* Answer `status` with JSON `body` (stolen, even on failure). Returns `status`. */
int http_json(struct http_request *rq, int status, json_t *body);

/* Answer `status` with `len` bytes of `text` (copied) of type `ctype`. Returns `status`.
 */
int http_text(struct http_request *rq, int status, const char *ctype, const char *text,
              size_t len);

/* The same with `text` taken: a malloc'ed buffer of `len` bytes, freed with the request.
 * Returns `status`. */
int http_take_text(struct http_request *rq, int status, const char *ctype, char *text,
                   size_t len);

/* Answer 200 with the open regular file `fd` of `size` bytes (taken: closed with the
 * request) of type `ctype`. Returns 200. */
int http_file(struct http_request *rq, int fd, uint64_t size, const char *ctype);

/* Answer 204 No Content. */
int http_no_content(struct http_request *rq);

/*
 * Answer 200 {`key`: `list`} for a listing the store made into `list` (stolen; NULL
 * when json_array() failed) and ended with `rc`: 500 naming `what` unless `rc` is 0
 * (STORE_OK) and `list` exists.
 */
int http_list(struct http_request *rq, const char *key, json_t *list, int rc,
              const char *what);

/* Forget the answer written so far (body, text or file), not its headers. */
void http_answer_reset(struct http_request *rq);

/*
 * Answer {"error":{"code":`code`,"message":...}} (plus "field":`field` when not NULL)
 * with `status`. Control characters in the formatted message (echoed input) are
 * replaced by '?', and it is cut at 300 bytes. Returns `status`.
 */
int http_error(struct http_request *rq, int status, const char *code, const char *fmt,
               ...) __attribute__((format(printf, 4, 5)));
int http_error_field(struct http_request *rq, int status, const char *code,
                     const char *field, const char *fmt, ...)
    __attribute__((format(printf, 5, 6)));

/* Answer 500 "internal" without detail (the cause is logged, not sent), or 503 when
 * the storage refuses writes. */
int http_internal(struct http_request *rq, const char *what);

/*
 * Whether jansson failed an allocation on this thread since the request's dispatch
 * began (lk_io_json_failures()): some document built since may lack a value that
 * json_object_set_new() or json_array_append_new() quietly dropped. Handlers check it
 * before they store JSON text; the dispatcher turns a success answered meanwhile into a
 * 500. http_json_mark() starts the count (the dispatcher calls it).
 */
int http_json_incomplete(void);
void http_json_mark(void);

/* ISO 8601 UTC text of a unix time (json string, new reference). */
json_t *http_time_json(int64_t t);
/* Id as a JSON string (new reference). */
json_t *http_id_json(int64_t id);

/* Parse a decimal id ("12") strictly: 0 and the id, or -1. */
int http_parse_id(const char *s, int64_t *out);

/* ------------------------------------------------------------------------------------ */
/* JSON bodies (http_json.c)                                                            */
/* ------------------------------------------------------------------------------------ */

/* Deepest nesting accepted in a request body: the assembly readers' limit. */
#define HTTP_MAX_DEPTH LK_IO_MAX_DEPTH

/*
 * Parse `len` bytes of `text` as a JSON object body: nesting at most HTTP_MAX_DEPTH
 * (checked on the raw text before parsing, lk_io_json_depth()), duplicate keys, NUL
 * characters, numbers that overflow a double or a 64-bit integer, invalid UTF-8 and
 * trailing garbage are refused. Returns the object (caller decrefs) or NULL with `code`
 * (static, e.g. "duplicate_key") and `msg` filled; `code` "out_of_memory" is no fault of
 * the text.
 */
json_t *http_json_parse(const char *text, size_t len, const char **code, char *msg,
                        size_t msgn);

/*
 * Check the parsed body against `schema`: an object with every required member present
 * and not null, every member of its declared type, and no other member. Returns 0 or
 * answers 400 ("wrong_type", "missing_field", "unknown_field") naming the field, and
 * returns 400. The dispatcher runs it before the handler, which then reads members with
 * json_object_get() knowing their types.
 */
int http_check_body(struct http_request *rq, const struct http_schema *schema);

/* Optional member `name` of the body (borrowed), or NULL when absent or null. */
json_t *http_body(const struct http_request *rq, const char *name);

/* String member helpers: length in bytes between `min` and `max`, no control chars.
 * Returns 0, or answers 422 "invalid_field" naming `name` and returns 422. */
int http_check_string(struct http_request *rq, const char *name, const char *s,
                      size_t min, size_t max);

#endif
