/*
 * Tests of the kernels the core writes out for speed instead of calling the library,
 * each against the routine it replaces, on random and nearly singular input (fixed
 * seeds, POSIX erand48):
 * - the dense LU (lk__lu_factor/lk__lu_solve, server/core/linalg.c) against LAPACK's
 *   dgetrf/dgetrs: the same pivots and factors, A x = b and A^T x = b, the sign of det A;
 * - the solves with KLU's extracted factors (lk__lin_extract, the sparse backend)
 *   against klu_solve/klu_tsolve of a KLU factorisation made here, and against dense
 *   LAPACK, on block triangular patterns, after refactorisation too; and that they are
 *   right only because KLU's row scaling is off;
 * - the top eigenpair of a symmetric tridiagonal matrix (lk__tridiag_top, solve.c, for
 *   the Lanczos sigma_min) against dstev and dsterf, alone, with decoupled blocks, and
 *   along a Lanczos run.
 */
#include <lapacke.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <suitesparse/klu.h>

#include "../test.h"
#include "core/internal.h"

#define EPS 2.220446049250313e-16

/* ---------------------------------------------------------------- helpers */

static double uniform(unsigned short xs[3])
{
    return 2 * erand48(xs) - 1;
}

static double norm(const double *x, int n)
{
    double s = 0;
    for (int i = 0; i < n; i++)
        s += x[i] * x[i];
    return sqrt(s);
}

/* ||x - y|| / ||y|| */
static double rel_diff(const double *x, const double *y, int n)
{
    double d = 0;
    for (int i = 0; i < n; i++)
        d += (x[i] - y[i]) * (x[i] - y[i]);
    return sqrt(d) / norm(y, n);
}

/* Backward error of x for A x = b (or A^T x = b): ||A x - b|| / (||A||_F ||x||). */
static double backward_error(const double *A, int m, const double *x, const double *b,
                             int trans)
{
    double r = 0, fa = norm(A, m * m);
    for (int i = 0; i < m; i++) {
        double s = -b[i];
        for (int j = 0; j < m; j++)
            s += (trans ? A[(size_t)i * m + j] : A[(size_t)j * m + i]) * x[j];
        r += s * s;
    }
    return sqrt(r) / (fa * norm(x, m));
}

/* The solution of A x = b (trans 'N') or A^T x = b ('T') by dgetrf + dgetrs. */
static int lapack_solve(const double *A, int m, const double *b, char trans, double *x)
{
    double *f = malloc(sizeof(double) * m * m);
    lapack_int *ip = malloc(sizeof(lapack_int) * m);
    memcpy(f, A, sizeof(double) * m * m);
    memcpy(x, b, sizeof(double) * m);
    int info = LAPACKE_dgetrf(LAPACK_COL_MAJOR, m, m, f, m, ip);
    if (info == 0)
        info = LAPACKE_dgetrs(LAPACK_COL_MAJOR, trans, m, 1, f, m, ip, x, m);
    free(f);
    free(ip);
    return info;
}

/* Sign of det A from dgetrf's factors: the diagonal of U and the row interchanges. */
static int lapack_det_sign(const double *A, int m)
{
    double *f = malloc(sizeof(double) * m * m);
    lapack_int *ip = malloc(sizeof(lapack_int) * m);
    memcpy(f, A, sizeof(double) * m * m);
    LAPACKE_dgetrf(LAPACK_COL_MAJOR, m, m, f, m, ip);
    int sign = 1;
    for (int i = 0; i < m; i++)
        if ((f[(size_t)i * m + i] < 0) != (ip[i] != i + 1))
            sign = -sign;
    free(f);
    free(ip);
    return sign;
}

/* A random orthogonal Q (m x m) from the QR of a random matrix; returns det Q (+-1):
 * each Householder reflector with tau != 0 has determinant -1. */
