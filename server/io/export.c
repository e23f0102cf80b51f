/*
 * The export pipeline (include/lk/export.h): every part's outline with its pin holes,
 * the sheet layout and the parts moved onto their sheets, handed to one of the writers
 * (export_svg.c, export_dxf.c, export_stl.c, export_json.c) with the output buffer they
 * share; and lk_export_auto(), which first computes the layers when the file lacks them.
 * Everything is written to a memory buffer; the `linkage` command writes it to a file.
 */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "io/export_internal.h"

/* ---------------------------------------------------------------- the job */

static void job_release(struct lk__export_job *j)
{
    for (int i = 0; i < j->n; i++) {
        if (j->local)
            lk_fab_shape_release(&j->local[i]);
        if (j->placed)
            lk_fab_shape_release(&j->placed[i]);
    }
    free(j->local);
    free(j->placed);
    free(j->place);
    free(j->layer);
}

static int copy_shape(struct lk_fab_shape *dst, const struct lk_fab_shape *src)
{
    *dst = *src;
    dst->loops = malloc(((size_t)src->n_loops + 1) * sizeof *dst->loops);
    if (!dst->loops) {
        memset(dst, 0, sizeof *dst);
        return LK_ENOMEM;
    }
    for (int l = 0; l < src->n_loops; l++) {
        dst->loops[l] = src->loops[l];
        dst->loops[l].pts = malloc((size_t)src->loops[l].n * 2 * sizeof(double));
        if (!dst->loops[l].pts) {
            dst->n_loops = l;
            lk_fab_shape_release(dst);
            return LK_ENOMEM;
        }
        memcpy(dst->loops[l].pts, src->loops[l].pts,
               (size_t)src->loops[l].n * 2 * sizeof(double));
    }
    return 0;
}

/* Put the id of the part's component (and `tail`) around the message in `err`. */
static void name_part(struct lk_error *err, const char *id, const char *tail)
{
    char t[200];
    snprintf(t, sizeof t, "%s", err->text);
    snprintf(err->text, sizeof err->text, "%.80s: %.110s%s", id, t, tail);
}

static int job_init(struct lk__export_job *j, const struct lk_assembly *a,
                    const struct lk_fab *f, const int *layers,
                    const struct lk_export_options *o, struct lk_error *err)
{
    memset(j, 0, sizeof *j);
    j->a = a;
    j->f = f;
    j->n = f->n_parts;
    j->W = o && o->sheet_w > 0 ? o->sheet_w : 600;
    j->H = o && o->sheet_h > 0 ? o->sheet_h : 400;
    j->gap = o && o->gap > 0 ? o->gap : 0.5 * f->boss_radius;
    j->T = o && o->thickness > 0 ? o->thickness : 3;
    j->pin_d = o && o->hole > 0 ? o->hole : 0.6 * f->boss_radius;
    j->hole = j->pin_d + (o ? o->clearance : 0);
    if (!(j->hole > 0) || !isfinite(j->hole))
        return lk_error_set(err, LK_EINVAL, -1, NULL,
                            "hole diameter plus clearance must be > 0");
    j->local = calloc((size_t)j->n + 1, sizeof *j->local);
    j->placed = calloc((size_t)j->n + 1, sizeof *j->placed);
    j->place = calloc((size_t)j->n + 1, sizeof *j->place);
    j->layer = calloc((size_t)j->n + 1, sizeof *j->layer);
    if (!j->local || !j->placed || !j->place || !j->layer)
        return lk_error_set(err, LK_ENOMEM, -1, NULL, "out of memory");
    for (int i = 0; i < j->n; i++) {
        int L = layers ? layers[i] : lk_export_component_layer(&a->comps[f->parts[i].comp]);
        j->layer[i] = L < 0 ? 0 : L;
        if (j->layer[i] + 1 > j->n_layers)
            j->n_layers = j->layer[i] + 1;
        int rc = lk_fab_outline(f, i, j->hole, &j->local[i], err);
        if (rc) {
            if (err && err->text[0])
                name_part(err, lk__export_part_id(j, i), "");
            return rc;
        }
    }
    int s = lk_fab_layout(j->local, j->n, j->W, j->H, j->gap, j->place, err);
    if (s < 0) {
        if (err && err->item >= 0 && err->item < j->n)
            name_part(err, lk__export_part_id(j, err->item), " (use --sheet WxH)");
        return s;
    }
    j->sheets = s;
    for (int i = 0; i < j->n; i++) {
        if (copy_shape(&j->placed[i], &j->local[i]))
            return lk_error_set(err, LK_ENOMEM, -1, NULL, "out of memory");
        lk_fab_shape_move(&j->placed[i], j->place[i].angle, j->place[i].dx, j->place[i].dy);
    }
    return 0;
}

