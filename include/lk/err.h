/*
 * Error codes and error details of the Linkage Studio core.
 *
 * Every core function returns 0 on success or a negative LK_E* code. Where a caller wants
 * to know more (which pin, which sample, what was expected), it passes a caller-owned
 * struct lk_error; the first error recorded wins and nothing is allocated on the error
 * path. All functions here are safe from any thread.
 *
 * Layer: core, liblk.a.
 */
#ifndef LK_ERR_H
#define LK_ERR_H

#include <stddef.h>

#define LK_ERRNO_MAP(XX)                                                                \
    XX(EINVAL, "invalid argument")                                                      \
    XX(ENOMEM, "out of memory")                                                         \
    XX(EFORMAT, "malformed document")                                                   \
    XX(EDOF, "degrees of freedom do not balance")                                       \
    XX(ENOCONVERGE, "solver did not converge")                                          \
    XX(ESINGULAR, "constraint Jacobian is singular")                                    \
    XX(ELOCK, "mechanism locks")                                                        \
    XX(EBRANCH, "mechanism jumped to another assembly branch")                          \
    XX(ENOCLOSE, "motion cycle does not close")                                         \
    XX(ENOTFOUND, "no such item")                                                       \
    XX(ESTATE, "operation not possible in this state")                                  \
    XX(ERANGE, "value out of range")                                                    \
    XX(ETOOBIG, "input too large")                                                      \
    XX(ECANCELED, "operation canceled")

enum lk_errno {
    LK_OK = 0,
#define LK__ERR_ENUM(name, msg) LK_##name,
    LK__ERR_FIRST = -1000,
    LK_ERRNO_MAP(LK__ERR_ENUM)
#undef LK__ERR_ENUM
    LK__ERR_LAST
};

/* Static message for an error code; never NULL. */
const char *lk_strerror(int err);
/* Short machine name for an error code ("EINVAL"); never NULL. */
const char *lk_errname(int err);

/*
 * Details of a failure. `path` names where, as a JSON path into the linkage-assembly
 * document ("$.pins[3].a") when the failure is tied to one; `item` is an index the
 * failing function documents (a sample, a component), or -1.
 */
struct lk_error {
    int code;
    int item;
    char path[96];
    char text[200];
};

/* Clear `err` (may be NULL). */
void lk_error_clear(struct lk_error *err);

/*
 * Record a failure in `err` unless it already holds one (the first error wins), and
 * return `code`. `err` may be NULL. `path` may be NULL. printf-style `fmt`.
 */
int lk_error_set(struct lk_error *err, int code, int item, const char *path,
                 const char *fmt, ...) __attribute__((format(printf, 5, 6)));

#endif
