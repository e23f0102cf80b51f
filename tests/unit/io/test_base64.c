/*
 * Tests of base64 (server/io/base64.c): RFC 4648's vectors, a binary round trip, and
 * malformed input refused.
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
