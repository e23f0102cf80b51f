/*
 * Optimization jobs over HTTP: queue a CMA-ES run of a design's current step, list and
 * read jobs (members of the job's team only; others get 404), follow progress as
 * Server-Sent Events, cancel, pause and resume. The runner is server/jobs/job.c.
 *
 * The job-run routes (spec, progress, result) serve the Slurm executor's batch runs
 * (server/jobs/slurm.c, `linkage job-run`): they take no user credentials but the job-run
 * token the daemon made for the job's current lease (Authorization: Bearer lkj_...),
 * looked up by its SHA-256, and any other token, job or lease gets 401. Progress and
 * result are fenced by the lease token in the body, exactly like the local workers'
 * writes; the checkpoint travels as base64.
 *
 * Server-Sent Events: each response carries the job's current progress as one event
 * (id: the generation) and ends at once with `retry: 1000`, so the browser's EventSource
 * reconnects every second sending Last-Event-ID; an unchanged generation gets a comment
 * only. No request ever holds a server thread while it waits, and a client that goes
 * away costs nothing. A finished job ends with an `end` event.
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "http/handlers.h"
#include "http/http_access.h"
#include "http/http_log.h"
#include "jobs/job.h"
#include "lk/io.h"
#include "lk/log.h"
#include "lk/optimize.h"
#include "store/store.h"

#define MAX_EVALS 10000000
#define MAX_CHECKPOINT (64u << 20)

/* "2026-12-13T22:00:00Z" (or with an offset +HH:MM) to unix time; -1 when malformed. */
static int64_t parse_iso8601(const char *s)
{
    struct tm tm;
    memset(&tm, 0, sizeof tm);
    char tail[16] = "";
    int n = sscanf(s, "%4d-%2d-%2dT%2d:%2d:%2d%15s", &tm.tm_year, &tm.tm_mon, &tm.tm_mday,
                   &tm.tm_hour, &tm.tm_min, &tm.tm_sec, tail);
    if (n < 6 || tm.tm_mon < 1 || tm.tm_mon > 12 || tm.tm_mday < 1 || tm.tm_mday > 31 ||
        tm.tm_hour > 23 || tm.tm_min > 59 || tm.tm_sec > 60)
        return -1;
    tm.tm_year -= 1900;
    tm.tm_mon -= 1;
    int64_t t = (int64_t)timegm(&tm);
    const char *z = tail;
    if (*z == '.') /* fractional seconds */
        for (z++; *z >= '0' && *z <= '9'; z++)
            ;
    if (strcmp(z, "Z") == 0 || *z == '\0')
        return t;
    int hh, mm;
    if ((z[0] == '+' || z[0] == '-') && sscanf(z + 1, "%2d:%2d", &hh, &mm) == 2 &&
        strlen(z) == 6)
        return t - (z[0] == '+' ? 1 : -1) * (hh * 3600 + mm * 60);
    return -1;
}

/* An optional time: ISO 8601 text, or null when 0. */
static json_t *time_or_null(int64_t t)
{
    return t ? http_time_json(t) : json_null();
}

static json_t *job_json(const struct store_job *j)
{
    json_t *prog = json_loads(j->progress ? j->progress : "{}", 0, NULL);
    json_t *slurm = NULL;
    if (j->slurm_job)
        slurm = json_pack("{s:o, s:s, s:I}", "job", http_id_json(j->slurm_job), "state",
                          j->slurm_state, "failures", (json_int_t)j->slurm_failures);
    return json_pack(
        "{s:o, s:o, s:o, s:o, s:o, s:s, s:I, s:I, s:I, s:o, s:o, s:o*, s:o*, s:b, s:b, "
        "s:o, s:o, s:o, s:o*}",
        "id", http_id_json(j->id), "design", http_id_json(j->design_id), "step",
        http_id_json(j->step_id), "team", http_id_json(j->team_id), "user",
        http_id_json(j->user_id), "state", j->state, "priority", (json_int_t)j->priority,
        "evals", (json_int_t)j->evals, "seed", (json_int_t)j->seed, "not_before",
        time_or_null(j->not_before), "progress", prog ? prog : json_object(),
        "result_step", j->result_step ? http_id_json(j->result_step) : NULL, "error",
        j->error ? json_string(j->error) : NULL, "cancel_requested", j->cancel_requested,
        "pause_requested", j->pause_requested, "created_at",
        http_time_json(j->created_at), "started_at", time_or_null(j->started_at),
        "finished_at", time_or_null(j->finished_at), "slurm", slurm);
}

