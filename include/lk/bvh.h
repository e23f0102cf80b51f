/*
 * BVH motion capture text in (io layer, liblkio.a): the parser reads the HIERARCHY (ROOT,
 * JOINT, End Site, OFFSET, CHANNELS in any order and count) and the MOTION block (Frames,
 * Frame Time, one line of numbers per frame), CRLF or LF, into the core's struct lk_bvh
 * (lk/mocap.h: forward kinematics and the import to a character, included here).
 *
 * Errors: LK_EFORMAT with "line N: ..." in `err->text` for malformed files, LK_ETOOBIG,
 * LK_ENOMEM.
 *
 * Thread-safety: every function is safe from any thread on distinct arguments.
 */
#ifndef LK_BVH_H
#define LK_BVH_H

#include <stddef.h>

#include "lk/err.h"
#include "lk/mocap.h"

/* Largest BVH text the parser accepts, bytes. */
#define LK_BVH_MAX_BYTES (64u << 20)
#define LK_BVH_MAX_JOINTS 1024

/*
 * Parse BVH text (`len` bytes) into `out` (uninitialised). Returns 0, or LK_EFORMAT /
 * LK_ETOOBIG / LK_ENOMEM with the line in `err->text`. On failure `out` is empty.
 */
int lk_bvh_parse(const char *text, size_t len, struct lk_bvh *out, struct lk_error *err);
/* The same from a file. */
int lk_bvh_read_file(const char *path, struct lk_bvh *out, struct lk_error *err);

#endif
