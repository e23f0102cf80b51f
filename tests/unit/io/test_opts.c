/*
 * Tests of the option tables (server/io/opts.c): every kind's values and messages, the
 * refusal of abbreviations with a suggestion, positional arguments, repeats, variables
 * from the environment, and --help from the table.
 */
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "../test.h"
#include "lk/opts.h"

/* The destinations of the table below, reset by each parse(). */
static const char *file, *name;
static long count;
static double ratio, pos, nonneg, speed, uv[2];
static int flag, fmt;
static int links;
static const char *const FORMATS[] = {"svg", "dxf", "stl", NULL};

static int parse_link(const char *v, void *dest)
{
    (void)dest;
    if (!strchr(v, '='))
        return -1;
    links++;
    return 0;
}

static struct lk_opt table[] = {
    LK_OPT_ARGUMENT("FILE", &file),
    {"--count", "K", LK_OPT_INT, &count, .lo = 1, .hi = 1000, .help = "how many"},
    {"--ratio", "R", LK_OPT_DOUBLE, &ratio, .min = 0, .max = 100, .help = "a ratio"},
    {"--pos", "X", LK_OPT_POSITIVE, &pos, .help = NULL}, /* not listed in --help */
    {"--nonneg", "X", LK_OPT_NONNEG, &nonneg, .help = NULL},
    {"--speed", "S", LK_OPT_NONZERO, &speed, .what = "a non-zero ratio"},
    {"--at", "U,V", LK_OPT_PAIR, uv, .help = NULL},
    {"--format", "F", LK_OPT_CHOICE, &fmt, .choices = FORMATS},
    {"--link", "ID=T", LK_OPT_CUSTOM, NULL, .parse = parse_link, .flags = LK_OPT_REPEAT,
     .limit = 2, .what = "ID=T"},
    {"--name", "N", LK_OPT_STRING, &name, .flags = LK_OPT_NONEMPTY,
     .env = "LK_TEST_OPT_NAME", .help = "a name (default none)"},
    {"--list", NULL, LK_OPT_FLAG, &flag,
     .help = "a flag with a long help line that has to "
             "be wrapped onto a second line of the help"},
    {"-o", "OUT", LK_OPT_STRING, &name, .help = NULL},
    LK_OPT_END};

static struct lk_opts spec = {.prog = "prog cmd",
                              .usage = "usage: prog cmd FILE\n\n",
                              .tail = "Exit: 0.\n",
                              .opts = table};

static char *messages; /* what the last parse() printed on stderr */

/* Parse the NULL-terminated words after argv[0]; stderr goes to `messages`. */
static int parse(const char *first, ...)
{
    char *argv[32] = {(char *)"cmd"};
    int argc = 1;
    va_list ap;
    va_start(ap, first);
    for (const char *w = first; w && argc < 31; w = va_arg(ap, const char *))
        argv[argc++] = (char *)w;
    va_end(ap);
    argv[argc] = NULL;
    file = name = NULL;
    count = fmt = flag = links = 0;
    ratio = pos = nonneg = speed = uv[0] = uv[1] = 0;
    for (struct lk_opt *o = table; o->name; o++)
        o->given = 0;
    free(messages);
    size_t n;
    FILE *saved = stderr, *mem = open_memstream(&messages, &n);
    stderr = mem;
    int rc = lk_opts_parse(&spec, argc, argv);
    stderr = saved;
    fclose(mem);
    return rc;
}

TEST(opts_values_of_every_kind)
{
    ASSERT_EQ(parse("in.json", "--count", "7", "--ratio=2.5", "--pos", "1e-3", "--nonneg",
                    "0", "--speed", "-1", "--at", "1.5,-2", "--format", "stl", "--link",
                    "a=1", "--link", "b=2", "--list", "-o", "-", NULL),
              LK_OPTS_OK);
    ASSERT_STR_EQ(file, "in.json");
    ASSERT_EQ(count, 7);
    ASSERT_NEAR(ratio, 2.5, 0);
    ASSERT_NEAR(pos, 1e-3, 0);
    ASSERT_NEAR(speed, -1, 0);
    ASSERT_NEAR(uv[0], 1.5, 0);
    ASSERT_NEAR(uv[1], -2, 0);
    ASSERT_EQ(fmt, 2);
    ASSERT_EQ(links, 2);
    ASSERT_EQ(flag, 1);
    ASSERT_STR_EQ(name, "-");
    ASSERT_EQ(lk_opts_given(table, "--link"), 2);
    ASSERT_EQ(lk_opts_given(table, "--pos"), 1);
    ASSERT_EQ(lk_opts_given(table, "--nonneg"), 1);
    ASSERT_EQ(lk_opts_given(table, "--name"), 0);
    ASSERT_EQ(lk_opts_given(table, "--nope"), 0);
    ASSERT_STR_EQ(messages, "");
    /* Options after the argument, "-oX", and "--" before an argument like an option. */
    ASSERT_EQ(parse("--count", "3", "-oX", "--", "-in.json", NULL), LK_OPTS_OK);
    ASSERT_STR_EQ(file, "-in.json");
    ASSERT_STR_EQ(name, "X");
    ASSERT_EQ(count, 3);
    return 0;
}

