/*
 * Kinematic simulation: Newton's method on the stacked constraints C(s, t) = 0 (pins,
 * then motors, then fixed components, in file order), warm started along the motion cycle
 * by a tangent predictor, with adaptive sub-steps and branch tracking, and the smallest
 * singular value of the normalised constraint Jacobian at every sample.
 *
 * All work is done in length-normalised units (lengths divided by the characteristic
 * length L), so scaling, rotating or translating an assembly changes nothing but the
 * units of the answer. The constraint Jacobian in those units is exactly FORMAT.md's
 * normalised Jacobian.
 *
 * Thread-safety: a struct lk_solver is not thread-safe; use one per thread. Different
 * solvers, even on the same (unchanging) assembly, run concurrently without locks.
 *
 * Layer: core, liblk.a.
 */
#ifndef LK_SOLVE_H
#define LK_SOLVE_H

#include "lk/assembly.h"

enum lk_event_kind {
    LK_EVENT_LOCK,        /* no solution near the previous pose: the mechanism locks */
    LK_EVENT_BRANCH_JUMP, /* the pose jumped or passed through a singular pose */
    LK_EVENT_NO_CLOSURE,  /* the pose after one full turn differs from the start */
};

struct lk_event {
    int sample;  /* sample index the event belongs to */
    double t;    /* phase where it was detected */
    enum lk_event_kind kind;
    char detail[160];
};

/* Name of an event kind as the motion file writes it ("lock", "branch-jump", ...). */
const char *lk_event_name(enum lk_event_kind kind);

/*
 * A simulated motion cycle. Arrays are row-major by sample; `solved` samples are filled
 * (all of them unless the mechanism locked).
 */
struct lk_motion {
    int samples;
    int solved;
    int n_comps, n_markers;
    double characteristic_length; /* L of the assembly, world units */
    double *states;               /* samples x n_comps x 3 (alpha, x, y), world units */
    double *markers;              /* samples x n_markers x 2, world units */
    double *sigma_min;            /* samples, smallest singular value (normalised J) */
    double *residual;             /* samples, max-norm of C in normalised units */
    int valid;                    /* solved every sample, no branch jump, cycle closes */
    double closure;               /* normalised distance between start and end of cycle */
    int n_events;
    struct lk_event *events;
    int newton_iterations; /* total over the cycle, for benchmarks */
    int substeps;          /* sub-steps taken beyond one per sample */
    long sigma_iterations; /* Lanczos steps for sigma_min over the cycle */
    int sigma_fallbacks;   /* samples where the SVD answered instead */
};

void lk_motion_release(struct lk_motion *m); /* frees contents, not m */

enum lk_sim_flags {
    LK_SIM_NO_SIGMA = 1 << 0,   /* skip sigma_min (left NaN) */
    LK_SIM_EXACT_SIGMA = 1 << 1, /* sigma_min by a full SVD at every sample */
    LK_SIM_STOP_EARLY = 1 << 2, /* stop at the first event (optimizers reject anyway) */
};

struct lk_sim_options {
    int samples;   /* 0: the assembly's own */
    unsigned flags; /* enum lk_sim_flags */
    /* NULL, or the pose at t = 0 to start from (n_comps x 3 world states, from
     * lk_solver_assemble()): the cycle starts on its branch, by plain Newton from it,
     * instead of by the damped Newton from the assembly's stored states that may settle
     * on any branch. */
    const double *start;
};

struct lk_solver;

/*
 * A solver for assembly `a`, which is borrowed: it must outlive the solver, and its
 * structure (counts, pin and motor references) must not change. Numeric fields (pin
 * coordinates, motor angles, states) are re-read at each lk_solver_simulate(), so an
 * optimizer may move pins between calls. Returns NULL with `err` set on failure
 * (LK_EDOF for an unbalanced assembly, LK_ENOMEM). Caller frees with lk_solver_free().
 */
struct lk_solver *lk_solver_new(const struct lk_assembly *a, struct lk_error *err);
void lk_solver_free(struct lk_solver *s);

