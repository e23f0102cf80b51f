/*
 * The HTTP layer of linkaged: libmicrohttpd glue, the route table, per-request state,
 * JSON bodies in and out, and the error helper. Handlers live in http_*.c, one file per
 * area (accounts, teams, designs, jobs, service); each translates JSON into store and
 * core calls and returns an HTTP status.
 *
 * Request lifetime: libmicrohttpd calls the access handler several times per request.
 * The first call allocates a struct http_request and resolves the route (404/405 and the
 * 413 check on Content-Length happen there, before any body byte is read); the body is
 * collected into a buffer capped at the route's limit; the last call authenticates,
 * parses the body and runs the handler; everything the request allocated is released in
 * the completion callback (http_server.c).
 *
 * Thread-safety: a struct http_request belongs to the libmicrohttpd thread serving its
 * connection and is never shared. The route table is constant. The server struct is
 * read-only after http_server_start() except for its atomic counters.
 */
#ifndef LK_HTTP_H
#define LK_HTTP_H

#include <jansson.h>
#include <stddef.h>
#include <stdint.h>

struct MHD_Connection;

/* ------------------------------------------------------------------------------------ */
/* Routes                                                                               */
/* ------------------------------------------------------------------------------------ */

enum http_method {
    HTTP_GET = 1 << 0,
    HTTP_POST = 1 << 1,
    HTTP_PATCH = 1 << 2,
    HTTP_DELETE = 1 << 3,
    HTTP_PUT = 1 << 4,
};

enum http_auth {
    HTTP_AUTH_NONE = 0, /* no credentials needed, none looked at */
    HTTP_AUTH_USER,     /* a valid session or API token; 401 otherwise */
    HTTP_AUTH_JOB,      /* the token of that job's current batch run (lkj_...); 401 */
};

struct http_request;

/* A handler returns the HTTP status it answered with (http_json(), http_error()...). */
typedef int (*http_handler)(struct http_request *rq);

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

/* The table (http_routes.c); `http_n_routes` entries. */
extern const struct http_route http_routes[];
extern const int http_n_routes;

#define HTTP_MAX_PARAMS  4
#define HTTP_MAX_HEADERS 8

/*
 * Match `method`/`path` against the table (HEAD matches GET routes). Returns the route
 * index and fills `vals` (pointers into `buf`, which receives a copy of `path`) and
 * `names`; -1 when no pattern
 * matches the path, -2 when one matches but not for this method (then `allow` holds the
 * allowed methods as a mask).
 */
int http_route_match(const char *method, const char *path, char *buf, size_t bufn,
                     char names[HTTP_MAX_PARAMS][24], char *vals[HTTP_MAX_PARAMS],
                     int *nparams, unsigned *allow);

const char *http_method_name(enum http_method m);

/* ------------------------------------------------------------------------------------ */
/* Requests                                                                             */
/* ------------------------------------------------------------------------------------ */

enum http_cred {
    HTTP_CRED_NONE = 0,
    HTTP_CRED_COOKIE, /* session cookie: unsafe methods need the CSRF header */
    HTTP_CRED_BEARER, /* Authorization: Bearer */
};

struct http_header {
    const char *name; /* static */
    char *value;      /* owned */
};

