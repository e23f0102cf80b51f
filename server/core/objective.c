/*
 * The global optimization objective (PAPER.md Eq. 5-8) over the design space of a
 * mechanism, and the robustness measure of Fig. 11. See lk/optimize.h for the scaling.
 */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "core/internal.h"
#include "lk/optimize.h"
#include "lk/reach.h"
#include "lk/rng.h"

void lk_objective_defaults(struct lk_objective_weights *w)
{
    w->marker = 100;
    w->state = 100;
    w->joint = 500;
    w->singular = 1;
    w->sigma_ref = 0.01;
    w->joint_scale = 2e-4;
    w->eps = 1e-8;
    w->alpha = 2;
    w->sigma_floor = 0.02;
    w->max_reach = 1.0;
}

/* ---------------------------------------------------------------- design space */

static int is_added(const struct lk_component *c)
{
    return c->role == LK_ROLE_LINK || (c->role == LK_ROLE_AUXILIARY && c->optimize);
}

static double *side_point(struct lk_assembly *a, int pin, int side)
{
    return side ? a->pins[pin].qb : a->pins[pin].qa;
}

static int side_comp(const struct lk_assembly *a, int pin, int side)
{
    return side ? a->pins[pin].b : a->pins[pin].a;
}

static int push(struct lk_design_space *sp, int *cap, struct lk_param p)
{
    if (lk__grow((void **)&sp->params, cap, sp->n + 1, sizeof *sp->params))
        return LK_ENOMEM;
    sp->params[sp->n++] = p;
    return 0;
}

void lk_design_space_release(struct lk_design_space *sp)
{
    free(sp->params);
    free(sp->joint_pin);
    free(sp->joint_side);
    memset(sp, 0, sizeof *sp);
}

int lk_design_space_init(struct lk_design_space *sp, const struct lk_assembly *a, double L0,
                         struct lk_error *err)
{
    lk_error_clear(err);
    memset(sp, 0, sizeof *sp);
    sp->L0 = L0 > 0 ? L0 : lk_assembly_length(a);
    int cap = 0;
    struct lk_assembly *m = (struct lk_assembly *)a; /* side_point() is read-only here */
    sp->joint_pin = malloc(((size_t)a->n_pins * 2 + 1) * sizeof *sp->joint_pin);
    sp->joint_side = malloc(((size_t)a->n_pins * 2 + 1) * sizeof *sp->joint_side);
    if (!sp->joint_pin || !sp->joint_side)
        goto nomem;
    /* Attachments on added components, by their gauge rule. */
    for (int c = 0; c < a->n_comps; c++) {
        if (!is_added(&a->comps[c]))
            continue;
        int seen = 0;
        double first[2] = {0, 0};
        for (int k = 0; k < a->n_pins; k++)
            for (int side = 0; side < 2; side++) {
                if (side_comp(a, k, side) != c)
                    continue;
                const double *q = side_point(m, k, side);
                struct lk_param p = {.pin = k, .side = side};
                if (seen == 0) {
                    first[0] = q[0];
                    first[1] = q[1];
                } else if (seen == 1) {
                    double dx = q[0] - first[0], dy = q[1] - first[1], d = hypot(dx, dy);
                    p.coord = 2;
                    p.origin[0] = first[0];
                    p.origin[1] = first[1];
                    p.dir[0] = d > 0 ? dx / d : 1;
                    p.dir[1] = d > 0 ? dy / d : 0;
                    if (push(sp, &cap, p))
                        goto nomem;
                } else {
                    for (int j = 0; j < 2; j++) {
                        p.coord = j;
                        if (push(sp, &cap, p))
                            goto nomem;
                    }
                }
                seen++;
            }
    }
    /* Their partners on original components: both coordinates free. */
    for (int k = 0; k < a->n_pins; k++) {
        int ca = a->pins[k].a, cb = a->pins[k].b;
        int added_a = is_added(&a->comps[ca]), added_b = is_added(&a->comps[cb]);
        if (!added_a && !added_b)
            continue;
        for (int side = 0; side < 2; side++) {
            int c = side ? cb : ca;
            if (is_added(&a->comps[c]) || a->comps[c].role == LK_ROLE_AUXILIARY)
                continue;
            for (int j = 0; j < 2; j++) {
                struct lk_param p = {.pin = k, .side = side, .coord = j};
                if (push(sp, &cap, p))
                    goto nomem;
            }
            sp->joint_pin[sp->n_joints] = k;
            sp->joint_side[sp->n_joints++] = side;
        }
    }
    if (sp->n == 0) {
        lk_design_space_release(sp);
        return lk_error_set(err, LK_ESTATE, -1, NULL,
                            "nothing to optimize: the assembly has no pins added by "
                            "topology design (links, or auxiliary links that may move)");
    }
    return 0;
nomem:
    lk_design_space_release(sp);
    return lk_error_set(err, LK_ENOMEM, -1, NULL, "out of memory");
}