TEST(opts_bad_values_say_what_the_option_takes)
{
    static const char *const cases[][3] = {
        {"--count", "x", "prog cmd: --count takes an integer from 1 to 1000, got 'x'\n"},
        {"--count", "1001",
         "prog cmd: --count takes an integer from 1 to 1000, got '1001'\n"},
        {"--count", "", "prog cmd: --count takes an integer from 1 to 1000, got ''\n"},
        {"--ratio", "101", "prog cmd: --ratio takes a number from 0 to 100, got '101'\n"},
        {"--ratio", "nan", "prog cmd: --ratio takes a number from 0 to 100, got 'nan'\n"},
        {"--pos", "0", "prog cmd: --pos takes a positive number, got '0'\n"},
        {"--nonneg", "-1", "prog cmd: --nonneg takes a number >= 0, got '-1'\n"},
        {"--speed", "0", "prog cmd: --speed takes a non-zero ratio, got '0'\n"},
        {"--at", "1", "prog cmd: --at takes U,V (two numbers), got '1'\n"},
        {"--at", "1,y", "prog cmd: --at takes U,V (two numbers), got '1,y'\n"},
        {"--format", "pdf", "prog cmd: --format takes svg, dxf or stl, got 'pdf'\n"},
        {"--link", "a", "prog cmd: --link takes ID=T, got 'a'\n"},
        {"--name", "", "prog cmd: --name takes a non-empty value, got ''\n"},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        ASSERT_EQ(parse(cases[i][0], cases[i][1], NULL), LK_OPTS_USAGE);
        ASSERT_STR_EQ(messages, cases[i][2]);
    }
    ASSERT_EQ(parse("--link", "a=1", "--link", "b=1", "--link", "c=1", NULL),
              LK_OPTS_USAGE);
    ASSERT_STR_EQ(messages, "prog cmd: at most 2 --link options\n");
    return 0;
}

TEST(opts_unknown_missing_and_extra)
{
    ASSERT_EQ(parse("--cuont", "3", NULL), LK_OPTS_USAGE);
    ASSERT_STR_EQ(messages, "prog cmd: unknown option '--cuont'; did you mean '--count'? "
                            "(see prog cmd --help)\n");
    /* getopt_long would take "--coun" and "--lis" for abbreviations: refused. */
    ASSERT_EQ(parse("--coun", "3", NULL), LK_OPTS_USAGE);
    ASSERT_STR_EQ(messages, "prog cmd: unknown option '--coun'; did you mean '--count'? "
                            "(see prog cmd --help)\n");
    ASSERT_EQ(parse("--lis", NULL), LK_OPTS_USAGE);
    ASSERT_CONTAINS(messages, "unknown option '--lis'; did you mean '--list'?");
    ASSERT_EQ(parse("-count", "3", NULL), LK_OPTS_USAGE);
    ASSERT_CONTAINS(messages, "unknown option '-count'; did you mean '--count'?");
    ASSERT_EQ(parse("--zebra=1", NULL), LK_OPTS_USAGE);
    ASSERT_STR_EQ(messages, "prog cmd: unknown option '--zebra' (see prog cmd --help)\n");
    ASSERT_EQ(parse("--list=1", NULL), LK_OPTS_USAGE);
    ASSERT_STR_EQ(messages, "prog cmd: --list takes no value\n");
    ASSERT_EQ(parse("--count", NULL), LK_OPTS_USAGE);
    ASSERT_STR_EQ(messages, "prog cmd: --count needs a value\n");
    ASSERT_EQ(parse("in.json", "-o", NULL), LK_OPTS_USAGE);
    ASSERT_STR_EQ(messages, "prog cmd: -o needs a value\n");
    ASSERT_EQ(parse("a.json", "b.json", NULL), LK_OPTS_USAGE);
    ASSERT_STR_EQ(messages, "prog cmd: one FILE only, got 'b.json' too\n");
    /* A value that starts with '-' is a value. */
    ASSERT_EQ(parse("--speed", "-2", "--at", "-1,-1", NULL), LK_OPTS_OK);
    ASSERT_NEAR(speed, -2, 0);
    return 0;
}

TEST(opts_environment_then_flags)
{
    setenv("LK_TEST_OPT_NAME", "from-env", 1);
    ASSERT_EQ(lk_opts_env(&spec), LK_OPTS_OK);
    ASSERT_STR_EQ(name, "from-env");
    setenv("LK_TEST_OPT_NAME", "", 1);
    free(messages);
    size_t n;
    FILE *saved = stderr, *mem = open_memstream(&messages, &n);
    stderr = mem;
    int rc = lk_opts_env(&spec);
    stderr = saved;
    fclose(mem);
    unsetenv("LK_TEST_OPT_NAME");
    ASSERT_EQ(rc, LK_OPTS_USAGE);
    ASSERT_STR_EQ(messages,
                  "prog cmd: LK_TEST_OPT_NAME takes a non-empty value, got ''\n");
    return 0;
}

TEST(opts_help_from_the_table)
{
    char *text = NULL;
    size_t n;
    FILE *saved = stdout, *mem = open_memstream(&text, &n);
    stdout = mem;
    int rc = parse("--count", "x", "--help", NULL); /* --help wins over a bad value */
    stdout = saved;
    fclose(mem);
    ASSERT_EQ(rc, LK_OPTS_HELP);
    ASSERT_STR_EQ(messages, "");
    ASSERT_STR_EQ(text,
                  "usage: prog cmd FILE\n\n"
                  "  --count K  how many\n"
                  "  --ratio R  a ratio\n"
                  "  --name N   a name (LK_TEST_OPT_NAME, default none)\n"
                  "  --list     a flag with a long help line that has to be wrapped "
                  "onto a second\n"
                  "             line of the help\n"
                  "\nExit: 0.\n");
    free(text);
    free(messages);
    messages = NULL;
    return 0;
}
