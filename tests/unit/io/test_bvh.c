/*
 * Tests of the BVH importer (server/io/bvh.c): forward kinematics and channel order
 * against hand-computed rotations, CRLF input, End Site names, malformed files with their
 * line numbers, planar motor angles of a synthetic arm against the closed form, the
 * automatic cycle, and every shared sample file importing into a valid character.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "../test.h"
#include "lk/bvh.h"
#include "lk/io.h"
#include "lk/solve.h"

#define PI 3.14159265358979323846

/* Parse `text`; on failure return the error text through `msg`. */
static int parse(const char *text, struct lk_bvh *b, char *msg, size_t cap)
{
    struct lk_error err;
    lk_error_clear(&err);
    int rc = lk_bvh_parse(text, strlen(text), b, &err);
    snprintf(msg, cap, "%s", rc ? err.text : "");
    return rc;
}

static const char *ONE_JOINT =
    "HIERARCHY\n"
    "ROOT Hips\n"
    "{\n"
    "  OFFSET 0 0 0\n"
    "  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n"
    "  JOINT Arm\n"
    "  {\n"
    "    OFFSET 1 0 0\n"
    "    CHANNELS 2 %s %s\n"
    "    End Site\n"
    "    {\n"
    "      OFFSET 0 1 0\n"
    "    }\n"
    "  }\n"
    "}\n"
    "MOTION\n"
    "Frames: 1\n"
    "Frame Time: 0.1\n"
    "0 0 0 0 0 0 90 90\n";

TEST(bvh_channel_order)
{
    char text[1024], msg[256];
    struct lk_bvh b;
    double pos[9];
    /* R = Rz(90) Rx(90): (0,1,0) -> Rx -> (0,0,1) -> Rz -> (0,0,1). */
    snprintf(text, sizeof text, ONE_JOINT, "Zrotation", "Xrotation");
    ASSERT_EQ(parse(text, &b, msg, sizeof msg), 0);
    ASSERT_EQ(b.n_joints, 3);
    ASSERT_EQ(b.n_channels, 8);
    ASSERT_STR_EQ(b.joints[2].name, "Arm:end");
    ASSERT_EQ(lk_bvh_pose(&b, 0, pos, NULL), 0);
    ASSERT_NEAR(pos[6], 1, 1e-12);
    ASSERT_NEAR(pos[7], 0, 1e-12);
    ASSERT_NEAR(pos[8], 1, 1e-12);
    lk_bvh_release(&b);
    /* R = Rx(90) Rz(90): (0,1,0) -> Rz -> (-1,0,0) -> Rx -> (-1,0,0). */
    snprintf(text, sizeof text, ONE_JOINT, "Xrotation", "Zrotation");
    ASSERT_EQ(parse(text, &b, msg, sizeof msg), 0);
    ASSERT_EQ(lk_bvh_pose(&b, 0, pos, NULL), 0);
    ASSERT_NEAR(pos[6], 0, 1e-12);
    ASSERT_NEAR(pos[7], 0, 1e-12);
    ASSERT_NEAR(pos[8], 0, 1e-12);
    ASSERT_EQ(lk_bvh_pose(&b, 1, pos, NULL), LK_ERANGE);
    lk_bvh_release(&b);
    return 0;
}

TEST(bvh_crlf_and_tabs)
{
    char text[1024], crlf[2048], msg[256];
    snprintf(text, sizeof text, ONE_JOINT, "Zrotation", "Xrotation");
    size_t k = 0;
    for (const char *p = text; *p; p++) {
        if (*p == '\n')
            crlf[k++] = '\r';
        crlf[k++] = *p == ' ' ? '\t' : *p;
    }
    crlf[k] = '\0';
    struct lk_bvh b;
    ASSERT_EQ(parse(crlf, &b, msg, sizeof msg), 0);
    ASSERT_EQ(b.n_frames, 1);
    ASSERT_NEAR(b.frame_time, 0.1, 1e-15);
    ASSERT_NEAR(b.data[6], 90, 0);
    lk_bvh_release(&b);
    return 0;
}

struct bad_case {
    const char *name, *from, *to, *want;
};

