/*
 * A test-only SQLite VFS that models the operating system's page cache over the real
 * files, and crashes the process on cue the way a power loss would: some of the writes
 * that were not yet synced reach the disk, in any order, some of them torn, and the rest
 * are lost. It is in the spirit of SQLite's own crash tests (src/test6.c) and is linked
 * only into the test daemon build/linkaged-crashvfs (tests/faults/crash.sh): a
 * constructor registers it as the default VFS before main() runs, so the daemon's objects
 * are those of build/linkaged (only its password hashes may be made cheap, see
 * LK_CRASHVFS_CHEAP_HASH).
 *
 * DESIGN: the real file is "the disk". Each database, WAL or rollback journal path has
 * one node, shared by every connection and thread of the process (one mutex guards all
 * nodes), holding the operations made on the file since its last xSync: writes (with a
 * copy of their bytes) and truncations. xRead shows the real file with the pending
 * operations applied in order, xFileSize accounts for them, and xSync applies them to the
 * real file (no fsync is needed: the real file is the disk already, and a real crash of
 * the test machine is not what is being tested). A truncation is an operation like a
 * write: it is durable only once synced, and at a crash it may be lost or land out of
 * order. Closing a file keeps its pending operations (the page cache outlives the file
 * descriptor); xDelete forgets them. The real I/O goes through a descriptor of our own
 * that is never closed, because closing any descriptor of a file drops the process's
 * POSIX locks on it; the unix VFS's file underneath is used only for locks and the
 * shared memory (io_methods version 2, no xFetch, so SQLite never maps the file).
 * Other files (temporary tables, sorter spills) go straight to the unix VFS.
 *
 * Events: every xWrite and xSync on a tracked file is one event. With LK_CRASHVFS_AT=N
 * the N-th event crashes the process: a write is first added to the pending ones (it is
 * in flight), a sync has not happened. Then, for every file, one of three fates chosen
 * from LK_CRASHVFS_SEED: every pending operation reaches the disk in order (the process
 * died, the kernel lived; 1 in 5), none does (the power went before any write-back; 1 in
 * 5), or a random subset does, in a random order, a quarter of the writes torn (only a
 * prefix of their 512-byte sectors written; bytes outside a write never change, as
 * SQLITE_IOCAP_POWERSAFE_OVERWRITE promises). Then _exit(86), running nothing else.
 *
 * Environment:
 *   LK_CRASHVFS_AT=N            crash at the N-th event (unset: never)
 *   LK_CRASHVFS_SEED=S          seeds the fate of the pending writes (default 1)
 *   LK_CRASHVFS_REPORT=FILE     one line at the crash ("crash ...") or at exit ("exit
 *                               events=N ..."), for the test's calibration and counts
 *   LK_CRASHVFS_CHECKPOINT_EVERY=K   after every K-th WAL sync made by the daemon, run a
 *                               PASSIVE checkpoint on a connection of our own (what the
 *                               daemon's checkpoint thread does once a second) and wait
 *                               for it, so that checkpoints happen, and crash, within a
 *                               short scenario and at reproducible points: once the
 *                               syncing thread has ended its transaction (it releases its
 *                               WAL read lock), so that the checkpoint can backfill the
 *                               whole WAL and the next writer restarts it from the top
 *   LK_CRASHVFS_CHECKPOINT_MID=1     ... or right after the sync instead, in the middle
 *                               of the commit (the WAL keeps growing: never restarted)
 *   LK_CRASHVFS_FATE=F          all, none or random: the same fate for every file
 *   LK_CRASHVFS_NOSYNC=1        xSync applies nothing: the VFS lies about durability
 *                               (the test's self-check that it can fail)
 *   LK_CRASHVFS_CHEAP_HASH=1    argon2id hashes with the least memory and time: the
 *                               daemon's start-up dummy hash (19 MiB) is most of its
 *                               start-up time, and the crash test starts it 1,000 times
 *                               without ever signing anyone up or in
 */
