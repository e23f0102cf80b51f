/*
 * Command-line options from a table, shared by the `linkage` subcommands and the
 * `linkaged` daemon: each option is declared once, with its name, the kind and range of
 * its value, where the value goes and its help line. lk_opts_parse() reads argv with
 * getopt_long, checks every value against its declaration and reports the first problem
 * in one line on stderr ("linkage candidates: --count takes an integer from 1 to 1000,
 * got 'x'"); lk_opts_help() prints the options part of --help from the same table.
 *
 * Long options must be spelled out (getopt_long's abbreviations are refused, with a
 * suggestion: "unknown option '--cuont'; did you mean '--count'?"). "--name V" and
 * "--name=V" are the same; "--" ends the options. A value is taken as given, even when it
 * starts with '-' ("--speed -1").
 *
 * Not thread-safe: getopt_long keeps its state in globals. Call from the main thread,
 * before starting others.
 */
#ifndef LK_OPTS_H
#define LK_OPTS_H

#include <stdio.h>

enum lk_opt_kind {
    LK_OPT_FLAG,     /* no value; sets *(int *)dest to 1 */
    LK_OPT_STRING,   /* *(const char **)dest = the value (borrowed from argv/environ) */
    LK_OPT_INT,      /* *(long *)dest, an integer from .lo to .hi */
    LK_OPT_DOUBLE,   /* *(double *)dest, finite; from .min to .max when .min < .max */
    LK_OPT_POSITIVE, /* *(double *)dest > 0 */
    LK_OPT_NONNEG,   /* *(double *)dest >= 0 */
    LK_OPT_NONZERO,  /* *(double *)dest != 0 */
    LK_OPT_PAIR,     /* "U,V": two finite numbers into (double *)dest [2] */
    LK_OPT_CHOICE,   /* *(int *)dest = index of the value in .choices */
    LK_OPT_CUSTOM,   /* .parse(value, dest) returns 0, or -1 when the value is bad */
    LK_OPT_ARG,      /* a positional argument, in table order; *(const char **)dest */
};

enum lk_opt_flags {
    LK_OPT_REPEAT = 1 << 0,   /* up to .limit times; without it, the last one wins */
    LK_OPT_NONEMPTY = 1 << 1, /* LK_OPT_STRING: refuse "" */
    LK_OPT_REQUIRED = 1 << 2, /* "missing NAME ARG: HELP" when not given */
};

/*
 * One option. The first four members are usually given in order, the rest by name:
 *
 *     {"--count", "K", LK_OPT_INT, &count, .lo = 1, .hi = 1000,
 *      .help = "keep the best K candidates (default 6)"},
 *
 * `name` is "--long" or "-x" (one letter); for LK_OPT_ARG it names the argument in
 * messages ("FILE"). `arg` names the value in --help ("K"; NULL for flags). A bad value
 * is reported as "NAME takes WHAT, got 'VALUE'", WHAT being `what` or, when NULL, made
 * from the kind and range ("an integer from 1 to 1000", "svg, dxf or stl",
 * "U,V (two numbers)"). `env` names an environment variable that lk_opts_env() reads;
 * --help shows it in the help line's closing parenthesis ("(LINKAGED_PORT, default
 * 8080)"), or in one of its own. `help` is the --help line (wrapped to fit; NULL: not
 * listed). `given` counts how often
 * the option was given, for the caller to test (lk_opts_given()).
 */
struct lk_opt {
    const char *name;
    const char *arg;
    enum lk_opt_kind kind;
    void *dest;
    long lo, hi;                 /* LK_OPT_INT */
    double min, max;             /* LK_OPT_DOUBLE */
    const char *const *choices;  /* LK_OPT_CHOICE, NULL-terminated */
    int (*parse)(const char *value, void *dest); /* LK_OPT_CUSTOM */
    int flags;                   /* enum lk_opt_flags */
    int limit;                   /* LK_OPT_REPEAT: at most this many (0: no limit) */
    const char *what;
    const char *env;
    const char *help;
    int given;
};

/* A positional argument (optional, or required), and the end of a table. */
#define LK_OPT_ARGUMENT(n, d) {.name = (n), .kind = LK_OPT_ARG, .dest = (d)}
#define LK_OPT_NEEDED(n, d)                                                             \
    {.name = (n), .kind = LK_OPT_ARG, .dest = (d), .flags = LK_OPT_REQUIRED}
#define LK_OPT_END            {.name = NULL}

/*
 * A program's options. `prog` starts every message ("linkage candidates", "linkaged").
 * `usage` and `tail` frame the options in --help (`tail` may be NULL). `opts` ends with
 * an entry whose name is NULL.
 */
struct lk_opts {
    const char *prog;
    const char *usage;
    const char *tail;
    struct lk_opt *opts;
};

enum { LK_OPTS_OK = 0, LK_OPTS_HELP = 1, LK_OPTS_USAGE = 2 };

/*
 * Parse argv[1..argc) into the destinations of `spec->opts`. Returns LK_OPTS_OK,
 * LK_OPTS_HELP after printing --help on stdout (when "--help" or "-h" is anywhere in
 * argv, before any other check), or LK_OPTS_USAGE after printing the problem on stderr:
 * an unknown option, a missing or bad value, a flag given a value, too many positional
 * arguments ("one FILE only, got 'x' too"), or, in table order, the first entry marked
 * LK_OPT_REQUIRED that was not given ("missing FILE (see linkage check --help)",
 * "missing --motor ID: the joint motor to replace").
 */
int lk_opts_parse(struct lk_opts *spec, int argc, char **argv);

/* Apply the environment variables of `spec->opts` (their `env`) as if given as options.
 * Returns LK_OPTS_OK or LK_OPTS_USAGE after a message naming the variable. */
int lk_opts_env(struct lk_opts *spec);

/* How often option `name` of the table `opts` was given (0 when not, or when there is
 * no such option). */
int lk_opts_given(const struct lk_opt *opts, const char *name);

/* Print `usage`, the options (name, value, help; wrapped to 90 columns) and `tail`. */
void lk_opts_help(const struct lk_opts *spec, FILE *out);

/* The number parsers the kinds use, for LK_OPT_CUSTOM parsers: 0, or -1 on garbage.
 * lk_opts_pair() splits `s` at the first of the characters `seps` ("," for "U,V"). */
int lk_opts_long(const char *s, long lo, long hi, long *out);
int lk_opts_double(const char *s, double *out);
int lk_opts_pair(const char *s, const char *seps, double out[2]);

/* Print "PROG: MESSAGE" on stderr (printf-style) and return LK_OPTS_USAGE. */
int lk_opts_fail(const struct lk_opts *spec, const char *fmt, ...)
    __attribute__((format(printf, 2, 3)));

#endif
