/*
 * Triangulation of part outlines (include/lk/fab.h, lk_fab_triangulate()) for the STL
 * export: ear clipping of polygons with holes joined by bridges. No I/O.
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "core/fab_internal.h"
#include "core/internal.h"
#include "lk/fab.h"

/*
 * Ear clipping with hole bridges, after the earcut algorithm (mapbox/earcut, ISC
 * licence), without its z-order index. Nodes form circular lists; `i` is the index of
 * the original point. Collinear or repeated points that it drops are emitted as
 * zero-area triangles, so that the triangles share every boundary point and a solid
 * built from them stays watertight.
 */
struct enode {
    int i;
    double x, y;
    struct enode *prev, *next;
};

struct ecut {
    struct enode *pool;
    int n_nodes, cap_nodes;
    int *tris;
    int n_tris, cap_tris;
    int failed;
};

static struct enode *e_insert(struct ecut *e, int i, double x, double y, struct enode *last)
{
    if (e->n_nodes == e->cap_nodes) {
        e->failed = 1;
        return last;
    }
    struct enode *p = &e->pool[e->n_nodes++];
    p->i = i;
    p->x = x;
    p->y = y;
    if (!last) {
        p->prev = p->next = p;
    } else {
        p->next = last->next;
        p->prev = last;
        last->next->prev = p;
        last->next = p;
    }
    return p;
}

static void e_remove(struct enode *p)
{
    p->next->prev = p->prev;
    p->prev->next = p->next;
}

static void e_tri(struct ecut *e, int a, int b, int c)
{
    if (lk__grow((void **)&e->tris, &e->cap_tris, e->n_tris + 1, 3 * sizeof *e->tris)) {
        e->failed = 1;
        return;
    }
    e->tris[3 * e->n_tris] = a;
    e->tris[3 * e->n_tris + 1] = b;
    e->tris[3 * e->n_tris + 2] = c;
    e->n_tris++;
}

/* earcut's area: negative for a counter-clockwise (left) turn. */
static double e_area(const struct enode *p, const struct enode *q, const struct enode *r)
{
    return (q->y - p->y) * (r->x - q->x) - (q->x - p->x) * (r->y - q->y);
}

static int e_equals(const struct enode *a, const struct enode *b)
{
    return a->x == b->x && a->y == b->y;
}

static int e_in_tri(double ax, double ay, double bx, double by, double cx, double cy, double px,
                    double py)
{
    return (cx - px) * (ay - py) >= (ax - px) * (cy - py) &&
           (ax - px) * (by - py) >= (bx - px) * (ay - py) &&
           (bx - px) * (cy - py) >= (cx - px) * (by - py);
}

static int e_sign(double v)
{
    return (v > 0) - (v < 0);
}

static int e_on_seg(const struct enode *p, const struct enode *q, const struct enode *r)
{
    return q->x <= fmax(p->x, r->x) && q->x >= fmin(p->x, r->x) && q->y <= fmax(p->y, r->y) &&
           q->y >= fmin(p->y, r->y);
}

static int e_intersects(const struct enode *p1, const struct enode *q1, const struct enode *p2,
                        const struct enode *q2)
{
    int o1 = e_sign(e_area(p1, q1, p2)), o2 = e_sign(e_area(p1, q1, q2));
    int o3 = e_sign(e_area(p2, q2, p1)), o4 = e_sign(e_area(p2, q2, q1));
    if (o1 != o2 && o3 != o4)
        return 1;
    if (o1 == 0 && e_on_seg(p1, p2, q1))
        return 1;
    if (o2 == 0 && e_on_seg(p1, q2, q1))
        return 1;
    if (o3 == 0 && e_on_seg(p2, p1, q2))
        return 1;
    if (o4 == 0 && e_on_seg(p2, q1, q2))
        return 1;
    return 0;
}

static int e_intersects_polygon(const struct enode *a, const struct enode *b)
{
    const struct enode *p = a;
    do {
        if (p->i != a->i && p->next->i != a->i && p->i != b->i && p->next->i != b->i &&
            e_intersects(p, p->next, a, b))
            return 1;
        p = p->next;
    } while (p != a);
    return 0;
}

static int e_locally_inside(const struct enode *a, const struct enode *b)
{
    return e_area(a->prev, a, a->next) < 0
               ? e_area(a, b, a->next) >= 0 && e_area(a, a->prev, b) >= 0
               : e_area(a, b, a->prev) < 0 || e_area(a, a->next, b) < 0;
}

static int e_middle_inside(const struct enode *a, const struct enode *b)
{
    const struct enode *p = a;
    int inside = 0;
    double px = (a->x + b->x) / 2, py = (a->y + b->y) / 2;
    do {
        if (((p->y > py) != (p->next->y > py)) && p->next->y != p->y &&
            (px < (p->next->x - p->x) * (py - p->y) / (p->next->y - p->y) + p->x))
            inside = !inside;
        p = p->next;
    } while (p != a);
    return inside;
}

