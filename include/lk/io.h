/*
 * JSON in and out: the linkage-assembly document (shared FORMAT.md) and the
 * linkage-motion document, with jansson. This layer (liblkio.a) sits between the core
 * (liblk.a, no I/O) and the programs: the `linkage` command and the `linkaged` daemon.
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

#include "lk/assembly.h"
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

/*
 * Parse JSON text with the readers' limits (size, nesting depth, duplicate keys,
 * numbers that overflow); caller decrefs. NULL with `err` set on failure (LK_ENOMEM when
 * memory ran out, LK_EFORMAT and friends for the text).
 */
json_t *lk_io_parse(const char *text, size_t len, struct lk_error *err);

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

/* Write `len` bytes to `path` atomically (temporary file, fsync, rename). 0 or -errno. */
int lk_io_write_file(const char *path, const char *data, size_t len);

/* Base64 with padding of `n` bytes (caller frees), NULL when out of memory. */
char *lk_io_base64_encode(const void *data, size_t n);
/* Decode padded base64 `s` (no whitespace) into *out (caller frees) of *n bytes. 0, -1
 * when malformed, or LK_ENOMEM. */
int lk_io_base64_decode(const char *s, unsigned char **out, size_t *n);
/* Base64url (RFC 4648 section 5, no padding) of `n` bytes into `out` (`outn` bytes, at
 * least 4 * n / 3 + 2), NUL-terminated. Its length, or -1 when it does not fit. */
int lk_io_base64url_encode(const void *data, size_t n, char *out, size_t outn);

#endif
