/*
 * Accounts over HTTP: sign up, sign in and out, the current user, API tokens, and the
 * authentication every protected route runs first.
 *
 * Passwords are hashed with argon2id (m = 19 MiB, t = 2, p = 1) into PHC strings; a
 * semaphore caps the hashes running at once, so a burst of sign-ins cannot take every
 * core and all memory. Sign-in failures are rate limited per email and per client
 * address with token buckets; an unknown email costs the same hash as a known one.
 *
 * Tokens are 256 random bits from getrandom(), sent as "lks_<base64url>" (sessions) or
 * "lkt_<base64url>" (API tokens); the store keeps only their SHA-256. Sessions expire
 * after SESSION_IDLE of disuse and SESSION_MAX in all; API tokens after API_IDLE of
 * disuse and their chosen lifetime.
 *
 * Thread-safety: the semaphore and the rate limiter (http_rate.c) are shared; everything
 * else is per request.
 */
#include <argon2.h>
#include <errno.h>
#include <semaphore.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <time.h>

#include "http/handlers.h"
#include "http/http_rate.h"
#include "store/store.h"

#define ARGON_T    2
#define ARGON_M    19456 /* KiB */
#define ARGON_P    1
#define ARGON_SALT 16
#define ARGON_HASH 32

#define SESSION_MAX      (30 * 86400)
#define SESSION_IDLE     (7 * 86400)
#define API_IDLE         (60 * 86400)
#define API_DEFAULT_DAYS 90
#define API_MAX_DAYS     365
#define TOUCH_EVERY      60 /* seconds between last_used_at updates */

#define PASSWORD_MIN 8
#define PASSWORD_MAX 1024

#define COOKIE "lk_session"
#define COOKIE_ATTRS "; HttpOnly; SameSite=Strict; Path=/"

/* "; Secure" when the daemon runs behind TLS (--secure-cookie 1), else "". */
static const char *cookie_secure = "";

static void clear_cookie(struct http_request *rq)
{
    char cookie[96];
    snprintf(cookie, sizeof cookie, COOKIE "=" COOKIE_ATTRS "%s; Max-Age=0", cookie_secure);
    http_add_header(rq, "Set-Cookie", cookie);
}

static int64_t now_s(void)
{
    return (int64_t)time(NULL);
}

static sem_t hash_sem;
static int hash_sem_ready;
static char dummy_phc[STORE_PHC_MAX];

/* Sign-in failures allowed per email and per client address before 429. */
static const struct http_limit limit_email = {5, 60};
static const struct http_limit limit_ip = {20, 15};
/* Sign-ups per client address: each costs an argon2 hash, and a flood would queue every
 * sign-in behind it. 100 at once, then one more every 6 s. */
static const struct http_limit limit_signup = {100, 6};

/* ------------------------------------------------------------------------------------ */
/* Passwords                                                                            */
/* ------------------------------------------------------------------------------------ */

static void hash_enter(void)
{
    while (sem_wait(&hash_sem) != 0 && errno == EINTR)
        ;
}

static void hash_leave(void)
{
    sem_post(&hash_sem);
}

/* PHC string of `pw` into `out`. 0 or -1. */
static int hash_password(const char *pw, char *out, size_t outn)
{
    uint8_t salt[ARGON_SALT];
    if (store_random(salt, sizeof salt) != 0)
        return -1;
    hash_enter();
    int rc = argon2id_hash_encoded(ARGON_T, ARGON_M, ARGON_P, pw, strlen(pw), salt,
                                   sizeof salt, ARGON_HASH, out, outn);
    hash_leave();
    return rc == ARGON2_OK ? 0 : -1;
}

static int verify_password(const char *phc, const char *pw)
{
    hash_enter();
    int rc = argon2id_verify(phc, pw, strlen(pw));
    hash_leave();
    return rc == ARGON2_OK;
}

