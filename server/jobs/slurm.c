/*
 * The Slurm executor (jobs/executor.h): the jobs the table leases run as sbatch batch
 * runs of `linkage job-run` on a cluster instead of in the daemon's worker threads.
 * Each round of the table is this executor's poll (adopt, cancel, extend, resubmit)
 * and then a submit for each job the table picks while there is room.
 *
 * DESIGN
 *  - State lives in the jobs table, not here. A job with a batch run is 'running' under
 *    the daemon's lease like a local one, with its Slurm job id, the last state squeue
 *    reported and the SHA-256 of the batch run's job-run token (migration 0006). Every
 *    round re-reads it, so a restarted daemon knows exactly what the old one knew.
 *  - Submission. For a job the table leases, the daemon makes a token of 256 random bits
 *    ("lkj_..."), stores its SHA-256 fenced by the lease token, and pipes a generated
 *    batch script to sbatch (no file, no shared filesystem): `linkage job-run --api URL
 *    --job ID`, the token T in the environment rather than on the command line, which
 *    every user of the node can read. The token opens only the job-run routes of that job (spec,
 *    progress, result) and only while that lease lasts: it is cleared when the run ends,
 *    is resubmitted, or the job is leased again. The batch run writes the progress and
 *    the checkpoint of each generation through the API with the lease token, so the
 *    fencing of the local executor holds across the cluster too.
 *  - Watching. Every `poll_s` seconds one squeue call lists the live jobs of the
 *    daemon's user. squeue is read before the jobs table, and a batch run posts its
 *    result before it exits, so a run that squeue no longer lists while its job is still
 *    running under the same lease has died without a result (node failure, scancel,
 *    time limit, crash). It is then fenced out (new lease token, token revoked) and
 *    resubmitted; the new run fetches the last checkpoint and continues bit-identically,
 *    so the result equals an uninterrupted run with the same seed. A progress write
 *    resets the count of dead runs, so time limits and node failures cost a job nothing
 *    while a run that dies MAX_FAILURES times in a row without a generation (a broken
 *    node image, a wrong --slurm-linkage) fails the job with the last Slurm state. A
 *    failed squeue (controller down) decides nothing.
 *  - Cancel and pause requests are read from the table every round (each second): the
 *    batch run is scancel'ed and the job ends as 'cancelled' or 'paused' at once, its
 *    checkpoint being that of the last generation posted. The batch run, if it posts
 *    first, is told to stop in the answer.
 *  - Leases of live runs are extended every round they are half gone. On shutdown the
 *    daemon leaves its batch runs alone and gives their leases up without changing the
 *    token (store_job_release_leases); the next daemon adopts a run squeue still lists
 *    and resubmits one that died meanwhile.
 *  - Slurm's commands run with posix_spawn, with a default signal mask and dispositions,
 *    a timeout, and their output captured; the table runs a round on one pool thread
 *    at a time (the ops block), and this executor logs as component "slurm".
 */
#include <errno.h>
#include <fcntl.h>
#include <limits.h>
#include <poll.h>
#include <pwd.h>
#include <signal.h>
#include <spawn.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#include <jansson.h>

#include "jobs/executor.h"
#include "jobs/slurm.h"
#include "lk/log.h"
#include "store/store.h"

extern char **environ;

#define MAX_FAILURES   5  /* batch runs dead in a row without progress: the job fails */
#define SUBMIT_BACKOFF 10 /* seconds without submissions after sbatch failed */
#define OUT_CAP        (4u << 20)

struct live {
    long long id;
    char state[24];
};

struct slurm_exec {
    struct job_executor base;
    struct job_env env; /* the table's lease owner and lease length */
    struct slurm_config cfg;
    const char *partition, *api_url, *sbatch, *linkage; /* copies of cfg's, in... */
    char *strings;                                      /* ...this one block */
    char squeue[PATH_MAX], scancel[PATH_MAX], scontrol[PATH_MAX];
    char user[64];
    int64_t next_poll, next_submit;
    size_t active; /* batch runs in flight, counted by the last poll and submit */
    /* The last squeue: live jobs of our user, sorted by id. */
    struct live *live;
    size_t n_live, cap_live;
    int polled; /* squeue answered in this round */
};

/* ---------------------------------------------------------------- commands */

