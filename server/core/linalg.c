/*
 * Factorisations of the constraint Jacobian for the Newton solver and the inverse
 * iteration that estimates its smallest singular value.
 *
 * Dense backend: the matrix is scattered into a column-major array and factored with
 * partial pivoting (the dgetf2 algorithm, written out: see lk__lu_factor()). Sparse
 * backend: SuiteSparse KLU on the fixed pattern. The pattern is analysed once (BTF +
 * AMD); the first factorisation chooses pivots, later ones reuse them (klu_refactor) as
 * long as the reciprocal pivot growth stays healthy, and factor afresh otherwise, so
 * poses near singular still get a pivoted factorisation. KLU's row scaling is off
 * (lk__lin_new()): the solves with the extracted factors (extracted_solve()) rely on it.
 *
 * Two kernels here are written out instead of calling the library, and
 * tests/unit/core/test_linalg.c checks each against the routine it replaces: the dense
 * LU (LAPACK dgetrf/dgetrs) and the solve with KLU's extracted factors (klu_solve,
 * klu_tsolve).
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include <suitesparse/klu.h>

#include "core/internal.h"

struct lk__lin {
    int m, nnz, sparse;
    double *vals; /* nnz values, pattern order */
    int *rows, *cols;
    /* dense */
    double *a;
    int *ipiv; /* 1-based, as LAPACK's */
    /* sparse: CSC of the pattern; perm maps pattern entry -> CSC slot */
    int *ap, *ai, *perm;
    double *ax;
    klu_symbolic *sym;
    klu_numeric *num;
    klu_common common;
    double *work; /* m */
    /* The sparse factors copied out of KLU (klu_extract) for the repeated solves of
     * sigma_min (extracted_solve()). Valid while `extracted` is set; a new
     * factorisation clears it. */
    int extracted, nblocks, lcap, ucap, fcap;
    int *xLp, *xLi, *xUp, *xUi, *xFp, *xFi, *xP, *xQ, *xR;
    double *xLx, *xUx, *xFx, *xUd;
};

static int cmp_entry(const void *x, const void *y, void *ctx)
{
    const struct lk__lin *l = ctx;
    int i = *(const int *)x, j = *(const int *)y;
    if (l->cols[i] != l->cols[j])
        return l->cols[i] - l->cols[j];
    return l->rows[i] - l->rows[j];
}

struct lk__lin *lk__lin_new(int m, int nnz, const int *rows, const int *cols, int sparse)
{
    struct lk__lin *l = calloc(1, sizeof *l);
    if (!l)
        return NULL;
    l->m = m;
    l->nnz = nnz;
    l->sparse = sparse;
    l->vals = calloc((size_t)nnz + 1, sizeof *l->vals);
    l->rows = malloc(((size_t)nnz + 1) * sizeof *l->rows);
    l->cols = malloc(((size_t)nnz + 1) * sizeof *l->cols);
    l->work = malloc((size_t)m * sizeof *l->work);
    if (!l->vals || !l->rows || !l->cols || !l->work)
        goto fail;
    memcpy(l->rows, rows, (size_t)nnz * sizeof *rows);
    memcpy(l->cols, cols, (size_t)nnz * sizeof *cols);
    l->a = calloc((size_t)m * m, sizeof *l->a);
    l->ipiv = malloc((size_t)m * sizeof *l->ipiv);
    if (!l->a || !l->ipiv)
        goto fail;
    if (!sparse)
        return l;

