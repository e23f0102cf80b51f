/*
 * Declarations shared by the fabrication writers of liblkio.a (include/lk/export.h):
 * export.c runs the pipeline (outlines, layout, placed copies) into a struct
 * lk__export_job and hands it to one writer, export_svg.c, export_dxf.c, export_stl.c
 * or export_json.c, which appends its document to a growing buffer. Not thread-safe per
 * job or buffer; distinct ones may be used from any thread.
 */
#ifndef LK_EXPORT_INTERNAL_H
#define LK_EXPORT_INTERNAL_H

#include <stddef.h>

#include "lk/export.h"

/* ---------------------------------------------------------------- output buffer */

/*
 * A growing output buffer with a hard cap (1 GiB), NUL-terminated after every append.
 * On failure it frees itself and sets `failed`; later appends do nothing. Start from
 * {0}; the owner frees `s`.
 */
struct lk__obuf {
    char *s;
    size_t n, cap;
    int failed;
};

void lk__ob_bytes(struct lk__obuf *b, const void *p, size_t n);
void lk__ob_printf(struct lk__obuf *b, const char *fmt, ...)
    __attribute__((format(printf, 2, 3)));

/* ---------------------------------------------------------------- the job */

/* Space between two sheets in the SVG (stacked), DXF and STL (side by side). */
#define LK__EXPORT_SHEET_SEP 20
/* Sides of the pin and spacer prisms (STL; listed in the JSON's hardware). */
#define LK__EXPORT_HW_SEGMENTS 24

/* Everything a writer needs, decided once by the pipeline (export.c). All borrowed. */
struct lk__export_job {
    const struct lk_assembly *a;
    const struct lk_fab *f;
    int n;                               /* parts */
    struct lk_fab_shape *local, *placed; /* per part: own frame, on its sheet */
    struct lk_fab_place *place;
    int *layer;
    int sheets, n_layers;
    double W, H, gap, T, hole;
    double pin_d; /* the pins' shaft diameter: the hole without its clearance */
};

/* The component id of part `i` (borrowed). */
const char *lk__export_part_id(const struct lk__export_job *j, int i);
/* Centre and radius of a pin-hole loop. */
void lk__export_hole_circle(const struct lk_fab_loop *l, double *cx, double *cy, double *r);
/* How many layers pin `pin` spans: |layer(a) - layer(b)|. */
int lk__export_pin_gap(const struct lk__export_job *j, int pin);
/* The parts-list headline that the SVG and the DXF print: "N parts, N layers, ...". */
void lk__export_summary(const struct lk__export_job *j, struct lk__obuf *b);

/* ---------------------------------------------------------------- the writers */

void lk__export_svg(const struct lk__export_job *j, struct lk__obuf *b);
void lk__export_dxf(const struct lk__export_job *j, struct lk__obuf *b);
/* 0, or a negative code with `err` set (a part that cannot be triangulated). */
int lk__export_stl(const struct lk__export_job *j, struct lk__obuf *b, struct lk_error *err);
/* The JSON document, malloc'd (caller frees), or NULL when out of memory. */
char *lk__export_json(const struct lk__export_job *j);

#endif
