/*
 * The CMA-ES optimizer of the core (include/lk/cmaes.h): sampling in ask(), ranking,
 * recombination, cumulative step-size adaptation and the rank-one, rank-mu and active
 * covariance updates in tell(), the lazy eigendecomposition, the stopping criteria with
 * IPOP restarts, the boundary transformation and the state blob. The formulas follow
 * Hansen's tutorial (2016/2023, Table 1 and the active-CMA section) with pycma's
 * defaults; the comments name each step after it.
 *
 * Layout: the struct owns two allocations of doubles. The first holds everything whose
 * size depends on the dimension only (vectors, C, B, LAPACK workspace, histories); the
 * second everything that depends on the population size (normal vectors z, steps y,
 * values, weights), reallocated only when an IPOP restart or a load needs more room.
 * ask() and tell() allocate nothing else. Matrices are row-major n x n; C is kept in its
 * upper triangle (i <= j), which LAPACK, reading column-major, sees as the lower one. Row
 * k of B is the k-th eigenvector b_k, d[k] the square root of its eigenvalue, so a step
 * is y = sum_k d[k] z[k] b_k and C^-1/2 y = sum_k z[k] b_k. The two products that cost
 * lambda n^2 (sampling, Y = Z diag(d) B, and the rank-mu update of C) are one
 * cblas_dgemm each; dsyevd, the only O(n^3) step, runs once more than eigen_gap
 * evaluations have passed since it last ran (every generation up to about 90 dimensions
 * at the default population, every few generations above).
 */
#include <cblas.h>
#include <lapacke.h>
#include <limits.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "lk/cmaes.h"
#include "lk/err.h"
#include "lk/rng.h"

#define MAX_DIM 10000
#define MAX_LAMBDA (1 << 24)
#define MAX_RESTARTS 30
#define COND_MAX 1e14
#define TOLUPSIGMA 1e20
#define HIST_BASE 20000

/* ================================================================================== */
/* Random numbers                                                                     */
/* ================================================================================== */

static void rng_seed(struct lk_cmaes *c, uint64_t seed)
{
    lk_xoshiro256_seed(c->rng, seed);
    c->has_spare = 0;
    c->spare = 0.0;
}

/*
 * Fill `out` with `count` standard normal deviates by Marsaglia's polar method. Pairs
 * are produced together; an unused second deviate is kept in the struct for the next
 * call, so the stream does not depend on how it is cut into calls.
 */
static void fill_normal(struct lk_cmaes *c, double *restrict out, size_t count)
{
    uint64_t s[4];
    size_t i = 0;
    memcpy(s, c->rng, sizeof s);
    if (count && c->has_spare) {
        out[i++] = c->spare;
        c->has_spare = 0;
    }
    while (i < count) {
        double u, v, q;
        do {
            u = (double)(lk_xoshiro256_next(s) >> 11) * 0x1p-52 - 1.0;
            v = (double)(lk_xoshiro256_next(s) >> 11) * 0x1p-52 - 1.0;
            q = u * u + v * v;
        } while (q >= 1.0 || q == 0.0);
        double f = sqrt(-2.0 * log(q) / q);
        out[i++] = u * f;
        if (i < count) {
            out[i++] = v * f;
        } else {
            c->spare = v * f;
            c->has_spare = 1;
        }
    }
    memcpy(c->rng, s, sizeof s);
}

/* ================================================================================== */
/* Strategy parameters                                                                */
/* ================================================================================== */

static int default_lambda(int n)
{
    return 4 + (int)floor(3.0 * log((double)n));
}

/* Length of the tolfun history and minimum length of the stagnation history. */
static long long tolfun_len(const struct lk_cmaes *c)
{
    return 10 + (30LL * c->n + c->lambda - 1) / c->lambda;
}

static long long stag_min_len(const struct lk_cmaes *c)
{
    return 120 + (30LL * c->n + c->lambda - 1) / c->lambda;
}

/*
 * Weights and learning rates for the current lambda (the tutorial's Table 1):
 * w'_i = ln((lambda + 1) / 2) - ln i; positive weights sum to one; negative weights are
 * scaled to sum to -min(alpha_mu^-, alpha_mueff^-, alpha_posdef^-).
 */
static void setup_strategy(struct lk_cmaes *c)
{
    int n = c->n, lam = c->lambda, mu = lam / 2;
    double *w = c->w, base = log((lam + 1) / 2.0);
    double spos = 0.0, sneg = 0.0, qpos = 0.0, qneg = 0.0;
    double dn = (double)n;

    for (int k = 0; k < lam; k++) {
        w[k] = base - log(k + 1.0);
        if (k < mu) {
            spos += w[k];
            qpos += w[k] * w[k];
        } else {
            sneg += w[k];
            qneg += w[k] * w[k];
        }
    }
    c->mu = mu;
    c->mueff = spos * spos / qpos;
    double mueffneg = qneg > 0.0 ? sneg * sneg / qneg : 0.0;
    double mueff = c->mueff;

    c->cs = (mueff + 2.0) / (dn + mueff + 5.0);
    c->ds = 1.0 + 2.0 * fmax(0.0, sqrt((mueff - 1.0) / (dn + 1.0)) - 1.0) + c->cs;
    c->cc = (4.0 + mueff / dn) / (dn + 4.0 + 2.0 * mueff / dn);
    c->c1 = 2.0 / ((dn + 1.3) * (dn + 1.3) + mueff);
    c->cmu = fmin(1.0 - c->c1, 2.0 * (0.25 + mueff + 1.0 / mueff - 2.0) /
                                   ((dn + 2.0) * (dn + 2.0) + mueff));

    double amu = 1.0 + c->c1 / c->cmu;
    double ameff = 1.0 + 2.0 * mueffneg / (mueff + 2.0);
    double apos = (1.0 - c->c1 - c->cmu) / (dn * c->cmu);
    double aneg = fmax(0.0, fmin(amu, fmin(ameff, apos)));

    c->sumw = 0.0;
    for (int k = 0; k < lam; k++) {
        if (k < mu)
            w[k] /= spos;
        else
            w[k] = sneg < 0.0 ? aneg * w[k] / -sneg : 0.0;
        c->sumw += w[k];
    }
    c->chin = sqrt(dn) * (1.0 - 1.0 / (4.0 * dn) + 1.0 / (21.0 * dn * dn));
    c->eigen_gap = lam / ((c->c1 + c->cmu) * dn * 10.0);
}

