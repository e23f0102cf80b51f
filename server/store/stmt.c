/*
 * The statement helper of the store (internal.h): prepare on the calling thread's
 * connection, bind typed parameters from a format string, step, read the columns of a
 * row into typed destinations from another, finalize, and turn SQLite's codes into the
 * store's. The store's files hold SQL and formats only; every failure path is here.
 */
#include <assert.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "store/internal.h"


/* Roles as the database stores them (read by the column reader below). */
static const char *const role_names[] = {"none", "viewer", "editor", "owner"};

const char *store_role_name(enum store_role r)
{
    return r >= STORE_VIEWER && r <= STORE_OWNER ? role_names[r] : "none";
}

enum store_role store_role_parse(const char *s)
{
    for (int r = STORE_VIEWER; s && r <= STORE_OWNER; r++)
        if (strcmp(s, role_names[r]) == 0)
            return (enum store_role)r;
    return STORE_ROLE_NONE;
}

/* The outcome of a failed sqlite3_step(). */
static int step_error(struct store_stmt *q, int s)
{
    if (s == SQLITE_CONSTRAINT_UNIQUE || s == SQLITE_CONSTRAINT_PRIMARYKEY)
        return STORE_CONFLICT;
    return store__fail(q->db, s, q->what);
}

static int bind(struct store_stmt *q, const char *binds, va_list *ap)
{
    for (int i = 1; *binds; binds++, i++) {
        int rc;
        switch (*binds) {
        case 'i':
            rc = sqlite3_bind_int64(q->st, i, va_arg(*ap, int64_t));
            break;
        case 'I': {
            int64_t v = va_arg(*ap, int64_t);
            rc = v ? sqlite3_bind_int64(q->st, i, v) : sqlite3_bind_null(q->st, i);
            break;
        }
        case 't':
            rc =
                sqlite3_bind_text(q->st, i, va_arg(*ap, const char *), -1, SQLITE_STATIC);
            break;
        case 'b': {
            const void *p = va_arg(*ap, const void *);
            size_t n = va_arg(*ap, size_t);
            rc = sqlite3_bind_blob(q->st, i, p, (int)n, SQLITE_STATIC);
            break;
        }
        default:
            assert(!"unknown parameter format");
            rc = SQLITE_MISUSE;
        }
        if (rc != SQLITE_OK)
            return store__fail(q->db, rc, q->what);
    }
    return STORE_OK;
}

static int vquery(struct store_stmt *q, const char *what, const char *sql,
                  const char *binds, va_list *ap)
{
    memset(q, 0, sizeof *q);
    q->what = what;
    q->db = store_db();
    if (!q->db)
        return q->rc = STORE_ERROR;
    int rc = sqlite3_prepare_v2(q->db, sql, -1, &q->st, NULL);
    if (rc != SQLITE_OK)
        return q->rc = store__fail(q->db, rc, what);
    /* Our invariant: a letter for every parameter of the SQL. */
    assert(sqlite3_bind_parameter_count(q->st) == (int)strlen(binds));
    return q->rc = bind(q, binds, ap);
}

/* Free what the last read allocated. */
static void drop_owned(struct store_stmt *q)
{
    for (int i = 0; i < q->n_strs; i++) {
        free(*q->strs[i]);
        *q->strs[i] = NULL;
    }
    if (q->blob) {
        free(*q->blob);
        *q->blob = NULL;
    }
    q->n_strs = 0;
    q->blob = NULL;
}

/* A strdup of column `c`, NULL when out of memory (or, with `keep_null`, when the
 * column is NULL); recorded in `q` for drop_owned(). */
static int dup_column(struct store_stmt *q, int c, char **dst, int keep_null)
{
    const unsigned char *t = sqlite3_column_text(q->st, c);
    *dst = NULL;
    if (!t && keep_null)
        return 0;
    if (!(*dst = strdup(t ? (const char *)t : "")))
        return -1;
    assert(q->n_strs < (int)(sizeof q->strs / sizeof q->strs[0]));
    q->strs[q->n_strs++] = dst;
    return 0;
}

static int read_blob(struct store_stmt *q, int c, void **dst, size_t *len)
{
    if (!dst || sqlite3_column_type(q->st, c) != SQLITE_BLOB)
        return 0;
    int n = sqlite3_column_bytes(q->st, c);
    if (!(*dst = malloc((size_t)n + 1)))
        return -1;
    memcpy(*dst, sqlite3_column_blob(q->st, c), (size_t)n);
    *len = (size_t)n;
    q->blob = dst;
    return 0;
}

