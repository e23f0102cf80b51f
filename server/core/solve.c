/*
 * The kinematic solver: constraints and their analytic Jacobian, Newton's method with a
 * damped least-squares fallback, the motion cycle with a tangent predictor, adaptive
 * sub-steps and branch tracking, and sigma_min of the normalised Jacobian by Lanczos on
 * (J^T J)^-1 with the factorisation Newton already made.
 *
 * Units. The solver works on the normalised state s = (alpha, x / L, y / L) per
 * component, with pin points q / L. The constraint rows then measure lengths in units of
 * L and the x, y columns are multiplied by L: the Jacobian of these constraints is
 * exactly FORMAT.md's normalised Jacobian, and every tolerance below is dimensionless.
 *
 * Row order: pins (2 rows each), then motors (1 row), then fixed components (3 rows), in
 * file order, as FORMAT.md stacks them.
 */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <lapacke.h>

#include "core/internal.h"
#include "lk/solve.h"

/* Residual (max-norm, normalised units) at which Newton stops. */
#define NEWTON_TOL 1e-12
#define NEWTON_MAX_ITER 12
/* Sub-steps per sample at the most: 2^MAX_HALVINGS. */
#define MAX_HALVINGS 12
/* A converged step whose Newton correction exceeds this share of the predicted move
 * (plus an absolute allowance) is taken as a jump to another branch and retried
 * smaller. */
#define JUMP_RATIO 0.5
#define JUMP_ABS 1e-6
/* No component may move more than this (radians / L) in one accepted sub-step. */
#define MAX_MOVE 0.35
/* Closure tolerance (normalised) between the pose at t = 1 and at t = 0. */
#define CLOSURE_TOL 1e-6
/* Lanczos for sigma_min: residual tolerance (relative) and step cap. */
#define LANCZOS_TOL 1e-5
#define LANCZOS_MAX 24
/* Systems at least this large use the sparse (KLU) backend. */
#define SPARSE_MIN_ROWS 30

struct lk_solver {
    const struct lk_assembly *a;
    int n, m; /* components, equations (= 3n) */
    double L;
    int n_fixed;
    int *fixed; /* component indices of fixed components */
    struct lk__lin *lin;
    int nnz;
    /* Per pin: value slots of its 12 Jacobian entries; per motor: 2 slots; fixed: 3. */
    int *slot_pin, *slot_motor, *slot_fixed;
    double *s, *s_prev, *s_pred, *c, *dx, *tan, *v, *w, *fix0, *dense, *tmp;
    double *qn; /* normalised pin points, 4 per pin */
    double *krylov; /* m x (LANCZOS_MAX + 1) Lanczos basis */
    double *dmt; /* motor rates dm/dt at the current t */
    int factored; /* factors are those of J at s */
    long sigma_iters; /* inverse-iteration steps, for benchmarks */
    int nomem; /* memory ran out in a factorisation or a solve: the simulation fails,
                  rather than pass that off as a lock or as slightly other numbers */
};

/* ---------------------------------------------------------------- pattern */

static int build_pattern(struct lk_solver *S)
{
    const struct lk_assembly *a = S->a;
    int cap = 12 * a->n_pins + 2 * a->n_motors + 3 * S->n_fixed;
    int *rows = malloc((size_t)cap * sizeof *rows), *cols = malloc((size_t)cap * sizeof *cols);
    if (!rows || !cols) {
        free(rows);
        free(cols);
        return LK_ENOMEM;
    }
    int e = 0;
#define ADD(r, c) (rows[e] = (r), cols[e] = (c), e++)
    for (int k = 0; k < a->n_pins; k++) {
        const struct lk_pin *p = &a->pins[k];
        S->slot_pin[k] = e;
        for (int r = 0; r < 2; r++) {
            for (int j = 0; j < 3; j++)
                ADD(2 * k + r, 3 * p->a + j);
            for (int j = 0; j < 3; j++)
                ADD(2 * k + r, 3 * p->b + j);
        }
    }
    int row = 2 * a->n_pins;
    for (int k = 0; k < a->n_motors; k++) {
        const struct lk_pin *p = &a->pins[a->motors[k].pin];
        S->slot_motor[k] = e;
        ADD(row + k, 3 * p->a);
        ADD(row + k, 3 * p->b);
    }
    row += a->n_motors;
    for (int k = 0; k < S->n_fixed; k++) {
        S->slot_fixed[k] = e;
        for (int j = 0; j < 3; j++)
            ADD(row + 3 * k + j, 3 * S->fixed[k] + j);
    }
#undef ADD
    S->nnz = e;
    S->lin = lk__lin_new(S->m, e, rows, cols, S->m >= SPARSE_MIN_ROWS);
    free(rows);
    free(cols);
    return S->lin ? 0 : LK_ENOMEM;
}

/* ---------------------------------------------------------------- life cycle */

void lk_solver_free(struct lk_solver *S)
{
    if (!S)
        return;
    lk__lin_free(S->lin);
    free(S->fixed);
    free(S->slot_pin);
    free(S->slot_motor);
    free(S->slot_fixed);
    free(S->s);
    free(S->qn);
    free(S->krylov);
    free(S->dmt);
    free(S);
}

