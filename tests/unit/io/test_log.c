/*
 * Tests of the logger (server/io/log.c): level names, the level filter, the line format
 * (timestamp, component, message, extra fields), unsafe text made safe, and whole lines
 * from threads writing at once.
 */
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "../test.h"
#include "lk/log.h"

/* Read back what the logger wrote to `f` since it was rewound; caller frees. */
static char *contents(FILE *f)
{
    fflush(f);
    long n = ftell(f);
    char *s = malloc((size_t)n + 1);
    rewind(f);
    size_t got = s ? fread(s, 1, (size_t)n, f) : 0;
    if (s)
        s[got] = '\0';
    return s;
}

TEST(log_level_names)
{
    ASSERT_EQ(lk_log_parse_level("error"), LK_LOG_ERROR);
    ASSERT_EQ(lk_log_parse_level("warn"), LK_LOG_WARN);
    ASSERT_EQ(lk_log_parse_level("warning"), LK_LOG_WARN);
    ASSERT_EQ(lk_log_parse_level("info"), LK_LOG_INFO);
    ASSERT_EQ(lk_log_parse_level("debug"), LK_LOG_DEBUG);
    ASSERT_EQ(lk_log_parse_level("Info"), -1);
    ASSERT_EQ(lk_log_parse_level(""), -1);
    ASSERT_EQ(lk_log_parse_level("verbose"), -1);
    return 0;
}

TEST(log_line_format_and_level_filter)
{
    FILE *f = tmpfile();
    ASSERT(f != NULL);
    lk_log_set_stream(f);
    lk_log_set_level(LK_LOG_WARN);
    ASSERT(!lk_log_enabled(LK_LOG_INFO));
    ASSERT(lk_log_enabled(LK_LOG_ERROR));
    lk_log(LK_LOG_INFO, "jobs", "dropped %d", 1);
    lk_log(LK_LOG_DEBUG, "jobs", "dropped %d", 2);
    lk_log(LK_LOG_WARN, "jobs", "job %lld lost its lease", 42LL);
    lk_log_fields(LK_LOG_INFO, "http", "dropped too", json_pack("{s:i}", "status", 200));
    lk_log_set_level(LK_LOG_DEBUG);
    lk_log(LK_LOG_DEBUG, "store", "tab\there, bell\a, byte \xc3\xa9");
    lk_log_fields(LK_LOG_INFO, "http", "request",
                  json_pack("{s:i,s:s}", "status", 201, "route", "/api/v1/me"));
    lk_log_set_stream(NULL);
    lk_log_set_level(LK_LOG_INFO);
    char *text = contents(f);
    fclose(f);
    ASSERT(text != NULL);
    ASSERT(strstr(text, "dropped") == NULL);
    /* Three lines, each one JSON object with the standard members first. */
    json_t *lines[3];
    char *p = text;
    for (int i = 0; i < 3; i++) {
        char *nl = strchr(p, '\n');
        ASSERT(nl != NULL);
        *nl = '\0';
        lines[i] = json_loads(p, 0, NULL);
        ASSERT(lines[i] != NULL);
        const char *ts = json_string_value(json_object_get(lines[i], "ts"));
        int y, mo, d, h, mi, s, ms;
        char z = 0;
        ASSERT(ts != NULL);
        ASSERT_EQ(strlen(ts), 24);
        ASSERT_EQ(sscanf(ts, "%4d-%2d-%2dT%2d:%2d:%2d.%3d%c", &y, &mo, &d, &h, &mi, &s,
                         &ms, &z),
                  8);
        ASSERT_EQ(z, 'Z');
        ASSERT(strncmp(p, "{\"ts\":", 6) == 0);
        p = nl + 1;
    }
    ASSERT_EQ(*p, '\0');
    ASSERT_STR_EQ(json_string_value(json_object_get(lines[0], "level")), "warn");
    ASSERT_STR_EQ(json_string_value(json_object_get(lines[0], "component")), "jobs");
    ASSERT_STR_EQ(json_string_value(json_object_get(lines[0], "msg")),
                  "job 42 lost its lease");
    ASSERT_STR_EQ(json_string_value(json_object_get(lines[1], "level")), "debug");
    ASSERT_STR_EQ(json_string_value(json_object_get(lines[1], "msg")),
                  "tab?here, bell?, byte ??");
    ASSERT_STR_EQ(json_string_value(json_object_get(lines[2], "component")), "http");
    ASSERT_STR_EQ(json_string_value(json_object_get(lines[2], "msg")), "request");
    ASSERT_EQ(json_integer_value(json_object_get(lines[2], "status")), 201);
    ASSERT_STR_EQ(json_string_value(json_object_get(lines[2], "route")), "/api/v1/me");
    for (int i = 0; i < 3; i++)
        json_decref(lines[i]);
    free(text);
    return 0;
}

TEST(log_string_cuts_and_replaces)
{
    json_t *s = lk_log_string("ab\ncd", 4);
    ASSERT_STR_EQ(json_string_value(s), "ab?c");
    json_decref(s);
    s = lk_log_string(NULL, 10);
    ASSERT_STR_EQ(json_string_value(s), "");
    json_decref(s);
    return 0;
}

#define THREADS 4
#define LINES   200

static void *writer(void *arg)
{
    int t = (int)(long)arg;
    for (int i = 0; i < LINES; i++)
        lk_log(LK_LOG_INFO, "test", "thread %d line %d %s", t, i,
               "padding padding padding padding padding padding padding padding");
    return NULL;
}

TEST(log_lines_from_threads_stay_whole)
{
    FILE *f = tmpfile();
    ASSERT(f != NULL);
    lk_log_set_stream(f);
    pthread_t th[THREADS];
    for (long t = 0; t < THREADS; t++)
        ASSERT_EQ(pthread_create(&th[t], NULL, writer, (void *)t), 0);
    for (int t = 0; t < THREADS; t++)
        pthread_join(th[t], NULL);
    lk_log_set_stream(NULL);
    char *text = contents(f);
    fclose(f);
    ASSERT(text != NULL);
    int seen[THREADS] = {0}, n = 0;
    for (char *line = strtok(text, "\n"); line; line = strtok(NULL, "\n")) {
        json_t *o = json_loads(line, 0, NULL);
        ASSERT(o != NULL);
        int t = -1, i = -1;
        ASSERT_EQ(sscanf(json_string_value(json_object_get(o, "msg")),
                         "thread %d line %d", &t, &i),
                  2);
        ASSERT(t >= 0 && t < THREADS);
        ASSERT_EQ(i, seen[t]); /* each thread's lines in its order */
        seen[t]++;
        n++;
        json_decref(o);
    }
    ASSERT_EQ(n, THREADS * LINES);
    free(text);
    return 0;
}
