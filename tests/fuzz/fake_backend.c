/*
 * In-memory stand-ins for what the HTTP harness does not fuzz: the store functions the
 * accounts and service handlers and authorization call (one user, one session and one
 * API token, nothing persisted, so every input sees the same state) and argon2 (a
 * SHA-256 "PHC string", so that a sign-in costs microseconds instead of 28 ms). The real
 * code around them, http_auth.c's token parsing, e-mail and password checks and rate
 * limits, and http_access.c's checks, runs as is.
 *
 * Not thread-safe; the harness is single-threaded.
 */
#include <argon2.h>
#include <stdio.h>
#include <string.h>

#include "fake_backend.h"
#include "fuzz.h"
#include "store/store.h"

/* ------------------------------------------------------------------------------------ */
/* argon2                                                                               */
/* ------------------------------------------------------------------------------------ */

static void fake_phc(const void *pwd, size_t n, char *out, size_t outn)
{
    uint8_t h[32];
    store_sha256(pwd, n, h);
    int k = snprintf(out, outn, "$argon2id$v=19$m=19456,t=2,p=1$ZmFrZQ$");
    for (int i = 0; i < 32 && k + 3 <= (int)outn; i++)
        k += snprintf(out + k, outn - (size_t)k, "%02x", h[i]);
}

int argon2id_hash_encoded(const uint32_t t_cost, const uint32_t m_cost,
                          const uint32_t parallelism, const void *pwd,
                          const size_t pwdlen, const void *salt, const size_t saltlen,
                          const size_t hashlen, char *encoded, const size_t encodedlen)
{
    (void)t_cost, (void)m_cost, (void)parallelism, (void)salt, (void)saltlen,
        (void)hashlen;
    if (encodedlen < 110)
        return ARGON2_ENCODING_FAIL;
    fake_phc(pwd, pwdlen, encoded, encodedlen);
    return ARGON2_OK;
}

int argon2id_verify(const char *encoded, const void *pwd, const size_t pwdlen)
{
    char want[128];
    fake_phc(pwd, pwdlen, want, sizeof want);
    return strcmp(encoded, want) == 0 ? ARGON2_OK : ARGON2_VERIFY_MISMATCH;
}

/* ------------------------------------------------------------------------------------ */
/* Store                                                                                */
/* ------------------------------------------------------------------------------------ */

static const struct store_user the_user = {FAKE_USER_ID, FAKE_EMAIL, "Fuzz", 1700000000};

int store_random(void *buf, size_t n)
{
    static uint32_t x = 12345;
    for (size_t i = 0; i < n; i++) {
        x = x * 1103515245u + 12345u;
        ((uint8_t *)buf)[i] = (uint8_t)(x >> 16);
    }
    return 0;
}

int store_unwritable(void)
{
    return 0;
}

int store_schema_version(void)
{
    return 7;
}

void store_job_counts(int64_t *queued, int64_t *running)
{
    *queued = 1;
    *running = 0;
}

int store_user_create(const char *email, const char *name, const char *phc,
                      struct store_user *out)
{
    FUZZ_CHECK(strlen(email) <= STORE_EMAIL_MAX && strlen(name) <= STORE_NAME_MAX &&
                   strlen(phc) < STORE_PHC_MAX,
               "store_user_create with oversized fields");
    if (strcmp(email, FAKE_EMAIL) == 0)
        return STORE_CONFLICT;
    out->id = FAKE_USER_ID + 1;
    snprintf(out->email, sizeof out->email, "%s", email);
    snprintf(out->name, sizeof out->name, "%s", name);
    out->created_at = 1700000000;
    return STORE_OK;
}

int store_user_by_email(const char *email, struct store_user *out, char *phc, size_t phcn)
{
    if (strcmp(email, FAKE_EMAIL) != 0)
        return STORE_NOTFOUND;
    *out = the_user;
    if (phc)
        fake_phc(FAKE_PASSWORD, strlen(FAKE_PASSWORD), phc, phcn);
    return STORE_OK;
}

int store_user_get(int64_t id, struct store_user *out)
{
    if (id != FAKE_USER_ID)
        return STORE_NOTFOUND;
    *out = the_user;
    return STORE_OK;
}

