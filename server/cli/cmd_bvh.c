/*
 * `linkage import-bvh`: a BVH motion-capture file to a fully motorised character
 * (include/lk/bvh.h), with a one-line JSON summary of what was found.
 */
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "cli/cli.h"
#include "lk/bvh.h"
#include "lk/io.h"

#define MAX_CHAIN 17

static double now(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return ts.tv_sec + 1e-9 * ts.tv_nsec;
}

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

static int parse_frames(const char *s, long *a, long *b)
{
    char buf[64];
    const char *colon = strchr(s, ':');
    if (!colon || (size_t)(colon - s) >= sizeof buf)
        return -1;
    memcpy(buf, s, (size_t)(colon - s));
    buf[colon - s] = '\0';
    return cli_parse_int(buf, 0, 10000000, a) || cli_parse_int(colon + 1, 0, 10000000, b) ? -1
                                                                                          : 0;
}

static const char *const PLANES[] = {"sagittal", "frontal", "transverse", "auto"};

static int run_import(int argc, char **argv)
{
    const char *file = NULL, *out = NULL, *chain = NULL, *v;
    struct lk_bvh_import_options opt = {.plane = LK_BVH_AUTO, .first = -1, .last = -1};
    long samples = 100, fa = -1, fb = -1;
    double scale = 1;
    int cycle_auto = 0;
    for (int i = 1; i < argc; i++) {
        int missing = 0;
        if ((v = cli_opt_value(argc, argv, &i, "--chain", &missing))) {
            chain = v;
        } else if ((v = cli_opt_value(argc, argv, &i, "--plane", &missing))) {
            int k = -1;
            for (int p = 0; p < 4; p++)
                if (strcmp(v, PLANES[p]) == 0)
                    k = p;
            if (k < 0)
                return cli_fail("import-bvh",
                                "--plane takes sagittal, frontal, transverse or auto, got '%s'",
                                v);
            opt.plane = (enum lk_bvh_plane)k;
        } else if ((v = cli_opt_value(argc, argv, &i, "--frames", &missing))) {
            if (parse_frames(v, &fa, &fb) || fb <= fa)
                return cli_fail("import-bvh", "--frames takes A:B with A < B, got '%s'", v);
        } else if ((v = cli_opt_value(argc, argv, &i, "--cycle", &missing))) {
            if (strcmp(v, "auto") != 0)
                return cli_fail("import-bvh", "--cycle takes 'auto', got '%s'", v);
            cycle_auto = 1;
        } else if ((v = cli_opt_value(argc, argv, &i, "--samples", &missing))) {
            if (cli_parse_int(v, 8, LK_MAX_SAMPLES, &samples))
                return cli_fail("import-bvh",
                                "--samples takes an integer from 8 to %d, got '%s'",
                                LK_MAX_SAMPLES, v);
        } else if ((v = cli_opt_value(argc, argv, &i, "--scale", &missing))) {
            if (cli_parse_double(v, &scale) || !(scale > 0))
                return cli_fail("import-bvh", "--scale takes a positive number, got '%s'", v);
        } else if ((v = cli_opt_value(argc, argv, &i, "--units", &missing))) {
            opt.units = v;
        } else if ((v = cli_opt_value(argc, argv, &i, "--name", &missing))) {
            opt.name = v;
        } else if ((v = cli_opt_value(argc, argv, &i, "-o", &missing))) {
            out = v;
        } else if (missing) {
            return cli_fail("import-bvh", "%s needs a value", argv[i]);
        } else if (argv[i][0] == '-' && argv[i][1]) {
            return cli_fail("import-bvh", "unknown option '%s' (see linkage import-bvh --help)",
                            argv[i]);
        } else if (!file) {
            file = argv[i];
        } else {
            return cli_fail("import-bvh", "one FILE only, got '%s' too", argv[i]);
        }
    }
    if (!file)
        return cli_fail("import-bvh", "missing FILE.bvh (see linkage import-bvh --help)");
    if (!chain)
        return cli_fail("import-bvh", "missing --chain J1,J2,...");
    if (!out)
        return cli_fail("import-bvh", "missing -o CHARACTER.json");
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
    double t0 = now();
    struct lk_bvh b;
    struct lk_error err;
    lk_error_clear(&err);
    if (lk_bvh_read_file(file, &b, &err) != 0)
        return cli_fail_err("import-bvh", file, &err);
    double t_parse = now() - t0;
    struct lk_assembly a;
    struct lk_bvh_import_report rep;
    int rc = lk_bvh_import(&b, &opt, &a, &rep, &err);
    if (rc) {
        lk_bvh_release(&b);
        return cli_fail_err("import-bvh", file, &err);
    }
    double t_total = now() - t0;
    char *text = lk_io_write_assembly(&a);
    if (!text) {
        rc = cli_fail("import-bvh", "out of memory");
        rc = CLI_INTERNAL;
    } else {
        rc = cli_write_text("import-bvh", out, text);
    }
    free(text);
    if (!rc) {
        FILE *sum = strcmp(out, "-") == 0 ? stderr : stdout;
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
            "crank and a marker at the chain's end. Prints a JSON summary line.\n\n"
            "  --chain J1,..,Jk  joint names; each descends from the one before\n"
            "  --plane P         sagittal (forward, up), frontal (lateral, up), transverse\n"
            "                    (forward, lateral), or auto: the best-fit plane of the\n"
            "                    chain's segment directions (default)\n"
            "  --frames A:B      the cycle is frames A..B (0-based, inclusive; frame B+1\n"
            "                    is back at the pose of frame A)\n"
            "  --cycle auto      find the cycle: autocorrelation period of the joint\n"
            "                    angles, then the start and length that best close the\n"
            "                    loop (the default when --frames is absent)\n"
            "  --samples N       samples per cycle (default 100)\n"
            "  --scale S         multiply every length by S (default 1: BVH units)\n"
            "  --units U         the document's `units` (default: none)\n"
            "  -o CHARACTER      output file (\"-\" for standard output)\n\n"
            "Exit: 0 written, 2 bad input (malformed BVH with its line number, unknown\n"
            "joint, bad frame range).\n",
            run_import)
