/*
 * Motor-replacement candidates (PAPER.md section 4.1): distance-variance minimisation
 * with the area term, from many starts, by Newton's method with a modified Hessian and
 * a backtracking line search; trivial and duplicate minima dropped; every survivor
 * validated by simulating the modified assembly.
 *
 * Units and weights. Everything is computed on positions divided by the characteristic
 * length L, so candidates do not depend on the unit, the scale, or where the character
 * stands. The objective is
 *
 *     f(q) = delta(q) + mu * E_area(q),  delta = var_t |x_a - x_b|^2 (Eq. 3, in L^4),
 *     E_area = -log mean_t area(x_b, x_m, x_a)^2 (Eq. 4, areas in L^2).
 *
 * The paper weighs 10:1 in its own units. In normalised units E_area's gradient is O(1)
 * for any sensible triangle while delta and its gradient are small near good pairs
 * (1e-6 to 1e-2), so 10:1 would let the area term pull pins away from low-variance
 * pairs. mu = 1e-3 (the default) keeps the minima where the variance is low and still
 * repels the degenerate triangle, where E_area goes to +infinity. Each minimum is then
 * polished on delta alone, which recovers exact rigid links (zero variance) that the area
 * term would otherwise displace by O(mu); the polish is kept only if the triangle stays
 * healthy and the points stay close, so it cannot slide into the trivial solution.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <lapacke.h>

#include "core/internal.h"
#include "lk/reach.h"
#include "lk/rng.h"
#include "lk/search.h"

struct lk_search {
    const struct lk_assembly *a;
    int motor, motor_row;
    int N;
    double L;
    struct lk_motion motion;
    struct lk_target target;
    double *traj;   /* N x n x 4: cos, sin, x / L, y / L */
    double *xm;     /* N x 2: motor pin (a side), normalised */
    double *twist;  /* n x 3: (omega, u_x, u_y) response to the motor, normalised */
    struct lk_skeleton skeleton; /* of the input, for "far outside the character" */
};

/* ---------------------------------------------------------------- set-up */

void lk_search_defaults(struct lk_search_options *opt)
{
    opt->starts = 64;
    opt->seed = 1;
    opt->max_per_pair = 32;
    opt->area_weight = 1e-3;
    opt->max_reach = 1.0;
}

void lk_search_free(struct lk_search *s)
{
    if (!s)
        return;
    lk_motion_release(&s->motion);
    lk_target_release(&s->target);
    lk_skeleton_release(&s->skeleton);
    free(s->traj);
    free(s->xm);
    free(s->twist);
    free(s);
}

const struct lk_motion *lk_search_motion(const struct lk_search *s)
{
    return &s->motion;
}

const struct lk_target *lk_search_target(const struct lk_search *s)
{
    return &s->target;
}

/* Response of every component to a unit turn of the motor, others held: J z = e_row. */
static int motor_twists(struct lk_search *s)
{
    const struct lk_assembly *a = s->a;
    int m = 3 * a->n_comps;
    double *J = malloc((size_t)m * m * sizeof *J), *z = calloc((size_t)m, sizeof *z);
    lapack_int *piv = malloc((size_t)m * sizeof *piv);
    int rc = LK_ENOMEM;
    if (!J || !z || !piv)
        goto out;
    rc = lk_normalised_jacobian(a, s->motion.states, J);
    if (rc)
        goto out;
    z[s->motor_row] = 1.0;
    rc = LAPACKE_dgesv(LAPACK_COL_MAJOR, m, 1, J, m, piv, z, m) == 0 ? 0 : LK_ESINGULAR;
    if (rc)
        goto out;
    for (int i = 0; i < a->n_comps; i++) {
        double w = z[3 * i], vx = z[3 * i + 1], vy = z[3 * i + 2];
        double ox = s->motion.states[3 * i + 1] / s->L, oy = s->motion.states[3 * i + 2] / s->L;
        /* Velocity of the world point at the origin, as if attached to component i. */
        s->twist[3 * i] = w;
        s->twist[3 * i + 1] = vx + w * oy;
        s->twist[3 * i + 2] = vy - w * ox;
    }
out:
    free(J);
    free(z);
    free(piv);
    return rc;
}

struct lk_search *lk_search_new(const struct lk_assembly *a, int motor, struct lk_error *err)
{
    lk_error_clear(err);
    if (motor < 0 || motor >= a->n_motors) {
        lk_error_set(err, LK_ENOTFOUND, -1, NULL, "no such motor");
        return NULL;
    }
    const struct lk_motor *mo = &a->motors[motor];
    if (motor == a->driver) {
        lk_error_set(err, LK_EINVAL, motor, NULL,
                     "motor '%s' is the phase driver; the finished mechanism keeps it",
                     mo->id);
        return NULL;
    }
    if (mo->kind != LK_MOTOR_ANGLES) {
        lk_error_set(err, LK_EINVAL, motor, NULL,
                     "motor '%s' is a crank geared to the driver, not a joint motor", mo->id);
        return NULL;
    }
    struct lk_search *s = calloc(1, sizeof *s);
    if (!s) {
        lk_error_set(err, LK_ENOMEM, -1, NULL, "out of memory");
        return NULL;
    }
    s->a = a;
    s->motor = motor;
    s->motor_row = 2 * a->n_pins + motor;
    int rc = lk_simulate(a, NULL, &s->motion, err);
    if (rc)
        goto fail;
    if (!s->motion.valid) {
        lk_error_set(err, LK_ESTATE, -1, NULL,
                     "the current assembly does not move validly (%s at sample %d); fix it "
                     "before replacing motors",
                     s->motion.n_events ? lk_event_name(s->motion.events[0].kind) : "invalid",
                     s->motion.n_events ? s->motion.events[0].sample : 0);
        rc = LK_ESTATE;
        goto fail;
    }
    s->N = s->motion.samples;
    s->L = s->motion.characteristic_length;
    if (a->has_target && a->target.samples == s->N)
        rc = lk_target_copy(&s->target, &a->target);
    else
        rc = lk_target_from_motion(&s->target, a, &s->motion);
    if (rc)
        goto nomem;
    int n = a->n_comps, N = s->N;
    s->traj = malloc((size_t)N * n * 4 * sizeof *s->traj);
    s->xm = malloc((size_t)N * 2 * sizeof *s->xm);
    s->twist = malloc((size_t)n * 3 * sizeof *s->twist);
    if (!s->traj || !s->xm || !s->twist)
        goto nomem;
    const struct lk_pin *mp = &a->pins[mo->pin];
    for (int j = 0; j < N; j++) {
        for (int i = 0; i < n; i++) {
            const double *st = s->motion.states + ((size_t)j * n + i) * 3;
            double *t = s->traj + ((size_t)j * n + i) * 4;
            t[0] = cos(st[0]);
            t[1] = sin(st[0]);
            t[2] = st[1] / s->L;
            t[3] = st[2] / s->L;
        }
        double w[2];
        lk_world_point(s->motion.states + ((size_t)j * n + mp->a) * 3, mp->qa, w);
        s->xm[2 * j] = w[0] / s->L;
        s->xm[2 * j + 1] = w[1] / s->L;
    }
    if (lk_skeleton_init(&s->skeleton, a, &s->target) == LK_ENOMEM)
        goto nomem;
    if ((rc = motor_twists(s))) {
        lk_error_set(err, rc, -1, NULL,
                     rc == LK_ENOMEM ? "out of memory"
                                     : "the constraint Jacobian is singular at t = 0");
        goto fail;
    }
    return s;
nomem:
    lk_error_set(err, LK_ENOMEM, -1, NULL, "out of memory");
fail:
    lk_search_free(s);
    return NULL;
}

