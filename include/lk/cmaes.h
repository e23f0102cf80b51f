/*
 * CMA-ES, the covariance matrix adaptation evolution strategy, as an ask-and-tell
 * optimizer of the core. It minimises a function the caller evaluates: ask() writes a
 * population of candidate points, the caller evaluates them (in any order, on any number
 * of threads), tell() takes their values and updates the search distribution. The core
 * never calls the objective and does no I/O.
 *
 * The algorithm is the (mu/mu_w, lambda)-CMA-ES of Hansen's tutorial ("The CMA Evolution
 * Strategy: A Tutorial", 2016/2023) with the defaults of pycma: weighted recombination,
 * cumulative step-size adaptation, rank-one and rank-mu covariance updates with the
 * active (negative-weight) update, weights scaled by the alpha_mu^-, alpha_mueff^- and
 * alpha_posdef^- rules. The eigendecomposition of C (LAPACKE_dsyevd) is refreshed
 * lazily, every lambda / (c1 + cmu) / dim / 10 generations or every generation if that
 * is below one. Optional IPOP restarts double the population size.
 *
 * Box bounds are handled by pycma's and c-cmaes's boundary transformation: the search
 * distribution lives in an unbounded space and every candidate is mapped into the box by
 * a periodic, piecewise quadratic-linear map that is the identity away from the bounds
 * (within lb + al .. ub - au, al = min((ub - lb) / 2, (1 + |lb|) / 20), likewise au). The
 * points ask() returns always lie in [lower, upper]; an optimum on a bound is reached as
 * the inner variable converges to the preimage of the bound. A coordinate may have one
 * bound only (the other infinite); it is then mirrored at that side.
 *
 * Ownership: struct lk_cmaes is filled by lk_cmaes_init() and its contents freed by
 * lk_cmaes_release(); the caller owns the struct itself. The members are private: read
 * them only through the accessors. Parameters are copied; lk_cmaes_params may be freed
 * after init.
 *
 * Thread-safety: not thread-safe; one per job. Objects are reentrant: there are no
 * globals and no static buffers, the random numbers come from the object's own
 * xoshiro256** generator seeded from the params, so a run is bit-identical for a given
 * seed and sequence of fitness values, whatever threads evaluate the population (on one
 * build, CPU and OpenBLAS thread count: OpenBLAS threads the level-2 BLAS inside dsyevd,
 * which changes its rounding).
 *
 * Cost: ask() and tell() allocate nothing (but for an IPOP restart, which grows the
 * population buffers); a generation costs O(lambda n^2), two dgemm, plus the lazy
 * dsyevd. OpenBLAS's thread hand-offs inside dsyevd
 * cost more than the arithmetic at these sizes, so a process that runs optimizers should
 * keep OpenBLAS to one thread (OPENBLAS_NUM_THREADS=1); the jobs are the parallelism.
 * Memory: about 330 kB per object (the stagnation history) plus 6 n^2 + 3 lambda n
 * doubles.
 *
 * Errors: functions return 0 or a negative LK_E* code (include/lk/err.h). A function that
 * fails leaves the object as it was, unless its comment says otherwise.
 *
 * Layer: core, liblk.a.
 */
#ifndef LK_CMAES_H
#define LK_CMAES_H

#include <stddef.h>
#include <stdint.h>

/* Flags of lk_cmaes_params.flags. */
enum lk_cmaes_flags {
    LK_CMAES_FTARGET = 1 << 0 /* stop once the best value is <= ftarget */
};

/*
 * Why a run stopped; lk_cmaes_stop() returns LK_CMAES_RUNNING (0) while it goes on.
 * TARGET and MAXEVALS end the run at once. The others end the current run of the
 * strategy; with IPOP restarts left, tell() restarts instead (the reason is then
 * available from lk_cmaes_last_restart()) and the run goes on.
 */
