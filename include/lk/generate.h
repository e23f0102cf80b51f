/*
 * Generated cases: random crank-driven mechanisms of the classic families, with random
 * but valid dimensions, and the motorized character skeletons made from them. A design
 * loop given such a skeleton must find the links that were taken out: their pins keep a
 * constant distance over the motion (zero variance, PAPER.md 4.1), so the original
 * motion can be recovered exactly. The generator is how the candidate search and the
 * automatic design are tested and benchmarked beyond the hand-made characters.
 *
 * A mechanism is built as a fixed body, a crank turning on it and a sequence of dyads
 * (two links joined by a pin, their free ends pinned to components already there). In
 * the skeleton each dyad keeps one link as a bone, hanging from the component it is
 * pinned to by a motorized joint that follows the mechanism's motion, and loses the
 * other, which must stay a binary link (two pins, no marker). Each bone carries a marker
 * at the joint the lost link pinned it by, and the foot or tip marker of its family.
 *
 * Part of the core (liblk.a): no I/O, deterministic from the seed, reentrant.
 */
#ifndef LK_GENERATE_H
#define LK_GENERATE_H

#include <stdint.h>

#include "lk/assembly.h"

enum lk_gen_family {
    LK_GEN_FOURBAR,    /* crank-rocker four-bar: one dyad on the crank and the body */
    LK_GEN_WATT,       /* Watt II six-bar: a second four-bar driven by the first's rocker */
    LK_GEN_STEPHENSON, /* Stephenson III six-bar: the second dyad on the coupler and body */
    LK_GEN_STEPHENSON2,/* Stephenson six-bar: the second dyad on the crank and the rocker */
    LK_GEN_JANSEN,     /* Jansen's eight-bar leg: three dyads, two ternary links */
    LK_GEN_KLANN,      /* Klann's six-bar leg: a ternary connecting rod and a leg */
    LK_GEN_CHAIN,      /* 1 to `dyads` dyads, each on two random earlier components */
    LK_GEN_FAMILIES
};

/* Name as the command line writes it ("fourbar", "watt", ...), or NULL. */
const char *lk_gen_family_name(enum lk_gen_family f);
/* Family by name, or -1. */
int lk_gen_family_find(const char *name);

struct lk_gen_options {
    enum lk_gen_family family;
    uint64_t seed;
    int samples;      /* per cycle (default 100) */
    int dyads;        /* LK_GEN_CHAIN: how many at most (default 4; 1 to 16) */
    double min_sigma; /* the mechanism's sigma_min_min must reach this (default 0.05) */
    int max_tries;    /* random dimensions tried before giving up (default 2000) */
};

void lk_gen_defaults(struct lk_gen_options *o);

/*
 * A random valid mechanism of the family (every sample solved, no branch jump, the cycle
 * closes, sigma_min_min >= min_sigma) into `mechanism`, and the motorized skeleton made
 * from it into `skeleton` (both uninitialised on entry; either may be NULL). Returns 0,
 * LK_EINVAL (bad options), LK_ESTATE (no valid dimensions within max_tries) or
 * LK_ENOMEM, with `err`. The same options give the same assemblies.
 */
int lk_generate(const struct lk_gen_options *o, struct lk_assembly *mechanism,
                struct lk_assembly *skeleton, struct lk_error *err);

#endif
