/*
 * Depth layers for the parts (include/lk/fab.h, lk_fab_assign_layers()): parts that
 * overlap go on different layers, and a part that crosses a pin may not lie strictly
 * between the layers of the two parts that pin joins. An exact branch and bound over
 * the layer counts from a clique lower bound upward (DSATUR order, forward checking on
 * 64-bit domains), and when no count admits a conflict-free stack, a local search with
 * a fixed seed for the fewest conflicts left. No I/O; deterministic.
 */
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "lk/fab.h"

void lk_fab_layers_release(struct lk_fab_layers *l)
{
    if (!l)
        return;
    free(l->layer);
    free(l->unresolved);
    memset(l, 0, sizeof *l);
}

#define MAX_K 64

/* Cost of an overlap left on one layer; a pin crossed costs 1. */
#define W_OVERLAP 1000

/* ---------------------------------------------------------------- conflicts by part */

/*
 * The conflicts each component takes part in: those of component v are
 * list[start[v] .. start[v + 1]), indices into the conflict list, in its order (a
 * component named twice by one conflict is listed twice).
 */
struct incidence {
    int *start; /* n + 1 offsets */
    int *list;
};

static void incidence_release(struct incidence *x)
{
    free(x->start);
    free(x->list);
    memset(x, 0, sizeof *x);
}

/* Index the conflicts of `c` (only the LK_FAB_PIN ones when `pins_only`) by their `n`
 * components. 0 or LK_ENOMEM (then `x` is empty). */
static int incidence_init(struct incidence *x, const struct lk_fab_collisions *c, int n,
                          int pins_only)
{
    x->start = calloc((size_t)n + 2, sizeof *x->start);
    x->list = malloc(((size_t)3 * c->n + 1) * sizeof *x->list);
    int *fill = calloc((size_t)n + 1, sizeof *fill);
    if (!x->start || !x->list || !fill) {
        free(fill);
        incidence_release(x);
        return LK_ENOMEM;
    }
    for (int pass = 0; pass < 2; pass++) {
        for (int k = 0; k < c->n; k++) {
            const struct lk_fab_conflict *e = &c->items[k];
            if (pins_only && e->kind != LK_FAB_PIN)
                continue;
            int vs[3] = {e->a, e->b, e->kind == LK_FAB_PIN ? e->c : -1};
            for (int j = 0; j < 3; j++) {
                if (vs[j] < 0)
                    continue;
                if (pass == 0)
                    x->start[vs[j] + 1]++;
                else
                    x->list[x->start[vs[j]] + fill[vs[j]]++] = k;
            }
        }
        if (pass == 0)
            for (int v = 0; v < n; v++)
                x->start[v + 1] += x->start[v];
    }
    free(fill);
    return 0;
}

/* Is layer c strictly between layers a and b? */
static int between(int a, int b, int c)
{
    int lo = a < b ? a : b, hi = a < b ? b : a;
    return lo < c && c < hi;
}

/* What conflict `x` costs under assignment `val`: W_OVERLAP for two overlapping parts on
 * one layer, 1 for a part between the two a pin it crosses joins, else 0. */
static long conflict_cost(const struct lk_fab_conflict *x, const int *val)
{
    if (x->kind == LK_FAB_OVERLAP)
        return val[x->a] == val[x->b] ? W_OVERLAP : 0;
    return between(val[x->a], val[x->b], val[x->c]);
}

/* ---------------------------------------------------------------- exact search */

struct search {
    int n, K;
    const unsigned char *adj;            /* n x n overlap graph */
    const struct lk_fab_conflict *items; /* the conflicts */
    const struct incidence *tri;         /* pin conflicts (triples) per variable */
    const int *deg;                      /* overlap neighbours plus triples, per variable */
    int *val;                            /* -1 unassigned */
    uint64_t *dom;                       /* (n + 1) levels x n */
    long nodes, limit;
    int aborted;
};

static uint64_t range_bits(int lo, int hi) /* bits lo..hi inclusive (empty if lo > hi) */
{
    if (lo > hi)
        return 0;
    uint64_t upper = hi >= 63 ? ~(uint64_t)0 : ((uint64_t)1 << (hi + 1)) - 1;
    uint64_t lower = ((uint64_t)1 << lo) - 1;
    return upper & ~lower;
}

static int popcount64(uint64_t x)
{
    int c = 0;
    while (x) {
        x &= x - 1;
        c++;
    }
    return c;
}

/* Layers the free variable of triple t may not take, given its two assigned ones. */
static uint64_t tri_forbid(const int t[3], const int *val, int free_pos, int K)
{
    int a = val[t[0]], b = val[t[1]], c = val[t[2]];
    if (free_pos == 2) { /* c free: not strictly between a and b */
        int lo = a < b ? a : b, hi = a < b ? b : a;
        return range_bits(lo + 1, hi - 1);
    }
    int other = free_pos == 0 ? b : a; /* the assigned end */
    if (other < c)
        return range_bits(c + 1, K - 1);
    if (other > c)
        return range_bits(0, c - 1);
    return 0;
}

