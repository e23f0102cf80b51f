"""The report of a Python test driver (tests/check/*.py, tests/faults/*.py): one line per
check, "ok   WHAT" or "FAIL WHAT: WHY", and the closing line tests/run.sh counts,
"SUITE: N passed, N failed, 0 skipped" (these drivers have no skips).

Import it from a driver one folder below tests/:
    sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
"""
import shutil


class Report:
    def __init__(self, suite):
        self.suite = suite
        self.passed = self.failed = 0

    def ok(self, what):
        self.passed += 1
        print("ok   %s" % what, flush=True)

    def bad(self, what, why):
        self.failed += 1
        print("FAIL %s: %s" % (what, why), flush=True)

    def check(self, what, problems):
        """One check that passes when `problems` (lines saying what is wrong) is empty."""
        if not problems:
            self.ok(what)
            return
        self.failed += 1
        print("FAIL %s:" % what)
        for line in problems:
            print(line if line.startswith("  ") else "  " + line)

    def finish(self, tmp=None, keep=False):
        """Remove the work directory `tmp` when all passed (unless `keep`), else say where it
        is; print the closing line; return the exit code."""
        if tmp:
            if self.failed == 0 and not keep:
                shutil.rmtree(tmp, ignore_errors=True)
            else:
                print("(work kept in %s)" % tmp)
        print("%s: %d passed, %d failed, 0 skipped" % (self.suite, self.passed, self.failed))
        return 1 if self.failed else 0
