/*
 * The libmicrohttpd server: daemon start and graceful stop, the access handler that
 * routes, caps and collects bodies, authenticates and dispatches, the response builder,
 * and the completion callback that logs, counts and frees each request.
 *
 * DESIGN: libmicrohttpd runs its own pool of polling threads (epoll), each serving its
 * connections and calling the access handler synchronously, so a handler blocks only its
 * thread; handlers may therefore call SQLite and the core directly. Limits that
 * libmicrohttpd does not impose by default are set here: a total connection limit, a
 * per-IP connection limit and an idle timeout. Shutdown quiesces the daemon (the
 * listening socket closes, connections in progress carry on), waits for the requests in
 * flight to complete, then stops the daemon.
 */
#include <arpa/inet.h>
#include <errno.h>
#include <microhttpd.h>
#include <netinet/in.h>
#include <stdatomic.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/socket.h>
#include <time.h>
#include <unistd.h>

#include "http/http.h"
#include "http/http_access.h"
#include "http/http_metrics.h"
#include "lk/io.h"
#include "lk/log.h"

/* Bytes of an over-limit chunked body read and dropped before the connection is closed.
 */
#define DISCARD_MAX (1u << 20)

struct http_server {
    struct MHD_Daemon *daemon;
    struct http_config cfg;
    atomic_int inflight;
    atomic_int stopping;
};

/* ------------------------------------------------------------------------------------ */
/* Request lifetime                                                                     */
/* ------------------------------------------------------------------------------------ */

/* Forget the headers added so far (a success turned into an error). */
static void drop_headers(struct http_request *rq)
{
    for (int i = 0; i < rq->n_headers; i++)
        free(rq->headers[i].value);
    rq->n_headers = 0;
    rq->incomplete = 0;
}

static void request_free(struct http_request *rq)
{
    http_answer_reset(rq);
    drop_headers(rq);
    json_decref(rq->json);
    free(rq->body);
    free(rq);
}

static void client_ip(struct http_request *rq)
{
    const union MHD_ConnectionInfo *ci =
        MHD_get_connection_info(rq->conn, MHD_CONNECTION_INFO_CLIENT_ADDRESS);
    snprintf(rq->ip, sizeof rq->ip, "?");
    if (!ci || !ci->client_addr)
        return;
    const struct sockaddr *sa = ci->client_addr;
    if (sa->sa_family == AF_INET)
        inet_ntop(AF_INET, &((const struct sockaddr_in *)(const void *)sa)->sin_addr,
                  rq->ip, sizeof rq->ip);
    else if (sa->sa_family == AF_INET6)
        inet_ntop(AF_INET6, &((const struct sockaddr_in6 *)(const void *)sa)->sin6_addr,
                  rq->ip, sizeof rq->ip);
}

static int is_api_path(const char *url)
{
    return strncmp(url, "/api/", 5) == 0 || strcmp(url, "/api") == 0 ||
           strcmp(url, "/healthz") == 0 || strcmp(url, "/metrics") == 0;
}

/* ------------------------------------------------------------------------------------ */
/* Responses                                                                            */
/* ------------------------------------------------------------------------------------ */

/* The answer when memory ran out even for the error's own body. */
static const char oom_body[] = "{\"error\":{\"code\":\"internal\",\"message\":"
                               "\"out of memory\"}}";

