/*
 * Multi-plane characters: reading the linkage-character document and simulating the
 * whole character in 3D (see lk/character.h).
 */
#include <libgen.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "lk/character.h"
#include "lk/io.h"

void lk_character_release(struct lk_character *c)
{
    for (int i = 0; i < c->n; i++) {
        free(c->linkages[i].id);
        lk_assembly_release(&c->linkages[i].assembly);
    }
    free(c->linkages);
    free(c->name);
    memset(c, 0, sizeof *c);
}

void lk_placement_apply(const struct lk_placement *p, const double uv[2], double out[3])
{
    for (int k = 0; k < 3; k++)
        out[k] = p->origin[k] + uv[0] * p->x_axis[k] + uv[1] * p->y_axis[k];
}

static int vec3(const json_t *v, double out[3])
{
    if (!json_is_array(v) || json_array_size(v) != 3)
        return -1;
    for (int k = 0; k < 3; k++) {
        const json_t *x = json_array_get(v, (size_t)k);
        if (!json_is_number(x) || !isfinite(json_number_value(x)))
            return -1;
        out[k] = json_number_value(x);
    }
    return 0;
}

/* Orthonormal placement from the given axes (Gram-Schmidt); -1 when degenerate. */
static int orthonormalise(struct lk_placement *p)
{
    double *x = p->x_axis, *y = p->y_axis, *z = p->normal;
    double nx = sqrt(x[0] * x[0] + x[1] * x[1] + x[2] * x[2]);
    if (!(nx > 1e-12))
        return -1;
    for (int k = 0; k < 3; k++)
        x[k] /= nx;
    double d = x[0] * y[0] + x[1] * y[1] + x[2] * y[2];
    for (int k = 0; k < 3; k++)
        y[k] -= d * x[k];
    double ny = sqrt(y[0] * y[0] + y[1] * y[1] + y[2] * y[2]);
    if (!(ny > 1e-9 * nx))
        return -1;
    for (int k = 0; k < 3; k++)
        y[k] /= ny;
    z[0] = x[1] * y[2] - x[2] * y[1];
    z[1] = x[2] * y[0] - x[0] * y[2];
    z[2] = x[0] * y[1] - x[1] * y[0];
    return 0;
}

int lk_character_read(const char *path, struct lk_character *out, struct lk_error *err)
{
    memset(out, 0, sizeof *out);
    lk_error_clear(err);
    size_t len;
    char *text = lk_io_slurp(path, LK_IO_MAX_DOCUMENT, &len, err);
    if (!text)
        return err ? err->code : LK_EINVAL;
    json_t *doc = lk_io_parse(text, len, err);
    free(text);
    if (!doc)
        return err ? err->code : LK_EFORMAT;
    char dir[4096];
    snprintf(dir, sizeof dir, "%s", path);
    int rc = lk_character_from_json(doc, dirname(dir), out, err);
    json_decref(doc);
    return rc;
}

