/*
 * Base64 with padding (RFC 4648), for optimizer checkpoints that travel in JSON between
 * the daemon and its batch runs.
 */
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "lk/io.h"

static const char b64[] = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";

/* Base64 (with padding) of `n` bytes; caller frees; NULL when out of memory. */
char *lk_io_base64_encode(const void *data, size_t n)
{
    const unsigned char *p = data;
    char *out = malloc((n + 2) / 3 * 4 + 1), *o = out;
    if (!out)
        return NULL;
    for (size_t i = 0; i < n; i += 3) {
        uint32_t v = (uint32_t)p[i] << 16;
        if (i + 1 < n)
            v |= (uint32_t)p[i + 1] << 8;
        if (i + 2 < n)
            v |= p[i + 2];
        *o++ = b64[v >> 18 & 63];
        *o++ = b64[v >> 12 & 63];
        *o++ = i + 1 < n ? b64[v >> 6 & 63] : '=';
        *o++ = i + 2 < n ? b64[v & 63] : '=';
    }
    *o = '\0';
    return out;
}

/* Decode base64 `s` (padding required, no whitespace) into `*out` (caller frees).
 * 0, -1 when malformed, or LK_ENOMEM. */
int lk_io_base64_decode(const char *s, unsigned char **out, size_t *n)
{
    size_t len = strlen(s);
    *out = NULL;
    *n = 0;
    if (len % 4)
        return -1;
    unsigned char *o = malloc(len / 4 * 3 + 1);
    if (!o)
        return LK_ENOMEM;
    size_t k = 0;
    for (size_t i = 0; i < len; i += 4) {
        uint32_t v = 0;
        int pad = 0;
        for (int j = 0; j < 4; j++) {
            char c = s[i + j];
            const char *q = c ? strchr(b64, c) : NULL;
            if (c == '=' && i + 4 == len && j >= 2 && (j == 3 || s[i + 3] == '=')) {
                pad++;
                v <<= 6;
            } else if (q && !pad) {
                v = v << 6 | (uint32_t)(q - b64);
            } else {
                free(o);
                return -1;
            }
        }
        o[k++] = (unsigned char)(v >> 16);
        if (pad < 2)
            o[k++] = (unsigned char)(v >> 8);
        if (pad < 1)
            o[k++] = (unsigned char)v;
    }
    *out = o;
    *n = k;
    return 0;
}
