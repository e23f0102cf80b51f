/*
 * The "shape" field of components (include/lk/shape.h, docs/FABRICATION.md) in and out
 * of the extra JSON the assembly keeps for fields it does not know:
 * "shape": {"tension": t, "pins": ["id", ...], "tangents": [angle, ...]}.
 */
#include <jansson.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "lk/io.h"

#define SHAPE_KEY "shape"

/* Read one component's shape object into `s`. 0, or LK_ENOMEM; a malformed shape is
 * skipped (returns 0). */
static int read_one(struct lk_shape *s, const struct lk_assembly *a, int c, json_t *sh)
{
    json_t *jp = json_object_get(sh, "pins"), *jt = json_object_get(sh, "tangents");
    json_t *jn = json_object_get(sh, "tension");
    size_t n = json_array_size(jp);
    if (!json_is_array(jp) || !json_is_array(jt) || json_array_size(jt) != n || n < 2 ||
        n > LK_SHAPE_MAX_POINTS)
        return 0;
    double tension = 1;
    if (jn) {
        if (!json_is_number(jn))
            return 0;
        tension = json_number_value(jn);
    }
    int pins[LK_SHAPE_MAX_POINTS];
    double theta[LK_SHAPE_MAX_POINTS];
    for (size_t i = 0; i < n; i++) {
        json_t *id = json_array_get(jp, i), *t = json_array_get(jt, i);
        if (!json_is_string(id) || !json_is_number(t))
            return 0;
        pins[i] = lk_assembly_find_pin(a, json_string_value(id));
        theta[i] = json_number_value(t);
        if (pins[i] < 0)
            return 0;
    }
    int rc = lk_shape_set(s, a, c, pins, (int)n, theta, tension);
    return rc == LK_ENOMEM ? rc : 0;
}

int lk_shape_read(struct lk_shape *s, const struct lk_assembly *a)
{
    int rc = lk_shape_init(s, a);
    if (rc)
        return rc;
    for (int c = 0; c < a->n_comps && !rc; c++) {
        const char *x = a->comps[c].extra;
        if (!x || !strstr(x, "\"" SHAPE_KEY "\""))
            continue;
        json_t *obj = json_loads(x, 0, NULL);
        json_t *sh = json_object_get(obj, SHAPE_KEY);
        if (json_is_object(sh))
            rc = read_one(s, a, c, sh);
        json_decref(obj);
    }
    if (rc)
        lk_shape_release(s);
    return rc;
}

static json_t *link_value(const struct lk_shape_link *l, const struct lk_assembly *a)
{
    json_t *o = json_object(), *pins = json_array(), *tan = json_array();
    if (!o || !pins || !tan) {
        json_decref(o);
        json_decref(pins);
        json_decref(tan);
        return NULL;
    }
    int fail = json_object_set_new(o, "tension", json_real(l->tension));
    for (int i = 0; i < l->n; i++) {
        fail |= json_array_append_new(pins, json_string(a->pins[l->pin[i]].id));
        fail |= json_array_append_new(tan, json_real(l->theta[i]));
    }
    fail |= json_object_set_new(o, "pins", pins);
    fail |= json_object_set_new(o, "tangents", tan);
    if (fail) {
        json_decref(o);
        return NULL;
    }
    return o;
}

char *lk_shape_link_json(const struct lk_shape_link *l, const struct lk_assembly *a)
{
    json_t *o = link_value(l, a);
    char *s =
        o ? json_dumps(o, JSON_COMPACT | JSON_PRESERVE_ORDER | JSON_REAL_PRECISION(17))
          : NULL;
    json_decref(o);
    return s;
}

int lk_shape_write(const struct lk_shape *s, struct lk_assembly *a)
{
    for (int c = 0; c < a->n_comps; c++) {
        struct lk_component *comp = &a->comps[c];
        int l = c < s->n_comps ? s->link[c] : -1;
        if (l < 0 && (!comp->extra || !strstr(comp->extra, "\"" SHAPE_KEY "\"")))
            continue;
        json_t *obj = comp->extra ? json_loads(comp->extra, 0, NULL) : json_object();
        if (!json_is_object(obj)) {
            json_decref(obj);
            obj = json_object();
        }
        if (!obj)
            return LK_ENOMEM;
        if (l >= 0) {
            json_t *v = link_value(&s->links[l], a);
            if (!v || json_object_set_new(obj, SHAPE_KEY, v)) {
                json_decref(obj);
                return LK_ENOMEM;
            }
        } else {
            json_object_del(obj, SHAPE_KEY);
        }
        char *text = NULL;
        if (json_object_size(obj) > 0) {
            text = json_dumps(obj, JSON_COMPACT | JSON_PRESERVE_ORDER |
                                       JSON_REAL_PRECISION(17));
            if (!text) {
                json_decref(obj);
                return LK_ENOMEM;
            }
        }
        json_decref(obj);
        free(comp->extra);
        comp->extra = text;
    }
    return 0;
}
