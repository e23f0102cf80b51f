/*
 * `linkage`: the Linkage Studio core on the command line, for scripts and batch
 * schedulers. Each subcommand lives in its own cmd_*.c and registers itself.
 */
#include <stdlib.h>
#include <string.h>

#include "cli/cli.h"
#include "lk/io.h"

extern const struct cli_command *cli_commands[];
extern int cli_n_commands;

/* OpenBLAS must not start threads of its own: callers parallelise above it. */
void openblas_set_num_threads(int n);

static int by_name(const void *a, const void *b)
{
    return strcmp((*(const struct cli_command *const *)a)->name,
                  (*(const struct cli_command *const *)b)->name);
}

static void usage(FILE *out)
{
    fprintf(out, "usage: linkage COMMAND [OPTIONS]\n\n"
                 "Design linkage-based mechanical characters (PAPER.md, FORMAT.md).\n\n"
                 "Commands:\n");
    for (int i = 0; i < cli_n_commands; i++)
        fprintf(out, "  %-12s %s\n", cli_commands[i]->name, cli_commands[i]->summary);
    fprintf(out, "\n`linkage COMMAND --help` describes a command's options.\n"
                 "Exit codes: 0 ok (check: valid), 1 ran but invalid, 2 bad input or usage,\n"
                 "3 internal error.\n");
}

int main(int argc, char **argv)
{
    openblas_set_num_threads(1);
    lk_io_track_json(); /* documents jansson could not build whole are refused */
    qsort(cli_commands, (size_t)cli_n_commands, sizeof *cli_commands, by_name);
    if (argc < 2) {
        usage(stderr);
        return CLI_BADINPUT;
    }
    if (strcmp(argv[1], "--help") == 0 || strcmp(argv[1], "-h") == 0 ||
        strcmp(argv[1], "help") == 0) {
        usage(stdout);
        return 0;
    }
    for (int i = 0; i < cli_n_commands; i++) {
        const struct cli_command *c = cli_commands[i];
        if (strcmp(argv[1], c->name) == 0)
            return c->run(argc - 1, argv + 1); /* --help too: cli_parse() */
    }
    fprintf(stderr, "linkage: unknown command '%s' (see linkage --help)\n", argv[1]);
    return CLI_BADINPUT;
}
