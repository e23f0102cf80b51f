/*
 * Topology design on the command line: `linkage candidates` (search a motor's
 * replacements), `linkage apply` (commit one), `linkage auxiliary` (add a dyad),
 * `linkage crank` (add a geared crank) and `linkage design --auto` (the whole loop).
 */
#include <inttypes.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "cli/cli.h"
#include "lk/candidates.h"
#include "lk/design.h"
#include "lk/explore.h"
#include "lk/io.h"

/* Comma-separated ids of the joint motors, for messages. */
static void joint_motor_list(const struct lk_assembly *a, char *buf, size_t n)
{
    size_t k = 0;
    buf[0] = '\0';
    for (int i = 0; i < a->n_motors && k + 1 < n; i++)
        if (a->motors[i].kind == LK_MOTOR_ANGLES)
            k += (size_t)snprintf(buf + k, n - k, "%s%s", k ? ", " : "", a->motors[i].id);
}

static int find_component(const char *cmd, const struct lk_assembly *a, const char *id,
                          const char *opt)
{
    int c = lk_assembly_find_component(a, id);
    if (c < 0)
        cli_fail(cmd, "%s: unknown component '%s'", opt, id);
    return c;
}

/* One JSON line on stdout saying what is left to do. */
static void print_status(const struct lk_assembly *a, const struct lk_motion *m)
{
    json_t *left = json_array();
    for (int i = 0; i < a->n_motors; i++)
        if (a->motors[i].kind == LK_MOTOR_ANGLES)
            json_array_append_new(left, json_string(a->motors[i].id));
    double smin = INFINITY;
    for (int j = 0; m && j < m->solved; j++)
        smin = fmin(smin, m->sigma_min[j]);
    json_t *o = json_pack("{s:o,s:b,s:b,s:i}", "motors_remaining", left, "done",
                          json_array_size(left) == 0, "valid", m && m->valid, "components",
                          a->n_comps);
    if (m && isfinite(smin))
        json_object_set_new(o, "sigma_min_min", json_real(smin));
    cli_print_json(stdout, o, 10);
}

/* ---------------------------------------------------------------- candidates */

