/*
 * Tests of spline-shaped links (server/core/shape.c, server/io/shape_json.c): on the
 * automatic designs of the shared characters (tests/data/shape, made with `linkage design
 * --auto`) the optimised tangents change direction less than straight bars and than any
 * of a set of random tangents, and sit at a local minimum; two links with a constant
 * relative angle get exactly matching tangents; the curve passes through the pins; the
 * tension scales the tangents and tension 0 is straight; the pin order; the file fields
 * round trip and malformed ones are skipped; the fabricated part follows the curve.
 */
#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "../test.h"
#include "lk/export.h"
#include "lk/fab.h"
#include "lk/io.h"
#include "lk/shape.h"
#include "lk/solve.h"

#define PI 3.14159265358979323846

static const char *const DESIGNS[] = {"satyr-leg",   "arm-wave",    "dragon-neck",
                                      "dragon-tail", "dragon-wing", "lanternino"};

static int load_design(const char *name, struct lk_assembly *a)
{
    char rel[128];
    struct lk_error err;
    lk_error_clear(&err);
    snprintf(rel, sizeof rel, "shape/%s.json", name);
    int rc = lk_io_read_assembly_file(test_path(test_data_dir(), rel), a, &err);
    if (rc)
        fprintf(stderr, "  %s: %s\n", rel, err.text);
    return rc;
}

static uint64_t rng_next(uint64_t *s)
{
    *s ^= *s << 13;
    *s ^= *s >> 7;
    *s ^= *s << 17;
    return *s;
}

static double rng_angle(uint64_t *s)
{
    return (double)(rng_next(s) >> 11) / 9007199254740992.0 * 2 * PI - PI;
}

TEST(shape_beats_straight_and_random)
{
    for (size_t d = 0; d < sizeof DESIGNS / sizeof DESIGNS[0]; d++) {
        struct lk_assembly a;
        ASSERT_EQ(load_design(DESIGNS[d], &a), 0);
        struct lk_motion m;
        struct lk_error err;
        struct lk_sim_options so = {.flags = LK_SIM_NO_SIGMA};
        ASSERT_EQ(lk_simulate(&a, &so, &m, &err), 0);
        ASSERT(m.valid);
        struct lk_shape s;
        ASSERT_EQ(lk_shape_init(&s, &a), 0);
        ASSERT_EQ(lk_shape_all(&s, &a, 1), 0);
        ASSERT(s.n_links >= 4);
        struct lk_shape_stats straight, before, after;
        ASSERT_EQ(lk_shape_measure(&s, &a, &m, &straight), 0);
        ASSERT_EQ(lk_shape_optimize(&s, &a, &m, NULL, &before, &after), 0);
        ASSERT(after.joints >= 4);
        ASSERT_EQ(after.samples, 100);
        ASSERT_NEAR(before.cost, straight.cost, 1e-12);
        ASSERT_NEAR(before.mean, straight.mean, 1e-12);
        ASSERT_LT(after.cost, 0.5 * before.cost);
        ASSERT_LT(after.mean, before.mean);
        fprintf(stderr,
                "  %-12s links %2d joints %2d: tangent change mean %.4f -> %.4f rad, "
                "max %.4f -> %.4f, cost %.4f -> %.4f\n",
                DESIGNS[d], s.n_links, after.joints, before.mean, after.mean, before.max,
                after.max, before.cost, after.cost);
        /* Random tangents (fixed seed) are all worse. */
        uint64_t seed = 0x9e3779b97f4a7c15ull + d;
        struct lk_shape r;
        ASSERT_EQ(lk_shape_init(&r, &a), 0);
        ASSERT_EQ(lk_shape_all(&r, &a, 1), 0);
        double best_random = INFINITY;
        for (int trial = 0; trial < 50; trial++) {
            for (int l = 0; l < r.n_links; l++)
                for (int i = 0; i < r.links[l].n; i++)
                    r.links[l].theta[i] = rng_angle(&seed);
            struct lk_shape_stats rs;
            ASSERT_EQ(lk_shape_measure(&r, &a, &m, &rs), 0);
            best_random = fmin(best_random, rs.cost);
        }
        ASSERT_LT(after.cost, best_random);
        /* A local minimum: no single tangent turned by +-0.01 rad lowers the cost. */
        for (int l = 0; l < s.n_links; l++)
            for (int i = 0; i < s.links[l].n; i++)
                for (int sg = -1; sg <= 1; sg += 2) {
                    double keep = s.links[l].theta[i];
                    struct lk_shape_stats ps;
                    s.links[l].theta[i] = keep + 0.01 * sg;
                    ASSERT_EQ(lk_shape_measure(&s, &a, &m, &ps), 0);
                    s.links[l].theta[i] = keep;
                    if (ps.cost < after.cost - 1e-9)
                        TEST_FAIL("%s: turning %s's tangent %d by %+.2f lowers the cost "
                                  "%.9f -> %.9f",
                                  DESIGNS[d], a.comps[s.links[l].comp].id, i, 0.01 * sg,
                                  after.cost, ps.cost);
                }
        lk_shape_release(&r);
        lk_shape_release(&s);
        lk_motion_release(&m);
        lk_assembly_release(&a);
    }
    return 0;
}

