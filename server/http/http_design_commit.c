/*
 * Commits over HTTP: POST /api/v1/designs/{design}/steps adds a step on top of the
 * current one, either the candidate a search on that step found (by its index; the link
 * is rebuilt from the step itself) or an auxiliary dyad (PAPER.md 4.2), once the new
 * step moves validly through the whole cycle. Based on a version like every change.
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "http/handlers.h"
#include "http/http_access.h"
#include "http/http_designs.h"
#include "lk/io.h"
#include "lk/search.h"
#include "lk/solve.h"
#include "store/store.h"

static int get_pair(const json_t *v, double out[2])
{
    if (!json_is_array(v) || json_array_size(v) != 2 ||
        !json_is_number(json_array_get(v, 0)) || !json_is_number(json_array_get(v, 1)))
        return -1;
    out[0] = json_number_value(json_array_get(v, 0));
    out[1] = json_number_value(json_array_get(v, 1));
    return 0;
}

/*
 * The assembly a committed candidate makes: candidate `index` of the last search on the
 * current step, rebuilt from the step itself (the stored list only names the link),
 * carrying the target (the step's own, else its motion). 0 or the status answered.
 */
static int build_candidate(struct http_request *rq, const struct store_design *d,
                           const struct lk_assembly *a, json_int_t index,
                           struct lk_assembly *out, json_t **summary)
{
    char *text = NULL;
    int rc = store_search_get(d->id, d->current_step, &text);
    if (rc == STORE_NOTFOUND)
        return http_error_field(rq, 409, "no_search", "candidate",
                                "search candidates on the current step first (POST "
                                "/api/v1/designs/%lld/candidates)",
                                (long long)d->id);
    if (rc != STORE_OK)
        return http_internal(rq, "search get");
    json_t *list = json_loads(text, 0, NULL);
    free(text);
    if (!json_is_array(list)) {
        json_decref(list);
        return http_internal(rq, "stored search unreadable");
    }
    size_t n = json_array_size(list);
    if (index < 0 || (size_t)index >= n) {
        json_decref(list);
        return http_error_field(rq, 422, "invalid_field", "candidate",
                                "candidate %lld: the last search on this step has %zu "
                                "candidates",
                                (long long)index, n);
    }
    json_t *c = json_array_get(list, (size_t)index);
    if (!json_is_true(json_object_get(c, "valid"))) {
        rc = http_error_field(rq, 422, "invalid_candidate", "candidate",
                              "candidate %lld is not valid: %s", (long long)index,
                              json_string_value(json_object_get(c, "reason")));
        json_decref(list);
        return rc;
    }
    int m = lk_assembly_find_motor(a, json_string_value(json_object_get(c, "motor")));
    int ca = lk_assembly_find_component(a, json_string_value(json_object_get(c, "a")));
    int cb = lk_assembly_find_component(a, json_string_value(json_object_get(c, "b")));
    double qa[2], qb[2];
    json_t *len = json_object_get(c, "length");
    if (m < 0 || ca < 0 || cb < 0 || get_pair(json_object_get(c, "qa"), qa) ||
        get_pair(json_object_get(c, "qb"), qb) || !json_is_number(len)) {
        json_decref(list);
        return http_internal(rq, "stored candidate malformed");
    }
    struct lk_target own = {0};
    const struct lk_target *tg = a->has_target ? &a->target : NULL;
    if (!tg) {
        struct lk_motion m0;
        struct lk_error err;
        memset(&m0, 0, sizeof m0);
        rc = lk_simulate(a, NULL, &m0, &err);
        if (rc == 0 && m0.solved == m0.samples &&
            (rc = lk_target_from_motion(&own, a, &m0)) == 0)
            tg = &own;
        lk_motion_release(&m0);
        if (rc == LK_ENOMEM) {
            json_decref(list);
            return http_internal(rq, "candidate target");
        }
    }
    rc = lk_replace_motor(a, m, ca, qa, cb, qb, json_number_value(len), tg, out);
    lk_target_release(&own);
    if (rc != 0) {
        json_decref(list);
        return http_internal(rq, "replace motor");
    }
    *summary = json_deep_copy(c);
    json_decref(list);
    return 0;
}