void lk_design_space_get(const struct lk_design_space *sp, const struct lk_assembly *a,
                         double *x)
{
    struct lk_assembly *m = (struct lk_assembly *)a;
    for (int i = 0; i < sp->n; i++) {
        const struct lk_param *p = &sp->params[i];
        const double *q = side_point(m, p->pin, p->side);
        if (p->coord < 2)
            x[i] = q[p->coord] / sp->L0;
        else
            x[i] = ((q[0] - p->origin[0]) * p->dir[0] + (q[1] - p->origin[1]) * p->dir[1]) /
                   sp->L0;
    }
}

void lk_design_space_set(const struct lk_design_space *sp, struct lk_assembly *a,
                         const double *x)
{
    for (int i = 0; i < sp->n; i++) {
        const struct lk_param *p = &sp->params[i];
        double *q = side_point(a, p->pin, p->side);
        if (p->coord < 2) {
            q[p->coord] = x[i] * sp->L0;
        } else {
            q[0] = p->origin[0] + x[i] * sp->L0 * p->dir[0];
            q[1] = p->origin[1] + x[i] * sp->L0 * p->dir[1];
            /* The link's drawn segment follows its length. */
            int c = side_comp(a, p->pin, p->side);
            if (a->comps[c].has_segment) {
                a->comps[c].segment[0][0] = p->origin[0];
                a->comps[c].segment[0][1] = p->origin[1];
                a->comps[c].segment[1][0] = q[0];
                a->comps[c].segment[1][1] = q[1];
            }
        }
    }
}

/* ---------------------------------------------------------------- evaluator */

struct lk_evaluator {
    struct lk_assembly a;
    struct lk_solver *solver;
    const struct lk_target *target;
    const struct lk_design_space *sp;
    struct lk_objective_weights w;
    struct lk_motion m;
    int *marker_track, *state_track; /* target track index per marker / component, or -1 */
    struct lk_skeleton skeleton;     /* for reach */
    /* The branch: a copy of the assembly at the reference parameters, assembled in
     * ref_states at t = 0; every evaluation's pose is carried from it. */
    struct lk_assembly ref;
    double *ref_states, *start;
};

void lk_evaluator_free(struct lk_evaluator *e)
{
    if (!e)
        return;
    lk_solver_free(e->solver);
    lk_motion_release(&e->m);
    lk_assembly_release(&e->a);
    lk_assembly_release(&e->ref);
    lk_skeleton_release(&e->skeleton);
    free(e->marker_track);
    free(e->state_track);
    free(e->ref_states);
    free(e->start);
    free(e);
}

