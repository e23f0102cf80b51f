/*
 * Tests of the kinematic solver (server/core/solve.c): closed forms, the shared
 * characters, invariance under similarity transforms, singular poses and locks, and
 * sigma_min against an SVD of a Jacobian the test builds on its own.
 */
#include <lapacke.h>
#include <math.h>
#include <stdlib.h>

#include "../test.h"
#include "fixtures.h"
#include "lk/solve.h"

/* ---------------------------------------------------------------- independent reference */

/*
 * The constraints exactly as FORMAT.md states them, written again here from the text
 * (pins: world points coincide; motors: alpha_b - alpha_a - m(t); fixed: state - state0),
 * in normalised units, for a Jacobian by central differences.
 */
static void ref_constraints(const struct lk_assembly *a, const double *sn, double L,
                            double t, double *c)
{
    int r = 0;
    for (int k = 0; k < a->n_pins; k++) {
        const struct lk_pin *p = &a->pins[k];
        double qa[2] = {p->qa[0] / L, p->qa[1] / L}, qb[2] = {p->qb[0] / L, p->qb[1] / L};
        double wa[2], wb[2];
        lk_world_point(sn + 3 * p->a, qa, wa);
        lk_world_point(sn + 3 * p->b, qb, wb);
        c[r++] = wa[0] - wb[0];
        c[r++] = wa[1] - wb[1];
    }
    for (int k = 0; k < a->n_motors; k++) {
        const struct lk_pin *p = &a->pins[a->motors[k].pin];
        c[r++] = sn[3 * p->b] - sn[3 * p->a] - lk_motor_angle(&a->motors[k], t, NULL);
    }
    for (int i = 0; i < a->n_comps; i++)
        if (a->comps[i].fixed)
            for (int j = 0; j < 3; j++)
                c[r++] = sn[3 * i + j] - (j ? a->comps[i].state[j] / L : a->comps[i].state[0]);
}

/* sigma_min of the central-difference Jacobian at world states `st`, by dgesdd. */
static double ref_sigma_min(const struct lk_assembly *a, const double *st, double L)
{
    int m = 3 * a->n_comps;
    double *sn = malloc(sizeof(double) * m), *J = malloc(sizeof(double) * m * m);
    double *cp = malloc(sizeof(double) * m), *cm = malloc(sizeof(double) * m);
    double *sv = malloc(sizeof(double) * m);
    for (int i = 0; i < a->n_comps; i++) {
        sn[3 * i] = st[3 * i];
        sn[3 * i + 1] = st[3 * i + 1] / L;
        sn[3 * i + 2] = st[3 * i + 2] / L;
    }
    const double h = 1e-6;
    for (int col = 0; col < m; col++) {
        double keep = sn[col];
        sn[col] = keep + h;
        ref_constraints(a, sn, L, 0.0, cp);
        sn[col] = keep - h;
        ref_constraints(a, sn, L, 0.0, cm);
        sn[col] = keep;
        for (int row = 0; row < m; row++)
            J[col * m + row] = (cp[row] - cm[row]) / (2 * h);
    }
    LAPACKE_dgesdd(LAPACK_COL_MAJOR, 'N', m, m, J, m, sv, NULL, 1, NULL, 1);
    double out = sv[m - 1];
    free(sn);
    free(J);
    free(cp);
    free(cm);
    free(sv);
    return out;
}

static const double *state_at(const struct lk_motion *m, int j, int comp)
{
    return m->states + ((size_t)j * m->n_comps + comp) * 3;
}

/* ---------------------------------------------------------------- four-bar */

/*
 * Freudenstein's equation K1 cos th4 - K2 cos th2 + K3 = cos(th2 - th4) for the rocker
 * and its coupler counterpart, solved in closed form (half-angle substitution), on the
 * branch `sign`.
 */
