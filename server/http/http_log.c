/*
 * Logging: one JSON object per line on stderr, for service messages and for the access
 * log (one line per request: method, path, route, status, duration, user, client).
 * Safe from any thread: each line is written with a single locked fwrite.
 */
#include <stdarg.h>
#include <stdatomic.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "http/http_log.h"
#include "http/http_request.h"

static atomic_int log_level = HTTP_LOG_INFO;

static const char *level_names[] = {"error", "warn", "info", "debug"};

int http_log_parse_level(const char *s)
{
    for (int i = 0; i < 4; i++)
        if (strcmp(s, level_names[i]) == 0)
            return i;
    if (strcmp(s, "warning") == 0)
        return HTTP_LOG_WARN;
    return -1;
}

void http_log_set_level(int level)
{
    atomic_store(&log_level, level);
}

int http_log_enabled(int level)
{
    return level <= atomic_load(&log_level);
}

static json_t *timestamp(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_REALTIME, &ts);
    struct tm tm;
    gmtime_r(&ts.tv_sec, &tm);
    char buf[40];
    size_t n = strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%S", &tm);
    snprintf(buf + n, sizeof buf - n, ".%03ldZ", ts.tv_nsec / 1000000);
    return json_string(buf);
}

/* Text safe for json_string(): printable ASCII, anything else as '?'. */
static json_t *safe_string(const char *s, size_t max)
{
    char buf[512];
    size_t n = 0;
    if (max > sizeof buf - 1)
        max = sizeof buf - 1;
    for (; s && s[n] && n < max; n++) {
        unsigned char c = (unsigned char)s[n];
        buf[n] = c < 0x20 || c >= 0x7f ? '?' : (char)c;
    }
    buf[n] = '\0';
    return json_string(buf);
}

static void emit(json_t *line)
{
    char *text = line ? json_dumps(line, JSON_COMPACT | JSON_REAL_PRECISION(6)) : NULL;
    json_decref(line);
    if (!text)
        return;
    size_t n = strlen(text);
    text[n] = '\n';
    flockfile(stderr);
    fwrite(text, 1, n + 1, stderr);
    fflush(stderr);
    funlockfile(stderr);
    free(text);
}

void http_log(int level, const char *fmt, ...)
{
    if (!http_log_enabled(level))
        return;
    char msg[600];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(msg, sizeof msg, fmt, ap);
    va_end(ap);
    json_t *line = json_object();
    json_object_set_new(line, "ts", timestamp());
    json_object_set_new(line, "level",
                        json_string(level_names[level < 0   ? 0
                                                : level > 3 ? 3
                                                            : level]));
    json_object_set_new(line, "msg", safe_string(msg, sizeof msg));
    emit(line);
}

void http_log_request(const struct http_request *rq, double seconds)
{
    if (!http_log_enabled(HTTP_LOG_INFO))
        return;
    json_t *line = json_object();
    json_object_set_new(line, "ts", timestamp());
    json_object_set_new(line, "level", json_string("info"));
    json_object_set_new(line, "msg", json_string("request"));
    json_object_set_new(line, "method",
                        safe_string(rq->log_method, sizeof rq->log_method));
    json_object_set_new(line, "path", safe_string(rq->log_path, sizeof rq->log_path));
    json_object_set_new(line, "route", json_string(rq->route_label));
    json_object_set_new(line, "status", json_integer(rq->status));
    json_object_set_new(line, "duration_ms", json_real(seconds * 1e3));
    json_object_set_new(line, "user",
                        rq->user_id ? json_sprintf("%lld", (long long)rq->user_id)
                                    : json_null());
    json_object_set_new(line, "ip", json_string(rq->ip));
    emit(line);
}