/* Queue the response the handler left in `rq`. */
static enum MHD_Result send_response(struct http_server *srv, struct http_request *rq)
{
    struct MHD_Response *resp = NULL;
    if (rq->resp) {
        /* jansson leaves out an object's key it ran out of memory for: not JSON. */
        unsigned long failures = lk_io_json_failures();
        char *text = json_dumps(rq->resp, JSON_COMPACT | JSON_ENSURE_ASCII);
        json_decref(rq->resp);
        rq->resp = NULL;
        if (text && lk_io_json_failures() != failures) {
            free(text);
            text = NULL;
        }
        if (text) {
            size_t len = strlen(text);
            text[len] = '\0';
            rq->resp_text = text;
            rq->resp_len = len;
            rq->content_type = "application/json";
        } else {
            rq->status = 500;
        }
    }
    /* Every error has a JSON body: an error without one ran out of memory making it. */
    if (rq->status >= 400 && !rq->resp_text && rq->resp_fd < 0) {
        rq->status = 500;
        rq->content_type = "application/json";
    }
    if (http_test_hook)
        http_test_hook(rq, HTTP_TEST_RESPOND);
    if (rq->resp_fd >= 0) {
        resp = MHD_create_response_from_fd64(rq->resp_fd_size, rq->resp_fd);
        if (resp)
            rq->resp_fd = -1; /* libmicrohttpd closes it */
    } else if (rq->resp_text) {
        resp = MHD_create_response_from_buffer(rq->resp_len, rq->resp_text,
                                               MHD_RESPMEM_MUST_FREE);
        if (resp)
            rq->resp_text = NULL;
    } else if (rq->status >= 400) {
        resp = MHD_create_response_from_buffer(sizeof oom_body - 1, (void *)oom_body,
                                               MHD_RESPMEM_PERSISTENT);
    } else {
        resp = MHD_create_response_from_buffer(0, (void *)"", MHD_RESPMEM_PERSISTENT);
    }
    if (!resp)
        return MHD_NO;
    if (rq->content_type && rq->status != 204)
        MHD_add_response_header(resp, MHD_HTTP_HEADER_CONTENT_TYPE, rq->content_type);
    MHD_add_response_header(resp, "X-Content-Type-Options", "nosniff");
    MHD_add_response_header(resp, "Referrer-Policy", "no-referrer");
    if (rq->route >= 0 || rq->route_label == NULL ||
        strcmp(rq->route_label, "static") != 0)
        MHD_add_response_header(resp, MHD_HTTP_HEADER_CACHE_CONTROL, "no-store");
    for (int i = 0; i < rq->n_headers; i++)
        MHD_add_response_header(resp, rq->headers[i].name, rq->headers[i].value);
    if (atomic_load(&srv->stopping) || rq->too_large)
        MHD_add_response_header(resp, MHD_HTTP_HEADER_CONNECTION, "close");
    enum MHD_Result r = MHD_queue_response(rq->conn, (unsigned)rq->status, resp);
    MHD_destroy_response(resp);
    rq->queued = 1;
    return r;
}

/* ------------------------------------------------------------------------------------ */
/* Dispatch                                                                             */
/* ------------------------------------------------------------------------------------ */

static int content_type_is_json(const char *ct)
{
    if (!ct)
        return 1; /* tolerated: the body is parsed as JSON anyway */
    size_t n = strlen("application/json");
    if (strncasecmp(ct, "application/json", n) != 0)
        return 0;
    return ct[n] == '\0' || ct[n] == ';' || ct[n] == ' ';
}

/* Run everything between the full body and the handler. Returns the status. */
static int dispatch(struct http_request *rq)
{
    http_json_mark();
    if (rq->route == -2)
        return http_static(rq);
    const struct http_route *r = &http_routes[rq->route];

    if (!rq->authorised) {
        if (r->auth == HTTP_AUTH_USER && http_authenticate(rq) != 0)
            return rq->status;
        if (r->auth == HTTP_AUTH_JOB && http_job_token_check(rq) != 0)
            return rq->status;
        if (http_csrf_check(rq) != 0)
            return rq->status;
    }

    if (r->body) {
        if (rq->body_len == 0)
            return http_error(rq, 400, "missing_body", "this request needs a JSON body");
        if (!content_type_is_json(http_header(rq, MHD_HTTP_HEADER_CONTENT_TYPE)))
            return http_error(
                rq, 415, "unsupported_media_type",
                "the body must be JSON: send Content-Type: application/json");
        const char *code = NULL;
        char msg[200];
        rq->json = http_json_parse(rq->body, rq->body_len, &code, msg, sizeof msg);
        if (!rq->json && strcmp(code, "out_of_memory") == 0)
            return http_internal(rq, "body parse");
        if (!rq->json)
            return http_error(rq, 400, code, "%s", msg);
        if (http_check_body(rq, r->body) != 0)
            return rq->status;
    } else if (rq->body_len > 0) {
        return http_error(rq, 413, "body_too_large", "this request takes no body");
    }
    int status = r->handler(rq);
    if (status != rq->status || (!rq->resp && !rq->resp_text && rq->resp_fd < 0 &&
                                 status != 204 && status != 304)) {
        lk_log(LK_LOG_ERROR, "http", "%s %s: handler answered %d without a body", rq->method,
                 r->pattern, status);
        http_answer_reset(rq);
        return http_internal(rq, "handler");
    }
    /* A success with a value or header left out for want of memory is not one. */
    if (status < 400 && (rq->incomplete || http_json_incomplete())) {
        http_answer_reset(rq);
        drop_headers(rq);
        return http_internal(rq, "out of memory building the answer");
    }
    return status;
}

