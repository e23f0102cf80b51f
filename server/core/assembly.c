/*
 * The assembly data structure: building, copying, releasing, looking up by id, the
 * structural check FORMAT.md requires, the characteristic length, and motor curves
 * (periodic Catmull-Rom through a joint motor's samples).
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "core/internal.h"
#include "lk/assembly.h"

/* ---------------------------------------------------------------- small helpers */

char *lk__strdup(const char *s, int *fail)
{
    if (!s)
        return NULL;
    size_t n = strlen(s) + 1;
    char *d = malloc(n);
    if (!d) {
        *fail = 1;
        return NULL;
    }
    memcpy(d, s, n);
    return d;
}

int lk__grow(void **arr, int *cap, int need, size_t size)
{
    if (need <= *cap)
        return 0;
    int n = *cap ? *cap : 4;
    while (n < need)
        n *= 2;
    void *p = realloc(*arr, (size_t)n * size);
    if (!p)
        return LK_ENOMEM;
    *arr = p;
    *cap = n;
    return 0;
}

double lk__wrap(double a)
{
    a = fmod(a, 2 * M_PI);
    if (a > M_PI)
        a -= 2 * M_PI;
    else if (a <= -M_PI)
        a += 2 * M_PI;
    return a;
}

int lk__fixed_count(const struct lk_assembly *a)
{
    int n = 0;
    for (int i = 0; i < a->n_comps; i++)
        n += a->comps[i].fixed != 0;
    return n;
}

void lk_world_point(const double s[3], const double q[2], double out[2])
{
    double c = cos(s[0]), sn = sin(s[0]);
    out[0] = c * q[0] - sn * q[1] + s[1];
    out[1] = sn * q[0] + c * q[1] + s[2];
}

/* ---------------------------------------------------------------- life cycle */

void lk_assembly_init(struct lk_assembly *a)
{
    memset(a, 0, sizeof *a);
    a->driver = -1;
}

static void release_tracks(struct lk_track *t, int n)
{
    for (int i = 0; i < n; i++) {
        free(t[i].id);
        free(t[i].data);
    }
    free(t);
}

void lk_target_release(struct lk_target *t)
{
    release_tracks(t->states, t->n_states);
    release_tracks(t->markers, t->n_markers);
    free(t->extra);
    memset(t, 0, sizeof *t);
}

void lk_assembly_release(struct lk_assembly *a)
{
    for (int i = 0; i < a->n_comps; i++) {
        free(a->comps[i].id);
        free(a->comps[i].outline);
        free(a->comps[i].extra);
    }
    for (int i = 0; i < a->n_pins; i++) {
        free(a->pins[i].id);
        free(a->pins[i].extra);
    }
    for (int i = 0; i < a->n_motors; i++) {
        free(a->motors[i].id);
        free(a->motors[i].angles);
        free(a->motors[i].extra);
    }
    for (int i = 0; i < a->n_markers; i++) {
        free(a->markers[i].id);
        free(a->markers[i].extra);
    }
    free(a->comps);
    free(a->pins);
    free(a->motors);
    free(a->markers);
    free(a->name);
    free(a->units);
    free(a->extra);
    lk_target_release(&a->target);
    lk_assembly_init(a);
}

static double *dup_doubles(const double *src, size_t n, int *fail)
{
    if (!src || n == 0)
        return NULL;
    double *d = malloc(n * sizeof *d);
    if (!d) {
        *fail = 1;
        return NULL;
    }
    memcpy(d, src, n * sizeof *d);
    return d;
}

static struct lk_track *dup_tracks(const struct lk_track *src, int n, size_t len, int *fail)
{
    if (n == 0)
        return NULL;
    struct lk_track *d = calloc((size_t)n, sizeof *d);
    if (!d) {
        *fail = 1;
        return NULL;
    }
    for (int i = 0; i < n; i++) {
        d[i].id = lk__strdup(src[i].id, fail);
        d[i].data = dup_doubles(src[i].data, len, fail);
    }
    return d;
}

