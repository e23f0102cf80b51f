/*
 * `linkage job-run`: one optimization job of the design service, run where a batch
 * scheduler put it (the daemon's Slurm executor submits it; server/jobs/slurm.c). It
 * fetches the job's spec from the daemon's API with the token made for the job's current
 * lease, runs CMA-ES exactly as the daemon's own workers do (lk_optrun, resumed from the
 * job's checkpoint), posts the progress and the checkpoint of every generation and then
 * the result. The daemon's answer to each progress post says whether to stop (cancel,
 * pause, or the lease went to another run).
 *
 * HTTP goes through libcurl (plain HTTP/1.1, no proxy: the API is reached on loopback or
 * a cluster-internal network), one connection kept open for the whole run. A request
 * that cannot connect, or gets a 5xx, is retried with backoff for --retry-for seconds
 * (the daemon may be restarting); 4xx answers are final.
 */
#include <curl/curl.h>
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "cli/cli.h"
#include "lk/io.h"
#include "lk/optrun.h"

#define CONNECT_TIMEOUT_MS 10000
#define IO_TIMEOUT_S       120 /* an answer that stalls this long is given up */
#define REPLY_CAP          (256u << 20)

static const char *const cmd = "job-run";

/* ---------------------------------------------------------------- HTTP client */

struct api {
    CURL *curl;
    struct curl_slist *get_headers, *post_headers;
    char base[1024];   /* "http://host:port/prefix", without a trailing '/' */
    char hosthdr[300]; /* "host:port", for messages */
    char errbuf[CURL_ERROR_SIZE];
};

struct reply {
    int status;
    char *body; /* NUL-terminated; owned */
    size_t len;
    FILE *sink; /* open_memstream() over body and len while the answer comes */
    int too_large;
};

/*
 * Check "http://host[:port][/prefix]" (host may be "[v6]"; no user, query or fragment)
 * and keep it in `u` as the base of every request. 0 or -1.
 */
static int parse_url(const char *s, struct api *u)
{
    CURLU *h = curl_url();
    char *scheme = NULL, *host = NULL, *port = NULL, *path = NULL, *user = NULL;
    char *query = NULL, *fragment = NULL;
    long p = 0;
    size_t auth = strcspn(s + 7, "/"); /* host[:port]; curl takes "host:" for port 80 */
    int ok = h && strncmp(s, "http://", 7) == 0 && auth > 0 && s[7 + auth - 1] != ':' &&
             curl_url_set(h, CURLUPART_URL, s, 0) == CURLUE_OK &&
             curl_url_get(h, CURLUPART_SCHEME, &scheme, 0) == CURLUE_OK &&
             strcmp(scheme, "http") == 0 &&
             curl_url_get(h, CURLUPART_HOST, &host, 0) == CURLUE_OK && *host &&
             curl_url_get(h, CURLUPART_PORT, &port, CURLU_DEFAULT_PORT) == CURLUE_OK &&
             lk_opts_long(port, 1, 65535, &p) == 0 &&
             curl_url_get(h, CURLUPART_PATH, &path, 0) == CURLUE_OK &&
             curl_url_get(h, CURLUPART_USER, &user, 0) == CURLUE_NO_USER &&
             curl_url_get(h, CURLUPART_QUERY, &query, 0) == CURLUE_NO_QUERY &&
             curl_url_get(h, CURLUPART_FRAGMENT, &fragment, 0) == CURLUE_NO_FRAGMENT;
    if (ok) {
        size_t n = strlen(path);
        while (n > 0 && path[n - 1] == '/')
            path[--n] = '\0';
        snprintf(u->hosthdr, sizeof u->hosthdr, "%s:%ld", host, p);
        ok = snprintf(u->base, sizeof u->base, "http://%s%s", u->hosthdr, path) <
             (int)sizeof u->base;
    }
    curl_free(scheme);
    curl_free(host);
    curl_free(port);
    curl_free(path);
    curl_free(user);
    curl_free(query);
    curl_free(fragment);
    curl_url_cleanup(h);
    return ok ? 0 : -1;
}

/* libcurl's write callback: the answer so far, up to REPLY_CAP bytes. */
static size_t on_data(char *data, size_t size, size_t n, void *ctx)
{
    struct reply *r = ctx;
    size_t k = size * n;
    long at = ftell(r->sink);
    if (at < 0 || (size_t)at + k > REPLY_CAP) {
        r->too_large = at >= 0;
        return 0; /* CURLE_WRITE_ERROR */
    }
    return fwrite(data, 1, k, r->sink);
}