#include <argon2.h>
#include <dlfcn.h>
#include <errno.h>
#include <fcntl.h>
#include <pthread.h>
#include <signal.h>
#include <sqlite3.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#define SECTOR 512
#define CRASH_EXIT 86

enum node_kind { NODE_DB, NODE_WAL, NODE_JOURNAL };

/* One pending operation: a write of `len` bytes at `off`, or (len < 0) a truncation of
 * the file to `off` bytes. */
struct op {
    sqlite3_int64 off;
    int len;
    unsigned char *data;
};

/* The page cache of one path. */
struct node {
    char *path;
    int fd;
    enum node_kind kind;
    struct op *ops;
    int nops, cap;
    struct node *next;
};

struct cfile {
    sqlite3_file base;
    struct node *node;
    sqlite3_file *real; /* the unix VFS's file, right after this struct */
};

static sqlite3_vfs *real_vfs;
static sqlite3_vfs cv_vfs;
static const sqlite3_io_methods cv_methods;

static pthread_mutex_t lock = PTHREAD_MUTEX_INITIALIZER;
static struct node *nodes; /* in creation order: the crash's order is reproducible */
static struct node *deleted; /* unlinked files' nodes, kept for their descriptors */
static long long events, crash_at, wal_syncs;
static uint64_t seed = 1;
static const char *report_path;
static int nosync;
static int forced_fate = -1; /* LK_CRASHVFS_FATE: 0 all, 1 none, 2 random */
static char main_db[4096];

/* The checkpointer (LK_CRASHVFS_CHECKPOINT_EVERY). */
static long ckpt_every;
static pthread_t ckpt_thread;
static int ckpt_started;
static pthread_mutex_t ckpt_lock = PTHREAD_MUTEX_INITIALIZER;
static pthread_cond_t ckpt_cond = PTHREAD_COND_INITIALIZER;
static long long ckpt_requested, ckpt_done;
static int ckpt_mid;
static _Thread_local int in_checkpointer;
static _Thread_local int ckpt_due; /* checkpoint when this thread ends its read */

/* ------------------------------------------------------------------------------------ */
/* Random numbers (splitmix64)                                                          */
/* ------------------------------------------------------------------------------------ */

static uint64_t rnd_state;

static uint64_t rnd(void)
{
    uint64_t z = (rnd_state += 0x9e3779b97f4a7c15u);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9u;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebu;
    return z ^ (z >> 31);
}

/* Uniform in [0, n). */
static uint64_t rnd_below(uint64_t n)
{
    return n ? rnd() % n : 0;
}

/* ------------------------------------------------------------------------------------ */
/* Real I/O on a node's descriptor                                                      */
/* ------------------------------------------------------------------------------------ */

static int write_all(int fd, const unsigned char *p, size_t n, off_t off)
{
    while (n > 0) {
        ssize_t w = pwrite(fd, p, n, off);
        if (w < 0) {
            if (errno == EINTR)
                continue;
            return -1;
        }
        p += w;
        n -= (size_t)w;
        off += w;
    }
    return 0;
}

static int apply_op(const struct node *nd, const struct op *o, int len)
{
    if (o->len < 0)
        return ftruncate(nd->fd, (off_t)o->off);
    return write_all(nd->fd, o->data, (size_t)len, (off_t)o->off);
}

static void drop_ops(struct node *nd)
{
    for (int i = 0; i < nd->nops; i++)
        free(nd->ops[i].data);
    nd->nops = 0;
}

static sqlite3_int64 real_size(const struct node *nd)
{
    struct stat st;
    return fstat(nd->fd, &st) == 0 ? (sqlite3_int64)st.st_size : 0;
}

/* The file's size as the page cache shows it. Caller holds `lock`. */
static sqlite3_int64 logical_size(const struct node *nd)
{
    sqlite3_int64 size = real_size(nd);
    for (int i = 0; i < nd->nops; i++) {
        const struct op *o = &nd->ops[i];
        if (o->len < 0)
            size = o->off;
        else if (o->off + o->len > size)
            size = o->off + o->len;
    }
    return size;
}