struct lk_evaluator *lk_evaluator_new(const struct lk_assembly *a, const struct lk_target *t,
                                      const struct lk_design_space *sp,
                                      const struct lk_objective_weights *w,
                                      struct lk_error *err)
{
    lk_error_clear(err);
    struct lk_evaluator *e = calloc(1, sizeof *e);
    if (!e || lk_assembly_copy(&e->a, a)) {
        free(e);
        lk_error_set(err, LK_ENOMEM, -1, NULL, "out of memory");
        return NULL;
    }
    lk_assembly_init(&e->ref);
    e->target = t;
    e->sp = sp;
    if (w)
        e->w = *w;
    else
        lk_objective_defaults(&e->w);
    e->marker_track = malloc(((size_t)a->n_markers + 1) * sizeof(int));
    e->state_track = malloc(((size_t)a->n_comps + 1) * sizeof(int));
    e->ref_states = malloc(((size_t)a->n_comps * 3 + 1) * sizeof(double));
    e->start = malloc(((size_t)a->n_comps * 3 + 1) * sizeof(double));
    if (!e->marker_track || !e->state_track || !e->ref_states || !e->start ||
        lk_assembly_copy(&e->ref, a) || lk_skeleton_init(&e->skeleton, a, t) == LK_ENOMEM) {
        lk_evaluator_free(e);
        lk_error_set(err, LK_ENOMEM, -1, NULL, "out of memory");
        return NULL;
    }
    for (int k = 0; k < a->n_markers; k++) {
        const struct lk_track *tr = lk_target_marker(t, a->markers[k].id);
        e->marker_track[k] = tr ? (int)(tr - t->markers) : -1;
    }
    for (int i = 0; i < a->n_comps; i++) {
        const struct lk_track *tr = lk_target_state(t, a->comps[i].id);
        e->state_track[i] = tr ? (int)(tr - t->states) : -1;
    }
    e->solver = lk_solver_new(&e->a, err);
    if (!e->solver || lk_solver_pose(e->solver, e->ref_states, err) != 0) {
        lk_evaluator_free(e);
        return NULL;
    }
    return e;
}

const struct lk_assembly *lk_evaluator_assembly(const struct lk_evaluator *e)
{
    return &e->a;
}

const struct lk_motion *lk_evaluator_motion(const struct lk_evaluator *e)
{
    return &e->m;
}

void lk_evaluator_set_weights(struct lk_evaluator *e, const struct lk_objective_weights *w)
{
    e->w = *w;
}

const double *lk_evaluator_reference(const struct lk_evaluator *e)
{
    return e->ref_states;
}

void lk_evaluator_set_reference(struct lk_evaluator *e, const double *x, const double *states)
{
    lk_design_space_set(e->sp, &e->ref, x);
    memcpy(e->ref_states, states, (size_t)e->a.n_comps * 3 * sizeof *e->ref_states);
}

int lk_evaluator_follow(struct lk_evaluator *e, const double *x)
{
    lk_design_space_set(e->sp, &e->a, x);
    int rc = lk_solver_assemble(e->solver, &e->ref, e->ref_states, e->start, NULL);
    if (rc)
        return rc;
    lk_design_space_set(e->sp, &e->ref, x);
    memcpy(e->ref_states, e->start, (size_t)e->a.n_comps * 3 * sizeof *e->start);
    return 0;
}

