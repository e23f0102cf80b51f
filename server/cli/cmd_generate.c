/*
 * `linkage generate`: a random crank-driven mechanism of a classic family and the
 * motorized character skeleton made from it (lk/generate.h), for testing and
 * benchmarking the design loop on motions a real mechanism can make.
 */
#include <stdlib.h>
#include <string.h>

#include "cli/cli.h"
#include "lk/generate.h"
#include "lk/io.h"

static int write_doc(const char *cmd, const char *path, const struct lk_assembly *a)
{
    char *text = lk_io_write_assembly(a);
    if (!text)
        return cli_fail(cmd, "out of memory");
    int rc = cli_write_text(cmd, path, text);
    free(text);
    return rc;
}

static int run_generate(int argc, char **argv)
{
    const char *cmd = "generate", *out = NULL, *mech = NULL, *family = "fourbar", *v;
    long seed = 1, samples = 100, dyads = 4;
    double min_sigma = 0.05;
    for (int i = 1; i < argc; i++) {
        int missing = 0;
        if ((v = cli_opt_value(argc, argv, &i, "--family", &missing)))
            family = v;
        else if ((v = cli_opt_value(argc, argv, &i, "--seed", &missing))) {
            if (cli_parse_int(v, 0, 0x7fffffffL, &seed))
                return cli_fail(cmd, "--seed takes a non-negative integer, got '%s'", v);
        } else if ((v = cli_opt_value(argc, argv, &i, "--samples", &missing))) {
            if (cli_parse_int(v, 8, 100000, &samples))
                return cli_fail(cmd, "--samples takes an integer from 8 to 100000, got '%s'", v);
        } else if ((v = cli_opt_value(argc, argv, &i, "--dyads", &missing))) {
            if (cli_parse_int(v, 1, 16, &dyads))
                return cli_fail(cmd, "--dyads takes an integer from 1 to 16, got '%s'", v);
        } else if ((v = cli_opt_value(argc, argv, &i, "--min-sigma", &missing))) {
            if (cli_parse_double(v, &min_sigma) || min_sigma < 0)
                return cli_fail(cmd, "--min-sigma takes a non-negative number, got '%s'", v);
        } else if ((v = cli_opt_value(argc, argv, &i, "--mechanism", &missing)))
            mech = v;
        else if ((v = cli_opt_value(argc, argv, &i, "-o", &missing)))
            out = v;
        else if (missing)
            return cli_fail(cmd, "%s needs a value", argv[i]);
        else
            return cli_fail(cmd, "unexpected argument '%s' (see linkage generate --help)",
                            argv[i]);
    }
    if (!out)
        return cli_fail(cmd, "missing -o CHARACTER (see linkage generate --help)");
    int f = lk_gen_family_find(family);
    if (f < 0) {
        char list[256] = "";
        for (int k = 0; k < LK_GEN_FAMILIES; k++) {
            strcat(list, k ? ", " : "");
            strcat(list, lk_gen_family_name(k));
        }
        return cli_fail(cmd, "--family: unknown family '%s' (one of %s)", family, list);
    }
    struct lk_gen_options o;
    lk_gen_defaults(&o);
    o.family = f;
    o.seed = (uint64_t)seed;
    o.samples = (int)samples;
    o.dyads = (int)dyads;
    o.min_sigma = min_sigma;
    struct lk_assembly m, sk;
    struct lk_error err;
    if (lk_generate(&o, &m, &sk, &err) != 0)
        return err.code == LK_ESTATE ? (cli_fail(cmd, "%s", err.text), CLI_INVALID)
                                     : cli_fail_err(cmd, NULL, &err);
    int rc = write_doc(cmd, out, &sk);
    if (!rc && mech)
        rc = write_doc(cmd, mech, &m);
    lk_assembly_release(&m);
    lk_assembly_release(&sk);
    return rc;
}

CLI_COMMAND(generate, "generate", "a random mechanism and the character skeleton made from it",
            "usage: linkage generate [--family F] [--seed S] [--samples N] [--dyads K]\n"
            "                        [--min-sigma X] [--mechanism MECH] -o CHARACTER\n\n"
            "Build a random crank-driven mechanism of family F (fourbar, watt, stephenson,\n"
            "stephenson2, jansen, klann, chain; default fourbar) with valid dimensions: it\n"
            "turns through the whole cycle, never nearer a singular pose than X (sigma_min,\n"
            "default 0.05). Write the character made from it to CHARACTER: every link the\n"
            "design loop must find again taken out, the others bones driven by joint motors\n"
            "that follow the mechanism's motion. --mechanism also writes the mechanism.\n\n"
            "  --seed S      random seed (default 1): the same seed, the same case\n"
            "  --samples N   samples per cycle (default 100)\n"
            "  --dyads K     chain: at most K dyads (default 4)\n\n"
            "Exit: 0 written, 1 no valid dimensions found, 2 bad usage.\n",
            run_generate)