static int dfs(struct search *s, int depth)
{
    if (++s->nodes > s->limit) {
        s->aborted = 1;
        return 0;
    }
    uint64_t *dom = s->dom + (size_t)depth * s->n;
    int best = -1, bc = 1 << 30, bdeg = -1;
    for (int v = 0; v < s->n; v++) {
        if (s->val[v] >= 0)
            continue;
        int c = popcount64(dom[v]);
        if (c == 0)
            return 0;
        int deg = s->deg[v];
        if (c < bc || (c == bc && deg > bdeg)) {
            best = v;
            bc = c;
            bdeg = deg;
        }
    }
    if (best < 0)
        return 1;
    uint64_t values = dom[best];
    if (depth ==
        0) /* the mirror image of a stack is a stack: fix the first to the lower half */
        values &= range_bits(0, (s->K - 1) / 2);
    for (int L = 0; L < s->K; L++) {
        if (!(values & ((uint64_t)1 << L)))
            continue;
        uint64_t *next = dom + s->n;
        memcpy(next, dom, (size_t)s->n * sizeof *next);
        s->val[best] = L;
        int ok = 1;
        for (int u = 0; u < s->n && ok; u++)
            if (s->val[u] < 0 && s->adj[(size_t)best * s->n + u]) {
                next[u] &= ~((uint64_t)1 << L);
                ok = next[u] != 0;
            }
        for (int k = s->tri->start[best]; k < s->tri->start[best + 1] && ok; k++) {
            const struct lk_fab_conflict *x = &s->items[s->tri->list[k]];
            const int t[3] = {x->a, x->b, x->c};
            int unassigned = 0, pos = -1;
            for (int e = 0; e < 3; e++)
                if (s->val[t[e]] < 0) {
                    unassigned++;
                    pos = e;
                }
            if (unassigned == 1) {
                next[t[pos]] &= ~tri_forbid(t, s->val, pos, s->K);
                ok = next[t[pos]] != 0;
            } else if (unassigned == 0) {
                ok = !between(s->val[t[0]], s->val[t[1]], s->val[t[2]]);
            }
        }
        if (ok && dfs(s, depth + 1))
            return 1;
        s->val[best] = -1;
        if (s->aborted)
            return 0;
    }
    return 0;
}

/* Lower bound on the layers: a greedy clique of the overlap graph, grown from every
 * vertex. */
static int clique_bound(const unsigned char *adj, int n)
{
    int lb = 1;
    for (int v = 0; v < n; v++) {
        int clique[MAX_K + 1], size = 1;
        clique[0] = v;
        for (int u = 0; u < n && size <= MAX_K; u++) {
            int all = u != v;
            for (int k = 0; k < size && all; k++)
                all = adj[(size_t)u * n + clique[k]];
            if (all)
                clique[size++] = u;
        }
        if (size > lb)
            lb = size;
    }
    return lb;
}

/* Renumber layers so that none is empty, keeping their order. Returns the count. */
static int compact(int *val, int n)
{
    int used[MAX_K + 1] = {0}, map[MAX_K + 1], k = 0;
    for (int i = 0; i < n; i++)
        used[val[i]] = 1;
    for (int L = 0; L <= MAX_K; L++)
        map[L] = used[L] ? k++ : -1;
    for (int i = 0; i < n; i++)
        val[i] = map[val[i]];
    return k;
}

/* ---------------------------------------------------------------- local search */

/* Cost of the conflicts that involve variable v. */
static long local_cost(const struct lk_fab_collisions *c, const struct incidence *inc, int v,
                       const int *val)
{
    long cost = 0;
    for (int k = inc->start[v]; k < inc->start[v + 1]; k++)
        cost += conflict_cost(&c->items[inc->list[k]], val);
    return cost;
}

/* Cost of every conflict; with `which`, which ones cost anything. */
static long total_cost(const struct lk_fab_collisions *c, const int *val, char *which)
{
    long cost = 0;
    for (int k = 0; k < c->n; k++) {
        long x = conflict_cost(&c->items[k], val);
        if (which)
            which[k] = x != 0;
        cost += x;
    }
    return cost;
}

/*
 * Local search (fixed seed) for the cheapest assignment with K layers: overlaps weigh
 * W_OVERLAP, pins crossed 1, so that what is left are pins, which need no shared layer.
 * `val` holds the start and receives the best found; returns its cost.
 */