/* ================================================================================== */
/* Boundary transformation                                                            */
/* ================================================================================== */

static void set_margins(struct lk_cmaes *c)
{
    c->has_bounds = 0;
    for (int i = 0; i < c->n; i++) {
        double lb = c->lo[i], ub = c->hi[i];
        int fl = lb > -HUGE_VAL, fu = ub < HUGE_VAL;
        double half = fl && fu ? (ub - lb) / 2.0 : HUGE_VAL;
        c->al[i] = fl ? fmin(half, (1.0 + fabs(lb)) / 20.0) : 0.0;
        c->au[i] = fu ? fmin(half, (1.0 + fabs(ub)) / 20.0) : 0.0;
        c->has_bounds |= fl | fu;
    }
}

/*
 * Map the inner value `v` of coordinate `i` into [lo, hi]: reduce it by the period into
 * [xlow, xup], mirror it into [lb - al, ub + au], then bend the margins quadratically.
 */
static double box1(const struct lk_cmaes *c, int i, double v)
{
    double lb = c->lo[i], ub = c->hi[i], al = c->al[i], au = c->au[i];
    int fl = lb > -HUGE_VAL, fu = ub < HUGE_VAL;

    if (fl && fu) {
        double xlow = lb - 2.0 * al - (ub - lb) / 2.0;
        double xup = ub + 2.0 * au + (ub - lb) / 2.0;
        if (v < xlow || v > xup) {
            double r = 2.0 * (ub - lb + al + au), t = v - xlow;
            t -= r * floor(t / r);
            v = xlow + fmin(fmax(t, 0.0), r);
        }
        if (v < lb - al)
            v = 2.0 * (lb - al) - v;
        if (v > ub + au)
            v = 2.0 * (ub + au) - v;
    } else if (fl) {
        if (v < lb - al)
            v = 2.0 * (lb - al) - v;
    } else if (fu) {
        if (v > ub + au)
            v = 2.0 * (ub + au) - v;
    } else {
        return v;
    }
    if (fl && v < lb + al) {
        double s = v - (lb - al);
        v = lb + s * s / (4.0 * al);
    } else if (fu && v > ub - au) {
        double s = v - (ub + au);
        v = ub - s * s / (4.0 * au);
    }
    return fmin(fmax(v, lb), ub);
}

/* Inverse of box1() for a value inside the bounds: the preimage nearest the box. */
static double unbox1(const struct lk_cmaes *c, int i, double x)
{
    double lb = c->lo[i], ub = c->hi[i], al = c->al[i], au = c->au[i];
    if (lb > -HUGE_VAL && x < lb + al)
        return lb - al + 2.0 * sqrt(al * (x - lb));
    if (ub < HUGE_VAL && x > ub - au)
        return ub + au - 2.0 * sqrt(au * (ub - x));
    return x;
}

/*
 * Keep the mean of a coordinate bounded on both sides within one period of the box: the
 * map is periodic, so shifting by whole periods changes no candidate but keeps the inner
 * values from drifting far (and losing precision).
 */
static void wrap_mean(struct lk_cmaes *c)
{
    for (int i = 0; i < c->n; i++) {
        double lb = c->lo[i], ub = c->hi[i], al = c->al[i], au = c->au[i];
        if (!(lb > -HUGE_VAL && ub < HUGE_VAL))
            continue;
        double r = 2.0 * (ub - lb + al + au);
        double xlow = lb - 2.0 * al - (ub - lb) / 2.0;
        double v = c->m[i];
        if (isfinite(r) && (v < xlow - r || v > xlow + 2.0 * r)) {
            double t = v - xlow;
            t -= r * floor(t / r);
            c->m[i] = xlow + fmin(fmax(t, 0.0), r);
        }
    }
}

/* Candidate k of the pending population, mapped into the box, into `x`. */
static void candidate(const struct lk_cmaes *c, int k, double *restrict x)
{
    int n = c->n;
    const double *restrict y = c->y + (size_t)k * n, *restrict m = c->m;
    double s = c->sigma;
    if (!c->has_bounds) {
        for (int i = 0; i < n; i++)
            x[i] = m[i] + s * y[i];
    } else {
        for (int i = 0; i < n; i++)
            x[i] = box1(c, i, m[i] + s * y[i]);
    }
}

/* ================================================================================== */
/* Workspace                                                                          */
/* ================================================================================== */

static int alloc_core(struct lk_cmaes *c, int n)
{
    size_t nn = (size_t)n * n;
    c->lwork = 1 + 6 * n + 2 * n * n;
    c->liwork = 3 + 5 * n;
    c->hist_cap = HIST_BASE + 15 * n + 200;
    size_t scratch = (size_t)c->hist_cap * 3 / 10 + 2;
    size_t total =
        14 * (size_t)n + 4 * nn + (size_t)c->lwork + 2 * (size_t)c->hist_cap + scratch;
    double *p = malloc(total * sizeof *p);
    c->iwork = malloc((size_t)c->liwork * sizeof *c->iwork);
    if (!p || !c->iwork) {
        free(p);
        free(c->iwork);
        c->iwork = NULL;
        return LK_ENOMEM;
    }
    memset(p, 0, total * sizeof *p);
    double **vec[] = {&c->x0, &c->lo,     &c->hi, &c->al,  &c->au, &c->m,  &c->ps,
                      &c->pc, &c->best_x, &c->d,  &c->eig, &c->zw, &c->yw, &c->tmp};
    for (size_t k = 0; k < sizeof vec / sizeof vec[0]; k++, p += n)
        *vec[k] = p;
    c->cov = p, p += nn;
    c->b = p, p += nn;
    c->b2 = p, p += nn;
    c->bd = p, p += nn;
    c->work = p, p += c->lwork;
    c->hbest = p, p += c->hist_cap;
    c->hmed = p, p += c->hist_cap;
    c->scratch = p;
    return 0;
}

