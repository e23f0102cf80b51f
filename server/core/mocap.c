/*
 * Motion capture skeletons (core, liblk.a): forward kinematics, the body frame and plane
 * projection, cycle detection and periodic resampling, and the character builder
 * (include/lk/mocap.h; the conventions are in docs/FABRICATION.md, "BVH import"). The
 * parser that fills a struct lk_bvh is io's (server/io/bvh.c).
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <lapacke.h>

#include "core/internal.h"
#include "lk/mocap.h"

#define PI 3.14159265358979323846

/* ---------------------------------------------------------------- skeleton */

void lk_bvh_release(struct lk_bvh *b)
{
    if (!b)
        return;
    for (int i = 0; i < b->n_joints; i++)
        free(b->joints[i].name);
    free(b->joints);
    free(b->data);
    memset(b, 0, sizeof *b);
}

int lk_bvh_find_joint(const struct lk_bvh *b, const char *name)
{
    for (int i = 0; i < b->n_joints; i++)
        if (strcmp(b->joints[i].name, name) == 0)
            return i;
    return -1;
}

/* ---------------------------------------------------------------- kinematics */

static void mat_mul(const double a[9], const double b[9], double out[9])
{
    double r[9];
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++)
            r[3 * i + j] = a[3 * i] * b[j] + a[3 * i + 1] * b[3 + j] + a[3 * i + 2] * b[6 + j];
    memcpy(out, r, sizeof r);
}

static void mat_vec(const double a[9], const double v[3], double out[3])
{
    double r[3];
    for (int i = 0; i < 3; i++)
        r[i] = a[3 * i] * v[0] + a[3 * i + 1] * v[1] + a[3 * i + 2] * v[2];
    memcpy(out, r, sizeof r);
}

/* Rotation by `deg` degrees about axis 0, 1 or 2. */
static void axis_rot(int axis, double deg, double m[9])
{
    double c = cos(deg * PI / 180), s = sin(deg * PI / 180);
    memset(m, 0, 9 * sizeof *m);
    int i = (axis + 1) % 3, j = (axis + 2) % 3;
    m[4 * axis] = 1;
    m[3 * i + i] = c;
    m[3 * i + j] = -s;
    m[3 * j + i] = s;
    m[3 * j + j] = c;
}

int lk_bvh_pose(const struct lk_bvh *b, int frame, double *pos, double *rot)
{
    if (frame < 0 || frame >= b->n_frames)
        return LK_ERANGE;
    const double *row = b->data + (size_t)frame * b->n_channels;
    double *rw = rot ? rot : malloc((size_t)b->n_joints * 9 * sizeof *rw);
    if (!rw)
        return LK_ENOMEM;
    for (int i = 0; i < b->n_joints; i++) {
        const struct lk_bvh_joint *j = &b->joints[i];
        double t[3] = {j->offset[0], j->offset[1], j->offset[2]};
        double r[9] = {1, 0, 0, 0, 1, 0, 0, 0, 1}, m[9];
        for (int k = 0; k < j->n_channels; k++) {
            double v = row[j->first + k];
            int c = (int)j->channels[k];
            if (c < 3) {
                t[c] += v;
            } else {
                axis_rot(c - 3, v, m);
                mat_mul(r, m, r);
            }
        }
        if (j->parent < 0) {
            memcpy(pos + 3 * i, t, sizeof t);
            memcpy(rw + 9 * i, r, sizeof r);
        } else {
            double d[3];
            mat_vec(rw + 9 * j->parent, t, d);
            for (int k = 0; k < 3; k++)
                pos[3 * i + k] = pos[3 * j->parent + k] + d[k];
            mat_mul(rw + 9 * j->parent, r, rw + 9 * i);
        }
    }
    if (!rot)
        free(rw);
    return 0;
}

/* ---------------------------------------------------------------- import */

static double dot3(const double a[3], const double b[3])
{
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
}

static void cross3(const double a[3], const double b[3], double out[3])
{
    double r[3] = {a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2],
                   a[0] * b[1] - a[1] * b[0]};
    memcpy(out, r, sizeof r);
}

static int normalize3(double v[3])
{
    double n = sqrt(dot3(v, v));
    if (!(n > 1e-12))
        return -1;
    for (int k = 0; k < 3; k++)
        v[k] /= n;
    return 0;
}

