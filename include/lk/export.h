/*
 * Fabrication files (liblkio.a, server/io/export*.c): the parts of include/lk/fab.h
 * written as SVG or DXF cutting sheets, a binary STL plate or a JSON description, and
 * the fabrication fields of the linkage-assembly document ("layer", "layering",
 * "shaping", docs/FABRICATION.md) that the commands read and write.
 *
 * Ownership: outputs are malloc'd and owned by the caller, as each function says.
 * Thread-safety: reentrant; safe from any thread on distinct arguments.
 */
#ifndef LK_EXPORT_H
#define LK_EXPORT_H

#include <stddef.h>

#include "lk/assembly.h"
#include "lk/err.h"
#include "lk/fab.h"

struct lk_export_options {
    double hole;             /* pin hole diameter; <= 0: 0.6 R */
    double clearance;        /* added to the hole diameter */
    double thickness;        /* layer thickness, STL extrusion; <= 0: 3 */
    double sheet_w, sheet_h; /* <= 0: 600 x 400 */
    double gap;              /* between parts on a sheet; <= 0: 0.5 R */
};

enum lk_export_format { LK_EXPORT_SVG, LK_EXPORT_DXF, LK_EXPORT_STL, LK_EXPORT_JSON };

/*
 * Write the parts of `a` (shapes from `f`, layers from `layers`, which may be NULL for
 * all on layer 0) as one document: SVG or DXF sheets with outlines, pin holes, labels
 * and a layer/part list; a binary STL plate of every part extruded to the thickness;
 * or JSON with each part's local loops, holes, area, layer and placement. *out gets a
 * malloc'd buffer (caller frees) of *len bytes (SVG, DXF, JSON also NUL-terminated).
 * Returns 0 or a negative code with `err` set.
 */
int lk_export(const struct lk_assembly *a, const struct lk_fab *f, const int *layers,
              enum lk_export_format fmt, const struct lk_export_options *o, char **out,
              size_t *len, struct lk_error *err);

/*
 * lk_export() with everything decided: shapes from `fo` (NULL: defaults), layers from
 * the file when every component has one, computed over the cycle otherwise. For the
 * daemon's export route; the CLI shows its steps. 0 or a negative code with `err`.
 */
int lk_export_auto(const struct lk_assembly *a, enum lk_export_format fmt,
                   const struct lk_fab_options *fo, const struct lk_export_options *eo,
                   char **out, size_t *len, struct lk_error *err);

/*
 * The "layer" field of component `c` (FORMAT extension, docs/FABRICATION.md) read from
 * its extra fields: the layer, or -1 when absent or not a non-negative integer.
 */
int lk_export_component_layer(const struct lk_component *c);

/* Set or replace integer field `key` in the JSON-object text *extra (realloc'd). 0 or
 * LK_ENOMEM. */
int lk_export_set_extra_int(char **extra, const char *key, long value);

/* Set or replace field `key` in *extra to the JSON text `json`. 0, LK_EINVAL, LK_ENOMEM. */
int lk_export_set_extra_json(char **extra, const char *key, const char *json);

/*
 * lk_fab_init() with the curved links of the file: when `o` names no shape, the
 * components' "shape" fields (lk_shape_read()) are used. The parts keep no reference
 * to them. 0 or a negative code with `err` set.
 */
int lk_export_fab_init(struct lk_fab *f, const struct lk_assembly *a,
                       const struct lk_fab_options *o, struct lk_error *err);

#endif