/* The connection to the API for `token`. 0 or -1 (out of memory). */
static int api_open(struct api *u, const char *token)
{
    char auth[160];
    snprintf(auth, sizeof auth, "Authorization: Bearer %s", token);
    u->curl = curl_easy_init();
    struct curl_slist *g = curl_slist_append(NULL, auth);
    u->get_headers = g ? curl_slist_append(g, "Accept: application/json") : NULL;
    struct curl_slist *q = u->get_headers ? curl_slist_append(NULL, auth) : NULL;
    q = q ? curl_slist_append(q, "Accept: application/json") : NULL;
    q = q ? curl_slist_append(q, "Content-Type: application/json") : NULL;
    u->post_headers = q ? curl_slist_append(q, "Expect:") : NULL; /* no 100-continue */
    if (!u->curl || !u->post_headers)
        return -1;
    CURL *c = u->curl;
    curl_easy_setopt(c, CURLOPT_NOSIGNAL, 1L);
    curl_easy_setopt(c, CURLOPT_PROTOCOLS_STR, "http");
    curl_easy_setopt(c, CURLOPT_PROXY, ""); /* not through $http_proxy */
    curl_easy_setopt(c, CURLOPT_HTTP_VERSION, (long)CURL_HTTP_VERSION_1_1);
    curl_easy_setopt(c, CURLOPT_USERAGENT, "linkage-job-run");
    curl_easy_setopt(c, CURLOPT_CONNECTTIMEOUT_MS, (long)CONNECT_TIMEOUT_MS);
    curl_easy_setopt(c, CURLOPT_LOW_SPEED_LIMIT, 1L);
    curl_easy_setopt(c, CURLOPT_LOW_SPEED_TIME, (long)IO_TIMEOUT_S);
    curl_easy_setopt(c, CURLOPT_ERRORBUFFER, u->errbuf);
    curl_easy_setopt(c, CURLOPT_WRITEFUNCTION, on_data);
    return 0;
}

static void api_close(struct api *u)
{
    curl_easy_cleanup(u->curl);
    curl_slist_free_all(u->get_headers);
    curl_slist_free_all(u->post_headers);
}

/*
 * One request: `method` (GET or POST) `u->base``path` with the JSON `body` (NULL: none).
 * 0 with `r` filled (free r->body), or -1 with `err` when it could not be sent or no
 * complete answer came.
 */
static int request(struct api *u, const char *method, const char *path, const char *body,
                   struct reply *r, char *err, size_t errn)
{
    char url[1200];
    memset(r, 0, sizeof *r);
    if (!(r->sink = open_memstream(&r->body, &r->len))) {
        snprintf(err, errn, "out of memory");
        return -1;
    }
    snprintf(url, sizeof url, "%s%s", u->base, path);
    CURL *c = u->curl;
    int post = strcmp(method, "POST") == 0;
    curl_easy_setopt(c, CURLOPT_URL, url);
    curl_easy_setopt(c, CURLOPT_HTTPHEADER, post ? u->post_headers : u->get_headers);
    if (post) {
        curl_easy_setopt(c, CURLOPT_POSTFIELDS, body ? body : "");
        curl_easy_setopt(c, CURLOPT_POSTFIELDSIZE_LARGE,
                         (curl_off_t)(body ? strlen(body) : 0));
    } else {
        curl_easy_setopt(c, CURLOPT_HTTPGET, 1L);
    }
    curl_easy_setopt(c, CURLOPT_WRITEDATA, r);
    u->errbuf[0] = '\0';
    CURLcode rc = curl_easy_perform(c);
    int lost = fclose(r->sink) != 0; /* body and len are final now */
    if (rc != CURLE_OK || lost) {
        if (rc == CURLE_OK)
            snprintf(err, errn, "out of memory");
        else if (r->too_large)
            snprintf(err, errn, "the answer from %s is too large", u->hosthdr);
        else if (u->errbuf[0]) /* curl's own words name the host */
            snprintf(err, errn, "%s", u->errbuf);
        else
            snprintf(err, errn, "%s: %s", u->hosthdr, curl_easy_strerror(rc));
        free(r->body);
        r->body = NULL;
        return -1;
    }
    long status = 0;
    curl_easy_getinfo(c, CURLINFO_RESPONSE_CODE, &status);
    r->status = (int)status;
    return 0;
}

/* ---------------------------------------------------------------- the run */