struct lk_solver *lk_solver_new(const struct lk_assembly *a, struct lk_error *err)
{
    lk_error_clear(err);
    int rc = lk_assembly_check(a, err);
    if (rc)
        return NULL;
    struct lk_solver *S = calloc(1, sizeof *S);
    if (!S) {
        lk_error_set(err, LK_ENOMEM, -1, NULL, "out of memory");
        return NULL;
    }
    S->a = a;
    S->n = a->n_comps;
    S->m = 3 * a->n_comps;
    S->n_fixed = lk__fixed_count(a);
    size_t m = (size_t)S->m;
    S->fixed = malloc(((size_t)S->n_fixed + 1) * sizeof *S->fixed);
    S->slot_pin = malloc(((size_t)a->n_pins + 1) * sizeof *S->slot_pin);
    S->slot_motor = malloc(((size_t)a->n_motors + 1) * sizeof *S->slot_motor);
    S->slot_fixed = malloc(((size_t)S->n_fixed + 1) * sizeof *S->slot_fixed);
    /* One block for the vectors: s, s_prev, s_pred, c, dx, tan, v, w, fix0, tmp (m each)
     * and the dense matrix (m * m). */
    S->s = malloc((10 * m + m * m) * sizeof *S->s);
    S->qn = malloc(((size_t)a->n_pins * 4 + 1) * sizeof *S->qn);
    S->dmt = malloc(((size_t)a->n_motors + 1) * sizeof *S->dmt);
    S->krylov = malloc(m * (LANCZOS_MAX + 1) * sizeof *S->krylov);
    if (!S->krylov || !S->fixed || !S->slot_pin || !S->slot_motor || !S->slot_fixed || !S->s || !S->qn ||
        !S->dmt)
        goto nomem;
    S->s_prev = S->s + m;
    S->s_pred = S->s + 2 * m;
    S->c = S->s + 3 * m;
    S->dx = S->s + 4 * m;
    S->tan = S->s + 5 * m;
    S->v = S->s + 6 * m;
    S->w = S->s + 7 * m;
    S->fix0 = S->s + 8 * m;
    S->tmp = S->s + 9 * m;
    S->dense = S->s + 10 * m;
    for (int i = 0, k = 0; i < a->n_comps; i++)
        if (a->comps[i].fixed)
            S->fixed[k++] = i;
    if (build_pattern(S))
        goto nomem;
    return S;
nomem:
    lk_error_set(err, LK_ENOMEM, -1, NULL, "out of memory");
    lk_solver_free(S);
    return NULL;
}

/* ---------------------------------------------------------------- constraints */

/* Re-read the assembly's numbers: L, normalised pin points, fixed poses. */
static void load_parameters(struct lk_solver *S)
{
    const struct lk_assembly *a = S->a;
    S->L = lk_assembly_length(a);
    double inv = 1.0 / S->L;
    for (int k = 0; k < a->n_pins; k++) {
        const struct lk_pin *p = &a->pins[k];
        S->qn[4 * k + 0] = p->qa[0] * inv;
        S->qn[4 * k + 1] = p->qa[1] * inv;
        S->qn[4 * k + 2] = p->qb[0] * inv;
        S->qn[4 * k + 3] = p->qb[1] * inv;
    }
    for (int k = 0; k < S->n_fixed; k++) {
        const double *st = a->comps[S->fixed[k]].state;
        S->fix0[3 * k + 0] = st[0];
        S->fix0[3 * k + 1] = st[1] * inv;
        S->fix0[3 * k + 2] = st[2] * inv;
    }
}

/* Residual C(s, t) into c; motor rates into S->dmt. Returns the max-norm. */
static double residual(struct lk_solver *S, const double *s, double t, double *c)
{
    const struct lk_assembly *a = S->a;
    double worst = 0;
    for (int k = 0; k < a->n_pins; k++) {
        const struct lk_pin *p = &a->pins[k];
        const double *sa = s + 3 * p->a, *sb = s + 3 * p->b, *q = S->qn + 4 * k;
        double ca = cos(sa[0]), sna = sin(sa[0]), cb = cos(sb[0]), snb = sin(sb[0]);
        c[2 * k] = ca * q[0] - sna * q[1] + sa[1] - (cb * q[2] - snb * q[3] + sb[1]);
        c[2 * k + 1] = sna * q[0] + ca * q[1] + sa[2] - (snb * q[2] + cb * q[3] + sb[2]);
    }
    int row = 2 * a->n_pins;
    for (int k = 0; k < a->n_motors; k++) {
        const struct lk_pin *p = &a->pins[a->motors[k].pin];
        double target = lk_motor_angle(&a->motors[k], t, &S->dmt[k]);
        c[row + k] = s[3 * p->b] - s[3 * p->a] - target;
    }
    row += a->n_motors;
    for (int k = 0; k < S->n_fixed; k++)
        for (int j = 0; j < 3; j++)
            c[row + 3 * k + j] = s[3 * S->fixed[k] + j] - S->fix0[3 * k + j];
    for (int i = 0; i < S->m; i++)
        if (!(fabs(c[i]) <= worst))
            worst = isnan(c[i]) ? INFINITY : fabs(c[i]);
    return worst;
}

/* Jacobian values at s into the factorisation's value array (pattern order). */
static void jacobian(struct lk_solver *S, const double *s)
{
    const struct lk_assembly *a = S->a;
    double *v = lk__lin_values(S->lin);
    for (int k = 0; k < a->n_pins; k++) {
        const struct lk_pin *p = &a->pins[k];
        const double *sa = s + 3 * p->a, *sb = s + 3 * p->b, *q = S->qn + 4 * k;
        double ca = cos(sa[0]), sna = sin(sa[0]), cb = cos(sb[0]), snb = sin(sb[0]);
        /* d(R q)/d alpha = (-(R q)_y, (R q)_x) */
        double rax = ca * q[0] - sna * q[1], ray = sna * q[0] + ca * q[1];
        double rbx = cb * q[2] - snb * q[3], rby = snb * q[2] + cb * q[3];
        double *e = v + S->slot_pin[k];
        e[0] = -ray, e[1] = 1, e[2] = 0, e[3] = rby, e[4] = -1, e[5] = 0;
        e[6] = rax, e[7] = 0, e[8] = 1, e[9] = -rbx, e[10] = 0, e[11] = -1;
    }
    for (int k = 0; k < a->n_motors; k++) {
        double *e = v + S->slot_motor[k];
        e[0] = -1, e[1] = 1;
    }
    for (int k = 0; k < S->n_fixed; k++) {
        double *e = v + S->slot_fixed[k];
        e[0] = e[1] = e[2] = 1;
    }
}

/* Factor J(s); marks S->factored. */
static int factor_at(struct lk_solver *S, const double *s)
{
    jacobian(S, s);
    int rc = lk__lin_factor(S->lin);
    S->factored = rc == 0;
    if (rc == LK_ENOMEM)
        S->nomem = 1;
    return rc;
}

/* ---------------------------------------------------------------- Newton */

/*
 * Damped least-squares step (Levenberg-Marquardt) for when J is singular:
 * (J^T J + mu I) dx = -J^T c, dense. Returns 0 or LK_ESINGULAR.
 */
