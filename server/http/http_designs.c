/*
 * Design sessions over HTTP, the CRUD part: create a design from an input assembly, list
 * a project's designs, read one; and what the handlers of a design's other routes share
 * (http_designs.h): the design answer, the stale-version answer, the version a change
 * is based on, the current step's assembly, and new designs and steps from an
 * assembly. Handlers translate JSON to the core's structs with lk/io.h and back; the
 * core itself knows nothing of HTTP.
 *
 * Access: members read, editors change; outside the team the design does not exist
 * (http_access.h).
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "http/handlers.h"
#include "http/http_access.h"
#include "http/http_designs.h"
#include "lk/io.h"
#include "store/store.h"

/* ------------------------------------------------------------------------------------ */
/* The design answer                                                                    */
/* ------------------------------------------------------------------------------------ */

/* The design's summary fields (no assembly). */
static json_t *design_brief(const struct store_design *d)
{
    json_t *o = json_pack(
        "{s:o, s:o, s:s, s:I, s:o, s:o, s:o, s:o, s:o}", "id", http_id_json(d->id),
        "project", http_id_json(d->project_id), "name", d->name, "version",
        (json_int_t)d->version, "step", http_id_json(d->current_step), "root_step",
        http_id_json(d->root_step), "created_at", http_time_json(d->created_at),
        "updated_at", http_time_json(d->updated_at), "created_by",
        http_id_json(d->created_by));
    if (o && d->role != STORE_ROLE_NONE)
        json_object_set_new(o, "role", json_string(store_role_name(d->role)));
    return o;
}

/*
 * The design with its current step's assembly and remaining motors (new reference), or
 * NULL on a store failure or out of memory.
 */
static json_t *design_full(const struct store_design *d)
{
    struct store_step s;
    if (store_step_get(d->id, d->current_step, 1, &s) != STORE_OK)
        return NULL;
    json_t *o = design_brief(d);
    json_t *asm_doc = json_loads(s.assembly, JSON_REJECT_DUPLICATES, NULL);
    json_t *motors = json_loads(s.motors_remaining, 0, NULL);
    json_t *summary = json_loads(s.summary, 0, NULL);
    if (!o || !asm_doc || !motors || !summary) {
        json_decref(o);
        json_decref(asm_doc);
        json_decref(motors);
        json_decref(summary);
        store_step_release(&s);
        return NULL;
    }
    json_object_set_new(o, "step_kind", json_string(s.kind));
    json_object_set_new(o, "step_summary", summary);
    json_object_set_new(o, "assembly", asm_doc);
    json_object_set_new(o, "motors_remaining", motors);
    store_step_release(&s);
    return o;
}

void http_design_etag(struct http_request *rq, int64_t version)
{
    char etag[32];
    snprintf(etag, sizeof etag, "\"%lld\"", (long long)version);
    http_add_header(rq, "ETag", etag);
}

int http_design_answer(struct http_request *rq, int status, const struct store_design *d)
{
    json_t *full = design_full(d);
    if (!full)
        return http_internal(rq, "design view");
    http_design_etag(rq, d->version);
    return http_json(rq, status, json_pack("{s:o}", "design", full));
}

int http_design_stale(struct http_request *rq, const struct store_design *d,
                      int64_t version)
{
    json_t *full = design_full(d);
    if (!full)
        return http_internal(rq, "design view");
    http_error_field(rq, 409, "stale_version", "version",
                     "version %lld is stale: the design is at version %lld",
                     (long long)version, (long long)d->version);
    json_object_set_new(rq->resp, "design", full);
    http_design_etag(rq, d->version);
    return 409;
}

/* ------------------------------------------------------------------------------------ */
/* Changes                                                                              */
/* ------------------------------------------------------------------------------------ */

/* The "version" member, else If-Match ("5", W/"5" or 5). */
int http_design_base_version(struct http_request *rq, int64_t *out)
{
    json_t *v = http_body(rq, "version");
    if (v) {
        *out = (int64_t)json_integer_value(v);
        return 0;
    }
    const char *im = http_header(rq, "If-Match");
    if (!im)
        return http_error_field(rq, 428, "version_required", "version",
                                "give the design version this change is based on, as "
                                "'version' or If-Match");
    char buf[32];
    if (strncmp(im, "W/", 2) == 0)
        im += 2;
    size_t n = strlen(im);
    if (n >= 2 && im[0] == '"' && im[n - 1] == '"') {
        im++;
        n -= 2;
    }
    if (n == 0 || n >= sizeof buf)
        goto bad;
    memcpy(buf, im, n);
    buf[n] = '\0';
    if (http_parse_id(buf, out) == 0)
        return 0;
bad:
    return http_error_field(rq, 400, "invalid_field", "If-Match",
                            "If-Match must hold a design version such as \"3\"");
}

int http_design_current(struct http_request *rq, const struct store_design *d,
                        struct lk_assembly *a)
{
    struct store_step s;
    if (store_step_get(d->id, d->current_step, 1, &s) != STORE_OK)
        return http_internal(rq, "step get");
    struct lk_error err;
    lk_error_clear(&err);
    int rc = lk_io_read_assembly(s.assembly, strlen(s.assembly), a, &err);
    store_step_release(&s);
    if (rc != 0)
        return http_internal(rq, "stored assembly unreadable");
    return 0;
}