/*
 * Two links A and B joined by pin j (A's end, B's start) and each pinned to a ground
 * with an outline (not a link); the motion is made by hand: A swings, B keeps a
 * constant angle to it.
 */
static int two_links(struct lk_assembly *a, struct lk_motion *m, double rel)
{
    lk_assembly_init(a);
    double s0[3] = {0, 0, 0};
    int g = lk_assembly_add_component(a, "ground", s0, LK_ROLE_BODY, 1);
    int ca = lk_assembly_add_component(a, "A", s0, LK_ROLE_LINK, 0);
    int cb = lk_assembly_add_component(a, "B", s0, LK_ROLE_LINK, 0);
    if (g < 0 || ca < 0 || cb < 0)
        return -1;
    static const double box[8] = {-5, -5, 5, -5, 5, 5, -5, 5};
    a->comps[g].outline = malloc(sizeof box);
    if (!a->comps[g].outline)
        return -1;
    memcpy(a->comps[g].outline, box, sizeof box);
    a->comps[g].n_outline = 4;
    double o[2] = {0, 0}, e[2] = {10, 0}, b1[2] = {8, 3}, gq[2] = {20, 0};
    if (lk_assembly_add_pin(a, "a0", g, o, ca, o) < 0 ||
        lk_assembly_add_pin(a, "j", ca, e, cb, o) < 0 ||
        lk_assembly_add_pin(a, "b1", cb, b1, g, gq) < 0)
        return -1;
    a->samples = 16;
    memset(m, 0, sizeof *m);
    m->samples = m->solved = 16;
    m->n_comps = 3;
    m->states = calloc(16 * 3 * 3, sizeof *m->states);
    if (!m->states)
        return -1;
    for (int t = 0; t < 16; t++) {
        double al = 0.3 * sin(2 * PI * t / 16);
        m->states[t * 9 + 3] = al;
        m->states[t * 9 + 6] = al + rel;
    }
    m->valid = 1;
    return 0;
}

TEST(shape_constant_relative_angle_matches_exactly)
{
    const double rels[] = {0.7, -2.5, 3.0};
    for (int r = 0; r < 3; r++) {
        struct lk_assembly a;
        struct lk_motion m;
        ASSERT_EQ(two_links(&a, &m, rels[r]), 0);
        struct lk_shape s;
        ASSERT_EQ(lk_shape_init(&s, &a), 0);
        ASSERT_EQ(lk_shape_all(&s, &a, 1), 0);
        ASSERT_EQ(s.n_links, 2); /* the ground has an outline */
        ASSERT_EQ(s.link[0], -1);
        const struct lk_shape_link *la = &s.links[s.link[1]], *lb = &s.links[s.link[2]];
        ASSERT_EQ(la->n, 2);
        ASSERT_EQ(la->pin[1], 1); /* j is A's last point, B's first */
        ASSERT_EQ(lb->pin[0], 1);
        double a0 = la->theta[1], b0 = lb->theta[0];
        struct lk_shape_stats before, after;
        ASSERT_EQ(lk_shape_optimize(&s, &a, &m, NULL, &before, &after), 0);
        ASSERT_EQ(after.joints, 1);
        ASSERT(before.max > 0.1);
        ASSERT_NEAR(after.max, 0, 1e-5);
        ASSERT_NEAR(after.cost, 0, 1e-10);
        /* At every sample B's curve leaves j in the direction A's arrives. */
        for (int t = 0; t < 16; t++) {
            double wa = m.states[t * 9 + 3] + la->theta[1];
            double wb = m.states[t * 9 + 6] + lb->theta[0];
            ASSERT_NEAR(remainder(wa - wb, 2 * PI), 0, 1e-5);
        }
        /* Only the difference matters: both turned by half of it, in opposite senses. */
        double da = remainder(la->theta[1] - a0, 2 * PI),
               db = remainder(lb->theta[0] - b0, 2 * PI);
        ASSERT_NEAR(da, -db, 1e-5);
        /* The tangents that no joint touches stay straight. */
        ASSERT_NEAR(la->theta[0], 0, 1e-12);
        ASSERT_NEAR(lb->theta[1], atan2(3, 8), 1e-12);
        lk_shape_release(&s);
        lk_motion_release(&m);
        lk_assembly_release(&a);
    }
    return 0;
}