static int damped_step(struct lk_solver *S, double mu)
{
    int m = S->m;
    double *J = S->dense;
    lk__lin_dense(S->lin, J);
    double *A = malloc((size_t)m * m * sizeof *A);
    if (!A) {
        S->nomem = 1;
        return LK_ENOMEM;
    }
    for (int i = 0; i < m; i++) {
        for (int j = 0; j <= i; j++) {
            double sum = 0;
            for (int k = 0; k < m; k++)
                sum += J[(size_t)i * m + k] * J[(size_t)j * m + k];
            A[(size_t)i * m + j] = A[(size_t)j * m + i] = sum;
        }
        A[(size_t)i * m + i] += mu;
        double g = 0;
        for (int k = 0; k < m; k++)
            g += J[(size_t)i * m + k] * S->c[k];
        S->dx[i] = -g;
    }
    lapack_int info = LAPACKE_dposv(LAPACK_COL_MAJOR, 'L', m, 1, A, m, S->dx, m);
    free(A);
    return info == 0 ? 0 : LK_ESINGULAR;
}

/*
 * Newton on C(s, t) = 0 from S->s. On success S->s holds the solution and the factors
 * are those of J at it, or at the iterate before the last (quadratically small) update
 * when Newton factored on the way: accurate enough for the tangent and for sigma_min,
 * and a factorisation per sample cheaper. Returns 0, LK_ENOCONVERGE.
 * `damped` allows line search and Levenberg-Marquardt steps (first assembly only: along
 * the cycle a solve that needs them is rejected and retried with a smaller step).
 */
static int newton(struct lk_solver *S, double t, int damped, int *iters, double *res_out)
{
    int m = S->m;
    double r = residual(S, S->s, t, S->c);
    double mu = 1e-6;
    int it = 0, fresh = 0, reuse = !damped && S->factored;
    for (; it < (damped ? 200 : NEWTON_MAX_ITER) && r > NEWTON_TOL; it++) {
        if (!isfinite(r))
            break;
        /* The first correction reuses the factors the tangent was computed with (a
         * chord step from the previous pose); later ones refactor. */
        int rc = 0;
        if (!(reuse && it == 0)) {
            rc = factor_at(S, S->s);
            fresh = 1;
        }
        if (rc == 0) {
            for (int i = 0; i < m; i++)
                S->dx[i] = -S->c[i];
            lk__lin_solve(S->lin, S->dx, 0);
        } else if (!damped || damped_step(S, mu) != 0) {
            break;
        }
        if (!damped) {
            for (int i = 0; i < m; i++)
                S->s[i] += S->dx[i];
            r = residual(S, S->s, t, S->c);
            continue;
        }
        /* Backtracking on the residual norm, then LM with growing damping. */
        double step = 1.0, rn = INFINITY;
        for (int ls = 0; ls < 30; ls++) {
            for (int i = 0; i < m; i++)
                S->tmp[i] = S->s[i] + step * S->dx[i];
            rn = residual(S, S->tmp, t, S->c);
            if (rn < r)
                break;
            step *= 0.5;
        }
        if (!(rn < r)) {
            residual(S, S->s, t, S->c);
            mu = mu < 1e6 ? mu * 100 : mu;
            if (damped_step(S, mu) != 0)
                break;
            for (int i = 0; i < m; i++)
                S->tmp[i] = S->s[i] + S->dx[i];
            rn = residual(S, S->tmp, t, S->c);
            if (!(rn < r))
                continue;
        }
        memcpy(S->s, S->tmp, (size_t)m * sizeof *S->s);
        r = rn;
    }
    *iters += it;
    *res_out = r;
    if (!(r <= NEWTON_TOL)) {
        S->factored = 0;
        return LK_ENOCONVERGE;
    }
    if (!fresh && factor_at(S, S->s) != 0)
        return LK_ESINGULAR;
    return 0;
}

/* Tangent ds/dt at the factored pose: J ds/dt = -dC/dt = motor rates (motor rows). */
static void tangent(struct lk_solver *S)
{
    const struct lk_assembly *a = S->a;
    memset(S->tan, 0, (size_t)S->m * sizeof *S->tan);
    for (int k = 0; k < a->n_motors; k++)
        S->tan[2 * a->n_pins + k] = S->dmt[k];
    lk__lin_solve(S->lin, S->tan, 0);
}

/* ---------------------------------------------------------------- sigma_min */

double lk_sigma_min_svd(const double *jac, int m)
{
    double *a = malloc((size_t)m * m * sizeof *a), *sv = malloc((size_t)m * sizeof *sv);
    double out = NAN;
    if (a && sv) {
        memcpy(a, jac, (size_t)m * m * sizeof *a);
        lapack_int info = LAPACKE_dgesdd(LAPACK_COL_MAJOR, 'N', m, m, a, m, sv, NULL, 1,
                                         NULL, 1);
        if (info == 0)
            out = sv[m - 1];
    }
    free(a);
    free(sv);
    return out;
}

/*
 * Hand-written for speed: Lanczos needs only the top eigenpair, with an upper bound at
 * hand, so O(k) Newton steps beat LAPACK at every step (0.4 against 1.8 us for dstev,
 * 1.0 us for dsterf's eigenvalues alone at k = 6; 2.9 against 20 and 12.5 us at k = 24).
 *
 * Largest eigenvalue of the symmetric tridiagonal matrix with diagonal d[0..k) and
 * off-diagonal e[0..k-1), by Newton's method on log det(T - x I) started above it at
 * `hi` (an upper bound: the iteration then decreases monotonically onto the largest
 * root), and its eigenvector y (unit, by two steps of inverse iteration).
 * k <= LANCZOS_MAX. Tested against dstev and dsterf (tests/unit/core/test_linalg.c).
 */
