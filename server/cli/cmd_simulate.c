/*
 * `linkage simulate` and `linkage check`: run an assembly through its cycle and write
 * the motion, or summarise it in one JSON line.
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "cli/cli.h"
#include "lk/io.h"
#include "lk/reach.h"
#include "lk/solve.h"

static int cmp_double(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

/* Smallest and median of the finite values among v[0..n). */
static void min_median(const double *v, int n, double *mn, double *med)
{
    double *c = malloc(((size_t)n + 1) * sizeof *c);
    int k = 0;
    *mn = *med = NAN;
    if (!c)
        return;
    for (int i = 0; i < n; i++)
        if (isfinite(v[i]))
            c[k++] = v[i];
    if (k > 0) {
        qsort(c, (size_t)k, sizeof *c, cmp_double);
        *mn = c[0];
        *med = k % 2 ? c[k / 2] : 0.5 * (c[k / 2 - 1] + c[k / 2]);
    }
    free(c);
}

static int run_simulate(int argc, char **argv)
{
    const char *file = NULL, *out = "-";
    long samples = 0;
    struct lk_opt opts[] = {
        LK_OPT_NEEDED("FILE", &file),
        CLI_OPT_SAMPLES(&samples, "samples per cycle (default: the file's `samples`)"),
        CLI_OPT_OUT(&out, "write to OUT instead of standard output"), LK_OPT_END};
    struct lk_assembly a;
    int rc;
    if (cli_parse_read("simulate", opts, argc, argv, &a, &rc))
        return rc;
    struct lk_motion m;
    struct lk_error err;
    struct lk_sim_options opt = {.samples = (int)samples};
    if (lk_simulate(&a, &opt, &m, &err) != 0) {
        rc = cli_fail_err("simulate", file, &err);
        lk_assembly_release(&a);
        return rc;
    }
    rc = cli_write_json("simulate", out, lk_io_motion_to_json(&a, &m), 17);
    if (!rc && !m.valid)
        rc = CLI_INVALID;
    lk_motion_release(&m);
    lk_assembly_release(&a);
    return rc;
}

CLI_COMMAND(simulate, "simulate", "run an assembly through one crank turn, write its motion",
            "usage: linkage simulate FILE [--samples N] [-o OUT]\n\n"
            "Simulate the linkage-assembly FILE through one turn of its phase driver and\n"
            "write a linkage-motion JSON document: every component's state and every\n"
            "marker's position per sample, the smallest singular value of the normalised\n"
            "constraint Jacobian (sigma_min), and events (lock, branch-jump, no-closure).\n\n",
            "Exit: 0 valid motion, 1 simulated but invalid (see events), 2 bad input.\n",
            run_simulate)

/*
 * Marker errors of `a` against, in order: the motion of the assembly in `target_file`,
 * the file's own target, or its own motion (all zero). Simulates `a` at the target's
 * sample count. Returns a CLI exit code; fills *m.
 */
static int check_motion(struct lk_assembly *a, const char *target_file, struct lk_motion *m,
                        double *rms, double *max, int *have_errors, double *reach, double *reach_rms)
{
    struct lk_error err;
    struct lk_target own = {0};
    const struct lk_target *tg = NULL;
    int rc = 0;
    *have_errors = 0;
    if (target_file) {
        struct lk_assembly in;
        struct lk_motion tm;
        if ((rc = cli_read_assembly("check", target_file, &in)))
            return rc;
        if (lk_simulate(&in, NULL, &tm, &err) != 0) {
            rc = cli_fail_err("check", target_file, &err);
            lk_assembly_release(&in);
            return rc;
        }
        if (tm.solved != tm.samples) {
            lk_motion_release(&tm);
            lk_assembly_release(&in);
            return cli_fail("check", "%s: the target input locks; it defines no motion",
                            target_file);
        }
        rc = lk_target_from_motion(&own, &in, &tm);
        lk_motion_release(&tm);
        lk_assembly_release(&in);
        if (rc)
            return cli_fail("check", "out of memory");
        tg = &own;
    } else if (a->has_target) {
        tg = &a->target;
    }
    struct lk_sim_options opt = {.samples = tg ? tg->samples : 0};
    if (lk_simulate(a, &opt, m, &err) != 0) {
        lk_target_release(&own);
        return cli_fail_err("check", NULL, &err);
    }
    if (!tg) {
        *rms = *max = 0; /* the file is its own target */
        *have_errors = m->solved == m->samples;
        *reach = *reach_rms = 0;
    } else if (lk_marker_errors(a, m, tg, rms, max) == 0) {
        *have_errors = 1;
        if (lk_reach(a, m, tg, reach, reach_rms) != 0)
            *reach = *reach_rms = NAN;
    }
    lk_target_release(&own);
    return 0;
}