static int run_candidates(int argc, char **argv)
{
    const char *cmd = "candidates", *file = NULL, *motor = NULL, *ida = NULL, *idb = NULL;
    const char *out = "-";
    long count = 6, seed = 1, threads = 1, starts = 0;
    double area = -1;
    struct lk_opt opts[] = {
        LK_OPT_NEEDED("FILE", &file),
        {"--motor", "ID", LK_OPT_STRING, &motor, .flags = LK_OPT_REQUIRED,
         .help = "the joint motor to replace"},
        {"--a", "ID", LK_OPT_STRING, &ida,
         .help = "with --b: connect these two components (default: try every pair that "
                 "can take over the motor)"},
        {"--b", "ID", LK_OPT_STRING, &idb, .help = "the other component, with --a"},
        {"--count", "K", LK_OPT_INT, &count, .lo = 1, .hi = 1000,
         .help = "keep the best K candidates (default 6)"},
        CLI_OPT_SEED(&seed, "seed of the starting points (default 1)"),
        CLI_OPT_THREADS(&threads, "worker threads; the result does not depend on it "
                                  "(default 1)"),
        {"--starts", "N", LK_OPT_INT, &starts, .lo = 1, .hi = 10000,
         .help = "Newton starts per pair (default 24)"},
        {"--area-weight", "W", LK_OPT_NONNEG, &area, .what = "a non-negative number",
         .help = "weight of the area term against the normalised variance (default "
                 "0.001)"},
        CLI_OPT_OUT(&out, "write to OUT instead of standard output"),
        LK_OPT_END};
    int rc;
    if (cli_parse(cmd, opts, argc, argv, &rc))
        return rc;
    if (!ida != !idb)
        return cli_fail(cmd, "give both --a and --b, or neither (to search every pair)");
    struct lk_assembly a;
    if ((rc = cli_read_assembly(cmd, file, &a)))
        return rc;
    char list[512];
    joint_motor_list(&a, list, sizeof list);
    int m = lk_assembly_find_motor(&a, motor), ca = -1, cb = -1;
    if (lk_assembly_joint_motors(&a) == 0) {
        rc = cli_fail(cmd, "%s: the design is finished: no joint motors are left, only the "
                      "phase driver%s",
                      file, a.n_motors > 1 ? " and cranks geared to it" : "");
    } else if (m < 0) {
        rc = cli_fail(cmd, "--motor: unknown motor '%s' (joint motors: %s)", motor, list);
    } else if (m == a.driver) {
        rc = cli_fail(cmd, "--motor: '%s' is the phase driver, which the finished mechanism "
                      "keeps (joint motors: %s)",
                      motor, list);
    } else if (ida && ((ca = find_component(cmd, &a, ida, "--a")) < 0 ||
                       (cb = find_component(cmd, &a, idb, "--b")) < 0)) {
        rc = CLI_BADINPUT;
    } else if (ida && ca == cb) {
        rc = cli_fail(cmd, "--a and --b name the same component '%s'", ida);
    }
    if (rc) {
        lk_assembly_release(&a);
        return rc;
    }
    struct lk_search_options opt;
    lk_search_defaults(&opt);
    opt.seed = (uint64_t)seed;
    if (starts)
        opt.starts = (int)starts;
    if (area >= 0)
        opt.area_weight = area;
    struct lk_candidates cs;
    struct lk_error err;
    double t0 = cli_seconds();
    if (lk_candidates_search(&a, m, ca, cb, &opt, (int)threads, (int)count, &cs, &err)) {
        rc = cli_fail_err(cmd, file, &err);
        lk_assembly_release(&a);
        return rc;
    }
    double elapsed = (cli_seconds() - t0) * 1e3;
    char fp[32];
    snprintf(fp, sizeof fp, "%016" PRIx64, lk_assembly_fingerprint(&a));
    json_t *doc = json_pack("{s:s,s:i,s:s,s:s,s:i,s:i,s:i,s:o,s:f}", "format",
                            "linkage-candidates", "version", 1, "source_fingerprint", fp,
                            "motor", motor, "pairs", cs.pairs, "minima", cs.minima, "valid",
                            cs.valid, "candidates", lk_candidates_to_json(&a, &cs, 1, 1),
                            "elapsed_ms", elapsed);
    rc = cli_write_json(cmd, out, doc, 17);
    fprintf(stderr, "%d pairs, %d distinct minima, %d valid; %d kept (%.1f ms)\n",
            cs.pairs, cs.minima, cs.valid, cs.n, elapsed);
    if (!rc && cs.valid == 0)
        rc = CLI_INVALID;
    lk_candidates_release(&cs);
    lk_assembly_release(&a);
    return rc;
}

CLI_COMMAND(candidates, "candidates", "propose links that can replace a motor",
            "usage: linkage candidates FILE --motor ID [--a ID --b ID] [--count K]\n"
            "                          [--seed S] [--threads T] [--starts N] [-o OUT]\n\n"
            "Remove joint motor ID from the assembly FILE and propose where to add a link\n"
            "instead (PAPER.md 4.1): pins q_a, q_b whose distance varies least over the\n"
            "current motion, kept off a degenerate triangle with the motor, each validated\n"
            "by simulating the modified assembly through the whole cycle and ranked by the\n"
            "motion error against the target. Writes a linkage-candidates JSON document\n"
            "with, per candidate: a, b, qa, qb, length, variance, marker_rms, marker_max,\n"
            "state_rms, sigma_min_min, its motion and the complete resulting assembly.\n\n",
            "Exit: 0 with valid candidates, 1 none valid, 2 bad input (unknown motor, the\n"
            "driver, a == b, a pair that cannot replace the motor, a finished design).\n",
            run_candidates)

/* ---------------------------------------------------------------- apply */

static int get_pair(const json_t *o, const char *key, double out[2])
{
    const json_t *v = json_object_get(o, key);
    if (!json_is_array(v) || json_array_size(v) != 2 ||
        !json_is_number(json_array_get(v, 0)) || !json_is_number(json_array_get(v, 1)))
        return -1;
    out[0] = json_number_value(json_array_get(v, 0));
    out[1] = json_number_value(json_array_get(v, 1));
    return 0;
}

