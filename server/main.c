/*
 * linkaged, the Linkage Studio design service: configuration from flags and environment,
 * wiring of the store, the HTTP server and the job pool, and signal handling.
 *
 * DESIGN: a library may start threads before main() runs (OpenBLAS does, from a
 * constructor), and those have every signal unblocked, so sigwait() in the main thread
 * cannot be relied on. Instead SIGTERM, SIGINT and SIGHUP get a handler that records the
 * signal and posts a semaphore (async-signal-safe), whichever thread runs it; the main
 * thread waits on the semaphore. The signals are blocked while our own threads start,
 * so they inherit the mask and never run the handler. On SIGTERM/SIGINT the main thread
 * stops the HTTP server (no new connections, requests in flight finish within the grace
 * period), stops the job pool, and closes the database after a final checkpoint.
 */
#include <errno.h>
#include <jansson.h>
#include <limits.h>
#include <malloc.h>
#include <semaphore.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "http/http.h"
#include "jobs/job.h"
#include "jobs/slurm.h"
#include "lk/io.h"
#include "lk/log.h"
#include "lk/opts.h"
#include "store/store.h"

struct config {
    const char *bind;
    long port;
    const char *db;
    const char *web;
    const char *migrations;
    long workers;
    long threads;
    long max_connections;
    long per_ip;
    long timeout;
    long grace;
    long secure_cookie;
    int log_level;
    const char *executor;
    const char *slurm_partition, *slurm_api_url, *slurm_sbatch, *slurm_linkage;
    long slurm_cpus, slurm_max_jobs, slurm_poll;
};

static const char usage[] =
    "usage: linkaged [options]\n"
    "\n"
    "The Linkage Studio design service: an HTTP/JSON API over SQLite.\n"
    "Each option can also be set by the environment variable shown; the flag wins.\n"
    "\n";
static const char usage_tail[] =
    "On start it prints one line \"listening on http://ADDR:PORT\" to stdout; logs are\n"
    "JSON lines on stderr. SIGTERM or SIGINT stop it gracefully.\n";

static int fail(const char *fmt, const char *arg)
{
    fprintf(stderr, "linkaged: ");
    fprintf(stderr, fmt, arg);
    fprintf(stderr, "\n");
    return 2;
}

/*
 * The database must be a regular file (through any symbolic link) or not exist yet:
 * SQLite would refuse a device, a FIFO or a directory only after leaving a journal
 * beside it, and would take "-" for a file of that name. 0, or 2 after a message.
 */
static int check_db_path(const char *path)
{
    struct stat st;
    int dash = strcmp(path, "-") == 0;
    if (!dash && (stat(path, &st) != 0 || S_ISREG(st.st_mode)))
        return 0; /* a new file, or a path store_open() reports on */
    const char *kind = dash                   ? "standard output"
                       : S_ISDIR(st.st_mode)  ? "a directory"
                       : S_ISCHR(st.st_mode)  ? "a character device"
                       : S_ISBLK(st.st_mode)  ? "a block device"
                       : S_ISFIFO(st.st_mode) ? "a FIFO"
                                              : "not a regular file";
    fprintf(stderr, "linkaged: --db %s: %s, not a database file\n", path, kind);
    return 2;
}

static sem_t stop_sem;
static volatile sig_atomic_t last_signal;

static void on_signal(int sig)
{
    last_signal = sig;
    sem_post(&stop_sem);
}

/* ------------------------------------------------------------------------------------ */
/* Self-test                                                                            */
/* ------------------------------------------------------------------------------------ */

static int check_sha(const char *in, size_t len, const char *hex)
{
    uint8_t h[32];
    char out[65];
    store_sha256(in, len, h);
    for (int i = 0; i < 32; i++)
        snprintf(out + 2 * i, 3, "%02x", h[i]);
    if (strcmp(out, hex) == 0)
        return 0;
    fprintf(stderr, "self-test: sha256 of %zu bytes: got %s, want %s\n", len, out, hex);
    return 1;
}

