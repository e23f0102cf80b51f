/*
 * The request handlers the route table (http_routes.c) points at, one group per file,
 * and what those files export besides: the authentication the server loop runs before a
 * handler, static files, and the setup of the areas that keep state.
 *
 * A handler takes the request after routing, authentication, the CSRF check and the body
 * shape check, and returns the status it answered with. Handlers use the request API
 * (http_request.h), authorization (http_access.h) and the store and core; none calls
 * the loop or the route table.
 *
 * Thread-safety: on the libmicrohttpd thread serving the request.
 */
#ifndef LK_HTTP_HANDLERS_H
#define LK_HTTP_HANDLERS_H

#include <stddef.h>

#include "http/http_request.h"

/* http_service.c */
int http_h_healthz(struct http_request *rq);
int http_h_metrics(struct http_request *rq);

/* http_routes.c: the OpenAPI document of the table itself. */
int http_h_openapi(struct http_request *rq);

/* http_auth.c */
int http_h_user_create(struct http_request *rq);
int http_h_session_create(struct http_request *rq);
int http_h_session_delete(struct http_request *rq);
int http_h_me(struct http_request *rq);
int http_h_token_create(struct http_request *rq);
int http_h_token_list(struct http_request *rq);
int http_h_token_delete(struct http_request *rq);

/* http_teams.c */
int http_h_team_create(struct http_request *rq);
int http_h_team_list(struct http_request *rq);
int http_h_team_get(struct http_request *rq);
int http_h_member_add(struct http_request *rq);
int http_h_member_update(struct http_request *rq);
int http_h_member_delete(struct http_request *rq);
int http_h_project_create(struct http_request *rq);
int http_h_project_list(struct http_request *rq);
int http_h_project_get(struct http_request *rq);
int http_h_project_update(struct http_request *rq);
int http_h_project_delete(struct http_request *rq);

/* http_designs.c: design CRUD */
int http_h_design_create(struct http_request *rq);
int http_h_design_list(struct http_request *rq);
int http_h_design_get(struct http_request *rq);
/* http_design_motion.c: the simulation of the current step, cached */
int http_h_design_motion(struct http_request *rq);
/* http_design_steps.c: the step tree and moving the current step */
int http_h_design_steps(struct http_request *rq);
int http_h_design_checkout(struct http_request *rq);
/* http_design_export.c */
int http_h_design_export(struct http_request *rq);
/* http_design_candidates.c */
int http_h_design_candidates(struct http_request *rq);
/* http_design_commit.c */
int http_h_design_commit(struct http_request *rq);
/* http_shape.c: POST /api/v1/designs/{design}/shape */
int http_h_design_shape(struct http_request *rq);
/* http_bvh.c: POST /api/v1/projects/{project}/designs/bvh */
int http_h_design_bvh(struct http_request *rq);

/* http_character.c */
int http_h_character_motion(struct http_request *rq);

/* http_jobs.c */
int http_h_optimize(struct http_request *rq);
int http_h_job_list(struct http_request *rq);
int http_h_job_get(struct http_request *rq);
int http_h_job_events(struct http_request *rq);
int http_h_job_cancel(struct http_request *rq);
int http_h_job_pause(struct http_request *rq);
int http_h_job_resume(struct http_request *rq);
/* The job-run routes of a Slurm batch run (job-run token, not user credentials). */
int http_h_job_spec(struct http_request *rq);
int http_h_job_progress(struct http_request *rq);
int http_h_job_result(struct http_request *rq);

/* ------------------------------------------------------------------------------------ */
/* Authentication, run by the server loop before the body is read                       */
/* ------------------------------------------------------------------------------------ */

/* Authenticate `rq` from its cookie or Authorization header (http_auth.c). 0, or the
 * status (401, 500) after answering. */
int http_authenticate(struct http_request *rq);

/* Check a job-run route's token (http_jobs.c): 0, or the status after answering. */
int http_job_token_check(struct http_request *rq);

/* Lower-cased copy of `in` into `out` (size `n`) if it looks like an email address.
 * 0 or -1 (http_auth.c). */
int http_normalise_email(const char *in, char *out, size_t n);
/* The body's "email" member so normalised into `out`: 0, or 422 answered. */
int http_body_email(struct http_request *rq, char *out, size_t n);

/* ------------------------------------------------------------------------------------ */
/* Static files (http_static.c)                                                         */
/* ------------------------------------------------------------------------------------ */

/* Serve a static file for GET `rq` from the web directory. */
int http_static(struct http_request *rq);
int http_static_init(const char *dir);
void http_static_release(void);

/* ------------------------------------------------------------------------------------ */
/* Area setup                                                                           */
/* ------------------------------------------------------------------------------------ */

/* Password hashing limits and sign-in rate limiting; a non-zero `secure_cookie` marks the
 * session cookie Secure, for a daemon behind a TLS proxy (http_auth.c). */
int http_auth_init(int max_hashes, int secure_cookie);
void http_auth_release(void);

/* Free what the design routes keep between requests: the motion cache
 * (http_design_motion.c). */
void http_designs_release(void);

#endif