/* ---------------------------------------------------------------- pairs */

int lk_search_pair_ok(const struct lk_search *s, int a, int b, char *why, size_t n)
{
    const struct lk_assembly *as = s->a;
    char dummy[8];
    if (!why) {
        why = dummy;
        n = sizeof dummy;
    }
    if (a < 0 || b < 0 || a >= as->n_comps || b >= as->n_comps) {
        snprintf(why, n, "no such component");
        return 0;
    }
    if (a == b) {
        snprintf(why, n, "a and b are the same component '%s'", as->comps[a].id);
        return 0;
    }
    for (int k = 0; k < as->n_pins; k++) {
        const struct lk_pin *p = &as->pins[k];
        if ((p->a == a && p->b == b) || (p->a == b && p->b == a)) {
            snprintf(why, n,
                     "'%s' and '%s' are already pinned together (pin '%s'): a link between "
                     "them would make a rigid triangle and freeze that joint",
                     as->comps[a].id, as->comps[b].id, p->id);
            return 0;
        }
    }
    const double *ta = s->twist + 3 * a, *tb = s->twist + 3 * b;
    double rel = fabs(ta[0] - tb[0]) + hypot(ta[1] - tb[1], ta[2] - tb[2]);
    if (rel < 1e-8) {
        snprintf(why, n,
                 "'%s' and '%s' move together when motor '%s' turns, so a link between them "
                 "cannot take over its motion",
                 as->comps[a].id, as->comps[b].id, as->motors[s->motor].id);
        return 0;
    }
    return 1;
}

int lk_search_pairs(const struct lk_search *s, int *pairs, int max)
{
    int k = 0;
    for (int a = 0; a < s->a->n_comps; a++)
        for (int b = a + 1; b < s->a->n_comps; b++)
            if (lk_search_pair_ok(s, a, b, NULL, 0) && k < max) {
                pairs[2 * k] = a;
                pairs[2 * k + 1] = b;
                k++;
            }
    return k;
}

/* ---------------------------------------------------------------- objective */

/*
 * f = delta + mu E_area at normalised q = (qa, qb), with gradient g and Hessian H (4 x 4,
 * row-major), both optional. mu = 0 gives the variance alone. Returns f, or +inf where
 * the area term is undefined (every triangle degenerate).
 */