/*
 * Run `argv` (argv[0] from PATH unless it holds a '/') with `input` on its stdin,
 * collecting stdout into `*out` (malloc'ed, NUL-terminated, capped at OUT_CAP; caller
 * frees) and the start of stderr into `err`. Killed after `timeout_s`. Returns the exit
 * status, -1 when it could not start, -2 when it timed out or died of a signal.
 */
static int run(const char *const argv[], const char *input, char **out, char *err,
               size_t errn, int timeout_s)
{
    int in[2] = {-1, -1}, op[2] = {-1, -1}, ep[2] = {-1, -1};
    size_t olen = 0, ocap = 4096, elen = 0, ilen = input ? strlen(input) : 0, ioff = 0;
    char *obuf = malloc(ocap);
    *out = NULL;
    if (errn)
        err[0] = '\0';
    if (!obuf || pipe2(in, O_CLOEXEC) || pipe2(op, O_CLOEXEC) || pipe2(ep, O_CLOEXEC)) {
        snprintf(err, errn, "cannot make pipes: %s", strerror(errno));
        for (int i = 0; i < 2; i++) {
            if (in[i] >= 0)
                close(in[i]);
            if (op[i] >= 0)
                close(op[i]);
        }
        free(obuf);
        return -1;
    }
    posix_spawn_file_actions_t fa;
    posix_spawnattr_t at;
    posix_spawn_file_actions_init(&fa);
    posix_spawn_file_actions_adddup2(&fa, in[0], 0);
    posix_spawn_file_actions_adddup2(&fa, op[1], 1);
    posix_spawn_file_actions_adddup2(&fa, ep[1], 2);
#if defined(__GLIBC__) && (__GLIBC__ > 2 || (__GLIBC__ == 2 && __GLIBC_MINOR__ >= 34))
    posix_spawn_file_actions_addclosefrom_np(&fa, 3); /* none of the daemon's files */
#endif
    posix_spawnattr_init(&at);
    sigset_t none, def;
    sigemptyset(&none);
    sigemptyset(&def);
    sigaddset(&def, SIGPIPE);
    sigaddset(&def, SIGTERM);
    sigaddset(&def, SIGINT);
    sigaddset(&def, SIGHUP);
    posix_spawnattr_setsigmask(&at, &none);
    posix_spawnattr_setsigdefault(&at, &def);
    posix_spawnattr_setflags(&at, POSIX_SPAWN_SETSIGMASK | POSIX_SPAWN_SETSIGDEF);
    pid_t pid;
    char *const *av = (char *const *)argv; /* posix_spawn does not write them */
    int rc = strchr(argv[0], '/') ? posix_spawn(&pid, argv[0], &fa, &at, av, environ)
                                  : posix_spawnp(&pid, argv[0], &fa, &at, av, environ);
    posix_spawn_file_actions_destroy(&fa);
    posix_spawnattr_destroy(&at);
    close(in[0]);
    close(op[1]);
    close(ep[1]);
    if (rc != 0) {
        snprintf(err, errn, "cannot run %s: %s", argv[0], strerror(rc));
        close(in[1]);
        close(op[0]);
        close(ep[0]);
        free(obuf);
        return -1;
    }
    if (ilen == 0) {
        close(in[1]);
        in[1] = -1;
    } else {
        fcntl(in[1], F_SETFL, O_NONBLOCK);
    }
    struct timespec t0, t;
    clock_gettime(CLOCK_MONOTONIC, &t0);
    int timed_out = 0, ofd = op[0], efd = ep[0];
    while (ofd >= 0 || efd >= 0) {
        struct pollfd pf[3];
        int n = 0, io = -1, oo = -1, eo = -1;
        if (in[1] >= 0)
            pf[io = n++] = (struct pollfd){in[1], POLLOUT, 0};
        if (ofd >= 0)
            pf[oo = n++] = (struct pollfd){ofd, POLLIN, 0};
        if (efd >= 0)
            pf[eo = n++] = (struct pollfd){efd, POLLIN, 0};
        clock_gettime(CLOCK_MONOTONIC, &t);
        long left = timeout_s * 1000L - ((t.tv_sec - t0.tv_sec) * 1000L +
                                         (t.tv_nsec - t0.tv_nsec) / 1000000L);
        if (left <= 0) {
            timed_out = 1;
            break;
        }
        if (poll(pf, (nfds_t)n, (int)(left > 1000 ? 1000 : left)) < 0 && errno != EINTR)
            break;
        if (io >= 0 && pf[io].revents) {
            ssize_t w = write(in[1], input + ioff, ilen - ioff);
            if (w > 0)
                ioff += (size_t)w;
            if (w < 0 && errno != EAGAIN && errno != EINTR)
                ioff = ilen; /* the program closed its stdin: stop feeding it */
            if (ioff >= ilen) {
                close(in[1]);
                in[1] = -1;
            }
        }
        if (oo >= 0 && pf[oo].revents) {
            if (ocap - olen < 2048 && ocap < OUT_CAP) {
                char *nb = realloc(obuf, ocap * 2);
                if (nb) {
                    obuf = nb;
                    ocap *= 2;
                }
            }
            char sink[2048];
            int room = ocap - olen > 1;
            ssize_t r = room ? read(ofd, obuf + olen, ocap - olen - 1)
                             : read(ofd, sink, sizeof sink);
            if (r > 0 && room)
                olen += (size_t)r;
            if (r == 0 || (r < 0 && errno != EINTR && errno != EAGAIN)) {
                close(ofd);
                ofd = -1;
            }
        }
        if (eo >= 0 && pf[eo].revents) {
            char buf[1024];
            ssize_t r = read(efd, buf, sizeof buf);
            if (r > 0 && elen + 1 < errn) {
                size_t k = (size_t)r < errn - elen - 1 ? (size_t)r : errn - elen - 1;
                memcpy(err + elen, buf, k);
                elen += k;
                err[elen] = '\0';
            }
            if (r == 0 || (r < 0 && errno != EINTR && errno != EAGAIN)) {
                close(efd);
                efd = -1;
            }
        }
    }
    if (in[1] >= 0)
        close(in[1]);
    if (ofd >= 0)
        close(ofd);
    if (efd >= 0)
        close(efd);
    /* Its output is closed; it still gets until the deadline to exit. */
    int status = 0;
    for (;;) {
        pid_t w = waitpid(pid, &status, timed_out ? 0 : WNOHANG);
        if (w == pid || (w < 0 && errno != EINTR))
            break;
        clock_gettime(CLOCK_MONOTONIC, &t);
        if (w == 0 && t.tv_sec - t0.tv_sec >= timeout_s) {
            kill(pid, SIGKILL);
            timed_out = 1;
        } else if (w == 0) {
            struct timespec nap = {0, 10 * 1000000L};
            nanosleep(&nap, NULL);
        }
    }
    obuf[olen] = '\0';
    *out = obuf;
    for (char *c = err; *c; c++) /* one log line */
        if (*c == '\n' || *c == '\r' || *c == '\t')
            *c = ' ';
    if (timed_out) {
        snprintf(err, errn, "%s timed out after %d s", argv[0], timeout_s);
        return -2;
    }
    if (!WIFEXITED(status))
        return -2;
    return WEXITSTATUS(status);
}

