/*
 * Parts and their collisions (include/lk/fab.h): the shape of every component as a part
 * (capsules along its segment or shaped curve, bars joining its key points nearest
 * first, a boss around every pin, or its outline polygon), and the conflicts between
 * parts over the motion cycle: pairs that overlap in the plane, and parts that cross a
 * pin joining two others. Pure geometry: no I/O, no allocation that outlives a call
 * except the documented outputs.
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "core/fab_internal.h"
#include "core/internal.h"
#include "lk/fab.h"
#include "lk/shape.h"

/* ---------------------------------------------------------------- parts */

void lk_fab_release(struct lk_fab *f)
{
    if (!f)
        return;
    for (int i = 0; i < f->n_parts; i++) {
        free(f->parts[i].caps);
        free(f->parts[i].outline);
        free(f->parts[i].holes);
        free(f->parts[i].hole_pin);
    }
    free(f->parts);
    memset(f, 0, sizeof *f);
}

static int add_cap(struct lk_fab_part *p, int *cap, const double a[2], const double b[2],
                   double r)
{
    if (lk__grow((void **)&p->caps, cap, p->n_caps + 1, sizeof *p->caps))
        return LK_ENOMEM;
    struct lk_fab_capsule *c = &p->caps[p->n_caps++];
    memcpy(c->a, a, sizeof c->a);
    memcpy(c->b, b, sizeof c->b);
    c->r = r;
    return 0;
}

/* Distance from q to the structure so far (bars of `p` and its outline), and the point. */
static double to_structure(const struct lk_fab_part *p, int n_bars, const double q[2],
                           double near[2])
{
    double best = INFINITY;
    for (int k = 0; k < n_bars; k++) {
        double t[2], d = point_seg(q, p->caps[k].a, p->caps[k].b, t);
        if (d < best) {
            best = d;
            near[0] = t[0];
            near[1] = t[1];
        }
    }
    if (p->n_outline >= 3) {
        if (point_in_poly(q, p->outline, p->n_outline)) {
            near[0] = q[0];
            near[1] = q[1];
            return 0;
        }
        for (int i = 0, j = p->n_outline - 1; i < p->n_outline; j = i++) {
            double t[2], d = point_seg(q, p->outline + 2 * j, p->outline + 2 * i, t);
            if (d < best) {
                best = d;
                near[0] = t[0];
                near[1] = t[1];
            }
        }
    }
    return best;
}

/*
 * Join key points `pts` (n pairs) to the structure, nearest first: each time the point
 * not yet `joined` that is nearest to the bars so far (the first `*n_bars` capsules) and
 * the outline gets a bar of radius `r` from its nearest point there, unless it already
 * lies within `eps`. Points the structure cannot reach (no bars, no outline) stay out.
 * 0 or LK_ENOMEM.
 */
static int join_nearest(struct lk_fab_part *p, int *cap, int *n_bars, const double *pts, int n,
                        char *joined, double eps, double r)
{
    for (;;) {
        int best = -1;
        double bd = INFINITY, bn[2] = {0, 0};
        for (int k = 0; k < n; k++) {
            if (joined[k])
                continue;
            double nr[2] = {0, 0}, d = to_structure(p, *n_bars, pts + 2 * k, nr);
            if (d < bd) {
                bd = d;
                best = k;
                bn[0] = nr[0];
                bn[1] = nr[1];
            }
        }
        if (best < 0)
            return 0;
        joined[best] = 1;
        if (bd > eps) {
            int rc = add_cap(p, cap, bn, pts + 2 * best, r);
            if (rc)
                return rc;
            (*n_bars)++;
        }
    }
}