struct run {
    struct api *api;
    long long job, lease;
    int retry_for;
    const char *stop; /* why the run stopped early: "cancel", "pause", "lost", "api" */
    char why[320];
};

static void msleep(long ms)
{
    struct timespec ts = {ms / 1000, (ms % 1000) * 1000000L};
    while (nanosleep(&ts, &ts) != 0 && errno == EINTR)
        ;
}

/*
 * `method` `path` with `body` (stolen; NULL: none), retrying failed connections and 5xx
 * answers for r->retry_for seconds. 0 with the status and the parsed answer (`*out`,
 * caller decrefs; NULL when not JSON), or -1 when the API stayed out of reach (r->why).
 */
static int call(struct run *r, const char *method, const char *path, json_t *body,
                int *status, json_t **out)
{
    char *text = body ? json_dumps(body, JSON_COMPACT) : NULL;
    json_decref(body);
    *out = NULL;
    if (body && !text) {
        snprintf(r->why, sizeof r->why, "out of memory");
        return -1;
    }
    time_t t0 = time(NULL);
    long wait = 500;
    for (int attempt = 1;; attempt++) {
        struct reply rep;
        char err[256];
        int rc = request(r->api, method, path, text, &rep, err, sizeof err);
        if (rc == 0 && rep.status < 500) {
            *status = rep.status;
            *out = json_loadb(rep.body, rep.len, 0, NULL);
            free(rep.body);
            free(text);
            return 0;
        }
        if (rc == 0) {
            snprintf(err, sizeof err, "%s answered %d", r->api->hosthdr, rep.status);
            free(rep.body);
        }
        if (time(NULL) - t0 >= r->retry_for) {
            snprintf(r->why, sizeof r->why, "%s %s: %s (for %d s, %d attempts)", method,
                     path, err, r->retry_for, attempt);
            free(text);
            return -1;
        }
        if (attempt == 1 || attempt % 10 == 0)
            fprintf(stderr, "linkage job-run: %s %s: %s; retrying\n", method, path, err);
        msleep(wait);
        wait = wait * 2 > 30000 ? 30000 : wait * 2;
    }
}

/* The error message of an API answer, or a stand-in. */
static const char *api_message(json_t *ans)
{
    const char *m =
        json_string_value(json_object_get(json_object_get(ans, "error"), "message"));
    return m ? m : "(no message)";
}

/* After every generation: post progress and checkpoint; stop when told to. */
static int on_progress(void *ctx, const struct lk_optrun_progress *p)
{
    struct run *r = ctx;
    /* No checkpoint this generation: "" keeps the previous one. */
    char *ck = lk_io_base64_encode(p->checkpoint ? p->checkpoint : (const void *)"",
                                   p->checkpoint ? p->checkpoint_len : 0);
    json_t *prog = lk_io_optrun_progress_to_json(p);
    json_t *body = ck && prog
                       ? json_pack("{s:I, s:o, s:s}", "lease", (json_int_t)r->lease,
                                   "progress", prog, "checkpoint", ck)
                       : NULL;
    free(ck);
    if (!body) {
        snprintf(r->why, sizeof r->why, "out of memory");
        r->stop = "api";
        return 1;
    }
    char path[64];
    snprintf(path, sizeof path, "/api/v1/jobs/%lld/progress", r->job);
    int status;
    json_t *ans;
    if (call(r, "POST", path, body, &status, &ans) != 0) {
        r->stop = "api";
        return 1;
    }
    if (status != 200) {
        snprintf(r->why, sizeof r->why, "progress answered %d: %s", status,
                 api_message(ans));
        r->stop = "lost";
    } else {
        const char *stop = json_string_value(json_object_get(ans, "stop"));
        if (stop)
            r->stop = strcmp(stop, "pause") == 0 ? "pause" : "cancel";
    }
    json_decref(ans);
    return r->stop != NULL;
}