static double objective(const struct lk_search *s, int a, int b, const double q[4], double mu,
                        double *g, double *H, double *delta_out, double *lab_out)
{
    int n = s->a->n_comps, N = s->N;
    double sg = 0, sgg = 0;
    /* Sums over samples: G = sum grad g_j, gG = sum g_j grad g_j, GG = sum grad grad^T,
     * HH = sum g_j Hess g_j, HD = sum Hess g_j. */
    double G[4] = {0}, GG[16] = {0}, gG[4] = {0}, HH[16] = {0}, HD[16] = {0};
    double S = 0, dS[4] = {0}, d2S[16] = {0};
    for (int j = 0; j < N; j++) {
        const double *ta = s->traj + ((size_t)j * n + a) * 4;
        const double *tb = s->traj + ((size_t)j * n + b) * 4;
        double ca = ta[0], sa = ta[1], cb = tb[0], sb = tb[1];
        double xa = ca * q[0] - sa * q[1] + ta[2], ya = sa * q[0] + ca * q[1] + ta[3];
        double xb = cb * q[2] - sb * q[3] + tb[2], yb = sb * q[2] + cb * q[3] + tb[3];
        double dx = xa - xb, dy = ya - yb, gj = dx * dx + dy * dy;
        /* D = [R_a, -R_b] (2 x 4); grad g_j = 2 D^T d; Hess g_j = 2 D^T D. */
        double D[2][4] = {{ca, -sa, -cb, sb}, {sa, ca, -sb, -cb}};
        double gr[4];
        for (int k = 0; k < 4; k++)
            gr[k] = 2 * (D[0][k] * dx + D[1][k] * dy);
        sg += gj;
        sgg += gj * gj;
        if (g || H) {
            for (int k = 0; k < 4; k++) {
                G[k] += gr[k];
                gG[k] += gj * gr[k];
            }
        }
        if (H) {
            for (int k = 0; k < 4; k++)
                for (int l = 0; l < 4; l++) {
                    GG[4 * k + l] += gr[k] * gr[l];
                    double dd = 2 * (D[0][k] * D[0][l] + D[1][k] * D[1][l]);
                    HH[4 * k + l] += gj * dd;
                    HD[4 * k + l] += dd;
                }
        }
        if (mu > 0) {
            const double *xm = s->xm + 2 * j;
            double ux = xa - xm[0], uy = ya - xm[1], wx = xb - xm[0], wy = yb - xm[1];
            double A = 0.5 * (ux * wy - uy * wx);
            /* dA/du = 0.5 (wy, -wx), dA/dw = 0.5 (-uy, ux); du/dqa = R_a, dw/dqb = R_b. */
            double dA[4];
            dA[0] = 0.5 * (wy * ca - wx * sa);
            dA[1] = 0.5 * (-wy * sa - wx * ca);
            dA[2] = 0.5 * (-uy * cb + ux * sb);
            dA[3] = 0.5 * (uy * sb + ux * cb);
            S += A * A;
            for (int k = 0; k < 4; k++)
                dS[k] += 2 * A * dA[k];
            if (H) {
                /* d2A/dqa dqb = 0.5 R_a^T Jm R_b with Jm = [[0, 1], [-1, 0]]. */
                double M[2][2];
                M[0][0] = 0.5 * (ca * sb - sa * cb);
                M[0][1] = 0.5 * (ca * cb + sa * sb);
                M[1][0] = 0.5 * (-sa * sb - ca * cb);
                M[1][1] = 0.5 * (-sa * cb + ca * sb);
                for (int k = 0; k < 4; k++)
                    for (int l = 0; l < 4; l++) {
                        double h = 0;
                        if (k < 2 && l >= 2)
                            h = M[k][l - 2];
                        else if (k >= 2 && l < 2)
                            h = M[l][k - 2];
                        d2S[4 * k + l] += 2 * (dA[k] * dA[l] + A * h);
                    }
            }
        }
    }
    double inv = 1.0 / N, lab = sg * inv;
    double delta = sgg * inv - lab * lab;
    if (delta < 0)
        delta = 0;
    double f = delta;
    /* grad delta = (2/N) sum g_j grad g_j - 2 l grad l;
     * Hess delta = (2/N)(GG + HH) - 2 grad l grad l^T - (2 l / N) HD, grad l = G / N. */
    if (g)
        for (int k = 0; k < 4; k++)
            g[k] = 2 * inv * (gG[k] - lab * G[k]);
    if (H)
        for (int k = 0; k < 4; k++)
            for (int l = 0; l < 4; l++)
                H[4 * k + l] = 2 * inv * (GG[4 * k + l] + HH[4 * k + l]) -
                               2 * (G[k] * inv) * (G[l] * inv) -
                               2 * inv * lab * HD[4 * k + l];
    if (mu > 0) {
        double Sm = S * inv;
        if (!(Sm > 0))
            return INFINITY;
        f += -mu * log(Sm);
        if (g)
            for (int k = 0; k < 4; k++)
                g[k] += -mu * dS[k] / S;
        if (H)
            for (int k = 0; k < 4; k++)
                for (int l = 0; l < 4; l++)
                    H[4 * k + l] += -mu * (d2S[4 * k + l] / S - dS[k] * dS[l] / (S * S));
    }
    if (delta_out)
        *delta_out = delta;
    if (lab_out)
        *lab_out = lab;
    return f;
}

double lk__search_objective(const struct lk_search *s, int a, int b, const double q[4],
                            double mu, double *g, double *H)
{
    return objective(s, a, b, q, mu, g, H, NULL, NULL);
}

/* Cholesky of a 4 x 4 SPD matrix in place (lower); 0 or -1. */
static int chol4(double *A)
{
    for (int j = 0; j < 4; j++) {
        double d = A[4 * j + j];
        for (int k = 0; k < j; k++)
            d -= A[4 * j + k] * A[4 * j + k];
        if (!(d > 0))
            return -1;
        d = sqrt(d);
        A[4 * j + j] = d;
        for (int i = j + 1; i < 4; i++) {
            double v = A[4 * i + j];
            for (int k = 0; k < j; k++)
                v -= A[4 * i + k] * A[4 * j + k];
            A[4 * i + j] = v / d;
        }
    }
    return 0;
}

static void chol4_solve(const double *L, double *x)
{
    for (int i = 0; i < 4; i++) {
        for (int k = 0; k < i; k++)
            x[i] -= L[4 * i + k] * x[k];
        x[i] /= L[4 * i + i];
    }
    for (int i = 3; i >= 0; i--) {
        for (int k = i + 1; k < 4; k++)
            x[i] -= L[4 * k + i] * x[k];
        x[i] /= L[4 * i + i];
    }
}

/*
 * Newton with a modified Hessian (H + tau I, tau raised until Cholesky succeeds) and an
 * Armijo backtracking line search. Returns the final objective; q is updated.
 */
/*
 * Penalty for leaving the region of the starts (box: lo_u, lo_v, hi_u, hi_v of a, then
 * of b): quadratic outside, zero inside, added to f, g and H. The area term grows without
 * bound as pins run away along a valley of small variance; the region keeps the search
 * where a link could be built (within reach).
 */
#define BOX_WEIGHT 1.0
static double box_penalty(const double *box, const double q[4], double *g, double *H)
{
    double f = 0;
    for (int k = 0; box && k < 4; k++) {
        const double *bx = box + (k < 2 ? 0 : 4);
        double lo = bx[k % 2], hi = bx[2 + k % 2];
        double out = q[k] < lo ? q[k] - lo : q[k] > hi ? q[k] - hi : 0;
        if (out == 0)
            continue;
        f += BOX_WEIGHT * out * out;
        if (g)
            g[k] += 2 * BOX_WEIGHT * out;
        if (H)
            H[5 * k] += 2 * BOX_WEIGHT;
    }
    return f;
}

static double penalised(const struct lk_search *s, int a, int b, const double q[4], double mu,
                        const double *box, double *g, double *H)
{
    double f = objective(s, a, b, q, mu, g, H, NULL, NULL);
    return f + box_penalty(box, q, g, H);
}

