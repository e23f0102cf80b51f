/*
 * Global optimization (PAPER.md section 5.2): the design space of a mechanism (the local
 * coordinates of the pins added during topology design, and the lengths of the added
 * links) and the objective CMA-ES minimises over it, E = w_m E_marker + w_s E_state +
 * w_j E_joint + w_sigma E_singular (Eq. 5-8).
 *
 * Scaling. All lengths are divided by the input's characteristic length L0 and every
 * motion term is a mean over samples, so figures compare across characters, units and
 * sample counts. E_singular is the mean over samples of (sigma_ref / (sigma_min + eps))^2
 * with sigma_ref = 0.01: about 0.04 at sigma_min = 0.05 (negligible next to the motion
 * terms of a fair design, 0.1 to 10 with the paper's weights 100, 100, 500), comparable at
 * 0.02 and dominant below 0.01, where fabrication play starts to flip assemblies. The
 * paper's (sigma + eps)^-alpha with eps = 1e-8 and alpha = 2 is kept; sigma_ref only
 * moves where the barrier takes over. E_joint is the paper's sum over added pins of half
 * the squared distance (/ L0) to the original component's segment, times joint_scale =
 * 2e-4: then a pin 1 L0 off the skeleton weighs as much as a marker RMS error of about
 * 0.03 L0, so the term keeps pins near the skeleton without undoing the motion (at the
 * paper's plain scale, pins a link length away would dominate everything and the
 * optimizer would trade the motion for compactness). A parameter set whose assembly locks, jumps
 * branch or does not close scores 1e4 (1 + share of samples not reached), so CMA-ES
 * moves away from it.
 *
 * Thread-safety: a design space is read-only after init and may be shared by threads;
 * an evaluator is not thread-safe: one per thread.
 *
 * Layer: core, liblk.a.
 */
#ifndef LK_OPTIMIZE_H
#define LK_OPTIMIZE_H

#include "lk/assembly.h"
#include "lk/solve.h"

struct lk_objective_weights {
    double marker, state, joint, singular; /* 100, 100, 500, 1 */
    double sigma_ref;                      /* 0.01 */
    double joint_scale;                    /* 2e-4 */
    double eps, alpha;                     /* 1e-8, 2 */
};

void lk_objective_defaults(struct lk_objective_weights *w);

/* One scalar of the design space: a coordinate of a pin's local point. */
struct lk_param {
    int pin;
    int side;      /* 0: qa, 1: qb */
    int coord;     /* 0: u, 1: v; 2: distance along the fixed direction `dir` */
    double dir[2]; /* unit direction for coord 2, from the link's first pin */
    double origin[2];
};

struct lk_design_space {
    int n;
    struct lk_param *params;
    double L0; /* normalisation length */
    /* For E_joint: added pins' attachments to original components. */
    int n_joints;
    int *joint_pin, *joint_side;
};

/*
 * The design space of `a`: attachments of pins on added components (role link, and
 * auxiliary when their `optimize` is set). On an original component an attachment has
 * two free coordinates; on an added component the first pin is fixed, the second moves
 * along the line to the first (the link's length) and the others freely (the rest is
 * the gauge of the link's own frame). `L0` normalises (the target's, else a's own L).
 * Returns 0, LK_ESTATE (nothing to optimize: no added pins), LK_ENOMEM.
 */
int lk_design_space_init(struct lk_design_space *sp, const struct lk_assembly *a, double L0,
                         struct lk_error *err);
void lk_design_space_release(struct lk_design_space *sp);

/* Current parameters of `a` (normalised, sp->n values) into x; write x back into a. */
void lk_design_space_get(const struct lk_design_space *sp, const struct lk_assembly *a,
                         double *x);
void lk_design_space_set(const struct lk_design_space *sp, struct lk_assembly *a,
                         const double *x);

/* The terms of one evaluation (each already weighted into `total`). */
struct lk_objective_terms {
    double total;
    double marker, state, joint, singular; /* unweighted */
    double marker_rms, sigma_min_min;
    int valid;
};

struct lk_evaluator;

/*
 * An evaluator for parameters of `a` (copied) against `target` (borrowed; must outlive
 * it). Returns NULL with `err` on failure.
 */
struct lk_evaluator *lk_evaluator_new(const struct lk_assembly *a, const struct lk_target *t,
                                      const struct lk_design_space *sp,
                                      const struct lk_objective_weights *w,
                                      struct lk_error *err);
void lk_evaluator_free(struct lk_evaluator *e);

/* Evaluate parameters x (normalised). Returns 0 or LK_ENOMEM; invalid designs score the
 * penalty (terms->valid = 0). */
int lk_evaluate(struct lk_evaluator *e, const double *x, struct lk_objective_terms *terms);

/* The evaluator's assembly with the last evaluated parameters (borrowed). */
const struct lk_assembly *lk_evaluator_assembly(const struct lk_evaluator *e);

/*
 * Robustness to fabrication error (PAPER.md Fig. 11, quantified): `trials` copies of `a`
 * with every pin coordinate moved by a uniform offset in [-tol, tol] (file units),
 * simulated; a trial "flips" when a marker strays more than `flip` (file units) from the
 * unperturbed motion. Deterministic from `seed`.
 */
struct lk_robustness {
    int trials, locked, jumped, flipped, ok;
    double worst_deviation; /* largest marker deviation over the trials that ran, / L0 */
};

int lk_robustness(const struct lk_assembly *a, double tol, double flip, int trials,
                  unsigned long long seed, struct lk_robustness *out, struct lk_error *err);

/* ---------------------------------------------------------------- runs
 * The records of an optimization run. The runner, with its threads, is the run layer's
 * lk_optrun() (lk/optrun.h); io writes the records as JSON (lk/io.h). */

/* One generation. */
struct lk_optrun_progress {
    long long generation, evaluations;
    double best, mean;             /* objective of the best so far, population mean */
    struct lk_objective_terms terms; /* of the best so far */
    double sigma;                  /* CMA-ES step size */
    /* This generation's checkpoint, the blob `checkpoint` gets (borrowed for the call),
     * or NULL when it could not be made: then the previous one stands. */
    const void *checkpoint;
    size_t checkpoint_len;
};

/* A finished run. */
struct lk_optrun_result {
    struct lk_assembly assembly; /* the optimized mechanism */
    struct lk_objective_terms before, after;
    long long evaluations, generations;
    const char *stop; /* static: why it stopped ("maxevals", "canceled", ...) */
    int canceled;
};

/* Frees the result's contents, not `r`. */
void lk_optrun_result_release(struct lk_optrun_result *r);

#endif