/*
 * Simulate one cycle starting from the assembly's state at t = 0 (first brought onto
 * the constraints by Newton). Fills `out` (caller releases with lk_motion_release()).
 * Returns 0 when the simulation ran, whether or not the motion is valid (see
 * out->valid and out->events); a negative code when it could not run at all, e.g.
 * LK_ENOCONVERGE when even the pose at t = 0 cannot be assembled.
 */
int lk_solver_simulate(struct lk_solver *s, const struct lk_sim_options *opt,
                       struct lk_motion *out, struct lk_error *err);

/*
 * The pose at t = 0 that lk_solver_simulate() starts from when given none: the
 * assembly's stored states brought onto the constraints by damped Newton (which may
 * settle on any branch near them). Writes n_comps x 3 world states. Returns 0,
 * LK_ENOCONVERGE, LK_ESINGULAR or LK_ENOMEM, with `err`.
 */
int lk_solver_pose(struct lk_solver *s, double *states, struct lk_error *err);

/*
 * The pose at t = 0 of the solver's assembly on the branch of a known pose of an assembly
 * of the same structure. `from` (same components, pins, motors, in the same order) is
 * assembled in `from_states` (n_comps x 3 world states at t = 0, on its constraints); the
 * pins' local points and the fixed components' poses are carried continuously from
 * `from`'s values to the solver's assembly's, the pose following by a predictor-corrector
 * with step halving. Writes the pose to `states` (n_comps x 3 world). Returns 0,
 * LK_EBRANCH when the path passes a singular pose (the sign of det J changes, or the
 * pose jumps: the end pose would be on another branch), LK_ELOCK when the pose cannot
 * follow (the mechanism cannot be assembled on the way), LK_EINVAL when `from` differs
 * in structure or `from_states` is not on its constraints, LK_ENOMEM. Detail in `err`
 * (item: -1).
 */
int lk_solver_assemble(struct lk_solver *s, const struct lk_assembly *from,
                       const double *from_states, double *states, struct lk_error *err);

/* lk_solver_new(), lk_solver_simulate(), lk_solver_free() in one call. */
int lk_simulate(const struct lk_assembly *a, const struct lk_sim_options *opt,
                struct lk_motion *out, struct lk_error *err);

/*
 * The normalised constraint Jacobian (FORMAT.md) of `a` at world states `states`
 * (n_comps x 3), written column-major into `jac` (3n x 3n doubles), at phase `t`
 * (motors do not depend on the state, so t only matters for nothing but clarity).
 * Returns 0, LK_ENOMEM, or the code of lk_assembly_check() for an invalid assembly.
 */
int lk_normalised_jacobian(const struct lk_assembly *a, const double *states, double *jac);

/* Constraint residual vector C (normalised units, 3n values) at world `states`, phase t. */
int lk_constraint_residual(const struct lk_assembly *a, const double *states, double t,
                           double *res);

/* Smallest singular value of an m x m column-major matrix by LAPACK's SVD (reference). */
double lk_sigma_min_svd(const double *jac, int m);

/*
 * Marker errors of `m` against `target` (world units; `L0` divides them): the RMS and
 * the largest marker distance over all markers with a target track (or, lacking one, a
 * target state of their component) and all samples.
 * The target's sample count must equal the motion's. Returns 0, or LK_EINVAL when
 * no marker has a track or the counts differ.
 */
int lk_marker_errors(const struct lk_assembly *a, const struct lk_motion *m,
                     const struct lk_target *target, double *rms, double *max);

/*
 * The target a motion itself defines: every component's states and every marker's
 * positions, L0 = the motion's characteristic length. `dst` is overwritten (release
 * it first if it held data). Returns 0 or LK_ENOMEM / LK_EINVAL (motion not complete).
 */
int lk_target_from_motion(struct lk_target *dst, const struct lk_assembly *a,
                          const struct lk_motion *m);

#endif