/* Make room for populations of `lam`, dropping the old contents; on failure nothing
 * changes. */
static int alloc_pop(struct lk_cmaes *c, int lam)
{
    if (lam <= c->cap)
        return 0;
    size_t ln = (size_t)lam * c->n, l1n = ln + c->n;
    size_t total = ln + 2 * l1n + 3 * (size_t)lam + 1;
    double *p = malloc(total * sizeof *p);
    int *idx = malloc((size_t)lam * sizeof *idx);
    if (!p || !idx) {
        free(p);
        free(idx);
        return LK_ENOMEM;
    }
    memset(p, 0, total * sizeof *p);
    free(c->z);
    free(c->idx);
    c->z = p, p += ln;
    c->y = p, p += l1n; /* lambda steps, then room for pc */
    c->ys = p, p += l1n;
    c->f = p, p += lam;
    c->w = p, p += lam;
    c->a = p;
    c->idx = idx;
    c->cap = lam;
    return 0;
}

/* Start a run of the strategy from x0 with sigma0 and C = I. */
static void reset_run(struct lk_cmaes *c)
{
    int n = c->n;
    size_t nn = (size_t)n * n;
    for (int i = 0; i < n; i++) {
        c->m[i] = unbox1(c, i, c->x0[i]);
        c->ps[i] = c->pc[i] = 0.0;
        c->d[i] = 1.0;
    }
    memset(c->cov, 0, nn * sizeof *c->cov);
    memset(c->b, 0, nn * sizeof *c->b);
    memset(c->bd, 0, nn * sizeof *c->bd);
    for (int i = 0; i < n; i++)
        c->cov[(size_t)i * n + i] = c->b[(size_t)i * n + i] = c->bd[(size_t)i * n + i] =
            1.0;
    c->sigma = c->sigma0;
    c->gen_run = c->gen_eigen = 0;
    c->hist_len = c->hist_head = 0;
    c->pending = 0;
}

/* ================================================================================== */
/* Init, release, accessors                                                           */
/* ================================================================================== */

int lk_cmaes_init(struct lk_cmaes *c, const struct lk_cmaes_params *p)
{
    if (!c)
        return LK_EINVAL;
    memset(c, 0, sizeof *c);
    if (!p || p->dim < 1 || !p->x0 || !(p->sigma0 > 0.0) || !isfinite(p->sigma0) ||
        p->lambda < 0 || p->lambda == 1 || p->lambda > MAX_LAMBDA ||
        p->ipop_restarts < 0 || p->ipop_restarts > MAX_RESTARTS || p->max_evals < 0 ||
        isnan(p->tolfun) || isnan(p->tolx) ||
        ((p->flags & LK_CMAES_FTARGET) && isnan(p->ftarget)))
        return LK_EINVAL;
    if (p->dim > MAX_DIM)
        return LK_ETOOBIG;
    int n = p->dim;
    int lam = p->lambda ? p->lambda : default_lambda(n);
    if (((long long)lam << p->ipop_restarts) > MAX_LAMBDA)
        return LK_EINVAL;
    for (int i = 0; i < n; i++) {
        double lb = p->lower ? p->lower[i] : -HUGE_VAL;
        double ub = p->upper ? p->upper[i] : HUGE_VAL;
        if (!isfinite(p->x0[i]) || isnan(lb) || isnan(ub) || !(lb < ub) ||
            lb == HUGE_VAL || ub == -HUGE_VAL)
            return LK_EINVAL;
        if (p->x0[i] < lb || p->x0[i] > ub)
            return LK_ERANGE;
    }

    c->n = n;
    int rc = alloc_core(c, n);
    if (rc == 0)
        rc = alloc_pop(c, lam);
    if (rc) {
        lk_cmaes_release(c);
        return rc;
    }
    for (int i = 0; i < n; i++) {
        c->x0[i] = p->x0[i];
        c->lo[i] = p->lower ? p->lower[i] : -HUGE_VAL;
        c->hi[i] = p->upper ? p->upper[i] : HUGE_VAL;
        c->best_x[i] = p->x0[i];
    }
    set_margins(c);
    c->lambda0 = c->lambda = lam;
    c->max_restarts = p->ipop_restarts;
    c->flags = p->flags;
    c->seed = p->seed;
    c->max_evals = p->max_evals;
    c->sigma0 = p->sigma0;
    c->tolfun = p->tolfun == 0.0 ? 1e-12 : p->tolfun;
    c->tolx = p->tolx == 0.0 ? 1e-11 * p->sigma0 : p->tolx;
    c->ftarget = (p->flags & LK_CMAES_FTARGET) ? p->ftarget : 0.0;
    c->best_f = HUGE_VAL;
    rng_seed(c, p->seed);
    setup_strategy(c);
    reset_run(c);
    return 0;
}

void lk_cmaes_release(struct lk_cmaes *c)
{
    if (!c)
        return;
    free(c->x0);
    free(c->iwork);
    free(c->z);
    free(c->idx);
    memset(c, 0, sizeof *c);
}

int lk_cmaes_stop(const struct lk_cmaes *c)
{
    return c->stop;
}

