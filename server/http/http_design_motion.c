/*
 * The motion of a design's current step over HTTP: GET /api/v1/designs/{design}/motion
 * simulates the step and answers the linkage-motion document (lk/io.h).
 *
 * The simulation of a step is cached by step id (steps never change): a small LRU of
 * serialised motion documents guarded by a mutex, freed at shutdown
 * (http_designs_release()).
 */
#include <pthread.h>
#include <stdlib.h>
#include <string.h>

#include "http/handlers.h"
#include "http/http_access.h"
#include "http/http_designs.h"
#include "lk/io.h"
#include "lk/solve.h"

/* ------------------------------------------------------------------------------------ */
/* Motion cache                                                                         */
/* ------------------------------------------------------------------------------------ */

#define MOTION_SLOTS     32
#define MOTION_MAX_BYTES (4u << 20)

struct motion_entry {
    int64_t step;
    char *text;
    size_t len;
    uint64_t used;
};

static struct motion_entry motion_cache[MOTION_SLOTS];
static uint64_t motion_clock;
static pthread_mutex_t motion_lock = PTHREAD_MUTEX_INITIALIZER;

/* A copy of the cached motion of `step` (caller frees), or NULL. */
static char *motion_get(int64_t step, size_t *len)
{
    char *out = NULL;
    pthread_mutex_lock(&motion_lock);
    for (int i = 0; i < MOTION_SLOTS; i++) {
        struct motion_entry *e = &motion_cache[i];
        if (e->text && e->step == step) {
            out = malloc(e->len + 1);
            if (out) {
                memcpy(out, e->text, e->len + 1);
                *len = e->len;
                e->used = ++motion_clock;
            }
            break;
        }
    }
    pthread_mutex_unlock(&motion_lock);
    return out;
}

static void motion_put(int64_t step, const char *text, size_t len)
{
    if (len > MOTION_MAX_BYTES)
        return;
    char *copy = malloc(len + 1);
    if (!copy)
        return;
    memcpy(copy, text, len + 1);
    pthread_mutex_lock(&motion_lock);
    struct motion_entry *victim = &motion_cache[0];
    for (int i = 0; i < MOTION_SLOTS; i++) {
        struct motion_entry *e = &motion_cache[i];
        if (e->text && e->step == step) {
            victim = e; /* another request got here first */
            break;
        }
        if (!e->text || e->used < victim->used)
            victim = e;
        if (!e->text)
            break;
    }
    free(victim->text);
    victim->step = step;
    victim->text = copy;
    victim->len = len;
    victim->used = ++motion_clock;
    pthread_mutex_unlock(&motion_lock);
}

/* Free the cache at shutdown. */
void http_designs_release(void)
{
    pthread_mutex_lock(&motion_lock);
    for (int i = 0; i < MOTION_SLOTS; i++) {
        free(motion_cache[i].text);
        motion_cache[i].text = NULL;
    }
    pthread_mutex_unlock(&motion_lock);
}

/* ------------------------------------------------------------------------------------ */
/* The handler                                                                          */
/* ------------------------------------------------------------------------------------ */

int http_h_design_motion(struct http_request *rq)
{
    struct store_design d;
    if (http_design_load(rq, &d) != 0)
        return rq->status;
    size_t len = 0;
    char *cached = motion_get(d.current_step, &len);
    if (cached)
        return http_take_text(rq, 200, "application/json", cached, len);

    struct lk_assembly a;
    if (http_design_current(rq, &d, &a) != 0)
        return rq->status;
    struct lk_error err;
    lk_error_clear(&err);
    struct lk_sim_options opt = {.samples = 0};
    struct lk_motion m;
    memset(&m, 0, sizeof m);
    int rc = lk_simulate(&a, &opt, &m, &err);
    if (rc == LK_ENOMEM) {
        lk_assembly_release(&a);
        return http_internal(rq, "simulate");
    }
    if (rc != 0) {
        lk_assembly_release(&a);
        return http_error(rq, 422, "simulation_failed", "%s%s%s", lk_strerror(rc),
                          err.text[0] ? ": " : "", err.text);
    }
    json_t *doc = lk_io_motion_to_json(&a, &m);
    lk_motion_release(&m);
    lk_assembly_release(&a);
    char *text = doc ? json_dumps(doc, JSON_COMPACT) : NULL;
    json_decref(doc);
    if (!text)
        return http_internal(rq, "motion write");
    len = strlen(text);
    if (http_json_incomplete()) {
        free(text);
        return http_internal(rq, "motion write");
    }
    motion_put(d.current_step, text, len);
    return http_take_text(rq, 200, "application/json", text, len);
}