/* The assembly with the auxiliary dyad of the "auxiliary" member. 0 or the status. */
static int build_auxiliary(struct http_request *rq, const struct lk_assembly *a,
                           struct lk_assembly *out, json_t **summary)
{
    static const struct http_field fields[] = {
        {"a", HTTP_F_STRING, 1, NULL},    {"qa", HTTP_F_ARRAY, 1, NULL},
        {"b", HTTP_F_STRING, 1, NULL},    {"qb", HTTP_F_ARRAY, 1, NULL},
        {"joint", HTTP_F_ARRAY, 0, NULL}, {"optimize", HTTP_F_BOOL, 0, NULL},
    };
    static const struct http_schema shape = {"Auxiliary", fields, 6};
    json_t *aux = http_body(rq, "auxiliary");
    json_t *saved = rq->json;
    rq->json = aux;
    int rc = http_check_body(rq, &shape);
    rq->json = saved;
    if (rc != 0) {
        /* Name the member inside "auxiliary". */
        const char *f = json_string_value(
            json_object_get(json_object_get(rq->resp, "error"), "field"));
        char path[80];
        snprintf(path, sizeof path, "auxiliary.%s", f ? f : "");
        json_object_set_new(json_object_get(rq->resp, "error"), "field",
                            json_string(path));
        return rc;
    }
    double qa[2], qb[2], joint[2];
    int ca, cb;
    const char *ida = json_string_value(json_object_get(aux, "a"));
    const char *idb = json_string_value(json_object_get(aux, "b"));
    if (http_design_component(rq, a, "auxiliary.a", ida, &ca) != 0 ||
        http_design_component(rq, a, "auxiliary.b", idb, &cb) != 0)
        return rq->status;
    if (get_pair(json_object_get(aux, "qa"), qa) != 0)
        return http_error_field(rq, 422, "invalid_field", "auxiliary.qa",
                                "'qa' must be two numbers [u, v]");
    if (get_pair(json_object_get(aux, "qb"), qb) != 0)
        return http_error_field(rq, 422, "invalid_field", "auxiliary.qb",
                                "'qb' must be two numbers [u, v]");
    json_t *jj = json_object_get(aux, "joint");
    if (jj && !json_is_null(jj)) {
        if (get_pair(jj, joint) != 0)
            return http_error_field(rq, 422, "invalid_field", "auxiliary.joint",
                                    "'joint' must be two numbers [x, y]");
    } else {
        lk_auxiliary_default_joint(a, ca, qa, cb, qb, joint);
    }
    json_t *jo = json_object_get(aux, "optimize");
    int optimize = jo ? json_is_true(jo) : 1;
    if (lk_assembly_copy(out, a) != 0)
        return http_internal(rq, "assembly copy");
    struct lk_error err;
    lk_error_clear(&err);
    if (lk_add_auxiliary(out, ca, qa, cb, qb, joint, optimize, &err) != 0) {
        lk_assembly_release(out);
        return http_error_field(rq, 422, "invalid_field", "auxiliary", "%s", err.text);
    }
    *summary = json_pack("{s:s, s:[f,f], s:s, s:[f,f], s:[f,f], s:b}", "a", ida, "qa",
                         qa[0], qa[1], "b", idb, "qb", qb[0], qb[1], "joint", joint[0],
                         joint[1], "optimize", optimize);
    return 0;
}

int http_h_design_commit(struct http_request *rq)
{
    struct store_design d;
    if (http_design_load(rq, &d) != 0 || http_require_role(rq, d.role, STORE_EDITOR) != 0)
        return rq->status;
    json_t *cand = http_body(rq, "candidate"), *aux = http_body(rq, "auxiliary");
    if (!cand && !aux)
        return http_error_field(rq, 400, "missing_field", "candidate",
                                "give 'candidate' (an index) or 'auxiliary' (a dyad)");
    if (cand && aux)
        return http_error_field(rq, 400, "conflicting_fields", "auxiliary",
                                "give 'candidate' or 'auxiliary', not both");
    int64_t version;
    if (http_design_base_version(rq, &version) != 0)
        return rq->status;
    if (version != d.version)
        return http_design_stale(rq, &d, version);

    struct lk_assembly a, b;
    if (http_design_current(rq, &d, &a) != 0)
        return rq->status;
    json_t *summary = NULL;
    int rc = cand ? build_candidate(rq, &d, &a, json_integer_value(cand), &b, &summary)
                  : build_auxiliary(rq, &a, &b, &summary);
    lk_assembly_release(&a);
    if (rc != 0)
        return rc;

    /* The new step must move validly through the whole cycle. */
    struct lk_motion mb;
    struct lk_error err;
    memset(&mb, 0, sizeof mb);
    lk_error_clear(&err);
    rc = lk_simulate(&b, NULL, &mb, &err);
    if (rc == LK_ENOMEM) {
        lk_assembly_release(&b);
        json_decref(summary);
        return http_internal(rq, "simulate");
    }
    if (rc != 0 || !mb.valid) {
        const struct lk_event *e = rc == 0 && mb.n_events ? &mb.events[0] : NULL;
        rc = http_error_field(rq, 422, cand ? "invalid_candidate" : "invalid_auxiliary",
                              cand ? "candidate" : "auxiliary",
                              "the new step does not move validly: %s%s%s",
                              e    ? lk_event_name(e->kind)
                              : rc ? lk_strerror(rc)
                                   : "invalid",
                              e             ? " - "
                              : err.text[0] ? ": "
                                            : "",
                              e ? e->detail : err.text);
        lk_motion_release(&mb);
        lk_assembly_release(&b);
        json_decref(summary);
        return rc;
    }
    double rms = 0, max = 0;
    if (b.has_target && lk_marker_errors(&b, &mb, &b.target, &rms, &max) == 0 &&
        summary) {
        json_object_set_new(summary, "step_marker_rms", json_real(rms));
        json_object_set_new(summary, "step_marker_max", json_real(max));
    }
    lk_motion_release(&mb);

    const char *kind = cand ? "candidate" : "auxiliary";
    rc = http_design_add_step(rq, &d, version, kind, &b, summary);
    lk_assembly_release(&b);
    return rc;
}