static void freudenstein(double a, double b, double c, double d, double th2, int sign,
                         double *th3, double *th4)
{
    double K1 = d / a, K2 = d / c, K3 = (a * a - b * b + c * c + d * d) / (2 * a * c);
    double K4 = d / b, K5 = (c * c - d * d - a * a - b * b) / (2 * a * b);
    double A = cos(th2) - K1 - K2 * cos(th2) + K3, B = -2 * sin(th2);
    double C = K1 - (K2 + 1) * cos(th2) + K3;
    double D = cos(th2) - K1 + K4 * cos(th2) + K5, E = -2 * sin(th2);
    double F = K1 + (K4 - 1) * cos(th2) + K5;
    *th4 = 2 * atan2(-B + sign * sqrt(B * B - 4 * A * C), 2 * A);
    *th3 = 2 * atan2(-E + sign * sqrt(E * E - 4 * D * F), 2 * D);
}

TEST(solve_fourbar_freudenstein)
{
    const double a = 1.0, b = 3.2, c = 2.5, d = 3.0, th0 = 0.4;
    struct lk_assembly as;
    ASSERT_EQ(fx_fourbar(&as, a, b, c, d, th0, 1, 100), 0);
    struct lk_motion m;
    struct lk_error err;
    ASSERT_EQ(lk_simulate(&as, NULL, &m, &err), 0);
    ASSERT(m.valid);
    ASSERT_EQ(m.solved, 100);
    /* Which closed-form branch is the fixture's? The one matching at t = 0. */
    double t3, t4, best = INFINITY;
    int sign = 1;
    for (int sg = -1; sg <= 1; sg += 2) {
        freudenstein(a, b, c, d, th0, sg, &t3, &t4);
        double e = fabs(remainder(t4 - state_at(&m, 0, 3)[0], 2 * M_PI));
        if (e < best)
            best = e, sign = sg;
    }
    double worst = 0;
    for (int j = 0; j < 100; j++) {
        double th2 = th0 + 2 * M_PI * j / 100.0;
        freudenstein(a, b, c, d, th2, sign, &t3, &t4);
        /* The identity itself holds for the closed form... */
        double K1 = d / a, K2 = d / c, K3 = (a * a - b * b + c * c + d * d) / (2 * a * c);
        ASSERT_NEAR(K1 * cos(t4) - K2 * cos(th2) + K3, cos(th2 - t4), 1e-12);
        /* ...and the simulation matches it. */
        worst = fmax(worst, fabs(remainder(state_at(&m, j, 1)[0] - th2, 2 * M_PI)));
        worst = fmax(worst, fabs(remainder(state_at(&m, j, 2)[0] - t3, 2 * M_PI)));
        worst = fmax(worst, fabs(remainder(state_at(&m, j, 3)[0] - t4, 2 * M_PI)));
    }
    ASSERT_LT(worst, 1e-9);
    ASSERT_LT(m.closure, 1e-9);
    lk_motion_release(&m);
    lk_assembly_release(&as);
    return 0;
}

TEST(solve_fourbar_sigma_matches_svd)
{
    struct lk_assembly as;
    ASSERT_EQ(fx_fourbar(&as, 1.0, 3.2, 2.5, 3.0, 0.4, 1, 64), 0);
    struct lk_motion m, exact;
    struct lk_sim_options ex = {.flags = LK_SIM_EXACT_SIGMA};
    ASSERT_EQ(lk_simulate(&as, NULL, &m, NULL), 0);
    ASSERT_EQ(lk_simulate(&as, &ex, &exact, NULL), 0);
    for (int j = 0; j < 64; j++) {
        double ref = ref_sigma_min(&as, state_at(&m, j, 0), m.characteristic_length);
        ASSERT_NEAR(m.sigma_min[j], ref, 1e-7 * ref + 1e-9);
        ASSERT_NEAR(exact.sigma_min[j], ref, 1e-7 * ref + 1e-9);
    }
    lk_motion_release(&m);
    lk_motion_release(&exact);
    lk_assembly_release(&as);
    return 0;
}

