/*
 * JSON in and out (io layer, liblkio.a): the linkage-assembly document (shared
 * FORMAT.md), the linkage-motion document and candidate lists, with jansson. This layer
 * sits on the core (liblk.a, no I/O); the run layer (liblkrun.a: threads and runs) and
 * the programs, the `linkage` command and the `linkaged` daemon, sit on it.
 *
 * Reading validates everything and reports the first problem with its JSON path
 * ("$.pins[2].b: unknown component 'shinn'"); unknown fields are kept in the assembly's
 * `extra` strings and written back.
 *
 * Thread-safety: every function is safe from any thread on distinct arguments.
 */
#ifndef LK_IO_H
#define LK_IO_H

#include <jansson.h>
#include <stddef.h>
#include <stdint.h>

#include "lk/assembly.h"
#include "lk/optimize.h"
#include "lk/search.h"
#include "lk/shape.h"
#include "lk/solve.h"

/* Largest document the readers accept, bytes. */
#define LK_IO_MAX_DOCUMENT (16u << 20)
/* Deepest JSON nesting the readers accept. */
#define LK_IO_MAX_DEPTH 32

/*
 * Parse and validate a linkage-assembly document from `text` (`len` bytes, need not be
 * NUL-terminated) into uninitialised `out`. Returns 0, or LK_EFORMAT / LK_EDOF /
 * LK_ETOOBIG / LK_ENOMEM with `err` saying what and where (JSON syntax errors carry line
 * and column in `err->text`). On failure `out` is left empty (released).
 */
int lk_io_read_assembly(const char *text, size_t len, struct lk_assembly *out,
                        struct lk_error *err);

/* The same from a file; `err` names the file on open/read errors. */
int lk_io_read_assembly_file(const char *path, struct lk_assembly *out,
                             struct lk_error *err);

/* The same from a parsed document (borrowed). */
int lk_io_assembly_from_json(const json_t *doc, struct lk_assembly *out,
                             struct lk_error *err);

/* A new JSON document for `a` (caller decrefs), or NULL when out of memory (with
 * tracking on, also when jansson left a value out). */
json_t *lk_io_assembly_to_json(const struct lk_assembly *a);

/* The document as text, 2-space indented, ending in a newline; caller frees. */
char *lk_io_write_assembly(const struct lk_assembly *a);

/* The linkage-motion document for a simulation of `a` (caller decrefs), or NULL as for
 * lk_io_assembly_to_json(). */
json_t *lk_io_motion_to_json(const struct lk_assembly *a, const struct lk_motion *m);

/* One candidate / a ranked list (lk/search.h) as JSON, ids from `src`, the assembly
 * searched; with each candidate's assembly and motion when asked (caller decrefs). */
json_t *lk_candidate_to_json(const struct lk_assembly *src, const struct lk_candidate *c,
                             int with_assembly, int with_motion);
json_t *lk_candidates_to_json(const struct lk_assembly *src, const struct lk_candidates *c,
                              int with_assembly, int with_motion);

/* FNV-1a hash of the assembly's canonical text: says which assembly a list belongs to. */
uint64_t lk_assembly_fingerprint(const struct lk_assembly *a);

/*
 * Optimization runs (lk/optimize.h) as JSON, caller decrefs (NULL when out of memory); a
 * number that is not finite is written as null. The terms: {total, marker, state, joint,
 * singular, valid}. One generation, as a job's "progress": {generation, evaluations,
 * best, mean, sigma, marker_rms, sigma_min_min, terms}. A finished job's summary:
 * {kind: "optimize", job, evaluations, seed, stop, before, after, marker_rms_before,
 * marker_rms_after, sigma_min_min_before, sigma_min_min_after}.
 */
json_t *lk_io_terms_to_json(const struct lk_objective_terms *t);
json_t *lk_io_optrun_progress_to_json(const struct lk_optrun_progress *p);
json_t *lk_io_optrun_summary_to_json(const struct lk_optrun_result *r, long long job,
                                     long long seed);