/* Each case edits ONE_JOINT (Zrotation Xrotation) by one replacement. */
static const struct bad_case BAD[] = {
    {"truncated", "0 0 0 0 0 0 90 90\n", "", "line 19: the file ends after 0 of 1 frames"},
    {"truncated-header", "MOTION\nFrames: 1\nFrame Time: 0.1\n0 0 0 0 0 0 90 90\n", "",
     "line 16: the file ends before MOTION"},
    {"channel-count", "CHANNELS 2 Zrotation", "CHANNELS 3 Zrotation",
     "line 9: CHANNELS 3 lists 2 channel names"},
    {"channel-name", "CHANNELS 2 Zrotation", "CHANNELS 2 Wrotation",
     "line 9: unknown channel 'Wrotation'"},
    {"row-short", "0 0 0 0 0 0 90 90", "0 0 0 0 0 0 90",
     "line 19: frame 0 has 7 values, the hierarchy has 8 channels"},
    {"row-long", "0 0 0 0 0 0 90 90", "0 0 0 0 0 0 90 90 1",
     "line 19: frame 0 has 9 values, the hierarchy has 8 channels"},
    {"non-numeric", "0 0 0 0 0 0 90 90", "0 0 0 0 0 0 abc 90",
     "line 19: frame 0, channel 7: 'abc' is not a number"},
    {"nan", "0 0 0 0 0 0 90 90", "0 0 0 0 0 0 nan 90",
     "line 19: frame 0, channel 7: 'nan' is not a number"},
    {"offset", "OFFSET 1 0 0", "OFFSET 1 x 0", "line 8: OFFSET value 'x' is not a number"},
    {"keyword", "JOINT Arm", "JIONT Arm", "line 6: unexpected 'JIONT' in the hierarchy"},
    {"frames", "Frames: 1", "Frames: two", "line 17: 'Frames:' needs a positive integer"},
    {"extra-frame", "0 0 0 0 0 0 90 90\n", "0 0 0 0 0 0 90 90\n1 2 3 4 5 6 7 8\n",
     "line 20: data after the last of the 1 frames"},
    {"no-hierarchy", "HIERARCHY", "HIERARCHIES", "line 1: expected HIERARCHY"},
    {"unclosed", "    }\n  }\n}\n", "    }\n  }\n",
     "line 15: unexpected 'MOTION' in the hierarchy (inside 'Hips')"},
};

TEST(bvh_malformed)
{
    char base[1024], text[2048], msg[256];
    snprintf(base, sizeof base, ONE_JOINT, "Zrotation", "Xrotation");
    for (size_t i = 0; i < sizeof BAD / sizeof BAD[0]; i++) {
        const char *at = strstr(base, BAD[i].from);
        ASSERT(at != NULL);
        size_t pre = (size_t)(at - base);
        snprintf(text, sizeof text, "%.*s%s%s", (int)pre, base, BAD[i].to,
                 at + strlen(BAD[i].from));
        struct lk_bvh b;
        int rc = parse(text, &b, msg, sizeof msg);
        if (rc != LK_EFORMAT || !strstr(msg, BAD[i].want))
            TEST_FAIL("case %s: rc %d, message \"%s\", want \"%s\"", BAD[i].name, rc, msg,
                      BAD[i].want);
        ASSERT_EQ(b.n_joints, 0);
    }
    return 0;
}

/*
 * A synthetic arm: the root moves and is turned 30 degrees about Y (the heading); the
 * shoulder swings about its local Z (the body's forward axis), so the arm moves in the
 * frontal plane with planar angles theta1 - 90 degrees and theta2, known in closed form.
 */
static double th1(int f, int P)
{
    return 40 + 30 * sin(2 * PI * f / P);
}

static double th2(int f, int P)
{
    return 20 + 25 * sin(2 * PI * f / P + 1);
}

static char *synthetic_arm(int frames, int P)
{
    size_t cap = 4096 + (size_t)frames * 160;
    char *s = malloc(cap);
    if (!s)
        return NULL;
    int n = snprintf(s, cap,
                     "HIERARCHY\nROOT Hips\n{\n OFFSET 0 0 0\n"
                     " CHANNELS 6 Xposition Yposition Zposition Yrotation Xrotation Zrotation\n"
                     " JOINT Shoulder\n {\n  OFFSET 1 0.5 0\n"
                     "  CHANNELS 3 Zrotation Xrotation Yrotation\n"
                     "  JOINT Elbow\n  {\n   OFFSET 0 -2 0\n"
                     "   CHANNELS 3 Xrotation Yrotation Zrotation\n"
                     "   JOINT Wrist\n   {\n    OFFSET 0 -1.5 0\n"
                     "    CHANNELS 3 Yrotation Zrotation Xrotation\n"
                     "    End Site\n    {\n     OFFSET 0 -0.5 0\n    }\n   }\n  }\n }\n}\n"
                     "MOTION\nFrames: %d\nFrame Time: 0.0333333\n",
                     frames);
    for (int f = 0; f < frames; f++)
        n += snprintf(s + n, cap - (size_t)n, "%.6f 1 %.6f 30 0 0 %.9f 0 0 0 0 %.9f 0 0 0\n",
                      0.1 * f, 0.05 * f, th1(f, P), th2(f, P));
    return s;
}

