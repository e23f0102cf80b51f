/*
 * Command-line options from a table over getopt_long (include/lk/opts.h): parsing,
 * checking each value against its declaration, the messages, suggestions for near
 * misses, environment variables and the options part of --help.
 */
#include <assert.h>
#include <errno.h>
#include <getopt.h>
#include <math.h>
#include <stdarg.h>
#include <stdlib.h>
#include <string.h>

#include "lk/opts.h"

#define MAX_OPTS  64
#define HELP_COLS 82 /* the width of the help text (as the descriptions) */
#define HELP_PAD  24 /* widest left column before the help moves to its own line */

/* ---------------------------------------------------------------- values */

int lk_opts_long(const char *s, long lo, long hi, long *out)
{
    char *end;
    errno = 0;
    long v = strtol(s, &end, 10);
    if (errno || end == s || *end || v < lo || v > hi)
        return -1;
    *out = v;
    return 0;
}

int lk_opts_double(const char *s, double *out)
{
    char *end;
    errno = 0;
    double v = strtod(s, &end);
    if (errno || end == s || *end || !isfinite(v))
        return -1;
    *out = v;
    return 0;
}

int lk_opts_pair(const char *s, const char *seps, double out[2])
{
    char buf[128];
    size_t k = strcspn(s, seps);
    if (!s[k] || k >= sizeof buf)
        return -1;
    memcpy(buf, s, k);
    buf[k] = '\0';
    return lk_opts_double(buf, &out[0]) || lk_opts_double(s + k + 1, &out[1]) ? -1 : 0;
}

int lk_opts_fail(const struct lk_opts *spec, const char *fmt, ...)
{
    va_list ap;
    fprintf(stderr, "%s: ", spec->prog);
    va_start(ap, fmt);
    vfprintf(stderr, fmt, ap);
    va_end(ap);
    fputc('\n', stderr);
    return LK_OPTS_USAGE;
}

static int takes_value(const struct lk_opt *o)
{
    return o->kind != LK_OPT_FLAG && o->kind != LK_OPT_ARG;
}

/* What option `o` takes, for "--x takes WHAT, got 'v'", into `buf`. */
static const char *what(const struct lk_opt *o, char *buf, size_t n)
{
    if (o->what)
        return o->what;
    switch (o->kind) {
    case LK_OPT_INT:
        snprintf(buf, n, "an integer from %ld to %ld", o->lo, o->hi);
        return buf;
    case LK_OPT_DOUBLE:
        if (o->min < o->max) {
            snprintf(buf, n, "a number from %g to %g", o->min, o->max);
            return buf;
        }
        return "a number";
    case LK_OPT_POSITIVE:
        return "a positive number";
    case LK_OPT_NONNEG:
        return "a number >= 0";
    case LK_OPT_NONZERO:
        return "a non-zero number";
    case LK_OPT_PAIR:
        snprintf(buf, n, "%s (two numbers)", o->arg ? o->arg : "U,V");
        return buf;
    case LK_OPT_CHOICE: {
        size_t k = 0;
        buf[0] = '\0';
        for (int i = 0; o->choices[i] && k < n; i++)
            k += (size_t)snprintf(buf + k, n - k, "%s%s",
                                  i == 0              ? ""
                                  : o->choices[i + 1] ? ", "
                                                      : " or ",
                                  o->choices[i]);
        return buf;
    }
    case LK_OPT_STRING:
        return "a non-empty value";
    default:
        return o->arg ? o->arg : "a valid value";
    }
}

