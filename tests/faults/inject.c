/*
 * Fault injection for linkaged: linked only into the test daemon
 * build-inject/linkaged-inject (ASan and UBSan, `make build-inject/linkaged-inject`),
 * which tests/faults/inject.py drives. A request that carries the header
 *
 *     X-Lk-Fault: KIND N       fail the N-th counted call of KIND, and only that one
 *     X-Lk-Fault: KIND N+      fail the N-th and every later counted call of KIND
 *     X-Lk-Fault: KIND 0       count only
 *     X-Lk-Fault: leak 1       leak 64 bytes on purpose (LeakSanitizer must say so)
 *
 * gets the answer headers X-Lk-Fault-Calls (counted calls of KIND seen while serving
 * it) and X-Lk-Fault-Injected (how many of them were made to fail). The driver raises N
 * from 1 until Calls < N: then nothing was injected and the answer must be the right one.
 *
 * KIND is
 *   alloc  every allocation: malloc, calloc, realloc, strdup and strndup called from
 *          the daemon's own code (linked with -Wl,--wrap=...), jansson's allocations
 *          (json_set_alloc_funcs) and SQLite's (SQLITE_CONFIG_MALLOC); a failure
 *          returns NULL;
 *   io     SQLite file I/O through a VFS shim over "unix" registered as the default:
 *          xRead, xWrite, xSync and xTruncate fail with SQLITE_IOERR_READ, _WRITE,
 *          _FSYNC and _TRUNCATE;
 *   full   SQLite writes only (xWrite, xTruncate), failing with SQLITE_FULL: a full
 *          disk.
 *
 * DESIGN: the server calls http_test_hook() (server/http/http.h) on the request's
 * thread: BEGIN when the request is first seen, ENTER and LEAVE around every later
 * call of libmicrohttpd's access handler, RESPOND once the answer is final. Only code
 * running between ENTER/BEGIN and LEAVE/RESPOND on that thread is counted, so other
 * requests and the job workers are never touched, even when libmicrohttpd interleaves
 * connections on one thread. Threads started from an armed thread (the candidate search's
 * workers) count into the same fault: the total stays deterministic, which of them meets
 * the failing call does not. The per-request state lives in a small locked table keyed
 * by the request; it is dropped at RESPOND, or recycled when the request's memory is
 * reused without one (a connection closed before an answer).
 *
 * The file shim leaves out xFetch (io_methods version 2), so SQLite never maps the
 * database and every page read is an xRead.
 */
#include <jansson.h>
#include <malloc.h>
#include <pthread.h>
#include <sqlite3.h>
#include <stdatomic.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "http/http.h"

enum fault_kind { FAULT_NONE, FAULT_ALLOC, FAULT_IO, FAULT_FULL };

struct fault {
    enum fault_kind kind;
    long n;      /* the first call that fails, from 1; 0 counts only */
    int persist; /* every call from n on fails */
    atomic_long calls;
    atomic_long injected;
};

/* The fault of the request this thread is serving, or NULL. */
static _Thread_local struct fault *armed;

/* LK_INJECT_TRACE=1 in the environment: print the stack of each failing call. */
static int trace;
void __sanitizer_print_stack_trace(void);

/* Count a call of `kind` on this thread; 1 when it must fail. */
static int must_fail(enum fault_kind kind)
{
    struct fault *f = armed;
    if (!f || f->kind != kind)
        return 0;
    long c = atomic_fetch_add(&f->calls, 1) + 1;
    if (f->n > 0 && (c == f->n || (f->persist && c > f->n))) {
        atomic_fetch_add(&f->injected, 1);
        if (trace) {
            fprintf(stderr, "inject: failing call %ld\n", c);
            __sanitizer_print_stack_trace();
        }
        return 1;
    }
    return 0;
}

/* ------------------------------------------------------------------------------------ */
/* Allocations                                                                          */
/* ------------------------------------------------------------------------------------ */

void *__real_malloc(size_t n);
void *__real_calloc(size_t k, size_t n);
void *__real_realloc(void *p, size_t n);
char *__real_strdup(const char *s);
char *__real_strndup(const char *s, size_t n);
void *__wrap_malloc(size_t n);
void *__wrap_calloc(size_t k, size_t n);
void *__wrap_realloc(void *p, size_t n);
char *__wrap_strdup(const char *s);
char *__wrap_strndup(const char *s, size_t n);

