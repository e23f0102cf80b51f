/*
 * Spline-shaped links (PAPER.md section 5.3, character finishing): every link, a
 * component with two or more pins and no outline polygon, can be drawn and cut as a
 * smooth curve through its pins instead of straight bars. The curve runs through the
 * link's pin points in an order along the link (the shortest open path through them)
 * and is one cubic per span between consecutive points, in Hermite form: at point i the
 * unit tangent u(theta_i) in the link's local frame, scaled by the link's tension times
 * the span's chord length. Tension 0 gives straight spans, 1 a moderate bulge.
 *
 * The tangent directions are computed from the simulated motion so that, where two
 * links meet at a pin, the curve of one continues into the curve of the other with the
 * smallest change of direction over the whole cycle (lk_shape_optimize()). The magnitudes
 * (tension) are the designer's, per link and globally; they do not enter the objective.
 *
 * Tangent change at a pin joining components a and b at one sample: each side gives an
 * outward direction, the world direction in which its curve leaves the pin away from the
 * link (its tangent at the curve's last point, the reverse at the first point). Where
 * both pin ends are curve ends, the change is the angle between a's outward direction and
 * the reverse of b's (0: b's curve continues a's exactly), cost 1 - cos(change). Where
 * the pin is an inner point of either curve, the curve has no outward side there and the
 * change is the angle between the two tangent lines (at most pi/2), cost
 * (1 - cos(2 change)) / 4. Pins on components that are not shaped contribute nothing.
 *
 * The file stores a shaped link in its component's extra fields (docs/FABRICATION.md):
 * "shape": {"tension": t, "pins": [pin ids in curve order], "tangents": [local angles]};
 * the readers and writers of that field live in liblkio.a (declared at the end).
 *
 * Ownership: a struct lk_shape owns its arrays; lk_shape_release() frees them.
 * Thread-safety: plain data and reentrant functions, safe from any thread on distinct
 * arguments. Pure math in liblk.a: no I/O.
 *
 * Layer: core, liblk.a (the file fields at the end: io, liblkio.a).
 */
#ifndef LK_SHAPE_H
#define LK_SHAPE_H

#include "lk/assembly.h"
#include "lk/err.h"
#include "lk/solve.h"

/* Most pin points a shaped link may have (the pin order is an exact search up to 12). */
#define LK_SHAPE_MAX_POINTS 64

struct lk_shape_link {
    int comp;       /* component index */
    int n;          /* curve points, >= 2 */
    double *pts;    /* n local (u, v) pairs, the pin positions in curve order */
    int *pin;       /* n pin indices: the first pin (file order) at each point */
    double *theta;  /* n local tangent angles, the direction of travel along the curve */
    double tension; /* >= 0 */
};

struct lk_shape {
    int n_comps;
    int *link; /* per component: index into `links`, or -1 when not shaped */
    int n_links;
    struct lk_shape_link *links;
};

/* An empty shape set (no link shaped) for the components of `a`. 0 or LK_ENOMEM. */
int lk_shape_init(struct lk_shape *s, const struct lk_assembly *a);
void lk_shape_release(struct lk_shape *s); /* frees contents, not s */

/* May component `comp` of `a` be shaped: no outline and two or more distinct pin
 * points (1e-9 L apart)? */
int lk_shape_eligible(const struct lk_assembly *a, int comp);

/*
 * The pins of component `comp` in curve order: one pin per distinct local point (the
 * first in file order), ordered along the shortest open path through the points (exact
 * up to 12 points, nearest-neighbour from the best end beyond). Writes at most `max`
 * pin indices to `pins` and returns the number of points, or LK_ERANGE when there are
 * more than `max`.
 */
int lk_shape_order(const struct lk_assembly *a, int comp, int *pins, int max);

/*
 * Shape component `comp` (replacing any shape it had): the curve through the local
 * points of pins `pins[0..n-1]` on it, in that order, with tangents `theta` (NULL: the
 * straight tangents of lk_shape_straighten()) and `tension` (>= 0). Returns 0,
 * LK_EINVAL (a pin not on the component, repeated points, n < 2, a bad tension) or
 * LK_ENOMEM.
 */
int lk_shape_set(struct lk_shape *s, const struct lk_assembly *a, int comp,
                 const int *pins, int n, const double *theta, double tension);

/* Shape every eligible component not shaped yet, pins in lk_shape_order(), straight
 * tangents, tension `tension`. 0, LK_EINVAL or LK_ENOMEM. */
int lk_shape_all(struct lk_shape *s, const struct lk_assembly *a, double tension);

/*
 * Straight tangents for link `l`: along the chord at the two ends, along the bisector of
 * the two chords at an inner point (the line itself when the pins are collinear). With
 * them every span of a link with collinear pins is its straight chord.
 */
void lk_shape_straighten(struct lk_shape_link *l);

/* The Bezier control points of span `span` (points span, span + 1) of `l`, local frame.
 */
void lk_shape_bezier(const struct lk_shape_link *l, int span, double c[4][2]);

/* Point `p` and derivative `dp` (may be NULL) of span `span` at parameter t in [0, 1]. */
void lk_shape_eval(const struct lk_shape_link *l, int span, double t, double p[2],
                   double dp[2]);

/*
 * The curve of `l` as a polyline in the local frame that passes through every pin point
 * and stays within `tol` of the curve (<= 0: 1e-3 of the summed chord lengths): each
 * span sampled finely, then the longest chords within the tolerance. *out gets the
 * points (caller frees); returns their count or LK_ENOMEM.
 */
int lk_shape_polyline(const struct lk_shape_link *l, double tol, double **out);

/* ---------------------------------------------------------------- tangent change */

struct lk_shape_stats {
    int joints;       /* pins whose both sides are shaped */
    int samples;      /* solved samples of the motion used */
    double mean, max; /* tangent change over joints and samples, radians */
    double cost;      /* mean cost (1 - cos, see above) over joints and samples */
};

/*
 * The tangent change of shape `s` over the solved samples of motion `m` of `a`. Returns
 * 0 or LK_EINVAL (the motion is not of `a`, or has no solved sample).
 */
int lk_shape_measure(const struct lk_shape *s, const struct lk_assembly *a,
                     const struct lk_motion *m, struct lk_shape_stats *out);

struct lk_shape_options {
    double regularization; /* weight of staying near the straight tangents; <= 0: 1e-6 */
    int max_iterations;    /* damped Newton steps per stage; <= 0: 100 */
};

/*
 * Set the tangents of every shaped link with a tension above 0 so that the summed cost
 * over the solved samples of `m` and the joints is smallest; links with tension 0 keep
 * straight tangents and act as fixed. The variables couple only at shared pins, so each
 * group of links meeting at one joint is a small smooth problem (each joint's summed cost
 * is a sinusoid in the difference of its two tangents), solved by a damped Newton method
 * (Levenberg-Marquardt damping) from the straight tangents with a regularization towards
 * them that is lowered in stages to `regularization` (which only picks among equally good
 * tangents: where just the difference of two tangents matters, both turn by half).
 * `before` and `after` (may be NULL) get the straight and the optimized figures.
 * Returns 0, LK_EINVAL or LK_ENOMEM (then the tangents are unchanged).
 */
int lk_shape_optimize(struct lk_shape *s, const struct lk_assembly *a,
                      const struct lk_motion *m, const struct lk_shape_options *o,
                      struct lk_shape_stats *before, struct lk_shape_stats *after);

#endif
