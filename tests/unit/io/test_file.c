/*
 * Tests of lk_io_write_file() (server/io/file.c) in a temporary directory: a new file, an
 * existing one keeps its mode, symbolic links are written through, a FIFO and (as root) a
 * character device made here stay what they were, and what cannot be written says why.
 */
#include <dirent.h>
#include <errno.h>
#include <fcntl.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <sys/sysmacros.h>
#include <unistd.h>

#include "../test.h"
#include "lk/io.h"

static char dir[64];

static const char *at(const char *name)
{
    static char buf[4][160];
    static int k;
    k = (k + 1) % 4;
    snprintf(buf[k], sizeof buf[k], "%s/%s", dir, name);
    return buf[k];
}

/* The contents of `name` in the directory (static buffer), or "" when unreadable. */
static const char *contents(const char *name)
{
    static char buf[256];
    FILE *f = fopen(at(name), "rb");
    size_t n = f ? fread(buf, 1, sizeof buf - 1, f) : 0;
    if (f)
        fclose(f);
    buf[n] = '\0';
    return buf;
}

/* Entries of the directory whose names contain "tmp". */
static int temporaries(void)
{
    DIR *d = opendir(dir);
    int n = 0;
    for (struct dirent *e; d && (e = readdir(d));)
        n += strstr(e->d_name, "tmp") != NULL;
    if (d)
        closedir(d);
    return n;
}

static void clean(void)
{
    DIR *d = opendir(dir);
    for (struct dirent *e; d && (e = readdir(d));) {
        if (strcmp(e->d_name, ".") == 0 || strcmp(e->d_name, "..") == 0)
            continue;
        if (unlink(at(e->d_name)) != 0)
            rmdir(at(e->d_name));
    }
    if (d)
        closedir(d);
    rmdir(dir);
}

static int setup(void)
{
    snprintf(dir, sizeof dir, "/tmp/lk-file-XXXXXX");
    return mkdtemp(dir) ? 0 : -1;
}

TEST(write_file_replaces_regular_files_and_keeps_their_mode)
{
    ASSERT_EQ(setup(), 0);
    ASSERT_EQ(lk_io_write_file(at("new"), "one", 3), 0);
    ASSERT_STR_EQ(contents("new"), "one");
    struct stat st;
    mode_t mask = umask(0);
    umask(mask);
    ASSERT_EQ(stat(at("new"), &st), 0);
    ASSERT_EQ(st.st_mode & 0777, 0666 & ~mask);
    ASSERT_EQ(chmod(at("new"), 0604), 0);
    ino_t before = st.st_ino;
    ASSERT_EQ(lk_io_write_file(at("new"), "two!", 4), 0);
    ASSERT_STR_EQ(contents("new"), "two!");
    ASSERT_EQ(stat(at("new"), &st), 0);
    ASSERT_EQ(st.st_mode & 07777, 0604);
    ASSERT(st.st_ino != before); /* replaced by rename, not rewritten in place */
    ASSERT_EQ(temporaries(), 0);
    clean();
    return 0;
}

TEST(write_file_writes_through_symbolic_links)
{
    ASSERT_EQ(setup(), 0);
    ASSERT_EQ(mkdir(at("sub"), 0755), 0);
    ASSERT_EQ(symlink("sub/target", at("rel")), 0); /* relative, to a new file */
    ASSERT_EQ(symlink(at("rel"), at("abs")), 0);    /* absolute, to another link */
    ASSERT_EQ(lk_io_write_file(at("abs"), "via links", 9), 0);
    struct stat st;
    ASSERT_EQ(lstat(at("abs"), &st), 0);
    ASSERT(S_ISLNK(st.st_mode));
    ASSERT_EQ(lstat(at("rel"), &st), 0);
    ASSERT(S_ISLNK(st.st_mode));
    ASSERT_STR_EQ(contents("sub/target"), "via links");
    ASSERT_EQ(chmod(at("sub/target"), 0600), 0);
    ASSERT_EQ(lk_io_write_file(at("rel"), "again", 5), 0);
    ASSERT_STR_EQ(contents("sub/target"), "again");
    ASSERT_EQ(stat(at("sub/target"), &st), 0);
    ASSERT_EQ(st.st_mode & 07777, 0600);
    ASSERT_EQ(symlink("loop", at("loop")), 0);
    ASSERT_EQ(lk_io_write_file(at("loop"), "x", 1), -ELOOP);
    unlink(at("sub/target"));
    clean();
    return 0;
}

