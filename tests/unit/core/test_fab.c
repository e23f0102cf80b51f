/*
 * Tests of the fabrication geometry (server/core/fab_*.c): part shapes, collisions and
 * layers on the shared satyr leg, checked by a polygon-intersection test of its own
 * (separating axes on inscribed polygons); the exact layer search on small conflict
 * sets with known answers, including one no stack can satisfy; outline areas against
 * closed forms; triangulations that cover the area and share every edge; sheet layout.
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "../test.h"
#include "lk/fab.h"
#include "lk/io.h"
#include "lk/solve.h"

#define PI 3.14159265358979323846

/* ---------------------------------------------------------------- independent polygons */

/* A convex polygon inside capsule (a, b, r): 2 (n + 1) points. */
static int capsule_polygon(const struct lk_fab_capsule *c, const double s[3], int n,
                           double *out)
{
    double ang = atan2(c->b[1] - c->a[1], c->b[0] - c->a[0]);
    int k = 0;
    for (int e = 0; e < 2; e++) {
        const double *q = e ? c->a : c->b;
        for (int i = 0; i <= n; i++) {
            double t = ang - PI / 2 + PI * e + PI * i / n;
            double u = q[0] + c->r * cos(t), v = q[1] + c->r * sin(t);
            out[2 * k] = cos(s[0]) * u - sin(s[0]) * v + s[1];
            out[2 * k + 1] = sin(s[0]) * u + cos(s[0]) * v + s[2];
            k++;
        }
    }
    return k;
}

/* Separating-axis test of two convex polygons: overlap deeper than `tol`? */
static int sat_overlap(const double *p, int np, const double *q, int nq, double tol)
{
    for (int side = 0; side < 2; side++) {
        const double *a = side ? q : p;
        int na = side ? nq : np;
        for (int i = 0; i < na; i++) {
            int j = (i + 1) % na;
            double nx = a[2 * j + 1] - a[2 * i + 1], ny = a[2 * i] - a[2 * j];
            double len = hypot(nx, ny);
            if (len == 0)
                continue;
            nx /= len;
            ny /= len;
            double pmin = INFINITY, pmax = -INFINITY, qmin = INFINITY, qmax = -INFINITY;
            for (int k = 0; k < np; k++) {
                double d = nx * p[2 * k] + ny * p[2 * k + 1];
                pmin = fmin(pmin, d);
                pmax = fmax(pmax, d);
            }
            for (int k = 0; k < nq; k++) {
                double d = nx * q[2 * k] + ny * q[2 * k + 1];
                qmin = fmin(qmin, d);
                qmax = fmax(qmax, d);
            }
            if (pmax < qmin + tol || qmax < pmin + tol)
                return 0;
        }
    }
    return 1;
}

static int parts_touch(const struct lk_fab *f, int i, const double si[3], int j,
                       const double sj[3], double tol)
{
    double p[2 * 34], q[2 * 34];
    for (int a = 0; a < f->parts[i].n_caps; a++) {
        int np = capsule_polygon(&f->parts[i].caps[a], si, 16, p);
        for (int b = 0; b < f->parts[j].n_caps; b++) {
            int nq = capsule_polygon(&f->parts[j].caps[b], sj, 16, q);
            if (sat_overlap(p, np, q, nq, tol))
                return 1;
        }
    }
    return 0;
}

static int load(const char *rel, struct lk_assembly *a)
{
    struct lk_error err;
    lk_error_clear(&err);
    return lk_io_read_assembly_file(test_path(test_shared_dir(), rel), a, &err);
}

