/*
 * The linkage-assembly document (shared FORMAT.md, version 1) in and out of
 * struct lk_assembly, with jansson.
 *
 * Reading checks every field's type and shape and reports the first problem as a JSON
 * path and a sentence; the core's lk_assembly_check() then checks what depends on the
 * whole (unique ids, degrees of freedom). Fields the format does not define are kept, per
 * object, as JSON text in the `extra` strings, and written back after the known ones.
 */
#include <errno.h>
#include <stdarg.h>
#include <math.h>
#include <pthread.h>
#include <stdatomic.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "lk/io.h"

/* ---------------------------------------------------------------- out of memory */

static _Thread_local unsigned long json_failures;

/*
 * Spare blocks for jansson. jansson 2.14 does not survive every failed allocation: its
 * lexer ignores a failure to save a character of the token it reads (a small buffer that
 * grows to 32, then 64 bytes on long numbers) and then asserts that the character is
 * there (load.c, lex_unget_unsave), which aborts the process. So a small block that
 * malloc refuses comes from these spares, made with malloc beforehand and refilled once
 * malloc works again; the failure still counts, so the document is refused all the same.
 */
#define SPARES     16
#define SPARE_SIZE 64

static void *spares[SPARES];
static atomic_int n_spares;
static pthread_mutex_t spare_lock = PTHREAD_MUTEX_INITIALIZER;

static void refill(void)
{
    void *s = malloc(SPARE_SIZE);
    if (!s)
        return;
    pthread_mutex_lock(&spare_lock);
    if (atomic_load(&n_spares) < SPARES) {
        spares[atomic_load(&n_spares)] = s;
        atomic_fetch_add(&n_spares, 1);
        s = NULL;
    }
    pthread_mutex_unlock(&spare_lock);
    free(s);
}

static void *track_malloc(size_t n)
{
    void *p = malloc(n);
    if (p) {
        if (atomic_load_explicit(&n_spares, memory_order_relaxed) < SPARES)
            refill();
        return p;
    }
    json_failures++;
    if (n > SPARE_SIZE)
        return NULL;
    pthread_mutex_lock(&spare_lock);
    if (atomic_load(&n_spares) > 0) {
        atomic_fetch_sub(&n_spares, 1);
        p = spares[atomic_load(&n_spares)];
    }
    pthread_mutex_unlock(&spare_lock);
    return p;
}

void lk_io_track_json(void)
{
    for (int i = 0; i < SPARES; i++)
        refill();
    json_set_alloc_funcs(track_malloc, free);
}

unsigned long lk_io_json_failures(void)
{
    return json_failures;
}

/* ---------------------------------------------------------------- parsing */

int lk_io_json_depth(const char *text, size_t len, int cap, int *line, int *col)
{
    int depth = 0, max = 0, ln = 1, in_str = 0;
    size_t line_start = 0;
    for (size_t i = 0; i < len; i++) {
        char ch = text[i];
        if (ch == '\n') {
            ln++;
            line_start = i + 1;
        }
        if (in_str) {
            if (ch == '\\')
                i++;
            else if (ch == '"')
                in_str = 0;
            continue;
        }
        if (ch == '"') {
            in_str = 1;
        } else if (ch == '[' || ch == '{') {
            if (++depth > max && (max = depth) > cap) {
                if (line)
                    *line = ln;
                if (col)
                    *col = (int)(i - line_start) + 1;
                break;
            }
        } else if (ch == ']' || ch == '}') {
            depth--;
        }
    }
    return max;
}

json_t *lk_io_parse(const char *text, size_t len, struct lk_error *err)
{
    if (len > LK_IO_MAX_DOCUMENT) {
        lk_error_set(err, LK_ETOOBIG, -1, "$",
                     "document is %zu bytes, more than the limit of %u", len,
                     LK_IO_MAX_DOCUMENT);
        return NULL;
    }
    int line = 0, col = 0;
    if (lk_io_json_depth(text, len, LK_IO_MAX_DEPTH, &line, &col) > LK_IO_MAX_DEPTH) {
        lk_error_set(err, LK_EFORMAT, -1, "$",
                     "line %d, column %d: nesting deeper than %d levels", line, col,
                     LK_IO_MAX_DEPTH);
        return NULL;
    }
    size_t blank = 0;
    while (blank < len && (text[blank] == ' ' || text[blank] == '\n' ||
                           text[blank] == '\r' || text[blank] == '\t'))
        blank++;
    if (blank == len) {
        lk_error_set(err, LK_EFORMAT, -1, "$", "the document is empty");
        return NULL;
    }
    json_error_t je;
    unsigned long failures = json_failures;
    json_t *doc = json_loadb(text, len, JSON_REJECT_DUPLICATES, &je);
    if (json_failures != failures ||
        (!doc && json_error_code(&je) == json_error_out_of_memory)) {
        /* Not a syntax error; and a document made meanwhile may hold a number whose
         * digits jansson could not all keep. */
        json_decref(doc);
        lk_error_set(err, LK_ENOMEM, -1, "$", "out of memory");
        return NULL;
    }
    if (!doc) {
        const char *why = je.text;
        if (strstr(why, "JSON_ALLOW_NUL"))
            why = "\\u0000 (NUL) is not allowed in strings";
        lk_error_set(err, LK_EFORMAT, -1, "$", "line %d, column %d: %s", je.line, je.column,
                     why);
        return NULL;
    }
    return doc;
}

