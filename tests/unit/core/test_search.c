/*
 * Tests of topology design (server/core/search.c, server/run/candidates.c): derivatives of
 * the candidate objective, recovery of an exact rigid link, invariance, re-simulation of
 * candidates from their own files, thread-independence, pair rules, auxiliary dyads.
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "../test.h"
#include "core/internal.h"
#include "fixtures.h"
#include "lk/candidates.h"
#include "lk/io.h"
#include "lk/search.h"

TEST(search_objective_derivatives)
{
    struct lk_assembly a;
    ASSERT_EQ(fx_character(&a, "satyr-leg.json"), 0);
    int m = lk_assembly_find_motor(&a, "thigh-joint");
    struct lk_search *s = lk_search_new(&a, m, NULL);
    ASSERT(s);
    int ca = lk_assembly_find_component(&a, "crank"), cb = lk_assembly_find_component(&a, "shin");
    double q[4] = {0.12, -0.05, 0.4, 0.21}, g[4], H[16];
    for (int pass = 0; pass < 2; pass++) {
        double mu = pass ? 1e-3 : 0.0;
        lk__search_objective(s, ca, cb, q, mu, g, H);
        const double h = 1e-5;
        for (int k = 0; k < 4; k++) {
            double qp[4], qm[4], gp[4], gm[4];
            memcpy(qp, q, sizeof q);
            memcpy(qm, q, sizeof q);
            qp[k] += h;
            qm[k] -= h;
            double fp = lk__search_objective(s, ca, cb, qp, mu, gp, NULL);
            double fm = lk__search_objective(s, ca, cb, qm, mu, gm, NULL);
            ASSERT_NEAR(g[k], (fp - fm) / (2 * h), 1e-7 * (1 + fabs(g[k])));
            for (int l = 0; l < 4; l++)
                ASSERT_NEAR(H[4 * l + k], (gp[l] - gm[l]) / (2 * h), 1e-6 * (1 + fabs(H[4 * l + k])));
        }
    }
    lk_search_free(s);
    lk_assembly_release(&a);
    return 0;
}

/*
 * A four-bar's motion written as a motorised skeleton: ground, crank (the driver) and
 * rocker, the rocker driven by a joint motor through the four-bar's rocker angles. The
 * coupler is gone; its two pins are the exact zero-variance pair the search must find.
 */
static int skeleton_from_fourbar(struct lk_assembly *out, double la, double lb, double lc,
                                 double ld)
{
    struct lk_assembly fb;
    struct lk_motion m;
    if (fx_fourbar(&fb, la, lb, lc, ld, 0.4, 1, 100) || lk_simulate(&fb, NULL, &m, NULL))
        return -1;
    lk_assembly_init(out);
    out->samples = 100;
    double z[3] = {0, 0, 0}, o[2] = {0, 0}, pd[2] = {ld, 0}, tip[2] = {lc, 0};
    lk_assembly_add_component(out, "ground", z, LK_ROLE_BODY, 1);
    lk_assembly_add_component(out, "crank", fb.comps[1].state, LK_ROLE_DRIVER, 0);
    lk_assembly_add_component(out, "rocker", fb.comps[3].state, LK_ROLE_BONE, 0);
    lk_assembly_add_pin(out, "axle", 0, o, 1, o);
    lk_assembly_add_pin(out, "rocker-joint", 0, pd, 2, o);
    double ang[100];
    for (int j = 0; j < 100; j++)
        ang[j] = m.states[(j * 4 + 3) * 3];
    lk_assembly_add_motor_angles(out, "rocker-joint", 1, ang, 100);
    out->driver = lk_assembly_add_motor_speed(out, "driver", 0, 1.0, 0.4);
    lk_assembly_add_marker(out, "tip", 2, tip);
    lk_motion_release(&m);
    lk_assembly_release(&fb);
    return 0;
}