double lk__tridiag_top(const double *d, const double *e, int k, double *y, double hi)
{
    /* Newton on log det(T - x I) from the upper bound `hi`: monotone from above. */
    double x = hi * (1 + 1e-12) + 1e-300;
    for (int it = 0; it < 100 && k > 1; it++) {
        double q = 1, dq = 0, g = 0;
        for (int i = 0; i < k; i++) {
            if (i == 0) {
                q = d[0] - x;
                dq = -1;
            } else {
                double e2 = e[i - 1] * e[i - 1];
                double qn = d[i] - x - e2 / q;
                /* e2 == 0 (a decoupled block): skip the term, 0 / 0 once q hit zero. */
                dq = e2 != 0 ? -1 + e2 * dq / (q * q) : -1;
                q = qn;
            }
            if (q == 0)
                q = -1e-300;
            g += dq / q;
        }
        double step = 1.0 / g;
        x -= step;
        if (fabs(step) <= 1e-13 * fabs(x))
            break;
    }
    if (k == 1)
        x = d[0];
    double theta = x, shift = theta * (1 + 1e-12) + 1e-300;
    for (int i = 0; i < k; i++)
        y[i] = 1.0;
    double c[LANCZOS_MAX], z[LANCZOS_MAX];
    for (int pass = 0; pass < 2; pass++) {
        /* Solve (T - shift I) z = y by the Thomas algorithm. */
        double den = d[0] - shift;
        if (den == 0)
            den = 1e-300;
        c[0] = k > 1 ? e[0] / den : 0;
        z[0] = y[0] / den;
        for (int i = 1; i < k; i++) {
            den = d[i] - shift - e[i - 1] * c[i - 1];
            if (den == 0)
                den = 1e-300;
            c[i] = i < k - 1 ? e[i] / den : 0;
            z[i] = (y[i] - e[i - 1] * z[i - 1]) / den;
        }
        for (int i = k - 2; i >= 0; i--)
            z[i] -= c[i] * z[i + 1];
        double n = 0;
        for (int i = 0; i < k; i++)
            n += z[i] * z[i];
        n = sqrt(n);
        for (int i = 0; i < k; i++)
            y[i] = n > 0 ? z[i] / n : (i == 0);
    }
    return theta;
}

/*
 * Smallest singular value of the factored J: Lanczos on (J^T J)^-1 = J^-1 J^-T, whose
 * largest eigenvalue is 1 / sigma_min^2, each step two triangular solves with the
 * factors Newton already made, with full reorthogonalisation. It starts from the
 * previous sample's Ritz vector (S->v), so along a cycle it usually settles in a few
 * steps. Converged when the residual bound beta_k |y_k| of the Ritz pair is below
 * LANCZOS_TOL times the Ritz value (the value is then good to about the square of
 * that); after LANCZOS_MAX steps the SVD answers instead.
 */
static double sigma_min(struct lk_solver *S, int exact, int *fallbacks)
{
    int m = S->m;
    if (!S->factored)
        return 0.0;
    if (exact) {
        lk__lin_dense(S->lin, S->dense);
        return lk_sigma_min_svd(S->dense, m);
    }
    if (lk__lin_extract(S->lin) == LK_ENOMEM) /* many solves follow with these factors */
        S->nomem = 1;
    double *Q = S->krylov, alpha[LANCZOS_MAX], beta[LANCZOS_MAX], y[LANCZOS_MAX];
    double theta_prev = 0;
    double nv = 0;
    for (int i = 0; i < m; i++)
        nv += S->v[i] * S->v[i];
    nv = sqrt(nv);
    if (!(nv > 0) || !isfinite(nv)) {
        for (int i = 0; i < m; i++)
            S->v[i] = 1 + 0.01 * (i % 7);
        nv = 0;
        for (int i = 0; i < m; i++)
            nv += S->v[i] * S->v[i];
        nv = sqrt(nv);
    }
    for (int i = 0; i < m; i++)
        Q[i] = S->v[i] / nv;
    for (int k = 0; k < LANCZOS_MAX; k++) {
        double *q = Q + (size_t)k * m, *w = S->w;
        memcpy(w, q, (size_t)m * sizeof *w);
        lk__lin_solve(S->lin, w, 1); /* J^-T q */
        lk__lin_solve(S->lin, w, 0); /* J^-1 J^-T q */
        double a = 0;
        for (int i = 0; i < m; i++)
            a += q[i] * w[i];
        if (!isfinite(a))
            return 0.0;
        alpha[k] = a;
        for (int pass = 0; pass < 1; pass++) /* full reorthogonalisation */
            for (int j = 0; j <= k; j++) {
                const double *qj = Q + (size_t)j * m;
                double h = 0;
                for (int i = 0; i < m; i++)
                    h += qj[i] * w[i];
                for (int i = 0; i < m; i++)
                    w[i] -= h * qj[i];
            }
        double b = 0;
        for (int i = 0; i < m; i++)
            b += w[i] * w[i];
        b = sqrt(b);
        beta[k] = b;
        double bound = k == 0 ? a : fmax(theta_prev, a) + beta[k - 1];
        double theta = lk__tridiag_top(alpha, beta, k + 1, y, bound);
        theta_prev = theta;
        if (b * fabs(y[k]) <= LANCZOS_TOL * theta || k + 1 == m || b <= 1e-300) {
            S->sigma_iters += k + 1;
            for (int i = 0; i < m; i++) {
                double v = 0;
                for (int j = 0; j <= k; j++)
                    v += Q[(size_t)j * m + i] * y[j];
                S->v[i] = v;
            }
            return theta > 0 ? 1.0 / sqrt(theta) : 0.0;
        }
        double *qn = Q + (size_t)(k + 1) * m;
        for (int i = 0; i < m; i++)
            qn[i] = w[i] / b;
    }
    (*fallbacks)++;
    S->sigma_iters += LANCZOS_MAX;
    lk__lin_dense(S->lin, S->dense);
    return lk_sigma_min_svd(S->dense, m);
}

/* ---------------------------------------------------------------- the cycle */

const char *lk_event_name(enum lk_event_kind kind)
{
    switch (kind) {
    case LK_EVENT_LOCK:
        return "lock";
    case LK_EVENT_BRANCH_JUMP:
        return "branch-jump";
    case LK_EVENT_NO_CLOSURE:
        return "no-closure";
    }
    return "unknown";
}

void lk_motion_release(struct lk_motion *m)
{
    free(m->states);
    free(m->markers);
    free(m->sigma_min);
    free(m->residual);
    free(m->events);
    memset(m, 0, sizeof *m);
}

static int add_event(struct lk_motion *mo, int *cap, int sample, double t,
                     enum lk_event_kind kind, const char *fmt, ...)
    __attribute__((format(printf, 6, 7)));

static int add_event(struct lk_motion *mo, int *cap, int sample, double t,
                     enum lk_event_kind kind, const char *fmt, ...)
{
    if (lk__grow((void **)&mo->events, cap, mo->n_events + 1, sizeof *mo->events))
        return LK_ENOMEM;
    struct lk_event *e = &mo->events[mo->n_events++];
    e->sample = sample;
    e->t = t;
    e->kind = kind;
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(e->detail, sizeof e->detail, fmt, ap);
    va_end(ap);
    return 0;
}

