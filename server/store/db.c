/*
 * Connections and transactions: one connection per thread with the store's pragmas,
 * BEGIN/COMMIT/ROLLBACK, and the store's error mapping. The lifetime (open, migrate,
 * checkpoint, close) is open.c's, the migration runner migrate.c's; both sit above this
 * file and stmt.c, so that nothing here calls up.
 *
 * DESIGN: SQLite runs in WAL mode with synchronous=FULL, so a commit is on disk before
 * the client hears of it. Request threads (libmicrohttpd's pool) and job workers each own
 * a connection held in thread-specific data and closed by its destructor when the thread
 * ends. Automatic checkpoints are switched off on those connections
 * (wal_autocheckpoint=0); instead one checkpoint thread with a connection of its own runs
 * a PASSIVE checkpoint every second (it never waits for readers or writers), and
 * store_close() runs a final TRUNCATE checkpoint once every other connection is gone.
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

#include "store/internal.h"

static char db_path[PATH_MAX];
static pthread_key_t conn_key;
static int opened;


/* ------------------------------------------------------------------------------------ */
/* Errors                                                                               */
/* ------------------------------------------------------------------------------------ */

/* Whether this thread's last store failure was the storage refusing writes. */
static _Thread_local int last_unwritable;

int store__fail(sqlite3 *db, int rc, const char *what)
{
    lk_log(LK_LOG_ERROR, "store", "%s: %s (%d)", what,
           db ? sqlite3_errmsg(db) : "no database", rc);
    int primary = rc & 0xff;
    last_unwritable = primary == SQLITE_FULL || primary == SQLITE_READONLY ||
                      primary == SQLITE_IOERR || primary == SQLITE_CANTOPEN;
    return STORE_ERROR;
}

int store_unwritable(void)
{
    int v = last_unwritable;
    last_unwritable = 0;
    return v;
}

/* ------------------------------------------------------------------------------------ */
/* Connections                                                                          */
/* ------------------------------------------------------------------------------------ */

static int exec(sqlite3 *db, const char *sql)
{
    char *msg = NULL;
    int rc = sqlite3_exec(db, sql, NULL, NULL, &msg);
    if (rc != SQLITE_OK) {
        lk_log(LK_LOG_ERROR, "store", "%s: %s", sql, msg ? msg : sqlite3_errstr(rc));
        sqlite3_free(msg);
    }
    return rc;
}

/* Open a connection to the database with the store's pragmas; NULL on failure. */
sqlite3 *store__open_conn(int autocheckpoint)
{
    sqlite3 *db = NULL;
    int rc = sqlite3_open_v2(
        db_path, &db, SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE | SQLITE_OPEN_NOMUTEX,
        NULL);
    if (rc != SQLITE_OK) {
        lk_log(LK_LOG_ERROR, "store", "cannot open the database: %s",
               db ? sqlite3_errmsg(db) : sqlite3_errstr(rc));
        sqlite3_close(db);
        return NULL;
    }
    sqlite3_busy_timeout(db, 5000);
    sqlite3_extended_result_codes(db, 1);
    if (exec(db, "PRAGMA journal_mode=WAL") != SQLITE_OK ||
        exec(db, "PRAGMA foreign_keys=ON") != SQLITE_OK ||
        exec(db, "PRAGMA synchronous=FULL") != SQLITE_OK ||
        exec(db, autocheckpoint ? "PRAGMA wal_autocheckpoint=1000"
                                : "PRAGMA wal_autocheckpoint=0") != SQLITE_OK) {
        sqlite3_close(db);
        return NULL;
    }
    /* Fault tests: a database that cannot grow past N pages behaves like a full disk. */
    const char *maxp = getenv("LINKAGED_TEST_MAX_PAGE_COUNT");
    if (maxp && *maxp) {
        char sql[64];
        snprintf(sql, sizeof sql, "PRAGMA max_page_count=%ld", strtol(maxp, NULL, 10));
        exec(db, sql);
    }
    return db;
}