enum lk_cmaes_stop {
    LK_CMAES_RUNNING = 0,
    LK_CMAES_TARGET,        /* best value <= ftarget (with LK_CMAES_FTARGET) */
    LK_CMAES_MAXEVALS,      /* evaluations >= max_evals */
    LK_CMAES_TOLFUN,        /* range of the best values of the last 10 + 30 n / lambda
                               generations and of the last population below tolfun */
    LK_CMAES_TOLX,          /* sigma * max(|pc_i|, sqrt(C_ii)) below tolx for all i */
    LK_CMAES_STAGNATION,    /* over the last 20% of the generations (at least
                               120 + 30 n / lambda, at most 20000), the medians of the
                               newest 30% of best and of median values are no better
                               than those of the oldest 30% (Hansen, BIPOP 2009) */
    LK_CMAES_CONDITION,     /* condition number of C above 1e14 */
    LK_CMAES_NOEFFECTAXIS,  /* a 0.1-sigma step along a principal axis leaves the mean */
    LK_CMAES_NOEFFECTCOORD, /* a 0.2-sigma step in a coordinate leaves the mean */
    LK_CMAES_TOLUPSIGMA     /* sigma * sqrt(max eigenvalue) grew 1e20-fold: diverging */
};

/*
 * Parameters. A zeroed struct with `dim`, `x0` and `sigma0` set is valid; zero in any
 * other member selects its default.
 */
struct lk_cmaes_params {
    int dim;             /* number of variables, >= 1 */
    const double *x0;    /* `dim` values: the initial mean (and that of every restart) */
    double sigma0;       /* initial step size, > 0 */
    int lambda;          /* population size >= 2; 0: 4 + floor(3 ln dim) */
    uint64_t seed;       /* random seed; any value, 0 included */
    const double *lower; /* NULL, or `dim` lower bounds (-HUGE_VAL: none) */
    const double *upper; /* NULL, or `dim` upper bounds (HUGE_VAL: none) */
    long long max_evals; /* evaluation budget over all restarts; 0: no limit */
    double tolfun;       /* 0: 1e-12; < 0: criterion off */
    double tolx;         /* 0: 1e-11 * sigma0; < 0: criterion off */
    double ftarget;      /* target value, used with LK_CMAES_FTARGET */
    int ipop_restarts;   /* IPOP restarts, 0: none; lambda * 2^restarts <= 2^24 */
    unsigned flags;      /* enum lk_cmaes_flags */
};

/* The optimizer. All members are private. */
struct lk_cmaes {
    int n, lambda0, lambda, mu, cap, restarts, max_restarts, last_restart;
    int stop, pending, has_bounds, has_spare, hist_cap, hist_len, hist_head;
    unsigned flags;
    uint64_t seed, rng[4];
    long long max_evals, evals, gen, gen_run, gen_eigen;
    double sigma0, sigma, tolfun, tolx, ftarget, best_f, spare;
    double mueff, cs, ds, cc, c1, cmu, chin, sumw, eigen_gap;
    double *x0, *lo, *hi, *al, *au, *m, *ps, *pc, *best_x, *d, *eig, *zw, *yw, *tmp;
    double *cov, *b, *b2, *bd, *work, *hbest, *hmed, *scratch;
    double *z, *y, *ys, *f, *w, *a;
    int *idx, *iwork;
    int lwork, liwork;
};

/*
 * Fill `c` from `p`: checks the parameters, allocates the workspace and prepares the
 * first generation. Returns 0, LK_EINVAL (bad parameter: dim < 1, x0 NULL, sigma0 not
 * positive and finite, lambda 1 or negative, lower >= upper, NaN anywhere, restarts out
 * of range), LK_ERANGE (x0 outside the bounds), LK_ETOOBIG (dim above 10000) or
 * LK_ENOMEM. On failure `c` holds nothing to release (lk_cmaes_release() on it is
 * harmless).
 */
int lk_cmaes_init(struct lk_cmaes *c, const struct lk_cmaes_params *p);

/* Free the contents of `c` (not `c` itself) and zero it. Safe on a zeroed struct. */
void lk_cmaes_release(struct lk_cmaes *c);

/*
 * Write the current population into `pop`: lk_cmaes_lambda(c) rows of lk_cmaes_dim(c)
 * values, row-major, every value within the bounds. Sampling happens here. Asking again
 * before tell() writes the same population again. Returns 0, LK_EINVAL (NULL argument)
 * or LK_ESTATE (the run has stopped).
 */
int lk_cmaes_ask(struct lk_cmaes *c, double *pop);