int http_auth_init(int max_hashes, int secure_cookie)
{
    cookie_secure = secure_cookie ? "; Secure" : "";
    if (http_rate_init() != 0)
        return -1;
    if (sem_init(&hash_sem, 0, (unsigned)(max_hashes > 0 ? max_hashes : 1)) != 0)
        return -1;
    hash_sem_ready = 1;
    /* A hash to verify against when the email is unknown, so both cost the same. */
    uint8_t pw[18];
    char text[40];
    if (store_random(pw, sizeof pw) != 0)
        return -1;
    for (size_t i = 0; i < sizeof pw; i++)
        snprintf(text + 2 * i, 3, "%02x", pw[i]);
    return hash_password(text, dummy_phc, sizeof dummy_phc);
}

void http_auth_release(void)
{
    if (hash_sem_ready)
        sem_destroy(&hash_sem);
    hash_sem_ready = 0;
}

/* ------------------------------------------------------------------------------------ */
/* Tokens                                                                               */
/* ------------------------------------------------------------------------------------ */

#define SECRET_MAX 64

/*
 * A new token of `kind` ("lks_..." for a session, "lkt_..." for an API token) for
 * `user`: the secret into `secret` (SECRET_MAX bytes), only its SHA-256 into the store,
 * valid for `lifetime` seconds from now and `idle` seconds without use. 0, or the 500
 * answered.
 */
static int issue_token(struct http_request *rq, int64_t user, enum store_token_kind kind,
                       const char *name, int64_t lifetime, int64_t idle, char *secret,
                       struct store_token *t)
{
    int session = kind == STORE_TOKEN_SESSION;
    uint8_t h[32];
    int64_t now = now_s();
    if (store_secret(session ? "lks_" : "lkt_", secret, SECRET_MAX, h) != 0)
        return http_internal(rq, "random");
    if (store_token_create(user, kind, name, h, now, now + lifetime, idle, t) != STORE_OK)
        return http_internal(rq, session ? "session create" : "token create");
    return 0;
}

static json_t *user_json(const struct store_user *u)
{
    return json_pack("{s:o, s:s, s:s, s:o}", "id", http_id_json(u->id), "email", u->email,
                     "name", u->name, "created_at", http_time_json(u->created_at));
}

static json_t *token_json(const struct store_token *t)
{
    return json_pack("{s:o, s:s, s:s, s:o, s:o, s:o}", "id", http_id_json(t->id), "kind",
                     t->kind == STORE_TOKEN_API ? "api" : "session", "name", t->name,
                     "created_at", http_time_json(t->created_at), "last_used_at",
                     http_time_json(t->last_used_at), "expires_at",
                     http_time_json(t->expires_at));
}

static int unauthenticated(struct http_request *rq, const char *code, const char *msg)
{
    http_add_header(rq, "WWW-Authenticate", "Bearer realm=\"linkaged\"");
    return http_error(rq, 401, code, "%s", msg);
}

int http_authenticate(struct http_request *rq)
{
    const char *authz = http_header(rq, "Authorization");
    const char *tok = NULL;
    if (authz) {
        if (strncasecmp(authz, "Bearer ", 7) != 0)
            return unauthenticated(rq, "invalid_token",
                                   "only 'Authorization: Bearer <token>' is supported");
        tok = authz + 7;
        while (*tok == ' ')
            tok++;
        rq->cred = HTTP_CRED_BEARER;
    } else {
        tok = http_cookie(rq, COOKIE);
        rq->cred = tok ? HTTP_CRED_COOKIE : HTTP_CRED_NONE;
    }
    if (!tok || !*tok)
        return unauthenticated(rq, "unauthenticated",
                               "sign in first (session cookie or Authorization: Bearer)");
    struct store_token t;
    uint8_t h[32];
    store_sha256(tok, strlen(tok), h);
    int rc = strlen(tok) > 128 ? STORE_NOTFOUND
                               : store_token_lookup(h, now_s(), TOUCH_EVERY, &t);
    if (rc == STORE_NOTFOUND) {
        if (rq->cred == HTTP_CRED_COOKIE)
            clear_cookie(rq);
        return unauthenticated(rq, "invalid_token",
                               "the token is invalid, revoked or expired");
    }
    if (rc != STORE_OK)
        return http_internal(rq, "token lookup");
    rq->user_id = t.user_id;
    rq->token_id = t.id;
    rq->token_kind = (int)t.kind;
    return 0;
}