static int random_orthogonal(int m, unsigned short xs[3], double *Q)
{
    double *tau = malloc(sizeof(double) * m);
    for (int i = 0; i < m * m; i++)
        Q[i] = uniform(xs);
    LAPACKE_dgeqrf(LAPACK_COL_MAJOR, m, m, Q, m, tau);
    int det = 1;
    for (int i = 0; i < m; i++)
        if (tau[i] != 0)
            det = -det;
    LAPACKE_dorgqr(LAPACK_COL_MAJOR, m, m, m, Q, m, tau);
    free(tau);
    return det;
}

/* A = Q1 diag(s) Q2 with s log-spaced from 1 down to `smin`: cond 1 / smin; returns the
 * sign of det A. */
static int conditioned(int m, double smin, unsigned short xs[3], double *A)
{
    double *Q1 = malloc(sizeof(double) * m * m), *Q2 = malloc(sizeof(double) * m * m);
    int det = random_orthogonal(m, xs, Q1) * random_orthogonal(m, xs, Q2);
    for (int j = 0; j < m; j++)
        for (int i = 0; i < m; i++) {
            double s = 0;
            for (int k = 0; k < m; k++)
                s += Q1[(size_t)k * m + i] * pow(smin, m > 1 ? (double)k / (m - 1) : 0) *
                     Q2[(size_t)j * m + k];
            A[(size_t)j * m + i] = s;
        }
    free(Q1);
    free(Q2);
    return det;
}

/* A dense lk__lin with every entry in its pattern, holding A. */
static struct lk__lin *dense_lin(const double *A, int m)
{
    int *rows = malloc(sizeof(int) * m * m), *cols = malloc(sizeof(int) * m * m);
    for (int j = 0; j < m; j++)
        for (int i = 0; i < m; i++) {
            rows[(size_t)j * m + i] = i;
            cols[(size_t)j * m + i] = j;
        }
    struct lk__lin *l = lk__lin_new(m, m * m, rows, cols, 0);
    if (l)
        memcpy(lk__lin_values(l), A, sizeof(double) * m * m);
    free(rows);
    free(cols);
    return l;
}

/* ||P A - L U||_F / ||A||_F for the factors `f` and pivots `ip` of lk__lu_factor(). */
static double lu_residual(const double *A, int m, const double *f, const int *ip)
{
    double *pa = malloc(sizeof(double) * m * m), r = 0;
    memcpy(pa, A, sizeof(double) * m * m);
    for (int k = 0; k < m; k++) /* the row interchanges, in order */
        for (int j = 0; j < m; j++) {
            double t = pa[(size_t)j * m + k];
            pa[(size_t)j * m + k] = pa[(size_t)j * m + ip[k] - 1];
            pa[(size_t)j * m + ip[k] - 1] = t;
        }
    for (int j = 0; j < m; j++)
        for (int i = 0; i < m; i++) {
            double s = 0;
            for (int k = 0; k <= (i < j ? i : j); k++)
                s += (k == i ? 1 : f[(size_t)k * m + i]) * f[(size_t)j * m + k];
            r += (pa[(size_t)j * m + i] - s) * (pa[(size_t)j * m + i] - s);
        }
    free(pa);
    return sqrt(r) / norm(A, m * m);
}

/*
 * Check lk__lu_factor/lk__lu_solve on A against dgetrf/dgetrs: the same pivots, factors
 * that reproduce P A, and within `ftol` (relative to max |A|) of dgetrf's when `ftol` >
 * 0 (on ill-conditioned matrices the factors themselves are only as good as the
 * conditioning); solutions of both systems within `xtol` of LAPACK's and with a backward
 * error below 1e-14 m; det signs agree with LAPACK's and with the dense lk__lin's.
 * Returns 0 or 1 (printed).
 */