/*
 * Eigen decomposition of a symmetric 3x3 matrix with LAPACK's dsyev: values ascending,
 * vectors as rows of `vec`. Column-major with a fixed workspace, so that LAPACKE neither
 * transposes nor allocates (a symmetric matrix reads the same in either order, and
 * column-major eigenvectors come out as the rows we want).
 */
int lk__sym_eigen3(const double m[9], double val[3], double vec[9])
{
    double work[64];
    memcpy(vec, m, 9 * sizeof *vec);
    lapack_int info = LAPACKE_dsyev_work(LAPACK_COL_MAJOR, 'V', 'U', 3, vec, 3, val, work,
                                         (lapack_int)(sizeof work / sizeof *work));
    return info == 0 ? 0 : info < 0 ? LK_EINVAL : LK_ENOCONVERGE;
}

struct importer {
    const struct lk_bvh *b;
    int n; /* chain joints */
    int *chain;
    double *body; /* n_frames x n x 3: chain positions in body coordinates */
    double axes[3][3];
};

/*
 * Body coordinates (forward, lateral, up) of every chain joint at every frame: positions
 * relative to the root, with the heading (the yaw of the root's local +X, the lateral
 * axis, about world +Y) removed. Right-handed: forward = lateral x up.
 */
int lk__bvh_body_coordinates(const struct lk_bvh *b, const int *chain, int n, double *out)
{
    int root = chain[0];
    while (b->joints[root].parent >= 0)
        root = b->joints[root].parent;
    double *pos = malloc((size_t)b->n_joints * 3 * sizeof *pos);
    double *rot = malloc((size_t)b->n_joints * 9 * sizeof *rot);
    if (!pos || !rot) {
        free(pos);
        free(rot);
        return LK_ENOMEM;
    }
    for (int f = 0; f < b->n_frames; f++) {
        lk_bvh_pose(b, f, pos, rot);
        const double *rr = rot + 9 * root;
        double up[3] = {0, 1, 0};
        double lat[3] = {rr[0], 0, rr[6]}, fwd[3];
        if (normalize3(lat)) { /* root X vertical: use its Z as forward */
            fwd[0] = rr[2];
            fwd[1] = 0;
            fwd[2] = rr[8];
            if (normalize3(fwd)) {
                fwd[0] = 0;
                fwd[2] = 1;
            }
            cross3(up, fwd, lat);
        }
        cross3(lat, up, fwd);
        for (int i = 0; i < n; i++) {
            const double *p = pos + 3 * chain[i], *r0 = pos + 3 * root;
            double d[3] = {p[0] - r0[0], p[1] - r0[1], p[2] - r0[2]};
            double *o = out + ((size_t)f * n + i) * 3;
            o[0] = dot3(d, fwd);
            o[1] = dot3(d, lat);
            o[2] = dot3(d, up);
        }
    }
    free(pos);
    free(rot);
    return 0;
}

static const double *body_at(const struct importer *im, int f, int i)
{
    return im->body + ((size_t)f * im->n + i) * 3;
}

/* The plane's axes for a named plane, in body coordinates. */
static void named_axes(enum lk_bvh_plane p, double ax[3][3])
{
    static const double fwd[3] = {1, 0, 0}, lat[3] = {0, 1, 0}, up[3] = {0, 0, 1};
    const double *x = p == LK_BVH_FRONTAL ? lat : fwd;
    const double *y = p == LK_BVH_TRANSVERSE ? lat : up;
    memcpy(ax[0], x, sizeof ax[0]);
    memcpy(ax[1], y, sizeof ax[1]);
    cross3(ax[0], ax[1], ax[2]);
}

/* Unit direction `u` of chain segment i -> i + 1 at frame f; -1 when it has no length. */
static int direction(const struct importer *im, int f, int i, double u[3])
{
    const double *p = body_at(im, f, i), *q = body_at(im, f, i + 1);
    for (int k = 0; k < 3; k++)
        u[k] = q[k] - p[k];
    return normalize3(u);
}

/*
 * Best-fit plane through the origin of the unit segment directions over frames
 * f0..f1: normal = eigenvector of the smallest eigenvalue of sum(u u^T). Oriented like
 * the nearest named plane, whose x axis projected into the plane is the new x axis.
 * Returns 0, or LK_ENOCONVERGE when the eigen solver fails.
 */
