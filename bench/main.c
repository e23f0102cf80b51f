/*
 * Runner for the benchmarks registered with BENCH(): all of them in name order, or those
 * whose names contain one of the arguments.
 */
#include <stdlib.h>
#include <string.h>

#include "bench.h"

/* OpenBLAS: keep it on the calling thread (see include/lk/cmaes.h). */
void openblas_set_num_threads(int n);

struct entry {
    const char *name;
    bench_fn fn;
};

static struct entry *entries;
static int n_entries, cap_entries;

void bench_register(const char *name, bench_fn fn)
{
    if (n_entries == cap_entries) {
        cap_entries = cap_entries ? 2 * cap_entries : 32;
        entries = realloc(entries, (size_t)cap_entries * sizeof *entries);
        if (!entries)
            abort();
    }
    entries[n_entries++] = (struct entry){name, fn};
}

const char *bench_shared_dir(void)
{
    const char *s = getenv("LK_SHARED");
    return s && *s ? s : "../shared";
}

static int by_name(const void *a, const void *b)
{
    return strcmp(((const struct entry *)a)->name, ((const struct entry *)b)->name);
}

int main(int argc, char **argv)
{
    openblas_set_num_threads(1); /* parallelism is ours, above BLAS */
    qsort(entries, (size_t)n_entries, sizeof *entries, by_name);
    for (int i = 0; i < n_entries; i++) {
        int run = argc < 2;
        for (int k = 1; k < argc; k++)
            run |= strstr(entries[i].name, argv[k]) != NULL;
        if (!run)
            continue;
        printf("== %s\n", entries[i].name);
        fflush(stdout);
        entries[i].fn();
        fflush(stdout);
    }
    free(entries);
    return 0;
}
