/*
 * Generated cases (lk/generate.h): a random crank-driven mechanism of one family, built
 * from a body, a crank and dyads at t = 0 by circle intersections, kept only when it
 * simulates validly and well away from singular poses; then the motorized skeleton made
 * from its motion.
 *
 * Units are millimetres, as the example characters'; a generated mechanism spans about
 * 100 mm, its crank 8 to 20 mm.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "core/internal.h"
#include "lk/generate.h"
#include "lk/solve.h"

static const char *const family_names[LK_GEN_FAMILIES] = {
    "fourbar", "watt", "stephenson", "stephenson2", "jansen", "klann", "chain",
};

const char *lk_gen_family_name(enum lk_gen_family f)
{
    return (unsigned)f < LK_GEN_FAMILIES ? family_names[f] : NULL;
}

int lk_gen_family_find(const char *name)
{
    for (int f = 0; f < LK_GEN_FAMILIES; f++)
        if (name && strcmp(name, family_names[f]) == 0)
            return f;
    return -1;
}

void lk_gen_defaults(struct lk_gen_options *o)
{
    memset(o, 0, sizeof *o);
    o->family = LK_GEN_FOURBAR;
    o->seed = 1;
    o->samples = 100;
    o->dyads = 4;
    o->min_sigma = 0.05;
    o->max_tries = 2000;
}

/* ---------------------------------------------------------------- random numbers */

