/*
 * The step tree of a design over HTTP: GET /api/v1/designs/{design}/steps lists every
 * step with its parent, kind and summary; POST /api/v1/designs/{design}/checkout makes
 * another step current (undo, redo, branch), based on a version like every change.
 */
#include <stdio.h>

#include "http/handlers.h"
#include "http/http_access.h"
#include "http/http_designs.h"
#include "store/store.h"

static int add_step(void *ctx, const struct store_step *s)
{
    json_t *summary = json_loads(s->summary, 0, NULL);
    json_t *motors = json_loads(s->motors_remaining, 0, NULL);
    json_t *o =
        json_pack("{s:o, s:o, s:s, s:o, s:o, s:o*, s:o*}", "id", http_id_json(s->id),
                  "parent", s->parent_id ? http_id_json(s->parent_id) : json_null(),
                  "kind", s->kind, "created_at", http_time_json(s->created_at),
                  "created_by", s->created_by ? http_id_json(s->created_by) : json_null(),
                  "summary", summary, "motors_remaining", motors);
    if (!o)
        return -1;
    json_array_append_new(ctx, o);
    return 0;
}

int http_h_design_steps(struct http_request *rq)
{
    struct store_design d;
    if (http_design_load(rq, &d) != 0)
        return rq->status;
    json_t *list = json_array();
    if (!list || store_step_list(d.id, add_step, list) != STORE_OK) {
        json_decref(list);
        return http_internal(rq, "step list");
    }
    http_design_etag(rq, d.version);
    return http_json(rq, 200,
                     json_pack("{s:o, s:I, s:o, s:o, s:o}", "design", http_id_json(d.id),
                               "version", (json_int_t)d.version, "current",
                               http_id_json(d.current_step), "root",
                               http_id_json(d.root_step), "steps", list));
}

int http_h_design_checkout(struct http_request *rq)
{
    struct store_design d;
    int64_t version, step;
    if (http_design_load(rq, &d) != 0 ||
        http_require_role(rq, d.role, STORE_EDITOR) != 0 ||
        http_design_base_version(rq, &version) != 0)
        return rq->status;
    const char *sid = json_string_value(http_body(rq, "step"));
    if (http_parse_id(sid, &step) != 0)
        return http_error_field(rq, 404, "not_found", "step", "step '%s' not found", sid);
    enum store_role role = d.role;
    int rc = store_design_checkout(d.id, version, step, rq->user_id, &d);
    d.role = role;
    if (rc == STORE_NOTFOUND)
        return http_error_field(rq, 404, "not_found", "step",
                                "step '%s' not found in this design", sid);
    if (rc == STORE_CONFLICT)
        return http_design_stale(rq, &d, version);
    if (rc != STORE_OK)
        return http_internal(rq, "checkout");
    return http_design_answer(rq, 200, &d);
}
