/*
 * Part outlines (include/lk/fab.h, lk_fab_outline()): every part as polygons with holes,
 * the union of its primitives (its outline polygon, a rectangle per bar, a circle per
 * bar end and boss) by edge classification, plus its pin holes; and the verbs of the
 * resulting lk_fab_shape. Pure geometry: no I/O, no allocation that outlives a call
 * except the documented outputs.
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "core/fab_internal.h"
#include "core/internal.h"
#include "lk/fab.h"

/* ---------------------------------------------------------------- outlines */

void lk_fab_shape_release(struct lk_fab_shape *s)
{
    if (!s)
        return;
    for (int i = 0; i < s->n_loops; i++)
        free(s->loops[i].pts);
    free(s->loops);
    memset(s, 0, sizeof *s);
}

/* A growable list of doubles. */
struct dbuf {
    double *v;
    size_t n, cap;
};

static int dpush(struct dbuf *b, double x)
{
    if (b->n == b->cap) {
        size_t nc = b->cap ? 2 * b->cap : 256;
        double *v = realloc(b->v, nc * sizeof *v);
        if (!v)
            return LK_ENOMEM;
        b->v = v;
        b->cap = nc;
    }
    b->v[b->n++] = x;
    return 0;
}

/* Convex primitives of a part as counter-clockwise polygons: polygon k is
 * pts[start[k] .. start[k+1]) (pairs). */
struct prims {
    struct dbuf pts;
    int n, cap;
    int *start;
};

static int prim_begin(struct prims *p)
{
    if (p->n + 1 >= p->cap) {
        int nc = p->cap ? 2 * p->cap : 16;
        int *s = realloc(p->start, (size_t)(nc + 1) * sizeof *s);
        if (!s)
            return LK_ENOMEM;
        p->start = s;
        p->cap = nc;
    }
    p->start[p->n] = (int)(p->pts.n / 2);
    return 0;
}

static void prim_end(struct prims *p)
{
    p->n++;
    p->start[p->n] = (int)(p->pts.n / 2);
}

static int prim_circle(struct prims *p, const double c[2], double r, int segs)
{
    if (prim_begin(p))
        return LK_ENOMEM;
    for (int k = 0; k < segs; k++) {
        double t = 2 * PI * (k + 0.5) / segs;
        if (dpush(&p->pts, c[0] + r * cos(t)) || dpush(&p->pts, c[1] + r * sin(t)))
            return LK_ENOMEM;
    }
    prim_end(p);
    return 0;
}

/* Is p inside polygon k (1), outside (0), or on its boundary (2, with the edge direction)? */
static int classify(const struct prims *pr, int k, const double p[2], double tol, double dir[2])
{
    const double *v = pr->pts.v + 2 * pr->start[k];
    int n = pr->start[k + 1] - pr->start[k];
    for (int i = 0, j = n - 1; i < n; j = i++) {
        if (point_seg(p, v + 2 * j, v + 2 * i, NULL) < tol) {
            dir[0] = v[2 * i] - v[2 * j];
            dir[1] = v[2 * i + 1] - v[2 * j + 1];
            return 2;
        }
    }
    return point_in_poly(p, v, n);
}

struct piece {
    double a[2], b[2];
    int used;
};

static int cmp_double(const void *x, const void *y)
{
    double a = *(const double *)x, b = *(const double *)y;
    return (a > b) - (a < b);
}

/* Remove repeated and collinear points of a closed loop in place; returns the new count. */
static int clean_loop(double *v, int n, double tol)
{
    int changed = 1;
    while (changed && n >= 3) {
        changed = 0;
        for (int i = 0; i < n && n >= 3; i++) {
            int pi = (i + n - 1) % n, ni = (i + 1) % n;
            const double *a = v + 2 * pi, *b = v + 2 * i, *c = v + 2 * ni;
            double len = hypot(c[0] - a[0], c[1] - a[1]);
            double cr = cross2(b[0] - a[0], b[1] - a[1], c[0] - a[0], c[1] - a[1]);
            if (hypot(b[0] - a[0], b[1] - a[1]) < tol ||
                (len > 0 && fabs(cr) / len < 1e-3 * tol &&
                 dot2((double[2]){b[0] - a[0], b[1] - a[1]},
                      (double[2]){c[0] - b[0], c[1] - b[1]}) > 0)) {
                memmove(v + 2 * i, v + 2 * i + 2, (size_t)(n - i - 1) * 2 * sizeof *v);
                n--;
                changed = 1;
                i--;
            }
        }
    }
    return n;
}