struct http_request {
    struct MHD_Connection *conn;
    struct http_server *srv;
    int route; /* index into http_routes, or -1 */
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
 *
 * Convention of every checking helper here: 0 when the request may go on, otherwise the
 * status of the error answer it has already written into `rq`.
 */
int http_param_id(struct http_request *rq, const char *name, const char *what,
                  int64_t *out);

/* Request header value (borrowed from libmicrohttpd), or NULL. */
const char *http_header(const struct http_request *rq, const char *name);
/* Query argument value (borrowed), or NULL. */
const char *http_query(const struct http_request *rq, const char *name);

/* Add a response header; `value` is copied. At most HTTP_MAX_HEADERS. */
void http_add_header(struct http_request *rq, const char *name, const char *value);

/* ------------------------------------------------------------------------------------ */
/* Responses                                                                            */
/* ------------------------------------------------------------------------------------ */

/* Answer `status` with JSON `body` (stolen, even on failure). Returns `status`. */
int http_json(struct http_request *rq, int status, json_t *body);

/* Answer `status` with `len` bytes of `text` (copied) of type `ctype`. Returns `status`.
 */
int http_text(struct http_request *rq, int status, const char *ctype, const char *text,
              size_t len);

/* Answer 204 No Content. */
int http_no_content(struct http_request *rq);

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

/* Answer 500 "internal" without detail (the cause is logged, not sent). */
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

/* ------------------------------------------------------------------------------------ */
/* JSON bodies                                                                          */
/* ------------------------------------------------------------------------------------ */

/* Deepest nesting accepted in a request body (the assembly readers use the same). */
#define HTTP_MAX_DEPTH 32

/*
 * Parse `len` bytes of `text` as a JSON object body: nesting at most HTTP_MAX_DEPTH
 * (checked on the raw text before parsing), duplicate keys, NUL characters, numbers
 * that overflow a double or a 64-bit integer, invalid UTF-8 and trailing garbage are
 * refused. Returns the object (caller decrefs) or NULL with `code` (static, e.g.
 * "duplicate_key") and `msg` filled; `code` "out_of_memory" is no fault of the text.
 */
json_t *http_json_parse(const char *text, size_t len, const char **code, char *msg,
                        size_t msgn);

/* Nesting depth of JSON text (strings skipped); stops counting past `cap`. */
int http_json_depth(const char *text, size_t len, int cap);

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

/* Parse a decimal id ("12") strictly: 0 and the id, or -1. */
int http_parse_id(const char *s, int64_t *out);

/* String member helpers: length in bytes between `min` and `max`, no control chars.
 * Returns 0, or answers 422 "invalid_field" naming `name` and returns 422. */
int http_check_string(struct http_request *rq, const char *name, const char *s,
                      size_t min, size_t max);

/* ISO 8601 UTC text of a unix time (json string, new reference). */
json_t *http_time_json(int64_t t);
/* Id as a JSON string (new reference). */
json_t *http_id_json(int64_t id);

/* ------------------------------------------------------------------------------------ */
/* Server                                                                               */
/* ------------------------------------------------------------------------------------ */

struct http_config {
    const char *bind;
    int port;
    const char *web_dir; /* may be missing on disk */
    int threads;
    int connection_limit;
    int per_ip_limit;
    int timeout_s;
};

struct http_server;

/*
 * Start listening (`cfg` is copied). On success returns the server and writes the real
 * port to `*port`; on failure NULL with a message in `err`.
 */
struct http_server *http_server_start(const struct http_config *cfg, int *port, char *err,
                                      size_t errn);

/*
 * Stop accepting connections, wait up to `grace_ms` for requests in flight to finish,
 * then close every connection and free the server.
 */
void http_server_stop(struct http_server *srv, int grace_ms);

/*
 * Test-only hook, defined by the fault-injection build alone (tests/faults/inject.c):
 * weak and undefined in linkaged, which pays one NULL test per call. On the request's
 * thread, BEGIN comes when a request is first seen (before routing), ENTER and LEAVE
 * bracket every later access-handler call, and RESPOND comes once the answer is final
 * (serialised, before its headers are attached; the hook may add headers).
 */
enum http_test_phase { HTTP_TEST_BEGIN, HTTP_TEST_ENTER, HTTP_TEST_RESPOND, HTTP_TEST_LEAVE };
void http_test_hook(struct http_request *rq, enum http_test_phase phase)
    __attribute__((weak));

/* Serve a static file for GET `rq` from the web directory (http_static.c). */
int http_static(struct http_request *rq);
int http_static_init(const char *dir);
void http_static_release(void);

/* ------------------------------------------------------------------------------------ */
/* Metrics (http_metrics.c)                                                             */
/* ------------------------------------------------------------------------------------ */

/* Count one finished request of route index `route` (-1: unrouted, -2: static). */
void http_metrics_record(int route, int status, double seconds);
/* The Prometheus text exposition (caller frees). */
char *http_metrics_text(size_t *len);

/* ------------------------------------------------------------------------------------ */
/* Area setup                                                                           */
/* ------------------------------------------------------------------------------------ */

/* The OpenAPI 3.1 document built from the route table (caller decrefs). */
json_t *http_openapi(void);

/*
 * Consistency of the route table: every pattern well-formed, no two routes with one
 * method and path, every route documented. Returns 0 or -1 with a message in `err`.
 */
int http_routes_check(char *err, size_t errn);

/* Lower-cased copy of `in` into `out` (size `n`) if it looks like an email address.
 * 0 or -1 (http_auth.c). */
int http_normalise_email(const char *in, char *out, size_t n);

/* Answer 403 "forbidden": the caller's role is below `need` ("editor", "owner"). */
int http_forbidden(struct http_request *rq, const char *need);

/* ------------------------------------------------------------------------------------ */
/* Rate limits (http_rate.c)                                                            */
/* ------------------------------------------------------------------------------------ */

struct http_limit {
    double capacity; /* tokens a full bucket holds */
    double refill_s; /* seconds per token */
};

int http_rate_init(void);
/* Seconds before (`kind`, `key`) may spend a token; 0 when it may now. */
int http_rate_wait(const char *kind, const char *key, const struct http_limit *l);
void http_rate_spend(const char *kind, const char *key, const struct http_limit *l);
void http_rate_reset(const char *kind, const char *key, const struct http_limit *l);
/* Answer 429 "rate_limited" with Retry-After `wait`. Returns 429. */
int http_rate_limited(struct http_request *rq, int wait);

/* Free the motion cache (http_designs.c). */
void http_designs_release(void);

/* Password hashing limits and sign-in rate limiting; a non-zero `secure_cookie` marks the
 * session cookie Secure, for a daemon behind a TLS proxy (http_auth.c). */
int http_auth_init(int max_hashes, int secure_cookie);
void http_auth_release(void);

/* Check a job-run route's token (http_jobs.c): 0, or the status after answering. */
int http_job_token_check(struct http_request *rq);

/* Authenticate `rq` from its cookie or Authorization header. 0, or the status (401,
 * 500) after answering. */
int http_authenticate(struct http_request *rq);

/* Monotonic clock in nanoseconds. */
int64_t http_now_ns(void);

/* ------------------------------------------------------------------------------------ */
/* Logging (http_log.c; the logger itself is lk/log.h)                                  */
/* ------------------------------------------------------------------------------------ */

/* The access log line of a finished request. */
void http_log_request(const struct http_request *rq, double seconds);

#endif