TEST(search_recovers_exact_link)
{
    const double la = 1.0, lb = 3.2, lc = 2.5, ld = 3.0;
    struct lk_assembly sk;
    ASSERT_EQ(skeleton_from_fourbar(&sk, la, lb, lc, ld), 0);
    struct lk_candidates cs;
    struct lk_error err;
    int m = lk_assembly_find_motor(&sk, "rocker-joint");
    ASSERT_EQ(lk_candidates_search(&sk, m, 1, 2, NULL, 1, 0, &cs, &err), 0);
    ASSERT(cs.n >= 1);
    const struct lk_candidate *best = NULL;
    for (int i = 0; i < cs.n; i++)
        if (cs.items[i].valid && cs.items[i].min.variance < 1e-12) {
            best = &cs.items[i];
            break;
        }
    ASSERT(best != NULL);
    /* It is the coupler: pins at (a, 0) on the crank and (c, 0) on the rocker. */
    ASSERT_NEAR(best->min.qa[0], la, 1e-6);
    ASSERT_NEAR(best->min.qa[1], 0, 1e-6);
    ASSERT_NEAR(best->min.qb[0], lc, 1e-6);
    ASSERT_NEAR(best->min.qb[1], 0, 1e-6);
    ASSERT_NEAR(best->min.length, lb, 1e-6);
    ASSERT_LT(best->marker_rms, 1e-6);
    ASSERT_LT(best->state_rms, 1e-6);
    /* Committing it reproduces the motion: the committed file alone says so. */
    char *text = lk_io_write_assembly(&best->assembly);
    struct lk_assembly back;
    ASSERT_EQ(lk_io_read_assembly(text, strlen(text), &back, &err), 0);
    ASSERT_EQ(lk_assembly_joint_motors(&back), 0);
    ASSERT(back.has_target);
    struct lk_motion mb;
    double rms, max;
    ASSERT_EQ(lk_simulate(&back, NULL, &mb, NULL), 0);
    ASSERT(mb.valid);
    ASSERT_EQ(lk_marker_errors(&back, &mb, &back.target, &rms, &max), 0);
    ASSERT_LT(max, 1e-6);
    lk_motion_release(&mb);
    lk_assembly_release(&back);
    free(text);
    lk_candidates_release(&cs);
    lk_assembly_release(&sk);
    return 0;
}

static int same_candidates(const struct lk_candidates *x, const struct lk_candidates *y,
                           double s)
{
    if (x->n != y->n)
        TEST_FAIL("%d vs %d candidates", x->n, y->n);
    for (int i = 0; i < x->n; i++) {
        const struct lk_candidate *p = &x->items[i], *q = &y->items[i];
        ASSERT_EQ(p->min.a, q->min.a);
        ASSERT_EQ(p->min.b, q->min.b);
        ASSERT_EQ(p->valid, q->valid);
        for (int k = 0; k < 2; k++) {
            ASSERT_NEAR(q->min.qa[k], s * p->min.qa[k], 1e-7 * s * 100);
            ASSERT_NEAR(q->min.qb[k], s * p->min.qb[k], 1e-7 * s * 100);
        }
        ASSERT_NEAR(q->min.length, s * p->min.length, 1e-7 * s * p->min.length);
        ASSERT_NEAR(q->min.variance, p->min.variance, 1e-6 * p->min.variance + 1e-15);
        if (p->valid) {
            ASSERT_NEAR(q->marker_rms, p->marker_rms, 1e-6 * p->marker_rms + 1e-12);
            ASSERT_NEAR(q->sigma_min_min, p->sigma_min_min, 1e-6 * p->sigma_min_min);
        }
    }
    return 0;
}

