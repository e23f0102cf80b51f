/*
 * The libmicrohttpd stand-in (fake_mhd.h). Only the calls server/http makes exist; an
 * option or call the daemon starts to use that is not here fails to link or aborts with
 * a message, so the fake cannot silently drift from the server.
 */
#include <ctype.h>
#include <microhttpd.h>
#include <netinet/in.h>
#include <stdarg.h>
#include <string.h>
#include <strings.h>
#include <sys/stat.h>
#include <unistd.h>

#include "fake_mhd.h"
#include "fuzz.h"

struct MHD_Daemon {
    MHD_AccessHandlerCallback dh;
    void *dh_cls;
    MHD_RequestCompletedCallback nc;
    void *nc_cls;
    uint16_t port;
};

struct MHD_Connection {
    const struct fake_request *rq;
    struct fake_response *resp;
    struct sockaddr_in addr;
    union MHD_ConnectionInfo info;
};

struct MHD_Response {
    char *buf;
    size_t len;
    int must_free;
    int fd;
    uint64_t fd_size;
    struct fake_kv headers[FAKE_MAX_VALUES];
    int n_headers;
};

static struct MHD_Daemon *the_daemon;

static void free_kvs(struct fake_kv *kv, int n)
{
    for (int i = 0; i < n; i++) {
        free(kv[i].key);
        free(kv[i].value);
    }
}
const char *fake_mhd_file_root;

/* ------------------------------------------------------------------------------------ */
/* Daemon                                                                               */
/* ------------------------------------------------------------------------------------ */

struct MHD_Daemon *MHD_start_daemon(unsigned int flags, uint16_t port,
                                    MHD_AcceptPolicyCallback apc, void *apc_cls,
                                    MHD_AccessHandlerCallback dh, void *dh_cls, ...)
{
    (void)flags;
    (void)apc_cls;
    FUZZ_CHECK(apc == NULL, "accept policy callbacks are not faked");
    FUZZ_CHECK(the_daemon == NULL, "one daemon at a time");
    struct MHD_Daemon *d = calloc(1, sizeof *d);
    FUZZ_CHECK(d != NULL, "out of memory");
    d->dh = dh;
    d->dh_cls = dh_cls;
    d->port = port ? port : 8080;
    va_list ap;
    va_start(ap, dh_cls);
    for (;;) {
        int opt = va_arg(ap, int);
        if (opt == MHD_OPTION_END)
            break;
        switch (opt) {
        case MHD_OPTION_EXTERNAL_LOGGER:
            (void)va_arg(ap, MHD_LogCallback);
            (void)va_arg(ap, void *);
            break;
        case MHD_OPTION_SOCK_ADDR:
            (void)va_arg(ap, struct sockaddr *);
            break;
        case MHD_OPTION_THREAD_POOL_SIZE:
        case MHD_OPTION_CONNECTION_LIMIT:
        case MHD_OPTION_PER_IP_CONNECTION_LIMIT:
        case MHD_OPTION_CONNECTION_TIMEOUT:
            (void)va_arg(ap, unsigned int);
            break;
        case MHD_OPTION_CONNECTION_MEMORY_LIMIT:
            (void)va_arg(ap, size_t);
            break;
        case MHD_OPTION_NOTIFY_COMPLETED:
            d->nc = va_arg(ap, MHD_RequestCompletedCallback);
            d->nc_cls = va_arg(ap, void *);
            break;
        default:
            FUZZ_CHECK(0, "fake_mhd: MHD_start_daemon option %d is not faked; add it",
                       opt);
        }
    }
    va_end(ap);
    the_daemon = d;
    return d;
}

const union MHD_DaemonInfo *MHD_get_daemon_info(struct MHD_Daemon *daemon,
                                                enum MHD_DaemonInfoType info_type, ...)
{
    static union MHD_DaemonInfo info;
    if (info_type != MHD_DAEMON_INFO_BIND_PORT)
        return NULL;
    info.port = daemon->port;
    return &info;
}

MHD_socket MHD_quiesce_daemon(struct MHD_Daemon *daemon)
{
    (void)daemon;
    return MHD_INVALID_SOCKET;
}

