/*
 * Global optimization on the command line: `linkage optimize` (CMA-ES over the added
 * pins, with progress, checkpoints, Ctrl-C and --resume) and `linkage robustness` (share
 * of fabrication-perturbed copies that lock, jump branch or flip).
 */
#include <math.h>
#include <signal.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "cli/cli.h"
#include "lk/io.h"
#include "lk/optrun.h"

static volatile sig_atomic_t interrupted;

static void on_sigint(int sig)
{
    (void)sig;
    interrupted = 1;
}

struct run_ctx {
    const char *checkpoint;
    int tty;
    long long budget;
    int write_failed; /* -errno of the first checkpoint that could not be written */
};

static int progress(void *ctx, const struct lk_optrun_progress *p)
{
    struct run_ctx *c = ctx;
    if (c->tty) {
        int width = 30, done = c->budget > 0 ? (int)(width * p->evaluations / c->budget) : 0;
        if (done > width)
            done = width;
        fprintf(stderr, "\r[%.*s%*s] gen %lld, %lld evals, best %.5g (marker_rms %.4g, "
                        "sigma_min %.3g) ",
                done, "##############################", width - done, "", p->generation,
                p->evaluations, p->best, p->terms.marker_rms, p->terms.sigma_min_min);
    }
    return interrupted || c->write_failed;
}

static void checkpoint(void *ctx, const void *blob, size_t n)
{
    struct run_ctx *c = ctx;
    if (c->checkpoint && !c->write_failed)
        c->write_failed = lk_io_write_file(c->checkpoint, blob, n);
}

/* Target from the motion of the assembly in `path` (a character file). */
static int target_from_file(const char *cmd, const char *path, struct lk_target *t)
{
    struct lk_assembly in;
    struct lk_motion m;
    struct lk_error err;
    int rc = cli_read_assembly(cmd, path, &in);
    if (rc)
        return rc;
    if (lk_simulate(&in, NULL, &m, &err) != 0) {
        rc = cli_fail_err(cmd, path, &err);
    } else {
        if (m.solved != m.samples)
            rc = cli_fail(cmd, "%s: the target input does not move through its cycle", path);
        else if (lk_target_from_motion(t, &in, &m))
            rc = cli_fail(cmd, "out of memory");
        lk_motion_release(&m);
    }
    lk_assembly_release(&in);
    return rc;
}

static int run_optimize(int argc, char **argv)
{
    const char *cmd = "optimize", *file = NULL, *target = NULL, *out = NULL, *ck = NULL;
    const char *resume = NULL;
    long evals = 2000, seed = 1, threads = 1;
    double sigma0 = 0.05;
    int no_singular = 0;
    struct lk_opt opts[] = {
        LK_OPT_NEEDED("MECH", &file),
        {"--target", "INPUT", LK_OPT_STRING, &target,
         .help = "optimize against the motion of INPUT (default: MECH's own `target`)"},
        {"--evals", "N", LK_OPT_INT, &evals, .lo = 1, .hi = 100000000L,
         .what = "a positive integer", .help = "evaluation budget (default 2000)"},
        CLI_OPT_SEED(&seed, "random seed (default 1); the result does not depend on -T"),
        CLI_OPT_THREADS(&threads, "threads evaluating the population (default 1)"),
        {"--sigma0", "X", LK_OPT_POSITIVE, &sigma0,
         .what = "a positive step (in units of L)",
         .help = "initial step in units of L (default 0.05)"},
        {"--checkpoint", "F", LK_OPT_STRING, &ck,
         .help = "write the optimizer state to F every generation"},
        {"--resume", "F", LK_OPT_STRING, &resume,
         .help = "continue from the checkpoint F (and keep writing it)"},
        {"--no-singular", NULL, LK_OPT_FLAG, &no_singular,
         .help = "drop E_singular (motion terms only, for comparison)"},
        CLI_OPT_OUT_NEEDED(&out, "the optimized mechanism (\"-\" for standard output)"),
        LK_OPT_END};
    struct lk_assembly a;
    int rc;
    if (cli_parse_read(cmd, opts, argc, argv, &a, &rc))
        return rc;
    struct lk_target tg = {0};
    if (target && (rc = target_from_file(cmd, target, &tg))) {
        lk_assembly_release(&a);
        return rc;
    }
    void *blob = NULL;
    size_t blen = 0;
    if (resume) {
        struct lk_error e;
        lk_error_clear(&e);
        blob = lk_io_slurp(resume, 64u << 20, &blen, &e);
        if (!blob) {
            rc = cli_fail_err(cmd, resume, &e);
            goto out;
        }
    }
    struct run_ctx ctx = {.checkpoint = ck ? ck : resume, .tty = isatty(2), .budget = evals};
    struct lk_optrun_options opt;
    lk_optrun_defaults(&opt);
    opt.evals = evals;
    opt.seed = (uint64_t)seed;
    opt.threads = (int)threads;
    opt.sigma0 = sigma0;
    if (no_singular)
        opt.weights.singular = 0;
    opt.progress = progress;
    opt.checkpoint = checkpoint;
    opt.ctx = &ctx;
    opt.resume = blob;
    opt.resume_len = blen;
    struct sigaction sa = {.sa_handler = on_sigint}, old;
    sigaction(SIGINT, &sa, &old);
    double t0 = cli_seconds();
    struct lk_optrun_result res;
    struct lk_error err;
    rc = lk_optrun(&a, target ? &tg : NULL, &opt, &res, &err);
    double seconds = cli_seconds() - t0;
    sigaction(SIGINT, &old, NULL);
    if (ctx.tty)
        fputc('\n', stderr);
    if (rc) {
        rc = cli_fail_err(cmd, file, &err);
        goto out;
    }
    if (ctx.write_failed) { /* stopped at the first generation it could not save */
        rc = cli_fail(cmd, "cannot write the checkpoint %s: %s", ctx.checkpoint,
                      strerror(-ctx.write_failed));
        lk_optrun_result_release(&res);
        goto out;
    }
    if (res.canceled) {
        if (ctx.checkpoint)
            fprintf(stderr, "linkage optimize: interrupted after %lld evaluations; the "
                            "checkpoint %s resumes it (--resume %s)\n",
                    res.evaluations, ctx.checkpoint, ctx.checkpoint);
        else
            fprintf(stderr, "linkage optimize: interrupted after %lld evaluations (no "
                            "--checkpoint given: nothing saved)\n",
                    res.evaluations);
        lk_optrun_result_release(&res);
        rc = 130;
        goto out;
    }
    rc = cli_write_assembly(cmd, out, &res.assembly);
    if (!rc) {
        json_t *o = json_object();
        json_object_set_new(o, "before", lk_io_terms_to_json(&res.before));
        json_object_set_new(o, "after", lk_io_terms_to_json(&res.after));
        json_object_set_new(o, "marker_rms_before", lk_io_number(res.before.marker_rms));
        json_object_set_new(o, "marker_rms_after", lk_io_number(res.after.marker_rms));
        json_object_set_new(o, "sigma_min_min_before", lk_io_number(res.before.sigma_min_min));
        json_object_set_new(o, "sigma_min_min_after", lk_io_number(res.after.sigma_min_min));
        json_object_set_new(o, "evaluations", json_integer(res.evaluations));
        json_object_set_new(o, "generations", json_integer(res.generations));
        json_object_set_new(o, "stop", json_string(res.stop));
        json_object_set_new(o, "seconds", json_real(seconds));
        cli_print_json(stdout, o, 8);
    }
    lk_optrun_result_release(&res);
out:
    free(blob);
    lk_target_release(&tg);
    lk_assembly_release(&a);
    return rc;
}

