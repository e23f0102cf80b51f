/*
 * Mechanisms built in code for the core tests: four-bars with a known closed form, and
 * helpers to transform and load assemblies.
 */
#ifndef LK_TEST_FIXTURES_H
#define LK_TEST_FIXTURES_H

#include "lk/assembly.h"

/*
 * A four-bar: ground (fixed) with pivots O2 = (0, 0) and O4 = (d, 0), crank of length a
 * driven from O2 (speed 1, offset theta0), coupler b, rocker c. The initial pose is on the
 * branch whose coupler point lies on side `branch` (+1 left of B->O4, -1 right). Returns
 * 0, or -1 when no pose exists at theta0.
 * Components: 0 ground, 1 crank, 2 coupler, 3 rocker. Marker "tip" at the coupler's end.
 */
int fx_fourbar(struct lk_assembly *a, double la, double lb, double lc, double ld,
               double theta0, int branch, int samples);

/* Scale by `s`, rotate by `th` and translate by (tx, ty) every pose and local point. */
void fx_transform(struct lk_assembly *a, double s, double th, double tx, double ty);

/* Load a shared character (../shared/characters/NAME); 0 or -1. */
int fx_character(struct lk_assembly *a, const char *name);

#endif