static double minimise(const struct lk_search *s, int a, int b, double q[4], double mu,
                       const double *box, int max_iter, int *iters, double *gnorm)
{
    double g[4], H[16], f = penalised(s, a, b, q, mu, box, g, H);
    int it = 0;
    *gnorm = INFINITY;
    for (; it < max_iter && isfinite(f); it++) {
        double gn = sqrt(g[0] * g[0] + g[1] * g[1] + g[2] * g[2] + g[3] * g[3]);
        *gnorm = gn;
        if (gn < 1e-13)
            break;
        double hmax = 0;
        for (int k = 0; k < 4; k++)
            hmax = fmax(hmax, fabs(H[5 * k]));
        double tau = 0, Lc[16], p[4];
        for (int tries = 0; tries < 60; tries++) {
            memcpy(Lc, H, sizeof Lc);
            for (int k = 0; k < 4; k++)
                Lc[5 * k] += tau;
            if (chol4(Lc) == 0)
                break;
            tau = tau == 0 ? fmax(1e-10, 1e-8 * hmax) : tau * 4;
        }
        for (int k = 0; k < 4; k++)
            p[k] = -g[k];
        chol4_solve(Lc, p);
        double slope = g[0] * p[0] + g[1] * p[1] + g[2] * p[2] + g[3] * p[3];
        if (!(slope < 0)) {
            for (int k = 0; k < 4; k++)
                p[k] = -g[k];
            slope = -gn * gn;
        }
        /* Keep a single step within a quarter of L. */
        double pn = sqrt(p[0] * p[0] + p[1] * p[1] + p[2] * p[2] + p[3] * p[3]);
        double step = pn > 0.25 ? 0.25 / pn : 1.0, fn = INFINITY, qn[4];
        for (int ls = 0; ls < 40; ls++) {
            for (int k = 0; k < 4; k++)
                qn[k] = q[k] + step * p[k];
            fn = penalised(s, a, b, qn, mu, box, NULL, NULL);
            if (fn <= f + 1e-4 * step * slope)
                break;
            step *= 0.5;
        }
        if (!(fn <= f + 1e-4 * step * slope)) {
            if (!(fn < f))
                break;
        }
        double moved = step * pn;
        memcpy(q, qn, sizeof qn);
        double fold = f;
        f = penalised(s, a, b, q, mu, box, g, H);
        if (moved < 1e-14 || fabs(fold - f) <= 1e-16 * fmax(1.0, fabs(f)))
            break;
    }
    *iters += it;
    return f;
}

/*
 * The residuals r_j = g_j - mean(g) of the squared distances over the samples (the
 * variance is their mean square) at q: J^T J and J^T r of their Jacobian into JJ
 * (4 x 4) and Jr (both optional), and the relative variance as the result.
 */
static double residual_system(const struct lk_search *s, int a, int b, const double q[4],
                              double *JJ, double *Jr)
{
    int n = s->a->n_comps, N = s->N;
    double sg = 0, sgg = 0, G[4] = {0}, sgG[4] = {0}, GG[16] = {0};
    for (int j = 0; j < N; j++) {
        const double *ta = s->traj + ((size_t)j * n + a) * 4;
        const double *tb = s->traj + ((size_t)j * n + b) * 4;
        double ca = ta[0], sa = ta[1], cb = tb[0], sb = tb[1];
        double dx = ca * q[0] - sa * q[1] + ta[2] - (cb * q[2] - sb * q[3] + tb[2]);
        double dy = sa * q[0] + ca * q[1] + ta[3] - (sb * q[2] + cb * q[3] + tb[3]);
        double gj = dx * dx + dy * dy;
        sg += gj;
        sgg += gj * gj;
        if (!JJ)
            continue;
        double gr[4] = {2 * (ca * dx + sa * dy), 2 * (-sa * dx + ca * dy),
                        2 * (-cb * dx - sb * dy), 2 * (sb * dx - cb * dy)};
        for (int k = 0; k < 4; k++) {
            G[k] += gr[k];
            sgG[k] += gj * gr[k];
            for (int l = 0; l < 4; l++)
                GG[4 * k + l] += gr[k] * gr[l];
        }
    }
    double mean = sg / N, delta = fmax(sgg / N - mean * mean, 0);
    if (JJ)
        for (int k = 0; k < 4; k++) {
            Jr[k] = sgG[k] - mean * G[k];
            for (int l = 0; l < 4; l++)
                JJ[4 * k + l] = GG[4 * k + l] - G[k] * G[l] / N;
        }
    return mean > 0 ? delta / (mean * mean) : INFINITY;
}

/*
 * Levenberg-Marquardt on those residuals: for a pair with an exact link (zero residual)
 * it converges quadratically even where the variance has a long, nearly flat valley
 * around the link, along which Newton on the variance crawls. Returns the relative
 * variance reached; q is moved only by steps that lowered it.
 */
static double polish_exact(const struct lk_search *s, int a, int b, double q[4], int max_iter)
{
    double JJ[16], Jr[4], lambda = 1e-3;
    double var = residual_system(s, a, b, q, JJ, Jr);
    for (int it = 0; it < max_iter && var > 1e-26; it++) {
        double A[16], p[4], qn[4];
        memcpy(A, JJ, sizeof A);
        for (int k = 0; k < 4; k++) {
            A[5 * k] += lambda * fmax(JJ[5 * k], 1e-30);
            p[k] = -Jr[k];
        }
        if (chol4(A) != 0) {
            lambda *= 10;
            continue;
        }
        chol4_solve(A, p);
        double pn = sqrt(p[0] * p[0] + p[1] * p[1] + p[2] * p[2] + p[3] * p[3]);
        double scale = pn > 0.25 ? 0.25 / pn : 1.0;
        for (int k = 0; k < 4; k++)
            qn[k] = q[k] + scale * p[k];
        double vn = residual_system(s, a, b, qn, NULL, NULL);
        if (vn < var) {
            memcpy(q, qn, sizeof qn);
            var = residual_system(s, a, b, q, JJ, Jr);
            lambda = fmax(lambda * 0.3, 1e-15);
        } else if ((lambda *= 10) > 1e10) {
            break;
        }
    }
    return var;
}

/* ---------------------------------------------------------------- starts */

/* Radical inverse of k in base b: the k-th Halton coordinate. */
static double halton(unsigned k, unsigned b)
{
    double f = 1, r = 0;
    for (; k; k /= b) {
        f /= b;
        r += f * (k % b);
    }
    return r;
}

