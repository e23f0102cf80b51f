/*
 * Accounts in the store: users and the tokens (sessions, API tokens) that authenticate
 * them. Tokens are found by the SHA-256 of their secret; the secret itself is never
 * stored.
 */
#include <sqlite3.h>
#include <string.h>

#include "store/internal.h"

static void read_user(sqlite3_stmt *st, struct store_user *u)
{
    u->id = sqlite3_column_int64(st, 0);
    store__copy_column(st, 1, u->email, sizeof u->email);
    store__copy_column(st, 2, u->name, sizeof u->name);
    u->created_at = sqlite3_column_int64(st, 3);
}

int store_user_create(const char *email, const char *name, const char *phc,
                      struct store_user *out)
{
    sqlite3 *db = store_db();
    sqlite3_stmt *st = NULL;
    if (!db)
        return STORE_ERROR;
    int rc = store__prepare(db,
                            "INSERT INTO users (email, name, password, created_at)"
                            " VALUES (?, ?, ?, ?) RETURNING id, email, name, created_at",
                            &st);
    if (rc != STORE_OK)
        return rc;
    sqlite3_bind_text(st, 1, email, -1, SQLITE_STATIC);
    sqlite3_bind_text(st, 2, name, -1, SQLITE_STATIC);
    sqlite3_bind_text(st, 3, phc, -1, SQLITE_STATIC);
    sqlite3_bind_int64(st, 4, store__now());
    int s = sqlite3_step(st);
    if (s == SQLITE_ROW) {
        read_user(st, out);
        rc = STORE_OK;
    } else if (s == SQLITE_CONSTRAINT_UNIQUE) {
        rc = STORE_CONFLICT;
    } else {
        rc = store__fail(db, s, "user create");
    }
    sqlite3_finalize(st);
    return rc;
}

int store_user_by_email(const char *email, struct store_user *out, char *phc, size_t phcn)
{
    sqlite3 *db = store_db();
    sqlite3_stmt *st = NULL;
    if (!db)
        return STORE_ERROR;
    int rc = store__prepare(db,
                            "SELECT id, email, name, created_at, password FROM users"
                            " WHERE email = ?",
                            &st);
    if (rc != STORE_OK)
        return rc;
    sqlite3_bind_text(st, 1, email, -1, SQLITE_STATIC);
    int s = sqlite3_step(st);
    if (s == SQLITE_ROW) {
        read_user(st, out);
        if (phc)
            store__copy_column(st, 4, phc, phcn);
        rc = STORE_OK;
    } else {
        rc = s == SQLITE_DONE ? STORE_NOTFOUND : store__fail(db, s, "user by email");
    }
    sqlite3_finalize(st);
    return rc;
}

int store_user_get(int64_t id, struct store_user *out)
{
    sqlite3 *db = store_db();
    sqlite3_stmt *st = NULL;
    if (!db)
        return STORE_ERROR;
    int rc = store__prepare(
        db, "SELECT id, email, name, created_at FROM users WHERE id = ?", &st);
    if (rc != STORE_OK)
        return rc;
    sqlite3_bind_int64(st, 1, id);
    rc = store__step_one(db, st, "user get");
    if (rc == STORE_OK)
        read_user(st, out);
    sqlite3_finalize(st);
    return rc;
}

/* ------------------------------------------------------------------------------------ */
/* Tokens                                                                               */
/* ------------------------------------------------------------------------------------ */

#define TOKEN_COLUMNS                                                                    \
    "id, user_id, kind, name, created_at, last_used_at, expires_at, idle_seconds"

static void read_token(sqlite3_stmt *st, struct store_token *t)
{
    t->id = sqlite3_column_int64(st, 0);
    t->user_id = sqlite3_column_int64(st, 1);
    const char *k = (const char *)sqlite3_column_text(st, 2);
    t->kind = k && strcmp(k, "api") == 0 ? STORE_TOKEN_API : STORE_TOKEN_SESSION;
    store__copy_column(st, 3, t->name, sizeof t->name);
    t->created_at = sqlite3_column_int64(st, 4);
    t->last_used_at = sqlite3_column_int64(st, 5);
    t->expires_at = sqlite3_column_int64(st, 6);
    t->idle_seconds = sqlite3_column_int64(st, 7);
}

