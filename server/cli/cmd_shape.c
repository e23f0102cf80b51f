/*
 * `linkage shape`: curve every link of a mechanism through its pins with tangents that
 * minimise the change of direction between adjacent links over the motion
 * (include/lk/shape.h), store the shapes in the file and print a JSON summary line.
 */
#include <jansson.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "cli/cli.h"
#include "lk/export.h"
#include "lk/io.h"
#include "lk/shape.h"
#include "lk/solve.h"

#define MAX_LINK_OPTS 256

static double now(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return ts.tv_sec + 1e-9 * ts.tv_nsec;
}

struct link_opt {
    const char *arg; /* "ID=T" as given */
    char id[128];
    double tension;
};

static int parse_link(const char *v, struct link_opt *o)
{
    const char *eq = strrchr(v, '=');
    if (!eq || eq == v || (size_t)(eq - v) >= sizeof o->id)
        return -1;
    memcpy(o->id, v, (size_t)(eq - v));
    o->id[eq - v] = '\0';
    o->arg = v;
    return cli_parse_double(eq + 1, &o->tension) || !(o->tension >= 0) ? -1 : 0;
}

static json_t *stats_json(const struct lk_shape_stats *s)
{
    return json_pack("{s:f, s:f, s:f}", "mean", s->mean, "max", s->max, "cost", s->cost);
}

static int run_shape(int argc, char **argv)
{
    const char *file = NULL, *out = NULL, *v;
    double tension = 1;
    long samples = 0;
    static struct link_opt links[MAX_LINK_OPTS];
    int n_links = 0;
    for (int i = 1; i < argc; i++) {
        int missing = 0;
        if ((v = cli_opt_value(argc, argv, &i, "--tension", &missing))) {
            if (cli_parse_double(v, &tension) || !(tension >= 0) || tension > 100)
                return cli_fail("shape",
                                "--tension takes a number from 0 to 100, got '%s'", v);
        } else if ((v = cli_opt_value(argc, argv, &i, "--link", &missing))) {
            if (n_links == MAX_LINK_OPTS)
                return cli_fail("shape", "at most %d --link options", MAX_LINK_OPTS);
            if (parse_link(v, &links[n_links]) || links[n_links].tension > 100)
                return cli_fail(
                    "shape", "--link takes ID=T with T a number from 0 to 100, got '%s'",
                    v);
            n_links++;
        } else if ((v = cli_opt_value(argc, argv, &i, "--samples", &missing))) {
            if (cli_parse_int(v, 8, LK_MAX_SAMPLES, &samples))
                return cli_fail("shape",
                                "--samples takes an integer from 8 to %d, got '%s'",
                                LK_MAX_SAMPLES, v);
        } else if ((v = cli_opt_value(argc, argv, &i, "-o", &missing))) {
            out = v;
        } else if (missing) {
            return cli_fail("shape", "%s needs a value", argv[i]);
        } else if (argv[i][0] == '-' && argv[i][1]) {
            return cli_fail("shape", "unknown option '%s' (see linkage shape --help)",
                            argv[i]);
        } else if (!file) {
            file = argv[i];
        } else {
            return cli_fail("shape", "one MECH only, got '%s' too", argv[i]);
        }
    }
    if (!file)
        return cli_fail("shape", "missing MECH (see linkage shape --help)");
    if (!out)
        return cli_fail("shape", "missing -o OUT");
    struct lk_assembly a;
    int rc = cli_read_assembly("shape", file, &a);
    if (rc)
        return rc;
    double t0 = now();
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
    for (int k = 0; k < n_links; k++) {
        int c = lk_assembly_find_component(&a, links[k].id);
        if (c < 0) {
            rc = cli_fail("shape", "--link %s: no component '%s'", links[k].arg,
                          links[k].id);
            goto done;
        }
        if (sh.link[c] < 0) {
            rc = cli_fail("shape", "--link %s: '%s' is not a link (%s)", links[k].arg,
                          links[k].id,
                          a.comps[c].n_outline >= 3 ? "it has an outline"
                                                    : "it has fewer than two pins");
            goto done;
        }
        sh.links[sh.link[c]].tension = links[k].tension;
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
    double secs = now() - t0;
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
    char *text = rc ? NULL : lk_io_write_assembly(&a);
    if (!text) {
        fprintf(stderr, "linkage shape: out of memory\n");
        rc = CLI_INTERNAL;
        goto done;
    }
    rc = cli_write_text("shape", out, text);
    free(text);
    if (!rc) {
        json_t *sum =
            json_pack("{s:i, s:i, s:i, s:b, s:f, s:o, s:o, s:f}", "links", sh.n_links,
                      "joints", after.joints, "samples", after.samples, "motion_valid",
                      m.valid, "tension", tension, "before", stats_json(&before), "after",
                      stats_json(&after), "seconds", secs);
        char *s = sum ? json_dumps(sum, JSON_COMPACT | JSON_PRESERVE_ORDER |
                                            JSON_REAL_PRECISION(8))
                      : NULL;
        FILE *to = strcmp(out, "-") == 0 ? stderr : stdout;
        if (s)
            fprintf(to, "%s\n", s);
        free(s);
        json_decref(sum);
    }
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
    "`linkage export` and `linkage layers` then use the curves.\n\n"
    "  --tension T    tension of every link (default 1; 0: straight)\n"
    "  --link ID=T    tension of link ID (repeatable)\n"
    "  --samples N    samples of the cycle used (default: the file's)\n\n"
    "Exit: 0 written, 2 bad input.\n",
    run_shape)