static int check_lu(const double *A, int m, double ftol, double xtol, int *det_out)
{
    double *f = malloc(sizeof(double) * m * m), *g = malloc(sizeof(double) * m * m);
    double *b = malloc(sizeof(double) * m), *x = malloc(sizeof(double) * m);
    double *xr = malloc(sizeof(double) * m);
    int *ip = malloc(sizeof(int) * m);
    lapack_int *lp = malloc(sizeof(lapack_int) * m);
    unsigned short xs[3] = {7, 11, (unsigned short)m};
    memcpy(f, A, sizeof(double) * m * m);
    memcpy(g, A, sizeof(double) * m * m);
    ASSERT_EQ(lk__lu_factor(f, m, ip), 0);
    ASSERT_EQ(LAPACKE_dgetrf(LAPACK_COL_MAJOR, m, m, g, m, lp), 0);
    for (int i = 0; i < m; i++)
        ASSERT_EQ(ip[i], lp[i]);
    ASSERT_LT(lu_residual(A, m, f, ip), 1e-15 * m);
    double amax = 0, fdiff = 0;
    for (int i = 0; i < m * m; i++) {
        amax = fmax(amax, fabs(A[i]));
        fdiff = fmax(fdiff, fabs(f[i] - g[i]));
    }
    if (ftol > 0)
        ASSERT_LT(fdiff, ftol * amax);
    for (int trans = 0; trans < 2; trans++) {
        for (int i = 0; i < m; i++)
            b[i] = uniform(xs);
        memcpy(x, b, sizeof(double) * m);
        lk__lu_solve(f, m, ip, x, trans);
        ASSERT_EQ(lapack_solve(A, m, b, trans ? 'T' : 'N', xr), 0);
        ASSERT_LT(rel_diff(x, xr, m), xtol);
        ASSERT_LT(backward_error(A, m, x, b, trans), 1e-14 * m);
    }
    int det = lapack_det_sign(A, m);
    struct lk__lin *l = dense_lin(A, m);
    ASSERT(l != NULL);
    ASSERT_EQ(lk__lin_factor(l), 0);
    ASSERT_EQ(lk__lin_det_sign(l), det);
    lk__lin_free(l);
    *det_out = det;
    free(f);
    free(g);
    free(b);
    free(x);
    free(xr);
    free(ip);
    free(lp);
    return 0;
}

/* ---------------------------------------------------------------- dense LU */

TEST(linalg_lu_random_vs_dgetrf)
{
    static const int sizes[] = {1, 2, 3, 4, 7, 12, 20, 29, 40};
    unsigned short xs[3] = {1, 2, 3};
    int signs[2] = {0, 0};
    for (size_t s = 0; s < sizeof sizes / sizeof sizes[0]; s++) {
        int m = sizes[s];
        double *A = malloc(sizeof(double) * m * m);
        for (int rep = 0; rep < 4; rep++) {
            for (int i = 0; i < m * m; i++)
                A[i] = uniform(xs);
            int det;
            if (check_lu(A, m, 1e-13, 1e-10, &det))
                TEST_FAIL("m = %d, matrix %d", m, rep);
            signs[det > 0]++;
        }
        free(A);
    }
    /* Both signs of the determinant came up. */
    ASSERT(signs[0] > 5 && signs[1] > 5);
    return 0;
}

TEST(linalg_lu_nearly_singular_vs_dgetrf)
{
    static const int sizes[] = {3, 6, 12, 29};
    static const double smin[] = {1e-6, 1e-10, 1e-13};
    unsigned short xs[3] = {4, 5, 6};
    for (size_t s = 0; s < sizeof sizes / sizeof sizes[0]; s++)
        for (size_t c = 0; c < sizeof smin / sizeof smin[0]; c++) {
            int m = sizes[s];
            double *A = malloc(sizeof(double) * m * m);
            int want = conditioned(m, smin[c], xs, A), det;
            /* The same pivots; solutions as close as the conditioning allows (eps times
             * cond, with room for m), and backward stable. */
            if (check_lu(A, m, -1, 10 * m * EPS / smin[c], &det))
                TEST_FAIL("m = %d, cond %.0e", m, 1 / smin[c]);
            ASSERT_EQ(det, want); /* the sign det(Q1) det(Q2) the matrix was built with */
            free(A);
        }
    return 0;
}