int store_token_create(int64_t user, enum store_token_kind kind, const char *name,
                       const uint8_t hash[32], int64_t now, int64_t expires_at,
                       int64_t idle_seconds, struct store_token *out)
{
    sqlite3 *db = store_db();
    sqlite3_stmt *st = NULL;
    if (!db)
        return STORE_ERROR;
    int rc = store__prepare(db,
                            "INSERT INTO tokens (user_id, kind, name, hash, created_at,"
                            " last_used_at, expires_at, idle_seconds)"
                            " VALUES (?, ?, ?, ?, ?, ?, ?, ?) RETURNING " TOKEN_COLUMNS,
                            &st);
    if (rc != STORE_OK)
        return rc;
    sqlite3_bind_int64(st, 1, user);
    sqlite3_bind_text(st, 2, kind == STORE_TOKEN_API ? "api" : "session", -1,
                      SQLITE_STATIC);
    sqlite3_bind_text(st, 3, name ? name : "", -1, SQLITE_STATIC);
    sqlite3_bind_blob(st, 4, hash, 32, SQLITE_STATIC);
    sqlite3_bind_int64(st, 5, now);
    sqlite3_bind_int64(st, 6, now);
    sqlite3_bind_int64(st, 7, expires_at);
    sqlite3_bind_int64(st, 8, idle_seconds);
    int s = sqlite3_step(st);
    if (s == SQLITE_ROW) {
        read_token(st, out);
        rc = STORE_OK;
    } else {
        rc = store__fail(db, s, "token create");
    }
    sqlite3_finalize(st);
    return rc;
}

int store_token_lookup(const uint8_t hash[32], int64_t now, int64_t touch_s,
                       struct store_token *out)
{
    sqlite3 *db = store_db();
    sqlite3_stmt *st = NULL;
    if (!db)
        return STORE_ERROR;
    int rc = store__prepare(db,
                            "SELECT " TOKEN_COLUMNS " FROM tokens WHERE hash = ?1"
                            " AND revoked_at IS NULL AND expires_at > ?2"
                            " AND last_used_at + idle_seconds > ?2",
                            &st);
    if (rc != STORE_OK)
        return rc;
    sqlite3_bind_blob(st, 1, hash, 32, SQLITE_STATIC);
    sqlite3_bind_int64(st, 2, now);
    rc = store__step_one(db, st, "token lookup");
    if (rc == STORE_OK)
        read_token(st, out);
    sqlite3_finalize(st);
    if (rc != STORE_OK || now - out->last_used_at < touch_s)
        return rc;

    /* Refresh the idle clock now and then, not on every request (each write is a
     * synchronous commit). A failure here does not fail the request. */
    if (store__prepare(db, "UPDATE tokens SET last_used_at = ? WHERE id = ?", &st) ==
        STORE_OK) {
        sqlite3_bind_int64(st, 1, now);
        sqlite3_bind_int64(st, 2, out->id);
        int s = sqlite3_step(st);
        if (s != SQLITE_DONE)
            store__fail(db, s, "token touch");
        sqlite3_finalize(st);
        out->last_used_at = now;
    }
    return STORE_OK;
}

int store_token_revoke(int64_t user, int64_t id, int kind, int64_t now)
{
    sqlite3 *db = store_db();
    sqlite3_stmt *st = NULL;
    if (!db)
        return STORE_ERROR;
    int rc =
        store__prepare(db,
                       "UPDATE tokens SET revoked_at = ? WHERE id = ? AND user_id = ?"
                       " AND revoked_at IS NULL AND (?4 IS NULL OR kind = ?4)",
                       &st);
    if (rc != STORE_OK)
        return rc;
    sqlite3_bind_int64(st, 1, now);
    sqlite3_bind_int64(st, 2, id);
    sqlite3_bind_int64(st, 3, user);
    if (kind == STORE_TOKEN_API)
        sqlite3_bind_text(st, 4, "api", -1, SQLITE_STATIC);
    else if (kind == STORE_TOKEN_SESSION)
        sqlite3_bind_text(st, 4, "session", -1, SQLITE_STATIC);
    int s = sqlite3_step(st);
    if (s == SQLITE_DONE)
        rc = sqlite3_changes(db) > 0 ? STORE_OK : STORE_NOTFOUND;
    else
        rc = store__fail(db, s, "token revoke");
    sqlite3_finalize(st);
    return rc;
}

int store_token_list(int64_t user, int64_t now,
                     int (*fn)(void *ctx, const struct store_token *t), void *ctx)
{
    sqlite3 *db = store_db();
    sqlite3_stmt *st = NULL;
    if (!db)
        return STORE_ERROR;
    int rc = store__prepare(db,
                            "SELECT " TOKEN_COLUMNS " FROM tokens WHERE user_id = ?1"
                            " AND kind = 'api' AND revoked_at IS NULL AND expires_at > ?2"
                            " AND last_used_at + idle_seconds > ?2 ORDER BY id DESC",
                            &st);
    if (rc != STORE_OK)
        return rc;
    sqlite3_bind_int64(st, 1, user);
    sqlite3_bind_int64(st, 2, now);
    int s;
    while ((s = sqlite3_step(st)) == SQLITE_ROW) {
        struct store_token t;
        read_token(st, &t);
        if (fn(ctx, &t) != 0)
            break;
    }
    rc =
        s == SQLITE_DONE || s == SQLITE_ROW ? STORE_OK : store__fail(db, s, "token list");
    sqlite3_finalize(st);
    return rc;
}
