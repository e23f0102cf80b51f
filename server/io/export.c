/*
 * Fabrication files (include/lk/fab.h, "export"): SVG and DXF (R12, ASCII) cutting
 * sheets with part outlines, pin holes, labels and a layer/part list; a binary STL plate
 * with every part extruded; a JSON description of the parts. Everything is written to a
 * memory buffer; the `linkage` command writes it to a file.
 */
#include <jansson.h>
#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "lk/fab.h"
#include "lk/shape.h"

/* Growing output buffer with a hard cap (1 GiB); frees itself on failure. */
struct obuf {
    char *s;
    size_t n, cap;
    int failed;
};

#define OBUF_MAX ((size_t)1 << 30)

static void ob_grow(struct obuf *b, size_t more)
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

static void ob_bytes(struct obuf *b, const void *p, size_t n)
{
    ob_grow(b, n);
    if (b->failed)
        return;
    memcpy(b->s + b->n, p, n);
    b->n += n;
    b->s[b->n] = '\0';
}

static void ob_printf(struct obuf *b, const char *fmt, ...)
    __attribute__((format(printf, 2, 3)));

static void ob_printf(struct obuf *b, const char *fmt, ...)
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

/* XML text: escape markup characters, replace control characters. */
static void ob_xml(struct obuf *b, const char *s)
{
    for (; *s; s++) {
        unsigned char c = (unsigned char)*s;
        if (c == '<')
            ob_printf(b, "&lt;");
        else if (c == '>')
            ob_printf(b, "&gt;");
        else if (c == '&')
            ob_printf(b, "&amp;");
        else if (c == '"')
            ob_printf(b, "&quot;");
        else if (c < 0x20)
            ob_printf(b, "?");
        else
            ob_bytes(b, s, 1);
    }
}

/* DXF text: one line, printable ASCII only. */
static void dxf_text(char *dst, size_t cap, const char *s)
{
    size_t k = 0;
    for (; *s && k + 1 < cap; s++)
        dst[k++] = (*s >= 0x20 && *s < 0x7f) ? *s : '?';
    dst[k] = '\0';
}

/* ---------------------------------------------------------------- extra fields */

int lk_export_component_layer(const struct lk_component *c)
{
    if (!c->extra)
        return -1;
    json_t *x = json_loads(c->extra, 0, NULL);
    json_t *v = json_object_get(x, "layer");
    int layer =
        json_is_integer(v) && json_integer_value(v) >= 0 && json_integer_value(v) < 100000
            ? (int)json_integer_value(v)
            : -1;
    json_decref(x);
    return layer;
}

int lk_export_set_extra_json(char **extra, const char *key, const char *json)
{
    json_t *val = json_loads(json, JSON_DECODE_ANY, NULL);
    if (!val)
        return LK_EINVAL;
    json_t *obj = *extra ? json_loads(*extra, 0, NULL) : json_object();
    if (!json_is_object(obj)) {
        json_decref(obj);
        obj = json_object();
    }
    if (!obj || json_object_set_new(obj, key, val)) {
        json_decref(obj);
        return LK_ENOMEM;
    }
    char *s = json_dumps(obj, JSON_COMPACT | JSON_PRESERVE_ORDER | JSON_REAL_PRECISION(17));
    json_decref(obj);
    if (!s)
        return LK_ENOMEM;
    free(*extra);
    *extra = s;
    return 0;
}

int lk_export_set_extra_int(char **extra, const char *key, long value)
{
    char buf[32];
    snprintf(buf, sizeof buf, "%ld", value);
    return lk_export_set_extra_json(extra, key, buf);
}

int lk_export_fab_init(struct lk_fab *f, const struct lk_assembly *a,
                       const struct lk_fab_options *o, struct lk_error *err)
{
    struct lk_fab_options opt = {0};
    if (o)
        opt = *o;
    if (opt.shape)
        return lk_fab_init(f, a, &opt, err);
    struct lk_shape sh;
    if (lk_shape_read(&sh, a)) {
        memset(f, 0, sizeof *f);
        return lk_error_set(err, LK_ENOMEM, -1, NULL, "out of memory");
    }
    opt.shape = sh.n_links ? &sh : NULL;
    int rc = lk_fab_init(f, a, &opt, err);
    lk_shape_release(&sh);
    return rc;
}