TEST(linalg_lu_exactly_singular)
{
    /* A zero column: dgetrf reports U(k, k) = 0 at the same column as lk__lu_factor. */
    enum { M = 5 };
    unsigned short xs[3] = {9, 9, 9};
    double A[M * M], f[M * M];
    int ip[M];
    lapack_int lp[M];
    for (int zero = 0; zero < M; zero++) {
        for (int i = 0; i < M * M; i++)
            A[i] = i / M == zero ? 0 : uniform(xs);
        memcpy(f, A, sizeof A);
        ASSERT_EQ(lk__lu_factor(f, M, ip), LK_ESINGULAR);
        int info = LAPACKE_dgetrf(LAPACK_COL_MAJOR, M, M, A, M, lp);
        ASSERT_EQ(info, zero + 1);
        for (int k = 0; k < zero; k++)
            ASSERT_EQ(ip[k], lp[k]);
    }
    return 0;
}

/* ---------------------------------------------------------------- KLU extracted solve */

/*
 * A random sparse m x m matrix in block upper triangular form (diagonal blocks of 1 to
 * 5, a few entries in the blocks above), its rows and columns permuted, so that KLU's
 * BTF finds several blocks. Pattern in (rows, cols) order with one entry given twice
 * (lk__lin sums them); `vals` per entry; `rowscale` multiplies row i by 10^(i % 7 - 3)
 * when set. Returns nnz.
 */
static int btf_matrix(int m, unsigned short xs[3], int rowscale, int *rows, int *cols,
                      double *vals)
{
    int *pr = malloc(sizeof(int) * m), *pc = malloc(sizeof(int) * m);
    int *blk = malloc(sizeof(int) * m), nnz = 0;
    for (int i = 0; i < m; i++)
        pr[i] = pc[i] = i;
    for (int i = m - 1; i > 0; i--) { /* Fisher-Yates, both permutations */
        int j = (int)(erand48(xs) * (i + 1)), t = pr[i];
        pr[i] = pr[j];
        pr[j] = t;
        j = (int)(erand48(xs) * (i + 1));
        t = pc[i];
        pc[i] = pc[j];
        pc[j] = t;
    }
    for (int i = 0, b = 0; i < m; b++) {
        int size = 1 + (int)(erand48(xs) * 5);
        for (int k = 0; k < size && i < m; k++)
            blk[i++] = b;
    }
    for (int j = 0; j < m; j++)
        for (int i = 0; i < m; i++) {
            int in_block = blk[i] == blk[j];
            int above = blk[i] < blk[j] && erand48(xs) < 0.08;
            if (!in_block && !above)
                continue;
            rows[nnz] = pr[i];
            cols[nnz] = pc[j];
            vals[nnz] = uniform(xs) + (i == j ? 2.5 : 0);
            if (rowscale)
                vals[nnz] *= pow(10, pr[i] % 7 - 3);
            nnz++;
        }
    rows[nnz] = rows[0]; /* a repeated entry: the values add up */
    cols[nnz] = cols[0];
    vals[nnz] = 0.25 * vals[0];
    nnz++;
    free(pr);
    free(pc);
    free(blk);
    return nnz;
}

/* Column-compressed form of the dense column-major A (only its nonzeros). */
static void dense_to_csc(const double *A, int m, int *Ap, int *Ai, double *Ax)
{
    int k = 0;
    for (int j = 0; j < m; j++) {
        Ap[j] = k;
        for (int i = 0; i < m; i++)
            if (A[(size_t)j * m + i] != 0) {
                Ai[k] = i;
                Ax[k++] = A[(size_t)j * m + i];
            }
    }
    Ap[m] = k;
}

