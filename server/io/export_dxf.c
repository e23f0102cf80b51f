/*
 * DXF cutting sheets (include/lk/export.h, LK_EXPORT_DXF): AutoCAD R12 ASCII, sheets side
 * by side, with layers SHEET (borders), CUT (outlines as closed polylines), HOLES
 * (circles), LABELS and LIST (the layer/part list below the sheets).
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "io/export_internal.h"

/* DXF text: one line, printable ASCII only. */
static void dxf_text(char *dst, size_t cap, const char *s)
{
    size_t k = 0;
    for (; *s && k + 1 < cap; s++)
        dst[k++] = (*s >= 0x20 && *s < 0x7f) ? *s : '?';
    dst[k] = '\0';
}

static void dxf_polyline(struct lk__obuf *b, const char *layer, const double *pts, int n,
                         double dx, double dy)
{
    lk__ob_printf(b, "0\nPOLYLINE\n8\n%s\n66\n1\n70\n1\n10\n0.0\n20\n0.0\n30\n0.0\n", layer);
    for (int k = 0; k < n; k++)
        lk__ob_printf(b, "0\nVERTEX\n8\n%s\n10\n%.6f\n20\n%.6f\n30\n0.0\n", layer,
                      pts[2 * k] + dx, pts[2 * k + 1] + dy);
    lk__ob_printf(b, "0\nSEQEND\n8\n%s\n", layer);
}

static void dxf_label(struct lk__obuf *b, const char *layer, double x, double y, double h,
                      const char *text)
{
    char t[256];
    dxf_text(t, sizeof t, text);
    lk__ob_printf(b, "0\nTEXT\n8\n%s\n10\n%.6f\n20\n%.6f\n30\n0.0\n40\n%.4f\n1\n%s\n", layer, x,
                  y, h, t);
}

void lk__export_dxf(const struct lk__export_job *j, struct lk__obuf *b)
{
    static const struct {
        const char *name;
        int colour;
    } layers[] = {{"SHEET", 8}, {"CUT", 1}, {"HOLES", 5}, {"LABELS", 7}, {"LIST", 3}};
    double sep = LK__EXPORT_SHEET_SEP;
    lk__ob_printf(b,
                  "999\nlinkage parts\n0\nSECTION\n2\nHEADER\n9\n$ACADVER\n1\nAC1009\n"
                  "9\n$INSUNITS\n70\n%d\n0\nENDSEC\n",
                  j->a->units && strcmp(j->a->units, "mm") == 0 ? 4 : 0);
    lk__ob_printf(b,
                  "0\nSECTION\n2\nTABLES\n0\nTABLE\n2\nLTYPE\n70\n1\n0\nLTYPE\n2\nCONTINUOUS\n"
                  "70\n0\n3\nSolid line\n72\n65\n73\n0\n40\n0.0\n0\nENDTAB\n");
    lk__ob_printf(b, "0\nTABLE\n2\nLAYER\n70\n%d\n", (int)(sizeof layers / sizeof layers[0]));
    for (size_t k = 0; k < sizeof layers / sizeof layers[0]; k++)
        lk__ob_printf(b, "0\nLAYER\n2\n%s\n70\n0\n62\n%d\n6\nCONTINUOUS\n", layers[k].name,
                      layers[k].colour);
    lk__ob_printf(b, "0\nENDTAB\n0\nENDSEC\n0\nSECTION\n2\nENTITIES\n");
    for (int s = 0; s < j->sheets; s++) {
        double ox = s * (j->W + sep);
        double border[8] = {0, 0, j->W, 0, j->W, j->H, 0, j->H};
        dxf_polyline(b, "SHEET", border, 4, ox, 0);
        char t[160];
        snprintf(t, sizeof t, "sheet %d", s + 1);
        dxf_label(b, "SHEET", ox, j->H + 2, 5, t);
        for (int i = 0; i < j->n; i++) {
            if (j->place[i].sheet != s)
                continue;
            const struct lk_fab_shape *sh = &j->placed[i];
            for (int l = 0; l < sh->n_loops; l++) {
                if (sh->loops[l].pin >= 0) {
                    double cx, cy, r;
                    lk__export_hole_circle(&sh->loops[l], &cx, &cy, &r);
                    lk__ob_printf(
                        b, "0\nCIRCLE\n8\nHOLES\n10\n%.6f\n20\n%.6f\n30\n0.0\n40\n%.6f\n",
                        cx + ox, cy, 0.5 * j->hole);
                } else {
                    dxf_polyline(b, "CUT", sh->loops[l].pts, sh->loops[l].n, ox, 0);
                }
            }
            double fs = fmin(0.8 * j->f->bar_width, 0.3 * (sh->bbox[3] - sh->bbox[1]));
            char lab[200];
            snprintf(lab, sizeof lab, "%.150s L%d", lk__export_part_id(j, i), j->layer[i]);
            dxf_label(b, "LABELS",
                      0.5 * (sh->bbox[0] + sh->bbox[2]) + ox - 0.3 * fs * strlen(lab),
                      0.5 * (sh->bbox[1] + sh->bbox[3]) - 0.5 * fs, fs, lab);
        }
    }
    /* The list below the sheets: the headline, then a line per layer. */
    for (int L = -1; L < j->n_layers; L++) {
        struct lk__obuf line = {0};
        if (L < 0)
            lk__export_summary(j, &line);
        else
            lk__ob_printf(&line, "layer %d:", L);
        for (int i = 0; i < j->n && L >= 0; i++)
            if (j->layer[i] == L)
                lk__ob_printf(&line, " %s (sheet %d)", lk__export_part_id(j, i),
                              j->place[i].sheet + 1);
        if (line.failed) {
            b->failed = 1;
            break;
        }
        dxf_label(b, "LIST", 0, -10 - 8 * (L + 1), 5, line.s);
        free(line.s);
    }
    lk__ob_printf(b, "0\nENDSEC\n0\nEOF\n");
}