/* ---------------------------------------------------------------- squeue */

static int cmp_live(const void *a, const void *b)
{
    const struct live *x = a, *y = b;
    return (x->id > y->id) - (x->id < y->id);
}

/* List the live jobs of our user into s->live. 0, or -1 when squeue failed. */
static int poll_squeue(struct slurm_exec *s)
{
    const char *argv[] = {s->squeue,  "--noheader", "--user", s->user,
                          "--format", "%i|%T",      NULL};
    char *out, err[512];
    int rc = run(argv, NULL, &out, err, sizeof err, 30);
    if (rc != 0) {
        lk_log(LK_LOG_ERROR, "slurm",
               "squeue failed (%d): %s; no batch run is judged dead this round", rc, err);
        free(out);
        return -1;
    }
    s->n_live = 0;
    for (char *line = out, *next; line && *line; line = next) {
        next = strchr(line, '\n');
        if (next)
            *next++ = '\0';
        char *bar = strchr(line, '|');
        char *end;
        long long id = strtoll(line, &end, 10);
        if (!bar || end != bar || id <= 0)
            continue; /* array tasks ("12_3") are not ours */
        if (s->n_live == s->cap_live) {
            size_t cap = s->cap_live ? 2 * s->cap_live : 64;
            struct live *nl = realloc(s->live, cap * sizeof *nl);
            if (!nl)
                break;
            s->live = nl;
            s->cap_live = cap;
        }
        struct live *l = &s->live[s->n_live++];
        l->id = id;
        snprintf(l->state, sizeof l->state, "%s", bar + 1);
    }
    free(out);
    if (s->n_live > 1)
        qsort(s->live, s->n_live, sizeof *s->live, cmp_live);
    return 0;
}

