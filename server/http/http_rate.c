/*
 * Rate limiting by token buckets: sign-in failures per email and per client address,
 * candidate searches per user. Buckets live in a fixed, direct-mapped table indexed by
 * a keyed SHA-256 of (kind, key), so a client cannot aim at another key's slot; a slot
 * taken by another key starts full. The table never grows.
 *
 * Thread-safety: safe from any thread (one mutex).
 */
#include <pthread.h>
#include <stdio.h>
#include <string.h>

#include "http/http_rate.h"
#include "store/store.h"

#define SLOTS 4096

struct bucket {
    uint8_t key[16];
    double tokens;
    int64_t at_ns;
};

static struct bucket buckets[SLOTS];
static pthread_mutex_t lock = PTHREAD_MUTEX_INITIALIZER;
static uint8_t seed[16];

int http_rate_init(void)
{
    return store_random(seed, sizeof seed);
}

/* The bucket of (kind, key), refilled up to now. Call with the lock held. */
static struct bucket *find(const char *kind, const char *key, const struct http_limit *l)
{
    int64_t now = http_now_ns();
    char buf[sizeof seed + 320];
    memcpy(buf, seed, sizeof seed);
    int n = snprintf(buf + sizeof seed, sizeof buf - sizeof seed, "%s:%s", kind, key);
    size_t len = sizeof seed + (n > 0 ? (size_t)n : 0);
    uint8_t h[32];
    store_sha256(buf, len < sizeof buf ? len : sizeof buf - 1, h);
    struct bucket *b = &buckets[(h[16] | h[17] << 8) % SLOTS];
    if (memcmp(b->key, h, sizeof b->key) != 0) {
        memcpy(b->key, h, sizeof b->key);
        b->tokens = l->capacity;
        b->at_ns = now;
    }
    double t = b->tokens + (double)(now - b->at_ns) / 1e9 / l->refill_s;
    b->tokens = t > l->capacity ? l->capacity : t;
    b->at_ns = now;
    return b;
}

int http_rate_wait(const char *kind, const char *key, const struct http_limit *l)
{
    pthread_mutex_lock(&lock);
    struct bucket *b = find(kind, key, l);
    double w = b->tokens >= 1 ? 0 : (1 - b->tokens) * l->refill_s;
    pthread_mutex_unlock(&lock);
    return w > 0 ? (int)w + 1 : 0;
}

void http_rate_spend(const char *kind, const char *key, const struct http_limit *l)
{
    pthread_mutex_lock(&lock);
    struct bucket *b = find(kind, key, l);
    b->tokens = b->tokens >= 1 ? b->tokens - 1 : 0;
    pthread_mutex_unlock(&lock);
}

void http_rate_reset(const char *kind, const char *key, const struct http_limit *l)
{
    pthread_mutex_lock(&lock);
    find(kind, key, l)->tokens = l->capacity;
    pthread_mutex_unlock(&lock);
}

int http_rate_limited(struct http_request *rq, int wait)
{
    char ra[16];
    snprintf(ra, sizeof ra, "%d", wait);
    http_add_header(rq, "Retry-After", ra);
    return http_error(rq, 429, "rate_limited",
                      "too many requests; try again in %d seconds", wait);
}