/* ---------------------------------------------------------------- shared */

struct job {
    const struct lk_assembly *a;
    const struct lk_fab *f;
    int n;
    struct lk_fab_shape *local, *placed;
    struct lk_fab_place *place;
    int *layer;
    int sheets, n_layers;
    double W, H, gap, T, hole;
    double pin_d; /* the pins' shaft diameter: the hole without its clearance */
};

static void job_release(struct job *j)
{
    for (int i = 0; i < j->n; i++) {
        if (j->local)
            lk_fab_shape_release(&j->local[i]);
        if (j->placed)
            lk_fab_shape_release(&j->placed[i]);
    }
    free(j->local);
    free(j->placed);
    free(j->place);
    free(j->layer);
}

static int copy_shape(struct lk_fab_shape *dst, const struct lk_fab_shape *src)
{
    *dst = *src;
    dst->loops = malloc(((size_t)src->n_loops + 1) * sizeof *dst->loops);
    if (!dst->loops) {
        memset(dst, 0, sizeof *dst);
        return LK_ENOMEM;
    }
    for (int l = 0; l < src->n_loops; l++) {
        dst->loops[l] = src->loops[l];
        dst->loops[l].pts = malloc((size_t)src->loops[l].n * 2 * sizeof(double));
        if (!dst->loops[l].pts) {
            dst->n_loops = l;
            lk_fab_shape_release(dst);
            return LK_ENOMEM;
        }
        memcpy(dst->loops[l].pts, src->loops[l].pts,
               (size_t)src->loops[l].n * 2 * sizeof(double));
    }
    return 0;
}

static int job_init(struct job *j, const struct lk_assembly *a, const struct lk_fab *f,
                    const int *layers, const struct lk_export_options *o, struct lk_error *err)
{
    memset(j, 0, sizeof *j);
    j->a = a;
    j->f = f;
    j->n = f->n_parts;
    j->W = o && o->sheet_w > 0 ? o->sheet_w : 600;
    j->H = o && o->sheet_h > 0 ? o->sheet_h : 400;
    j->gap = o && o->gap > 0 ? o->gap : 0.5 * f->boss_radius;
    j->T = o && o->thickness > 0 ? o->thickness : 3;
    j->pin_d = o && o->hole > 0 ? o->hole : 0.6 * f->boss_radius;
    j->hole = j->pin_d + (o ? o->clearance : 0);
    if (!(j->hole > 0) || !isfinite(j->hole))
        return lk_error_set(err, LK_EINVAL, -1, NULL,
                            "hole diameter plus clearance must be > 0");
    j->local = calloc((size_t)j->n + 1, sizeof *j->local);
    j->placed = calloc((size_t)j->n + 1, sizeof *j->placed);
    j->place = calloc((size_t)j->n + 1, sizeof *j->place);
    j->layer = calloc((size_t)j->n + 1, sizeof *j->layer);
    if (!j->local || !j->placed || !j->place || !j->layer)
        return lk_error_set(err, LK_ENOMEM, -1, NULL, "out of memory");
    for (int i = 0; i < j->n; i++) {
        int L = layers ? layers[i] : lk_export_component_layer(&a->comps[f->parts[i].comp]);
        j->layer[i] = L < 0 ? 0 : L;
        if (j->layer[i] + 1 > j->n_layers)
            j->n_layers = j->layer[i] + 1;
        int rc = lk_fab_outline(f, i, j->hole, &j->local[i], err);
        if (rc) {
            if (err && err->text[0]) {
                char t[200];
                snprintf(t, sizeof t, "%s", err->text);
                snprintf(err->text, sizeof err->text, "%.80s: %.110s",
                         a->comps[f->parts[i].comp].id, t);
            }
            return rc;
        }
    }
    int s = lk_fab_layout(j->local, j->n, j->W, j->H, j->gap, j->place, err);
    if (s < 0) {
        if (err && err->item >= 0 && err->item < j->n) {
            char t[200];
            snprintf(t, sizeof t, "%s", err->text);
            snprintf(err->text, sizeof err->text, "%.80s: %.110s (use --sheet WxH)",
                     a->comps[f->parts[err->item].comp].id, t);
        }
        return s;
    }
    j->sheets = s;
    for (int i = 0; i < j->n; i++) {
        if (copy_shape(&j->placed[i], &j->local[i]))
            return lk_error_set(err, LK_ENOMEM, -1, NULL, "out of memory");
        lk_fab_shape_move(&j->placed[i], j->place[i].angle, j->place[i].dx, j->place[i].dy);
    }
    return 0;
}

