/*
 * Base64 (RFC 4648): the standard alphabet with padding, for optimizer checkpoints that
 * travel in JSON between the daemon and its batch runs, and the URL and filename safe
 * alphabet without padding (section 5), for the secrets of session, API and job-run
 * tokens.
 */
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "lk/io.h"

static const char b64[] = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
static const char b64url[] =
    "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789-_";

/* Encode `n` bytes of `p` with `alphabet` into `out`, '='-padded when `pad`, and
 * NUL-terminate it; `out` holds (n + 2) / 3 * 4 + 1 bytes. Returns the length. */
static size_t encode(const char *alphabet, int pad, const unsigned char *p, size_t n,
                     char *out)
{
    char *o = out;
    for (size_t i = 0; i < n; i += 3) {
        uint32_t v = (uint32_t)p[i] << 16;
        if (i + 1 < n)
            v |= (uint32_t)p[i + 1] << 8;
        if (i + 2 < n)
            v |= p[i + 2];
        *o++ = alphabet[v >> 18 & 63];
        *o++ = alphabet[v >> 12 & 63];
        if (i + 1 < n || pad)
            *o++ = i + 1 < n ? alphabet[v >> 6 & 63] : '=';
        if (i + 2 < n || pad)
            *o++ = i + 2 < n ? alphabet[v & 63] : '=';
    }
    *o = '\0';
    return (size_t)(o - out);
}

char *lk_io_base64_encode(const void *data, size_t n)
{
    char *out = malloc((n + 2) / 3 * 4 + 1);
    if (out)
        encode(b64, 1, data, n, out);
    return out;
}

int lk_io_base64url_encode(const void *data, size_t n, char *out, size_t outn)
{
    size_t len = n / 3 * 4 + (n % 3 ? n % 3 + 1 : 0);
    if (outn < len + 1)
        return -1;
    return (int)encode(b64url, 0, data, n, out);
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
