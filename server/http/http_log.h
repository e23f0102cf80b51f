/*
 * The access log of linkaged (http_log.c), one line per finished request, through the
 * common logger (lk/log.h), which carries the HTTP layer's other messages too. Safe from
 * any thread.
 */
#ifndef LK_HTTP_LOG_H
#define LK_HTTP_LOG_H

struct http_request;

/* The access log line of a finished request. */
void http_log_request(const struct http_request *rq, double seconds);

#endif