int lk_assembly_copy(struct lk_assembly *dst, const struct lk_assembly *src)
{
    int fail = 0;
    lk_assembly_init(dst);
    dst->name = lk__strdup(src->name, &fail);
    dst->units = lk__strdup(src->units, &fail);
    dst->extra = lk__strdup(src->extra, &fail);
    dst->samples = src->samples;
    dst->driver = src->driver;
    dst->has_target = src->has_target;
    if (src->n_comps && !(dst->comps = calloc((size_t)src->n_comps, sizeof *dst->comps)))
        fail = 1;
    if (src->n_pins && !(dst->pins = calloc((size_t)src->n_pins, sizeof *dst->pins)))
        fail = 1;
    if (src->n_motors && !(dst->motors = calloc((size_t)src->n_motors, sizeof *dst->motors)))
        fail = 1;
    if (src->n_markers &&
        !(dst->markers = calloc((size_t)src->n_markers, sizeof *dst->markers)))
        fail = 1;
    if (fail) {
        lk_assembly_release(dst);
        return LK_ENOMEM;
    }
    dst->n_comps = src->n_comps;
    dst->n_pins = src->n_pins;
    dst->n_motors = src->n_motors;
    dst->n_markers = src->n_markers;
    for (int i = 0; i < src->n_comps; i++) {
        struct lk_component *d = &dst->comps[i];
        *d = src->comps[i];
        d->id = lk__strdup(src->comps[i].id, &fail);
        d->extra = lk__strdup(src->comps[i].extra, &fail);
        d->outline = dup_doubles(src->comps[i].outline, 2 * (size_t)d->n_outline, &fail);
    }
    for (int i = 0; i < src->n_pins; i++) {
        dst->pins[i] = src->pins[i];
        dst->pins[i].id = lk__strdup(src->pins[i].id, &fail);
        dst->pins[i].extra = lk__strdup(src->pins[i].extra, &fail);
    }
    for (int i = 0; i < src->n_motors; i++) {
        struct lk_motor *d = &dst->motors[i];
        *d = src->motors[i];
        d->id = lk__strdup(src->motors[i].id, &fail);
        d->extra = lk__strdup(src->motors[i].extra, &fail);
        d->angles = dup_doubles(src->motors[i].angles, (size_t)d->n_angles, &fail);
    }
    for (int i = 0; i < src->n_markers; i++) {
        dst->markers[i] = src->markers[i];
        dst->markers[i].id = lk__strdup(src->markers[i].id, &fail);
        dst->markers[i].extra = lk__strdup(src->markers[i].extra, &fail);
    }
    if (lk_target_copy(&dst->target, &src->target))
        fail = 1;
    if (fail) {
        lk_assembly_release(dst);
        return LK_ENOMEM;
    }
    return 0;
}

int lk_target_copy(struct lk_target *dst, const struct lk_target *src)
{
    int fail = 0;
    memset(dst, 0, sizeof *dst);
    dst->samples = src->samples;
    dst->characteristic_length = src->characteristic_length;
    dst->extra = lk__strdup(src->extra, &fail);
    dst->states = dup_tracks(src->states, src->n_states, 3 * (size_t)src->samples, &fail);
    dst->n_states = dst->states ? src->n_states : 0;
    dst->markers = dup_tracks(src->markers, src->n_markers, 2 * (size_t)src->samples, &fail);
    dst->n_markers = dst->markers ? src->n_markers : 0;
    if (fail) {
        lk_target_release(dst);
        return LK_ENOMEM;
    }
    return 0;
}

/* ---------------------------------------------------------------- building */

/*
 * Room for one more item. Arrays hold exactly their count (copies allocate no more), so
 * each append reallocates; assemblies are small and built once.
 */
static int grow(void **arr, int n, size_t size)
{
    void *p = realloc(*arr, (size_t)(n + 1) * size);
    if (!p)
        return LK_ENOMEM;
    *arr = p;
    return 0;
}

/*
 * Item `n` of the array *arr of `size`-byte items whose first member is `char *id`:
 * zeroed, with a copy of `id`. NULL when out of memory; raising the count is the
 * caller's.
 */
static void *append(void **arr, int n, size_t size, const char *id)
{
    int fail = 0;
    if (grow(arr, n, size))
        return NULL;
    char *item = (char *)*arr + (size_t)n * size;
    memset(item, 0, size);
    *(char **)item = lk__strdup(id, &fail);
    return fail ? NULL : item;
}

