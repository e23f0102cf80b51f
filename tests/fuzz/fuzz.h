/*
 * Helpers shared by the libFuzzer harnesses of tests/fuzz: the invariant check that turns
 * a broken property into a crash libFuzzer records, and the entry points every harness
 * defines. Reports go to file descriptor 2 directly, so that a harness may point the
 * daemon's `stderr` log elsewhere without hiding them. Harnesses are built with clang
 * -fsanitize=fuzzer,address,undefined (see tests/fuzz/Makefile); a failed FUZZ_CHECK
 * prints what was expected and aborts.
 */
#ifndef LK_FUZZ_H
#define LK_FUZZ_H

#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>

#define FUZZ_CHECK(cond, ...)                                                            \
    do {                                                                                 \
        if (!(cond)) {                                                                   \
            dprintf(2, "%s:%d: invariant failed: %s: ", __FILE__, __LINE__, #cond);      \
            dprintf(2, __VA_ARGS__);                                                     \
            dprintf(2, "\n");                                                            \
            abort();                                                                     \
        }                                                                                \
    } while (0)

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);
int LLVMFuzzerInitialize(int *argc, char ***argv);

#endif
