/*
 * Candidate search over HTTP: POST /api/v1/designs/{design}/candidates searches links
 * that can replace a joint motor of the current step (PAPER.md 4.1, lk/candidates.h) on
 * a few threads, answers every candidate with its motion for the previews, and keeps
 * the list (without the motions) for a commit to pick from (http_design_commit.c).
 * Searches are rate limited per user.
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "http/handlers.h"
#include "http/http_access.h"
#include "http/http_designs.h"
#include "http/http_rate.h"
#include "lk/candidates.h"
#include "lk/io.h"
#include "lk/search.h"
#include "store/store.h"

/* Candidate searches per user: bursts of 20, then one every half second. */
static const struct http_limit limit_search = {20, 0.5};

#define SEARCH_COUNT_DEFAULT 6
#define SEARCH_COUNT_MAX     32

/* "thigh-joint, shin-joint" into `buf`. */
static void motor_list(const struct lk_assembly *a, char *buf, size_t n)
{
    size_t k = 0;
    buf[0] = '\0';
    for (int i = 0; i < a->n_motors && k + 1 < n; i++)
        if (a->motors[i].kind == LK_MOTOR_ANGLES)
            k += (size_t)snprintf(buf + k, n - k, "%s%s", k ? ", " : "", a->motors[i].id);
}

/* The joint motor named `id` of `a`. 0 or the status answered (422 naming `field`). */
static int joint_motor_arg(struct http_request *rq, const struct lk_assembly *a,
                           const char *field, const char *id, int *out)
{
    char list[400];
    motor_list(a, list, sizeof list);
    if (lk_assembly_joint_motors(a) == 0)
        return http_error_field(rq, 422, "design_finished", field,
                                "no joint motors are left: the design is finished");
    *out = lk_assembly_find_motor(a, id);
    if (*out < 0)
        return http_error_field(rq, 422, "invalid_field", field,
                                "no motor '%s' (joint motors: %s)", id, list);
    if (a->motors[*out].kind != LK_MOTOR_ANGLES)
        return http_error_field(
            rq, 422, "invalid_field", field,
            "motor '%s' drives the mechanism and stays (joint motors: %s)", id, list);
    return 0;
}

static int search_threads(void)
{
    long n = sysconf(_SC_NPROCESSORS_ONLN);
    return n < 1 ? 1 : n > 4 ? 4 : (int)n;
}

int http_h_design_candidates(struct http_request *rq)
{
    struct store_design d;
    if (http_design_load(rq, &d) != 0 || http_require_role(rq, d.role, STORE_EDITOR) != 0)
        return rq->status;
    char who[24];
    snprintf(who, sizeof who, "%lld", (long long)rq->user_id);
    int wait = http_rate_wait("search", who, &limit_search);
    if (wait > 0)
        return http_rate_limited(rq, wait);
    http_rate_spend("search", who, &limit_search);

    const char *motor = json_string_value(http_body(rq, "motor"));
    const char *ida = json_string_value(http_body(rq, "a"));
    const char *idb = json_string_value(http_body(rq, "b"));
    json_t *jc = http_body(rq, "count"), *js = http_body(rq, "seed");
    json_int_t count = jc ? json_integer_value(jc) : SEARCH_COUNT_DEFAULT;
    json_int_t seed = js ? json_integer_value(js) : 1;
    if (count < 1 || count > SEARCH_COUNT_MAX)
        return http_error_field(rq, 422, "invalid_field", "count",
                                "'count' must be between 1 and %d", SEARCH_COUNT_MAX);
    if (seed < 0)
        return http_error_field(rq, 422, "invalid_field", "seed",
                                "'seed' must not be negative");
    if (!ida != !idb)
        return http_error_field(rq, 422, "invalid_field", ida ? "b" : "a",
                                "give both 'a' and 'b', or neither");

    struct lk_assembly a;
    if (http_design_current(rq, &d, &a) != 0)
        return rq->status;
    int m = -1, ca = -1, cb = -1, status = 0;
    if (joint_motor_arg(rq, &a, "motor", motor, &m) != 0 ||
        http_design_component(rq, &a, "a", ida, &ca) != 0 ||
        http_design_component(rq, &a, "b", idb, &cb) != 0)
        status = rq->status;
    else if (ida && ca == cb)
        status = http_error_field(rq, 422, "invalid_field", "b",
                                  "'a' and 'b' name the same component");
    if (status) {
        lk_assembly_release(&a);
        return status;
    }

    struct lk_search_options opt;
    lk_search_defaults(&opt);
    opt.seed = (uint64_t)seed;
    struct lk_candidates cs;
    struct lk_error err;
    lk_error_clear(&err);
    int64_t t0 = http_now_ns();
    int rc = lk_candidates_search(&a, m, ca, cb, &opt, search_threads(), (int)count, &cs,
                                  &err);
    double ms = (double)(http_now_ns() - t0) / 1e6;
    if (rc == LK_ENOMEM) {
        lk_assembly_release(&a);
        return http_internal(rq, "candidate search");
    }
    if (rc != 0) {
        lk_assembly_release(&a);
        return http_error_field(rq, 422, "search_failed", ida ? "a" : "motor", "%s",
                                err.text[0] ? err.text : lk_strerror(rc));
    }
    /* The answer carries each candidate's motion for the previews; the stored list only
     * what a commit needs. */
    json_t *list = lk_candidates_to_json(&a, &cs, 0, 1);
    json_t *stored = lk_candidates_to_json(&a, &cs, 0, 0);
    for (size_t i = 0; list && i < json_array_size(list); i++) {
        json_object_set_new(json_array_get(list, i), "index", json_integer((json_int_t)i));
        json_object_set_new(json_array_get(stored, i), "index", json_integer((json_int_t)i));
    }
    char *text = stored ? json_dumps(stored, JSON_COMPACT | JSON_REAL_PRECISION(17)) : NULL;
    json_decref(stored);
    json_t *body =
        json_pack("{s:o, s:o, s:I, s:s, s:i, s:i, s:i, s:f, s:o*}", "design",
                  http_id_json(d.id), "step", http_id_json(d.current_step), "version",
                  (json_int_t)d.version, "motor", motor, "pairs", cs.pairs, "minima",
                  cs.minima, "valid", cs.valid, "elapsed_ms", ms, "candidates", list);
    lk_candidates_release(&cs);
    lk_assembly_release(&a);
    if (!text || !body || http_json_incomplete()) {
        free(text);
        json_decref(body);
        return http_internal(rq, "candidates json");
    }
    rc = store_search_put(d.id, d.current_step, motor, text, rq->user_id);
    free(text);
    if (rc != STORE_OK) {
        json_decref(body);
        return http_internal(rq, "search put");
    }
    return http_json(rq, 200, body);
}
