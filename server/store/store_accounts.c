/*
 * Accounts in the store: users and the tokens (sessions, API tokens) that authenticate
 * them. Tokens are found by the SHA-256 of their secret; the secret itself is never
 * stored.
 */
#include <string.h>

#include "store/internal.h"

/* A user's columns, their format (internal.h) and their destinations in `u`. */
#define USER_COLS "id, email, name, created_at"
#define USER_FMT  "issi"
#define USER_OUT(u)                                                                      \
    &(u)->id, (u)->email, sizeof(u)->email, (u)->name, sizeof(u)->name, &(u)->created_at

int store_user_create(const char *email, const char *name, const char *phc,
                      struct store_user *out)
{
    return store__get("user create",
                      "INSERT INTO users (email, name, password, created_at)"
                      " VALUES (?, ?, ?, ?) RETURNING " USER_COLS,
                      "ttti", email, name, phc, store__now(), USER_FMT, USER_OUT(out));
}

int store_user_by_email(const char *email, struct store_user *out, char *phc, size_t phcn)
{
    char none[1];
    return store__get(
        "user by email", "SELECT " USER_COLS ", password FROM users WHERE email = ?", "t",
        email, USER_FMT "s", USER_OUT(out), phc ? phc : none, phc ? phcn : sizeof none);
}

int store_user_get(int64_t id, struct store_user *out)
{
    return store__get("user get", "SELECT " USER_COLS " FROM users WHERE id = ?", "i", id,
                      USER_FMT, USER_OUT(out));
}

/* ------------------------------------------------------------------------------------ */
/* Tokens                                                                               */
/* ------------------------------------------------------------------------------------ */

#define TOKEN_COLS                                                                       \
    "id, user_id, kind, name, created_at, last_used_at, expires_at, idle_seconds"
#define TOKEN_FMT "iiksiiii"
#define TOKEN_OUT(t)                                                                     \
    &(t)->id, &(t)->user_id, &(t)->kind, (t)->name, sizeof(t)->name, &(t)->created_at,   \
        &(t)->last_used_at, &(t)->expires_at, &(t)->idle_seconds

static const char *kind_name(int kind)
{
    return kind == STORE_TOKEN_API       ? "api"
           : kind == STORE_TOKEN_SESSION ? "session"
                                         : NULL;
}

int store_token_create(int64_t user, enum store_token_kind kind, const char *name,
                       const uint8_t hash[32], int64_t now, int64_t expires_at,
                       int64_t idle_seconds, struct store_token *out)
{
    return store__get("token create",
                      "INSERT INTO tokens (user_id, kind, name, hash, created_at,"
                      " last_used_at, expires_at, idle_seconds)"
                      " VALUES (?1, ?2, ?3, ?4, ?5, ?5, ?6, ?7) RETURNING " TOKEN_COLS,
                      "ittbiii", user, kind_name(kind), name ? name : "", hash,
                      (size_t)32, now, expires_at, idle_seconds, TOKEN_FMT,
                      TOKEN_OUT(out));
}

int store_token_lookup(const uint8_t hash[32], int64_t now, int64_t touch_s,
                       struct store_token *out)
{
    int rc = store__get("token lookup",
                        "SELECT " TOKEN_COLS " FROM tokens WHERE hash = ?1"
                        " AND revoked_at IS NULL AND expires_at > ?2"
                        " AND last_used_at + idle_seconds > ?2",
                        "bi", hash, (size_t)32, now, TOKEN_FMT, TOKEN_OUT(out));
    if (rc != STORE_OK || now - out->last_used_at < touch_s)
        return rc;
    /* Refresh the idle clock now and then, not on every request (each write is a
     * synchronous commit). A failure here does not fail the request. */
    if (store__exec(STORE_OK, "token touch",
                    "UPDATE tokens SET last_used_at = ? WHERE id = ?", "ii", now,
                    out->id) == STORE_OK)
        out->last_used_at = now;
    return STORE_OK;
}

int store_token_revoke(int64_t user, int64_t id, int kind, int64_t now)
{
    return store__exec(STORE_NOTFOUND, "token revoke",
                       "UPDATE tokens SET revoked_at = ? WHERE id = ? AND user_id = ?"
                       " AND revoked_at IS NULL AND (?4 IS NULL OR kind = ?4)",
                       "iiit", now, id, user, kind_name(kind));
}

int store_token_list(int64_t user, int64_t now,
                     int (*fn)(void *ctx, const struct store_token *t), void *ctx)
{
    struct store_stmt q;
    struct store_token t;
    store__query(&q, "token list",
                 "SELECT " TOKEN_COLS " FROM tokens WHERE user_id = ?1 AND kind = 'api'"
                 " AND revoked_at IS NULL AND expires_at > ?2"
                 " AND last_used_at + idle_seconds > ?2 ORDER BY id DESC",
                 "ii", user, now);
    while (store__next(&q, TOKEN_FMT, TOKEN_OUT(&t)) && fn(ctx, &t) == 0)
        ;
    return store__end(&q);
}