void MHD_stop_daemon(struct MHD_Daemon *daemon)
{
    if (daemon == the_daemon)
        the_daemon = NULL;
    free(daemon);
}

/* ------------------------------------------------------------------------------------ */
/* Connection values                                                                    */
/* ------------------------------------------------------------------------------------ */

static const char *find(const struct fake_kv *kv, int n, const char *key, int caseless)
{
    for (int i = 0; i < n; i++)
        if (caseless ? strcasecmp(kv[i].key, key) == 0 : strcmp(kv[i].key, key) == 0)
            return kv[i].value;
    return NULL;
}

const char *MHD_lookup_connection_value(struct MHD_Connection *connection,
                                        enum MHD_ValueKind kind, const char *key)
{
    const struct fake_request *rq = connection->rq;
    FUZZ_CHECK(key != NULL, "lookup without a key");
    const char *v = NULL;
    if (!v && (kind & MHD_HEADER_KIND))
        v = find(rq->headers, rq->n_headers, key, 1);
    if (!v && (kind & MHD_COOKIE_KIND))
        v = find(rq->cookies, rq->n_cookies, key, 0);
    if (!v && (kind & MHD_GET_ARGUMENT_KIND))
        v = find(rq->args, rq->n_args, key, 0);
    return v;
}

const union MHD_ConnectionInfo *
MHD_get_connection_info(struct MHD_Connection *connection,
                        enum MHD_ConnectionInfoType info_type, ...)
{
    if (info_type != MHD_CONNECTION_INFO_CLIENT_ADDRESS)
        return NULL;
    connection->info.client_addr = (struct sockaddr *)&connection->addr;
    return &connection->info;
}

/* ------------------------------------------------------------------------------------ */
/* Responses                                                                            */
/* ------------------------------------------------------------------------------------ */

struct MHD_Response *MHD_create_response_from_buffer(size_t size, void *buffer,
                                                     enum MHD_ResponseMemoryMode mode)
{
    struct MHD_Response *r = calloc(1, sizeof *r);
    if (!r)
        return NULL;
    FUZZ_CHECK(size == 0 || buffer != NULL, "response of %zu bytes without a buffer",
               size);
    r->fd = -1;
    if (mode == MHD_RESPMEM_MUST_COPY) {
        r->buf = malloc(size + 1);
        FUZZ_CHECK(r->buf != NULL, "out of memory");
        memcpy(r->buf, buffer, size);
        r->must_free = 1;
    } else {
        r->buf = buffer;
        r->must_free = mode == MHD_RESPMEM_MUST_FREE;
    }
    r->len = size;
    return r;
}

struct MHD_Response *MHD_create_response_from_fd64(uint64_t size, int fd)
{
    struct stat sb;
    FUZZ_CHECK(fd >= 0 && fstat(fd, &sb) == 0, "response from a bad file descriptor %d",
               fd);
    FUZZ_CHECK(S_ISREG(sb.st_mode) && (uint64_t)sb.st_size == size,
               "file response of %llu bytes for a file of %lld", (unsigned long long)size,
               (long long)sb.st_size);
    if (fake_mhd_file_root) {
        char link[64], path[4096];
        snprintf(link, sizeof link, "/proc/self/fd/%d", fd);
        ssize_t n = readlink(link, path, sizeof path - 1);
        FUZZ_CHECK(n > 0, "readlink %s", link);
        path[n] = '\0';
        size_t rn = strlen(fake_mhd_file_root);
        FUZZ_CHECK(strncmp(path, fake_mhd_file_root, rn) == 0 && path[rn] == '/',
                   "served %s, outside %s", path, fake_mhd_file_root);
        FUZZ_CHECK(!strstr(path + rn, "/."), "served the hidden file %s", path);
    }
    struct MHD_Response *r = calloc(1, sizeof *r);
    if (!r)
        return NULL;
    r->fd = fd;
    r->fd_size = size;
    return r;
}