CLI_COMMAND(optimize, "optimize", "optimize a mechanism's added pins with CMA-ES",
            "usage: linkage optimize MECH [--target INPUT] [--evals N] [--seed S]\n"
            "                        [--threads T] [--sigma0 X] [--checkpoint FILE]\n"
            "                        [--resume FILE] [--no-singular] -o OUT\n\n"
            "Global optimization (PAPER.md 5.2): CMA-ES over the local coordinates of the\n"
            "pins added during topology design and the lengths of the added links,\n"
            "minimising 100 E_marker + 100 E_state + 500 E_joint + E_singular against the\n"
            "target (MECH's own `target`, or the motion of INPUT). Shows progress on a\n"
            "terminal, writes the optimized mechanism to OUT and a summary JSON line on\n"
            "stdout (terms, marker_rms and sigma_min_min before and after, evaluations,\n"
            "seconds). Ctrl-C stops after the current generation; the checkpoint (written\n"
            "every generation) continues it with --resume, exactly as if uninterrupted.\n\n",
            "Exit: 0 done, 2 bad input, 130 interrupted.\n",
            run_optimize)

/* ---------------------------------------------------------------- robustness */

/* Every trial's pins and outcome, so that another program can re-run the same trials. */
static int write_trials(const char *cmd, const char *path, const struct lk_assembly *a,
                        double tol, unsigned long long seed, int trials, const int *outcome,
                        const double *drift)
{
    static const char *const names[3] = {"ok", "locked", "flipped"};
    json_t *list = json_array();
    for (int k = 0; list && k < trials; k++) {
        struct lk_assembly p;
        if (lk_assembly_copy(&p, a)) {
            json_decref(list);
            list = NULL;
            break;
        }
        lk_robustness_perturb(&p, tol, seed, k);
        json_t *pins = json_array();
        for (int i = 0; i < p.n_pins; i++)
            json_array_append_new(pins, json_pack("[ffff]", p.pins[i].qa[0], p.pins[i].qa[1],
                                                  p.pins[i].qb[0], p.pins[i].qb[1]));
        json_array_append_new(list, json_pack("{s:i,s:s,s:o,s:o}", "trial", k, "outcome",
                                              names[outcome[k]], "drift", lk_io_number(drift[k]),
                                              "pins", pins));
        lk_assembly_release(&p);
    }
    json_t *doc = list ? json_pack("{s:s,s:i,s:f,s:o}", "format", "linkage-robustness-trials",
                                   "version", 1, "tolerance", tol, "trials", list)
                       : NULL;
    char *text = doc ? json_dumps(doc, JSON_COMPACT | JSON_REAL_PRECISION(17)) : NULL;
    int rc = text ? cli_write_text(cmd, path, text) : cli_fail(cmd, "out of memory");
    free(text);
    json_decref(doc);
    return rc;
}