    /* CSC pattern; duplicate (row, col) entries share one slot and are summed. */
    int *order = malloc((size_t)nnz * sizeof *order);
    l->perm = malloc((size_t)nnz * sizeof *l->perm);
    l->ap = calloc((size_t)m + 1, sizeof *l->ap);
    l->ai = malloc((size_t)nnz * sizeof *l->ai);
    l->ax = calloc((size_t)nnz, sizeof *l->ax);
    if (!order || !l->perm || !l->ap || !l->ai || !l->ax) {
        free(order);
        goto fail;
    }
    for (int i = 0; i < nnz; i++)
        order[i] = i;
    qsort_r(order, (size_t)nnz, sizeof *order, cmp_entry, l);
    int slots = 0;
    for (int k = 0; k < nnz; k++) {
        int e = order[k];
        if (k > 0 && rows[e] == rows[order[k - 1]] && cols[e] == cols[order[k - 1]]) {
            l->perm[e] = slots - 1;
            continue;
        }
        l->ai[slots] = rows[e];
        l->ap[cols[e] + 1]++;
        l->perm[e] = slots++;
    }
    free(order);
    for (int c = 0; c < m; c++)
        l->ap[c + 1] += l->ap[c];
    klu_defaults(&l->common);
    /* No row scaling: KLU would then factor P R^-1 A Q with the scale factors R, which
     * klu_solve applies but extracted_solve() does not, so its solves would be wrong.
     * lk__lin_set_klu_scale() exists only to let the tests show that. */
    l->common.scale = -1;
    l->common.halt_if_singular = 1;
    l->sym = klu_analyze(m, l->ap, l->ai, &l->common);
    if (!l->sym)
        goto fail;
    return l;
fail:
    lk__lin_free(l);
    return NULL;
}

void lk__lin_free(struct lk__lin *l)
{
    if (!l)
        return;
    if (l->num)
        klu_free_numeric(&l->num, &l->common);
    if (l->sym)
        klu_free_symbolic(&l->sym, &l->common);
    free(l->vals);
    free(l->rows);
    free(l->cols);
    free(l->a);
    free(l->ipiv);
    free(l->ap);
    free(l->ai);
    free(l->ax);
    free(l->perm);
    free(l->work);
    free(l->xLp), free(l->xLi), free(l->xUp), free(l->xUi), free(l->xFp), free(l->xFi);
    free(l->xP), free(l->xQ), free(l->xR), free(l->xLx), free(l->xUx), free(l->xFx);
    free(l->xUd);
    free(l);
}

void lk__lin_reset(struct lk__lin *l)
{
    l->extracted = 0;
    if (l->num)
        klu_free_numeric(&l->num, &l->common);
}

double *lk__lin_values(struct lk__lin *l)
{
    return l->vals;
}

int lk__lin_is_sparse(const struct lk__lin *l)
{
    return l->sparse;
}

int lk__lin_set_klu_scale(struct lk__lin *l, int scale)
{
    int old = l->common.scale;
    l->common.scale = scale;
    l->extracted = 0;
    if (l->num)
        klu_free_numeric(&l->num, &l->common);
    return old;
}

void lk__lin_dense(const struct lk__lin *l, double *out)
{
    memset(out, 0, (size_t)l->m * l->m * sizeof *out);
    for (int e = 0; e < l->nnz; e++)
        out[(size_t)l->cols[e] * l->m + l->rows[e]] += l->vals[e];
}

/* Reciprocal pivot growth below this makes a refactorisation with old pivots suspect. */
#define RGROWTH_MIN 1e-8

static int factor_sparse(struct lk__lin *l)
{
    l->extracted = 0;
    memset(l->ax, 0, (size_t)l->ap[l->m] * sizeof *l->ax);
    for (int e = 0; e < l->nnz; e++)
        l->ax[l->perm[e]] += l->vals[e];
    if (l->num) {
        if (klu_refactor(l->ap, l->ai, l->ax, l->sym, l->num, &l->common) &&
            l->common.status == KLU_OK &&
            klu_rgrowth(l->ap, l->ai, l->ax, l->sym, l->num, &l->common) &&
            l->common.rgrowth > RGROWTH_MIN) {
            return 0;
        }
        klu_free_numeric(&l->num, &l->common);
    }
    l->common.status = KLU_OK;
    l->num = klu_factor(l->ap, l->ai, l->ax, l->sym, &l->common);
    if (!l->num || l->common.status != KLU_OK) {
        if (l->num)
            klu_free_numeric(&l->num, &l->common);
        return l->common.status == KLU_OUT_OF_MEMORY ? LK_ENOMEM : LK_ESINGULAR;
    }
    return 0;
}

