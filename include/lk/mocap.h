/*
 * Motion capture skeletons (core, liblk.a): a parsed BVH file (the parser is io's,
 * lk/bvh.h) and what the core does with it (PAPER.md section 4, the input animation).
 * Forward kinematics composes each joint's rotations in the order of its own CHANNELS
 * line. The importer projects a chain of joints onto a plane of the body frame
 * (docs/FABRICATION.md, "BVH import"), cuts one motion cycle, resamples it periodically
 * and builds a fully motorised character. No I/O.
 *
 * Errors: LK_ENOTFOUND for chain names the hierarchy lacks, LK_ERANGE for bad frame
 * ranges, LK_EINVAL for bad options, LK_ENOCLOSE when no cycle is found.
 *
 * Ownership: a struct lk_bvh owns its arrays; free them with lk_bvh_release().
 * Thread-safety: every function is safe from any thread on distinct arguments.
 */
#ifndef LK_MOCAP_H
#define LK_MOCAP_H

#include "lk/assembly.h"
#include "lk/err.h"

enum lk_bvh_channel {
    LK_BVH_XPOS,
    LK_BVH_YPOS,
    LK_BVH_ZPOS,
    LK_BVH_XROT,
    LK_BVH_YROT,
    LK_BVH_ZROT,
};

struct lk_bvh_joint {
    char *name;   /* End Sites are named "<parent>:end" */
    int parent;   /* index, or -1 for a ROOT */
    int end_site; /* 1 for an End Site */
    int line;     /* line of its ROOT / JOINT / End Site keyword */
    double offset[3];
    int n_channels; /* 0 .. 6 */
    int first;      /* index of its first channel in a frame row */
    enum lk_bvh_channel channels[6];
};

struct lk_bvh {
    int n_joints; /* parents come before children */
    struct lk_bvh_joint *joints;
    int n_channels;
    int n_frames;
    double frame_time;
    double *data; /* n_frames x n_channels; rotations in degrees */
};

void lk_bvh_release(struct lk_bvh *b); /* frees contents, not b */

/* Index of the joint called `name`, or -1. */
int lk_bvh_find_joint(const struct lk_bvh *b, const char *name);

/*
 * World pose at `frame`: `pos` (n_joints x 3) and, when not NULL, `rot` (n_joints x 9,
 * row-major world rotation of each joint's frame). Returns 0 or LK_ERANGE.
 */
int lk_bvh_pose(const struct lk_bvh *b, int frame, double *pos, double *rot);

enum lk_bvh_plane {
    LK_BVH_SAGITTAL,   /* (forward, up), seen from the body's right */
    LK_BVH_FRONTAL,    /* (lateral, up), seen from the front */
    LK_BVH_TRANSVERSE, /* (forward, lateral), seen from above */
    LK_BVH_AUTO,       /* best-fit plane of the chain's segment directions */
};

struct lk_bvh_import_options {
    const char *const *chain; /* joint names, proximal first, at least 2 */
    int n_chain;
    enum lk_bvh_plane plane;
    int first, last;   /* cycle frames first..last (0-based, inclusive); first < 0: auto */
    int samples;       /* 0: 100 */
    double scale;      /* length factor; 0: 1 */
    const char *name;  /* document name, may be NULL */
    const char *units; /* may be NULL */
};

/* What the importer found, for the summary line and for tests. */
struct lk_bvh_import_report {
    int first, last, period; /* the cycle used */
    int auto_cycle;          /* found automatically */
    int autocorr_period;     /* period of the proximal angle's autocorrelation, or 0 */
    double autocorr_r;       /* its correlation */
    double loop_mismatch;    /* RMS chain position difference at the seam, BVH units */
    double axes[3][3];       /* plane x, plane y, normal in body coordinates */
    double out_of_plane;     /* share of segment-direction variance along the normal */
    double seam[16];         /* per bone: the angle mismatch spread over the cycle */
    int n_bones;
};

/*
 * Build a character from `b`: a fixed body, one bone per chain segment with a pin at
 * each chain joint, a joint motor per pin (alpha_b - alpha_a, the first against the
 * body), a phase-driver crank on the body and a marker at the chain's end. `out` is
 * uninitialised; on success it holds a checked assembly (caller releases it).
 */
int lk_bvh_import(const struct lk_bvh *b, const struct lk_bvh_import_options *opt,
                  struct lk_assembly *out, struct lk_bvh_import_report *rep,
                  struct lk_error *err);

#endif
