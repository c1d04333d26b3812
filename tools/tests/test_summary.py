"""Self-test of tools/summary.py: the summary's CI checks can fail."""

import contextlib
import io
import json
import os
import sys
import unittest

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))
import summary  # noqa: E402
from test_trace import case, make_project  # noqa: E402

STANDARD = "# Coding standard\n\n| DEV-001 | a | b |\n| DEV-002 | c | d |\n"


def coverage_file(root, name, branches_hit, lines_hit=100):
    path = os.path.join(root, name)
    with open(path, "w", encoding="utf-8") as f:
        json.dump({"functions": {"hit": 10, "total": 10, "percent": 100.0},
                   "lines": {"hit": lines_hit, "total": 100, "percent": round(100.0 * lines_hit / 100, 2)},
                   "branches": {"hit": branches_hit, "total": 1000, "percent": branches_hit / 10.0},
                   "exclusion_markers": 3, "brace_lines_not_counted": 4,
                   "non_decision_branches_not_counted": 5, "exception_branches_not_counted": 6}, f)
    return path


def fuzz_file(root, name, targets):
    path = os.path.join(root, name)
    with open(path, "w", encoding="utf-8") as f:
        for t in targets:
            f.write(f"{t}: 1234 executions in 60 s (20 exec/s), edge coverage 99\n")
        f.write("total: 2468 executions\n")
    return path


class SummaryChecks(unittest.TestCase):
    def setUp(self):
        self.root, self.xml = make_project([case("A", "req~alpha~2"), case("B", "req~beta~1")])
        with open(os.path.join(self.root, "requirements", "coding-standard.md"), "w", encoding="utf-8") as f:
            f.write(STANDARD)
        for target, inputs in (("fuzz_a", 2), ("fuzz_b", 1)):
            folder = os.path.join(self.root, "fuzz", "corpus", target)
            os.makedirs(folder)
            for k in range(inputs):
                with open(os.path.join(folder, f"in{k}"), "w", encoding="utf-8") as f:
                    f.write("x")
        self.out = os.path.join(self.root, "traceability")
        self.assertEqual(self.run_tool(coverage_file(self.root, "c0.json", 950),
                                       fuzz_file(self.root, "f0.txt", ["fuzz_a", "fuzz_b"])), (0, ""))

    def run_tool(self, coverage=None, fuzz=None, check=False):
        argv = ["--root", self.root, "--results", self.xml, "--out", self.out, "--measured-on", "abc1234"]
        argv += ["--coverage", coverage] if coverage else []
        argv += ["--fuzz", fuzz] if fuzz else []
        argv += ["--check"] if check else []
        err = io.StringIO()
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
            rc = summary.main(argv)
        return rc, err.getvalue()

    def test_the_summary_holds_the_figures_and_their_commit(self):
        with open(os.path.join(self.out, "summary.md"), encoding="utf-8") as f:
            text = f.read()
        self.assertIn("| requirements (`requirements/sawcal.md`) | 2, covered by passing tests: 2 |", text)
        self.assertIn("| coding-rule deviations (`requirements/coding-standard.md`) | 2 |", text)
        self.assertIn("fuzz_a 2, fuzz_b 1", text)
        self.assertIn("| branch coverage | 95.0 % (950 of 1000) | `abc1234` |", text)
        self.assertIn("2468 executions", text)

    def test_a_run_within_the_tolerance_passes_the_check(self):
        rc, err = self.run_tool(coverage_file(self.root, "c1.json", 951), check=True)
        self.assertEqual(rc, 0, err)

    def test_branch_coverage_beyond_the_tolerance_fails_the_check(self):
        rc, err = self.run_tool(coverage_file(self.root, "c1.json", 940), check=True)
        self.assertEqual(rc, 1)
        self.assertIn("branch coverage is 94.0 %, the summary says 95.0 % (a fall of more than", err)

    def test_higher_branch_coverage_passes_the_check(self):
        rc, err = self.run_tool(coverage_file(self.root, "c1.json", 990), check=True)
        self.assertEqual(rc, 0, err)

    def test_a_line_coverage_change_fails_the_check(self):
        rc, err = self.run_tool(coverage_file(self.root, "c1.json", 950, lines_hit=99), check=True)
        self.assertEqual(rc, 1)
        self.assertIn("lines coverage is 99.0 %, the summary says 100.0 %", err)

    def test_other_fuzz_targets_fail_the_check(self):
        rc, err = self.run_tool(fuzz=fuzz_file(self.root, "f1.txt", ["fuzz_a"]), check=True)
        self.assertEqual(rc, 1)
        self.assertIn("fuzz targets are ['fuzz_a']", err)

    def test_a_changed_determined_figure_fails_the_check(self):
        with open(os.path.join(self.root, "fuzz", "corpus", "fuzz_b", "new"), "w", encoding="utf-8") as f:
            f.write("y")
        rc, err = self.run_tool(check=True)
        self.assertEqual(rc, 1)
        self.assertIn("the determined figures differ", err)

    def test_a_figure_not_measured_again_is_kept_with_its_commit(self):
        self.assertEqual(self.run_tool(coverage_file(self.root, "c2.json", 960))[0], 0)
        with open(os.path.join(self.out, "summary.json"), encoding="utf-8") as f:
            data = json.load(f)
        self.assertEqual(data["measured"]["coverage"]["branches"]["hit"], 960)
        self.assertEqual(data["measured"]["fuzzing"]["targets"]["fuzz_a"]["executions"], 1234)
        self.assertEqual(data["measured"]["fuzzing"]["measured_on"], "abc1234")


if __name__ == "__main__":
    unittest.main()