static int import(const char *text, const char *const *chain, int n, enum lk_bvh_plane plane,
                  int first, int last, int samples, struct lk_assembly *a,
                  struct lk_bvh_import_report *rep, char *msg, size_t cap)
{
    struct lk_bvh b;
    struct lk_error err;
    lk_error_clear(&err);
    int rc = lk_bvh_parse(text, strlen(text), &b, &err);
    if (!rc) {
        struct lk_bvh_import_options opt = {.chain = chain,
                                            .n_chain = n,
                                            .plane = plane,
                                            .first = first,
                                            .last = last,
                                            .samples = samples};
        rc = lk_bvh_import(&b, &opt, a, rep, &err);
        lk_bvh_release(&b);
    }
    snprintf(msg, cap, "%s", rc ? err.text : "");
    return rc;
}

TEST(bvh_synthetic_angles)
{
    const int P = 20;
    char *text = synthetic_arm(3 * P + 7, P), msg[256];
    ASSERT(text != NULL);
    static const char *const chain[] = {"Shoulder", "Elbow", "Wrist"};
    struct lk_assembly a;
    struct lk_bvh_import_report rep;
    int rc = import(text, chain, 3, LK_BVH_FRONTAL, 5, 5 + P - 1, P, &a, &rep, msg, sizeof msg);
    if (rc) {
        free(text);
        TEST_FAIL("import: %s", msg);
    }
    ASSERT_EQ(a.n_comps, 4);
    ASSERT_EQ(a.n_motors, 3);
    ASSERT_EQ(a.samples, P);
    ASSERT_EQ(rep.period, P);
    ASSERT_NEAR(rep.out_of_plane, 0, 1e-12);
    ASSERT_NEAR(rep.seam[0], 0, 1e-9);
    int m1 = lk_assembly_find_motor(&a, "Shoulder-joint");
    int m2 = lk_assembly_find_motor(&a, "Elbow-joint");
    ASSERT(m1 >= 0 && m2 >= 0);
    for (int j = 0; j < P; j++) {
        ASSERT_NEAR(a.motors[m1].angles[j], (th1(5 + j, P) - 90) * PI / 180, 1e-7);
        ASSERT_NEAR(a.motors[m2].angles[j], th2(5 + j, P) * PI / 180, 1e-7);
    }
    /* Bone lengths are the planar segment lengths; the first pin sits at the shoulder. */
    int up = lk_assembly_find_component(&a, "Shoulder");
    ASSERT_NEAR(a.comps[up].segment[1][0], 2, 1e-9);
    ASSERT_NEAR(a.pins[a.motors[m1].pin].qa[0], 1, 1e-9);
    ASSERT_NEAR(a.pins[a.motors[m1].pin].qa[1], 0.5, 1e-9);
    struct lk_motion m;
    struct lk_error err;
    ASSERT_EQ(lk_simulate(&a, NULL, &m, &err), 0);
    ASSERT(m.valid);
    lk_motion_release(&m);
    lk_assembly_release(&a);

    /* Twice the samples: between frames the periodic spline stays near the sine. */
    ASSERT_EQ(
        import(text, chain, 3, LK_BVH_AUTO, 5, 5 + P - 1, 2 * P, &a, &rep, msg, sizeof msg), 0);
    ASSERT_NEAR(fabs(rep.axes[2][0]), 1, 1e-9); /* normal: forward */
    m1 = lk_assembly_find_motor(&a, "Shoulder-joint");
    for (int j = 0; j < 2 * P; j++)
        ASSERT_NEAR(a.motors[m1].angles[j],
                    (40 + 30 * sin(PI * j / P + 2 * PI * 5 / P) - 90) * PI / 180, 2e-3);
    lk_assembly_release(&a);

    /* The cycle found automatically is one period long and closes. */
    ASSERT_EQ(import(text, chain, 3, LK_BVH_AUTO, -1, -1, 0, &a, &rep, msg, sizeof msg), 0);
    ASSERT_EQ(rep.auto_cycle, 1);
    ASSERT_EQ(rep.autocorr_period, P);
    ASSERT_EQ(rep.period, P);
    ASSERT_LT(rep.loop_mismatch, 1e-6);
    ASSERT_EQ(a.samples, 100);
    lk_assembly_release(&a);
    free(text);
    return 0;
}