/*
 * The ROLLBACK of this thread's connection (store_db()), prepared when it opens: a
 * transaction must roll back when memory has run out, and preparing the statement then
 * needs memory too. Without it the transaction would stay open, holding the write lock,
 * and the next request on this thread would read its half-made changes.
 */
static _Thread_local sqlite3_stmt *rollback_st;

void store__close_conn(void *p)
{
    sqlite3 *db = p;
    if (db && rollback_st && sqlite3_db_handle(rollback_st) == db) {
        sqlite3_finalize(rollback_st);
        rollback_st = NULL;
    }
    if (db && sqlite3_close(db) != SQLITE_OK)
        lk_log(LK_LOG_WARN, "store", "closing a connection: %s", sqlite3_errmsg(db));
}

sqlite3 *store_db(void)
{
    if (!opened)
        return NULL;
    sqlite3 *db = pthread_getspecific(conn_key);
    if (db)
        return db;
    db = store__open_conn(0);
    if (db && sqlite3_prepare_v2(db, "ROLLBACK", -1, &rollback_st, NULL) != SQLITE_OK) {
        lk_log(LK_LOG_ERROR, "store", "preparing ROLLBACK: %s", sqlite3_errmsg(db));
        sqlite3_close(db);
        return NULL;
    }
    if (db && pthread_setspecific(conn_key, db) != 0) {
        store__close_conn(db);
        db = NULL;
    }
    return db;
}


int store__conn_init(const char *path, char *err, size_t errn)
{
    if (opened) {
        snprintf(err, errn, "the store is already open");
        return -1;
    }
    if (snprintf(db_path, sizeof db_path, "%s", path) >= (int)sizeof db_path) {
        snprintf(err, errn, "database path too long");
        return -1;
    }
    if (pthread_key_create(&conn_key, store__close_conn) != 0) {
        snprintf(err, errn, "pthread_key_create failed");
        return -1;
    }
    opened = 1;
    return 0;
}

int store__is_open(void)
{
    return opened;
}

sqlite3 *store__thread_conn(void)
{
    return opened ? pthread_getspecific(conn_key) : NULL;
}

void store__conn_fini(void)
{
    if (!opened)
        return;
    store__close_conn(pthread_getspecific(conn_key));
    pthread_setspecific(conn_key, NULL);
    pthread_key_delete(conn_key);
    opened = 0;
}

/* ------------------------------------------------------------------------------------ */
/* Transactions                                                                         */
/* ------------------------------------------------------------------------------------ */

int store__begin(void)
{
    sqlite3 *db = store_db();
    if (!db)
        return STORE_ERROR;
    int rc = sqlite3_exec(db, "BEGIN IMMEDIATE", NULL, NULL, NULL);
    return rc == SQLITE_OK ? STORE_OK : store__fail(db, rc, "begin");
}

int store__commit(int rc)
{
    sqlite3 *db = store_db();
    if (rc == STORE_OK && db) {
        int s = sqlite3_exec(db, "COMMIT", NULL, NULL, NULL);
        if (s == SQLITE_OK)
            return STORE_OK;
        rc = store__fail(db, s, "commit");
    }
    store__rollback(db);
    return rc;
}

void store__rollback(sqlite3 *db)
{
    if (!db || sqlite3_get_autocommit(db))
        return;
    if (rollback_st && sqlite3_db_handle(rollback_st) == db) {
        sqlite3_step(rollback_st);
        sqlite3_reset(rollback_st);
    }
    if (!sqlite3_get_autocommit(db))
        sqlite3_exec(db, "ROLLBACK", NULL, NULL, NULL);
}

int64_t store__now(void)
{
    return (int64_t)time(NULL);
}

/* ------------------------------------------------------------------------------------ */
/* Small services                                                                       */
/* ------------------------------------------------------------------------------------ */

int store_random(void *buf, size_t n)
{
    return n <= 256 && getentropy(buf, n) == 0 ? 0 : -1;
}