/* Store value `v` of option `o`, called `label` in messages (option or variable). */
static int apply(const struct lk_opts *spec, struct lk_opt *o, const char *v,
                 const char *label)
{
    o->given++;
    if ((o->flags & LK_OPT_REPEAT) && o->limit && o->given > o->limit)
        return lk_opts_fail(spec, "at most %d %s options", o->limit, label);
    double x = 0;
    int bad = 0;
    switch (o->kind) {
    case LK_OPT_FLAG:
        *(int *)o->dest = 1;
        return LK_OPTS_OK;
    case LK_OPT_STRING:
    case LK_OPT_ARG:
        bad = (o->flags & LK_OPT_NONEMPTY) && !*v;
        if (!bad)
            *(const char **)o->dest = v;
        break;
    case LK_OPT_INT:
        bad = lk_opts_long(v, o->lo, o->hi, (long *)o->dest) != 0;
        break;
    case LK_OPT_DOUBLE:
    case LK_OPT_POSITIVE:
    case LK_OPT_NONNEG:
    case LK_OPT_NONZERO:
        bad = lk_opts_double(v, &x) != 0 ||
              (o->kind == LK_OPT_DOUBLE && o->min < o->max &&
               !(x >= o->min && x <= o->max)) ||
              (o->kind == LK_OPT_POSITIVE && !(x > 0)) ||
              (o->kind == LK_OPT_NONNEG && !(x >= 0)) ||
              (o->kind == LK_OPT_NONZERO && x == 0);
        if (!bad)
            *(double *)o->dest = x;
        break;
    case LK_OPT_PAIR:
        bad = lk_opts_pair(v, ",", (double *)o->dest) != 0;
        break;
    case LK_OPT_CHOICE:
        bad = 1;
        for (int i = 0; bad && o->choices[i]; i++)
            if (strcmp(v, o->choices[i]) == 0) {
                *(int *)o->dest = i;
                bad = 0;
            }
        break;
    case LK_OPT_CUSTOM:
        bad = o->parse(v, o->dest) != 0;
        break;
    }
    if (bad) {
        char buf[256];
        return lk_opts_fail(spec, "%s takes %s, got '%s'", label,
                            what(o, buf, sizeof buf), v);
    }
    return LK_OPTS_OK;
}

/* ---------------------------------------------------------------- near misses */

/* Edit distance of a and b with adjacent transpositions (optimal string alignment). */
static size_t distance(const char *a, const char *b)
{
    size_t n = strlen(a), m = strlen(b);
    if (n > 63 || m > 63)
        return (size_t)-1;
    size_t d[64][64];
    for (size_t i = 0; i <= n; i++)
        d[i][0] = i;
    for (size_t j = 0; j <= m; j++)
        d[0][j] = j;
    for (size_t i = 1; i <= n; i++)
        for (size_t j = 1; j <= m; j++) {
            size_t best = d[i - 1][j - 1] + (a[i - 1] != b[j - 1]);
            if (d[i - 1][j] + 1 < best)
                best = d[i - 1][j] + 1;
            if (d[i][j - 1] + 1 < best)
                best = d[i][j - 1] + 1;
            if (i > 1 && j > 1 && a[i - 1] == b[j - 2] && a[i - 2] == b[j - 1] &&
                d[i - 2][j - 2] + 1 < best)
                best = d[i - 2][j - 2] + 1;
            d[i][j] = best;
        }
    return d[n][m];
}

/* The option `given` (without its "=value") probably meant, or NULL. */
static const char *suggest(const struct lk_opts *spec, const char *given)
{
    char g[64];
    const char *s = given + strspn(given, "-");
    snprintf(g, sizeof g, "%.*s", (int)strcspn(s, "="), s);
    const char *best = NULL, *prefixed = NULL;
    size_t best_d = (size_t)-1;
    int n_prefixed = 0;
    for (const struct lk_opt *o = spec->opts; o->name; o++) {
        if (o->kind == LK_OPT_ARG)
            continue;
        const char *name = o->name + strspn(o->name, "-");
        size_t d = distance(g, name);
        if (d < best_d) {
            best_d = d;
            best = o->name;
        }
        if (*g && strncmp(name, g, strlen(g)) == 0) {
            prefixed = o->name;
            n_prefixed++;
        }
    }
    if (best && best_d <= 2 && 3 * best_d <= strlen(best + strspn(best, "-")))
        return best;
    return n_prefixed == 1 ? prefixed : NULL;
}

static int unknown(const struct lk_opts *spec, const char *given)
{
    const char *hint = suggest(spec, given);
    return lk_opts_fail(spec, "unknown option '%.*s'%s%s%s (see %s --help)",
                        (int)strcspn(given, "="), given, hint ? "; did you mean '" : "",
                        hint ? hint : "", hint ? "'?" : "", spec->prog);
}

/* ---------------------------------------------------------------- parsing */