static int run_apply(int argc, char **argv)
{
    const char *cmd = "apply", *file = NULL, *cands = NULL, *out = NULL;
    long pick = -1;
    struct lk_opt opts[] = {
        LK_OPT_NEEDED("FILE", &file),
        LK_OPT_NEEDED("CANDIDATES", &cands),
        {"--pick", "I", LK_OPT_INT, &pick, .lo = 0, .hi = 1000000,
         .flags = LK_OPT_REQUIRED, .what = "a candidate index (0, 1, ...)",
         .help = "the candidate to commit"},
        CLI_OPT_OUT_NEEDED(&out, "the new assembly (\"-\" for standard output)"),
        LK_OPT_END};
    struct lk_assembly a;
    int rc;
    if (cli_parse_read(cmd, opts, argc, argv, &a, &rc))
        return rc;
    struct lk_error err;
    size_t len;
    lk_error_clear(&err);
    char *text = lk_io_slurp(cands, 256u << 20, &len, &err);
    json_t *doc = text ? json_loadb(text, len, 0, NULL) : NULL;
    free(text);
    const json_t *list = json_object_get(doc, "candidates");
    const json_t *c = json_array_get(list, (size_t)pick);
    char fp[32];
    snprintf(fp, sizeof fp, "%016" PRIx64, lk_assembly_fingerprint(&a));
    const char *sfp = json_string_value(json_object_get(doc, "source_fingerprint"));
    double qa[2], qb[2];
    int m = -1, ca = -1, cb = -1;
    if (!doc) {
        rc = err.code ? cli_fail_err(cmd, cands, &err)
                      : cli_fail(cmd, "%s: not a JSON document", cands);
    } else if (!json_is_array(list)) {
        rc = cli_fail(cmd, "%s: not a candidates document (no \"candidates\" array)", cands);
    } else if (!sfp || strcmp(sfp, fp) != 0) {
        rc = cli_fail(cmd, "%s: these candidates were computed for another assembly, not %s",
                      cands, file);
    } else if (!c) {
        rc = cli_fail(cmd, "--pick %ld: the list has %zu candidates (0 to %zu)", pick,
                      json_array_size(list), json_array_size(list) - 1);
    } else if (!json_is_true(json_object_get(c, "valid"))) {
        rc = cli_fail(cmd, "--pick %ld: that candidate is not valid (%s)", pick,
                      json_string_value(json_object_get(c, "reason")));
    } else if ((m = lk_assembly_find_motor(&a, json_string_value(json_object_get(c, "motor")))) <
                   0 ||
               (ca = lk_assembly_find_component(&a, json_string_value(json_object_get(c, "a")))) <
                   0 ||
               (cb = lk_assembly_find_component(&a, json_string_value(json_object_get(c, "b")))) <
                   0 ||
               get_pair(c, "qa", qa) || get_pair(c, "qb", qb) ||
               !json_is_number(json_object_get(c, "length"))) {
        rc = cli_fail(cmd, "%s: candidate %ld is malformed", cands, pick);
    }
    if (rc) {
        json_decref(doc);
        lk_assembly_release(&a);
        return rc;
    }
    /* Rebuild from FILE rather than trusting the stored assembly. */
    struct lk_target own = {0};
    struct lk_motion m0;
    const struct lk_target *tg = a.has_target ? &a.target : NULL;
    if (!tg) {
        if (lk_simulate(&a, NULL, &m0, &err) == 0 && m0.solved == m0.samples &&
            lk_target_from_motion(&own, &a, &m0) == 0)
            tg = &own;
        lk_motion_release(&m0);
    }
    struct lk_assembly b;
    double length = json_number_value(json_object_get(c, "length"));
    rc = lk_replace_motor(&a, m, ca, qa, cb, qb, length, tg, &b);
    lk_target_release(&own);
    json_decref(doc);
    if (rc) {
        lk_assembly_release(&a);
        return cli_fail(cmd, "cannot build the new assembly: %s", lk_strerror(rc));
    }
    struct lk_motion mb;
    if (lk_simulate(&b, NULL, &mb, &err) != 0 || !mb.valid) {
        rc = cli_fail(cmd, "the committed assembly does not move validly: %s",
                      err.code ? err.text : "see linkage check");
    } else {
        rc = cli_write_assembly(cmd, out, &b);
        if (!rc)
            print_status(&b, &mb);
    }
    lk_motion_release(&mb);
    lk_assembly_release(&b);
    lk_assembly_release(&a);
    return rc;
}