TEST(linalg_klu_extracted_vs_klu_and_lapack)
{
    static const int sizes[] = {30, 47, 63};
    unsigned short xs[3] = {12, 34, 56};
    for (size_t s = 0; s < sizeof sizes / sizeof sizes[0]; s++) {
        int m = sizes[s], cap = m * m + 1;
        int *rows = malloc(sizeof(int) * cap), *cols = malloc(sizeof(int) * cap);
        double *vals = malloc(sizeof(double) * cap), *A = malloc(sizeof(double) * m * m);
        int *Ap = malloc(sizeof(int) * (m + 1)), *Ai = malloc(sizeof(int) * cap);
        double *Ax = malloc(sizeof(double) * cap), *b = malloc(sizeof(double) * m);
        double *x = malloc(sizeof(double) * m), *xk = malloc(sizeof(double) * m);
        double *xl = malloc(sizeof(double) * m), *xe = malloc(sizeof(double) * m);
        int nnz = btf_matrix(m, xs, 0, rows, cols, vals);
        struct lk__lin *l = lk__lin_new(m, nnz, rows, cols, 1);
        ASSERT(l != NULL && lk__lin_is_sparse(l));
        /* The reference: KLU called here with the settings of lk__lin_new(). */
        klu_common common;
        klu_defaults(&common);
        common.scale = -1;
        klu_symbolic *sym = NULL;
        for (int round = 0; round < 3; round++) {
            if (round > 0) /* new values, same pattern: lk__lin refactors */
                for (int e = 0; e < nnz; e++)
                    vals[e] = uniform(xs) + (rows[e] == cols[e] ? 2.5 : 0);
            memcpy(lk__lin_values(l), vals, sizeof(double) * nnz);
            ASSERT_EQ(lk__lin_factor(l), 0);
            lk__lin_dense(l, A);
            dense_to_csc(A, m, Ap, Ai, Ax);
            if (!sym) {
                sym = klu_analyze(m, Ap, Ai, &common);
                ASSERT(sym != NULL);
                /* The pattern exercises the block solves and the off-diagonal part. */
                ASSERT(sym->nblocks > 3);
            }
            klu_numeric *num = klu_factor(Ap, Ai, Ax, sym, &common);
            ASSERT(num != NULL && common.status == KLU_OK);
            ASSERT(num->nzoff > 0);
            for (int trans = 0; trans < 2; trans++) {
                for (int i = 0; i < m; i++)
                    b[i] = uniform(xs);
                memcpy(xk, b, sizeof(double) * m); /* KLU's own solve, here */
                if (trans)
                    ASSERT(klu_tsolve(sym, num, m, 1, xk, &common));
                else
                    ASSERT(klu_solve(sym, num, m, 1, xk, &common));
                ASSERT_EQ(lapack_solve(A, m, b, trans ? 'T' : 'N', xl), 0);
                memcpy(x, b, sizeof(double) * m); /* lk__lin before extraction: KLU */
                lk__lin_solve(l, x, trans);
                ASSERT_EQ(lk__lin_extract(l), 0);
                memcpy(xe, b, sizeof(double) * m); /* the extracted factors */
                lk__lin_solve(l, xe, trans);
                /* The same factors: only the order of operations differs. */
                ASSERT_LT(rel_diff(xe, x, m), 1e-13);
                /* KLU's factors of its own (after a refactorisation lk__lin's keep
                 * their pivots) and LAPACK's: the same solution to rounding. */
                ASSERT_LT(rel_diff(xe, xk, m), 1e-11);
                ASSERT_LT(rel_diff(xe, xl, m), 1e-11);
                ASSERT_LT(backward_error(A, m, xe, b, trans), 1e-14 * m);
                lk__lin_factor(l); /* drop the extraction for the next system */
            }
            ASSERT_EQ(lk__lin_det_sign(l), lapack_det_sign(A, m));
            klu_free_numeric(&num, &common);
        }
        klu_free_symbolic(&sym, &common);
        lk__lin_free(l);
        free(rows);
        free(cols);
        free(vals);
        free(A);
        free(Ap);
        free(Ai);
        free(Ax);
        free(b);
        free(x);
        free(xk);
        free(xl);
        free(xe);
    }
    return 0;
}

