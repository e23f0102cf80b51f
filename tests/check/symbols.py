#!/usr/bin/env python3
"""The core's ban of `make check`: liblk.a does no I/O, starts no thread and ends no process.

`nm -u` on the archive lists every symbol the core's objects take from elsewhere; none may
be one of the names or prefixes below. Formatting into a caller's buffer (snprintf,
vsnprintf) is no I/O and stays allowed; assert() (__assert_fail) guards invariants, as
STYLE.md allows. A second check: the core holds no writable static data (.data or .bss),
since its objects are reentrant and use no globals.

Usage: tests/check/symbols.py LIBLK.a [--control LIB.a]. Prints each offending symbol with
the object that references it, then "symbols: N passed, N failed, 0 skipped"; exit 1 on
any. --control names a library that does I/O (liblkio.a): the ban must flag it, so that a
broken ban (nm's format changed, say) cannot pass in silence.
"""
import os
import re
import subprocess
import sys

sys.dont_write_bytecode = True  # nothing of the check lands in the tree
sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
from report import Report  # noqa: E402

# Library prefixes: JSON, HTTP, SQL, event loop, HTTP client, password hashing, crypto.
LIB_PREFIXES = ("json_", "jansson_", "MHD_", "sqlite3_", "uv_", "curl_", "argon2",
                "nettle_", "pthread_", "thrd_", "mtx_", "cnd_", "tss_", "sem_", "omp_")

# stdio, all but snprintf and vsnprintf (glibc's _chk and _unlocked forms too).
STDIO = """
printf fprintf dprintf vprintf vfprintf vdprintf sprintf vsprintf asprintf vasprintf
puts fputs fputc putc putchar putw fwrite fputws fputwc putwc putwchar wprintf fwprintf
_IO_putc scanf fscanf sscanf vscanf vfscanf vsscanf fgets fgetc getc getchar gets getw
fread getline getdelim ungetc _IO_getc fopen fopen64 fdopen freopen freopen64 fclose
fcloseall fflush setvbuf setbuf setlinebuf perror tmpfile tmpfile64 tmpnam tempnam fseek
fseeko fseeko64 ftell ftello ftello64 rewind fgetpos fsetpos feof ferror clearerr fileno
popen pclose remove rename renameat open_memstream fmemopen fopencookie flockfile
funlockfile stdin stdout stderr __printf_chk __fprintf_chk __vprintf_chk __vfprintf_chk
__sprintf_chk __vsprintf_chk __dprintf_chk __fread_chk __fgets_chk __getdelim
""".split()

# File, socket and terminal I/O of POSIX, the environment, the clock of the wall.
POSIX_IO = """
open open64 openat openat64 creat creat64 read write pread pread64 pwrite pwrite64 readv
writev close lseek lseek64 fsync fdatasync ftruncate truncate unlink unlinkat mkdir
mkdirat rmdir stat stat64 fstat fstat64 lstat lstat64 fstatat access faccessat chmod
fchmod chown opendir fdopendir readdir readdir64 closedir scandir mmap mmap64 munmap dup
dup2 dup3 pipe pipe2 fcntl fcntl64 ioctl socket connect bind listen accept accept4 send
recv sendto recvfrom sendmsg recvmsg select pselect poll ppoll epoll_create epoll_create1
epoll_ctl epoll_wait realpath readlink symlink link mkstemp mkstemps mkdtemp getenv
secure_getenv setenv unsetenv putenv syslog openlog err errx warn warnx error
__open_2 __open64_2 __openat_2 __read_chk __pread_chk __readlink_chk __realpath_chk
""".split()

# Processes and signals: the core returns an error code instead.
PROCESS = """
exit _exit _Exit quick_exit abort atexit at_quick_exit on_exit raise kill signal sigaction
system fork vfork clone execv execve execvp execl execlp posix_spawn posix_spawnp longjmp
siglongjmp __longjmp_chk
""".split()

BANNED = {name: "stdio" for name in STDIO}
BANNED.update({name: "POSIX I/O" for name in POSIX_IO})
BANNED.update({name: "process control" for name in PROCESS})


def banned(sym):
    if sym in BANNED:
        return BANNED[sym]
    for p in LIB_PREFIXES:
        if sym.startswith(p):
            return "library %s*" % p
    return None


def nm(args):
    res = subprocess.run(["nm"] + args, capture_output=True, text=True)
    if res.returncode != 0:
        sys.exit("symbols: nm %s failed: %s" % (" ".join(args), res.stderr.strip()))
    return res.stdout.splitlines()


def banned_references(lib):
    """Lines naming each banned symbol that `lib` takes from elsewhere."""
    bad = []
    for line in nm(["-A", "-u", lib]):
        m = re.match(r"^(.*?):\s+U (\S+)$", line) or re.match(r"^(.*?):\s+(\S+)$", line)
        if not m:
            continue
        sym = m.group(2).split("@")[0]
        why = banned(sym)
        if why:
            bad.append("  %s references %s (%s)" % (m.group(1), sym, why))
    return bad


def main(argv):
    if len(argv) not in (2, 4) or (len(argv) == 4 and argv[2] != "--control"):
        sys.exit("usage: tests/check/symbols.py LIBLK.a [--control LIB.a]")
    lib = argv[1]
    report = Report("symbols")
    if len(argv) == 4:
        report.check("the ban flags the control %s, which does I/O" % argv[3],
                     [] if banned_references(argv[3]) else ["nothing banned found in it"])
    report.check("%s references no I/O, thread or process symbol" % lib,
                 sorted(set(banned_references(lib))))

    res = subprocess.run(["objdump", "-t", lib], capture_output=True, text=True)
    if res.returncode != 0:
        sys.exit("symbols: objdump -t %s failed: %s" % (lib, res.stderr.strip()))
    obj, data = "?", []
    for line in res.stdout.splitlines():
        m = re.match(r"^(\S+\.o):\s+file format", line)
        if m:
            obj = m.group(1)
            continue
        w = line.split()
        # value, flags..., section, size, name: objects in .data or .bss (or thread-local)
        if len(w) >= 5 and " O " in line and re.fullmatch(r"\.t?(data|bss)(\.\S+)?", w[-3]) \
                and not w[-3].startswith(".data.rel.ro") and int(w[-2], 16) > 0:
            data.append("  %s: %s in %s" % (obj, w[-1], w[-3]))
    report.check("%s holds no writable static data" % lib, data)
    return report.finish()


if __name__ == "__main__":
    sys.exit(main(sys.argv))