/* Write the pose S->s (normalised) as world states and markers of sample j. */
static void record(struct lk_solver *S, struct lk_motion *mo, int j)
{
    const struct lk_assembly *a = S->a;
    double *st = mo->states + (size_t)j * S->n * 3;
    for (int i = 0; i < S->n; i++) {
        st[3 * i] = S->s[3 * i];
        st[3 * i + 1] = S->s[3 * i + 1] * S->L;
        st[3 * i + 2] = S->s[3 * i + 2] * S->L;
    }
    double *mk = mo->markers + (size_t)j * a->n_markers * 2;
    for (int k = 0; k < a->n_markers; k++)
        lk_world_point(st + 3 * a->markers[k].component, a->markers[k].q, mk + 2 * k);
}

/*
 * Advance S->s from phase t0 to t1 by predictor-corrector sub-steps. Returns 0, or
 * LK_ELOCK when no solution could be followed (S->s then holds the last good pose).
 * Sets *jumped when a step had to be accepted although it moved unlike the prediction
 * or passed a sign change of det J (a singular pose).
 */
static int advance(struct lk_solver *S, double t0, double t1, int *sign, int *jumped,
                   struct lk_motion *mo, double *res)
{
    int m = S->m;
    double t = t0, h = t1 - t0, hmin = (t1 - t0) / (1 << MAX_HALVINGS);
    *jumped = 0;
    while (t < t1 - 1e-15) {
        if (t + h > t1)
            h = t1 - t;
        memcpy(S->s_prev, S->s, (size_t)m * sizeof *S->s);
        tangent(S); /* factors are J at s_prev, rates at t */
        for (int i = 0; i < m; i++)
            S->s[i] = S->s_prev[i] + h * S->tan[i];
        memcpy(S->s_pred, S->s, (size_t)m * sizeof *S->s);
        int rc = newton(S, t + h, 0, &mo->newton_iterations, res);
        int ok = rc == 0;
        if (ok) {
            double pred = 0, corr = 0, move = 0;
            for (int i = 0; i < m; i++) {
                pred = fmax(pred, fabs(S->s_pred[i] - S->s_prev[i]));
                corr = fmax(corr, fabs(S->s[i] - S->s_pred[i]));
                move = fmax(move, fabs(S->s[i] - S->s_prev[i]));
            }
            int smooth = corr <= JUMP_RATIO * pred + JUMP_ABS && move <= MAX_MOVE;
            int sg = lk__lin_det_sign(S->lin);
            if (!smooth || sg != *sign) {
                if (h > hmin) {
                    ok = 0; /* retry smaller before deciding */
                } else {
                    *jumped = 1;
                }
            }
            if (ok)
                *sign = sg;
        }
        if (ok) {
            t += h;
            if (h < t1 - t0)
                mo->substeps++;
            h = fmin(2 * h, t1 - t0);
            continue;
        }
        /* Restore and halve. */
        memcpy(S->s, S->s_prev, (size_t)m * sizeof *S->s);
        if (h <= hmin) {
            residual(S, S->s, t, S->c);
            factor_at(S, S->s);
            return LK_ELOCK;
        }
        h *= 0.5;
        if (factor_at(S, S->s) != 0)
            return LK_ELOCK;
        residual(S, S->s, t, S->c);
    }
    return 0;
}

static int alloc_motion(struct lk_motion *mo, int N, int n, int nm)
{
    memset(mo, 0, sizeof *mo);
    mo->samples = N;
    mo->n_comps = n;
    mo->n_markers = nm;
    mo->states = malloc((size_t)N * n * 3 * sizeof(double));
    mo->markers = malloc(((size_t)N * nm * 2 + 1) * sizeof(double));
    mo->sigma_min = malloc((size_t)N * sizeof(double));
    mo->residual = malloc((size_t)N * sizeof(double));
    if (!mo->states || !mo->markers || !mo->sigma_min || !mo->residual) {
        lk_motion_release(mo);
        return LK_ENOMEM;
    }
    for (int j = 0; j < N; j++)
        mo->sigma_min[j] = mo->residual[j] = NAN;
    return 0;
}

