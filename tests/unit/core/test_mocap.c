/*
 * Tests of the motion capture core (server/core/mocap.c) that the BVH tests
 * (tests/unit/io/test_bvh.c) do not reach: the plane fit's eigen solver, LAPACK's dsyev
 * since it replaced a hand-written Jacobi solver, against closed forms and against that
 * Jacobi solver (kept below as the reference) on the scatter matrices of the shared BVH
 * files and on random ones, and the importer's plane and out-of-plane share against the
 * reference.
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "../test.h"
#include "core/internal.h"
#include "lk/bvh.h"
#include "lk/rng.h"

/* Rotate the pairs (x_i, x_j) of `m` by (c, s): x_i = m[k * along + i * across]. */
static void rotate(double *m, int i, int j, int along, int across, double c, double s)
{
    for (int k = 0; k < 3; k++) {
        double *x = m + k * along + i * across, *y = m + k * along + j * across;
        double xi = *x, yj = *y;
        *x = c * xi - s * yj;
        *y = s * xi + c * yj;
    }
}

/*
 * The reference: the Jacobi-rotation solver mocap.c (then server/io/bvh.c) used before
 * LAPACKE_dsyev, with the same arithmetic (its three rotation loops are rotate() here).
 * Values ascending, vectors as rows of `vec`.
 */
static void jacobi_eigen3(const double m_in[9], double val[3], double vec[9])
{
    double a[9], v[9] = {1, 0, 0, 0, 1, 0, 0, 0, 1};
    memcpy(a, m_in, sizeof a);
    for (int sweep = 0; sweep < 50; sweep++) {
        double off = fabs(a[1]) + fabs(a[2]) + fabs(a[5]);
        if (off < 1e-15 * (fabs(a[0]) + fabs(a[4]) + fabs(a[8]) + 1e-300))
            break;
        for (int p = 0; p < 2; p++)
            for (int q = p + 1; q < 3; q++) {
                double apq = a[3 * p + q];
                if (fabs(apq) < 1e-300)
                    continue;
                double theta = (a[3 * q + q] - a[3 * p + p]) / (2 * apq);
                double t = (theta >= 0 ? 1 : -1) / (fabs(theta) + sqrt(theta * theta + 1));
                double c = 1 / sqrt(t * t + 1), s = t * c;
                rotate(a, p, q, 3, 1, c, s); /* columns p, q of a */
                rotate(a, p, q, 1, 3, c, s); /* rows p, q */
                rotate(v, p, q, 3, 1, c, s);
            }
    }
    int idx[3] = {0, 1, 2};
    for (int i = 0; i < 3; i++)
        for (int j = i + 1; j < 3; j++)
            if (a[4 * idx[j]] < a[4 * idx[i]]) {
                int t = idx[i];
                idx[i] = idx[j];
                idx[j] = t;
            }
    for (int i = 0; i < 3; i++) {
        val[i] = a[4 * idx[i]];
        for (int k = 0; k < 3; k++)
            vec[3 * i + k] = v[3 * k + idx[i]];
    }
}

static double dot3(const double *a, const double *b)
{
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
}

/* |M v - lambda v| for every pair, and rows orthonormal: the decomposition is one. */
static int check_decomposition(const double m[9], const double val[3], const double vec[9],
                               double tol)
{
    for (int i = 0; i < 3; i++) {
        const double *v = vec + 3 * i;
        for (int r = 0; r < 3; r++)
            ASSERT_NEAR(dot3(m + 3 * r, v), val[i] * v[r], tol);
        for (int j = 0; j < 3; j++)
            ASSERT_NEAR(dot3(v, vec + 3 * j), i == j, 1e-14);
    }
    ASSERT(val[0] <= val[1] && val[1] <= val[2]);
    return 0;
}