CLI_COMMAND(apply, "apply", "commit one candidate: remove the motor, add its link",
            "usage: linkage apply FILE CANDIDATES --pick I -o OUT\n\n"
            "Commit candidate I (0-based) of the CANDIDATES document that\n"
            "`linkage candidates` wrote for FILE: remove its motor, add its link, carry the\n"
            "target over, check that the result moves validly, and write it to OUT. Prints\n"
            "one JSON line: motors_remaining, done, valid, components, sigma_min_min.\n\n",
            "Exit: 0 committed, 2 bad input (candidates for another file, I out of range,\n"
            "an invalid candidate).\n",
            run_apply)

/* ---------------------------------------------------------------- auxiliary, crank */

/*
 * The end of `auxiliary` and `crank`: `rc` is a CLI exit code already reported (> 0),
 * what lk_add_*() returned for `a` with `added` (< 0), or 0 when the new `what` is in.
 * Checks that `a` moves, writes it to `out` and releases it.
 */
static int finish_edit(const char *cmd, const char *out, struct lk_assembly *a, int rc,
                       const struct lk_error *added, const char *what)
{
    struct lk_motion m = {0};
    struct lk_error err;
    if (rc > 0) {
        /* reported */
    } else if (rc < 0) {
        rc = cli_fail(cmd, "%s", added->text);
    } else if (lk_simulate(a, NULL, &m, &err) != 0) {
        rc = cli_fail(cmd, "the assembly with the new %s cannot be put together: %s", what,
                      err.text);
    } else if (!m.valid) {
        const struct lk_event *e = m.n_events ? &m.events[0] : NULL;
        rc = cli_fail(cmd, "the new %s cannot follow the motion: %s at sample %d (%s)", what,
                      e ? lk_event_name(e->kind) : "invalid", e ? e->sample : 0,
                      e ? e->detail : "");
    } else {
        rc = cli_write_assembly(cmd, out, a);
        if (!rc)
            print_status(a, &m);
    }
    lk_motion_release(&m);
    lk_assembly_release(a);
    return rc;
}

static int run_auxiliary(int argc, char **argv)
{
    const char *cmd = "auxiliary", *file = NULL, *ida = NULL, *idb = NULL, *out = NULL;
    double qa[2], qb[2], joint[2];
    int no_optimize = 0;
    struct lk_opt opts[] = {
        LK_OPT_NEEDED("FILE", &file),
        {"--a", "ID", LK_OPT_STRING, &ida, .flags = LK_OPT_REQUIRED,
         .help = "the component the first link is pinned to"},
        {"--qa", "U,V", LK_OPT_PAIR, qa, .flags = LK_OPT_REQUIRED,
         .help = "the pin's local point on --a"},
        {"--b", "ID", LK_OPT_STRING, &idb, .flags = LK_OPT_REQUIRED,
         .help = "the component the second link is pinned to"},
        {"--qb", "U,V", LK_OPT_PAIR, qb, .flags = LK_OPT_REQUIRED,
         .help = "the pin's local point on --b"},
        {"--joint", "X,Y", LK_OPT_PAIR, joint,
         .help = "the world point joining the two links at t = 0 (default: the apex of a "
                 "right isosceles triangle over the two points, away from the assembly)"},
        {"--no-optimize", NULL, LK_OPT_FLAG, &no_optimize,
         .help = "keep global optimization from moving their pins"},
        CLI_OPT_OUT_NEEDED(&out, "the new assembly (\"-\" for standard output)"),
        LK_OPT_END};
    struct lk_assembly a;
    int rc;
    if (cli_parse_read(cmd, opts, argc, argv, &a, &rc))
        return rc;
    int have_joint = lk_opts_given(opts, "--joint"), optimize = !no_optimize;
    int ca = find_component(cmd, &a, ida, "--a");
    int cb = ca < 0 ? -1 : find_component(cmd, &a, idb, "--b");
    struct lk_error err;
    if (ca < 0 || cb < 0) {
        rc = CLI_BADINPUT;
    } else if (ca == cb) {
        rc = cli_fail(cmd, "--a and --b name the same component '%s'", ida);
    } else {
        if (!have_joint)
            lk_auxiliary_default_joint(&a, ca, qa, cb, qb, joint);
        rc = lk_add_auxiliary(&a, ca, qa, cb, qb, joint, optimize, &err);
    }
    return finish_edit(cmd, out, &a, rc, &err, "auxiliary dyad");
}

