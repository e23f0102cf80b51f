/*
 * `linkage import-bvh`: a BVH motion-capture file to a fully motorised character
 * (include/lk/bvh.h), with a one-line JSON summary of what was found.
 */
#include <stdlib.h>
#include <string.h>

#include "cli/cli.h"
#include "lk/bvh.h"
#include "lk/io.h"

#define MAX_CHAIN 17

/* Split "A,B,C" into `names` (pointers into `buf`). Returns the count or -1. */
static int split_chain(const char *s, char *buf, size_t cap, char **names)
{
    if (strlen(s) >= cap)
        return -1;
    strcpy(buf, s);
    int n = 0;
    for (char *p = buf; p;) {
        char *c = strchr(p, ',');
        if (c)
            *c = '\0';
        if (!*p || n == MAX_CHAIN)
            return -1;
        names[n++] = p;
        p = c ? c + 1 : NULL;
    }
    return n;
}

/* "A:B" with A < B into long[2]. 0 or -1. */
static int parse_frames(const char *s, void *dest)
{
    long *ab = dest;
    char buf[64];
    const char *colon = strchr(s, ':');
    if (!colon || (size_t)(colon - s) >= sizeof buf)
        return -1;
    memcpy(buf, s, (size_t)(colon - s));
    buf[colon - s] = '\0';
    return lk_opts_long(buf, 0, 10000000, &ab[0]) ||
                   lk_opts_long(colon + 1, 0, 10000000, &ab[1]) || ab[1] <= ab[0]
               ? -1
               : 0;
}

static const char *const PLANES[] = {"sagittal", "frontal", "transverse", "auto", NULL};
static const char *const AUTO[] = {"auto", NULL};