int lk_character_from_json(const json_t *doc, const char *d, struct lk_character *out,
                           struct lk_error *err)
{
    memset(out, 0, sizeof *out);
    lk_error_clear(err);
    char pbuf[96];
    int rc = 0;
    const json_t *v;
    if (!json_is_object(doc) ||
        !json_is_string(v = json_object_get(doc, "format")) ||
        strcmp(json_string_value(v), "linkage-character") != 0) {
        rc = lk_error_set(err, LK_EFORMAT, -1, "$.format", "expected \"linkage-character\"");
        goto out;
    }
    if (!json_is_integer(v = json_object_get(doc, "version")) || json_integer_value(v) != 1) {
        rc = lk_error_set(err, LK_EFORMAT, -1, "$.version",
                          "unsupported version (this program reads version 1)");
        goto out;
    }
    v = json_object_get(doc, "samples");
    out->samples = json_is_integer(v) ? (int)json_integer_value(v) : 100;
    if (out->samples < 8 || out->samples > LK_MAX_SAMPLES) {
        rc = lk_error_set(err, LK_EFORMAT, -1, "$.samples", "expected an integer from 8 to %d",
                          LK_MAX_SAMPLES);
        goto out;
    }
    if (json_is_string(v = json_object_get(doc, "name")) &&
        !(out->name = strdup(json_string_value(v)))) {
        rc = lk_error_set(err, LK_ENOMEM, -1, NULL, "out of memory");
        goto out;
    }
    const json_t *arr = json_object_get(doc, "linkages");
    if (!json_is_array(arr) || json_array_size(arr) == 0 || json_array_size(arr) > 64) {
        rc = lk_error_set(err, LK_EFORMAT, -1, "$.linkages",
                          "expected an array of 1 to 64 linkages");
        goto out;
    }
    out->linkages = calloc(json_array_size(arr), sizeof *out->linkages);
    if (!out->linkages) {
        rc = lk_error_set(err, LK_ENOMEM, -1, NULL, "out of memory");
        goto out;
    }
    size_t i;
    const json_t *lk;
    json_array_foreach(arr, i, lk)
    {
        struct lk_part_linkage *p = &out->linkages[out->n];
        lk_assembly_init(&p->assembly);
        snprintf(pbuf, sizeof pbuf, "$.linkages[%zu]", i);
        const json_t *id = json_object_get(lk, "id");
        if (!json_is_object(lk) || !json_is_string(id) || !*json_string_value(id)) {
            rc = lk_error_set(err, LK_EFORMAT, (int)i, pbuf, "each linkage needs an \"id\"");
            goto out;
        }
        for (int k = 0; k < out->n; k++)
            if (strcmp(out->linkages[k].id, json_string_value(id)) == 0) {
                rc = lk_error_set(err, LK_EFORMAT, (int)i, pbuf, "duplicate linkage id '%s'",
                                  json_string_value(id));
                goto out;
            }
        if (!(p->id = strdup(json_string_value(id)))) {
            rc = lk_error_set(err, LK_ENOMEM, -1, NULL, "out of memory");
            goto out;
        }
        out->n++;
        const json_t *file = json_object_get(lk, "file"), *as = json_object_get(lk, "assembly");
        struct lk_error sub;
        if (json_is_string(file) == (as != NULL)) {
            rc = lk_error_set(err, LK_EFORMAT, (int)i, pbuf,
                              "linkage '%s' needs either \"file\" or \"assembly\"", p->id);
            goto out;
        }
        if (file && !d) {
            rc = lk_error_set(err, LK_EINVAL, (int)i, pbuf,
                              "linkage '%s': give its \"assembly\" inline; files are read "
                              "only on the command line",
                              p->id);
            goto out;
        }
        if (file) {
            char fp[8192];
            const char *f = json_string_value(file);
            snprintf(fp, sizeof fp, "%s%s%s", f[0] == '/' ? "" : d, f[0] == '/' ? "" : "/", f);
            rc = lk_io_read_assembly_file(fp, &p->assembly, &sub);
            if (rc) {
                rc = lk_error_set(err, rc, (int)i, pbuf, "%s: %s%s%s", f, sub.path,
                                  sub.path[0] ? ": " : "", sub.text);
                goto out;
            }
        } else if ((rc = lk_io_assembly_from_json(as, &p->assembly, &sub))) {
            rc = lk_error_set(err, rc, (int)i, pbuf, "assembly: %s: %s", sub.path, sub.text);
            goto out;
        }
        const json_t *pl = json_object_get(lk, "placement");
        p->placement = (struct lk_placement){{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 1}};
        if (pl && (!json_is_object(pl) ||
                   (json_object_get(pl, "origin") &&
                    vec3(json_object_get(pl, "origin"), p->placement.origin)) ||
                   (json_object_get(pl, "x_axis") &&
                    vec3(json_object_get(pl, "x_axis"), p->placement.x_axis)) ||
                   (json_object_get(pl, "y_axis") &&
                    vec3(json_object_get(pl, "y_axis"), p->placement.y_axis)))) {
            rc = lk_error_set(err, LK_EFORMAT, (int)i, pbuf,
                              "placement: origin, x_axis and y_axis are arrays of 3 numbers");
            goto out;
        }
        if (orthonormalise(&p->placement)) {
            rc = lk_error_set(err, LK_EFORMAT, (int)i, pbuf,
                              "placement: x_axis and y_axis must span a plane");
            goto out;
        }
        const json_t *ratio = json_object_get(lk, "ratio"), *phase = json_object_get(lk, "phase");
        p->ratio = ratio ? (int)json_integer_value(ratio) : 1;
        if ((ratio && !json_is_integer(ratio)) || p->ratio == 0 || p->ratio > 100 ||
            p->ratio < -100) {
            rc = lk_error_set(err, LK_EFORMAT, (int)i, pbuf,
                              "ratio must be a non-zero integer from -100 to 100 (turns of this "
                              "linkage per input turn)");
            goto out;
        }
        p->phase = phase ? json_number_value(phase) : 0;
        if (phase && (!json_is_number(phase) || !isfinite(p->phase))) {
            rc = lk_error_set(err, LK_EFORMAT, (int)i, pbuf, "phase must be a number (radians)");
            goto out;
        }
        p->shift = (int)lround(p->phase * out->samples / (2 * M_PI));
    }
out:
    if (rc)
        lk_character_release(out);
    return rc;
}