/* The element of argv that option `o`, just returned by getopt_long, was read from. */
static const char *option_text(const struct lk_opt *o, char **argv)
{
    const char *last = argv[optind - 1];
    if (takes_value(o) && optarg == last && optind >= 2)
        return argv[optind - 2]; /* "--name value" */
    return last;                 /* "--name", "--name=value" */
}

static int positional(struct lk_opts *spec, const char *v, int *next)
{
    struct lk_opt *args[MAX_OPTS];
    int n = 0;
    for (struct lk_opt *o = spec->opts; o->name; o++)
        if (o->kind == LK_OPT_ARG)
            args[n++] = o;
    if (*next < n) {
        struct lk_opt *o = args[(*next)++];
        return apply(spec, o, v, o->name);
    }
    if (n == 0)
        return lk_opts_fail(spec, "unexpected argument '%s' (see %s --help)", v,
                            spec->prog);
    if (n == 1)
        return lk_opts_fail(spec, "one %s only, got '%s' too", args[0]->name, v);
    return lk_opts_fail(spec, "unexpected argument '%s'", v);
}

int lk_opts_parse(struct lk_opts *spec, int argc, char **argv)
{
    for (int i = 1; i < argc && strcmp(argv[i], "--") != 0; i++)
        if (strcmp(argv[i], "--help") == 0 || strcmp(argv[i], "-h") == 0) {
            lk_opts_help(spec, stdout);
            return LK_OPTS_HELP;
        }
    /* Options come back in order ('-'), positional arguments as 1; errors are ours
     * (':'). Long options are told apart by val = 256 + their index in the table. */
    struct option longs[MAX_OPTS + 1];
    char shorts[2 * MAX_OPTS + 3] = "-:";
    int n_long = 0, n_short = 2, n = 0;
    for (struct lk_opt *o = spec->opts; o->name; o++, n++) {
        assert(n < MAX_OPTS);
        if (o->kind == LK_OPT_ARG)
            continue;
        if (o->name[1] == '-') {
            longs[n_long++] = (struct option){
                o->name + 2, takes_value(o) ? required_argument : no_argument, NULL,
                256 + n};
        } else {
            shorts[n_short++] = o->name[1];
            if (takes_value(o))
                shorts[n_short++] = ':';
        }
    }
    longs[n_long] = (struct option){0};
    shorts[n_short] = '\0';

    int next_arg = 0, rc = LK_OPTS_OK, c, index, at;
    optind = 0; /* glibc: start afresh */
    opterr = 0;
    while (rc == LK_OPTS_OK && (at = optind ? optind : 1) &&
           (c = getopt_long(argc, argv, shorts, longs, &index)) != -1) {
        struct lk_opt *o = NULL;
        if (c >= 256) {
            o = &spec->opts[c - 256];
        } else if (c != 1 && c != '?' && c != ':') {
            for (struct lk_opt *p = spec->opts; p->name && !o; p++)
                if (p->kind != LK_OPT_ARG && p->name[1] == c && !p->name[2])
                    o = p;
        }
        if (c == 1) {
            rc = positional(spec, optarg, &next_arg);
        } else if (c == ':') {
            const struct lk_opt *m = optopt >= 256 ? &spec->opts[optopt - 256] : NULL;
            rc = m ? lk_opts_fail(spec, "%s needs a value", m->name)
                   : lk_opts_fail(spec, "-%c needs a value", optopt);
        } else if (c == '?') {
            if (optopt >= 256)
                rc = lk_opts_fail(spec, "%s takes no value",
                                  spec->opts[optopt - 256].name);
            else if (optopt) /* a letter of "-xyz": name the whole word */
                rc = unknown(spec, optind == at ? argv[at] : argv[optind - 1]);
            else
                rc = unknown(spec, argv[optind - 1]);
        } else if (!o) {
            rc = lk_opts_fail(spec, "cannot parse its options"); /* not reached */
        } else {
            /* getopt_long takes abbreviations ("--sample" for "--samples"): refused. */
            const char *text = option_text(o, argv);
            if (strncmp(text, o->name, strlen(o->name)) != 0 ||
                (text[strlen(o->name)] && text[strlen(o->name)] != '=' &&
                 o->name[1] == '-'))
                rc = unknown(spec, text);
            else
                rc = apply(spec, o, o->kind == LK_OPT_FLAG ? "" : optarg, o->name);
        }
    }
    for (int i = optind; rc == LK_OPTS_OK && i < argc; i++) /* after "--" */
        rc = positional(spec, argv[i], &next_arg);
    optind = 0;
    for (const struct lk_opt *o = spec->opts; rc == LK_OPTS_OK && o->name; o++)
        if ((o->flags & LK_OPT_REQUIRED) && !o->given)
            rc = o->help
                     ? lk_opts_fail(spec, "missing %s%s%s: %s", o->name,
                                    o->arg ? " " : "", o->arg ? o->arg : "", o->help)
                     : lk_opts_fail(spec, "missing %s%s%s (see %s --help)", o->name,
                                    o->arg ? " " : "", o->arg ? o->arg : "", spec->prog);
    return rc;
}

