/*
 * What the export writers share (io/export_internal.h): the output buffer and the
 * figures of a part, a hole and a pin that every format writes. The pipeline
 * (export.c) calls the writers, and the writers call these; nothing here calls back.
 */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "io/export_internal.h"

/* ---------------------------------------------------------------- output buffer */

#define OBUF_MAX ((size_t)1 << 30)

static void ob_grow(struct lk__obuf *b, size_t more)
{
    if (b->failed)
        return;
    if (b->n + more + 1 <= b->cap)
        return;
    size_t nc = b->cap ? b->cap : 65536;
    while (nc < b->n + more + 1)
        nc *= 2;
    char *s = nc <= OBUF_MAX ? realloc(b->s, nc) : NULL;
    if (!s) {
        free(b->s);
        b->s = NULL;
        b->failed = 1;
        return;
    }
    b->s = s;
    b->cap = nc;
}

void lk__ob_bytes(struct lk__obuf *b, const void *p, size_t n)
{
    ob_grow(b, n);
    if (b->failed)
        return;
    memcpy(b->s + b->n, p, n);
    b->n += n;
    b->s[b->n] = '\0';
}

void lk__ob_printf(struct lk__obuf *b, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    int n = vsnprintf(NULL, 0, fmt, ap);
    va_end(ap);
    if (n < 0) {
        b->failed = 1;
        return;
    }
    ob_grow(b, (size_t)n);
    if (b->failed)
        return;
    va_start(ap, fmt);
    vsnprintf(b->s + b->n, (size_t)n + 1, fmt, ap);
    va_end(ap);
    b->n += (size_t)n;
}

/* ---------------------------------------------------------------- the job, as the writers read it */

const char *lk__export_part_id(const struct lk__export_job *j, int i)
{
    return j->a->comps[j->f->parts[i].comp].id;
}

void lk__export_hole_circle(const struct lk_fab_loop *l, double *cx, double *cy, double *r)
{
    double x = 0, y = 0;
    for (int k = 0; k < l->n; k++) {
        x += l->pts[2 * k];
        y += l->pts[2 * k + 1];
    }
    x /= l->n;
    y /= l->n;
    *cx = x;
    *cy = y;
    *r = hypot(l->pts[0] - x, l->pts[1] - y);
}

int lk__export_pin_gap(const struct lk__export_job *j, int pin)
{
    const struct lk_pin *p = &j->a->pins[pin];
    int la = j->layer[p->a], lb = j->layer[p->b];
    return la > lb ? la - lb : lb - la;
}

void lk__export_summary(const struct lk__export_job *j, struct lk__obuf *b)
{
    lk__ob_printf(b,
                  "%d parts, %d layers, %d sheets of %.1f x %.1f, holes %.3f, thickness %.3f",
                  j->n, j->n_layers, j->sheets, j->W, j->H, j->hole, j->T);
}