/* ------------------------------------------------------------------------------------ */
/* Validation                                                                           */
/* ------------------------------------------------------------------------------------ */

int http_normalise_email(const char *in, char *out, size_t n)
{
    size_t len = strlen(in);
    if (len < 3 || len > STORE_EMAIL_MAX || len >= n)
        return -1;
    const char *at = strchr(in, '@');
    if (!at || at == in || strchr(at + 1, '@') || at - in > 64)
        return -1;
    const char *dom = at + 1;
    const char *dot = strrchr(dom, '.');
    if (!dot || dot == dom || dot[1] == '\0' || dom[0] == '.' || strstr(dom, ".."))
        return -1;
    for (size_t i = 0; i < len; i++) {
        unsigned char c = (unsigned char)in[i];
        if (c <= 0x20 || c == 0x7f || c == '"' || c == '<' || c == '>' || c == '(' ||
            c == ')' || c == ',' || c == ';' || c == '\\' || c == '[' || c == ']')
            return -1;
        out[i] = (char)(c >= 'A' && c <= 'Z' ? c + 32 : c);
    }
    out[len] = '\0';
    return 0;
}

int http_body_email(struct http_request *rq, char *out, size_t n)
{
    if (http_normalise_email(json_string_value(http_body(rq, "email")), out, n) != 0)
        return http_error_field(rq, 422, "invalid_field", "email",
                                "'email' is not an email address");
    return 0;
}

static int check_password(struct http_request *rq, const char *pw)
{
    size_t n = strlen(pw);
    if (n < PASSWORD_MIN)
        return http_error_field(rq, 422, "invalid_field", "password",
                                "'password' must be at least %d bytes", PASSWORD_MIN);
    if (n > PASSWORD_MAX)
        return http_error_field(rq, 422, "invalid_field", "password",
                                "'password' must be at most %d bytes", PASSWORD_MAX);
    return 0;
}

/* ------------------------------------------------------------------------------------ */
/* Handlers                                                                             */
/* ------------------------------------------------------------------------------------ */

int http_h_user_create(struct http_request *rq)
{
    const char *pw = json_string_value(http_body(rq, "password"));
    const char *name = json_string_value(http_body(rq, "name"));
    char email[STORE_EMAIL_MAX + 1];
    if (http_body_email(rq, email, sizeof email) != 0 || check_password(rq, pw) != 0 ||
        http_check_string(rq, "name", name, 1, STORE_NAME_MAX) != 0)
        return rq->status;

    int wait = http_rate_wait("signup", rq->ip, &limit_signup);
    if (wait > 0)
        return http_rate_limited(rq, wait);
    http_rate_spend("signup", rq->ip, &limit_signup);
    char phc[STORE_PHC_MAX];
    if (hash_password(pw, phc, sizeof phc) != 0)
        return http_internal(rq, "password hash");
    struct store_user u;
    int rc = store_user_create(email, name, phc, &u);
    if (rc == STORE_CONFLICT)
        return http_error_field(rq, 409, "email_taken", "email",
                                "an account with this email exists");
    if (rc != STORE_OK)
        return http_internal(rq, "user create");
    rq->user_id = u.id;
    return http_json(rq, 201, json_pack("{s:o}", "user", user_json(&u)));
}

