/*
 * Spline-shaped links (include/lk/shape.h): which components are links, the order of
 * their pins along the curve, the cubic Hermite spans and their polylines, the tangent
 * change at shared pins over a motion, and its minimisation. Pure math: no I/O.
 *
 * The cost of one joint depends on the tangents only through d, the difference of its
 * two sides' local tangent angles (plus pi for a curve's first point), and summed over
 * the samples it is a sinusoid in d: sum_t (1 + cos(dalpha_t + d)) = N + Re(e^{id} Z)
 * with Z = sum_t e^{i dalpha_t}, dalpha_t the relative rotation of the two components.
 * So the motion enters through one complex number per joint, computed once, and the
 * optimisation is an exact damped Newton method on a handful of angles per group.
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "core/internal.h"
#include "lk/shape.h"

#define PI 3.14159265358979323846

/* ---------------------------------------------------------------- shape sets */

int lk_shape_init(struct lk_shape *s, const struct lk_assembly *a)
{
    memset(s, 0, sizeof *s);
    s->link = malloc(((size_t)a->n_comps + 1) * sizeof *s->link);
    if (!s->link)
        return LK_ENOMEM;
    s->n_comps = a->n_comps;
    for (int i = 0; i < a->n_comps; i++)
        s->link[i] = -1;
    return 0;
}

static void link_free(struct lk_shape_link *l)
{
    free(l->pts);
    free(l->pin);
    free(l->theta);
    memset(l, 0, sizeof *l);
}

void lk_shape_release(struct lk_shape *s)
{
    if (!s)
        return;
    for (int i = 0; i < s->n_links; i++)
        link_free(&s->links[i]);
    free(s->links);
    free(s->link);
    memset(s, 0, sizeof *s);
}

/* The local point of pin `k` on component `comp`, or NULL when the pin is not on it. */
static const double *pin_point(const struct lk_assembly *a, int k, int comp)
{
    if (a->pins[k].a == comp)
        return a->pins[k].qa;
    if (a->pins[k].b == comp)
        return a->pins[k].qb;
    return NULL;
}

/* Distinct pin points of `comp`: the first pin (file order) at each, into `pins` (at
 * most `max`). Returns the count, which may exceed `max` (only `max` written). */
static int distinct_pins(const struct lk_assembly *a, int comp, double eps, int *pins,
                         int max)
{
    int n = 0;
    for (int k = 0; k < a->n_pins; k++) {
        for (int side = 0; side < 2; side++) {
            if ((side ? a->pins[k].b : a->pins[k].a) != comp)
                continue;
            const double *q = side ? a->pins[k].qb : a->pins[k].qa;
            int dup = 0;
            for (int j = 0; j < n && j < max && !dup; j++) {
                const double *p = pin_point(a, pins[j], comp);
                dup = hypot(p[0] - q[0], p[1] - q[1]) < eps;
            }
            if (dup)
                continue;
            if (n < max)
                pins[n] = k;
            n++;
        }
    }
    return n;
}

int lk_shape_eligible(const struct lk_assembly *a, int comp)
{
    if (comp < 0 || comp >= a->n_comps || a->comps[comp].n_outline >= 3)
        return 0;
    int pins[2];
    return distinct_pins(a, comp, 1e-9 * lk_assembly_length(a), pins, 2) >= 2;
}

/* ---------------------------------------------------------------- pin order */

#define EXACT_MAX 12

/* Shortest open path through the n points with distances `d` (n x n) by dynamic
 * programming over subsets, best[mask][last], into `path`. 0 or LK_ENOMEM. */
