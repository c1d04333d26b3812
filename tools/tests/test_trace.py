"""Self-test of tools/trace.py: every gate of the traceability check can fail."""

import contextlib
import io
import os
import sys
import tempfile
import unittest

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))
import trace as tracetool  # noqa: E402  (tools/trace.py, not the standard library's trace)

REQS = """# Requirements

### Alpha
`req~alpha~2`

Text.

Needs: impl, utest

### Beta
`req~beta~1`

Needs: impl, utest
"""

SOURCE = "// [impl->req~alpha~2]\n// [impl->req~beta~1]\n"


def case(name, reqs=None, failure=False, skipped=False):
    props = ""
    if reqs is not None:
        props = f'<properties><property name="requirements" value="{reqs}"/></properties>'
    body = props
    if failure:
        body += '<failure message="expected 1, got 2">details</failure>'
    if skipped:
        body += "<skipped/>"
    return f'<testcase classname="Suite" name="{name}" status="run">{body}</testcase>'


HAZARD = """# Hazards

### Cut off plan
`haz~off-plan~1`

Cause: a wrong
point.
Effect: a wrong cut.
Severity: critical
Controls: req~alpha~2,
req~beta~1
Note: a remark, with commas,
over two lines.
"""


def make_project(cases, reqs=REQS, source=SOURCE, hazards=None):
    """A scratch project (requirements, one source file, one JUnit file): (root, xml)."""
    root = tempfile.mkdtemp()
    os.makedirs(os.path.join(root, "requirements"))
    os.makedirs(os.path.join(root, "src"))
    with open(os.path.join(root, "requirements", "r.md"), "w", encoding="utf-8") as f:
        f.write(reqs)
    if hazards is not None:
        with open(os.path.join(root, "requirements", "hazards.md"), "w", encoding="utf-8") as f:
            f.write(hazards)
    with open(os.path.join(root, "src", "a.cpp"), "w", encoding="utf-8") as f:
        f.write(source)
    xml = os.path.join(root, "results.xml")
    with open(xml, "w", encoding="utf-8") as f:
        f.write("<testsuites><testsuite>" + "".join(cases) + "</testsuite></testsuites>")
    return root, xml


