"""Self-test of tools/coverage_gate.py: the gates fail when coverage is lowered,
and the counting rules (closing braces, exception and non-decision branches,
exclusion markers) hold."""

import contextlib
import io
import os
import sys
import tempfile
import unittest

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))
import coverage_gate as gate  # noqa: E402

SOURCE = """int f(int x) {
  if (x > 0) {
    return 1;
  }
  return g(x);  // a call: its exception edge is not a branch of ours
}
int h() { return 0; }  // LCOV_EXCL_LINE never called: kept for the ABI
"""


def record(line_counts, branches, functions, bodies=None):
    return {"lines": dict(line_counts), "branches": branches, "functions": functions, "bodies": bodies or {}}


class CoverageGates(unittest.TestCase):
    def setUp(self):
        self.root = tempfile.mkdtemp()
        os.makedirs(os.path.join(self.root, "src"))
        self.path = os.path.join(self.root, "src", "a.cpp")
        with open(self.path, "w", encoding="utf-8") as f:
            f.write(SOURCE)

    def figures(self, lines, branches, functions, bodies=None):
        figs, uncovered = gate.analyse({self.path: record(lines, branches, functions, bodies)})
        return figs, uncovered

    def full(self):
        lines = {1: 5, 2: 5, 3: 3, 4: 0, 5: 2, 7: 0}
        branches = {(2, "u"): [{"count": 3, "throw": False}, {"count": 2, "throw": False}],
                    (5, "u"): [{"count": 2, "throw": False}, {"count": 0, "throw": True}]}
        functions = {("f(int)", 1): (5, "_Z1fi"), ("h()", 7): (0, "_Z1hv")}
        return lines, branches, functions

    def test_complete_coverage_passes_all_gates(self):
        figs, uncovered = self.figures(*self.full())
        self.assertEqual(figs["lines"]["percent"], 100.0, uncovered)   # the brace line 4 and line 7 do not count
        self.assertEqual(figs["functions"]["percent"], 100.0, uncovered)  # h() is excluded
        self.assertEqual(figs["branches"]["percent"], 100.0, uncovered)   # the throw arm does not count
        self.assertEqual(figs["brace_lines_not_counted"], 1)
        self.assertEqual(figs["exception_branches_not_counted"], 1)

    def test_unexecuted_line_fails_line_gate(self):
        lines, branches, functions = self.full()
        lines[3] = 0
        figs, uncovered = self.figures(lines, branches, functions)
        self.assertLess(figs["lines"]["percent"], 100.0)
        self.assertTrue(any("a.cpp:3: line not executed" in u for u in uncovered))

    def test_untaken_decision_fails_branch_gate(self):
        lines, branches, functions = self.full()
        branches[(2, "u")][1]["count"] = 0
        figs, _ = self.figures(lines, branches, functions)
        self.assertEqual(figs["branches"]["percent"], 50.0)

    def test_uncalled_function_fails_function_gate(self):
        lines, branches, functions = self.full()
        functions[("f(int)", 1)] = (0, "_Z1fi")
        figs, _ = self.figures(lines, branches, functions, {"_Z1fi": 0})
        self.assertEqual(figs["functions"]["percent"], 0.0)

    def test_function_inlined_at_every_call_counts_by_its_own_lines(self):
        lines, branches, functions = self.full()
        functions[("f(int)", 1)] = (0, "_Z1fi")  # its out-of-line copy is never called
        figs, _ = self.figures(lines, branches, functions, {"_Z1fi": 7})  # its inlined body ran
        self.assertEqual(figs["functions"]["percent"], 100.0)
        figs, _ = self.figures(lines, branches, functions, {"_Z1hv": 7})  # another function's lines do not count
        self.assertEqual(figs["functions"]["percent"], 0.0)

    def test_lambda_never_called_fails_even_if_its_line_ran(self):
        lines, branches, functions = self.full()
        functions[("f(int)::{lambda(int)#1}::operator()(int) const", 1)] = (0, "_ZZ1fiENKUliE_clEi")
        figs, uncovered = self.figures(lines, branches, functions, {"_Z1fi": 5, "_ZZ1fiENKUliE_clEi": 5})
        self.assertEqual(figs["functions"]["hit"], 1)
        self.assertTrue(any("function never called: f(int)::{lambda" in u for u in uncovered))

    def test_marker_without_reason_is_a_failure(self):
        with open(os.path.join(self.root, "src", "b.cpp"), "w", encoding="utf-8") as f:
            f.write("int k() { return 1; }  // LCOV_EXCL_LINE\n")
        markers, missing = gate.count_markers(self.root, ("src",))
        self.assertEqual(len(markers), 2)
        self.assertEqual(len(missing), 1)
        self.assertIn("b.cpp:1", missing[0])

    def test_main_exits_nonzero_below_a_gate(self):
        lines, branches, functions = self.full()
        lines[3] = 0
        original = gate.read_gcov
        gate.read_gcov = lambda build, root: {self.path: record(lines, branches, functions)}
        try:
            with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()) as err:
                rc = gate.main([self.root, "--root", self.root])
        finally:
            gate.read_gcov = original
        self.assertEqual(rc, 1)
        self.assertIn("lines coverage", err.getvalue())


if __name__ == "__main__":
    unittest.main()
