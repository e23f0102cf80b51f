/*
 * The STL plate (include/lk/export.h, LK_EXPORT_STL): binary STL, every part extruded to
 * the layer thickness at its place on the sheets (sheets side by side), watertight, and
 * below them a row of the hardware: a pin per pin joint and the spacers between layers.
 */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "io/export_internal.h"

static void stl_f32(struct lk__obuf *b, float v)
{
    unsigned char c[4];
    uint32_t u;
    memcpy(&u, &v, 4);
    for (int k = 0; k < 4; k++)
        c[k] = (unsigned char)(u >> (8 * k));
    lk__ob_bytes(b, c, 4);
}

static void stl_tri(struct lk__obuf *b, const double *p, const double *q, const double *r)
{
    double u[3] = {q[0] - p[0], q[1] - p[1], q[2] - p[2]};
    double v[3] = {r[0] - p[0], r[1] - p[1], r[2] - p[2]};
    double nrm[3] = {u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2],
                     u[0] * v[1] - u[1] * v[0]};
    double len = sqrt(nrm[0] * nrm[0] + nrm[1] * nrm[1] + nrm[2] * nrm[2]);
    for (int k = 0; k < 3; k++)
        stl_f32(b, len > 0 ? (float)(nrm[k] / len) : 0.0f);
    const double *pts[3] = {p, q, r};
    for (int t = 0; t < 3; t++)
        for (int k = 0; k < 3; k++)
            stl_f32(b, (float)pts[t][k]);
    unsigned char attr[2] = {0, 0};
    lk__ob_bytes(b, attr, 2);
}

/*
 * Pins and spacers sized to the layer stack: pin k joining parts on layers la and lb is a
 * shaft of the nominal hole diameter and length (|la - lb| + 1) T, through both parts;
 * every layer between them gets a spacer, a tube from the hole to the boss radius, T
 * high. Prisms of LK__EXPORT_HW_SEGMENTS sides.
 */
static void ring_point(double cx, double cy, double r, int k, double z, double out[3])
{
    double t = 2 * M_PI * (k % LK__EXPORT_HW_SEGMENTS) / LK__EXPORT_HW_SEGMENTS;
    out[0] = cx + r * cos(t);
    out[1] = cy + r * sin(t);
    out[2] = z;
}

/* A closed tube (ri > 0) or cylinder (ri == 0) standing on z = 0, h high. */
static uint32_t stl_tube(struct lk__obuf *b, double cx, double cy, double ri, double ro,
                         double h)
{
    uint32_t count = 0;
    double c0[3] = {cx, cy, 0}, c1[3] = {cx, cy, h};
    for (int k = 0; k < LK__EXPORT_HW_SEGMENTS; k++) {
        double o0[3], o1[3], O0[3], O1[3]; /* outer: bottom k, k+1; top k, k+1 */
        ring_point(cx, cy, ro, k, 0, o0);
        ring_point(cx, cy, ro, k + 1, 0, o1);
        ring_point(cx, cy, ro, k, h, O0);
        ring_point(cx, cy, ro, k + 1, h, O1);
        stl_tri(b, o0, o1, O1);
        stl_tri(b, o0, O1, O0);
        count += 2;
        if (ri > 0) {
            double i0[3], i1[3], I0[3], I1[3];
            ring_point(cx, cy, ri, k, 0, i0);
            ring_point(cx, cy, ri, k + 1, 0, i1);
            ring_point(cx, cy, ri, k, h, I0);
            ring_point(cx, cy, ri, k + 1, h, I1);
            stl_tri(b, i0, I1, i1); /* inner wall faces the axis */
            stl_tri(b, i0, I0, I1);
            stl_tri(b, O0, O1, I1); /* top annulus */
            stl_tri(b, O0, I1, I0);
            stl_tri(b, o0, i1, o1); /* bottom annulus */
            stl_tri(b, o0, i0, i1);
            count += 6;
        } else {
            stl_tri(b, c1, O0, O1);
            stl_tri(b, c0, o1, o0);
            count += 2;
        }
    }
    return count;
}

int lk__export_stl(const struct lk__export_job *j, struct lk__obuf *b, struct lk_error *err)
{
    char header[80];
    memset(header, 0, sizeof header);
    snprintf(header, sizeof header, "linkage parts plate: %d parts, thickness %.3f", j->n,
             j->T);
    lk__ob_bytes(b, header, 80);
    lk__ob_bytes(b, "\0\0\0\0", 4); /* triangle count, patched below */
    uint32_t count = 0;
    double sep = LK__EXPORT_SHEET_SEP;
    for (int i = 0; i < j->n; i++) {
        const struct lk_fab_shape *sh = &j->placed[i];
        double ox = j->place[i].sheet * (j->W + sep);
        int *tris;
        int nt = lk_fab_triangulate(sh, &tris);
        if (nt < 0)
            return lk_error_set(err, nt, i, NULL, "%s: cannot triangulate the outline",
                                lk__export_part_id(j, i));
        int total = 0;
        for (int l = 0; l < sh->n_loops; l++)
            total += sh->loops[l].n;
        double *v = malloc(((size_t)total + 1) * 3 * sizeof *v);
        if (!v) {
            free(tris);
            return lk_error_set(err, LK_ENOMEM, -1, NULL, "out of memory");
        }
        for (int l = 0, k = 0; l < sh->n_loops; l++)
            for (int q = 0; q < sh->loops[l].n; q++, k++) {
                v[3 * k] = sh->loops[l].pts[2 * q] + ox;
                v[3 * k + 1] = sh->loops[l].pts[2 * q + 1];
            }
        double top[3][3], bot[3][3];
        for (int t = 0; t < nt; t++) {
            for (int e = 0; e < 3; e++) {
                int k = tris[3 * t + e];
                top[e][0] = bot[e][0] = v[3 * k];
                top[e][1] = bot[e][1] = v[3 * k + 1];
                top[e][2] = j->T;
                bot[e][2] = 0;
            }
            stl_tri(b, top[0], top[1], top[2]);
            stl_tri(b, bot[0], bot[2], bot[1]);
            count += 2;
        }
        for (int l = 0, k0 = 0; l < sh->n_loops; k0 += sh->loops[l].n, l++) {
            int n = sh->loops[l].n;
            for (int q = 0; q < n; q++) {
                int a = k0 + q, c = k0 + (q + 1) % n;
                double p0[3] = {v[3 * a], v[3 * a + 1], 0}, q0[3] = {v[3 * c], v[3 * c + 1], 0};
                double p1[3] = {p0[0], p0[1], j->T}, q1[3] = {q0[0], q0[1], j->T};
                stl_tri(b, p0, q0, q1);
                stl_tri(b, p0, q1, p1);
                count += 2;
            }
        }
        free(v);
        free(tris);
    }
    /* The hardware in a row below the sheets. */
    double ro = j->f->boss_radius, ri = 0.5 * j->hole, x = ro;
    for (int k = 0; k < j->a->n_pins; k++) {
        int gap = lk__export_pin_gap(j, k);
        count += stl_tube(b, x, -(ro + j->gap), 0, 0.5 * j->pin_d, (gap + 1) * j->T);
        x += 2 * ro + j->gap;
        for (int s = 0; s + 1 < gap; s++) {
            count += stl_tube(b, x, -(ro + j->gap), ri, ro, j->T);
            x += 2 * ro + j->gap;
        }
    }
    if (!b->failed)
        for (int k = 0; k < 4; k++)
            b->s[80 + k] = (char)(count >> (8 * k));
    return 0;
}
