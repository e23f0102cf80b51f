/*
 * Reach (FORMAT.md): the skeleton of the input character placed at every sample, and
 * the distance of a mechanism's pins from it. See lk/reach.h for the definition.
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "core/internal.h"
#include "lk/reach.h"

void lk_skeleton_release(struct lk_skeleton *sk)
{
    free(sk->segments);
    free(sk->outline_start);
    free(sk->outline_len);
    free(sk->vertices);
    memset(sk, 0, sizeof *sk);
}

/* Local points (pin ends between input components, markers) of component c into pts. */
static int local_points(const struct lk_assembly *a, const int *input, int c, double *pts)
{
    int n = 0;
    for (int k = 0; k < a->n_pins; k++) {
        const struct lk_pin *p = &a->pins[k];
        if (!input[p->a] || !input[p->b])
            continue;
        if (p->a == c) {
            pts[2 * n] = p->qa[0];
            pts[2 * n + 1] = p->qa[1];
            n++;
        }
        if (p->b == c) {
            pts[2 * n] = p->qb[0];
            pts[2 * n + 1] = p->qb[1];
            n++;
        }
    }
    for (int k = 0; k < a->n_markers; k++)
        if (a->markers[k].component == c) {
            pts[2 * n] = a->markers[k].q[0];
            pts[2 * n + 1] = a->markers[k].q[1];
            n++;
        }
    return n;
}

int lk_skeleton_init(struct lk_skeleton *sk, const struct lk_assembly *a,
                     const struct lk_target *t)
{
    memset(sk, 0, sizeof *sk);
    if (t->samples < 1 || !(t->characteristic_length > 0))
        return LK_EINVAL;
    int n = a->n_comps, N = t->samples, rc = LK_ENOMEM;
    int *input = calloc((size_t)n + 1, sizeof *input);
    const struct lk_track **track = calloc((size_t)n + 1, sizeof *track);
    double *pts = malloc(((size_t)2 * a->n_pins + a->n_markers + 1) * 2 * sizeof *pts);
    if (!input || !track || !pts)
        goto out;
    for (int i = 0; i < n; i++) {
        track[i] = lk_target_state(t, a->comps[i].id);
        input[i] = track[i] != NULL;
    }
    /* Count first, then fill. */
    int segs = 0, outl = 0, verts = 0;
    for (int i = 0; i < n; i++) {
        if (!input[i])
            continue;
        int k = local_points(a, input, i, pts);
        segs += k * (k - 1) / 2;
        if (a->comps[i].n_outline >= 3) {
            outl++;
            verts += a->comps[i].n_outline;
        }
    }
    sk->samples = N;
    sk->L0 = t->characteristic_length;
    sk->n_segments = segs;
    sk->n_outlines = outl;
    sk->n_vertices = verts;
    sk->segments = malloc(((size_t)N * segs * 4 + 1) * sizeof *sk->segments);
    sk->vertices = malloc(((size_t)N * verts * 2 + 1) * sizeof *sk->vertices);
    sk->outline_start = malloc(((size_t)outl + 1) * sizeof *sk->outline_start);
    sk->outline_len = malloc(((size_t)outl + 1) * sizeof *sk->outline_len);
    if (!sk->segments || !sk->vertices || !sk->outline_start || !sk->outline_len) {
        lk_skeleton_release(sk);
        goto out;
    }
    int s = 0, o = 0, v = 0;
    for (int i = 0; i < n; i++) {
        if (!input[i])
            continue;
        int k = local_points(a, input, i, pts);
        const struct lk_component *c = &a->comps[i];
        for (int j = 0; j < N; j++) {
            const double *st = track[i]->data + 3 * j;
            int ss = s;
            for (int p = 0; p < k; p++)
                for (int q = p + 1; q < k; q++) {
                    double *seg = sk->segments + ((size_t)j * segs + ss) * 4;
                    lk_world_point(st, pts + 2 * p, seg);
                    lk_world_point(st, pts + 2 * q, seg + 2);
                    ss++;
                }
            for (int p = 0; c->n_outline >= 3 && p < c->n_outline; p++)
                lk_world_point(st, c->outline + 2 * p,
                               sk->vertices + ((size_t)j * verts + v + p) * 2);
        }
        s += k * (k - 1) / 2;
        if (c->n_outline >= 3) {
            sk->outline_start[o] = v;
            sk->outline_len[o] = c->n_outline;
            o++;
            v += c->n_outline;
        }
    }
    rc = 0;
out:
    free(input);
    free(track);
    free(pts);
    return rc;
}

