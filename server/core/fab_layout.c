/*
 * Sheet layout of part outlines (include/lk/fab.h, lk_fab_layout()) for cutting: every
 * part turned to its smallest bounding box, lying flat, then shelves of boxes tallest
 * first. No I/O.
 */
#include <math.h>
#include <stdlib.h>

#include "core/fab_internal.h"
#include "lk/fab.h"

struct lay_item {
    int idx;
    double w, h;
};

static int cmp_height(const void *a, const void *b)
{
    const struct lay_item *x = a, *y = b;
    if (x->h != y->h)
        return x->h < y->h ? 1 : -1;
    return x->idx - y->idx;
}

/* Bounding box (min x, min y, max x, max y) of shape `s` turned by `angle`. */
static void turned_box(const struct lk_fab_shape *s, double angle, double b[4])
{
    double c = cos(angle), sn = sin(angle);
    b[0] = b[1] = INFINITY;
    b[2] = b[3] = -INFINITY;
    for (int l = 0; l < s->n_loops; l++)
        for (int q = 0; q < s->loops[l].n; q++) {
            const double *p = s->loops[l].pts + 2 * q;
            double x = c * p[0] - sn * p[1], y = sn * p[0] + c * p[1];
            b[0] = fmin(b[0], x);
            b[1] = fmin(b[1], y);
            b[2] = fmax(b[2], x);
            b[3] = fmax(b[3], y);
        }
}

int lk_fab_layout(const struct lk_fab_shape *shapes, int n, double w, double h, double gap,
                  struct lk_fab_place *place, struct lk_error *err)
{
    struct lay_item *it = malloc(((size_t)n + 1) * sizeof *it);
    double *lo = malloc(((size_t)n + 1) * 2 * sizeof *lo);
    if (!it || !lo) {
        free(it);
        free(lo);
        return lk_error_set(err, LK_ENOMEM, -1, NULL, "out of memory");
    }
    for (int i = 0; i < n; i++) {
        /* The turn (1 degree steps) with the smallest box, lying flat (wider than tall). */
        double best = INFINITY;
        for (int k = 0; k < 180; k++) {
            double ang = PI * k / 180, b[4];
            turned_box(&shapes[i], ang, b);
            double bw = b[2] - b[0], bh = b[3] - b[1];
            double score = bw * bh * (bw >= bh ? 1 : 1 + 1e-9);
            if (score < best * (1 - 1e-9)) {
                best = score;
                place[i].angle = ang;
                it[i].w = bw;
                it[i].h = bh;
                lo[2 * i] = b[0];
                lo[2 * i + 1] = b[1];
            }
        }
        if (it[i].h > it[i].w) { /* lie flat: a quarter turn more */
            double b[4];
            place[i].angle += PI / 2;
            turned_box(&shapes[i], place[i].angle, b);
            it[i].w = b[2] - b[0];
            it[i].h = b[3] - b[1];
            lo[2 * i] = b[0];
            lo[2 * i + 1] = b[1];
        }
        it[i].idx = i;
        if (it[i].w + 2 * gap > w || it[i].h + 2 * gap > h) {
            double pw = it[i].w, ph = it[i].h;
            free(it);
            free(lo);
            return lk_error_set(err, LK_ERANGE, i, NULL,
                                "part %d (%.1f x %.1f) does not fit on a %.1f x %.1f sheet", i,
                                pw, ph, w, h);
        }
    }
    qsort(it, (size_t)n, sizeof *it, cmp_height);
    int sheet = 0;
    double x = gap, y = gap, shelf = 0;
    for (int k = 0; k < n; k++) {
        int i = it[k].idx;
        if (x + it[k].w + gap > w) {
            x = gap;
            y += shelf + gap;
            shelf = 0;
        }
        if (y + it[k].h + gap > h) {
            sheet++;
            x = gap;
            y = gap;
            shelf = 0;
        }
        place[i].sheet = sheet;
        place[i].dx = x - lo[2 * i];
        place[i].dy = y - lo[2 * i + 1];
        x += it[k].w + gap;
        shelf = fmax(shelf, it[k].h);
    }
    free(it);
    free(lo);
    return n > 0 ? sheet + 1 : 0;
}