static const char *part_id(const struct job *j, int i)
{
    return j->a->comps[j->f->parts[i].comp].id;
}

/* Centre and radius of a pin-hole loop. */
static void hole_circle(const struct lk_fab_loop *l, double *cx, double *cy, double *r)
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

/* ---------------------------------------------------------------- SVG */

static void write_svg(struct job *j, struct obuf *b)
{
    double sep = 20, line = 6;
    double list_h = line * (j->n_layers + 3);
    double total_h = j->sheets * j->H + (j->sheets - 1) * sep + sep + list_h;
    const char *units = j->a->units ? j->a->units : "mm";
    int mm = strcmp(units, "mm") == 0 || strcmp(units, "cm") == 0 || strcmp(units, "in") == 0;
    ob_printf(b, "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n");
    ob_printf(b,
              "<svg xmlns=\"http://www.w3.org/2000/svg\" version=\"1.1\" width=\"%.3f%s\" "
              "height=\"%.3f%s\" viewBox=\"0 0 %.3f %.3f\">\n",
              j->W, mm ? units : "", total_h, mm ? units : "", j->W, total_h);
    ob_printf(b, "<title>");
    ob_xml(b, j->a->name ? j->a->name : "linkage");
    ob_printf(b, " parts</title>\n<style>.sheet{fill:none;stroke:#999;stroke-width:0.3}"
                 ".cut{fill:none;stroke:#d00;stroke-width:0.2}"
                 ".hole{fill:none;stroke:#00d;stroke-width:0.2}"
                 ".label{font-family:sans-serif;fill:#000}</style>\n");
    for (int s = 0; s < j->sheets; s++) {
        double top = s * (j->H + sep);
        ob_printf(b,
                  "<g id=\"sheet-%d\">\n<rect class=\"sheet\" x=\"0\" y=\"%.4f\" "
                  "width=\"%.4f\" height=\"%.4f\"/>\n",
                  s + 1, top, j->W, j->H);
        for (int i = 0; i < j->n; i++) {
            if (j->place[i].sheet != s)
                continue;
            const struct lk_fab_shape *sh = &j->placed[i];
            ob_printf(b, "<g class=\"part\" id=\"part-");
            ob_xml(b, part_id(j, i));
            ob_printf(b,
                      "\" data-layer=\"%d\">\n<path class=\"cut\" fill-rule=\"evenodd\" d=\"",
                      j->layer[i]);
            for (int l = 0; l < sh->n_loops; l++) {
                if (sh->loops[l].pin >= 0)
                    continue;
                for (int k = 0; k < sh->loops[l].n; k++)
                    ob_printf(b, "%s%.4f %.4f", k ? " L" : "M", sh->loops[l].pts[2 * k],
                              top + j->H - sh->loops[l].pts[2 * k + 1]);
                ob_printf(b, " Z ");
            }
            ob_printf(b, "\"/>\n");
            for (int l = 0; l < sh->n_loops; l++) {
                if (sh->loops[l].pin < 0)
                    continue;
                double cx, cy, r;
                hole_circle(&sh->loops[l], &cx, &cy, &r);
                ob_printf(b,
                          "<circle class=\"hole\" cx=\"%.4f\" cy=\"%.4f\" r=\"%.4f\" "
                          "data-pin=\"",
                          cx, top + j->H - cy, 0.5 * j->hole);
                ob_xml(b, j->a->pins[sh->loops[l].pin].id);
                ob_printf(b, "\"/>\n");
            }
            double fs = fmin(0.8 * j->f->bar_width, 0.3 * (sh->bbox[3] - sh->bbox[1]));
            ob_printf(b,
                      "<text class=\"label\" x=\"%.4f\" y=\"%.4f\" font-size=\"%.3f\" "
                      "text-anchor=\"middle\">",
                      0.5 * (sh->bbox[0] + sh->bbox[2]),
                      top + j->H - 0.5 * (sh->bbox[1] + sh->bbox[3]) + 0.35 * fs, fs);
            ob_xml(b, part_id(j, i));
            ob_printf(b, " L%d</text>\n</g>\n", j->layer[i]);
        }
        ob_printf(b, "</g>\n");
    }
    double y = j->sheets * (j->H + sep);
    ob_printf(b, "<g id=\"parts-list\" class=\"label\" font-size=\"%.2f\">\n", 0.8 * line);
    ob_printf(b,
              "<text x=\"2\" y=\"%.3f\">%d parts, %d layers, %d sheets of %.1f x %.1f, "
              "holes %.3f, thickness %.3f</text>\n",
              y + line, j->n, j->n_layers, j->sheets, j->W, j->H, j->hole, j->T);
    for (int L = 0; L < j->n_layers; L++) {
        ob_printf(b, "<text x=\"2\" y=\"%.3f\">layer %d:", y + line * (L + 2), L);
        for (int i = 0; i < j->n; i++)
            if (j->layer[i] == L) {
                ob_printf(b, " ");
                ob_xml(b, part_id(j, i));
                ob_printf(b, " (sheet %d)", j->place[i].sheet + 1);
            }
        ob_printf(b, "</text>\n");
    }
    ob_printf(b, "</g>\n</svg>\n");
}

