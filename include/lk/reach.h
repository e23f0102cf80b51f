/*
 * Reach (FORMAT.md, "Reference quantities"): how far a mechanism spreads beyond the
 * character it was designed for. At each sample the skeleton is the set of segments
 * joining every two local points (pin ends and markers) of the same input component,
 * placed by the target's states, with the outline polygon of each input component that
 * has one. A pin's distance to the skeleton is 0 inside an outline, else the distance of
 * its world position to the nearest segment or outline edge. `reach` is the largest such
 * distance over all pins and samples divided by L0, `reach_rms` the root mean square.
 *
 * Input components are the components the target has a state track for. Their local
 * points are the ends of the pins that join two input components (the input's own
 * joints: motor replacement only adds pins on added links) and their markers; the input
 * character itself has reach 0.
 *
 * Part of the core (liblk.a): no I/O. A skeleton is read-only after init and may be
 * shared by threads.
 */
#ifndef LK_REACH_H
#define LK_REACH_H

#include "lk/assembly.h"
#include "lk/solve.h"

struct lk_skeleton {
    int samples;
    double L0;
    int n_segments;   /* per sample */
    double *segments; /* samples x n_segments x 4: world x0, y0, x1, y1 */
    int n_outlines;
    int *outline_start, *outline_len; /* into the vertex list, per outline */
    int n_vertices;                   /* per sample */
    double *vertices;                 /* samples x n_vertices x 2, world */
};

/*
 * The skeleton of `a`'s input components placed by target `t` (borrowed during the call
 * only). Returns 0, LK_EINVAL (a target without samples or L0), LK_ENOMEM. Release with
 * lk_skeleton_release().
 */
int lk_skeleton_init(struct lk_skeleton *sk, const struct lk_assembly *a,
                     const struct lk_target *t);
void lk_skeleton_release(struct lk_skeleton *sk);

/* Distance (world units) of world point `p` from the skeleton at sample `j`. */
double lk_skeleton_distance(const struct lk_skeleton *sk, int j, const double p[2]);

/*
 * Reach of motion `m` of `a` (every pin at its `a` side, over the samples the motion
 * solved, which must be the skeleton's sample count): `*reach` and `*reach_rms` in units
 * of L0. Returns 0, or LK_EINVAL when the counts differ.
 */
int lk_skeleton_reach(const struct lk_skeleton *sk, const struct lk_assembly *a,
                      const struct lk_motion *m, double *reach, double *reach_rms);

/* lk_skeleton_init(), lk_skeleton_reach(), lk_skeleton_release() in one call. */
int lk_reach(const struct lk_assembly *a, const struct lk_motion *m,
             const struct lk_target *t, double *reach, double *reach_rms);

#endif
