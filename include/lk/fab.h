/*
 * Fabrication geometry (PAPER.md sections 5.3 and 6.3): the shape of every component as
 * a part, collisions between parts over the motion cycle, the assignment of depth layers
 * that removes them, the part outlines as polygons with pin holes, sheet layout and
 * triangulated solids. All of it is pure geometry in liblk.a, one file per subsystem:
 * server/core/fab_parts.c (parts and collisions), fab_layers.c (layer assignment),
 * fab_union.c (outlines: polygon union), fab_triangulate.c and fab_layout.c (sheet
 * layout). The writers that turn it into SVG, DXF, STL and JSON live in liblkio.a
 * (include/lk/export.h).
 *
 * A part is the union of primitives in the component's local frame: capsules (a segment
 * with a radius; a disc is a capsule of zero length) and, for a component with an
 * `outline`, that polygon. Its key points are the ends of its `segment` and its pins;
 * the segment is a bar, and every other key point is joined, nearest first, by a bar to
 * the nearest point of the bars so far (or of the outline). Bars have half the bar width
 * as radius; every pin carries a boss. A shaped link (lk/shape.h) replaces the segment
 * bar by its curve through its pins, and joins the segment's ends like other key points.
 * docs/FABRICATION.md has the details.
 *
 * Ownership: structs here own their arrays; each has a _release() that frees contents.
 * Thread-safety: plain data and reentrant functions; safe from any thread on distinct
 * arguments.
 */
#ifndef LK_FAB_H
#define LK_FAB_H

#include <stddef.h>

#include "lk/assembly.h"
#include "lk/err.h"
#include "lk/solve.h"

struct lk_shape; /* lk/shape.h */

struct lk_fab_options {
    double bar_width;   /* W; <= 0: 0.08 L (L = the assembly's characteristic length) */
    double boss_radius; /* R; <= 0: 0.07 L; raised to cover the bar's ends if smaller */
    double pin_radius;  /* footprint of a pin shaft and its spacers; <= 0: R */
    int arc_segments;   /* polygon segments per full circle; 0: 48 */
    /* Curved links (borrowed, may be NULL): a shaped component's bars follow its curve,
     * a chain of capsules along lk_shape_polyline(), instead of the straight tree. */
    const struct lk_shape *shape;
};

struct lk_fab_capsule {
    double a[2], b[2]; /* local ends (equal for a disc) */
    double r;
};

struct lk_fab_part {
    int comp; /* component index */
    int n_caps;
    struct lk_fab_capsule *caps;
    int n_outline;
    double *outline; /* local polygon (u, v pairs), counter-clockwise, or NULL */
    int n_holes;
    double *holes; /* local pin positions (u, v pairs), one per pin end on this part */
    int *hole_pin; /* pin index of each hole */
};

struct lk_fab {
    int n_parts; /* one per component, in component order */
    struct lk_fab_part *parts;
    double bar_width, boss_radius, pin_radius; /* the values used */
    int arc_segments;
};

/* Parts for every component of `a`. 0, or LK_ENOMEM / LK_EINVAL with `err` set. */
int lk_fab_init(struct lk_fab *f, const struct lk_assembly *a, const struct lk_fab_options *o,
                struct lk_error *err);
void lk_fab_release(struct lk_fab *f);

/* ---------------------------------------------------------------- collisions */

enum lk_fab_conflict_kind {
    LK_FAB_OVERLAP, /* parts `a` and `b` overlap in the plane: different layers */
    LK_FAB_PIN,     /* part `c` crosses pin `pin` (joining `a`, `b`): not between them */
};

struct lk_fab_conflict {
    enum lk_fab_conflict_kind kind;
    int a, b, c;  /* component indices (c only for LK_FAB_PIN, else -1) */
    int pin;      /* pin index, or -1 */
    int sample;   /* first sample where it happens */
    double depth; /* largest penetration over the cycle, length units */
};

struct lk_fab_collisions {
    int n;
    struct lk_fab_conflict *items;
    int samples; /* samples checked */
};