TEST(linalg_klu_extracted_needs_scaling_off)
{
    enum { M = 40 };
    unsigned short xs[3] = {21, 22, 23};
    static int rows[M * M + 1], cols[M * M + 1];
    static double vals[M * M + 1], A[M * M];
    double b[M], xk[M], xe[M];
    int nnz = btf_matrix(M, xs, 1, rows, cols, vals); /* rows scaled 1e-3 .. 1e3 */
    struct lk__lin *l = lk__lin_new(M, nnz, rows, cols, 1);
    ASSERT(l != NULL);
    /* lk__lin_new() turns KLU's row scaling off. */
    ASSERT_EQ(lk__lin_set_klu_scale(l, 2), -1);
    for (int i = 0; i < M; i++)
        b[i] = uniform(xs);
    double err_on = 0, err_off = 0;
    for (int pass = 0; pass < 2; pass++) { /* scaling on (max, 2), then off again */
        if (pass == 1)
            ASSERT_EQ(lk__lin_set_klu_scale(l, -1), 2);
        memcpy(lk__lin_values(l), vals, sizeof vals[0] * nnz);
        ASSERT_EQ(lk__lin_factor(l), 0);
        lk__lin_dense(l, A);
        memcpy(xk, b, sizeof b);
        lk__lin_solve(l, xk, 0); /* klu_solve, which applies the scale factors */
        ASSERT_LT(backward_error(A, M, xk, b, 0), 1e-14 * M);
        ASSERT_EQ(lk__lin_extract(l), 0);
        memcpy(xe, b, sizeof b);
        lk__lin_solve(l, xe, 0);
        *(pass ? &err_off : &err_on) = rel_diff(xe, xk, M);
    }
    /* With scaling on, the extracted factors solve another system; with it off, this. */
    ASSERT_LT(0.1, err_on);
    ASSERT_LT(err_off, 1e-13);
    lk__lin_free(l);
    return 0;
}

/* ---------------------------------------------------------------- tridiagonal top pair */

/*
 * Check lk__tridiag_top(d, e, k, ., hi) against dstev ('V') and dsterf: the largest
 * eigenvalue within 1e-12 of the spectral radius, the eigenvector's residual
 * ||T y - theta y|| within 1e-9 of it, and y = +-v (dstev's) where the top eigenvalue
 * is well separated. Returns 0 or 1 (printed).
 */
static int check_tridiag(const double *d, const double *e, int k, double hi)
{
    double y[24], dd[24], ee[24], z[24 * 24], ds[24], es[24];
    double theta = lk__tridiag_top(d, e, k, y, hi);
    memcpy(dd, d, sizeof(double) * k);
    memcpy(ee, e, sizeof(double) * k);
    memcpy(ds, d, sizeof(double) * k);
    memcpy(es, e, sizeof(double) * k);
    ASSERT_EQ(LAPACKE_dstev(LAPACK_COL_MAJOR, 'V', k, dd, ee, z, k), 0);
    ASSERT_EQ(LAPACKE_dsterf(k, ds, es), 0);
    double top = dd[k - 1], scale = fmax(fabs(dd[0]), fabs(dd[k - 1]));
    ASSERT_NEAR(theta, top, 1e-12 * scale);
    ASSERT_NEAR(theta, ds[k - 1], 1e-12 * scale);
    double r = 0;
    for (int i = 0; i < k; i++) {
        double ty =
            d[i] * y[i] + (i > 0 ? e[i - 1] * y[i - 1] : 0) + (i + 1 < k ? e[i] * y[i + 1] : 0);
        r += (ty - theta * y[i]) * (ty - theta * y[i]);
    }
    ASSERT_NEAR(norm(y, k), 1, 1e-12);
    ASSERT_LT(sqrt(r), 1e-9 * scale);
    if (k > 1 && top - dd[k - 2] > 1e-3 * scale) {
        double dot = 0;
        for (int i = 0; i < k; i++)
            dot += y[i] * z[(size_t)(k - 1) * k + i];
        ASSERT_NEAR(fabs(dot), 1, 1e-9);
    }
    return 0;
}