int lk_assembly_add_component(struct lk_assembly *a, const char *id, const double state[3],
                              enum lk_role role, int fixed)
{
    struct lk_component *c = append((void **)&a->comps, a->n_comps, sizeof *c, id);
    if (!c)
        return LK_ENOMEM;
    memcpy(c->state, state, sizeof c->state);
    c->role = role;
    c->fixed = fixed;
    c->optimize = 1;
    return a->n_comps++;
}

int lk_assembly_add_pin(struct lk_assembly *a, const char *id, int ca, const double qa[2],
                        int cb, const double qb[2])
{
    if (ca < 0 || ca >= a->n_comps || cb < 0 || cb >= a->n_comps)
        return LK_EINVAL;
    struct lk_pin *p = append((void **)&a->pins, a->n_pins, sizeof *p, id);
    if (!p)
        return LK_ENOMEM;
    p->a = ca;
    p->b = cb;
    memcpy(p->qa, qa, sizeof p->qa);
    memcpy(p->qb, qb, sizeof p->qb);
    return a->n_pins++;
}

static struct lk_motor *new_motor(struct lk_assembly *a, const char *id, int pin)
{
    if (pin < 0 || pin >= a->n_pins)
        return NULL;
    struct lk_motor *m = append((void **)&a->motors, a->n_motors, sizeof *m, id);
    if (!m)
        return NULL;
    m->pin = pin;
    return m;
}

int lk_assembly_add_motor_angles(struct lk_assembly *a, const char *id, int pin,
                                 const double *angles, int n)
{
    if (pin < 0 || pin >= a->n_pins || n <= 0)
        return LK_EINVAL;
    double *copy = malloc((size_t)n * sizeof *copy);
    if (!copy)
        return LK_ENOMEM;
    memcpy(copy, angles, (size_t)n * sizeof *copy);
    struct lk_motor *m = new_motor(a, id, pin);
    if (!m) {
        free(copy);
        return LK_ENOMEM;
    }
    m->kind = LK_MOTOR_ANGLES;
    m->angles = copy;
    m->n_angles = n;
    return a->n_motors++;
}

int lk_assembly_add_motor_speed(struct lk_assembly *a, const char *id, int pin, double speed,
                                double offset)
{
    if (pin < 0 || pin >= a->n_pins)
        return LK_EINVAL;
    struct lk_motor *m = new_motor(a, id, pin);
    if (!m)
        return LK_ENOMEM;
    m->kind = LK_MOTOR_SPEED;
    m->speed = speed;
    m->offset = offset;
    return a->n_motors++;
}

int lk_assembly_add_marker(struct lk_assembly *a, const char *id, int comp, const double q[2])
{
    if (comp < 0 || comp >= a->n_comps)
        return LK_EINVAL;
    struct lk_marker *mk = append((void **)&a->markers, a->n_markers, sizeof *mk, id);
    if (!mk)
        return LK_ENOMEM;
    mk->component = comp;
    memcpy(mk->q, q, sizeof mk->q);
    return a->n_markers++;
}

int lk_assembly_remove_motor(struct lk_assembly *a, int m)
{
    if (m < 0 || m >= a->n_motors)
        return LK_EINVAL;
    free(a->motors[m].id);
    free(a->motors[m].angles);
    free(a->motors[m].extra);
    memmove(&a->motors[m], &a->motors[m + 1],
            (size_t)(a->n_motors - m - 1) * sizeof *a->motors);
    a->n_motors--;
    if (a->driver == m)
        a->driver = -1;
    else if (a->driver > m)
        a->driver--;
    return 0;
}

/* ---------------------------------------------------------------- lookup */

#define FIND(arr, n)                                                                    \
    do {                                                                                \
        if (!id)                                                                        \
            return -1;                                                                  \
        for (int i = 0; i < (n); i++)                                                   \
            if ((arr)[i].id && strcmp((arr)[i].id, id) == 0)                            \
                return i;                                                               \
        return -1;                                                                      \
    } while (0)

int lk_assembly_find_component(const struct lk_assembly *a, const char *id)
{
    FIND(a->comps, a->n_comps);
}

int lk_assembly_find_pin(const struct lk_assembly *a, const char *id)
{
    FIND(a->pins, a->n_pins);
}