static int build_part(struct lk_fab *f, const struct lk_assembly *a, int ci, double eps,
                      const struct lk_shape *sh)
{
    struct lk_fab_part *p = &f->parts[ci];
    const struct lk_component *c = &a->comps[ci];
    int cap = 0, rc;
    double rbar = 0.5 * f->bar_width / cos(PI / f->arc_segments) * (1 + 1e-4);
    p->comp = ci;
    if (c->n_outline >= 3) {
        p->outline = malloc((size_t)c->n_outline * 2 * sizeof *p->outline);
        if (!p->outline)
            return LK_ENOMEM;
        int ccw = loop_area(c->outline, c->n_outline) >= 0;
        for (int i = 0; i < c->n_outline; i++) { /* counter-clockwise */
            int k = ccw ? i : c->n_outline - 1 - i;
            p->outline[2 * i] = c->outline[2 * k];
            p->outline[2 * i + 1] = c->outline[2 * k + 1];
        }
        p->n_outline = c->n_outline;
    }
    /* Pin positions on this part, without repeats. */
    p->holes = malloc(((size_t)2 * a->n_pins + 1) * 2 * sizeof *p->holes);
    p->hole_pin = malloc(((size_t)2 * a->n_pins + 1) * sizeof *p->hole_pin);
    if (!p->holes || !p->hole_pin)
        return LK_ENOMEM;
    for (int k = 0; k < a->n_pins; k++) {
        const struct lk_pin *pin = &a->pins[k];
        for (int side = 0; side < 2; side++) {
            if ((side ? pin->b : pin->a) != ci)
                continue;
            const double *q = side ? pin->qb : pin->qa;
            int dup = 0;
            for (int h = 0; h < p->n_holes; h++)
                if (hypot(p->holes[2 * h] - q[0], p->holes[2 * h + 1] - q[1]) < eps)
                    dup = 1;
            if (dup)
                continue;
            p->holes[2 * p->n_holes] = q[0];
            p->holes[2 * p->n_holes + 1] = q[1];
            p->hole_pin[p->n_holes++] = k;
        }
    }
    /* The tree of bars: the segment (or a shaped link's curve), then each pin joined
     * nearest first. */
    int n_bars = 0;
    int li = sh && ci < sh->n_comps ? sh->link[ci] : -1;
    if (li >= 0 && sh->links[li].n >= 2) {
        double *poly = NULL;
        int np = lk_shape_polyline(&sh->links[li], 0.01 * f->bar_width, &poly);
        if (np < 0)
            return np;
        for (int k = 0; k + 1 < np; k++) {
            if (hypot(poly[2 * k + 2] - poly[2 * k], poly[2 * k + 3] - poly[2 * k + 1]) <= eps)
                continue;
            if ((rc = add_cap(p, &cap, poly + 2 * k, poly + 2 * k + 2, rbar))) {
                free(poly);
                return rc;
            }
            n_bars++;
        }
        free(poly);
        /* The segment's ends are key points like the pins: joined nearest first. */
        char joined[2] = {!c->has_segment, !c->has_segment};
        if ((rc = join_nearest(p, &cap, &n_bars, &c->segment[0][0], 2, joined, eps, rbar)))
            return rc;
    } else if (c->has_segment && hypot(c->segment[1][0] - c->segment[0][0],
                                       c->segment[1][1] - c->segment[0][1]) > eps) {
        if ((rc = add_cap(p, &cap, c->segment[0], c->segment[1], rbar)))
            return rc;
        n_bars = 1;
    }
    int nh = p->n_holes;
    char *done = calloc((size_t)nh + 1, 1);
    if (!done)
        return LK_ENOMEM;
    rc = 0;
    if (n_bars == 0 && p->n_outline < 3 && nh > 0) {
        rc = add_cap(p, &cap, p->holes, p->holes, rbar); /* seed: the first pin */
        n_bars = 1;
        done[0] = 1;
    }
    if (!rc) /* bars go in before the bosses, so that bars stay first */
        rc = join_nearest(p, &cap, &n_bars, p->holes, nh, done, eps, rbar);
    free(done);
    if (rc)
        return rc;
    /* A boss around every pin. */
    for (int h = 0; h < nh; h++)
        if ((rc = add_cap(p, &cap, p->holes + 2 * h, p->holes + 2 * h, f->boss_radius)))
            return rc;
    return 0;
}

int lk_fab_init(struct lk_fab *f, const struct lk_assembly *a, const struct lk_fab_options *o,
                struct lk_error *err)
{
    memset(f, 0, sizeof *f);
    struct lk_fab_options def = {0};
    if (!o)
        o = &def;
    double L = lk_assembly_length(a);
    f->arc_segments = o->arc_segments > 0 ? o->arc_segments : 48;
    if (f->arc_segments < 8 || f->arc_segments > 720)
        return lk_error_set(err, LK_EINVAL, -1, NULL, "arc segments must be 8 to 720, got %d",
                            f->arc_segments);
    f->bar_width = o->bar_width > 0 ? o->bar_width : 0.08 * L;
    double r = o->boss_radius > 0 ? o->boss_radius : 0.07 * L;
    double rmin = 0.5 * f->bar_width / cos(PI / f->arc_segments) * (1 + 2e-3);
    f->boss_radius = fmax(r, rmin);
    f->pin_radius = o->pin_radius > 0 ? o->pin_radius : r;
    if (!isfinite(f->bar_width) || !isfinite(f->boss_radius) || !isfinite(f->pin_radius))
        return lk_error_set(err, LK_EINVAL, -1, NULL, "bar width and radii must be finite");
    f->parts = calloc((size_t)a->n_comps + 1, sizeof *f->parts);
    if (!f->parts)
        return lk_error_set(err, LK_ENOMEM, -1, NULL, "out of memory");
    f->n_parts = a->n_comps;
    for (int i = 0; i < a->n_comps; i++)
        if (build_part(f, a, i, 1e-9 * L, o->shape)) {
            lk_fab_release(f);
            return lk_error_set(err, LK_ENOMEM, -1, NULL, "out of memory");
        }
    return 0;
}