/* ------------------------------------------------------------------------------------ */
/* The crash                                                                            */
/* ------------------------------------------------------------------------------------ */

struct crash_counts {
    long pending, applied, dropped, torn, reordered, truncates;
};

/* Write the pending operations of `nd` to the disk as a crash leaves them. */
static void crash_node(struct node *nd, struct crash_counts *c)
{
    int n = nd->nops;
    if (n == 0)
        return;
    int *order = malloc((size_t)n * sizeof *order);
    if (!order)
        _exit(CRASH_EXIT);
    for (int i = 0; i < n; i++)
        order[i] = i;
    int fate = (int)rnd_below(5); /* 0: all in order, 1: none, 2-4: a random subset */
    if (forced_fate >= 0)
        fate = forced_fate;
    int keep = n;
    if (fate == 1) {
        keep = 0;
    } else if (fate >= 2) {
        for (int i = n - 1; i > 0; i--) {
            int j = (int)rnd_below((uint64_t)i + 1);
            int t = order[i];
            order[i] = order[j];
            order[j] = t;
        }
        keep = (int)rnd_below((uint64_t)n + 1);
    }
    int maxseen = -1;
    for (int k = 0; k < n; k++) {
        int i = order[k];
        const struct op *o = &nd->ops[i];
        if (o->len < 0)
            c->truncates++;
        else
            c->pending++;
        if (k >= keep) {
            if (o->len >= 0)
                c->dropped++;
            continue;
        }
        int len = o->len;
        if (len > 0 && fate >= 2 && rnd_below(4) == 0) {
            /* Torn: only the sectors before a boundary inside the write. */
            sqlite3_int64 first = (o->off / SECTOR + 1) * SECTOR;
            sqlite3_int64 last = (o->off + o->len - 1) / SECTOR * SECTOR;
            if (first <= last) {
                uint64_t cuts = (uint64_t)((last - first) / SECTOR + 1);
                sqlite3_int64 cut = first + SECTOR * (sqlite3_int64)rnd_below(cuts);
                len = (int)(cut - o->off);
                c->torn++;
            }
        }
        if (o->len >= 0) {
            c->applied++;
            if (i < maxseen)
                c->reordered++;
        }
        if (i > maxseen)
            maxseen = i;
        apply_op(nd, o, len);
    }
    free(order);
}

static const char *kind_name(enum node_kind k)
{
    return k == NODE_DB ? "db" : k == NODE_WAL ? "wal" : "journal";
}