enum MHD_Result MHD_add_response_header(struct MHD_Response *response, const char *header,
                                        const char *content)
{
    FUZZ_CHECK(header && content, "header without name or value");
    FUZZ_CHECK(header[0] && !strpbrk(header, " \t\r\n:"), "bad header name '%s'", header);
    FUZZ_CHECK(!strpbrk(content, "\r\n"), "header %s carries a line break: '%s'", header,
               content);
    for (const unsigned char *p = (const unsigned char *)content; *p; p++)
        FUZZ_CHECK(*p >= 0x20 || *p == '\t', "header %s carries control byte %#x", header,
                   *p);
    if (response->n_headers >= FAKE_MAX_VALUES)
        return MHD_NO;
    response->headers[response->n_headers].key = strdup(header);
    response->headers[response->n_headers].value = strdup(content);
    response->n_headers++;
    return MHD_YES;
}

void MHD_destroy_response(struct MHD_Response *response)
{
    if (!response)
        return;
    if (response->must_free)
        free(response->buf);
    if (response->fd >= 0)
        close(response->fd);
    free_kvs(response->headers, response->n_headers);
    free(response);
}

enum MHD_Result MHD_queue_response(struct MHD_Connection *connection,
                                   unsigned int status_code,
                                   struct MHD_Response *response)
{
    struct fake_response *out = connection->resp;
    FUZZ_CHECK(response != NULL, "queue without a response");
    FUZZ_CHECK(!out->queued, "a second response queued (status %u after %u)", status_code,
               out->status);
    FUZZ_CHECK(status_code >= 100 && status_code <= 599, "status %u", status_code);
    out->queued = 1;
    out->status = status_code;
    for (int i = 0; i < response->n_headers; i++) {
        out->headers[i].key = strdup(response->headers[i].key);
        out->headers[i].value = strdup(response->headers[i].value);
    }
    out->n_headers = response->n_headers;
    if (response->fd >= 0) {
        out->from_fd = 1;
    } else {
        out->body = malloc(response->len + 1);
        FUZZ_CHECK(out->body != NULL, "out of memory");
        if (response->len)
            memcpy(out->body, response->buf, response->len);
        out->body[response->len] = '\0';
        out->body_len = response->len;
    }
    return MHD_YES;
}

const char *fake_response_header(const struct fake_response *resp, const char *name)
{
    return find(resp->headers, resp->n_headers, name, 1);
}

void fake_response_release(struct fake_response *resp)
{
    free_kvs(resp->headers, resp->n_headers);
    free(resp->body);
    memset(resp, 0, sizeof *resp);
}

/* ------------------------------------------------------------------------------------ */
/* Request parsing, as libmicrohttpd does it                                           */
/* ------------------------------------------------------------------------------------ */

static int hexval(int c)
{
    if (c >= '0' && c <= '9')
        return c - '0';
    c = tolower(c);
    return c >= 'a' && c <= 'f' ? c - 'a' + 10 : -1;
}

/* Percent-decode `n` bytes of `s` (and '+' as space when `plus`) into a new string. */
static char *unescape(const char *s, size_t n, int plus)
{
    char *out = malloc(n + 1);
    FUZZ_CHECK(out != NULL, "out of memory");
    size_t k = 0;
    for (size_t i = 0; i < n; i++) {
        if (s[i] == '%' && i + 2 < n && hexval((unsigned char)s[i + 1]) >= 0 &&
            hexval((unsigned char)s[i + 2]) >= 0) {
            out[k++] = (char)(hexval((unsigned char)s[i + 1]) * 16 +
                              hexval((unsigned char)s[i + 2]));
            i += 2;
        } else if (plus && s[i] == '+') {
            out[k++] = ' ';
        } else {
            out[k++] = s[i];
        }
    }
    out[k] = '\0';
    return out; /* a decoded NUL ends the C string, as it does for libmicrohttpd */
}

static void add_kv(struct fake_kv *kv, int *n, char *key, char *value)
{
    if (*n >= FAKE_MAX_VALUES) {
        free(key);
        free(value);
        return;
    }
    kv[*n].key = key;
    kv[*n].value = value;
    (*n)++;
}

