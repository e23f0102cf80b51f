/*
 * Secrets: SHA-256 with nettle, and the secrets of session, API and job-run tokens,
 * of which the store keeps only the hash.
 */
#include <nettle/sha2.h>
#include <stdio.h>
#include <string.h>

#include "lk/io.h"
#include "store/store.h"

void store_sha256(const void *data, size_t len, uint8_t out[32])
{
    struct sha256_ctx c;
    sha256_init(&c);
    sha256_update(&c, len, data);
    sha256_digest(&c, SHA256_DIGEST_SIZE, out);
}

int store_secret(const char *prefix, char *out, size_t n, uint8_t hash[32])
{
    uint8_t raw[32];
    int k = snprintf(out, n, "%s", prefix);
    if (k < 0 || (size_t)k >= n || store_random(raw, sizeof raw) != 0 ||
        lk_io_base64url_encode(raw, sizeof raw, out + k, n - (size_t)k) < 0)
        return -1;
    store_sha256(out, strlen(out), hash);
    return 0;
}