static int fit_plane(const struct importer *im, int f0, int f1, double ax[3][3])
{
    double m[9] = {0}, val[3], vec[9], u[3];
    for (int f = f0; f <= f1; f++)
        for (int i = 0; i + 1 < im->n; i++)
            if (direction(im, f, i, u) == 0)
                for (int r = 0; r < 3; r++)
                    for (int c = 0; c < 3; c++)
                        m[3 * r + c] += u[r] * u[c];
    int rc = lk__sym_eigen3(m, val, vec);
    if (rc)
        return rc;
    double n[3] = {vec[0], vec[1], vec[2]};
    double best = -1;
    enum lk_bvh_plane near = LK_BVH_SAGITTAL;
    for (int p = 0; p < 3; p++) {
        double na[3][3];
        named_axes((enum lk_bvh_plane)p, na);
        double d = fabs(dot3(n, na[2]));
        if (d > best) {
            best = d;
            near = (enum lk_bvh_plane)p;
        }
    }
    double na[3][3];
    named_axes(near, na);
    if (dot3(n, na[2]) < 0)
        for (int k = 0; k < 3; k++)
            n[k] = -n[k];
    double x[3];
    double d = dot3(na[0], n);
    for (int k = 0; k < 3; k++)
        x[k] = na[0][k] - d * n[k];
    if (normalize3(x)) {
        d = dot3(na[1], n);
        for (int k = 0; k < 3; k++)
            x[k] = na[1][k] - d * n[k];
        normalize3(x);
    }
    memcpy(ax[2], n, sizeof ax[2]);
    memcpy(ax[0], x, sizeof ax[0]);
    cross3(ax[2], ax[0], ax[1]);
    return 0;
}

/* Share of the segment-direction variance along the normal ax[2] over f0..f1. */
static double out_of_plane(const struct importer *im, int f0, int f1, double ax[3][3])
{
    double num = 0, den = 0, u[3];
    for (int f = f0; f <= f1; f++)
        for (int i = 0; i + 1 < im->n; i++)
            if (direction(im, f, i, u) == 0) {
                double d = dot3(u, ax[2]);
                num += d * d;
                den += 1;
            }
    return den > 0 ? num / den : 0;
}

static void project(const struct importer *im, const double *p, double out[2])
{
    out[0] = dot3(p, im->axes[0]);
    out[1] = dot3(p, im->axes[1]);
}

/*
 * Planar motor angles at every frame: rel[f * nb + i] is bone i's angle minus bone
 * i-1's (bone 0: minus the body's 0), each series unwrapped over the frames. Bone
 * directions are the projected segments J_i -> J_{i+1}.
 */
static void planar_angles(const struct importer *im, double *rel)
{
    int nb = im->n - 1, F = im->b->n_frames;
    double prev_abs[64];
    for (int f = 0; f < F; f++) {
        double ab[64];
        for (int i = 0; i < nb; i++) {
            double p[2], q[2];
            project(im, body_at(im, f, i), p);
            project(im, body_at(im, f, i + 1), q);
            ab[i] = atan2(q[1] - p[1], q[0] - p[0]);
            if (f > 0)
                ab[i] += 2 * PI * round((prev_abs[i] - ab[i]) / (2 * PI));
            prev_abs[i] = ab[i];
        }
        for (int i = 0; i < nb; i++)
            rel[(size_t)f * nb + i] = ab[i] - (i ? ab[i - 1] : 0);
    }
}

/* Pearson correlation of the angles at frames f and f + lag, over all frames and angles. */
static double lag_correlation(const double *rel, int F, int nb, int lag)
{
    double sx = 0, sy = 0, sxx = 0, syy = 0, sxy = 0;
    int n = 0;
    for (int f = 0; f + lag < F; f++)
        for (int i = 0; i < nb; i++) {
            double x = rel[(size_t)f * nb + i], y = rel[(size_t)(f + lag) * nb + i];
            sx += x;
            sy += y;
            sxx += x * x;
            syy += y * y;
            sxy += x * y;
            n++;
        }
    if (n < 2)
        return 0;
    double cov = sxy - sx * sy / n, vx = sxx - sx * sx / n, vy = syy - sy * sy / n;
    return vx > 0 && vy > 0 ? cov / sqrt(vx * vy) : 0;
}

