/*
 * `linkage layers` and `linkage export`: depth layers that keep the parts of a mechanism
 * from colliding over its cycle, and fabrication files (SVG, DXF, STL, JSON) of its parts
 * (include/lk/fab.h).
 */
#include <errno.h>
#include <jansson.h>
#include <stdlib.h>
#include <string.h>

#include "cli/cli.h"
#include "lk/export.h"
#include "lk/fab.h"
#include "lk/io.h"
#include "lk/solve.h"

/* Options both commands share: the parts' shape and the cycle checked. */
struct geo_opts {
    struct lk_fab_options fab;
    long samples, node_limit;
};

#define GEO_OPTS(g)                                                                     \
    {"--bar-width", "W", LK_OPT_POSITIVE, &(g)->fab.bar_width,                          \
     .help = "bar width (default 0.08 L, L the characteristic length)"},                \
    {"--boss", "R", LK_OPT_POSITIVE, &(g)->fab.boss_radius,                             \
     .help = "pin boss radius (default 0.07 L; at least W/2)"},                         \
    {"--pin-radius", "P", LK_OPT_POSITIVE, &(g)->fab.pin_radius,                        \
     .help = "pin and spacer footprint (default R)"},                                   \
    CLI_OPT_SAMPLES(&(g)->samples,                                                      \
                    "samples of the cycle checked (default: the file's)"),              \
    {"--node-limit", "N", LK_OPT_INT, &(g)->node_limit, .lo = 1, .hi = 1000000000L,     \
     .what = "a positive integer",                                                      \
     .help = "search nodes per layer count (default 2000000)"}

/*
 * Simulate `a`, find its conflicts and assign layers. Fills *f, *col, *lay (caller
 * releases) and *m (released here). Returns 0 or a CLI exit code.
 */
static int compute_layers(const char *cmd, const char *file, const struct lk_assembly *a,
                          const struct geo_opts *g, struct lk_fab *f,
                          struct lk_fab_collisions *col, struct lk_fab_layers *lay,
                          int *motion_valid)
{
    struct lk_error err;
    lk_error_clear(&err);
    if (lk_export_fab_init(f, a, &g->fab, &err))
        return cli_fail_err(cmd, file, &err);
    struct lk_motion m;
    struct lk_sim_options so = {.samples = (int)g->samples, .flags = LK_SIM_NO_SIGMA};
    if (lk_simulate(a, &so, &m, &err)) {
        lk_fab_release(f);
        return cli_fail_err(cmd, file, &err);
    }
    *motion_valid = m.valid;
    if (m.solved < 1) {
        lk_motion_release(&m);
        lk_fab_release(f);
        return cli_fail(cmd, "%s: the mechanism does not assemble", file);
    }
    int rc = lk_fab_collide(f, a, &m, col);
    lk_motion_release(&m);
    if (!rc)
        rc = lk_fab_assign_layers(col, a->n_comps, g->node_limit, lay);
    if (rc) {
        lk_fab_collisions_release(col);
        lk_fab_release(f);
        fprintf(stderr, "linkage %s: %s\n", cmd, lk_strerror(rc));
        return CLI_INTERNAL;
    }
    return 0;
}

static json_t *conflict_json(const struct lk_assembly *a, const struct lk_fab_conflict *x)
{
    json_t *o = json_object();
    if (x->kind == LK_FAB_OVERLAP) {
        json_object_set_new(o, "kind", json_string("overlap"));
        json_object_set_new(o, "a", json_string(a->comps[x->a].id));
        json_object_set_new(o, "b", json_string(a->comps[x->b].id));
    } else {
        json_object_set_new(o, "kind", json_string("pin"));
        json_object_set_new(o, "pin", json_string(a->pins[x->pin].id));
        json_object_set_new(o, "part", json_string(a->comps[x->c].id));
    }
    json_object_set_new(o, "sample", json_integer(x->sample));
    json_object_set_new(o, "depth", json_real(x->depth));
    return o;
}

