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
    /*
     * Constraints, not trade-offs: a design whose sigma_min_min is below `sigma_floor`
     * or whose reach (lk/reach.h, units of L0) is above `max_reach` is infeasible and
     * ranks after every feasible one (see lk_objective_terms.violation). 0.02 and 1.0;
     * zero or less turns a constraint off.
     */
    double sigma_floor, max_reach;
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
    double reach, reach_rms;               /* units of L0 (lk/reach.h) */
    /* How far outside the constraints: the relative shortfall of sigma_min_min below
     * the floor plus the relative excess of reach over the limit; 0 when feasible. An
     * infeasible design scores LK_INFEASIBLE + LK_INFEASIBLE * violation + its terms, so
     * that it ranks after every feasible design and before every invalid one. */
    double violation;
    int valid;    /* simulates through the cycle on the reference branch */
    int feasible; /* valid and violation == 0 */
};

/* Score offsets: infeasible designs from LK_INFEASIBLE up, invalid ones from LK_INVALID. */
#define LK_INFEASIBLE 1e3
#define LK_INVALID 1e4

struct lk_evaluator;

/*
 * An evaluator for parameters of `a` (copied) against `target` (borrowed; must outlive
 * it). Every evaluation assembles on one branch: the pose at t = 0 is carried
 * continuously from a reference pose (lk_solver_assemble()), at first `a`'s own
 * (its stored states brought onto the constraints), so that Newton can never settle on
 * the mirror branch of a far-moved design. Returns NULL with `err` on failure (also when
 * `a` itself cannot be assembled).
 */
struct lk_evaluator *lk_evaluator_new(const struct lk_assembly *a, const struct lk_target *t,
                                      const struct lk_design_space *sp,
                                      const struct lk_objective_weights *w,
                                      struct lk_error *err);
void lk_evaluator_free(struct lk_evaluator *e);

/* Evaluate parameters x (normalised). Returns 0 or LK_ENOMEM; invalid designs score the
 * penalty (terms->valid = 0). */
int lk_evaluate(struct lk_evaluator *e, const double *x, struct lk_objective_terms *terms);

/*
 * Move the reference pose to the design at x, when it assembles from the current one, so
 * that later evaluations start near where the search is (an optimizer calls this with
 * its mean every generation; deterministic, whatever thread does it). Returns 0, or the
 * code of lk_solver_assemble() with the reference unchanged.
 */
int lk_evaluator_follow(struct lk_evaluator *e, const double *x);

/* The reference pose (n_comps x 3 world states at t = 0; borrowed), and a way to set it
 * with its parameters x, as a checkpoint saved them. */
const double *lk_evaluator_reference(const struct lk_evaluator *e);
void lk_evaluator_set_reference(struct lk_evaluator *e, const double *x, const double *states);

/* The evaluator's assembly with the last evaluated parameters and its motion (borrowed,
 * valid until the next evaluation). */
const struct lk_assembly *lk_evaluator_assembly(const struct lk_evaluator *e);
const struct lk_motion *lk_evaluator_motion(const struct lk_evaluator *e);

/* Change the weights (and constraints) of later evaluations. */
void lk_evaluator_set_weights(struct lk_evaluator *e, const struct lk_objective_weights *w);

/*
 * Robustness to fabrication error (PAPER.md Fig. 11, quantified): `trials` copies of `a`
 * with every pin coordinate moved by a uniform offset in [-tol, tol] (file units), each
 * assembled at t = 0 on the branch of the unperturbed pose (lk_solver_assemble()) and
 * simulated through the cycle from there. A trial
 * - locks when it cannot be put together on that branch, or stops moving in the cycle;
 * - flips when it jumps to another assembly branch: the pose at t = 0 is only reached
 *   through a singular pose (it is on the other branch), the pose jumps between two
 *   consecutive samples or passes a singular pose, or it ends the turn elsewhere than it
 *   began;
 * - otherwise moves, and its drift is the largest distance of a marker from its
 *   unperturbed position over the cycle (/ L0): smooth drift is not a failure, it is
 *   reported as a distribution.
 * Deterministic from `seed`. `outcome` (may be NULL) receives per trial 0 ok, 1 locked, 2
 * flipped, and `drift` (may be NULL) per trial the drift (NaN unless ok).
 */
struct lk_robustness {
    int trials, locked, flipped, ok;
    double failure_share;                       /* (locked + flipped) / trials */
    double drift_median, drift_p95, drift_max;  /* over the trials that moved, / L0 */
    double L0;
};

int lk_robustness(const struct lk_assembly *a, double tol, int trials, unsigned long long seed,
                  struct lk_robustness *out, int *outcome, double *drift,
                  struct lk_error *err);

/* The perturbation lk_robustness() applies in trial `k` of `seed`: pin coordinates moved
 * in place (so that another program can re-run the same trials). */
void lk_robustness_perturb(struct lk_assembly *a, double tol, unsigned long long seed, int k);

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
    int restarts;       /* IPOP restarts done */
    double sigma_floor; /* the floor the run held: the weights', or the start's if lower */
    const char *stop; /* static: why it stopped ("maxevals", "canceled", ...) */
    int canceled;
};

/* Frees the result's contents, not `r`. */
void lk_optrun_result_release(struct lk_optrun_result *r);

#endif