TEST(shape_curve_through_pins)
{
    struct lk_assembly a;
    ASSERT_EQ(load_design("satyr-leg", &a), 0);
    struct lk_motion m;
    struct lk_error err;
    ASSERT_EQ(lk_simulate(&a, NULL, &m, &err), 0);
    struct lk_shape s;
    ASSERT_EQ(lk_shape_init(&s, &a), 0);
    ASSERT_EQ(lk_shape_all(&s, &a, 1.3), 0);
    ASSERT_EQ(lk_shape_optimize(&s, &a, &m, NULL, NULL, NULL), 0);
    /* Every pin of every link is a curve point. */
    for (int k = 0; k < a.n_pins; k++)
        for (int side = 0; side < 2; side++) {
            int c = side ? a.pins[k].b : a.pins[k].a;
            const double *q = side ? a.pins[k].qb : a.pins[k].qa;
            if (s.link[c] < 0)
                continue;
            const struct lk_shape_link *l = &s.links[s.link[c]];
            int found = 0;
            for (int i = 0; i < l->n; i++)
                found |= l->pts[2 * i] == q[0] && l->pts[2 * i + 1] == q[1];
            ASSERT(found);
        }
    for (int li = 0; li < s.n_links; li++) {
        const struct lk_shape_link *l = &s.links[li];
        for (int sp = 0; sp + 1 < l->n; sp++) {
            double p[2], dp[2], c[4][2];
            lk_shape_eval(l, sp, 0, p, dp);
            ASSERT_NEAR(p[0], l->pts[2 * sp], 1e-9);
            ASSERT_NEAR(p[1], l->pts[2 * sp + 1], 1e-9);
            lk_shape_bezier(l, sp, c);
            ASSERT_NEAR(3 * (c[1][0] - c[0][0]), dp[0], 1e-9);
            ASSERT_NEAR(3 * (c[1][1] - c[0][1]), dp[1], 1e-9);
            lk_shape_eval(l, sp, 1, p, dp);
            ASSERT_NEAR(p[0], l->pts[2 * sp + 2], 1e-9);
            ASSERT_NEAR(p[1], l->pts[2 * sp + 3], 1e-9);
            ASSERT_NEAR(3 * (c[3][0] - c[2][0]), dp[0], 1e-9);
            /* The Bezier form and the Hermite form agree inside the span. */
            lk_shape_eval(l, sp, 0.3, p, NULL);
            double t = 0.3, u = 0.7;
            for (int k = 0; k < 2; k++)
                ASSERT_NEAR(p[k],
                            u * u * u * c[0][k] + 3 * u * u * t * c[1][k] +
                                3 * u * t * t * c[2][k] + t * t * t * c[3][k],
                            1e-9);
        }
        /* The polyline starts, passes and ends at the pin points, in the world too. */
        double *poly = NULL;
        int np = lk_shape_polyline(l, 0, &poly);
        ASSERT(np >= l->n);
        int hit = 0;
        for (int k = 0; k < np; k++)
            for (int i = 0; i < l->n; i++)
                hit +=
                    poly[2 * k] == l->pts[2 * i] && poly[2 * k + 1] == l->pts[2 * i + 1];
        ASSERT_EQ(hit, l->n);
        free(poly);
        for (int i = 0; i < l->n; i++) {
            const struct lk_pin *pin = &a.pins[l->pin[i]];
            int other = pin->a == l->comp ? pin->b : pin->a;
            const double *qo = pin->a == l->comp ? pin->qb : pin->qa;
            for (int t = 0; t < m.solved; t += 17) {
                const double *st = m.states + (size_t)t * a.n_comps * 3;
                double w[2], wo[2], p[2];
                lk_shape_eval(l, i < l->n - 1 ? i : i - 1, i < l->n - 1 ? 0 : 1, p, NULL);
                lk_world_point(st + 3 * l->comp, p, w);
                lk_world_point(st + 3 * other, qo, wo);
                ASSERT_NEAR(w[0], wo[0], 1e-6 * m.characteristic_length);
                ASSERT_NEAR(w[1], wo[1], 1e-6 * m.characteristic_length);
            }
        }
    }
    lk_shape_release(&s);
    lk_motion_release(&m);
    lk_assembly_release(&a);
    return 0;
}