CLI_COMMAND(auxiliary, "auxiliary", "add an auxiliary dyad (two links) for looks",
            "usage: linkage auxiliary FILE --a ID --qa U,V --b ID --qb U,V [--joint X,Y]\n"
            "                         [--no-optimize] -o OUT\n\n"
            "Add two connected links (PAPER.md 4.1, auxiliary links), the first pinned to\n"
            "component --a at its local point --qa, the second to --b at --qb, joined at the\n"
            "world point --joint at t = 0 (default: the apex of a right isosceles triangle\n"
            "over the two points, away from the assembly). Their motion is fully\n"
            "determined; later steps may connect to them. --no-optimize keeps global\n"
            "optimization from moving their pins.\n\n",
            "Exit: 0 added, 2 bad input or a dyad that cannot follow the motion.\n",
            run_auxiliary)

static int run_crank(int argc, char **argv)
{
    const char *cmd = "crank", *file = NULL, *on = NULL, *out = NULL;
    double at[2] = {0, 0}, speed = 1, offset = 0, length = 0;
    struct lk_opt opts[] = {
        LK_OPT_NEEDED("FILE", &file),
        {"--on", "ID", LK_OPT_STRING, &on, .flags = LK_OPT_REQUIRED,
         .help = "the component the crank's axle is pinned to (usually the body)"},
        {"--at", "U,V", LK_OPT_PAIR, at, .flags = LK_OPT_REQUIRED,
         .help = "the axle's local point on --on"},
        {"--speed", "R", LK_OPT_NONZERO, &speed,
         .what = "a non-zero ratio such as 1, -1 or 2",
         .help = "turns per turn of the input crank (default 1)"},
        {"--offset", "P", LK_OPT_DOUBLE, &offset, .what = "a phase in radians",
         .help = "phase at t = 0, radians (default 0)"},
        {"--length", "L", LK_OPT_POSITIVE, &length, .what = "a positive length",
         .help = "the drawn length (default 0.2 L)"},
        CLI_OPT_OUT_NEEDED(&out, "the new assembly (\"-\" for standard output)"),
        LK_OPT_END};
    struct lk_assembly a;
    int rc;
    if (cli_parse_read(cmd, opts, argc, argv, &a, &rc))
        return rc;
    int c = find_component(cmd, &a, on, "--on");
    struct lk_error err;
    if (length == 0)
        length = 0.2 * lk_assembly_length(&a);
    rc = c < 0 ? CLI_BADINPUT : lk_add_crank(&a, c, at, speed, offset, length, &err);
    return finish_edit(cmd, out, &a, rc, &err, "crank");
}

CLI_COMMAND(crank, "crank", "add a crank geared to the phase driver",
            "usage: linkage crank FILE --on ID --at U,V [--speed R] [--offset P]\n"
            "                     [--length L] -o OUT\n\n"
            "Add a rotating component pinned to component --on (usually the body) at its\n"
            "local point --at, turned at R times the input crank (1, -1, 2, ...; default 1)\n"
            "from phase P radians (default 0). Later links can take their motion from it;\n"
            "the finished mechanism still has one input (PAPER.md 6.1, Lanternino).\n"
            "--length only sets the drawn length (default 0.2 L).\n\n",
            "Exit: 0 added, 2 bad input or a crank that cannot follow the motion.\n",
            run_crank)

/* ---------------------------------------------------------------- design --auto */

static void progress(void *ctx, int step, double rms, const char *log)
{
    (void)ctx;
    const char *last = log, *p;
    for (p = log; p && *p; p++)
        if (*p == '\n' && p[1])
            last = p + 1;
    fprintf(stderr, "best after step %d (marker_rms %.4g): %s", step, rms, last ? last : "\n");
}

