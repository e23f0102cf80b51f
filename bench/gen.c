/*
 * Generated assemblies for the benchmarks (see gen.h): a deterministic branching skeleton
 * whose joints are all motorized, as an input character in the linkage-assembly format
 * would be.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>

#include "gen.h"

/* Bones per limb; a limb is a serial chain hanging from the body or from another limb. */
#define LIMB 4
/* Length of a limb's first bone, in the file's units (mm, as the characters use). */
#define BONE_LENGTH 40.0

static double bone_length(int k)
{
    return BONE_LENGTH * (1.0 - 0.12 * (k % LIMB)) * (1.0 + 0.05 * (k % 3));
}

/* Joint motor parameters of bone `k`: the angle to its parent is a0 + amp sin(.. + ph).
 */
static void joint_law(int k, double *a0, double *amp, double *ph)
{
    int limb = k / LIMB, pos = k % LIMB;
    if (pos == 0) {
        *a0 = -2.2 + 0.55 * limb;
        *amp = 0.45;
    } else {
        *a0 = (pos % 2 ? 0.35 : -0.3) * (limb % 2 ? -1 : 1);
        *amp = 0.3 + 0.05 * pos;
    }
    *ph = 2 * M_PI * fmod(0.137 * k + 0.05 * limb, 1.0);
}

/* Parent bone of bone `k` (-1: the body) and the parent-local point it hangs from. */
static int parent_of(int k, double q[2])
{
    int limb = k / LIMB, pos = k % LIMB;
    if (pos > 0) {
        q[0] = bone_length(k - 1);
        q[1] = 0;
        return k - 1;
    }
    if (limb % 2 == 1) {
        /* Odd limbs branch off the middle of the previous limb's second bone. */
        int p = LIMB * (limb - 1) + 1;
        q[0] = 0.5 * bone_length(p);
        q[1] = 0.08 * bone_length(p);
        return p;
    }
    q[0] = -30.0 + 15.0 * limb;
    q[1] = limb % 4 == 0 ? -20.0 : 25.0;
    return -1;
}

int bench_gen_skeleton(struct lk_assembly *a, int n_bones, int samples)
{
    lk_assembly_init(a);
    if (n_bones < 1 || samples < 8)
        return LK_EINVAL;
    int rc = LK_ENOMEM;
    double *st = malloc((size_t)n_bones * 3 * sizeof *st);
    double *ang = malloc((size_t)samples * sizeof *ang);
    if (!st || !ang)
        goto out;
    a->samples = samples;
    const double zero[2] = {0, 0}, body0[3] = {0, 0, 0};
    if ((rc = lk_assembly_add_component(a, "body", body0, LK_ROLE_BODY, 1)) < 0)
        goto out;
    char id[32];
    /* Bones in index order: a parent always precedes its children. */
    for (int k = 0; k < n_bones; k++) {
        double q[2], a0, amp, ph, w[2];
        int p = parent_of(k, q);
        joint_law(k, &a0, &amp, &ph);
        const double *ps = p < 0 ? body0 : st + 3 * p;
        lk_world_point(ps, q, w);
        st[3 * k] = ps[0] + a0 + amp * sin(ph);
        st[3 * k + 1] = w[0];
        st[3 * k + 2] = w[1];
        snprintf(id, sizeof id, "bone%d", k + 1);
        if ((rc = lk_assembly_add_component(a, id, st + 3 * k, LK_ROLE_BONE, 0)) < 0)
            goto out;
        snprintf(id, sizeof id, "bone%d-joint", k + 1);
        int pin = lk_assembly_add_pin(a, id, p + 1, q, k + 1, zero);
        if ((rc = pin) < 0)
            goto out;
        for (int j = 0; j < samples; j++)
            ang[j] = a0 + amp * sin(2 * M_PI * j / samples + ph);
        if ((rc = lk_assembly_add_motor_angles(a, id, pin, ang, samples)) < 0)
            goto out;
        if (k % LIMB == LIMB - 1 || k == n_bones - 1) {
            const double tip[2] = {bone_length(k), 0};
            snprintf(id, sizeof id, "tip%d", k + 1);
            if ((rc = lk_assembly_add_marker(a, id, k + 1, tip)) < 0)
                goto out;
        }
    }
    const double axle[2] = {0, 60}, crank0[3] = {0, 0, 60};
    int crank = lk_assembly_add_component(a, "crank", crank0, LK_ROLE_DRIVER, 0);
    if ((rc = crank) < 0)
        goto out;
    int pin = lk_assembly_add_pin(a, "crank-axle", 0, axle, crank, zero);
    if ((rc = pin) < 0)
        goto out;
    if ((rc = lk_assembly_add_motor_speed(a, "driver", pin, 1.0, 0.0)) < 0)
        goto out;
    a->driver = rc;
    rc = lk_assembly_check(a, NULL);
out:
    free(st);
    free(ang);
    if (rc < 0)
        lk_assembly_release(a);
    return rc < 0 ? rc : 0;
}
