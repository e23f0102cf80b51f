/*
 * Kinematic solver benchmark (issue 2). Part 1 times our solver over full motion cycles
 * of the example characters and of a generated 21-component skeleton, with sigma_min by
 * Lanczos on the LU factors (the default), without it, and by a full SVD at every sample.
 * Part 2 builds the same mechanisms twice, as an lk_assembly and as a SolveSpace
 * (libslvs) sketch, solves them sample by sample in the same run with each solver warm
 * started from the previous sample, checks that both follow the same motion, and prints
 * both times and their ratio. Part 3 states the targets and whether they are met.
 *
 * Timings are medians over at least MIN_REPS full cycles of SAMPLES samples in the
 * calling thread's CPU time, the contenders of one table row run in turn round by round
 * (see race()); a cycle includes what lk_solver_simulate() does (assembly at t = 0, every
 * sample, closure check), the solver having been made once by lk_solver_new().
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <slvs.h>

#include "bench.h"
#include "gen.h"
#include "lk/io.h"
#include "lk/solve.h"

#define SAMPLES 100
#define MIN_REPS 20
#define MAX_REPS 4000
/* A race (below) runs at least MIN_REPS rounds and goes on for at least this long. */
#define MIN_SECONDS 0.5
/* The targets. */
#define TARGET_RATIO 10.0
#define TARGET_CYCLE_MS 2.0

/* ---------------------------------------------------------------- timing */

/*
 * CPU time of the calling thread, seconds. Other programs share this machine's two
 * cores, so wall-clock medians drift with their load; the thread's own CPU time is what
 * "on one core" asks for.
 */
static double cpu_now(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
    return (double)ts.tv_sec + (double)ts.tv_nsec * 1e-9;
}

static int cmp_double(const void *x, const void *y)
{
    double a = *(const double *)x, b = *(const double *)y;
    return (a > b) - (a < b);
}