static void explore_progress(void *ctx, const struct lk_explore_event *e)
{
    double t0 = *(const double *)ctx;
    if (e->kind == LK_EXPLORE_TOPOLOGIES)
        fprintf(stderr, "[%4.0f s] %d complete topologies; %d rounds of optimization\n",
                cli_seconds() - t0, e->topologies, e->rounds);
    else if (e->kind == LK_EXPLORE_ROUND)
        fprintf(stderr,
                "[%4.0f s] round %d of %d: %lld evaluations, best objective %.4g "
                "(marker_rms %.4g, sigma_min_min %.3g, reach %.3g%s); %d go on\n",
                cli_seconds() - t0, e->round + 1, e->rounds, e->evaluations, e->best.total,
                e->best.marker_rms, e->best.sigma_min_min, e->best.reach,
                e->best.feasible ? "" : ", infeasible", e->alive);
}

/* The steps of a topology's description as a JSON array of lines. */
static json_t *steps_json(const char *log)
{
    json_t *a = json_array();
    for (const char *p = log; p && *p;) {
        const char *nl = strchr(p, '\n');
        size_t n = nl ? (size_t)(nl - p) : strlen(p);
        json_array_append_new(a, json_stringn(p, n));
        p += n + (nl != NULL);
    }
    return a;
}

static json_t *alternative_json(const struct lk_explore_alternative *x, int rank, int full)
{
    json_t *o = json_pack("{s:i,s:i,s:o,s:o,s:o,s:o,s:o,s:o,s:b,s:I,s:i}", "rank", rank,
                          "topology", x->topology, "steps", steps_json(x->description),
                          "objective", lk_io_number(x->after.total), "marker_rms",
                          lk_io_number(x->after.marker_rms), "sigma_min_min",
                          lk_io_number(x->after.sigma_min_min), "reach", lk_io_number(x->after.reach),
                          "reach_rms", lk_io_number(x->after.reach_rms), "feasible",
                          x->after.feasible, "evaluations", (json_int_t)x->evaluations,
                          "rounds", x->rounds);
    if (full && o)
        json_object_set_new(o, "assembly", lk_io_assembly_to_json(&x->assembly));
    return o;
}

/* The alternatives document beside MECH: every topology's optimized mechanism. */
static int write_alternatives(const char *cmd, const char *path,
                              const struct lk_explore_result *r)
{
    json_t *list = json_array();
    for (int i = 0; list && i < r->n; i++)
        json_array_append_new(list, alternative_json(&r->alt[i], i, 1));
    json_t *doc = json_pack("{s:s,s:i,s:o}", "format", "linkage-alternatives", "version", 1,
                            "alternatives", list);
    char *text = doc ? json_dumps(doc, JSON_INDENT(1) | JSON_PRESERVE_ORDER |
                                           JSON_REAL_PRECISION(17))
                     : NULL;
    int rc = text ? cli_write_text(cmd, path, text) : cli_fail(cmd, "out of memory");
    free(text);
    json_decref(doc);
    return rc;
}