/* Distance from p to the line through a and b. */
static double line_dist(const double p[2], const double a[2], const double b[2])
{
    double dx = b[0] - a[0], dy = b[1] - a[1];
    return fabs(dx * (p[1] - a[1]) - dy * (p[0] - a[0])) / hypot(dx, dy);
}

TEST(shape_tension_scales_tangents)
{
    struct lk_assembly a;
    struct lk_motion m;
    ASSERT_EQ(two_links(&a, &m, 0.7), 0);
    struct lk_shape s;
    ASSERT_EQ(lk_shape_init(&s, &a), 0);
    const int pins_b[2] = {1, 2};
    const double theta[2] = {0.4, -0.9};
    double mid1 = 0;
    const double taus[] = {0, 0.5, 1, 2, 3.5};
    for (int k = 0; k < 5; k++) {
        double tau = taus[k];
        ASSERT_EQ(lk_shape_set(&s, &a, 2, pins_b, 2, theta, tau), 0);
        const struct lk_shape_link *l = &s.links[s.link[2]];
        double L = hypot(8, 3), p[2], dp[2];
        lk_shape_eval(l, 0, 0, p, dp);
        ASSERT_NEAR(hypot(dp[0], dp[1]), tau * L, 1e-12);
        if (tau > 0)
            ASSERT_NEAR(atan2(dp[1], dp[0]), theta[0], 1e-12);
        lk_shape_eval(l, 0, 1, p, dp);
        ASSERT_NEAR(hypot(dp[0], dp[1]), tau * L, 1e-12);
        if (tau > 0)
            ASSERT_NEAR(atan2(dp[1], dp[0]), theta[1], 1e-12);
        /* The bulge off the chord grows linearly with the tension. */
        lk_shape_eval(l, 0, 0.25, p, NULL);
        double dist = line_dist(p, l->pts, l->pts + 2);
        if (tau == 0)
            ASSERT_NEAR(dist, 0, 1e-12);
        if (tau == 1)
            mid1 = dist;
        if (tau > 1)
            ASSERT_NEAR(dist, tau * mid1, 1e-9);
        double *poly;
        int np = lk_shape_polyline(l, 0, &poly);
        if (tau == 0)
            ASSERT_EQ(np, 2); /* straight: one piece */
        else
            ASSERT(np > 2);
        free(poly);
    }
    ASSERT(mid1 > 0.1);
    /* Negative or non-finite tensions are refused; the link keeps its shape. */
    ASSERT_EQ(lk_shape_set(&s, &a, 2, pins_b, 2, theta, -1), LK_EINVAL);
    ASSERT_EQ(lk_shape_set(&s, &a, 2, pins_b, 2, theta, NAN), LK_EINVAL);
    ASSERT_NEAR(s.links[s.link[2]].tension, 3.5, 0);
    /* A pin not on the component, or a repeated one, too. */
    const int bad[2] = {0, 2}, rep[2] = {1, 1};
    ASSERT_EQ(lk_shape_set(&s, &a, 2, bad, 2, NULL, 1), LK_EINVAL);
    ASSERT_EQ(lk_shape_set(&s, &a, 2, rep, 2, NULL, 1), LK_EINVAL);
    lk_shape_release(&s);
    lk_motion_release(&m);
    lk_assembly_release(&a);
    return 0;
}