long long lk_cmaes_max_evals(const struct lk_cmaes *c)
{
    return c->max_evals;
}

int lk_cmaes_set_max_evals(struct lk_cmaes *c, long long max_evals)
{
    if (!c || max_evals < 0)
        return LK_EINVAL;
    c->max_evals = max_evals;
    if (c->stop == LK_CMAES_MAXEVALS && (max_evals == 0 || c->evals < max_evals))
        c->stop = LK_CMAES_RUNNING;
    return 0;
}

const char *lk_cmaes_stop_name(int reason)
{
    static const char *const names[] = {
        "running",    "target",    "maxevals",     "tolfun",        "tolx",
        "stagnation", "condition", "noeffectaxis", "noeffectcoord", "tolupsigma",
    };
    if (reason < 0 || reason >= (int)(sizeof names / sizeof names[0]))
        return "unknown";
    return names[reason];
}

const double *lk_cmaes_best_x(const struct lk_cmaes *c)
{
    return c->best_x;
}

double lk_cmaes_best_f(const struct lk_cmaes *c)
{
    return c->best_f;
}

long long lk_cmaes_generation(const struct lk_cmaes *c)
{
    return c->gen;
}

long long lk_cmaes_evaluations(const struct lk_cmaes *c)
{
    return c->evals;
}

double lk_cmaes_sigma(const struct lk_cmaes *c)
{
    return c->sigma;
}

int lk_cmaes_lambda(const struct lk_cmaes *c)
{
    return c->lambda;
}

int lk_cmaes_dim(const struct lk_cmaes *c)
{
    return c->n;
}

int lk_cmaes_max_lambda(const struct lk_cmaes *c)
{
    return c->lambda0 << c->max_restarts;
}

int lk_cmaes_restarts(const struct lk_cmaes *c)
{
    return c->restarts;
}

int lk_cmaes_last_restart(const struct lk_cmaes *c)
{
    return c->last_restart;
}

void lk_cmaes_mean(const struct lk_cmaes *c, double *x)
{
    for (int i = 0; i < c->n; i++)
        x[i] = c->has_bounds ? box1(c, i, c->m[i]) : c->m[i];
}

/* ================================================================================== */
/* Ask                                                                                */
/* ================================================================================== */

/* Row j of bd is d[j] b_j, so that the steps are Y = Z bd. */
static void make_bd(struct lk_cmaes *c)
{
    int n = c->n;
    for (int j = 0; j < n; j++) {
        const double *restrict bj = c->b + (size_t)j * n;
        double *restrict out = c->bd + (size_t)j * n, s = c->d[j];
        for (int i = 0; i < n; i++)
            out[i] = s * bj[i];
    }
}

/*
 * The steps of the pending population, y_k = B D z_k = sum_j z_kj d_j b_j, before
 * scaling by sigma: Y (lambda x n) = Z (lambda x n) bd (n x n). load() recomputes them
 * by this same call, which keeps a restored population bit-identical.
 */
static void sample_y(struct lk_cmaes *c)
{
    int n = c->n;
    cblas_dgemm(CblasRowMajor, CblasNoTrans, CblasNoTrans, c->lambda, n, n, 1.0, c->z, n,
                c->bd, n, 0.0, c->y, n);
}

int lk_cmaes_ask(struct lk_cmaes *c, double *pop)
{
    if (!c || !pop || !c->x0)
        return LK_EINVAL;
    if (c->stop)
        return LK_ESTATE;
    int n = c->n, lam = c->lambda;
    if (!c->pending) {
        fill_normal(c, c->z, (size_t)lam * n);
        sample_y(c);
        c->pending = 1;
    }
    for (int k = 0; k < lam; k++)
        candidate(c, k, pop + (size_t)k * n);
    return 0;
}

/* ================================================================================== */
/* Tell                                                                               */
/* ================================================================================== */

/* Rank order: by value, ties by index (a total order, so the result is unique). */
static int before(const double *f, int a, int b)
{
    return f[a] < f[b] || (f[a] == f[b] && a < b);
}

static void sift(const double *f, int *idx, int root, int end)
{
    for (;;) {
        int child = 2 * root + 1;
        if (child >= end)
            return;
        if (child + 1 < end && before(f, idx[child], idx[child + 1]))
            child++;
        if (!before(f, idx[root], idx[child]))
            return;
        int t = idx[root];
        idx[root] = idx[child];
        idx[child] = t;
        root = child;
    }
}

/* Sort idx[0..lam) by before(): insertion sort for small populations, else heapsort. */
static void rank(const double *f, int *idx, int lam)
{
    if (lam <= 32) {
        for (int i = 1; i < lam; i++) {
            int v = idx[i], j = i;
            for (; j > 0 && before(f, v, idx[j - 1]); j--)
                idx[j] = idx[j - 1];
            idx[j] = v;
        }
        return;
    }
    for (int i = lam / 2 - 1; i >= 0; i--)
        sift(f, idx, i, lam);
    for (int end = lam - 1; end > 0; end--) {
        int t = idx[0];
        idx[0] = idx[end];
        idx[end] = t;
        sift(f, idx, 0, end);
    }
}

/*
 * Refresh B and D from C with LAPACKE_dsyevd. Returns 1 if C is no longer usable:
 * non-finite, not positive definite, condition number above COND_MAX, or LAPACK failed
 * (then B and D stay as they were).
 */
