"""The report of a structural check (tests/check/*.py): one line per check, "ok   WHAT" or
"FAIL WHAT:" followed by its problems, then "SUITE: N passed, N failed, 0 skipped"."""


class Report:
    def __init__(self, suite):
        self.suite = suite
        self.passed = self.failed = 0

    def check(self, what, problems):
        """One check: passed when `problems` (lines saying what is wrong) is empty."""
        if not problems:
            self.passed += 1
            print("ok   %s" % what)
            return
        self.failed += 1
        print("FAIL %s:" % what)
        for line in problems:
            print(line if line.startswith("  ") else "  " + line)

    def finish(self):
        """Print the summary line; the exit code."""
        print("%s: %d passed, %d failed, 0 skipped" % (self.suite, self.passed, self.failed))
        return 1 if self.failed else 0