/*
 * Period of the motor angles by autocorrelation. The series are differenced first
 * (angular velocity per frame), so that a slow drift or a one-off transition such as a
 * leading T-pose does not mask the oscillation; the variance-weighted (biased)
 * autocorrelation summed over all angles then has its first local maximum after its
 * first local minimum at the period. Returns the lag (0 if none) and the Pearson
 * correlation of the angles themselves at that lag.
 */
static int find_period(const double *rel, int F, int nb, double dt, double *r_out)
{
    int lag_min = (int)fmax(4, round(0.2 / dt));
    int G = F - 1, best = 0;
    *r_out = 0;
    if (F < 2 * lag_min + 4)
        return 0;
    double *d = malloc((size_t)G * nb * sizeof *d), *acf = calloc((size_t)F, sizeof *acf);
    if (!d || !acf)
        goto out;
    double mean[64] = {0}, var = 0;
    for (int f = 0; f < G; f++)
        for (int i = 0; i < nb; i++) {
            d[(size_t)f * nb + i] = rel[(size_t)(f + 1) * nb + i] - rel[(size_t)f * nb + i];
            mean[i] += d[(size_t)f * nb + i] / G;
        }
    for (int f = 0; f < G; f++)
        for (int i = 0; i < nb; i++) {
            double x = d[(size_t)f * nb + i] - mean[i];
            var += x * x;
        }
    if (!(var > 0))
        goto out;
    int lmax = G - (int)fmax(6, G / 8.0);
    for (int l = 1; l <= lmax; l++) {
        double s = 0;
        for (int f = 0; f + l < G; f++)
            for (int i = 0; i < nb; i++)
                s +=
                    (d[(size_t)f * nb + i] - mean[i]) * (d[(size_t)(f + l) * nb + i] - mean[i]);
        acf[l] = s / var;
    }
    int seen_min = 0;
    for (int l = 2; l < lmax; l++) {
        if (!seen_min && acf[l] < acf[l - 1] && acf[l] <= acf[l + 1])
            seen_min = 1;
        if (seen_min && l >= lag_min && acf[l] > 0.05 && acf[l] >= acf[l - 1] &&
            acf[l] >= acf[l + 1]) {
            best = l;
            break;
        }
    }
    if (best)
        *r_out = lag_correlation(rel, F, nb, best);
out:
    free(d);
    free(acf);
    return best;
}

/*
 * RMS distance of the chain joints between frames f and g, in body coordinates with the
 * chain's first joint as origin (the limb's own pose, not the trunk's sway).
 */
static double mismatch(const struct importer *im, int f, int g)
{
    double s = 0;
    const double *p0 = body_at(im, f, 0), *q0 = body_at(im, g, 0);
    for (int i = 1; i < im->n; i++) {
        const double *p = body_at(im, f, i), *q = body_at(im, g, i);
        double d[3] = {p[0] - p0[0] - q[0] + q0[0], p[1] - p0[1] - q[1] + q0[1],
                       p[2] - p0[2] - q[2] + q0[2]};
        s += dot3(d, d);
    }
    return sqrt(s / (im->n - 1));
}

/*
 * The start and length (within 10% of `P0`) that best close the loop: the smallest
 * mismatch between frame s and frame s + P. Returns the mismatch (INFINITY if none fits).
 */
static double close_loop(const struct importer *im, int P0, int *first, int *period)
{
    int F = im->b->n_frames, w = (int)fmax(2, P0 / 10.0);
    double best = INFINITY;
    for (int P = P0 - w; P <= P0 + w; P++) {
        if (P < 4)
            continue;
        for (int s = 0; s + P < F; s++) {
            double m = mismatch(im, s, s + P);
            if (m < best) {
                best = m;
                *first = s;
                *period = P;
            }
        }
    }
    return best;
}

/*
 * Values w[0..P) of one motor over the cycle, at frames first..first+P-1 with the seam
 * mismatch delta = v(first+P) - v(first) spread linearly, then the periodic cubic spline
 * through them evaluated at P j / N for j < N.
 */
