/*
 * Shared plumbing of the `linkage` command: the subcommand registry, option parsing,
 * error reporting and file helpers.
 */
#include <errno.h>
#include <math.h>
#include <stdarg.h>
#include <stdlib.h>
#include <string.h>

#include "cli/cli.h"
#include "lk/io.h"

#define MAX_COMMANDS 32
const struct cli_command *cli_commands[MAX_COMMANDS];
int cli_n_commands;

void cli_register(const struct cli_command *cmd)
{
    if (cli_n_commands < MAX_COMMANDS)
        cli_commands[cli_n_commands++] = cmd;
}

int cli_fail(const char *cmd, const char *fmt, ...)
{
    va_list ap;
    fprintf(stderr, "linkage %s: ", cmd);
    va_start(ap, fmt);
    vfprintf(stderr, fmt, ap);
    va_end(ap);
    fputc('\n', stderr);
    return CLI_BADINPUT;
}

int cli_fail_err(const char *cmd, const char *file, const struct lk_error *err)
{
    const char *path = err->path[0] ? err->path : NULL;
    fprintf(stderr, "linkage %s: %s%s%s%s%s\n", cmd, file ? file : "", file ? ": " : "",
            path ? path : "", path ? ": " : "", err->text[0] ? err->text : lk_strerror(err->code));
    return err->code == LK_ENOMEM ? CLI_INTERNAL : CLI_BADINPUT;
}

int cli_wants_help(int argc, char **argv)
{
    for (int i = 1; i < argc; i++)
        if (strcmp(argv[i], "--help") == 0 || strcmp(argv[i], "-h") == 0)
            return 1;
    return 0;
}

const char *cli_opt_value(int argc, char **argv, int *i, const char *name, int *missing)
{
    const char *arg = argv[*i];
    size_t n = strlen(name);
    if (strncmp(arg, name, n) != 0)
        return NULL;
    if (arg[n] == '=')
        return arg + n + 1;
    if (arg[n] != '\0')
        return NULL;
    if (*i + 1 >= argc) {
        *missing = 1;
        return NULL;
    }
    return argv[++*i];
}

int cli_parse_int(const char *s, long lo, long hi, long *out)
{
    char *end;
    errno = 0;
    long v = strtol(s, &end, 10);
    if (errno || end == s || *end || v < lo || v > hi)
        return -1;
    *out = v;
    return 0;
}

int cli_parse_double(const char *s, double *out)
{
    char *end;
    errno = 0;
    double v = strtod(s, &end);
    if (errno || end == s || *end || !isfinite(v))
        return -1;
    *out = v;
    return 0;
}

int cli_parse_pair(const char *s, double out[2])
{
    char buf[128];
    const char *comma = strchr(s, ',');
    if (!comma || (size_t)(comma - s) >= sizeof buf)
        return -1;
    memcpy(buf, s, (size_t)(comma - s));
    buf[comma - s] = '\0';
    return cli_parse_double(buf, &out[0]) || cli_parse_double(comma + 1, &out[1]) ? -1 : 0;
}

int cli_read_assembly(const char *cmd, const char *path, struct lk_assembly *a)
{
    struct lk_error err;
    if (lk_io_read_assembly_file(path, a, &err) != 0)
        return cli_fail_err(cmd, path, &err);
    return 0;
}

int cli_write_text(const char *cmd, const char *path, const char *text)
{
    if (!path || strcmp(path, "-") == 0) {
        if (fputs(text, stdout) == EOF || fflush(stdout) != 0) {
            fprintf(stderr, "linkage %s: cannot write to standard output\n", cmd);
            return CLI_INTERNAL;
        }
        return 0;
    }
    int rc = lk_io_write_file(path, text, strlen(text));
    if (rc) {
        fprintf(stderr, "linkage %s: cannot write %s: %s\n", cmd, path, strerror(-rc));
        return CLI_INTERNAL;
    }
    return 0;
}
