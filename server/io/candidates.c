/*
 * Candidate search as the programs run it: the pairs of one motor (or the one pair the
 * designer chose) spread over worker threads, each pair's minima validated, the results
 * merged in pair order and ranked, and the list written as JSON. The core search is
 * single-threaded and read-only during the run (lk/search.h), so any number of threads
 * gives the same candidates for the same seed.
 */
#include <math.h>
#include <pthread.h>
#include <stdlib.h>
#include <string.h>

#include "lk/candidates.h"
#include "lk/io.h"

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

void lk_candidates_release(struct lk_candidates *c)
{
    for (int i = 0; i < c->n; i++)
        lk_candidate_release(&c->items[i]);
    free(c->items);
    memset(c, 0, sizeof *c);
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

/* ---------------------------------------------------------------- JSON */

static json_t *num(double x)
{
    return isfinite(x) ? json_real(x) : json_null();
}

static json_t *pair(const double v[2])
{
    return json_pack("[oo]", num(v[0]), num(v[1]));
}

json_t *lk_candidate_to_json(const struct lk_assembly *src, const struct lk_candidate *c,
                             int with_assembly, int with_motion)
{
    json_t *o = json_object();
    if (!o)
        return NULL;
    json_object_set_new(o, "motor", json_string(src->motors[c->motor].id));
    json_object_set_new(o, "a", json_string(src->comps[c->min.a].id));
    json_object_set_new(o, "b", json_string(src->comps[c->min.b].id));
    json_object_set_new(o, "qa", pair(c->min.qa));
    json_object_set_new(o, "qb", pair(c->min.qb));
    json_object_set_new(o, "length", num(c->min.length));
    json_object_set_new(o, "variance", num(c->min.variance));
    json_object_set_new(o, "valid", json_boolean(c->valid));
    if (!c->valid)
        json_object_set_new(o, "reason", json_string(c->reason));
    json_object_set_new(o, "marker_rms", c->valid ? num(c->marker_rms) : json_null());
    json_object_set_new(o, "marker_max", c->valid ? num(c->marker_max) : json_null());
    json_object_set_new(o, "state_rms", c->valid ? num(c->state_rms) : json_null());
    json_object_set_new(o, "sigma_min_min", c->valid ? num(c->sigma_min_min) : json_null());
    json_object_set_new(o, "reach", c->valid ? num(c->reach) : json_null());
    json_object_set_new(o, "reach_rms", c->valid ? num(c->reach_rms) : json_null());
    json_object_set_new(o, "exact", json_boolean(c->min.exact));
    if (c->valid && !c->within_reach)
        json_object_set_new(o, "beyond_reach", json_string(c->reason));
    if (with_motion && c->motion.solved > 0)
        json_object_set_new(o, "motion", lk_io_motion_to_json(&c->assembly, &c->motion));
    if (with_assembly && c->assembly.n_comps > 0)
        json_object_set_new(o, "assembly", lk_io_assembly_to_json(&c->assembly));
    return o;
}

json_t *lk_candidates_to_json(const struct lk_assembly *src, const struct lk_candidates *c,
                              int with_assembly, int with_motion)
{
    json_t *arr = json_array();
    for (int i = 0; arr && i < c->n; i++)
        json_array_append_new(arr, lk_candidate_to_json(src, &c->items[i], with_assembly,
                                                        with_motion));
    return arr;
}

uint64_t lk_assembly_fingerprint(const struct lk_assembly *a)
{
    char *text = lk_io_write_assembly(a);
    uint64_t h = 1469598103934665603ull;
    for (const char *p = text; p && *p; p++) {
        h ^= (unsigned char)*p;
        h *= 1099511628211ull;
    }
    free(text);
    return h;
}