/* Local bounding box (normalised) of everything drawn or pinned on component c, grown by
 * `grow` (normalised): where a pin within reach of the component can be. */
static void local_box(const struct lk_search *s, int c, double grow, double box[4])
{
    const struct lk_assembly *a = s->a;
    double lo[2] = {0, 0}, hi[2] = {0, 0};
#define GROW(u, v)                                                                      \
    do {                                                                                \
        lo[0] = fmin(lo[0], (u)), hi[0] = fmax(hi[0], (u));                             \
        lo[1] = fmin(lo[1], (v)), hi[1] = fmax(hi[1], (v));                             \
    } while (0)
    for (int k = 0; k < a->n_pins; k++) {
        if (a->pins[k].a == c)
            GROW(a->pins[k].qa[0], a->pins[k].qa[1]);
        if (a->pins[k].b == c)
            GROW(a->pins[k].qb[0], a->pins[k].qb[1]);
    }
    const struct lk_component *cp = &a->comps[c];
    if (cp->has_segment) {
        GROW(cp->segment[0][0], cp->segment[0][1]);
        GROW(cp->segment[1][0], cp->segment[1][1]);
    }
    for (int k = 0; k < cp->n_outline; k++)
        GROW(cp->outline[2 * k], cp->outline[2 * k + 1]);
    for (int k = 0; k < a->n_markers; k++)
        if (a->markers[k].component == c)
            GROW(a->markers[k].q[0], a->markers[k].q[1]);
#undef GROW
    box[0] = lo[0] / s->L - grow;
    box[1] = lo[1] / s->L - grow;
    box[2] = hi[0] / s->L + grow;
    box[3] = hi[1] / s->L + grow;
}

/* Candidates this far from the character's skeleton (units of L0) are not kept at all. */
#define FAR_REACH 3.0
/* A point moving less than this (normalised) in a component's frame is fixed on it. */
#define RIGID_TOL 1e-3

/* Is the candidate a link the assembly already has, or too short, or far away? */
static int trivial(const struct lk_search *s, int a, int b, const double q[4], double len)
{
    const struct lk_assembly *as = s->a;
    const double tol = 1e-2;
    if (len < 0.02)
        return 1;
    for (int c = 0; c < as->n_comps; c++) {
        if (c == a || c == b)
            continue;
        int on_a = 0, on_b = 0;
        for (int k = 0; k < as->n_pins; k++) {
            const struct lk_pin *p = &as->pins[k];
            const double *pa = NULL, *pb = NULL;
            if (p->a == c && p->b == a)
                pa = p->qb;
            if (p->b == c && p->a == a)
                pa = p->qa;
            if (p->a == c && p->b == b)
                pb = p->qb;
            if (p->b == c && p->a == b)
                pb = p->qa;
            if (pa && hypot(pa[0] / s->L - q[0], pa[1] / s->L - q[1]) < tol)
                on_a = 1;
            if (pb && hypot(pb[0] / s->L - q[2], pb[1] / s->L - q[3]) < tol)
                on_b = 1;
        }
        if (on_a && on_b)
            return 1;
    }
    /* Both points fixed on a third component over the whole motion (directly pinned
     * or not): the link would duplicate that component. Or one point fixed on the
     * other component (a pin they share): any link from it is rigid with that
     * component. */
    for (int c = 0; c < as->n_comps; c++) {
        double spread = 0, first[2][2] = {{0, 0}, {0, 0}};
        int only = c == a ? 1 : c == b ? 0 : -1; /* the one side to test, or both */
        for (int j = 0; j < s->N && spread < RIGID_TOL; j++) {
            const double *tc = s->traj + ((size_t)j * as->n_comps + c) * 4;
            for (int side = 0; side < 2; side++) {
                if (only >= 0 && side != only)
                    continue;
                const double *t = s->traj + ((size_t)j * as->n_comps + (side ? b : a)) * 4;
                const double *qq = q + 2 * side;
                double wx = t[0] * qq[0] - t[1] * qq[1] + t[2] - tc[2];
                double wy = t[1] * qq[0] + t[0] * qq[1] + t[3] - tc[3];
                double u = tc[0] * wx + tc[1] * wy, v = -tc[1] * wx + tc[0] * wy;
                if (j == 0) {
                    first[side][0] = u;
                    first[side][1] = v;
                }
                spread = fmax(spread, fmax(fabs(u - first[side][0]), fabs(v - first[side][1])));
            }
        }
        if (spread < RIGID_TOL)
            return 1;
    }
    /* Far outside the character: more than FAR_REACH L0 from its skeleton at t = 0. */
    for (int side = 0; side < 2; side++) {
        int c = side ? b : a;
        const double *t = s->traj + (size_t)c * 4, *qq = q + 2 * side;
        double w[2] = {(t[0] * qq[0] - t[1] * qq[1] + t[2]) * s->L,
                       (t[1] * qq[0] + t[0] * qq[1] + t[3]) * s->L};
        if (s->skeleton.samples > 0 &&
            lk_skeleton_distance(&s->skeleton, 0, w) > FAR_REACH * s->skeleton.L0)
            return 1;
    }
    return 0;
}

/* Exact to rounding: the relative variance of a rigid link's squared length. */
#define EXACT_VARIANCE 1e-16
/* Kept from the variance-alone pass: links whose motion error is far below anything a
 * designer sees (a relative variance of 1e-12 is a length varying by one part in 10^6). */
#define NEAR_EXACT_VARIANCE 1e-12

static int cmp_minimum(const void *x, const void *y)
{
    const struct lk_minimum *p = x, *q = y;
    if (p->exact != q->exact)
        return q->exact - p->exact;
    return (p->objective > q->objective) - (p->objective < q->objective);
}

