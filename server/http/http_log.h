/*
 * Logging of linkaged (http_log.c): JSON lines on stderr, for service messages and the
 * access log. Safe from any thread.
 */
#ifndef LK_HTTP_LOG_H
#define LK_HTTP_LOG_H

struct http_request;

/* Same values as enum store_log_level. */
enum http_log_level { HTTP_LOG_ERROR, HTTP_LOG_WARN, HTTP_LOG_INFO, HTTP_LOG_DEBUG };

/* Parse "error", "warn", "info", "debug"; -1 otherwise. */
int http_log_parse_level(const char *s);
void http_log_set_level(int level);
int http_log_enabled(int level);
/* {"ts":..., "level":..., "msg":...}; safe from any thread. */
void http_log(int level, const char *fmt, ...) __attribute__((format(printf, 2, 3)));
/* The access log line of a finished request. */
void http_log_request(const struct http_request *rq, double seconds);

#endif