static uint64_t splitmix(uint64_t *x)
{
    uint64_t z = (*x += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
}

static double uniform(uint64_t *x, double lo, double hi)
{
    return lo + (hi - lo) * ((double)(splitmix(x) >> 11) * (1.0 / 9007199254740992.0));
}

/* ---------------------------------------------------------------- construction */

/* Components of a mechanism under construction, besides the assembly's own arrays. */
#define MAX_DYADS 16
#define BODY 0
#define CRANK 1

struct builder {
    struct lk_assembly *a;
    uint64_t rng;
    int bone[2 + 2 * MAX_DYADS]; /* per component: 1 bone, 0 a link the skeleton loses */
    int parent_pin[2 + 2 * MAX_DYADS]; /* per bone: the pin it hangs from */
    int n_dyads;
    char err[120];
};

/* World position at t = 0 of local point q of component c. */
static void world(const struct builder *b, int c, const double q[2], double out[2])
{
    lk_world_point(b->a->comps[c].state, q, out);
}

/*
 * A random local point on component c within its own extent: on a link, around its
 * length (making it a ternary link); on the crank, at another radius; on the body,
 * anywhere in the body's box.
 */
static void random_point(struct builder *b, int c, double q[2])
{
    const struct lk_component *cp = &b->a->comps[c];
    if (c == BODY) {
        q[0] = uniform(&b->rng, -70, 70);
        q[1] = uniform(&b->rng, -60, 60);
        return;
    }
    double len = cp->has_segment ? hypot(cp->segment[1][0], cp->segment[1][1]) : 15;
    if (c == CRANK) {
        double r = uniform(&b->rng, 0.6, 1.0) * len, ph = uniform(&b->rng, 0, 2 * M_PI);
        q[0] = r * cos(ph);
        q[1] = r * sin(ph);
        return;
    }
    q[0] = uniform(&b->rng, 0.25, 1.1) * len;
    q[1] = uniform(&b->rng, -0.45, 0.45) * len;
}

/*
 * Add a dyad: link 1 pinned to component p at local pp, link 2 to q at local qq, the two
 * joined at J with |J - P| = l1 and |J - Q| = l2, on side `side` (+1, -1) of P -> Q.
 * `bone` says which link the skeleton keeps (1 or 2). Returns the index of link 1 (link
 * 2 follows), or -1 when the circles do not meet.
 */
static int dyad(struct builder *b, int p, const double pp[2], int q, const double qq[2],
                double l1, double l2, int side, int bone)
{
    double P[2], Q[2];
    world(b, p, pp, P);
    world(b, q, qq, Q);
    double dx = Q[0] - P[0], dy = Q[1] - P[1], d = hypot(dx, dy);
    if (!(d > 1e-9) || d >= l1 + l2 || d <= fabs(l1 - l2))
        return -1;
    double x = (d * d + l1 * l1 - l2 * l2) / (2 * d), h = sqrt(fmax(0, l1 * l1 - x * x));
    double J[2] = {P[0] + (x * dx - side * h * dy) / d, P[1] + (x * dy + side * h * dx) / d};
    struct lk_assembly *a = b->a;
    int k = b->n_dyads++;
    char id[32], pid[48];
    int c[2];
    const double *from[2] = {P, Q};
    double len[2] = {l1, l2};
    for (int i = 0; i < 2; i++) {
        double st[3] = {atan2(J[1] - from[i][1], J[0] - from[i][0]), from[i][0], from[i][1]};
        snprintf(id, sizeof id, "d%d%c", k + 1, i ? 'b' : 'a');
        c[i] = lk_assembly_add_component(a, id, st, LK_ROLE_BONE, 0);
        if (c[i] < 0)
            return -2;
        a->comps[c[i]].has_segment = 1;
        memset(a->comps[c[i]].segment, 0, sizeof a->comps[c[i]].segment);
        a->comps[c[i]].segment[1][0] = len[i];
        b->bone[c[i]] = (bone == i + 1);
    }
    const double o[2] = {0, 0};
    double e1[2] = {l1, 0}, e2[2] = {l2, 0};
    snprintf(pid, sizeof pid, "%s-%s", a->comps[p].id, a->comps[c[0]].id);
    int p1 = lk_assembly_add_pin(a, pid, p, pp, c[0], o);
    snprintf(pid, sizeof pid, "%s-%s", a->comps[q].id, a->comps[c[1]].id);
    int p2 = lk_assembly_add_pin(a, pid, q, qq, c[1], o);
    snprintf(pid, sizeof pid, "%s-%s", a->comps[c[0]].id, a->comps[c[1]].id);
    int p3 = lk_assembly_add_pin(a, pid, c[0], e1, c[1], e2);
    if (p1 < 0 || p2 < 0 || p3 < 0)
        return -2;
    b->parent_pin[c[0]] = p1;
    b->parent_pin[c[1]] = p2;
    return c[0];
}

/*
 * A dyad whose link lengths fit the whole cycle: the partial mechanism so far is
 * simulated, the distance of the two ends over the cycle measured, and the lengths drawn
 * so that the links always reach (sum above the largest distance) and never fold flat
 * (difference below the smallest), with margins that keep the dyad off its toggle poses.
 */
static int random_dyad(struct builder *b, int p, const double pp[2], int q, const double qq[2],
                       int bone)
{
    struct lk_motion m;
    struct lk_sim_options so = {.samples = 48, .flags = LK_SIM_NO_SIGMA};
    int rc = lk_simulate(b->a, &so, &m, NULL);
    if (rc == LK_ENOMEM)
        return -2;
    if (rc || !m.valid) {
        if (!rc)
            lk_motion_release(&m);
        return -1;
    }
    double dmin = INFINITY, dmax = 0;
    int n = b->a->n_comps;
    for (int j = 0; j < m.samples; j++) {
        double P[2], Q[2];
        lk_world_point(m.states + ((size_t)j * n + p) * 3, pp, P);
        lk_world_point(m.states + ((size_t)j * n + q) * 3, qq, Q);
        double d = hypot(Q[0] - P[0], Q[1] - P[1]);
        dmin = fmin(dmin, d);
        dmax = fmax(dmax, d);
    }
    lk_motion_release(&m);
    /* Ends that keep their distance are on one rigid part: the dyad would be a rigid
     * triangle, its link a copy of that part and no link to find again. */
    if (dmin < 10 || dmax - dmin < 0.05 * dmax)
        return -1;
    double sum = dmax * uniform(&b->rng, 1.15, 1.7), diff = dmin * uniform(&b->rng, 0, 0.8);
    double l1 = 0.5 * (sum + diff), l2 = 0.5 * (sum - diff);
    if (uniform(&b->rng, 0, 1) < 0.5) {
        double t = l1;
        l1 = l2;
        l2 = t;
    }
    int side = uniform(&b->rng, 0, 1) < 0.5 ? 1 : -1;
    return dyad(b, p, pp, q, qq, l1, l2, side, bone);
}

/* Crank tip, as a local point of the crank. */
static void crank_tip(const struct builder *b, double q[2])
{
    q[0] = b->a->comps[CRANK].segment[1][0];
    q[1] = 0;
}

/* The joint of a dyad's two links, as a local point of its link `c` (length along x). */
static void link_end(const struct builder *b, int c, double q[2])
{
    q[0] = b->a->comps[c].segment[1][0];
    q[1] = 0;
}

static int add_marker(struct builder *b, const char *id, int comp, const double q[2])
{
    return lk_assembly_add_marker(b->a, id, comp, q) < 0 ? -2 : 0;
}

/*
 * The body, the crank and the family's dyads, at random dimensions. Returns 0, -1 for
 * dimensions that do not close (try again), -2 out of memory.
 */
static int build(struct builder *b, const struct lk_gen_options *o)
{
    struct lk_assembly *a = b->a;
    a->samples = o->samples;
    const double zero[2] = {0, 0}, body0[3] = {0, 0, 0};
    if (lk_assembly_add_component(a, "body", body0, LK_ROLE_BODY, 1) < 0)
        return -2;
    double axle[2] = {uniform(&b->rng, -20, 20), uniform(&b->rng, -20, 20)};
    double phi0 = uniform(&b->rng, 0, 2 * M_PI), r = uniform(&b->rng, 8, 20);
    double cs[3] = {phi0, axle[0], axle[1]};
    if (lk_assembly_add_component(a, "crank", cs, LK_ROLE_DRIVER, 0) != CRANK)
        return -2;
    a->comps[CRANK].has_segment = 1;
    memset(a->comps[CRANK].segment, 0, sizeof a->comps[CRANK].segment);
    a->comps[CRANK].segment[1][0] = r;
    b->bone[BODY] = b->bone[CRANK] = 1;
    int axle_pin = lk_assembly_add_pin(a, "crank-axle", BODY, axle, CRANK, zero);
    if (axle_pin < 0)
        return -2;
    int drv = lk_assembly_add_motor_speed(a, "driver", axle_pin, 1.0, phi0);
    if (drv < 0)
        return -2;
    a->driver = drv;
    double tip[2], pb[2], pc[2], e[2], f[2];
    crank_tip(b, tip);
    int l, m2, rc = 0;
    switch (o->family) {
    case LK_GEN_FOURBAR: {
        random_point(b, BODY, pb);
        int bone = uniform(&b->rng, 0, 1) < 0.5 ? 1 : 2;
        if ((l = random_dyad(b, CRANK, tip, BODY, pb, bone)) < 0)
            return l;
        int kept = bone == 1 ? l : l + 1;
        random_point(b, kept, f);
        if ((rc = add_marker(b, "tip", kept, f)))
            return rc;
        break;
    }
    case LK_GEN_WATT:
        /* The first four-bar's rocker (kept) drives a second four-bar. */
        random_point(b, BODY, pb);
        if ((l = random_dyad(b, CRANK, tip, BODY, pb, 2)) < 0)
            return l;
        random_point(b, l + 1, e);
        random_point(b, BODY, pc);
        if ((m2 = random_dyad(b, l + 1, e, BODY, pc, uniform(&b->rng, 0, 1) < 0.5 ? 1 : 2)) < 0)
            return m2;
        break;
    case LK_GEN_STEPHENSON:
        /* The coupler (kept) carries the second dyad, whose other end is on the body. */
        random_point(b, BODY, pb);
        if ((l = random_dyad(b, CRANK, tip, BODY, pb, 1)) < 0)
            return l;
        random_point(b, l, e);
        random_point(b, BODY, pc);
        if ((m2 = random_dyad(b, l, e, BODY, pc, uniform(&b->rng, 0, 1) < 0.5 ? 1 : 2)) < 0)
            return m2;
        break;
    case LK_GEN_STEPHENSON2:
        /* The rocker (kept) and a second point of the crank carry the second dyad. */
        random_point(b, BODY, pb);
        if ((l = random_dyad(b, CRANK, tip, BODY, pb, 2)) < 0)
            return l;
        random_point(b, CRANK, e);
        random_point(b, l + 1, f);
        if ((m2 = random_dyad(b, CRANK, e, l + 1, f, uniform(&b->rng, 0, 1) < 0.5 ? 1 : 2)) < 0)
            return m2;
        break;
    case LK_GEN_JANSEN: {
        /* Jansen's proportions (crank m = 15), each length varied by up to 8%. */
        double s = r / 15.0, v[11];
        static const double hl[11] = {50, 41.5, 61.9, 39.3, 40.1, 55.8, 39.4, 36.7, 65.7, 49,
                                      38};
        for (int i = 0; i < 11; i++)
            v[i] = s * hl[i] * uniform(&b->rng, 0.92, 1.08);
        double j_ = v[0], b_ = v[1], k_ = v[2], c_ = v[3], d_ = v[4], e_ = v[5], f_ = v[6];
        double g_ = v[7], h_ = v[8], i_ = v[9], a_ = v[10];
        pb[0] = axle[0] - a_;
        pb[1] = axle[1] - s * 7.8 * uniform(&b->rng, 0.8, 1.2);
        /* j (crank -> X) with b (B -> X, kept, ternary with W); k (crank -> Y) with c
         * (B -> Y, kept); then f (W -> Z) with g (Y -> Z, kept, the foot). */
        if ((l = dyad(b, CRANK, tip, BODY, pb, j_, b_, -1, 2)) < 0)
            return l;
        int lb = l + 1;
        if ((m2 = dyad(b, CRANK, tip, BODY, pb, k_, c_, 1, 2)) < 0)
            return m2;
        int lc = m2 + 1;
        /* W on b: |BW| = d, |XW| = e, on the side away from the crank. */
        double X = b_, xw = (d_ * d_ - e_ * e_ + X * X) / (2 * X);
        double yw2 = d_ * d_ - xw * xw;
        if (yw2 <= 0)
            return -1;
        double W[2] = {xw, sqrt(yw2)};
        double Y[2];
        link_end(b, lc, Y);
        int l3 = dyad(b, lb, W, lc, Y, f_, g_, -1, 2);
        if (l3 < 0)
            return l3;
        /* The foot F on g: |YF| = h, |ZF| = i. */
        double G = g_, xf = (h_ * h_ - i_ * i_ + G * G) / (2 * G), yf2 = h_ * h_ - xf * xf;
        if (yf2 <= 0)
            return -1;
        double F[2] = {xf, -sqrt(yf2)};
        if ((rc = add_marker(b, "foot", l3 + 1, F)))
            return rc;
        break;
    }
    case LK_GEN_KLANN: {
        /* A ternary connecting rod on the crank, held by a rocker; the leg hangs from the
         * rod, held by a second rocker; the foot at the leg's far end. */
        pb[0] = axle[0] + uniform(&b->rng, -45, -25);
        pb[1] = axle[1] + uniform(&b->rng, 10, 35);
        if ((l = random_dyad(b, CRANK, tip, BODY, pb, 1)) < 0)
            return l;
        e[0] = uniform(&b->rng, 0.4, 0.8) * a->comps[l].segment[1][0];
        e[1] = uniform(&b->rng, -0.5, -0.2) * a->comps[l].segment[1][0];
        pc[0] = pb[0] + uniform(&b->rng, -10, 10);
        pc[1] = pb[1] + uniform(&b->rng, 15, 35);
        if ((m2 = random_dyad(b, l, e, BODY, pc, 1)) < 0)
            return m2;
        double foot[2] = {a->comps[m2].segment[1][0] * uniform(&b->rng, 1.4, 2.0),
                          uniform(&b->rng, -10, 10)};
        if ((rc = add_marker(b, "foot", m2, foot)))
            return rc;
        break;
    }
    case LK_GEN_CHAIN: {
        int n = 1 + (int)uniform(&b->rng, 0, o->dyads);
        if (n > o->dyads)
            n = o->dyads;
        for (int k = 0; k < n; k++) {
            /* Two distinct components that a later skeleton keeps: body, crank, bones. */
            int pool[2 + 2 * MAX_DYADS], np = 0;
            for (int c = 0; c < a->n_comps; c++)
                if (b->bone[c])
                    pool[np++] = c;
            int i = (int)uniform(&b->rng, 0, np), j = (int)uniform(&b->rng, 0, np - 1);
            if (i >= np)
                i = np - 1;
            if (j >= i)
                j++;
            if (j >= np)
                j = np - 1;
            if (i == j)
                return -1;
            int p = pool[i], q = pool[j];
            if (p == BODY && q != BODY) {
                int t = p;
                p = q;
                q = t;
            }
            double pp[2], qq[2];
            if (p == CRANK)
                crank_tip(b, pp);
            else
                random_point(b, p, pp);
            random_point(b, q, qq);
            if ((l = random_dyad(b, p, pp, q, qq, uniform(&b->rng, 0, 1) < 0.5 ? 1 : 2)) < 0)
                return l;
        }
        break;
    }
    default:
        return -1;
    }
    /* Markers: every kept link carries one at the joint its lost partner pinned it by. */
    for (int c = 2; c < a->n_comps; c++) {
        if (!b->bone[c])
            continue;
        char id[32];
        snprintf(id, sizeof id, "%s-joint", a->comps[c].id);
        link_end(b, c, e);
        if ((rc = add_marker(b, id, c, e)))
            return rc;
    }
    return 0;
}

/*
 * The outline of a kept component: the convex hull of every pin point on it (its lost
 * links' too: the part is shaped to carry them), grown by `pad` around each point, as
 * an octagon per point. The input's outline is part of its skeleton (reach, FORMAT.md),
 * so that the lost links lie within the character.
 */
static int set_outline(struct lk_assembly *a, int c, double pad)
{
    int cap = 8 * (2 * a->n_pins + a->n_markers) + 8, n = 0;
    double *pts = malloc((size_t)cap * 2 * sizeof *pts);
    if (!pts)
        return -2;
    for (int k = 0; k < a->n_pins + a->n_markers; k++) {
        const double *q[2] = {NULL, NULL};
        if (k < a->n_pins) {
            if (a->pins[k].a == c)
                q[0] = a->pins[k].qa;
            if (a->pins[k].b == c)
                q[1] = a->pins[k].qb;
        } else if (a->markers[k - a->n_pins].component == c) {
            q[0] = a->markers[k - a->n_pins].q;
        }
        for (int i = 0; i < 2; i++)
            for (int o = 0; q[i] && o < 8; o++) {
                pts[2 * n] = q[i][0] + pad * cos(M_PI / 4 * o);
                pts[2 * n + 1] = q[i][1] + pad * sin(M_PI / 4 * o);
                n++;
            }
    }
    /* Andrew's monotone chain. */
    for (int i = 1; i < n; i++)
        for (int j = i; j > 0 && (pts[2 * j] < pts[2 * j - 2] ||
                                  (pts[2 * j] == pts[2 * j - 2] && pts[2 * j + 1] < pts[2 * j - 1]));
             j--) {
            double t0 = pts[2 * j], t1 = pts[2 * j + 1];
            pts[2 * j] = pts[2 * j - 2];
            pts[2 * j + 1] = pts[2 * j - 1];
            pts[2 * j - 2] = t0;
            pts[2 * j - 1] = t1;
        }
    double *hull = malloc(((size_t)2 * n + 2) * 2 * sizeof *hull);
    if (!hull) {
        free(pts);
        return -2;
    }
    int h = 0;
#define CROSS(o, a_, b_)                                                                   \
    ((hull[2 * (a_)] - hull[2 * (o)]) * (pts[2 * (b_) + 1] - hull[2 * (o) + 1]) -        \
     (hull[2 * (a_) + 1] - hull[2 * (o) + 1]) * (pts[2 * (b_)] - hull[2 * (o)]))
    for (int pass = 0; pass < 2; pass++) {
        int lo = h;
        for (int k = 0; k < n; k++) {
            int i = pass ? n - 1 - k : k;
            while (h >= lo + 2 && CROSS(h - 2, h - 1, i) <= 0)
                h--;
            hull[2 * h] = pts[2 * i];
            hull[2 * h + 1] = pts[2 * i + 1];
            h++;
        }
        h--; /* the last point starts the other chain */
    }
#undef CROSS
    free(pts);
    struct lk_component *cp = &a->comps[c];
    free(cp->outline);
    cp->outline = hull;
    cp->n_outline = h;
    return h >= 3 ? 0 : -1;
}

/* The mechanism moves validly and well away from singular poses. */
static int good(const struct lk_assembly *a, double min_sigma, struct lk_motion *m)
{
    if (lk_assembly_check(a, NULL) != 0 || lk_simulate(a, NULL, m, NULL) != 0)
        return 0;
    if (!m->valid) {
        lk_motion_release(m);
        return 0;
    }
    for (int j = 0; j < m->samples; j++)
        if (!(m->sigma_min[j] >= min_sigma)) {
            lk_motion_release(m);
            return 0;
        }
    return 1;
}

/*
 * The skeleton: the mechanism without its lost links, every kept link a bone hanging from
 * its parent by a motor that follows the motion. The crank, its axle and the driver stay.
 */
static int skeleton_of(const struct builder *b, const struct lk_motion *m,
                       struct lk_assembly *sk)
{
    const struct lk_assembly *a = b->a;
    int n = a->n_comps, N = m->samples, rc = LK_ENOMEM;
    int *map = malloc((size_t)n * sizeof *map);
    double *ang = malloc((size_t)N * sizeof *ang);
    lk_assembly_init(sk);
    if (!map || !ang)
        goto out;
    sk->samples = a->samples;
    int fail = 0;
    sk->name = lk__strdup(a->name, &fail);
    sk->units = lk__strdup(a->units, &fail);
    if (fail)
        goto out;
    for (int c = 0; c < n; c++) {
        map[c] = -1;
        if (!b->bone[c])
            continue;
        const struct lk_component *cp = &a->comps[c];
        map[c] = lk_assembly_add_component(sk, cp->id, cp->state, cp->role, cp->fixed);
        if (map[c] < 0)
            goto out;
        struct lk_component *d = &sk->comps[map[c]];
        d->has_segment = cp->has_segment;
        memcpy(d->segment, cp->segment, sizeof d->segment);
        if (cp->n_outline >= 3) {
            d->outline = malloc((size_t)cp->n_outline * 2 * sizeof *d->outline);
            if (!d->outline)
                goto out;
            memcpy(d->outline, cp->outline, (size_t)cp->n_outline * 2 * sizeof *d->outline);
            d->n_outline = cp->n_outline;
        }
    }
    const double *axle = a->pins[0].qa;
    const double zero[2] = {0, 0};
    int ap = lk_assembly_add_pin(sk, "crank-axle", map[BODY], axle, map[CRANK], zero);
    if (ap < 0 || (sk->driver = lk_assembly_add_motor_speed(sk, "driver", ap, 1.0,
                                                            a->motors[a->driver].offset)) < 0)
        goto out;
    for (int c = 2; c < n; c++) {
        if (!b->bone[c])
            continue;
        const struct lk_pin *p = &a->pins[b->parent_pin[c]];
        int par = p->a;
        for (int j = 0; j < N; j++)
            ang[j] = m->states[((size_t)j * n + c) * 3] - m->states[((size_t)j * n + par) * 3];
        char id[48];
        snprintf(id, sizeof id, "%s-joint", a->comps[c].id);
        int pin = lk_assembly_add_pin(sk, id, map[par], p->qa, map[c], p->qb);
        if (pin < 0 || lk_assembly_add_motor_angles(sk, id, pin, ang, N) < 0)
            goto out;
    }
    for (int k = 0; k < a->n_markers; k++) {
        const struct lk_marker *mk = &a->markers[k];
        if (map[mk->component] < 0 ||
            lk_assembly_add_marker(sk, mk->id, map[mk->component], mk->q) < 0)
            goto out;
    }
    rc = lk_assembly_check(sk, NULL);
out:
    free(map);
    free(ang);
    if (rc)
        lk_assembly_release(sk);
    return rc;
}

int lk_generate(const struct lk_gen_options *o, struct lk_assembly *mechanism,
                struct lk_assembly *skeleton, struct lk_error *err)
{
    lk_error_clear(err);
    if (mechanism)
        lk_assembly_init(mechanism);
    if (skeleton)
        lk_assembly_init(skeleton);
    if ((unsigned)o->family >= LK_GEN_FAMILIES || o->samples < 8 ||
        o->samples > LK_MAX_SAMPLES || o->dyads < 1 || o->dyads > MAX_DYADS ||
        o->max_tries < 1)
        return lk_error_set(err, LK_EINVAL, -1, NULL,
                            "a family, 8 or more samples, 1 to %d dyads and at least one try",
                            MAX_DYADS);
    uint64_t rng = o->seed ^ ((uint64_t)o->family << 56) ^ 0x6c6b67656e000000ull;
    splitmix(&rng);
    for (int t = 0; t < o->max_tries; t++) {
        struct lk_assembly a;
        lk_assembly_init(&a);
        struct builder b = {.a = &a, .rng = rng};
        char name[64];
        snprintf(name, sizeof name, "%s-%llu", family_names[o->family],
                 (unsigned long long)o->seed);
        int fail = 0;
        a.name = lk__strdup(name, &fail);
        a.units = lk__strdup("mm", &fail);
        int rc = fail ? -2 : build(&b, o);
        rng = b.rng;
        struct lk_motion m;
        for (int c = 0; rc == 0 && c < a.n_comps; c++)
            if (b.bone[c] && set_outline(&a, c, 2.0) == -2)
                rc = -2;
        if (rc == 0 && good(&a, o->min_sigma, &m)) {
            struct lk_assembly sk;
            int src = skeleton_of(&b, &m, &sk);
            lk_motion_release(&m);
            if (src == 0) {
                /* The mechanism's lost links become links again, as a design makes them. */
                for (int c = 0; c < a.n_comps; c++)
                    if (!b.bone[c])
                        a.comps[c].role = LK_ROLE_LINK;
                if (mechanism)
                    *mechanism = a;
                else
                    lk_assembly_release(&a);
                if (skeleton)
                    *skeleton = sk;
                else
                    lk_assembly_release(&sk);
                return 0;
            }
            rc = src == LK_ENOMEM ? -2 : -1;
        }
        lk_assembly_release(&a);
        if (rc == -2)
            return lk_error_set(err, LK_ENOMEM, -1, NULL, "out of memory");
    }
    return lk_error_set(err, LK_ESTATE, -1, NULL,
                        "no valid %s found in %d tries (min sigma %g)", family_names[o->family],
                        o->max_tries, o->min_sigma);
}