TEST(fab_satyr_layers)
{
    struct lk_assembly a;
    ASSERT_EQ(load("characters/satyr-leg.json", &a), 0);
    struct lk_fab f;
    struct lk_error err;
    lk_error_clear(&err);
    struct lk_fab_options o = {.bar_width = 12, .boss_radius = 9};
    ASSERT_EQ(lk_fab_init(&f, &a, &o, &err), 0);
    ASSERT_EQ(f.n_parts, a.n_comps);
    ASSERT_NEAR(f.bar_width, 12, 0);
    ASSERT_NEAR(f.boss_radius, 9, 0);
    struct lk_motion m;
    ASSERT_EQ(lk_simulate(&a, NULL, &m, &err), 0);
    struct lk_fab_collisions col;
    ASSERT_EQ(lk_fab_collide(&f, &a, &m, &col), 0);
    ASSERT_EQ(col.samples, 100);
    /* Pinned neighbours overlap at their pins. */
    int thigh = lk_assembly_find_component(&a, "thigh"),
        shin = lk_assembly_find_component(&a, "shin");
    int found = 0;
    for (int k = 0; k < col.n; k++)
        if (col.items[k].kind == LK_FAB_OVERLAP && col.items[k].a == thigh &&
            col.items[k].b == shin)
            found = 1;
    ASSERT(found);
    struct lk_fab_layers lay;
    ASSERT_EQ(lk_fab_assign_layers(&col, a.n_comps, 0, &lay), 0);
    ASSERT_EQ(lay.n_unresolved, 0);
    ASSERT(lay.exact);
    ASSERT(lay.n_layers >= lay.lower_bound && lay.n_layers >= 2);
    /* Independent check: no two parts on one layer touch at any sample. */
    int same = 0;
    for (int s = 0; s < m.solved; s++) {
        const double *st = m.states + (size_t)s * a.n_comps * 3;
        for (int i = 0; i < a.n_comps; i++)
            for (int j = i + 1; j < a.n_comps; j++) {
                if (lay.layer[i] != lay.layer[j] || f.parts[i].n_outline ||
                    f.parts[j].n_outline)
                    continue;
                same++;
                if (parts_touch(&f, i, st + 3 * i, j, st + 3 * j, 1e-9))
                    TEST_FAIL("sample %d: %s and %s share layer %d and overlap", s,
                              a.comps[i].id, a.comps[j].id, lay.layer[i]);
            }
    }
    /* And overlapping parts were found by both tests alike where they do touch. */
    const double *st = m.states;
    ASSERT(parts_touch(&f, thigh, st + 3 * thigh, shin, st + 3 * shin, 1e-9));
    ASSERT(lk_fab_overlap(&f, thigh, st + 3 * thigh, shin, st + 3 * shin) > 0);
    (void)same;
    lk_fab_layers_release(&lay);
    lk_fab_collisions_release(&col);
    lk_motion_release(&m);
    lk_fab_release(&f);
    lk_assembly_release(&a);
    return 0;
}

static struct lk_fab_conflict ov(int a, int b)
{
    struct lk_fab_conflict c = {LK_FAB_OVERLAP, a, b, -1, -1, 0, 1};
    return c;
}

static struct lk_fab_conflict pn(int a, int b, int c, int pin)
{
    struct lk_fab_conflict x = {LK_FAB_PIN, a, b, c, pin, 0, 1};
    return x;
}

TEST(fab_layer_search)
{
    /* A 5-cycle of overlaps needs 3 layers (odd cycle), found exactly. */
    struct lk_fab_conflict c5[5] = {ov(0, 1), ov(1, 2), ov(2, 3), ov(3, 4), ov(0, 4)};
    struct lk_fab_collisions col = {5, c5, 1};
    struct lk_fab_layers lay;
    ASSERT_EQ(lk_fab_assign_layers(&col, 5, 0, &lay), 0);
    ASSERT_EQ(lay.n_layers, 3);
    ASSERT_EQ(lay.lower_bound, 2);
    ASSERT(lay.exact);
    for (int k = 0; k < 5; k++)
        ASSERT(lay.layer[c5[k].a] != lay.layer[c5[k].b]);
    lk_fab_layers_release(&lay);

    /* A chain 0-1-2 pinned 0-1 and 1-2; part 2 crosses pin 0-1 and part 0 crosses pin 1-2:
     * 1 must sit in the middle. Part 3 overlaps everything. */
    struct lk_fab_conflict ch[] = {ov(0, 1),       ov(1, 2), ov(0, 2), pn(0, 1, 2, 0),
                                   pn(1, 2, 0, 1), ov(3, 0), ov(3, 1), ov(3, 2)};
    col.n = 8;
    col.items = ch;
    ASSERT_EQ(lk_fab_assign_layers(&col, 4, 0, &lay), 0);
    ASSERT_EQ(lay.n_layers, 4);
    ASSERT_EQ(lay.n_unresolved, 0);
    int l0 = lay.layer[0], l1 = lay.layer[1], l2 = lay.layer[2];
    ASSERT((l0 < l1 && l1 < l2) || (l2 < l1 && l1 < l0));
    lk_fab_layers_release(&lay);

    /* Three parts meeting pairwise, each crossing the pin of the other two: one of three
     * distinct layers is always between the others, so one conflict must stay. */
    struct lk_fab_conflict tri[] = {ov(0, 1),       ov(1, 2),       ov(0, 2),
                                    pn(0, 1, 2, 0), pn(1, 2, 0, 1), pn(0, 2, 1, 2)};
    col.n = 6;
    col.items = tri;
    ASSERT_EQ(lk_fab_assign_layers(&col, 3, 0, &lay), 0);
    ASSERT_EQ(lay.exact, 0);
    ASSERT_EQ(lay.n_unresolved, 1);
    ASSERT_EQ(lay.unresolved[0].kind, LK_FAB_PIN);
    ASSERT_EQ(lay.n_layers, 3);
    lk_fab_layers_release(&lay);

    /* No conflicts: one layer. */
    col.n = 0;
    ASSERT_EQ(lk_fab_assign_layers(&col, 6, 0, &lay), 0);
    ASSERT_EQ(lay.n_layers, 1);
    lk_fab_layers_release(&lay);
    return 0;
}