static void parse_args(struct fake_request *rq, const char *q, size_t n)
{
    size_t i = 0;
    while (i < n) {
        size_t j = i;
        while (j < n && q[j] != '&')
            j++;
        if (j > i) {
            const char *eq = memchr(q + i, '=', j - i);
            if (eq)
                add_kv(rq->args, &rq->n_args, unescape(q + i, (size_t)(eq - q - i), 1),
                       unescape(eq + 1, (size_t)(q + j - eq - 1), 1));
            else
                add_kv(rq->args, &rq->n_args, unescape(q + i, j - i, 1), NULL);
        }
        i = j + 1;
    }
}

static void parse_cookies(struct fake_request *rq, const char *v)
{
    while (*v) {
        while (*v == ' ' || *v == '\t' || *v == ';')
            v++;
        if (!*v)
            break;
        const char *end = strchr(v, ';');
        size_t n = end ? (size_t)(end - v) : strlen(v);
        const char *eq = memchr(v, '=', n);
        if (eq && eq > v) {
            const char *val = eq + 1;
            size_t vn = n - (size_t)(val - v);
            while (vn > 0 && (val[vn - 1] == ' ' || val[vn - 1] == '\t'))
                vn--;
            if (vn >= 2 && val[0] == '"' && val[vn - 1] == '"') {
                val++;
                vn -= 2;
            }
            add_kv(rq->cookies, &rq->n_cookies, strndup(v, (size_t)(eq - v)),
                   strndup(val, vn));
        }
        v += n;
    }
}

/* Next line of `data` from `*pos`, without its CRLF/LF. 0 when no full line is left. */
static int next_line(const char *data, size_t len, size_t *pos, const char **line,
                     size_t *n)
{
    const char *nl = memchr(data + *pos, '\n', len - *pos);
    if (!nl)
        return 0;
    *line = data + *pos;
    *n = (size_t)(nl - *line);
    if (*n > 0 && (*line)[*n - 1] == '\r')
        (*n)--;
    *pos = (size_t)(nl - data) + 1;
    return 1;
}

int fake_request_parse(const char *data, size_t len, struct fake_request *rq)
{
    memset(rq, 0, sizeof *rq);
    size_t pos = 0, n;
    const char *line;
    if (!next_line(data, len, &pos, &line, &n) || n == 0)
        return -1;
    const char *sp1 = memchr(line, ' ', n);
    if (!sp1 || sp1 == line)
        return -1;
    const char *sp2 = memchr(sp1 + 1, ' ', n - (size_t)(sp1 + 1 - line));
    if (!sp2 || sp2 == sp1 + 1)
        return -1;
    size_t vn = n - (size_t)(sp2 + 1 - line);
    if (!((vn == 8 && memcmp(sp2 + 1, "HTTP/1.1", 8) == 0) ||
          (vn == 8 && memcmp(sp2 + 1, "HTTP/1.0", 8) == 0)))
        return -1;
    for (const char *p = line; p < sp2; p++)
        if ((unsigned char)*p < 0x21 && p != sp1)
            return -1;
    rq->method = strndup(line, (size_t)(sp1 - line));
    rq->version = strndup(sp2 + 1, vn);
    const char *target = sp1 + 1;
    size_t tn = (size_t)(sp2 - target);
    const char *q = memchr(target, '?', tn);
    rq->url = unescape(target, q ? (size_t)(q - target) : tn, 0);
    if (q)
        parse_args(rq, q + 1, tn - (size_t)(q + 1 - target));

    const char *cl = NULL, *te = NULL;
    for (;;) {
        if (!next_line(data, len, &pos, &line, &n))
            return -1; /* headers never end: libmicrohttpd would wait */
        if (n == 0)
            break;
        if (line[0] == ' ' || line[0] == '\t')
            return -1;
        const char *colon = memchr(line, ':', n);
        if (!colon || colon == line)
            return -1;
        for (const char *p = line; p < colon; p++)
            if ((unsigned char)*p <= 0x20 || *p == 0x7f)
                return -1;
        const char *v = colon + 1, *end = line + n;
        while (v < end && (*v == ' ' || *v == '\t'))
            v++;
        while (end > v && (end[-1] == ' ' || end[-1] == '\t'))
            end--;
        char *key = strndup(line, (size_t)(colon - line));
        char *val = strndup(v, (size_t)(end - v));
        if (strcasecmp(key, "Cookie") == 0)
            parse_cookies(rq, val);
        add_kv(rq->headers, &rq->n_headers, key, val);
    }
    cl = find(rq->headers, rq->n_headers, "Content-Length", 1);
    te = find(rq->headers, rq->n_headers, "Transfer-Encoding", 1);
    const char *rest = data + pos;
    size_t rn = len - pos;
    if (te) {
        if (strcasecmp(te, "chunked") != 0)
            return -1;
        rq->body = rest;
        rq->body_len = rn;
    } else if (cl) {
        size_t k = strlen(cl);
        if (k == 0 || k > 19 || strspn(cl, "0123456789") != k)
            return -1;
        unsigned long long want = strtoull(cl, NULL, 10);
        rq->body = rest;
        rq->body_len = want < rn ? (size_t)want : rn;
        rq->incomplete = want > rn;
    }
    return 0;
}