TEST(search_invariance_and_threads)
{
    struct lk_assembly a, b;
    ASSERT_EQ(fx_character(&a, "satyr-leg.json"), 0);
    ASSERT_EQ(lk_assembly_copy(&b, &a), 0);
    fx_transform(&b, 1000, -0.9, 5e4, 321);
    int m = lk_assembly_find_motor(&a, "shin-joint");
    struct lk_candidates c1, c2, c3;
    struct lk_error err;
    ASSERT_EQ(lk_candidates_search(&a, m, -1, -1, NULL, 1, 0, &c1, &err), 0);
    ASSERT_EQ(lk_candidates_search(&a, m, -1, -1, NULL, 2, 0, &c2, &err), 0);
    ASSERT_EQ(lk_candidates_search(&b, m, -1, -1, NULL, 2, 0, &c3, &err), 0);
    ASSERT(c1.valid >= 3);
    /* Threads change nothing, to the bit. */
    ASSERT_EQ(c1.n, c2.n);
    for (int i = 0; i < c1.n; i++) {
        const struct lk_minimum *p = &c1.items[i].min, *q = &c2.items[i].min;
        ASSERT(p->a == q->a && p->b == q->b && p->iterations == q->iterations);
        ASSERT(memcmp(p->qa, q->qa, sizeof p->qa) == 0 && memcmp(p->qb, q->qb, sizeof p->qb) == 0);
        ASSERT(p->length == q->length && p->variance == q->variance &&
               p->objective == q->objective);
        ASSERT(c1.items[i].marker_rms == c2.items[i].marker_rms ||
               (isinf(c1.items[i].marker_rms) && isinf(c2.items[i].marker_rms)));
    }
    /* Scale, rotation and translation give the same candidates, transformed. */
    if (same_candidates(&c1, &c3, 1000))
        return 1;
    lk_candidates_release(&c1);
    lk_candidates_release(&c2);
    lk_candidates_release(&c3);
    lk_assembly_release(&a);
    lk_assembly_release(&b);
    return 0;
}

TEST(search_valid_candidates_resimulate_from_file)
{
    const char *names[] = {"satyr-leg.json", "dragon-neck.json", "arm-wave.json"};
    for (size_t f = 0; f < 3; f++) {
        struct lk_assembly a;
        ASSERT_EQ(fx_character(&a, names[f]), 0);
        for (int m = 0; m < a.n_motors; m++) {
            if (a.motors[m].kind != LK_MOTOR_ANGLES)
                continue;
            struct lk_candidates cs;
            struct lk_error err;
            ASSERT_EQ(lk_candidates_search(&a, m, -1, -1, NULL, 2, 0, &cs, &err), 0);
            for (int i = 0; i < cs.n; i++) {
                if (!cs.items[i].valid)
                    continue;
                char *text = lk_io_write_assembly(&cs.items[i].assembly);
                struct lk_assembly back;
                struct lk_motion mb;
                ASSERT_EQ(lk_io_read_assembly(text, strlen(text), &back, &err), 0);
                ASSERT_EQ(lk_simulate(&back, NULL, &mb, NULL), 0);
                if (!mb.valid)
                    TEST_FAIL("%s motor %s candidate %d does not re-simulate", names[f],
                              a.motors[m].id, i);
                ASSERT_EQ(lk_assembly_joint_motors(&back), lk_assembly_joint_motors(&a) - 1);
                ASSERT_EQ(back.n_comps, a.n_comps + 1);
                double rms, max;
                ASSERT_EQ(lk_marker_errors(&back, &mb, &back.target, &rms, &max), 0);
                ASSERT_NEAR(rms, cs.items[i].marker_rms, 1e-9);
                lk_motion_release(&mb);
                lk_assembly_release(&back);
                free(text);
            }
            lk_candidates_release(&cs);
        }
        lk_assembly_release(&a);
    }
    return 0;
}