static int run_layers(int argc, char **argv)
{
    const char *file = NULL, *out = NULL;
    struct geo_opts g = {{0}, 0, 0};
    int list = 0;
    struct lk_opt opts[] = {
        LK_OPT_NEEDED("MECH", &file),
        GEO_OPTS(&g),
        {"--list", NULL, LK_OPT_FLAG, &list,
         .help = "add every conflict found to the summary (\"conflicts\")"},
        CLI_OPT_OUT_NEEDED(&out, "the layered mechanism (\"-\" for standard output)"),
        LK_OPT_END};
    struct lk_assembly a;
    int rc;
    if (cli_parse_read("layers", opts, argc, argv, &a, &rc))
        return rc;
    double t0 = cli_seconds();
    struct lk_fab f;
    struct lk_fab_collisions col;
    struct lk_fab_layers lay;
    int valid = 0;
    if ((rc = compute_layers("layers", file, &a, &g, &f, &col, &lay, &valid))) {
        lk_assembly_release(&a);
        return rc;
    }
    double secs = cli_seconds() - t0;
    for (int i = 0; i < a.n_comps && !rc; i++)
        rc = lk_export_set_extra_int(&a.comps[i].extra, "layer", lay.layer[i]);
    int overlaps = 0, pins = 0;
    for (int k = 0; k < col.n; k++)
        if (col.items[k].kind == LK_FAB_OVERLAP)
            overlaps++;
        else
            pins++;
    json_t *sum = json_object();
    json_object_set_new(sum, "layers", json_integer(lay.n_layers));
    json_object_set_new(sum, "exact", json_boolean(lay.exact));
    json_object_set_new(sum, "lower_bound", json_integer(lay.lower_bound));
    json_object_set_new(sum, "components", json_integer(a.n_comps));
    json_object_set_new(sum, "overlaps", json_integer(overlaps));
    json_object_set_new(sum, "pin_conflicts", json_integer(pins));
    json_object_set_new(sum, "samples", json_integer(col.samples));
    json_object_set_new(sum, "motion_valid", json_boolean(valid));
    json_object_set_new(sum, "bar_width", json_real(f.bar_width));
    json_object_set_new(sum, "boss_radius", json_real(f.boss_radius));
    json_object_set_new(sum, "pin_radius", json_real(f.pin_radius));
    json_t *un = json_array();
    for (int k = 0; k < lay.n_unresolved; k++)
        json_array_append_new(un, conflict_json(&a, &lay.unresolved[k]));
    json_object_set_new(sum, "unresolved", un);
    if (list) {
        json_t *all = json_array();
        for (int k = 0; k < col.n; k++)
            json_array_append_new(all, conflict_json(&a, &col.items[k]));
        json_object_set_new(sum, "conflicts", all);
    }
    json_t *asg = json_object();
    for (int i = 0; i < a.n_comps; i++)
        json_object_set_new(asg, a.comps[i].id, json_integer(lay.layer[i]));
    json_object_set_new(sum, "assignment", asg);
    json_object_set_new(sum, "nodes", json_integer(lay.nodes));
    json_object_set_new(sum, "seconds", json_real(secs));
    /* The document keeps how the layers were found (FORMAT extension, FABRICATION.md). */
    json_t *doc = json_object();
    json_object_set_new(doc, "count", json_integer(lay.n_layers));
    json_object_set_new(doc, "bar_width", json_real(f.bar_width));
    json_object_set_new(doc, "boss_radius", json_real(f.boss_radius));
    json_object_set_new(doc, "pin_radius", json_real(f.pin_radius));
    json_object_set_new(doc, "samples", json_integer(col.samples));
    json_object_set_new(doc, "exact", json_boolean(lay.exact));
    json_object_set_new(doc, "unresolved", json_integer(lay.n_unresolved));
    char *dtext = json_dumps(doc, JSON_COMPACT | JSON_PRESERVE_ORDER | JSON_REAL_PRECISION(17));
    json_decref(doc);
    if (!rc)
        rc = dtext ? lk_export_set_extra_json(&a.extra, "layering", dtext) : LK_ENOMEM;
    free(dtext);
    if (rc) {
        fprintf(stderr, "linkage layers: out of memory\n");
        rc = CLI_INTERNAL;
    } else {
        rc = cli_write_assembly("layers", out, &a);
    }
    if (!rc) {
        cli_print_json(cli_to_stdout(out) ? stderr : stdout, sum, 8);
        if (lay.n_unresolved > 0)
            rc = CLI_INVALID;
    } else {
        json_decref(sum);
    }
    lk_fab_layers_release(&lay);
    lk_fab_collisions_release(&col);
    lk_fab_release(&f);
    lk_assembly_release(&a);
    return rc;
}

CLI_COMMAND(layers, "layers", "assign depth layers so that no two parts collide",
            "usage: linkage layers MECH [--bar-width W] [--boss R] [--pin-radius P]\n"
            "                      [--samples N] [--node-limit N] [--list] -o OUT\n\n"
            "Give every component of the mechanism MECH a part shape (its outline, or bars\n"
            "of width W along its segment and to its pins, with a boss of radius R around\n"
            "each pin), simulate one cycle and find which parts overlap at some sample and\n"
            "which parts cross a pin (a disc of radius P) joining two others. Then assign\n"
            "each component a depth layer: overlapping parts on different layers, and no\n"
            "part that crosses a pin on a layer strictly between the two parts it joins,\n"
            "with as few layers as the search finds (exact branch and bound for small\n"
            "counts). Writes MECH with a \"layer\" on every component and a \"layering\"\n"
            "summary (docs/FABRICATION.md) to OUT and prints a JSON summary line.\n\n",
            "Exit: 0 no conflict left, 1 written but some conflicts no assignment removed\n"
            "(listed as \"unresolved\"), 2 bad input.\n",
            run_layers)

