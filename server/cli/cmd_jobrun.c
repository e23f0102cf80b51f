/*
 * `linkage job-run`: one optimization job of the design service, run where a batch
 * scheduler put it (the daemon's Slurm executor submits it; server/jobs/slurm.c). It
 * fetches the job's spec from the daemon's API with the token made for the job's current
 * lease, runs CMA-ES exactly as the daemon's own workers do (lk_optrun, resumed from the
 * job's checkpoint), posts the progress and the checkpoint of every generation and then
 * the result. The daemon's answer to each progress post says whether to stop (cancel,
 * pause, or the lease went to another run).
 *
 * The HTTP client is HTTP/1.1 over a plain socket, one connection per request
 * (Connection: close): the API is reached on loopback or a cluster-internal network, so
 * there is no TLS. A request that cannot connect, or gets a 5xx, is retried with backoff
 * for --retry-for seconds (the daemon may be restarting); 4xx answers are final.
 */
#include <errno.h>
#include <fcntl.h>
#include <math.h>
#include <netdb.h>
#include <poll.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <sys/socket.h>
#include <time.h>
#include <unistd.h>

#include "cli/cli.h"
#include "lk/io.h"
#include "lk/optrun.h"

#define CONNECT_TIMEOUT_MS 10000
#define IO_TIMEOUT_S       120
#define REPLY_CAP          (256u << 20)

static const char *const cmd = "job-run";



/* ---------------------------------------------------------------- HTTP client */

struct url {
    char host[256]; /* without brackets */
    char port[8];
    char base[512]; /* path prefix without the trailing '/' ("" or "/linkage") */
    char hosthdr[300];
};

/* Parse "http://host[:port][/prefix]" (host may be "[v6]"). 0 or -1. */
static int parse_url(const char *s, struct url *u)
{
    memset(u, 0, sizeof *u);
    if (strncmp(s, "http://", 7) != 0)
        return -1;
    const char *h = s + 7, *e;
    if (*h == '[') {
        e = strchr(h, ']');
        if (!e || (size_t)(e - h - 1) >= sizeof u->host || e == h + 1)
            return -1;
        memcpy(u->host, h + 1, (size_t)(e - h - 1));
        e++;
    } else {
        e = h + strcspn(h, ":/");
        if (e == h || (size_t)(e - h) >= sizeof u->host)
            return -1;
        memcpy(u->host, h, (size_t)(e - h));
    }
    snprintf(u->port, sizeof u->port, "80");
    if (*e == ':') {
        char *end;
        long p = strtol(e + 1, &end, 10);
        if (end == e + 1 || p < 1 || p > 65535 || (*end && *end != '/'))
            return -1;
        snprintf(u->port, sizeof u->port, "%ld", p);
        e = end;
    }
    if (*e && *e != '/')
        return -1;
    snprintf(u->base, sizeof u->base, "%s", e);
    size_t n = strlen(u->base);
    while (n > 0 && u->base[n - 1] == '/')
        u->base[--n] = '\0';
    snprintf(u->hosthdr, sizeof u->hosthdr, strchr(u->host, ':') ? "[%s]:%s" : "%s:%s",
             u->host, u->port);
    return 0;
}