/* ---------------------------------------------------------------- DXF */

static void dxf_polyline(struct obuf *b, const char *layer, const double *pts, int n, double dx,
                         double dy)
{
    ob_printf(b, "0\nPOLYLINE\n8\n%s\n66\n1\n70\n1\n10\n0.0\n20\n0.0\n30\n0.0\n", layer);
    for (int k = 0; k < n; k++)
        ob_printf(b, "0\nVERTEX\n8\n%s\n10\n%.6f\n20\n%.6f\n30\n0.0\n", layer, pts[2 * k] + dx,
                  pts[2 * k + 1] + dy);
    ob_printf(b, "0\nSEQEND\n8\n%s\n", layer);
}

static void dxf_label(struct obuf *b, const char *layer, double x, double y, double h,
                      const char *text)
{
    char t[256];
    dxf_text(t, sizeof t, text);
    ob_printf(b, "0\nTEXT\n8\n%s\n10\n%.6f\n20\n%.6f\n30\n0.0\n40\n%.4f\n1\n%s\n", layer, x, y,
              h, t);
}

static void write_dxf(struct job *j, struct obuf *b)
{
    static const struct {
        const char *name;
        int colour;
    } layers[] = {{"SHEET", 8}, {"CUT", 1}, {"HOLES", 5}, {"LABELS", 7}, {"LIST", 3}};
    double sep = 20;
    ob_printf(b,
              "999\nlinkage parts\n0\nSECTION\n2\nHEADER\n9\n$ACADVER\n1\nAC1009\n"
              "9\n$INSUNITS\n70\n%d\n0\nENDSEC\n",
              j->a->units && strcmp(j->a->units, "mm") == 0 ? 4 : 0);
    ob_printf(b, "0\nSECTION\n2\nTABLES\n0\nTABLE\n2\nLTYPE\n70\n1\n0\nLTYPE\n2\nCONTINUOUS\n"
                 "70\n0\n3\nSolid line\n72\n65\n73\n0\n40\n0.0\n0\nENDTAB\n");
    ob_printf(b, "0\nTABLE\n2\nLAYER\n70\n%d\n", (int)(sizeof layers / sizeof layers[0]));
    for (size_t k = 0; k < sizeof layers / sizeof layers[0]; k++)
        ob_printf(b, "0\nLAYER\n2\n%s\n70\n0\n62\n%d\n6\nCONTINUOUS\n", layers[k].name,
                  layers[k].colour);
    ob_printf(b, "0\nENDTAB\n0\nENDSEC\n0\nSECTION\n2\nENTITIES\n");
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
                    hole_circle(&sh->loops[l], &cx, &cy, &r);
                    ob_printf(b, "0\nCIRCLE\n8\nHOLES\n10\n%.6f\n20\n%.6f\n30\n0.0\n40\n%.6f\n",
                              cx + ox, cy, 0.5 * j->hole);
                } else {
                    dxf_polyline(b, "CUT", sh->loops[l].pts, sh->loops[l].n, ox, 0);
                }
            }
            double fs = fmin(0.8 * j->f->bar_width, 0.3 * (sh->bbox[3] - sh->bbox[1]));
            char lab[200];
            snprintf(lab, sizeof lab, "%.150s L%d", part_id(j, i), j->layer[i]);
            dxf_label(b, "LABELS",
                      0.5 * (sh->bbox[0] + sh->bbox[2]) + ox - 0.3 * fs * strlen(lab),
                      0.5 * (sh->bbox[1] + sh->bbox[3]) - 0.5 * fs, fs, lab);
        }
    }
    char t[256];
    snprintf(t, sizeof t,
             "%d parts, %d layers, %d sheets of %.1f x %.1f, holes %.3f, "
             "thickness %.3f",
             j->n, j->n_layers, j->sheets, j->W, j->H, j->hole, j->T);
    dxf_label(b, "LIST", 0, -10, 5, t);
    for (int L = 0; L < j->n_layers; L++) {
        struct obuf line = {0};
        ob_printf(&line, "layer %d:", L);
        for (int i = 0; i < j->n; i++)
            if (j->layer[i] == L)
                ob_printf(&line, " %s (sheet %d)", part_id(j, i), j->place[i].sheet + 1);
        if (line.failed) {
            b->failed = 1;
            break;
        }
        dxf_label(b, "LIST", 0, -10 - 8 * (L + 1), 5, line.s);
        free(line.s);
    }
    ob_printf(b, "0\nENDSEC\n0\nEOF\n");
}