class TraceGates(unittest.TestCase):
    def run_tool(self, cases, reqs=REQS, source=SOURCE, hazards=None):
        root, xml = make_project(cases, reqs, source, hazards)
        err = io.StringIO()
        out = io.StringIO()
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(out):
            rc = tracetool.main(["--root", root, "--results", xml, "--out", os.path.join(root, "traceability")])
        with open(os.path.join(root, "traceability", "matrix.md"), encoding="utf-8") as f:
            matrix = f.read()
        return rc, err.getvalue(), matrix

    def test_all_traced_and_passing_passes(self):
        rc, err, matrix = self.run_tool([case("A", "req~alpha~2"), case("B", "req~beta~1,req~alpha~2")])
        self.assertEqual(rc, 0, err)
        self.assertIn("| `req~alpha~2` | Alpha | covered |", matrix)
        self.assertIn("src/a.cpp:1", matrix)

    def test_failed_test_fails(self):
        rc, err, matrix = self.run_tool([case("A", "req~alpha~2", failure=True), case("B", "req~beta~1")])
        self.assertEqual(rc, 1)
        self.assertIn("test Suite.A failed: expected 1, got 2", err)
        self.assertIn("requirement req~alpha~2 has no passing test", err)
        self.assertIn("FAILING", matrix)

    def test_skipped_test_fails(self):
        rc, err, _ = self.run_tool([case("A", "req~alpha~2", skipped=True), case("B", "req~beta~1")])
        self.assertEqual(rc, 1)
        self.assertIn("was skipped", err)

    def test_test_without_requirement_fails(self):
        rc, err, _ = self.run_tool([case("A", "req~alpha~2"), case("B", "req~beta~1"), case("C")])
        self.assertEqual(rc, 1)
        self.assertIn("test Suite.C carries no requirement", err)

    def test_unknown_requirement_fails(self):
        rc, err, _ = self.run_tool([case("A", "req~alpha~2,req~gamma~1"), case("B", "req~beta~1")])
        self.assertEqual(rc, 1)
        self.assertIn("names unknown requirement req~gamma~1", err)

    def test_outdated_revision_fails(self):
        rc, err, _ = self.run_tool([case("A", "req~alpha~1"), case("B", "req~beta~1,req~alpha~2")])
        self.assertEqual(rc, 1)
        self.assertIn("names outdated requirement req~alpha~1 (current revision req~alpha~2)", err)

    def test_requirement_without_test_fails(self):
        rc, err, matrix = self.run_tool([case("A", "req~alpha~2")])
        self.assertEqual(rc, 1)
        self.assertIn("requirement req~beta~1 has no passing test", err)
        self.assertIn("NOT COVERED", matrix)

    def test_requirement_without_impl_tag_fails(self):
        rc, err, _ = self.run_tool([case("A", "req~alpha~2"), case("B", "req~beta~1")],
                                   source="// [impl->req~alpha~2]\n")
        self.assertEqual(rc, 1)
        self.assertIn("requirement req~beta~1 has no [impl->req~beta~1] tag", err)

    def test_source_tag_to_unknown_requirement_fails(self):
        rc, err, _ = self.run_tool([case("A", "req~alpha~2"), case("B", "req~beta~1")],
                                   source=SOURCE + "// [utest->req~delta~3]\n")
        self.assertEqual(rc, 1)
        self.assertIn("src/a.cpp:3 [utest]: names unknown requirement req~delta~3", err)

    def test_deleted_requirement_is_not_listed_and_links_to_it_fail(self):
        reqs = REQS + "\n### Old\n`req~old~1`\n\nStatus: deleted\n"
        rc, err, matrix = self.run_tool([case("A", "req~alpha~2,req~old~1"), case("B", "req~beta~1")], reqs=reqs)
        self.assertEqual(rc, 1)
        self.assertIn("names deleted requirement req~old~1", err)
        self.assertNotIn("`req~old~1`", matrix)

    def test_runs_differing_only_in_their_figures_give_the_same_committed_matrix(self):
        """Two runs whose coverage differs by one branch (and whose fuzz counts and
        times differ) write byte-identical matrix files; only the reports differ."""
        root, xml = make_project([case("A", "req~alpha~2"), case("B", "req~beta~1")])
        outputs = []
        for run, (branches, executions) in enumerate((("94.63% (2116 of 2236)", "1461234"),
                                                      ("94.59% (2115 of 2236)", "1398765"))):
            out = os.path.join(root, f"matrix{run}")
            report = os.path.join(root, f"report{run}")
            with contextlib.redirect_stderr(io.StringIO()), contextlib.redirect_stdout(io.StringIO()):
                rc = tracetool.main(["--root", root, "--results", xml, "--out", out, "--report", report,
                                     "--extra", f"coverage=branches {branches}",
                                     "--extra", f"fuzz executions={executions}",
                                     "--link", "coverage report=../coverage-report/html/index.html"])
            self.assertEqual(rc, 0)
            files = {}
            for folder, names in ((out, ("matrix.md", "matrix.html")), (report, ("report.md", "report.html"))):
                for name in names:
                    with open(os.path.join(folder, name), encoding="utf-8") as f:
                        files[name] = f.read()
            outputs.append(files)
        self.assertEqual(outputs[0]["matrix.md"], outputs[1]["matrix.md"])
        self.assertEqual(outputs[0]["matrix.html"], outputs[1]["matrix.html"])
        self.assertNotIn("94.6", outputs[0]["matrix.md"] + outputs[0]["matrix.html"])
        self.assertNotIn("coverage-report", outputs[0]["matrix.html"])
        # The figures are not lost: each run's report carries its own.
        self.assertIn("branches 94.63% (2116 of 2236)", outputs[0]["report.md"])
        self.assertIn("branches 94.59% (2115 of 2236)", outputs[1]["report.md"])
        self.assertIn("fuzz executions: 1398765", outputs[1]["report.md"])
        self.assertIn("../coverage-report/html/index.html", outputs[1]["report.html"])
        self.assertNotEqual(outputs[0]["report.md"], outputs[1]["report.md"])

    def test_hazard_with_passing_controls_is_controlled(self):
        rc, err, matrix = self.run_tool([case("A", "req~alpha~2"), case("B", "req~beta~1")], hazards=HAZARD)
        self.assertEqual(rc, 0, err)
        self.assertIn("- hazards: 1, controlled by requirements with passing tests: 1", matrix)
        self.assertIn("| `haz~off-plan~1` | Cut off plan | critical | `req~alpha~2` (covered)<br>"
                      "`req~beta~1` (covered) | controlled |", matrix)

    def test_a_hazard_note_is_not_read_as_controls(self):
        hazards = tracetool.read_hazards(make_project([], hazards=HAZARD)[0] + "/requirements")
        self.assertEqual(hazards["haz~off-plan~1"]["controls"], ["req~alpha~2", "req~beta~1"])
        self.assertEqual(hazards["haz~off-plan~1"]["note"], "a remark, with commas, over two lines.")

    def test_hazard_whose_control_has_no_passing_test_fails(self):
        rc, err, matrix = self.run_tool([case("A", "req~alpha~2"), case("B", "req~beta~1", failure=True)],
                                        hazards=HAZARD)
        self.assertEqual(rc, 1)
        self.assertIn("hazard haz~off-plan~1: control req~beta~1 has no passing test (FAILING)", err)
        self.assertIn("| NOT CONTROLLED |", matrix)

    def test_hazard_without_control_fails(self):
        hazards = HAZARD.replace("Controls: req~alpha~2,\nreq~beta~1\n", "")
        rc, err, matrix = self.run_tool([case("A", "req~alpha~2"), case("B", "req~beta~1")], hazards=hazards)
        self.assertEqual(rc, 1)
        self.assertIn("hazard haz~off-plan~1 has no control", err)
        self.assertIn("| none | NOT CONTROLLED |", matrix)

    def test_hazard_naming_an_unknown_or_outdated_control_fails(self):
        hazards = HAZARD.replace("req~beta~1\n", "req~beta~1, req~gamma~1, req~alpha~1\n")
        rc, err, _ = self.run_tool([case("A", "req~alpha~2"), case("B", "req~beta~1")], hazards=hazards)
        self.assertEqual(rc, 1)
        self.assertIn("hazard haz~off-plan~1: control req~gamma~1 is not a requirement", err)
        self.assertIn("hazard haz~off-plan~1: control req~alpha~1 is outdated (current revision req~alpha~2)",
                      err)

    def test_hazard_without_cause_or_with_an_unknown_severity_fails(self):
        hazards = HAZARD.replace("Cause: a wrong\npoint.\n", "").replace("critical", "bad")
        rc, err, _ = self.run_tool([case("A", "req~alpha~2"), case("B", "req~beta~1")], hazards=hazards)
        self.assertEqual(rc, 1)
        self.assertIn("hazard haz~off-plan~1 has no cause", err)
        self.assertIn("hazard haz~off-plan~1 has severity 'bad', not one of catastrophic", err)

    def test_figures_without_a_report_folder_are_a_usage_error(self):
        with contextlib.redirect_stderr(io.StringIO()), self.assertRaises(SystemExit) as stop:
            tracetool.main(["--results", "x.xml", "--extra", "coverage=100%"])
        self.assertEqual(stop.exception.code, 2)


if __name__ == "__main__":
    unittest.main()