static int run_robustness(int argc, char **argv)
{
    const char *cmd = "robustness", *file = NULL, *tol_s = NULL, *flip_s = NULL;
    const char *trials_out = NULL;
    long trials = 100, seed = 1;
    struct lk_opt opts[] = {
        LK_OPT_NEEDED("MECH", &file),
        {"--tolerance", "T", LK_OPT_STRING, &tol_s, .flags = LK_OPT_REQUIRED,
         .help = "largest offset of a pin coordinate: a fraction of the input's L0 such "
                 "as 0.005L, or a length in file units"},
        {"--trials", "N", LK_OPT_INT, &trials, .lo = 1, .hi = 1000000,
         .what = "a positive integer",
         .help = "perturbed copies simulated (default 100)"},
        CLI_OPT_SEED(&seed, "seed of the perturbations (default 1)"),
        {"--trials-out", "FILE", LK_OPT_STRING, &trials_out,
         .help = "write every trial's pins and outcome to FILE, for an independent check"},
        {"--flip", "D", LK_OPT_STRING, &flip_s, .help = "gone: see above"},
        LK_OPT_END};
    struct lk_assembly a;
    int rc;
    if (cli_parse_read(cmd, opts, argc, argv, &a, &rc))
        return rc;
    if (flip_s) {
        lk_assembly_release(&a);
        return cli_fail(cmd, "--flip is gone: a flip is a jump to another assembly branch "
                        "now, and smooth drift is reported as its distribution");
    }
    /* Units of the input's L0: the target's characteristic length, else the file's own. */
    double L0 = a.has_target ? a.target.characteristic_length : lk_assembly_length(&a);
    double tol;
    char buf[64];
    size_t n = strlen(tol_s);
    int frac = n > 1 && (tol_s[n - 1] == 'L' || tol_s[n - 1] == 'l');
    snprintf(buf, sizeof buf, "%.*s", (int)(frac ? n - 1 : n), tol_s);
    if (lk_opts_double(buf, &tol) || tol < 0) {
        lk_assembly_release(&a);
        return cli_fail(cmd, "--tolerance takes a fraction of the input's L0 such as 0.005L "
                        "(or a length in file units), got '%s'",
                        tol_s);
    }
    if (frac)
        tol *= L0;
    struct lk_robustness r;
    struct lk_error err;
    int *outcome = malloc((size_t)trials * sizeof *outcome);
    double *drift = malloc((size_t)trials * sizeof *drift);
    if (!outcome || !drift) {
        rc = cli_fail(cmd, "out of memory");
    } else if (lk_robustness(&a, tol, (int)trials, (unsigned long long)seed, &r, outcome, drift,
                             &err) != 0) {
        rc = cli_fail_err(cmd, file, &err);
    } else {
        json_t *o = json_pack("{s:f,s:f,s:f,s:i,s:i,s:i,s:i,s:f,s:{s:o,s:o,s:o}}", "tolerance",
                              tol, "tolerance_over_L0", tol / L0, "L0", L0, "trials", r.trials,
                              "locked", r.locked, "flipped", r.flipped, "ok", r.ok,
                              "failure_share", r.failure_share, "drift", "median",
                              lk_io_number(r.drift_median), "p95", lk_io_number(r.drift_p95), "max",
                              lk_io_number(r.drift_max));
        cli_print_json(stdout, o, 6);
        if (trials_out)
            rc = write_trials(cmd, trials_out, &a, tol, (unsigned long long)seed, (int)trials,
                              outcome, drift);
    }
    free(outcome);
    free(drift);
    lk_assembly_release(&a);
    return rc;
}

CLI_COMMAND(robustness, "robustness", "share of fabrication-perturbed copies that fail",
            "usage: linkage robustness MECH --tolerance T [--trials N] [--seed S]\n"
            "                          [--trials-out FILE]\n\n"
            "Perturb every pin coordinate of MECH by a uniform offset in [-T, T] (a fraction\n"
            "of the input's characteristic length L0 written like 0.005L, or a length in\n"
            "file units) in each of N trials, assemble each on the branch of the\n"
            "unperturbed pose and simulate it through the cycle (PAPER.md Fig. 11). Prints\n"
            "one JSON line: how many trials lock (cannot be put together, or stop moving),\n"
            "flip (jump to another assembly branch: at t = 0, between two samples, or not\n"
            "closing the turn), move ok, the failure share (locked + flipped), and the\n"
            "drift of those that move (largest marker distance from the unperturbed motion\n"
            "over L0: median, 95th percentile, max).\n\n",
            "Exit: 0 done, 2 bad input.\n",
            run_robustness)
