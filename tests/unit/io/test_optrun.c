/*
 * Tests of global optimization (server/core/objective.c, server/run/optrun.c): the design
 * space, the objective at an exact design, E_joint's value on a hand-computed case, its
 * gradient and its pull on the pins, recovery of a perturbed design, independence from
 * the number of threads, and a bit-identical continuation from a checkpoint.
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "../core/fixtures.h"
#include "../test.h"
#include "lk/candidates.h"
#include "lk/optrun.h"

/* The four-bar recovered from its own motion: crank, rocker and the exact coupler link,
 * with the four-bar's motion as target. */
static int exact_design(struct lk_assembly *out)
{
    struct lk_assembly fb;
    struct lk_motion m;
    if (fx_fourbar(&fb, 1.0, 3.2, 2.5, 3.0, 0.4, 1, 64) || lk_simulate(&fb, NULL, &m, NULL))
        return -1;
    /* Motion as a skeleton: drop the coupler, drive the rocker by its angles. */
    struct lk_assembly sk;
    lk_assembly_init(&sk);
    sk.samples = 64;
    double z[3] = {0, 0, 0}, o[2] = {0, 0}, pd[2] = {3.0, 0}, tip[2] = {2.5, 0};
    lk_assembly_add_component(&sk, "ground", z, LK_ROLE_BODY, 1);
    lk_assembly_add_component(&sk, "crank", fb.comps[1].state, LK_ROLE_DRIVER, 0);
    lk_assembly_add_component(&sk, "rocker", fb.comps[3].state, LK_ROLE_BONE, 0);
    sk.comps[2].has_segment = 1;
    sk.comps[2].segment[1][0] = 2.5;
    lk_assembly_add_pin(&sk, "axle", 0, o, 1, o);
    lk_assembly_add_pin(&sk, "rocker-joint", 0, pd, 2, o);
    double ang[64];
    for (int j = 0; j < 64; j++)
        ang[j] = m.states[(j * 4 + 3) * 3];
    lk_assembly_add_motor_angles(&sk, "rocker-joint", 1, ang, 64);
    sk.driver = lk_assembly_add_motor_speed(&sk, "driver", 0, 1.0, 0.4);
    lk_assembly_add_marker(&sk, "tip", 2, tip);
    struct lk_motion ms;
    lk_simulate(&sk, NULL, &ms, NULL);
    struct lk_target t;
    lk_target_from_motion(&t, &sk, &ms);
    double qa[2] = {1.0, 0}, qb[2] = {2.5, 0};
    int rc = lk_replace_motor(&sk, 0, 1, qa, 2, qb, 3.2, &t, out);
    lk_target_release(&t);
    lk_motion_release(&ms);
    lk_motion_release(&m);
    lk_assembly_release(&sk);
    lk_assembly_release(&fb);
    return rc;
}

TEST(optrun_design_space_and_exact_objective)
{
    struct lk_assembly a;
    ASSERT_EQ(exact_design(&a), 0);
    struct lk_design_space sp;
    struct lk_error err;
    ASSERT_EQ(lk_design_space_init(&sp, &a, a.target.characteristic_length, &err), 0);
    /* The link's length, and both partner points (crank, rocker): 1 + 2 + 2. */
    ASSERT_EQ(sp.n, 5);
    ASSERT_EQ(sp.n_joints, 2);
    double x[5], y[5];
    lk_design_space_get(&sp, &a, x);
    lk_design_space_set(&sp, &a, x);
    lk_design_space_get(&sp, &a, y);
    for (int i = 0; i < 5; i++)
        ASSERT_NEAR(x[i], y[i], 1e-15);
    struct lk_evaluator *e = lk_evaluator_new(&a, &a.target, &sp, NULL, &err);
    ASSERT(e);
    struct lk_objective_terms t;
    ASSERT_EQ(lk_evaluate(e, x, &t), 0);
    ASSERT(t.valid);
    ASSERT_LT(t.marker, 1e-16);
    ASSERT_LT(t.state, 1e-16);
    ASSERT_LT(t.marker_rms, 1e-8);
    /* The rocker pin sits on the rocker's segment end: no joint cost from it. */
    ASSERT(t.singular > 0 && t.singular < 1);
    /* A longer link changes the motion: the terms see it. */
    x[0] *= 1.05;
    ASSERT_EQ(lk_evaluate(e, x, &t), 0);
    ASSERT(t.marker > 1e-6);
    lk_evaluator_free(e);
    lk_design_space_release(&sp);
    lk_assembly_release(&a);
    return 0;
}

