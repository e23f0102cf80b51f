/*
 * The logger (lk/log.h): JSON lines with one timestamp format and one level for the
 * whole process. The level and the stream are atomics; a line is built in memory and
 * written with one fwrite under the stream's lock.
 */
#include <stdarg.h>
#include <stdatomic.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "lk/log.h"

/* The longest message or string field a line carries, bytes. */
#define TEXT_MAX 600

static atomic_int log_level = LK_LOG_INFO;
static _Atomic(FILE *) log_stream;

static const char *const level_names[] = {"error", "warn", "info", "debug"};

int lk_log_parse_level(const char *s)
{
    for (int i = 0; i < 4; i++)
        if (strcmp(s, level_names[i]) == 0)
            return i;
    if (strcmp(s, "warning") == 0)
        return LK_LOG_WARN;
    return -1;
}

void lk_log_set_level(enum lk_log_level level)
{
    atomic_store(&log_level, (int)level);
}

int lk_log_enabled(enum lk_log_level level)
{
    return (int)level <= atomic_load(&log_level);
}

void lk_log_set_stream(FILE *f)
{
    atomic_store(&log_stream, f);
}

json_t *lk_log_string(const char *s, size_t max)
{
    char buf[TEXT_MAX + 1];
    size_t n = 0;
    if (max > TEXT_MAX)
        max = TEXT_MAX;
    for (; s && s[n] && n < max; n++) {
        unsigned char c = (unsigned char)s[n];
        buf[n] = c < 0x20 || c >= 0x7f ? '?' : (char)c;
    }
    buf[n] = '\0';
    return json_string(buf);
}

/* "2024-05-01T12:00:00.123Z", UTC with milliseconds. */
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

void lk_log_fields(enum lk_log_level level, const char *component, const char *msg,
                   json_t *fields)
{
    if (!lk_log_enabled(level)) {
        json_decref(fields);
        return;
    }
    int l = (int)level < 0 ? 0 : (int)level > 3 ? 3 : (int)level;
    json_t *line = json_object();
    json_object_set_new(line, "ts", timestamp());
    json_object_set_new(line, "level", json_string(level_names[l]));
    json_object_set_new(line, "component", lk_log_string(component, 32));
    json_object_set_new(line, "msg", lk_log_string(msg, TEXT_MAX));
    if (fields)
        json_object_update(line, fields);
    json_decref(fields);
    char *text = line ? json_dumps(line, JSON_COMPACT | JSON_REAL_PRECISION(6)) : NULL;
    json_decref(line);
    if (!text)
        return;
    size_t n = strlen(text);
    text[n] = '\n'; /* over the NUL: one write with its newline */
    FILE *f = atomic_load(&log_stream);
    if (!f)
        f = stderr;
    flockfile(f);
    fwrite(text, 1, n + 1, f);
    fflush(f);
    funlockfile(f);
    free(text);
}

void lk_log(enum lk_log_level level, const char *component, const char *fmt, ...)
{
    if (!lk_log_enabled(level))
        return;
    char msg[TEXT_MAX + 1];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(msg, sizeof msg, fmt, ap);
    va_end(ap);
    lk_log_fields(level, component, msg, NULL);
}
