/*
 * Candidate lists as JSON (io layer): one candidate or a ranked list of them (the core's
 * struct lk_candidates) with ids from the assembly searched, and the fingerprint that
 * says which assembly a list belongs to.
 */
#include <math.h>
#include <stdlib.h>

#include "lk/io.h"

static json_t *pair(const double v[2])
{
    return json_pack("[oo]", lk_io_number(v[0]), lk_io_number(v[1]));
}

json_t *lk_candidate_to_json(const struct lk_assembly *src, const struct lk_candidate *c,
                             int with_assembly, int with_motion)
{
    json_t *o = json_object();
    if (!o)
        return NULL;
    json_object_set_new(o, "motor", json_string(src->motors[c->motor].id));
    json_object_set_new(o, "a", json_string(src->comps[c->min.a].id));
    json_object_set_new(o, "b", json_string(src->comps[c->min.b].id));
    json_object_set_new(o, "qa", pair(c->min.qa));
    json_object_set_new(o, "qb", pair(c->min.qb));
    json_object_set_new(o, "length", lk_io_number(c->min.length));
    json_object_set_new(o, "variance", lk_io_number(c->min.variance));
    json_object_set_new(o, "valid", json_boolean(c->valid));
    if (!c->valid)
        json_object_set_new(o, "reason", json_string(c->reason));
    json_object_set_new(o, "marker_rms", c->valid ? lk_io_number(c->marker_rms) : json_null());
    json_object_set_new(o, "marker_max", c->valid ? lk_io_number(c->marker_max) : json_null());
    json_object_set_new(o, "state_rms", c->valid ? lk_io_number(c->state_rms) : json_null());
    json_object_set_new(o, "sigma_min_min", c->valid ? lk_io_number(c->sigma_min_min) : json_null());
    json_object_set_new(o, "reach", c->valid ? lk_io_number(c->reach) : json_null());
    json_object_set_new(o, "reach_rms", c->valid ? lk_io_number(c->reach_rms) : json_null());
    json_object_set_new(o, "exact", json_boolean(c->min.exact));
    if (c->valid && !c->within_reach)
        json_object_set_new(o, "beyond_reach", json_string(c->reason));
    if (with_motion && c->motion.solved > 0)
        json_object_set_new(o, "motion", lk_io_motion_to_json(&c->assembly, &c->motion));
    if (with_assembly && c->assembly.n_comps > 0)
        json_object_set_new(o, "assembly", lk_io_assembly_to_json(&c->assembly));
    return o;
}

json_t *lk_candidates_to_json(const struct lk_assembly *src, const struct lk_candidates *c,
                              int with_assembly, int with_motion)
{
    json_t *arr = json_array();
    for (int i = 0; arr && i < c->n; i++)
        json_array_append_new(arr, lk_candidate_to_json(src, &c->items[i], with_assembly,
                                                        with_motion));
    return arr;
}

uint64_t lk_assembly_fingerprint(const struct lk_assembly *a)
{
    char *text = lk_io_write_assembly(a);
    uint64_t h = 1469598103934665603ull;
    for (const char *p = text; p && *p; p++) {
        h ^= (unsigned char)*p;
        h *= 1099511628211ull;
    }
    free(text);
    return h;
}