/* ---------------------------------------------------------------- E_joint */

/* Index in `sp` of the u coordinate of the partner attachment on component `id` (v
 * follows it), or -1. */
static int partner_param(const struct lk_design_space *sp, const struct lk_assembly *a,
                         const char *id)
{
    for (int i = 0; i < sp->n; i++) {
        const struct lk_param *p = &sp->params[i];
        const struct lk_pin *pin = &a->pins[p->pin];
        if (p->coord == 0 && strcmp(a->comps[p->side ? pin->b : pin->a].id, id) == 0)
            return i;
    }
    return -1;
}

/* Distance of the point `q` (local) from the segment of component `c`. */
static double segment_distance(const struct lk_component *c, const double q[2])
{
    const double *p0 = c->segment[0], *p1 = c->segment[1];
    double dx = p1[0] - p0[0], dy = p1[1] - p0[1];
    double u = ((q[0] - p0[0]) * dx + (q[1] - p0[1]) * dy) / (dx * dx + dy * dy);
    u = u < 0 ? 0 : u > 1 ? 1 : u;
    return hypot(q[0] - p0[0] - u * dx, q[1] - p0[1] - u * dy);
}

/*
 * The exact design with a segment on the crank too, its design space, and parameters `x`
 * with the two partner pins moved off their segments by hand: the crank's from (1, 0) to
 * (0.6, -0.02), 0.02 from the crank's segment (0,0)-(1,0) above its middle, and the
 * rocker's from (2.5, 0) to (2.53, 0.04), 0.05 beyond the end of (0,0)-(2.5,0).
 */
static int joint_case(struct lk_assembly *a, struct lk_design_space *sp, double *x, int *ic,
                      int *ir)
{
    if (exact_design(a))
        return -1;
    int crank = lk_assembly_find_component(a, "crank");
    a->comps[crank].has_segment = 1;
    a->comps[crank].segment[0][0] = a->comps[crank].segment[0][1] = 0;
    a->comps[crank].segment[1][0] = 1.0;
    a->comps[crank].segment[1][1] = 0;
    if (lk_design_space_init(sp, a, a->target.characteristic_length, NULL))
        return -1;
    *ic = partner_param(sp, a, "crank");
    *ir = partner_param(sp, a, "rocker");
    if (*ic < 0 || *ir < 0 || sp->n > 16)
        return -1;
    lk_design_space_get(sp, a, x);
    double L = sp->L0;
    x[*ic] = 0.6 / L;
    x[*ic + 1] = -0.02 / L;
    x[*ir] = 2.53 / L;
    x[*ir + 1] = 0.04 / L;
    return 0;
}

/* E_joint = joint_scale * sum over partner pins of (d / L0)^2 / 2 (lk/optimize.h). */
TEST(optrun_joint_term_value_and_gradient)
{
    struct lk_assembly a;
    struct lk_design_space sp;
    double x[16];
    int ic, ir;
    ASSERT_EQ(joint_case(&a, &sp, x, &ic, &ir), 0);
    ASSERT_EQ(sp.n_joints, 2);
    double L = sp.L0, s = 2e-4;
    ASSERT_NEAR(L, a.target.characteristic_length, 0);
    struct lk_objective_weights w;
    lk_objective_defaults(&w);
    ASSERT_NEAR(w.joint_scale, s, 0);
    struct lk_error err;
    struct lk_evaluator *e = lk_evaluator_new(&a, &a.target, &sp, &w, &err);
    ASSERT(e);
    struct lk_objective_terms t;
    ASSERT_EQ(lk_evaluate(e, x, &t), 0);
    double want = s * 0.5 * (0.02 * 0.02 + 0.05 * 0.05) / (L * L);
    ASSERT_NEAR(t.joint, want, 1e-12 * want);
    ASSERT(t.valid);
    ASSERT_NEAR(t.total,
                w.marker * t.marker + w.state * t.state + w.joint * t.joint +
                    w.singular * t.singular,
                1e-12 * t.total);
    /* On their segments the pins cost nothing. */
    double y[16];
    memcpy(y, x, sizeof y);
    y[ic + 1] = 0;
    y[ir] = 1.7 / L;
    y[ir + 1] = 0;
    ASSERT_EQ(lk_evaluate(e, y, &t), 0);
    ASSERT_NEAR(t.joint, 0, 1e-30); /* rounding in the projection */
    /* The gradient, by central differences (exact for a quadratic up to rounding):
       s (x - c / L) with c the nearest point of the segment, (2.5, 0) for the rocker's,
       (0.6, 0) for the crank's. */
    const double grad[4] = {s * 0.03 / L, s * 0.04 / L, 0, s * -0.02 / L};
    const int at[4] = {ir, ir + 1, ic, ic + 1};
    for (int k = 0; k < 4; k++) {
        double h = 1e-6, fp, fm;
        memcpy(y, x, sizeof y);
        y[at[k]] += h;
        ASSERT_EQ(lk_evaluate(e, y, &t), 0);
        fp = t.joint;
        y[at[k]] -= 2 * h;
        ASSERT_EQ(lk_evaluate(e, y, &t), 0);
        fm = t.joint;
        ASSERT_NEAR((fp - fm) / (2 * h), grad[k], 1e-7 * s / L);
    }
    lk_evaluator_free(e);
    lk_design_space_release(&sp);
    lk_assembly_release(&a);
    return 0;
}

