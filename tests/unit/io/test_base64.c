/*
 * Tests of base64 (server/io/base64.c): RFC 4648's vectors in both alphabets, a binary
 * round trip, and malformed input refused.
 */
#include <stdlib.h>
#include <string.h>

#include "../test.h"
#include "lk/io.h"

TEST(base64_rfc4648_vectors_and_round_trip)
{
    const char *plain[] = {"", "f", "fo", "foo", "foob", "fooba", "foobar"};
    const char *coded[] = {"", "Zg==", "Zm8=", "Zm9v", "Zm9vYg==", "Zm9vYmE=", "Zm9vYmFy"};
    for (int i = 0; i < 7; i++) {
        char *e = lk_io_base64_encode(plain[i], strlen(plain[i]));
        ASSERT_STR_EQ(e, coded[i]);
        unsigned char *d;
        size_t n;
        ASSERT_EQ(lk_io_base64_decode(e, &d, &n), 0);
        ASSERT_EQ(n, strlen(plain[i]));
        ASSERT(memcmp(d, plain[i], n) == 0);
        free(e);
        free(d);
    }
    unsigned char bin[256];
    for (int i = 0; i < 256; i++)
        bin[i] = (unsigned char)(255 - i);
    char *e = lk_io_base64_encode(bin, sizeof bin);
    unsigned char *d;
    size_t n;
    ASSERT_EQ(lk_io_base64_decode(e, &d, &n), 0);
    ASSERT_EQ(n, sizeof bin);
    ASSERT(memcmp(d, bin, n) == 0);
    free(e);
    free(d);
    const char *bad[] = {"Zg=", "Z===", "Zm9v!A==", "Zg==Zg==", "Zm 9"};
    for (int i = 0; i < 5; i++) {
        ASSERT_EQ(lk_io_base64_decode(bad[i], &d, &n), -1);
        ASSERT(d == NULL);
    }
    return 0;
}

TEST(base64url_rfc4648_vectors_alphabet_and_room)
{
    /* RFC 4648 section 10's vectors, without the padding section 5 lets go. */
    const char *plain[] = {"", "f", "fo", "foo", "foob", "fooba", "foobar"};
    const char *coded[] = {"", "Zg", "Zm8", "Zm9v", "Zm9vYg", "Zm9vYmE", "Zm9vYmFy"};
    char out[64];
    for (int i = 0; i < 7; i++) {
        ASSERT_EQ(lk_io_base64url_encode(plain[i], strlen(plain[i]), out, sizeof out),
                  strlen(coded[i]));
        ASSERT_STR_EQ(out, coded[i]);
    }
    /* Values 62 and 63: '-' and '_' where the standard alphabet has '+' and '/'. */
    const unsigned char hi[] = {0xfb, 0xef, 0xff, 0xfb, 0xff};
    ASSERT_EQ(lk_io_base64url_encode(hi, sizeof hi, out, sizeof out), 7);
    ASSERT_STR_EQ(out, "--__-_8");
    char *std = lk_io_base64_encode(hi, sizeof hi);
    ASSERT_STR_EQ(std, "++//+/8=");
    free(std);
    /* 32 bytes (a token's secret) are 43 characters; one byte less room is refused. */
    unsigned char raw[32] = {0};
    ASSERT_EQ(lk_io_base64url_encode(raw, sizeof raw, out, 44), 43);
    ASSERT_STR_EQ(out, "AAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAA");
    ASSERT_EQ(lk_io_base64url_encode(raw, sizeof raw, out, 43), -1);
    ASSERT_EQ(lk_io_base64url_encode("f", 1, out, 2), -1);
    ASSERT_EQ(lk_io_base64url_encode("f", 1, out, 3), 2);
    return 0;
}