static int add_loop(struct lk_fab_shape *s, int *cap, const double *v, int n, int hole, int pin)
{
    if (lk__grow((void **)&s->loops, cap, s->n_loops + 1, sizeof *s->loops))
        return LK_ENOMEM;
    struct lk_fab_loop *l = &s->loops[s->n_loops];
    l->pts = malloc((size_t)n * 2 * sizeof *l->pts);
    if (!l->pts)
        return LK_ENOMEM;
    memcpy(l->pts, v, (size_t)n * 2 * sizeof *v);
    l->n = n;
    l->is_hole = hole;
    l->pin = pin;
    s->n_loops++;
    return 0;
}

/*
 * Union of convex counter-clockwise polygons by edge classification: every edge is split
 * where other polygons' edges cross it, pieces strictly inside another polygon are
 * dropped (of two coincident pieces the first polygon's is kept when they run the same
 * way, both dropped when they run opposite), and the rest are chained into loops.
 */
static int union_loops(const struct prims *pr, double scale, struct lk_fab_shape *out,
                       int *loop_cap)
{
    double tol = 1e-9 * scale;
    struct piece *pc = NULL;
    size_t npc = 0, cpc = 0;
    struct dbuf ts = {0}, loop = {0};
    int rc = 0;
    for (int k = 0; k < pr->n; k++) {
        const double *v = pr->pts.v + 2 * pr->start[k];
        int n = pr->start[k + 1] - pr->start[k];
        for (int e = 0; e < n; e++) {
            const double *a = v + 2 * e, *b = v + 2 * ((e + 1) % n);
            double d[2] = {b[0] - a[0], b[1] - a[1]}, len2 = dot2(d, d);
            if (!(len2 > 0))
                continue;
            ts.n = 0;
            if (dpush(&ts, 0) || dpush(&ts, 1)) {
                rc = LK_ENOMEM;
                goto out;
            }
            for (int k2 = 0; k2 < pr->n; k2++) {
                if (k2 == k)
                    continue;
                const double *w = pr->pts.v + 2 * pr->start[k2];
                int m = pr->start[k2 + 1] - pr->start[k2];
                for (int f = 0; f < m; f++) {
                    const double *c = w + 2 * f, *g = w + 2 * ((f + 1) % m);
                    double h[2] = {g[0] - c[0], g[1] - c[1]};
                    double den = cross2(d[0], d[1], h[0], h[1]);
                    double ca[2] = {c[0] - a[0], c[1] - a[1]};
                    if (fabs(den) > 1e-14 * sqrt(len2 * dot2(h, h))) {
                        double t = cross2(ca[0], ca[1], h[0], h[1]) / den;
                        double u = cross2(ca[0], ca[1], d[0], d[1]) / den;
                        if (t > 0 && t < 1 && u >= 0 && u <= 1 && dpush(&ts, t)) {
                            rc = LK_ENOMEM;
                            goto out;
                        }
                    } else if (fabs(cross2(d[0], d[1], ca[0], ca[1])) / sqrt(len2) < tol) {
                        for (int q = 0; q < 2; q++) { /* collinear: split at its ends */
                            const double *e2 = q ? g : c;
                            double t = ((e2[0] - a[0]) * d[0] + (e2[1] - a[1]) * d[1]) / len2;
                            if (t > 0 && t < 1 && dpush(&ts, t)) {
                                rc = LK_ENOMEM;
                                goto out;
                            }
                        }
                    }
                }
            }
            qsort(ts.v, ts.n, sizeof *ts.v, cmp_double);
            for (size_t q = 0; q + 1 < ts.n; q++) {
                double t0 = ts.v[q], t1 = ts.v[q + 1];
                if ((t1 - t0) * sqrt(len2) < tol)
                    continue;
                double mid[2] = {a[0] + 0.5 * (t0 + t1) * d[0], a[1] + 0.5 * (t0 + t1) * d[1]};
                int keep = 1;
                for (int k2 = 0; k2 < pr->n && keep; k2++) {
                    if (k2 == k)
                        continue;
                    double dir[2] = {0, 0};
                    int cl = classify(pr, k2, mid, tol, dir);
                    if (cl == 1)
                        keep = 0;
                    else if (cl == 2)
                        keep = dot2(dir, d) > 0 && k < k2;
                }
                if (!keep)
                    continue;
                if (npc == cpc) {
                    size_t nc = cpc ? 2 * cpc : 256;
                    struct piece *np = realloc(pc, nc * sizeof *np);
                    if (!np) {
                        rc = LK_ENOMEM;
                        goto out;
                    }
                    pc = np;
                    cpc = nc;
                }
                struct piece *x = &pc[npc++];
                x->a[0] = a[0] + t0 * d[0];
                x->a[1] = a[1] + t0 * d[1];
                x->b[0] = a[0] + t1 * d[0];
                x->b[1] = a[1] + t1 * d[1];
                x->used = 0;
            }
        }
    }
    /* Chain the pieces: each continues with the unused piece starting nearest its end. */
    for (size_t s0 = 0; s0 < npc; s0++) {
        if (pc[s0].used)
            continue;
        loop.n = 0;
        size_t cur = s0;
        int closed = 0;
        for (size_t steps = 0; steps <= npc; steps++) {
            pc[cur].used = 1;
            if (dpush(&loop, pc[cur].a[0]) || dpush(&loop, pc[cur].a[1])) {
                rc = LK_ENOMEM;
                goto out;
            }
            double bd = INFINITY;
            size_t nx = npc;
            for (size_t q = 0; q < npc; q++) {
                if (pc[q].used && q != s0)
                    continue;
                double dd = hypot(pc[q].a[0] - pc[cur].b[0], pc[q].a[1] - pc[cur].b[1]);
                if (dd < bd) {
                    bd = dd;
                    nx = q;
                }
            }
            if (nx == npc || bd > 1e3 * tol)
                break;
            if (nx == s0) {
                closed = 1;
                break;
            }
            cur = nx;
        }
        if (!closed)
            continue; /* an open chain: numerical debris */
        int n = clean_loop(loop.v, (int)(loop.n / 2), 1e-6 * scale);
        if (n < 3)
            continue;
        double ar = loop_area(loop.v, n);
        if (fabs(ar) < 1e-10 * scale * scale)
            continue;
        if ((rc = add_loop(out, loop_cap, loop.v, n, ar < 0, -1)))
            goto out;
    }
out:
    free(pc);
    free(ts.v);
    free(loop.v);
    return rc;
}