int http_h_optimize(struct http_request *rq)
{
    struct store_design d;
    if (http_design_load(rq, &d) != 0 || http_require_role(rq, d.role, STORE_EDITOR) != 0)
        return rq->status;
    json_int_t evals = json_integer_value(http_body(rq, "evals"));
    json_int_t seed = json_integer_value(http_body(rq, "seed"));
    json_t *pr = http_body(rq, "priority"), *nb = http_body(rq, "not_before");
    json_int_t priority = pr ? json_integer_value(pr) : 0;
    if (evals < 1 || evals > MAX_EVALS)
        return http_error_field(rq, 422, "invalid_field", "evals",
                                "evals must be from 1 to %d", MAX_EVALS);
    if (seed < 0 || seed > 0x7fffffff)
        return http_error_field(rq, 422, "invalid_field", "seed",
                                "seed must be from 0 to 2147483647");
    if (priority < -100 || priority > 100)
        return http_error_field(rq, 422, "invalid_field", "priority",
                                "priority must be from -100 to 100");
    int64_t not_before = 0;
    if (nb) {
        not_before = parse_iso8601(json_string_value(nb));
        if (not_before < 0)
            return http_error_field(rq, 422, "invalid_field", "not_before",
                                    "not_before must be an ISO 8601 time such as "
                                    "2026-12-14T02:00:00Z");
    }
    /* The step must have something to optimize: pins added by topology design. */
    struct store_step st;
    int rc = store_step_get(d.id, d.current_step, 1, &st);
    if (rc != STORE_OK)
        return http_internal(rq, "step get");
    struct lk_assembly a;
    struct lk_error err;
    struct lk_design_space sp;
    int space = -1;
    if (st.assembly &&
        (space = lk_io_read_assembly(st.assembly, strlen(st.assembly), &a, &err)) == 0) {
        space = lk_design_space_init(&sp, &a, 0, &err);
        if (space == 0)
            lk_design_space_release(&sp);
        lk_assembly_release(&a);
    }
    store_step_release(&st);
    if (space == LK_ENOMEM)
        return http_internal(rq, "design space");
    if (space != 0)
        return http_error(rq, 409, "nothing_to_optimize",
                          "the current step has no links added by topology design yet: "
                          "replace a motor first");
    struct store_job j;
    rc = store_job_create(d.team_id, rq->user_id, d.id, d.current_step, priority, not_before,
                          evals, seed, NULL, &j);
    if (rc != STORE_OK)
        return http_internal(rq, "job create");
    job_wake();
    char loc[64];
    snprintf(loc, sizeof loc, "/api/v1/jobs/%lld", (long long)j.id);
    http_add_header(rq, "Location", loc);
    json_t *body = json_pack("{s:o}", "job", job_json(&j));
    store_job_release(&j);
    return http_json(rq, 202, body);
}

static int add_job(void *ctx, const struct store_job *j)
{
    return json_array_append_new(ctx, job_json(j));
}

int http_h_job_list(struct http_request *rq)
{
    int64_t design = 0;
    const char *q = http_query(rq, "design");
    if (q && http_parse_id(q, &design) != 0)
        return http_error_field(rq, 400, "invalid_query", "design",
                                "design must be a design id");
    json_t *list = json_array();
    int rc = store_job_list(rq->user_id, design, add_job, list);
    return http_list(rq, "jobs", list, rc, "job list");
}