int lk_solver_simulate(struct lk_solver *S, const struct lk_sim_options *opt,
                       struct lk_motion *mo, struct lk_error *err)
{
    const struct lk_assembly *a = S->a;
    int N = opt && opt->samples > 0 ? opt->samples : a->samples;
    unsigned flags = opt ? opt->flags : 0;
    int ev_cap = 0, fallbacks = 0;
    lk_error_clear(err);
    if (N < 1 || N > LK_MAX_SAMPLES)
        return lk_error_set(err, LK_EINVAL, -1, NULL, "samples must be from 1 to %d",
                            LK_MAX_SAMPLES);
    if (alloc_motion(mo, N, S->n, a->n_markers))
        return lk_error_set(err, LK_ENOMEM, -1, NULL, "out of memory");
    load_parameters(S);
    lk__lin_reset(S->lin); /* the same answer whatever this solver did before */
    mo->characteristic_length = S->L;
    const double *st0 = opt && opt->start ? opt->start : NULL;
    for (int i = 0; i < S->n; i++) {
        const double *w = st0 ? st0 + 3 * i : a->comps[i].state;
        S->s[3 * i] = w[0];
        S->s[3 * i + 1] = w[1] / S->L;
        S->s[3 * i + 2] = w[2] / S->L;
    }
    for (int i = 0; i < S->m; i++)
        S->v[i] = 1.0;
    S->nomem = 0;
    S->factored = 0;
    double res = 0;
    /* From a given pose plain Newton only polishes: it cannot wander to another branch. */
    int rc = newton(S, 0.0, st0 == NULL, &mo->newton_iterations, &res);
    if (rc && st0 && !S->nomem) {
        lk_motion_release(mo);
        return lk_error_set(err, LK_ENOCONVERGE, 0, NULL,
                            "the start pose is not on the constraints at t = 0 (residual "
                            "%.3g after Newton)",
                            res);
    }
    if (rc) {
        lk_motion_release(mo);
        if (S->nomem)
            return lk_error_set(err, LK_ENOMEM, -1, NULL, "out of memory");
        if (rc == LK_ESINGULAR)
            return lk_error_set(err, LK_ESINGULAR, 0, NULL,
                                "the constraint Jacobian is singular at t = 0: some part "
                                "is under- or over-constrained");
        return lk_error_set(err, LK_ENOCONVERGE, 0, NULL,
                            "the assembly cannot be put together at t = 0 (residual "
                            "%.3g after Newton)",
                            res);
    }
    double *s0 = malloc((size_t)S->m * sizeof *s0);
    if (!s0) {
        lk_motion_release(mo);
        return lk_error_set(err, LK_ENOMEM, -1, NULL, "out of memory");
    }
    memcpy(s0, S->s, (size_t)S->m * sizeof *s0);
    int sign = lk__lin_det_sign(S->lin);
    int broken = 0;
    for (int j = 0; j <= N; j++) {
        if (j > 0) {
            int jumped = 0;
            double sig_before = j - 1 < N ? mo->sigma_min[j - 1] : NAN;
            rc = advance(S, (double)(j - 1) / N, (double)j / N, &sign, &jumped, mo, &res);
            if (rc == LK_ELOCK) {
                if (add_event(mo, &ev_cap, j < N ? j : N - 1, (double)(j - 1) / N,
                              LK_EVENT_LOCK,
                              "no pose near the previous one between t = %.4f and %.4f: "
                              "the mechanism locks (residual %.2g)",
                              (double)(j - 1) / N, (double)j / N, res))
                    goto nomem;
                broken = 1;
                break;
            }
            if (jumped) {
                if (add_event(mo, &ev_cap, j < N ? j : 0, (double)j / N,
                              LK_EVENT_BRANCH_JUMP,
                              "the pose jumps or passes a singular pose between t = %.4f "
                              "and %.4f (sigma_min %.3g before)",
                              (double)(j - 1) / N, (double)j / N, sig_before))
                    goto nomem;
                broken = 1;
                if (flags & LK_SIM_STOP_EARLY)
                    break;
            }
        }
        if (j == N)
            break;
        record(S, mo, j);
        mo->residual[j] = res;
        mo->sigma_min[j] =
            (flags & LK_SIM_NO_SIGMA) ? NAN
                                      : sigma_min(S, (flags & LK_SIM_EXACT_SIGMA) != 0,
                                                  &fallbacks);
        mo->solved = j + 1;
    }
    if (mo->solved == N && !(broken && (flags & LK_SIM_STOP_EARLY))) {
        /* S->s is the pose at t = 1: compare with t = 0, angles modulo 2 pi. */
        double cl = 0;
        for (int i = 0; i < S->n; i++) {
            cl = fmax(cl, fabs(lk__wrap(S->s[3 * i] - s0[3 * i])));
            cl = fmax(cl, fabs(S->s[3 * i + 1] - s0[3 * i + 1]));
            cl = fmax(cl, fabs(S->s[3 * i + 2] - s0[3 * i + 2]));
        }
        mo->closure = cl;
        if (cl > CLOSURE_TOL) {
            if (add_event(mo, &ev_cap, N - 1, 1.0, LK_EVENT_NO_CLOSURE,
                          "after one full turn the pose differs from the start by %.3g "
                          "(in units of L and radians)",
                          cl))
                goto nomem;
            broken = 1;
        }
    } else {
        mo->closure = INFINITY;
    }
    if (S->nomem)
        goto nomem;
    free(s0);
    mo->valid = !broken && mo->solved == N;
    mo->sigma_iterations = S->sigma_iters;
    mo->sigma_fallbacks = fallbacks;
    S->sigma_iters = 0;
    return 0;
nomem:
    /* An event that cannot be recorded: the motion would hide why it is invalid. */
    free(s0);
    lk_motion_release(mo);
    S->sigma_iters = 0;
    return lk_error_set(err, LK_ENOMEM, -1, NULL, "out of memory");
}

int lk_simulate(const struct lk_assembly *a, const struct lk_sim_options *opt,
                struct lk_motion *out, struct lk_error *err)
{
    memset(out, 0, sizeof *out);
    struct lk_solver *S = lk_solver_new(a, err);
    if (!S)
        return err ? err->code : LK_EINVAL;
    int rc = lk_solver_simulate(S, opt, out, err);
    lk_solver_free(S);
    return rc;
}

/* ---------------------------------------------------------------- assembly on a branch */

int lk_solver_pose(struct lk_solver *S, double *states, struct lk_error *err)
{
    const struct lk_assembly *a = S->a;
    lk_error_clear(err);
    load_parameters(S);
    lk__lin_reset(S->lin);
    S->factored = 0;
    S->nomem = 0;
    for (int i = 0; i < S->n; i++) {
        S->s[3 * i] = a->comps[i].state[0];
        S->s[3 * i + 1] = a->comps[i].state[1] / S->L;
        S->s[3 * i + 2] = a->comps[i].state[2] / S->L;
    }
    int iters = 0;
    double res = 0;
    int rc = newton(S, 0.0, 1, &iters, &res);
    S->factored = 0;
    if (S->nomem)
        return lk_error_set(err, LK_ENOMEM, -1, NULL, "out of memory");
    if (rc == LK_ESINGULAR)
        return lk_error_set(err, LK_ESINGULAR, 0, NULL,
                            "the constraint Jacobian is singular at t = 0: some part is "
                            "under- or over-constrained");
    if (rc)
        return lk_error_set(err, LK_ENOCONVERGE, 0, NULL,
                            "the assembly cannot be put together at t = 0 (residual %.3g "
                            "after Newton)",
                            res);
    for (int i = 0; i < S->n; i++) {
        states[3 * i] = S->s[3 * i];
        states[3 * i + 1] = S->s[3 * i + 1] * S->L;
        states[3 * i + 2] = S->s[3 * i + 2] * S->L;
    }
    return 0;
}

/* Whether `b` has `a`'s structure: the same counts and references, in the same order. */
static int same_structure(const struct lk_assembly *a, const struct lk_assembly *b)
{
    if (a->n_comps != b->n_comps || a->n_pins != b->n_pins || a->n_motors != b->n_motors)
        return 0;
    for (int i = 0; i < a->n_comps; i++)
        if (a->comps[i].fixed != b->comps[i].fixed)
            return 0;
    for (int k = 0; k < a->n_pins; k++)
        if (a->pins[k].a != b->pins[k].a || a->pins[k].b != b->pins[k].b)
            return 0;
    for (int k = 0; k < a->n_motors; k++)
        if (a->motors[k].pin != b->motors[k].pin || a->motors[k].kind != b->motors[k].kind)
            return 0;
    return 1;
}