void *__wrap_malloc(size_t n)
{
    return must_fail(FAULT_ALLOC) ? NULL : __real_malloc(n);
}

void *__wrap_calloc(size_t k, size_t n)
{
    return must_fail(FAULT_ALLOC) ? NULL : __real_calloc(k, n);
}

void *__wrap_realloc(void *p, size_t n)
{
    /* realloc(p, 0) frees p: failing it would make a leak the caller cannot see. */
    if (n == 0 && p)
        return __real_realloc(p, n);
    return must_fail(FAULT_ALLOC) ? NULL : __real_realloc(p, n);
}

char *__wrap_strdup(const char *s)
{
    return must_fail(FAULT_ALLOC) ? NULL : __real_strdup(s);
}

char *__wrap_strndup(const char *s, size_t n)
{
    return must_fail(FAULT_ALLOC) ? NULL : __real_strndup(s, n);
}

static void *json_alloc(size_t n)
{
    return __wrap_malloc(n);
}

static void *sq_malloc(int n)
{
    return must_fail(FAULT_ALLOC) ? NULL : __real_malloc((size_t)n);
}

static void sq_free(void *p)
{
    free(p);
}

static void *sq_realloc(void *p, int n)
{
    return must_fail(FAULT_ALLOC) ? NULL : __real_realloc(p, (size_t)n);
}

static int sq_size(void *p)
{
    return p ? (int)malloc_usable_size(p) : 0;
}

static int sq_roundup(int n)
{
    return (n + 7) & ~7;
}

static int sq_init(void *x)
{
    (void)x;
    return SQLITE_OK;
}

static void sq_shutdown(void *x)
{
    (void)x;
}

static const sqlite3_mem_methods sq_mem = {sq_malloc, sq_free,  sq_realloc, sq_size,
                                           sq_roundup, sq_init, sq_shutdown, NULL};

/* Threads started while armed count into the starter's fault. */
int __real_pthread_create(pthread_t *t, const pthread_attr_t *attr, void *(*fn)(void *),
                          void *arg);
int __wrap_pthread_create(pthread_t *t, const pthread_attr_t *attr, void *(*fn)(void *),
                          void *arg);

struct start {
    void *(*fn)(void *);
    void *arg;
    struct fault *f;
};

static void *trampoline(void *p)
{
    struct start s = *(struct start *)p;
    free(p);
    armed = s.f;
    void *r = s.fn(s.arg);
    armed = NULL;
    return r;
}

int __wrap_pthread_create(pthread_t *t, const pthread_attr_t *attr, void *(*fn)(void *),
                          void *arg)
{
    if (!armed)
        return __real_pthread_create(t, attr, fn, arg);
    struct start *s = __real_malloc(sizeof *s);
    if (!s)
        return 11; /* EAGAIN */
    s->fn = fn;
    s->arg = arg;
    s->f = armed;
    int rc = __real_pthread_create(t, attr, trampoline, s);
    if (rc != 0)
        free(s);
    return rc;
}

/*
 * Password hashes at the smallest argon2id cost (m = 64 KiB, t = 1): the sweep sends the
 * sign-up and sign-in requests hundreds of times, and at the daemon's cost (19 MiB) it
 * would spend its time hashing. The PHC string carries the cost, so verifying is as
 * cheap. libargon2 allocates outside our code, so nothing here is counted either way.
 */
int __real_argon2id_hash_encoded(const uint32_t t, const uint32_t m, const uint32_t p,
                                 const void *pw, const size_t pwn, const void *salt,
                                 const size_t saltn, const size_t hashn, char *out,
                                 const size_t outn);
int __wrap_argon2id_hash_encoded(const uint32_t t, const uint32_t m, const uint32_t p,
                                 const void *pw, const size_t pwn, const void *salt,
                                 const size_t saltn, const size_t hashn, char *out,
                                 const size_t outn);

int __wrap_argon2id_hash_encoded(const uint32_t t, const uint32_t m, const uint32_t p,
                                 const void *pw, const size_t pwn, const void *salt,
                                 const size_t saltn, const size_t hashn, char *out,
                                 const size_t outn)
{
    (void)t;
    (void)m;
    return __real_argon2id_hash_encoded(1, 64, p, pw, pwn, salt, saltn, hashn, out, outn);
}