static enum MHD_Result serve(struct http_server *srv, struct MHD_Connection *conn,
                             const char *url, const char *method, const char *upload_data,
                             size_t *upload_size, void **con_cls)
{
    struct http_request *rq = *con_cls;

    if (!rq) {
        rq = calloc(1, sizeof *rq);
        if (!rq)
            return MHD_NO;
        *con_cls = rq;
        atomic_fetch_add(&srv->inflight, 1);
        rq->conn = conn;
        rq->srv = srv;
        rq->method = method;
        rq->url = url;
        snprintf(rq->log_method, sizeof rq->log_method, "%s", method);
        snprintf(rq->log_path, sizeof rq->log_path, "%s", url);
        rq->resp_fd = -1;
        rq->start_ns = http_now_ns();
        rq->route = -1;
        rq->route_label = "unmatched";
        client_ip(rq);
        if (http_test_hook)
            http_test_hook(rq, HTTP_TEST_BEGIN);

        unsigned allow = 0;
        int idx = http_route_match(method, url, rq->pathbuf, sizeof rq->pathbuf,
                                   rq->pnames, rq->pvals, &rq->nparams, &allow);
        if (idx >= 0) {
            rq->route = idx;
            rq->route_label = http_routes[idx].pattern;
            rq->body_limit = http_routes[idx].body_limit;
        } else if (idx == -2) {
            char buf[64] = "";
            for (unsigned m = 1; m <= HTTP_PUT; m <<= 1)
                if (allow & m) {
                    if (buf[0])
                        strcat(buf, ", ");
                    strcat(buf, http_method_name((enum http_method)m));
                }
            http_add_header(rq, MHD_HTTP_HEADER_ALLOW, buf);
            http_error(rq, 405, "method_not_allowed",
                       "%s is not allowed here (allowed: %s)", method, buf);
            return send_response(srv, rq);
        } else if (!is_api_path(url) &&
                   (strcmp(method, "GET") == 0 || strcmp(method, "HEAD") == 0)) {
            rq->route = -2;
            rq->route_label = "static";
            rq->body_limit = 0;
        } else {
            http_error(rq, 404, "no_route", "no endpoint %s %s (see /api/openapi.json)",
                       method, url);
            return send_response(srv, rq);
        }

        /* 413 before reading the body when its declared length is over the limit. */
        const char *cl = MHD_lookup_connection_value(conn, MHD_HEADER_KIND,
                                                     MHD_HTTP_HEADER_CONTENT_LENGTH);
        if (cl) {
            char *end;
            errno = 0;
            unsigned long long n = strtoull(cl, &end, 10);
            if (errno || *end || n > rq->body_limit) {
                rq->too_large = 1;
                if (rq->body_limit == 0)
                    http_error(rq, 413, "body_too_large", "this request takes no body");
                else
                    http_error(rq, 413, "body_too_large",
                               "the body is over this endpoint's limit of %zu bytes",
                               rq->body_limit);
                return send_response(srv, rq);
            }
            if (n > 0) {
                rq->body = malloc((size_t)n + 1);
                if (!rq->body) {
                    rq->too_large = 1; /* answered early: the connection closes unread */
                    http_internal(rq, "out of memory for the body");
                    return send_response(srv, rq);
                }
                rq->body_cap = (size_t)n + 1;
            }
        }
        /* Credentials and the CSRF check before any body byte is read: an anonymous or
         * cross-site client cannot make the server take in megabytes first. */
        if (rq->route >= 0) {
            const struct http_route *r = &http_routes[rq->route];
            if ((r->auth == HTTP_AUTH_USER && http_authenticate(rq) != 0) ||
                (r->auth == HTTP_AUTH_JOB && http_job_token_check(rq) != 0) ||
                http_csrf_check(rq) != 0) {
                rq->too_large = 1; /* answered early: the connection closes unread */
                return send_response(srv, rq);
            }
            rq->authorised = 1;
        }
        return MHD_YES;
    }

    if (rq->queued) {
        *upload_size = 0;
        return MHD_YES;
    }
    if (*upload_size > 0) {
        size_t n = *upload_size;
        *upload_size = 0;
        /*
         * A body without Content-Length (chunked) that grows past the limit:
         * libmicrohttpd takes a response only before the body or after all of it, so the
         * rest is read and dropped, up to DISCARD_MAX more bytes; past that the
         * connection is closed.
         */
        if (rq->too_large || rq->body_len + n > rq->body_limit) {
            if (!rq->too_large) {
                rq->too_large = 1;
                free(rq->body);
                rq->body = NULL;
                rq->body_cap = 0;
                http_error(rq, 413, "body_too_large",
                           "the body is over this endpoint's limit of %zu bytes",
                           rq->body_limit);
            }
            rq->body_len += n;
            return rq->body_len > rq->body_limit + DISCARD_MAX ? MHD_NO : MHD_YES;
        }
        if (rq->body_len + n + 1 > rq->body_cap) {
            size_t cap = rq->body_cap ? rq->body_cap : 4096;
            while (cap < rq->body_len + n + 1)
                cap *= 2;
            if (cap > rq->body_limit + 1)
                cap = rq->body_limit + 1;
            char *nb = realloc(rq->body, cap);
            if (!nb) {
                /* Answered with a 500 once the rest of the body is read and dropped. */
                rq->too_large = 1;
                free(rq->body);
                rq->body = NULL;
                rq->body_cap = 0;
                rq->body_len += n;
                http_internal(rq, "out of memory for the body");
                return MHD_YES;
            }
            rq->body = nb;
            rq->body_cap = cap;
        }
        memcpy(rq->body + rq->body_len, upload_data, n);
        rq->body_len += n;
        rq->body[rq->body_len] = '\0';
        return MHD_YES;
    }

    if (rq->too_large)
        return send_response(srv, rq);
    rq->status = dispatch(rq);
    return send_response(srv, rq);
}