char *lk_io_slurp(const char *path, size_t max, size_t *len, struct lk_error *err)
{
    FILE *f = fopen(path, "rb");
    if (!f) {
        lk_error_set(err, LK_EINVAL, -1, NULL, "cannot open: %s", strerror(errno));
        return NULL;
    }
    size_t cap = 65536, n = 0;
    char *buf = malloc(cap + 1);
    while (buf) {
        size_t got = fread(buf + n, 1, cap - n, f);
        n += got;
        if (n > max) {
            lk_error_set(err, LK_ETOOBIG, -1, "$", "file is larger than the limit of %zu bytes",
                         max);
            free(buf);
            buf = NULL;
            break;
        }
        if (got == 0) {
            if (ferror(f)) {
                lk_error_set(err, LK_EINVAL, -1, NULL, "cannot read: %s", strerror(errno));
                free(buf);
                buf = NULL;
            }
            break;
        }
        if (n == cap) {
            char *nb = realloc(buf, 2 * cap + 1);
            if (!nb) {
                free(buf);
                buf = NULL;
                break;
            }
            buf = nb;
            cap *= 2;
        }
    }
    fclose(f);
    if (!buf) {
        if (err && !err->code)
            lk_error_set(err, LK_ENOMEM, -1, NULL, "out of memory");
        return NULL;
    }
    buf[n] = '\0';
    *len = n;
    return buf;
}

/* ---------------------------------------------------------------- reading helpers */

struct reader {
    struct lk_error *err;
    char path[96];
};

static int fail(struct reader *r, int code, const char *fmt, ...)
    __attribute__((format(printf, 3, 4)));

static int fail(struct reader *r, int code, const char *fmt, ...)
{
    char text[200];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(text, sizeof text, fmt, ap);
    va_end(ap);
    lk_error_set(r->err, code, -1, r->path, "%s", text);
    return code;
}

/* Set r->path to "<base>.<key>" or "<base>[<index>]". */
static void at_key(struct reader *r, const char *base, const char *key)
{
    snprintf(r->path, sizeof r->path, "%s.%s", base, key);
}

static void at_index(struct reader *r, const char *base, size_t i)
{
    snprintf(r->path, sizeof r->path, "%s[%zu]", base, i);
}

static const char *type_name(const json_t *v)
{
    switch (json_typeof(v)) {
    case JSON_OBJECT:
        return "an object";
    case JSON_ARRAY:
        return "an array";
    case JSON_STRING:
        return "a string";
    case JSON_INTEGER:
    case JSON_REAL:
        return "a number";
    case JSON_TRUE:
    case JSON_FALSE:
        return "a boolean";
    case JSON_NULL:
        return "null";
    }
    return "unknown";
}

static int get_number(struct reader *r, const json_t *v, double *out)
{
    if (!json_is_number(v))
        return fail(r, LK_EFORMAT, "expected a number, got %s", type_name(v));
    double d = json_number_value(v);
    if (!isfinite(d))
        return fail(r, LK_EFORMAT, "number is not finite");
    *out = d;
    return 0;
}

/* A fixed-length array of numbers at r->path. */
static int get_numbers(struct reader *r, const json_t *v, double *out, size_t n)
{
    if (!json_is_array(v))
        return fail(r, LK_EFORMAT, "expected an array of %zu numbers, got %s", n,
                    type_name(v));
    if (json_array_size(v) != n)
        return fail(r, LK_EFORMAT, "expected %zu numbers, got %zu", n, json_array_size(v));
    char base[96];
    snprintf(base, sizeof base, "%s", r->path);
    for (size_t i = 0; i < n; i++) {
        at_index(r, base, i);
        int rc = get_number(r, json_array_get(v, i), &out[i]);
        if (rc)
            return rc;
    }
    snprintf(r->path, sizeof r->path, "%s", base);
    return 0;
}

static int get_string(struct reader *r, const json_t *v, const char **out)
{
    if (!json_is_string(v))
        return fail(r, LK_EFORMAT, "expected a string, got %s", type_name(v));
    if (json_string_length(v) == 0)
        return fail(r, LK_EFORMAT, "must not be empty");
    if (json_string_length(v) > 200)
        return fail(r, LK_EFORMAT, "longer than 200 characters");
    *out = json_string_value(v);
    return 0;
}

static char *dupstr(const char *s)
{
    if (!s)
        return NULL;
    size_t n = strlen(s) + 1;
    char *d = malloc(n);
    if (d)
        memcpy(d, s, n);
    return d;
}

/*
 * Check that `obj` is an object and collect its keys not in `known` (NULL-terminated)
 * as JSON text into *extra (NULL when there are none).
 */