/* ------------------------------------------------------------------------------------ */
/* SQLite file I/O                                                                      */
/* ------------------------------------------------------------------------------------ */

static sqlite3_vfs *unix_vfs;
static sqlite3_vfs shim_vfs;

struct shim_file {
    sqlite3_file base;
    sqlite3_file *real; /* the unix VFS's file, right after this struct */
};

#define REAL(f) (((struct shim_file *)(void *)(f))->real)

static int f_close(sqlite3_file *f)
{
    return REAL(f)->pMethods->xClose(REAL(f));
}

static int f_read(sqlite3_file *f, void *buf, int n, sqlite3_int64 off)
{
    if (must_fail(FAULT_IO))
        return SQLITE_IOERR_READ;
    return REAL(f)->pMethods->xRead(REAL(f), buf, n, off);
}

static int f_write(sqlite3_file *f, const void *buf, int n, sqlite3_int64 off)
{
    if (must_fail(FAULT_FULL))
        return SQLITE_FULL;
    if (must_fail(FAULT_IO))
        return SQLITE_IOERR_WRITE;
    return REAL(f)->pMethods->xWrite(REAL(f), buf, n, off);
}

static int f_truncate(sqlite3_file *f, sqlite3_int64 size)
{
    if (must_fail(FAULT_FULL))
        return SQLITE_FULL;
    if (must_fail(FAULT_IO))
        return SQLITE_IOERR_TRUNCATE;
    return REAL(f)->pMethods->xTruncate(REAL(f), size);
}

static int f_sync(sqlite3_file *f, int flags)
{
    if (must_fail(FAULT_IO))
        return SQLITE_IOERR_FSYNC;
    return REAL(f)->pMethods->xSync(REAL(f), flags);
}

static int f_size(sqlite3_file *f, sqlite3_int64 *size)
{
    return REAL(f)->pMethods->xFileSize(REAL(f), size);
}

static int f_lock(sqlite3_file *f, int lock)
{
    return REAL(f)->pMethods->xLock(REAL(f), lock);
}

static int f_unlock(sqlite3_file *f, int lock)
{
    return REAL(f)->pMethods->xUnlock(REAL(f), lock);
}

static int f_reserved(sqlite3_file *f, int *out)
{
    return REAL(f)->pMethods->xCheckReservedLock(REAL(f), out);
}

static int f_control(sqlite3_file *f, int op, void *arg)
{
    return REAL(f)->pMethods->xFileControl(REAL(f), op, arg);
}

static int f_sector(sqlite3_file *f)
{
    return REAL(f)->pMethods->xSectorSize(REAL(f));
}

static int f_device(sqlite3_file *f)
{
    return REAL(f)->pMethods->xDeviceCharacteristics(REAL(f));
}

static int f_shm_map(sqlite3_file *f, int region, int size, int extend, void volatile **p)
{
    return REAL(f)->pMethods->xShmMap(REAL(f), region, size, extend, p);
}

static int f_shm_lock(sqlite3_file *f, int offset, int n, int flags)
{
    return REAL(f)->pMethods->xShmLock(REAL(f), offset, n, flags);
}

static void f_shm_barrier(sqlite3_file *f)
{
    REAL(f)->pMethods->xShmBarrier(REAL(f));
}

static int f_shm_unmap(sqlite3_file *f, int del)
{
    return REAL(f)->pMethods->xShmUnmap(REAL(f), del);
}

/* Version 2: the shared-memory methods of WAL, no xFetch (no memory-mapped reads). */
static const sqlite3_io_methods shim_methods = {
    2,         f_close,       f_read,       f_write,    f_truncate, f_sync,
    f_size,    f_lock,        f_unlock,     f_reserved, f_control,  f_sector,
    f_device,  f_shm_map,     f_shm_lock,   f_shm_barrier, f_shm_unmap, NULL, NULL};