/* Distance from local point q to component c's segment (or outline), or 0. */
static double joint_distance(const struct lk_component *c, const double q[2])
{
    if (c->has_segment) {
        const double *p0 = c->segment[0], *p1 = c->segment[1];
        double dx = p1[0] - p0[0], dy = p1[1] - p0[1], l2 = dx * dx + dy * dy;
        double u = l2 > 0 ? ((q[0] - p0[0]) * dx + (q[1] - p0[1]) * dy) / l2 : 0;
        u = u < 0 ? 0 : u > 1 ? 1 : u;
        return hypot(q[0] - p0[0] - u * dx, q[1] - p0[1] - u * dy);
    }
    if (c->n_outline >= 3) {
        /* Inside the outline: 0; outside: distance to its boundary. */
        int inside = 0;
        double best = INFINITY;
        for (int i = 0, j = c->n_outline - 1; i < c->n_outline; j = i++) {
            const double *a = c->outline + 2 * i, *b = c->outline + 2 * j;
            if ((a[1] > q[1]) != (b[1] > q[1]) &&
                q[0] < (b[0] - a[0]) * (q[1] - a[1]) / (b[1] - a[1]) + a[0])
                inside = !inside;
            double dx = b[0] - a[0], dy = b[1] - a[1], l2 = dx * dx + dy * dy;
            double u = l2 > 0 ? ((q[0] - a[0]) * dx + (q[1] - a[1]) * dy) / l2 : 0;
            u = u < 0 ? 0 : u > 1 ? 1 : u;
            best = fmin(best, hypot(q[0] - a[0] - u * dx, q[1] - a[1] - u * dy));
        }
        return inside ? 0 : best;
    }
    return 0;
}

int lk_evaluate(struct lk_evaluator *e, const double *x, struct lk_objective_terms *out)
{
    const struct lk_target *t = e->target;
    const struct lk_objective_weights *w = &e->w;
    memset(out, 0, sizeof *out);
    lk_design_space_set(e->sp, &e->a, x);
    lk_motion_release(&e->m);
    double inv = 1.0 / t->characteristic_length;
    double ej = 0;
    for (int k = 0; k < e->sp->n_joints; k++) {
        int pin = e->sp->joint_pin[k], side = e->sp->joint_side[k];
        const struct lk_pin *p = &e->a.pins[pin];
        double d = joint_distance(&e->a.comps[side ? p->b : p->a], side ? p->qb : p->qa) * inv;
        ej += 0.5 * d * d;
    }
    out->joint = ej * w->joint_scale;
    out->marker_rms = out->sigma_min_min = out->reach = out->reach_rms = NAN;
    /* The pose at t = 0 on the reference's branch, then the cycle from it. */
    int rc = lk_solver_assemble(e->solver, &e->ref, e->ref_states, e->start, NULL);
    if (rc == LK_ENOMEM)
        return rc;
    if (rc == 0) {
        struct lk_sim_options opt = {.samples = t->samples,
                                     .flags = LK_SIM_STOP_EARLY,
                                     .start = e->start};
        rc = lk_solver_simulate(e->solver, &opt, &e->m, NULL);
        if (rc == LK_ENOMEM)
            return rc;
    }
    if (rc != 0 || !e->m.valid) {
        double reached = rc ? 0 : (double)e->m.solved / t->samples;
        out->total = LK_INVALID * (2 - reached) + w->joint * out->joint;
        return 0;
    }
    const struct lk_motion *m = &e->m;
    int N = m->samples, nm = e->a.n_markers, n = e->a.n_comps;
    double em = 0, es = 0, esg = 0, sum2 = 0, smin = INFINITY;
    long count = 0;
    for (int k = 0; k < nm; k++) {
        const struct lk_marker *mk = &e->a.markers[k];
        int tr = e->marker_track[k], ts = tr < 0 ? e->state_track[mk->component] : -1;
        if (tr < 0 && ts < 0)
            continue;
        for (int j = 0; j < N; j++) {
            const double *p = m->markers + ((size_t)j * nm + k) * 2;
            double want[2];
            if (tr >= 0) {
                want[0] = t->markers[tr].data[2 * j];
                want[1] = t->markers[tr].data[2 * j + 1];
            } else {
                lk_world_point(t->states[ts].data + 3 * j, mk->q, want);
            }
            double dx = (p[0] - want[0]) * inv, dy = (p[1] - want[1]) * inv;
            em += 0.5 * (dx * dx + dy * dy);
            sum2 += dx * dx + dy * dy;
            count++;
        }
    }
    for (int i = 0; i < n; i++) {
        int ts = e->state_track[i];
        if (ts < 0)
            continue;
        for (int j = 0; j < N; j++) {
            const double *s = m->states + ((size_t)j * n + i) * 3;
            const double *want = t->states[ts].data + 3 * j;
            double da = lk__wrap(s[0] - want[0]);
            double dx = (s[1] - want[1]) * inv, dy = (s[2] - want[2]) * inv;
            es += 0.5 * (da * da + dx * dx + dy * dy);
        }
    }
    for (int j = 0; j < N; j++) {
        double sg = m->sigma_min[j];
        smin = fmin(smin, sg);
        esg += pow(w->sigma_ref / (sg + w->eps), w->alpha);
    }
    out->marker = em / N;
    out->state = es / N;
    out->singular = esg / N;
    out->marker_rms = count ? sqrt(sum2 / count) : 0;
    out->sigma_min_min = smin;
    if (lk_skeleton_reach(&e->skeleton, &e->a, m, &out->reach, &out->reach_rms) != 0)
        out->reach = out->reach_rms = 0;
    out->valid = 1;
    double v = 0;
    if (w->sigma_floor > 0 && smin < w->sigma_floor)
        v += (w->sigma_floor - smin) / w->sigma_floor;
    if (w->max_reach > 0 && out->reach > w->max_reach)
        v += (out->reach - w->max_reach) / w->max_reach;
    out->violation = v;
    out->feasible = v == 0;
    out->total = w->marker * out->marker + w->state * out->state + w->joint * out->joint +
                 w->singular * out->singular;
    if (!out->feasible)
        out->total += LK_INFEASIBLE * (1 + v);
    return 0;
}

