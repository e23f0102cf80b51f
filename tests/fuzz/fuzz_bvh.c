/*
 * libFuzzer harness for the BVH parser and importer (include/lk/bvh.h): arbitrary bytes
 * go to lk_bvh_parse(). A parsed file must be well formed (parents before children,
 * channel columns inside a frame row, names found by lk_bvh_find_joint()), pose at its
 * first and last frame and refuse frames outside; then two chains picked from the
 * hierarchy are imported with a small sample count, and an imported character must pass
 * lk_assembly_check() and round-trip through the assembly writer and reader.
 */
#include <math.h>
#include <string.h>

#include "fuzz.h"
#include "lk/bvh.h"
#include "lk/io.h"

#define CHAIN_MAX 4
#define IMPORT_SAMPLES 16
/* Importing is O(frames^2) in the cycle search: keep per-input time small. */
#define IMPORT_MAX_FRAMES 4000

/* Valid UTF-8 (json_string() refuses anything else). */
static int utf8_ok(const char *s)
{
    json_t *j = json_string(s);
    json_decref(j);
    return j != NULL;
}

/*
 * FUZZ_SKIP_KNOWN=1 skips inputs that reach bugs already saved under
 * tests/fuzz/regressions/fuzz_bvh/ and not yet fixed, so that a long exploratory run
 * can look past them. tests/fuzz/run.sh never sets it.
 */
static int known_bug(const struct lk_bvh *b)
{
    static int skip = -1;
    if (skip < 0)
        skip = getenv("FUZZ_SKIP_KNOWN") != NULL;
    if (!skip)
        return 0;
    for (int i = 0; i < b->n_joints; i++) {
        if (!utf8_ok(b->joints[i].name))
            return 1; /* regressions/fuzz_bvh/joint-name-not-utf8.bvh */
        if (!b->joints[i].name[0])
            return 1; /* regressions/fuzz_bvh/joint-name-nul.bvh */
    }
    return 0;
}

static void check_structure(const struct lk_bvh *b)
{
    FUZZ_CHECK(b->n_joints >= 1 && b->n_joints <= LK_BVH_MAX_JOINTS, "%d joints",
               b->n_joints);
    FUZZ_CHECK(b->n_frames >= 1, "%d frames", b->n_frames);
    FUZZ_CHECK(b->n_channels >= 0, "%d channels", b->n_channels);
    int cols = 0;
    for (int i = 0; i < b->n_joints; i++) {
        const struct lk_bvh_joint *j = &b->joints[i];
        FUZZ_CHECK(j->name != NULL, "joint %d without a name", i);
        FUZZ_CHECK(j->parent < i && j->parent >= -1, "joint %d has parent %d", i,
                   j->parent);
        FUZZ_CHECK(j->n_channels >= 0 && j->n_channels <= 6, "joint %d: %d channels", i,
                   j->n_channels);
        FUZZ_CHECK(j->n_channels == 0 ||
                       (j->first >= 0 && j->first + j->n_channels <= b->n_channels),
                   "joint %d: columns %d+%d of %d", i, j->first, j->n_channels,
                   b->n_channels);
        for (int k = 0; k < j->n_channels; k++)
            FUZZ_CHECK(j->channels[k] >= LK_BVH_XPOS && j->channels[k] <= LK_BVH_ZROT,
                       "joint %d: channel %d", i, (int)j->channels[k]);
        FUZZ_CHECK(!j->end_site || j->n_channels == 0, "End Site %d with channels", i);
        cols += j->n_channels;
        int found = lk_bvh_find_joint(b, j->name);
        FUZZ_CHECK(found >= 0 && found <= i &&
                       strcmp(b->joints[found].name, j->name) == 0,
                   "find_joint('%s') = %d, joint %d", j->name, found, i);
    }
    FUZZ_CHECK(cols == b->n_channels, "channels sum to %d, file has %d", cols,
               b->n_channels);
    FUZZ_CHECK(b->n_channels == 0 || b->data != NULL, "no frame data");
}

static void check_poses(const struct lk_bvh *b)
{
    size_t n = (size_t)b->n_joints;
    double *pos = malloc(n * 3 * sizeof *pos), *rot = malloc(n * 9 * sizeof *rot);
    FUZZ_CHECK(pos && rot, "out of memory");
    FUZZ_CHECK(lk_bvh_pose(b, 0, pos, rot) == 0, "pose at frame 0 failed");
    FUZZ_CHECK(lk_bvh_pose(b, b->n_frames - 1, pos, NULL) == 0, "pose at the last frame");
    FUZZ_CHECK(lk_bvh_pose(b, b->n_frames, pos, rot) == LK_ERANGE, "frame past the end");
    FUZZ_CHECK(lk_bvh_pose(b, -1, pos, rot) == LK_ERANGE, "frame -1");
    free(rot);
    free(pos);
}