static long min_violations(const struct lk_fab_collisions *c, const struct incidence *inc,
                           int n, int K, int *val)
{
    int *cur = malloc((size_t)n * sizeof *cur);
    if (!cur)
        return total_cost(c, val, NULL);
    uint64_t rng = 0x9E3779B97F4A7C15u;
    memcpy(cur, val, (size_t)n * sizeof *cur);
    long best = total_cost(c, val, NULL), now = best;
    for (int it = 0; it < 200 * n + 2000 && best > 0; it++) {
        rng ^= rng << 13;
        rng ^= rng >> 7;
        rng ^= rng << 17;
        int v = (int)(rng % (uint64_t)n), keep = cur[v];
        long base = local_cost(c, inc, v, cur), bv = base;
        int bl = keep;
        for (int L = 0; L < K; L++) {
            if (L == keep)
                continue;
            cur[v] = L;
            long x = local_cost(c, inc, v, cur);
            /* Sideways moves now and then, to leave plateaus. */
            if (x < bv || (x == bv && ((rng >> (L % 32)) & 3) == 0)) {
                bv = x;
                bl = L;
            }
        }
        cur[v] = bl;
        now += bv - base;
        if (now < best) {
            best = now;
            memcpy(val, cur, (size_t)n * sizeof *val);
        }
    }
    free(cur);
    return best;
}

/*
 * No conflict-free stack: the fewest conflicts a local search finds with lb .. Kmax
 * layers, with the fewest layers that reach that, into out->layer, and the conflicts it
 * leaves into out->unresolved. `val` is scratch of n. 0 or LK_ENOMEM.
 */
static int least_conflicts(const struct lk_fab_collisions *c, int n, int lb, int Kmax, int *val,
                           struct lk_fab_layers *out)
{
    struct incidence inc = {0};
    char *which = calloc((size_t)c->n + 1, 1);
    int rc = LK_ENOMEM;
    if (!which || incidence_init(&inc, c, n, 0))
        goto done;
    long best_cost = -1;
    for (int K = lb; K <= Kmax; K++) {
        for (int v = 0; v < n; v++)
            val[v] = v % K;
        long cost = min_violations(c, &inc, n, K, val);
        if (best_cost < 0 || cost < best_cost) {
            best_cost = cost;
            memcpy(out->layer, val, (size_t)n * sizeof *val);
        }
    }
    total_cost(c, out->layer, which);
    int nv = 0;
    for (int k = 0; k < c->n; k++)
        nv += which[k];
    out->unresolved = malloc(((size_t)nv + 1) * sizeof *out->unresolved);
    if (!out->unresolved)
        goto done;
    for (int k = 0; k < c->n; k++)
        if (which[k])
            out->unresolved[out->n_unresolved++] = c->items[k];
    out->exact = 0;
    rc = 0;
done:
    incidence_release(&inc);
    free(which);
    return rc;
}

/* ---------------------------------------------------------------- the assignment */

int lk_fab_assign_layers(const struct lk_fab_collisions *c, int n_comps, long node_limit,
                         struct lk_fab_layers *out)
{
    memset(out, 0, sizeof *out);
    int n = n_comps, rc = 0;
    if (n <= 0)
        return 0;
    if (node_limit <= 0)
        node_limit = 2000000;
    struct incidence tri = {0};
    unsigned char *adj = calloc((size_t)n * n, 1);
    int *val = malloc((size_t)n * sizeof *val), *deg = malloc((size_t)n * sizeof *deg);
    int Kmax = n < MAX_K ? n : MAX_K;
    uint64_t *dom = malloc(((size_t)n + 2) * n * sizeof *dom);
    out->layer = calloc((size_t)n, sizeof *out->layer);
    if (!adj || !val || !deg || !dom || !out->layer || incidence_init(&tri, c, n, 1)) {
        rc = LK_ENOMEM;
        goto done;
    }
    out->n_comps = n;
    for (int k = 0; k < c->n; k++) {
        const struct lk_fab_conflict *x = &c->items[k];
        if (x->kind == LK_FAB_OVERLAP)
            adj[(size_t)x->a * n + x->b] = adj[(size_t)x->b * n + x->a] = 1;
    }
    for (int v = 0; v < n; v++) {
        deg[v] = tri.start[v + 1] - tri.start[v];
        for (int u = 0; u < n; u++)
            deg[v] += adj[(size_t)v * n + u];
    }
    int lb = clique_bound(adj, n);
    out->lower_bound = lb;
    int proven = 1, found = 0;
    for (int K = lb; K <= Kmax && !found; K++) {
        struct search s = {n, K, adj, c->items, &tri, deg, val, dom, 0, node_limit, 0};
        for (int v = 0; v < n; v++) {
            val[v] = -1;
            dom[v] = range_bits(0, K - 1);
        }
        found = dfs(&s, 0);
        out->nodes += s.nodes;
        if (found) {
            memcpy(out->layer, val, (size_t)n * sizeof *val);
            out->exact = proven;
        } else if (s.aborted) {
            proven = 0;
        }
    }
    if (!found && (rc = least_conflicts(c, n, lb, Kmax, val, out)))
        goto done;
    out->n_layers = compact(out->layer, n);
done:
    if (rc)
        lk_fab_layers_release(out);
    free(adj);
    incidence_release(&tri);
    free(val);
    free(deg);
    free(dom);
    return rc;
}