static int object_extras(struct reader *r, const json_t *obj, const char *const *known,
                         char **extra)
{
    *extra = NULL;
    if (!json_is_object(obj))
        return fail(r, LK_EFORMAT, "expected an object, got %s", type_name(obj));
    unsigned long failures = json_failures;
    json_t *rest = NULL;
    const char *key;
    json_t *val;
    json_object_foreach((json_t *)obj, key, val)
    {
        int is_known = 0;
        for (const char *const *k = known; *k; k++)
            if (strcmp(*k, key) == 0)
                is_known = 1;
        if (is_known)
            continue;
        if (!rest && !(rest = json_object()))
            return fail(r, LK_ENOMEM, "out of memory");
        json_object_set(rest, key, val);
    }
    if (rest) {
        *extra = json_dumps(rest, JSON_COMPACT | JSON_PRESERVE_ORDER);
        json_decref(rest);
    }
    if ((rest && !*extra) || json_failures != failures) {
        free(*extra); /* a member left out */
        *extra = NULL;
        return fail(r, LK_ENOMEM, "out of memory");
    }
    return 0;
}

/* Required member `key` of `obj`, with r->path set to it. */
static const json_t *member(struct reader *r, const json_t *obj, const char *base,
                            const char *key, int required, int *rc)
{
    at_key(r, base, key);
    const json_t *v = json_object_get(obj, key);
    if (!v && required)
        *rc = fail(r, LK_EFORMAT, "missing required field");
    return v;
}

static int resolve(struct reader *r, const struct lk_assembly *a, const json_t *v,
                   int (*find)(const struct lk_assembly *, const char *), const char *what,
                   int *out)
{
    const char *id;
    int rc = get_string(r, v, &id);
    if (rc)
        return rc;
    *out = find(a, id);
    if (*out < 0)
        return fail(r, LK_EFORMAT, "unknown %s '%s'", what, id);
    return 0;
}

/* ---------------------------------------------------------------- sections */

static const char *const DOC_KEYS[] = {"format", "version", "name",    "units",
                                       "samples", "components", "pins", "motors",
                                       "driver", "markers", "target", NULL};
static const char *const COMP_KEYS[] = {"id",      "state",   "role",     "fixed",
                                        "segment", "outline", "optimize", NULL};
static const char *const PIN_KEYS[] = {"id", "a", "qa", "b", "qb", NULL};
static const char *const MOTOR_KEYS[] = {"id", "pin", "angles", "speed", "offset", NULL};
static const char *const MARKER_KEYS[] = {"id", "component", "q", NULL};
static const char *const TARGET_KEYS[] = {"samples", "characteristic_length", "states",
                                          "markers", NULL};

static const char *const ROLE_NAMES[] = {"", "body", "bone", "driver", "link", "auxiliary"};

/*
 * One item of a section, `o` (an object; `base` its path, "$.pins[3]"): checked and added
 * to `a`. Returns the new item's index, or a negative code with r->path and the message
 * set. Members other than the section's known keys are the caller's (read_section()).
 */
static int read_component(struct reader *r, const json_t *o, const char *base,
                          struct lk_assembly *a)
{
    int rc = 0;
    const char *id;
    double st[3];
    const json_t *v;
    if ((v = member(r, o, base, "id", 1, &rc), rc) || (rc = get_string(r, v, &id)) ||
        (v = member(r, o, base, "state", 1, &rc), rc) || (rc = get_numbers(r, v, st, 3)))
        return rc;
    enum lk_role role = LK_ROLE_NONE;
    if ((v = member(r, o, base, "role", 0, &rc))) {
        const char *name;
        if ((rc = get_string(r, v, &name)))
            return rc;
        for (int k = 1; k <= LK_ROLE_AUXILIARY; k++)
            if (strcmp(name, ROLE_NAMES[k]) == 0)
                role = (enum lk_role)k;
        if (role == LK_ROLE_NONE)
            return fail(r, LK_EFORMAT,
                        "unknown role '%s' (expected body, bone, driver, link or "
                        "auxiliary)",
                        name);
    }
    int fixed = 0;
    if ((v = member(r, o, base, "fixed", 0, &rc))) {
        if (!json_is_boolean(v))
            return fail(r, LK_EFORMAT, "expected true or false, got %s", type_name(v));
        fixed = json_is_true(v);
    }
    int idx = lk_assembly_add_component(a, id, st, role, fixed);
    if (idx < 0)
        return fail(r, idx, "out of memory");
    struct lk_component *comp = &a->comps[idx];
    if ((v = member(r, o, base, "segment", 0, &rc))) {
        double seg[4];
        if (!json_is_array(v) || json_array_size(v) != 2 ||
            !json_is_array(json_array_get(v, 0)) || !json_is_array(json_array_get(v, 1)))
            return fail(r, LK_EFORMAT, "expected two points [[u0,v0],[u1,v1]]");
        at_index(r, base, 0);
        snprintf(r->path, sizeof r->path, "%s.segment[0]", base);
        if ((rc = get_numbers(r, json_array_get(v, 0), seg, 2)))
            return rc;
        snprintf(r->path, sizeof r->path, "%s.segment[1]", base);
        if ((rc = get_numbers(r, json_array_get(v, 1), seg + 2, 2)))
            return rc;
        comp->has_segment = 1;
        memcpy(comp->segment, seg, sizeof seg);
    }
    if ((v = member(r, o, base, "outline", 0, &rc))) {
        if (!json_is_array(v))
            return fail(r, LK_EFORMAT, "expected an array of points, got %s",
                        type_name(v));
        size_t n = json_array_size(v);
        if (n > LK_MAX_OUTLINE)
            return fail(r, LK_ETOOBIG, "%zu outline points, more than the limit of %d",
                        n, LK_MAX_OUTLINE);
        if (n > 0) {
            comp->outline = malloc(n * 2 * sizeof(double));
            if (!comp->outline)
                return fail(r, LK_ENOMEM, "out of memory");
            for (size_t k = 0; k < n; k++) {
                snprintf(r->path, sizeof r->path, "%s.outline[%zu]", base, k);
                if ((rc = get_numbers(r, json_array_get(v, k), comp->outline + 2 * k, 2)))
                    return rc;
            }
            comp->n_outline = (int)n;
        }
    }
    if ((v = member(r, o, base, "optimize", 0, &rc))) {
        if (!json_is_boolean(v))
            return fail(r, LK_EFORMAT, "expected true or false, got %s", type_name(v));
        comp->optimize = json_is_true(v);
    }
    if (lk_assembly_find_component(a, id) != idx) {
        at_key(r, base, "id");
        return fail(r, LK_EFORMAT, "duplicate component id '%s'", id);
    }
    return idx;
}