/* ---------------------------------------------------------------- characters */

static const char *const CHARACTERS[] = {"arm-wave.json",   "dragon-neck.json",
                                         "dragon-tail.json", "dragon-wing.json",
                                         "lanternino.json",  "satyr-leg.json"};

TEST(solve_characters_reproduce_input)
{
    for (size_t f = 0; f < sizeof CHARACTERS / sizeof *CHARACTERS; f++) {
        struct lk_assembly a;
        ASSERT_EQ(fx_character(&a, CHARACTERS[f]), 0);
        struct lk_motion m;
        struct lk_error err;
        ASSERT_EQ(lk_simulate(&a, NULL, &m, &err), 0);
        if (!m.valid)
            TEST_FAIL("%s: not valid (%d events)", CHARACTERS[f], m.n_events);
        ASSERT_EQ(m.n_events, 0);
        ASSERT_LT(m.closure, 1e-9);
        for (int k = 0; k < a.n_motors; k++) {
            const struct lk_motor *mo = &a.motors[k];
            const struct lk_pin *p = &a.pins[mo->pin];
            for (int j = 0; j < a.samples; j++) {
                double rel = state_at(&m, j, p->b)[0] - state_at(&m, j, p->a)[0];
                double want = mo->kind == LK_MOTOR_ANGLES
                                  ? mo->angles[j]
                                  : mo->offset + 2 * M_PI * mo->speed * j / a.samples;
                ASSERT_NEAR(remainder(rel - want, 2 * M_PI), 0.0, 1e-11);
            }
        }
        /* Pins coincide at every sample. */
        for (int j = 0; j < a.samples; j++)
            for (int k = 0; k < a.n_pins; k++) {
                double wa[2], wb[2];
                lk_world_point(state_at(&m, j, a.pins[k].a), a.pins[k].qa, wa);
                lk_world_point(state_at(&m, j, a.pins[k].b), a.pins[k].qb, wb);
                ASSERT_NEAR(hypot(wa[0] - wb[0], wa[1] - wb[1]) / m.characteristic_length,
                            0.0, 1e-11);
            }
        /* sigma_min against the independent SVD, every 7th sample. */
        for (int j = 0; j < a.samples; j += 7) {
            double ref = ref_sigma_min(&a, state_at(&m, j, 0), m.characteristic_length);
            ASSERT_NEAR(m.sigma_min[j], ref, 1e-7 * ref);
        }
        lk_motion_release(&m);
        lk_assembly_release(&a);
    }
    return 0;
}

/* ---------------------------------------------------------------- invariance */

