/*
 * What the handlers of a design's routes share (http_designs.c): the design answer
 * (200/201 with ETag) and the 409 answer, the version a change is based on, the current
 * step's assembly, a new design or a new step from an assembly, and the component a
 * body member names. The handlers are split by subsystem: design CRUD (http_designs.c),
 * the motion and its cache (http_design_motion.c), the step tree and checkout
 * (http_design_steps.c), export (http_design_export.c), candidate search
 * (http_design_candidates.c), commits (http_design_commit.c), shaped links
 * (http_shape.c) and BVH uploads (http_bvh.c). Loading a design as the caller sees it
 * is authorization's (http_design_load(), http_access.h).
 *
 * Concurrency: every change names the design version it was based on (the "version"
 * field or If-Match); the store compares it in the same UPDATE that bumps it, so of two
 * clients on one version one wins and the other gets 409 with the current design.
 *
 * Thread-safety: as every handler, on the libmicrohttpd thread serving the request.
 */
#ifndef LK_HTTP_DESIGNS_H
#define LK_HTTP_DESIGNS_H

#include "http/http_request.h"
#include "lk/assembly.h"
#include "store/store.h"

/* The version a change is based on ("version" member or If-Match): 0 or the status
 * answered (428, 400). */
int http_design_base_version(struct http_request *rq, int64_t *out);

/* Answer `status` with the design, its current step's assembly and an ETag. */
int http_design_answer(struct http_request *rq, int status, const struct store_design *d);

/* Answer 409 stale_version with the design as it is now. */
int http_design_stale(struct http_request *rq, const struct store_design *d,
                      int64_t version);

/* The design's version as its ETag header ("5"). */
void http_design_etag(struct http_request *rq, int64_t version);

/* The current step's assembly of `d` into uninitialised `a`: 0, or the 500 answered. */
int http_design_current(struct http_request *rq, const struct store_design *d,
                        struct lk_assembly *a);

/* The project {project} a new design goes in, the caller an editor there, and the
 * design's name (the body's "name", borrowed): 0, or 404 / 403 / 422 answered. */
int http_design_new_in(struct http_request *rq, struct store_project *p,
                       const char **name);

/*
 * Create design `name` in project `p` from assembly `a` (released here) with its summary
 * (counts, plus the members of `summary_extra`, stolen, may be NULL) and answer 201.
 */
int http_design_create_from(struct http_request *rq, const struct store_project *p,
                            const char *name, struct lk_assembly *a, json_t *summary_extra);

/*
 * Add a step of `kind` ("candidate", "upload"...) holding `a` (borrowed) with `summary`
 * (stolen) on top of `d`'s current step, based on `version`, and answer 201 with the
 * design; 409 when `version` is stale, 500 when out of memory or the store fails. `d`
 * is updated.
 */
int http_design_add_step(struct http_request *rq, struct store_design *d, int64_t version,
                         const char *kind, const struct lk_assembly *a, json_t *summary);

/* The ids of the joint motors of `a` as JSON array text (caller frees), or NULL. */
char *http_design_joint_motors(const struct lk_assembly *a);

/* The component `id` of `a` that body member `field` names (`id` NULL: absent, -1).
 * 0, or 422 answered naming `field`. */
int http_design_component(struct http_request *rq, const struct lk_assembly *a,
                          const char *field, const char *id, int *out);

#endif
