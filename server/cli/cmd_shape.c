/*
 * `linkage shape`: curve every link of a mechanism through its pins with tangents that
 * minimise the change of direction between adjacent links over the motion
 * (include/lk/shape.h), store the shapes in the file and print a JSON summary line.
 */
#include <jansson.h>
#include <stdlib.h>
#include <string.h>

#include "cli/cli.h"
#include "lk/export.h"
#include "lk/io.h"
#include "lk/shape.h"
#include "lk/solve.h"

#define MAX_LINK_OPTS 256

struct link_opt {
    const char *arg; /* "ID=T" as given */
    char id[128];
    double tension;
};

struct link_opts {
    int n;
    struct link_opt v[MAX_LINK_OPTS];
};

/* One more "ID=T" (T from 0 to 100) into the struct link_opts `dest`. 0 or -1. */
static int parse_link(const char *v, void *dest)
{
    struct link_opts *l = dest;
    struct link_opt *o = &l->v[l->n];
    const char *eq = strrchr(v, '=');
    if (l->n == MAX_LINK_OPTS || !eq || eq == v || (size_t)(eq - v) >= sizeof o->id)
        return -1;
    memcpy(o->id, v, (size_t)(eq - v));
    o->id[eq - v] = '\0';
    o->arg = v;
    if (lk_opts_double(eq + 1, &o->tension) || !(o->tension >= 0) || o->tension > 100)
        return -1;
    l->n++;
    return 0;
}

static json_t *stats_json(const struct lk_shape_stats *s)
{
    return json_pack("{s:f, s:f, s:f}", "mean", s->mean, "max", s->max, "cost", s->cost);
}

static int run_shape(int argc, char **argv)
{
    const char *file = NULL, *out = NULL;
    double tension = 1;
    long samples = 0;
    static struct link_opts links;
    struct lk_opt opts[] = {
        LK_OPT_NEEDED("MECH", &file),
        {"--tension", "T", LK_OPT_DOUBLE, &tension, .min = 0, .max = 100,
         .help = "tension of every link (default 1; 0: straight)"},
        {"--link", "ID=T", LK_OPT_CUSTOM, &links, .parse = parse_link,
         .flags = LK_OPT_REPEAT, .limit = MAX_LINK_OPTS,
         .what = "ID=T with T a number from 0 to 100",
         .help = "tension of link ID (repeatable)"},
        CLI_OPT_SAMPLES(&samples, "samples of the cycle used (default: the file's)"),
        CLI_OPT_OUT_NEEDED(&out, "the shaped mechanism (\"-\" for standard output)"),
        LK_OPT_END};
    struct lk_assembly a;
    int rc;
    if (cli_parse_read("shape", opts, argc, argv, &a, &rc))
        return rc;
    double t0 = cli_seconds();
    struct lk_shape sh;
    struct lk_motion m;
    struct lk_error err;
    struct lk_shape_stats before, after;
    memset(&m, 0, sizeof m);
    lk_error_clear(&err);
    if ((rc = lk_shape_init(&sh, &a)) || (rc = lk_shape_all(&sh, &a, tension))) {
        fprintf(stderr, "linkage shape: %s\n", lk_strerror(rc));
        rc = CLI_INTERNAL;
        goto done;
    }
    for (int k = 0; k < links.n; k++) {
        const struct link_opt *l = &links.v[k];
        int c = lk_assembly_find_component(&a, l->id);
        if (c < 0) {
            rc = cli_fail("shape", "--link %s: no component '%s'", l->arg, l->id);
            goto done;
        }
        if (sh.link[c] < 0) {
            rc = cli_fail("shape", "--link %s: '%s' is not a link (%s)", l->arg, l->id,
                          a.comps[c].n_outline >= 3 ? "it has an outline"
                                                    : "it has fewer than two pins");
            goto done;
        }
        sh.links[sh.link[c]].tension = l->tension;
    }
    struct lk_sim_options so = {.samples = (int)samples, .flags = LK_SIM_NO_SIGMA};
    if ((rc = lk_simulate(&a, &so, &m, &err))) {
        rc = cli_fail_err("shape", file, &err);
        goto done;
    }
    if (m.solved < 1) {
        rc = cli_fail("shape", "%s: the mechanism does not assemble", file);
        goto done;
    }
    if ((rc = lk_shape_optimize(&sh, &a, &m, NULL, &before, &after)) ||
        (rc = lk_shape_write(&sh, &a))) {
        fprintf(stderr, "linkage shape: %s\n", lk_strerror(rc));
        rc = CLI_INTERNAL;
        goto done;
    }
    double secs = cli_seconds() - t0;
    int layered = 0;
    for (int c = 0; c < a.n_comps; c++)
        layered |= lk_export_component_layer(&a.comps[c]) >= 0;
    if (layered)
        fprintf(stderr,
                "linkage shape: note: the depth layers of %s were found for straight "
                "parts; run linkage layers on OUT again\n",
                file);
    /* The document keeps how the shapes were found (FORMAT extension, FABRICATION.md). */
    json_t *doc = json_pack("{s:f, s:i, s:i, s:i, s:o, s:o}", "tension", tension, "links",
                            sh.n_links, "joints", after.joints, "samples", after.samples,
                            "before", stats_json(&before), "after", stats_json(&after));
    char *dtext = doc ? json_dumps(doc, JSON_COMPACT | JSON_PRESERVE_ORDER |
                                            JSON_REAL_PRECISION(17))
                      : NULL;
    json_decref(doc);
    rc = dtext ? lk_export_set_extra_json(&a.extra, "shaping", dtext) : LK_ENOMEM;
    free(dtext);
    if (rc) {
        fprintf(stderr, "linkage shape: out of memory\n");
        rc = CLI_INTERNAL;
        goto done;
    }
    if (!(rc = cli_write_assembly("shape", out, &a)))
        cli_print_json(cli_to_stdout(out) ? stderr : stdout,
                       json_pack("{s:i, s:i, s:i, s:b, s:f, s:o, s:o, s:f}", "links",
                                 sh.n_links, "joints", after.joints, "samples",
                                 after.samples, "motion_valid", m.valid, "tension",
                                 tension, "before", stats_json(&before), "after",
                                 stats_json(&after), "seconds", secs),
                       8);
done:
    lk_motion_release(&m);
    lk_shape_release(&sh);
    lk_assembly_release(&a);
    return rc;
}

CLI_COMMAND(
    shape, "shape", "curve the links through their pins, tangents from the motion",
    "usage: linkage shape MECH [--tension T] [--link ID=T ...] [--samples N] -o OUT\n\n"
    "Give every link of the mechanism MECH (a component with two or more pins and\n"
    "no outline) a smooth curve through its pins: one cubic per span between\n"
    "consecutive pins along the link, tangent magnitudes = tension x span length.\n"
    "The tangent directions are chosen, over one simulated cycle, so that where\n"
    "two links meet at a pin one curve continues into the other with the least\n"
    "change of direction (docs/FABRICATION.md, \"Shaped links\"). Writes MECH with\n"
    "a \"shape\" on every link and a \"shaping\" summary to OUT and prints a JSON\n"
    "line: links, joints, samples, motion_valid, tension, and the mean and max\n"
    "tangent change (radians) and mean cost before (straight) and after.\n"
    "`linkage export` and `linkage layers` then use the curves.\n\n",
    "Exit: 0 written, 2 bad input.\n", run_shape)