static int exact_path(const double *d, int n, int *path)
{
    size_t states = ((size_t)1 << n) * n;
    double *best = malloc(states * sizeof *best);
    signed char *from = malloc(states);
    if (!best || !from) {
        free(best);
        free(from);
        return LK_ENOMEM;
    }
    for (size_t k = 0; k < states; k++)
        best[k] = INFINITY;
    for (int i = 0; i < n; i++) {
        best[((size_t)1 << i) * n + i] = 0;
        from[((size_t)1 << i) * n + i] = -1;
    }
    for (size_t mask = 1; mask < ((size_t)1 << n); mask++)
        for (int last = 0; last < n; last++) {
            double b = best[mask * n + last];
            if (!(mask >> last & 1) || b == INFINITY)
                continue;
            for (int nx = 0; nx < n; nx++) {
                if (mask >> nx & 1)
                    continue;
                size_t m2 = mask | ((size_t)1 << nx);
                double c = b + d[last * n + nx];
                if (c < best[m2 * n + nx] - 1e-12 * c) {
                    best[m2 * n + nx] = c;
                    from[m2 * n + nx] = (signed char)last;
                }
            }
        }
    size_t full = ((size_t)1 << n) - 1;
    int last = 0;
    for (int i = 1; i < n; i++)
        if (best[full * n + i] < best[full * n + last] - 1e-12 * best[full * n + last])
            last = i;
    size_t mask = full;
    for (int k = n - 1; k >= 0; k--) {
        path[k] = last;
        int prev = from[mask * n + last];
        mask &= ~((size_t)1 << last);
        last = prev;
    }
    free(best);
    free(from);
    return 0;
}

/* The same by nearest neighbour from every start, the shortest winning. 0 or
 * LK_ENOMEM. */
static int greedy_path(const double *d, int n, int *path)
{
    double bestlen = INFINITY;
    int *cur = malloc((size_t)n * sizeof *cur);
    char *used = malloc((size_t)n);
    if (!cur || !used) {
        free(cur);
        free(used);
        return LK_ENOMEM;
    }
    for (int s0 = 0; s0 < n; s0++) {
        memset(used, 0, (size_t)n);
        cur[0] = s0;
        used[s0] = 1;
        double len = 0;
        for (int k = 1; k < n; k++) {
            int bj = -1;
            for (int j = 0; j < n; j++)
                if (!used[j] && (bj < 0 || d[cur[k - 1] * n + j] < d[cur[k - 1] * n + bj]))
                    bj = j;
            cur[k] = bj;
            used[bj] = 1;
            len += d[cur[k - 1] * n + bj];
        }
        if (len < bestlen) {
            bestlen = len;
            memcpy(path, cur, (size_t)n * sizeof *cur);
        }
    }
    free(cur);
    free(used);
    return 0;
}

int lk_shape_order(const struct lk_assembly *a, int comp, int *pins, int max)
{
    if (comp < 0 || comp >= a->n_comps)
        return LK_EINVAL;
    double eps = 1e-9 * lk_assembly_length(a);
    int n = distinct_pins(a, comp, eps, pins, max);
    if (n > max)
        return LK_ERANGE;
    if (n < 3)
        goto orient;
    double *d = malloc((size_t)n * n * sizeof *d);
    int *path = malloc((size_t)n * sizeof *path);
    int rc = d && path ? 0 : LK_ENOMEM;
    for (int i = 0; !rc && i < n; i++)
        for (int j = 0; j < n; j++) {
            const double *p = pin_point(a, pins[i], comp),
                         *q = pin_point(a, pins[j], comp);
            d[i * n + j] = hypot(p[0] - q[0], p[1] - q[1]);
        }
    if (!rc)
        rc = n <= EXACT_MAX ? exact_path(d, n, path) : greedy_path(d, n, path);
    if (!rc) {
        for (int k = 0; k < n; k++) /* reuse d's storage for the reordered pins */
            ((int *)d)[k] = pins[path[k]];
        memcpy(pins, d, (size_t)n * sizeof *pins);
    }
    free(d);
    free(path);
    if (rc)
        return rc;
orient:
    /* Run along the segment when there is one, else from the lower pin index. */
    if (n >= 2) {
        const struct lk_component *c = &a->comps[comp];
        const double *p0 = pin_point(a, pins[0], comp),
                     *p1 = pin_point(a, pins[n - 1], comp);
        double dir[2] = {c->segment[1][0] - c->segment[0][0],
                         c->segment[1][1] - c->segment[0][1]};
        double s0 = dir[0] * p0[0] + dir[1] * p0[1], s1 = dir[0] * p1[0] + dir[1] * p1[1];
        int flip = c->has_segment && hypot(dir[0], dir[1]) > eps && fabs(s1 - s0) > eps
                       ? s1 < s0
                       : pins[n - 1] < pins[0];
        for (int i = 0; flip && i < n / 2; i++) {
            int t = pins[i];
            pins[i] = pins[n - 1 - i];
            pins[n - 1 - i] = t;
        }
    }
    return n;
}