/* ---------------------------------------------------------------- STL */

static void stl_f32(struct obuf *b, float v)
{
    unsigned char c[4];
    uint32_t u;
    memcpy(&u, &v, 4);
    for (int k = 0; k < 4; k++)
        c[k] = (unsigned char)(u >> (8 * k));
    ob_bytes(b, c, 4);
}

static void stl_tri(struct obuf *b, const double *p, const double *q, const double *r)
{
    double u[3] = {q[0] - p[0], q[1] - p[1], q[2] - p[2]};
    double v[3] = {r[0] - p[0], r[1] - p[1], r[2] - p[2]};
    double nrm[3] = {u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2],
                     u[0] * v[1] - u[1] * v[0]};
    double len = sqrt(nrm[0] * nrm[0] + nrm[1] * nrm[1] + nrm[2] * nrm[2]);
    for (int k = 0; k < 3; k++)
        stl_f32(b, len > 0 ? (float)(nrm[k] / len) : 0.0f);
    const double *pts[3] = {p, q, r};
    for (int t = 0; t < 3; t++)
        for (int k = 0; k < 3; k++)
            stl_f32(b, (float)pts[t][k]);
    unsigned char attr[2] = {0, 0};
    ob_bytes(b, attr, 2);
}

/*
 * Pins and spacers sized to the layer stack: pin k joining parts on layers la and lb is a
 * shaft of the nominal hole diameter and length (|la - lb| + 1) T, through both parts;
 * every layer between them gets a spacer, a tube from the hole to the boss radius, T
 * high. Prisms of HW_SEGMENTS sides.
 */
#define HW_SEGMENTS 24

static void hw_pin_span(const struct job *j, int pin, int *gap)
{
    const struct lk_pin *p = &j->a->pins[pin];
    int la = j->layer[p->a], lb = j->layer[p->b];
    *gap = la > lb ? la - lb : lb - la;
}

static void ring_point(double cx, double cy, double r, int k, double z, double out[3])
{
    double t = 2 * M_PI * (k % HW_SEGMENTS) / HW_SEGMENTS;
    out[0] = cx + r * cos(t);
    out[1] = cy + r * sin(t);
    out[2] = z;
}