/*
 * A random symmetric tridiagonal matrix of order k into d, e, of one of three kinds:
 * 0, entries uniform in [-1, 1]; 1, the diagonal positive and spread over 1 to 1e6;
 * 2, as 0 with zeros on the off-diagonal where (i + rep) % 3 == 1, decoupled blocks (as
 * after a Lanczos breakdown whose beta squared underflows), so that the top eigenvalue
 * falls in any block. Returns Gershgorin's upper bound on the eigenvalues.
 */
static double random_tridiag(int k, int kind, int rep, unsigned short xs[3], double *d,
                             double *e)
{
    double hi = -INFINITY;
    for (int i = 0; i < k; i++) {
        d[i] = kind == 1 ? pow(10, 6 * erand48(xs)) : uniform(xs);
        e[i] = i + 1 < k && (kind != 2 || (i + rep) % 3 != 1) ? uniform(xs) : 0;
    }
    for (int i = 0; i < k; i++)
        hi = fmax(hi, d[i] + (i > 0 ? fabs(e[i - 1]) : 0) + (i + 1 < k ? fabs(e[i]) : 0));
    return hi;
}

TEST(linalg_tridiag_top_vs_dstev)
{
    unsigned short xs[3] = {3, 1, 4};
    for (int kind = 0; kind < 3; kind++)
        for (int k = 1; k <= 24; k++)
            for (int rep = 0; rep < 10; rep++) {
                double d[24], e[24], hi = random_tridiag(k, kind, rep, xs, d, e);
                if (check_tridiag(d, e, k, hi))
                    TEST_FAIL("kind %d, k = %d, matrix %d", kind, k, rep);
            }
    return 0;
}

TEST(linalg_tridiag_top_along_lanczos)
{
    /*
     * As sigma_min uses it: Lanczos (full reorthogonalisation) on a symmetric positive
     * definite matrix with eigenvalues spread like those of (J^T J)^-1, here diagonal
     * with eigenvalues 10^(8 u) for uniform u, and at step k the bound sigma_min passes.
     */
    enum { N = 60, K = 24 };
    unsigned short xs[3] = {2, 7, 1};
    for (int rep = 0; rep < 10; rep++) {
        static double Q[(K + 1) * N];
        double lam[N], alpha[K], beta[K], y[K], w[N], theta_prev = 0;
        for (int i = 0; i < N; i++)
            lam[i] = pow(10, 8 * erand48(xs));
        for (int i = 0; i < N; i++)
            Q[i] = uniform(xs);
        double n0 = norm(Q, N);
        for (int i = 0; i < N; i++)
            Q[i] /= n0;
        for (int k = 0; k < K; k++) {
            const double *q = Q + (size_t)k * N;
            double a = 0;
            for (int i = 0; i < N; i++) {
                w[i] = lam[i] * q[i];
                a += q[i] * w[i];
            }
            alpha[k] = a;
            for (int j = 0; j <= k; j++) {
                double h = 0;
                for (int i = 0; i < N; i++)
                    h += Q[(size_t)j * N + i] * w[i];
                for (int i = 0; i < N; i++)
                    w[i] -= h * Q[(size_t)j * N + i];
            }
            beta[k] = norm(w, N);
            double bound = k == 0 ? a : fmax(theta_prev, a) + beta[k - 1];
            if (check_tridiag(alpha, beta, k + 1, bound))
                TEST_FAIL("run %d, step %d", rep, k + 1);
            theta_prev = lk__tridiag_top(alpha, beta, k + 1, y, bound);
            for (int i = 0; i < N; i++)
                Q[(size_t)(k + 1) * N + i] = w[i] / beta[k];
        }
    }
    return 0;
}