static int update_eigen(struct lk_cmaes *c)
{
    int n = c->n;
    size_t nn = (size_t)n * n;
    c->gen_eigen = c->gen_run;
    for (int i = 0; i < n; i++)
        for (int j = i; j < n; j++)
            if (!isfinite(c->cov[(size_t)i * n + j]))
                return 1;
    memcpy(c->b2, c->cov, nn * sizeof *c->b2);
    int info = LAPACKE_dsyevd_work(LAPACK_COL_MAJOR, 'V', 'L', n, c->b2, n, c->eig,
                                   c->work, c->lwork, c->iwork, c->liwork);
    if (info != 0)
        return 1;
    double *t = c->b;
    c->b = c->b2;
    c->b2 = t;
    for (int k = 0; k < n; k++)
        c->d[k] = sqrt(fmax(c->eig[k], 0.0));
    make_bd(c);
    double emin = c->eig[0], emax = c->eig[n - 1];
    return !(emin > 0.0 && emax <= COND_MAX * emin);
}

/* Entry of the best (which = 0) or median history, `age` generations back. */
static double hist_at(const struct lk_cmaes *c, int which, long long age)
{
    long long i = c->hist_head - 1 - age;
    if (i < 0)
        i += c->hist_cap;
    return (which ? c->hmed : c->hbest)[i];
}

/* Median (upper for even counts) of history entries of ages [from, from + k). */
static double hist_median(struct lk_cmaes *c, int which, long long from, int k)
{
    double *a = c->scratch;
    for (int i = 0; i < k; i++)
        a[i] = hist_at(c, which, from + i);
    int lo = 0, hi = k - 1, want = k / 2;
    while (lo < hi) { /* Hoare's selection */
        double x = a[want];
        int i = lo, j = hi;
        do {
            while (a[i] < x)
                i++;
            while (x < a[j])
                j--;
            if (i <= j) {
                double t = a[i];
                a[i] = a[j];
                a[j] = t;
                i++;
                j--;
            }
        } while (i <= j);
        if (j < want)
            lo = i;
        if (want < i)
            hi = j;
    }
    return a[want];
}

/*
 * The criteria that end a run of the strategy (tolx, tolfun, stagnation, condition,
 * no-effect tests, tolupsigma), checked after a generation; 0 if none holds.
 */
static int run_criterion(struct lk_cmaes *c, int bad_cov)
{
    int n = c->n, lam = c->lambda;
    const double *cov = c->cov, *m = c->m;
    double s = c->sigma;

    if (bad_cov)
        return LK_CMAES_CONDITION;
    if (!(s * c->d[n - 1] <= TOLUPSIGMA * c->sigma0))
        return LK_CMAES_TOLUPSIGMA;
    if (c->tolx > 0.0) {
        int small = 1;
        for (int i = 0; i < n && small; i++)
            small = s * fmax(fabs(c->pc[i]), sqrt(cov[(size_t)i * n + i])) < c->tolx;
        if (small)
            return LK_CMAES_TOLX;
    }
    long long lf = tolfun_len(c);
    if (c->tolfun > 0.0 && c->hist_len >= lf &&
        c->f[c->idx[lam - 1]] - c->f[c->idx[0]] < c->tolfun) {
        double lo = HUGE_VAL, hi = -HUGE_VAL;
        for (long long a = 0; a < lf; a++) {
            double v = hist_at(c, 0, a);
            lo = fmin(lo, v);
            hi = fmax(hi, v);
        }
        if (hi - lo < c->tolfun)
            return LK_CMAES_TOLFUN;
    }
    {
        int k = (int)(c->gen_run % n), same = 1;
        const double *bk = c->b + (size_t)k * n;
        double step = 0.1 * s * c->d[k];
        for (int i = 0; i < n && same; i++)
            same = m[i] + step * bk[i] == m[i];
        if (same)
            return LK_CMAES_NOEFFECTAXIS;
        for (int i = 0; i < n; i++)
            if (m[i] + 0.2 * s * sqrt(cov[(size_t)i * n + i]) == m[i])
                return LK_CMAES_NOEFFECTCOORD;
    }
    long long minlen = stag_min_len(c);
    if (c->gen_run >= minlen) {
        long long w = (c->gen_run + 4) / 5;
        if (w < minlen)
            w = minlen;
        if (w > c->hist_len)
            w = c->hist_len;
        long long every = w / 100 > 10 ? w / 100 : 10;
        int q = (int)(3 * w / 10);
        if (q >= 1 && c->gen_run % every == 0) {
            if (hist_median(c, 0, 0, q) >= hist_median(c, 0, w - q, q) &&
                hist_median(c, 1, 0, q) >= hist_median(c, 1, w - q, q))
                return LK_CMAES_STAGNATION;
        }
    }
    return 0;
}

/* IPOP: double lambda and start a new run from x0. */
static int restart(struct lk_cmaes *c)
{
    int rc = alloc_pop(c, 2 * c->lambda);
    if (rc)
        return rc;
    c->lambda *= 2;
    c->restarts++;
    setup_strategy(c);
    reset_run(c);
    return 0;
}