/* Post the result (`assembly` and `summary`, stolen) or the `error`. CLI_* exit code. */
static int post_result(struct run *r, json_t *assembly, json_t *summary,
                       const char *error)
{
    json_t *body = json_pack("{s:I}", "lease", (json_int_t)r->lease);
    if (assembly) {
        json_object_set_new(body, "assembly", assembly);
        json_object_set_new(body, "summary", summary ? summary : json_object());
    } else {
        json_object_set_new(body, "error", json_string(error));
    }
    char path[64];
    snprintf(path, sizeof path, "/api/v1/jobs/%lld/result", r->job);
    int status;
    json_t *ans;
    if (call(r, "POST", path, body, &status, &ans) != 0) {
        fprintf(stderr, "linkage job-run: job %lld: cannot post the result: %s\n", r->job,
                r->why);
        return CLI_INTERNAL;
    }
    int rc = CLI_OK;
    if (status != 200) {
        fprintf(stderr, "linkage job-run: job %lld: the result was refused (%d): %s\n",
                r->job, status, api_message(ans));
        rc = status == 409 || status == 401 ? CLI_INVALID : CLI_INTERNAL;
    } else if (!assembly) {
        rc = CLI_INVALID;
    } else {
        fprintf(stderr, "linkage job-run: job %lld done: step %s\n", r->job,
                json_string_value(json_object_get(ans, "result_step")));
    }
    json_decref(ans);
    return rc;
}

static int run(struct api *api, long job, long threads, int retry_for);

static int run_job(int argc, char **argv)
{
    const char *api = NULL, *token = NULL;
    long job_id = 0, threads = 0, retry = 600;
    struct lk_opt opts[] = {
        {"--api", "URL", LK_OPT_STRING, &api, .flags = LK_OPT_REQUIRED,
         .help = "the daemon's API as the compute nodes reach it"},
        {"--job", "ID", LK_OPT_INT, &job_id, .lo = 1, .hi = 0x7fffffffffffffffL,
         .flags = LK_OPT_REQUIRED, .what = "a job id", .help = "the job"},
        {"--token", "T", LK_OPT_STRING, &token,
         .flags = LK_OPT_REQUIRED | LK_OPT_NONEMPTY, .env = "LINKAGE_JOB_TOKEN",
         .help = "its job-run token"},
        {"--threads", "N", LK_OPT_INT, &threads, .lo = 1, .hi = 64,
         .help = "evaluation threads (default SLURM_CPUS_PER_TASK, else 1); the result "
                 "does not depend on it"},
        {"--retry-for", "S", LK_OPT_INT, &retry, .lo = 0, .hi = 86400,
         .what = "seconds (0 to 86400)",
         .help =
             "keep retrying an unreachable API (or a 5xx) for S seconds (default 600)"},
        LK_OPT_END};
    int rc;
    if (cli_parse(cmd, opts, argc, argv, &rc))
        return rc;
    if (strlen(token) > 128 ||
        strspn(token, "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz"
                      "0123456789-_") != strlen(token))
        return cli_fail(cmd, "--token: not a job-run token");
    if (curl_global_init(CURL_GLOBAL_DEFAULT) != CURLE_OK) {
        fprintf(stderr, "linkage job-run: cannot start libcurl\n");
        return CLI_INTERNAL;
    }
    struct api conn = {0};
    if (parse_url(api, &conn) != 0) {
        rc = cli_fail(cmd, "--api: '%s' is not an http://host[:port][/prefix] URL", api);
    } else if (api_open(&conn, token) != 0) {
        fprintf(stderr, "linkage job-run: out of memory\n");
        rc = CLI_INTERNAL;
    } else {
        rc = run(&conn, job_id, threads, (int)retry);
    }
    api_close(&conn);
    curl_global_cleanup();
    return rc;
}

