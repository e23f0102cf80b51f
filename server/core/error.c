/*
 * Error codes and messages of the core, produced from the single LK_ERRNO_MAP table, and
 * the caller-owned error detail struct.
 */
#include <stdarg.h>
#include <stdio.h>
#include <string.h>

#include "lk/err.h"

const char *lk_strerror(int err)
{
    switch (err) {
    case 0:
        return "success";
#define XX(name, msg)                                                                   \
    case LK_##name:                                                                     \
        return msg;
        LK_ERRNO_MAP(XX)
#undef XX
    default:
        return "unknown error";
    }
}

const char *lk_errname(int err)
{
    switch (err) {
    case 0:
        return "OK";
#define XX(name, msg)                                                                   \
    case LK_##name:                                                                     \
        return #name;
        LK_ERRNO_MAP(XX)
#undef XX
    default:
        return "EUNKNOWN";
    }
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