int http_h_job_get(struct http_request *rq)
{
    struct store_job j;
    if (http_job_load(rq, &j) != 0)
        return rq->status;
    json_t *body = json_pack("{s:o}", "job", job_json(&j));
    store_job_release(&j);
    return http_json(rq, 200, body);
}

int http_h_job_events(struct http_request *rq)
{
    struct store_job j;
    if (http_job_load(rq, &j) != 0)
        return rq->status;
    const char *last = http_header(rq, "Last-Event-ID");
    json_t *prog = json_loads(j.progress ? j.progress : "{}", 0, NULL);
    long long gen = (long long)json_integer_value(json_object_get(prog, "generation"));
    json_decref(prog);
    int terminal = strcmp(j.state, "done") == 0 || strcmp(j.state, "failed") == 0 ||
                   strcmp(j.state, "cancelled") == 0;
    char id[32];
    snprintf(id, sizeof id, "%lld", gen);
    json_t *ev = job_json(&j);
    char *data = json_dumps(ev, JSON_COMPACT);
    json_decref(ev);
    store_job_release(&j);
    if (!data)
        return http_internal(rq, "job events");
    size_t cap = strlen(data) * 2 + 256;
    char *out = malloc(cap);
    if (!out) {
        free(data);
        return http_internal(rq, "job events");
    }
    int n;
    if (terminal)
        n = snprintf(out, cap, "retry: 1000\nid: %s\nevent: end\ndata: %s\n\n", id, data);
    else if (last && strcmp(last, id) == 0)
        n = snprintf(out, cap, "retry: 1000\n: no new generation\n\n");
    else
        n = snprintf(out, cap, "retry: 1000\nid: %s\nevent: progress\ndata: %s\n\n", id, data);
    free(data);
    int status = http_text(rq, 200, "text/event-stream", out, (size_t)n);
    free(out);
    return status;
}

static int request(struct http_request *rq, enum store_job_request what)
{
    struct store_job j;
    if (http_job_load(rq, &j) != 0)
        return rq->status;
    int64_t id = j.id;
    enum store_role role = (enum store_role)j.role;
    store_job_release(&j);
    if (http_require_role(rq, role, STORE_EDITOR) != 0)
        return rq->status;
    int rc = store_job_request(id, what);
    if (rc == STORE_CONFLICT)
        return http_error(rq, 409, "job_finished", "job '%lld' has already finished",
                          (long long)id);
    if (rc != STORE_OK)
        return http_internal(rq, "job request");
    if (what == STORE_JOB_RESUME)
        job_wake();
    if (store_job_get(id, rq->user_id, 0, &j) != STORE_OK)
        return http_internal(rq, "job get");
    json_t *body = json_pack("{s:o}", "job", job_json(&j));
    store_job_release(&j);
    return http_json(rq, 200, body);
}

int http_h_job_cancel(struct http_request *rq)
{
    return request(rq, STORE_JOB_CANCEL);
}

int http_h_job_pause(struct http_request *rq)
{
    return request(rq, STORE_JOB_PAUSE);
}

int http_h_job_resume(struct http_request *rq)
{
    return request(rq, STORE_JOB_RESUME);
}

/* ------------------------------------------------------------------------------------ */
/* The job-run routes: a Slurm batch run and its job                                     */
/* ------------------------------------------------------------------------------------ */


/*
 * Authenticate a batch run: the job-run token of job {job}'s current lease. Loads the job
 * (with its checkpoint when `with_checkpoint`). 0, or the 401/500 already answered; an
 * unknown job answers 401 like a wrong token.
 */