int lk_opts_env(struct lk_opts *spec)
{
    for (struct lk_opt *o = spec->opts; o->name; o++) {
        const char *v = o->env ? getenv(o->env) : NULL;
        if (v && apply(spec, o, v, o->env) != LK_OPTS_OK)
            return LK_OPTS_USAGE;
    }
    return LK_OPTS_OK;
}

int lk_opts_given(const struct lk_opt *opts, const char *name)
{
    for (const struct lk_opt *o = opts; o->name; o++)
        if (strcmp(o->name, name) == 0)
            return o->given;
    return 0;
}

/* ---------------------------------------------------------------- help */

/* Print `text` wrapped to HELP_COLS, each line from column `col` (the cursor's). */
static void wrap(FILE *out, const char *text, int col)
{
    int at = col, first = 1; /* first: no word on this line yet */
    for (const char *p = text; *p;) {
        if (*p == ' ') {
            p++;
            continue;
        }
        if (*p == '\n') {
            fprintf(out, "\n%*s", col, "");
            at = col;
            first = 1;
            p++;
            continue;
        }
        int word = (int)strcspn(p, " \n");
        if (!first && at + 1 + word > HELP_COLS) {
            fprintf(out, "\n%*s", col, "");
            at = col;
            first = 1;
        }
        if (!first) {
            fputc(' ', out);
            at++;
        }
        fprintf(out, "%.*s", word, p);
        at += word;
        first = 0;
        p += word;
    }
    fputc('\n', out);
}

/* `help` naming the variable `env` (may be NULL) in its last parenthesis, "(ENV, default
 * 8080)", or in one of its own, "(ENV)". */
static void with_env(char *buf, size_t n, const char *help, const char *env)
{
    size_t len = strlen(help), open = len;
    if (env && len > 0 && help[len - 1] == ')') {
        int depth = 0;
        for (size_t i = len; i-- > 0;) {
            depth += help[i] == ')' ? 1 : help[i] == '(' ? -1 : 0;
            if (depth == 0) {
                open = i;
                break;
            }
        }
    }
    if (!env)
        snprintf(buf, n, "%s", help);
    else if (open < len && help[open] == '(')
        snprintf(buf, n, "%.*s%s, %s", (int)open + 1, help, env, help + open + 1);
    else
        snprintf(buf, n, "%s (%s)", help, env);
}

void lk_opts_help(const struct lk_opts *spec, FILE *out)
{
    if (spec->usage)
        fputs(spec->usage, out);
    int col = 0;
    for (const struct lk_opt *o = spec->opts; o->name; o++) {
        int w = 2 + (int)strlen(o->name) + (o->arg ? 1 + (int)strlen(o->arg) : 0) + 2;
        if (o->help && w > col && w <= HELP_PAD)
            col = w;
    }
    if (col == 0)
        col = HELP_PAD;
    for (const struct lk_opt *o = spec->opts; o->name; o++) {
        if (!o->help)
            continue;
        int at =
            fprintf(out, "  %s%s%s", o->name, o->arg ? " " : "", o->arg ? o->arg : "");
        if (at + 1 > col) {
            fprintf(out, "\n%*s", col, "");
        } else {
            fprintf(out, "%*s", col - at, "");
        }
        char text[1024];
        with_env(text, sizeof text, o->help, o->env);
        wrap(out, text, col);
    }
    if (spec->tail)
        fprintf(out, "\n%s", spec->tail);
}