int lk_assembly_find_motor(const struct lk_assembly *a, const char *id)
{
    FIND(a->motors, a->n_motors);
}

int lk_assembly_find_marker(const struct lk_assembly *a, const char *id)
{
    FIND(a->markers, a->n_markers);
}

static const struct lk_track *find_track(const struct lk_track *t, int n, const char *id)
{
    for (int i = 0; i < n; i++)
        if (strcmp(t[i].id, id) == 0)
            return &t[i];
    return NULL;
}

const struct lk_track *lk_target_state(const struct lk_target *t, const char *id)
{
    return find_track(t->states, t->n_states, id);
}

const struct lk_track *lk_target_marker(const struct lk_target *t, const char *id)
{
    return find_track(t->markers, t->n_markers, id);
}

int lk_assembly_unique_id(const struct lk_assembly *a, const char *base, char *buf, size_t n)
{
    for (int k = 1; k < 100000; k++) {
        int w = k == 1 ? snprintf(buf, n, "%s", base) : snprintf(buf, n, "%s-%d", base, k);
        if (w < 0 || (size_t)w >= n)
            return LK_ERANGE;
        if (lk_assembly_find_component(a, buf) < 0 && lk_assembly_find_pin(a, buf) < 0 &&
            lk_assembly_find_motor(a, buf) < 0)
            return 0;
    }
    return LK_ERANGE;
}

/* ---------------------------------------------------------------- checks */

int lk_assembly_equations(const struct lk_assembly *a)
{
    return 2 * a->n_pins + a->n_motors + 3 * lk__fixed_count(a);
}

static int finite_all(const double *v, size_t n)
{
    for (size_t i = 0; i < n; i++)
        if (!isfinite(v[i]))
            return 0;
    return 1;
}

#define DUP_CHECK(arr, n, kind)                                                         \
    for (int i = 0; i < (n); i++)                                                       \
        for (int j = 0; j < i; j++)                                                     \
            if (strcmp((arr)[i].id, (arr)[j].id) == 0) {                                \
                snprintf(path, sizeof path, "$." kind "[%d].id", i);                    \
                return lk_error_set(err, LK_EFORMAT, i, path,                           \
                                    "duplicate " kind " id '%s' (also " kind "[%d])",   \
                                    (arr)[i].id, j);                                    \
            }

