/*
 * The fabrication fields of the linkage-assembly document (include/lk/export.h,
 * docs/FABRICATION.md): a component's "layer", setting fields in the JSON text the
 * assembly keeps for fields it does not know, and parts made with the components'
 * "shape" curves.
 */
#include <jansson.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "lk/export.h"
#include "lk/io.h"
#include "lk/shape.h"

int lk_export_component_layer(const struct lk_component *c)
{
    if (!c->extra)
        return -1;
    json_t *x = json_loads(c->extra, 0, NULL);
    json_t *v = json_object_get(x, "layer");
    int layer =
        json_is_integer(v) && json_integer_value(v) >= 0 && json_integer_value(v) < 100000
            ? (int)json_integer_value(v)
            : -1;
    json_decref(x);
    return layer;
}

int lk_export_set_extra_json(char **extra, const char *key, const char *json)
{
    json_t *val = json_loads(json, JSON_DECODE_ANY, NULL);
    if (!val)
        return LK_EINVAL;
    json_t *obj = *extra ? json_loads(*extra, 0, NULL) : json_object();
    if (!json_is_object(obj)) {
        json_decref(obj);
        obj = json_object();
    }
    if (!obj || json_object_set_new(obj, key, val)) {
        json_decref(obj);
        return LK_ENOMEM;
    }
    char *s = json_dumps(obj, JSON_COMPACT | JSON_PRESERVE_ORDER | JSON_REAL_PRECISION(17));
    json_decref(obj);
    if (!s)
        return LK_ENOMEM;
    free(*extra);
    *extra = s;
    return 0;
}

int lk_export_set_extra_int(char **extra, const char *key, long value)
{
    char buf[32];
    snprintf(buf, sizeof buf, "%ld", value);
    return lk_export_set_extra_json(extra, key, buf);
}

int lk_export_fab_init(struct lk_fab *f, const struct lk_assembly *a,
                       const struct lk_fab_options *o, struct lk_error *err)
{
    struct lk_fab_options opt = {0};
    if (o)
        opt = *o;
    if (opt.shape)
        return lk_fab_init(f, a, &opt, err);
    struct lk_shape sh;
    if (lk_shape_read(&sh, a)) {
        memset(f, 0, sizeof *f);
        return lk_error_set(err, LK_ENOMEM, -1, NULL, "out of memory");
    }
    opt.shape = sh.n_links ? &sh : NULL;
    int rc = lk_fab_init(f, a, &opt, err);
    lk_shape_release(&sh);
    return rc;
}