static int run_import(int argc, char **argv)
{
    const char *file = NULL, *out = NULL, *chain = NULL;
    struct lk_bvh_import_options opt = {.plane = LK_BVH_AUTO, .first = -1, .last = -1};
    long samples = 100, frames[2] = {-1, -1};
    double scale = 1;
    int plane = LK_BVH_AUTO, cycle = 0;
    struct lk_opt opts[] = {
        LK_OPT_NEEDED("FILE", &file),
        {"--chain", "J1,..,Jk", LK_OPT_STRING, &chain, .flags = LK_OPT_REQUIRED,
         .help = "joint names; each descends from the one before"},
        {"--plane", "P", LK_OPT_CHOICE, &plane, .choices = PLANES,
         .help =
             "sagittal (forward, up), frontal (lateral, up), transverse (forward, "
             "lateral), or auto: the best-fit plane of the chain's segment directions "
             "(default)"},
        {"--frames", "A:B", LK_OPT_CUSTOM, frames, .parse = parse_frames,
         .what = "A:B with A < B",
         .help = "the cycle is frames A..B (0-based, inclusive; frame B+1 is back at the "
                 "pose of frame A)"},
        {"--cycle", "auto", LK_OPT_CHOICE, &cycle, .choices = AUTO, .what = "'auto'",
         .help = "find the cycle: autocorrelation period of the joint angles, then the "
                 "start and length that best close the loop (the default when --frames "
                 "is absent)"},
        CLI_OPT_SAMPLES(&samples, "samples per cycle (default 100)"),
        {"--scale", "S", LK_OPT_POSITIVE, &scale,
         .help = "multiply every length by S (default 1: BVH units)"},
        {"--units", "U", LK_OPT_STRING, &opt.units,
         .help = "the document's `units` (default: none)"},
        {"--name", "NAME", LK_OPT_STRING, &opt.name,
         .help = "the character's name (default: FILE's base name)"},
        {"-o", "CHARACTER", LK_OPT_STRING, &out, .flags = LK_OPT_REQUIRED,
         .help = "output file (\"-\" for standard output)"},
        LK_OPT_END};
    int rc;
    if (cli_parse("import-bvh", opts, argc, argv, &rc))
        return rc;
    long fa = frames[0], fb = frames[1];
    int cycle_auto = lk_opts_given(opts, "--cycle") > 0;
    opt.plane = (enum lk_bvh_plane)plane;
    if (cycle_auto && fa >= 0)
        return cli_fail("import-bvh", "--frames and --cycle auto exclude each other");
    char buf[4096], *names[MAX_CHAIN];
    int n = split_chain(chain, buf, sizeof buf, names);
    if (n < 2)
        return cli_fail("import-bvh",
                        "--chain takes 2 to %d joint names separated by commas, got '%s'",
                        MAX_CHAIN, chain);
    opt.chain = (const char *const *)names;
    opt.n_chain = n;
    opt.first = (int)fa;
    opt.last = (int)fb;
    opt.samples = (int)samples;
    opt.scale = scale;
    char name[256];
    if (!opt.name) {
        const char *base = strrchr(file, '/');
        base = base ? base + 1 : file;
        snprintf(name, sizeof name, "%s", base);
        char *dot = strrchr(name, '.');
        if (dot && dot != name)
            *dot = '\0';
        opt.name = name;
    }
    double t0 = cli_seconds();
    struct lk_bvh b;
    struct lk_error err;
    lk_error_clear(&err);
    if (lk_bvh_read_file(file, &b, &err) != 0)
        return cli_fail_err("import-bvh", file, &err);
    double t_parse = cli_seconds() - t0;
    struct lk_assembly a;
    struct lk_bvh_import_report rep;
    rc = lk_bvh_import(&b, &opt, &a, &rep, &err);
    if (rc) {
        lk_bvh_release(&b);
        return cli_fail_err("import-bvh", file, &err);
    }
    double t_total = cli_seconds() - t0;
    rc = cli_write_assembly("import-bvh", out, &a);
    if (!rc) {
        FILE *sum = cli_to_stdout(out) ? stderr : stdout;
        fprintf(sum,
                "{\"frames\":%d,\"frame_time\":%.9g,\"joints\":%d,\"channels\":%d,"
                "\"bones\":%d,\"plane\":\"%s\",\"axes\":[[%.9f,%.9f,%.9f],[%.9f,%.9f,%.9f],"
                "[%.9f,%.9f,%.9f]],\"out_of_plane\":%.6f,\"cycle\":[%d,%d],\"period\":%d,"
                "\"auto_cycle\":%s,\"autocorr_period\":%d,\"autocorr_r\":%.4f,"
                "\"loop_mismatch\":%.6g,\"seam\":[",
                b.n_frames, b.frame_time, b.n_joints, b.n_channels, rep.n_bones,
                PLANES[opt.plane], rep.axes[0][0], rep.axes[0][1], rep.axes[0][2],
                rep.axes[1][0], rep.axes[1][1], rep.axes[1][2], rep.axes[2][0], rep.axes[2][1],
                rep.axes[2][2], rep.out_of_plane, rep.first, rep.last, rep.period,
                rep.auto_cycle ? "true" : "false", rep.autocorr_period, rep.autocorr_r,
                rep.loop_mismatch);
        for (int i = 0; i < rep.n_bones && i < 16; i++)
            fprintf(sum, "%s%.9g", i ? "," : "", rep.seam[i]);
        fprintf(sum, "],\"samples\":%d,\"parse_seconds\":%.6f,\"seconds\":%.6f}\n", a.samples,
                t_parse, t_total);
    }
    lk_assembly_release(&a);
    lk_bvh_release(&b);
    return rc;
}

CLI_COMMAND(import_bvh, "import-bvh", "make a character from a BVH motion-capture chain",
            "usage: linkage import-bvh FILE.bvh --chain J1,J2,...,Jk\n"
            "                          [--plane sagittal|frontal|transverse|auto]\n"
            "                          [--frames A:B | --cycle auto] [--samples N]\n"
            "                          [--scale S] [--units U] [--name NAME] -o CHARACTER\n\n"
            "Read a BVH file, compute the world positions of the chain's joints (proximal\n"
            "first; J:end names the End Site of J), take them into the body frame (root\n"
            "position and heading removed), project them onto the plane, cut one motion\n"
            "cycle, resample it periodically and write a linkage-assembly character: a\n"
            "fixed body, one bone per segment with a joint motor per pin, a phase-driver\n"
            "crank and a marker at the chain's end. Prints a JSON summary line.\n\n",
            "Exit: 0 written, 2 bad input (malformed BVH with its line number, unknown\n"
            "joint, bad frame range).\n",
            run_import)
