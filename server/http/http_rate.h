/*
 * Rate limits by token buckets (http_rate.c): sign-ins and sign-ups (http_auth.c) and
 * candidate searches (http_design_candidates.c). Safe from any thread.
 */
#ifndef LK_HTTP_RATE_H
#define LK_HTTP_RATE_H

#include "http/http_request.h"

struct http_limit {
    double capacity; /* tokens a full bucket holds */
    double refill_s; /* seconds per token */
};

int http_rate_init(void);
/* Seconds before (`kind`, `key`) may spend a token; 0 when it may now. */
int http_rate_wait(const char *kind, const char *key, const struct http_limit *l);
void http_rate_spend(const char *kind, const char *key, const struct http_limit *l);
void http_rate_reset(const char *kind, const char *key, const struct http_limit *l);
/* Answer 429 "rate_limited" with Retry-After `wait`. Returns 429. */
int http_rate_limited(struct http_request *rq, int wait);

#endif