int lk_cmaes_tell(struct lk_cmaes *c, const double *fitness)
{
    if (!c || !fitness || !c->x0)
        return LK_EINVAL;
    if (!c->pending || c->stop)
        return LK_ESTATE;

    int n = c->n, lam = c->lambda, mu = c->mu;
    double *f = c->f, *zw = c->zw, *yw = c->yw, *m = c->m, *ps = c->ps, *pc = c->pc;
    double *tmp = c->tmp, *cov = c->cov;
    const double *w = c->w;
    int *idx = c->idx;

    for (int k = 0; k < lam; k++) {
        f[k] = isnan(fitness[k]) ? HUGE_VAL : fitness[k];
        idx[k] = k;
    }
    rank(f, idx, lam);
    c->evals += lam;
    c->gen++;
    c->gen_run++;
    double fbest = f[idx[0]];
    if (fbest < c->best_f) {
        c->best_f = fbest;
        candidate(c, idx[0], c->best_x);
    }

    /* Recombination: z_w and y_w = B D z_w from the mu best, then the mean. */
    for (int i = 0; i < n; i++)
        zw[i] = yw[i] = 0.0;
    for (int r = 0; r < mu; r++) {
        const double *restrict z = c->z + (size_t)idx[r] * n;
        const double *restrict y = c->y + (size_t)idx[r] * n;
        double a = w[r];
        for (int i = 0; i < n; i++) {
            zw[i] += a * z[i];
            yw[i] += a * y[i];
        }
    }
    for (int i = 0; i < n; i++)
        m[i] += c->sigma * yw[i];

    /* CSA: p_s = (1 - cs) p_s + sqrt(cs (2 - cs) mueff) B z_w, as C^-1/2 y_w = B z_w. */
    cblas_dgemv(CblasRowMajor, CblasTrans, n, n, 1.0, c->b, n, zw, 1, 0.0, tmp, 1);
    double cs = c->cs, csn = sqrt(cs * (2.0 - cs) * c->mueff), psn2 = 0.0;
    for (int i = 0; i < n; i++) {
        ps[i] = (1.0 - cs) * ps[i] + csn * tmp[i];
        psn2 += ps[i] * ps[i];
    }
    double psn = sqrt(psn2);
    int hsig = psn / sqrt(1.0 - pow(1.0 - cs, 2.0 * (double)c->gen_run)) <
               (1.4 + 2.0 / (n + 1.0)) * c->chin;

    /* Covariance path and C: rank-one, rank-mu and active (negative weight) terms. */
    double cc = c->cc, ccn = hsig ? sqrt(cc * (2.0 - cc) * c->mueff) : 0.0;
    for (int i = 0; i < n; i++)
        pc[i] = (1.0 - cc) * pc[i] + ccn * yw[i];
    /*
     * C = decay C + c1 pc pc^T + cmu sum_k w_k^o y_k y_k^T with w_k^o = w_k for the
     * positive weights and w_k n / |C^-1/2 y_k|^2 (C^-1/2 y_k = B z_k) for the negative
     * ones: one dgemm C = decay C + Ys^T Y over the lambda steps and pc as row lambda,
     * Ys holding each row scaled by its coefficient. Only the upper triangle is used.
     */
    double c1 = c->c1, cmu = c->cmu, *a = c->a;
    double decay = 1.0 + c1 * (hsig ? 0.0 : cc * (2.0 - cc)) - c1 - cmu * c->sumw;
    for (int r = 0; r < lam; r++) {
        double v = w[r];
        if (v < 0.0) {
            const double *restrict z = c->z + (size_t)idx[r] * n;
            double zz = 0.0;
            for (int i = 0; i < n; i++)
                zz += z[i] * z[i];
            v = zz > 0.0 ? v * n / zz : 0.0;
        }
        a[idx[r]] = cmu * v;
    }
    a[lam] = c1;
    memcpy(c->y + (size_t)lam * n, pc, (size_t)n * sizeof *pc);
    for (int k = 0; k <= lam; k++) {
        const double *restrict y = c->y + (size_t)k * n;
        double *restrict ys = c->ys + (size_t)k * n, v = a[k];
        for (int i = 0; i < n; i++)
            ys[i] = v * y[i];
    }
    cblas_dgemm(CblasRowMajor, CblasTrans, CblasNoTrans, n, n, lam + 1, 1.0, c->ys, n,
                c->y, n, decay, cov, n);

    /* Step size; a flat population (equal best and ~lambda/4-th values) widens it. */
    c->sigma *= exp(fmin(1.0, cs / c->ds * (psn / c->chin - 1.0)));
    int q = (int)(0.1 + lam / 4.0);
    if (q < 1)
        q = 1; /* lambda 2 and 3: compare with the second */
    if (f[idx[0]] == f[idx[q]])
        c->sigma *= exp(0.2 + cs / c->ds);
    if (c->has_bounds)
        wrap_mean(c);
    c->pending = 0;

    /* Lazy eigendecomposition (Hansen's tutorial): once the evaluations since the last
       one, lambda per generation of this run, exceed eigen_gap = lambda / ((c1 + cmu)
       n 10), itself a number of evaluations. */
    int bad_cov = 0;
    if ((double)(c->gen_run - c->gen_eigen) * c->lambda > c->eigen_gap)
        bad_cov = update_eigen(c);

    c->hbest[c->hist_head] = fbest;
    c->hmed[c->hist_head] = f[idx[lam / 2]];
    c->hist_head = (c->hist_head + 1) % c->hist_cap;
    if (c->hist_len < c->hist_cap)
        c->hist_len++;

    int why = 0;
    if ((c->flags & LK_CMAES_FTARGET) && c->best_f <= c->ftarget) {
        why = LK_CMAES_TARGET;
    } else if (c->max_evals > 0 && c->evals >= c->max_evals) {
        why = LK_CMAES_MAXEVALS;
    } else {
        why = run_criterion(c, bad_cov);
        if (why && c->restarts < c->max_restarts) {
            int rc = restart(c);
            if (rc) {
                c->stop = why;
                return rc;
            }
            c->last_restart = why;
            why = 0;
        }
    }
    c->stop = why;
    return 0;
}

/* ================================================================================== */
/* State blob                                                                         */
/* ================================================================================== */

/*
 * Layout, little-endian: magic "LKCMAES\0" (8 bytes), version (u32), dim (u32), total
 * size (u64), FNV-1a checksum of all other bytes (u64); then the body written by
 * put_state() in its order: scalars as 64-bit integers or IEEE doubles, vectors, the
 * upper triangle of C, B, the pending z if any, the histories oldest first.
 */
#define BLOB_MAGIC "LKCMAES"
#define BLOB_VERSION 1
#define BLOB_HEADER 32

struct wr {
    unsigned char *p; /* NULL: only count */
    size_t off;
};