static int runner_auth(struct http_request *rq, int with_checkpoint, struct store_job *j)
{
    memset(j, 0, sizeof *j);
    const char *authz = http_header(rq, "Authorization");
    const char *tok = authz && strncasecmp(authz, "Bearer ", 7) == 0 ? authz + 7 : NULL;
    while (tok && *tok == ' ')
        tok++;
    int64_t id;
    const char *param = http_param(rq, "job");
    if (!tok || strncmp(tok, "lkj_", 4) != 0 || strlen(tok) > 128 || !param ||
        http_parse_id(param, &id) != 0) {
        http_add_header(rq, "WWW-Authenticate", "Bearer realm=\"linkaged job-run\"");
        return http_error(rq, 401, "invalid_token",
                          "the job-run routes take the job's own token (Authorization: "
                          "Bearer lkj_...)");
    }
    uint8_t h[32];
    store_sha256(tok, strlen(tok), h);
    int rc = store_job_runner_get(id, h, with_checkpoint, j);
    if (rc == STORE_NOTFOUND) {
        http_add_header(rq, "WWW-Authenticate", "Bearer realm=\"linkaged job-run\"");
        return http_error(rq, 401, "invalid_token",
                          "the token is not that of this job's current run (revoked when "
                          "the run ends)");
    }
    if (rc != STORE_OK)
        return http_internal(rq, "job runner get");
    return 0;
}

int http_job_token_check(struct http_request *rq)
{
    struct store_job j;
    int rc = runner_auth(rq, 0, &j);
    store_job_release(&j);
    return rc;
}

int http_h_job_spec(struct http_request *rq)
{
    struct store_job j;
    if (runner_auth(rq, 1, &j) != 0)
        return rq->status;
    struct store_step st;
    int rc = store_step_get(j.design_id, j.step_id, 1, &st);
    json_t *a = rc == STORE_OK && st.assembly ? json_loads(st.assembly, 0, NULL) : NULL;
    char *ck = j.checkpoint ? lk_io_base64_encode(j.checkpoint, j.checkpoint_len) : NULL;
    json_t *prog = json_loads(j.progress ? j.progress : "{}", 0, NULL);
    if (rc == STORE_OK)
        store_step_release(&st);
    if (!a || (j.checkpoint && !ck)) {
        json_decref(a);
        json_decref(prog);
        free(ck);
        store_job_release(&j);
        return rc == STORE_NOTFOUND ? http_error(rq, 409, "step_gone",
                                                 "the job's design step no longer exists")
                                    : http_internal(rq, "job spec");
    }
    json_t *body = json_pack(
        "{s:o, s:I, s:o, s:o, s:I, s:I, s:o, s:o, s:o}", "job", http_id_json(j.id),
        "lease", (json_int_t)j.lease_token, "design", http_id_json(j.design_id), "step",
        http_id_json(j.step_id), "evals", (json_int_t)j.evals, "seed",
        (json_int_t)j.seed, "assembly", a, "checkpoint",
        ck ? json_string(ck) : json_null(), "progress", prog ? prog : json_object());
    free(ck);
    store_job_release(&j);
    return http_json(rq, 200, body);
}

int http_h_job_progress(struct http_request *rq)
{
    struct store_job j;
    if (runner_auth(rq, 0, &j) != 0)
        return rq->status;
    int64_t id = j.id;
    char *previous = j.progress ? strdup(j.progress) : NULL;
    int lost = j.progress && !previous; /* out of memory: the history would restart */
    store_job_release(&j);
    if (lost)
        return http_internal(rq, "job progress");
    json_int_t lease = json_integer_value(http_body(rq, "lease"));
    const char *ck = json_string_value(http_body(rq, "checkpoint"));
    unsigned char *blob = NULL;
    size_t n = 0;
    int dec = strlen(ck) > MAX_CHECKPOINT / 3 * 4 ? -1 : lk_io_base64_decode(ck, &blob, &n);
    if (dec == LK_ENOMEM) {
        free(previous);
        return http_internal(rq, "job progress checkpoint");
    }
    if (dec != 0) {
        free(previous);
        return http_error_field(rq, 422, "invalid_field", "checkpoint",
                                "checkpoint must be base64 with padding");
    }
    char *text = job_progress_text(http_body(rq, "progress"), previous);
    free(previous);
    int cancel = 0, pause = 0;
    /* An empty checkpoint keeps the previous one. */
    int rc = text && !http_json_incomplete()
                 ? store_job_progress(id, lease, text, n ? blob : NULL, n, (int64_t)time(NULL),
                                      JOB_LEASE_S, &cancel, &pause)
                 : STORE_ERROR;
    free(text);
    free(blob);
    if (rc == STORE_CONFLICT)
        return http_error(rq, 409, "lease_lost",
                          "lease %lld of job '%lld' is no longer current: stop",
                          (long long)lease, (long long)id);
    if (rc != STORE_OK)
        return http_internal(rq, "job progress");
    const char *stop = cancel ? "cancel" : pause ? "pause" : NULL;
    return http_json(rq, 200,
                     json_pack("{s:b, s:o}", "continue", !stop, "stop",
                               stop ? json_string(stop) : json_null()));
}

