/*
 * Writing a file without breaking what is there (lk_io_write_file(), include/lk/io.h),
 * the one helper behind every output path of the `linkage` command.
 *
 * A regular file, or a path where nothing is yet, is replaced atomically: the data go to
 * a temporary file in the target's own directory (so that the rename stays on one file
 * system), which is synced and renamed over the target; an existing file keeps its mode
 * (and, where allowed, its owner). A symbolic link is followed first, so that the link
 * stays and its target gets the data. Anything else that can be opened for writing (a
 * character device such as /dev/null, a FIFO, a terminal) is written directly and left
 * what it was; "-" and /dev/stdout are the standard output stream, and /dev/fd/N,
 * /proc/self/fd/N (/dev/stderr) the open descriptor N, where it stands (a file a shell
 * opened with >> is appended to, not rewritten from its start).
 */
#include <errno.h>
#include <fcntl.h>
#include <limits.h>
#include <stdatomic.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "lk/io.h"

#define MAX_LINKS 40 /* as the kernel's own limit on nested links */

/* Write all of `data` to the stream `f`. 0 or -errno. */
static int write_stream(FILE *f, const char *data, size_t len)
{
    errno = 0;
    if (fwrite(data, 1, len, f) != len || fflush(f) != 0)
        return errno ? -errno : -EIO;
    return 0;
}

/* Write all of `data` to descriptor `fd`. 0 or -errno. */
static int write_fd(int fd, const char *data, size_t len)
{
    for (size_t off = 0; off < len;) {
        ssize_t w = write(fd, data + off, len - off);
        if (w < 0 && errno == EINTR)
            continue;
        if (w <= 0)
            return w < 0 ? -errno : -EIO;
        off += (size_t)w;
    }
    return 0;
}

/* A path that names an open descriptor rather than a file: written where it points. */
static int is_descriptor(const char *p)
{
    return strncmp(p, "/proc/", 6) == 0 || strncmp(p, "/dev/fd/", 8) == 0;
}

/* The descriptor of this process that "/dev/fd/N" or "/proc/self/fd/N" names, or -1. */
static int own_descriptor(const char *p)
{
    const char *n = strncmp(p, "/dev/fd/", 8) == 0          ? p + 8
                    : strncmp(p, "/proc/self/fd/", 14) == 0 ? p + 14
                                                            : NULL;
    if (!n || !*n || strspn(n, "0123456789") != strlen(n) || strlen(n) > 9)
        return -1;
    return atoi(n);
}

/*
 * Follow the symbolic links of `path` (the last component, as often as it is one) into
 * `out`. Stops at a descriptor path. 0 or -errno (-ELOOP, -ENAMETOOLONG).
 */
static int resolve(const char *path, char *out, size_t n)
{
    if (snprintf(out, n, "%s", path) >= (int)n)
        return -ENAMETOOLONG;
    for (int i = 0; i < MAX_LINKS; i++) {
        struct stat st;
        if (is_descriptor(out) || strcmp(out, "/dev/stdout") == 0 ||
            lstat(out, &st) != 0 || !S_ISLNK(st.st_mode))
            return 0; /* a missing path is a new file; open() says what is missing */
        char link[PATH_MAX], joined[PATH_MAX];
        ssize_t k = readlink(out, link, sizeof link - 1);
        if (k < 0)
            return -errno;
        link[k] = '\0';
        const char *slash = strrchr(out, '/');
        if (link[0] == '/' || !slash)
            k = snprintf(joined, sizeof joined, "%s", link);
        else
            k = snprintf(joined, sizeof joined, "%.*s/%s", (int)(slash - out), out, link);
        if (k >= (ssize_t)sizeof joined || snprintf(out, n, "%s", joined) >= (int)n)
            return -ENAMETOOLONG;
    }
    return -ELOOP;
}

/* Write straight into what `path` is (a device, a FIFO, a descriptor). 0 or -errno. */
static int write_direct(const char *path, int truncate, const char *data, size_t len)
{
    int fd = open(path, O_WRONLY | O_NOCTTY | O_CLOEXEC | (truncate ? O_TRUNC : 0));
    if (fd < 0)
        return -errno;
    int rc = write_fd(fd, data, len);
    if (close(fd) != 0 && !rc && errno != EINTR)
        rc = -errno;
    return rc;
}

/* Replace the regular file `path` (`old`: its status, NULL when new) atomically. */
static int write_atomic(const char *path, const struct stat *old, const char *data,
                        size_t len)
{
    static atomic_uint seq;
    char dir[PATH_MAX], tmp[PATH_MAX + 64];
    const char *slash = strrchr(path, '/'), *base = slash ? slash + 1 : path;
    if (!slash)
        snprintf(dir, sizeof dir, ".");
    else if (slash == path)
        snprintf(dir, sizeof dir, "/");
    else
        snprintf(dir, sizeof dir, "%.*s", (int)(slash - path), path);
    int fd = -1;
    for (int attempt = 0; fd < 0 && attempt < 100; attempt++) {
        snprintf(tmp, sizeof tmp, "%s%s.%s.%ld.%u.tmp", dir, slash == path ? "" : "/",
                 base, (long)getpid(), atomic_fetch_add(&seq, 1));
        fd = open(tmp, O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0666);
        if (fd < 0 && errno != EEXIST)
            return -errno;
    }
    if (fd < 0)
        return -EEXIST;
    int rc = 0;
    if (old) {
        if (fchown(fd, old->st_uid, old->st_gid) != 0) {
            /* not ours to give away: the file becomes the writer's, as a new one would */
        }
        if (fchmod(fd, old->st_mode & 07777) != 0)
            rc = -errno;
    }
    if (!rc)
        rc = write_fd(fd, data, len);
    if (!rc && fsync(fd) != 0)
        rc = -errno;
    if (close(fd) != 0 && !rc)
        rc = -errno;
    if (!rc && rename(tmp, path) != 0)
        rc = -errno;
    if (rc) {
        unlink(tmp);
        return rc;
    }
    int dfd = open(dir, O_RDONLY | O_DIRECTORY | O_CLOEXEC);
    if (dfd >= 0) { /* the rename itself survives a crash */
        fsync(dfd);
        close(dfd);
    }
    return 0;
}

int lk_io_write_file(const char *path, const char *data, size_t len)
{
    if (strcmp(path, "-") == 0)
        return write_stream(stdout, data, len);
    char real[PATH_MAX];
    int rc = resolve(path, real, sizeof real);
    if (rc)
        return rc;
    if (strcmp(real, "/dev/stdout") == 0)
        return write_stream(stdout, data, len);
    int fd = own_descriptor(real);
    if (fd >= 0) { /* after what stdio holds for it */
        fflush(stdout);
        fflush(stderr);
        return write_fd(fd, data, len);
    }
    struct stat st;
    if (stat(real, &st) != 0) {
        if (errno != ENOENT || is_descriptor(real))
            return -errno;
        return write_atomic(real, NULL, data, len);
    }
    if (S_ISDIR(st.st_mode))
        return -EISDIR;
    if (!S_ISREG(st.st_mode) || is_descriptor(real))
        return write_direct(real, S_ISREG(st.st_mode), data, len);
    return write_atomic(real, &st, data, len);
}