/* The state squeue gave for Slurm job `id`, or NULL when it is not live. */
static const char *live_state(const struct slurm_exec *s, int64_t id)
{
    struct live key = {.id = id};
    if (s->n_live == 0)
        return NULL;
    const struct live *l = bsearch(&key, s->live, s->n_live, sizeof *s->live, cmp_live);
    return l ? l->state : NULL;
}

/* How Slurm job `id` ended, from scontrol ("CANCELLED, exit 0:15"), into `out`. */
static void end_reason(const struct slurm_exec *s, int64_t id, char *out, size_t n)
{
    char num[32];
    snprintf(num, sizeof num, "%lld", (long long)id);
    const char *argv[] = {s->scontrol, "--oneliner", "show", "job", num, NULL};
    char *text, err[256];
    snprintf(out, n, "gone from squeue");
    if (run(argv, NULL, &text, err, sizeof err, 10) == 0) {
        char state[32] = "", code[32] = "", reason[64] = "";
        const char *p;
        if ((p = strstr(text, "JobState=")))
            sscanf(p + 9, "%31s", state);
        if ((p = strstr(text, " Reason=")))
            sscanf(p + 8, "%63s", reason);
        if ((p = strstr(text, " ExitCode=")))
            sscanf(p + 10, "%31s", code);
        if (state[0])
            snprintf(out, n, "%s, exit %s%s%s", state, code[0] ? code : "?",
                     strcmp(reason, "None") && reason[0] ? ", " : "",
                     strcmp(reason, "None") && reason[0] ? reason : "");
    }
    free(text);
}

static void scancel(const struct slurm_exec *s, int64_t id)
{
    char num[32];
    snprintf(num, sizeof num, "%lld", (long long)id);
    const char *argv[] = {s->scancel, num, NULL};
    char *out, err[256];
    int rc = run(argv, NULL, &out, err, sizeof err, 30);
    free(out);
    if (rc != 0)
        lk_log(LK_LOG_WARN, "slurm", "scancel %s failed (%d): %s", num, rc, err);
}

/* ---------------------------------------------------------------- submission */

/* Append `s` to `buf` (size `n`, at `*k`) quoted for sh: '...' with ' as '\''. */
static void sh_quote(char *buf, size_t n, size_t *k, const char *s)
{
    if (*k + 1 < n)
        buf[(*k)++] = '\'';
    for (; *s && *k + 5 < n; s++) {
        if (*s == '\'') {
            memcpy(buf + *k, "'\\''", 4);
            *k += 4;
        } else {
            buf[(*k)++] = *s;
        }
    }
    if (*k + 1 < n)
        buf[(*k)++] = '\'';
    buf[*k] = '\0';
}

#define ENV_NAME "ABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789_"

/* The batch script of job `job` run with `token`; NULL when it does not fit. */
static char *batch_script(const struct slurm_exec *s, int64_t job, const char *token)
{
    size_t n =
        8192 + 2 * (strlen(s->linkage) + strlen(s->api_url) + strlen(s->partition));
    char *b = malloc(n);
    if (!b)
        return NULL;
    /* Directives, not sbatch arguments, so that SBATCH_* variables in the daemon's
     * environment (SBATCH_TIMELIMIT, SBATCH_ACCOUNT, SBATCH_OUTPUT...) override them. */
    size_t k = (size_t)snprintf(b, n,
                                "#!/bin/sh\n"
                                "#SBATCH --job-name=linkage-job-%lld\n"
                                "#SBATCH --nodes=1\n"
                                "#SBATCH --ntasks=1\n"
                                "#SBATCH --cpus-per-task=%d\n"
                                "#SBATCH --no-requeue\n"
                                "#SBATCH --chdir=/tmp\n"
                                "#SBATCH --output=/tmp/linkage-job-%%j.log\n",
                                (long long)job, s->cfg.cpus);
    if (s->partition[0])
        k += (size_t)snprintf(b + k, n - k, "#SBATCH --partition=%s\n", s->partition);
    k += (size_t)snprintf(
        b + k, n - k,
        "# Linkage Studio optimization job %lld, generated by linkaged.\n"
        "PATH=/usr/local/bin:/usr/bin:/bin; export PATH\n",
        (long long)job);
    /* The daemon's OpenBLAS settings: the kernel OpenBLAS picks (OPENBLAS_CORETYPE, else
     * the CPU) decides the last bits of the results, and the same kernel everywhere keeps
     * a resumed run, and the local executor, bit-identical. */
    for (char **e = environ; *e; e++) {
        const char *eq = strchr(*e, '=');
        size_t nl = eq ? (size_t)(eq - *e) : 0;
        if (strncmp(*e, "OPENBLAS_", 9) != 0 || nl > 64 || strspn(*e, ENV_NAME) != nl ||
            k + nl + strlen(eq) + 32 >= n)
            continue;
        k += (size_t)snprintf(b + k, n - k, "%.*s=", (int)nl, *e);
        sh_quote(b, n, &k, eq + 1);
        k += (size_t)snprintf(b + k, n - k, "; export %.*s\n", (int)nl, *e);
    }
    /* `linkage job-run --api URL --job ID --token T`, with T in the environment
     * (LINKAGE_JOB_TOKEN): a command line is visible to every user of the node. */
    k += (size_t)snprintf(b + k, n - k,
                          "LINKAGE_JOB_TOKEN=%s; export LINKAGE_JOB_TOKEN\nexec ", token);
    sh_quote(b, n, &k, s->linkage);
    k += (size_t)snprintf(b + k, n - k, " job-run --api ");
    sh_quote(b, n, &k, s->api_url);
    k += (size_t)snprintf(b + k, n - k, " --job %lld\n", (long long)job);
    if (k + 1 >= n) {
        free(b);
        return NULL;
    }
    return b;
}