static int v_open(sqlite3_vfs *v, const char *name, sqlite3_file *f, int flags, int *out)
{
    (void)v;
    struct shim_file *p = (struct shim_file *)(void *)f;
    p->real = (sqlite3_file *)(void *)(p + 1);
    p->real->pMethods = NULL;
    int rc = unix_vfs->xOpen(unix_vfs, name, p->real, flags, out);
    f->pMethods = p->real->pMethods ? &shim_methods : NULL;
    return rc;
}

static int v_delete(sqlite3_vfs *v, const char *name, int sync)
{
    (void)v;
    return unix_vfs->xDelete(unix_vfs, name, sync);
}

static int v_access(sqlite3_vfs *v, const char *name, int flags, int *out)
{
    (void)v;
    return unix_vfs->xAccess(unix_vfs, name, flags, out);
}

static int v_full(sqlite3_vfs *v, const char *name, int n, char *out)
{
    (void)v;
    return unix_vfs->xFullPathname(unix_vfs, name, n, out);
}

static void *v_dlopen(sqlite3_vfs *v, const char *name)
{
    (void)v;
    return unix_vfs->xDlOpen(unix_vfs, name);
}

static void v_dlerror(sqlite3_vfs *v, int n, char *msg)
{
    (void)v;
    unix_vfs->xDlError(unix_vfs, n, msg);
}

static void (*v_dlsym(sqlite3_vfs *v, void *h, const char *sym))(void)
{
    (void)v;
    return unix_vfs->xDlSym(unix_vfs, h, sym);
}

static void v_dlclose(sqlite3_vfs *v, void *h)
{
    (void)v;
    unix_vfs->xDlClose(unix_vfs, h);
}

static int v_random(sqlite3_vfs *v, int n, char *out)
{
    (void)v;
    return unix_vfs->xRandomness(unix_vfs, n, out);
}

static int v_sleep(sqlite3_vfs *v, int us)
{
    (void)v;
    return unix_vfs->xSleep(unix_vfs, us);
}

static int v_time(sqlite3_vfs *v, double *out)
{
    (void)v;
    return unix_vfs->xCurrentTime(unix_vfs, out);
}

static int v_last_error(sqlite3_vfs *v, int n, char *out)
{
    (void)v;
    return unix_vfs->xGetLastError(unix_vfs, n, out);
}

static int v_time64(sqlite3_vfs *v, sqlite3_int64 *out)
{
    (void)v;
    return unix_vfs->xCurrentTimeInt64(unix_vfs, out);
}

static int v_set_syscall(sqlite3_vfs *v, const char *name, sqlite3_syscall_ptr p)
{
    (void)v;
    return unix_vfs->xSetSystemCall(unix_vfs, name, p);
}

static sqlite3_syscall_ptr v_get_syscall(sqlite3_vfs *v, const char *name)
{
    (void)v;
    return unix_vfs->xGetSystemCall(unix_vfs, name);
}

static const char *v_next_syscall(sqlite3_vfs *v, const char *name)
{
    (void)v;
    return unix_vfs->xNextSystemCall(unix_vfs, name);
}

__attribute__((constructor)) static void inject_init(void)
{
    const char *t = getenv("LK_INJECT_TRACE");
    trace = t && *t && strcmp(t, "0") != 0;
    json_set_alloc_funcs(json_alloc, free);
    if (sqlite3_config(SQLITE_CONFIG_MALLOC, &sq_mem) != SQLITE_OK ||
        sqlite3_initialize() != SQLITE_OK || !(unix_vfs = sqlite3_vfs_find("unix"))) {
        fprintf(stderr, "inject: cannot set up SQLite\n");
        abort();
    }
    shim_vfs = (sqlite3_vfs){
        .iVersion = 3,
        .szOsFile = (int)sizeof(struct shim_file) + unix_vfs->szOsFile,
        .mxPathname = unix_vfs->mxPathname,
        .zName = "inject",
        .xOpen = v_open,
        .xDelete = v_delete,
        .xAccess = v_access,
        .xFullPathname = v_full,
        .xDlOpen = v_dlopen,
        .xDlError = v_dlerror,
        .xDlSym = v_dlsym,
        .xDlClose = v_dlclose,
        .xRandomness = v_random,
        .xSleep = v_sleep,
        .xCurrentTime = v_time,
        .xGetLastError = v_last_error,
        .xCurrentTimeInt64 = v_time64,
        .xSetSystemCall = v_set_syscall,
        .xGetSystemCall = v_get_syscall,
        .xNextSystemCall = v_next_syscall,
    };
    if (sqlite3_vfs_register(&shim_vfs, 1) != SQLITE_OK) {
        fprintf(stderr, "inject: cannot register the VFS shim\n");
        abort();
    }
}

