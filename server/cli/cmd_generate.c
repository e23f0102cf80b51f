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

static const char *const families[] = {"fourbar", "watt", "stephenson", "stephenson2",
                                       "jansen", "klann", "chain", NULL};

static int run_generate(int argc, char **argv)
{
    const char *cmd = "generate", *out = NULL, *mech = NULL;
    long seed = 1, samples = 100, dyads = 4;
    int family = 0;
    double min_sigma = 0.05;
    struct lk_opt opts[] = {
        {"--family", "F", LK_OPT_CHOICE, &family, .choices = families,
         .help = "fourbar, watt, stephenson, stephenson2, jansen, klann or chain (default "
                 "fourbar)"},
        CLI_OPT_SEED(&seed, "random seed (default 1): the same seed, the same case"),
        CLI_OPT_SAMPLES(&samples, "samples per cycle (default 100)"),
        {"--dyads", "K", LK_OPT_INT, &dyads, .lo = 1, .hi = 16,
         .help = "chain: at most K dyads (default 4)"},
        {"--min-sigma", "X", LK_OPT_NONNEG, &min_sigma,
         .help = "the mechanism's sigma_min never goes below X (default 0.05)"},
        {"--mechanism", "MECH", LK_OPT_STRING, &mech,
         .help = "also write the mechanism the character was made from"},
        CLI_OPT_OUT_NEEDED(&out, "the character (\"-\" for standard output)"),
        LK_OPT_END};
    int rc;
    if (cli_parse(cmd, opts, argc, argv, &rc))
        return rc;
    struct lk_gen_options o;
    lk_gen_defaults(&o);
    o.family = family;
    o.seed = (uint64_t)seed;
    o.samples = (int)samples;
    o.dyads = (int)dyads;
    o.min_sigma = min_sigma;
    struct lk_assembly m, sk;
    struct lk_error err;
    if (lk_generate(&o, &m, &sk, &err) != 0)
        return err.code == LK_ESTATE ? (cli_fail(cmd, "%s", err.text), CLI_INVALID)
                                     : cli_fail_err(cmd, NULL, &err);
    rc = write_doc(cmd, out, &sk);
    if (!rc && mech)
        rc = write_doc(cmd, mech, &m);
    lk_assembly_release(&m);
    lk_assembly_release(&sk);
    return rc;
}

CLI_COMMAND(generate, "generate", "a random mechanism and the character skeleton made from it",
            "usage: linkage generate [--family F] [--seed S] [--samples N] [--dyads K]\n"
            "                        [--min-sigma X] [--mechanism MECH] -o CHARACTER\n\n"
            "Build a random crank-driven mechanism of family F with valid dimensions: it\n"
            "turns through the whole cycle, never nearer a singular pose than X\n"
            "(sigma_min). Write the character made from it to CHARACTER: every link the\n"
            "design loop must find again taken out, the others bones driven by joint\n"
            "motors that follow the mechanism's motion, outlined around all their pins.\n\n",
            "Exit: 0 written, 1 no valid dimensions found, 2 bad usage.\n",
            run_generate)