/* A closed tube (ri > 0) or cylinder (ri == 0) standing on z = 0, h high. */
static uint32_t stl_tube(struct obuf *b, double cx, double cy, double ri, double ro, double h)
{
    uint32_t count = 0;
    double c0[3] = {cx, cy, 0}, c1[3] = {cx, cy, h};
    for (int k = 0; k < HW_SEGMENTS; k++) {
        double o0[3], o1[3], O0[3], O1[3]; /* outer: bottom k, k+1; top k, k+1 */
        ring_point(cx, cy, ro, k, 0, o0);
        ring_point(cx, cy, ro, k + 1, 0, o1);
        ring_point(cx, cy, ro, k, h, O0);
        ring_point(cx, cy, ro, k + 1, h, O1);
        stl_tri(b, o0, o1, O1);
        stl_tri(b, o0, O1, O0);
        count += 2;
        if (ri > 0) {
            double i0[3], i1[3], I0[3], I1[3];
            ring_point(cx, cy, ri, k, 0, i0);
            ring_point(cx, cy, ri, k + 1, 0, i1);
            ring_point(cx, cy, ri, k, h, I0);
            ring_point(cx, cy, ri, k + 1, h, I1);
            stl_tri(b, i0, I1, i1); /* inner wall faces the axis */
            stl_tri(b, i0, I0, I1);
            stl_tri(b, O0, O1, I1); /* top annulus */
            stl_tri(b, O0, I1, I0);
            stl_tri(b, o0, i1, o1); /* bottom annulus */
            stl_tri(b, o0, i0, i1);
            count += 6;
        } else {
            stl_tri(b, c1, O0, O1);
            stl_tri(b, c0, o1, o0);
            count += 2;
        }
    }
    return count;
}

static int write_stl(struct job *j, struct obuf *b, struct lk_error *err)
{
    char header[80];
    memset(header, 0, sizeof header);
    snprintf(header, sizeof header, "linkage parts plate: %d parts, thickness %.3f", j->n,
             j->T);
    ob_bytes(b, header, 80);
    ob_bytes(b, "\0\0\0\0", 4); /* triangle count, patched below */
    uint32_t count = 0;
    double sep = 20;
    for (int i = 0; i < j->n; i++) {
        const struct lk_fab_shape *sh = &j->placed[i];
        double ox = j->place[i].sheet * (j->W + sep);
        int *tris;
        int nt = lk_fab_triangulate(sh, &tris);
        if (nt < 0)
            return lk_error_set(err, nt, i, NULL, "%s: cannot triangulate the outline",
                                part_id(j, i));
        int total = 0;
        for (int l = 0; l < sh->n_loops; l++)
            total += sh->loops[l].n;
        double *v = malloc(((size_t)total + 1) * 3 * sizeof *v);
        if (!v) {
            free(tris);
            return lk_error_set(err, LK_ENOMEM, -1, NULL, "out of memory");
        }
        for (int l = 0, k = 0; l < sh->n_loops; l++)
            for (int q = 0; q < sh->loops[l].n; q++, k++) {
                v[3 * k] = sh->loops[l].pts[2 * q] + ox;
                v[3 * k + 1] = sh->loops[l].pts[2 * q + 1];
            }
        double top[3][3], bot[3][3];
        for (int t = 0; t < nt; t++) {
            for (int e = 0; e < 3; e++) {
                int k = tris[3 * t + e];
                top[e][0] = bot[e][0] = v[3 * k];
                top[e][1] = bot[e][1] = v[3 * k + 1];
                top[e][2] = j->T;
                bot[e][2] = 0;
            }
            stl_tri(b, top[0], top[1], top[2]);
            stl_tri(b, bot[0], bot[2], bot[1]);
            count += 2;
        }
        for (int l = 0, k0 = 0; l < sh->n_loops; k0 += sh->loops[l].n, l++) {
            int n = sh->loops[l].n;
            for (int q = 0; q < n; q++) {
                int a = k0 + q, c = k0 + (q + 1) % n;
                double p0[3] = {v[3 * a], v[3 * a + 1], 0}, q0[3] = {v[3 * c], v[3 * c + 1], 0};
                double p1[3] = {p0[0], p0[1], j->T}, q1[3] = {q0[0], q0[1], j->T};
                stl_tri(b, p0, q0, q1);
                stl_tri(b, p0, q1, p1);
                count += 2;
            }
        }
        free(v);
        free(tris);
    }
    /* The hardware in a row below the sheets. */
    double ro = j->f->boss_radius, ri = 0.5 * j->hole, x = ro;
    for (int k = 0; k < j->a->n_pins; k++) {
        int gap;
        hw_pin_span(j, k, &gap);
        count += stl_tube(b, x, -(ro + j->gap), 0, 0.5 * j->pin_d, (gap + 1) * j->T);
        x += 2 * ro + j->gap;
        for (int s = 0; s + 1 < gap; s++) {
            count += stl_tube(b, x, -(ro + j->gap), ri, ro, j->T);
            x += 2 * ro + j->gap;
        }
    }
    if (!b->failed)
        for (int k = 0; k < 4; k++)
            b->s[80 + k] = (char)(count >> (8 * k));
    return 0;
}