/* Distance from p to segment (x0, y0)-(x1, y1). */
static double segment_distance(const double *seg, const double p[2])
{
    double dx = seg[2] - seg[0], dy = seg[3] - seg[1], l2 = dx * dx + dy * dy;
    double u = l2 > 0 ? ((p[0] - seg[0]) * dx + (p[1] - seg[1]) * dy) / l2 : 0;
    u = u < 0 ? 0 : u > 1 ? 1 : u;
    return hypot(p[0] - seg[0] - u * dx, p[1] - seg[1] - u * dy);
}

double lk_skeleton_distance(const struct lk_skeleton *sk, int j, const double p[2])
{
    double best = INFINITY;
    const double *seg = sk->segments + (size_t)j * sk->n_segments * 4;
    for (int s = 0; s < sk->n_segments; s++)
        best = fmin(best, segment_distance(seg + 4 * s, p));
    const double *vx = sk->vertices + (size_t)j * sk->n_vertices * 2;
    for (int o = 0; o < sk->n_outlines; o++) {
        const double *poly = vx + 2 * sk->outline_start[o];
        int nv = sk->outline_len[o], inside = 0;
        for (int i = 0, k = nv - 1; i < nv; k = i++) {
            const double *a = poly + 2 * i, *b = poly + 2 * k;
            if ((a[1] > p[1]) != (b[1] > p[1]) &&
                p[0] < (b[0] - a[0]) * (p[1] - a[1]) / (b[1] - a[1]) + a[0])
                inside = !inside;
            double seg4[4] = {a[0], a[1], b[0], b[1]};
            best = fmin(best, segment_distance(seg4, p));
        }
        if (inside)
            return 0;
    }
    return best;
}

int lk_skeleton_reach(const struct lk_skeleton *sk, const struct lk_assembly *a,
                      const struct lk_motion *m, double *reach, double *reach_rms)
{
    if (m->samples != sk->samples || m->solved != m->samples || m->n_comps != a->n_comps)
        return LK_EINVAL;
    double worst = 0, sum = 0;
    long count = 0;
    if (sk->n_segments == 0 && sk->n_outlines == 0) {
        /* Nothing to measure against: no input component has two points. */
        *reach = *reach_rms = 0;
        return 0;
    }
    for (int j = 0; j < m->samples; j++) {
        const double *st = m->states + (size_t)j * m->n_comps * 3;
        for (int k = 0; k < a->n_pins; k++) {
            double w[2];
            lk_world_point(st + 3 * a->pins[k].a, a->pins[k].qa, w);
            double d = lk_skeleton_distance(sk, j, w) / sk->L0;
            worst = fmax(worst, d);
            sum += d * d;
            count++;
        }
    }
    *reach = worst;
    *reach_rms = count ? sqrt(sum / count) : 0;
    return 0;
}

int lk_reach(const struct lk_assembly *a, const struct lk_motion *m,
             const struct lk_target *t, double *reach, double *reach_rms)
{
    struct lk_skeleton sk;
    int rc = lk_skeleton_init(&sk, a, t);
    if (rc)
        return rc;
    rc = lk_skeleton_reach(&sk, a, m, reach, reach_rms);
    lk_skeleton_release(&sk);
    return rc;
}