static void put_u64(struct wr *w, uint64_t v)
{
    if (w->p)
        for (int i = 0; i < 8; i++)
            w->p[w->off + i] = (unsigned char)(v >> (8 * i));
    w->off += 8;
}

static void put_f64(struct wr *w, double v)
{
    uint64_t u;
    memcpy(&u, &v, sizeof u);
    put_u64(w, u);
}

static void put_vec(struct wr *w, const double *v, size_t k)
{
    for (size_t i = 0; i < k; i++)
        put_f64(w, v[i]);
}

static void put_state(const struct lk_cmaes *c, struct wr *w)
{
    int n = c->n;
    if (w->p) {
        memcpy(w->p, BLOB_MAGIC, 8);
        uint64_t vd = (uint64_t)BLOB_VERSION | (uint64_t)(uint32_t)n << 32;
        for (int i = 0; i < 8; i++)
            w->p[8 + i] = (unsigned char)(vd >> (8 * i));
    }
    w->off = 16;
    put_u64(w, 0); /* size, patched */
    put_u64(w, 0); /* checksum, patched */

    const long long ints[] = {
        c->lambda0,   c->lambda,  c->restarts,  c->max_restarts, c->last_restart,
        c->stop,      c->pending, c->has_spare, c->hist_len,     (long long)c->flags,
        c->max_evals, c->evals,   c->gen,       c->gen_run,      c->gen_eigen,
    };
    for (size_t i = 0; i < sizeof ints / sizeof ints[0]; i++)
        put_u64(w, (uint64_t)ints[i]);
    put_u64(w, c->seed);
    for (int i = 0; i < 4; i++)
        put_u64(w, c->rng[i]);
    const double reals[] = {c->sigma0,  c->sigma,  c->tolfun, c->tolx,
                            c->ftarget, c->best_f, c->spare};
    put_vec(w, reals, sizeof reals / sizeof reals[0]);
    put_vec(w, c->x0, n);
    put_vec(w, c->lo, n);
    put_vec(w, c->hi, n);
    put_vec(w, c->m, n);
    put_vec(w, c->ps, n);
    put_vec(w, c->pc, n);
    put_vec(w, c->best_x, n);
    put_vec(w, c->d, n);
    for (int i = 0; i < n; i++)
        put_vec(w, c->cov + (size_t)i * n + i, (size_t)(n - i));
    put_vec(w, c->b, (size_t)n * n);
    if (c->pending)
        put_vec(w, c->z, (size_t)c->lambda * n);
    for (int which = 0; which < 2; which++)
        for (long long a = c->hist_len - 1; a >= 0; a--)
            put_f64(w, hist_at(c, which, a));
}

static uint64_t blob_checksum(const unsigned char *p, size_t n)
{
    uint64_t h = 0xcbf29ce484222325ULL;
    for (size_t i = 0; i < n; i++) {
        if (i >= 24 && i < 32)
            continue;
        h = (h ^ p[i]) * 0x100000001b3ULL;
    }
    return h;
}

size_t lk_cmaes_state_size(const struct lk_cmaes *c)
{
    struct wr w = {NULL, 0};
    if (!c || !c->x0)
        return 0;
    put_state(c, &w);
    return w.off;
}

int lk_cmaes_save(const struct lk_cmaes *c, void *buf, size_t n)
{
    if (!c || !buf || !c->x0)
        return LK_EINVAL;
    size_t need = lk_cmaes_state_size(c);
    if (n < need)
        return LK_ERANGE;
    struct wr w = {buf, 0};
    put_state(c, &w);
    struct wr h = {buf, 16};
    put_u64(&h, need);
    put_u64(&h, blob_checksum(buf, need));
    return 0;
}

struct rd {
    const unsigned char *p;
    size_t off;
};

static uint64_t get_u64(struct rd *r)
{
    uint64_t v = 0;
    for (int i = 0; i < 8; i++)
        v |= (uint64_t)r->p[r->off + i] << (8 * i);
    r->off += 8;
    return v;
}

static double get_f64(struct rd *r)
{
    uint64_t u = get_u64(r);
    double v;
    memcpy(&v, &u, sizeof v);
    return v;
}

static void get_vec(struct rd *r, double *v, size_t k)
{
    for (size_t i = 0; i < k; i++)
        v[i] = get_f64(r);
}

/* Scalars of a blob, read and checked before anything is committed. */
struct blob_head {
    long long ints[15];
    uint64_t seed, rng[4];
    double reals[7];
};

enum {
    I_LAMBDA0,
    I_LAMBDA,
    I_RESTARTS,
    I_MAXRESTARTS,
    I_LASTRESTART,
    I_STOP,
    I_PENDING,
    I_SPARE,
    I_HISTLEN,
    I_FLAGS,
    I_MAXEVALS,
    I_EVALS,
    I_GEN,
    I_GENRUN,
    I_GENEIGEN
};