int http_design_component(struct http_request *rq, const struct lk_assembly *a,
                          const char *field, const char *id, int *out)
{
    *out = -1;
    if (!id)
        return 0;
    *out = lk_assembly_find_component(a, id);
    if (*out < 0)
        return http_error_field(rq, 422, "invalid_field", field,
                                "'%s': no component '%s' in the current step", field, id);
    return 0;
}

char *http_design_joint_motors(const struct lk_assembly *a)
{
    json_t *arr = json_array();
    for (int i = 0; arr && i < a->n_motors; i++)
        if (a->motors[i].kind == LK_MOTOR_ANGLES)
            json_array_append_new(arr, json_string(a->motors[i].id));
    char *text = arr ? json_dumps(arr, JSON_COMPACT) : NULL;
    json_decref(arr);
    return text;
}

int http_design_new_in(struct http_request *rq, struct store_project *p,
                       const char **name)
{
    if (http_project_load(rq, p) != 0 ||
        http_require_role(rq, p->role, STORE_EDITOR) != 0)
        return rq->status;
    *name = json_string_value(http_body(rq, "name"));
    return http_check_string(rq, "name", *name, 1, STORE_NAME_MAX);
}

int http_design_create_from(struct http_request *rq, const struct store_project *p,
                            const char *name, struct lk_assembly *a, json_t *summary_extra)
{
    json_t *doc = lk_io_assembly_to_json(a);
    char *text = doc ? json_dumps(doc, JSON_COMPACT) : NULL;
    char *motors = http_design_joint_motors(a);
    json_t *summary =
        json_pack("{s:i, s:i, s:i, s:i}", "components", a->n_comps, "pins", a->n_pins,
                  "motors", a->n_motors, "joint_motors", lk_assembly_joint_motors(a));
    if (summary && summary_extra)
        json_object_update(summary, summary_extra);
    json_decref(summary_extra);
    char *stext = summary ? json_dumps(summary, JSON_COMPACT) : NULL;
    json_decref(summary);
    json_decref(doc);
    lk_assembly_release(a);
    if (!text || !motors || !stext || http_json_incomplete()) {
        free(text);
        free(motors);
        free(stext);
        return http_internal(rq, "assembly write");
    }
    struct store_design d;
    int rc = store_design_create(p->id, rq->user_id, name, text, motors, stext, &d);
    free(text);
    free(motors);
    free(stext);
    if (rc != STORE_OK)
        return http_internal(rq, "design create");
    d.role = p->role;
    return http_design_answer(rq, 201, &d);
}

int http_design_add_step(struct http_request *rq, struct store_design *d, int64_t version,
                         const char *kind, const struct lk_assembly *a, json_t *summary)
{
    json_t *doc = lk_io_assembly_to_json(a);
    char *text = doc ? json_dumps(doc, JSON_COMPACT) : NULL;
    char *motors = http_design_joint_motors(a);
    char *stext = summary ? json_dumps(summary, JSON_COMPACT) : NULL;
    json_decref(doc);
    json_decref(summary);
    int rc = STORE_ERROR;
    int64_t step = 0;
    enum store_role role = d->role;
    if (text && motors && stext && !http_json_incomplete())
        rc = store_step_add(d->id, version, d->current_step, kind, text, motors, stext,
                            rq->user_id, d, &step);
    free(text);
    free(motors);
    free(stext);
    d->role = role;
    if (rc == STORE_CONFLICT)
        return http_design_stale(rq, d, version);
    if (rc != STORE_OK)
        return http_internal(rq, "step add");
    return http_design_answer(rq, 201, d);
}

/* "assembly.pins[2].b" from the reader's "$.pins[2].b". */
static void field_path(const struct lk_error *err, char *buf, size_t n)
{
    const char *p = err->path;
    if (p[0] == '$')
        p++;
    snprintf(buf, n, "assembly%s", p);
}

/* ------------------------------------------------------------------------------------ */
/* Handlers                                                                             */
/* ------------------------------------------------------------------------------------ */

int http_h_design_create(struct http_request *rq)
{
    struct store_project p;
    const char *name;
    if (http_design_new_in(rq, &p, &name) != 0)
        return rq->status;

    struct lk_assembly a;
    struct lk_error err;
    lk_error_clear(&err);
    int rc = lk_io_assembly_from_json(http_body(rq, "assembly"), &a, &err);
    if (rc == LK_ENOMEM)
        return http_internal(rq, "assembly read");
    if (rc != 0) {
        char field[128];
        field_path(&err, field, sizeof field);
        return http_error_field(rq, 422, "invalid_assembly", field, "%s%s%s",
                                err.path[0] ? err.path : "", err.path[0] ? ": " : "",
                                err.text[0] ? err.text : lk_strerror(rc));
    }
    return http_design_create_from(rq, &p, name, &a, NULL);
}

static int add_design(void *ctx, const struct store_design *d)
{
    return json_array_append_new(ctx, design_brief(d));
}

int http_h_design_list(struct http_request *rq)
{
    struct store_project p;
    if (http_project_load(rq, &p) != 0)
        return rq->status;
    json_t *list = json_array();
    int rc = store_design_list(p.id, add_design, list);
    return http_list(rq, "designs", list, rc, "design list");
}

int http_h_design_get(struct http_request *rq)
{
    struct store_design d;
    if (http_design_load(rq, &d) != 0)
        return rq->status;
    return http_design_answer(rq, 200, &d);
}