static void report(const char *line)
{
    if (!report_path)
        return;
    int fd = open(report_path, O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
    if (fd < 0)
        return;
    write_all(fd, (const unsigned char *)line, strlen(line), 0);
    close(fd);
}

/* The power goes at event `events` (`what` on `at`). Caller holds `lock`; no return. */
static void crash(const char *what, const struct node *at)
{
    struct crash_counts c;
    memset(&c, 0, sizeof c);
    rnd_state = seed * 0x2545f4914f6cdd1du + 7;
    for (struct node *nd = nodes; nd; nd = nd->next)
        crash_node(nd, &c);
    char line[512];
    snprintf(line, sizeof line,
             "crash event=%lld op=%s file=%s checkpointer=%d pending=%ld applied=%ld"
             " dropped=%ld torn=%ld reordered=%ld truncates=%ld\n",
             events, what, kind_name(at->kind), in_checkpointer, c.pending, c.applied,
             c.dropped, c.torn, c.reordered, c.truncates);
    report(line);
    _exit(CRASH_EXIT);
}

/* Count one event; crashes when it is the chosen one. Caller holds `lock`. */
static void event(const char *what, const struct node *at)
{
    events++;
    if (crash_at > 0 && events == crash_at)
        crash(what, at);
}

/* ------------------------------------------------------------------------------------ */
/* The checkpointer                                                                     */
/* ------------------------------------------------------------------------------------ */

/* One PASSIVE checkpoint of the main database on a connection of its own, with the
 * pragmas of the daemon's checkpoint connection (server/store/db.c). */
static void checkpoint_once(void)
{
    sqlite3 *db = NULL;
    int flags = SQLITE_OPEN_READWRITE | SQLITE_OPEN_NOMUTEX;
    if (sqlite3_open_v2(main_db, &db, flags, NULL) == SQLITE_OK &&
        sqlite3_exec(db,
                     "PRAGMA journal_mode=WAL; PRAGMA synchronous=FULL;"
                     " PRAGMA wal_autocheckpoint=0",
                     NULL, NULL, NULL) == SQLITE_OK)
        sqlite3_wal_checkpoint_v2(db, NULL, SQLITE_CHECKPOINT_PASSIVE, NULL, NULL);
    sqlite3_close(db);
}

static void *checkpointer_main(void *arg)
{
    (void)arg;
    in_checkpointer = 1;
    pthread_mutex_lock(&ckpt_lock);
    for (;;) {
        while (ckpt_done == ckpt_requested)
            pthread_cond_wait(&ckpt_cond, &ckpt_lock);
        pthread_mutex_unlock(&ckpt_lock);
        checkpoint_once();
        pthread_mutex_lock(&ckpt_lock);
        ckpt_done++;
        pthread_cond_broadcast(&ckpt_cond);
    }
    return NULL;
}

/* Run a checkpoint on the checkpointer thread and wait for it. Holds no other lock. */
static void checkpoint_now(void)
{
    pthread_mutex_lock(&ckpt_lock);
    if (!ckpt_started) {
        sigset_t all, old;
        sigfillset(&all);
        pthread_sigmask(SIG_BLOCK, &all, &old);
        ckpt_started = pthread_create(&ckpt_thread, NULL, checkpointer_main, NULL) == 0;
        pthread_sigmask(SIG_SETMASK, &old, NULL);
        if (!ckpt_started) {
            pthread_mutex_unlock(&ckpt_lock);
            return;
        }
        pthread_detach(ckpt_thread);
    }
    long long want = ++ckpt_requested;
    pthread_cond_broadcast(&ckpt_cond);
    while (ckpt_done < want)
        pthread_cond_wait(&ckpt_cond, &ckpt_lock);
    pthread_mutex_unlock(&ckpt_lock);
}

/* ------------------------------------------------------------------------------------ */
/* io_methods                                                                           */
/* ------------------------------------------------------------------------------------ */

static int cv_close(sqlite3_file *f)
{
    struct cfile *cf = (struct cfile *)f;
    return cf->real->pMethods->xClose(cf->real);
}

static int cv_read(sqlite3_file *f, void *buf, int n, sqlite3_int64 off)
{
    struct cfile *cf = (struct cfile *)f;
    struct node *nd = cf->node;
    unsigned char *p = buf;
    memset(p, 0, (size_t)n);
    pthread_mutex_lock(&lock);
    sqlite3_int64 size = real_size(nd);
    size_t got = 0;
    while (off + (sqlite3_int64)got < size && got < (size_t)n) {
        off_t at = (off_t)(off + (sqlite3_int64)got);
        ssize_t r = pread(nd->fd, p + got, (size_t)n - got, at);
        if (r < 0 && errno == EINTR)
            continue;
        if (r < 0) {
            pthread_mutex_unlock(&lock);
            return SQLITE_IOERR_READ;
        }
        if (r == 0)
            break;
        got += (size_t)r;
    }
    sqlite3_int64 end = off + n;
    for (int i = 0; i < nd->nops; i++) {
        const struct op *o = &nd->ops[i];
        if (o->len < 0) {
            if (o->off < end) {
                sqlite3_int64 from = o->off > off ? o->off : off;
                memset(p + (from - off), 0, (size_t)(end - from));
            }
            size = o->off;
            continue;
        }
        if (o->off + o->len > size)
            size = o->off + o->len;
        sqlite3_int64 a = o->off > off ? o->off : off;
        sqlite3_int64 b = o->off + o->len < end ? o->off + o->len : end;
        if (a < b)
            memcpy(p + (a - off), o->data + (a - o->off), (size_t)(b - a));
    }
    pthread_mutex_unlock(&lock);
    return end > size ? SQLITE_IOERR_SHORT_READ : SQLITE_OK;
}

static int add_op(struct node *nd, sqlite3_int64 off, int len, const void *data)
{
    if (nd->nops == nd->cap) {
        int cap = nd->cap ? 2 * nd->cap : 64;
        struct op *no = realloc(nd->ops, (size_t)cap * sizeof *no);
        if (!no)
            return SQLITE_NOMEM;
        nd->ops = no;
        nd->cap = cap;
    }
    struct op *o = &nd->ops[nd->nops];
    o->off = off;
    o->len = len;
    o->data = NULL;
    if (len > 0) {
        o->data = malloc((size_t)len);
        if (!o->data)
            return SQLITE_NOMEM;
        memcpy(o->data, data, (size_t)len);
    }
    nd->nops++;
    return SQLITE_OK;
}

static int cv_write(sqlite3_file *f, const void *buf, int n, sqlite3_int64 off)
{
    struct cfile *cf = (struct cfile *)f;
    pthread_mutex_lock(&lock);
    int rc = add_op(cf->node, off, n, buf);
    if (rc == SQLITE_OK)
        event("write", cf->node);
    pthread_mutex_unlock(&lock);
    return rc == SQLITE_OK ? SQLITE_OK : SQLITE_IOERR_WRITE;
}

static int cv_truncate(sqlite3_file *f, sqlite3_int64 size)
{
    struct cfile *cf = (struct cfile *)f;
    pthread_mutex_lock(&lock);
    int rc = add_op(cf->node, size, -1, NULL);
    pthread_mutex_unlock(&lock);
    return rc == SQLITE_OK ? SQLITE_OK : SQLITE_IOERR_TRUNCATE;
}

static int cv_sync(sqlite3_file *f, int flags)
{
    (void)flags;
    struct cfile *cf = (struct cfile *)f;
    struct node *nd = cf->node;
    int rc = SQLITE_OK;
    pthread_mutex_lock(&lock);
    event("sync", nd);
    if (!nosync) {
        for (int i = 0; i < nd->nops && rc == SQLITE_OK; i++)
            if (apply_op(nd, &nd->ops[i], nd->ops[i].len) != 0)
                rc = SQLITE_IOERR_FSYNC;
        drop_ops(nd);
    }
    int ckpt = 0;
    if (nd->kind == NODE_WAL && !in_checkpointer)
        ckpt = ++wal_syncs % (ckpt_every > 0 ? ckpt_every : 1) == 0 && ckpt_every > 0 &&
               main_db[0];
    pthread_mutex_unlock(&lock);
    if (ckpt && rc == SQLITE_OK) {
        if (ckpt_mid)
            checkpoint_now();
        else
            ckpt_due = 1;
    }
    return rc;
}

static int cv_file_size(sqlite3_file *f, sqlite3_int64 *size)
{
    struct cfile *cf = (struct cfile *)f;
    pthread_mutex_lock(&lock);
    *size = logical_size(cf->node);
    pthread_mutex_unlock(&lock);
    return SQLITE_OK;
}

static int cv_lock(sqlite3_file *f, int level)
{
    struct cfile *cf = (struct cfile *)f;
    return cf->real->pMethods->xLock(cf->real, level);
}

static int cv_unlock(sqlite3_file *f, int level)
{
    struct cfile *cf = (struct cfile *)f;
    return cf->real->pMethods->xUnlock(cf->real, level);
}

static int cv_check_reserved(sqlite3_file *f, int *out)
{
    struct cfile *cf = (struct cfile *)f;
    return cf->real->pMethods->xCheckReservedLock(cf->real, out);
}

static int cv_file_control(sqlite3_file *f, int op, void *arg)
{
    struct cfile *cf = (struct cfile *)f;
    /* The unix VFS would extend the real file behind the page cache's back. */
    if (op == SQLITE_FCNTL_SIZE_HINT)
        return SQLITE_OK;
    return cf->real->pMethods->xFileControl(cf->real, op, arg);
}

static int cv_sector_size(sqlite3_file *f)
{
    struct cfile *cf = (struct cfile *)f;
    return cf->real->pMethods->xSectorSize(cf->real);
}

static int cv_device_characteristics(sqlite3_file *f)
{
    struct cfile *cf = (struct cfile *)f;
    return cf->real->pMethods->xDeviceCharacteristics(cf->real);
}

static int cv_shm_map(sqlite3_file *f, int pg, int pgsz, int extend, void volatile **pp)
{
    struct cfile *cf = (struct cfile *)f;
    return cf->real->pMethods->xShmMap(cf->real, pg, pgsz, extend, pp);
}

/* The WAL read locks are slots 3 to 7 of the shared memory's locks (src/wal.c). */
#define WAL_READ_LOCK0 3

static int cv_shm_lock(sqlite3_file *f, int offset, int n, int flags)
{
    struct cfile *cf = (struct cfile *)f;
    int rc = cf->real->pMethods->xShmLock(cf->real, offset, n, flags);
    if (ckpt_due && !in_checkpointer && offset >= WAL_READ_LOCK0 &&
        flags == (SQLITE_SHM_UNLOCK | SQLITE_SHM_SHARED)) {
        ckpt_due = 0;
        checkpoint_now();
    }
    return rc;
}

static void cv_shm_barrier(sqlite3_file *f)
{
    struct cfile *cf = (struct cfile *)f;
    cf->real->pMethods->xShmBarrier(cf->real);
}

static int cv_shm_unmap(sqlite3_file *f, int del)
{
    struct cfile *cf = (struct cfile *)f;
    return cf->real->pMethods->xShmUnmap(cf->real, del);
}

static const sqlite3_io_methods cv_methods = {
    2, /* no xFetch/xUnfetch: SQLite never maps the file */
    cv_close,          cv_read,        cv_write,          cv_truncate,
    cv_sync,           cv_file_size,   cv_lock,           cv_unlock,
    cv_check_reserved, cv_file_control, cv_sector_size,   cv_device_characteristics,
    cv_shm_map,        cv_shm_lock,    cv_shm_barrier,    cv_shm_unmap,
    NULL,              NULL,
};

/* ------------------------------------------------------------------------------------ */
/* The VFS                                                                              */
/* ------------------------------------------------------------------------------------ */

/* The node of `path`, made on first use. Caller holds `lock`. */
static struct node *node_get(const char *path, enum node_kind kind)
{
    struct node **tail = &nodes;
    for (struct node *nd = nodes; nd; nd = nd->next) {
        if (strcmp(nd->path, path) == 0)
            return nd;
        tail = &nd->next;
    }
    struct node *nd = calloc(1, sizeof *nd);
    if (!nd)
        return NULL;
    nd->path = strdup(path);
    nd->fd = open(path, O_RDWR | O_CLOEXEC);
    if (nd->fd < 0)
        nd->fd = open(path, O_RDONLY | O_CLOEXEC);
    if (!nd->path || nd->fd < 0) {
        free(nd->path);
        free(nd);
        return NULL;
    }
    nd->kind = kind;
    *tail = nd;
    return nd;
}

static int cv_open(sqlite3_vfs *vfs, const char *name, sqlite3_file *f, int flags,
                   int *out)
{
    (void)vfs;
    enum node_kind kind;
    if (name && (flags & SQLITE_OPEN_MAIN_DB))
        kind = NODE_DB;
    else if (name && (flags & SQLITE_OPEN_WAL))
        kind = NODE_WAL;
    else if (name && (flags & SQLITE_OPEN_MAIN_JOURNAL))
        kind = NODE_JOURNAL;
    else /* temporary files: the unix VFS's file fills our slot */
        return real_vfs->xOpen(real_vfs, name, f, flags, out);

    struct cfile *cf = (struct cfile *)f;
    cf->real = (sqlite3_file *)(cf + 1);
    f->pMethods = NULL;
    int rc = real_vfs->xOpen(real_vfs, name, cf->real, flags, out);
    if (rc != SQLITE_OK)
        return rc;
    pthread_mutex_lock(&lock);
    cf->node = node_get(name, kind);
    if (cf->node && kind == NODE_DB && !main_db[0] && strlen(name) < sizeof main_db)
        memcpy(main_db, name, strlen(name) + 1);
    pthread_mutex_unlock(&lock);
    if (!cf->node) {
        cf->real->pMethods->xClose(cf->real);
        return SQLITE_CANTOPEN;
    }
    f->pMethods = &cv_methods;
    return SQLITE_OK;
}

static int cv_delete(sqlite3_vfs *vfs, const char *path, int dirsync)
{
    (void)vfs;
    pthread_mutex_lock(&lock);
    for (struct node **pp = &nodes; *pp; pp = &(*pp)->next)
        if (strcmp((*pp)->path, path) == 0) {
            /* Unlinked with its page cache; the descriptor stays open (locks). */
            struct node *nd = *pp;
            drop_ops(nd);
            *pp = nd->next;
            nd->next = deleted;
            deleted = nd;
            break;
        }
    pthread_mutex_unlock(&lock);
    return real_vfs->xDelete(real_vfs, path, dirsync);
}

static int cv_access(sqlite3_vfs *vfs, const char *path, int flags, int *out)
{
    (void)vfs;
    int rc = real_vfs->xAccess(real_vfs, path, flags, out);
    if (rc != SQLITE_OK || flags != SQLITE_ACCESS_EXISTS || *out)
        return rc;
    /* The unix VFS calls an empty file absent; the page cache may have made it grow. */
    struct stat st;
    pthread_mutex_lock(&lock);
    for (struct node *nd = nodes; nd; nd = nd->next)
        if (strcmp(nd->path, path) == 0 && stat(path, &st) == 0 && logical_size(nd) > 0)
            *out = 1;
    pthread_mutex_unlock(&lock);
    return rc;
}

static int cv_full_pathname(sqlite3_vfs *vfs, const char *path, int n, char *out)
{
    (void)vfs;
    return real_vfs->xFullPathname(real_vfs, path, n, out);
}

static void *cv_dlopen(sqlite3_vfs *vfs, const char *path)
{
    (void)vfs;
    return real_vfs->xDlOpen(real_vfs, path);
}

static void cv_dlerror(sqlite3_vfs *vfs, int n, char *msg)
{
    (void)vfs;
    real_vfs->xDlError(real_vfs, n, msg);
}

static void (*cv_dlsym(sqlite3_vfs *vfs, void *h, const char *sym))(void)
{
    (void)vfs;
    return real_vfs->xDlSym(real_vfs, h, sym);
}

static void cv_dlclose(sqlite3_vfs *vfs, void *h)
{
    (void)vfs;
    real_vfs->xDlClose(real_vfs, h);
}

static int cv_randomness(sqlite3_vfs *vfs, int n, char *out)
{
    (void)vfs;
    return real_vfs->xRandomness(real_vfs, n, out);
}

static int cv_sleep(sqlite3_vfs *vfs, int us)
{
    (void)vfs;
    return real_vfs->xSleep(real_vfs, us);
}

static int cv_current_time(sqlite3_vfs *vfs, double *t)
{
    (void)vfs;
    return real_vfs->xCurrentTime(real_vfs, t);
}

static int cv_last_error(sqlite3_vfs *vfs, int n, char *msg)
{
    (void)vfs;
    return real_vfs->xGetLastError(real_vfs, n, msg);
}

static int cv_current_time64(sqlite3_vfs *vfs, sqlite3_int64 *t)
{
    (void)vfs;
    return real_vfs->xCurrentTimeInt64(real_vfs, t);
}

/* ------------------------------------------------------------------------------------ */
/* Cheap password hashes (LK_CRASHVFS_CHEAP_HASH)                                       */
/* ------------------------------------------------------------------------------------ */

static int cheap_hash;

/* Interposes libargon2's function for the daemon's objects: the same hash with the
 * smallest cost (the PHC string records it, so verification still works). */
int argon2id_hash_encoded(const uint32_t t_cost, const uint32_t m_cost,
                          const uint32_t parallelism, const void *pwd,
                          const size_t pwdlen, const void *salt, const size_t saltlen,
                          const size_t hashlen, char *encoded, const size_t encodedlen)
{
    typedef int (*hash_fn)(const uint32_t, const uint32_t, const uint32_t, const void *,
                           const size_t, const void *, const size_t, const size_t, char *,
                           const size_t);
    static hash_fn real;
    if (!real)
        *(void **)&real = dlsym(RTLD_NEXT, "argon2id_hash_encoded");
    if (!real)
        return ARGON2_MISSING_ARGS;
    if (cheap_hash)
        return real(1, 8 * parallelism, parallelism, pwd, pwdlen, salt, saltlen, hashlen,
                    encoded, encodedlen);
    return real(t_cost, m_cost, parallelism, pwd, pwdlen, salt, saltlen, hashlen, encoded,
                encodedlen);
}

static long long env_ll(const char *name, long long dflt)
{
    const char *v = getenv(name);
    return v && *v ? strtoll(v, NULL, 10) : dflt;
}

__attribute__((constructor)) static void crashvfs_register(void)
{
    real_vfs = sqlite3_vfs_find(NULL);
    if (!real_vfs || real_vfs->iVersion < 2) {
        fprintf(stderr, "crashvfs: no default VFS to wrap\n");
        _exit(3);
    }
    crash_at = env_ll("LK_CRASHVFS_AT", 0);
    seed = (uint64_t)env_ll("LK_CRASHVFS_SEED", 1);
    ckpt_every = (long)env_ll("LK_CRASHVFS_CHECKPOINT_EVERY", 0);
    ckpt_mid = env_ll("LK_CRASHVFS_CHECKPOINT_MID", 0) != 0;
    nosync = env_ll("LK_CRASHVFS_NOSYNC", 0) != 0;
    cheap_hash = env_ll("LK_CRASHVFS_CHEAP_HASH", 0) != 0;
    report_path = getenv("LK_CRASHVFS_REPORT");
    const char *fate = getenv("LK_CRASHVFS_FATE");
    if (fate && *fate)
        forced_fate = strcmp(fate, "all") == 0 ? 0 : strcmp(fate, "none") == 0 ? 1 : 2;
    if (report_path && !*report_path)
        report_path = NULL;

    memset(&cv_vfs, 0, sizeof cv_vfs);
    cv_vfs.iVersion = 2;
    cv_vfs.szOsFile = (int)sizeof(struct cfile) + real_vfs->szOsFile;
    cv_vfs.mxPathname = real_vfs->mxPathname;
    cv_vfs.zName = "crashvfs";
    cv_vfs.xOpen = cv_open;
    cv_vfs.xDelete = cv_delete;
    cv_vfs.xAccess = cv_access;
    cv_vfs.xFullPathname = cv_full_pathname;
    cv_vfs.xDlOpen = cv_dlopen;
    cv_vfs.xDlError = cv_dlerror;
    cv_vfs.xDlSym = cv_dlsym;
    cv_vfs.xDlClose = cv_dlclose;
    cv_vfs.xRandomness = cv_randomness;
    cv_vfs.xSleep = cv_sleep;
    cv_vfs.xCurrentTime = cv_current_time;
    cv_vfs.xGetLastError = cv_last_error;
    cv_vfs.xCurrentTimeInt64 = cv_current_time64;
    if (sqlite3_vfs_register(&cv_vfs, 1) != SQLITE_OK) {
        fprintf(stderr, "crashvfs: cannot register the VFS\n");
        _exit(3);
    }
}

__attribute__((destructor)) static void crashvfs_report(void)
{
    char line[160];
    pthread_mutex_lock(&lock);
    snprintf(line, sizeof line, "exit events=%lld wal_syncs=%lld\n", events, wal_syncs);
    pthread_mutex_unlock(&lock);
    report(line);
}
