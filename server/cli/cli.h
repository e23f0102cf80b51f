/*
 * The `linkage` command: one file per subcommand (cmd_*.c), each registering itself
 * with CLI_COMMAND(); main.c dispatches. Exit codes, for every subcommand:
 * 0 success (for check: valid), 1 ran but the result is invalid, 2 bad input or usage
 * (message on stderr), 3 internal error.
 */
#ifndef LK_CLI_H
#define LK_CLI_H

#include <jansson.h>
#include <stdio.h>

#include "lk/assembly.h"
#include "lk/err.h"
#include "lk/opts.h"

enum { CLI_OK = 0, CLI_INVALID = 1, CLI_BADINPUT = 2, CLI_INTERNAL = 3 };

struct cli_command {
    const char *name;
    const char *summary;
    const char *usage; /* --help before the options: synopsis, description */
    const char *tail;  /* and after them (exit codes), or NULL */
    int (*run)(int argc, char **argv);
};

void cli_register(const struct cli_command *cmd);

#define CLI_COMMAND(ident, ...)                                                         \
    static const struct cli_command cli_cmd_##ident = {__VA_ARGS__};                    \
    __attribute__((constructor)) static void cli_reg_##ident(void)                      \
    {                                                                                   \
        cli_register(&cli_cmd_##ident);                                                 \
    }

/* Print "linkage NAME: <message>" to stderr (printf-style) and return CLI_BADINPUT. */
int cli_fail(const char *cmd, const char *fmt, ...) __attribute__((format(printf, 2, 3)));
/* Report a failed core/io call: "linkage NAME: FILE: path: text"; returns CLI_BADINPUT. */
int cli_fail_err(const char *cmd, const char *file, const struct lk_error *err);

/*
 * Parse argv (argv[0] is the command's name) against the option table `opts` of command
 * `cmd` (include/lk/opts.h; ended by LK_OPT_END). Returns 0 to go on, or 1 when the command
 * is done, with *rc its exit code: 0 after printing --help (the command's usage, the
 * options from the table, its tail), 2 after a message on stderr.
 */
int cli_parse(const char *cmd, struct lk_opt *opts, int argc, char **argv, int *rc);
/* cli_parse(), then cli_read_assembly() of the first positional argument of `opts` into
 * *a (the caller releases it when this returns 0). */
int cli_parse_read(const char *cmd, struct lk_opt *opts, int argc, char **argv,
                   struct lk_assembly *a, int *rc);

/* Options that several commands take, declared once. */
#define CLI_OPT_OUT(dest, text) {"-o", "OUT", LK_OPT_STRING, dest, .help = text}
#define CLI_OPT_OUT_NEEDED(dest, text)                                                  \
    {"-o", "OUT", LK_OPT_STRING, dest, .flags = LK_OPT_REQUIRED, .help = text}
#define CLI_OPT_SEED(dest, text)                                                        \
    {"--seed", "S", LK_OPT_INT, dest, .lo = 0, .hi = 0x7fffffffL,                      \
     .what = "a non-negative integer", .help = text}
#define CLI_OPT_THREADS(dest, text)                                                     \
    {"--threads", "T", LK_OPT_INT, dest, .lo = 1, .hi = 64, .help = text}
#define CLI_OPT_SAMPLES(dest, text)                                                     \
    {"--samples", "N", LK_OPT_INT, dest, .lo = 8, .hi = LK_MAX_SAMPLES, .help = text}

/* Seconds on the monotonic clock, for the timings the commands report. */
double cli_seconds(void);

/* Read an assembly file, reporting errors as cli_fail_err() does. 0 or CLI_BADINPUT. */
int cli_read_assembly(const char *cmd, const char *path, struct lk_assembly *a);
/*
 * Write `len` bytes (cli_write) or a string (cli_write_text) to `path` with
 * lk_io_write_file() ("-" or NULL: standard output). 0, or CLI_BADINPUT after
 * "linkage NAME: cannot write PATH: reason".
 */
int cli_write(const char *cmd, const char *path, const void *data, size_t len);
int cli_write_text(const char *cmd, const char *path, const char *text);
/* Write the JSON document `doc` (stolen; NULL: out of memory, exit 3) compactly with
 * `precision` digits and a final newline, as cli_write() does. */
int cli_write_json(const char *cmd, const char *path, json_t *doc, int precision);
/* Write the linkage-assembly document of `a` as cli_write() does (3: out of memory). */
int cli_write_assembly(const char *cmd, const char *path, const struct lk_assembly *a);
/* Print `o` (stolen) as one compact JSON line with `precision` digits on `to`. */
void cli_print_json(FILE *to, json_t *o, int precision);
/* True when output `path` is standard output ("-", /dev/stdout or NULL): a command's
 * summary line then goes to stderr. */
int cli_to_stdout(const char *path);

#endif