TEST(solve_invariance_scale_rotate_translate)
{
    const double s = 1000, th = 0.7, tx = 1234.5, ty = -987.0;
    for (size_t f = 0; f < sizeof CHARACTERS / sizeof *CHARACTERS; f++) {
        struct lk_assembly a, b, pa, pb;
        ASSERT_EQ(fx_character(&a, CHARACTERS[f]), 0);
        ASSERT_EQ(lk_assembly_copy(&b, &a), 0);
        fx_transform(&b, s, th, tx, ty);
        struct lk_motion ma, mb;
        ASSERT_EQ(lk_simulate(&a, NULL, &ma, NULL), 0);
        ASSERT_EQ(lk_simulate(&b, NULL, &mb, NULL), 0);
        ASSERT_NEAR(mb.characteristic_length, s * ma.characteristic_length,
                    1e-9 * mb.characteristic_length);
        double c = cos(th), sn = sin(th);
        for (int j = 0; j < ma.samples; j++) {
            ASSERT_NEAR(mb.sigma_min[j], ma.sigma_min[j], 1e-9 * ma.sigma_min[j]);
            for (int i = 0; i < a.n_comps; i++) {
                const double *p = state_at(&ma, j, i), *q = state_at(&mb, j, i);
                ASSERT_NEAR(remainder(q[0] - p[0] - th, 2 * M_PI), 0, 1e-9);
                ASSERT_NEAR(q[1], s * (c * p[1] - sn * p[2]) + tx, 1e-9 * s * 100);
                ASSERT_NEAR(q[2], s * (sn * p[1] + c * p[2]) + ty, 1e-9 * s * 100);
            }
        }
        /* Marker errors of a perturbed design against the original motion. */
        struct lk_target ta, tb;
        ASSERT_EQ(lk_target_from_motion(&ta, &a, &ma), 0);
        ASSERT_EQ(lk_target_from_motion(&tb, &b, &mb), 0);
        ASSERT_EQ(lk_assembly_copy(&pa, &a), 0);
        for (int k = 0; k < pa.n_motors; k++)
            if (pa.motors[k].kind == LK_MOTOR_ANGLES)
                for (int j = 0; j < pa.samples; j++)
                    pa.motors[k].angles[j] += 0.03 * sin(2 * M_PI * j / pa.samples + k);
        ASSERT_EQ(lk_assembly_copy(&pb, &pa), 0);
        fx_transform(&pb, s, th, tx, ty);
        struct lk_motion mpa, mpb;
        ASSERT_EQ(lk_simulate(&pa, NULL, &mpa, NULL), 0);
        ASSERT_EQ(lk_simulate(&pb, NULL, &mpb, NULL), 0);
        double ra, xa, rb, xb;
        ASSERT_EQ(lk_marker_errors(&pa, &mpa, &ta, &ra, &xa), 0);
        ASSERT_EQ(lk_marker_errors(&pb, &mpb, &tb, &rb, &xb), 0);
        ASSERT(ra > 1e-4); /* the perturbation shows */
        ASSERT_NEAR(rb, ra, 1e-9 * ra);
        ASSERT_NEAR(xb, xa, 1e-9 * xa);
        lk_target_release(&ta);
        lk_target_release(&tb);
        lk_motion_release(&ma);
        lk_motion_release(&mb);
        lk_motion_release(&mpa);
        lk_motion_release(&mpb);
        lk_assembly_release(&a);
        lk_assembly_release(&b);
        lk_assembly_release(&pa);
        lk_assembly_release(&pb);
    }
    return 0;
}

/* ---------------------------------------------------------------- singular poses, locks */

/*
 * A parallelogram four-bar (a = c, b = d) has all four pins collinear when the crank is
 * at 0 or pi: a change point where the parallelogram and anti-parallelogram branches
 * cross. With theta0 = 0.3 the crank passes pi at t = (pi - 0.3) / 2 pi = 0.4523 and 2 pi
 * at t = 0.9523: between samples 45 and 46, and 95 and 96, of 100.
 */
TEST(solve_toggle_reported_at_sample)
{
    struct lk_assembly as;
    ASSERT_EQ(fx_fourbar(&as, 1.0, 3.0, 1.0, 3.0, 0.3, 1, 100), 0);
    struct lk_motion m;
    ASSERT_EQ(lk_simulate(&as, NULL, &m, NULL), 0);
    ASSERT(!m.valid);
    ASSERT(m.n_events >= 1);
    ASSERT_EQ(m.events[0].kind, LK_EVENT_BRANCH_JUMP);
    ASSERT_EQ(m.events[0].sample, 46);
    /* sigma_min dips towards the toggle. */
    ASSERT_LT(m.sigma_min[45], 0.1 * m.sigma_min[20]);
    lk_motion_release(&m);
    lk_assembly_release(&as);
    return 0;
}