static double median(double *v, int n)
{
    qsort(v, (size_t)n, sizeof *v, cmp_double);
    return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

/* One timed thing: `run(ctx)` does one full cycle. */
struct runner {
    void (*run)(void *ctx);
    void *ctx;
    double ms; /* median cycle, ms (out) */
};

/*
 * Time `n` runners in rounds, each round running every runner once, so that whatever
 * else the machine does affects all of them alike; at least MIN_REPS rounds and
 * MIN_SECONDS. Sets each runner's median. Returns the number of rounds, or -1.
 */
static int race(struct runner *r, int n)
{
    double *t = malloc((size_t)n * MAX_REPS * sizeof *t);
    if (!t)
        return -1;
    int reps = 0;
    double start = cpu_now();
    while (reps < MAX_REPS && (reps < MIN_REPS || cpu_now() - start < MIN_SECONDS)) {
        for (int i = 0; i < n; i++) {
            double t0 = cpu_now();
            r[i].run(r[i].ctx);
            t[(size_t)i * MAX_REPS + reps] = cpu_now() - t0;
        }
        reps++;
    }
    for (int i = 0; i < n; i++)
        r[i].ms = 1e3 * median(t + (size_t)i * MAX_REPS, reps);
    free(t);
    return reps;
}

/* ---------------------------------------------------------------- our solver */

/* Our solver on one assembly with one set of flags, and the figures of its first run. */
struct ours {
    struct lk_solver *s;
    struct lk_sim_options opt;
    struct lk_motion first; /* the untimed first run (released by ours_release()) */
    double iters, substeps; /* Newton iterations and extra sub-steps per sample */
    double lanczos;         /* Lanczos steps for sigma_min per sample */
};

static void ours_run(void *ctx)
{
    struct ours *o = ctx;
    struct lk_motion m;
    if (lk_solver_simulate(o->s, &o->opt, &m, NULL) == 0)
        lk_motion_release(&m);
}

static void ours_release(struct ours *o)
{
    lk_motion_release(&o->first);
    lk_solver_free(o->s);
    o->s = NULL;
}

/*
 * Make a solver for `a` (borrowed) with `flags` and run it once. Returns 0, or -1 with
 * a message on stderr (nothing to release then).
 */
static int ours_init(struct ours *o, const struct lk_assembly *a, unsigned flags)
{
    struct lk_error err;
    memset(o, 0, sizeof *o);
    o->opt.samples = SAMPLES;
    o->opt.flags = flags;
    o->s = lk_solver_new(a, &err);
    if (!o->s) {
        fprintf(stderr, "bench_solve: lk_solver_new: %s\n", err.text);
        return -1;
    }
    if (lk_solver_simulate(o->s, &o->opt, &o->first, &err) != 0) {
        fprintf(stderr, "bench_solve: lk_solver_simulate: %s\n", err.text);
        lk_solver_free(o->s);
        o->s = NULL;
        return -1;
    }
    const struct lk_motion *m = &o->first;
    o->iters = (double)m->newton_iterations / m->samples;
    o->substeps = (double)m->substeps / m->samples;
    o->lanczos = (double)m->sigma_iterations / m->samples;
    return 0;
}

/* ---------------------------------------------------------------- part 1 */

static int load_character(const char *name, struct lk_assembly *a)
{
    char path[512];
    struct lk_error err;
    snprintf(path, sizeof path, "%s/characters/%s.json", bench_shared_dir(), name);
    if (lk_io_read_assembly_file(path, a, &err) != 0) {
        printf("%-12s skipped: %s\n", name, err.text);
        return -1;
    }
    return 0;
}

static const char *sigma_name(unsigned flags)
{
    return flags & LK_SIM_NO_SIGMA      ? "none"
           : flags & LK_SIM_EXACT_SIGMA ? "svd"
                                        : "lanczos";
}

/* Largest relative difference between two sigma_min tracks. */
static double sigma_diff(const struct lk_motion *x, const struct lk_motion *y)
{
    double worst = 0;
    for (int j = 0; j < x->solved && j < y->solved; j++)
        worst = fmax(worst, fabs(x->sigma_min[j] - y->sigma_min[j]) / y->sigma_min[j]);
    return worst;
}

/* Part 1; returns the 21-component cycle time in ms with the default flags (or NAN). */
static double part_characters(void)
{
    static const unsigned flags[3] = {0, LK_SIM_NO_SIGMA, LK_SIM_EXACT_SIGMA};
    double gen_ms = NAN;
    printf(
        "-- our solver: one cycle of %d samples, median of >= %d cycles (thread CPU "
        "time); sigma_min by Lanczos on the LU factors (lanczos, the default), skipped "
        "(none) or by a full SVD (svd)\n",
        SAMPLES, MIN_REPS);
    printf("%-12s %5s %7s %9s %9s %9s %8s %8s %9s %5s %9s\n", "case", "comps", "sigma",
           "us/sample", "ms/cycle", "sigma us", "newton/s", "substeps", "lanczos/s",
           "valid", "sigma err");
    for (int c = 0; c < 3; c++) {
        struct lk_assembly a;
        const char *name = c == 0 ? "satyr-leg" : c == 1 ? "lanternino" : "generated-21";
        if (c < 2 ? load_character(name, &a) : bench_gen_skeleton(&a, 19, SAMPLES)) {
            if (c == 2)
                printf("%-12s skipped: the generator failed\n", name);
            continue;
        }
        struct ours o[3];
        struct runner r[3];
        int made = 0;
        while (made < 3 && ours_init(&o[made], &a, flags[made]) == 0) {
            r[made] = (struct runner){ours_run, &o[made], 0};
            made++;
        }
        if (made == 3 && race(r, 3) > 0) {
            for (int f = 0; f < 3; f++) {
                char err[16] = "-";
                if (f == 0)
                    snprintf(err, sizeof err, "%.1e",
                             sigma_diff(&o[0].first, &o[2].first));
                printf("%-12s %5d %7s %9.2f %9.3f %9.2f %8.2f %8.2f %9.2f %5s %9s\n",
                       name, a.n_comps, sigma_name(flags[f]), 1e3 * r[f].ms / SAMPLES,
                       r[f].ms, 1e3 * (r[f].ms - r[1].ms) / SAMPLES, o[f].iters,
                       o[f].substeps, o[f].lanczos, o[f].first.valid ? "yes" : "NO", err);
            }
            if (c == 2 && o[0].first.valid)
                gen_ms = r[0].ms;
        }
        for (int f = 0; f < made; f++)
            ours_release(&o[f]);
        lk_assembly_release(&a);
    }
    printf(
        "(sigma us: added to the per-sample time by the sigma_min estimate; lanczos/s: "
        "its Lanczos steps per sample; sigma err: largest relative difference of the "
        "default estimate from LAPACK's SVD over the cycle)\n");
    return gen_ms;
}

/* ---------------------------------------------------------------- mechanisms */

/*
 * A planar mechanism as joint points and rigid links, from which both solvers' models
 * are built. Link 0 is the ground (its points are fixed; its first two points, when it
 * has two, define the x axis), link 1 the crank {pivot, tip} turned once per cycle from
 * `crank0`. Every other link is rigid through its 2 or 3 points; its frame has the origin
 * at its first point and the x axis towards its second. A joint angle prescribes the
 * angle of link `child` to link `parent` (their x axes) as a0 + amp sin(2 pi t + ph).
 */
#define MAXP 40
#define MAXL 40

struct mlink {
    int n, p[3];
};

struct mangle {
    int parent, child;
    double a0, amp, ph;
};

struct mech {
    const char *name;
    int np, nl, na;
    double p[MAXP][2];
    struct mlink l[MAXL];
    struct mangle ang[MAXL];
    double crank0;
};

static double angle_at(const struct mangle *g, double t)
{
    return g->a0 + g->amp * sin(2 * M_PI * t + g->ph);
}

static int add_point(struct mech *m, double x, double y)
{
    m->p[m->np][0] = x;
    m->p[m->np][1] = y;
    return m->np++;
}

static int add_link(struct mech *m, int n, int p0, int p1, int p2)
{
    m->l[m->nl] = (struct mlink){n, {p0, p1, p2}};
    return m->nl++;
}

/*
 * Intersection of the circle about `p` of radius `rp` with the one about `q` of radius
 * `rq`, on side `side` (+1: left of the direction p -> q). 0, or -1 when they miss.
 */
static int circle_meet(const double p[2], double rp, const double q[2], double rq,
                       int side, double out[2])
{
    double dx = q[0] - p[0], dy = q[1] - p[1], d = hypot(dx, dy);
    double a = (rp * rp - rq * rq + d * d) / (2 * d), h2 = rp * rp - a * a;
    if (!(d > 0) || h2 < 0)
        return -1;
    double h = side * sqrt(h2);
    out[0] = p[0] + (a * dx - h * dy) / d;
    out[1] = p[1] + (a * dy + h * dx) / d;
    return 0;
}

/* The side of p -> q on which a point in direction `dir` from their midpoint lies. */
static int side_towards(const double p[2], const double q[2], double dx, double dy)
{
    return -(q[1] - p[1]) * dx + (q[0] - p[0]) * dy >= 0 ? 1 : -1;
}

/* Meet on the side towards (dx, dy); returns the new point's index (or -1). */
static int meet_point(struct mech *m, int p, double rp, int q, double rq, double dx,
                      double dy)
{
    double w[2];
    if (circle_meet(m->p[p], rp, m->p[q], rq, side_towards(m->p[p], m->p[q], dx, dy), w))
        return -1;
    return add_point(m, w[0], w[1]);
}

/* Grashof crank-rocker: ground 32, crank 10, coupler 35, rocker 30. */
#define FB_GROUND 32.0
#define FB_CRANK 10.0
#define FB_COUPLER 35.0
#define FB_ROCKER 30.0

static int mech_fourbar(struct mech *m)
{
    memset(m, 0, sizeof *m);
    m->name = "four-bar";
    m->crank0 = 0.3;
    int o2 = add_point(m, 0, 0), o4 = add_point(m, FB_GROUND, 0);
    int a = add_point(m, FB_CRANK * cos(m->crank0), FB_CRANK * sin(m->crank0));
    int b = meet_point(m, a, FB_COUPLER, o4, FB_ROCKER, 0, 1);
    if (b < 0)
        return -1;
    add_link(m, 2, o2, o4, 0);
    add_link(m, 2, o2, a, 0);
    add_link(m, 2, a, b, 0);
    add_link(m, 2, o4, b, 0);
    return 0;
}

/*
 * Stephenson six-bar: the four-bar above with a coupler point P (ternary coupler) driving
 * a dyad P-D-O6 to a third ground pivot (ternary ground; the two ternary links are not
 * adjacent). The dyad's lengths are chosen from the coupler curve so that it stays well
 * away from its toggle positions over the whole cycle.
 */
static int mech_sixbar(struct mech *m)
{
    const double pu = 0.5 * FB_COUPLER, pv = 14.0, o6[2] = {-15.0, 55.0};
    memset(m, 0, sizeof *m);
    m->name = "stephenson-6bar";
    m->crank0 = 0.3;
    /* Coupler curve: the four-bar on the same assembly branch at each crank angle. */
    const double o2[2] = {0, 0}, o4[2] = {FB_GROUND, 0};
    double rmin = INFINITY, rmax = 0;
    int side = 0;
    for (int k = 0; k < 720; k++) {
        double th = m->crank0 + 2 * M_PI * k / 720,
               A[2] = {FB_CRANK * cos(th), FB_CRANK * sin(th)}, B[2];
        if (!side)
            side = side_towards(A, o4, 0, 1);
        if (circle_meet(A, FB_COUPLER, o4, FB_ROCKER, side, B))
            return -1;
        double ux = (B[0] - A[0]) / FB_COUPLER, uy = (B[1] - A[1]) / FB_COUPLER;
        double P[2] = {A[0] + ux * pu - uy * pv, A[1] + uy * pu + ux * pv};
        double r = hypot(P[0] - o6[0], P[1] - o6[1]);
        rmin = fmin(rmin, r);
        rmax = fmax(rmax, r);
    }
    double d1 = 0.5 * (1.25 * rmax + 0.6 * rmin), d2 = 0.5 * (1.25 * rmax - 0.6 * rmin);
    int p_o2 = add_point(m, o2[0], o2[1]), p_o4 = add_point(m, o4[0], o4[1]);
    int p_o6 = add_point(m, o6[0], o6[1]);
    int a = add_point(m, FB_CRANK * cos(m->crank0), FB_CRANK * sin(m->crank0));
    int b = meet_point(m, a, FB_COUPLER, p_o4, FB_ROCKER, 0, 1);
    if (b < 0)
        return -1;
    double ux = (m->p[b][0] - m->p[a][0]) / FB_COUPLER;
    double uy = (m->p[b][1] - m->p[a][1]) / FB_COUPLER;
    int p = add_point(m, m->p[a][0] + ux * pu - uy * pv, m->p[a][1] + uy * pu + ux * pv);
    int d = meet_point(m, p, d1, p_o6, d2, -1, 0);
    if (d < 0)
        return -1;
    add_link(m, 3, p_o2, p_o4, p_o6);
    add_link(m, 2, p_o2, a, 0);
    add_link(m, 3, a, b, p);
    add_link(m, 2, p_o4, b, 0);
    add_link(m, 2, p, d, 0);
    add_link(m, 2, p_o6, d, 0);
    return 0;
}

/* Theo Jansen's leg with his published lengths ("holy numbers"), crank m = 15. */
static int mech_jansen(struct mech *m)
{
    memset(m, 0, sizeof *m);
    m->name = "jansen-leg";
    m->crank0 = 0.0;
    int o = add_point(m, 0, 0), z = add_point(m, -38.0, -7.8);
    int x = add_point(m, 15.0, 0);
    int y = meet_point(m, x, 50.0, z, 41.5, 0, 1);
    int w = y < 0 ? -1 : meet_point(m, z, 40.1, y, 55.8, -1, 0);
    int v = w < 0 ? -1 : meet_point(m, x, 61.9, z, 39.3, 0, -1);
    int u = v < 0 ? -1 : meet_point(m, w, 39.4, v, 36.7, -1, 0);
    int t = u < 0 ? -1 : meet_point(m, u, 65.7, v, 49.0, 0, -1);
    if (t < 0)
        return -1;
    add_link(m, 2, o, z, 0); /* ground */
    add_link(m, 2, o, x, 0); /* crank m */
    add_link(m, 2, x, y, 0); /* j */
    add_link(m, 3, z, y, w); /* b, d, e */
    add_link(m, 2, x, v, 0); /* k */
    add_link(m, 2, z, v, 0); /* c */
    add_link(m, 2, w, u, 0); /* f */
    add_link(m, 3, v, u, t); /* g, h, i */
    return 0;
}

/*
 * An open chain of n_comps components as our characters are built: the fixed body, a
 * phase-driver crank, and n_comps - 2 bones in series from a body pivot, every joint
 * driven by its prescribed angle.
 */
static int mech_chain(struct mech *m, int n_comps, const char *name)
{
    int bones = n_comps - 2;
    memset(m, 0, sizeof *m);
    m->name = name;
    m->crank0 = 0.0;
    if (bones < 1 || 4 + bones > MAXP || 2 + bones > MAXL)
        return -1;
    int g0 = add_point(m, 0, 0), gr = add_point(m, 20, 0), c0 = add_point(m, -60, 0);
    int ct = add_point(m, -60 + 12, 0);
    add_link(m, 3, g0, gr, c0);
    add_link(m, 2, c0, ct, 0);
    double alpha = 0;
    int prev = g0;
    for (int k = 0; k < bones; k++) {
        struct mangle *g = &m->ang[m->na++];
        g->parent = k == 0 ? 0 : m->nl - 1;
        g->child = m->nl;
        g->a0 = k == 0 ? -1.2 : (k % 2 ? 0.6 : -0.6);
        g->amp = 0.35;
        g->ph = 0.7 * k;
        alpha += angle_at(g, 0);
        double len = 30.0 + 5.0 * (k % 3);
        int tip = add_point(m, m->p[prev][0] + len * cos(alpha),
                            m->p[prev][1] + len * sin(alpha));
        add_link(m, 2, prev, tip, 0);
        prev = tip;
    }
    return 0;
}

/* ---------------------------------------------------------------- mechanism -> lk */

/* Frame (alpha, origin) of link `i` at t = 0. */
static void link_frame(const struct mech *m, int i, double st[3])
{
    const struct mlink *l = &m->l[i];
    st[0] = st[1] = st[2] = 0;
    if (i == 0)
        return;
    st[0] =
        atan2(m->p[l->p[1]][1] - m->p[l->p[0]][1], m->p[l->p[1]][0] - m->p[l->p[0]][0]);
    st[1] = m->p[l->p[0]][0];
    st[2] = m->p[l->p[0]][1];
}

/* Local coordinates on link `i` of point `k`. */
static void link_local(const struct mech *m, int i, int k, double q[2])
{
    double st[3];
    link_frame(m, i, st);
    double dx = m->p[k][0] - st[1], dy = m->p[k][1] - st[2], c = cos(st[0]),
           s = sin(st[0]);
    q[0] = c * dx + s * dy;
    q[1] = -s * dx + c * dy;
}

static int link_has(const struct mlink *l, int k)
{
    for (int j = 0; j < l->n; j++)
        if (l->p[j] == k)
            return 1;
    return 0;
}

/*
 * The mechanism as an assembly in `a` (uninitialised on entry): one component per link,
 * at every shared point a pin from the lowest-numbered link holding it to each other
 * one, the crank's phase driver, a joint motor per joint angle, and a marker "p<k>" at
 * every moving point k (on the lowest link holding it), whose index goes to
 * marker_of[k] (-1 for ground points). Returns 0 or -1 (a released).
 */
static int mech_to_lk(const struct mech *m, struct lk_assembly *a, int *marker_of)
{
    int pin_of[MAXL][MAXL];
    char id[32];
    double ang[SAMPLES];
    lk_assembly_init(a);
    a->samples = SAMPLES;
    for (int i = 0; i < m->nl; i++) {
        double st[3];
        link_frame(m, i, st);
        snprintf(id, sizeof id, i == 0 ? "ground" : i == 1 ? "crank" : "link%d", i);
        enum lk_role role = i == 0   ? LK_ROLE_BODY
                            : i == 1 ? LK_ROLE_DRIVER
                                     : LK_ROLE_LINK;
        if (lk_assembly_add_component(a, id, st, role, i == 0) < 0)
            goto fail;
        for (int j = 0; j < m->nl; j++)
            pin_of[i][j] = -1;
    }
    for (int k = 0; k < m->np; k++) {
        int first = -1;
        marker_of[k] = -1;
        for (int i = 0; i < m->nl; i++) {
            if (!link_has(&m->l[i], k))
                continue;
            double q[2];
            link_local(m, i, k, q);
            if (first < 0) {
                first = i;
                if (i != 0) {
                    snprintf(id, sizeof id, "p%d", k);
                    if ((marker_of[k] = lk_assembly_add_marker(a, id, i, q)) < 0)
                        goto fail;
                }
                continue;
            }
            double qa[2];
            link_local(m, first, k, qa);
            snprintf(id, sizeof id, "pin%d-%d-%d", k, first, i);
            if ((pin_of[first][i] = lk_assembly_add_pin(a, id, first, qa, i, q)) < 0)
                goto fail;
        }
    }
    if (pin_of[0][1] < 0 || (a->driver = lk_assembly_add_motor_speed(
                                 a, "driver", pin_of[0][1], 1.0, m->crank0)) < 0)
        goto fail;
    for (int g = 0; g < m->na; g++) {
        const struct mangle *an = &m->ang[g];
        for (int j = 0; j < SAMPLES; j++)
            ang[j] = angle_at(an, (double)j / SAMPLES);
        snprintf(id, sizeof id, "joint%d", g);
        if (lk_assembly_add_motor_angles(a, id, pin_of[an->parent][an->child], ang,
                                         SAMPLES) < 0)
            goto fail;
    }
    struct lk_error err;
    if (lk_assembly_check(a, &err) != 0) {
        fprintf(stderr, "bench_solve: %s: %s\n", m->name, err.text);
        goto fail;
    }
    return 0;
fail:
    lk_assembly_release(a);
    return -1;
}

/* ------------------------------------------------------------ mechanism -> libslvs */

/*
 * The mechanism as a SolveSpace sketch in the xy workplane. Group 1 (held constant) has
 * the workplane, the ground points and a reference point R on the crank circle at the
 * current crank angle; group 2 (solved) has the moving points (u, v parameters). Each
 * moving link is rigid by point-to-point distances (1 for a bar, 3 for a triangle); the
 * crank tip keeps its distance to the pivot and lies on the line pivot-R, which turns it.
 *
 * A joint angle a between two links sharing a point S is either SolveSpace's angle
 * constraint between their lines (SK_ANGLE) or, by the law of cosines, the distance
 * between the links' other axis points (SK_DISTANCE): |Pc - Pp|^2 = lp^2 + lc^2 -
 * 2 sp sc lp lc cos a, with sp, sc = +1 when S is the link's first axis point. Both fix
 * cos a only, so the angle's sign is kept by the warm start, as it is in SolveSpace.
 * libslvs 3.1 spends milliseconds per solve on each angle constraint (its symbolic
 * direction cosine), so the table uses the distance form and a note times the other.
 */
enum sketch_angles { SK_DISTANCE, SK_ANGLE };

struct sketch {
    Slvs_System sys;
    enum sketch_angles angles;
    int pt_param[MAXP];    /* index in sys.param of point k's u (v follows) */
    int ang_con[MAXL];     /* index in sys.constraint of joint angle g */
    double ang_l[MAXL][3]; /* SK_DISTANCE: lp, lc, sp * sc of joint angle g */
    int ref_param;         /* index of R's u */
    double crank_r;
    int unknowns;
};

static void sketch_free(struct sketch *k)
{
    free(k->sys.param);
    free(k->sys.entity);
    free(k->sys.constraint);
}

/* The axis point of link `l` other than `shared`, and the sign (+1: shared is first). */
static int axis_other(const struct mlink *l, int shared, int *sign)
{
    *sign = l->p[0] == shared ? 1 : -1;
    return l->p[0] == shared ? l->p[1] : l->p[1] == shared ? l->p[0] : -1;
}

static int sketch_build(const struct mech *m, struct sketch *k, enum sketch_angles angles)
{
    Slvs_System *s = &k->sys;
    memset(k, 0, sizeof *k);
    k->angles = angles;
    int cap = 4 * MAXP + 4 * MAXL + 16;
    s->param = calloc((size_t)cap, sizeof *s->param);
    s->entity = calloc((size_t)cap, sizeof *s->entity);
    s->constraint = calloc((size_t)cap, sizeof *s->constraint);
    if (!s->param || !s->entity || !s->constraint)
        return -1;
    Slvs_hEntity wp = 3, line[MAXL], drive;
    double qw, qx, qy, qz;
    Slvs_MakeQuaternion(1, 0, 0, 0, 1, 0, &qw, &qx, &qy, &qz);
    const double wpp[7] = {0, 0, 0, qw, qx, qy, qz};
    for (int i = 0; i < 7; i++)
        s->param[s->params++] = Slvs_MakeParam((Slvs_hParam)i + 1, 1, wpp[i]);
    s->entity[s->entities++] = Slvs_MakePoint3d(1, 1, 1, 2, 3);
    s->entity[s->entities++] = Slvs_MakeNormal3d(2, 1, 4, 5, 6, 7);
    s->entity[s->entities++] = Slvs_MakeWorkplane(wp, 1, 1, 2);
    /* Points: entity 100 + k; the reference point R is entity 99. */
    for (int p = 0; p <= m->np; p++) {
        int ref = p == m->np, grp = ref || link_has(&m->l[0], p) ? 1 : 2;
        double u = ref ? 0 : m->p[p][0], v = ref ? 0 : m->p[p][1];
        int at = s->params;
        s->param[s->params++] = Slvs_MakeParam((Slvs_hParam)at + 1, (Slvs_hGroup)grp, u);
        s->param[s->params++] = Slvs_MakeParam((Slvs_hParam)at + 2, (Slvs_hGroup)grp, v);
        s->entity[s->entities++] =
            Slvs_MakePoint2d(ref ? 99 : 100 + (Slvs_hEntity)p, (Slvs_hGroup)grp, wp,
                             (Slvs_hParam)at + 1, (Slvs_hParam)at + 2);
        if (ref)
            k->ref_param = at;
        else
            k->pt_param[p] = at;
        if (grp == 2)
            k->unknowns += 2;
    }
    /* Lines along each link's x axis: entity 200 + i; the crank's drive line is 199. */
    for (int i = 0; i < m->nl; i++) {
        line[i] = 200 + (Slvs_hEntity)i;
        s->entity[s->entities++] = Slvs_MakeLineSegment(line[i], i == 0 ? 1 : 2, wp,
                                                        100 + (Slvs_hEntity)m->l[i].p[0],
                                                        100 + (Slvs_hEntity)m->l[i].p[1]);
    }
    drive = 199;
    s->entity[s->entities++] =
        Slvs_MakeLineSegment(drive, 1, wp, 100 + (Slvs_hEntity)m->l[1].p[0], 99);
    /* Constraints, handle = index + 1. */
#define CON(type, val, pa, pb, ea, eb)                                                   \
    (s->constraint[s->constraints] =                                                     \
         Slvs_MakeConstraint((Slvs_hConstraint)s->constraints + 1, 2, (type), wp, (val), \
                             (pa), (pb), (ea), (eb)),                                    \
     s->constraints++)
    for (int i = 1; i < m->nl; i++) {
        const struct mlink *l = &m->l[i];
        for (int x = 0; x < l->n; x++)
            for (int y = x + 1; y < l->n; y++) {
                int px = l->p[x], py = l->p[y];
                if (link_has(&m->l[0], px) && link_has(&m->l[0], py))
                    continue;
                double d = hypot(m->p[px][0] - m->p[py][0], m->p[px][1] - m->p[py][1]);
                CON(SLVS_C_PT_PT_DISTANCE, d, 100 + (Slvs_hEntity)px,
                    100 + (Slvs_hEntity)py, 0, 0);
                if (i == 1)
                    k->crank_r = d;
            }
    }
    CON(SLVS_C_PT_ON_LINE, 0, 100 + (Slvs_hEntity)m->l[1].p[1], 0, drive, 0);
    for (int g = 0; g < m->na; g++) {
        const struct mlink *lp = &m->l[m->ang[g].parent], *lc = &m->l[m->ang[g].child];
        k->ang_con[g] = s->constraints;
        if (angles == SK_ANGLE) {
            CON(SLVS_C_ANGLE, 0, 0, 0, line[m->ang[g].parent], line[m->ang[g].child]);
            continue;
        }
        /* The shared point is one of the child's axis points on the parent's axis. */
        int sp = 0, sc = 0, pp = -1, pc = -1, sh = -1;
        for (int x = 0; x < 2 && pp < 0; x++) {
            sh = lc->p[x];
            pc = axis_other(lc, sh, &sc);
            pp = axis_other(lp, sh, &sp);
        }
        if (pp < 0 || pc < 0)
            return -1;
        k->ang_l[g][0] = hypot(m->p[pp][0] - m->p[sh][0], m->p[pp][1] - m->p[sh][1]);
        k->ang_l[g][1] = hypot(m->p[pc][0] - m->p[sh][0], m->p[pc][1] - m->p[sh][1]);
        k->ang_l[g][2] = sp * sc;
        CON(SLVS_C_PT_PT_DISTANCE, 0, 100 + (Slvs_hEntity)pp, 100 + (Slvs_hEntity)pc, 0,
            0);
    }
#undef CON
    return 0;
}

/* Set the sketch's inputs (R, joint angles) for phase t. */
static void sketch_inputs(struct sketch *k, const struct mech *m, double t)
{
    const double *c0 = m->p[m->l[1].p[0]];
    double th = m->crank0 + 2 * M_PI * t;
    k->sys.param[k->ref_param].val = c0[0] + k->crank_r * cos(th);
    k->sys.param[k->ref_param + 1].val = c0[1] + k->crank_r * sin(th);
    for (int g = 0; g < m->na; g++) {
        double a = remainder(angle_at(&m->ang[g], t), 2 * M_PI);
        const double *l = k->ang_l[g];
        k->sys.constraint[k->ang_con[g]].valA =
            k->angles == SK_ANGLE
                ? fabs(a) * 180.0 / M_PI
                : sqrt(l[0] * l[0] + l[1] * l[1] - 2 * l[2] * l[0] * l[1] * cos(a));
    }
}

/*
 * One cycle of SAMPLES solves from the pose at t = 0, each warm started from the previous
 * solution. Stores the moving points' positions (SAMPLES x np x 2) in `track` when not
 * NULL. Returns the number of solves that did not report SLVS_RESULT_OKAY.
 */
static int sketch_cycle(struct sketch *k, const struct mech *m, double *track)
{
    int failed = 0;
    for (int p = 0; p < m->np; p++) {
        k->sys.param[k->pt_param[p]].val = m->p[p][0];
        k->sys.param[k->pt_param[p] + 1].val = m->p[p][1];
    }
    for (int j = 0; j < SAMPLES; j++) {
        sketch_inputs(k, m, (double)j / SAMPLES);
        Slvs_Solve(&k->sys, 2);
        failed += k->sys.result != SLVS_RESULT_OKAY;
        if (track)
            for (int p = 0; p < m->np; p++) {
                track[((size_t)j * m->np + p) * 2] = k->sys.param[k->pt_param[p]].val;
                track[((size_t)j * m->np + p) * 2 + 1] =
                    k->sys.param[k->pt_param[p] + 1].val;
            }
    }
    return failed;
}

/* ---------------------------------------------------------------- part 2 */

struct row {
    const char *name;
    double ours, ours_nosig, theirs; /* us per sample */
};

struct slvs_run {
    struct sketch *k;
    const struct mech *m;
};

static void slvs_run(void *ctx)
{
    struct slvs_run *c = ctx;
    sketch_cycle(c->k, c->m, NULL);
}

/*
 * Time one mechanism with both solvers and print its row. Returns 0 when both solved the
 * whole cycle and agree, with the times in `r`.
 */
static int compare_one(const struct mech *m, struct row *r)
{
    struct lk_assembly a;
    struct sketch k;
    struct ours o[2];
    int marker_of[MAXP], rc = -1;
    double *track = malloc((size_t)SAMPLES * MAXP * 2 * sizeof *track);
    r->name = m->name;
    memset(o, 0, sizeof o);
    if (!track || mech_to_lk(m, &a, marker_of) != 0) {
        printf("%-16s skipped: could not build the assembly\n", m->name);
        free(track);
        return -1;
    }
    if (sketch_build(m, &k, SK_DISTANCE) != 0) {
        printf("%-16s skipped: could not build the sketch\n", m->name);
        goto out;
    }
    /* Check run: both solvers on every sample, then the largest distance between them. */
    int failed = sketch_cycle(&k, m, track);
    int dof = k.sys.dof;
    if (ours_init(&o[0], &a, 0) != 0 || ours_init(&o[1], &a, LK_SIM_NO_SIGMA) != 0)
        goto out;
    const struct lk_motion *mo = &o[0].first;
    double agree = 0;
    for (int j = 0; j < mo->solved; j++)
        for (int p = 0; p < m->np; p++) {
            if (marker_of[p] < 0)
                continue;
            const double *x = mo->markers + ((size_t)j * a.n_markers + marker_of[p]) * 2;
            const double *y = track + ((size_t)j * m->np + p) * 2;
            agree = fmax(agree, hypot(x[0] - y[0], x[1] - y[1]));
        }
    agree /= mo->characteristic_length;
    int ours_ok = mo->valid && mo->solved == SAMPLES;
    struct slvs_run sr = {&k, m};
    struct runner run[3] = {
        {ours_run, &o[0], 0}, {ours_run, &o[1], 0}, {slvs_run, &sr, 0}};
    int n = race(run, 3);
    if (n < 0)
        goto out;
    r->ours = 1e3 * run[0].ms / SAMPLES;
    r->ours_nosig = 1e3 * run[1].ms / SAMPLES;
    r->theirs = 1e3 * run[2].ms / SAMPLES;
    printf("%-16s %5d %4d %4d %8.2f %8.2f %5.2f %9.1f %5d %7.1f %8.1e %s\n", m->name,
           a.n_comps, 3 * a.n_comps, k.unknowns, r->ours, r->ours_nosig, o[0].iters,
           r->theirs, n, r->theirs / r->ours, agree,
           !ours_ok       ? "OURS INVALID"
           : failed       ? "SLVS FAILED SOME SAMPLES"
           : dof          ? "SLVS DOF != 0"
           : agree > 1e-6 ? "DISAGREE"
                          : "ok");
    rc = ours_ok && !failed && !dof && agree <= 1e-6 ? 0 : -1;
out:
    ours_release(&o[0]);
    ours_release(&o[1]);
    sketch_free(&k);
    lk_assembly_release(&a);
    free(track);
    return rc;
}

/*
 * The chain with SolveSpace's own angle constraints (SK_ANGLE): one cycle only, as each
 * solve takes milliseconds; checked against the distance form.
 */
static void angle_note(const struct mech *m)
{
    struct sketch ka, kd;
    memset(&ka, 0, sizeof ka);
    memset(&kd, 0, sizeof kd);
    double *ta = malloc((size_t)SAMPLES * MAXP * 2 * sizeof *ta);
    double *td = malloc((size_t)SAMPLES * MAXP * 2 * sizeof *td);
    if (ta && td && sketch_build(m, &ka, SK_ANGLE) == 0 &&
        sketch_build(m, &kd, SK_DISTANCE) == 0) {
        sketch_cycle(&kd, m, td);
        double t0 = cpu_now();
        int failed = sketch_cycle(&ka, m, ta);
        double us = 1e6 * (cpu_now() - t0) / SAMPLES, agree = 0;
        for (int i = 0; i < SAMPLES * m->np; i++)
            agree =
                fmax(agree, hypot(ta[2 * i] - td[2 * i], ta[2 * i + 1] - td[2 * i + 1]));
        printf(
            "(%s with SLVS_C_ANGLE for the joint angles instead: %.0f us per solve, one "
            "cycle; %d failed solves; same motion to %.1e mm)\n",
            m->name, us, failed, agree);
    }
    sketch_free(&ka);
    sketch_free(&kd);
    free(ta);
    free(td);
}

/* Part 2; returns the smallest ratio libslvs / ours (default flags), or NAN. */
static double part_slvs(void)
{
    struct mech *m = malloc(sizeof *m);
    double worst = INFINITY;
    int all = 1;
    if (!m)
        return NAN;
    printf("\n-- our solver vs SolveSpace's libslvs, %d warm-started samples per cycle, "
           "same "
           "run\n",
           SAMPLES);
    printf("%-16s %5s %4s %4s %8s %8s %5s %9s %5s %7s %8s %s\n", "mechanism", "comps",
           "eqs", "slvs", "ours us", "no-sigma", "newt", "slvs us", "reps", "ratio",
           "agree", "check");
    for (int c = 0; c < 6; c++) {
        static const char *chain_names[3] = {"chain-5", "chain-11", "chain-21"};
        static const int chain_sizes[3] = {5, 11, 21};
        int rc = c == 0   ? mech_fourbar(m)
                 : c == 1 ? mech_sixbar(m)
                 : c == 2 ? mech_jansen(m)
                          : mech_chain(m, chain_sizes[c - 3], chain_names[c - 3]);
        struct row r;
        if (rc != 0) {
            printf("%-16s skipped: could not assemble it at t = 0\n", m->name);
            all = 0;
            continue;
        }
        if (compare_one(m, &r) != 0) {
            all = 0;
            continue;
        }
        worst = fmin(worst, r.theirs / r.ours);
    }
    printf("(eqs: our unknowns, 3 per component; slvs: its unknowns, 2 per moving point. "
           "us: per sample, median cycle / %d. ours us: with sigma_min; newt: Newton "
           "iterations per sample; ratio: slvs us / ours us; agree: largest distance "
           "between the two solvers' points over the cycle, / L)\n",
           SAMPLES);
    printf("(chain-N: fixed body, phase-driver crank and N-2 bones in series with "
           "prescribed joint angles, as our skeletons; libslvs has the same N-1 moving "
           "links as points and distances, each joint angle a distance by the law of "
           "cosines)\n");
    if (mech_chain(m, 5, "chain-5") == 0)
        angle_note(m);
    free(m);
    return all ? worst : NAN;
}

/* ---------------------------------------------------------------- targets */

BENCH(solve)
{
    double gen_ms = part_characters();
    double ratio = part_slvs();
    printf("\n-- targets\n");
    printf("per sample >= %.0fx faster than libslvs: worst ratio %.1fx   %s\n",
           TARGET_RATIO, ratio,
           ratio >= TARGET_RATIO ? "MET"
           : isnan(ratio)        ? "NOT MEASURED"
                                 : "NOT MET");
    printf("21-component cycle (%d samples) < %.1f ms on one core: %.3f ms   %s\n",
           SAMPLES, TARGET_CYCLE_MS, gen_ms,
           gen_ms < TARGET_CYCLE_MS ? "MET"
           : isnan(gen_ms)          ? "NOT MEASURED"
                                    : "NOT MET");
}