static int check_head(const struct lk_cmaes *c, const struct blob_head *h)
{
    const long long *v = h->ints;
    if (v[I_LAMBDA0] < 2 || v[I_LAMBDA0] > MAX_LAMBDA || v[I_RESTARTS] < 0 ||
        v[I_MAXRESTARTS] < v[I_RESTARTS] || v[I_MAXRESTARTS] > MAX_RESTARTS ||
        (v[I_LAMBDA0] << v[I_MAXRESTARTS]) > MAX_LAMBDA ||
        v[I_LAMBDA] != v[I_LAMBDA0] << v[I_RESTARTS])
        return 0;
    if (v[I_LASTRESTART] < 0 || v[I_LASTRESTART] > LK_CMAES_TOLUPSIGMA || v[I_STOP] < 0 ||
        v[I_STOP] > LK_CMAES_TOLUPSIGMA || (v[I_PENDING] & ~1LL) || (v[I_SPARE] & ~1LL) ||
        (v[I_PENDING] && v[I_STOP]))
        return 0;
    if (v[I_HISTLEN] < 0 || v[I_HISTLEN] > c->hist_cap || v[I_HISTLEN] > v[I_GENRUN] ||
        v[I_FLAGS] < 0 || v[I_FLAGS] > (long long)UINT_MAX || v[I_MAXEVALS] < 0 ||
        v[I_EVALS] < 0 || v[I_GEN] < 0 || v[I_GENRUN] < 0 || v[I_GENRUN] > v[I_GEN] ||
        v[I_GENEIGEN] < 0 || v[I_GENEIGEN] > v[I_GENRUN])
        return 0;
    const double *r = h->reals; /* sigma0, sigma, tolfun, tolx, ftarget, best_f, spare */
    if (!(r[0] > 0.0) || !isfinite(r[0]) || !(r[1] > 0.0) || isnan(r[2]) || isnan(r[3]) ||
        isnan(r[4]) || isnan(r[5]) || !isfinite(r[6]))
        return 0;
    return 1;
}

int lk_cmaes_load(struct lk_cmaes *c, const void *buf, size_t size)
{
    if (!c || !buf || !c->x0)
        return LK_EINVAL;
    const unsigned char *p = buf;
    if (size < BLOB_HEADER || memcmp(p, BLOB_MAGIC, 8) != 0)
        return LK_EFORMAT;
    struct rd r = {p, 8};
    uint64_t vd = get_u64(&r), total = get_u64(&r), sum = get_u64(&r);
    if ((uint32_t)vd != BLOB_VERSION || total != size || sum != blob_checksum(p, size))
        return LK_EFORMAT;
    if ((vd >> 32) != (uint64_t)c->n)
        return LK_EINVAL;

    int n = c->n;
    struct blob_head h;
    size_t fixed = BLOB_HEADER + (15 + 5 + 7) * 8;
    if (size < fixed)
        return LK_EFORMAT;
    for (int i = 0; i < 15; i++)
        h.ints[i] = (long long)get_u64(&r);
    h.seed = get_u64(&r);
    for (int i = 0; i < 4; i++)
        h.rng[i] = get_u64(&r);
    for (int i = 0; i < 7; i++)
        h.reals[i] = get_f64(&r);
    if (!check_head(c, &h))
        return LK_EFORMAT;
    size_t nn = (size_t)n * n;
    size_t expect = fixed + 8 * (8 * (size_t)n + (nn + n) / 2 + nn +
                                 (h.ints[I_PENDING] ? (size_t)h.ints[I_LAMBDA] * n : 0) +
                                 2 * (size_t)h.ints[I_HISTLEN]);
    if (expect != size)
        return LK_EFORMAT;

    /* Parameters: x0 within finite, ordered bounds. */
    size_t vecs = r.off;
    for (int i = 0; i < n; i++) {
        struct rd rx = {p, vecs + 8 * (size_t)i};
        struct rd rl = {p, vecs + 8 * ((size_t)n + i)};
        struct rd ru = {p, vecs + 8 * (2 * (size_t)n + i)};
        double x = get_f64(&rx), lb = get_f64(&rl), ub = get_f64(&ru);
        if (!isfinite(x) || isnan(lb) || isnan(ub) || !(lb < ub) || x < lb || x > ub)
            return LK_EFORMAT;
    }
    int pending = (int)h.ints[I_PENDING];
    int rc = alloc_pop(c, (int)h.ints[I_LAMBDA]);
    if (rc)
        return rc;

    /* Commit. */
    c->lambda0 = (int)h.ints[I_LAMBDA0];
    c->lambda = (int)h.ints[I_LAMBDA];
    c->restarts = (int)h.ints[I_RESTARTS];
    c->max_restarts = (int)h.ints[I_MAXRESTARTS];
    c->last_restart = (int)h.ints[I_LASTRESTART];
    c->stop = (int)h.ints[I_STOP];
    c->pending = pending;
    c->has_spare = (int)h.ints[I_SPARE];
    c->hist_len = (int)h.ints[I_HISTLEN];
    c->flags = (unsigned)h.ints[I_FLAGS];
    c->max_evals = h.ints[I_MAXEVALS];
    c->evals = h.ints[I_EVALS];
    c->gen = h.ints[I_GEN];
    c->gen_run = h.ints[I_GENRUN];
    c->gen_eigen = h.ints[I_GENEIGEN];
    c->seed = h.seed;
    memcpy(c->rng, h.rng, sizeof c->rng);
    c->sigma0 = h.reals[0];
    c->sigma = h.reals[1];
    c->tolfun = h.reals[2];
    c->tolx = h.reals[3];
    c->ftarget = h.reals[4];
    c->best_f = h.reals[5];
    c->spare = h.reals[6];
    get_vec(&r, c->x0, n);
    get_vec(&r, c->lo, n);
    get_vec(&r, c->hi, n);
    get_vec(&r, c->m, n);
    get_vec(&r, c->ps, n);
    get_vec(&r, c->pc, n);
    get_vec(&r, c->best_x, n);
    get_vec(&r, c->d, n);
    memset(c->cov, 0, nn * sizeof *c->cov);
    for (int i = 0; i < n; i++)
        get_vec(&r, c->cov + (size_t)i * n + i, (size_t)(n - i));
    get_vec(&r, c->b, nn);
    if (pending)
        get_vec(&r, c->z, (size_t)c->lambda * n);
    for (int i = 0; i < c->hist_len; i++)
        c->hbest[i] = get_f64(&r);
    for (int i = 0; i < c->hist_len; i++)
        c->hmed[i] = get_f64(&r);
    c->hist_head = c->hist_len % c->hist_cap;

    set_margins(c);
    setup_strategy(c);
    make_bd(c);
    if (pending)
        sample_y(c);
    return 0;
}