/* ---------------------------------------------------------------- collisions */

void lk_fab_collisions_release(struct lk_fab_collisions *c)
{
    if (!c)
        return;
    free(c->items);
    memset(c, 0, sizeof *c);
}

/* A part in world coordinates at one sample. */
struct wpart {
    int n_caps;
    struct lk_fab_capsule *caps;
    int n_outline;
    double *outline;
    double centre[2], radius;
};

static void place_part(const struct lk_fab_part *p, const double s[3], struct wpart *w)
{
    double lo[2] = {INFINITY, INFINITY}, hi[2] = {-INFINITY, -INFINITY};
    for (int k = 0; k < p->n_caps; k++) {
        xform(s, p->caps[k].a, w->caps[k].a);
        xform(s, p->caps[k].b, w->caps[k].b);
        w->caps[k].r = p->caps[k].r;
        for (int e = 0; e < 2; e++) {
            const double *q = e ? w->caps[k].b : w->caps[k].a;
            for (int d = 0; d < 2; d++) {
                lo[d] = fmin(lo[d], q[d] - w->caps[k].r);
                hi[d] = fmax(hi[d], q[d] + w->caps[k].r);
            }
        }
    }
    for (int k = 0; k < p->n_outline; k++) {
        xform(s, p->outline + 2 * k, w->outline + 2 * k);
        for (int d = 0; d < 2; d++) {
            lo[d] = fmin(lo[d], w->outline[2 * k + d]);
            hi[d] = fmax(hi[d], w->outline[2 * k + d]);
        }
    }
    w->n_caps = p->n_caps;
    w->n_outline = p->n_outline;
    w->centre[0] = 0.5 * (lo[0] + hi[0]);
    w->centre[1] = 0.5 * (lo[1] + hi[1]);
    w->radius = 0.5 * hypot(hi[0] - lo[0], hi[1] - lo[1]);
}

/* Penetration depth of two world parts (> 0 when they overlap). */
static double wpart_overlap(const struct wpart *x, const struct wpart *y)
{
    if (hypot(x->centre[0] - y->centre[0], x->centre[1] - y->centre[1]) >=
        x->radius + y->radius)
        return 0;
    double depth = 0;
    for (int i = 0; i < x->n_caps; i++)
        for (int j = 0; j < y->n_caps; j++) {
            const struct lk_fab_capsule *a = &x->caps[i], *b = &y->caps[j];
            double d = seg_seg(a->a, a->b, b->a, b->b);
            depth = fmax(depth, a->r + b->r - d);
        }
    for (int side = 0; side < 2; side++) {
        const struct wpart *p = side ? y : x, *q = side ? x : y;
        if (p->n_outline < 3)
            continue;
        for (int j = 0; j < q->n_caps; j++) {
            double d = seg_poly(q->caps[j].a, q->caps[j].b, p->outline, p->n_outline);
            depth = fmax(depth, d < 0 ? q->caps[j].r + 1e-300 : q->caps[j].r - d);
        }
    }
    if (x->n_outline >= 3 && y->n_outline >= 3) {
        int hit = point_in_poly(x->outline, y->outline, y->n_outline) ||
                  point_in_poly(y->outline, x->outline, x->n_outline);
        for (int i = 0, pi = x->n_outline - 1; !hit && i < x->n_outline; pi = i++)
            for (int j = 0, pj = y->n_outline - 1; !hit && j < y->n_outline; pj = j++)
                hit = seg_seg(x->outline + 2 * pi, x->outline + 2 * i, y->outline + 2 * pj,
                              y->outline + 2 * j) == 0;
        if (hit)
            depth = fmax(depth, 1e-300);
    }
    return depth;
}

/* How deep the disc (c, r) reaches into a world part (> 0 when it does). */
static double wpart_disc(const struct wpart *w, const double c[2], double r)
{
    double depth = 0;
    for (int k = 0; k < w->n_caps; k++)
        depth = fmax(depth, w->caps[k].r + r - point_seg(c, w->caps[k].a, w->caps[k].b, NULL));
    if (w->n_outline >= 3) {
        double d = seg_poly(c, c, w->outline, w->n_outline);
        depth = fmax(depth, d < 0 ? r : r - d);
    }
    return depth;
}