/* ---------------------------------------------------------------- links */

void lk_shape_straighten(struct lk_shape_link *l)
{
    for (int i = 0; i < l->n; i++) {
        double u[2] = {0, 0};
        for (int side = 0; side < 2; side++) {
            int j = side ? i + 1 : i - 1;
            if (j < 0 || j >= l->n)
                continue;
            const double *p = l->pts + 2 * (side ? i : j),
                         *q = l->pts + 2 * (side ? j : i);
            double dx = q[0] - p[0], dy = q[1] - p[1], len = hypot(dx, dy);
            if (len > 0) {
                u[0] += dx / len;
                u[1] += dy / len;
            }
        }
        if (hypot(u[0], u[1]) < 1e-12) { /* folds back on itself: the incoming chord */
            const double *p = l->pts + 2 * (i - 1), *q = l->pts + 2 * i;
            u[0] = q[0] - p[0];
            u[1] = q[1] - p[1];
        }
        l->theta[i] = atan2(u[1], u[0]);
    }
}

int lk_shape_set(struct lk_shape *s, const struct lk_assembly *a, int comp,
                 const int *pins, int n, const double *theta, double tension)
{
    if (comp < 0 || comp >= s->n_comps || comp >= a->n_comps || n < 2 ||
        n > LK_SHAPE_MAX_POINTS || !(tension >= 0) || !isfinite(tension))
        return LK_EINVAL;
    double eps = 1e-9 * lk_assembly_length(a);
    for (int i = 0; i < n; i++) {
        if (pins[i] < 0 || pins[i] >= a->n_pins || !pin_point(a, pins[i], comp))
            return LK_EINVAL;
        if (theta && !isfinite(theta[i]))
            return LK_EINVAL;
        const double *p = pin_point(a, pins[i], comp);
        for (int j = 0; j < i; j++) {
            const double *q = pin_point(a, pins[j], comp);
            if (hypot(p[0] - q[0], p[1] - q[1]) < eps)
                return LK_EINVAL;
        }
    }
    struct lk_shape_link l = {comp, n, NULL, NULL, NULL, tension};
    l.pts = malloc((size_t)n * 2 * sizeof *l.pts);
    l.pin = malloc((size_t)n * sizeof *l.pin);
    l.theta = malloc((size_t)n * sizeof *l.theta);
    if (!l.pts || !l.pin || !l.theta) {
        link_free(&l);
        return LK_ENOMEM;
    }
    for (int i = 0; i < n; i++) {
        const double *p = pin_point(a, pins[i], comp);
        l.pts[2 * i] = p[0];
        l.pts[2 * i + 1] = p[1];
        l.pin[i] = pins[i];
    }
    if (theta)
        memcpy(l.theta, theta, (size_t)n * sizeof *theta);
    else
        lk_shape_straighten(&l);
    int at = s->link[comp];
    if (at < 0) {
        struct lk_shape_link *nl =
            realloc(s->links, ((size_t)s->n_links + 1) * sizeof *nl);
        if (!nl) {
            link_free(&l);
            return LK_ENOMEM;
        }
        s->links = nl;
        at = s->n_links++;
        s->link[comp] = at;
    } else {
        link_free(&s->links[at]);
    }
    s->links[at] = l;
    return 0;
}

int lk_shape_all(struct lk_shape *s, const struct lk_assembly *a, double tension)
{
    int pins[LK_SHAPE_MAX_POINTS];
    for (int c = 0; c < a->n_comps; c++) {
        if (s->link[c] >= 0 || !lk_shape_eligible(a, c))
            continue;
        int n = lk_shape_order(a, c, pins, LK_SHAPE_MAX_POINTS);
        if (n == LK_ERANGE)
            continue; /* too many pins for one curve: stays straight */
        if (n < 0)
            return n;
        int rc = lk_shape_set(s, a, c, pins, n, NULL, tension);
        if (rc)
            return rc;
    }
    return 0;
}

/* ---------------------------------------------------------------- curves */

