/*
 * Runner for the unit tests: every TEST() in tests/unit registers itself; this runs them
 * in name order (filtered by substrings given as arguments) and prints a closing line
 * "unit: N passed, N failed, 0 skipped" (a test cannot skip itself: it passes or fails).
 * Filters that select no test are a failure, not an empty green run.
 */
#include <stdlib.h>
#include <time.h>

#include "test.h"

/* OpenBLAS: keep it on the calling thread (see include/lk/cmaes.h). */
void openblas_set_num_threads(int n);

struct entry {
    const char *name, *file;
    test_fn fn;
};

static struct entry *entries;
static int n_entries, cap_entries;

void test_register(const char *name, const char *file, test_fn fn)
{
    if (n_entries == cap_entries) {
        cap_entries = cap_entries ? 2 * cap_entries : 64;
        entries = realloc(entries, (size_t)cap_entries * sizeof *entries);
        if (!entries)
            abort();
    }
    entries[n_entries++] = (struct entry){name, file, fn};
}

const char *test_shared_dir(void)
{
    const char *s = getenv("LK_SHARED");
    return s && *s ? s : "../shared";
}

const char *test_data_dir(void)
{
    return "tests/data";
}

const char *test_path(const char *dir, const char *rel)
{
    static char ring[8][1024];
    static int next;
    char *buf = ring[next++ % 8];
    snprintf(buf, sizeof ring[0], "%s/%s", dir, rel);
    return buf;
}

static int by_name(const void *a, const void *b)
{
    const struct entry *x = a, *y = b;
    int c = strcmp(x->file, y->file);
    return c ? c : strcmp(x->name, y->name);
}

static int selected(const char *name, int argc, char **argv)
{
    if (argc < 2)
        return 1;
    for (int i = 1; i < argc; i++)
        if (strstr(name, argv[i]))
            return 1;
    return 0;
}

int main(int argc, char **argv)
{
    openblas_set_num_threads(1); /* parallelism is ours, above BLAS */
    int passed = 0, failed = 0, ran = 0;
    qsort(entries, (size_t)n_entries, sizeof *entries, by_name);
    for (int i = 0; i < n_entries; i++) {
        if (!selected(entries[i].name, argc, argv))
            continue;
        ran++;
        struct timespec t0, t1;
        clock_gettime(CLOCK_MONOTONIC, &t0);
        int rc = entries[i].fn();
        clock_gettime(CLOCK_MONOTONIC, &t1);
        double ms = (t1.tv_sec - t0.tv_sec) * 1e3 + (t1.tv_nsec - t0.tv_nsec) / 1e6;
        printf("%s %s (%.0f ms)\n", rc ? "FAIL" : "ok  ", entries[i].name, ms);
        fflush(stdout);
        if (rc)
            failed++;
        else
            passed++;
    }
    if (!ran) {
        fprintf(stderr, "unit: no test name contains");
        for (int i = 1; i < argc; i++)
            fprintf(stderr, " '%s'", argv[i]);
        fprintf(stderr, " (%d tests registered)\n", n_entries);
        failed++;
    }
    printf("unit: %d passed, %d failed, 0 skipped\n", passed, failed);
    free(entries);
    return failed ? 1 : 0;
}