static json_t *jv3(const double v[3])
{
    return json_pack("[fff]", v[0], v[1], v[2]);
}

json_t *lk_character_motion(const struct lk_character *c, struct lk_error *err)
{
    lk_error_clear(err);
    int N = c->samples, valid = 1;
    json_t *doc = json_object(), *links = json_array(), *markers = json_object();
    json_t *pins = json_object();
    if (!doc || !links || !markers || !pins)
        goto nomem;
    for (int i = 0; i < c->n; i++) {
        const struct lk_part_linkage *p = &c->linkages[i];
        struct lk_motion m;
        struct lk_sim_options opt = {.samples = N};
        struct lk_error sub;
        if (lk_simulate(&p->assembly, &opt, &m, &sub) != 0) {
            lk_error_set(err, sub.code, i, NULL, "linkage '%s': %s", p->id, sub.text);
            json_decref(doc);
            json_decref(links);
            json_decref(markers);
            json_decref(pins);
            return NULL;
        }
        valid &= m.valid;
        json_t *pl = json_pack("{s:o,s:o,s:o,s:o}", "origin", jv3(p->placement.origin),
                               "x_axis", jv3(p->placement.x_axis), "y_axis",
                               jv3(p->placement.y_axis), "normal", jv3(p->placement.normal));
        json_array_append_new(links, json_pack("{s:s,s:i,s:f,s:i,s:o,s:o}", "id", p->id,
                                               "ratio", p->ratio, "phase", p->phase, "shift",
                                               p->shift, "placement", pl, "motion",
                                               lk_io_motion_to_json(&p->assembly, &m)));
        /* 3D tracks at the input's samples, when the linkage went all the way round. */
        if (m.solved == N) {
            const struct lk_assembly *a = &p->assembly;
            for (int k = 0; k < a->n_markers + a->n_pins; k++) {
                int is_marker = k < a->n_markers;
                char key[300];
                snprintf(key, sizeof key, "%s/%s", p->id,
                         is_marker ? a->markers[k].id : a->pins[k - a->n_markers].id);
                json_t *track = json_array();
                for (int j = 0; j < N; j++) {
                    int s = (int)((((long)p->ratio * j + p->shift) % N + N) % N);
                    double w[2], x[3];
                    if (is_marker) {
                        const double *mk = m.markers + ((size_t)s * m.n_markers + k) * 2;
                        w[0] = mk[0];
                        w[1] = mk[1];
                    } else {
                        const struct lk_pin *pin = &a->pins[k - a->n_markers];
                        lk_world_point(m.states + ((size_t)s * m.n_comps + pin->a) * 3, pin->qa,
                                       w);
                    }
                    lk_placement_apply(&p->placement, w, x);
                    json_array_append_new(track, jv3(x));
                }
                json_object_set_new(is_marker ? markers : pins, key, track);
            }
        }
        lk_motion_release(&m);
    }
    json_object_set_new(doc, "format", json_string("linkage-character-motion"));
    json_object_set_new(doc, "version", json_integer(1));
    if (c->name)
        json_object_set_new(doc, "name", json_string(c->name));
    json_object_set_new(doc, "samples", json_integer(N));
    json_object_set_new(doc, "valid", json_boolean(valid));
    json_object_set_new(doc, "linkages", links);
    json_object_set_new(doc, "markers", markers);
    json_object_set_new(doc, "pins", pins);
    return doc;
nomem:
    json_decref(doc);
    json_decref(links);
    json_decref(markers);
    json_decref(pins);
    lk_error_set(err, LK_ENOMEM, -1, NULL, "out of memory");
    return NULL;
}