/* ---------------------------------------------------------------- JSON */

static json_t *loop_json(const struct lk_fab_loop *l)
{
    json_t *arr = json_array();
    for (int k = 0; arr && k < l->n; k++) {
        json_t *p = json_array();
        json_array_append_new(p, json_real(l->pts[2 * k]));
        json_array_append_new(p, json_real(l->pts[2 * k + 1]));
        json_array_append_new(arr, p);
    }
    return arr;
}

static char *write_json(struct job *j)
{
    json_t *doc = json_object();
    json_object_set_new(doc, "format", json_string("linkage-parts"));
    json_object_set_new(doc, "version", json_integer(1));
    if (j->a->units)
        json_object_set_new(doc, "units", json_string(j->a->units));
    json_object_set_new(doc, "bar_width", json_real(j->f->bar_width));
    json_object_set_new(doc, "boss_radius", json_real(j->f->boss_radius));
    json_object_set_new(doc, "hole", json_real(j->hole));
    json_object_set_new(doc, "thickness", json_real(j->T));
    json_object_set_new(doc, "layers", json_integer(j->n_layers));
    json_object_set_new(doc, "sheets", json_integer(j->sheets));
    json_t *sz = json_array();
    json_array_append_new(sz, json_real(j->W));
    json_array_append_new(sz, json_real(j->H));
    json_object_set_new(doc, "sheet", sz);
    json_t *hw = json_array();
    for (int k = 0; k < j->a->n_pins; k++) {
        int gap;
        hw_pin_span(j, k, &gap);
        json_array_append_new(
            hw, json_pack("{s:s,s:f,s:f,s:i,s:f,s:f,s:f,s:i}", "pin", j->a->pins[k].id,
                          "diameter", j->pin_d, "length", (gap + 1) * j->T, "spacers",
                          gap > 1 ? gap - 1 : 0, "spacer_inner", 0.5 * j->hole,
                          "spacer_outer", j->f->boss_radius, "spacer_height", j->T,
                          "segments", HW_SEGMENTS));
    }
    json_object_set_new(doc, "hardware", hw);
    json_t *parts = json_array();
    for (int i = 0; i < j->n; i++) {
        const struct lk_fab_part *p = &j->f->parts[i];
        const struct lk_fab_shape *sh = &j->local[i];
        json_t *o = json_object();
        json_object_set_new(o, "id", json_string(part_id(j, i)));
        json_object_set_new(o, "layer", json_integer(j->layer[i]));
        json_object_set_new(o, "area", json_real(sh->area));
        json_t *caps = json_array();
        for (int k = 0; k < p->n_caps; k++) {
            json_t *c = json_object();
            json_t *a = json_array(), *b = json_array();
            json_array_append_new(a, json_real(p->caps[k].a[0]));
            json_array_append_new(a, json_real(p->caps[k].a[1]));
            json_array_append_new(b, json_real(p->caps[k].b[0]));
            json_array_append_new(b, json_real(p->caps[k].b[1]));
            json_object_set_new(c, "a", a);
            json_object_set_new(c, "b", b);
            json_object_set_new(c, "r", json_real(p->caps[k].r));
            json_array_append_new(caps, c);
        }
        json_object_set_new(o, "capsules", caps);
        json_t *loops = json_array(), *holes = json_array();
        for (int l = 0; l < sh->n_loops; l++) {
            if (sh->loops[l].pin >= 0) {
                double cx, cy, r;
                hole_circle(&sh->loops[l], &cx, &cy, &r);
                json_t *h = json_object(), *at = json_array();
                json_array_append_new(at, json_real(cx));
                json_array_append_new(at, json_real(cy));
                json_object_set_new(h, "pin", json_string(j->a->pins[sh->loops[l].pin].id));
                json_object_set_new(h, "at", at);
                json_object_set_new(h, "d", json_real(j->hole));
                json_array_append_new(holes, h);
            } else {
                json_t *lo = json_object();
                json_object_set_new(lo, "hole", json_boolean(sh->loops[l].is_hole));
                json_object_set_new(lo, "points", loop_json(&sh->loops[l]));
                json_array_append_new(loops, lo);
            }
        }
        json_object_set_new(o, "loops", loops);
        json_object_set_new(o, "holes", holes);
        json_t *pl = json_object(), *off = json_array();
        json_object_set_new(pl, "sheet", json_integer(j->place[i].sheet));
        json_object_set_new(pl, "angle", json_real(j->place[i].angle));
        json_array_append_new(off, json_real(j->place[i].dx));
        json_array_append_new(off, json_real(j->place[i].dy));
        json_object_set_new(pl, "offset", off);
        json_object_set_new(o, "placement", pl);
        json_array_append_new(parts, o);
    }
    json_object_set_new(doc, "parts", parts);
    char *s = json_dumps(doc, JSON_INDENT(1) | JSON_PRESERVE_ORDER | JSON_REAL_PRECISION(17));
    json_decref(doc);
    return s;
}

