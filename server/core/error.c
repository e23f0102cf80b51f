/*
 * Error codes and messages of the core, produced from the single LK_ERRNO_MAP table, and
 * the caller-owned error detail struct.
 */
#include <stdarg.h>
#include <stdio.h>
#include <string.h>

#include "lk/err.h"

/* The table's row for `err`, or NULL: codes run from LK__ERR_FIRST + 1 upwards. */
static const struct errrow {
    const char *name, *msg;
} *row(int err)
{
    static const struct errrow rows[] = {
#define XX(name, msg) {#name, msg},
        LK_ERRNO_MAP(XX)
#undef XX
    };
    int k = err - (LK__ERR_FIRST + 1);
    return k >= 0 && k < (int)(sizeof rows / sizeof rows[0]) ? &rows[k] : NULL;
}

const char *lk_strerror(int err)
{
    const struct errrow *r = row(err);
    return err == 0 ? "success" : r ? r->msg : "unknown error";
}

const char *lk_errname(int err)
{
    const struct errrow *r = row(err);
    return err == 0 ? "OK" : r ? r->name : "EUNKNOWN";
}

void lk_error_clear(struct lk_error *err)
{
    if (!err)
        return;
    err->code = 0;
    err->item = -1;
    err->path[0] = '\0';
    err->text[0] = '\0';
}

int lk_error_set(struct lk_error *err, int code, int item, const char *path,
                 const char *fmt, ...)
{
    if (!err || err->code != 0)
        return code;
    err->code = code;
    err->item = item;
    snprintf(err->path, sizeof err->path, "%s", path ? path : "");
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(err->text, sizeof err->text, fmt, ap);
    va_end(ap);
    return code;
}