/* A healthy Grashof crank-rocker of the same size reports nothing. */
TEST(solve_grashof_crank_rocker_no_events)
{
    struct lk_assembly as;
    ASSERT_EQ(fx_fourbar(&as, 1.0, 3.0, 2.2, 3.0, 0.3, -1, 100), 0);
    struct lk_motion m;
    ASSERT_EQ(lk_simulate(&as, NULL, &m, NULL), 0);
    ASSERT(m.valid);
    ASSERT_EQ(m.n_events, 0);
    lk_motion_release(&m);
    lk_assembly_release(&as);
    return 0;
}

/*
 * A non-Grashof four-bar (a = 2, b = 1, c = 2, d = 2.5) whose crank can only reach
 * cos theta >= (a^2 + d^2 - (b + c)^2) / (2 a d) = 0.125, theta <= 1.44547. From theta0 =
 * 0.9 it locks at t = (1.44547 - 0.9) / 2 pi = 0.0868: between samples 8 and 9.
 */
TEST(solve_lock_reported_at_sample)
{
    struct lk_assembly as;
    ASSERT_EQ(fx_fourbar(&as, 2.0, 1.0, 2.0, 2.5, 0.9, 1, 100), 0);
    struct lk_motion m;
    ASSERT_EQ(lk_simulate(&as, NULL, &m, NULL), 0);
    ASSERT(!m.valid);
    ASSERT_EQ(m.solved, 9);
    ASSERT(m.n_events >= 1);
    ASSERT_EQ(m.events[m.n_events - 1].kind, LK_EVENT_LOCK);
    ASSERT_EQ(m.events[m.n_events - 1].sample, 9);
    lk_motion_release(&m);
    lk_assembly_release(&as);
    return 0;
}

/* A crank geared at half speed does not return after one turn. */
TEST(solve_no_closure_reported)
{
    struct lk_assembly as;
    ASSERT_EQ(fx_fourbar(&as, 1.0, 3.2, 2.5, 3.0, 0.4, 1, 50), 0);
    as.motors[as.driver].speed = 0.5;
    struct lk_motion m;
    ASSERT_EQ(lk_simulate(&as, NULL, &m, NULL), 0);
    ASSERT(!m.valid);
    ASSERT_EQ(m.n_events, 1);
    ASSERT_EQ(m.events[0].kind, LK_EVENT_NO_CLOSURE);
    ASSERT(m.closure > 0.1);
    lk_motion_release(&m);
    lk_assembly_release(&as);
    return 0;
}

/* An assembly whose pins cannot meet at t = 0 is refused with ENOCONVERGE. */
TEST(solve_cannot_assemble)
{
    struct lk_assembly as;
    ASSERT_EQ(fx_fourbar(&as, 1.0, 3.2, 2.5, 3.0, 0.4, 1, 50), 0);
    as.pins[3].qb[0] = 20.0; /* rocker far too long to close the loop */
    as.pins[2].qa[0] = 50.0;
    struct lk_motion m;
    struct lk_error err;
    int rc = lk_simulate(&as, NULL, &m, &err);
    ASSERT(rc == LK_ENOCONVERGE || rc == LK_ESINGULAR);
    ASSERT_CONTAINS(err.text, "t = 0");
    lk_assembly_release(&as);
    return 0;
}

/* Lanczos on the sparse (KLU) factors agrees with a full SVD at every sample. */
TEST(solve_sigma_lanczos_lanternino)
{
    struct lk_assembly a;
    ASSERT_EQ(fx_character(&a, "lanternino.json"), 0);
    struct lk_motion m, ex;
    struct lk_sim_options exact = {.flags = LK_SIM_EXACT_SIGMA};
    ASSERT_EQ(lk_simulate(&a, NULL, &m, NULL), 0);
    ASSERT_EQ(lk_simulate(&a, &exact, &ex, NULL), 0);
    for (int j = 0; j < m.samples; j++)
        ASSERT_NEAR(m.sigma_min[j], ex.sigma_min[j], 1e-9 * ex.sigma_min[j]);
    lk_motion_release(&m);
    lk_motion_release(&ex);
    lk_assembly_release(&a);
    return 0;
}