/* Minimising E_joint alone (the other weights 0): a few generations pull both partner
 * pins onto their segments. */
TEST(optrun_joint_term_pulls_pins_to_segments)
{
    struct lk_assembly a;
    struct lk_design_space sp;
    double x[16];
    int ic, ir;
    ASSERT_EQ(joint_case(&a, &sp, x, &ic, &ir), 0);
    lk_design_space_set(&sp, &a, x);
    struct lk_optrun_options opt;
    lk_optrun_defaults(&opt);
    opt.evals = 400;
    opt.seed = 5;
    opt.weights.marker = opt.weights.state = opt.weights.singular = 0;
    opt.weights.joint = 1;
    struct lk_optrun_result r;
    struct lk_error err;
    ASSERT_EQ(lk_optrun(&a, NULL, &opt, &r, &err), 0);
    double want = 2e-4 * 0.5 * (0.02 * 0.02 + 0.05 * 0.05) / (sp.L0 * sp.L0);
    ASSERT_NEAR(r.before.joint, want, 1e-12 * want);
    ASSERT_LT(r.after.joint, 1e-3 * r.before.joint);
    ASSERT(r.after.valid);
    const struct lk_pin *pc = &r.assembly.pins[sp.params[ic].pin];
    const struct lk_pin *pr = &r.assembly.pins[sp.params[ir].pin];
    int crank = lk_assembly_find_component(&a, "crank");
    int rocker = lk_assembly_find_component(&a, "rocker");
    double dc = segment_distance(&r.assembly.comps[crank], sp.params[ic].side ? pc->qb : pc->qa);
    double dr = segment_distance(&r.assembly.comps[rocker], sp.params[ir].side ? pr->qb : pr->qa);
    ASSERT_LT(dc, 0.03 * 0.02);
    ASSERT_LT(dr, 0.03 * 0.05);
    lk_optrun_result_release(&r);
    lk_design_space_release(&sp);
    lk_assembly_release(&a);
    return 0;
}

static void perturb(struct lk_assembly *a)
{
    for (int k = 0; k < a->n_pins; k++)
        if (a->comps[a->pins[k].b].role == LK_ROLE_LINK) {
            a->pins[k].qa[0] += 0.08;
            a->pins[k].qa[1] -= 0.05;
        }
}

/* The perturbed exact design in `a`, and run options of `evals` evaluations from `seed`. */
static int perturbed_run(struct lk_assembly *a, struct lk_optrun_options *opt, long long evals,
                         uint64_t seed)
{
    if (exact_design(a))
        return -1;
    perturb(a);
    lk_optrun_defaults(opt);
    opt->evals = evals;
    opt->seed = seed;
    return 0;
}

