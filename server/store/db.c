/*
 * Database lifetime: opening connections with the store's pragmas, one per thread, the
 * migration runner, and the WAL checkpoint thread.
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

static pthread_t ckpt_thread;
static pthread_mutex_t ckpt_lock = PTHREAD_MUTEX_INITIALIZER;
static pthread_cond_t ckpt_cond = PTHREAD_COND_INITIALIZER;
static int ckpt_stop;
static int ckpt_running;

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
static sqlite3 *open_conn(int autocheckpoint)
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

static void close_conn(void *p)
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
    db = open_conn(0);
    if (db && sqlite3_prepare_v2(db, "ROLLBACK", -1, &rollback_st, NULL) != SQLITE_OK) {
        lk_log(LK_LOG_ERROR, "store", "preparing ROLLBACK: %s", sqlite3_errmsg(db));
        sqlite3_close(db);
        return NULL;
    }
    if (db && pthread_setspecific(conn_key, db) != 0) {
        close_conn(db);
        db = NULL;
    }
    return db;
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
/* Migrations                                                                           */
/* ------------------------------------------------------------------------------------ */

struct migration {
    int version;
    char name[256];
};

static int cmp_migration(const void *a, const void *b)
{
    const struct migration *x = a, *y = b;
    return (x->version > y->version) - (x->version < y->version);
}

/* Version of a file named NNNN_name.sql or NNNN-name.sql, or -1. */
static int migration_version(const char *name)
{
    size_t n = strlen(name);
    if (n < 9 || strcmp(name + n - 4, ".sql") != 0)
        return -1;
    for (int i = 0; i < 4; i++)
        if (name[i] < '0' || name[i] > '9')
            return -1;
    if (name[4] != '_' && name[4] != '-')
        return -1;
    return (name[0] - '0') * 1000 + (name[1] - '0') * 100 + (name[2] - '0') * 10 +
           (name[3] - '0');
}

static char *slurp(const char *path)
{
    FILE *f = fopen(path, "rb");
    if (!f)
        return NULL;
    char *buf = NULL;
    size_t len = 0, cap = 0;
    for (;;) {
        if (cap - len < 4096) {
            if (cap > (8u << 20))
                break; /* a migration over 8 MiB is not one */
            char *nb = realloc(buf, cap + 65536);
            if (!nb)
                break;
            buf = nb;
            cap += 65536;
        }
        size_t got = fread(buf + len, 1, cap - len - 1, f);
        len += got;
        if (got == 0) {
            if (ferror(f))
                break;
            fclose(f);
            buf[len] = '\0';
            return buf;
        }
    }
    fclose(f);
    free(buf);
    return NULL;
}

/* Whether version `v` is among the `n` migrations of `list`. */
static int listed(const struct migration *list, int n, int64_t v)
{
    for (int i = 0; i < n; i++)
        if (list[i].version == v)
            return 1;
    return 0;
}

