/*
 * Plane geometry shared by the fabrication files of the core (include/lk/fab.h):
 * fab_parts.c (parts and their collisions), fab_union.c (part outlines), fab_layers.c,
 * fab_triangulate.c and fab_layout.c. Small enough to be inlined where the collision
 * test runs them for every pair of parts at every sample, hence static inline here
 * rather than functions of their own file. Points are double[2]; polygons are arrays
 * of n (x, y) pairs, not repeating the first point. Pure functions, safe from any thread.
 */
#ifndef LK_FAB_INTERNAL_H
#define LK_FAB_INTERNAL_H

#include <math.h>
#include <stddef.h>

#define PI 3.14159265358979323846

static inline double dot2(const double a[2], const double b[2])
{
    return a[0] * b[0] + a[1] * b[1];
}

static inline double cross2(double ax, double ay, double bx, double by)
{
    return ax * by - ay * bx;
}

/* Nearest point of segment a-b to p, and the distance. `near` may be NULL. */
static inline double point_seg(const double p[2], const double a[2], const double b[2],
                               double near[2])
{
    double d[2] = {b[0] - a[0], b[1] - a[1]}, w[2] = {p[0] - a[0], p[1] - a[1]};
    double l2 = dot2(d, d), t = l2 > 0 ? dot2(w, d) / l2 : 0;
    t = t < 0 ? 0 : t > 1 ? 1 : t;
    double q[2] = {a[0] + t * d[0], a[1] + t * d[1]};
    if (near) {
        near[0] = q[0];
        near[1] = q[1];
    }
    return hypot(p[0] - q[0], p[1] - q[1]);
}

/* Do segments a-b and c-d cross properly (each strictly separates the other's ends)? */
static inline int seg_cross(const double a[2], const double b[2], const double c[2],
                            const double d[2])
{
    double d1 = cross2(b[0] - a[0], b[1] - a[1], c[0] - a[0], c[1] - a[1]);
    double d2 = cross2(b[0] - a[0], b[1] - a[1], d[0] - a[0], d[1] - a[1]);
    double d3 = cross2(d[0] - c[0], d[1] - c[1], a[0] - c[0], a[1] - c[1]);
    double d4 = cross2(d[0] - c[0], d[1] - c[1], b[0] - c[0], b[1] - c[1]);
    return ((d1 > 0 && d2 < 0) || (d1 < 0 && d2 > 0)) &&
           ((d3 > 0 && d4 < 0) || (d3 < 0 && d4 > 0));
}

/* Distance between segments a-b and c-d (0 when they cross). */
static inline double seg_seg(const double a[2], const double b[2], const double c[2],
                             const double d[2])
{
    if (seg_cross(a, b, c, d))
        return 0;
    double m = point_seg(a, c, d, NULL);
    m = fmin(m, point_seg(b, c, d, NULL));
    m = fmin(m, point_seg(c, a, b, NULL));
    return fmin(m, point_seg(d, a, b, NULL));
}

/* Crossing-number test: is p inside polygon `pts` (n points)? */
static inline int point_in_poly(const double p[2], const double *pts, int n)
{
    int in = 0;
    for (int i = 0, j = n - 1; i < n; j = i++) {
        const double *a = pts + 2 * i, *b = pts + 2 * j;
        if ((a[1] > p[1]) != (b[1] > p[1]) &&
            p[0] < (b[0] - a[0]) * (p[1] - a[1]) / (b[1] - a[1]) + a[0])
            in = !in;
    }
    return in;
}

/* Signed distance from segment a-b to a polygon: negative (-1) when it reaches inside. */
static inline double seg_poly(const double a[2], const double b[2], const double *pts, int n)
{
    if (point_in_poly(a, pts, n) || point_in_poly(b, pts, n))
        return -1;
    double m = INFINITY;
    for (int i = 0, j = n - 1; i < n; j = i++)
        m = fmin(m, seg_seg(a, b, pts + 2 * j, pts + 2 * i));
    return m > 0 ? m : -1;
}

/* Local point q to world: rotate by s[0], then translate by (s[1], s[2]). */
static inline void xform(const double s[3], const double q[2], double out[2])
{
    double c = cos(s[0]), sn = sin(s[0]);
    double u = q[0], v = q[1];
    out[0] = c * u - sn * v + s[1];
    out[1] = sn * u + c * v + s[2];
}

/* Signed area of polygon `v` (n points): positive when counter-clockwise. */
static inline double loop_area(const double *v, int n)
{
    double s = 0;
    for (int i = 0, j = n - 1; i < n; j = i++)
        s += cross2(v[2 * j], v[2 * j + 1], v[2 * i], v[2 * i + 1]);
    return 0.5 * s;
}

#endif
