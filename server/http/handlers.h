/*
 * The request handlers the route table (http_routes.c) points at, one group per file.
 * Each takes the request after routing, authentication, the CSRF check and the body shape
 * check, and returns the status it answered with.
 */
#ifndef LK_HTTP_HANDLERS_H
#define LK_HTTP_HANDLERS_H

#include "http/http.h"

/* http_service.c */
int http_h_healthz(struct http_request *rq);
int http_h_metrics(struct http_request *rq);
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

/* http_designs.c */
int http_h_design_create(struct http_request *rq);
int http_h_design_list(struct http_request *rq);
int http_h_design_get(struct http_request *rq);
int http_h_design_motion(struct http_request *rq);
int http_h_design_steps(struct http_request *rq);
int http_h_design_checkout(struct http_request *rq);
int http_h_design_export(struct http_request *rq);
int http_h_design_candidates(struct http_request *rq);
int http_h_design_commit(struct http_request *rq);

/* http_shape.c, http_bvh.c */
int http_h_design_shape(struct http_request *rq);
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

/* Request body shapes (http_routes.c), shared by validation and the OpenAPI document. */
extern const struct http_schema http_s_signup, http_s_signin, http_s_token_create,
    http_s_team_create, http_s_member_add, http_s_member_update, http_s_project_create,
    http_s_project_update, http_s_design_create, http_s_checkout, http_s_candidates,
    http_s_commit, http_s_optimize, http_s_job_progress, http_s_job_result, http_s_character,
    http_s_design_shape, http_s_design_bvh;

#endif