/*
 * Take the values of the population of the last ask(), `fitness[k]` for row k
 * (lk_cmaes_lambda(c) values), and update the distribution; then check the stopping
 * criteria and restart if IPOP says so (lk_cmaes_lambda(c) then grows: query it before
 * the next ask). NaN ranks like +inf. Returns 0, LK_EINVAL (NULL argument), LK_ESTATE (no
 * population pending) or LK_ENOMEM (a restart could not allocate its larger population:
 * the generation was recorded and the run stops with the criterion that asked for the
 * restart).
 */
int lk_cmaes_tell(struct lk_cmaes *c, const double *fitness);

/* Why the run stopped (enum lk_cmaes_stop), or LK_CMAES_RUNNING (0). */
int lk_cmaes_stop(const struct lk_cmaes *c);

/*
 * Change the evaluation budget (0: no limit), for a run continued with a larger one: a
 * run that stopped only because its budget ran out goes on when the new budget is
 * larger. Returns 0 or LK_EINVAL.
 */
int lk_cmaes_set_max_evals(struct lk_cmaes *c, long long max_evals);
/* The evaluation budget (0: none). */
long long lk_cmaes_max_evals(const struct lk_cmaes *c);

/* Static name of a stop reason ("tolx"); never NULL. */
const char *lk_cmaes_stop_name(int reason);

/* Best point seen over all restarts; borrowed, `dim` values, valid until the next tell(),
 * load() or release(). Before the first tell() it is x0. */
const double *lk_cmaes_best_x(const struct lk_cmaes *c);
/* Value of the best point; +inf before the first tell(). */
double lk_cmaes_best_f(const struct lk_cmaes *c);
/* Generations (completed tell() calls) and evaluations, over all restarts. */
long long lk_cmaes_generation(const struct lk_cmaes *c);
long long lk_cmaes_evaluations(const struct lk_cmaes *c);
/* Current step size, population size, dimension. */
double lk_cmaes_sigma(const struct lk_cmaes *c);
int lk_cmaes_lambda(const struct lk_cmaes *c);
int lk_cmaes_dim(const struct lk_cmaes *c);
/* Largest population size any restart may use: size a population buffer with it. */
int lk_cmaes_max_lambda(const struct lk_cmaes *c);
/* Restarts done so far, and the reason of the last one (LK_CMAES_RUNNING if none). */
int lk_cmaes_restarts(const struct lk_cmaes *c);
int lk_cmaes_last_restart(const struct lk_cmaes *c);
/* Write the current mean, mapped into the bounds, to `x` (`dim` values). */
void lk_cmaes_mean(const struct lk_cmaes *c, double *x);

/*
 * Serialisation. The blob holds the whole state: parameters, distribution, evolution
 * paths, covariance matrix and its eigendecomposition with the lazy-update counters,
 * histories of the stopping criteria, the RNG state and, if saved between ask() and
 * tell(), the pending population. Saving is allowed at any time after init; a run loaded
 * from a blob continues bit-identically to the one that saved it: after a save between
 * ask() and tell(), ask() on the loaded object returns the same population and tell()
 * expects its values. The layout is little-endian with a versioned header (magic,
 * version, dimension, size) and a 64-bit FNV-1a checksum over all of it; it is portable
 * between machines with IEEE doubles, and continuation is bit-identical on the same
 * build and CPU.
 *
 * lk_cmaes_state_size() is the size of the blob now (it grows with the stagnation
 * history, at most about 320 kB plus the matrices). lk_cmaes_save() writes it into `buf`
 * of `n` bytes: 0, LK_EINVAL or LK_ERANGE (`n` too small). lk_cmaes_load() replaces the
 * whole state of `c`, parameters included, with the blob; `c` must have been initialised
 * with the same dimension. It returns 0, LK_EINVAL (NULL argument, or the blob is for
 * another dimension), LK_EFORMAT (bad magic or version, truncated, checksum mismatch,
 * inconsistent contents) or LK_ENOMEM; on failure `c` is unchanged.
 */
size_t lk_cmaes_state_size(const struct lk_cmaes *c);
int lk_cmaes_save(const struct lk_cmaes *c, void *buf, size_t n);
int lk_cmaes_load(struct lk_cmaes *c, const void *buf, size_t n);

#endif