static int resample(const double *w, int P, int N, double *out)
{
    double *m = calloc((size_t)P, sizeof *m), *rhs = malloc((size_t)P * sizeof *rhs);
    if (!m || !rhs) {
        free(m);
        free(rhs);
        return LK_ENOMEM;
    }
    for (int k = 0; k < P; k++)
        rhs[k] = 6 * (w[(k + 1) % P] - 2 * w[k] + w[(k + P - 1) % P]);
    /* M[k-1] + 4 M[k] + M[k+1] = rhs[k], cyclic; Gauss-Seidel contracts by 1/2 a sweep. */
    for (int it = 0; it < 200; it++) {
        double change = 0;
        for (int k = 0; k < P; k++) {
            double v = (rhs[k] - m[(k + P - 1) % P] - m[(k + 1) % P]) / 4;
            change = fmax(change, fabs(v - m[k]));
            m[k] = v;
        }
        if (change < 1e-15)
            break;
    }
    for (int j = 0; j < N; j++) {
        double x = (double)P * j / N;
        int k = (int)floor(x);
        if (k >= P)
            k = P - 1;
        double s = x - k;
        int k1 = (k + 1) % P;
        double a = 1 - s;
        out[j] = a * w[k] + s * w[k1] + ((a * a * a - a) * m[k] + (s * s * s - s) * m[k1]) / 6;
    }
    free(m);
    free(rhs);
    return 0;
}

static int build(struct importer *im, const struct lk_bvh_import_options *opt,
                 const double *rel, int first, int P, struct lk_assembly *a,
                 struct lk_bvh_import_report *rep, struct lk_error *err)
{
    const struct lk_bvh *b = im->b;
    int nb = im->n - 1, N = opt->samples > 0 ? opt->samples : 100, F = b->n_frames;
    double scale = opt->scale > 0 ? opt->scale : 1;
    double *w = malloc((size_t)P * sizeof *w), *ang = malloc((size_t)N * nb * sizeof *ang);
    double len[64], j1[2] = {0, 0}, alpha0[64];
    int rc = 0;
    if (!w || !ang) {
        rc = lk_error_set(err, LK_ENOMEM, -1, NULL, "out of memory");
        goto out;
    }
    for (int i = 0; i < nb; i++) {
        double v0 = rel[(size_t)first * nb + i], vend;
        if (first + P < F)
            vend = rel[(size_t)(first + P) * nb + i];
        else /* no frame after the cycle: extrapolate the last step */
            vend = 2 * rel[(size_t)(first + P - 1) * nb + i] -
                   rel[(size_t)(first + P - 2) * nb + i];
        double delta = vend - v0;
        delta -= 2 * PI * round(delta / (2 * PI));
        double shift = -2 * PI * round(v0 / (2 * PI)); /* start in (-pi, pi] */
        for (int k = 0; k < P; k++)
            w[k] = rel[(size_t)(first + k) * nb + i] + shift - delta * k / P;
        if (i < 16)
            rep->seam[i] = delta;
        double *tmp = malloc((size_t)N * sizeof *tmp);
        if (!tmp) {
            rc = lk_error_set(err, LK_ENOMEM, -1, NULL, "out of memory");
            goto out;
        }
        if ((rc = resample(w, P, N, tmp))) {
            free(tmp);
            lk_error_set(err, rc, -1, NULL, "out of memory");
            goto out;
        }
        for (int j = 0; j < N; j++)
            ang[(size_t)j * nb + i] = tmp[j];
        free(tmp);
    }
    for (int i = 0; i < nb; i++) {
        double s = 0;
        for (int k = 0; k < P; k++) {
            double p[2], q[2];
            project(im, body_at(im, first + k, i), p);
            project(im, body_at(im, first + k, i + 1), q);
            s += hypot(q[0] - p[0], q[1] - p[1]);
        }
        len[i] = scale * s / P;
        if (!(len[i] > 0)) {
            rc = lk_error_set(err, LK_EINVAL, -1, NULL,
                              "--chain: segment %s -> %s has no length in the plane",
                              b->joints[im->chain[i]].name, b->joints[im->chain[i + 1]].name);
            goto out;
        }
    }
    for (int k = 0; k < P; k++) {
        double p[2];
        project(im, body_at(im, first + k, 0), p);
        j1[0] += scale * p[0] / P;
        j1[1] += scale * p[1] / P;
    }
    lk_assembly_init(a);
    a->samples = N;
    if (opt->name && !(a->name = strdup(opt->name)))
        goto nomem;
    if (opt->units && !(a->units = strdup(opt->units)))
        goto nomem;
    double zero[3] = {0, 0, 0}, q0[2] = {0, 0};
    int body = lk_assembly_add_component(a, "body", zero, LK_ROLE_BODY, 1);
    if (body < 0)
        goto nomem;
    double x = j1[0], y = j1[1], total = 0;
    int prev = body;
    for (int i = 0; i < nb; i++) {
        alpha0[i] = (i ? alpha0[i - 1] : 0) + ang[i];
        double st[3] = {alpha0[i], x, y};
        const char *jn = b->joints[im->chain[i]].name;
        int c = lk_assembly_add_component(a, jn, st, LK_ROLE_BONE, 0);
        if (c < 0)
            goto nomem;
        a->comps[c].has_segment = 1;
        a->comps[c].segment[0][0] = a->comps[c].segment[0][1] = 0;
        a->comps[c].segment[1][0] = len[i];
        a->comps[c].segment[1][1] = 0;
        char pid[300];
        snprintf(pid, sizeof pid, "%s-joint", jn);
        double qa[2] = {i ? len[i - 1] : j1[0], i ? 0 : j1[1]};
        int p = lk_assembly_add_pin(a, pid, prev, qa, c, q0);
        if (p < 0)
            goto nomem;
        double *col = malloc((size_t)N * sizeof *col);
        if (!col)
            goto nomem;
        for (int j = 0; j < N; j++)
            col[j] = ang[(size_t)j * nb + i];
        int m = lk_assembly_add_motor_angles(a, pid, p, col, N);
        free(col);
        if (m < 0)
            goto nomem;
        x += len[i] * cos(alpha0[i]);
        y += len[i] * sin(alpha0[i]);
        total += len[i];
        prev = c;
    }
    double axle[2] = {j1[0] + 0.3 * total, j1[1] + 0.12 * total};
    double cst[3] = {0, axle[0], axle[1]};
    int crank = lk_assembly_add_component(a, "crank", cst, LK_ROLE_DRIVER, 0);
    if (crank < 0)
        goto nomem;
    a->comps[crank].has_segment = 1;
    memset(a->comps[crank].segment, 0, sizeof a->comps[crank].segment);
    a->comps[crank].segment[1][0] = 0.1 * total;
    int axp = lk_assembly_add_pin(a, "crank-axle", body, axle, crank, q0);
    if (axp < 0)
        goto nomem;
    int drv = lk_assembly_add_motor_speed(a, "driver", axp, 1, 0);
    if (drv < 0)
        goto nomem;
    a->driver = drv;
    double tip[2] = {len[nb - 1], 0};
    if (lk_assembly_add_marker(a, b->joints[im->chain[nb]].name, prev, tip) < 0)
        goto nomem;
    rc = lk_assembly_check(a, err);
    if (rc)
        lk_assembly_release(a);
    goto out;
nomem:
    lk_assembly_release(a);
    rc = lk_error_set(err, LK_ENOMEM, -1, NULL, "out of memory");
out:
    free(w);
    free(ang);
    return rc;
}

