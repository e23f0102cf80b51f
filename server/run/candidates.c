/*
 * Candidate search as the programs run it: the pairs of one motor (or the one pair the
 * designer chose) spread over worker threads, each pair's minima validated, the results
 * merged in pair order and ranked. The core search is single-threaded and read-only
 * during the run (lk/search.h), so any number of threads gives the same candidates for
 * the same seed. The list as JSON is io's (server/io/candidates_json.c).
 *
 * DESIGN
 *  - Threads: the caller's thread and up to 63 more, started and joined within
 *    lk_candidates_search(); they take pairs from a counter under one mutex.
 *  - Each pair's results go to its own slot, merged in pair order after the join, so
 *    the list does not depend on which thread searched which pair.
 */
#include <pthread.h>
#include <stdlib.h>
#include <string.h>

#include "lk/candidates.h"

struct pair_result {
    struct lk_candidate *c;
    int n;
    int rc;
};

struct work {
    const struct lk_search *s;
    const struct lk_search_options *opt;
    const int *pairs;
    int n_pairs;
    struct pair_result *res;
    pthread_mutex_t lock;
    int next;
};

static void run_pair(struct work *w, int k)
{
    struct lk_minimum mins[LK_SEARCH_MAX_MINIMA];
    struct pair_result *r = &w->res[k];
    int n = lk_search_minima(w->s, w->pairs[2 * k], w->pairs[2 * k + 1], w->opt, mins,
                             LK_SEARCH_MAX_MINIMA);
    if (n < 0) {
        r->rc = n;
        return;
    }
    r->c = calloc((size_t)n + 1, sizeof *r->c);
    if (!r->c) {
        r->rc = LK_ENOMEM;
        return;
    }
    for (int i = 0; i < n; i++) {
        int rc = lk_search_validate(w->s, w->opt, &mins[i], &r->c[r->n]);
        r->n++;
        if (rc) {
            r->rc = rc;
            return;
        }
    }
}

static void *worker(void *arg)
{
    struct work *w = arg;
    for (;;) {
        pthread_mutex_lock(&w->lock);
        int k = w->next++;
        pthread_mutex_unlock(&w->lock);
        if (k >= w->n_pairs)
            return NULL;
        run_pair(w, k);
    }
}

int lk_candidates_search(const struct lk_assembly *a, int motor, int ca, int cb,
                         const struct lk_search_options *opt, int threads, int count,
                         struct lk_candidates *out, struct lk_error *err)
{
    memset(out, 0, sizeof *out);
    lk_error_clear(err);
    struct lk_search *s = lk_search_new(a, motor, err);
    if (!s)
        return err ? err->code : LK_EINVAL;
    int maxp = a->n_comps * a->n_comps;
    int *pairs = malloc(((size_t)maxp + 2) * 2 * sizeof *pairs);
    int rc = 0, n_pairs;
    if (!pairs) {
        rc = lk_error_set(err, LK_ENOMEM, -1, NULL, "out of memory");
        goto out;
    }
    if (ca >= 0 || cb >= 0) {
        char why[200];
        if (ca < 0 || cb < 0) {
            rc = lk_error_set(err, LK_EINVAL, -1, NULL, "give both a and b, or neither");
            goto out;
        }
        if (!lk_search_pair_ok(s, ca, cb, why, sizeof why)) {
            rc = lk_error_set(err, LK_EINVAL, -1, NULL, "%s", why);
            goto out;
        }
        pairs[0] = ca;
        pairs[1] = cb;
        n_pairs = 1;
    } else {
        n_pairs = lk_search_pairs(s, pairs, maxp);
        if (n_pairs == 0) {
            rc = lk_error_set(err, LK_ESTATE, -1, NULL,
                              "no pair of components can take over motor '%s'",
                              a->motors[motor].id);
            goto out;
        }
    }
    out->pairs = n_pairs;
    struct work w = {.s = s, .opt = opt, .pairs = pairs, .n_pairs = n_pairs};
    w.res = calloc((size_t)n_pairs, sizeof *w.res);
    if (!w.res) {
        rc = lk_error_set(err, LK_ENOMEM, -1, NULL, "out of memory");
        goto out;
    }
    pthread_mutex_init(&w.lock, NULL);
    if (threads < 1)
        threads = 1;
    if (threads > n_pairs)
        threads = n_pairs;
    pthread_t tid[64];
    int started = 0;
    for (int t = 1; t < threads && t < 64; t++)
        if (pthread_create(&tid[started], NULL, worker, &w) == 0)
            started++;
    worker(&w);
    for (int t = 0; t < started; t++)
        pthread_join(tid[t], NULL);
    pthread_mutex_destroy(&w.lock);
    int total = 0;
    for (int k = 0; k < n_pairs; k++) {
        total += w.res[k].n;
        if (w.res[k].rc && !rc)
            rc = lk_error_set(err, w.res[k].rc, -1, NULL, "%s", lk_strerror(w.res[k].rc));
    }
    out->items = calloc((size_t)total + 1, sizeof *out->items);
    if (!out->items && !rc)
        rc = lk_error_set(err, LK_ENOMEM, -1, NULL, "out of memory");
    for (int k = 0; k < n_pairs; k++) {
        for (int i = 0; i < w.res[k].n; i++) {
            if (out->items && !rc)
                out->items[out->n++] = w.res[k].c[i];
            else
                lk_candidate_release(&w.res[k].c[i]);
        }
        free(w.res[k].c);
    }
    free(w.res);
    if (rc) {
        lk_candidates_release(out);
        goto out;
    }
    out->minima = out->n;
    qsort(out->items, (size_t)out->n, sizeof *out->items, lk_candidate_compare);
    for (int i = 0; i < out->n; i++)
        out->valid += out->items[i].valid;
    /* Keep `count` candidates: the valid ones first (they sort first). */
    if (count > 0 && out->n > count) {
        for (int i = count; i < out->n; i++)
            lk_candidate_release(&out->items[i]);
        out->n = count;
    }
out:
    free(pairs);
    lk_search_free(s);
    return rc;
}