int http_h_job_result(struct http_request *rq)
{
    struct store_job j;
    if (runner_auth(rq, 0, &j) != 0)
        return rq->status;
    int64_t id = j.id, slurm = j.slurm_job;
    store_job_release(&j);
    json_int_t lease = json_integer_value(http_body(rq, "lease"));
    json_t *asm_ = http_body(rq, "assembly"), *sum = http_body(rq, "summary");
    const char *error = json_string_value(http_body(rq, "error"));
    if ((asm_ != NULL) == (error != NULL))
        return http_error_field(rq, 422, "invalid_field", asm_ ? "error" : "assembly",
                                "a result has either an assembly or an error");
    if (error && http_check_string(rq, "error", error, 1, 2000) != 0)
        return rq->status;
    char *text = NULL, *stext = NULL;
    int rc;
    if (asm_) {
        /* Checked, and stored as the local workers write it. */
        struct lk_assembly a;
        struct lk_error err;
        rc = lk_io_assembly_from_json(asm_, &a, &err);
        if (rc == LK_ENOMEM)
            return http_internal(rq, "job result read");
        if (rc != 0)
            return http_error_field(rq, 422, "invalid_assembly", "assembly", "%s: %s",
                                    err.path, err.text);
        text = lk_io_write_assembly(&a);
        lk_assembly_release(&a);
        if (!text)
            return http_internal(rq, "job result");
        /* The summary as the local executor writes it, with where it ran. */
        json_t *s = sum ? json_deep_copy(sum) : json_object();
        json_object_set_new(s, "kind", json_string("optimize"));
        json_object_set_new(s, "job", json_integer(id));
        json_object_set_new(s, "executor", json_string("slurm"));
        if (slurm)
            json_object_set_new(s, "slurm_job", json_integer(slurm));
        stext = json_dumps(s, JSON_COMPACT | JSON_PRESERVE_ORDER);
        json_decref(s);
        if (!stext) {
            free(text);
            return http_internal(rq, "job result");
        }
    }
    char *ptext = NULL;
    json_t *prog = http_body(rq, "progress");
    if (prog)
        ptext = json_dumps(prog, JSON_COMPACT);
    if ((prog && !ptext) || http_json_incomplete()) {
        free(text);
        free(stext);
        free(ptext);
        return http_internal(rq, "job result");
    }
    int64_t step = 0;
    rc = store_job_finish(id, lease, asm_ ? "done" : "failed", ptext, error, text,
                          asm_ ? "[]" : NULL, stext, &step);
    free(text);
    free(stext);
    free(ptext);
    if (rc == STORE_CONFLICT)
        return http_error(rq, 409, "lease_lost",
                          "lease %lld of job '%lld' is no longer current: the result is "
                          "not wanted",
                          (long long)lease, (long long)id);
    if (rc != STORE_OK)
        return http_internal(rq, "job result");
    lk_log(LK_LOG_INFO, "http", "job %lld %s by its batch run (Slurm job %lld)",
           (long long)id, asm_ ? "done" : "failed", (long long)slurm);
    job_wake();
    json_t *body = json_pack("{s:o, s:s, s:o}", "job", http_id_json(id), "state",
                             asm_ ? "done" : "failed", "result_step",
                             step ? http_id_json(step) : json_null());
    return http_json(rq, 200, body);
}
