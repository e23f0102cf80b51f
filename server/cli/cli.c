/*
 * Shared plumbing of the `linkage` command: the subcommand registry, option parsing
 * (over include/lk/opts.h), error reporting and file helpers.
 */
#include <stdarg.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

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

int cli_parse(const char *cmd, struct lk_opt *opts, int argc, char **argv, int *rc)
{
    char prog[64];
    snprintf(prog, sizeof prog, "linkage %s", cmd);
    struct lk_opts spec = {.prog = prog, .opts = opts};
    for (int i = 0; i < cli_n_commands; i++)
        if (strcmp(cli_commands[i]->name, cmd) == 0) {
            spec.usage = cli_commands[i]->usage;
            spec.tail = cli_commands[i]->tail;
        }
    int r = lk_opts_env(&spec);
    switch (r != LK_OPTS_OK ? r : lk_opts_parse(&spec, argc, argv)) {
    case LK_OPTS_OK:
        return 0;
    case LK_OPTS_HELP:
        *rc = CLI_OK;
        return 1;
    default:
        *rc = CLI_BADINPUT;
        return 1;
    }
}

int cli_parse_read(const char *cmd, struct lk_opt *opts, int argc, char **argv,
                   struct lk_assembly *a, int *rc)
{
    if (cli_parse(cmd, opts, argc, argv, rc))
        return 1;
    const struct lk_opt *file = opts;
    while (file->name && file->kind != LK_OPT_ARG)
        file++;
    *rc = cli_read_assembly(cmd, *(const char **)file->dest, a);
    return *rc != 0;
}

double cli_seconds(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return ts.tv_sec + 1e-9 * ts.tv_nsec;
}

int cli_read_assembly(const char *cmd, const char *path, struct lk_assembly *a)
{
    struct lk_error err;
    if (lk_io_read_assembly_file(path, a, &err) != 0)
        return cli_fail_err(cmd, path, &err);
    return 0;
}

int cli_to_stdout(const char *path)
{
    return !path || strcmp(path, "-") == 0 || strcmp(path, "/dev/stdout") == 0;
}

int cli_write(const char *cmd, const char *path, const void *data, size_t len)
{
    if (!path)
        path = "-";
    int rc = lk_io_write_file(path, data, len);
    if (rc == 0)
        return 0;
    if (cli_to_stdout(path))
        return cli_fail(cmd, "cannot write to standard output: %s", strerror(-rc));
    return cli_fail(cmd, "cannot write %s: %s", path, strerror(-rc));
}

int cli_write_text(const char *cmd, const char *path, const char *text)
{
    return cli_write(cmd, path, text, strlen(text));
}

static char *dump(json_t *o, int precision)
{
    return o ? json_dumps(o, JSON_COMPACT | JSON_PRESERVE_ORDER |
                                 JSON_REAL_PRECISION(precision))
             : NULL;
}

int cli_write_json(const char *cmd, const char *path, json_t *doc, int precision)
{
    char *text = dump(doc, precision);
    json_decref(doc);
    size_t n = text ? strlen(text) : 0;
    char *line = text ? realloc(text, n + 2) : NULL;
    if (!line) {
        free(text);
        fprintf(stderr, "linkage %s: out of memory\n", cmd);
        return CLI_INTERNAL;
    }
    memcpy(line + n, "\n", 2);
    int rc = cli_write(cmd, path, line, n + 1);
    free(line);
    return rc;
}

int cli_write_assembly(const char *cmd, const char *path, const struct lk_assembly *a)
{
    char *text = lk_io_write_assembly(a);
    if (!text) {
        fprintf(stderr, "linkage %s: out of memory\n", cmd);
        return CLI_INTERNAL;
    }
    int rc = cli_write_text(cmd, path, text);
    free(text);
    return rc;
}

void cli_print_json(FILE *to, json_t *o, int precision)
{
    char *text = dump(o, precision);
    if (text)
        fprintf(to, "%s\n", text);
    free(text);
    json_decref(o);
}