int lk_search_minima(const struct lk_search *s, int a, int b,
                     const struct lk_search_options *opt, struct lk_minimum *out, int max)
{
    struct lk_search_options def;
    if (!opt) {
        lk_search_defaults(&def);
        opt = &def;
    }
    if (!lk_search_pair_ok(s, a, b, NULL, 0))
        return LK_EINVAL;
    int starts = opt->starts > 0 ? opt->starts : 64;
    struct lk_minimum *found = malloc((size_t)starts * 2 * sizeof *found);
    if (!found)
        return LK_ENOMEM;
    int nf = 0;
    /* Starts: a Halton set over the two local boxes, shifted (Cranley-Patterson) by the
     * seed and the pair so that seeds give different but equally even sets. */
    double grow = (opt->max_reach > 0 ? fmax(0.6, opt->max_reach) : 1.0) *
                  s->target.characteristic_length / s->L;
    double box[8], shift[4], *ba = box, *bb = box + 4;
    local_box(s, a, grow, ba);
    local_box(s, b, grow, bb);
    uint64_t st = opt->seed * 0x100000001B3ull ^ ((uint64_t)a << 40) ^ ((uint64_t)b << 20);
    for (int d = 0; d < 4; d++)
        shift[d] = lk_splitmix64_unit(&st);
    static const unsigned base[4] = {2, 3, 5, 7};
    for (int k = 0; k < starts; k++) {
        double u[4];
        for (int d = 0; d < 4; d++)
            u[d] = fmod(halton((unsigned)k + 1, base[d]) + shift[d], 1.0);
        double q0[4];
        q0[0] = ba[0] + (ba[2] - ba[0]) * u[0];
        q0[1] = ba[1] + (ba[3] - ba[1]) * u[1];
        q0[2] = bb[0] + (bb[2] - bb[0]) * u[2];
        q0[3] = bb[1] + (bb[3] - bb[1]) * u[3];
        /* From each start: the minimum of Eq. 3 + Eq. 4, and the minimum of Eq. 3 alone,
         * kept when it is an exact link (the area term would move it off by O(mu)) that
         * is not one the assembly already has. */
        for (int pass = 0; pass < 2; pass++) {
            double q[4];
            memcpy(q, q0, sizeof q);
            int iters = 0;
            double gn, f = minimise(s, a, b, q, pass ? 0.0 : opt->area_weight,
                                    pass ? NULL : box, pass ? 40 : 200, &iters, &gn);
            if (!isfinite(f) || (pass == 0 && gn > 1e-6))
                continue;
            double delta, lab;
            if (pass == 1)
                polish_exact(s, a, b, q, 60);
            if (pass == 0) {
                /* Polish on the variance alone; keep it if the triangle stays healthy. */
                double qp[4], gp;
                memcpy(qp, q, sizeof qp);
                int pit = 0;
                minimise(s, a, b, qp, 0.0, NULL, 60, &pit, &gp);
                iters += pit;
                double e0 = objective(s, a, b, q, 1.0, NULL, NULL, NULL, NULL);
                double e1 = objective(s, a, b, qp, 1.0, NULL, NULL, NULL, NULL);
                double d0, d1, l0, l1;
                objective(s, a, b, q, 0, NULL, NULL, &d0, &l0);
                objective(s, a, b, qp, 0, NULL, NULL, &d1, &l1);
                double moved = fmax(fmax(fabs(qp[0] - q[0]), fabs(qp[1] - q[1])),
                                    fmax(fabs(qp[2] - q[2]), fabs(qp[3] - q[3])));
                if (isfinite(e1) && (e1 - d1) <= (e0 - d0) + log(4.0) && moved < 0.1 &&
                    d1 <= d0)
                    memcpy(q, qp, sizeof qp);
            }
            double fq = objective(s, a, b, q, opt->area_weight, NULL, NULL, &delta, &lab);
            double len = sqrt(lab), var = lab > 0 ? delta / (lab * lab) : INFINITY;
            if (pass == 1 && !(var <= NEAR_EXACT_VARIANCE))
                continue;
            if (!isfinite(fq) || trivial(s, a, b, q, len))
                continue;
            int dupl = 0;
            for (int i = 0; i < nf; i++) {
                const struct lk_minimum *o = &found[i];
                double dq = fmax(fmax(fabs(o->qa[0] / s->L - q[0]), fabs(o->qa[1] / s->L - q[1])),
                                 fmax(fabs(o->qb[0] / s->L - q[2]), fabs(o->qb[1] / s->L - q[3])));
                if (dq < 1e-3) {
                    dupl = 1;
                    break;
                }
            }
            if (dupl || nf >= 2 * starts)
                continue;
            struct lk_minimum *mn = &found[nf++];
            mn->a = a;
            mn->b = b;
            mn->qa[0] = q[0] * s->L;
            mn->qa[1] = q[1] * s->L;
            mn->qb[0] = q[2] * s->L;
            mn->qb[1] = q[3] * s->L;
            mn->length = len * s->L;
            mn->variance = var;
            mn->exact = var <= EXACT_VARIANCE;
            mn->objective = fq;
            mn->iterations = iters;
        }
    }
    qsort(found, (size_t)nf, sizeof *found, cmp_minimum);
    int cap = opt->max_per_pair > 0 ? opt->max_per_pair : 32;
    int n = nf < max ? nf : max;
    if (n > cap)
        n = cap;
    memcpy(out, found, (size_t)n * sizeof *out);
    free(found);
    return n;
}

/* ---------------------------------------------------------------- building */