TEST(write_file_leaves_fifos_and_devices_what_they_are)
{
    ASSERT_EQ(setup(), 0);
    ASSERT_EQ(mkfifo(at("fifo"), 0644), 0);
    int rd = open(at("fifo"), O_RDWR | O_NONBLOCK); /* a reader: writing goes through */
    ASSERT(rd >= 0);
    ASSERT_EQ(lk_io_write_file(at("fifo"), "through the pipe", 16), 0);
    char buf[64] = "";
    ASSERT_EQ(read(rd, buf, sizeof buf - 1), 16);
    ASSERT_STR_EQ(buf, "through the pipe");
    close(rd);
    struct stat st;
    ASSERT_EQ(lstat(at("fifo"), &st), 0);
    ASSERT(S_ISFIFO(st.st_mode));
    /* A character device with /dev/null's numbers, made here (root only). */
    if (mknod(at("null"), S_IFCHR | 0644, makedev(1, 3)) == 0) {
        ASSERT_EQ(symlink("null", at("to-null")), 0);
        ASSERT_EQ(lk_io_write_file(at("to-null"), "gone", 4), 0);
        ASSERT_EQ(lstat(at("null"), &st), 0);
        ASSERT(S_ISCHR(st.st_mode));
        ASSERT_EQ(major(st.st_rdev), 1);
        ASSERT_EQ(minor(st.st_rdev), 3);
    } else {
        fprintf(stderr, "  (not root: no device node)\n");
    }
    ASSERT_EQ(temporaries(), 0);
    clean();
    return 0;
}

TEST(write_file_says_why_a_path_cannot_be_written)
{
    ASSERT_EQ(setup(), 0);
    ASSERT_EQ(lk_io_write_file(at("missing/x"), "x", 1), -ENOENT);
    ASSERT_EQ(mkdir(at("adir"), 0755), 0);
    ASSERT_EQ(lk_io_write_file(at("adir"), "x", 1), -EISDIR);
    ASSERT_EQ(lk_io_write_file(at("new"), "x", 1), 0);
    ASSERT_EQ(lk_io_write_file(at("new/x"), "x", 1), -ENOTDIR);
    ASSERT_EQ(temporaries(), 0);
    clean();
    return 0;
}

TEST(write_file_dash_is_standard_output)
{
    /* Standard output on a pipe here: "-" and /dev/stdout write into it, in order. */
    int fds[2], saved = dup(STDOUT_FILENO);
    ASSERT_EQ(pipe(fds), 0);
    fflush(stdout);
    ASSERT(dup2(fds[1], STDOUT_FILENO) >= 0);
    int a = lk_io_write_file("-", "dash ", 5),
        b = lk_io_write_file("/dev/stdout", "dev", 3);
    dup2(saved, STDOUT_FILENO);
    close(saved);
    close(fds[1]);
    char buf[32] = "";
    ssize_t n = read(fds[0], buf, sizeof buf - 1);
    close(fds[0]);
    ASSERT_EQ(a, 0);
    ASSERT_EQ(b, 0);
    ASSERT_EQ(n, 8);
    ASSERT_STR_EQ(buf, "dash dev");
    return 0;
}

TEST(write_file_descriptor_paths_write_where_the_descriptor_stands)
{
    /* A file opened for appending, as a shell's >> does: /dev/fd/N appends to it. */
    ASSERT_EQ(setup(), 0);
    FILE *f = fopen(at("log"), "w");
    ASSERT(f != NULL);
    fputs("first\n", f);
    fclose(f);
    int fd = open(at("log"), O_WRONLY | O_APPEND);
    ASSERT(fd >= 0);
    char path[64];
    snprintf(path, sizeof path, "/dev/fd/%d", fd);
    ASSERT_EQ(lk_io_write_file(path, "second\n", 7), 0);
    snprintf(path, sizeof path, "/proc/self/fd/%d", fd);
    ASSERT_EQ(lk_io_write_file(path, "third\n", 6), 0);
    close(fd);
    ASSERT_STR_EQ(contents("log"), "first\nsecond\nthird\n");
    struct stat st;
    ASSERT_EQ(lstat(at("log"), &st), 0);
    ASSERT(S_ISREG(st.st_mode));
    ASSERT_EQ(temporaries(), 0);
    clean();
    return 0;
}