static int alloc_wparts(const struct lk_fab *f, struct wpart **out)
{
    size_t caps = 0, pts = 0;
    for (int i = 0; i < f->n_parts; i++) {
        caps += (size_t)f->parts[i].n_caps;
        pts += (size_t)f->parts[i].n_outline;
    }
    struct wpart *w = calloc((size_t)f->n_parts + 1, sizeof *w);
    struct lk_fab_capsule *cb = malloc((caps + 1) * sizeof *cb);
    double *pb = malloc((2 * pts + 1) * sizeof *pb);
    if (!w || !cb || !pb) {
        free(w);
        free(cb);
        free(pb);
        return LK_ENOMEM;
    }
    for (int i = 0; i < f->n_parts; i++) {
        w[i].caps = cb;
        w[i].outline = pb;
        cb += f->parts[i].n_caps;
        pb += 2 * f->parts[i].n_outline;
    }
    *out = w;
    return 0;
}

static void free_wparts(struct wpart *w)
{
    if (w) {
        free(w[0].caps);
        free(w[0].outline);
    }
    free(w);
}

double lk_fab_overlap(const struct lk_fab *f, int i, const double si[3], int j,
                      const double sj[3])
{
    struct wpart *w;
    if (alloc_wparts(f, &w))
        return NAN;
    place_part(&f->parts[i], si, &w[i]);
    place_part(&f->parts[j], sj, &w[j]);
    double d = wpart_overlap(&w[i], &w[j]);
    free_wparts(w);
    return d;
}

static int push_conflict(struct lk_fab_collisions *c, int *cap, const struct lk_fab_conflict *x)
{
    if (lk__grow((void **)&c->items, cap, c->n + 1, sizeof *c->items))
        return LK_ENOMEM;
    c->items[c->n++] = *x;
    return 0;
}

/* Record penetration `d` of conflict slot `k` at sample `s` when it exceeds `eps`: the
 * first such sample and the deepest. */
static void note_hit(int *first, double *depth, size_t k, int s, double d, double eps)
{
    if (d > eps) {
        if (first[k] < 0)
            first[k] = s;
        depth[k] = fmax(depth[k], d);
    }
}

int lk_fab_collide(const struct lk_fab *f, const struct lk_assembly *a,
                   const struct lk_motion *m, struct lk_fab_collisions *out)
{
    memset(out, 0, sizeof *out);
    if (m->n_comps != a->n_comps || f->n_parts != a->n_comps || m->solved < 1)
        return LK_EINVAL;
    int n = a->n_comps, np = a->n_pins, rc = 0, cap = 0;
    double eps = 1e-9 * m->characteristic_length;
    struct wpart *w = NULL;
    /* first sample and depth per pair (n x n) and per pin x part (np x n) */
    int *first = malloc(((size_t)n * n + (size_t)np * n + 1) * sizeof *first);
    double *depth = malloc(((size_t)n * n + (size_t)np * n + 1) * sizeof *depth);
    if (!first || !depth || alloc_wparts(f, &w)) {
        rc = LK_ENOMEM;
        goto done;
    }
    for (size_t k = 0; k < (size_t)n * n + (size_t)np * n; k++) {
        first[k] = -1;
        depth[k] = 0;
    }
    for (int s = 0; s < m->solved; s++) {
        const double *st = m->states + (size_t)s * n * 3;
        for (int i = 0; i < n; i++)
            place_part(&f->parts[i], st + 3 * i, &w[i]);
        for (int i = 0; i < n; i++)
            for (int j = i + 1; j < n; j++)
                note_hit(first, depth, (size_t)i * n + j, s, wpart_overlap(&w[i], &w[j]), eps);
        for (int p = 0; p < np; p++) {
            const struct lk_pin *pin = &a->pins[p];
            double c[2];
            xform(st + 3 * pin->a, pin->qa, c);
            for (int i = 0; i < n; i++) {
                if (i == pin->a || i == pin->b)
                    continue;
                if (hypot(c[0] - w[i].centre[0], c[1] - w[i].centre[1]) >=
                    w[i].radius + f->pin_radius)
                    continue;
                note_hit(first, depth, (size_t)n * n + (size_t)p * n + i, s,
                         wpart_disc(&w[i], c, f->pin_radius), eps);
            }
        }
    }
    for (int i = 0; i < n && !rc; i++)
        for (int j = i + 1; j < n && !rc; j++) {
            size_t k = (size_t)i * n + j;
            if (first[k] < 0)
                continue;
            struct lk_fab_conflict x = {LK_FAB_OVERLAP, i, j, -1, -1, first[k], depth[k]};
            rc = push_conflict(out, &cap, &x);
        }
    for (int p = 0; p < np && !rc; p++)
        for (int i = 0; i < n && !rc; i++) {
            size_t k = (size_t)n * n + (size_t)p * n + i;
            if (first[k] < 0)
                continue;
            struct lk_fab_conflict x = {LK_FAB_PIN, a->pins[p].a, a->pins[p].b, i,
                                        p,          first[k],     depth[k]};
            rc = push_conflict(out, &cap, &x);
        }
    out->samples = m->solved;
done:
    if (rc)
        lk_fab_collisions_release(out);
    free(first);
    free(depth);
    free_wparts(w);
    return rc;
}
