/*
 * libFuzzer harness for the daemon's request handling without sockets: the input is a
 * raw HTTP/1.1 request ("METHOD TARGET HTTP/1.1", header lines, a blank line, the body),
 * parsed as libmicrohttpd would (fake_mhd.c) and run through the real access handler of
 * http_server.c: routing, 404/405, the Content-Length and chunked body caps (413), the
 * body collection in pieces, authentication from the Authorization header or the
 * session cookie (http_auth.c against a fake store), the CSRF check, the JSON body
 * parser and shape check, static files from a temporary web directory, and the real
 * service and account handlers; the other handlers are stubs (stub_handlers.c). The
 * body's piece size and an early client disconnect come from a hash of the input.
 *
 * Every answer is checked: one response per request, never 500, JSON bodies that parse,
 * error bodies with a code and a message free of control characters, Allow on 405,
 * WWW-Authenticate on 401, cookies HttpOnly and SameSite=Strict, static files only from
 * inside the web directory, and no file descriptor or memory left behind.
 */
#include <fcntl.h>
#include <limits.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "fake_backend.h"
#include "fake_mhd.h"
#include "fuzz.h"
#include "http/http.h"

static char web_dir[PATH_MAX];

static uint32_t hash(const uint8_t *d, size_t n)
{
    uint32_t h = 2166136261u;
    for (size_t i = 0; i < n; i++)
        h = (h ^ d[i]) * 16777619u;
    return h;
}

static void put_file(const char *rel, const char *text)
{
    char path[PATH_MAX + 64];
    snprintf(path, sizeof path, "%s/%s", web_dir, rel);
    FILE *f = fopen(path, "w");
    FUZZ_CHECK(f != NULL, "cannot write %s", path);
    fputs(text, f);
    fclose(f);
}

/* Only directories this harness makes are removed. */
static int ours(const char *dir)
{
    return strstr(dir, "/lkfuzz-web") != NULL && !strstr(dir, "..") && !strchr(dir, '\'');
}

static void remove_web(void)
{
    char cmd[PATH_MAX + 16];
    if (web_dir[0] && ours(web_dir)) {
        snprintf(cmd, sizeof cmd, "rm -rf '%s'", web_dir);
        if (system(cmd) != 0)
            fprintf(stderr, "could not remove %s\n", web_dir);
    }
}

static void make_web(void)
{
    /* FUZZ_WEB_DIR (set by run.sh, under the build directory) is made afresh; otherwise a
     * temporary directory, removed at exit (a crash leaves it behind). */
    const char *dir = getenv("FUZZ_WEB_DIR");
    if (dir && *dir) {
        FUZZ_CHECK(ours(dir) && strlen(dir) < sizeof web_dir,
                   "FUZZ_WEB_DIR must name a .../lkfuzz-web* directory");
        snprintf(web_dir, sizeof web_dir, "%s", dir);
        remove_web();
        FUZZ_CHECK(mkdir(web_dir, 0755) == 0, "cannot make %s", web_dir);
    } else {
        snprintf(web_dir, sizeof web_dir, "/tmp/lkfuzz-web-XXXXXX");
        FUZZ_CHECK(mkdtemp(web_dir) != NULL, "mkdtemp");
        atexit(remove_web);
    }
    char path[PATH_MAX + 64];
    put_file("index.html", "<!doctype html><title>Linkage Studio</title>\n");
    put_file("app.js", "export const x = 1;\n");
    put_file(".hidden", "secret\n");
    snprintf(path, sizeof path, "%s/sub", web_dir);
    FUZZ_CHECK(mkdir(path, 0755) == 0, "mkdir");
    put_file("sub/index.html", "<p>sub</p>\n");
    put_file("sub/style.css", "p{}\n");
    /* Ways out of the directory the server must refuse. */
    snprintf(path, sizeof path, "%s/out", web_dir);
    FUZZ_CHECK(symlink("/etc", path) == 0, "symlink");
    snprintf(path, sizeof path, "%s/passwd", web_dir);
    FUZZ_CHECK(symlink("/etc/passwd", path) == 0, "symlink");
    snprintf(path, sizeof path, "%s/fifo", web_dir);
    FUZZ_CHECK(mkfifo(path, 0644) == 0, "mkfifo");
}

int LLVMFuzzerInitialize(int *argc, char ***argv)
{
    (void)argc;
    (void)argv;
    /* The daemon logs JSON lines on stderr (FILE *); sanitizer and FUZZ_CHECK reports
     * go to fd 2 directly and stay visible. FUZZ_HTTP_LOG=1 keeps the log. */
    if (!getenv("FUZZ_HTTP_LOG")) {
        FILE *null = fopen("/dev/null", "w");
        if (null)
            stderr = null;
    }
    make_web();
    char real[PATH_MAX];
    FUZZ_CHECK(realpath(web_dir, real) != NULL, "realpath");
    snprintf(web_dir, sizeof web_dir, "%s", real);
    fake_mhd_file_root = web_dir;
    FUZZ_CHECK(http_auth_init(2, 0) == 0, "http_auth_init");
    FUZZ_CHECK(http_static_init(web_dir) == 0, "http_static_init");
    struct http_config cfg = {.bind = "127.0.0.1",
                              .port = 0,
                              .web_dir = web_dir,
                              .threads = 1,
                              .connection_limit = 16,
                              .per_ip_limit = 8,
                              .timeout_s = 5};
    char err[256];
    int port = 0;
    FUZZ_CHECK(http_server_start(&cfg, &port, err, sizeof err) != NULL, "start: %s", err);
    return 0;
}

