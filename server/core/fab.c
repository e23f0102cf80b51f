/*
 * Fabrication geometry (include/lk/fab.h): part shapes, collisions over the motion
 * cycle, depth layers, part outlines as polygons with holes, triangulation and sheet
 * layout. Pure geometry: no I/O, no allocation that outlives a call except the documented
 * outputs.
 */
#include <assert.h>
#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "lk/fab.h"
#include "lk/shape.h"

#define PI 3.14159265358979323846

/* ---------------------------------------------------------------- small geometry */

static double dot2(const double a[2], const double b[2])
{
    return a[0] * b[0] + a[1] * b[1];
}

static double cross2(double ax, double ay, double bx, double by)
{
    return ax * by - ay * bx;
}

/* Nearest point of segment a-b to p, and the distance. */
static double point_seg(const double p[2], const double a[2], const double b[2], double near[2])
{
    double d[2] = {b[0] - a[0], b[1] - a[1]}, w[2] = {p[0] - a[0], p[1] - a[1]};
    double l2 = dot2(d, d), t = l2 > 0 ? dot2(w, d) / l2 : 0;
    t = t < 0 ? 0 : t > 1 ? 1 : t;
    double q[2] = {a[0] + t * d[0], a[1] + t * d[1]};
    if (near) {
        near[0] = q[0];
        near[1] = q[1];
    }
    return hypot(p[0] - q[0], p[1] - q[1]);
}

static int seg_cross(const double a[2], const double b[2], const double c[2], const double d[2])
{
    double d1 = cross2(b[0] - a[0], b[1] - a[1], c[0] - a[0], c[1] - a[1]);
    double d2 = cross2(b[0] - a[0], b[1] - a[1], d[0] - a[0], d[1] - a[1]);
    double d3 = cross2(d[0] - c[0], d[1] - c[1], a[0] - c[0], a[1] - c[1]);
    double d4 = cross2(d[0] - c[0], d[1] - c[1], b[0] - c[0], b[1] - c[1]);
    return ((d1 > 0 && d2 < 0) || (d1 < 0 && d2 > 0)) &&
           ((d3 > 0 && d4 < 0) || (d3 < 0 && d4 > 0));
}

static double seg_seg(const double a[2], const double b[2], const double c[2],
                      const double d[2])
{
    if (seg_cross(a, b, c, d))
        return 0;
    double m = point_seg(a, c, d, NULL);
    m = fmin(m, point_seg(b, c, d, NULL));
    m = fmin(m, point_seg(c, a, b, NULL));
    return fmin(m, point_seg(d, a, b, NULL));
}

/* Crossing-number test: is p inside polygon `pts` (n points)? */
static int point_in_poly(const double p[2], const double *pts, int n)
{
    int in = 0;
    for (int i = 0, j = n - 1; i < n; j = i++) {
        const double *a = pts + 2 * i, *b = pts + 2 * j;
        if ((a[1] > p[1]) != (b[1] > p[1]) &&
            p[0] < (b[0] - a[0]) * (p[1] - a[1]) / (b[1] - a[1]) + a[0])
            in = !in;
    }
    return in;
}

/* Signed distance from segment a-b to a polygon: negative (-1) when it reaches inside. */
static double seg_poly(const double a[2], const double b[2], const double *pts, int n)
{
    if (point_in_poly(a, pts, n) || point_in_poly(b, pts, n))
        return -1;
    double m = INFINITY;
    for (int i = 0, j = n - 1; i < n; j = i++)
        m = fmin(m, seg_seg(a, b, pts + 2 * j, pts + 2 * i));
    return m > 0 ? m : -1;
}