/*
 * Submit job `job`, leased with `token`, as a batch run. 0 when submitted (or when the
 * lease is gone, so there is nothing to do); -1 when sbatch failed, after giving the job
 * back as 'queued'.
 */
static int submit(struct slurm_exec *s, int64_t job, int64_t token)
{
    char secret[64];
    uint8_t hash[32];
    if (store_secret("lkj_", secret, sizeof secret, hash) != 0) {
        lk_log(LK_LOG_ERROR, "slurm", "job %lld: no random bytes for its token",
               (long long)job);
        store_job_finish(job, token, "queued", NULL, NULL, NULL, NULL, NULL, NULL);
        return -1;
    }
    int rc = store_job_runner_set(job, token, hash);
    if (rc != STORE_OK) {
        if (rc != STORE_CONFLICT)
            store_job_finish(job, token, "queued", NULL, NULL, NULL, NULL, NULL, NULL);
        return rc == STORE_CONFLICT ? 0 : -1;
    }
    char *script = batch_script(s, job, secret);
    const char *argv[] = {s->sbatch, "--parsable", "--export=NONE", NULL};
    char *out = NULL, err[512] = "out of memory";
    int st = script ? run(argv, script, &out, err, sizeof err, 60) : -1;
    char *end = NULL;
    long long id = out ? strtoll(out, &end, 10) : 0;
    free(script);
    if (st != 0 || id <= 0 || (*end && *end != ';' && *end != '\n')) {
        lk_log(LK_LOG_ERROR, "slurm", "job %lld: sbatch failed (%d): %s%s%.80s",
               (long long)job, st, err, out && *out ? "; it said: " : "", out ? out : "");
        free(out);
        store_job_finish(job, token, "queued", NULL, NULL, NULL, NULL, NULL, NULL);
        return -1;
    }
    free(out);
    rc = store_job_slurm_set(job, token, id, "PENDING");
    if (rc == STORE_CONFLICT) { /* cancelled or taken meanwhile */
        scancel(s, id);
        return 0;
    }
    lk_log(LK_LOG_INFO, "slurm", "job %lld submitted to Slurm as job %lld (lease %lld)",
           (long long)job, id, (long long)token);
    return 0;
}

/* ---------------------------------------------------------------- one round */

/* A job with a batch run: its row without the strings, and the generation reached. */
struct tracked {
    struct store_job j;
    long long generation;
};

struct rows {
    struct tracked *v;
    size_t n, cap;
};

static int keep(void *ctx, const struct store_job *j)
{
    struct rows *r = ctx;
    if (r->n == r->cap) {
        size_t cap = r->cap ? 2 * r->cap : 16;
        struct tracked *nv = realloc(r->v, cap * sizeof *nv);
        if (!nv)
            return -1;
        r->v = nv;
        r->cap = cap;
    }
    struct tracked *t = &r->v[r->n++];
    t->j = *j;
    t->j.params = t->j.progress = t->j.error = NULL;
    t->j.checkpoint = NULL;
    json_t *p = json_loads(j->progress ? j->progress : "{}", 0, NULL);
    t->generation = (long long)json_integer_value(json_object_get(p, "generation"));
    json_decref(p);
    return 0;
}