/* design --auto --optimize: the global search of lk/explore.h. */
static int run_explore(const char *cmd, const char *file, const char *out,
                       const char *alt_path, struct lk_assembly *a,
                       const struct lk_explore_options *base, double budget, long evals)
{
    struct lk_explore_options o = *base;
    double t0 = cli_seconds();
    o.evals = evals > 0 ? evals : lk_explore_evals_for(a, budget);
    o.progress = explore_progress;
    o.ctx = &t0;
    struct lk_explore_result r;
    struct lk_error err;
    if (lk_explore(a, &o, &r, &err) != 0)
        return cli_fail_err(cmd, file, &err);
    int rc = cli_write_assembly(cmd, out, &r.alt[0].assembly);
    char alt_buf[4096];
    if (!alt_path && strcmp(out, "-") != 0) {
        /* Beside the result: MECH with its .json (if any) replaced. */
        size_t n = strlen(out);
        if (n > 5 && strcmp(out + n - 5, ".json") == 0)
            n -= 5;
        snprintf(alt_buf, sizeof alt_buf, "%.*s.alternatives.json", (int)n, out);
        alt_path = alt_buf;
    }
    if (!rc && alt_path)
        rc = write_alternatives(cmd, alt_path, &r);
    if (!rc) {
        json_t *alts = json_array();
        for (int i = 0; i < r.n; i++)
            json_array_append_new(alts, alternative_json(&r.alt[i], i, 0));
        const struct lk_objective_terms *b = &r.alt[0].after;
        json_t *s = json_pack(
            "{s:i,s:i,s:I,s:I,s:f,s:{s:o,s:o,s:o,s:o,s:o,s:b},s:o,s:o}", "topologies",
            r.topologies, "rounds", r.rounds, "evaluations", (json_int_t)r.evaluations,
            "budget_evaluations", (json_int_t)o.evals, "seconds", cli_seconds() - t0, "best",
            "objective", lk_io_number(b->total), "marker_rms", lk_io_number(b->marker_rms), "sigma_min_min",
            lk_io_number(b->sigma_min_min), "reach", lk_io_number(b->reach), "reach_rms", lk_io_number(b->reach_rms),
            "feasible", b->feasible, "alternatives_file",
            alt_path ? json_string(alt_path) : json_null(), "alternatives", alts);
        cli_print_json(stdout, s, 8);
        if (!b->feasible)
            fprintf(stderr,
                    "linkage design: the best design is outside the constraints "
                    "(sigma_min_min %.3g, floor %.3g; reach %.3g, limit %.3g)\n",
                    b->sigma_min_min, o.weights.sigma_floor, b->reach, o.weights.max_reach);
    }
    lk_explore_result_release(&r);
    return rc;
}