/* Read the current row into the destinations of `cols`. STORE_OK, or STORE_ERROR when
 * out of memory (with nothing allocated). */
static int read_row(struct store_stmt *q, const char *cols, va_list *ap)
{
    int failed = 0;
    q->n_strs = 0;
    q->blob = NULL;
    assert(!*cols || sqlite3_column_count(q->st) == (int)strlen(cols));
    for (int c = 0; *cols; cols++, c++) {
        switch (*cols) {
        case 'i':
            *va_arg(*ap, int64_t *) = sqlite3_column_int64(q->st, c);
            break;
        case 'd':
            *va_arg(*ap, int *) = sqlite3_column_int(q->st, c);
            break;
        case 's': {
            char *dst = va_arg(*ap, char *);
            size_t n = va_arg(*ap, size_t);
            const unsigned char *t = sqlite3_column_text(q->st, c);
            snprintf(dst, n, "%s", t ? (const char *)t : "");
            break;
        }
        case 'S':
        case 'z':
            failed |= dup_column(q, c, va_arg(*ap, char **), *cols == 'z');
            break;
        case 'B': {
            void **dst = va_arg(*ap, void **);
            size_t *len = va_arg(*ap, size_t *);
            failed |= read_blob(q, c, dst, len);
            break;
        }
        case 'r':
            *va_arg(*ap, enum store_role *) =
                store_role_parse((const char *)sqlite3_column_text(q->st, c));
            break;
        case 'k': {
            const char *k = (const char *)sqlite3_column_text(q->st, c);
            *va_arg(*ap, enum store_token_kind *) =
                k && strcmp(k, "api") == 0 ? STORE_TOKEN_API : STORE_TOKEN_SESSION;
            break;
        }
        default:
            assert(!"unknown column format");
            failed = 1;
        }
    }
    if (!failed)
        return STORE_OK;
    drop_owned(q);
    return STORE_ERROR;
}

int store__query(struct store_stmt *q, const char *what, const char *sql,
                 const char *binds, ...)
{
    va_list ap;
    va_start(ap, binds);
    int rc = vquery(q, what, sql, binds, &ap);
    va_end(ap);
    return rc;
}

int store__next(struct store_stmt *q, const char *cols, ...)
{
    if (q->rc != STORE_OK)
        return 0;
    int s = sqlite3_step(q->st);
    if (s != SQLITE_ROW) {
        if (s != SQLITE_DONE)
            q->rc = step_error(q, s);
        return 0;
    }
    va_list ap;
    va_start(ap, cols);
    q->rc = read_row(q, cols, &ap);
    va_end(ap);
    return q->rc == STORE_OK;
}

int store__end(struct store_stmt *q)
{
    sqlite3_finalize(q->st);
    q->st = NULL;
    return q->rc;
}

int store__get(const char *what, const char *sql, const char *binds, ...)
{
    struct store_stmt q;
    va_list ap;
    va_start(ap, binds);
    int rc = vquery(&q, what, sql, binds, &ap);
    const char *cols = va_arg(ap, const char *);
    int s = rc == STORE_OK ? sqlite3_step(q.st) : SQLITE_OK;
    if (rc == STORE_OK)
        rc = s == SQLITE_ROW    ? read_row(&q, cols, &ap)
             : s == SQLITE_DONE ? STORE_NOTFOUND
                                : step_error(&q, s);
    va_end(ap);
    /* A write (INSERT ... RETURNING) commits when it runs to its end: step there, so
     * that a failed commit is an error and not a quiet loss in sqlite3_finalize(). */
    if (rc == STORE_OK && !sqlite3_stmt_readonly(q.st)) {
        while ((s = sqlite3_step(q.st)) == SQLITE_ROW)
            ;
        if (s != SQLITE_DONE) {
            drop_owned(&q);
            rc = step_error(&q, s);
        }
    }
    sqlite3_finalize(q.st);
    return rc;
}

int store__exec(int if_none, const char *what, const char *sql, const char *binds, ...)
{
    struct store_stmt q;
    va_list ap;
    va_start(ap, binds);
    int rc = vquery(&q, what, sql, binds, &ap);
    va_end(ap);
    if (rc == STORE_OK) {
        int s;
        while ((s = sqlite3_step(q.st)) == SQLITE_ROW)
            ;
        if (s != SQLITE_DONE)
            rc = step_error(&q, s);
        else if (sqlite3_changes(q.db) == 0)
            rc = if_none;
    }
    sqlite3_finalize(q.st);
    return rc;
}

int64_t store__last_id(void)
{
    sqlite3 *db = store_db();
    return db ? sqlite3_last_insert_rowid(db) : 0;
}