TEST(shape_tension_zero_is_fixed_and_straight)
{
    struct lk_assembly a;
    struct lk_motion m;
    ASSERT_EQ(two_links(&a, &m, 0.7), 0);
    struct lk_shape s;
    ASSERT_EQ(lk_shape_init(&s, &a), 0);
    ASSERT_EQ(lk_shape_all(&s, &a, 1), 0);
    s.links[s.link[1]].tension = 0; /* A is a straight bar: B alone turns */
    s.links[s.link[1]].theta[1] = 1.0;
    struct lk_shape_stats after;
    ASSERT_EQ(lk_shape_optimize(&s, &a, &m, NULL, NULL, &after), 0);
    ASSERT_NEAR(s.links[s.link[1]].theta[1], 0, 1e-12);
    ASSERT_NEAR(after.max, 0, 1e-5);
    lk_shape_release(&s);
    lk_motion_release(&m);
    lk_assembly_release(&a);
    return 0;
}

TEST(shape_pin_order_and_eligibility)
{
    struct lk_assembly a;
    lk_assembly_init(&a);
    double s0[3] = {0, 0, 0};
    int g = lk_assembly_add_component(&a, "g", s0, LK_ROLE_BODY, 1);
    int c = lk_assembly_add_component(&a, "c", s0, LK_ROLE_LINK, 0);
    int one = lk_assembly_add_component(&a, "one", s0, LK_ROLE_LINK, 0);
    ASSERT(g >= 0 && c >= 0 && one >= 0);
    a.comps[c].has_segment = 1;
    a.comps[c].segment[1][0] = 10;
    /* Pins in file order: far end, origin, near the middle, and a repeat of the origin.
     */
    double q[][2] = {{10, 0}, {0, 0}, {4, 0.2}, {0, 0}, {7, 9}};
    ASSERT(lk_assembly_add_pin(&a, "p0", c, q[0], g, q[4]) >= 0);
    ASSERT(lk_assembly_add_pin(&a, "p1", g, q[1], c, q[1]) >= 0);
    ASSERT(lk_assembly_add_pin(&a, "p2", c, q[2], g, q[2]) >= 0);
    ASSERT(lk_assembly_add_pin(&a, "p3", one, q[3], c, q[3]) >= 0);
    ASSERT(lk_assembly_add_pin(&a, "p4", g, q[0], one, q[0]) >= 0);
    int pins[8];
    ASSERT_EQ(lk_shape_order(&a, c, pins, 8), 3);
    ASSERT_EQ(pins[0], 1); /* along the segment: origin, middle, end */
    ASSERT_EQ(pins[1], 2);
    ASSERT_EQ(pins[2], 0);
    ASSERT_EQ(lk_shape_order(&a, c, pins, 2), LK_ERANGE);
    ASSERT(lk_shape_eligible(&a, c));
    ASSERT(lk_shape_eligible(&a, one));
    ASSERT(lk_shape_eligible(&a, g)); /* no outline yet */
    static const double box[8] = {-1, -1, 1, -1, 1, 1, -1, 1};
    a.comps[g].outline = malloc(sizeof box);
    memcpy(a.comps[g].outline, box, sizeof box);
    a.comps[g].n_outline = 4;
    ASSERT(!lk_shape_eligible(&a, g));
    /* More points than the exact search takes: a zig-zag still comes out in order. */
    struct lk_assembly b;
    lk_assembly_init(&b);
    int gb = lk_assembly_add_component(&b, "g", s0, LK_ROLE_BODY, 1);
    int cb = lk_assembly_add_component(&b, "c", s0, LK_ROLE_LINK, 0);
    for (int k = 0; k < 16; k++) {
        int x = (k * 7) % 16; /* a permutation of 0..15 */
        double p[2] = {x, (x % 2) * 0.3};
        char id[16];
        snprintf(id, sizeof id, "z%d", k);
        ASSERT(lk_assembly_add_pin(&b, id, cb, p, gb, p) >= 0);
    }
    int zp[32];
    ASSERT_EQ(lk_shape_order(&b, cb, zp, 32), 16);
    for (int k = 1; k < 16; k++)
        ASSERT_NEAR(fabs(b.pins[zp[k]].qa[0] - b.pins[zp[k - 1]].qa[0]), 1, 0);
    lk_assembly_release(&b);
    lk_assembly_release(&a);
    return 0;
}