static void xform(const double s[3], const double q[2], double out[2])
{
    double c = cos(s[0]), sn = sin(s[0]);
    double u = q[0], v = q[1];
    out[0] = c * u - sn * v + s[1];
    out[1] = sn * u + c * v + s[2];
}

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
    if (p->n_caps == *cap) {
        int nc = *cap ? 2 * *cap : 8;
        struct lk_fab_capsule *c = realloc(p->caps, (size_t)nc * sizeof *c);
        if (!c)
            return LK_ENOMEM;
        p->caps = c;
        *cap = nc;
    }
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
        double area = 0;
        for (int i = 0, j = c->n_outline - 1; i < c->n_outline; j = i++)
            area += cross2(c->outline[2 * j], c->outline[2 * j + 1], c->outline[2 * i],
                           c->outline[2 * i + 1]);
        for (int i = 0; i < c->n_outline; i++) { /* counter-clockwise */
            int k = area >= 0 ? i : c->n_outline - 1 - i;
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
        int joined[2] = {!c->has_segment, !c->has_segment};
        for (;;) {
            int e = -1;
            double bd = INFINITY, bn[2] = {0, 0};
            for (int k = 0; k < 2; k++) {
                double nr[2] = {0, 0}, d;
                if (joined[k])
                    continue;
                d = to_structure(p, n_bars, c->segment[k], nr);
                if (d < bd) {
                    bd = d;
                    e = k;
                    bn[0] = nr[0];
                    bn[1] = nr[1];
                }
            }
            if (e < 0)
                break;
            joined[e] = 1;
            if (bd > eps) {
                if ((rc = add_cap(p, &cap, bn, c->segment[e], rbar)))
                    return rc;
                n_bars++;
            }
        }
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
    if (n_bars == 0 && p->n_outline < 3 && nh > 0) {
        if ((rc = add_cap(p, &cap, p->holes, p->holes, rbar))) { /* seed: the first pin */
            free(done);
            return rc;
        }
        n_bars = 1;
        done[0] = 1;
    }
    for (;;) {
        int best = -1;
        double bd = INFINITY, bn[2] = {0, 0};
        for (int h = 0; h < nh; h++) {
            if (done[h])
                continue;
            double nr[2] = {0, 0}, d = to_structure(p, n_bars, p->holes + 2 * h, nr);
            if (d < bd) {
                bd = d;
                best = h;
                bn[0] = nr[0];
                bn[1] = nr[1];
            }
        }
        if (best < 0)
            break;
        done[best] = 1;
        if (bd > eps) {
            /* Insert before the discs so that bars stay first. */
            if ((rc = add_cap(p, &cap, bn, p->holes + 2 * best, rbar))) {
                free(done);
                return rc;
            }
            n_bars++;
        }
    }
    free(done);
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
    if (c->n == *cap) {
        int nc = *cap ? 2 * *cap : 32;
        struct lk_fab_conflict *it = realloc(c->items, (size_t)nc * sizeof *it);
        if (!it)
            return LK_ENOMEM;
        c->items = it;
        *cap = nc;
    }
    c->items[c->n++] = *x;
    return 0;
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
            for (int j = i + 1; j < n; j++) {
                double d = wpart_overlap(&w[i], &w[j]);
                if (d > eps) {
                    size_t k = (size_t)i * n + j;
                    if (first[k] < 0)
                        first[k] = s;
                    depth[k] = fmax(depth[k], d);
                }
            }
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
                double d = wpart_disc(&w[i], c, f->pin_radius);
                if (d > eps) {
                    size_t k = (size_t)n * n + (size_t)p * n + i;
                    if (first[k] < 0)
                        first[k] = s;
                    depth[k] = fmax(depth[k], d);
                }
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

/* ---------------------------------------------------------------- layers */

void lk_fab_layers_release(struct lk_fab_layers *l)
{
    if (!l)
        return;
    free(l->layer);
    free(l->unresolved);
    memset(l, 0, sizeof *l);
}

#define MAX_K 64

struct search {
    int n, K;
    const unsigned char *adj; /* n x n */
    int n_tri;
    const int (*tri)[3];  /* a, b, c: c not strictly between a and b */
    const int *tri_start; /* per variable: offsets into tri_of */
    const int *tri_of;
    const int *deg; /* overlap neighbours plus triples, per variable */
    int *val;       /* -1 unassigned */
    uint64_t *dom;  /* (n + 1) levels x n */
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
        for (int k = s->tri_start[best]; k < s->tri_start[best + 1] && ok; k++) {
            const int *t = s->tri[s->tri_of[k]];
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
                int a = s->val[t[0]], b = s->val[t[1]], c = s->val[t[2]];
                int lo = a < b ? a : b, hi = a < b ? b : a;
                ok = !(lo < c && c < hi);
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

/* Violations of an assignment (all constraints), and optionally which. */
static int count_violations(const struct lk_fab_collisions *c, const int *val, char *which)
{
    int v = 0;
    for (int k = 0; k < c->n; k++) {
        const struct lk_fab_conflict *x = &c->items[k];
        int bad;
        if (x->kind == LK_FAB_OVERLAP) {
            bad = val[x->a] == val[x->b];
        } else {
            int lo = val[x->a] < val[x->b] ? val[x->a] : val[x->b];
            int hi = val[x->a] < val[x->b] ? val[x->b] : val[x->a];
            bad = lo < val[x->c] && val[x->c] < hi;
        }
        if (which)
            which[k] = (char)bad;
        v += bad;
    }
    return v;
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

/* Cost of the conflicts that involve variable v (overlaps weigh more than pins). */
#define W_OVERLAP 1000

static long local_cost(const struct lk_fab_collisions *c, const int *inc, const int *inc_start,
                       int v, const int *val)
{
    long cost = 0;
    for (int k = inc_start[v]; k < inc_start[v + 1]; k++) {
        const struct lk_fab_conflict *x = &c->items[inc[k]];
        if (x->kind == LK_FAB_OVERLAP) {
            cost += val[x->a] == val[x->b] ? W_OVERLAP : 0;
        } else {
            int lo = val[x->a] < val[x->b] ? val[x->a] : val[x->b];
            int hi = val[x->a] < val[x->b] ? val[x->b] : val[x->a];
            cost += lo < val[x->c] && val[x->c] < hi;
        }
    }
    return cost;
}

static long total_cost(const struct lk_fab_collisions *c, const int *val)
{
    long cost = 0;
    for (int k = 0; k < c->n; k++) {
        const struct lk_fab_conflict *x = &c->items[k];
        if (x->kind == LK_FAB_OVERLAP) {
            cost += val[x->a] == val[x->b] ? W_OVERLAP : 0;
        } else {
            int lo = val[x->a] < val[x->b] ? val[x->a] : val[x->b];
            int hi = val[x->a] < val[x->b] ? val[x->b] : val[x->a];
            cost += lo < val[x->c] && val[x->c] < hi;
        }
    }
    return cost;
}

/*
 * Local search (fixed seed) for the cheapest assignment with K layers: overlaps weigh
 * W_OVERLAP, pins crossed 1, so that what is left are pins, which need no shared layer.
 * `val` holds the start and receives the best found; returns its cost.
 */
static long min_violations(const struct lk_fab_collisions *c, const int *inc,
                           const int *inc_start, int n, int K, int *val)
{
    int *cur = malloc((size_t)n * sizeof *cur);
    if (!cur)
        return total_cost(c, val);
    uint64_t rng = 0x9E3779B97F4A7C15u;
    memcpy(cur, val, (size_t)n * sizeof *cur);
    long best = total_cost(c, val), now = best;
    for (int it = 0; it < 200 * n + 2000 && best > 0; it++) {
        rng ^= rng << 13;
        rng ^= rng >> 7;
        rng ^= rng << 17;
        int v = (int)(rng % (uint64_t)n), keep = cur[v];
        long base = local_cost(c, inc, inc_start, v, cur), bv = base;
        int bl = keep;
        for (int L = 0; L < K; L++) {
            if (L == keep)
                continue;
            cur[v] = L;
            long x = local_cost(c, inc, inc_start, v, cur);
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

int lk_fab_assign_layers(const struct lk_fab_collisions *c, int n_comps, long node_limit,
                         struct lk_fab_layers *out)
{
    memset(out, 0, sizeof *out);
    int n = n_comps, rc = 0;
    if (n <= 0)
        return 0;
    if (node_limit <= 0)
        node_limit = 2000000;
    unsigned char *adj = calloc((size_t)n * n, 1);
    int(*tri)[3] = malloc(((size_t)c->n + 1) * sizeof *tri);
    int *tri_start = calloc((size_t)n + 2, sizeof *tri_start);
    int *tri_of = malloc(((size_t)3 * c->n + 1) * sizeof *tri_of);
    int *val = malloc((size_t)n * sizeof *val), *best = malloc((size_t)n * sizeof *best);
    int Kmax = n < MAX_K ? n : MAX_K;
    uint64_t *dom = malloc(((size_t)n + 2) * n * sizeof *dom);
    out->layer = calloc((size_t)n, sizeof *out->layer);
    if (!adj || !tri || !tri_start || !tri_of || !val || !best || !dom || !out->layer) {
        rc = LK_ENOMEM;
        goto done;
    }
    out->n_comps = n;
    int n_tri = 0;
    for (int k = 0; k < c->n; k++) {
        const struct lk_fab_conflict *x = &c->items[k];
        if (x->kind == LK_FAB_OVERLAP) {
            adj[(size_t)x->a * n + x->b] = adj[(size_t)x->b * n + x->a] = 1;
        } else {
            tri[n_tri][0] = x->a;
            tri[n_tri][1] = x->b;
            tri[n_tri][2] = x->c;
            n_tri++;
        }
    }
    for (int t = 0; t < n_tri; t++)
        for (int e = 0; e < 3; e++)
            tri_start[tri[t][e] + 1]++;
    for (int v = 0; v < n; v++)
        tri_start[v + 1] += tri_start[v];
    {
        int *fill = calloc((size_t)n + 1, sizeof *fill);
        if (!fill) {
            rc = LK_ENOMEM;
            goto done;
        }
        for (int t = 0; t < n_tri; t++)
            for (int e = 0; e < 3; e++) {
                int v = tri[t][e];
                tri_of[tri_start[v] + fill[v]++] = t;
            }
        free(fill);
    }
    for (int v = 0; v < n; v++) { /* `best` holds the degrees */
        best[v] = tri_start[v + 1] - tri_start[v];
        for (int u = 0; u < n; u++)
            best[v] += adj[(size_t)v * n + u];
    }
    /* Lower bound: a greedy clique of the overlap graph, grown from every vertex. */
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
    out->lower_bound = lb;
    int proven = 1, found = 0;
    for (int K = lb; K <= Kmax && !found; K++) {
        struct search s = {n,    K,   adj, n_tri, (const int(*)[3])tri, tri_start, tri_of,
                           best, val, dom, 0,     node_limit,           0};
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
    if (!found) {
        /* No conflict-free stack: the fewest conflicts a local search finds, with the
         * fewest layers that reach that. */
        int *inc_start = calloc((size_t)n + 2, sizeof *inc_start);
        int *inc = malloc(((size_t)3 * c->n + 1) * sizeof *inc);
        int *fill = calloc((size_t)n + 1, sizeof *fill);
        char *which = calloc((size_t)c->n + 1, 1);
        if (!inc_start || !inc || !fill || !which) {
            free(inc_start);
            free(inc);
            free(fill);
            free(which);
            rc = LK_ENOMEM;
            goto done;
        }
        for (int pass = 0; pass < 2; pass++)
            for (int k = 0; k < c->n; k++) {
                const struct lk_fab_conflict *x = &c->items[k];
                int vs[3] = {x->a, x->b, x->kind == LK_FAB_PIN ? x->c : -1};
                for (int e = 0; e < 3; e++) {
                    if (vs[e] < 0)
                        continue;
                    if (pass == 0)
                        inc_start[vs[e] + 1]++;
                    else
                        inc[inc_start[vs[e]] + fill[vs[e]]++] = k;
                }
                if (pass == 0 && k == c->n - 1)
                    for (int v = 0; v < n; v++)
                        inc_start[v + 1] += inc_start[v];
            }
        long best_cost = -1;
        for (int K = lb; K <= Kmax; K++) {
            for (int v = 0; v < n; v++)
                val[v] = v % K;
            long cost = min_violations(c, inc, inc_start, n, K, val);
            if (best_cost < 0 || cost < best_cost) {
                best_cost = cost;
                memcpy(out->layer, val, (size_t)n * sizeof *val);
            }
        }
        int nv = count_violations(c, out->layer, which);
        out->unresolved = malloc(((size_t)nv + 1) * sizeof *out->unresolved);
        if (!out->unresolved) {
            free(inc_start);
            free(inc);
            free(fill);
            free(which);
            rc = LK_ENOMEM;
            goto done;
        }
        for (int k = 0; k < c->n; k++)
            if (which[k])
                out->unresolved[out->n_unresolved++] = c->items[k];
        free(inc_start);
        free(inc);
        free(fill);
        free(which);
        out->exact = 0;
    }
    out->n_layers = compact(out->layer, n);
done:
    if (rc)
        lk_fab_layers_release(out);
    free(adj);
    free(tri);
    free(tri_start);
    free(tri_of);
    free(val);
    free(best);
    free(dom);
    return rc;
}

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

static double loop_area(const double *v, int n)
{
    double s = 0;
    for (int i = 0, j = n - 1; i < n; j = i++)
        s += cross2(v[2 * j], v[2 * j + 1], v[2 * i], v[2 * i + 1]);
    return 0.5 * s;
}

static int add_loop(struct lk_fab_shape *s, int *cap, const double *v, int n, int hole, int pin)
{
    if (s->n_loops == *cap) {
        int nc = *cap ? 2 * *cap : 8;
        struct lk_fab_loop *l = realloc(s->loops, (size_t)nc * sizeof *l);
        if (!l)
            return LK_ENOMEM;
        s->loops = l;
        *cap = nc;
    }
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

/* ---------------------------------------------------------------- triangulation */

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
    if (e->n_tris == e->cap_tris) {
        int nc = e->cap_tris ? 2 * e->cap_tris : 256;
        int *t = realloc(e->tris, (size_t)nc * 3 * sizeof *t);
        if (!t) {
            e->failed = 1;
            return;
        }
        e->tris = t;
        e->cap_tris = nc;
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

/* ---------------------------------------------------------------- layout */

struct lay_item {
    int idx;
    double w, h;
};

static int cmp_height(const void *a, const void *b)
{
    const struct lay_item *x = a, *y = b;
    if (x->h != y->h)
        return x->h < y->h ? 1 : -1;
    return x->idx - y->idx;
}

int lk_fab_layout(const struct lk_fab_shape *shapes, int n, double w, double h, double gap,
                  struct lk_fab_place *place, struct lk_error *err)
{
    struct lay_item *it = malloc(((size_t)n + 1) * sizeof *it);
    double *lo = malloc(((size_t)n + 1) * 2 * sizeof *lo);
    if (!it || !lo) {
        free(it);
        free(lo);
        return lk_error_set(err, LK_ENOMEM, -1, NULL, "out of memory");
    }
    for (int i = 0; i < n; i++) {
        /* The turn (1 degree steps) with the smallest box, lying flat (wider than tall). */
        double best = INFINITY;
        for (int k = 0; k < 180; k++) {
            double ang = PI * k / 180, c = cos(ang), s = sin(ang);
            double b[4] = {INFINITY, INFINITY, -INFINITY, -INFINITY};
            for (int l = 0; l < shapes[i].n_loops; l++)
                for (int q = 0; q < shapes[i].loops[l].n; q++) {
                    const double *p = shapes[i].loops[l].pts + 2 * q;
                    double x = c * p[0] - s * p[1], y = s * p[0] + c * p[1];
                    b[0] = fmin(b[0], x);
                    b[1] = fmin(b[1], y);
                    b[2] = fmax(b[2], x);
                    b[3] = fmax(b[3], y);
                }
            double bw = b[2] - b[0], bh = b[3] - b[1];
            double score = bw * bh * (bw >= bh ? 1 : 1 + 1e-9);
            if (score < best * (1 - 1e-9)) {
                best = score;
                place[i].angle = ang;
                it[i].w = bw;
                it[i].h = bh;
                lo[2 * i] = b[0];
                lo[2 * i + 1] = b[1];
            }
        }
        if (it[i].h > it[i].w) { /* lie flat: a quarter turn more */
            double c = 0, s = 1, b[4] = {INFINITY, INFINITY, -INFINITY, -INFINITY};
            place[i].angle += PI / 2;
            c = cos(place[i].angle);
            s = sin(place[i].angle);
            for (int l = 0; l < shapes[i].n_loops; l++)
                for (int q = 0; q < shapes[i].loops[l].n; q++) {
                    const double *p = shapes[i].loops[l].pts + 2 * q;
                    double x = c * p[0] - s * p[1], y = s * p[0] + c * p[1];
                    b[0] = fmin(b[0], x);
                    b[1] = fmin(b[1], y);
                    b[2] = fmax(b[2], x);
                    b[3] = fmax(b[3], y);
                }
            it[i].w = b[2] - b[0];
            it[i].h = b[3] - b[1];
            lo[2 * i] = b[0];
            lo[2 * i + 1] = b[1];
        }
        it[i].idx = i;
        if (it[i].w + 2 * gap > w || it[i].h + 2 * gap > h) {
            double pw = it[i].w, ph = it[i].h;
            free(it);
            free(lo);
            return lk_error_set(err, LK_ERANGE, i, NULL,
                                "part %d (%.1f x %.1f) does not fit on a %.1f x %.1f sheet", i,
                                pw, ph, w, h);
        }
    }
    qsort(it, (size_t)n, sizeof *it, cmp_height);
    int sheet = 0;
    double x = gap, y = gap, shelf = 0;
    for (int k = 0; k < n; k++) {
        int i = it[k].idx;
        if (x + it[k].w + gap > w) {
            x = gap;
            y += shelf + gap;
            shelf = 0;
        }
        if (y + it[k].h + gap > h) {
            sheet++;
            x = gap;
            y = gap;
            shelf = 0;
        }
        place[i].sheet = sheet;
        place[i].dx = x - lo[2 * i];
        place[i].dy = y - lo[2 * i + 1];
        x += it[k].w + gap;
        shelf = fmax(shelf, it[k].h);
    }
    free(it);
    free(lo);
    return n > 0 ? sheet + 1 : 0;
}