/*
 * Parameters at lambda between the start values (q0, f0) and the end values (q1, f1),
 * all normalised, into S->qn and S->fix0.
 */
static void blend_parameters(struct lk_solver *S, const double *q0, const double *q1,
                             const double *f0, const double *f1, double lambda)
{
    for (int k = 0; k < 4 * S->a->n_pins; k++)
        S->qn[k] = q0[k] + lambda * (q1[k] - q0[k]);
    for (int k = 0; k < 3 * S->n_fixed; k++)
        S->fix0[k] = f0[k] + lambda * (f1[k] - f0[k]);
}

/* Pose tangent ds/dlambda at the factored pose: J ds = -dC/dlambda. */
static void parameter_tangent(struct lk_solver *S, const double *q0, const double *q1,
                              const double *f0, const double *f1)
{
    const struct lk_assembly *a = S->a;
    double *d = S->tan;
    memset(d, 0, (size_t)S->m * sizeof *d);
    for (int k = 0; k < a->n_pins; k++) {
        const struct lk_pin *p = &a->pins[k];
        const double *dq0 = q0 + 4 * k, *dq1 = q1 + 4 * k;
        double ua = dq1[0] - dq0[0], va = dq1[1] - dq0[1];
        double ub = dq1[2] - dq0[2], vb = dq1[3] - dq0[3];
        double aa = S->s[3 * p->a], ab = S->s[3 * p->b];
        double ca = cos(aa), sa = sin(aa), cb = cos(ab), sb = sin(ab);
        d[2 * k] = -((ca * ua - sa * va) - (cb * ub - sb * vb));
        d[2 * k + 1] = -((sa * ua + ca * va) - (sb * ub + cb * vb));
    }
    int row = 2 * a->n_pins + a->n_motors;
    for (int k = 0; k < 3 * S->n_fixed; k++)
        d[row + k] = f1[k] - f0[k];
    lk__lin_solve(S->lin, d, 0);
}

int lk_solver_assemble(struct lk_solver *S, const struct lk_assembly *from,
                       const double *from_states, double *states, struct lk_error *err)
{
    const struct lk_assembly *a = S->a;
    int m = S->m, np4 = 4 * a->n_pins, nf3 = 3 * S->n_fixed, rc = 0;
    lk_error_clear(err);
    if (!same_structure(a, from))
        return lk_error_set(err, LK_EINVAL, -1, NULL,
                            "the reference assembly has another structure");
    double *buf = malloc(((size_t)2 * np4 + 2 * nf3 + 1) * sizeof *buf);
    if (!buf)
        return lk_error_set(err, LK_ENOMEM, -1, NULL, "out of memory");
    double *q0 = buf, *q1 = buf + np4, *f0 = q1 + np4, *f1 = f0 + nf3;
    load_parameters(S); /* the end values, in units of the end assembly's L */
    memcpy(q1, S->qn, (size_t)np4 * sizeof *q1);
    memcpy(f1, S->fix0, (size_t)nf3 * sizeof *f1);
    double inv = 1.0 / S->L;
    for (int k = 0; k < a->n_pins; k++) {
        q0[4 * k + 0] = from->pins[k].qa[0] * inv;
        q0[4 * k + 1] = from->pins[k].qa[1] * inv;
        q0[4 * k + 2] = from->pins[k].qb[0] * inv;
        q0[4 * k + 3] = from->pins[k].qb[1] * inv;
    }
    for (int k = 0; k < S->n_fixed; k++) {
        const double *st = from->comps[S->fixed[k]].state;
        f0[3 * k + 0] = st[0];
        f0[3 * k + 1] = st[1] * inv;
        f0[3 * k + 2] = st[2] * inv;
    }
    for (int i = 0; i < S->n; i++) {
        S->s[3 * i] = from_states[3 * i];
        S->s[3 * i + 1] = from_states[3 * i + 1] * inv;
        S->s[3 * i + 2] = from_states[3 * i + 2] * inv;
    }
    lk__lin_reset(S->lin);
    S->factored = 0;
    S->nomem = 0;
    blend_parameters(S, q0, q1, f0, f1, 0.0);
    int iters = 0;
    double res;
    /* The reference pose must already be assembled: Newton only polishes it. */
    if (residual(S, S->s, 0.0, S->c) > 1e-6 || newton(S, 0.0, 0, &iters, &res) != 0) {
        rc = S->nomem ? lk_error_set(err, LK_ENOMEM, -1, NULL, "out of memory")
                      : lk_error_set(err, LK_EINVAL, -1, NULL,
                                     "the reference pose is not on its constraints");
        goto out;
    }
    int sign = lk__lin_det_sign(S->lin), failure = 0;
    double lam = 0, h = 1, hmin = 1.0 / (1 << MAX_HALVINGS);
    while (lam < 1 - 1e-15) {
        if (lam + h > 1)
            h = 1 - lam;
        memcpy(S->s_prev, S->s, (size_t)m * sizeof *S->s);
        parameter_tangent(S, q0, q1, f0, f1); /* factors are J at s_prev */
        for (int i = 0; i < m; i++)
            S->s[i] = S->s_prev[i] + h * S->tan[i];
        memcpy(S->s_pred, S->s, (size_t)m * sizeof *S->s);
        blend_parameters(S, q0, q1, f0, f1, lam + h);
        S->factored = 0; /* the factors are those of the old parameters */
        int ok = newton(S, 0.0, 0, &iters, &res) == 0, why = LK_ELOCK;
        if (ok) {
            double pred = 0, corr = 0, move = 0;
            for (int i = 0; i < m; i++) {
                pred = fmax(pred, fabs(S->s_pred[i] - S->s_prev[i]));
                corr = fmax(corr, fabs(S->s[i] - S->s_pred[i]));
                move = fmax(move, fabs(S->s[i] - S->s_prev[i]));
            }
            if (!(corr <= JUMP_RATIO * pred + JUMP_ABS && move <= MAX_MOVE) ||
                lk__lin_det_sign(S->lin) != sign) {
                ok = 0;
                why = LK_EBRANCH;
            }
        }
        if (ok) {
            lam += h;
            h = fmin(2 * h, 1.0);
            continue;
        }
        memcpy(S->s, S->s_prev, (size_t)m * sizeof *S->s);
        blend_parameters(S, q0, q1, f0, f1, lam);
        if (S->nomem || h <= hmin) {
            failure = S->nomem ? LK_ENOMEM : why;
            break;
        }
        h *= 0.5;
        if (factor_at(S, S->s) != 0) {
            failure = S->nomem ? LK_ENOMEM : LK_ELOCK;
            break;
        }
    }
    if (failure == LK_ENOMEM)
        rc = lk_error_set(err, LK_ENOMEM, -1, NULL, "out of memory");
    else if (failure == LK_EBRANCH)
        rc = lk_error_set(err, LK_EBRANCH, -1, NULL,
                          "moving the pins from the reference passes a singular pose at "
                          "t = 0 (%.0f%% of the way): the new pose would be on another "
                          "assembly branch",
                          100 * lam);
    else if (failure)
        rc = lk_error_set(err, LK_ELOCK, -1, NULL,
                          "the assembly cannot follow the pins from the reference at t = 0 "
                          "(%.0f%% of the way): it cannot be put together there",
                          100 * lam);
    else
        for (int i = 0; i < S->n; i++) {
            states[3 * i] = S->s[3 * i];
            states[3 * i + 1] = S->s[3 * i + 1] * S->L;
            states[3 * i + 2] = S->s[3 * i + 2] * S->L;
        }
out:
    load_parameters(S);
    S->factored = 0;
    free(buf);
    return rc;
}

