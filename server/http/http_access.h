/*
 * Authorization in linkaged (http_access.c): what a caller may see and change, for every
 * handler. Outside the caller's teams an object does not exist (the loaders answer 404,
 * as for an unknown id); members read; changes need a role (http_require_role(), 403);
 * and a write authenticated by the session cookie must come from the service's own
 * pages (http_csrf_check(), 403). Who the caller is, authentication, comes first
 * (http_authenticate(), http_job_token_check()).
 *
 * Each function returns 0 when the request may go on, otherwise the status of the
 * error it has answered.
 *
 * Thread-safety: as every handler, on the libmicrohttpd thread serving the request.
 */
#ifndef LK_HTTP_ACCESS_H
#define LK_HTTP_ACCESS_H

#include "http/http_request.h"
#include "store/store.h"

/* Cross-site request protection for cookie-authenticated writes (403 "csrf"). */
int http_csrf_check(struct http_request *rq);

/* 0 when the caller's role `have` is at least `need`, else 403 "forbidden". */
int http_require_role(struct http_request *rq, enum store_role have,
                      enum store_role need);

/* Answer 403 "forbidden": the caller's role is below `need` ("editor", "owner"). */
int http_forbidden(struct http_request *rq, const char *need);

/* The object named by the path parameter of its kind ({team}, {project}, {design},
 * {job}) as the caller sees it, with the caller's role: 0, or 404 / 500 answered. */
int http_team_load(struct http_request *rq, struct store_team *t);
int http_project_load(struct http_request *rq, struct store_project *p);
int http_design_load(struct http_request *rq, struct store_design *d);
int http_job_load(struct http_request *rq, struct store_job *j);

#endif