/* A two-pin bar of length `len` along x. */
static void bar_assembly(struct lk_assembly *a, double len)
{
    double s0[3] = {0, 0, 0}, q0[2] = {0, 0}, q1[2] = {len, 0};
    lk_assembly_init(a);
    a->samples = 8;
    int g = lk_assembly_add_component(a, "ground", s0, LK_ROLE_BODY, 1);
    int b = lk_assembly_add_component(a, "bar", s0, LK_ROLE_LINK, 0);
    a->comps[b].has_segment = 1;
    a->comps[b].segment[1][0] = len;
    int p = lk_assembly_add_pin(a, "p0", g, q0, b, q0);
    lk_assembly_add_motor_speed(a, "drive", p, 1, 0);
    lk_assembly_add_pin(a, "p1", b, q1, g, q1);
    a->driver = 0;
}

/* Sum of edge uses: every undirected edge of a closed solid top+bottom+walls... here the
 * top face alone: interior edges twice (opposite ways), boundary edges once. */
static int check_triangulation(const struct lk_fab_shape *s, double *area)
{
    int *t;
    int nt = lk_fab_triangulate(s, &t);
    if (nt < 0)
        return -1;
    int total = 0;
    for (int l = 0; l < s->n_loops; l++)
        total += s->loops[l].n;
    double *p = malloc((size_t)total * 2 * sizeof *p);
    int *start = malloc((size_t)s->n_loops * sizeof *start);
    for (int l = 0, k = 0; l < s->n_loops; l++) {
        start[l] = k;
        memcpy(p + 2 * k, s->loops[l].pts, (size_t)s->loops[l].n * 2 * sizeof *p);
        k += s->loops[l].n;
    }
    *area = 0;
    int bad = 0;
    for (int i = 0; i < nt; i++) {
        const double *a = p + 2 * t[3 * i], *b = p + 2 * t[3 * i + 1],
                     *c = p + 2 * t[3 * i + 2];
        double ar = 0.5 * ((b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]));
        if (ar < -1e-9)
            bad++;
        *area += ar;
    }
    /* Every boundary edge (in loop direction) is used by exactly one triangle, in the
     * same direction; every other directed edge is matched by its reverse. */
    for (int l = 0; l < s->n_loops && !bad; l++)
        for (int q = 0; q < s->loops[l].n; q++) {
            int u = start[l] + q, v = start[l] + (q + 1) % s->loops[l].n, uses = 0;
            for (int i = 0; i < nt; i++)
                for (int e = 0; e < 3; e++)
                    if (t[3 * i + e] == u && t[3 * i + (e + 1) % 3] == v)
                        uses++;
            if (uses != 1)
                bad++;
        }
    free(p);
    free(start);
    free(t);
    return bad;
}

