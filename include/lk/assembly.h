/*
 * The planar assembly: rigid components, pins, motors and markers, as the
 * linkage-assembly file (shared FORMAT.md, version 1) describes them, plus the target
 * motion a design must reproduce.
 *
 * Ownership: a struct lk_assembly owns every array and string it points to. Fill one with
 * lk_assembly_init() and the lk_assembly_add_*() verbs (or a reader in lk/io.h), copy it
 * with lk_assembly_copy(), free its contents with lk_assembly_release().
 *
 * Fields this project does not know are carried in `extra`: the JSON text of an object
 * holding them, or NULL. The core never looks inside; it only copies it, so that a file
 * rewritten after a design step keeps them.
 *
 * Thread-safety: an assembly is plain data. Reading one from several threads is safe;
 * changing one while another thread reads it is not.
 *
 * Layer: core, liblk.a.
 */
#ifndef LK_ASSEMBLY_H
#define LK_ASSEMBLY_H

#include "lk/err.h"

enum lk_role {
    LK_ROLE_NONE = 0, /* no role field */
    LK_ROLE_BODY,
    LK_ROLE_BONE,
    LK_ROLE_DRIVER,
    LK_ROLE_LINK,
    LK_ROLE_AUXILIARY,
};

struct lk_component {
    char *id;
    double state[3]; /* alpha, x, y at t = 0 */
    int fixed;
    enum lk_role role;
    int has_segment;
    double segment[2][2]; /* local centre line, when has_segment */
    int n_outline;
    double *outline; /* n_outline local (u, v) pairs, or NULL */
    int optimize;    /* auxiliary links: may global optimization move their pins (default 1) */
    char *extra;
};

struct lk_pin {
    char *id;
    int a, b; /* component indices */
    double qa[2], qb[2];
    char *extra;
};

enum lk_motor_kind {
    LK_MOTOR_ANGLES, /* joint motor: alpha_b - alpha_a follows sampled angles */
    LK_MOTOR_SPEED,  /* phase driver or geared crank: offset + 2 pi speed t */
};

struct lk_motor {
    char *id;
    int pin; /* pin index */
    enum lk_motor_kind kind;
    int n_angles;
    double *angles; /* n_angles samples over one cycle (LK_MOTOR_ANGLES) */
    double speed, offset;
    char *extra;
};

struct lk_marker {
    char *id;
    int component;
    double q[2];
    char *extra;
};

/*
 * The motion a design must reproduce. Tracks are keyed by id so that they survive
 * design steps that add components; `states[i]` holds samples x (alpha, x, y) and
 * `markers[i]` samples x (x, y), world units.
 */
struct lk_track {
    char *id;
    double *data;
};

struct lk_target {
    int samples;
    double characteristic_length; /* L0 */
    int n_states, n_markers;
    struct lk_track *states, *markers;
    char *extra;
};

struct lk_assembly {
    char *name;  /* may be NULL */
    char *units; /* may be NULL */
    int samples;
    int n_comps, n_pins, n_motors, n_markers;
    struct lk_component *comps;
    struct lk_pin *pins;
    struct lk_motor *motors;
    struct lk_marker *markers;
    int driver; /* index into motors, or -1 */
    int has_target;
    struct lk_target target;
    char *extra;
};

/* Hard limits on what an assembly may hold (the readers enforce them). */
#define LK_MAX_COMPONENTS 512
#define LK_MAX_SAMPLES 100000
#define LK_MAX_OUTLINE 4096

void lk_assembly_init(struct lk_assembly *a);
void lk_assembly_release(struct lk_assembly *a); /* frees contents, not a */

/* Deep copy of `src` into uninitialised `dst`. Returns 0 or LK_ENOMEM (dst then empty). */
int lk_assembly_copy(struct lk_assembly *dst, const struct lk_assembly *src);

/*
 * Append an item; strings are copied. Each returns the new item's index or a negative
 * error code. The component, pin and motor indices they take must already exist.
 */
int lk_assembly_add_component(struct lk_assembly *a, const char *id, const double state[3],
                              enum lk_role role, int fixed);
int lk_assembly_add_pin(struct lk_assembly *a, const char *id, int ca, const double qa[2],
                        int cb, const double qb[2]);
int lk_assembly_add_motor_angles(struct lk_assembly *a, const char *id, int pin,
                                 const double *angles, int n);
int lk_assembly_add_motor_speed(struct lk_assembly *a, const char *id, int pin, double speed,
                                double offset);
int lk_assembly_add_marker(struct lk_assembly *a, const char *id, int comp, const double q[2]);

/* Remove motor `m` (indices above it shift down; `driver` follows). */
int lk_assembly_remove_motor(struct lk_assembly *a, int m);

/* Index of the item with id `id`, or -1. */
int lk_assembly_find_component(const struct lk_assembly *a, const char *id);
int lk_assembly_find_pin(const struct lk_assembly *a, const char *id);
int lk_assembly_find_motor(const struct lk_assembly *a, const char *id);
int lk_assembly_find_marker(const struct lk_assembly *a, const char *id);

/*
 * A fresh id "<base>", "<base>-2", "<base>-3", ... unused among components, pins and
 * motors, written into `buf` (size `n`). Returns 0 or LK_ERANGE when it does not fit.
 */
int lk_assembly_unique_id(const struct lk_assembly *a, const char *base, char *buf, size_t n);

/*
 * Check everything the format requires: ids unique per kind, references in range, finite
 * numbers, sample counts, motor kinds, the driver, and the degree-of-freedom balance
 * 2 pins + motors + 3 fixed = 3 components. Returns 0 or the first problem (LK_EFORMAT,
 * LK_EDOF) with its JSON path in `err`.
 */
int lk_assembly_check(const struct lk_assembly *a, struct lk_error *err);

/* Number of scalar equations and unknowns. */
int lk_assembly_equations(const struct lk_assembly *a);

/*
 * Characteristic length L: the RMS distance of all pin world positions at t = 0 (each
 * pin at its `a` side) from their centroid. Falls back to the RMS distance of component
 * origins, then to 1, for assemblies where that is zero.
 */
double lk_assembly_length(const struct lk_assembly *a);

/* World position of local point `q` on a component with state `s` (alpha, x, y). */
void lk_world_point(const double s[3], const double q[2], double out[2]);

/* Number of joint motors (LK_MOTOR_ANGLES). */
int lk_assembly_joint_motors(const struct lk_assembly *a);

/* Motor angle of motor `m` at phase t in [0, 1) and its derivative d/dt. */
double lk_motor_angle(const struct lk_motor *m, double t, double *dangle_dt);

/* Deep copy of a target into uninitialised `dst`. 0 or LK_ENOMEM (dst then empty). */
int lk_target_copy(struct lk_target *dst, const struct lk_target *src);

/* Free a target's contents and empty it. */
void lk_target_release(struct lk_target *t);

/* Target track for a state or marker id, or NULL. */
const struct lk_track *lk_target_state(const struct lk_target *t, const char *id);
const struct lk_track *lk_target_marker(const struct lk_target *t, const char *id);

#endif