/*
 * Every conflict over the solved samples of motion `m` of `a`: pairs of parts that
 * overlap at some sample (closer than the sum of radii by more than 1e-9 L), and parts
 * that cross a pin's footprint (a disc of `pin_radius` around the pin) joining two other
 * parts. `out` is overwritten; caller releases it. 0 or LK_ENOMEM / LK_EINVAL.
 */
int lk_fab_collide(const struct lk_fab *f, const struct lk_assembly *a,
                   const struct lk_motion *m, struct lk_fab_collisions *out);
void lk_fab_collisions_release(struct lk_fab_collisions *c);

/* Do parts `i` and `j` overlap with the given world states (alpha, x, y)? Depth or 0. */
double lk_fab_overlap(const struct lk_fab *f, int i, const double si[3], int j,
                      const double sj[3]);

/* ---------------------------------------------------------------- layers */

struct lk_fab_layers {
    int n_comps;
    int *layer; /* per component, 0 = the back */
    int n_layers;
    int exact; /* 1: n_layers is proven minimal */
    int lower_bound;
    long nodes; /* search nodes visited */
    int n_unresolved;
    struct lk_fab_conflict *unresolved; /* conflicts the assignment leaves */
};

/*
 * Depth layers for `n_comps` components under conflicts `c`: overlapping parts on
 * different layers, and no part strictly between the layers of the two parts a pin
 * joins when it crosses that pin. Searches layer counts from a clique lower bound
 * upward with an exact branch and bound (DSATUR order, forward checking), at most
 * `node_limit` nodes per count (0: 2,000,000); when no count admits a conflict-free
 * assignment, a local search minimises the conflicts left and lists them. Layers are
 * compacted (none empty). 0 or LK_ENOMEM.
 */
int lk_fab_assign_layers(const struct lk_fab_collisions *c, int n_comps, long node_limit,
                         struct lk_fab_layers *out);
void lk_fab_layers_release(struct lk_fab_layers *l);

/* ---------------------------------------------------------------- outlines */

/* A polygon with holes: loops of points; outer loops counter-clockwise, holes clockwise. */
struct lk_fab_loop {
    int n;
    double *pts; /* n (x, y) pairs, not repeating the first */
    int is_hole; /* pin holes and holes of the union */
    int pin;     /* pin index for a pin hole, else -1 */
};

struct lk_fab_shape {
    int n_loops;
    struct lk_fab_loop *loops;
    double area;    /* material area: outer minus holes */
    double bbox[4]; /* min x, min y, max x, max y */
};

/*
 * The outline of part `i` as polygons in its local frame: the union of its primitives
 * (circles as `arc_segments`-gons whose sides stay outside the bar ends), with pin holes
 * of diameter `hole_d` (also polygons, `arc_segments` sides, inscribed). Returns 0, or
 * LK_EINVAL when a hole does not fit in its boss (`err` says which pin), LK_ENOMEM.
 */
int lk_fab_outline(const struct lk_fab *f, int i, double hole_d, struct lk_fab_shape *out,
                   struct lk_error *err);
void lk_fab_shape_release(struct lk_fab_shape *s);

/* Rotate a shape by `angle` and translate by (dx, dy) in place (bbox updated). */
void lk_fab_shape_move(struct lk_fab_shape *s, double angle, double dx, double dy);

/*
 * Triangulate a shape (ear clipping with hole bridges): `tris` receives 3 indices per
 * triangle into the shape's points numbered loop after loop. Counter-clockwise
 * triangles. Caller frees *tris. Returns the triangle count or LK_ENOMEM / LK_EINVAL.
 */
int lk_fab_triangulate(const struct lk_fab_shape *s, int **tris);

/* ---------------------------------------------------------------- layout */

struct lk_fab_place {
    int sheet;
    double angle, dx, dy; /* local -> sheet: rotate by angle, then translate */
};

/*
 * Shelf packing of the shapes' bounding boxes (each turned to its smallest box) on
 * sheets of `w` x `h` with `gap` between parts and at the edges. `place` gets one entry
 * per shape. Returns the sheet count, or LK_ERANGE when a part is larger than a sheet
 * (`err->item` = its index).
 */
int lk_fab_layout(const struct lk_fab_shape *shapes, int n, double w, double h, double gap,
                  struct lk_fab_place *place, struct lk_error *err);

#endif