/* "WxH" with W, H > 0 into double[2]. 0 or -1. */
static int parse_sheet(const char *s, void *dest)
{
    double *wh = dest;
    return lk_opts_pair(s, "xX", wh) || !(wh[0] > 0) || !(wh[1] > 0) ? -1 : 0;
}

static const char *const FORMATS[] = {"svg", "dxf", "stl", "json", NULL};

static int run_export(int argc, char **argv)
{
    const char *file = NULL, *out = NULL;
    struct geo_opts g = {{0}, 0, 0};
    struct lk_export_options eo = {0};
    double sheet[2] = {0, 0};
    int fmt = -1;
    struct lk_opt opts[] = {
        LK_OPT_NEEDED("MECH", &file),
        {"--format", "F", LK_OPT_CHOICE, &fmt, .choices = FORMATS,
         .flags = LK_OPT_REQUIRED, .help = "svg, dxf, stl or json"},
        {"--hole", "D", LK_OPT_POSITIVE, &eo.hole, .what = "a positive diameter",
         .help = "pin hole diameter (default 0.6 R)"},
        {"--clearance", "C", LK_OPT_NONNEG, &eo.clearance,
         .help = "added to the hole diameter (default 0)"},
        {"--thickness", "T", LK_OPT_POSITIVE, &eo.thickness,
         .help = "part thickness for STL (default 3)"},
        {"--sheet", "WxH", LK_OPT_CUSTOM, sheet, .parse = parse_sheet,
         .what = "WxH (e.g. 600x400)",
         .help = "sheet size (default 600x400), in the file's units"},
        {"--gap", "G", LK_OPT_POSITIVE, &eo.gap,
         .help = "space between parts (default R/2)"},
        GEO_OPTS(&g),
        CLI_OPT_OUT_NEEDED(&out, "the file (\"-\" for standard output)"),
        LK_OPT_END};
    struct lk_assembly a;
    int rc;
    if (cli_parse_read("export", opts, argc, argv, &a, &rc))
        return rc;
    eo.sheet_w = sheet[0];
    eo.sheet_h = sheet[1];
    /* Layers from the file when every component has one, else computed here. */
    int have = 1;
    for (int i = 0; i < a.n_comps; i++)
        if (lk_export_component_layer(&a.comps[i]) < 0)
            have = 0;
    struct lk_fab f;
    struct lk_fab_collisions col = {0};
    struct lk_fab_layers lay = {0};
    struct lk_error err;
    lk_error_clear(&err);
    int *layers = NULL, valid = 1;
    if (have) {
        if (lk_export_fab_init(&f, &a, &g.fab, &err)) {
            rc = cli_fail_err("export", file, &err);
            lk_assembly_release(&a);
            return rc;
        }
    } else {
        if ((rc = compute_layers("export", file, &a, &g, &f, &col, &lay, &valid))) {
            lk_assembly_release(&a);
            return rc;
        }
        layers = lay.layer;
    }
    char *buf = NULL;
    size_t len = 0;
    rc = lk_export(&a, &f, layers, (enum lk_export_format)fmt, &eo, &buf, &len, &err);
    if (rc)
        rc = cli_fail_err("export", file, &err);
    else
        rc = cli_write("export", out, buf, len);
    if (!rc) {
        int nl = 0;
        for (int i = 0; i < a.n_comps; i++) {
            int L = layers ? layers[i] : lk_export_component_layer(&a.comps[i]);
            nl = L + 1 > nl ? L + 1 : nl;
        }
        FILE *to = cli_to_stdout(out) ? stderr : stdout;
        fprintf(to,
                "{\"format\":\"%s\",\"parts\":%d,\"layers\":%d,\"layers_from\":\"%s\","
                "\"unresolved\":%d,\"bytes\":%zu}\n",
                FORMATS[fmt], a.n_comps, nl, have ? "file" : "computed", lay.n_unresolved, len);
    }
    free(buf);
    lk_fab_layers_release(&lay);
    lk_fab_collisions_release(&col);
    lk_fab_release(&f);
    lk_assembly_release(&a);
    return rc;
}

CLI_COMMAND(export, "export", "write the parts for laser cutting (SVG, DXF) or printing (STL)",
            "usage: linkage export MECH --format svg|dxf|stl|json [--hole D]\n"
            "                      [--clearance C] [--thickness T] [--sheet WxH] [--gap G]\n"
            "                      [--bar-width W] [--boss R] [-o OUT]\n\n"
            "Write every part of the mechanism MECH: its outline (bars with bosses around\n"
            "the pins, or the component's outline polygon) with pin holes of diameter\n"
            "D + C. svg and dxf (R12): parts laid out without overlap on sheets of W x H\n"
            "with a label each and a layer/part list; stl (binary): one plate with every\n"
            "part extruded to thickness T, watertight; json: each part's local outline\n"
            "loops, holes, area, layer and placement. Layers come from the components'\n"
            "\"layer\" fields (linkage layers), or are computed when any is missing.\n\n",
            "Exit: 0 written, 2 bad input (a hole that does not fit its boss, a part larger\n"
            "than the sheet).\n",
            run_export)