/* ---------------------------------------------------------------- public helpers */

/* Solver state from world states, without simulating; NULL with `*rc` set (LK_ENOMEM,
 * or the assembly check's code). */
static struct lk_solver *solver_at(const struct lk_assembly *a, const double *states,
                                   int *rc)
{
    struct lk_error err;
    struct lk_solver *S = lk_solver_new(a, &err);
    if (!S) {
        *rc = err.code ? err.code : LK_EINVAL;
        return NULL;
    }
    load_parameters(S);
    for (int i = 0; i < S->n; i++) {
        S->s[3 * i] = states[3 * i];
        S->s[3 * i + 1] = states[3 * i + 1] / S->L;
        S->s[3 * i + 2] = states[3 * i + 2] / S->L;
    }
    return S;
}

int lk_normalised_jacobian(const struct lk_assembly *a, const double *states, double *jac)
{
    int rc;
    struct lk_solver *S = solver_at(a, states, &rc);
    if (!S)
        return rc;
    jacobian(S, S->s);
    lk__lin_dense(S->lin, jac);
    lk_solver_free(S);
    return 0;
}

int lk_constraint_residual(const struct lk_assembly *a, const double *states, double t,
                           double *res)
{
    int rc;
    struct lk_solver *S = solver_at(a, states, &rc);
    if (!S)
        return rc;
    residual(S, S->s, t, res);
    lk_solver_free(S);
    return 0;
}

int lk_marker_errors(const struct lk_assembly *a, const struct lk_motion *m,
                     const struct lk_target *target, double *rms, double *max)
{
    if (target->samples != m->samples || m->solved != m->samples ||
        !(target->characteristic_length > 0))
        return LK_EINVAL;
    double sum = 0, worst = 0, inv = 1.0 / target->characteristic_length;
    long count = 0;
    for (int k = 0; k < a->n_markers; k++) {
        const struct lk_marker *mk = &a->markers[k];
        const struct lk_track *tr = lk_target_marker(target, mk->id);
        /* Without a marker track, the target state of its component places it. */
        const struct lk_track *ts =
            tr ? NULL : lk_target_state(target, a->comps[mk->component].id);
        if (!tr && !ts)
            continue;
        for (int j = 0; j < m->samples; j++) {
            const double *p = m->markers + ((size_t)j * m->n_markers + k) * 2;
            double want[2];
            if (tr) {
                want[0] = tr->data[2 * j];
                want[1] = tr->data[2 * j + 1];
            } else {
                lk_world_point(ts->data + 3 * j, mk->q, want);
            }
            double d = hypot(p[0] - want[0], p[1] - want[1]) * inv;
            sum += d * d;
            worst = fmax(worst, d);
            count++;
        }
    }
    if (count == 0)
        return LK_EINVAL;
    *rms = sqrt(sum / count);
    *max = worst;
    return 0;
}

/* Item `i`'s `width` numbers at each of the `N` samples of `src` (n items a sample) as
 * the track `t` named `id`; *fail set when out of memory. */
static void column_track(struct lk_track *t, const char *id, const double *src, int n,
                         int i, int width, int N, int *fail)
{
    t->id = lk__strdup(id, fail);
    t->data = malloc((size_t)N * width * sizeof *t->data);
    if (!t->data) {
        *fail = 1;
        return;
    }
    for (int j = 0; j < N; j++)
        memcpy(t->data + (size_t)width * j, src + ((size_t)j * n + i) * width,
               (size_t)width * sizeof *t->data);
}

int lk_target_from_motion(struct lk_target *dst, const struct lk_assembly *a,
                          const struct lk_motion *m)
{
    int fail = 0, N = m->samples;
    memset(dst, 0, sizeof *dst);
    if (m->solved != N)
        return LK_EINVAL;
    dst->samples = N;
    dst->characteristic_length = m->characteristic_length;
    dst->states = calloc((size_t)a->n_comps + 1, sizeof *dst->states);
    dst->markers = calloc((size_t)a->n_markers + 1, sizeof *dst->markers);
    if (!dst->states || !dst->markers) {
        lk_target_release(dst);
        return LK_ENOMEM;
    }
    dst->n_states = a->n_comps;
    dst->n_markers = a->n_markers;
    for (int i = 0; i < a->n_comps; i++)
        column_track(&dst->states[i], a->comps[i].id, m->states, a->n_comps, i, 3, N, &fail);
    for (int k = 0; k < a->n_markers; k++)
        column_track(&dst->markers[k], a->markers[k].id, m->markers, a->n_markers, k, 2, N,
                     &fail);
    if (fail) {
        lk_target_release(dst);
        return LK_ENOMEM;
    }
    return 0;
}