/* M = R diag(d) R^T; LAPACK gives d back and R's columns up to sign. */
TEST(mocap_eigen3_closed_form)
{
    double c1 = cos(0.3), s1 = sin(0.3), c2 = cos(-0.7), s2 = sin(-0.7), c3 = cos(1.1),
           s3 = sin(1.1);
    double rz[9] = {c1, -s1, 0, s1, c1, 0, 0, 0, 1}, rx[9] = {1, 0, 0, 0, c2, -s2, 0, s2, c2};
    double ry[9] = {c3, 0, s3, 0, 1, 0, -s3, 0, c3}, t[9] = {0}, r[9] = {0};
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++)
            for (int k = 0; k < 3; k++)
                t[3 * i + j] += rz[3 * i + k] * rx[3 * k + j];
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++)
            for (int k = 0; k < 3; k++)
                r[3 * i + j] += t[3 * i + k] * ry[3 * k + j];
    const double d[3] = {4.0, 0.25, 1.5}; /* unsorted on purpose */
    double m[9] = {0}, val[3], vec[9];
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++)
            for (int k = 0; k < 3; k++)
                m[3 * i + j] += r[3 * i + k] * d[k] * r[3 * j + k];
    ASSERT_EQ(lk__sym_eigen3(m, val, vec), 0);
    const int order[3] = {1, 2, 0}; /* ascending: 0.25, 1.5, 4 */
    for (int i = 0; i < 3; i++) {
        ASSERT_NEAR(val[i], d[order[i]], 1e-14);
        double col[3] = {r[order[i]], r[3 + order[i]], r[6 + order[i]]};
        ASSERT_NEAR(fabs(dot3(vec + 3 * i, col)), 1, 1e-14);
    }
    if (check_decomposition(m, val, vec, 1e-14))
        return 1;

    /* [[2,1,0],[1,2,0],[0,0,5]]: eigenvalues 1, 3, 5 with (1,-1,0)/sqrt2, (1,1,0)/sqrt2, z. */
    double m2[9] = {2, 1, 0, 1, 2, 0, 0, 0, 5};
    ASSERT_EQ(lk__sym_eigen3(m2, val, vec), 0);
    ASSERT_NEAR(val[0], 1, 1e-15);
    ASSERT_NEAR(val[1], 3, 1e-15);
    ASSERT_NEAR(val[2], 5, 1e-15);
    ASSERT_NEAR(fabs(vec[0] - vec[1]), sqrt(2), 1e-15);
    ASSERT_NEAR(vec[2], 0, 1e-15);
    ASSERT_NEAR(fabs(vec[3] + vec[4]), sqrt(2), 1e-15);
    ASSERT_NEAR(fabs(vec[8]), 1, 1e-15);

    /* A double eigenvalue above a simple one: the smallest (the plane's normal) is
     * still determined. */
    double m3[9] = {3, 0, 0, 0, 0.5, 0, 0, 0, 3};
    ASSERT_EQ(lk__sym_eigen3(m3, val, vec), 0);
    ASSERT_NEAR(val[0], 0.5, 1e-15);
    ASSERT_NEAR(fabs(vec[1]), 1, 1e-15);
    return check_decomposition(m3, val, vec, 1e-14);
}

/* LAPACK and the Jacobi reference agree on `m`: the same values, the same vectors (up to
 * sign) where the eigenvalue is simple. */
static int same_as_reference(const double m[9], const char *what)
{
    double val[3], vec[9], rv[3], rvec[9];
    if (lk__sym_eigen3(m, val, vec) != 0)
        TEST_FAIL("%s: dsyev failed", what);
    jacobi_eigen3(m, rv, rvec);
    double scale = fabs(rv[0]) + fabs(rv[1]) + fabs(rv[2]);
    for (int i = 0; i < 3; i++) {
        if (!(fabs(val[i] - rv[i]) <= 1e-13 * scale))
            TEST_FAIL("%s: eigenvalue %d: %.17g vs %.17g", what, i, val[i], rv[i]);
        double gap = fmin(i > 0 ? rv[i] - rv[i - 1] : INFINITY,
                          i < 2 ? rv[i + 1] - rv[i] : INFINITY);
        if (gap < 1e-6 * scale)
            continue;
        double c = fabs(dot3(vec + 3 * i, rvec + 3 * i));
        if (!(c >= 1 - 1e-12))
            TEST_FAIL("%s: eigenvector %d: |cos| = %.17g", what, i, c);
    }
    return check_decomposition(m, val, vec, 1e-12 * scale);
}

static const struct {
    const char *file, *chain[4];
    int n, first, last; /* the documented cycle (SOURCES.md) */
} SHARED[] = {
    {"cmu_07_01_walk.bvh",
     {"CC_Base_L_Thigh", "CC_Base_L_Calf", "CC_Base_L_Foot", "CC_Base_L_ToeBase"},
     4,
     1,
     65},
    {"cmu_02_03_run.bvh", {"CC_Base_R_Thigh", "CC_Base_R_Calf", "CC_Base_R_Foot"}, 3, 22, 67},
    {"jumping_jacks.bvh", {"LeftShoulder", "LeftElbow", "LeftWrist"}, 3, 57, 88},
    {"jumping_jacks.bvh", {"LeftHip", "LeftKnee", "LeftAnkle"}, 3, 57, 88},
    {"cmu_13_26_wave_trimmed.bvh", {"RightArm", "RightForeArm", "RightHand"}, 3, 133, 204},
};