TEST(bvh_bad_chain)
{
    char *text = synthetic_arm(30, 20), msg[256];
    ASSERT(text != NULL);
    struct lk_assembly a;
    static const char *const unknown[] = {"Shoulder", "Elbw"};
    int rc = import(text, unknown, 2, LK_BVH_AUTO, -1, -1, 0, &a, NULL, msg, sizeof msg);
    ASSERT_EQ(rc, LK_ENOTFOUND);
    ASSERT_CONTAINS(msg, "no joint named 'Elbw'");
    static const char *const reversed[] = {"Elbow", "Shoulder"};
    rc = import(text, reversed, 2, LK_BVH_AUTO, -1, -1, 0, &a, NULL, msg, sizeof msg);
    ASSERT_EQ(rc, LK_EINVAL);
    ASSERT_CONTAINS(msg, "'Shoulder' (line 6) does not descend from 'Elbow'");
    static const char *const ok[] = {"Shoulder", "Wrist:end"};
    rc = import(text, ok, 2, LK_BVH_FRONTAL, 0, 40, 0, &a, NULL, msg, sizeof msg);
    ASSERT_EQ(rc, LK_ERANGE);
    ASSERT_CONTAINS(msg, "--frames 0:40");
    rc = import(text, ok, 2, LK_BVH_FRONTAL, 0, 19, 0, &a, NULL, msg, sizeof msg);
    ASSERT_EQ(rc, 0);
    ASSERT_EQ(a.n_comps, 3);
    lk_assembly_release(&a);
    free(text);
    return 0;
}

/* The shared sample files with their documented clean chains (SOURCES.md). */
TEST(bvh_shared_files)
{
    static const struct {
        const char *file, *chain[4];
        int n, period;
    } files[] = {
        {"cmu_07_01_walk.bvh",
         {"CC_Base_L_Thigh", "CC_Base_L_Calf", "CC_Base_L_Foot", "CC_Base_L_ToeBase"},
         4,
         65},
        {"cmu_02_03_run.bvh",
         {"CC_Base_L_Thigh", "CC_Base_L_Calf", "CC_Base_L_Foot", "CC_Base_L_ToeBase"},
         4,
         46},
        {"jumping_jacks.bvh", {"LeftShoulder", "LeftElbow", "LeftWrist"}, 3, 32},
        {"cmu_13_26_wave_trimmed.bvh", {"RightArm", "RightForeArm", "RightHand"}, 3, 72},
    };
    for (size_t i = 0; i < sizeof files / sizeof files[0]; i++) {
        struct lk_bvh b;
        struct lk_error err;
        const char *path = test_path(test_shared_dir(), "data/bvh");
        char full[1024];
        snprintf(full, sizeof full, "%s/%s", path, files[i].file);
        if (lk_bvh_read_file(full, &b, &err))
            TEST_FAIL("%s: %s", files[i].file, err.text);
        struct lk_bvh_import_options opt = {.chain = files[i].chain,
                                            .n_chain = files[i].n,
                                            .plane = LK_BVH_AUTO,
                                            .first = -1,
                                            .last = -1};
        struct lk_assembly a;
        struct lk_bvh_import_report rep;
        int rc = lk_bvh_import(&b, &opt, &a, &rep, &err);
        lk_bvh_release(&b);
        if (rc)
            TEST_FAIL("%s: %s", files[i].file, err.text);
        /* The automatic cycle is within 3 frames of the documented period. */
        if (abs(rep.period - files[i].period) > 3)
            TEST_FAIL("%s: period %d, documented %d", files[i].file, rep.period,
                      files[i].period);
        ASSERT_LT(rep.out_of_plane, 0.07);
        struct lk_motion m;
        ASSERT_EQ(lk_simulate(&a, NULL, &m, &err), 0);
        ASSERT(m.valid);
        ASSERT_EQ(lk_assembly_joint_motors(&a), files[i].n - 1);
        lk_motion_release(&m);
        lk_assembly_release(&a);
    }
    return 0;
}