static void fill_token(struct store_token *t, int64_t id, enum store_token_kind kind,
                       const char *name)
{
    memset(t, 0, sizeof *t);
    t->id = id;
    t->user_id = FAKE_USER_ID;
    t->kind = kind;
    snprintf(t->name, sizeof t->name, "%s", name);
    t->created_at = 1700000000;
    t->last_used_at = 1700000000;
    t->expires_at = 1900000000;
    t->idle_seconds = 86400;
}

int store_token_create(int64_t user, enum store_token_kind kind, const char *name,
                       const uint8_t hash[32], int64_t now, int64_t expires_at,
                       int64_t idle_seconds, struct store_token *out)
{
    (void)hash, (void)idle_seconds;
    FUZZ_CHECK(user > 0 && expires_at > now, "token for user %lld expiring at %lld",
               (long long)user, (long long)expires_at);
    FUZZ_CHECK(strlen(name) <= STORE_NAME_MAX, "token name of %zu bytes", strlen(name));
    fill_token(out, 3, kind, name);
    out->user_id = user;
    return STORE_OK;
}

int store_token_lookup(const uint8_t hash[32], int64_t now, int64_t touch_s,
                       struct store_token *out)
{
    (void)now, (void)touch_s;
    uint8_t h[32];
    store_sha256(FAKE_SESSION, strlen(FAKE_SESSION), h);
    if (memcmp(h, hash, 32) == 0) {
        fill_token(out, FAKE_SESSION_ID, STORE_TOKEN_SESSION, "session");
        return STORE_OK;
    }
    store_sha256(FAKE_API_TOKEN, strlen(FAKE_API_TOKEN), h);
    if (memcmp(h, hash, 32) == 0) {
        fill_token(out, FAKE_API_TOKEN_ID, STORE_TOKEN_API, "ci");
        return STORE_OK;
    }
    return STORE_NOTFOUND;
}

int store_token_revoke(int64_t user, int64_t id, int kind, int64_t now)
{
    (void)now;
    if (user != FAKE_USER_ID)
        return STORE_NOTFOUND;
    if (id == FAKE_SESSION_ID && (kind == 0 || kind == STORE_TOKEN_SESSION))
        return STORE_OK;
    if (id == FAKE_API_TOKEN_ID && (kind == 0 || kind == STORE_TOKEN_API))
        return STORE_OK;
    return STORE_NOTFOUND;
}

int store_token_list(int64_t user, int64_t now,
                     int (*fn)(void *ctx, const struct store_token *t), void *ctx)
{
    (void)now;
    if (user != FAKE_USER_ID)
        return STORE_OK;
    struct store_token t;
    fill_token(&t, FAKE_API_TOKEN_ID, STORE_TOKEN_API, "ci");
    fn(ctx, &t);
    return STORE_OK;
}

/* Authorization (http_access.c) runs for real; the teams, projects, designs and jobs it
 * loads belong to the stubbed handlers, and this store has none. */
#define NOT_FOUND(signature)                                                             \
    signature                                                                            \
    {                                                                                    \
        return STORE_NOTFOUND;                                                           \
    }
NOT_FOUND(int store_team_get(int64_t team, int64_t user, struct store_team *out))
NOT_FOUND(int store_project_get(int64_t project, int64_t user, struct store_project *out))
NOT_FOUND(int store_design_get(int64_t design, int64_t user, struct store_design *out))
NOT_FOUND(int store_job_get(int64_t job, int64_t user, int with_checkpoint,
                            struct store_job *out))

const char *store_role_name(enum store_role r)
{
    return r == STORE_OWNER ? "owner" : r == STORE_EDITOR ? "editor" : "viewer";
}

/* The job-run token check lives with the job routes (http_jobs.c), which are stubs here:
 * no token is ever valid. */
int http_job_token_check(struct http_request *rq)
{
    http_add_header(rq, "WWW-Authenticate", "Bearer realm=\"linkaged job-run\"");
    return http_error(rq, 401, "invalid_token", "no job-run tokens in the fuzz backend");
}