/* A number as JSON: a real when finite, null otherwise (NaN and infinities have no JSON
 * form). Caller owns the reference; NULL when out of memory. */
json_t *lk_io_number(double x);

/*
 * Parse JSON text with the readers' limits (size, nesting depth, duplicate keys,
 * numbers that overflow); caller decrefs. NULL with `err` set on failure (LK_ENOMEM when
 * memory ran out, LK_EFORMAT and friends for the text).
 */
json_t *lk_io_parse(const char *text, size_t len, struct lk_error *err);

/*
 * Nesting depth of JSON text, from its brackets outside strings and without parsing, so
 * that a document nested deeper than `limit` is refused before jansson builds it (the
 * one such scan: lk_io_parse() and the daemon's body parser use it). Counting stops at
 * the first bracket past `limit`: the result is the deepest nesting, at most limit + 1,
 * and when it is over `limit`, `*line` and `*col` (either may be NULL) locate that
 * bracket, from 1.
 */
int lk_io_json_depth(const char *text, size_t len, int limit, int *line, int *col);

/*
 * Out-of-memory tracking for jansson, whose setters fail quietly: when an allocation
 * fails inside json_object_set_new(), json_array_append_new() or a constructor, the value
 * is simply left out of the document. lk_io_track_json() routes jansson's allocations
 * through malloc() and counts, per thread, those that fail (a small block malloc refuses
 * comes from a few spares instead, as jansson's lexer aborts the process when it gets
 * none, but it counts all the same); lk_io_json_failures() is the
 * calling thread's count (always 0 without tracking). Comparing it before and after
 * building a document tells whether the document is whole. Call lk_io_track_json() once,
 * before any thread uses jansson.
 */
void lk_io_track_json(void);
unsigned long lk_io_json_failures(void);

/* Read a whole file (at most `max` bytes) into a NUL-terminated buffer; caller frees. */
char *lk_io_slurp(const char *path, size_t max, size_t *len, struct lk_error *err);

/*
 * Write `len` bytes to `path` without breaking what is there (server/io/file.c): a
 * regular file (or a new one) is replaced atomically (temporary file in its directory,
 * fsync, rename) and keeps its mode; a symbolic link is written through to its target; a
 * character device, a FIFO or /dev/stdout is written directly; "-" is standard output.
 * 0 or -errno (-EISDIR for a directory, -ENOENT for a missing directory...).
 */
int lk_io_write_file(const char *path, const char *data, size_t len);

/* Base64 with padding of `n` bytes (caller frees), NULL when out of memory. */
char *lk_io_base64_encode(const void *data, size_t n);
/* Decode padded base64 `s` (no whitespace) into *out (caller frees) of *n bytes. 0, -1
 * when malformed, or LK_ENOMEM. */
int lk_io_base64_decode(const char *s, unsigned char **out, size_t *n);
/* Base64url (RFC 4648 section 5, no padding) of `n` bytes into `out` (`outn` bytes, at
 * least 4 * n / 3 + 2), NUL-terminated. Its length, or -1 when it does not fit. */
int lk_io_base64url_encode(const void *data, size_t n, char *out, size_t outn);

/* ---------------------------------------------------------------- shaped links
 * The "shape" fields of the document (server/io/shape_json.c). */

/*
 * Read the "shape" fields of the components of `a` into `s` (uninitialised): one link
 * per component with a valid shape, pins resolved by id. A shape that names a pin not
 * on its component, has fewer than two pins or a tangent count that differs is skipped
 * (older or edited files still load; the part is then straight). Returns 0 or LK_ENOMEM.
 */
int lk_shape_read(struct lk_shape *s, const struct lk_assembly *a);

/*
 * Write `s` into the components' extra fields: "shape" on every shaped component,
 * removed from the others. Returns 0 or LK_ENOMEM.
 */
int lk_shape_write(const struct lk_shape *s, struct lk_assembly *a);

/* The "shape" field of one link as JSON text (caller frees), or NULL when out of memory.
 */
char *lk_shape_link_json(const struct lk_shape_link *l, const struct lk_assembly *a);

#endif