int lk_assembly_check(const struct lk_assembly *a, struct lk_error *err)
{
    char path[96];
    if (a->samples < 8 || a->samples > LK_MAX_SAMPLES)
        return lk_error_set(err, LK_EFORMAT, -1, "$.samples",
                            "samples must be an integer from 8 to %d, got %d", LK_MAX_SAMPLES,
                            a->samples);
    if (a->n_comps == 0)
        return lk_error_set(err, LK_EFORMAT, -1, "$.components",
                            "an assembly needs at least one component");
    if (a->n_comps > LK_MAX_COMPONENTS)
        return lk_error_set(err, LK_ETOOBIG, -1, "$.components",
                            "%d components, more than the limit of %d", a->n_comps,
                            LK_MAX_COMPONENTS);
    DUP_CHECK(a->comps, a->n_comps, "components");
    DUP_CHECK(a->pins, a->n_pins, "pins");
    DUP_CHECK(a->motors, a->n_motors, "motors");
    DUP_CHECK(a->markers, a->n_markers, "markers");
    for (int i = 0; i < a->n_comps; i++) {
        const struct lk_component *c = &a->comps[i];
        if (!finite_all(c->state, 3)) {
            snprintf(path, sizeof path, "$.components[%d].state", i);
            return lk_error_set(err, LK_EFORMAT, i, path, "state of '%s' is not finite",
                                c->id);
        }
    }
    for (int i = 0; i < a->n_pins; i++) {
        const struct lk_pin *p = &a->pins[i];
        if (p->a < 0 || p->a >= a->n_comps || p->b < 0 || p->b >= a->n_comps) {
            snprintf(path, sizeof path, "$.pins[%d]", i);
            return lk_error_set(err, LK_EFORMAT, i, path, "pin '%s' names no component",
                                p->id);
        }
        if (p->a == p->b) {
            snprintf(path, sizeof path, "$.pins[%d].b", i);
            return lk_error_set(err, LK_EFORMAT, i, path,
                                "pin '%s' joins component '%s' to itself", p->id,
                                a->comps[p->a].id);
        }
        if (!finite_all(p->qa, 2) || !finite_all(p->qb, 2)) {
            snprintf(path, sizeof path, "$.pins[%d]", i);
            return lk_error_set(err, LK_EFORMAT, i, path, "pin '%s' has a non-finite point",
                                p->id);
        }
    }
    for (int i = 0; i < a->n_motors; i++) {
        const struct lk_motor *m = &a->motors[i];
        if (m->pin < 0 || m->pin >= a->n_pins) {
            snprintf(path, sizeof path, "$.motors[%d].pin", i);
            return lk_error_set(err, LK_EFORMAT, i, path, "motor '%s' names no pin", m->id);
        }
        for (int j = 0; j < i; j++)
            if (a->motors[j].pin == m->pin) {
                snprintf(path, sizeof path, "$.motors[%d].pin", i);
                return lk_error_set(err, LK_EFORMAT, i, path,
                                    "motor '%s' drives pin '%s', which motor '%s' already "
                                    "drives",
                                    m->id, a->pins[m->pin].id, a->motors[j].id);
            }
        if (m->kind == LK_MOTOR_ANGLES) {
            if (m->n_angles != a->samples) {
                snprintf(path, sizeof path, "$.motors[%d].angles", i);
                return lk_error_set(err, LK_EFORMAT, i, path,
                                    "motor '%s' has %d angle samples, the document has "
                                    "samples = %d",
                                    m->id, m->n_angles, a->samples);
            }
            for (int k = 0; k < m->n_angles; k++)
                if (!isfinite(m->angles[k])) {
                    snprintf(path, sizeof path, "$.motors[%d].angles[%d]", i, k);
                    return lk_error_set(err, LK_EFORMAT, i, path, "angle is not finite");
                }
        } else if (!isfinite(m->speed) || !isfinite(m->offset)) {
            snprintf(path, sizeof path, "$.motors[%d]", i);
            return lk_error_set(err, LK_EFORMAT, i, path,
                                "motor '%s' has a non-finite speed or offset", m->id);
        }
    }
    if (a->driver < 0 || a->driver >= a->n_motors)
        return lk_error_set(err, LK_EFORMAT, -1, "$.driver",
                            "the document names no phase driver motor");
    if (a->motors[a->driver].kind != LK_MOTOR_SPEED) {
        return lk_error_set(err, LK_EFORMAT, -1, "$.driver",
                            "driver '%s' is a joint motor; the phase driver needs a speed",
                            a->motors[a->driver].id);
    }
    if (a->motors[a->driver].speed == 0)
        return lk_error_set(err, LK_EFORMAT, -1, "$.driver",
                            "driver '%s' has speed 0; it must turn",
                            a->motors[a->driver].id);
    for (int i = 0; i < a->n_markers; i++) {
        const struct lk_marker *mk = &a->markers[i];
        if (mk->component < 0 || mk->component >= a->n_comps) {
            snprintf(path, sizeof path, "$.markers[%d].component", i);
            return lk_error_set(err, LK_EFORMAT, i, path, "marker '%s' names no component",
                                mk->id);
        }
        if (!finite_all(mk->q, 2)) {
            snprintf(path, sizeof path, "$.markers[%d].q", i);
            return lk_error_set(err, LK_EFORMAT, i, path, "marker point is not finite");
        }
    }
    int fixed = lk__fixed_count(a);
    int eq = lk_assembly_equations(a);
    if (eq != 3 * a->n_comps)
        return lk_error_set(err, LK_EDOF, -1, "$",
                            "degrees of freedom do not balance: 2 x %d pins + %d motors + "
                            "3 x %d fixed = %d equations, but %d components have %d "
                            "unknowns",
                            a->n_pins, a->n_motors, fixed, eq, a->n_comps, 3 * a->n_comps);
    if (a->has_target) {
        const struct lk_target *t = &a->target;
        if (t->samples < 8 || t->samples > LK_MAX_SAMPLES)
            return lk_error_set(err, LK_EFORMAT, -1, "$.target.samples",
                                "target samples must be from 8 to %d", LK_MAX_SAMPLES);
        if (!(t->characteristic_length > 0) || !isfinite(t->characteristic_length))
            return lk_error_set(err, LK_EFORMAT, -1, "$.target.characteristic_length",
                                "characteristic_length must be a positive number");
    }
    return 0;
}