static int read_pin(struct reader *r, const json_t *o, const char *base,
                    struct lk_assembly *a)
{
    int rc = 0, ca, cb;
    const char *id;
    double qa[2], qb[2];
    const json_t *v;
    if ((v = member(r, o, base, "id", 1, &rc), rc) || (rc = get_string(r, v, &id)) ||
        (v = member(r, o, base, "a", 1, &rc), rc) ||
        (rc = resolve(r, a, v, lk_assembly_find_component, "component", &ca)) ||
        (v = member(r, o, base, "qa", 1, &rc), rc) || (rc = get_numbers(r, v, qa, 2)) ||
        (v = member(r, o, base, "b", 1, &rc), rc) ||
        (rc = resolve(r, a, v, lk_assembly_find_component, "component", &cb)) ||
        (v = member(r, o, base, "qb", 1, &rc), rc) || (rc = get_numbers(r, v, qb, 2)))
        return rc;
    if (ca == cb) {
        at_key(r, base, "b");
        return fail(r, LK_EFORMAT, "pin '%s' joins component '%s' to itself", id,
                    a->comps[ca].id);
    }
    if (lk_assembly_find_pin(a, id) >= 0) {
        at_key(r, base, "id");
        return fail(r, LK_EFORMAT, "duplicate pin id '%s'", id);
    }
    int idx = lk_assembly_add_pin(a, id, ca, qa, cb, qb);
    return idx < 0 ? fail(r, idx, "out of memory") : idx;
}

/* A joint motor's "angles": `samples` numbers into a new array (*out, caller frees). */
static int read_angles(struct reader *r, const json_t *angles, const char *base,
                       int samples, double **out)
{
    int rc;
    at_key(r, base, "angles");
    if (!json_is_array(angles))
        return fail(r, LK_EFORMAT, "expected an array of numbers, got %s",
                    type_name(angles));
    size_t n = json_array_size(angles);
    if (n != (size_t)samples)
        return fail(r, LK_EFORMAT, "%zu angle samples, but the document has samples = %d",
                    n, samples);
    double *vals = malloc((n + 1) * sizeof *vals);
    if (!vals)
        return fail(r, LK_ENOMEM, "out of memory");
    for (size_t k = 0; k < n; k++) {
        snprintf(r->path, sizeof r->path, "%s.angles[%zu]", base, k);
        if ((rc = get_number(r, json_array_get(angles, k), &vals[k]))) {
            free(vals);
            return rc;
        }
    }
    *out = vals;
    return 0;
}

static int read_motor(struct reader *r, const json_t *o, const char *base,
                      struct lk_assembly *a)
{
    int rc = 0, pin, idx;
    const char *id;
    const json_t *v;
    if ((v = member(r, o, base, "id", 1, &rc), rc) || (rc = get_string(r, v, &id)) ||
        (v = member(r, o, base, "pin", 1, &rc), rc) ||
        (rc = resolve(r, a, v, lk_assembly_find_pin, "pin", &pin)))
        return rc;
    if (lk_assembly_find_motor(a, id) >= 0) {
        at_key(r, base, "id");
        return fail(r, LK_EFORMAT, "duplicate motor id '%s'", id);
    }
    const json_t *angles = json_object_get(o, "angles");
    const json_t *speed = json_object_get(o, "speed");
    const json_t *offset = json_object_get(o, "offset");
    snprintf(r->path, sizeof r->path, "%s", base);
    if (angles && (speed || offset))
        return fail(r, LK_EFORMAT,
                    "a motor has either \"angles\" (joint motor) or \"speed\" (phase "
                    "driver), not both");
    if (angles) {
        double *vals = NULL;
        if ((rc = read_angles(r, angles, base, a->samples, &vals)))
            return rc;
        idx = lk_assembly_add_motor_angles(a, id, pin, vals, a->samples);
        free(vals);
    } else if (speed) {
        double sp, off = 0;
        at_key(r, base, "speed");
        if ((rc = get_number(r, speed, &sp)))
            return rc;
        at_key(r, base, "offset");
        if (offset && (rc = get_number(r, offset, &off)))
            return rc;
        idx = lk_assembly_add_motor_speed(a, id, pin, sp, off);
    } else {
        return fail(r, LK_EFORMAT,
                    "motor '%s' needs \"angles\" (joint motor) or \"speed\" (phase "
                    "driver)",
                    id);
    }
    return idx < 0 ? fail(r, idx, "out of memory") : idx;
}