static enum MHD_Result access_cb(void *cls, struct MHD_Connection *conn, const char *url,
                                 const char *method, const char *version,
                                 const char *upload_data, size_t *upload_size,
                                 void **con_cls)
{
    (void)version;
    if (!http_test_hook)
        return serve(cls, conn, url, method, upload_data, upload_size, con_cls);
    if (*con_cls)
        http_test_hook(*con_cls, HTTP_TEST_ENTER);
    enum MHD_Result r = serve(cls, conn, url, method, upload_data, upload_size, con_cls);
    if (*con_cls)
        http_test_hook(*con_cls, HTTP_TEST_LEAVE);
    return r;
}

static void completed_cb(void *cls, struct MHD_Connection *conn, void **con_cls,
                         enum MHD_RequestTerminationCode toe)
{
    (void)conn;
    (void)toe;
    struct http_server *srv = cls;
    struct http_request *rq = *con_cls;
    if (!rq)
        return;
    *con_cls = NULL;
    double secs = (double)(http_now_ns() - rq->start_ns) / 1e9;
    if (!rq->queued)
        rq->status = 0; /* the client went away before an answer */
    http_log_request(rq, secs);
    if (rq->queued) {
        const char *method =
            rq->route >= 0 ? http_method_name(http_routes[rq->route].method) : "any";
        http_metrics_record(rq->route, method, rq->route_label, rq->status, secs);
    }
    request_free(rq);
    atomic_fetch_sub(&srv->inflight, 1);
}

