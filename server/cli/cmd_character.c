/*
 * `linkage character`: multi-plane characters (lk/character.h, docs/CHARACTER.md):
 * simulate the whole character in 3D, or export every linkage's parts.
 */
#include <stdlib.h>
#include <string.h>

#include "cli/cli.h"
#include "lk/character.h"
#include "lk/export.h"
#include "lk/io.h"

static int simulate(const char *file, const char *out)
{
    struct lk_character c;
    struct lk_error err;
    if (lk_character_read(file, &c, &err) != 0)
        return cli_fail_err("character", file, &err);
    json_t *doc = lk_character_motion(&c, &err);
    int rc;
    if (!doc) {
        rc = cli_fail_err("character", file, &err);
    } else {
        int valid = json_is_true(json_object_get(doc, "valid"));
        rc = cli_write_json("character", out, doc, 12);
        if (!rc && !valid)
            rc = CLI_INVALID;
    }
    lk_character_release(&c);
    return rc;
}

static const char *const FORMATS[] = {"svg", "dxf", "stl", NULL};

static int export_all(const char *file, const char *prefix, int fmt,
                      const struct lk_export_options *eo)
{
    struct lk_character c;
    struct lk_error err;
    if (lk_character_read(file, &c, &err) != 0)
        return cli_fail_err("character", file, &err);
    int rc = 0;
    for (int i = 0; i < c.n && !rc; i++) {
        char *buf = NULL, path[4096];
        size_t len = 0;
        if (lk_export_auto(&c.linkages[i].assembly, (enum lk_export_format)fmt, NULL, eo, &buf,
                           &len, &err) != 0) {
            rc = cli_fail("character", "%s: linkage '%s': %s", file, c.linkages[i].id, err.text);
            break;
        }
        int to_stdout = cli_to_stdout(prefix);
        snprintf(path, sizeof path, "%s-%s.%s", prefix, c.linkages[i].id, FORMATS[fmt]);
        rc = cli_write("character", to_stdout ? prefix : path, buf, len);
        free(buf);
        if (!rc)
            fprintf(to_stdout ? stderr : stdout, "%s\n",
                    to_stdout ? c.linkages[i].id : path);
    }
    lk_character_release(&c);
    return rc;
}

static int run_character(int argc, char **argv)
{
    const char *cmd = "character", *verb = NULL, *file = NULL, *out = NULL;
    int fmt = -1, rc;
    struct lk_export_options eo = {0};
    struct lk_opt opts[] = {
        LK_OPT_NEEDED("simulate|export", &verb),
        LK_OPT_NEEDED("FILE", &file),
        {"--format", "F", LK_OPT_CHOICE, &fmt, .choices = FORMATS,
         .help = "export: svg, dxf or stl"},
        {"--hole", "D", LK_OPT_NONNEG, &eo.hole, .what = "a non-negative diameter",
         .help = "export: pin hole diameter (default 0.6 R, as linkage export)"},
        {"--thickness", "T", LK_OPT_NONNEG, &eo.thickness,
         .what = "a non-negative length",
         .help = "export: part thickness for STL (default 3)"},
        {"-o", "OUT", LK_OPT_STRING, &out,
         .help = "simulate: the motion document (default: standard output); export: the "
                 "PREFIX of the files (\"-\": all of them on standard output, one after "
                 "another)"},
        LK_OPT_END};
    if (cli_parse(cmd, opts, argc, argv, &rc))
        return rc;
    if (strcmp(verb, "simulate") == 0)
        return simulate(file, out ? out : "-");
    if (strcmp(verb, "export") == 0) {
        if (fmt < 0 || !out)
            return cli_fail(cmd, "export needs --format svg|dxf|stl and -o PREFIX");
        return export_all(file, out, fmt, &eo);
    }
    return cli_fail(cmd, "unknown verb '%s' (simulate or export)", verb);
}

CLI_COMMAND(character, "character", "simulate or export a multi-plane character",
            "usage: linkage character simulate FILE [-o OUT]\n"
            "       linkage character export FILE --format svg|dxf|stl [--hole D]\n"
            "                                [--thickness T] -o PREFIX\n\n"
            "A linkage-character document (docs/CHARACTER.md) places several planar\n"
            "linkages on planes in 3D, all turned by one input through a gear ratio and a\n"
            "phase each (PAPER.md 6.1, the Dragon). `simulate` writes every linkage's\n"
            "motion and every marker and pin in 3D per input sample (exit 1 when a linkage\n"
            "does not move validly); `export` writes PREFIX-<linkage>.<format> per linkage\n"
            "and prints each file's name.\n\n",
            "Exit: 0 done, 1 a linkage does not move validly (simulate), 2 bad input.\n",
            run_character)