static int run_check(int argc, char **argv)
{
    const char *file = NULL, *target = NULL;
    struct lk_opt opts[] = {
        LK_OPT_NEEDED("FILE", &file),
        {"--target", "INPUT", LK_OPT_STRING, &target,
         .help = "compare with the motion of the assembly INPUT (default: the file's own "
                 "`target`, else its own motion)"},
        LK_OPT_END};
    int rc;
    if (cli_parse("check", opts, argc, argv, &rc))
        return rc;
    struct lk_assembly a;
    struct lk_error err;
    if (lk_io_read_assembly_file(file, &a, &err) != 0) {
        if (err.code == LK_EDOF)
            printf("{\"valid\":false,\"dof_ok\":false}\n");
        return cli_fail_err("check", file, &err);
    }
    struct lk_motion m;
    double rms = NAN, max = NAN, reach = NAN, reach_rms = NAN;
    int have = 0;
    rc = check_motion(&a, target, &m, &rms, &max, &have, &reach, &reach_rms);
    if (rc) {
        lk_assembly_release(&a);
        return rc;
    }
    double smin, smed;
    min_median(m.sigma_min, m.solved, &smin, &smed);
    json_t *o = json_object();
    json_object_set_new(o, "valid", json_boolean(m.valid));
    json_object_set_new(o, "components", json_integer(a.n_comps));
    json_object_set_new(o, "pins", json_integer(a.n_pins));
    json_object_set_new(o, "motors", json_integer(a.n_motors));
    json_object_set_new(o, "joint_motors", json_integer(lk_assembly_joint_motors(&a)));
    json_object_set_new(o, "dof_ok", json_true());
    json_object_set_new(o, "samples", json_integer(m.samples));
    json_object_set_new(o, "characteristic_length", lk_io_number(m.characteristic_length));
    json_object_set_new(o, "sigma_min_min", lk_io_number(smin));
    json_object_set_new(o, "sigma_min_median", lk_io_number(smed));
    json_object_set_new(o, "closure", lk_io_number(m.closure));
    json_object_set_new(o, "marker_rms", have ? lk_io_number(rms) : json_null());
    json_object_set_new(o, "marker_max", have ? lk_io_number(max) : json_null());
    json_object_set_new(o, "reach", have ? lk_io_number(reach) : json_null());
    json_object_set_new(o, "reach_rms", have ? lk_io_number(reach_rms) : json_null());
    json_t *ev = json_array();
    for (int i = 0; i < m.n_events; i++) {
        json_t *e = json_object();
        json_object_set_new(e, "sample", json_integer(m.events[i].sample));
        json_object_set_new(e, "kind", json_string(lk_event_name(m.events[i].kind)));
        json_object_set_new(e, "detail", json_string(m.events[i].detail));
        json_array_append_new(ev, e);
    }
    json_object_set_new(o, "events", ev);
    cli_print_json(stdout, o, 10);
    rc = m.valid ? CLI_OK : CLI_INVALID;
    lk_motion_release(&m);
    lk_assembly_release(&a);
    return rc;
}

CLI_COMMAND(check, "check", "validate an assembly and summarise its motion in one line",
            "usage: linkage check FILE [--target INPUT]\n\n"
            "Read and validate the linkage-assembly FILE, simulate one cycle and print one\n"
            "JSON line: valid, components, pins, motors, dof_ok, sigma_min_min,\n"
            "sigma_min_median, closure, marker_rms, marker_max (marker distances to the\n"
            "target divided by its characteristic length), reach and reach_rms (how far\n"
            "the pins stray from the input skeleton, FORMAT.md), and the events.\n\n",
            "Exit: 0 valid, 1 simulates but invalid, 2 malformed input (message on stderr).\n",
            run_check)
