/*
 * A small unit-test harness: TEST(name) defines a test that registers itself before
 * main() runs, ASSERT_* macros print both sides and fail the test. The runner
 * (tests/unit/runner.c) runs every test, or those whose names contain an argument, and
 * closes with "unit: N passed, N failed, 0 skipped"; a filter that selects nothing fails.
 *
 * Test data paths: test_data_dir() is tests/data, test_shared_dir() the shared folder
 * (../shared from the project root, or $LK_SHARED).
 */
#ifndef LK_TEST_H
#define LK_TEST_H

#include <math.h>
#include <stdio.h>
#include <string.h>

typedef int (*test_fn)(void);
void test_register(const char *name, const char *file, test_fn fn);
const char *test_shared_dir(void);
const char *test_data_dir(void);
/* Path join into a static per-thread ring buffer (tests are single-threaded). */
const char *test_path(const char *dir, const char *rel);

#define TEST(name)                                                                      \
    static int test_##name(void);                                                       \
    __attribute__((constructor)) static void test_reg_##name(void)                      \
    {                                                                                   \
        test_register(#name, __FILE__, test_##name);                                    \
    }                                                                                   \
    static int test_##name(void)

#define TEST_FAIL(...)                                                                  \
    do {                                                                                \
        fprintf(stderr, "  %s:%d: ", __FILE__, __LINE__);                               \
        fprintf(stderr, __VA_ARGS__);                                                   \
        fprintf(stderr, "\n");                                                          \
        return 1;                                                                       \
    } while (0)

#define ASSERT(cond)                                                                    \
    do {                                                                                \
        if (!(cond))                                                                    \
            TEST_FAIL("assertion failed: %s", #cond);                                   \
    } while (0)

#define ASSERT_EQ(a, b)                                                                 \
    do {                                                                                \
        long long a_ = (long long)(a), b_ = (long long)(b);                             \
        if (a_ != b_)                                                                   \
            TEST_FAIL("%s == %s: %lld != %lld", #a, #b, a_, b_);                        \
    } while (0)

#define ASSERT_NEAR(a, b, tol)                                                          \
    do {                                                                                \
        double a_ = (double)(a), b_ = (double)(b), t_ = (double)(tol);                  \
        if (!(fabs(a_ - b_) <= t_))                                                     \
            TEST_FAIL("%s ~ %s: %.17g vs %.17g (diff %.3g > %.3g)", #a, #b, a_, b_,      \
                      fabs(a_ - b_), t_);                                               \
    } while (0)

#define ASSERT_LT(a, b)                                                                 \
    do {                                                                                \
        double a_ = (double)(a), b_ = (double)(b);                                      \
        if (!(a_ < b_))                                                                 \
            TEST_FAIL("%s < %s: %.17g vs %.17g", #a, #b, a_, b_);                       \
    } while (0)

#define ASSERT_STR_EQ(a, b)                                                             \
    do {                                                                                \
        const char *a_ = (a), *b_ = (b);                                                \
        if (!a_ || !b_ || strcmp(a_, b_) != 0)                                          \
            TEST_FAIL("%s == %s: \"%.300s\" != \"%.300s\"", #a, #b, a_ ? a_ : "(null)", \
                      b_ ? b_ : "(null)");                                              \
    } while (0)

#define ASSERT_CONTAINS(hay, needle)                                                    \
    do {                                                                                \
        const char *h_ = (hay), *n_ = (needle);                                         \
        if (!h_ || !strstr(h_, n_))                                                     \
            TEST_FAIL("%s contains \"%s\": got \"%.300s\"", #hay, n_, h_ ? h_ : "(null)"); \
    } while (0)

#endif