/* ---------------------------------------------------------------- robustness */

void lk_robustness_perturb(struct lk_assembly *a, double tol, unsigned long long seed, int k)
{
    /* One generator per trial, so that any trial can be re-run alone. */
    uint64_t st = (seed ^ 0x5DEECE66Dull) + 0x9E3779B97F4A7C15ull * (uint64_t)(k + 1);
    lk_splitmix64(&st);
    for (int i = 0; i < a->n_pins; i++) {
        a->pins[i].qa[0] += tol * (2 * lk_splitmix64_unit(&st) - 1);
        a->pins[i].qa[1] += tol * (2 * lk_splitmix64_unit(&st) - 1);
        a->pins[i].qb[0] += tol * (2 * lk_splitmix64_unit(&st) - 1);
        a->pins[i].qb[1] += tol * (2 * lk_splitmix64_unit(&st) - 1);
    }
}

static int cmp_double(const void *x, const void *y)
{
    double p = *(const double *)x, q = *(const double *)y;
    return (p > q) - (p < q);
}

/* The q-quantile of sorted v[0..n) by linear interpolation. */
static double quantile(const double *v, int n, double q)
{
    if (n == 0)
        return NAN;
    double pos = q * (n - 1);
    int i = (int)floor(pos);
    if (i >= n - 1)
        return v[n - 1];
    return v[i] + (pos - i) * (v[i + 1] - v[i]);
}

