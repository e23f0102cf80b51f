/*
 * The route table of linkaged (http_routes.h): every endpoint with its method, path
 * pattern, handler, body limit, authentication and body shape; the matcher; the table's
 * self-check; and the OpenAPI 3.1 document, generated from the table so that the two
 * cannot disagree, with the handler that serves it (the one handler that reads the
 * table, so it lives beside it).
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "http/handlers.h"
#include "http/http_routes.h"

/* ------------------------------------------------------------------------------------ */
/* Body shapes                                                                          */
/* ------------------------------------------------------------------------------------ */

#define SCHEMA(ident, title, ...)                                                        \
    static const struct http_field ident##_fields[] = {__VA_ARGS__};                     \
    static const struct http_schema ident = {                                            \
        title, ident##_fields, (int)(sizeof ident##_fields / sizeof ident##_fields[0])}

SCHEMA(http_s_signup, "SignUp", {"email", HTTP_F_STRING, 1, "email address, unique"},
       {"password", HTTP_F_STRING, 1, "at least 8 and at most 1024 bytes"},
       {"name", HTTP_F_STRING, 1, "display name, 1 to 200 bytes"});
SCHEMA(http_s_signin, "SignIn", {"email", HTTP_F_STRING, 1, "email address"},
       {"password", HTTP_F_STRING, 1, "password"});
SCHEMA(http_s_token_create, "TokenCreate",
       {"name", HTTP_F_STRING, 1, "what the token is for"},
       {"expires_in_days", HTTP_F_INT, 0, "1 to 365, default 90"});
SCHEMA(http_s_team_create, "TeamCreate", {"name", HTTP_F_STRING, 1, "team name"});
SCHEMA(http_s_member_add, "MemberAdd",
       {"email", HTTP_F_STRING, 1, "an existing user's email"},
       {"role", HTTP_F_STRING, 1, "owner, editor or viewer"});
SCHEMA(http_s_member_update, "MemberUpdate",
       {"role", HTTP_F_STRING, 1, "owner, editor or viewer"});
SCHEMA(http_s_project_create, "ProjectCreate",
       {"name", HTTP_F_STRING, 1, "project name"});
SCHEMA(http_s_project_update, "ProjectUpdate",
       {"name", HTTP_F_STRING, 1, "new project name"});
SCHEMA(http_s_design_create, "DesignCreate", {"name", HTTP_F_STRING, 1, "design name"},
       {"assembly", HTTP_F_OBJECT, 1,
        "a linkage-assembly document (FORMAT.md), the input"});
SCHEMA(http_s_checkout, "Checkout",
       {"version", HTTP_F_INT, 0, "the design version this is based on (or If-Match)"},
       {"step", HTTP_F_ID, 1, "the step to make current"});
SCHEMA(http_s_candidates, "CandidateSearch",
       {"motor", HTTP_F_STRING, 1, "motor to replace"},
       {"a", HTTP_F_STRING, 0, "first component of the new link's pins"},
       {"b", HTTP_F_STRING, 0, "second component"},
       {"count", HTTP_F_INT, 0, "candidates wanted"},
       {"seed", HTTP_F_INT, 0, "search seed"});
SCHEMA(http_s_commit, "StepCommit",
       {"version", HTTP_F_INT, 0, "the design version this is based on (or If-Match)"},
       {"candidate", HTTP_F_INT, 0, "index into the last search on the current step"},
       {"auxiliary", HTTP_F_OBJECT, 0, "an auxiliary link to add"});
SCHEMA(http_s_optimize, "Optimize", {"evals", HTTP_F_INT, 1, "evaluation budget"},
       {"seed", HTTP_F_INT, 1, "optimizer seed"},
       {"priority", HTTP_F_INT, 0, "higher first"},
       {"not_before", HTTP_F_STRING, 0,
        "ISO 8601 time before which the job does not start"});
SCHEMA(http_s_job_progress, "JobProgress",
       {"lease", HTTP_F_INT, 1, "the lease token from the job spec (fencing)"},
       {"progress", HTTP_F_OBJECT, 1,
        "generation, evaluations, best, mean, sigma, marker_rms, sigma_min_min, terms"},
       {"checkpoint", HTTP_F_STRING, 1, "the optimizer state after it, base64"});
SCHEMA(http_s_job_result, "JobResult",
       {"lease", HTTP_F_INT, 1, "the lease token from the job spec (fencing)"},
       {"assembly", HTTP_F_OBJECT, 0, "the optimized linkage-assembly document"},
       {"summary", HTTP_F_OBJECT, 0, "terms before and after, evaluations, seed, stop"},
       {"progress", HTTP_F_OBJECT, 0, "the final progress"},
       {"error", HTTP_F_STRING, 0, "why the run failed (instead of an assembly)"});

SCHEMA(http_s_design_shape, "DesignShape",
       {"version", HTTP_F_INT, 0, "the design version this is based on (or If-Match)"},
       {"tension", HTTP_F_NUMBER, 0, "tension of every link, 0 (straight) to 100, default 1"},
       {"links", HTTP_F_OBJECT, 0, "per-link tensions {\"component id\": tension}"});
SCHEMA(http_s_design_bvh, "DesignFromBvh", {"name", HTTP_F_STRING, 1, "design name"},
       {"bvh", HTTP_F_STRING, 1, "the BVH file's text (HIERARCHY and MOTION)"},
       {"chain", HTTP_F_ARRAY, 1, "joint names, proximal first; J:end for an End Site"},
       {"plane", HTTP_F_STRING, 0, "sagittal, frontal, transverse or auto (default)"},
       {"frames", HTTP_F_ARRAY, 0, "[A, B]: the cycle's frames (0-based); default: found"},
       {"samples", HTTP_F_INT, 0, "samples per cycle, 8 to 2000, default 100"},
       {"scale", HTTP_F_NUMBER, 0, "length factor, default 1 (BVH units)"},
       {"units", HTTP_F_STRING, 0, "the document's units, such as \"cm\""});
SCHEMA(http_s_character, "CharacterMotion",
       {"character", HTTP_F_OBJECT, 1,
        "a linkage-character document (docs/CHARACTER.md) with inline assemblies"});

/* ------------------------------------------------------------------------------------ */
/* The table                                                                            */
/* ------------------------------------------------------------------------------------ */

#define KIB            1024
#define SMALL          (4 * KIB)
#define ASSEMBLY_LIMIT (4 * 1024 * KIB)

const struct http_route http_routes[] = {
    /* Service. */
    {HTTP_GET, "/healthz", http_h_healthz, 0, HTTP_AUTH_NONE, NULL,
     "Liveness and database check", "service", 200, "503"},
    {HTTP_GET, "/metrics", http_h_metrics, 0, HTTP_AUTH_NONE, NULL,
     "Prometheus metrics (text format)", "service", 200, ""},
    {HTTP_GET, "/api/openapi.json", http_h_openapi, 0, HTTP_AUTH_NONE, NULL,
     "This OpenAPI document", "service", 200, ""},

    /* Accounts. */
    {HTTP_POST, "/api/v1/users", http_h_user_create, SMALL, HTTP_AUTH_NONE,
     &http_s_signup, "Sign up", "accounts", 201, "409,422"},
    {HTTP_POST, "/api/v1/sessions", http_h_session_create, SMALL, HTTP_AUTH_NONE,
     &http_s_signin, "Sign in: a session token, also set as an HttpOnly cookie",
     "accounts", 200, "401,429"},
    {HTTP_DELETE, "/api/v1/sessions/current", http_h_session_delete, 0, HTTP_AUTH_USER,
     NULL, "Sign out: revoke the session used", "accounts", 204, "400"},
    {HTTP_GET, "/api/v1/me", http_h_me, 0, HTTP_AUTH_USER, NULL, "The signed-in user",
     "accounts", 200, ""},
    {HTTP_POST, "/api/v1/tokens", http_h_token_create, SMALL, HTTP_AUTH_USER,
     &http_s_token_create, "Create an API token (the secret is returned once)",
     "accounts", 201, "422"},
    {HTTP_GET, "/api/v1/tokens", http_h_token_list, 0, HTTP_AUTH_USER, NULL,
     "List live API tokens", "accounts", 200, ""},
    {HTTP_DELETE, "/api/v1/tokens/{token}", http_h_token_delete, 0, HTTP_AUTH_USER, NULL,
     "Revoke an API token", "accounts", 204, "404"},

    /* Teams and projects. */
    {HTTP_POST, "/api/v1/teams", http_h_team_create, SMALL, HTTP_AUTH_USER,
     &http_s_team_create, "Create a team (the caller becomes its owner)", "teams", 201,
     "422"},
    {HTTP_GET, "/api/v1/teams", http_h_team_list, 0, HTTP_AUTH_USER, NULL,
     "Teams the caller belongs to", "teams", 200, ""},
    {HTTP_GET, "/api/v1/teams/{team}", http_h_team_get, 0, HTTP_AUTH_USER, NULL,
     "A team with its members", "teams", 200, "404"},
    {HTTP_POST, "/api/v1/teams/{team}/members", http_h_member_add, SMALL, HTTP_AUTH_USER,
     &http_s_member_add, "Add a member (owner)", "teams", 201, "403,404,409,422"},
    {HTTP_PATCH, "/api/v1/teams/{team}/members/{user}", http_h_member_update, SMALL,
     HTTP_AUTH_USER, &http_s_member_update, "Change a member's role (owner)", "teams",
     200, "403,404,409,422"},
    {HTTP_DELETE, "/api/v1/teams/{team}/members/{user}", http_h_member_delete, 0,
     HTTP_AUTH_USER, NULL, "Remove a member (owner, or a member leaving)", "teams", 204,
     "403,404,409"},
    {HTTP_POST, "/api/v1/teams/{team}/projects", http_h_project_create, SMALL,
     HTTP_AUTH_USER, &http_s_project_create, "Create a project (editor)", "projects", 201,
     "403,404,422"},
    {HTTP_GET, "/api/v1/teams/{team}/projects", http_h_project_list, 0, HTTP_AUTH_USER,
     NULL, "A team's projects", "projects", 200, "404"},
    {HTTP_GET, "/api/v1/projects/{project}", http_h_project_get, 0, HTTP_AUTH_USER, NULL,
     "A project", "projects", 200, "404"},
    {HTTP_PATCH, "/api/v1/projects/{project}", http_h_project_update, SMALL,
     HTTP_AUTH_USER, &http_s_project_update, "Rename a project (editor)", "projects", 200,
     "403,404,422"},
    {HTTP_DELETE, "/api/v1/projects/{project}", http_h_project_delete, 0, HTTP_AUTH_USER,
     NULL, "Delete a project and its designs (owner)", "projects", 204, "403,404"},

    /* Designs. */
    {HTTP_POST, "/api/v1/projects/{project}/designs", http_h_design_create,
     ASSEMBLY_LIMIT, HTTP_AUTH_USER, &http_s_design_create,
     "Create a design from an input assembly (editor)", "designs", 201, "403,404,422"},
    {HTTP_GET, "/api/v1/projects/{project}/designs", http_h_design_list, 0,
     HTTP_AUTH_USER, NULL, "A project's designs", "designs", 200, "404"},
    {HTTP_GET, "/api/v1/designs/{design}", http_h_design_get, 0, HTTP_AUTH_USER, NULL,
     "A design: current step, its assembly, version, remaining motors", "designs", 200,
     "404"},
    {HTTP_GET, "/api/v1/designs/{design}/motion", http_h_design_motion, 0, HTTP_AUTH_USER,
     NULL, "Simulate the current step (linkage-motion document)", "designs", 200,
     "404,422"},
    {HTTP_GET, "/api/v1/designs/{design}/steps", http_h_design_steps, 0, HTTP_AUTH_USER,
     NULL, "The step tree", "designs", 200, "404"},
    {HTTP_POST, "/api/v1/designs/{design}/checkout", http_h_design_checkout, SMALL,
     HTTP_AUTH_USER, &http_s_checkout,
     "Move the current step: undo, redo, branch (editor)", "designs", 200,
     "403,404,409,428"},
    {HTTP_GET, "/api/v1/designs/{design}/export", http_h_design_export, 0, HTTP_AUTH_USER,
     NULL, "The current step as a file (?format=json)", "designs", 200, "404"},
    {HTTP_POST, "/api/v1/designs/{design}/candidates", http_h_design_candidates, SMALL,
     HTTP_AUTH_USER, &http_s_candidates, "Search replacement links for a motor (editor)",
     "designs", 200, "403,404,422,429"},
    {HTTP_POST, "/api/v1/designs/{design}/steps", http_h_design_commit, 64 * KIB,
     HTTP_AUTH_USER, &http_s_commit, "Commit a candidate or an auxiliary link (editor)",
     "designs", 201, "403,404,409,422,428"},

    {HTTP_POST, "/api/v1/designs/{design}/shape", http_h_design_shape, SMALL,
     HTTP_AUTH_USER, &http_s_design_shape,
     "Shape the links of the current step as curves: a new step (editor)", "designs", 201,
     "403,404,409,422,428"},
    {HTTP_POST, "/api/v1/projects/{project}/designs/bvh", http_h_design_bvh,
     16 * 1024 * KIB, HTTP_AUTH_USER, &http_s_design_bvh,
     "Create a design from a BVH motion-capture chain (editor)", "designs", 201,
     "403,404,422"},

    /* Multi-plane characters. */
    {HTTP_POST, "/api/v1/characters/motion", http_h_character_motion, ASSEMBLY_LIMIT * 4,
     HTTP_AUTH_USER, &http_s_character,
     "Simulate a multi-plane character in 3D (linkages inline; nothing is stored)",
     "characters", 200, "422"},

    /* Jobs: server/jobs runs them. */
    {HTTP_POST, "/api/v1/designs/{design}/optimize", http_h_optimize, SMALL,
     HTTP_AUTH_USER, &http_s_optimize,
     "Queue a global optimization of the current step (editor)", "jobs", 202,
     "403,404,409,422"},
    {HTTP_GET, "/api/v1/jobs", http_h_job_list, 0, HTTP_AUTH_USER, NULL,
     "Jobs of the caller's teams (?design= to filter)", "jobs", 200, ""},
    {HTTP_GET, "/api/v1/jobs/{job}", http_h_job_get, 0, HTTP_AUTH_USER, NULL, "A job",
     "jobs", 200, "404"},
    {HTTP_GET, "/api/v1/jobs/{job}/events", http_h_job_events, 0, HTTP_AUTH_USER, NULL,
     "A job's progress as Server-Sent Events", "jobs", 200, "404"},
    {HTTP_POST, "/api/v1/jobs/{job}/cancel", http_h_job_cancel, 0, HTTP_AUTH_USER, NULL,
     "Cancel a job (editor)", "jobs", 200, "403,404,409"},
    {HTTP_POST, "/api/v1/jobs/{job}/pause", http_h_job_pause, 0, HTTP_AUTH_USER, NULL,
     "Pause a job after its current generation (editor)", "jobs", 200, "403,404,409"},
    {HTTP_POST, "/api/v1/jobs/{job}/resume", http_h_job_resume, 0, HTTP_AUTH_USER, NULL,
     "Resume a paused job from its checkpoint (editor)", "jobs", 200, "403,404,409"},

    /* Job-run: a Slurm batch run with its job's token (Authorization: Bearer lkj_...). */
    {HTTP_GET, "/api/v1/jobs/{job}/spec", http_h_job_spec, 0, HTTP_AUTH_JOB, NULL,
     "A running job's spec for its batch run: assembly, evals, seed, lease, checkpoint "
     "(job-run token)",
     "job-run", 200, "401,409"},
    {HTTP_POST, "/api/v1/jobs/{job}/progress", http_h_job_progress, ASSEMBLY_LIMIT,
     HTTP_AUTH_JOB, &http_s_job_progress,
     "A generation's progress and checkpoint, fenced by the lease; answers whether to "
     "stop (job-run token)",
     "job-run", 200, "401,409,422"},
    {HTTP_POST, "/api/v1/jobs/{job}/result", http_h_job_result, ASSEMBLY_LIMIT,
     HTTP_AUTH_JOB, &http_s_job_result,
     "The batch run's result (a new optimize step) or its failure, fenced by the lease "
     "(job-run token)",
     "job-run", 200, "401,409,422"},
};

const int http_n_routes = (int)(sizeof http_routes / sizeof http_routes[0]);

/* ------------------------------------------------------------------------------------ */
/* Matching                                                                             */
/* ------------------------------------------------------------------------------------ */

#define MAX_SEGMENTS 12

/*
 * Match the split path `segs` against `pattern`. On a match, fills the parameters and
 * returns 1.
 */
static int match_pattern(const char *pattern, char **segs, int ns,
                         char names[HTTP_MAX_PARAMS][24], char *vals[HTTP_MAX_PARAMS],
                         int *nparams)
{
    const char *p = pattern + 1;
    int np = 0;
    for (int i = 0; i < ns; i++) {
        const char *end = strchr(p, '/');
        size_t len = end ? (size_t)(end - p) : strlen(p);
        if (len >= 2 && p[0] == '{' && p[len - 1] == '}') {
            if (segs[i][0] == '\0' || np >= HTTP_MAX_PARAMS || len - 2 >= 24)
                return 0;
            memcpy(names[np], p + 1, len - 2);
            names[np][len - 2] = '\0';
            vals[np++] = segs[i];
        } else if (strlen(segs[i]) != len || memcmp(segs[i], p, len) != 0) {
            return 0;
        }
        if (i == ns - 1)
            return end == NULL ? (*nparams = np, 1) : 0;
        if (!end)
            return 0;
        p = end + 1;
    }
    return 0;
}

int http_route_match(const char *method, const char *path, char *buf, size_t bufn,
                     char names[HTTP_MAX_PARAMS][24], char *vals[HTTP_MAX_PARAMS],
                     int *nparams, unsigned *allow)
{
    *allow = 0;
    *nparams = 0;
    size_t n = strlen(path);
    if (path[0] != '/' || n + 1 > bufn)
        return -1;
    memcpy(buf, path, n + 1);
    char *segs[MAX_SEGMENTS];
    int ns = 0;
    segs[ns++] = buf + 1;
    for (char *p = buf + 1; *p; p++)
        if (*p == '/') {
            if (ns == MAX_SEGMENTS)
                return -1;
            *p = '\0';
            segs[ns++] = p + 1;
        }
    unsigned m = (unsigned)http_method_parse(method);
    for (int i = 0; i < http_n_routes; i++) {
        char nm[HTTP_MAX_PARAMS][24];
        char *vs[HTTP_MAX_PARAMS];
        int np = 0;
        if (!match_pattern(http_routes[i].pattern, segs, ns, nm, vs, &np))
            continue;
        if ((unsigned)http_routes[i].method == m) {
            memcpy(names, nm, sizeof nm);
            memcpy(vals, vs, sizeof vs);
            *nparams = np;
            return i;
        }
        *allow |= (unsigned)http_routes[i].method;
    }
    return *allow ? -2 : -1;
}

/* ------------------------------------------------------------------------------------ */
/* Self-check                                                                           */
/* ------------------------------------------------------------------------------------ */

int http_routes_check(char *err, size_t errn)
{
    for (int i = 0; i < http_n_routes; i++) {
        const struct http_route *r = &http_routes[i];
        if (!r->pattern || r->pattern[0] != '/' || !r->handler || !r->summary ||
            !r->tag || !r->errors || r->success < 200 || r->success > 299) {
            snprintf(err, errn, "route %d (%s) is incomplete", i, r->pattern);
            return -1;
        }
        if ((r->body != NULL) != (r->body_limit > 0)) {
            snprintf(err, errn, "route %s %s: a body limit needs a body shape and back",
                     http_method_name(r->method), r->pattern);
            return -1;
        }
        int depth = 0;
        for (const char *p = r->pattern; *p; p++) {
            if (*p == '{')
                depth++;
            else if (*p == '}')
                depth--;
            if (depth < 0 || depth > 1) {
                snprintf(err, errn, "route %s: unbalanced braces", r->pattern);
                return -1;
            }
        }
        for (int j = 0; j < i; j++)
            if (http_routes[j].method == r->method &&
                strcmp(http_routes[j].pattern, r->pattern) == 0) {
                snprintf(err, errn, "route %s %s is declared twice",
                         http_method_name(r->method), r->pattern);
                return -1;
            }
        /* The route must be reachable with its own pattern as the path. */
        char buf[512], names[HTTP_MAX_PARAMS][24];
        char *vals[HTTP_MAX_PARAMS];
        int np;
        unsigned allow;
        if (http_route_match(http_method_name(r->method), r->pattern, buf, sizeof buf,
                             names, vals, &np, &allow) != i) {
            snprintf(err, errn, "route %s %s is shadowed by an earlier one",
                     http_method_name(r->method), r->pattern);
            return -1;
        }
    }
    return 0;
}

/* ------------------------------------------------------------------------------------ */
/* OpenAPI                                                                              */
/* ------------------------------------------------------------------------------------ */

static json_t *field_schema(const struct http_field *f)
{
    json_t *s;
    switch (f->type) {
    case HTTP_F_STRING:
        s = json_pack("{s:s}", "type", "string");
        break;
    case HTTP_F_ID:
        s = json_pack("{s:s, s:s}", "type", "string", "pattern", "^[1-9][0-9]{0,18}$");
        break;
    case HTTP_F_INT:
        s = json_pack("{s:s}", "type", "integer");
        break;
    case HTTP_F_NUMBER:
        s = json_pack("{s:s}", "type", "number");
        break;
    case HTTP_F_BOOL:
        s = json_pack("{s:s}", "type", "boolean");
        break;
    case HTTP_F_ARRAY:
        s = json_pack("{s:s}", "type", "array");
        break;
    default:
        s = json_pack("{s:s}", "type", "object");
        break;
    }
    if (s && f->doc)
        json_object_set_new(s, "description", json_string(f->doc));
    return s;
}

static json_t *schema_json(const struct http_schema *sc)
{
    json_t *props = json_object(), *req = json_array();
    for (int i = 0; i < sc->n; i++) {
        json_object_set_new(props, sc->fields[i].name, field_schema(&sc->fields[i]));
        if (sc->fields[i].required)
            json_array_append_new(req, json_string(sc->fields[i].name));
    }
    return json_pack("{s:s, s:o, s:o, s:b}", "type", "object", "properties", props,
                     "required", req, "additionalProperties", 0);
}

static const char *reason(int status)
{
    switch (status) {
    case 200:
        return "OK";
    case 201:
        return "Created";
    case 202:
        return "Accepted";
    case 204:
        return "No Content";
    case 400:
        return "Malformed request (error names the field)";
    case 401:
        return "Not signed in";
    case 403:
        return "Role too low, or cross-site request";
    case 404:
        return "No such object, or not visible to the caller";
    case 405:
        return "Method not allowed";
    case 409:
        return "Conflict (stale version: the body holds the current state)";
    case 413:
        return "Body over the endpoint's limit";
    case 415:
        return "Body is not JSON";
    case 422:
        return "Invalid field value (error names the field)";
    case 429:
        return "Rate limited";
    case 501:
        return "Not implemented yet";
    case 503:
        return "Unavailable";
    default:
        return "Response";
    }
}

static void add_response(json_t *responses, int status, int is_error)
{
    char key[8];
    snprintf(key, sizeof key, "%d", status);
    if (json_object_get(responses, key))
        return;
    json_t *r = json_pack("{s:s}", "description", reason(status));
    if (is_error)
        json_object_set_new(r, "content",
                            json_pack("{s:{s:{s:s}}}", "application/json", "schema",
                                      "$ref", "#/components/schemas/Error"));
    else if (status != 204)
        json_object_set_new(
            r, "content",
            json_pack("{s:{s:{s:s}}}", "application/json", "schema", "type", "object"));
    json_object_set_new(responses, key, r);
}

/* "post_api_v1_teams_team_members" */
static void operation_id(const struct http_route *r, char *buf, size_t n)
{
    size_t k = (size_t)snprintf(buf, n, "%s", http_method_name(r->method));
    for (size_t i = 0; i < k; i++)
        buf[i] = (char)(buf[i] | 0x20);
    for (const char *p = r->pattern; *p && k + 1 < n; p++) {
        char c = *p;
        if (c == '{' || c == '}')
            continue;
        if (c == '/' || c == '.' || c == '-')
            c = '_';
        if (c == '_' && k > 0 && buf[k - 1] == '_')
            continue;
        buf[k++] = c;
    }
    buf[k] = '\0';
}

json_t *http_openapi(void)
{
    json_t *paths = json_object(), *schemas = json_object();
    json_object_set_new(
        schemas, "Error",
        json_pack("{s:s, s:[s], s:{s:{s:s, s:[s,s], s:{s:{s:s}, s:{s:s}, s:{s:s}}}}}",
                  "type", "object", "required", "error", "properties", "error", "type",
                  "object", "required", "code", "message", "properties", "code", "type",
                  "string", "message", "type", "string", "field", "type", "string"));
    for (int i = 0; i < http_n_routes; i++) {
        const struct http_route *r = &http_routes[i];
        json_t *item = json_object_get(paths, r->pattern);
        if (!item) {
            item = json_object();
            json_object_set_new(paths, r->pattern, item);
        }
        char opid[128], method[8];
        operation_id(r, opid, sizeof opid);
        snprintf(method, sizeof method, "%s", http_method_name(r->method));
        for (char *c = method; *c; c++)
            *c = (char)(*c | 0x20);
        json_t *op = json_pack("{s:s, s:s, s:[s]}", "operationId", opid, "summary",
                               r->summary, "tags", r->tag);
        json_t *params = json_array();
        for (const char *p = strchr(r->pattern, '{'); p; p = strchr(p + 1, '{')) {
            const char *e = strchr(p, '}');
            json_array_append_new(params,
                                  json_pack("{s:s%, s:s, s:b, s:{s:s}}", "name", p + 1,
                                            (size_t)(e - p - 1), "in", "path", "required",
                                            1, "schema", "type", "string"));
        }
        if (strcmp(r->pattern, "/api/v1/designs/{design}/export") == 0)
            json_array_append_new(params, json_pack("{s:s, s:s, s:{s:s, s:[s]}}", "name",
                                                    "format", "in", "query", "schema",
                                                    "type", "string", "enum", "json"));
        if (json_array_size(params))
            json_object_set_new(op, "parameters", params);
        else
            json_decref(params);
        if (r->body) {
            json_object_set_new(schemas, r->body->name, schema_json(r->body));
            char ref[96];
            snprintf(ref, sizeof ref, "#/components/schemas/%s", r->body->name);
            json_object_set_new(op, "requestBody",
                                json_pack("{s:b, s:{s:{s:{s:s}}}}", "required", 1,
                                          "content", "application/json", "schema", "$ref",
                                          ref));
        }
        if (r->auth == HTTP_AUTH_USER)
            json_object_set_new(op, "security",
                                json_pack("[{s:[]}, {s:[]}]", "bearer", "cookie"));
        else if (r->auth == HTTP_AUTH_JOB)
            json_object_set_new(op, "security", json_pack("[{s:[]}]", "bearer"));
        json_t *responses = json_object();
        add_response(responses, r->success, 0);
        if (r->body) {
            add_response(responses, 400, 1);
            add_response(responses, 413, 1);
            add_response(responses, 415, 1);
        }
        if (r->auth != HTTP_AUTH_NONE)
            add_response(responses, 401, 1);
        for (const char *p = r->errors; *p;) {
            int st = atoi(p);
            if (st >= 400)
                add_response(responses, st, 1);
            const char *c = strchr(p, ',');
            if (!c)
                break;
            p = c + 1;
        }
        json_object_set_new(op, "responses", responses);
        json_object_set_new(item, method, op);
    }
    return json_pack(
        "{s:s, s:{s:s, s:s, s:s}, s:o, s:{s:o, s:{s:{s:s, s:s}, s:{s:s, s:s, s:s}}}}",
        "openapi", "3.1.0", "info", "title", "Linkage Studio design service", "version",
        "1", "description",
        "JSON everywhere; errors are {\"error\":{\"code\",\"message\",\"field\"?}}. "
        "Ids are strings. Cookie-authenticated writes need the X-Requested-With header.",
        "paths", paths, "components", "schemas", schemas, "securitySchemes", "bearer",
        "type", "http", "scheme", "bearer", "cookie", "type", "apiKey", "in", "cookie",
        "name", "lk_session");
}

int http_h_openapi(struct http_request *rq)
{
    return http_json(rq, 200, http_openapi());
}