/* A connected socket to `u`, or -1 with `err`. */
static int dial(const struct url *u, char *err, size_t errn)
{
    struct addrinfo hints = {.ai_socktype = SOCK_STREAM, .ai_family = AF_UNSPEC}, *res;
    int rc = getaddrinfo(u->host, u->port, &hints, &res);
    if (rc != 0) {
        snprintf(err, errn, "cannot resolve %s: %s", u->host, gai_strerror(rc));
        return -1;
    }
    int fd = -1;
    snprintf(err, errn, "cannot connect to %s", u->hosthdr);
    for (struct addrinfo *a = res; a && fd < 0; a = a->ai_next) {
        fd = socket(a->ai_family, a->ai_socktype | SOCK_CLOEXEC | SOCK_NONBLOCK,
                    a->ai_protocol);
        if (fd < 0)
            continue;
        int ok = connect(fd, a->ai_addr, a->ai_addrlen) == 0;
        if (!ok && errno == EINPROGRESS) {
            struct pollfd pf = {fd, POLLOUT, 0};
            int soerr = 0;
            socklen_t sl = sizeof soerr;
            if (poll(&pf, 1, CONNECT_TIMEOUT_MS) == 1 &&
                getsockopt(fd, SOL_SOCKET, SO_ERROR, &soerr, &sl) == 0 && soerr == 0)
                ok = 1;
            else if (soerr)
                errno = soerr;
            else
                errno = ETIMEDOUT;
        }
        if (!ok) {
            snprintf(err, errn, "cannot connect to %s: %s", u->hosthdr, strerror(errno));
            close(fd);
            fd = -1;
        }
    }
    freeaddrinfo(res);
    if (fd >= 0) {
        fcntl(fd, F_SETFL, fcntl(fd, F_GETFL) & ~O_NONBLOCK);
        struct timeval tv = {.tv_sec = IO_TIMEOUT_S};
        setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
        setsockopt(fd, SOL_SOCKET, SO_SNDTIMEO, &tv, sizeof tv);
    }
    return fd;
}

struct reply {
    int status;
    char *body; /* NUL-terminated; owned */
    size_t len;
};

/* Decode a chunked body in place. 0 or -1. */
static int unchunk(char *p, size_t n, size_t *out)
{
    size_t r = 0, w = 0;
    for (;;) {
        char *end;
        if (r >= n)
            return -1;
        unsigned long sz = strtoul(p + r, &end, 16);
        char *crlf = memchr(p + r, '\n', n - r);
        if (end == p + r || !crlf)
            return -1;
        r = (size_t)(crlf - p) + 1;
        if (sz == 0)
            break;
        if (sz > n - r)
            return -1;
        memmove(p + w, p + r, sz);
        w += sz;
        r += sz;
        if (r + 2 <= n && p[r] == '\r')
            r++;
        if (r < n && p[r] == '\n')
            r++;
    }
    *out = w;
    return 0;
}

/* The value of header `name` in the header block `head` (copied into `out`), or NULL. */
static const char *header(const char *head, const char *name, char *out, size_t n)
{
    size_t nl = strlen(name);
    for (const char *l = strchr(head, '\n'); l; l = strchr(l, '\n')) {
        l++;
        if (strncasecmp(l, name, nl) == 0 && l[nl] == ':') {
            const char *v = l + nl + 1;
            while (*v == ' ' || *v == '\t')
                v++;
            size_t k = strcspn(v, "\r\n");
            snprintf(out, n, "%.*s", (int)k, v);
            return out;
        }
    }
    return NULL;
}

/*
 * One request: `method` `u->base``path` with the bearer `token` and the JSON `body`
 * (NULL: none). 0 with `r` filled (free r->body), or -1 with `err` when it could not be
 * sent or no complete answer came.
 */