/* ---------------------------------------------------------------- lengths */

double lk_assembly_length(const struct lk_assembly *a)
{
    double cx = 0, cy = 0, ss = 0;
    int n = a->n_pins;
    if (n > 0) {
        /* Two passes over the pins' world points, nothing allocated: a length that fell
         * back to the other rule when memory ran out would change every result. */
        double w[2];
        for (int i = 0; i < n; i++) {
            const struct lk_pin *p = &a->pins[i];
            lk_world_point(a->comps[p->a].state, p->qa, w);
            cx += w[0];
            cy += w[1];
        }
        cx /= n;
        cy /= n;
        for (int i = 0; i < n; i++) {
            const struct lk_pin *p = &a->pins[i];
            lk_world_point(a->comps[p->a].state, p->qa, w);
            ss += (w[0] - cx) * (w[0] - cx) + (w[1] - cy) * (w[1] - cy);
        }
        double L = sqrt(ss / n);
        if (L > 0 && isfinite(L))
            return L;
    }
    cx = cy = ss = 0;
    for (int i = 0; i < a->n_comps; i++) {
        cx += a->comps[i].state[1];
        cy += a->comps[i].state[2];
    }
    if (a->n_comps > 0) {
        cx /= a->n_comps;
        cy /= a->n_comps;
        for (int i = 0; i < a->n_comps; i++) {
            double dx = a->comps[i].state[1] - cx, dy = a->comps[i].state[2] - cy;
            ss += dx * dx + dy * dy;
        }
        double L = sqrt(ss / a->n_comps);
        if (L > 0 && isfinite(L))
            return L;
    }
    return 1.0;
}

/* ---------------------------------------------------------------- motors */

int lk_assembly_joint_motors(const struct lk_assembly *a)
{
    int n = 0;
    for (int i = 0; i < a->n_motors; i++)
        n += a->motors[i].kind == LK_MOTOR_ANGLES;
    return n;
}

/*
 * Periodic uniform Catmull-Rom through the samples angles[j] at t_j = j / n. A motor that
 * turns fully over the cycle (the last sample is about 2 pi k beyond the first, allowing
 * for one more step) continues with angles[j + n] = angles[j] + 2 pi k, so the curve
 * stays smooth across the seam.
 */
double lk_motor_angle(const struct lk_motor *m, double t, double *dangle_dt)
{
    if (m->kind == LK_MOTOR_SPEED) {
        if (dangle_dt)
            *dangle_dt = 2 * M_PI * m->speed;
        return m->offset + 2 * M_PI * m->speed * t;
    }
    int n = m->n_angles;
    const double *v = m->angles;
    double wind = 0;
    if (n >= 2) {
        double ext = 2 * v[n - 1] - v[n - 2]; /* angle expected at t = 1 */
        wind = 2 * M_PI * round((ext - v[0]) / (2 * M_PI));
    }
    double turns = floor(t);
    double u = (t - turns) * n;
    int j = (int)floor(u);
    if (j >= n)
        j = n - 1;
    u -= j;
    double p[4];
    for (int k = 0; k < 4; k++) {
        int idx = j - 1 + k;
        double shift = 0;
        while (idx < 0) {
            idx += n;
            shift -= wind;
        }
        while (idx >= n) {
            idx -= n;
            shift += wind;
        }
        p[k] = v[idx] + shift;
    }
    double a0 = p[1];
    double a1 = 0.5 * (p[2] - p[0]);
    double a2 = 0.5 * (2 * p[0] - 5 * p[1] + 4 * p[2] - p[3]);
    double a3 = 0.5 * (-p[0] + 3 * p[1] - 3 * p[2] + p[3]);
    if (dangle_dt)
        *dangle_dt = (a1 + u * (2 * a2 + 3 * u * a3)) * n;
    return a0 + u * (a1 + u * (a2 + u * a3)) + turns * wind;
}
