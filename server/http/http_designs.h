/*
 * What the design handlers of http_designs.c share with the finishing routes: loading a
 * design with access checks, the version a change is based on, the design answer (200/201
 * with ETag) and the 409 answer. And the handlers of those routes, http_shape.c (shaped
 * links) and http_bvh.c (a design from a BVH upload).
 *
 * Thread-safety: as every handler, on the libmicrohttpd thread serving the request.
 */
#ifndef LK_HTTP_DESIGNS_H
#define LK_HTTP_DESIGNS_H

#include "http/http.h"
#include "lk/assembly.h"
#include "store/store.h"

/* The design named by the path's {design} into `d`: 0, or the 400/404/500 answered. */
int http_design_load(struct http_request *rq, struct store_design *d);

/* The version a change is based on ("version" member or If-Match): 0 or the status
 * answered (428, 400). */
int http_design_base_version(struct http_request *rq, int64_t *out);

/* Answer `status` with the design, its current step's assembly and an ETag. */
int http_design_answer(struct http_request *rq, int status, const struct store_design *d);

/* Answer 409 stale_version with the design as it is now. */
int http_design_stale(struct http_request *rq, const struct store_design *d,
                      int64_t version);

/*
 * Create design `name` in project `p` from assembly `a` (released here) with its summary
 * (counts, plus the members of `summary_extra`, stolen, may be NULL) and answer 201.
 */
int http_design_create_from(struct http_request *rq, const struct store_project *p,
                            const char *name, struct lk_assembly *a, json_t *summary_extra);

/* The ids of the joint motors of `a` as JSON array text (caller frees), or NULL. */
char *http_design_joint_motors(const struct lk_assembly *a);

/*
 * http_shape.c: POST /api/v1/designs/{design}/shape (body "DesignShape": version?,
 * tension?, links?). http_bvh.c: POST /api/v1/projects/{project}/designs/bvh (body
 * "DesignFromBvh": name, bvh, chain, plane?, frames?, samples?, scale?, units?). The
 * route table declares the bodies; these prototypes belong in handlers.h with the others
 * once it lists the routes.
 */
int http_h_design_shape(struct http_request *rq);
int http_h_design_bvh(struct http_request *rq);

#endif