int lk_export(const struct lk_assembly *a, const struct lk_fab *f, const int *layers,
              enum lk_export_format fmt, const struct lk_export_options *o, char **out,
              size_t *len, struct lk_error *err)
{
    struct job j;
    struct obuf b = {0};
    *out = NULL;
    *len = 0;
    int rc = job_init(&j, a, f, layers, o, err);
    if (rc)
        goto done;
    if (fmt == LK_EXPORT_SVG) {
        write_svg(&j, &b);
    } else if (fmt == LK_EXPORT_DXF) {
        write_dxf(&j, &b);
    } else if (fmt == LK_EXPORT_STL) {
        rc = write_stl(&j, &b, err);
    } else {
        char *s = write_json(&j);
        if (!s) {
            rc = lk_error_set(err, LK_ENOMEM, -1, NULL, "out of memory");
        } else {
            ob_printf(&b, "%s\n", s);
            free(s);
        }
    }
    if (!rc && b.failed)
        rc = lk_error_set(err, LK_ENOMEM, -1, NULL, "out of memory (output too large)");
    if (!rc) {
        *out = b.s;
        *len = b.n;
        b.s = NULL;
    }
done:
    free(b.s);
    job_release(&j);
    return rc;
}

/* ---------------------------------------------------------------- one call */

int lk_export_auto(const struct lk_assembly *a, enum lk_export_format fmt,
                   const struct lk_fab_options *fo, const struct lk_export_options *eo,
                   char **out, size_t *len, struct lk_error *err)
{
    lk_error_clear(err);
    *out = NULL;
    *len = 0;
    int have = 1;
    for (int i = 0; i < a->n_comps; i++)
        if (lk_export_component_layer(&a->comps[i]) < 0)
            have = 0;
    struct lk_fab f;
    struct lk_fab_collisions col = {0};
    struct lk_fab_layers lay = {0};
    int rc = lk_export_fab_init(&f, a, fo, err);
    if (rc)
        return rc;
    if (!have) {
        struct lk_motion m;
        struct lk_sim_options so = {.flags = LK_SIM_NO_SIGMA};
        rc = lk_simulate(a, &so, &m, err);
        if (!rc && m.solved < 1)
            rc = lk_error_set(err, LK_ESTATE, -1, NULL, "the mechanism does not assemble");
        if (!rc && (rc = lk_fab_collide(&f, a, &m, &col)) == 0)
            rc = lk_fab_assign_layers(&col, a->n_comps, 0, &lay);
        if (!rc || m.states)
            lk_motion_release(&m);
        if (rc && err && !err->code)
            lk_error_set(err, rc, -1, NULL, "%s", lk_strerror(rc));
    }
    if (!rc)
        rc = lk_export(a, &f, have ? NULL : lay.layer, fmt, eo, out, len, err);
    lk_fab_layers_release(&lay);
    lk_fab_collisions_release(&col);
    lk_fab_release(&f);
    return rc;
}