TEST(fab_outline_area)
{
    struct lk_assembly a;
    bar_assembly(&a, 100);
    struct lk_fab f;
    struct lk_error err;
    lk_error_clear(&err);
    struct lk_fab_options o = {.bar_width = 10, .boss_radius = 8, .arc_segments = 96};
    ASSERT_EQ(lk_fab_init(&f, &a, &o, &err), 0);
    struct lk_fab_shape s;
    ASSERT_EQ(lk_fab_outline(&f, 1, 4, &s, &err), 0);
    /* One outer loop and two pin holes. */
    int outer = 0, holes = 0;
    for (int l = 0; l < s.n_loops; l++) {
        if (s.loops[l].pin >= 0)
            holes++;
        else if (!s.loops[l].is_hole)
            outer++;
    }
    ASSERT_EQ(outer, 1);
    ASSERT_EQ(holes, 2);
    /* Closed form: bar 100 x 10 plus two discs of radius 8 less the parts of the bar
     * inside them, less two holes of radius 2; polygons of 96 sides (area factor). */
    double n = 96, k = n / (2 * PI) * sin(2 * PI / n);      /* inscribed polygon / circle */
    double seg = 8 * 8 * asin(5.0 / 8) + 5 * sqrt(64 - 25); /* disc part over |v| < 5 */
    double half_disc_in_bar = seg; /* half of the disc's band |v| < 5 lies in the bar */
    double want = 100 * 10 + 2 * (PI * 64 * k) - 2 * half_disc_in_bar - 2 * PI * 4 * k;
    ASSERT_NEAR(s.area, want, 0.01 * want);
    ASSERT_NEAR(s.bbox[0], -8, 0.01);
    ASSERT_NEAR(s.bbox[2], 108, 0.01);
    double tri_area;
    ASSERT_EQ(check_triangulation(&s, &tri_area), 0);
    ASSERT_NEAR(tri_area, s.area, 1e-6 * s.area);
    lk_fab_shape_release(&s);
    /* A hole that does not fit its boss is refused with the part named. */
    ASSERT_EQ(lk_fab_outline(&f, 1, 17, &s, &err), LK_EINVAL);
    ASSERT_CONTAINS(err.text, "does not fit in the boss");
    lk_fab_release(&f);
    lk_assembly_release(&a);
    return 0;
}

TEST(fab_satyr_outlines_and_layout)
{
    struct lk_assembly a;
    ASSERT_EQ(load("characters/satyr-leg.json", &a), 0);
    struct lk_fab f;
    struct lk_error err;
    lk_error_clear(&err);
    ASSERT_EQ(lk_fab_init(&f, &a, NULL, &err), 0);
    struct lk_fab_shape sh[16];
    struct lk_fab_place pl[16];
    ASSERT(a.n_comps <= 16);
    for (int i = 0; i < a.n_comps; i++) {
        ASSERT_EQ(lk_fab_outline(&f, i, 0.5 * f.boss_radius, &sh[i], &err), 0);
        double ta;
        ASSERT_EQ(check_triangulation(&sh[i], &ta), 0);
        ASSERT_NEAR(ta, sh[i].area, 1e-6 * sh[i].area);
        ASSERT(sh[i].area > 0);
    }
    /* The body's outline is its 200 x 70 rectangle with two pin holes cut. */
    int body = lk_assembly_find_component(&a, "body");
    double hr = 0.25 * f.boss_radius, k = 48 / (2 * PI) * sin(2 * PI / 48);
    ASSERT_NEAR(sh[body].area, 200 * 70 - 2 * PI * hr * hr * k, 1e-6 * 14000);
    int n = lk_fab_layout(sh, a.n_comps, 400, 300, 5, pl, &err);
    ASSERT_EQ(n, 1);
    /* Placed boxes stay on the sheet and do not overlap. */
    for (int i = 0; i < a.n_comps; i++)
        lk_fab_shape_move(&sh[i], pl[i].angle, pl[i].dx, pl[i].dy);
    for (int i = 0; i < a.n_comps; i++) {
        ASSERT(sh[i].bbox[0] >= 5 - 1e-9 && sh[i].bbox[2] <= 395 + 1e-9);
        ASSERT(sh[i].bbox[1] >= 5 - 1e-9 && sh[i].bbox[3] <= 295 + 1e-9);
        for (int j = i + 1; j < a.n_comps; j++)
            ASSERT(sh[i].bbox[2] <= sh[j].bbox[0] || sh[j].bbox[2] <= sh[i].bbox[0] ||
                   sh[i].bbox[3] <= sh[j].bbox[1] || sh[j].bbox[3] <= sh[i].bbox[1]);
    }
    lk_error_clear(&err);
    ASSERT_EQ(lk_fab_layout(sh, a.n_comps, 100, 60, 5, pl, &err), LK_ERANGE);
    ASSERT_EQ(err.item, body);
    for (int i = 0; i < a.n_comps; i++)
        lk_fab_shape_release(&sh[i]);
    lk_fab_release(&f);
    lk_assembly_release(&a);
    return 0;
}