static int self_test(void)
{
    int failed = 0;
    failed += check_sha(
        "", 0, "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855");
    failed += check_sha(
        "abc", 3, "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
    const char *m448 = "abcdbcdecdefdefgefghfghighijhijkijkljklmklmnlmnomnopnopq";
    failed +=
        check_sha(m448, strlen(m448),
                  "248d6a61d20638b8e5c026930c3e6039a33ce45964ff2167f6ecedd419db06c1");
    char *mil = malloc(1000000);
    if (mil) {
        memset(mil, 'a', 1000000);
        failed +=
            check_sha(mil, 1000000,
                      "cdc76e5c9914fb9281a1c7e284d73e67f1809a48a497200e046d39ccc7112cd0");
        free(mil);
    }
    /* 55 and 56 bytes straddle the one-block padding limit. */
    char b55[56], b56[57];
    memset(b55, 'a', 55);
    memset(b56, 'a', 56);
    failed += check_sha(
        b55, 55, "9f4390f8d30c2dd92ec9f095b65e2b9ae9b0a925a5258e241c9f1e910f734318");
    failed += check_sha(
        b56, 56, "b35439a4ac6f0948b6d6f9e3c6af0f5f590ce20f1bde7090ef7970686ec6738a");

    char err[256];
    if (http_routes_check(err, sizeof err) != 0) {
        fprintf(stderr, "self-test: %s\n", err);
        failed++;
    }
    const char *deep = "{\"a\":[[\"]]]]\\\"\"]]}";
    if (lk_io_json_depth(deep, strlen(deep), 100, NULL, NULL) != 3) {
        fprintf(stderr, "self-test: json depth: strings are not skipped\n");
        failed++;
    }
    json_t *doc = http_openapi();
    if (!doc || json_object_size(json_object_get(doc, "paths")) == 0) {
        fprintf(stderr, "self-test: the OpenAPI document is empty\n");
        failed++;
    }
    json_decref(doc);
    printf("self-test: %s\n", failed ? "FAILED" : "ok");
    return failed ? 1 : 0;
}

/* ------------------------------------------------------------------------------------ */
/* Main                                                                                 */
/* ------------------------------------------------------------------------------------ */

/* True when `prog` names an executable file, or one is found in PATH. */
static int find_program(const char *prog)
{
    if (strchr(prog, '/'))
        return access(prog, X_OK) == 0;
    const char *path = getenv("PATH");
    if (!path)
        path = "/usr/local/bin:/usr/bin:/bin";
    char buf[PATH_MAX];
    for (const char *p = path; *p;) {
        const char *c = strchr(p, ':');
        size_t n = c ? (size_t)(c - p) : strlen(p);
        snprintf(buf, sizeof buf, "%.*s/%s", (int)n, n ? p : ".", prog);
        if (access(buf, X_OK) == 0)
            return 1;
        if (!c)
            break;
        p = c + 1;
    }
    return 0;
}

/* The linkage program next to this one (`buf`), or "linkage" from PATH. */
static const char *default_linkage(char *buf, size_t n)
{
    char self[PATH_MAX];
    ssize_t k = readlink("/proc/self/exe", self, sizeof self - 1);
    if (k > 0) {
        self[k] = '\0';
        char *slash = strrchr(self, '/');
        if (slash) {
            *slash = '\0';
            snprintf(buf, n, "%s/linkage", self);
            if (access(buf, X_OK) == 0)
                return buf;
        }
    }
    return "linkage";
}

/* OpenBLAS: keep it on the calling thread; the workers are the parallelism. */
void openblas_set_num_threads(int n);

int main(int argc, char **argv)
{
    /* Blocks of 1 MiB and more (argon2's 19 MiB, motion and candidate buffers) come
     * from mmap and go back to the system when freed, instead of glibc's growing
     * threshold keeping them in the heap: the daemon's memory stays flat. */
    mallopt(M_MMAP_THRESHOLD, 1 << 20);
    openblas_set_num_threads(1);
    long cores = sysconf(_SC_NPROCESSORS_ONLN);
    if (cores < 1)
        cores = 1;
    const char *log_level = "info";
    struct config cfg = {
        .bind = "127.0.0.1",
        .port = 8080,
        .db = "var/linkage.db",
        .web = "web",
        .migrations = "migrations",
        .workers = cores,
        .threads = cores * 4 < 4    ? 4
                   : cores * 4 > 16 ? 16
                                    : cores * 4,
        .max_connections = 512,
        .per_ip = 64,
        .timeout = 30,
        .grace = 10,
        .executor = "local",
        .slurm_sbatch = "sbatch",
        .slurm_cpus = 1,
        .slurm_max_jobs = 64,
        .slurm_poll = 15,
    };
    int want_self_test = 0, want_help = 0;
    /* Flags and their variables (lk/opts.h): the variable first, the flag wins. */
    struct lk_opt opts[] = {
        {"--bind", "ADDR", LK_OPT_STRING, &cfg.bind, .flags = LK_OPT_NONEMPTY,
         .env = "LINKAGED_BIND", .help = "address to listen on (default 127.0.0.1)"},
        {"--port", "N", LK_OPT_INT, &cfg.port, .lo = 0, .hi = 65535,
         .env = "LINKAGED_PORT", .help = "TCP port, 0 picks a free one (default 8080)"},
        {"--db", "FILE", LK_OPT_STRING, &cfg.db, .flags = LK_OPT_NONEMPTY,
         .env = "LINKAGED_DB",
         .help =
             "SQLite database, created with its directories (default var/linkage.db)"},
        {"--web", "DIR", LK_OPT_STRING, &cfg.web, .flags = LK_OPT_NONEMPTY,
         .env = "LINKAGED_WEB", .help = "static files of the front end (default web)"},
        {"--migrations", "DIR", LK_OPT_STRING, &cfg.migrations, .flags = LK_OPT_NONEMPTY,
         .env = "LINKAGED_MIGRATIONS",
         .help = "schema migrations NNNN_name.sql (default migrations)"},
        {"--workers", "N", LK_OPT_INT, &cfg.workers, .lo = 1, .hi = 256,
         .env = "LINKAGED_WORKERS",
         .help = "optimization worker threads (default: the number of cores)"},
        {"--threads", "N", LK_OPT_INT, &cfg.threads, .lo = 1, .hi = 256,
         .env = "LINKAGED_THREADS", .help = "HTTP threads (default 4 per core, 4..16)"},
        {"--max-connections", "N", LK_OPT_INT, &cfg.max_connections, .lo = 1,
         .hi = 100000, .env = "LINKAGED_MAX_CONNECTIONS",
         .help = "open connections in all (default 512)"},
        {"--per-ip-connections", "N", LK_OPT_INT, &cfg.per_ip, .lo = 1, .hi = 100000,
         .env = "LINKAGED_PER_IP_CONNECTIONS",
         .help = "open connections per client address (default 64)"},
        {"--timeout", "S", LK_OPT_INT, &cfg.timeout, .lo = 1, .hi = 3600,
         .env = "LINKAGED_TIMEOUT",
         .help = "idle connection timeout, seconds (default 30)"},
        {"--shutdown-grace", "S", LK_OPT_INT, &cfg.grace, .lo = 0, .hi = 3600,
         .env = "LINKAGED_SHUTDOWN_GRACE",
         .help = "time requests in flight get at shutdown, seconds (default 10)"},
        {"--secure-cookie", "0|1", LK_OPT_INT, &cfg.secure_cookie, .lo = 0, .hi = 1,
         .env = "LINKAGED_SECURE_COOKIE",
         .help = "mark the session cookie Secure; set 1 behind a TLS proxy (default 0)"},
        {"--log-level", "L", LK_OPT_STRING, &log_level, .flags = LK_OPT_NONEMPTY,
         .env = "LINKAGED_LOG_LEVEL",
         .help = "error, warn, info or debug (default info)"},
        {"--executor", "E", LK_OPT_STRING, &cfg.executor, .flags = LK_OPT_NONEMPTY,
         .env = "LINKAGED_EXECUTOR",
         .help =
             "where optimization jobs run: local (worker threads) or slurm (one sbatch "
             "batch run per job; docs/DEPLOY.md) (default local)"},
        {"--slurm-partition", "P", LK_OPT_STRING, &cfg.slurm_partition,
         .flags = LK_OPT_NONEMPTY, .env = "LINKAGED_SLURM_PARTITION",
         .help =
             "partition of the batch runs (default: the cluster's default partition)"},
        {"--slurm-api-url", "URL", LK_OPT_STRING, &cfg.slurm_api_url,
         .flags = LK_OPT_NONEMPTY, .env = "LINKAGED_SLURM_API_URL",
         .help = "how batch runs reach this daemon, http only (default http://BIND:PORT, "
                 "the host name for a wildcard BIND)"},
        {"--slurm-sbatch", "PATH", LK_OPT_STRING, &cfg.slurm_sbatch,
         .flags = LK_OPT_NONEMPTY, .env = "LINKAGED_SLURM_SBATCH",
         .help = "the sbatch program; squeue, scancel and scontrol are taken from its "
                 "directory (default sbatch)"},
        {"--slurm-linkage", "PATH", LK_OPT_STRING, &cfg.slurm_linkage,
         .flags = LK_OPT_NONEMPTY, .env = "LINKAGED_SLURM_LINKAGE",
         .help = "the linkage program on the compute nodes (default: the one next to "
                 "linkaged)"},
        {"--slurm-cpus", "N", LK_OPT_INT, &cfg.slurm_cpus, .lo = 1, .hi = 1024,
         .env = "LINKAGED_SLURM_CPUS",
         .help = "CPUs per batch run, its evaluation threads (default 1)"},
        {"--slurm-max-jobs", "N", LK_OPT_INT, &cfg.slurm_max_jobs, .lo = 1, .hi = 100000,
         .env = "LINKAGED_SLURM_MAX_JOBS",
         .help = "batch runs in flight at most (default 64)"},
        {"--slurm-poll", "S", LK_OPT_INT, &cfg.slurm_poll, .lo = 1, .hi = 3600,
         .env = "LINKAGED_SLURM_POLL",
         .help = "seconds between squeue calls (default 15)"},
        {"--self-test", NULL, LK_OPT_FLAG, &want_self_test,
         .help = "check built-in invariants (SHA-256, routes) and exit"},
        {"--help", NULL, LK_OPT_FLAG, &want_help, .help = "this text"},
        LK_OPT_END};
    struct lk_opts spec = {
        .prog = "linkaged", .usage = usage, .tail = usage_tail, .opts = opts};
    int parsed = lk_opts_env(&spec);
    if (parsed == LK_OPTS_OK)
        parsed = lk_opts_parse(&spec, argc, argv);
    if (parsed != LK_OPTS_OK)
        return parsed == LK_OPTS_HELP ? 0 : 2;
    if (!want_self_test && check_db_path(cfg.db) != 0)
        return 2;
    cfg.log_level = lk_log_parse_level(log_level);
    if (cfg.log_level < 0)
        return fail("--log-level: '%s' is not error, warn, info or debug", log_level);
    int on_slurm = 0;
    char linkage[PATH_MAX] = "";
    if (strcmp(cfg.executor, "slurm") == 0) {
        on_slurm = 1;
        if (!want_self_test && !find_program(cfg.slurm_sbatch))
            return fail("--executor slurm: cannot find the sbatch program '%s' (set "
                        "--slurm-sbatch)",
                        cfg.slurm_sbatch);
        if (cfg.slurm_api_url && strncmp(cfg.slurm_api_url, "http://", 7) != 0)
            return fail("--slurm-api-url: '%s' is not an http:// URL", cfg.slurm_api_url);
        if (!cfg.slurm_linkage)
            cfg.slurm_linkage = default_linkage(linkage, sizeof linkage);
    } else if (strcmp(cfg.executor, "local") != 0) {
        return fail("--executor: '%s' is not local or slurm", cfg.executor);
    }
    lk_log_set_level((enum lk_log_level)cfg.log_level);
    lk_io_track_json();
    json_object_seed(0);
    if (want_self_test)
        return self_test();

    char err[512];
    if (http_routes_check(err, sizeof err) != 0)
        return fail("route table: %s", err);

    /* Our threads start with the signals blocked; the handler runs elsewhere. */
    sigset_t sigs;
    sigemptyset(&sigs);
    sigaddset(&sigs, SIGTERM);
    sigaddset(&sigs, SIGINT);
    sigaddset(&sigs, SIGHUP);
    sem_init(&stop_sem, 0, 0);
    struct sigaction sa;
    memset(&sa, 0, sizeof sa);
    sa.sa_handler = on_signal;
    sigemptyset(&sa.sa_mask);
    sigaction(SIGTERM, &sa, NULL);
    sigaction(SIGINT, &sa, NULL);
    sigaction(SIGHUP, &sa, NULL);
    pthread_sigmask(SIG_BLOCK, &sigs, NULL);
    signal(SIGPIPE, SIG_IGN);

    if (store_open(cfg.db, cfg.migrations, err, sizeof err) != 0)
        return fail("%s", err);
    lk_log(LK_LOG_INFO, "main", "database %s at schema version %d", cfg.db,
             store_schema_version());
    if (http_auth_init(2, (int)cfg.secure_cookie) != 0) {
        store_close();
        return fail("%s", "cannot initialise password hashing");
    }
    if (http_static_init(cfg.web) != 0)
        lk_log(LK_LOG_WARN, "main", "web directory %s not found: serving the API only",
                 cfg.web);

    struct http_config hc = {
        .bind = cfg.bind,
        .port = (int)cfg.port,
        .web_dir = cfg.web,
        .threads = (int)cfg.threads,
        .connection_limit = (int)cfg.max_connections,
        .per_ip_limit = (int)cfg.per_ip,
        .timeout_s = (int)cfg.timeout,
    };
    int port = 0;
    struct http_server *srv = http_server_start(&hc, &port, err, sizeof err);
    if (!srv) {
        http_auth_release();
        store_close();
        return fail("%s", err);
    }
    char api_url[300];
    if (cfg.slurm_api_url) {
        snprintf(api_url, sizeof api_url, "%s", cfg.slurm_api_url);
    } else if (strcmp(cfg.bind, "0.0.0.0") == 0 || strcmp(cfg.bind, "::") == 0) {
        char host[256] = "localhost";
        gethostname(host, sizeof host - 1);
        snprintf(api_url, sizeof api_url, "http://%s:%d", host, port);
    } else {
        snprintf(api_url, sizeof api_url, strchr(cfg.bind, ':') ? "http://[%s]:%d"
                                                                 : "http://%s:%d",
                 cfg.bind, port);
    }
    struct slurm_config sc = {.partition = cfg.slurm_partition,
                              .api_url = api_url,
                              .sbatch = cfg.slurm_sbatch,
                              .linkage = cfg.slurm_linkage,
                              .cpus = (int)cfg.slurm_cpus,
                              .max_jobs = (int)cfg.slurm_max_jobs,
                              .poll_s = (int)cfg.slurm_poll};
    struct job_executor *ex =
        on_slurm ? slurm_exec_new(&sc) : job_local_new((int)cfg.workers);
    struct job_pool *pool = ex ? job_pool_start(ex) : NULL;
    if (!pool) {
        http_server_stop(srv, 0);
        http_auth_release();
        store_close();
        return fail("%s", "cannot start the job pool");
    }
    if (strchr(cfg.bind, ':'))
        printf("listening on http://[%s]:%d\n", cfg.bind, port);
    else
        printf("listening on http://%s:%d\n", cfg.bind, port);
    fflush(stdout);
    if (on_slurm)
        lk_log(LK_LOG_INFO, "main", "listening on %s:%d with %ld HTTP threads; jobs run on Slurm",
                 cfg.bind, port, cfg.threads);
    else
        lk_log(LK_LOG_INFO, "main", "listening on %s:%d with %ld HTTP threads, %ld workers",
                 cfg.bind, port, cfg.threads, cfg.workers);

    pthread_sigmask(SIG_UNBLOCK, &sigs, NULL);
    int sig = 0;
    for (;;) {
        if (sem_wait(&stop_sem) != 0)
            continue; /* EINTR */
        sig = last_signal;
        if (sig == SIGHUP) {
            lk_log(LK_LOG_INFO, "main", "SIGHUP ignored (nothing to reload)");
            continue;
        }
        break;
    }
    lk_log(LK_LOG_INFO, "main", "%s: stopping", sig == SIGINT ? "SIGINT" : "SIGTERM");
    http_server_stop(srv, (int)cfg.grace * 1000);
    job_pool_stop(pool);
    http_designs_release();
    http_static_release();
    http_auth_release();
    store_close();
    lk_log(LK_LOG_INFO, "main", "stopped");
    sem_destroy(&stop_sem);
    return 0;
}