static int request(const struct url *u, const char *method, const char *path,
                   const char *token, const char *body, struct reply *r, char *err,
                   size_t errn)
{
    memset(r, 0, sizeof *r);
    int fd = dial(u, err, errn);
    if (fd < 0)
        return -1;
    size_t blen = body ? strlen(body) : 0;
    char head[1024], clen[96] = "";
    if (body)
        snprintf(clen, sizeof clen,
                 "Content-Type: application/json\r\nContent-Length: %zu\r\n", blen);
    int hn = snprintf(head, sizeof head,
                      "%s %s%s HTTP/1.1\r\nHost: %s\r\nAuthorization: Bearer %s\r\n"
                      "User-Agent: linkage-job-run\r\nAccept: application/json\r\n"
                      "Connection: close\r\n%s\r\n",
                      method, u->base, path, u->hosthdr, token, clen);
    if (hn < 0 || (size_t)hn >= sizeof head) {
        close(fd);
        snprintf(err, errn, "request line too long");
        return -1;
    }
    const char *parts[2] = {head, body};
    size_t lens[2] = {(size_t)hn, blen};
    for (int i = 0; i < 2; i++)
        for (size_t off = 0; off < lens[i];) {
            ssize_t w = send(fd, parts[i] + off, lens[i] - off, MSG_NOSIGNAL);
            if (w < 0 && errno == EINTR)
                continue;
            if (w <= 0) {
                snprintf(err, errn, "sending to %s: %s", u->hosthdr, strerror(errno));
                close(fd);
                return -1;
            }
            off += (size_t)w;
        }
    size_t cap = 65536, len = 0;
    char *buf = malloc(cap);
    for (;;) {
        if (!buf) {
            snprintf(err, errn, "out of memory");
            close(fd);
            return -1;
        }
        if (cap - len < 4096) {
            char *nb = cap < REPLY_CAP ? realloc(buf, cap * 2) : NULL;
            if (!nb) {
                free(buf);
                snprintf(err, errn, "the answer is too large");
                close(fd);
                return -1;
            }
            buf = nb;
            cap *= 2;
        }
        ssize_t got = recv(fd, buf + len, cap - len - 1, 0);
        if (got < 0 && errno == EINTR)
            continue;
        if (got < 0) {
            snprintf(err, errn, "reading from %s: %s", u->hosthdr, strerror(errno));
            free(buf);
            close(fd);
            return -1;
        }
        if (got == 0)
            break;
        len += (size_t)got;
    }
    close(fd);
    buf[len] = '\0';
    char *sep = strstr(buf, "\r\n\r\n");
    int status = 0;
    if (!sep || sscanf(buf, "HTTP/1.%*d %d", &status) != 1 || status < 100) {
        snprintf(err, errn, "%s did not answer HTTP", u->hosthdr);
        free(buf);
        return -1;
    }
    *sep = '\0';
    char *payload = sep + 4, val[64];
    size_t plen = len - (size_t)(payload - buf);
    if (header(buf, "Transfer-Encoding", val, sizeof val) &&
        strcasecmp(val, "chunked") == 0) {
        if (unchunk(payload, plen, &plen) != 0) {
            snprintf(err, errn, "a truncated answer from %s", u->hosthdr);
            free(buf);
            return -1;
        }
    } else if (header(buf, "Content-Length", val, sizeof val)) {
        unsigned long long cl = strtoull(val, NULL, 10);
        if (cl > plen) {
            snprintf(err, errn, "a truncated answer from %s", u->hosthdr);
            free(buf);
            return -1;
        }
        plen = (size_t)cl;
    }
    memmove(buf, payload, plen);
    buf[plen] = '\0';
    r->status = status;
    r->body = buf;
    r->len = plen;
    return 0;
}

/* ---------------------------------------------------------------- the run */

