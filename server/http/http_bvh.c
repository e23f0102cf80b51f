/*
 * A design from motion capture over HTTP (include/lk/bvh.h, docs/FABRICATION.md "BVH
 * import"): POST /api/v1/projects/{project}/designs/bvh {"name", "bvh", "chain",
 * "plane"?, "frames"?, "samples"?, "scale"?, "units"?} parses the BVH text, imports the
 * chain as a fully motorised character and creates a design from it, as
 * POST /api/v1/projects/{project}/designs does from an assembly. The input step's
 * summary says what the importer found (cycle, plane, out-of-plane share).
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "http/handlers.h"
#include "http/http_designs.h"
#include "lk/bvh.h"
#include "lk/io.h"
#include "store/store.h"

#define CHAIN_MAX 17
#define SAMPLES_MAX 2000

static const char *const PLANES[] = {"sagittal", "frontal", "transverse", "auto"};

/* The import options from the body (strings borrowed from it). 0 or the status. */
static int import_options(struct http_request *rq, struct lk_bvh_import_options *o,
                          const char **names)
{
    memset(o, 0, sizeof *o);
    o->plane = LK_BVH_AUTO;
    o->first = o->last = -1;
    o->samples = 100;
    o->scale = 1;
    json_t *chain = http_body(rq, "chain");
    size_t n = json_array_size(chain);
    if (n < 2 || n > CHAIN_MAX)
        return http_error_field(rq, 422, "invalid_field", "chain",
                                "'chain' takes 2 to %d joint names, got %zu", CHAIN_MAX,
                                n);
    for (size_t i = 0; i < n; i++) {
        names[i] = json_string_value(json_array_get(chain, i));
        if (!names[i] || !names[i][0])
            return http_error_field(rq, 422, "invalid_field", "chain",
                                    "'chain' entry %zu is not a joint name", i);
    }
    o->chain = names;
    o->n_chain = (int)n;
    const char *plane = json_string_value(http_body(rq, "plane"));
    if (plane) {
        int k = -1;
        for (int p = 0; p < 4; p++)
            if (strcmp(plane, PLANES[p]) == 0)
                k = p;
        if (k < 0)
            return http_error_field(
                rq, 422, "invalid_field", "plane",
                "'plane' is sagittal, frontal, transverse or auto, got "
                "'%s'",
                plane);
        o->plane = (enum lk_bvh_plane)k;
    }
    json_t *fr = http_body(rq, "frames");
    if (fr) {
        json_t *fa = json_array_get(fr, 0), *fb = json_array_get(fr, 1);
        if (json_array_size(fr) != 2 || !json_is_integer(fa) || !json_is_integer(fb) ||
            json_integer_value(fa) < 0 ||
            json_integer_value(fb) <= json_integer_value(fa) ||
            json_integer_value(fb) > 100000000)
            return http_error_field(rq, 422, "invalid_field", "frames",
                                    "'frames' is [A, B] with 0 <= A < B");
        o->first = (int)json_integer_value(fa);
        o->last = (int)json_integer_value(fb);
    }
    json_t *js = http_body(rq, "samples");
    if (js) {
        json_int_t v = json_integer_value(js);
        if (v < 8 || v > SAMPLES_MAX)
            return http_error_field(rq, 422, "invalid_field", "samples",
                                    "'samples' must be between 8 and %d", SAMPLES_MAX);
        o->samples = (int)v;
    }
    json_t *jsc = http_body(rq, "scale");
    if (jsc) {
        double v = json_number_value(jsc);
        if (!(v > 0) || v > 1e6)
            return http_error_field(rq, 422, "invalid_field", "scale",
                                    "'scale' must be a positive number up to 1e6");
        o->scale = v;
    }
    o->units = json_string_value(http_body(rq, "units"));
    if (o->units && http_check_string(rq, "units", o->units, 1, 32) != 0)
        return rq->status;
    return 0;
}

int http_h_design_bvh(struct http_request *rq)
{
    struct store_project p;
    const char *name;
    if (http_design_new_in(rq, &p, &name) != 0)
        return rq->status;
    struct lk_bvh_import_options opt;
    const char *names[CHAIN_MAX];
    if (import_options(rq, &opt, names) != 0)
        return rq->status;
    opt.name = name;
    json_t *jb = http_body(rq, "bvh");
    const char *bvh = json_string_value(jb);
    size_t len = json_string_length(jb);

    struct lk_bvh b;
    struct lk_error err;
    lk_error_clear(&err);
    int rc = lk_bvh_parse(bvh, len, &b, &err);
    if (rc == LK_ENOMEM)
        return http_internal(rq, "bvh parse");
    if (rc != 0)
        return http_error_field(rq, 422, "invalid_bvh", "bvh", "%s",
                                err.text[0] ? err.text : lk_strerror(rc));
    struct lk_assembly a;
    struct lk_bvh_import_report rep;
    rc = lk_bvh_import(&b, &opt, &a, &rep, &err);
    int frames = b.n_frames;
    lk_bvh_release(&b);
    if (rc == LK_ENOMEM)
        return http_internal(rq, "bvh import");
    if (rc != 0) {
        /* The importer names the command line's options; here they are fields. */
        const char *msg = err.text[0] ? err.text : lk_strerror(rc);
        if (strncmp(msg, "--", 2) == 0 && strstr(msg, ": "))
            msg = strstr(msg, ": ") + 2;
        return http_error_field(rq, 422,
                                rc == LK_ENOTFOUND ? "unknown_joint"
                                : rc == LK_ERANGE  ? "invalid_field"
                                                   : "invalid_bvh",
                                rc == LK_ENOTFOUND ? "chain"
                                : rc == LK_ERANGE  ? "frames"
                                                   : "bvh",
                                "%s", msg);
    }

    json_t *extra = json_pack("{s:{s:i, s:[i,i], s:i, s:b, s:s, s:f, s:f, s:i}}", "bvh",
                              "frames", frames, "cycle", rep.first, rep.last, "period",
                              rep.period, "auto_cycle", rep.auto_cycle, "plane",
                              PLANES[opt.plane], "out_of_plane", rep.out_of_plane,
                              "loop_mismatch", rep.loop_mismatch, "samples", a.samples);
    return http_design_create_from(rq, &p, name, &a, extra);
}