int lk_replace_motor(const struct lk_assembly *src, int motor, int a, const double qa[2],
                     int b, const double qb[2], double length, const struct lk_target *target,
                     struct lk_assembly *dst)
{
    if (motor < 0 || motor >= src->n_motors || a < 0 || b < 0 || a >= src->n_comps ||
        b >= src->n_comps || a == b || !(length > 0))
        return LK_EINVAL;
    int rc = lk_assembly_copy(dst, src);
    if (rc)
        return rc;
    if ((rc = lk_assembly_remove_motor(dst, motor)))
        goto fail;
    double wa[2], wb[2];
    lk_world_point(src->comps[a].state, qa, wa);
    lk_world_point(src->comps[b].state, qb, wb);
    char id[96], pid[160];
    if (lk_assembly_unique_id(dst, "link", id, sizeof id)) {
        rc = LK_ERANGE;
        goto fail;
    }
    double st[3] = {atan2(wb[1] - wa[1], wb[0] - wa[0]), wa[0], wa[1]};
    if (wa[0] == wb[0] && wa[1] == wb[1])
        st[0] = 0;
    int c = lk_assembly_add_component(dst, id, st, LK_ROLE_LINK, 0);
    if (c < 0) {
        rc = c;
        goto fail;
    }
    struct lk_component *cp = &dst->comps[c];
    cp->has_segment = 1;
    cp->segment[0][0] = cp->segment[0][1] = cp->segment[1][1] = 0;
    cp->segment[1][0] = length;
    double o[2] = {0, 0}, e[2] = {length, 0};
    char base[160];
    snprintf(base, sizeof base, "%s-%s", id, src->comps[a].id);
    if ((rc = lk_assembly_unique_id(dst, base, pid, sizeof pid)) ||
        (rc = lk_assembly_add_pin(dst, pid, a, qa, c, o)) < 0)
        goto fail;
    snprintf(base, sizeof base, "%s-%s", id, src->comps[b].id);
    if ((rc = lk_assembly_unique_id(dst, base, pid, sizeof pid)) ||
        (rc = lk_assembly_add_pin(dst, pid, b, qb, c, e)) < 0)
        goto fail;
    if (target && target != &dst->target) {
        lk_target_release(&dst->target);
        if ((rc = lk_target_copy(&dst->target, target)))
            goto fail;
        dst->has_target = 1;
    }
    return 0;
fail:
    lk_assembly_release(dst);
    return rc < 0 ? rc : LK_ENOMEM;
}

/* RMS state error against the target's state tracks (angles, positions / L0). */
static double state_rms(const struct lk_assembly *a, const struct lk_motion *m,
                        const struct lk_target *t)
{
    double sum = 0;
    long count = 0;
    double inv = 1.0 / t->characteristic_length;
    for (int i = 0; i < a->n_comps; i++) {
        const struct lk_track *tr = lk_target_state(t, a->comps[i].id);
        if (!tr)
            continue;
        for (int j = 0; j < m->samples; j++) {
            const double *st = m->states + ((size_t)j * m->n_comps + i) * 3;
            const double *want = tr->data + 3 * j;
            double da = lk__wrap(st[0] - want[0]);
            double dx = (st[1] - want[1]) * inv, dy = (st[2] - want[2]) * inv;
            sum += da * da + dx * dx + dy * dy;
            count += 3;
        }
    }
    return count ? sqrt(sum / count) : 0.0;
}

void lk_candidate_release(struct lk_candidate *c)
{
    lk_assembly_release(&c->assembly);
    lk_motion_release(&c->motion);
}

int lk_search_validate(const struct lk_search *s, const struct lk_search_options *opt,
                       const struct lk_minimum *mn, struct lk_candidate *out)
{
    struct lk_search_options def;
    if (!opt) {
        lk_search_defaults(&def);
        opt = &def;
    }
    memset(out, 0, sizeof *out);
    lk_assembly_init(&out->assembly);
    out->motor = s->motor;
    out->min = *mn;
    out->marker_rms = out->marker_max = out->state_rms = INFINITY;
    out->reach = out->reach_rms = INFINITY;
    out->sigma_min_min = 0;
    int rc = lk_replace_motor(s->a, s->motor, mn->a, mn->qa, mn->b, mn->qb, mn->length,
                              &s->target, &out->assembly);
    if (rc)
        return rc;
    struct lk_error err;
    struct lk_sim_options so = {.samples = s->N};
    rc = lk_simulate(&out->assembly, &so, &out->motion, &err);
    if (rc) {
        snprintf(out->reason, sizeof out->reason, "%s", err.text);
        return rc == LK_ENOMEM ? rc : 0;
    }
    if (!out->motion.valid) {
        const struct lk_event *e = out->motion.n_events ? &out->motion.events[0] : NULL;
        snprintf(out->reason, sizeof out->reason, "%s at sample %d",
                 e ? lk_event_name(e->kind) : "invalid", e ? e->sample : 0);
        return 0;
    }
    double smin = INFINITY;
    for (int j = 0; j < out->motion.samples; j++)
        smin = fmin(smin, out->motion.sigma_min[j]);
    out->sigma_min_min = smin;
    if (lk_marker_errors(&out->assembly, &out->motion, &s->target, &out->marker_rms,
                         &out->marker_max) != 0)
        out->marker_rms = out->marker_max = 0;
    out->state_rms = state_rms(&out->assembly, &out->motion, &s->target);
    out->valid = 1;
    if (lk_reach(&out->assembly, &out->motion, &s->target, &out->reach, &out->reach_rms) ==
        LK_ENOMEM)
        return LK_ENOMEM;
    out->within_reach = !(opt->max_reach > 0) || out->reach <= opt->max_reach;
    if (!out->within_reach)
        snprintf(out->reason, sizeof out->reason,
                 "reach %.2f L0 is beyond the limit of %.2f L0: the link strays that far from "
                 "the character",
                 out->reach, opt->max_reach);
    return 0;
}

void lk_candidates_release(struct lk_candidates *c)
{
    for (int i = 0; i < c->n; i++)
        lk_candidate_release(&c->items[i]);
    free(c->items);
    memset(c, 0, sizeof *c);
}

int lk_candidate_compare(const void *x, const void *y)
{
    const struct lk_candidate *p = x, *q = y;
    if (p->valid != q->valid)
        return q->valid - p->valid;
    if (p->within_reach != q->within_reach)
        return q->within_reach - p->within_reach;
    if (p->marker_rms != q->marker_rms)
        return p->marker_rms < q->marker_rms ? -1 : 1;
    if (p->state_rms != q->state_rms)
        return p->state_rms < q->state_rms ? -1 : 1;
    if (p->sigma_min_min != q->sigma_min_min)
        return p->sigma_min_min > q->sigma_min_min ? -1 : 1;
    if (p->min.a != q->min.a)
        return p->min.a - q->min.a;
    if (p->min.b != q->min.b)
        return p->min.b - q->min.b;
    return (p->min.objective > q->min.objective) - (p->min.objective < q->min.objective);
}

/* ---------------------------------------------------------------- auxiliary links */

