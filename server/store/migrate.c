/*
 * The migration runner: migrations/NNNN_name.sql applied in order, each in its own
 * transaction, recorded in schema_migrations; the schema version. Called by store_open().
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