int lk_bvh_import(const struct lk_bvh *b, const struct lk_bvh_import_options *opt,
                  struct lk_assembly *out, struct lk_bvh_import_report *rep,
                  struct lk_error *err)
{
    struct lk_bvh_import_report dummy;
    struct importer im = {.b = b, .n = opt->n_chain};
    double *rel = NULL;
    int rc = 0, F = b->n_frames;
    if (!rep)
        rep = &dummy;
    memset(rep, 0, sizeof *rep);
    lk_assembly_init(out);
    if (opt->n_chain < 2 || opt->n_chain > 17)
        return lk_error_set(err, LK_EINVAL, -1, NULL, "--chain needs 2 to 17 joints, got %d",
                            opt->n_chain);
    if (opt->samples != 0 && (opt->samples < 8 || opt->samples > LK_MAX_SAMPLES))
        return lk_error_set(err, LK_EINVAL, -1, NULL, "samples must be 8 to %d",
                            LK_MAX_SAMPLES);
    im.chain = malloc((size_t)opt->n_chain * sizeof *im.chain);
    if (!im.chain)
        return lk_error_set(err, LK_ENOMEM, -1, NULL, "out of memory");
    for (int i = 0; i < opt->n_chain; i++) {
        im.chain[i] = lk_bvh_find_joint(b, opt->chain[i]);
        if (im.chain[i] < 0) {
            rc = lk_error_set(err, LK_ENOTFOUND, i, NULL,
                              "--chain: no joint named '%.60s' in the hierarchy (lines 1-%d)",
                              opt->chain[i], b->joints[b->n_joints - 1].line);
            goto out;
        }
        if (i > 0) {
            int p = b->joints[im.chain[i]].parent;
            while (p >= 0 && p != im.chain[i - 1])
                p = b->joints[p].parent;
            if (p < 0) {
                rc =
                    lk_error_set(err, LK_EINVAL, i, NULL,
                                 "--chain: '%.60s' (line %d) does not descend from '%.60s'",
                                 opt->chain[i], b->joints[im.chain[i]].line, opt->chain[i - 1]);
                goto out;
            }
        }
    }
    int first = opt->first, last = opt->last;
    if (first >= 0) {
        if (last >= F || last - first + 1 < 4) {
            rc = lk_error_set(err, LK_ERANGE, -1, NULL,
                              "--frames %d:%d: need 0 <= A, A + 3 <= B <= %d (the file has "
                              "%d frames)",
                              first, last, F - 1, F);
            goto out;
        }
    } else if (F < 12) {
        rc = lk_error_set(err, LK_ERANGE, -1, NULL,
                          "--cycle auto needs at least 12 frames, the file has %d", F);
        goto out;
    }
    im.body = malloc((size_t)F * im.n * 3 * sizeof *im.body);
    if (!im.body || (rc = lk__bvh_body_coordinates(b, im.chain, im.n, im.body))) {
        rc = LK_ENOMEM;
        lk_error_set(err, rc, -1, NULL, "out of memory");
        goto out;
    }
    int nb = im.n - 1;
    rel = malloc((size_t)F * nb * sizeof *rel);
    if (!rel) {
        rc = lk_error_set(err, LK_ENOMEM, -1, NULL, "out of memory");
        goto out;
    }
    if (opt->plane != LK_BVH_AUTO)
        named_axes(opt->plane, im.axes);
    else if ((rc = fit_plane(&im, first >= 0 ? first : 0, first >= 0 ? last : F - 1,
                             im.axes)))
        goto noplane;
    planar_angles(&im, rel);
    rep->autocorr_period = find_period(rel, F, nb, b->frame_time, &rep->autocorr_r);
    if (first < 0) {
        int P0 = rep->autocorr_period;
        if (!P0) {
            rc = lk_error_set(err, LK_ENOCLOSE, -1, NULL,
                              "--cycle auto: the motion shows no period; give --frames A:B");
            goto out;
        }
        /* The angles may repeat twice per cycle (a knee in jumping jacks): take a
         * multiple of the period when it closes the loop at least twice as well. */
        int period = 0;
        double best = close_loop(&im, P0, &first, &period);
        for (int k = 2; k <= 3 && k * P0 < F; k++) {
            int f2 = -1, p2 = 0;
            double m = close_loop(&im, k * P0, &f2, &p2);
            if (m < 0.5 * best) {
                best = m;
                first = f2;
                period = p2;
            }
        }
        if (first < 0 || !isfinite(best)) {
            rc = lk_error_set(err, LK_ENOCLOSE, -1, NULL,
                              "--cycle auto: no full cycle fits in the %d frames", F);
            goto out;
        }
        last = first + period - 1;
        rep->auto_cycle = 1;
        if (opt->plane == LK_BVH_AUTO) {
            if ((rc = fit_plane(&im, first, last, im.axes)))
                goto noplane;
            planar_angles(&im, rel);
        }
    }
    int P = last - first + 1;
    rep->first = first;
    rep->last = last;
    rep->period = P;
    rep->n_bones = nb;
    rep->loop_mismatch =
        first + P < F ? mismatch(&im, first, first + P) : mismatch(&im, first, last);
    memcpy(rep->axes, im.axes, sizeof im.axes);
    rep->out_of_plane = out_of_plane(&im, first, last, im.axes);
    rc = build(&im, opt, rel, first, P, out, rep, err);
    goto out;
noplane:
    lk_error_set(err, rc, -1, NULL, "--plane auto: the best-fit plane cannot be computed");
out:
    free(rel);
    free(im.body);
    free(im.chain);
    return rc;
}