static int read_marker(struct reader *r, const json_t *o, const char *base,
                       struct lk_assembly *a)
{
    int rc = 0, comp;
    const char *id;
    double q[2];
    const json_t *v;
    if ((v = member(r, o, base, "id", 1, &rc), rc) || (rc = get_string(r, v, &id)) ||
        (v = member(r, o, base, "component", 1, &rc), rc) ||
        (rc = resolve(r, a, v, lk_assembly_find_component, "component", &comp)) ||
        (v = member(r, o, base, "q", 1, &rc), rc) || (rc = get_numbers(r, v, q, 2)))
        return rc;
    if (lk_assembly_find_marker(a, id) >= 0) {
        at_key(r, base, "id");
        return fail(r, LK_EFORMAT, "duplicate marker id '%s'", id);
    }
    int idx = lk_assembly_add_marker(a, id, comp, q);
    return idx < 0 ? fail(r, idx, "out of memory") : idx;
}

static char **component_extra(struct lk_assembly *a, int i)
{
    return &a->comps[i].extra;
}

static char **pin_extra(struct lk_assembly *a, int i)
{
    return &a->pins[i].extra;
}

static char **motor_extra(struct lk_assembly *a, int i)
{
    return &a->motors[i].extra;
}

static char **marker_extra(struct lk_assembly *a, int i)
{
    return &a->markers[i].extra;
}

/* A section of the document: an array of objects under `key`. */
struct section {
    const char *key;
    int required, max; /* max: 0 for no limit */
    const char *const *known;
    int (*item)(struct reader *r, const json_t *o, const char *base, struct lk_assembly *a);
    char **(*extra)(struct lk_assembly *a, int i); /* where item i keeps its other members */
};

static const struct section SECTIONS[] = {
    {"components", 1, LK_MAX_COMPONENTS, COMP_KEYS, read_component, component_extra},
    {"pins", 0, 0, PIN_KEYS, read_pin, pin_extra},
    {"motors", 0, 0, MOTOR_KEYS, read_motor, motor_extra},
    {"markers", 0, 0, MARKER_KEYS, read_marker, marker_extra},
};

/* Every item of section `sec`, in order, with the members it does not know kept. */
static int read_section(struct reader *r, const json_t *doc, const struct section *sec,
                        struct lk_assembly *a)
{
    int rc = 0;
    const json_t *arr = member(r, doc, "$", sec->key, sec->required, &rc);
    if (rc || !arr)
        return rc;
    if (!json_is_array(arr))
        return fail(r, LK_EFORMAT, "expected an array, got %s", type_name(arr));
    if (sec->max && json_array_size(arr) > (size_t)sec->max)
        return fail(r, LK_ETOOBIG, "%zu %s, more than the limit of %d", json_array_size(arr),
                    sec->key, sec->max);
    size_t i;
    const json_t *o;
    json_array_foreach(arr, i, o)
    {
        char base[96], *extra;
        snprintf(base, sizeof base, "$.%s[%zu]", sec->key, i);
        snprintf(r->path, sizeof r->path, "%s", base);
        if ((rc = object_extras(r, o, sec->known, &extra)))
            return rc;
        int idx = sec->item(r, o, base, a);
        if (idx < 0) {
            free(extra);
            return idx;
        }
        *sec->extra(a, idx) = extra;
    }
    return 0;
}

/* Target tracks: an object of id -> array of `samples` arrays of `width` numbers. */
static int read_tracks(struct reader *r, const json_t *obj, const char *base, int samples,
                       int width, struct lk_track **out, int *n_out)
{
    if (!json_is_object(obj))
        return fail(r, LK_EFORMAT, "expected an object of tracks by id, got %s",
                    type_name(obj));
    size_t n = json_object_size(obj);
    *out = calloc(n + 1, sizeof **out);
    if (!*out)
        return fail(r, LK_ENOMEM, "out of memory");
    const char *key;
    json_t *val;
    json_object_foreach((json_t *)obj, key, val)
    {
        struct lk_track *t = &(*out)[*n_out];
        snprintf(r->path, sizeof r->path, "%s.%s", base, key);
        if (!json_is_array(val) || json_array_size(val) != (size_t)samples)
            return fail(r, LK_EFORMAT, "expected an array of %d samples", samples);
        t->id = dupstr(key);
        t->data = malloc((size_t)samples * width * sizeof(double));
        (*n_out)++;
        if (!t->id || !t->data)
            return fail(r, LK_ENOMEM, "out of memory");
        for (int j = 0; j < samples; j++) {
            snprintf(r->path, sizeof r->path, "%s.%s[%d]", base, key, j);
            int rc = get_numbers(r, json_array_get(val, (size_t)j), t->data + width * j,
                                 (size_t)width);
            if (rc)
                return rc;
        }
    }
    return 0;
}