/* A batch run died: resubmit it from the checkpoint, or fail the job. */
static void died(struct slurm_exec *s, const struct tracked *t, int64_t now)
{
    const struct store_job *j = &t->j;
    char why[160];
    end_reason(s, j->slurm_job, why, sizeof why);
    if (j->slurm_failures + 1 >= MAX_FAILURES) {
        char msg[320];
        snprintf(
            msg, sizeof msg,
            "the Slurm batch run died %lld times in a row without progress; the last "
            "one (Slurm job %lld) ended %s",
            (long long)j->slurm_failures + 1, (long long)j->slurm_job, why);
        int rc = store_job_finish(j->id, j->lease_token, "failed", NULL, msg, NULL, NULL,
                                  NULL, NULL);
        if (rc == STORE_OK)
            lk_log(LK_LOG_ERROR, "slurm", "job %lld failed: %s", (long long)j->id, msg);
        return;
    }
    int64_t token;
    if (store_job_relaunch(j->id, j->lease_token, now, s->env.lease_s, &token) !=
        STORE_OK)
        return; /* finished or taken meanwhile */
    lk_log(LK_LOG_WARN, "slurm",
           "job %lld: Slurm job %lld ended without a result (%s); resubmitting from its "
           "checkpoint (generation %lld)",
           (long long)j->id, (long long)j->slurm_job, why, t->generation);
    submit(s, j->id, token);
}

/*
 * The executor's poll: adopt batch runs left by a daemon that stopped, honour cancel and
 * pause requests with scancel, keep the leases of live runs and resubmit the runs
 * squeue no longer knows. Nonzero when nothing may be submitted now.
 */
static int slurm_poll(struct job_executor *base, int stopping)
{
    (void)stopping; /* runs in flight are watched all the same */
    struct slurm_exec *s = (struct slurm_exec *)base;
    int64_t now = (int64_t)time(NULL);
    struct rows orphans = {0}, mine = {0};
    s->polled = 0;
    /* Runs left by a daemon that stopped or died: known before squeue is asked. */
    store_job_slurm_list(NULL, now, keep, &orphans);
    if (now >= s->next_poll || orphans.n > 0) {
        s->polled = poll_squeue(s) == 0;
        s->next_poll = now + s->cfg.poll_s;
    }
    for (size_t i = 0; s->polled && i < orphans.n; i++) {
        const struct store_job *j = &orphans.v[i].j;
        if (!live_state(s, j->slurm_job))
            continue; /* died while nobody watched: the picker takes it again */
        if (store_job_adopt(j->id, j->lease_token, s->env.owner, now, s->env.lease_s) ==
            STORE_OK)
            lk_log(LK_LOG_INFO, "slurm",
                   "job %lld: adopted its Slurm job %lld (lease %lld)", (long long)j->id,
                   (long long)j->slurm_job, (long long)j->lease_token);
    }
    /* Ours, read after squeue: a run squeue misses whose job still runs has died. */
    store_job_slurm_list(s->env.owner, now, keep, &mine);
    s->active = 0;
    for (size_t i = 0; i < mine.n; i++) {
        const struct store_job *j = &mine.v[i].j;
        if (j->cancel_requested || j->pause_requested) {
            const char *state = j->cancel_requested ? "cancelled" : "paused";
            scancel(s, j->slurm_job);
            if (store_job_finish(j->id, j->lease_token, state, NULL, NULL, NULL, NULL,
                                 NULL, NULL) == STORE_OK)
                lk_log(LK_LOG_INFO, "slurm", "job %lld %s (Slurm job %lld cancelled)",
                       (long long)j->id, state, (long long)j->slurm_job);
            continue;
        }
        const char *st = s->polled ? live_state(s, j->slurm_job) : NULL;
        if (s->polled && !st) {
            died(s, &mine.v[i], now);
            s->active++;
            continue;
        }
        int changed = st && strcmp(st, j->slurm_state) != 0;
        if (changed || j->lease_expires - now < s->env.lease_s / 2)
            store_job_slurm_touch(j->id, j->lease_token, changed ? st : NULL, now,
                                  s->env.lease_s);
        s->active++;
    }
    /* Without squeue's word an orphan's run may be alive: picking it would start it
     * twice (fenced, but wasted), so nothing is picked until squeue answers. */
    int blind = orphans.n > 0 && !s->polled;
    free(orphans.v);
    free(mine.v);
    return blind || now < s->next_submit;
}

