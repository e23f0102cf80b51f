/*
 * The programs' logger (liblkio): one JSON object per line,
 * {"ts":"2024-05-01T12:00:00.123Z","level":"info","component":"jobs","msg":"..."},
 * with the fields of a line of its own after those (the HTTP access log's method, path,
 * status...). The daemon's --log-level sets the level once at start; every caller (HTTP,
 * store, jobs, the Slurm executor, main) goes through here, so the level and the
 * timestamp format are the same for all.
 *
 * Messages and string fields are cut to a few hundred bytes and carry printable ASCII
 * only: anything else (control characters, bytes of echoed input) becomes '?', so one
 * call is one line.
 *
 * Thread-safety: every function is safe from any thread; a line is written whole with
 * one locked write, so lines of different threads never interleave.
 */
#ifndef LK_LOG_H
#define LK_LOG_H

#include <jansson.h>
#include <stddef.h>
#include <stdio.h>

enum lk_log_level { LK_LOG_ERROR, LK_LOG_WARN, LK_LOG_INFO, LK_LOG_DEBUG };

/* The level named `s` ("error", "warn" or "warning", "info", "debug"), or -1. */
int lk_log_parse_level(const char *s);

/* Drop lines less severe than `level` from now on (the default is LK_LOG_INFO). */
void lk_log_set_level(enum lk_log_level level);

/* Whether a line of `level` would be written. */
int lk_log_enabled(enum lk_log_level level);

/* Write lines to `f` (borrowed until the next call) instead of stderr; NULL: stderr. */
void lk_log_set_stream(FILE *f);

/* A line of `level` from `component` ("http", "jobs"...) with a printf-style message. */
void lk_log(enum lk_log_level level, const char *component, const char *fmt, ...)
    __attribute__((format(printf, 3, 4)));

/*
 * A line with message `msg` and the members of `fields` (a JSON object, stolen, may be
 * NULL) after the standard ones. Make its strings with lk_log_string().
 */
void lk_log_fields(enum lk_log_level level, const char *component, const char *msg,
                   json_t *fields);

/* A JSON string of at most `max` bytes of `s` (NULL: "") as lines carry text: printable
 * ASCII, anything else as '?'. NULL when out of memory. */
json_t *lk_log_string(const char *s, size_t max);

#endif