static int read_target(struct reader *r, const json_t *doc, struct lk_assembly *a)
{
    int rc = 0;
    const json_t *t = member(r, doc, "$", "target", 0, &rc);
    if (!t)
        return 0;
    struct lk_target *tg = &a->target;
    a->has_target = 1;
    if ((rc = object_extras(r, t, TARGET_KEYS, &tg->extra)))
        return rc;
    const json_t *v = member(r, t, "$.target", "samples", 1, &rc);
    if (rc)
        return rc;
    if (!json_is_integer(v) || json_integer_value(v) < 8 ||
        json_integer_value(v) > LK_MAX_SAMPLES)
        return fail(r, LK_EFORMAT, "expected an integer from 8 to %d", LK_MAX_SAMPLES);
    tg->samples = (int)json_integer_value(v);
    v = member(r, t, "$.target", "characteristic_length", 1, &rc);
    if (rc || (rc = get_number(r, v, &tg->characteristic_length)))
        return rc;
    if (!(tg->characteristic_length > 0))
        return fail(r, LK_EFORMAT, "must be a positive length");
    if ((v = member(r, t, "$.target", "states", 0, &rc)) &&
        (rc = read_tracks(r, v, "$.target.states", tg->samples, 3, &tg->states,
                          &tg->n_states)))
        return rc;
    if ((v = member(r, t, "$.target", "markers", 0, &rc)) &&
        (rc = read_tracks(r, v, "$.target.markers", tg->samples, 2, &tg->markers,
                          &tg->n_markers)))
        return rc;
    return 0;
}

int lk_io_assembly_from_json(const json_t *doc, struct lk_assembly *a, struct lk_error *err)
{
    struct reader r = {.err = err, .path = "$"};
    int rc = 0;
    lk_error_clear(err);
    lk_assembly_init(a);
    if (!json_is_object(doc)) {
        fail(&r, LK_EFORMAT, "the document must be a JSON object, got %s", type_name(doc));
        return LK_EFORMAT;
    }
    if (json_object_size(doc) == 0) {
        fail(&r, LK_EFORMAT, "the document is an empty object");
        return LK_EFORMAT;
    }
    const json_t *v = member(&r, doc, "$", "format", 1, &rc);
    if (rc)
        goto out;
    if (!json_is_string(v) || strcmp(json_string_value(v), "linkage-assembly") != 0) {
        rc = fail(&r, LK_EFORMAT, "expected \"linkage-assembly\", got %s%s%s",
                  json_is_string(v) ? "\"" : "",
                  json_is_string(v) ? json_string_value(v) : type_name(v),
                  json_is_string(v) ? "\"" : "");
        goto out;
    }
    v = member(&r, doc, "$", "version", 1, &rc);
    if (rc)
        goto out;
    if (!json_is_integer(v) || json_integer_value(v) != 1) {
        rc = fail(&r, LK_EFORMAT, "unsupported version (this program reads version 1)");
        goto out;
    }
    if ((rc = object_extras(&r, doc, DOC_KEYS, &a->extra)))
        goto out;
    const char *s;
    if ((v = member(&r, doc, "$", "name", 0, &rc))) {
        if (!json_is_string(v)) {
            rc = fail(&r, LK_EFORMAT, "expected a string, got %s", type_name(v));
            goto out;
        }
        if (!(a->name = dupstr(json_string_value(v)))) {
            rc = fail(&r, LK_ENOMEM, "out of memory");
            goto out;
        }
    }
    if ((v = member(&r, doc, "$", "units", 0, &rc))) {
        if ((rc = get_string(&r, v, &s)))
            goto out;
        if (!(a->units = dupstr(s))) {
            rc = fail(&r, LK_ENOMEM, "out of memory");
            goto out;
        }
    }
    v = member(&r, doc, "$", "samples", 1, &rc);
    if (rc)
        goto out;
    if (!json_is_integer(v) || json_integer_value(v) < 8 ||
        json_integer_value(v) > LK_MAX_SAMPLES) {
        if (json_is_integer(v))
            rc = fail(&r, LK_EFORMAT, "expected an integer from 8 to %d, got %lld",
                      LK_MAX_SAMPLES, (long long)json_integer_value(v));
        else
            rc = fail(&r, LK_EFORMAT, "expected an integer from 8 to %d, got %s",
                      LK_MAX_SAMPLES, type_name(v));
        goto out;
    }
    a->samples = (int)json_integer_value(v);
    for (size_t k = 0; k < sizeof SECTIONS / sizeof SECTIONS[0]; k++)
        if ((rc = read_section(&r, doc, &SECTIONS[k], a)))
            goto out;
    v = member(&r, doc, "$", "driver", 1, &rc);
    if (rc || (rc = resolve(&r, a, v, lk_assembly_find_motor, "motor", &a->driver)))
        goto out;
    if ((rc = read_target(&r, doc, a)))
        goto out;
    rc = lk_assembly_check(a, err);
out:
    if (rc)
        lk_assembly_release(a);
    return rc;
}

