"""Self-test of tools/soup.py: the SOUP list's gates can fail."""

import os
import sys
import unittest

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))
import soup  # noqa: E402


def every_package(package):
    return "1.0-1"


LOADED = sorted({(f"lib{p}.so", p) for c in soup.LINKED if "shared" in c["kind"] for p in c["packages"]})


class SoupGates(unittest.TestCase):
    def test_a_machine_with_everything_listed_gives_no_problem(self):
        text, problems = soup.build(every_package, LOADED)
        self.assertEqual(problems, [])
        self.assertIn("| Ceres Solver | static library (libceres.a) in libsawcal_refine | `libceres-dev` 1.0-1 |",
                      text)
        self.assertIn("Listed shared-library packages the program does not load: none.", text)
        self.assertNotIn("NOT LISTED", text)

    def test_a_version_change_changes_the_list(self):
        a, _ = soup.build(every_package, LOADED)
        b, _ = soup.build(lambda p: "1.0-2" if p == "libeigen3-dev" else "1.0-1", LOADED)
        self.assertNotEqual(a, b)
        self.assertIn("`libeigen3-dev` 1.0-2", b)

    def test_a_package_not_installed_is_a_problem(self):
        text, problems = soup.build(lambda p: None if p == "nlohmann-json3-dev" else "1.0-1", LOADED)
        self.assertIn("package nlohmann-json3-dev is not installed", problems)
        self.assertIn("`nlohmann-json3-dev` NOT INSTALLED", text)

    def test_a_loaded_library_no_component_lists_is_a_problem(self):
        text, problems = soup.build(every_package, LOADED + [("libssl.so.3", "libssl3")])
        self.assertIn("sawcal loads libssl.so.3 from package libssl3, which no component lists", problems)
        self.assertIn("| `libssl.so.3` | `libssl3` | NOT LISTED |", text)

    def test_a_listed_library_the_program_does_not_load_is_named(self):
        text, problems = soup.build(every_package, [x for x in LOADED if x[1] != "libmetis5"])
        self.assertEqual(problems, [])
        self.assertIn("does not load: `libmetis5`.", text)


if __name__ == "__main__":
    unittest.main()
