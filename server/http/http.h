/*
 * The HTTP layer of linkaged, as the daemon's main and the tests see it: the server loop
 * (http_server.c, which owns libmicrohttpd: the daemon, the access handler, responses;
 * the request API only reads a connection's values), and through the headers it
 * includes the route table, the handlers' setup, the request API and the logger. The
 * layer has three parts, used in one direction: the loop calls the route table
 * (http_routes.h), the route table calls the handlers (handlers.h, one file per
 * resource), and the handlers call the request API (http_request.h) with authorization
 * (http_access.h), rate limits (http_rate.h) and logging (http_log.h). Files inside the
 * layer include the header of the part they use, never this one.
 *
 * Request lifetime: libmicrohttpd calls the access handler several times per request.
 * The first call allocates a struct http_request and resolves the route (404/405 and the
 * 413 check on Content-Length happen there, before any body byte is read); the body is
 * collected into a buffer capped at the route's limit; the last call authenticates,
 * parses the body and runs the handler; everything the request allocated is released in
 * the completion callback.
 *
 * Thread-safety: the server struct is read-only after http_server_start() except for its
 * atomic counters; see the headers included for the rest.
 */
#ifndef LK_HTTP_H
#define LK_HTTP_H

#include "http/handlers.h"
#include "http/http_log.h"
#include "http/http_request.h"
#include "http/http_routes.h"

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

#endif