int lk_io_read_assembly(const char *text, size_t len, struct lk_assembly *out,
                        struct lk_error *err)
{
    lk_error_clear(err);
    lk_assembly_init(out);
    json_t *doc = lk_io_parse(text, len, err);
    if (!doc)
        return err ? err->code : LK_EFORMAT;
    int rc = lk_io_assembly_from_json(doc, out, err);
    json_decref(doc);
    return rc;
}

int lk_io_read_assembly_file(const char *path, struct lk_assembly *out, struct lk_error *err)
{
    size_t len;
    lk_error_clear(err);
    lk_assembly_init(out);
    char *text = lk_io_slurp(path, LK_IO_MAX_DOCUMENT, &len, err);
    if (!text)
        return err ? err->code : LK_EINVAL;
    int rc = lk_io_read_assembly(text, len, out, err);
    free(text);
    return rc;
}

/* ---------------------------------------------------------------- writing */

/* A JSON number, or null for a value JSON cannot hold. */
static json_t *jnum(double x)
{
    return isfinite(x) ? json_real(x) : json_null();
}

static json_t *jnums(const double *v, size_t n)
{
    json_t *arr = json_array();
    for (size_t i = 0; arr && i < n; i++)
        json_array_append_new(arr, jnum(v[i]));
    return arr;
}

/* Add the fields of the JSON object text `extra` to `obj` (keys already set win). */
static void merge_extra(json_t *obj, const char *extra)
{
    if (!extra || !obj)
        return;
    json_t *x = json_loads(extra, JSON_DECODE_ANY, NULL);
    if (json_is_object(x)) {
        const char *key;
        json_t *val;
        json_object_foreach(x, key, val)
        {
            if (!json_object_get(obj, key))
                json_object_set(obj, key, val);
        }
    }
    json_decref(x);
}

static json_t *tracks_json(const struct lk_track *t, int n, int samples, int width)
{
    json_t *obj = json_object();
    for (int i = 0; obj && i < n; i++) {
        json_t *arr = json_array();
        for (int j = 0; arr && j < samples; j++)
            json_array_append_new(arr, jnums(t[i].data + (size_t)width * j, (size_t)width));
        json_object_set_new(obj, t[i].id, arr);
    }
    return obj;
}

static json_t *component_json(const struct lk_assembly *a, int i)
{
    const struct lk_component *c = &a->comps[i];
    json_t *o = json_object();
    json_object_set_new(o, "id", json_string(c->id));
    json_object_set_new(o, "state", jnums(c->state, 3));
    if (c->role != LK_ROLE_NONE)
        json_object_set_new(o, "role", json_string(ROLE_NAMES[c->role]));
    if (c->fixed)
        json_object_set_new(o, "fixed", json_true());
    if (c->has_segment) {
        json_t *seg = json_array();
        json_array_append_new(seg, jnums(c->segment[0], 2));
        json_array_append_new(seg, jnums(c->segment[1], 2));
        json_object_set_new(o, "segment", seg);
    }
    if (c->n_outline > 0) {
        json_t *ol = json_array();
        for (int k = 0; k < c->n_outline; k++)
            json_array_append_new(ol, jnums(c->outline + 2 * k, 2));
        json_object_set_new(o, "outline", ol);
    }
    if (!c->optimize)
        json_object_set_new(o, "optimize", json_false());
    merge_extra(o, c->extra);
    return o;
}

static json_t *pin_json(const struct lk_assembly *a, int i)
{
    const struct lk_pin *p = &a->pins[i];
    json_t *o = json_pack("{s:s, s:s, s:o, s:s, s:o}", "id", p->id, "a", a->comps[p->a].id,
                          "qa", jnums(p->qa, 2), "b", a->comps[p->b].id, "qb",
                          jnums(p->qb, 2));
    merge_extra(o, p->extra);
    return o;
}

static json_t *motor_json(const struct lk_assembly *a, int i)
{
    const struct lk_motor *m = &a->motors[i];
    json_t *o = json_object();
    json_object_set_new(o, "id", json_string(m->id));
    json_object_set_new(o, "pin", json_string(a->pins[m->pin].id));
    if (m->kind == LK_MOTOR_ANGLES) {
        json_object_set_new(o, "angles", jnums(m->angles, (size_t)m->n_angles));
    } else {
        json_object_set_new(o, "speed", jnum(m->speed));
        json_object_set_new(o, "offset", jnum(m->offset));
    }
    merge_extra(o, m->extra);
    return o;
}

static json_t *marker_json(const struct lk_assembly *a, int i)
{
    const struct lk_marker *mk = &a->markers[i];
    json_t *o = json_pack("{s:s, s:s, s:o}", "id", mk->id, "component",
                          a->comps[mk->component].id, "q", jnums(mk->q, 2));
    merge_extra(o, mk->extra);
    return o;
}

/* Member `key` of `doc`: the array of item(a, i) for i < n. */
static void write_section(json_t *doc, const char *key, const struct lk_assembly *a, int n,
                          json_t *(*item)(const struct lk_assembly *a, int i))
{
    json_t *arr = json_array();
    for (int i = 0; arr && i < n; i++)
        json_array_append_new(arr, item(a, i));
    json_object_set_new(doc, key, arr);
}