static int run_design(int argc, char **argv)
{
    const char *cmd = "design", *file = NULL, *out = NULL, *alt = NULL;
    long beam = 3, seed = 1, threads = 1, per_motor = 3, evals = 0, topologies = 16;
    int autom = 0, optimize = 0;
    double budget = 0, max_reach = 1.0, floor = 0.02;
    struct lk_opt opts[] = {
        LK_OPT_NEEDED("INPUT", &file),
        {"--auto", NULL, LK_OPT_FLAG, &autom,
         .help = "design without a designer (the only way on the command line)"},
        {"--beam", "W", LK_OPT_INT, &beam, .lo = 1, .hi = 64,
         .help = "designs kept after each step (default 3)"},
        {"--per-motor", "K", LK_OPT_INT, &per_motor, .lo = 1, .hi = 64,
         .help = "candidates tried per motor (default 3)"},
        CLI_OPT_SEED(&seed, "seed of the candidate searches (default 1)"),
        CLI_OPT_THREADS(&threads, "worker threads; the result does not depend on it "
                                  "(default 1)"),
        {"--max-reach", "R", LK_OPT_NONNEG, &max_reach,
         .help = "how far pins may stray from the character, in units of its L0 (default "
                 "1; 0: no limit)"},
        {"--optimize", NULL, LK_OPT_FLAG, &optimize,
         .help = "search topologies globally and optimize them (PAPER.md 5.2): the best "
                 "after optimization wins"},
        {"--budget", "SECONDS", LK_OPT_POSITIVE, &budget,
         .help = "--optimize: time on two threads at nominal speed (default 60 s per joint "
                 "motor, at most 900); the same budget, the same result"},
        {"--evals", "N", LK_OPT_INT, &evals, .lo = 1, .hi = 1000000000L,
         .help = "--optimize: the budget as evaluations instead"},
        {"--topologies", "K", LK_OPT_INT, &topologies, .lo = 1, .hi = 256,
         .help = "--optimize: complete topologies optimized (default 16)"},
        {"--sigma-floor", "S", LK_OPT_NONNEG, &floor,
         .help = "--optimize: sigma_min the result must keep (default 0.02, or the "
                 "start's when lower)"},
        {"--alternatives", "FILE", LK_OPT_STRING, &alt,
         .help = "--optimize: where to keep every topology's mechanism (default: MECH with "
                 ".alternatives.json)"},
        {"-o", "MECH", LK_OPT_STRING, &out, .flags = LK_OPT_REQUIRED,
         .help = "the mechanism (\"-\" for standard output)"},
        LK_OPT_END};
    int rc;
    if (cli_parse(cmd, opts, argc, argv, &rc))
        return rc;
    if (!autom)
        return cli_fail(cmd, "only --auto is available on the command line; design "
                        "interactively with candidates/apply or in the browser");
    struct lk_assembly a;
    if ((rc = cli_read_assembly(cmd, file, &a)))
        return rc;
    if (lk_assembly_joint_motors(&a) == 0) {
        lk_assembly_release(&a);
        return cli_fail(cmd, "%s: nothing to design: no joint motors", file);
    }
    if (optimize) {
        struct lk_explore_options eo;
        lk_explore_defaults(&eo);
        eo.topologies = (int)topologies;
        eo.threads = (int)threads;
        eo.seed = (uint64_t)seed;
        eo.weights.max_reach = max_reach;
        eo.weights.sigma_floor = floor;
        if (!(budget > 0)) {
            budget = 60.0 * lk_assembly_joint_motors(&a);
            budget = budget > 900 ? 900 : budget;
        }
        rc = run_explore(cmd, file, out, alt, &a, &eo, budget, evals);
        lk_assembly_release(&a);
        return rc;
    }
    struct lk_design_options opt;
    lk_design_defaults(&opt);
    opt.search.max_reach = max_reach;
    opt.beam = (int)beam;
    opt.per_motor = (int)per_motor;
    opt.threads = (int)threads;
    opt.search.seed = (uint64_t)seed;
    opt.progress = progress;
    struct lk_design_result res;
    struct lk_error err;
    double t0 = cli_seconds();
    if (lk_design_auto(&a, &opt, &res, &err) != 0) {
        rc = cli_fail_err(cmd, file, &err);
        lk_assembly_release(&a);
        return rc;
    }
    fprintf(stderr, "%s", res.log ? res.log : "");
    rc = cli_write_assembly(cmd, out, &res.assembly);
    if (!rc) {
        json_t *o =
            json_pack("{s:i,s:i,s:f,s:f,s:f}", "steps", res.steps, "components",
                      res.assembly.n_comps, "marker_rms", res.marker_rms, "sigma_min_min",
                      res.sigma_min_min, "seconds", cli_seconds() - t0);
        cli_print_json(stdout, o, 8);
    }
    lk_design_result_release(&res);
    lk_assembly_release(&a);
    return rc;
}

CLI_COMMAND(design, "design", "design a single-driver mechanism automatically",
            "usage: linkage design --auto INPUT [--beam W] [--per-motor K] [--seed S]\n"
            "                      [--threads T] [--max-reach R] -o MECH\n"
            "       linkage design --auto INPUT --optimize [--budget SECONDS | --evals N]\n"
            "                      [--max-reach R] [--sigma-floor S] [--topologies K]\n"
            "                      [--threads T] [--seed S] [--alternatives FILE] -o MECH\n\n"
            "Replace every joint motor of the character INPUT by a link without a designer:\n"
            "a beam search over which motor to replace next and which candidate to take,\n"
            "keeping the W best designs (default 3) by motion error after each step and\n"
            "trying the K best candidates per motor (default 3). Prints each step's choice\n"
            "and error on stderr, writes the best valid mechanism to MECH and a summary\n"
            "JSON line (steps, components, marker_rms, sigma_min_min, seconds) on stdout.\n\n"
            "With --optimize, the whole pipeline: the beam keeps K complete topologies, each\n"
            "is optimized by CMA-ES with IPOP restarts in rounds of successive halving (the\n"
            "better half by objective goes on with twice the budget), the sigma floor and\n"
            "the reach limit held as constraints. The mechanism best after optimization\n"
            "is written to MECH, every topology's to the alternatives file, and a summary\n"
            "JSON line (best, alternatives: topology, objective, marker_rms,\n"
            "sigma_min_min, reach) on stdout. Deterministic from the seed and the budget,\n"
            "whatever the number of threads.\n\n",
            "Exit: 0 designed, 2 bad input (nothing to design, no step that leaves a valid\n"
            "mechanism).\n",
            run_design)
