/*
 * The JSON parts description (include/lk/export.h, LK_EXPORT_JSON): "linkage-parts"
 * version 1, with each part's capsules, local outline loops, holes, area, layer and
 * placement, and the hardware (pins and spacers) the layer stack needs.
 */
#include <jansson.h>
#include <stdlib.h>

#include "io/export_internal.h"

static json_t *loop_json(const struct lk_fab_loop *l)
{
    json_t *arr = json_array();
    for (int k = 0; arr && k < l->n; k++) {
        json_t *p = json_array();
        json_array_append_new(p, json_real(l->pts[2 * k]));
        json_array_append_new(p, json_real(l->pts[2 * k + 1]));
        json_array_append_new(arr, p);
    }
    return arr;
}

char *lk__export_json(const struct lk__export_job *j)
{
    json_t *doc = json_object();
    json_object_set_new(doc, "format", json_string("linkage-parts"));
    json_object_set_new(doc, "version", json_integer(1));
    if (j->a->units)
        json_object_set_new(doc, "units", json_string(j->a->units));
    json_object_set_new(doc, "bar_width", json_real(j->f->bar_width));
    json_object_set_new(doc, "boss_radius", json_real(j->f->boss_radius));
    json_object_set_new(doc, "hole", json_real(j->hole));
    json_object_set_new(doc, "thickness", json_real(j->T));
    json_object_set_new(doc, "layers", json_integer(j->n_layers));
    json_object_set_new(doc, "sheets", json_integer(j->sheets));
    json_t *sz = json_array();
    json_array_append_new(sz, json_real(j->W));
    json_array_append_new(sz, json_real(j->H));
    json_object_set_new(doc, "sheet", sz);
    json_t *hw = json_array();
    for (int k = 0; k < j->a->n_pins; k++) {
        int gap = lk__export_pin_gap(j, k);
        json_array_append_new(hw, json_pack("{s:s,s:f,s:f,s:i,s:f,s:f,s:f,s:i}", "pin",
                                            j->a->pins[k].id, "diameter", j->pin_d, "length",
                                            (gap + 1) * j->T, "spacers", gap > 1 ? gap - 1 : 0,
                                            "spacer_inner", 0.5 * j->hole, "spacer_outer",
                                            j->f->boss_radius, "spacer_height", j->T,
                                            "segments", LK__EXPORT_HW_SEGMENTS));
    }
    json_object_set_new(doc, "hardware", hw);
    json_t *parts = json_array();
    for (int i = 0; i < j->n; i++) {
        const struct lk_fab_part *p = &j->f->parts[i];
        const struct lk_fab_shape *sh = &j->local[i];
        json_t *o = json_object();
        json_object_set_new(o, "id", json_string(lk__export_part_id(j, i)));
        json_object_set_new(o, "layer", json_integer(j->layer[i]));
        json_object_set_new(o, "area", json_real(sh->area));
        json_t *caps = json_array();
        for (int k = 0; k < p->n_caps; k++) {
            json_t *c = json_object();
            json_t *a = json_array(), *b = json_array();
            json_array_append_new(a, json_real(p->caps[k].a[0]));
            json_array_append_new(a, json_real(p->caps[k].a[1]));
            json_array_append_new(b, json_real(p->caps[k].b[0]));
            json_array_append_new(b, json_real(p->caps[k].b[1]));
            json_object_set_new(c, "a", a);
            json_object_set_new(c, "b", b);
            json_object_set_new(c, "r", json_real(p->caps[k].r));
            json_array_append_new(caps, c);
        }
        json_object_set_new(o, "capsules", caps);
        json_t *loops = json_array(), *holes = json_array();
        for (int l = 0; l < sh->n_loops; l++) {
            if (sh->loops[l].pin >= 0) {
                double cx, cy, r;
                lk__export_hole_circle(&sh->loops[l], &cx, &cy, &r);
                json_t *h = json_object(), *at = json_array();
                json_array_append_new(at, json_real(cx));
                json_array_append_new(at, json_real(cy));
                json_object_set_new(h, "pin", json_string(j->a->pins[sh->loops[l].pin].id));
                json_object_set_new(h, "at", at);
                json_object_set_new(h, "d", json_real(j->hole));
                json_array_append_new(holes, h);
            } else {
                json_t *lo = json_object();
                json_object_set_new(lo, "hole", json_boolean(sh->loops[l].is_hole));
                json_object_set_new(lo, "points", loop_json(&sh->loops[l]));
                json_array_append_new(loops, lo);
            }
        }
        json_object_set_new(o, "loops", loops);
        json_object_set_new(o, "holes", holes);
        json_t *pl = json_object(), *off = json_array();
        json_object_set_new(pl, "sheet", json_integer(j->place[i].sheet));
        json_object_set_new(pl, "angle", json_real(j->place[i].angle));
        json_array_append_new(off, json_real(j->place[i].dx));
        json_array_append_new(off, json_real(j->place[i].dy));
        json_object_set_new(pl, "offset", off);
        json_object_set_new(o, "placement", pl);
        json_array_append_new(parts, o);
    }
    json_object_set_new(doc, "parts", parts);
    char *s = json_dumps(doc, JSON_INDENT(1) | JSON_PRESERVE_ORDER | JSON_REAL_PRECISION(17));
    json_decref(doc);
    return s;
}
