/*
 * Optimization jobs over HTTP. Not wired yet: every route answers 501 after the checks
 * that will stay (authentication, the body shape, and for a design its access and role),
 * so that the authorization matrix already holds.
 *
 * TODO(lead): wire these to server/jobs once include/lk/cmaes.h and the runner land:
 *  - POST /designs/{design}/optimize: editor; validate evals (> 0, capped), seed,
 *    priority, not_before (ISO 8601); insert a jobs row (team, user, design, current
 *    step, state 'queued') and job_pool_wake(); answer 202 {"job":{...}}.
 *  - GET /jobs: jobs of the caller's teams (join members); GET /jobs/{job}: 404 unless a
 *    member of the job's team; {"job":{"id","design","state","progress","result_step"?}}.
 *  - GET /jobs/{job}/events: Server-Sent Events from the persisted progress
 *    (MHD_create_response_from_callback, polling the row or a job_pool notification).
 *  - POST /jobs/{job}/cancel: editor; set cancel_requested, or state 'cancelled' when
 *    still queued.
 */
#include "http/handlers.h"
#include "store/store.h"

static int not_yet(struct http_request *rq)
{
    return http_error(rq, 501, "not_implemented",
                      "optimization jobs are not available yet in this build");
}

int http_h_optimize(struct http_request *rq)
{
    int64_t id;
    if (http_param_id(rq, "design", "design", &id) != 0)
        return rq->status;
    struct store_design d;
    int rc = store_design_get(id, rq->user_id, &d);
    if (rc == STORE_NOTFOUND)
        return http_error(rq, 404, "not_found", "design '%lld' not found", (long long)id);
    if (rc != STORE_OK)
        return http_internal(rq, "design get");
    if (d.role < STORE_EDITOR)
        return http_forbidden(rq, "editor");
    return not_yet(rq);
}

int http_h_job_list(struct http_request *rq)
{
    return not_yet(rq);
}

int http_h_job_get(struct http_request *rq)
{
    return not_yet(rq);
}

int http_h_job_events(struct http_request *rq)
{
    return not_yet(rq);
}

int http_h_job_cancel(struct http_request *rq)
{
    return not_yet(rq);
}