static void mhd_log(void *cls, const char *fmt, va_list ap)
{
    (void)cls;
    char buf[400];
    vsnprintf(buf, sizeof buf, fmt, ap);
    size_t n = strlen(buf);
    while (n > 0 && (buf[n - 1] == '\n' || buf[n - 1] == '\r'))
        buf[--n] = '\0';
    lk_log(LK_LOG_WARN, "http", "libmicrohttpd: %s", buf);
}

/* ------------------------------------------------------------------------------------ */
/* Start and stop                                                                       */
/* ------------------------------------------------------------------------------------ */

struct http_server *http_server_start(const struct http_config *cfg, int *port, char *err,
                                      size_t errn)
{
    struct sockaddr_storage ss;
    memset(&ss, 0, sizeof ss);
    unsigned flags =
        MHD_USE_INTERNAL_POLLING_THREAD | MHD_USE_EPOLL | MHD_USE_ITC | MHD_USE_ERROR_LOG;
    /* An address with a colon is IPv6. */
    int v6 = strchr(cfg->bind, ':') != NULL;
    struct sockaddr_in *s4 = (struct sockaddr_in *)&ss;
    struct sockaddr_in6 *s6 = (struct sockaddr_in6 *)&ss;
    ss.ss_family = v6 ? AF_INET6 : AF_INET;
    if (v6)
        s6->sin6_port = htons((uint16_t)cfg->port);
    else
        s4->sin_port = htons((uint16_t)cfg->port);
    void *addr = v6 ? (void *)&s6->sin6_addr : (void *)&s4->sin_addr;
    if (inet_pton(ss.ss_family, cfg->bind, addr) != 1) {
        snprintf(err, errn, "--bind: '%s' is not an IPv%d address", cfg->bind,
                 v6 ? 6 : 4);
        return NULL;
    }
    if (v6)
        flags |= MHD_USE_IPv6;

    struct http_server *srv = calloc(1, sizeof *srv);
    if (!srv) {
        snprintf(err, errn, "out of memory");
        return NULL;
    }
    srv->cfg = *cfg;
    srv->daemon = MHD_start_daemon(
        flags, (uint16_t)cfg->port, NULL, NULL, access_cb, srv,
        MHD_OPTION_EXTERNAL_LOGGER, mhd_log, NULL, MHD_OPTION_SOCK_ADDR,
        (struct sockaddr *)&ss, MHD_OPTION_THREAD_POOL_SIZE, (unsigned)cfg->threads,
        MHD_OPTION_CONNECTION_LIMIT, (unsigned)cfg->connection_limit,
        MHD_OPTION_PER_IP_CONNECTION_LIMIT, (unsigned)cfg->per_ip_limit,
        MHD_OPTION_CONNECTION_TIMEOUT, (unsigned)cfg->timeout_s,
        MHD_OPTION_CONNECTION_MEMORY_LIMIT, (size_t)(64 * 1024),
        MHD_OPTION_NOTIFY_COMPLETED, completed_cb, srv, MHD_OPTION_END);
    if (!srv->daemon) {
        snprintf(err, errn, "cannot listen on %s:%d (address in use or not available)",
                 cfg->bind, cfg->port);
        free(srv);
        return NULL;
    }
    const union MHD_DaemonInfo *di =
        MHD_get_daemon_info(srv->daemon, MHD_DAEMON_INFO_BIND_PORT);
    *port = di ? (int)di->port : cfg->port;
    return srv;
}

void http_server_stop(struct http_server *srv, int grace_ms)
{
    if (!srv)
        return;
    atomic_store(&srv->stopping, 1);
    MHD_socket s = MHD_quiesce_daemon(srv->daemon);
    if (s != MHD_INVALID_SOCKET)
        close(s);
    int64_t deadline = http_now_ns() + (int64_t)grace_ms * 1000000;
    while (atomic_load(&srv->inflight) > 0 && http_now_ns() < deadline) {
        struct timespec ts = {0, 10 * 1000 * 1000};
        nanosleep(&ts, NULL);
    }
    int left = atomic_load(&srv->inflight);
    if (left > 0)
        lk_log(LK_LOG_WARN, "http", "stopping with %d request(s) still in flight", left);
    MHD_stop_daemon(srv->daemon);
    free(srv);
}
