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
        char *text = json_dumps(doc, JSON_COMPACT | JSON_PRESERVE_ORDER | JSON_REAL_PRECISION(12));
        int valid = json_is_true(json_object_get(doc, "valid"));
        rc = text ? cli_write_text("character", out, text) : cli_fail("character", "out of memory");
        if (!rc && strcmp(out, "-") == 0)
            putchar('\n');
        if (!rc && !valid)
            rc = CLI_INVALID;
        free(text);
        json_decref(doc);
    }
    lk_character_release(&c);
    return rc;
}

static int export_all(const char *file, const char *prefix, int fmt,
                      const struct lk_export_options *eo)
{
    static const char *const ext[] = {"svg", "dxf", "stl"};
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
        snprintf(path, sizeof path, "%s-%s.%s", prefix, c.linkages[i].id, ext[fmt]);
        int w = lk_io_write_file(path, buf, len);
        free(buf);
        if (w)
            rc = cli_fail("character", "cannot write %s", path);
        else
            printf("%s\n", path);
    }
    lk_character_release(&c);
    return rc;
}

static int run_character(int argc, char **argv)
{
    const char *cmd = "character", *verb = NULL, *file = NULL, *out = NULL, *v;
    int fmt = -1;
    struct lk_export_options eo = {0};
    for (int i = 1; i < argc; i++) {
        int missing = 0;
        if ((v = cli_opt_value(argc, argv, &i, "--format", &missing))) {
            fmt = strcmp(v, "svg") == 0 ? 0 : strcmp(v, "dxf") == 0 ? 1 : strcmp(v, "stl") == 0 ? 2 : -2;
            if (fmt == -2)
                return cli_fail(cmd, "--format takes svg, dxf or stl, got '%s'", v);
        } else if ((v = cli_opt_value(argc, argv, &i, "--hole", &missing))) {
            if (cli_parse_double(v, &eo.hole) || eo.hole < 0)
                return cli_fail(cmd, "--hole takes a non-negative diameter, got '%s'", v);
        } else if ((v = cli_opt_value(argc, argv, &i, "--thickness", &missing))) {
            if (cli_parse_double(v, &eo.thickness) || eo.thickness < 0)
                return cli_fail(cmd, "--thickness takes a non-negative length, got '%s'", v);
        } else if ((v = cli_opt_value(argc, argv, &i, "-o", &missing)))
            out = v;
        else if (missing)
            return cli_fail(cmd, "%s needs a value", argv[i]);
        else if (argv[i][0] == '-' && argv[i][1])
            return cli_fail(cmd, "unknown option '%s' (see linkage character --help)", argv[i]);
        else if (!verb)
            verb = argv[i];
        else if (!file)
            file = argv[i];
        else
            return cli_fail(cmd, "unexpected argument '%s'", argv[i]);
    }
    if (!verb || !file)
        return cli_fail(cmd, "needs simulate|export and FILE (see linkage character --help)");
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
            "does not move validly); `export` writes PREFIX-<linkage>.<format> per linkage.\n",
            run_character)