/* sum(u u^T) of the unit segment directions of body coordinates `body` (frames x n x 3)
 * over frames f0..f1. */
static void scatter(const double *body, int n, int f0, int f1, double m[9])
{
    memset(m, 0, 9 * sizeof *m);
    for (int f = f0; f <= f1; f++)
        for (int i = 0; i + 1 < n; i++) {
            const double *p = body + ((size_t)f * n + i) * 3, *q = p + 3;
            double u[3] = {q[0] - p[0], q[1] - p[1], q[2] - p[2]}, len = sqrt(dot3(u, u));
            if (!(len > 1e-12))
                continue;
            for (int r = 0; r < 3; r++)
                for (int c = 0; c < 3; c++)
                    m[3 * r + c] += u[r] * u[c] / (len * len);
        }
}

/*
 * The plane fits of the shared BVH files (the chains of the BVH tests and SOURCES.md),
 * over the whole file and over the documented cycle: dsyev agrees with the reference,
 * and the importer's plane normal and out-of-plane share are the reference's.
 */
TEST(mocap_eigen3_matches_jacobi_on_bvh)
{
    for (size_t s = 0; s < sizeof SHARED / sizeof SHARED[0]; s++) {
        char full[1024], what[200];
        struct lk_bvh b;
        struct lk_error err;
        snprintf(full, sizeof full, "%s/%s", test_path(test_shared_dir(), "data/bvh"),
                 SHARED[s].file);
        if (lk_bvh_read_file(full, &b, &err))
            TEST_FAIL("%s: %s", SHARED[s].file, err.text);
        int chain[4], n = SHARED[s].n, F = b.n_frames;
        for (int i = 0; i < n; i++)
            ASSERT((chain[i] = lk_bvh_find_joint(&b, SHARED[s].chain[i])) >= 0);
        double *body = malloc((size_t)F * n * 3 * sizeof *body);
        ASSERT(body);
        ASSERT_EQ(lk__bvh_body_coordinates(&b, chain, n, body), 0);
        const int ranges[2][2] = {{0, F - 1}, {SHARED[s].first, SHARED[s].last}};
        for (int r = 0; r < 2; r++) {
            double m[9], rv[3], rvec[9];
            scatter(body, n, ranges[r][0], ranges[r][1], m);
            snprintf(what, sizeof what, "%s %s frames %d:%d", SHARED[s].file,
                     SHARED[s].chain[0], ranges[r][0], ranges[r][1]);
            if (same_as_reference(m, what))
                return 1;
            jacobi_eigen3(m, rv, rvec);
            struct lk_bvh_import_options opt = {.chain = SHARED[s].chain,
                                                .n_chain = n,
                                                .plane = LK_BVH_AUTO,
                                                .first = ranges[r][0],
                                                .last = ranges[r][1]};
            struct lk_assembly a;
            struct lk_bvh_import_report rep;
            if (lk_bvh_import(&b, &opt, &a, &rep, &err))
                TEST_FAIL("%s: %s", what, err.text);
            lk_assembly_release(&a);
            ASSERT_NEAR(fabs(dot3(rep.axes[2], rvec)), 1, 1e-12);
            ASSERT_NEAR(rep.out_of_plane, rv[0] / (rv[0] + rv[1] + rv[2]), 1e-12);
        }
        free(body);
        lk_bvh_release(&b);
    }
    return 0;
}

/* Random symmetric matrices over many scales and conditionings (fixed seed). */
TEST(mocap_eigen3_matches_jacobi_random)
{
    uint64_t st = 17;
    for (int k = 0; k < 2000; k++) {
        double m[9], scale = pow(10, 8 * lk_splitmix64_unit(&st) - 4);
        for (int i = 0; i < 3; i++)
            for (int j = i; j < 3; j++)
                m[3 * i + j] = m[3 * j + i] = scale * (2 * lk_splitmix64_unit(&st) - 1);
        if (k % 2) /* positive semi-definite, like a scatter matrix: M M^T */
        {
            double p[9] = {0};
            for (int i = 0; i < 3; i++)
                for (int j = 0; j < 3; j++)
                    for (int l = 0; l < 3; l++)
                        p[3 * i + j] += m[3 * i + l] * m[3 * j + l] / scale;
            memcpy(m, p, sizeof m);
        }
        char what[32];
        snprintf(what, sizeof what, "matrix %d", k);
        if (same_as_reference(m, what))
            return 1;
    }
    return 0;
}
