/*
 * The `linkage` command: one file per subcommand (cmd_*.c), each registering itself
 * with CLI_COMMAND(); main.c dispatches. Exit codes, for every subcommand:
 * 0 success (for check: valid), 1 ran but the result is invalid, 2 bad input or usage
 * (message on stderr), 3 internal error.
 */
#ifndef LK_CLI_H
#define LK_CLI_H

#include <stdio.h>

#include "lk/assembly.h"
#include "lk/err.h"

enum { CLI_OK = 0, CLI_INVALID = 1, CLI_BADINPUT = 2, CLI_INTERNAL = 3 };

struct cli_command {
    const char *name;
    const char *summary;
    const char *usage; /* full help text for `linkage NAME --help` */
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

/* True when argv[i] is "--help" or "-h" for any i. */
int cli_wants_help(int argc, char **argv);

/*
 * Option parsing helpers. cli_opt_value() returns the value of "--name V" or
 * "--name=V" at argv[*i] (advancing *i), or NULL when argv[*i] is not that option.
 * A missing value sets *missing. The number parsers return 0 or -1 on garbage.
 */
const char *cli_opt_value(int argc, char **argv, int *i, const char *name, int *missing);
int cli_parse_int(const char *s, long lo, long hi, long *out);
int cli_parse_double(const char *s, double *out);
/* Parse "U,V" into two doubles. */
int cli_parse_pair(const char *s, double out[2]);

/* Read an assembly file, reporting errors as cli_fail_err() does. 0 or CLI_BADINPUT. */
int cli_read_assembly(const char *cmd, const char *path, struct lk_assembly *a);
/* Write text to `path` ("-" for stdout). 0 or CLI_INTERNAL with a message. */
int cli_write_text(const char *cmd, const char *path, const char *text);

#endif