TEST(shape_file_fields_round_trip)
{
    struct lk_assembly a;
    ASSERT_EQ(load_design("arm-wave", &a), 0);
    struct lk_shape none;
    ASSERT_EQ(lk_shape_read(&none, &a), 0); /* a file without shapes loads: none */
    ASSERT_EQ(none.n_links, 0);
    lk_shape_release(&none);
    struct lk_motion m;
    struct lk_error err;
    ASSERT_EQ(lk_simulate(&a, NULL, &m, &err), 0);
    struct lk_shape s;
    ASSERT_EQ(lk_shape_init(&s, &a), 0);
    ASSERT_EQ(lk_shape_all(&s, &a, 0.8), 0);
    s.links[1].tension = 1.7;
    ASSERT_EQ(lk_shape_optimize(&s, &a, &m, NULL, NULL, NULL), 0);
    ASSERT_EQ(lk_shape_write(&s, &a), 0);
    char *text = lk_io_write_assembly(&a);
    ASSERT(text);
    ASSERT_CONTAINS(text, "\"shape\"");
    struct lk_assembly b;
    ASSERT_EQ(lk_io_read_assembly(text, strlen(text), &b, &err), 0);
    struct lk_shape r;
    ASSERT_EQ(lk_shape_read(&r, &b), 0);
    ASSERT_EQ(r.n_links, s.n_links);
    for (int c = 0; c < a.n_comps; c++) {
        ASSERT_EQ(r.link[c] >= 0, s.link[c] >= 0);
        if (s.link[c] < 0)
            continue;
        const struct lk_shape_link *x = &s.links[s.link[c]], *y = &r.links[r.link[c]];
        ASSERT_EQ(x->n, y->n);
        ASSERT_NEAR(x->tension, y->tension, 0);
        for (int i = 0; i < x->n; i++) {
            ASSERT_EQ(x->pin[i], y->pin[i]);
            ASSERT_NEAR(x->theta[i], y->theta[i], 0);
        }
    }
    /* Writing an empty set removes the fields again; other extra fields stay. */
    ASSERT_EQ(lk_export_set_extra_int(&b.comps[1].extra, "layer", 2), 0);
    struct lk_shape empty;
    ASSERT_EQ(lk_shape_init(&empty, &b), 0);
    ASSERT_EQ(lk_shape_write(&empty, &b), 0);
    char *t2 = lk_io_write_assembly(&b);
    ASSERT(t2 && !strstr(t2, "\"shape\""));
    ASSERT_EQ(lk_export_component_layer(&b.comps[1]), 2);
    free(t2);
    lk_shape_release(&empty);
    /* Malformed shapes are skipped, not fatal: an unknown pin, a count mismatch. */
    ASSERT_EQ(lk_export_set_extra_json(&b.comps[1].extra, "shape",
                                       "{\"tension\":1,\"pins\":[\"nope\",\"x\"],"
                                       "\"tangents\":[0,0]}"),
              0);
    int c2 = s.links[0].comp;
    char *good = lk_shape_link_json(&s.links[0], &a);
    ASSERT(good);
    ASSERT_EQ(lk_export_set_extra_json(&b.comps[c2].extra, "shape", good), 0);
    free(good);
    int c3 = s.links[2].comp;
    ASSERT_EQ(lk_export_set_extra_json(&b.comps[c3].extra, "shape",
                                       "{\"pins\":[\"a\"],\"tangents\":[0,1]}"),
              0);
    struct lk_shape r2;
    ASSERT_EQ(lk_shape_read(&r2, &b), 0);
    ASSERT_EQ(r2.n_links, 1); /* the fields were all removed above, then set again */
    ASSERT(r2.link[c2] >= 0);
    ASSERT(r2.link[c3] < 0);
    ASSERT(c2 == 1 || r2.link[1] < 0);
    lk_shape_release(&r2);
    lk_shape_release(&r);
    lk_assembly_release(&b);
    free(text);
    lk_shape_release(&s);
    lk_motion_release(&m);
    lk_assembly_release(&a);
    return 0;
}