int store_migrate(const char *dir, char *err, size_t errn)
{
    struct migration *list = NULL;
    int n = 0, cap = 0, rc = -1;
    char *sql = NULL;
    sqlite3 *db = store_db();

    if (!db) {
        snprintf(err, errn, "cannot open the database");
        return -1;
    }
    DIR *d = opendir(dir);
    if (!d) {
        snprintf(err, errn, "cannot read migrations directory %s: %s", dir,
                 strerror(errno));
        return -1;
    }
    struct dirent *e;
    while ((e = readdir(d)) != NULL) {
        int v = migration_version(e->d_name);
        if (v < 0)
            continue;
        if (n == cap) {
            cap = cap ? 2 * cap : 16;
            struct migration *nl = realloc(list, (size_t)cap * sizeof *list);
            if (!nl) {
                closedir(d);
                free(list);
                snprintf(err, errn, "out of memory");
                return -1;
            }
            list = nl;
        }
        list[n].version = v;
        snprintf(list[n].name, sizeof list[n].name, "%s", e->d_name);
        n++;
    }
    closedir(d);
    qsort(list, (size_t)n, sizeof *list, cmp_migration);
    for (int i = 1; i < n; i++)
        if (list[i].version == list[i - 1].version) {
            snprintf(err, errn, "migrations %s and %s share version %d", list[i - 1].name,
                     list[i].name, list[i].version);
            goto out;
        }

    if (sqlite3_exec(db,
                     "CREATE TABLE IF NOT EXISTS schema_migrations ("
                     " version INTEGER PRIMARY KEY, name TEXT NOT NULL,"
                     " applied_at INTEGER NOT NULL)",
                     NULL, NULL, NULL) != SQLITE_OK ||
        sqlite3_exec(db, "BEGIN IMMEDIATE", NULL, NULL, NULL) != SQLITE_OK) {
        snprintf(err, errn, "cannot prepare the schema_migrations table: %s",
                 sqlite3_errmsg(db));
        goto out;
    }

    /* Every recorded version must exist in the directory. */
    struct store_stmt q;
    int64_t v = 0;
    char name[256];
    int missing = 0;
    store__query(&q, "migrations",
                 "SELECT version, name FROM schema_migrations"
                 " ORDER BY version",
                 "");
    while (!missing && store__next(&q, "is", &v, name, sizeof name))
        missing = !listed(list, n, v);
    if (store__end(&q) != STORE_OK)
        goto sqlfail;
    if (missing) {
        snprintf(err, errn,
                 "the database has migration %04d (%s), which %s does not have: it is "
                 "newer than this program",
                 (int)v, name, dir);
        goto rollback;
    }

    int applied = 0;
    for (int i = 0; i < n; i++) {
        int64_t version = list[i].version;
        int st =
            store__get("migrations", "SELECT 1 FROM schema_migrations WHERE version = ?",
                       "i", version, "");
        if (st == STORE_OK)
            continue;
        if (st != STORE_NOTFOUND)
            goto sqlfail;

        char path[PATH_MAX];
        snprintf(path, sizeof path, "%s/%s", dir, list[i].name);
        sql = slurp(path);
        if (!sql) {
            snprintf(err, errn, "cannot read %s", path);
            goto rollback;
        }
        char *msg = NULL;
        if (sqlite3_exec(db, sql, NULL, NULL, &msg) != SQLITE_OK) {
            snprintf(err, errn, "migration %s failed: %s", list[i].name,
                     msg ? msg : sqlite3_errmsg(db));
            sqlite3_free(msg);
            goto rollback;
        }
        free(sql);
        sql = NULL;
        if (store__exec(STORE_OK, "migrations",
                        "INSERT INTO schema_migrations (version, name, applied_at)"
                        " VALUES (?, ?, ?)",
                        "iti", version, list[i].name, store__now()) != STORE_OK)
            goto sqlfail;
        lk_log(LK_LOG_INFO, "store", "applied migration %s", list[i].name);
        applied++;
    }
    /* The schema must hold together after the upgrade. */
    char table[128];
    int fk = store__get("migrations", "PRAGMA foreign_key_check", "", "s", table,
                        sizeof table);
    if (fk == STORE_OK) {
        snprintf(err, errn, "foreign key check failed after migrating (table %s)", table);
        goto rollback;
    }
    if (fk != STORE_NOTFOUND || sqlite3_exec(db, "COMMIT", NULL, NULL, NULL) != SQLITE_OK)
        goto sqlfail;
    if (applied == 0)
        lk_log(LK_LOG_DEBUG, "store", "schema is up to date");
    rc = 0;
    goto out;

sqlfail:
    snprintf(err, errn, "migrating: %s", sqlite3_errmsg(db));
rollback:
    sqlite3_exec(db, "ROLLBACK", NULL, NULL, NULL);
out:
    free(sql);
    free(list);
    return rc;
}

int store_schema_version(void)
{
    int v = -1;
    store__get("schema version",
               "SELECT coalesce(max(version), -1) FROM schema_migrations", "", "d", &v);
    return v;
}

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
    close_conn(db);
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
    if (opened) {
        snprintf(err, errn, "the store is already open");
        return -1;
    }
    if (snprintf(db_path, sizeof db_path, "%s", path) >= (int)sizeof db_path) {
        snprintf(err, errn, "database path too long");
        return -1;
    }
    if (make_parents(path) != 0) {
        snprintf(err, errn, "cannot create the directory of %s: %s", path,
                 strerror(errno));
        return -1;
    }
    if (sqlite3_threadsafe() == 0) {
        snprintf(err, errn, "SQLite was built without thread support");
        return -1;
    }
    if (pthread_key_create(&conn_key, close_conn) != 0) {
        snprintf(err, errn, "pthread_key_create failed");
        return -1;
    }
    opened = 1;
    sqlite3 *db = store_db();
    if (!db) {
        snprintf(err, errn, "cannot open the database %s", path);
        goto fail;
    }
    if (store_migrate(migrations_dir, err, errn) != 0)
        goto fail;

    sqlite3 *cdb = open_conn(0);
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
    close_conn(pthread_getspecific(conn_key));
    pthread_setspecific(conn_key, NULL);
    pthread_key_delete(conn_key);
    opened = 0;
    return -1;
}

void store_close(void)
{
    if (!opened)
        return;
    if (ckpt_running) {
        pthread_mutex_lock(&ckpt_lock);
        ckpt_stop = 1;
        pthread_cond_signal(&ckpt_cond);
        pthread_mutex_unlock(&ckpt_lock);
        pthread_join(ckpt_thread, NULL);
        ckpt_running = 0;
    }
    sqlite3 *db = pthread_getspecific(conn_key);
    if (db) {
        int rc =
            sqlite3_wal_checkpoint_v2(db, NULL, SQLITE_CHECKPOINT_TRUNCATE, NULL, NULL);
        if (rc != SQLITE_OK)
            lk_log(LK_LOG_WARN, "store", "final checkpoint: %s", sqlite3_errmsg(db));
        close_conn(db);
        pthread_setspecific(conn_key, NULL);
    }
    pthread_key_delete(conn_key);
    opened = 0;
}

/* ------------------------------------------------------------------------------------ */
/* Small services                                                                       */
/* ------------------------------------------------------------------------------------ */

int store_random(void *buf, size_t n)
{
    return n <= 256 && getentropy(buf, n) == 0 ? 0 : -1;
}