/* Job `job` through the API `api`, with `threads` (0: as Slurm gave). A CLI_* code. */
static int run(struct api *api, long job, long threads, int retry_for)
{
    struct run r = {.api = api, .job = job, .retry_for = retry_for};
    if (!threads) {
        const char *c = getenv("SLURM_CPUS_PER_TASK");
        if (!c || lk_opts_long(c, 1, 1L << 20, &threads))
            threads = 1;
        if (threads > 64)
            threads = 64; /* lk_optrun's limit */
    }

    /* The spec: the step's assembly, the budget, the seed, the lease, the checkpoint. */
    char path[64];
    snprintf(path, sizeof path, "/api/v1/jobs/%ld/spec", job);
    int status;
    json_t *spec;
    if (call(&r, "GET", path, NULL, &status, &spec) != 0) {
        fprintf(stderr, "linkage job-run: job %ld: %s\n", job, r.why);
        return CLI_INTERNAL;
    }
    if (status != 200) {
        fprintf(stderr, "linkage job-run: job %ld: the spec was refused (%d): %s\n", job,
                status, api_message(spec));
        json_decref(spec);
        return CLI_INVALID;
    }
    json_int_t lease = 0, evals = 0, seed = 0;
    json_t *doc = NULL, *ckj = NULL, *prog = NULL;
    if (json_unpack(spec, "{s:I, s:I, s:I, s:o, s:o, s?o}", "lease", &lease, "evals",
                    &evals, "seed", &seed, "assembly", &doc, "checkpoint", &ckj,
                    "progress", &prog) != 0 ||
        !json_is_object(doc) || evals < 1) {
        json_decref(spec);
        fprintf(stderr, "linkage job-run: job %ld: the spec is malformed\n", job);
        return CLI_INTERNAL;
    }
    r.lease = (long long)lease;
    unsigned char *resume = NULL;
    size_t resume_len = 0;
    if (json_is_string(ckj) &&
        lk_io_base64_decode(json_string_value(ckj), &resume, &resume_len)) {
        json_decref(spec);
        fprintf(stderr, "linkage job-run: job %ld: the checkpoint is not base64\n", job);
        return CLI_INTERNAL;
    }
    long long from = (long long)json_integer_value(json_object_get(prog, "generation"));
    struct lk_assembly a;
    struct lk_error err;
    int rc = lk_io_assembly_from_json(doc, &a, &err);
    json_decref(spec);
    if (rc != 0) {
        char msg[320];
        snprintf(msg, sizeof msg, "the step's assembly does not read: %s: %s", err.path,
                 err.text);
        free(resume);
        return post_result(&r, NULL, NULL, msg);
    }
    fprintf(stderr,
            "linkage job-run: job %ld (lease %lld): %lld evaluations, seed %lld, %ld "
            "threads, %s\n",
            job, r.lease, (long long)evals, (long long)seed, threads,
            resume ? "resuming from its checkpoint" : "from the start");
    if (resume)
        fprintf(stderr, "linkage job-run: job %ld resumes after generation %lld\n", job,
                from);

    /* The run, as the daemon's workers do it (server/jobs/job.c). */
    struct lk_optrun_options opt;
    lk_optrun_defaults(&opt);
    opt.evals = (long long)evals;
    opt.seed = (uint64_t)seed;
    opt.threads = (int)threads; /* the result does not depend on it */
    opt.progress = on_progress;
    opt.ctx = &r;
    opt.resume = resume;
    opt.resume_len = resume_len;
    struct lk_optrun_result res;
    rc = lk_optrun(&a, NULL, &opt, &res, &err);
    free(resume);
    lk_assembly_release(&a);
    if (rc != 0)
        return post_result(&r, NULL, NULL, err.text[0] ? err.text : lk_strerror(rc));
    if (r.stop) {
        lk_optrun_result_release(&res);
        if (strcmp(r.stop, "api") == 0) {
            fprintf(stderr, "linkage job-run: job %ld: %s\n", job, r.why);
            return CLI_INTERNAL;
        }
        if (strcmp(r.stop, "lost") == 0) {
            fprintf(stderr, "linkage job-run: job %ld: stopping: %s\n", job, r.why);
            return CLI_INVALID;
        }
        fprintf(stderr, "linkage job-run: job %ld: stopping on request (%s)\n", job,
                r.stop);
        return CLI_OK;
    }
    json_t *out = lk_io_assembly_to_json(&res.assembly);
    json_t *sum = lk_io_optrun_summary_to_json(&res, job, (long long)seed);
    lk_optrun_result_release(&res);
    if (!out || !sum) {
        json_decref(out);
        json_decref(sum);
        return post_result(&r, NULL, NULL, "out of memory writing the result");
    }
    return post_result(&r, out, sum, NULL);
}

CLI_COMMAND(
    jobrun, "job-run", "run one optimization job of linkaged (a Slurm batch run)",
    "usage: linkage job-run --api URL --job ID --token T [--threads N]\n"
    "                       [--retry-for S]\n\n"
    "Run job ID of the design service at URL (http://host[:port][/prefix], plain\n"
    "HTTP: loopback or a cluster-internal network) with the token the daemon made\n"
    "for it: fetch its spec (the step's assembly, evaluations, seed, lease and\n"
    "checkpoint), run CMA-ES exactly as the daemon's workers do, resuming from the\n"
    "checkpoint, post progress and the checkpoint after every generation, then the\n"
    "optimized assembly as the job's result step. The daemon's Slurm executor\n"
    "submits this in a generated batch script; it is not meant to be run by hand.\n\n",
    "Exit: 0 result posted, or stopped as the daemon asked (cancel, pause); 1 the\n"
    "job failed or its lease went to another run; 2 usage; 3 the API stayed out of\n"
    "reach.\n",
    run_job)
