/*
 * Shaped links over HTTP (include/lk/shape.h, docs/FABRICATION.md "Shaped links"):
 * POST /api/v1/designs/{design}/shape {"version", "tension", "links"} curves every link
 * of the current step through its pins, with tangents that change direction least
 * between adjacent links over the motion, and commits the result as a new step (kind
 * "upload", summary {"shape": true, ...}) on top of the current one.
 *
 * Concurrency: as every design change, based on a version (http_designs.h); the store
 * refuses a stale one with 409.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "http/handlers.h"
#include "http/http_access.h"
#include "http/http_designs.h"
#include "lk/export.h"
#include "lk/io.h"
#include "lk/shape.h"
#include "lk/solve.h"
#include "store/store.h"

#define TENSION_MAX 100

static json_t *stats_json(const struct lk_shape_stats *s)
{
    return json_pack("{s:f, s:f, s:f}", "mean", s->mean, "max", s->max, "cost", s->cost);
}

/* The tensions of the body onto the shapes of `sh`. 0 or the status answered (422). */
static int apply_tensions(struct http_request *rq, const struct lk_assembly *a,
                          struct lk_shape *sh)
{
    json_t *links = http_body(rq, "links");
    const char *id;
    json_t *v;
    char field[160];
    json_object_foreach (links, id, v) {
        snprintf(field, sizeof field, "links.%.140s", id);
        int c = lk_assembly_find_component(a, id);
        if (c < 0)
            return http_error_field(rq, 422, "invalid_field", field, "no component '%s'",
                                    id);
        if (sh->link[c] < 0)
            return http_error_field(
                rq, 422, "invalid_field", field, "'%s' is not a link (%s)", id,
                a->comps[c].n_outline >= 3 ? "it has an outline"
                                           : "it has fewer than two pins");
        double t = json_number_value(v);
        if (!json_is_number(v) || !(t >= 0) || t > TENSION_MAX)
            return http_error_field(rq, 422, "invalid_field", field,
                                    "a tension is a number from 0 to %d", TENSION_MAX);
        sh->links[sh->link[c]].tension = t;
    }
    return 0;
}

int http_h_design_shape(struct http_request *rq)
{
    struct store_design d;
    int64_t version;
    if (http_design_load(rq, &d) != 0 ||
        http_require_role(rq, d.role, STORE_EDITOR) != 0 ||
        http_design_base_version(rq, &version) != 0)
        return rq->status;
    json_t *jt = http_body(rq, "tension");
    double tension = jt ? json_number_value(jt) : 1;
    if (!(tension >= 0) || tension > TENSION_MAX)
        return http_error_field(rq, 422, "invalid_field", "tension",
                                "'tension' must be a number from 0 to %d", TENSION_MAX);
    if (version != d.version)
        return http_design_stale(rq, &d, version);

    struct lk_assembly a;
    if (http_design_current(rq, &d, &a) != 0)
        return rq->status;

    struct lk_error err;
    lk_error_clear(&err);
    int rc, status = 0;
    struct lk_shape sh;
    struct lk_motion m;
    struct lk_shape_stats before, after;
    json_t *summary = NULL;
    memset(&m, 0, sizeof m);
    if (lk_shape_init(&sh, &a) || lk_shape_all(&sh, &a, tension)) {
        status = http_internal(rq, "shape");
        goto out;
    }
    if ((status = apply_tensions(rq, &a, &sh)) != 0)
        goto out;
    if (sh.n_links == 0) {
        status = http_error_field(rq, 422, "nothing_to_shape", "design",
                                  "no component has two or more pins outside an outline");
        goto out;
    }
    struct lk_sim_options so = {.flags = LK_SIM_NO_SIGMA};
    rc = lk_simulate(&a, &so, &m, &err);
    if (rc == LK_ENOMEM) {
        status = http_internal(rq, "simulate");
        goto out;
    }
    if (rc != 0 || m.solved < 1) {
        status = http_error(rq, 422, "simulation_failed", "%s%s%s",
                            rc ? lk_strerror(rc) : "the mechanism does not assemble",
                            err.text[0] ? ": " : "", err.text);
        goto out;
    }
    if (lk_shape_optimize(&sh, &a, &m, NULL, &before, &after) ||
        lk_shape_write(&sh, &a)) {
        status = http_internal(rq, "shape optimize");
        goto out;
    }
    summary =
        json_pack("{s:b, s:f, s:i, s:i, s:i, s:o, s:o}", "shape", 1, "tension", tension,
                  "links", sh.n_links, "joints", after.joints, "samples", after.samples,
                  "before", stats_json(&before), "after", stats_json(&after));
    /* The document keeps how the shapes were found, as `linkage shape` writes it. */
    json_t *doc = json_pack("{s:f, s:i, s:i, s:i, s:o, s:o}", "tension", tension, "links",
                            sh.n_links, "joints", after.joints, "samples", after.samples,
                            "before", stats_json(&before), "after", stats_json(&after));
    char *dtext = doc ? json_dumps(doc, JSON_COMPACT | JSON_PRESERVE_ORDER |
                                            JSON_REAL_PRECISION(17))
                      : NULL;
    json_decref(doc);
    if (!summary || !dtext || lk_export_set_extra_json(&a.extra, "shaping", dtext)) {
        free(dtext);
        status = http_internal(rq, "shape summary");
        goto out;
    }
    free(dtext);
    double rms, max;
    if (a.has_target && lk_marker_errors(&a, &m, &a.target, &rms, &max) == 0) {
        json_object_set_new(summary, "step_marker_rms", json_real(rms));
        json_object_set_new(summary, "step_marker_max", json_real(max));
    }
    status = http_design_add_step(rq, &d, version, "upload", &a, summary);
    summary = NULL; /* taken */
out:
    json_decref(summary);
    lk_motion_release(&m);
    lk_shape_release(&sh);
    lk_assembly_release(&a);
    return status;
}
