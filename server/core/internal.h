/*
 * Declarations shared inside the core (liblk.a) but not part of its public interface.
 */
#ifndef LK_INTERNAL_H
#define LK_INTERNAL_H

#include <stddef.h>

#include "lk/assembly.h"

/* strdup that accepts NULL (returns NULL) and reports failure through *fail. */
char *lk__strdup(const char *s, int *fail);

/* Grow an array of `size`-byte items to hold at least `need`; 0 or LK_ENOMEM. */
int lk__grow(void **arr, int *cap, int need, size_t size);

/* Wrap an angle difference to (-pi, pi]. */
double lk__wrap(double a);

/* Number of components whose `fixed` flag is set. */
int lk__fixed_count(const struct lk_assembly *a);

/* The candidate objective of search.c at normalised q = (qa, qb), with gradient g[4]
 * and row-major Hessian H[16] (both optional), for tests. */
struct lk_search;
double lk__search_objective(const struct lk_search *s, int a, int b, const double q[4],
                            double mu, double *g, double *H);

/* ---------------------------------------------------------------- motion capture */

/*
 * Eigen decomposition of the symmetric 3x3 matrix `m` (row-major; LAPACK dsyev, no
 * allocation): `val` ascending, the unit eigenvectors as the rows of `vec`. 0, or
 * LK_ENOCONVERGE / LK_EINVAL when dsyev fails.
 */
int lk__sym_eigen3(const double m[9], double val[3], double vec[9]);

/* Body coordinates of the `n` chain joints `chain` of `b` at every frame into `out`
 * (n_frames x n x 3: forward, lateral, up; root position and heading removed; see
 * mocap.c). 0 or LK_ENOMEM. */
struct lk_bvh;
int lk__bvh_body_coordinates(const struct lk_bvh *b, const int *chain, int n, double *out);

/* ---------------------------------------------------------------- linear algebra */

/*
 * Factorisations of the square constraint Jacobian, m x m. The sparsity pattern is given
 * once (column-major list of (row, col) entries); values are then set per factorisation
 * in the same order. Two backends: dense LU with partial pivoting (LAPACK's dgetf2,
 * written out), for small systems, and sparse LU (SuiteSparse KLU, pattern analysed
 * once, refactored with the same pivot order while that stays accurate, row scaling
 * off), for large ones.
 */
struct lk__lin;

struct lk__lin *lk__lin_new(int m, int nnz, const int *rows, const int *cols, int sparse);
void lk__lin_free(struct lk__lin *l);
/* Forget pivots chosen before, so the next factorisation does not depend on history. */
void lk__lin_reset(struct lk__lin *l);
/* Value array of the nnz entries, in pattern order; fill it before lk__lin_factor(). */
double *lk__lin_values(struct lk__lin *l);
/* Factor the current values. 0, or LK_ESINGULAR when a pivot is (numerically) zero, or
 * LK_ENOMEM. */
int lk__lin_factor(struct lk__lin *l);
/* Solve A x = b (trans = 0) or A^T x = b (trans = 1) in place, with the last factors. */
void lk__lin_solve(struct lk__lin *l, double *b, int trans);
/* Prepare the last factors for many solves (sparse: copies them out of KLU); later
 * lk__lin_solve() calls use them. 0 or a negative code (then KLU's solve is used, which
 * may differ in the last bits). */
int lk__lin_extract(struct lk__lin *l);
/* Sign of det(A) from the last factors: +1 or -1. */
int lk__lin_det_sign(const struct lk__lin *l);
/* The matrix as dense column-major m x m (for fallbacks and checks). */
void lk__lin_dense(const struct lk__lin *l, double *out);
/* Whether this factorisation uses the sparse backend. */
int lk__lin_is_sparse(const struct lk__lin *l);
/* For the tests only (sparse backend): set KLU's row scaling (-1 off, as lk__lin_new()
 * sets it; 1 sum, 2 max) and drop the factors; returns the previous setting. The
 * extracted solves are right only with -1. */
int lk__lin_set_klu_scale(struct lk__lin *l, int scale);

/*
 * The kernels written out for speed, exposed to test them against the LAPACK routines
 * they replace (tests/unit/core/test_linalg.c). lk__lu_factor(): LU with partial
 * pivoting of the column-major m x m `a` in place, as dgetrf (ipiv 1-based); 0 or
 * LK_ESINGULAR at an exactly zero pivot. lk__lu_solve(): A x = b (trans = 0) or
 * A^T x = b (trans = 1) in place with those factors, as dgetrs.
 */
int lk__lu_factor(double *a, int m, int *ipiv);
void lk__lu_solve(const double *a, int m, const int *ipiv, double *b, int trans);

/* solve.c: the largest eigenvalue of the symmetric tridiagonal matrix with diagonal
 * d[0..k) and off-diagonal e[0..k-1), from an upper bound `hi`, and its unit
 * eigenvector y[0..k) (dstev's largest, up to sign). k <= 24 (LANCZOS_MAX). */
double lk__tridiag_top(const double *d, const double *e, int k, double *y, double hi);

#endif