/*
 * Hand-written for speed: at the dense sizes (under SPARSE_MIN_ROWS, solve.c) calling
 * OpenBLAS's dgetrf/dgetrs costs more than the arithmetic (factor and two solves: 0.26
 * against 0.48 us at m = 6, 4.9 against 6.0 us at m = 29).
 *
 * LU with partial pivoting, column-major, in place: the right-looking algorithm LAPACK's
 * dgetf2 uses, the same pivots (the first largest in the column). ipiv is 1-based like
 * LAPACK's. Returns 0 or LK_ESINGULAR (an exactly zero pivot).
 */
int lk__lu_factor(double *a, int m, int *ipiv)
{
    for (int k = 0; k < m; k++) {
        double *ck = a + (size_t)k * m;
        int p = k;
        double best = fabs(ck[k]);
        for (int i = k + 1; i < m; i++)
            if (fabs(ck[i]) > best)
                best = fabs(ck[i]), p = i;
        ipiv[k] = p + 1;
        if (best == 0)
            return LK_ESINGULAR;
        if (p != k)
            for (int j = 0; j < m; j++) {
                double *cj = a + (size_t)j * m, t = cj[k];
                cj[k] = cj[p];
                cj[p] = t;
            }
        double inv = 1.0 / ck[k];
        for (int i = k + 1; i < m; i++)
            ck[i] *= inv;
        for (int j = k + 1; j < m; j++) {
            double *cj = a + (size_t)j * m, f = cj[k];
            if (f == 0)
                continue;
            for (int i = k + 1; i < m; i++)
                cj[i] -= f * ck[i];
        }
    }
    return 0;
}

/* Solve with the factors of lk__lu_factor(): A x = b, or A^T x = b (dgetrs 'N', 'T'). */
void lk__lu_solve(const double *a, int m, const int *ipiv, double *b, int trans)
{
    if (!trans) {
        for (int k = 0; k < m; k++) {
            int p = ipiv[k] - 1;
            if (p != k) {
                double t = b[k];
                b[k] = b[p];
                b[p] = t;
            }
        }
        for (int j = 0; j < m; j++) { /* L y = Pb, unit diagonal, by columns */
            const double *cj = a + (size_t)j * m;
            double bj = b[j];
            if (bj != 0)
                for (int i = j + 1; i < m; i++)
                    b[i] -= bj * cj[i];
        }
        for (int j = m - 1; j >= 0; j--) { /* U x = y */
            const double *cj = a + (size_t)j * m;
            b[j] /= cj[j];
            double bj = b[j];
            if (bj != 0)
                for (int i = 0; i < j; i++)
                    b[i] -= bj * cj[i];
        }
        return;
    }
    for (int j = 0; j < m; j++) { /* U^T y = b: column j of U is row j of U^T */
        const double *cj = a + (size_t)j * m;
        double s = b[j];
        for (int i = 0; i < j; i++)
            s -= cj[i] * b[i];
        b[j] = s / cj[j];
    }
    for (int j = m - 1; j >= 0; j--) { /* L^T z = y */
        const double *cj = a + (size_t)j * m;
        double s = b[j];
        for (int i = j + 1; i < m; i++)
            s -= cj[i] * b[i];
        b[j] = s;
    }
    for (int k = m - 1; k >= 0; k--) {
        int p = ipiv[k] - 1;
        if (p != k) {
            double t = b[k];
            b[k] = b[p];
            b[p] = t;
        }
    }
}

int lk__lin_factor(struct lk__lin *l)
{
    if (l->sparse)
        return factor_sparse(l);
    lk__lin_dense(l, l->a);
    return lk__lu_factor(l->a, l->m, l->ipiv);
}

static int grow_to(void **p, int *cap, int need, size_t size)
{
    if (need <= *cap)
        return 0;
    void *q = realloc(*p, (size_t)need * size);
    if (!q)
        return -1;
    *p = q;
    *cap = need;
    return 0;
}

