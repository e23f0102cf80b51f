/*
 * Test fixtures: four-bars in closed form, rigid transforms of assemblies, shared
 * characters.
 */
#include <math.h>
#include <stdio.h>

#include "../test.h"
#include "fixtures.h"
#include "lk/io.h"

int fx_fourbar(struct lk_assembly *a, double la, double lb, double lc, double ld,
               double theta0, int branch, int samples)
{
    double bx = la * cos(theta0), by = la * sin(theta0);
    double ex = ld - bx, ey = -by, r = hypot(ex, ey);
    if (r > lb + lc || r < fabs(lb - lc))
        return -1;
    /* C on circle(B, b) and circle(O4, c). */
    double along = (lb * lb - lc * lc + r * r) / (2 * r);
    double h = sqrt(fmax(0, lb * lb - along * along));
    double ux = ex / r, uy = ey / r;
    double cx = bx + along * ux - branch * h * uy, cy = by + along * uy + branch * h * ux;
    double th3 = atan2(cy - by, cx - bx), th4 = atan2(cy, cx - ld);
    lk_assembly_init(a);
    a->samples = samples;
    double z[3] = {0, 0, 0};
    lk_assembly_add_component(a, "ground", z, LK_ROLE_BODY, 1);
    double s1[3] = {theta0, 0, 0}, s2[3] = {th3, bx, by}, s3[3] = {th4, ld, 0};
    lk_assembly_add_component(a, "crank", s1, LK_ROLE_DRIVER, 0);
    lk_assembly_add_component(a, "coupler", s2, LK_ROLE_LINK, 0);
    lk_assembly_add_component(a, "rocker", s3, LK_ROLE_BONE, 0);
    double o[2] = {0, 0}, pa[2] = {la, 0}, pd[2] = {ld, 0}, pb[2] = {lb, 0}, pc[2] = {lc, 0};
    lk_assembly_add_pin(a, "axle", 0, o, 1, o);
    lk_assembly_add_pin(a, "crank-coupler", 1, pa, 2, o);
    lk_assembly_add_pin(a, "ground-rocker", 0, pd, 3, o);
    lk_assembly_add_pin(a, "coupler-rocker", 2, pb, 3, pc);
    a->driver = lk_assembly_add_motor_speed(a, "driver", 0, 1.0, theta0);
    lk_assembly_add_marker(a, "tip", 2, pb);
    return 0;
}

static void xform_point(double q[2], double s)
{
    q[0] *= s;
    q[1] *= s;
}

void fx_transform(struct lk_assembly *a, double s, double th, double tx, double ty)
{
    double c = cos(th), sn = sin(th);
    for (int i = 0; i < a->n_comps; i++) {
        double *st = a->comps[i].state;
        double x = st[1], y = st[2];
        st[0] += th;
        st[1] = s * (c * x - sn * y) + tx;
        st[2] = s * (sn * x + c * y) + ty;
        if (a->comps[i].has_segment) {
            xform_point(a->comps[i].segment[0], s);
            xform_point(a->comps[i].segment[1], s);
        }
        for (int k = 0; k < a->comps[i].n_outline; k++)
            xform_point(a->comps[i].outline + 2 * k, s);
    }
    for (int k = 0; k < a->n_pins; k++) {
        xform_point(a->pins[k].qa, s);
        xform_point(a->pins[k].qb, s);
    }
    for (int k = 0; k < a->n_markers; k++)
        xform_point(a->markers[k].q, s);
    struct lk_target *t = &a->target;
    t->characteristic_length *= s;
    for (int k = 0; k < t->n_states; k++)
        for (int j = 0; j < t->samples; j++) {
            double *p = t->states[k].data + 3 * j, x = p[1], y = p[2];
            p[0] += th;
            p[1] = s * (c * x - sn * y) + tx;
            p[2] = s * (sn * x + c * y) + ty;
        }
    for (int k = 0; k < t->n_markers; k++)
        for (int j = 0; j < t->samples; j++) {
            double *p = t->markers[k].data + 2 * j, x = p[0], y = p[1];
            p[0] = s * (c * x - sn * y) + tx;
            p[1] = s * (sn * x + c * y) + ty;
        }
}

int fx_character(struct lk_assembly *a, const char *name)
{
    char path[512];
    struct lk_error err;
    snprintf(path, sizeof path, "%s/characters/%s", test_shared_dir(), name);
    if (lk_io_read_assembly_file(path, a, &err) != 0) {
        fprintf(stderr, "  cannot load %s: %s: %s\n", path, err.path, err.text);
        return -1;
    }
    return 0;
}