static int e_valid_diagonal(const struct enode *a, const struct enode *b)
{
    return a->next->i != b->i && a->prev->i != b->i && !e_intersects_polygon(a, b) &&
           ((e_locally_inside(a, b) && e_locally_inside(b, a) && e_middle_inside(a, b) &&
             (e_area(a->prev, a, b->prev) != 0 || e_area(a, b->prev, b) != 0)) ||
            (e_equals(a, b) && e_area(a->prev, a, a->next) > 0 &&
             e_area(b->prev, b, b->next) > 0));
}

/* Link a and b by a bridge, splitting the ring in two; returns the copy of b. */
static struct enode *e_split(struct ecut *e, struct enode *a, struct enode *b)
{
    if (e->n_nodes + 2 > e->cap_nodes) {
        e->failed = 1;
        return b;
    }
    struct enode *a2 = &e->pool[e->n_nodes++], *b2 = &e->pool[e->n_nodes++];
    struct enode *an = a->next, *bp = b->prev;
    *a2 = *a;
    *b2 = *b;
    a->next = b;
    b->prev = a;
    a2->next = an;
    an->prev = a2;
    b2->next = a2;
    a2->prev = b2;
    bp->next = b2;
    b2->prev = bp;
    return b2;
}

/* Drop repeated and collinear points (emitting zero-area triangles for the latter). */
static struct enode *e_filter(struct ecut *e, struct enode *start, struct enode *end)
{
    if (!start)
        return start;
    if (!end)
        end = start;
    struct enode *p = start;
    int again;
    do {
        again = 0;
        if (e_equals(p, p->next) || e_area(p->prev, p, p->next) == 0) {
            if (p->prev->i != p->i && p->next->i != p->i && p->prev->i != p->next->i)
                e_tri(e, p->prev->i, p->i, p->next->i);
            e_remove(p);
            p = end = p->prev;
            if (p == p->next)
                break;
            again = 1;
        } else {
            p = p->next;
        }
    } while (again || p != end);
    return end;
}

static int e_is_ear(const struct enode *ear)
{
    const struct enode *a = ear->prev, *b = ear, *c = ear->next;
    if (e_area(a, b, c) >= 0)
        return 0;
    for (const struct enode *p = c->next; p != a; p = p->next)
        if (p->i != a->i && p->i != b->i && p->i != c->i &&
            e_in_tri(a->x, a->y, b->x, b->y, c->x, c->y, p->x, p->y) &&
            e_area(p->prev, p, p->next) >= 0)
            return 0;
    return 1;
}

static struct enode *e_cure(struct ecut *e, struct enode *start)
{
    struct enode *p = start;
    do {
        struct enode *a = p->prev, *b = p->next->next;
        if (!e_equals(a, b) && e_intersects(a, p, p->next, b) && e_locally_inside(a, b) &&
            e_locally_inside(b, a)) {
            e_tri(e, a->i, p->i, b->i);
            e_remove(p);
            e_remove(p->next);
            p = start = b;
        }
        p = p->next;
    } while (p != start);
    return e_filter(e, p, NULL);
}

static void e_linked(struct ecut *e, struct enode *ear, int pass, int depth);

static void e_split_cut(struct ecut *e, struct enode *start, int depth)
{
    struct enode *a = start;
    do {
        struct enode *b = a->next->next;
        while (b != a->prev) {
            if (a->i != b->i && e_valid_diagonal(a, b)) {
                struct enode *c = e_split(e, a, b);
                a = e_filter(e, a, a->next);
                c = e_filter(e, c, c->next);
                e_linked(e, a, 0, depth + 1);
                e_linked(e, c, 0, depth + 1);
                return;
            }
            b = b->next;
        }
        a = a->next;
    } while (a != start);
}

static void e_linked(struct ecut *e, struct enode *ear, int pass, int depth)
{
    if (!ear || e->failed || depth > 10000)
        return;
    struct enode *stop = ear;
    while (ear->prev != ear->next) {
        struct enode *prev = ear->prev, *next = ear->next;
        if (e_is_ear(ear)) {
            e_tri(e, prev->i, ear->i, next->i);
            e_remove(ear);
            ear = next->next;
            stop = next->next;
            continue;
        }
        ear = next;
        if (ear == stop) {
            if (pass == 0) {
                e_linked(e, e_filter(e, ear, NULL), 1, depth);
            } else if (pass == 1) {
                ear = e_cure(e, e_filter(e, ear, NULL));
                e_linked(e, ear, 2, depth);
            } else {
                e_split_cut(e, ear, depth);
            }
            break;
        }
    }
}

static int e_sector_contains(const struct enode *m, const struct enode *p)
{
    return e_area(m->prev, m, p->prev) < 0 && e_area(p->next, m, m->next) < 0;
}