void fake_request_release(struct fake_request *rq)
{
    free(rq->method);
    free(rq->url);
    free(rq->version);
    free_kvs(rq->headers, rq->n_headers);
    free_kvs(rq->cookies, rq->n_cookies);
    free_kvs(rq->args, rq->n_args);
    memset(rq, 0, sizeof *rq);
}

/* ------------------------------------------------------------------------------------ */
/* Driving a request                                                                    */
/* ------------------------------------------------------------------------------------ */

int fake_mhd_run(const struct fake_request *rq, struct fake_response *resp)
{
    struct MHD_Daemon *d = the_daemon;
    FUZZ_CHECK(d != NULL, "no daemon started");
    memset(resp, 0, sizeof *resp);
    struct MHD_Connection c;
    memset(&c, 0, sizeof c);
    c.rq = rq;
    c.resp = resp;
    c.addr.sin_family = AF_INET;
    c.addr.sin_addr.s_addr = htonl(0xC0000201); /* 192.0.2.1 */
    void *con_cls = NULL;
    enum MHD_RequestTerminationCode toe = MHD_REQUEST_TERMINATED_COMPLETED_OK;
    size_t zero = 0;
    enum MHD_Result r =
        d->dh(d->dh_cls, &c, rq->url, rq->method, rq->version, NULL, &zero, &con_cls);
    if (r == MHD_NO) {
        toe = MHD_REQUEST_TERMINATED_WITH_ERROR;
        goto done;
    }
    if (!resp->queued) {
        size_t off = 0;
        int calls = 0;
        while (off < rq->body_len && !resp->queued) {
            if (rq->abort_after > 0 && calls == rq->abort_after) {
                toe = MHD_REQUEST_TERMINATED_CLIENT_ABORT;
                goto done;
            }
            size_t want = rq->body_len - off;
            if (rq->chunk && want > rq->chunk)
                want = rq->chunk;
            size_t left = want;
            r = d->dh(d->dh_cls, &c, rq->url, rq->method, rq->version, rq->body + off,
                      &left, &con_cls);
            if (r == MHD_NO) {
                toe = MHD_REQUEST_TERMINATED_WITH_ERROR;
                goto done;
            }
            FUZZ_CHECK(left < want, "handler consumed %zu of %zu body bytes", want - left,
                       want);
            off += want - left;
            calls++;
        }
        if (rq->incomplete && !resp->queued) {
            toe = MHD_REQUEST_TERMINATED_TIMEOUT_REACHED;
            goto done;
        }
        if (!resp->queued) {
            zero = 0;
            r = d->dh(d->dh_cls, &c, rq->url, rq->method, rq->version, NULL, &zero,
                      &con_cls);
            if (r == MHD_NO) {
                toe = MHD_REQUEST_TERMINATED_WITH_ERROR;
                goto done;
            }
            FUZZ_CHECK(resp->queued,
                       "%s %s: the final call answered MHD_YES without a "
                       "response (the connection would hang)",
                       rq->method, rq->url);
        }
    }
done:
    if (d->nc)
        d->nc(d->nc_cls, &c, &con_cls, toe);
    FUZZ_CHECK(con_cls == NULL, "completion left the request state behind");
    return resp->queued;
}