void lk_auxiliary_default_joint(const struct lk_assembly *as, int a, const double qa[2],
                                int b, const double qb[2], double joint[2])
{
    double wa[2], wb[2], cx = 0, cy = 0;
    lk_world_point(as->comps[a].state, qa, wa);
    lk_world_point(as->comps[b].state, qb, wb);
    for (int k = 0; k < as->n_pins; k++) {
        double w[2];
        lk_world_point(as->comps[as->pins[k].a].state, as->pins[k].qa, w);
        cx += w[0] / as->n_pins;
        cy += w[1] / as->n_pins;
    }
    double mx = 0.5 * (wa[0] + wb[0]), my = 0.5 * (wa[1] + wb[1]);
    double nx = -(wb[1] - wa[1]) * 0.5, ny = (wb[0] - wa[0]) * 0.5;
    if (nx * (mx - cx) + ny * (my - cy) < 0)
        nx = -nx, ny = -ny;
    joint[0] = mx + nx;
    joint[1] = my + ny;
}

int lk_add_auxiliary(struct lk_assembly *as, int a, const double qa[2], int b,
                     const double qb[2], const double joint[2], int optimize,
                     struct lk_error *err)
{
    lk_error_clear(err);
    if (a < 0 || b < 0 || a >= as->n_comps || b >= as->n_comps)
        return lk_error_set(err, LK_ENOTFOUND, -1, NULL, "no such component");
    double wa[2], wb[2];
    lk_world_point(as->comps[a].state, qa, wa);
    lk_world_point(as->comps[b].state, qb, wb);
    double L = lk_assembly_length(as);
    double l1 = hypot(joint[0] - wa[0], joint[1] - wa[1]);
    double l2 = hypot(joint[0] - wb[0], joint[1] - wb[1]);
    if (l1 < 1e-6 * L || l2 < 1e-6 * L)
        return lk_error_set(err, LK_EINVAL, -1, NULL,
                            "the joint coincides with an attachment point; the dyad would "
                            "have a link of zero length");
    double ex = wb[0] - wa[0], ey = wb[1] - wa[1];
    double cr = (joint[0] - wa[0]) * ey - (joint[1] - wa[1]) * ex;
    if (fabs(cr) < 1e-9 * L * L)
        return lk_error_set(err, LK_EINVAL, -1, NULL,
                            "the joint is in line with the two attachment points: the dyad "
                            "starts in a singular pose");
    /* Link k (0: from a, 1: from b) runs from its attachment to the joint. */
    char ids[2][96], pid[128], base[200];
    const double *w[2] = {wa, wb}, *q[2] = {qa, qb}, lens[2] = {l1, l2};
    const int on[2] = {a, b};
    int cs[2], rc;
    for (int k = 0; k < 2; k++) {
        if (lk_assembly_unique_id(as, "aux", ids[k], sizeof ids[k]))
            return lk_error_set(err, LK_ERANGE, -1, NULL, "no free id");
        double st[3] = {atan2(joint[1] - w[k][1], joint[0] - w[k][0]), w[k][0], w[k][1]};
        cs[k] = lk_assembly_add_component(as, ids[k], st, LK_ROLE_AUXILIARY, 0);
        if (cs[k] < 0)
            return lk_error_set(err, cs[k], -1, NULL, "out of memory");
        struct lk_component *c = &as->comps[cs[k]];
        c->has_segment = 1;
        memset(c->segment, 0, sizeof c->segment);
        c->segment[1][0] = lens[k];
        c->optimize = optimize;
    }
    double o[2] = {0, 0}, e1[2] = {l1, 0}, e2[2] = {l2, 0};
    for (int k = 0; k < 3; k++) { /* link 0 to a, link 1 to b, then the links' joint */
        snprintf(base, sizeof base, "%s-%s", ids[k == 2 ? 0 : k],
                 k == 2 ? ids[1] : as->comps[on[k]].id);
        if ((rc = lk_assembly_unique_id(as, base, pid, sizeof pid)) ||
            (rc = k == 2 ? lk_assembly_add_pin(as, pid, cs[0], e1, cs[1], e2)
                         : lk_assembly_add_pin(as, pid, on[k], q[k], cs[k], o)) < 0)
            return lk_error_set(err, rc, -1, NULL, "cannot add pin");
    }
    return 0;
}

/* ---------------------------------------------------------------- geared cranks */

int lk_add_crank(struct lk_assembly *as, int on, const double q[2], double speed,
                 double offset, double length, struct lk_error *err)
{
    lk_error_clear(err);
    if (on < 0 || on >= as->n_comps)
        return lk_error_set(err, LK_ENOTFOUND, -1, NULL, "no such component");
    if (!isfinite(speed) || speed == 0 || !isfinite(offset) || !(length > 0))
        return lk_error_set(err, LK_EINVAL, -1, NULL,
                            "a crank needs a non-zero speed ratio and a positive length");
    /* The crank's angle relative to its carrier starts at `offset`. */
    double w[2];
    lk_world_point(as->comps[on].state, q, w);
    char id[96], pid[128];
    if (lk_assembly_unique_id(as, "crank", id, sizeof id))
        return lk_error_set(err, LK_ERANGE, -1, NULL, "no free id");
    double st[3] = {as->comps[on].state[0] + offset, w[0], w[1]};
    int c = lk_assembly_add_component(as, id, st, LK_ROLE_DRIVER, 0);
    if (c < 0)
        return lk_error_set(err, c, -1, NULL, "out of memory");
    struct lk_component *cp = &as->comps[c];
    cp->has_segment = 1;
    memset(cp->segment, 0, sizeof cp->segment);
    cp->segment[1][0] = length;
    double o[2] = {0, 0};
    char base[200];
    snprintf(base, sizeof base, "%s-axle", id);
    int rc;
    if ((rc = lk_assembly_unique_id(as, base, pid, sizeof pid)) ||
        (rc = lk_assembly_add_pin(as, pid, on, q, c, o)) < 0)
        return lk_error_set(err, rc, -1, NULL, "cannot add pin");
    int pin = rc;
    /* The motor takes its pin's id, as joint motors do in the examples. */
    if ((rc = lk_assembly_add_motor_speed(as, pid, pin, speed, offset)) < 0)
        return lk_error_set(err, rc, -1, NULL, "cannot add motor");
    return 0;
}