/* Ends and end derivatives of span `span`. */
static void span_hermite(const struct lk_shape_link *l, int span, double p0[2],
                         double p1[2], double m0[2], double m1[2])
{
    const double *a = l->pts + 2 * span, *b = l->pts + 2 * (span + 1);
    double len = hypot(b[0] - a[0], b[1] - a[1]) * l->tension;
    p0[0] = a[0];
    p0[1] = a[1];
    p1[0] = b[0];
    p1[1] = b[1];
    m0[0] = len * cos(l->theta[span]);
    m0[1] = len * sin(l->theta[span]);
    m1[0] = len * cos(l->theta[span + 1]);
    m1[1] = len * sin(l->theta[span + 1]);
}

void lk_shape_bezier(const struct lk_shape_link *l, int span, double c[4][2])
{
    double p0[2], p1[2], m0[2], m1[2];
    span_hermite(l, span, p0, p1, m0, m1);
    for (int k = 0; k < 2; k++) {
        c[0][k] = p0[k];
        c[1][k] = p0[k] + m0[k] / 3;
        c[2][k] = p1[k] - m1[k] / 3;
        c[3][k] = p1[k];
    }
}

void lk_shape_eval(const struct lk_shape_link *l, int span, double t, double p[2],
                   double dp[2])
{
    double p0[2], p1[2], m0[2], m1[2];
    span_hermite(l, span, p0, p1, m0, m1);
    double t2 = t * t, t3 = t2 * t;
    double h00 = 2 * t3 - 3 * t2 + 1, h10 = t3 - 2 * t2 + t, h01 = -2 * t3 + 3 * t2,
           h11 = t3 - t2;
    for (int k = 0; k < 2; k++)
        p[k] = h00 * p0[k] + h10 * m0[k] + h01 * p1[k] + h11 * m1[k];
    if (dp) {
        double d00 = 6 * t2 - 6 * t, d10 = 3 * t2 - 4 * t + 1, d01 = -6 * t2 + 6 * t,
               d11 = 3 * t2 - 2 * t;
        for (int k = 0; k < 2; k++)
            dp[k] = d00 * p0[k] + d10 * m0[k] + d01 * p1[k] + d11 * m1[k];
    }
}

#define FINE 512

