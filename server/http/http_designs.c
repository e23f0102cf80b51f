/*
 * Design sessions over HTTP: create a design from an input assembly, read it and its
 * step tree, simulate the current step, move the current step (undo, redo, branch),
 * export it, search candidate links and commit one. Handlers translate JSON to the
 * core's structs with lk/io.h and back; the core itself knows nothing of HTTP.
 *
 * Concurrency: every change names the design version it was based on (the "version"
 * field or If-Match); the store compares it in the same UPDATE that bumps it, so of two
 * clients on one version one wins and the other gets 409 with the current design.
 *
 * Access: members read, editors change; outside the team the design does not exist
 * (http_access.h).
 *
 * The simulation of a step is cached by step id (steps never change): a small LRU of
 * serialised motion documents guarded by a mutex.
 */
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "http/handlers.h"
#include "http/http_access.h"
#include "http/http_designs.h"
#include "http/http_rate.h"
#include "lk/candidates.h"
#include "lk/fab.h"
#include "lk/io.h"
#include "lk/search.h"
#include "lk/solve.h"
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

int http_design_new_in(struct http_request *rq, struct store_project *p, const char **name)
{
    if (http_project_load(rq, p) != 0 || http_require_role(rq, p->role, STORE_EDITOR) != 0)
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
    struct lk_sim_options opt = {0, 0};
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
    if (http_design_load(rq, &d) != 0 || http_require_role(rq, d.role, STORE_EDITOR) != 0 ||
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

/* A file name from a design name: letters, digits, '-', '_' and '.' kept. */
static void file_name(const char *name, char *out, size_t n)
{
    snprintf(out, n, "%s", name);
    for (char *c = out; *c; c++)
        if (!((*c >= 'a' && *c <= 'z') || (*c >= 'A' && *c <= 'Z') ||
              (*c >= '0' && *c <= '9') || *c == '-' || *c == '_' || *c == '.'))
            *c = '-';
}

/* Content-Disposition: attachment, named after the design and step `step`, `ext`. */
static void attachment(struct http_request *rq, const struct store_design *d, int64_t step,
                       const char *ext)
{
    char fname[STORE_NAME_MAX + 1], disp[STORE_NAME_MAX + 64];
    file_name(d->name, fname, sizeof fname);
    snprintf(disp, sizeof disp, "attachment; filename=\"%s-step-%lld.%s\"", fname,
             (long long)step, ext);
    http_add_header(rq, "Content-Disposition", disp);
}

/* Fabrication files of a step (docs/FABRICATION.md): SVG, DXF or binary STL. Releases
 * `s`. */
static int export_parts(struct http_request *rq, const struct store_design *d, int64_t step,
                        struct store_step *s, int fmt, const struct lk_export_options *eo,
                        const char *ext)
{
    struct lk_assembly a;
    struct lk_error err;
    int rc = lk_io_read_assembly(s->assembly, strlen(s->assembly), &a, &err);
    store_step_release(s);
    if (rc)
        return http_internal(rq, "export read");
    char *buf = NULL;
    size_t len = 0;
    rc = lk_export_auto(&a, (enum lk_export_format)fmt, NULL, eo, &buf, &len, &err);
    lk_assembly_release(&a);
    if (rc == LK_ENOMEM)
        return http_internal(rq, "export");
    if (rc)
        return http_error(rq, 422, "cannot_export", "%s", err.text);
    static const char *const types[] = {"image/svg+xml", "image/vnd.dxf", "model/stl"};
    attachment(rq, d, step, ext);
    return http_take_text(rq, 200, types[fmt], buf, len);
}

int http_h_design_export(struct http_request *rq)
{
    struct store_design d;
    if (http_design_load(rq, &d) != 0)
        return rq->status;
    const char *format = http_query(rq, "format");
    static const char *const fmts[] = {"svg", "dxf", "stl", "json"};
    int fmt = -1; /* enum lk_export_format, or -1 for the assembly document */
    if (format && strcmp(format, "json") != 0) {
        for (int i = 0; i < 3; i++)
            if (strcmp(format, fmts[i]) == 0)
                fmt = i;
        if (fmt < 0)
            return http_error_field(rq, 400, "invalid_field", "format",
                                    "format '%s' is not supported (json, svg, dxf, stl)",
                                    format);
    }
    struct lk_export_options eo = {0};
    const char *names[] = {"hole", "clearance", "thickness"};
    double *vals[] = {&eo.hole, &eo.clearance, &eo.thickness};
    for (int i = 0; i < 3; i++) {
        const char *v = http_query(rq, names[i]);
        char *end;
        if (!v)
            continue;
        *vals[i] = strtod(v, &end);
        if (end == v || *end || !(*vals[i] >= 0) || *vals[i] > 1e6)
            return http_error_field(rq, 400, "invalid_field", names[i],
                                    "%s must be a non-negative length, got '%s'", names[i], v);
    }
    const char *sheet = http_query(rq, "sheet");
    if (sheet && (sscanf(sheet, "%lfx%lf", &eo.sheet_w, &eo.sheet_h) != 2 ||
                  !(eo.sheet_w > 0) || !(eo.sheet_h > 0)))
        return http_error_field(rq, 400, "invalid_field", "sheet",
                                "sheet must be WxH, such as 600x400, got '%s'", sheet);
    int64_t step = d.current_step;
    const char *sq = http_query(rq, "step");
    if (sq && http_parse_id(sq, &step) != 0)
        return http_error_field(rq, 404, "not_found", "step", "step '%s' not found", sq);
    struct store_step s;
    int rc = store_step_get(d.id, step, 1, &s);
    if (rc == STORE_NOTFOUND)
        return http_error_field(rq, 404, "not_found", "step", "step '%s' not found",
                                sq ? sq : "");
    if (rc != STORE_OK)
        return http_internal(rq, "step get");
    if (fmt >= 0)
        return export_parts(rq, &d, step, &s, fmt, &eo, fmts[fmt]);
    json_t *doc = json_loads(s.assembly, 0, NULL);
    store_step_release(&s);
    char *text = doc ? json_dumps(doc, JSON_INDENT(2)) : NULL;
    json_decref(doc);
    if (!text)
        return http_internal(rq, "export");
    size_t n = strlen(text);
    /* The document ends in a newline, like the CLI's files. */
    char *nl = realloc(text, n + 2);
    if (nl) {
        nl[n++] = '\n';
        nl[n] = '\0';
        text = nl;
    }
    attachment(rq, &d, step, "json");
    return http_take_text(rq, 200, "application/json", text, n);
}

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

    rc = http_design_add_step(rq, &d, version, cand ? "candidate" : "auxiliary", &b, summary);
    lk_assembly_release(&b);
    return rc;
}