TEST(search_pair_rules)
{
    struct lk_assembly a;
    ASSERT_EQ(fx_character(&a, "satyr-leg.json"), 0);
    struct lk_error err;
    /* The driver and a finished motor are refused. */
    ASSERT(lk_search_new(&a, a.driver, &err) == NULL);
    ASSERT_CONTAINS(err.text, "phase driver");
    int m = lk_assembly_find_motor(&a, "foot-joint");
    struct lk_search *s = lk_search_new(&a, m, &err);
    ASSERT(s);
    char why[200];
    int body = 0, thigh = 1, shin = 2, foot = 3, crank = 4;
    ASSERT(!lk_search_pair_ok(s, shin, foot, why, sizeof why));
    ASSERT_CONTAINS(why, "already pinned together");
    ASSERT(!lk_search_pair_ok(s, body, thigh, why, sizeof why));
    ASSERT_CONTAINS(why, "already pinned together");
    /* Thigh and crank both ignore the ankle motor: they move together under it. */
    ASSERT(!lk_search_pair_ok(s, thigh, crank, why, sizeof why));
    ASSERT_CONTAINS(why, "move together");
    ASSERT(!lk_search_pair_ok(s, body, shin, why, sizeof why));
    ASSERT(lk_search_pair_ok(s, thigh, foot, why, sizeof why));
    ASSERT(lk_search_pair_ok(s, body, foot, why, sizeof why));
    ASSERT(lk_search_pair_ok(s, crank, foot, why, sizeof why));
    int pairs[64];
    ASSERT_EQ(lk_search_pairs(s, pairs, 32), 3);
    lk_search_free(s);
    lk_assembly_release(&a);
    return 0;
}

TEST(search_auxiliary_dyad_follows)
{
    struct lk_assembly a;
    ASSERT_EQ(fx_character(&a, "satyr-leg.json"), 0);
    int thigh = 1, shin = 2;
    double qa[2] = {50, 0}, qb[2] = {40, 0}, joint[2];
    lk_auxiliary_default_joint(&a, thigh, qa, shin, qb, joint);
    struct lk_error err;
    ASSERT_EQ(lk_add_auxiliary(&a, thigh, qa, shin, qb, joint, 0, &err), 0);
    ASSERT_EQ(a.n_comps, 7);
    ASSERT_EQ(lk_assembly_check(&a, &err), 0);
    struct lk_motion m;
    ASSERT_EQ(lk_simulate(&a, NULL, &m, NULL), 0);
    ASSERT(m.valid);
    ASSERT_EQ(a.comps[5].role, LK_ROLE_AUXILIARY);
    ASSERT_EQ(a.comps[5].optimize, 0);
    /* The dyad's joint stays at fixed distances from both attachment points. */
    double l1 = a.comps[5].segment[1][0], l2 = a.comps[6].segment[1][0];
    for (int j = 0; j < m.samples; j++) {
        double wa[2], wb[2], wj[2], e[2] = {l1, 0};
        lk_world_point(m.states + (j * 7 + thigh) * 3, qa, wa);
        lk_world_point(m.states + (j * 7 + shin) * 3, qb, wb);
        lk_world_point(m.states + (j * 7 + 5) * 3, e, wj);
        ASSERT_NEAR(hypot(wj[0] - wa[0], wj[1] - wa[1]), l1, 1e-9);
        ASSERT_NEAR(hypot(wj[0] - wb[0], wj[1] - wb[1]), l2, 1e-9);
    }
    /* A joint on an attachment point is refused (a link of zero length), and so is one
       in line with the two points, between them or beyond them (a singular pose). */
    double wa[2], wb[2];
    lk_world_point(a.comps[thigh].state, qa, wa);
    lk_world_point(a.comps[shin].state, qb, wb);
    ASSERT_LT(1.0, hypot(wb[0] - wa[0], wb[1] - wa[1]));
    int n_comps = a.n_comps;
    ASSERT_EQ(lk_add_auxiliary(&a, thigh, qa, shin, qb, wa, 1, &err), LK_EINVAL);
    ASSERT_CONTAINS(err.text, "coincides with an attachment point");
    for (int k = 0; k < 2; k++) {
        double t = k ? 1.75 : 0.5, line[2] = {wa[0] + t * (wb[0] - wa[0]),
                                             wa[1] + t * (wb[1] - wa[1])};
        ASSERT_EQ(lk_add_auxiliary(&a, thigh, qa, shin, qb, line, 1, &err), LK_EINVAL);
        ASSERT_CONTAINS(err.text, "in line with the two attachment points");
    }
    ASSERT_EQ(a.n_comps, n_comps);
    lk_motion_release(&m);
    lk_assembly_release(&a);
    return 0;
}