static struct enode *e_bridge(struct enode *hole, struct enode *outer)
{
    struct enode *p = outer, *m = NULL;
    double hx = hole->x, hy = hole->y, qx = -INFINITY;
    do {
        if (hy <= p->y && hy >= p->next->y && p->next->y != p->y) {
            double x = p->x + (hy - p->y) * (p->next->x - p->x) / (p->next->y - p->y);
            if (x <= hx && x > qx) {
                qx = x;
                m = p->x < p->next->x ? p : p->next;
                if (x == hx)
                    return m;
            }
        }
        p = p->next;
    } while (p != outer);
    if (!m)
        return NULL;
    struct enode *stop = m;
    double mx = m->x, my = m->y, tan_min = INFINITY;
    p = m;
    do {
        if (hx >= p->x && p->x >= mx && hx != p->x &&
            e_in_tri(hy < my ? hx : qx, hy, mx, my, hy < my ? qx : hx, hy, p->x, p->y)) {
            double tn = fabs(hy - p->y) / (hx - p->x);
            if (e_locally_inside(p, hole) &&
                (tn < tan_min ||
                 (tn == tan_min &&
                  (p->x > m->x || (p->x == m->x && e_sector_contains(m, p)))))) {
                m = p;
                tan_min = tn;
            }
        }
        p = p->next;
    } while (p != stop);
    return m;
}

struct hole_start {
    struct enode *left;
};

static int cmp_left(const void *a, const void *b)
{
    const struct enode *x = ((const struct hole_start *)a)->left;
    const struct enode *y = ((const struct hole_start *)b)->left;
    return (x->x > y->x) - (x->x < y->x);
}

/* Ring of loop points [first, first + n) in the wanted orientation (ccw or cw). */
static struct enode *e_ring(struct ecut *e, const double *pts, int first, int n, int ccw)
{
    struct enode *last = NULL;
    int is_ccw = loop_area(pts + 2 * first, n) > 0;
    for (int k = 0; k < n; k++) {
        int idx = is_ccw == ccw ? first + k : first + n - 1 - k;
        last = e_insert(e, idx, pts[2 * idx], pts[2 * idx + 1], last);
    }
    if (last && e_equals(last, last->next)) {
        e_remove(last);
        last = last->next;
    }
    return last;
}

int lk_fab_triangulate(const struct lk_fab_shape *s, int **tris)
{
    *tris = NULL;
    int total = 0;
    for (int l = 0; l < s->n_loops; l++)
        total += s->loops[l].n;
    double *pts = malloc(((size_t)total + 1) * 2 * sizeof *pts);
    int *first = malloc(((size_t)s->n_loops + 1) * sizeof *first);
    struct ecut e = {0};
    e.cap_nodes = total + 4 * s->n_loops + 16;
    e.pool = malloc((size_t)e.cap_nodes * sizeof *e.pool);
    struct hole_start *hs = malloc(((size_t)s->n_loops + 1) * sizeof *hs);
    int rc = 0;
    if (!pts || !first || !e.pool || !hs) {
        rc = LK_ENOMEM;
        goto out;
    }
    for (int l = 0, k = 0; l < s->n_loops; l++) {
        first[l] = k;
        memcpy(pts + 2 * k, s->loops[l].pts, (size_t)s->loops[l].n * 2 * sizeof *pts);
        k += s->loops[l].n;
    }
    /* Each outer loop with the holes whose first point lies inside it (and in no outer
     * loop nested inside it). */
    for (int o = 0; o < s->n_loops; o++) {
        const struct lk_fab_loop *ol = &s->loops[o];
        if (ol->is_hole || ol->n < 3)
            continue;
        struct enode *outer = e_ring(&e, pts, first[o], ol->n, 1);
        int nh = 0;
        for (int h = 0; h < s->n_loops; h++) {
            const struct lk_fab_loop *hl = &s->loops[h];
            if (!hl->is_hole || hl->n < 3 || !point_in_poly(hl->pts, ol->pts, ol->n))
                continue;
            int nested = 0;
            for (int o2 = 0; o2 < s->n_loops && !nested; o2++)
                nested = o2 != o && !s->loops[o2].is_hole &&
                         point_in_poly(hl->pts, s->loops[o2].pts, s->loops[o2].n) &&
                         point_in_poly(s->loops[o2].pts, ol->pts, ol->n);
            if (nested)
                continue;
            struct enode *r = e_ring(&e, pts, first[h], hl->n, 0);
            if (!r)
                continue;
            struct enode *left = r, *p = r;
            do {
                if (p->x < left->x || (p->x == left->x && p->y < left->y))
                    left = p;
                p = p->next;
            } while (p != r);
            hs[nh++].left = left;
        }
        qsort(hs, (size_t)nh, sizeof *hs, cmp_left);
        for (int h = 0; h < nh && !e.failed; h++) {
            struct enode *b = e_bridge(hs[h].left, outer);
            if (!b) {
                rc = LK_EINVAL;
                goto out;
            }
            struct enode *b2 = e_split(&e, b, hs[h].left);
            e_filter(&e, b2, b2->next);
            outer = e_filter(&e, b, b->next);
        }
        e_linked(&e, outer, 0, 0);
        if (e.failed) {
            rc = LK_ENOMEM;
            goto out;
        }
    }
    *tris = e.tris;
    e.tris = NULL;
    rc = e.n_tris;
out:
    free(pts);
    free(first);
    free(e.pool);
    free(e.tris);
    free(hs);
    return rc;
}
