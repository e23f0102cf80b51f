/*
 * Multi-plane characters (PAPER.md 6.1, the Dragon): several planar linkages, each
 * placed on its own plane in 3D and turned by one shared input through a gear ratio and
 * a phase offset. The document (docs/CHARACTER.md):
 *
 *   {"format": "linkage-character", "version": 1, "name": ..., "samples": N,
 *    "linkages": [{"id": "neck", "file": "neck.json" | "assembly": {...},
 *                  "placement": {"origin": [x,y,z], "x_axis": [..], "y_axis": [..]},
 *                  "ratio": 1, "phase": 0.0}, ...]}
 *
 * A linkage's plane point (u, v) is at origin + u x_axis + v y_axis (the axes are made
 * orthonormal; their cross product is the layer normal). At input sample j the linkage
 * is at its own sample (ratio j + round(phase N / 2 pi)) mod N: integer ratios keep the
 * whole character periodic, and phases apply at the sample resolution 2 pi / N.
 *
 * Thread-safety: safe from any thread on distinct arguments.
 *
 * Layer: io, liblkio.a.
 */
#ifndef LK_CHARACTER_H
#define LK_CHARACTER_H

#include <jansson.h>

#include "lk/assembly.h"
#include "lk/solve.h"

struct lk_placement {
    double origin[3], x_axis[3], y_axis[3], normal[3];
};

struct lk_part_linkage {
    char *id;
    struct lk_assembly assembly;
    struct lk_placement placement;
    int ratio;
    double phase;
    int shift; /* round(phase N / 2 pi) */
};

struct lk_character {
    char *name;
    int samples;
    int n;
    struct lk_part_linkage *linkages;
};

/*
 * Read a character document from `path`; linkages given by "file" are read relative to
 * the document's folder. 0, or a negative code with `err` (path and text).
 */
int lk_character_read(const char *path, struct lk_character *out, struct lk_error *err);
void lk_character_release(struct lk_character *c);

/* The same from a parsed document (borrowed); "file" linkages are read relative to
 * `dir`, and refused when `dir` is NULL (documents from the network). */
int lk_character_from_json(const json_t *doc, const char *dir, struct lk_character *out,
                           struct lk_error *err);

/* World point of plane point (u, v) of placement `p`. */
void lk_placement_apply(const struct lk_placement *p, const double uv[2], double out[3]);

/*
 * Simulate every linkage (each at the character's sample count) and write the
 * character's motion: per linkage its own motion document and placement, and every
 * marker and pin in 3D per input sample, plus "valid" (all linkages valid). Returns the
 * JSON document (caller decrefs) or NULL with `err`.
 */
json_t *lk_character_motion(const struct lk_character *c, struct lk_error *err);

#endif