static int slurm_room(struct job_executor *base)
{
    struct slurm_exec *s = (struct slurm_exec *)base;
    return s->active < (size_t)s->cfg.max_jobs
               ? (int)((size_t)s->cfg.max_jobs - s->active)
               : 0;
}

static int slurm_submit(struct job_executor *base, int64_t job, int64_t token)
{
    struct slurm_exec *s = (struct slurm_exec *)base;
    if (submit(s, job, token) != 0) {
        s->next_submit = (int64_t)time(NULL) + SUBMIT_BACKOFF;
        return -1;
    }
    s->active++;
    return 0;
}

static int slurm_attach(struct job_executor *base, const struct job_env *env)
{
    ((struct slurm_exec *)base)->env = *env;
    return 0;
}

static int slurm_running(struct job_executor *base)
{
    (void)base;
    return 0; /* batch runs go on without the daemon */
}

/* ---------------------------------------------------------------- lifetime */

/* `name` from the directory of `sbatch` when it has one, else from PATH. */
static void sibling(const char *sbatch, const char *name, char *out, size_t n)
{
    const char *slash = strrchr(sbatch, '/');
    if (slash)
        snprintf(out, n, "%.*s/%s", (int)(slash - sbatch), sbatch, name);
    else
        snprintf(out, n, "%s", name);
}

static void slurm_free(struct job_executor *base)
{
    struct slurm_exec *s = (struct slurm_exec *)base;
    if (!s)
        return;
    free(s->strings);
    free(s->live);
    free(s);
}

static const struct job_executor_ops slurm_ops = {
    .name = "slurm", .blocking = 1, .attach = slurm_attach, .poll = slurm_poll,
    .room = slurm_room, .submit = slurm_submit, .running = slurm_running,
    .free = slurm_free};

struct job_executor *slurm_exec_new(const struct slurm_config *cfg)
{
    struct slurm_exec *s = calloc(1, sizeof *s);
    if (!s)
        return NULL;
    s->base.ops = &slurm_ops;
    s->cfg = *cfg;
    if (s->cfg.cpus < 1)
        s->cfg.cpus = 1;
    if (s->cfg.max_jobs < 1)
        s->cfg.max_jobs = 1;
    if (s->cfg.poll_s < 1)
        s->cfg.poll_s = 1;
    const char *v[4] = {cfg->partition ? cfg->partition : "",
                        cfg->api_url ? cfg->api_url : "",
                        cfg->sbatch && *cfg->sbatch ? cfg->sbatch : "sbatch",
                        cfg->linkage ? cfg->linkage : "linkage"};
    const char **dst[4] = {&s->partition, &s->api_url, &s->sbatch, &s->linkage};
    size_t total = 0;
    for (int i = 0; i < 4; i++)
        total += strlen(v[i]) + 1;
    char *p = s->strings = malloc(total);
    if (!p) {
        free(s);
        return NULL;
    }
    for (int i = 0; i < 4; i++) {
        *dst[i] = p;
        p = stpcpy(p, v[i]) + 1;
    }
    sibling(s->sbatch, "squeue", s->squeue, sizeof s->squeue);
    sibling(s->sbatch, "scancel", s->scancel, sizeof s->scancel);
    sibling(s->sbatch, "scontrol", s->scontrol, sizeof s->scontrol);
    struct passwd pw, *res = NULL;
    char buf[1024];
    if (getpwuid_r(getuid(), &pw, buf, sizeof buf, &res) == 0 && res)
        snprintf(s->user, sizeof s->user, "%s", pw.pw_name);
    else
        snprintf(s->user, sizeof s->user, "%lu", (unsigned long)getuid());
    lk_log(LK_LOG_INFO, "slurm",
           "Slurm executor: %s, partition %s, %d CPUs per run, at most %d runs, squeue "
           "every %d s; batch runs reach the API at %s and run %s",
           s->sbatch, s->partition[0] ? s->partition : "(default)", s->cfg.cpus,
           s->cfg.max_jobs, s->cfg.poll_s, s->api_url, s->linkage);
    return &s->base;
}