/* ------------------------------------------------------------------------------------ */
/* The request hook                                                                     */
/* ------------------------------------------------------------------------------------ */

#define SLOTS 16

struct slot {
    const struct http_request *rq; /* NULL: free */
    unsigned long age;
    struct fault f;
};

static struct slot slots[SLOTS];
static unsigned long clock_;
static pthread_mutex_t lock = PTHREAD_MUTEX_INITIALIZER;

/* The deliberate leak, its address hidden from LeakSanitizer's scan of the globals. */
static volatile uintptr_t leaked;

/* Parse "alloc 17", "io 3+", "full 0" into `f`. 0 or -1. */
static int parse(const char *h, struct fault *f)
{
    char kind[16], plus[4] = "";
    long n;
    int got = sscanf(h, "%15s %ld%3s", kind, &n, plus);
    if (got < 2 || n < 0 || (got == 3 && strcmp(plus, "+") != 0))
        return -1;
    if (strcmp(kind, "leak") == 0) {
        leaked = ~(uintptr_t)__real_malloc(64);
        f->kind = FAULT_NONE;
    } else if (strcmp(kind, "alloc") == 0) {
        f->kind = FAULT_ALLOC;
    } else if (strcmp(kind, "io") == 0) {
        f->kind = FAULT_IO;
    } else if (strcmp(kind, "full") == 0) {
        f->kind = FAULT_FULL;
    } else {
        return -1;
    }
    f->n = n;
    f->persist = got == 3;
    atomic_store(&f->calls, 0);
    atomic_store(&f->injected, 0);
    return 0;
}

/* The slot of `rq`, or NULL. Call with the lock held. */
static struct slot *find(const struct http_request *rq)
{
    for (int i = 0; i < SLOTS; i++)
        if (slots[i].rq == rq)
            return &slots[i];
    return NULL;
}

static void begin(struct http_request *rq)
{
    const char *h = http_header(rq, "X-Lk-Fault");
    pthread_mutex_lock(&lock);
    struct slot *s = find(rq); /* a stale slot of a request that never answered */
    if (s)
        s->rq = NULL;
    if (h) {
        s = &slots[0];
        for (int i = 0; i < SLOTS; i++) {
            if (!slots[i].rq) {
                s = &slots[i];
                break;
            }
            if (slots[i].age < s->age)
                s = &slots[i];
        }
        if (parse(h, &s->f) == 0) {
            s->rq = rq;
            s->age = ++clock_;
            armed = &s->f;
        } else {
            fprintf(stderr, "inject: bad X-Lk-Fault header '%s'\n", h);
        }
    }
    pthread_mutex_unlock(&lock);
}

static void respond(struct http_request *rq)
{
    char calls[32] = "", injected[32] = "";
    pthread_mutex_lock(&lock);
    struct slot *s = find(rq);
    if (s) {
        snprintf(calls, sizeof calls, "%ld", atomic_load(&s->f.calls));
        snprintf(injected, sizeof injected, "%ld", atomic_load(&s->f.injected));
        s->rq = NULL;
    }
    pthread_mutex_unlock(&lock);
    if (calls[0]) {
        http_add_header(rq, "X-Lk-Fault-Calls", calls);
        http_add_header(rq, "X-Lk-Fault-Injected", injected);
    }
}

void http_test_hook(struct http_request *rq, enum http_test_phase phase)
{
    switch (phase) {
    case HTTP_TEST_BEGIN:
        armed = NULL;
        begin(rq);
        break;
    case HTTP_TEST_ENTER: {
        pthread_mutex_lock(&lock);
        struct slot *s = rq->queued ? NULL : find(rq);
        armed = s ? &s->f : NULL;
        pthread_mutex_unlock(&lock);
        break;
    }
    case HTTP_TEST_RESPOND:
        armed = NULL;
        respond(rq);
        break;
    case HTTP_TEST_LEAVE:
        armed = NULL;
        break;
    }
}
