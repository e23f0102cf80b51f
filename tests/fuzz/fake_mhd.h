/*
 * A stand-in for libmicrohttpd for the HTTP harnesses: it implements the MHD_* calls
 * server/http uses (daemon start and stop, connection values, responses) without
 * sockets or threads, and drives one request at a time through the access handler and
 * the completion callback that http_server_start() registered, as libmicrohttpd would:
 * a first call after the headers, the body in pieces, a final call, completion. The
 * queued response is checked and kept for the harness.
 *
 * Not thread-safe: one request at a time, from the fuzzing thread.
 */
#ifndef LK_FAKE_MHD_H
#define LK_FAKE_MHD_H

#include <stddef.h>

#define FAKE_MAX_VALUES 32

struct fake_kv {
    char *key, *value; /* owned; value may be NULL (argument without '=') */
};

struct fake_request {
    char *method, *url, *version; /* url: the decoded path, without the query */
    struct fake_kv headers[FAKE_MAX_VALUES], cookies[FAKE_MAX_VALUES],
        args[FAKE_MAX_VALUES];
    int n_headers, n_cookies, n_args;
    const char *body; /* borrowed */
    size_t body_len;
    size_t chunk;    /* bytes per upload call (0: all at once) */
    int abort_after; /* > 0: the client goes away after this many upload calls */
    int incomplete;  /* Content-Length promised more than the body holds */
};

struct fake_response {
    int queued;
    unsigned status;
    struct fake_kv headers[FAKE_MAX_VALUES];
    int n_headers;
    char *body; /* owned copy (NUL-terminated), NULL for a file */
    size_t body_len;
    int from_fd;
};

/*
 * Parse raw request bytes ("METHOD URL HTTP/1.1\r\nName: value\r\n\r\nbody") into `rq`
 * the way libmicrohttpd would. Returns 0, or -1 for input libmicrohttpd itself would
 * refuse before calling the application (bad request line, header without a colon,
 * malformed Content-Length). `rq` is released with fake_request_release() either way.
 */
int fake_request_parse(const char *data, size_t len, struct fake_request *rq);
void fake_request_release(struct fake_request *rq);

/*
 * Run `rq` through the registered handlers. Fills `resp` (release it with
 * fake_response_release()). Returns 1 when a response was queued, 0 when the request
 * ended without one (client gone, or the handler refused the connection).
 */
int fake_mhd_run(const struct fake_request *rq, struct fake_response *resp);
void fake_response_release(struct fake_response *resp);

/* When set, a file answer must be a regular file under this (real) directory. */
extern const char *fake_mhd_file_root;

/* The response header `name` (case-insensitive), or NULL. */
const char *fake_response_header(const struct fake_response *resp, const char *name);

#endif