/* Crossing-number point-in-polygon, of our own. */
static int inside(const double p[2], const double *pts, int n)
{
    int in = 0;
    for (int i = 0, j = n - 1; i < n; j = i++)
        if ((pts[2 * i + 1] > p[1]) != (pts[2 * j + 1] > p[1]) &&
            p[0] < (pts[2 * j] - pts[2 * i]) * (p[1] - pts[2 * i + 1]) /
                           (pts[2 * j + 1] - pts[2 * i + 1]) +
                       pts[2 * i])
            in = !in;
    return in;
}

TEST(shape_fab_part_follows_curve)
{
    struct lk_assembly a;
    ASSERT_EQ(load_design("satyr-leg", &a), 0);
    struct lk_motion m;
    struct lk_error err;
    lk_error_clear(&err);
    ASSERT_EQ(lk_simulate(&a, NULL, &m, &err), 0);
    struct lk_shape s;
    ASSERT_EQ(lk_shape_init(&s, &a), 0);
    ASSERT_EQ(lk_shape_all(&s, &a, 1), 0);
    ASSERT_EQ(lk_shape_optimize(&s, &a, &m, NULL, NULL, NULL), 0);
    struct lk_fab straight, curved;
    struct lk_fab_options o = {0};
    ASSERT_EQ(lk_fab_init(&straight, &a, &o, &err), 0);
    o.shape = &s;
    ASSERT_EQ(lk_fab_init(&curved, &a, &o, &err), 0);
    /* The file route gives the same parts once the shapes are written. */
    ASSERT_EQ(lk_shape_write(&s, &a), 0);
    struct lk_fab viafile;
    ASSERT_EQ(lk_export_fab_init(&viafile, &a, NULL, &err), 0);
    double worst = 0;
    for (int li = 0; li < s.n_links; li++) {
        const struct lk_shape_link *l = &s.links[li];
        int c = l->comp;
        ASSERT_EQ(viafile.parts[c].n_caps, curved.parts[c].n_caps);
        ASSERT(curved.parts[c].n_caps > straight.parts[c].n_caps);
        struct lk_fab_shape out;
        ASSERT_EQ(lk_fab_outline(&curved, c, 0.3 * curved.boss_radius, &out, &err), 0);
        ASSERT(out.area > 0);
        int *tris;
        ASSERT(lk_fab_triangulate(&out, &tris) > 0);
        free(tris);
        /* Every point of the curve lies inside the outer loop, at least half a bar
         * width inside its boundary. */
        int outer = -1;
        for (int k = 0; k < out.n_loops; k++)
            if (!out.loops[k].is_hole &&
                (outer < 0 || out.loops[k].n > out.loops[outer].n))
                outer = k;
        ASSERT(outer >= 0);
        for (int sp = 0; sp + 1 < l->n; sp++)
            for (int k = 1; k < 20; k++) {
                double p[2];
                lk_shape_eval(l, sp, k / 20.0, p, NULL);
                ASSERT(inside(p, out.loops[outer].pts, out.loops[outer].n));
                double dmin = INFINITY;
                const struct lk_fab_loop *lo = &out.loops[outer];
                for (int v = 0; v < lo->n; v++)
                    dmin = fmin(dmin,
                                hypot(lo->pts[2 * v] - p[0], lo->pts[2 * v + 1] - p[1]));
                if (!(dmin > 0.49 * curved.bar_width))
                    TEST_FAIL("%s span %d t %.2f: outline vertex %.4g from the curve "
                              "(bar %.4g)",
                              a.comps[c].id, sp, k / 20.0, dmin, curved.bar_width);
                /* ... and the curve is far from the straight chord somewhere. */
                double ch[2][2] = {{l->pts[2 * sp], l->pts[2 * sp + 1]},
                                   {l->pts[2 * sp + 2], l->pts[2 * sp + 3]}};
                if (hypot(ch[1][0] - ch[0][0], ch[1][1] - ch[0][1]) > 0)
                    worst = fmax(worst, line_dist(p, ch[0], ch[1]));
            }
        lk_fab_shape_release(&out);
    }
    ASSERT(worst > curved.bar_width); /* some part bends by more than a bar width */
    lk_fab_release(&viafile);
    lk_fab_release(&curved);
    lk_fab_release(&straight);
    lk_shape_release(&s);
    lk_motion_release(&m);
    lk_assembly_release(&a);
    return 0;
}