int lk_export(const struct lk_assembly *a, const struct lk_fab *f, const int *layers,
              enum lk_export_format fmt, const struct lk_export_options *o, char **out,
              size_t *len, struct lk_error *err)
{
    struct lk__export_job j;
    struct lk__obuf b = {0};
    *out = NULL;
    *len = 0;
    int rc = job_init(&j, a, f, layers, o, err);
    if (rc)
        goto done;
    if (fmt == LK_EXPORT_SVG) {
        lk__export_svg(&j, &b);
    } else if (fmt == LK_EXPORT_DXF) {
        lk__export_dxf(&j, &b);
    } else if (fmt == LK_EXPORT_STL) {
        rc = lk__export_stl(&j, &b, err);
    } else {
        char *s = lk__export_json(&j);
        if (!s) {
            rc = lk_error_set(err, LK_ENOMEM, -1, NULL, "out of memory");
        } else {
            lk__ob_printf(&b, "%s\n", s);
            free(s);
        }
    }
    if (!rc && b.failed)
        rc = lk_error_set(err, LK_ENOMEM, -1, NULL, "out of memory (output too large)");
    if (!rc) {
        *out = b.s;
        *len = b.n;
        b.s = NULL;
    }
done:
    free(b.s);
    job_release(&j);
    return rc;
}

/* ---------------------------------------------------------------- one call */

int lk_export_auto(const struct lk_assembly *a, enum lk_export_format fmt,
                   const struct lk_fab_options *fo, const struct lk_export_options *eo,
                   char **out, size_t *len, struct lk_error *err)
{
    lk_error_clear(err);
    *out = NULL;
    *len = 0;
    int have = 1;
    for (int i = 0; i < a->n_comps; i++)
        if (lk_export_component_layer(&a->comps[i]) < 0)
            have = 0;
    struct lk_fab f;
    struct lk_fab_collisions col = {0};
    struct lk_fab_layers lay = {0};
    int rc = lk_export_fab_init(&f, a, fo, err);
    if (rc)
        return rc;
    if (!have) {
        struct lk_motion m;
        struct lk_sim_options so = {.flags = LK_SIM_NO_SIGMA};
        rc = lk_simulate(a, &so, &m, err);
        if (!rc && m.solved < 1)
            rc = lk_error_set(err, LK_ESTATE, -1, NULL, "the mechanism does not assemble");
        if (!rc && (rc = lk_fab_collide(&f, a, &m, &col)) == 0)
            rc = lk_fab_assign_layers(&col, a->n_comps, 0, &lay);
        if (!rc || m.states)
            lk_motion_release(&m);
        if (rc && err && !err->code)
            lk_error_set(err, rc, -1, NULL, "%s", lk_strerror(rc));
    }
    if (!rc)
        rc = lk_export(a, &f, have ? NULL : lay.layer, fmt, eo, out, len, err);
    lk_fab_layers_release(&lay);
    lk_fab_collisions_release(&col);
    lk_fab_release(&f);
    return rc;
}