static void check_error_body(const struct fake_request *rq, const struct fake_response *r,
                             json_t *doc)
{
    json_t *e = json_object_get(doc, "error");
    FUZZ_CHECK(json_is_object(e), "%s %s: %u without an error object: %s", rq->method,
               rq->url, r->status, r->body);
    const char *code = json_string_value(json_object_get(e, "code"));
    const char *msg = json_string_value(json_object_get(e, "message"));
    FUZZ_CHECK(code && *code && msg, "%s %s: error without code or message: %s",
               rq->method, rq->url, r->body);
    for (const unsigned char *p = (const unsigned char *)msg; *p; p++)
        FUZZ_CHECK(*p >= 0x20 && *p != 0x7f, "control byte %#x in an error message: %s",
                   *p, r->body);
    FUZZ_CHECK(strlen(msg) <= 300, "error message of %zu bytes", strlen(msg));
    json_t *field = json_object_get(e, "field");
    if (field) {
        FUZZ_CHECK(json_is_string(field), "field is not a string");
        for (const unsigned char *p = (const unsigned char *)json_string_value(field); *p;
             p++)
            FUZZ_CHECK(*p >= 0x20 && *p != 0x7f, "control byte in an error field");
    }
}

static void check_response(const struct fake_request *rq, const struct fake_response *r)
{
    FUZZ_CHECK(r->status != 500, "%s %s answered 500: %s", rq->method, rq->url,
               r->body ? r->body : "(file)");
    const char *ctype = fake_response_header(r, "Content-Type");
    FUZZ_CHECK(fake_response_header(r, "X-Content-Type-Options") != NULL,
               "no X-Content-Type-Options");
    if (r->status == 204 || r->status == 304)
        FUZZ_CHECK(!r->from_fd && r->body_len == 0 && !ctype, "%u with a body",
                   r->status);
    if (r->status == 405)
        FUZZ_CHECK(fake_response_header(r, "Allow") != NULL, "405 without Allow");
    /* Missing or bad credentials name the scheme; a failed sign-in (a form, not an
     * HTTP authentication scheme) answers 401 invalid_credentials without it. */
    if (r->status == 401 && r->body && !strstr(r->body, "\"invalid_credentials\""))
        FUZZ_CHECK(fake_response_header(r, "WWW-Authenticate") != NULL,
                   "401 without WWW-Authenticate: %s", r->body);
    for (int i = 0; i < r->n_headers; i++)
        if (strcasecmp(r->headers[i].key, "Set-Cookie") == 0)
            FUZZ_CHECK(strstr(r->headers[i].value, "HttpOnly") &&
                           strstr(r->headers[i].value, "SameSite=Strict"),
                       "cookie without HttpOnly/SameSite: %s", r->headers[i].value);
    if (r->from_fd) {
        FUZZ_CHECK(r->status == 200, "file answer with %u", r->status);
        FUZZ_CHECK(!strcmp(rq->method, "GET") || !strcmp(rq->method, "HEAD"),
                   "file for %s", rq->method);
        return;
    }
    if (r->status >= 400)
        FUZZ_CHECK(ctype && strncmp(ctype, "application/json", 16) == 0,
                   "%s %s: error %u as %s", rq->method, rq->url, r->status,
                   ctype ? ctype : "(none)");
    if (ctype && strncmp(ctype, "application/json", 16) == 0) {
        json_error_t je;
        json_t *doc = json_loadb(r->body, r->body_len, 0, &je);
        FUZZ_CHECK(doc != NULL, "%s %s: response is not JSON (%s): %s", rq->method,
                   rq->url, je.text, r->body);
        if (r->status >= 400)
            check_error_body(rq, r, doc);
        json_decref(doc);
    }
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    /* The lowest free descriptor before and after: a leak moves it. */
    int fd_before = dup(0);
    close(fd_before);
    struct fake_request rq;
    if (fake_request_parse((const char *)data, size, &rq) != 0) {
        fake_request_release(&rq);
        return 0;
    }
    uint32_t h = hash(data, size);
    rq.chunk = (h & 3) == 0 ? 0 : 1 + (h >> 2) % 97;
    rq.abort_after = ((h >> 10) & 15) == 0 ? 1 + (int)((h >> 14) % 3) : 0;

    struct fake_response resp;
    if (fake_mhd_run(&rq, &resp))
        check_response(&rq, &resp);
    fake_response_release(&resp);
    fake_request_release(&rq);

    int fd = dup(0);
    close(fd);
    FUZZ_CHECK(fd == fd_before, "a file descriptor was left open (next free %d, was %d)",
               fd, fd_before);
    return 0;
}