/* A new document {"format": `format`, "version": 1}, or NULL. */
static json_t *new_document(const char *format)
{
    return json_pack("{s:s, s:i}", "format", format, "version", 1);
}

/* `doc`, or NULL (`doc` freed) when a value was left out of it: jansson failed to
 * allocate since the count was `failures`. */
static json_t *whole(json_t *doc, unsigned long failures)
{
    if (json_failures == failures)
        return doc;
    json_decref(doc);
    return NULL;
}

json_t *lk_io_assembly_to_json(const struct lk_assembly *a)
{
    unsigned long failures = json_failures;
    json_t *doc = new_document("linkage-assembly");
    if (!doc)
        return NULL;
    if (a->name)
        json_object_set_new(doc, "name", json_string(a->name));
    if (a->units)
        json_object_set_new(doc, "units", json_string(a->units));
    json_object_set_new(doc, "samples", json_integer(a->samples));
    write_section(doc, "components", a, a->n_comps, component_json);
    write_section(doc, "pins", a, a->n_pins, pin_json);
    write_section(doc, "motors", a, a->n_motors, motor_json);
    if (a->driver >= 0 && a->driver < a->n_motors)
        json_object_set_new(doc, "driver", json_string(a->motors[a->driver].id));
    write_section(doc, "markers", a, a->n_markers, marker_json);
    if (a->has_target) {
        const struct lk_target *t = &a->target;
        json_t *o = json_object();
        json_object_set_new(o, "samples", json_integer(t->samples));
        json_object_set_new(o, "characteristic_length", jnum(t->characteristic_length));
        if (t->n_states > 0)
            json_object_set_new(o, "states",
                                tracks_json(t->states, t->n_states, t->samples, 3));
        if (t->n_markers > 0)
            json_object_set_new(o, "markers",
                                tracks_json(t->markers, t->n_markers, t->samples, 2));
        merge_extra(o, t->extra);
        json_object_set_new(doc, "target", o);
    }
    merge_extra(doc, a->extra);
    return whole(doc, failures);
}

char *lk_io_write_assembly(const struct lk_assembly *a)
{
    json_t *doc = lk_io_assembly_to_json(a);
    if (!doc)
        return NULL;
    unsigned long failures = json_failures;
    char *text = json_dumps(doc, JSON_INDENT(2) | JSON_PRESERVE_ORDER | JSON_REAL_PRECISION(17));
    json_decref(doc);
    if (text && json_failures != failures) {
        free(text); /* jansson leaves out a key it runs out of memory for */
        return NULL;
    }
    if (!text)
        return NULL;
    size_t n = strlen(text);
    char *out = realloc(text, n + 2);
    if (!out) {
        free(text);
        return NULL;
    }
    out[n] = '\n';
    out[n + 1] = '\0';
    return out;
}

/* ---------------------------------------------------------------- motion */

json_t *lk_io_motion_to_json(const struct lk_assembly *a, const struct lk_motion *m)
{
    unsigned long failures = json_failures;
    json_t *doc = new_document("linkage-motion");
    if (!doc)
        return NULL;
    json_object_set_new(doc, "samples", json_integer(m->samples));
    json_object_set_new(doc, "solved", json_integer(m->solved));
    json_object_set_new(doc, "characteristic_length", jnum(m->characteristic_length));
    json_object_set_new(doc, "valid", json_boolean(m->valid));
    json_object_set_new(doc, "closure", jnum(m->closure));
    json_t *ev = json_array();
    for (int i = 0; ev && i < m->n_events; i++) {
        json_t *o = json_object();
        json_object_set_new(o, "sample", json_integer(m->events[i].sample));
        json_object_set_new(o, "kind", json_string(lk_event_name(m->events[i].kind)));
        json_object_set_new(o, "t", jnum(m->events[i].t));
        json_object_set_new(o, "detail", json_string(m->events[i].detail));
        json_array_append_new(ev, o);
    }
    json_object_set_new(doc, "events", ev);
    json_t *states = json_object();
    for (int i = 0; states && i < a->n_comps; i++) {
        json_t *arr = json_array();
        for (int j = 0; arr && j < m->solved; j++)
            json_array_append_new(arr, jnums(m->states + ((size_t)j * m->n_comps + i) * 3, 3));
        json_object_set_new(states, a->comps[i].id, arr);
    }
    json_object_set_new(doc, "states", states);
    json_t *markers = json_object();
    for (int k = 0; markers && k < a->n_markers; k++) {
        json_t *arr = json_array();
        for (int j = 0; arr && j < m->solved; j++)
            json_array_append_new(arr,
                                  jnums(m->markers + ((size_t)j * m->n_markers + k) * 2, 2));
        json_object_set_new(markers, a->markers[k].id, arr);
    }
    json_object_set_new(doc, "markers", markers);
    json_object_set_new(doc, "sigma_min", jnums(m->sigma_min, (size_t)m->solved));
    json_object_set_new(doc, "residual", jnums(m->residual, (size_t)m->solved));
    return whole(doc, failures);
}