/* Distance from p to the segment a-b. */
static double seg_dist(const double p[2], const double a[2], const double b[2])
{
    double dx = b[0] - a[0], dy = b[1] - a[1], l2 = dx * dx + dy * dy;
    double t = l2 > 0 ? ((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / l2 : 0;
    t = t < 0 ? 0 : t > 1 ? 1 : t;
    return hypot(p[0] - a[0] - t * dx, p[1] - a[1] - t * dy);
}

int lk_shape_polyline(const struct lk_shape_link *l, double tol, double **out)
{
    if (!(tol > 0)) {
        double len = 0;
        for (int s = 0; s + 1 < l->n; s++)
            len += hypot(l->pts[2 * s + 2] - l->pts[2 * s],
                         l->pts[2 * s + 3] - l->pts[2 * s + 1]);
        tol = 1e-3 * len;
    }
    double *fine = malloc((FINE + 1) * 2 * sizeof *fine);
    size_t cap = 64, k = 0;
    double *pts = malloc(cap * 2 * sizeof *pts);
    if (!fine || !pts) {
        free(fine);
        free(pts);
        return LK_ENOMEM;
    }
    pts[k * 2] = l->pts[0];
    pts[k * 2 + 1] = l->pts[1];
    k++;
    for (int s = 0; s + 1 < l->n; s++) {
        for (int j = 0; j <= FINE; j++)
            lk_shape_eval(l, s, (double)j / FINE, fine + 2 * j, NULL);
        fine[0] = l->pts[2 * s]; /* exactly through the pins */
        fine[1] = l->pts[2 * s + 1];
        fine[2 * FINE] = l->pts[2 * s + 2];
        fine[2 * FINE + 1] = l->pts[2 * s + 3];
        /* Greedy: the longest chord from the last point that stays within `tol`. */
        int from = 0;
        while (from < FINE) {
            int to = from + 1;
            while (to < FINE) {
                int ok = 1;
                for (int q = from + 1; q <= to && ok; q++)
                    ok = seg_dist(fine + 2 * q, fine + 2 * from, fine + 2 * (to + 1)) <=
                         tol;
                if (!ok)
                    break;
                to++;
            }
            if (k == cap) {
                double *np = realloc(pts, cap * 2 * 2 * sizeof *pts);
                if (!np) {
                    free(fine);
                    free(pts);
                    return LK_ENOMEM;
                }
                pts = np;
                cap *= 2;
            }
            pts[2 * k] = fine[2 * to];
            pts[2 * k + 1] = fine[2 * to + 1];
            k++;
            from = to;
        }
    }
    free(fine);
    *out = pts;
    return (int)k;
}

/* ---------------------------------------------------------------- joints */

/* One side of a pin on a shaped link: variable index, its offset (pi for a curve's
 * first point: the outward direction is the reverse of the tangent), inner point? */
struct side {
    int comp, var;
    double flip;
    int inner;
};

struct joint {
    struct side s[2];
    int inner; /* either side is an inner point: lines, not directions */
    double amp,
        phase; /* mean of e^{i k dalpha_t} (k = 1, or 2 for inner) as A e^{i psi} */
};

struct problem {
    int n_vars;
    int *var_link, *var_point; /* per variable */
    int *free_var;             /* tension > 0 */
    double *theta0;            /* straight tangents */
    int n_joints;
    struct joint *joints;
};

static void problem_release(struct problem *p)
{
    free(p->var_link);
    free(p->var_point);
    free(p->free_var);
    free(p->theta0);
    free(p->joints);
    memset(p, 0, sizeof *p);
}

/* The variables and joints of `s` on `a` (motion statistics not yet filled). */
static int problem_init(struct problem *p, const struct lk_shape *s,
                        const struct lk_assembly *a)
{
    memset(p, 0, sizeof *p);
    int nv = 0;
    for (int l = 0; l < s->n_links; l++)
        nv += s->links[l].n;
    p->n_vars = nv;
    p->var_link = malloc(((size_t)nv + 1) * sizeof *p->var_link);
    p->var_point = malloc(((size_t)nv + 1) * sizeof *p->var_point);
    p->free_var = malloc(((size_t)nv + 1) * sizeof *p->free_var);
    p->theta0 = malloc(((size_t)nv + 1) * sizeof *p->theta0);
    p->joints = malloc(((size_t)a->n_pins + 1) * sizeof *p->joints);
    int *first = malloc(((size_t)s->n_links + 1) * sizeof *first);
    if (!p->var_link || !p->var_point || !p->free_var || !p->theta0 || !p->joints ||
        !first) {
        free(first);
        problem_release(p);
        return LK_ENOMEM;
    }
    for (int l = 0, v = 0; l < s->n_links; l++) {
        const struct lk_shape_link *ln = &s->links[l];
        first[l] = v;
        struct lk_shape_link tmp = *ln;
        tmp.theta = p->theta0 + v;
        lk_shape_straighten(&tmp);
        for (int i = 0; i < ln->n; i++, v++) {
            p->var_link[v] = l;
            p->var_point[v] = i;
            p->free_var[v] = ln->tension > 0;
        }
    }
    double eps = 1e-9 * lk_assembly_length(a);
    for (int k = 0; k < a->n_pins; k++) {
        struct joint j;
        memset(&j, 0, sizeof j);
        int ok = 1;
        for (int side = 0; side < 2 && ok; side++) {
            int c = side ? a->pins[k].b : a->pins[k].a;
            const double *q = side ? a->pins[k].qb : a->pins[k].qa;
            int l = c >= 0 && c < s->n_comps ? s->link[c] : -1;
            ok = 0;
            if (l < 0)
                break;
            const struct lk_shape_link *ln = &s->links[l];
            for (int i = 0; i < ln->n && !ok; i++)
                if (hypot(ln->pts[2 * i] - q[0], ln->pts[2 * i + 1] - q[1]) < eps) {
                    j.s[side].comp = c;
                    j.s[side].var = first[l] + i;
                    j.s[side].flip = i == 0 ? PI : 0;
                    j.s[side].inner = i > 0 && i < ln->n - 1;
                    ok = 1;
                }
        }
        if (!ok)
            continue;
        j.inner = j.s[0].inner || j.s[1].inner;
        p->joints[p->n_joints++] = j;
    }
    free(first);
    return 0;
}

/* The relative rotation alpha_a - alpha_b of joint `j` at sample `t` of `m`. */
static double rel_angle(const struct joint *j, const struct lk_motion *m, int t)
{
    const double *st = m->states + (size_t)t * m->n_comps * 3;
    return st[3 * j->s[0].comp] - st[3 * j->s[1].comp];
}

static int check_motion(const struct lk_shape *s, const struct lk_assembly *a,
                        const struct lk_motion *m)
{
    if (!m || m->n_comps != a->n_comps || s->n_comps != a->n_comps || m->solved < 1 ||
        !m->states)
        return LK_EINVAL;
    return 0;
}

/* Motion statistics of every joint. */
static void problem_motion(struct problem *p, const struct lk_motion *m)
{
    for (int k = 0; k < p->n_joints; k++) {
        struct joint *j = &p->joints[k];
        double re = 0, im = 0, f = j->inner ? 2 : 1;
        for (int t = 0; t < m->solved; t++) {
            double d = f * rel_angle(j, m, t);
            re += cos(d);
            im += sin(d);
        }
        j->amp = hypot(re, im) / m->solved;
        j->phase = atan2(im, re);
    }
}

/* d of joint `j` for tangents `th` (all variables). */
static double joint_d(const struct joint *j, const double *th)
{
    return th[j->s[0].var] + j->s[0].flip - th[j->s[1].var] - j->s[1].flip;
}

/* Mean cost of joint `j` at d, with its first and second derivatives in d. */
static double joint_cost(const struct joint *j, double d, double *g, double *h)
{
    if (j->inner) {
        double x = 2 * d + j->phase;
        if (g)
            *g = 0.5 * j->amp * sin(x);
        if (h)
            *h = j->amp * cos(x);
        return 0.25 - 0.25 * j->amp * cos(x);
    }
    double x = d + j->phase;
    if (g)
        *g = -j->amp * sin(x);
    if (h)
        *h = -j->amp * cos(x);
    return 1 + j->amp * cos(x);
}

int lk_shape_measure(const struct lk_shape *s, const struct lk_assembly *a,
                     const struct lk_motion *m, struct lk_shape_stats *out)
{
    memset(out, 0, sizeof *out);
    int rc = check_motion(s, a, m);
    if (rc)
        return rc;
    struct problem p;
    if ((rc = problem_init(&p, s, a)))
        return rc;
    double *th = malloc(((size_t)p.n_vars + 1) * sizeof *th);
    if (!th) {
        problem_release(&p);
        return LK_ENOMEM;
    }
    for (int v = 0; v < p.n_vars; v++)
        th[v] = s->links[p.var_link[v]].theta[p.var_point[v]];
    double sum = 0, cost = 0, mx = 0;
    for (int k = 0; k < p.n_joints; k++) {
        const struct joint *j = &p.joints[k];
        double d = joint_d(j, th);
        for (int t = 0; t < m->solved; t++) {
            double x = rel_angle(j, m, t) + d, change;
            if (j->inner) {
                change = fabs(lk__wrap(2 * x)) / 2; /* between two lines: at most pi/2 */
                cost += (1 - cos(2 * x)) / 4;
            } else {
                change = fabs(lk__wrap(x - PI));
                cost += 1 + cos(x);
            }
            sum += change;
            mx = fmax(mx, change);
        }
    }
    int n = p.n_joints * m->solved;
    out->joints = p.n_joints;
    out->samples = m->solved;
    out->mean = n ? sum / n : 0;
    out->max = mx;
    out->cost = n ? cost / n : 0;
    free(th);
    problem_release(&p);
    return 0;
}

/* ---------------------------------------------------------------- optimisation */

/* Union-find root. */
static int uf_find(int *up, int x)
{
    while (up[x] != x) {
        up[x] = up[up[x]];
        x = up[x];
    }
    return x;
}

/* Cholesky of the n x n row-major `A` in place; 0, or -1 when not positive definite. */
static int cholesky(double *A, int n)
{
    for (int j = 0; j < n; j++) {
        double d = A[j * n + j];
        for (int k = 0; k < j; k++)
            d -= A[j * n + k] * A[j * n + k];
        if (!(d > 0))
            return -1;
        d = sqrt(d);
        A[j * n + j] = d;
        for (int i = j + 1; i < n; i++) {
            double v = A[i * n + j];
            for (int k = 0; k < j; k++)
                v -= A[i * n + k] * A[j * n + k];
            A[i * n + j] = v / d;
        }
    }
    return 0;
}

static void chol_solve(const double *L, int n, double *b)
{
    for (int i = 0; i < n; i++) {
        double v = b[i];
        for (int k = 0; k < i; k++)
            v -= L[i * n + k] * b[k];
        b[i] = v / L[i * n + i];
    }
    for (int i = n - 1; i >= 0; i--) {
        double v = b[i];
        for (int k = i + 1; k < n; k++)
            v -= L[k * n + i] * b[k];
        b[i] = v / L[i * n + i];
    }
}

/* One group of variables (`vars`, `nv` of them) and the joints touching it. */
struct group {
    int nv, nj;
    int *vars;   /* global variable indices */
    int *joints; /* joint indices */
    int *local;  /* global variable -> position in vars, or -1 (shared scratch) */
};

/* Objective of the group at tangents `th`, with gradient and Hessian (dense nv x nv). */
static double group_eval(const struct problem *p, const struct group *gr,
                         const double *th, double lambda, double *g, double *H)
{
    int n = gr->nv;
    if (g)
        memset(g, 0, (size_t)n * sizeof *g);
    if (H)
        memset(H, 0, (size_t)n * n * sizeof *H);
    double f = 0;
    for (int q = 0; q < gr->nj; q++) {
        const struct joint *j = &p->joints[gr->joints[q]];
        double gd, hd;
        f += joint_cost(j, joint_d(j, th), &gd, &hd);
        int ia = gr->local[j->s[0].var], ib = gr->local[j->s[1].var];
        if (g) {
            if (ia >= 0)
                g[ia] += gd;
            if (ib >= 0)
                g[ib] -= gd;
        }
        if (H) {
            if (ia >= 0)
                H[ia * n + ia] += hd;
            if (ib >= 0)
                H[ib * n + ib] += hd;
            if (ia >= 0 && ib >= 0) {
                H[ia * n + ib] -= hd;
                H[ib * n + ia] -= hd;
            }
        }
    }
    for (int i = 0; i < n; i++) {
        int v = gr->vars[i];
        double e = th[v] - p->theta0[v];
        f += lambda * (1 - cos(e));
        if (g)
            g[i] += lambda * sin(e);
        if (H)
            H[i * n + i] += lambda * cos(e);
    }
    return f;
}

/* Damped Newton on one group at regularization `lambda`; `th` updated in place. */
static int group_solve(const struct problem *p, const struct group *gr, double *th,
                       double lambda, int max_it)
{
    int n = gr->nv;
    double *g = malloc((size_t)n * sizeof *g), *H = malloc((size_t)n * n * sizeof *H);
    double *A = malloc((size_t)n * n * sizeof *A),
           *step = malloc((size_t)n * sizeof *step);
    double *save = malloc((size_t)n * sizeof *save);
    if (!g || !H || !A || !step || !save) {
        free(g);
        free(H);
        free(A);
        free(step);
        free(save);
        return LK_ENOMEM;
    }
    double mu = 0;
    double f = group_eval(p, gr, th, lambda, g, H);
    for (int it = 0; it < max_it; it++) {
        double gmax = 0;
        for (int i = 0; i < n; i++)
            gmax = fmax(gmax, fabs(g[i]));
        if (gmax < 1e-14)
            break;
        int accepted = 0;
        for (int tries = 0; tries < 60 && !accepted; tries++) {
            memcpy(A, H, (size_t)n * n * sizeof *A);
            for (int i = 0; i < n; i++)
                A[i * n + i] += mu;
            if (cholesky(A, n)) {
                mu = mu > 0 ? 10 * mu : 1e-6;
                continue;
            }
            for (int i = 0; i < n; i++)
                step[i] = -g[i];
            chol_solve(A, n, step);
            double smax = 0;
            for (int i = 0; i < n; i++)
                smax = fmax(smax, fabs(step[i]));
            if (smax > 1) /* at most one radian per step */
                for (int i = 0; i < n; i++)
                    step[i] /= smax;
            for (int i = 0; i < n; i++) {
                save[i] = th[gr->vars[i]];
                th[gr->vars[i]] += step[i];
            }
            double f2 = group_eval(p, gr, th, lambda, NULL, NULL);
            if (f2 <= f) {
                accepted = 1;
                f = f2;
                mu = mu > 1e-12 ? mu / 10 : 0;
                if (smax < 1e-15)
                    it = max_it; /* converged */
            } else {
                for (int i = 0; i < n; i++)
                    th[gr->vars[i]] = save[i];
                mu = mu > 0 ? 10 * mu : 1e-6;
            }
        }
        if (!accepted)
            break;
        f = group_eval(p, gr, th, lambda, g, H);
    }
    free(g);
    free(H);
    free(A);
    free(step);
    free(save);
    return 0;
}

int lk_shape_optimize(struct lk_shape *s, const struct lk_assembly *a,
                      const struct lk_motion *m, const struct lk_shape_options *o,
                      struct lk_shape_stats *before, struct lk_shape_stats *after)
{
    int rc = check_motion(s, a, m);
    if (rc)
        return rc;
    double reg = o && o->regularization > 0 ? o->regularization : 1e-6;
    int max_it = o && o->max_iterations > 0 ? o->max_iterations : 100;
    struct problem p;
    if ((rc = problem_init(&p, s, a)))
        return rc;
    problem_motion(&p, m);
    int nv = p.n_vars;
    double *th = malloc(((size_t)nv + 1) * sizeof *th);
    int *up = malloc(((size_t)nv + 1) * sizeof *up);
    int *local = malloc(((size_t)nv + 1) * sizeof *local);
    int *vars = malloc(((size_t)nv + 1) * sizeof *vars);
    int *jl = malloc(((size_t)p.n_joints + 1) * sizeof *jl);
    if (!th || !up || !local || !vars || !jl) {
        rc = LK_ENOMEM;
        goto out;
    }
    memcpy(th, p.theta0, (size_t)nv * sizeof *th);
    if (before) {
        /* The straight figures: measure a copy with straight tangents. */
        struct lk_shape st = *s;
        struct lk_shape_link *ls = malloc(((size_t)s->n_links + 1) * sizeof *ls);
        if (!ls) {
            rc = LK_ENOMEM;
            goto out;
        }
        for (int l = 0, v = 0; l < s->n_links; v += s->links[l].n, l++) {
            ls[l] = s->links[l];
            ls[l].theta = th + v;
        }
        st.links = ls;
        rc = lk_shape_measure(&st, a, m, before);
        free(ls);
        if (rc)
            goto out;
    }
    /* Groups: free variables joined by joints. */
    for (int v = 0; v < nv; v++) {
        up[v] = v;
        local[v] = -1;
    }
    for (int k = 0; k < p.n_joints; k++) {
        int va = p.joints[k].s[0].var, vb = p.joints[k].s[1].var;
        if (p.free_var[va] && p.free_var[vb])
            up[uf_find(up, va)] = uf_find(up, vb);
    }
    for (int root = 0; root < nv; root++) {
        if (!p.free_var[root] || uf_find(up, root) != root)
            continue;
        struct group gr = {0, 0, vars, jl, local};
        for (int v = 0; v < nv; v++)
            if (p.free_var[v] && uf_find(up, v) == root) {
                local[v] = gr.nv;
                vars[gr.nv++] = v;
            }
        for (int k = 0; k < p.n_joints; k++) {
            const struct joint *j = &p.joints[k];
            if (local[j->s[0].var] >= 0 || local[j->s[1].var] >= 0)
                jl[gr.nj++] = k;
        }
        if (gr.nj > 0)
            for (double lam = 0.1; rc == 0; lam *= 0.1) {
                double l = fmax(lam, reg);
                rc = group_solve(&p, &gr, th, l, max_it);
                if (l <= reg)
                    break;
            }
        for (int i = 0; i < gr.nv; i++)
            local[vars[i]] = -1;
        if (rc)
            goto out;
    }
    for (int v = 0; v < nv; v++)
        s->links[p.var_link[v]].theta[p.var_point[v]] = lk__wrap(th[v]);
    if (after)
        rc = lk_shape_measure(s, a, m, after);
out:
    free(th);
    free(up);
    free(local);
    free(vars);
    free(jl);
    problem_release(&p);
    return rc;
}