int lk_robustness(const struct lk_assembly *a, double tol, int trials, unsigned long long seed,
                  struct lk_robustness *out, int *outcome, double *drift,
                  struct lk_error *err)
{
    memset(out, 0, sizeof *out);
    lk_error_clear(err);
    if (trials < 1 || !(tol >= 0))
        return lk_error_set(err, LK_EINVAL, -1, NULL, "trials must be positive, tol >= 0");
    struct lk_motion ref = {0};
    struct lk_assembly p;
    lk_assembly_init(&p);
    struct lk_solver *S = NULL;
    double *pose = malloc(((size_t)a->n_comps * 3 + 1) * sizeof *pose);
    double *start = malloc(((size_t)a->n_comps * 3 + 1) * sizeof *start);
    double *drifts = malloc((size_t)trials * sizeof *drifts);
    int rc = 0, nd = 0;
    if (!pose || !start || !drifts || lk_assembly_copy(&p, a)) {
        rc = lk_error_set(err, LK_ENOMEM, -1, NULL, "out of memory");
        goto out;
    }
    if (!(S = lk_solver_new(&p, err))) {
        rc = err ? err->code : LK_EINVAL;
        goto out;
    }
    /* The unperturbed motion, from its own pose: the branch every trial must stay on. */
    if ((rc = lk_solver_pose(S, pose, err)))
        goto out;
    struct lk_sim_options so = {.flags = LK_SIM_NO_SIGMA, .start = pose};
    if ((rc = lk_solver_simulate(S, &so, &ref, err)))
        goto out;
    if (!ref.valid) {
        rc = lk_error_set(err, LK_ESTATE, -1, NULL,
                          "the unperturbed mechanism does not move validly");
        goto out;
    }
    double L0 = a->has_target ? a->target.characteristic_length : ref.characteristic_length;
    out->L0 = L0;
    for (int k = 0; k < trials; k++) {
        for (int i = 0; i < p.n_pins; i++) {
            memcpy(p.pins[i].qa, a->pins[i].qa, sizeof p.pins[i].qa);
            memcpy(p.pins[i].qb, a->pins[i].qb, sizeof p.pins[i].qb);
        }
        lk_robustness_perturb(&p, tol, seed, k);
        int res = 0; /* 0 ok, 1 locked, 2 flipped */
        double dev = NAN;
        int src = lk_solver_assemble(S, a, pose, start, NULL);
        if (src == LK_ENOMEM) {
            rc = lk_error_set(err, LK_ENOMEM, -1, NULL, "out of memory");
            goto out;
        }
        if (src == LK_EBRANCH) {
            res = 2;
        } else if (src) {
            res = 1;
        } else {
            struct lk_motion m;
            so.start = start;
            src = lk_solver_simulate(S, &so, &m, NULL);
            so.start = pose;
            if (src == LK_ENOMEM) {
                rc = lk_error_set(err, LK_ENOMEM, -1, NULL, "out of memory");
                goto out;
            }
            if (src) {
                res = 1;
            } else {
                for (int e = 0; e < m.n_events && !res; e++)
                    res = m.events[e].kind == LK_EVENT_LOCK ? 1 : 2;
                if (!res && m.solved < m.samples)
                    res = 1;
                if (!res) {
                    dev = 0;
                    for (int j = 0; j < m.solved; j++)
                        for (int q = 0; q < ref.n_markers; q++) {
                            const double *x = m.markers + ((size_t)j * m.n_markers + q) * 2;
                            const double *y = ref.markers + ((size_t)j * ref.n_markers + q) * 2;
                            dev = fmax(dev, hypot(x[0] - y[0], x[1] - y[1]) / L0);
                        }
                    drifts[nd++] = dev;
                }
                lk_motion_release(&m);
            }
        }
        out->trials++;
        out->locked += res == 1;
        out->flipped += res == 2;
        out->ok += res == 0;
        if (outcome)
            outcome[k] = res;
        if (drift)
            drift[k] = dev;
    }
    out->failure_share = (double)(out->locked + out->flipped) / out->trials;
    qsort(drifts, (size_t)nd, sizeof *drifts, cmp_double);
    out->drift_median = quantile(drifts, nd, 0.5);
    out->drift_p95 = quantile(drifts, nd, 0.95);
    out->drift_max = nd ? drifts[nd - 1] : NAN;
out:
    lk_solver_free(S);
    lk_motion_release(&ref);
    lk_assembly_release(&p);
    free(pose);
    free(start);
    free(drifts);
    return rc;
}

/* ---------------------------------------------------------------- runs */

void lk_optrun_result_release(struct lk_optrun_result *r)
{
    lk_assembly_release(&r->assembly);
    memset(r, 0, sizeof *r);
}
