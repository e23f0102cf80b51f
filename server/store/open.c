/*
 * Database lifetime: store_open() makes the directory, opens the first connection, runs
 * the migrations and starts the WAL checkpoint thread; store_close() stops it, runs a
 * final TRUNCATE checkpoint once every other connection is gone and closes.
 *
 * DESIGN: SQLite runs in WAL mode with synchronous=FULL, so a commit is on disk before
 * the client hears of it. Request threads (libmicrohttpd's pool) and job workers each own
 * a connection held in thread-specific data and closed by its destructor when the thread
 * ends (db.c). Automatic checkpoints are switched off on those connections
 * (wal_autocheckpoint=0); instead one checkpoint thread with a connection of its own runs
 * a PASSIVE checkpoint every second (it never waits for readers or writers).
 */
#include <dirent.h>
#include <errno.h>
#include <limits.h>
#include <pthread.h>
#include <sqlite3.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

#include "lk/log.h"
#include "store/internal.h"

static pthread_t ckpt_thread;
static pthread_mutex_t ckpt_lock = PTHREAD_MUTEX_INITIALIZER;
static pthread_cond_t ckpt_cond = PTHREAD_COND_INITIALIZER;
static int ckpt_stop;
static int ckpt_running;

/* ------------------------------------------------------------------------------------ */
/* Checkpoint thread                                                                    */
/* ------------------------------------------------------------------------------------ */

static void *checkpoint_main(void *arg)
{
    sqlite3 *db = arg;
    pthread_mutex_lock(&ckpt_lock);
    while (!ckpt_stop) {
        struct timespec ts;
        clock_gettime(CLOCK_REALTIME, &ts);
        ts.tv_sec += 1;
        pthread_cond_timedwait(&ckpt_cond, &ckpt_lock, &ts);
        if (ckpt_stop)
            break;
        pthread_mutex_unlock(&ckpt_lock);
        int log = 0, done = 0;
        int rc =
            sqlite3_wal_checkpoint_v2(db, NULL, SQLITE_CHECKPOINT_PASSIVE, &log, &done);
        if (rc != SQLITE_OK && rc != SQLITE_BUSY)
            lk_log(LK_LOG_WARN, "store", "checkpoint: %s", sqlite3_errmsg(db));
        pthread_mutex_lock(&ckpt_lock);
    }
    pthread_mutex_unlock(&ckpt_lock);
    store__close_conn(db);
    return NULL;
}

/* ------------------------------------------------------------------------------------ */
/* Open and close                                                                       */
/* ------------------------------------------------------------------------------------ */

/* mkdir -p of the directory part of `path`. */
static int make_parents(const char *path)
{
    char buf[PATH_MAX];
    if (snprintf(buf, sizeof buf, "%s", path) >= (int)sizeof buf)
        return -1;
    char *slash = strrchr(buf, '/');
    if (!slash || slash == buf)
        return 0;
    *slash = '\0';
    for (char *p = buf + 1; *p; p++) {
        if (*p != '/')
            continue;
        *p = '\0';
        if (mkdir(buf, 0755) != 0 && errno != EEXIST)
            return -1;
        *p = '/';
    }
    if (mkdir(buf, 0755) != 0 && errno != EEXIST)
        return -1;
    return 0;
}

int store_open(const char *path, const char *migrations_dir, char *err, size_t errn)
{
    if (make_parents(path) != 0) {
        snprintf(err, errn, "cannot create the directory of %s: %s", path,
                 strerror(errno));
        return -1;
    }
    if (sqlite3_threadsafe() == 0) {
        snprintf(err, errn, "SQLite was built without thread support");
        return -1;
    }
    if (store__conn_init(path, err, errn) != 0)
        return -1;
    sqlite3 *db = store_db();
    if (!db) {
        snprintf(err, errn, "cannot open the database %s", path);
        goto fail;
    }
    if (store_migrate(migrations_dir, err, errn) != 0)
        goto fail;

    sqlite3 *cdb = store__open_conn(0);
    if (!cdb) {
        snprintf(err, errn, "cannot open the checkpoint connection");
        goto fail;
    }
    ckpt_stop = 0;
    if (pthread_create(&ckpt_thread, NULL, checkpoint_main, cdb) != 0) {
        sqlite3_close(cdb);
        snprintf(err, errn, "cannot start the checkpoint thread");
        goto fail;
    }
    ckpt_running = 1;
    return 0;

fail:
    store__conn_fini();
    return -1;
}

void store_close(void)
{
    sqlite3 *db = store__thread_conn();
    if (!store__is_open())
        return;
    if (ckpt_running) {
        pthread_mutex_lock(&ckpt_lock);
        ckpt_stop = 1;
        pthread_cond_signal(&ckpt_cond);
        pthread_mutex_unlock(&ckpt_lock);
        pthread_join(ckpt_thread, NULL);
        ckpt_running = 0;
    }
    if (db) {
        int rc =
            sqlite3_wal_checkpoint_v2(db, NULL, SQLITE_CHECKPOINT_TRUNCATE, NULL, NULL);
        if (rc != SQLITE_OK)
            lk_log(LK_LOG_WARN, "store", "final checkpoint: %s", sqlite3_errmsg(db));
    }
    store__conn_fini();
}