int lk__lin_extract(struct lk__lin *l)
{
    if (!l->sparse || l->extracted)
        return 0;
    if (!l->num)
        return LK_ESINGULAR;
    int m = l->m, lnz = (int)l->num->lnz, unz = (int)l->num->unz;
    int nzoff = (int)l->num->nzoff;
    if (!l->xLp) {
        l->xLp = malloc((size_t)(m + 1) * sizeof(int));
        l->xUp = malloc((size_t)(m + 1) * sizeof(int));
        l->xFp = malloc((size_t)(m + 1) * sizeof(int));
        l->xP = malloc((size_t)m * sizeof(int));
        l->xQ = malloc((size_t)m * sizeof(int));
        l->xR = malloc((size_t)(m + 1) * sizeof(int));
        l->xUd = malloc((size_t)m * sizeof(double));
        if (!l->xLp || !l->xUp || !l->xFp || !l->xP || !l->xQ || !l->xR || !l->xUd) {
            /* All or none: the next call allocates again rather than use a NULL. */
            free(l->xLp), free(l->xUp), free(l->xFp), free(l->xP), free(l->xQ);
            free(l->xR), free(l->xUd);
            l->xLp = l->xUp = l->xFp = l->xP = l->xQ = l->xR = NULL;
            l->xUd = NULL;
            return LK_ENOMEM;
        }
    }
    int lc = l->lcap, uc = l->ucap, fc = l->fcap, lc2 = lc, uc2 = uc, fc2 = fc;
    if (grow_to((void **)&l->xLi, &lc, lnz + 1, sizeof(int)) ||
        grow_to((void **)&l->xLx, &lc2, lnz + 1, sizeof(double)) ||
        grow_to((void **)&l->xUi, &uc, unz + 1, sizeof(int)) ||
        grow_to((void **)&l->xUx, &uc2, unz + 1, sizeof(double)) ||
        grow_to((void **)&l->xFi, &fc, nzoff + 1, sizeof(int)) ||
        grow_to((void **)&l->xFx, &fc2, nzoff + 1, sizeof(double)))
        return LK_ENOMEM;
    l->lcap = lc < lc2 ? lc : lc2;
    l->ucap = uc < uc2 ? uc : uc2;
    l->fcap = fc < fc2 ? fc : fc2;
    /* No Rs (row scale factors, the NULL): scaling is off, see lk__lin_new(). */
    if (!klu_extract(l->num, l->sym, l->xLp, l->xLi, l->xLx, l->xUp, l->xUi, l->xUx, l->xFp,
                     l->xFi, l->xFx, l->xP, l->xQ, NULL, l->xR, &l->common))
        return LK_ENOMEM;
    l->nblocks = l->sym->nblocks;
    /* U's diagonal apart, so the solves need not look for it. */
    for (int j = 0; j < m; j++) {
        l->xUd[j] = 0;
        for (int p = l->xUp[j]; p < l->xUp[j + 1]; p++)
            if (l->xUi[p] == j)
                l->xUd[j] = l->xUx[p];
    }
    l->extracted = 1;
    return 0;
}

/*
 * Hand-written for speed (commit 7fda97e: klu_solve/klu_tsolve then spent most of their
 * time on per-call work at 33 to 63 rows, and sigma_min's Lanczos makes two solves per
 * step). Measured again with Debian 12's KLU (SuiteSparse 5.12) it is no faster: 0.47
 * against 0.41 us per solve pair on dragon-neck's Jacobian (m = 30), 0.84 against 0.78
 * at lanternino's (m = 60). It stays so that results stay bit for bit as they were.
 *
 * Solve with the extracted factors: P A Q = L U + F, F the off-diagonal blocks of the
 * block triangular form, L unit lower and U upper within each diagonal block. Right
 * only because KLU's row scaling is off (lk__lin_new()): with it on, KLU factors
 * P R^-1 A Q, and the scale factors R (not extracted) would be missing here.
 */