/*
 * Import `chain` (n joint names) with `plane` and either the automatic cycle or the
 * frames first..last, and check the character.
 */
static void import_chain(const struct lk_bvh *b, const char *const *chain, int n,
                         enum lk_bvh_plane plane, int first, int last)
{
    struct lk_bvh_import_options opt = {.chain = chain,
                                        .n_chain = n,
                                        .plane = plane,
                                        .first = first,
                                        .last = last,
                                        .samples = IMPORT_SAMPLES,
                                        .scale = 0,
                                        .name = "fuzz",
                                        .units = NULL};
    struct lk_assembly a, r;
    struct lk_bvh_import_report rep;
    struct lk_error err;
    lk_error_clear(&err);
    int rc = lk_bvh_import(b, &opt, &a, &rep, &err);
    if (rc != 0) {
        FUZZ_CHECK(rc < 0, "import returned %d", rc);
        FUZZ_CHECK(memchr(err.text, '\0', sizeof err.text) != NULL,
                   "error not terminated");
        return;
    }
    FUZZ_CHECK(lk_assembly_check(&a, &err) == 0, "imported character fails the check: %s",
               err.text);
    FUZZ_CHECK(rep.first >= 0 && rep.first <= rep.last && rep.last < b->n_frames,
               "cycle %d..%d of %d frames", rep.first, rep.last, b->n_frames);
    char *w1 = lk_io_write_assembly(&a);
    FUZZ_CHECK(w1 != NULL, "write failed");
    rc = lk_io_read_assembly(w1, strlen(w1), &r, &err);
    FUZZ_CHECK(rc == 0, "imported character does not read back: %s: %s\n%s", err.path,
               err.text, w1);
    char *w2 = lk_io_write_assembly(&r);
    FUZZ_CHECK(w2 && strcmp(w1, w2) == 0, "round trip changed the character");
    free(w2);
    free(w1);
    lk_assembly_release(&r);
    lk_assembly_release(&a);
}

/*
 * Two chains picked from the structure alone (so that a crash input minimises well):
 * from the first root down its first children, with the automatic cycle and the
 * best-fit plane; and the last joint with its ancestors, over all frames, in a named
 * plane.
 */
static void check_import(const struct lk_bvh *b)
{
    if (b->n_frames > IMPORT_MAX_FRAMES || known_bug(b))
        return;
    const char *chain[CHAIN_MAX];
    int n = 0, j = 0;
    chain[n++] = b->joints[0].name;
    while (n < CHAIN_MAX - 1) {
        int child = -1;
        for (int k = j + 1; k < b->n_joints && child < 0; k++)
            if (b->joints[k].parent == j)
                child = k;
        if (child < 0)
            break;
        chain[n++] = b->joints[child].name;
        j = child;
    }
    if (n >= 2)
        import_chain(b, chain, n, LK_BVH_AUTO, -1, -1);

    const char *up[CHAIN_MAX];
    int m = 0;
    for (j = b->n_joints - 1; j >= 0 && m < CHAIN_MAX; j = b->joints[j].parent)
        up[m++] = b->joints[j].name;
    for (int i = 0; i < m; i++)
        chain[i] = up[m - 1 - i];
    if (m >= 2)
        import_chain(b, chain, m, b->n_joints % 2 ? LK_BVH_SAGITTAL : LK_BVH_FRONTAL, 0,
                     b->n_frames - 1);
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    struct lk_bvh b;
    struct lk_error err;
    lk_error_clear(&err); /* callers clear: the first error recorded wins */
    int rc = lk_bvh_parse((const char *)data, size, &b, &err);
    if (rc != 0) {
        FUZZ_CHECK(rc < 0, "parser returned %d", rc);
        FUZZ_CHECK(memchr(err.text, '\0', sizeof err.text) != NULL,
                   "error not terminated");
        FUZZ_CHECK(b.n_joints == 0 && b.joints == NULL && b.data == NULL,
                   "failed parse left data behind");
        return 0;
    }
    check_structure(&b);
    check_poses(&b);
    check_import(&b);
    lk_bvh_release(&b);
    return 0;
}