static void shape_bbox(struct lk_fab_shape *s)
{
    s->bbox[0] = s->bbox[1] = INFINITY;
    s->bbox[2] = s->bbox[3] = -INFINITY;
    for (int i = 0; i < s->n_loops; i++)
        for (int k = 0; k < s->loops[i].n; k++) {
            const double *p = s->loops[i].pts + 2 * k;
            s->bbox[0] = fmin(s->bbox[0], p[0]);
            s->bbox[1] = fmin(s->bbox[1], p[1]);
            s->bbox[2] = fmax(s->bbox[2], p[0]);
            s->bbox[3] = fmax(s->bbox[3], p[1]);
        }
}

int lk_fab_outline(const struct lk_fab *f, int i, double hole_d, struct lk_fab_shape *out,
                   struct lk_error *err)
{
    memset(out, 0, sizeof *out);
    if (i < 0 || i >= f->n_parts)
        return lk_error_set(err, LK_EINVAL, i, NULL, "no part %d", i);
    const struct lk_fab_part *p = &f->parts[i];
    int segs = f->arc_segments, rc = 0, loop_cap = 0;
    struct prims pr = {0};
    double scale = 0;
    for (int k = 0; k < p->n_caps; k++)
        scale = fmax(scale, fmax(fabs(p->caps[k].a[0]) + fabs(p->caps[k].a[1]),
                                 fabs(p->caps[k].b[0]) + fabs(p->caps[k].b[1])) +
                                p->caps[k].r);
    for (int k = 0; k < p->n_outline; k++)
        scale = fmax(scale, fabs(p->outline[2 * k]) + fabs(p->outline[2 * k + 1]));
    scale = fmax(scale, f->bar_width);
    double hr = 0.5 * hole_d;
    for (int h = 0; h < p->n_holes; h++) {
        if (!(hr < f->boss_radius * cos(PI / segs) - 1e-6 * scale) || !(hr > 0))
            return lk_error_set(err, LK_EINVAL, h, NULL,
                                "pin hole diameter %.6g does not fit in the boss of radius "
                                "%.6g (part %d)",
                                hole_d, f->boss_radius, i);
        for (int g = 0; g < h; g++)
            if (hypot(p->holes[2 * h] - p->holes[2 * g],
                      p->holes[2 * h + 1] - p->holes[2 * g + 1]) < 2 * hr + 1e-6 * scale)
                return lk_error_set(err, LK_EINVAL, h, NULL,
                                    "pin holes %d and %d of part %d overlap (diameter %.6g)", g,
                                    h, i, hole_d);
    }
    /* Primitives: the outline (fan of convex pieces is not needed: it is one polygon and
     * may be non-convex; its own edges never cross), bar rectangles and circles. */
    if (p->n_outline >= 3) {
        if (prim_begin(&pr))
            goto nomem;
        for (int k = 0; k < p->n_outline; k++)
            if (dpush(&pr.pts, p->outline[2 * k]) || dpush(&pr.pts, p->outline[2 * k + 1]))
                goto nomem;
        prim_end(&pr);
    }
    /* Circles: one per distinct centre, with the largest radius asked for there. */
    double *cc = malloc(((size_t)2 * p->n_caps + 1) * 3 * sizeof *cc);
    int ncc = 0;
    if (!cc)
        goto nomem;
    for (int k = 0; k < p->n_caps; k++) {
        const struct lk_fab_capsule *c = &p->caps[k];
        for (int e = 0; e < 2; e++) {
            const double *q = e ? c->b : c->a;
            int found = -1;
            for (int g = 0; g < ncc; g++)
                if (hypot(cc[3 * g] - q[0], cc[3 * g + 1] - q[1]) < 1e-9 * scale)
                    found = g;
            if (found < 0) {
                found = ncc++;
                cc[3 * found] = q[0];
                cc[3 * found + 1] = q[1];
                cc[3 * found + 2] = 0;
            }
            cc[3 * found + 2] = fmax(cc[3 * found + 2], c->r);
        }
        double d[2] = {c->b[0] - c->a[0], c->b[1] - c->a[1]}, len = hypot(d[0], d[1]);
        if (len < 1e-9 * scale)
            continue;
        double w = 0.5 * f->bar_width, nx = -d[1] / len * w, ny = d[0] / len * w;
        if (prim_begin(&pr) || dpush(&pr.pts, c->a[0] - nx) || dpush(&pr.pts, c->a[1] - ny) ||
            dpush(&pr.pts, c->b[0] - nx) || dpush(&pr.pts, c->b[1] - ny) ||
            dpush(&pr.pts, c->b[0] + nx) || dpush(&pr.pts, c->b[1] + ny) ||
            dpush(&pr.pts, c->a[0] + nx) || dpush(&pr.pts, c->a[1] + ny)) {
            free(cc);
            goto nomem;
        }
        prim_end(&pr);
    }
    for (int g = 0; g < ncc; g++)
        if (prim_circle(&pr, cc + 3 * g, cc[3 * g + 2], segs)) {
            free(cc);
            goto nomem;
        }
    free(cc);
    if ((rc = union_loops(&pr, scale, out, &loop_cap)))
        goto fail;
    /* Pin holes: clockwise circles. */
    double *hv = malloc((size_t)segs * 2 * sizeof *hv);
    if (!hv)
        goto nomem;
    for (int h = 0; h < p->n_holes; h++) {
        for (int k = 0; k < segs; k++) {
            double t = -2 * PI * k / segs;
            hv[2 * k] = p->holes[2 * h] + hr * cos(t);
            hv[2 * k + 1] = p->holes[2 * h + 1] + hr * sin(t);
        }
        if ((rc = add_loop(out, &loop_cap, hv, segs, 1, p->hole_pin[h]))) {
            free(hv);
            goto fail;
        }
    }
    free(hv);
    out->area = 0;
    for (int l = 0; l < out->n_loops; l++)
        out->area += loop_area(out->loops[l].pts, out->loops[l].n);
    shape_bbox(out);
    free(pr.pts.v);
    free(pr.start);
    return 0;
nomem:
    rc = LK_ENOMEM;
fail:
    free(pr.pts.v);
    free(pr.start);
    lk_fab_shape_release(out);
    return lk_error_set(err, rc, i, NULL, "%s", lk_strerror(rc));
}

void lk_fab_shape_move(struct lk_fab_shape *s, double angle, double dx, double dy)
{
    double st[3] = {angle, dx, dy};
    for (int i = 0; i < s->n_loops; i++)
        for (int k = 0; k < s->loops[i].n; k++) {
            double *p = s->loops[i].pts + 2 * k, q[2] = {p[0], p[1]};
            xform(st, q, p);
        }
    shape_bbox(s);
}