static void extracted_solve(struct lk__lin *l, double *b, int trans)
{
    int m = l->m;
    double *y = l->work;
    const int *Lp = l->xLp, *Li = l->xLi, *Up = l->xUp, *Ui = l->xUi, *Fp = l->xFp;
    const int *Fi = l->xFi, *R = l->xR;
    const double *Lx = l->xLx, *Ux = l->xUx, *Fx = l->xFx, *Ud = l->xUd;
    if (!trans) {
        for (int i = 0; i < m; i++)
            y[i] = b[l->xP[i]];
        for (int k = l->nblocks - 1; k >= 0; k--) {
            int k1 = R[k], k2 = R[k + 1];
            for (int j = k1; j < k2; j++) /* L, unit diagonal */
                for (int p = Lp[j]; p < Lp[j + 1]; p++)
                    if (Li[p] != j)
                        y[Li[p]] -= Lx[p] * y[j];
            for (int j = k2 - 1; j >= k1; j--) { /* U */
                y[j] /= Ud[j];
                for (int p = Up[j]; p < Up[j + 1]; p++)
                    if (Ui[p] != j)
                        y[Ui[p]] -= Ux[p] * y[j];
            }
            for (int j = k1; j < k2; j++) /* off-diagonal blocks above */
                for (int p = Fp[j]; p < Fp[j + 1]; p++)
                    y[Fi[p]] -= Fx[p] * y[j];
        }
        for (int i = 0; i < m; i++)
            b[l->xQ[i]] = y[i];
        return;
    }
    for (int i = 0; i < m; i++)
        y[i] = b[l->xQ[i]];
    for (int k = 0; k < l->nblocks; k++) {
        int k1 = R[k], k2 = R[k + 1];
        for (int j = k1; j < k2; j++) /* F^T: rows of earlier blocks, solved already */
            for (int p = Fp[j]; p < Fp[j + 1]; p++)
                y[j] -= Fx[p] * y[Fi[p]];
        for (int j = k1; j < k2; j++) { /* U^T */
            double s = y[j];
            for (int p = Up[j]; p < Up[j + 1]; p++)
                if (Ui[p] != j)
                    s -= Ux[p] * y[Ui[p]];
            y[j] = s / Ud[j];
        }
        for (int j = k2 - 1; j >= k1; j--) { /* L^T */
            double s = y[j];
            for (int p = Lp[j]; p < Lp[j + 1]; p++)
                if (Li[p] != j)
                    s -= Lx[p] * y[Li[p]];
            y[j] = s;
        }
    }
    for (int i = 0; i < m; i++)
        b[l->xP[i]] = y[i];
}

void lk__lin_solve(struct lk__lin *l, double *b, int trans)
{
    if (l->sparse && l->extracted) {
        extracted_solve(l, b, trans);
        return;
    }
    if (l->sparse) {
        if (trans)
            klu_tsolve(l->sym, l->num, l->m, 1, b, &l->common);
        else
            klu_solve(l->sym, l->num, l->m, 1, b, &l->common);
        return;
    }
    lk__lu_solve(l->a, l->m, l->ipiv, b, trans);
}

/* Parity of a permutation p of 0..n-1: +1 even, -1 odd. `seen` is scratch of n. */
static int perm_sign(const int *p, int n, double *seen)
{
    int sign = 1;
    memset(seen, 0, (size_t)n * sizeof *seen);
    for (int i = 0; i < n; i++) {
        if (seen[i] != 0)
            continue;
        int len = 0;
        for (int j = i; seen[j] == 0; j = p[j]) {
            seen[j] = 1;
            len++;
        }
        if (len % 2 == 0)
            sign = -sign;
    }
    return sign;
}

int lk__lin_det_sign(const struct lk__lin *l)
{
    int sign = 1;
    if (l->sparse) {
        if (!l->num)
            return 1;
        const double *ud = l->num->Udiag;
        for (int i = 0; i < l->m; i++)
            if (ud[i] < 0)
                sign = -sign;
        sign *= perm_sign(l->num->Pnum, l->m, l->work);
        sign *= perm_sign(l->sym->Q, l->m, l->work);
        return sign;
    }
    for (int i = 0; i < l->m; i++) {
        if (l->a[(size_t)i * l->m + i] < 0)
            sign = -sign;
        if (l->ipiv[i] != i + 1)
            sign = -sign;
    }
    return sign;
}