int http_h_session_create(struct http_request *rq)
{
    const char *pw = json_string_value(http_body(rq, "password"));
    char email[STORE_EMAIL_MAX + 1];
    if (http_body_email(rq, email, sizeof email) != 0)
        return rq->status;
    if (strlen(pw) > PASSWORD_MAX)
        return http_error_field(rq, 422, "invalid_field", "password",
                                "'password' must be at most %d bytes", PASSWORD_MAX);

    int we = http_rate_wait("signin-email", email, &limit_email);
    int wi = http_rate_wait("signin-ip", rq->ip, &limit_ip);
    if (we > 0 || wi > 0)
        return http_rate_limited(rq, we > wi ? we : wi);

    struct store_user u;
    char phc[STORE_PHC_MAX];
    int rc = store_user_by_email(email, &u, phc, sizeof phc);
    if (rc != STORE_OK && rc != STORE_NOTFOUND)
        return http_internal(rq, "user lookup");
    int ok = verify_password(rc == STORE_OK ? phc : dummy_phc, pw) && rc == STORE_OK;
    if (!ok) {
        http_rate_spend("signin-email", email, &limit_email);
        http_rate_spend("signin-ip", rq->ip, &limit_ip);
        return http_error(rq, 401, "invalid_credentials", "wrong email or password");
    }
    http_rate_reset("signin-email", email, &limit_email);

    char secret[SECRET_MAX];
    struct store_token t;
    if (issue_token(rq, u.id, STORE_TOKEN_SESSION, "session", SESSION_MAX, SESSION_IDLE,
                    secret, &t) != 0)
        return rq->status;
    rq->user_id = u.id;
    char cookie[192];
    snprintf(cookie, sizeof cookie, COOKIE "=%s" COOKIE_ATTRS "%s; Max-Age=%d", secret,
             cookie_secure, SESSION_MAX);
    http_add_header(rq, "Set-Cookie", cookie);
    return http_json(rq, 200,
                     json_pack("{s:o, s:s, s:o}", "user", user_json(&u), "token", secret,
                               "expires_at", http_time_json(t.expires_at)));
}

int http_h_session_delete(struct http_request *rq)
{
    if (rq->token_kind != STORE_TOKEN_SESSION)
        return http_error(rq, 400, "not_a_session",
                          "this request used an API token; revoke it with DELETE "
                          "/api/v1/tokens/{id}");
    int rc = store_token_revoke(rq->user_id, rq->token_id, STORE_TOKEN_SESSION, now_s());
    if (rc != STORE_OK && rc != STORE_NOTFOUND)
        return http_internal(rq, "session revoke");
    clear_cookie(rq);
    return http_no_content(rq);
}

int http_h_me(struct http_request *rq)
{
    struct store_user u;
    int rc = store_user_get(rq->user_id, &u);
    if (rc != STORE_OK)
        return http_internal(rq, "me");
    return http_json(rq, 200,
                     json_pack("{s:o, s:{s:s, s:o}}", "user", user_json(&u), "auth",
                               "kind",
                               rq->token_kind == STORE_TOKEN_API ? "api" : "session",
                               "token", http_id_json(rq->token_id)));
}

int http_h_token_create(struct http_request *rq)
{
    const char *name = json_string_value(http_body(rq, "name"));
    json_t *days_j = http_body(rq, "expires_in_days");
    json_int_t days = days_j ? json_integer_value(days_j) : API_DEFAULT_DAYS;
    if (http_check_string(rq, "name", name, 1, STORE_NAME_MAX) != 0)
        return rq->status;
    if (days < 1 || days > API_MAX_DAYS)
        return http_error_field(rq, 422, "invalid_field", "expires_in_days",
                                "'expires_in_days' must be between 1 and %d",
                                API_MAX_DAYS);
    char secret[SECRET_MAX];
    struct store_token t;
    if (issue_token(rq, rq->user_id, STORE_TOKEN_API, name, days * 86400, API_IDLE,
                    secret, &t) != 0)
        return rq->status;
    return http_json(
        rq, 201, json_pack("{s:o, s:s}", "api_token", token_json(&t), "token", secret));
}

static int add_token(void *ctx, const struct store_token *t)
{
    return json_array_append_new(ctx, token_json(t));
}

int http_h_token_list(struct http_request *rq)
{
    json_t *list = json_array();
    int rc = store_token_list(rq->user_id, now_s(), add_token, list);
    return http_list(rq, "tokens", list, rc, "token list");
}

int http_h_token_delete(struct http_request *rq)
{
    int64_t id;
    if (http_param_id(rq, "token", "token", &id) != 0)
        return rq->status;
    int rc = store_token_revoke(rq->user_id, id, STORE_TOKEN_API, now_s());
    if (rc == STORE_NOTFOUND)
        return http_error(rq, 404, "not_found", "token '%lld' not found", (long long)id);
    if (rc != STORE_OK)
        return http_internal(rq, "token revoke");
    return http_no_content(rq);
}
