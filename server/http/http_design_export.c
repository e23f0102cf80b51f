/*
 * Export over HTTP: GET /api/v1/designs/{design}/export answers a step (the current one,
 * or ?step=) as a file to download: the linkage-assembly document (?format=json, the
 * default), or its parts for fabrication (?format=svg, dxf or stl with ?hole=,
 * ?clearance=, ?thickness=, ?sheet=WxH; docs/FABRICATION.md).
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "http/handlers.h"
#include "http/http_access.h"
#include "lk/export.h"
#include "lk/io.h"
#include "store/store.h"

/* A file name from a design name: letters, digits, '-', '_' and '.' kept. */
static void file_name(const char *name, char *out, size_t n)
{
    snprintf(out, n, "%s", name);
    for (char *c = out; *c; c++)
        if (!((*c >= 'a' && *c <= 'z') || (*c >= 'A' && *c <= 'Z') ||
              (*c >= '0' && *c <= '9') || *c == '-' || *c == '_' || *c == '.'))
            *c = '-';
}

/* Content-Disposition: attachment, named after the design and step `step`, `ext`. */
static void attachment(struct http_request *rq, const struct store_design *d,
                       int64_t step, const char *ext)
{
    char fname[STORE_NAME_MAX + 1], disp[STORE_NAME_MAX + 64];
    file_name(d->name, fname, sizeof fname);
    snprintf(disp, sizeof disp, "attachment; filename=\"%s-step-%lld.%s\"", fname,
             (long long)step, ext);
    http_add_header(rq, "Content-Disposition", disp);
}

/* Fabrication files of a step (docs/FABRICATION.md): SVG, DXF or binary STL. Releases
 * `s`. */
static int export_parts(struct http_request *rq, const struct store_design *d, int64_t step,
                        struct store_step *s, int fmt, const struct lk_export_options *eo,
                        const char *ext)
{
    struct lk_assembly a;
    struct lk_error err;
    int rc = lk_io_read_assembly(s->assembly, strlen(s->assembly), &a, &err);
    store_step_release(s);
    if (rc)
        return http_internal(rq, "export read");
    char *buf = NULL;
    size_t len = 0;
    rc = lk_export_auto(&a, (enum lk_export_format)fmt, NULL, eo, &buf, &len, &err);
    lk_assembly_release(&a);
    if (rc == LK_ENOMEM)
        return http_internal(rq, "export");
    if (rc)
        return http_error(rq, 422, "cannot_export", "%s", err.text);
    static const char *const types[] = {"image/svg+xml", "image/vnd.dxf", "model/stl"};
    attachment(rq, d, step, ext);
    return http_take_text(rq, 200, types[fmt], buf, len);
}

int http_h_design_export(struct http_request *rq)
{
    struct store_design d;
    if (http_design_load(rq, &d) != 0)
        return rq->status;
    const char *format = http_query(rq, "format");
    static const char *const fmts[] = {"svg", "dxf", "stl", "json"};
    int fmt = -1; /* enum lk_export_format, or -1 for the assembly document */
    if (format && strcmp(format, "json") != 0) {
        for (int i = 0; i < 3; i++)
            if (strcmp(format, fmts[i]) == 0)
                fmt = i;
        if (fmt < 0)
            return http_error_field(rq, 400, "invalid_field", "format",
                                    "format '%s' is not supported (json, svg, dxf, stl)",
                                    format);
    }
    struct lk_export_options eo = {0};
    const char *names[] = {"hole", "clearance", "thickness"};
    double *vals[] = {&eo.hole, &eo.clearance, &eo.thickness};
    for (int i = 0; i < 3; i++) {
        const char *v = http_query(rq, names[i]);
        char *end;
        if (!v)
            continue;
        *vals[i] = strtod(v, &end);
        if (end == v || *end || !(*vals[i] >= 0) || *vals[i] > 1e6)
            return http_error_field(rq, 400, "invalid_field", names[i],
                                    "%s must be a non-negative length, got '%s'", names[i], v);
    }
    const char *sheet = http_query(rq, "sheet");
    if (sheet && (sscanf(sheet, "%lfx%lf", &eo.sheet_w, &eo.sheet_h) != 2 ||
                  !(eo.sheet_w > 0) || !(eo.sheet_h > 0)))
        return http_error_field(rq, 400, "invalid_field", "sheet",
                                "sheet must be WxH, such as 600x400, got '%s'", sheet);
    int64_t step = d.current_step;
    const char *sq = http_query(rq, "step");
    if (sq && http_parse_id(sq, &step) != 0)
        return http_error_field(rq, 404, "not_found", "step", "step '%s' not found", sq);
    struct store_step s;
    int rc = store_step_get(d.id, step, 1, &s);
    if (rc == STORE_NOTFOUND)
        return http_error_field(rq, 404, "not_found", "step", "step '%s' not found",
                                sq ? sq : "");
    if (rc != STORE_OK)
        return http_internal(rq, "step get");
    if (fmt >= 0)
        return export_parts(rq, &d, step, &s, fmt, &eo, fmts[fmt]);
    json_t *doc = json_loads(s.assembly, 0, NULL);
    store_step_release(&s);
    char *text = doc ? json_dumps(doc, JSON_INDENT(2)) : NULL;
    json_decref(doc);
    if (!text)
        return http_internal(rq, "export");
    size_t n = strlen(text);
    /* The document ends in a newline, like the CLI's files. */
    char *nl = realloc(text, n + 2);
    if (nl) {
        nl[n++] = '\n';
        nl[n] = '\0';
        text = nl;
    }
    attachment(rq, &d, step, "json");
    return http_take_text(rq, 200, "application/json", text, n);
}