struct run {
    struct url api;
    const char *token;
    long long job, lease;
    int retry_for;
    void *blob; /* the last checkpoint */
    size_t blob_len;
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
        int rc = request(&r->api, method, path, r->token, text, &rep, err, sizeof err);
        if (rc == 0 && rep.status < 500) {
            *status = rep.status;
            *out = json_loadb(rep.body, rep.len, 0, NULL);
            free(rep.body);
            free(text);
            return 0;
        }
        if (rc == 0) {
            snprintf(err, sizeof err, "%s answered %d", r->api.hosthdr, rep.status);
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

static json_t *num(double x)
{
    return isfinite(x) ? json_real(x) : json_null();
}

static json_t *terms_json(const struct lk_objective_terms *t)
{
    return json_pack("{s:f,s:f,s:f,s:f,s:f,s:b}", "total", t->total, "marker", t->marker,
                     "state", t->state, "joint", t->joint, "singular", t->singular,
                     "valid", t->valid);
}

/* The error message of an API answer, or a stand-in. */
static const char *api_message(json_t *ans)
{
    const char *m =
        json_string_value(json_object_get(json_object_get(ans, "error"), "message"));
    return m ? m : "(no message)";
}

static void on_checkpoint(void *ctx, const void *blob, size_t n)
{
    struct run *r = ctx;
    void *copy = malloc(n);
    if (!copy)
        return; /* keep the previous one */
    memcpy(copy, blob, n);
    free(r->blob);
    r->blob = copy;
    r->blob_len = n;
}

/* After every generation: post progress and checkpoint; stop when told to. */
static int on_progress(void *ctx, const struct lk_optrun_progress *p)
{
    struct run *r = ctx;
    char *ck = lk_io_base64_encode(r->blob ? r->blob : (void *)"", r->blob ? r->blob_len : 0);
    json_t *prog = json_pack(
        "{s:I,s:I,s:o,s:o,s:o,s:o,s:o,s:o}", "generation", (json_int_t)p->generation,
        "evaluations", (json_int_t)p->evaluations, "best", num(p->best), "mean",
        num(p->mean), "sigma", num(p->sigma), "marker_rms", num(p->terms.marker_rms),
        "sigma_min_min", num(p->terms.sigma_min_min), "terms", terms_json(&p->terms));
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

static int run_job(int argc, char **argv)
{
    const char *api = NULL, *token = NULL;
    long job = 0, threads = 0, retry = 600;
    struct lk_opt opts[] = {
        {"--api", "URL", LK_OPT_STRING, &api, .flags = LK_OPT_REQUIRED,
         .help = "the daemon's API as the compute nodes reach it"},
        {"--job", "ID", LK_OPT_INT, &job, .lo = 1, .hi = 0x7fffffffffffffffL,
         .flags = LK_OPT_REQUIRED, .what = "a job id", .help = "the job"},
        {"--token", "T", LK_OPT_STRING, &token,
         .flags = LK_OPT_REQUIRED | LK_OPT_NONEMPTY, .env = "LINKAGE_JOB_TOKEN",
         .help = "its job-run token"},
        {"--threads", "N", LK_OPT_INT, &threads, .lo = 1, .hi = 64,
         .help = "evaluation threads (default SLURM_CPUS_PER_TASK, else 1); the result "
                 "does not depend on it"},
        {"--retry-for", "S", LK_OPT_INT, &retry, .lo = 0, .hi = 86400,
         .what = "seconds (0 to 86400)",
         .help = "keep retrying an unreachable API (or a 5xx) for S seconds "
                 "(default 600)"},
        LK_OPT_END};
    int rc;
    if (cli_parse(cmd, opts, argc, argv, &rc))
        return rc;
    if (strlen(token) > 128 ||
        strspn(token, "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz"
                      "0123456789-_") != strlen(token))
        return cli_fail(cmd, "--token: not a job-run token");
    struct run r = {.token = token, .job = job, .retry_for = (int)retry};
    if (parse_url(api, &r.api) != 0)
        return cli_fail(cmd, "--api: '%s' is not an http://host[:port][/prefix] URL",
                        api);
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
    rc = lk_io_assembly_from_json(doc, &a, &err);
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
    opt.checkpoint = on_checkpoint;
    opt.ctx = &r;
    opt.resume = resume;
    opt.resume_len = resume_len;
    struct lk_optrun_result res;
    rc = lk_optrun(&a, NULL, &opt, &res, &err);
    free(resume);
    free(r.blob);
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
    json_t *sum = json_pack(
        "{s:s,s:I,s:I,s:I,s:s,s:o,s:o,s:o,s:o,s:o,s:o}", "kind", "optimize", "job",
        (json_int_t)job, "evaluations", (json_int_t)res.evaluations, "seed", seed, "stop",
        res.stop, "before", terms_json(&res.before), "after", terms_json(&res.after),
        "marker_rms_before", num(res.before.marker_rms), "marker_rms_after",
        num(res.after.marker_rms), "sigma_min_min_before", num(res.before.sigma_min_min),
        "sigma_min_min_after", num(res.after.sigma_min_min));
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