TEST(optrun_recovers_perturbed_design)
{
    struct lk_assembly a;
    struct lk_optrun_options opt;
    ASSERT_EQ(perturbed_run(&a, &opt, 1500, 3), 0);
    struct lk_optrun_result r;
    struct lk_error err;
    ASSERT_EQ(lk_optrun(&a, NULL, &opt, &r, &err), 0);
    ASSERT(r.before.valid && r.after.valid);
    ASSERT(r.before.marker_rms > 1e-2);
    ASSERT_LT(r.after.marker_rms, 0.1 * r.before.marker_rms);
    ASSERT_LT(r.after.total, r.before.total);
    /* The written mechanism scores what the run reported. */
    struct lk_design_space sp;
    ASSERT_EQ(lk_design_space_init(&sp, &r.assembly, r.assembly.target.characteristic_length,
                                   &err),
              0);
    struct lk_evaluator *e = lk_evaluator_new(&r.assembly, &r.assembly.target, &sp, NULL, &err);
    double x[16];
    lk_design_space_get(&sp, &r.assembly, x);
    struct lk_objective_terms t;
    ASSERT_EQ(lk_evaluate(e, x, &t), 0);
    ASSERT_NEAR(t.marker_rms, r.after.marker_rms, 1e-9);
    lk_evaluator_free(e);
    lk_design_space_release(&sp);
    lk_optrun_result_release(&r);
    lk_assembly_release(&a);
    return 0;
}

struct stop_at {
    long long gen;
    void *blob;
    size_t n;
};

static int stop_progress(void *ctx, const struct lk_optrun_progress *p)
{
    struct stop_at *s = ctx;
    return s->gen > 0 && p->generation >= s->gen;
}

static void keep_blob(void *ctx, const void *blob, size_t n)
{
    struct stop_at *s = ctx;
    free(s->blob);
    s->blob = malloc(n);
    memcpy(s->blob, blob, n);
    s->n = n;
}

TEST(optrun_threads_and_resume_are_bit_identical)
{
    struct lk_assembly a;
    struct lk_optrun_options opt;
    ASSERT_EQ(perturbed_run(&a, &opt, 600, 11), 0);
    struct lk_optrun_result r1, r2, r3, r4;
    struct lk_error err;
    ASSERT_EQ(lk_optrun(&a, NULL, &opt, &r1, &err), 0);
    opt.threads = 2;
    ASSERT_EQ(lk_optrun(&a, NULL, &opt, &r2, &err), 0);
    ASSERT_EQ(r1.evaluations, r2.evaluations);
    ASSERT(r1.after.total == r2.after.total);
    for (int k = 0; k < a.n_pins; k++) {
        ASSERT(memcmp(r1.assembly.pins[k].qa, r2.assembly.pins[k].qa, 2 * sizeof(double)) == 0);
        ASSERT(memcmp(r1.assembly.pins[k].qb, r2.assembly.pins[k].qb, 2 * sizeof(double)) == 0);
    }
    /* Interrupt after 7 generations, resume from the checkpoint: the same end. */
    struct stop_at st = {.gen = 7};
    opt.progress = stop_progress;
    opt.checkpoint = keep_blob;
    opt.ctx = &st;
    ASSERT_EQ(lk_optrun(&a, NULL, &opt, &r3, &err), 0);
    ASSERT(r3.canceled);
    ASSERT(st.blob != NULL);
    st.gen = 0;
    opt.resume = st.blob;
    opt.resume_len = st.n;
    void *keep = st.blob;
    st.blob = NULL; /* keep_blob() replaces it as the run goes on */
    ASSERT_EQ(lk_optrun(&a, NULL, &opt, &r4, &err), 0);
    ASSERT(!r4.canceled);
    ASSERT_EQ(r4.evaluations, r1.evaluations);
    ASSERT(r4.after.total == r1.after.total);
    for (int k = 0; k < a.n_pins; k++)
        ASSERT(memcmp(r1.assembly.pins[k].qa, r4.assembly.pins[k].qa, 2 * sizeof(double)) == 0);
    /* A checkpoint of another mechanism is refused. */
    struct lk_assembly other;
    ASSERT_EQ(lk_assembly_copy(&other, &a), 0);
    other.pins[0].qa[0] += 1e-3;
    struct lk_optrun_result r5;
    opt.resume = keep;
    ASSERT(lk_optrun(&other, NULL, &opt, &r5, &err) != 0);
    ASSERT_CONTAINS(err.text, "another mechanism");
    free(keep);
    free(st.blob);
    lk_optrun_result_release(&r1);
    lk_optrun_result_release(&r2);
    lk_optrun_result_release(&r3);
    lk_optrun_result_release(&r4);
    lk_assembly_release(&other);
    lk_assembly_release(&a);
    return 0;
}
