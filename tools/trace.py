#!/usr/bin/env python3
"""Requirement traceability from test results.

Reads the requirement items in requirements/*.md (OpenFastTrace syntax: a line
`req~name~revision` in back-ticks under a ### heading, with "Needs: impl, utest"),
the `[impl->req~…]` and `[utest->req~…]` tags in the sources, and the JUnit XML
files GoogleTest writes (each test case carrying a "requirements" property), and
writes the matrix requirement → tests → verdict → source locations as Markdown and
HTML. The output holds no times or absolute paths, so it is reproducible.

Hazard items (`haz~name~revision` under a ### heading, with Cause:, Effect:, Severity:,
Controls: and optionally Note: lines, the controls a comma-separated list of requirement IDs that may run over
several lines) extend the matrix to hazard → requirement → test → verdict.

Exit status 1 (with the reasons on stderr) when a requirement has no passing test,
a test names an unknown or outdated requirement, a test carries no requirement, a
test failed or was skipped, a source tag names an unknown requirement, or a
requirement that needs an implementation has no [impl->…] tag, a hazard lacks a cause,
an effect, a severity of the scale or a control, or a hazard's control is unknown, deleted
or has no passing test. Standard library only.

Two outputs:
  * the matrix (--out, committed and compared byte for byte by CI): only what the
    code and the tests determine — requirements, tests, verdicts, source tags and
    their counts;
  * the report (--report, in the build folder, not committed): the same matrix
    with the run's figures (--extra: coverage percentages, fuzz executions, times,
    which may vary from machine to machine or run to run) and links (--link).
The figures are still gated by the tools that produce them; they are only kept
out of the byte-for-byte comparison.
"""

import argparse
import html
import os
import re
import sys
import xml.etree.ElementTree as ET

REQ_LINE = re.compile(r"^`(req~[A-Za-z0-9._-]+~(\d+))`\s*$")
TAG = re.compile(r"\[(impl|utest)->(req~[A-Za-z0-9._-]+~\d+)\]")
ID_PARTS = re.compile(r"^(req~[A-Za-z0-9._-]+)~(\d+)$")
HAZ_LINE = re.compile(r"^`(haz~[A-Za-z0-9._-]+~\d+)`\s*$")
HAZ_FIELDS = ("Cause", "Effect", "Severity", "Controls", "Note")
SEVERITIES = ("catastrophic", "critical", "serious", "minor", "negligible")
SOURCE_DIRS = ("src", "include", "tests", "property_tests", "fuzz", "tools")
SOURCE_EXT = (".cpp", ".hpp", ".h", ".cc", ".py", ".sh")


def markdown_files(folder):
    """(name, path, [(number, line)]) of each .md file in folder, in name order."""
    for name in sorted(os.listdir(folder)):
        if name.endswith(".md"):
            path = os.path.join(folder, name)
            with open(path, encoding="utf-8") as f:
                yield name, path, [(number, raw.rstrip("\n")) for number, raw in enumerate(f, start=1)]


def read_requirements(folder):
    """Returns {id: {title, needs, file, line, deleted}} in document order."""
    reqs = {}
    for name, path, lines in markdown_files(folder):
        title = ""
        current = None
        for number, line in lines:
            if line.startswith("### "):
                title = line[4:].strip()
                current = None
                continue
            m = REQ_LINE.match(line)
            if m:
                current = m.group(1)
                if current in reqs:
                    raise SystemExit(f"trace: {path}:{number}: duplicate requirement {current}")
                reqs[current] = {"title": title, "needs": [], "file": f"{folder}/{name}",
                                 "line": number, "deleted": False}
                continue
            if current and line.startswith("Needs:"):
                reqs[current]["needs"] = [n.strip() for n in line[6:].split(",") if n.strip()]
            if current and line.strip().lower() == "status: deleted":
                reqs[current]["deleted"] = True
    return reqs


def read_hazards(folder):
    """Returns {id: {title, cause, effect, severity, controls, file, line}} in document order."""
    hazards = {}
    for name, path, lines in markdown_files(folder):
        title = ""
        current = None
        field = None
        for number, line in lines:
            if line.startswith("#"):
                title = line.lstrip("#").strip()
                current = field = None
                continue
            m = HAZ_LINE.match(line)
            if m:
                current = m.group(1)
                if current in hazards:
                    raise SystemExit(f"trace: {path}:{number}: duplicate hazard {current}")
                hazards[current] = {"title": title, "cause": "", "effect": "", "severity": "", "note": "",
                                    "controls": [], "file": f"{folder}/{name}", "line": number}
                field = None
                continue
            if not current:
                continue
            if not line.strip():
                field = None
                continue
            key, sep, value = line.partition(":")
            if sep and key in HAZ_FIELDS:
                field = key.lower()
                line = value
            if field == "controls":
                hazards[current]["controls"] += [c.strip() for c in line.split(",") if c.strip()]
            elif field:
                text = hazards[current][field]
                hazards[current][field] = (text + " " + line.strip()).strip()
    return hazards


def scan_tags(root):
    """Returns list of (kind, id, 'path:line') for every tag in the sources."""
    tags = []
    for top in SOURCE_DIRS:
        base = os.path.join(root, top)
        if not os.path.isdir(base):
            continue
        for folder, dirs, files in os.walk(base):
            dirs[:] = sorted(d for d in dirs if d not in ("corpus", "__pycache__"))
            for name in sorted(files):
                path = os.path.join(folder, name)
                if not name.endswith(SOURCE_EXT) and not is_script(path):
                    continue
                rel = os.path.relpath(path, root)
                if rel == os.path.join("tools", "trace.py") or rel.startswith(os.path.join("tools", "tests")):
                    continue  # the tool's own examples are not project tags
                with open(path, encoding="utf-8", errors="replace") as f:
                    for number, line in enumerate(f, start=1):
                        for m in TAG.finditer(line):
                            tags.append((m.group(1), m.group(2), f"{rel}:{number}"))
    return tags


def is_script(path):
    """An executable without a suffix (tools/sawcal-report) that starts with '#!'."""
    if "." in os.path.basename(path) or not os.access(path, os.X_OK):
        return False
    with open(path, "rb") as f:
        return f.read(2) == b"#!"


def read_results(paths):
    """Returns list of dicts {name, verdict, requirements, message} from JUnit XML files."""
    tests = []
    for path in paths:
        try:
            tree = ET.parse(path)
        except (ET.ParseError, OSError) as e:
            raise SystemExit(f"trace: cannot read test results {path}: {e}")
        for case in tree.iter("testcase"):
            name = f"{case.get('classname', '')}.{case.get('name', '')}"
            verdict = "passed"
            message = ""
            failure = case.find("failure")
            error = case.find("error")
            skipped = case.find("skipped")
            if failure is not None or error is not None:
                verdict = "failed"
                node = failure if failure is not None else error
                message = (node.get("message") or "").splitlines()[0] if node.get("message") else ""
            elif skipped is not None or case.get("status") == "notrun" or case.get("result") == "skipped":
                verdict = "skipped"
            reqs = []
            for prop in case.iter("property"):
                if prop.get("name") == "requirements":
                    reqs.extend(r.strip() for r in (prop.get("value") or "").split(",") if r.strip())
            tests.append({"name": name, "verdict": verdict, "requirements": sorted(set(reqs)),
                          "message": message, "file": os.path.basename(path)})
    return sorted(tests, key=lambda t: t["name"])


def latest_revisions(reqs):
    latest = {}
    for rid in reqs:
        base, rev = ID_PARTS.match(rid).groups()
        latest[base] = max(latest.get(base, 0), int(rev))
    return latest


def id_status(rid, reqs, latest):
    """("ok" | "deleted" | "outdated" | "unknown", the current revision's ID or None)."""
    if rid in reqs:
        return ("deleted" if reqs[rid]["deleted"] else "ok"), None
    m = ID_PARTS.match(rid)
    if m and m.group(1) in latest:
        return "outdated", f"{m.group(1)}~{latest[m.group(1)]}"
    return "unknown", None


def analyse(reqs, tags, tests):
    problems = []
    latest = latest_revisions(reqs)

    def check_id(rid, where):
        status, current = id_status(rid, reqs, latest)
        if status == "deleted":
            problems.append(f"{where}: names deleted requirement {rid}")
        elif status == "outdated":
            problems.append(f"{where}: names outdated requirement {rid} (current revision {current})")
        elif status == "unknown":
            problems.append(f"{where}: names unknown requirement {rid}")

    for kind, rid, where in tags:
        check_id(rid, f"{where} [{kind}]")
    for t in tests:
        if not t["requirements"]:
            problems.append(f"test {t['name']} carries no requirement")
        for rid in t["requirements"]:
            check_id(rid, f"test {t['name']}")
        if t["verdict"] == "failed":
            problems.append(f"test {t['name']} failed: {t['message']}")
        if t["verdict"] == "skipped":
            problems.append(f"test {t['name']} was skipped")
    rows = []
    for rid, info in reqs.items():
        if info["deleted"]:
            continue
        verifying = [t for t in tests if rid in t["requirements"]]
        passing = [t for t in verifying if t["verdict"] == "passed"]
        impl = [w for k, r, w in tags if k == "impl" and r == rid]
        utest = [w for k, r, w in tags if k == "utest" and r == rid]
        verdict = "covered" if passing and len(passing) == len(verifying) else "NOT COVERED"
        if "utest" in info["needs"] and not passing:
            problems.append(f"requirement {rid} has no passing test")
        if verifying and len(passing) != len(verifying):
            verdict = "FAILING"
        if "impl" in info["needs"] and not impl:
            problems.append(f"requirement {rid} has no [impl->{rid}] tag in the sources")
            verdict = "NOT IMPLEMENTED" if verdict == "covered" else verdict
        rows.append({"id": rid, "title": info["title"], "tests": verifying, "impl": impl,
                     "utest": utest, "verdict": verdict})
    return rows, problems


def analyse_hazards(hazards, reqs, rows):
    """Returns (hazard rows, problems): each hazard with its controls' verdicts."""
    problems = []
    verdicts = {r["id"]: r["verdict"] for r in rows}
    latest = latest_revisions(reqs)
    out = []
    for hid, info in hazards.items():
        for key in ("cause", "effect"):
            if not info[key]:
                problems.append(f"hazard {hid} has no {key}")
        if info["severity"] not in SEVERITIES:
            problems.append(f"hazard {hid} has severity '{info['severity']}', not one of "
                            f"{', '.join(SEVERITIES)}")
        if not info["controls"]:
            problems.append(f"hazard {hid} has no control")
        controls = []
        for rid in info["controls"]:
            status, current = id_status(rid, reqs, latest)
            if status == "outdated":
                problems.append(f"hazard {hid}: control {rid} is outdated (current revision {current})")
            elif status == "unknown":
                problems.append(f"hazard {hid}: control {rid} is not a requirement")
            elif status == "deleted":
                problems.append(f"hazard {hid}: control {rid} is a deleted requirement")
            if status != "ok":
                controls.append((rid, "DELETED" if status == "deleted" else "UNKNOWN"))
                continue
            verdict = verdicts[rid]
            if verdict != "covered":
                problems.append(f"hazard {hid}: control {rid} has no passing test ({verdict})")
            controls.append((rid, verdict))
        ok = bool(controls) and all(v == "covered" for _, v in controls)
        out.append({"id": hid, "title": info["title"], "severity": info["severity"],
                    "controls": controls, "verdict": "controlled" if ok else "NOT CONTROLLED"})
    return out, problems


def uncontrolling(rows, hazard_rows):
    """The requirements that control no hazard (listed for the reader, not a problem)."""
    named = {rid for h in hazard_rows for rid, _ in h["controls"]}
    return [r["id"] for r in rows if r["id"] not in named]


def write_markdown(path, m, extra, title="Traceability matrix"):
    rows, tests, problems, hazards = m["rows"], m["tests"], m["problems"], m["hazards"]
    passed = sum(1 for t in tests if t["verdict"] == "passed")
    lines = [f"# {title}", "",
             "Generated by `tools/trace.py` from the JUnit XML of the test run; do not edit.", "",
             f"- requirements: {len(rows)}, covered by passing tests: "
             f"{sum(1 for r in rows if r['verdict'] == 'covered')}",
             f"- test cases: {len(tests)}, passed: {passed}, failed or skipped: {len(tests) - passed}"]
    if hazards:
        lines.append(f"- hazards: {len(hazards)}, controlled by requirements with passing tests: "
                     f"{sum(1 for h in hazards if h['verdict'] == 'controlled')}")
    lines.append(f"- problems: {len(problems)}")
    for key, value in extra:
        lines.append(f"- {key}: {value}")
    if hazards:
        lines += ["", "## Hazards", "",
                  "Hazard → the requirements that control it (with their verdicts, from the tests below) "
                  "→ verdict. The hazards are `requirements/hazards.md`.", "",
                  "| hazard | title | severity | controls | verdict |", "|---|---|---|---|---|"]
        for h in hazards:
            cell = "<br>".join(f"`{rid}` ({v})" for rid, v in h["controls"]) or "none"
            lines.append(f"| `{h['id']}` | {h['title']} | {h['severity']} | {cell} | {h['verdict']} |")
        free = m["uncontrolling"]
        lines += ["", f"Requirements that control no listed hazard ({len(free)}, listed for the reader): "
                  + (", ".join(f"`{r}`" for r in free) or "none") + "."]
        lines += ["", "## Requirements", ""]
    else:
        lines.append("")
    lines += ["| requirement | title | verdict | tests | implemented at |", "|---|---|---|---|---|"]
    for r in rows:
        tests_cell = "<br>".join(f"{t['name']} ({t['verdict']})" for t in r["tests"]) or "none"
        impl_cell = "<br>".join(r["impl"]) or "none"
        lines.append(f"| `{r['id']}` | {r['title']} | {r['verdict']} | {tests_cell} | {impl_cell} |")
    if problems:
        lines += ["", "## Problems", ""] + [f"- {p}" for p in problems]
    lines.append("")
    with open(path, "w", encoding="utf-8") as f:
        f.write("\n".join(lines))


def write_html(path, m, extra, links, title="sawcal traceability matrix"):
    rows, tests, problems, hazards = m["rows"], m["tests"], m["problems"], m["hazards"]
    e = html.escape
    out = ["<!DOCTYPE html>", f"<html><head><meta charset='utf-8'><title>{e(title)}</title>",
           "<style>body{font-family:sans-serif}table{border-collapse:collapse}td,th{border:1px solid #999;"
           "padding:4px;vertical-align:top}.bad{background:#fcc}.ok{background:#cfc}</style></head><body>",
           f"<h1>{e(title)}</h1>",
           "<p>Generated by <code>tools/trace.py</code> from the JUnit XML of the test run.</p><ul>"]
    passed = sum(1 for t in tests if t["verdict"] == "passed")
    out.append(f"<li>requirements: {len(rows)}</li><li>test cases: {len(tests)}, passed: {passed}</li>")
    if hazards:
        out.append(f"<li>hazards: {len(hazards)}, controlled: "
                   f"{sum(1 for h in hazards if h['verdict'] == 'controlled')}</li>")
    out.append(f"<li>problems: {len(problems)}</li>")
    for key, value in extra:
        out.append(f"<li>{e(key)}: {e(str(value))}</li>")
    for text, href in links:
        out.append(f"<li><a href='{e(href)}'>{e(text)}</a></li>")
    out.append("</ul>")
    if hazards:
        out.append("<h2>Hazards</h2><table><tr><th>hazard</th><th>title</th><th>severity</th>"
                   "<th>controls</th><th>verdict</th></tr>")
        for h in hazards:
            cls = "ok" if h["verdict"] == "controlled" else "bad"
            cell = "<br>".join(f"<code>{e(rid)}</code> ({e(v)})" for rid, v in h["controls"]) or "none"
            out.append(f"<tr class='{cls}'><td><code>{e(h['id'])}</code></td><td>{e(h['title'])}</td>"
                       f"<td>{e(h['severity'])}</td><td>{cell}</td><td>{e(h['verdict'])}</td></tr>")
        out.append("</table>")
        out.append(f"<p>Requirements that control no listed hazard ({len(m['uncontrolling'])}): "
                   + (", ".join(f"<code>{e(r)}</code>" for r in m["uncontrolling"]) or "none") + ".</p>")
        out.append("<h2>Requirements</h2>")
    out.append("<table><tr><th>requirement</th><th>title</th><th>verdict</th><th>tests</th>"
               "<th>implemented at</th></tr>")
    for r in rows:
        cls = "ok" if r["verdict"] == "covered" else "bad"
        tests_cell = "<br>".join(e(f"{t['name']} ({t['verdict']})") for t in r["tests"]) or "none"
        impl_cell = "<br>".join(e(w) for w in r["impl"]) or "none"
        out.append(f"<tr class='{cls}'><td><code>{e(r['id'])}</code></td><td>{e(r['title'])}</td>"
                   f"<td>{e(r['verdict'])}</td><td>{tests_cell}</td><td>{impl_cell}</td></tr>")
    out.append("</table>")
    if problems:
        out.append("<h2>Problems</h2><ul>" + "".join(f"<li>{e(p)}</li>" for p in problems) + "</ul>")
    out.append("</body></html>\n")
    with open(path, "w", encoding="utf-8") as f:
        f.write("\n".join(out))


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--root", default=".", help="project root")
    parser.add_argument("--requirements", default="requirements")
    parser.add_argument("--results", nargs="+", required=True, help="JUnit XML files")
    parser.add_argument("--out", default="traceability",
                        help="folder of the committed matrix (matrix.md, matrix.html): links and verdicts only")
    parser.add_argument("--report", help="folder of the run's report (report.md, report.html): the matrix "
                        "with --extra figures and --link links; not for committing")
    parser.add_argument("--extra", action="append", default=[], metavar="KEY=VALUE",
                        help="a figure of this run for the report only (repeatable; needs --report)")
    parser.add_argument("--link", action="append", default=[], metavar="TEXT=HREF",
                        help="a link for the HTML report only (repeatable; needs --report)")
    args = parser.parse_args(argv)
    if (args.extra or args.link) and not args.report:
        parser.error("--extra and --link go into the report: give --report DIR")
    reqs = read_requirements(os.path.join(args.root, args.requirements))
    tags = scan_tags(args.root)
    tests = read_results(args.results)
    rows, problems = analyse(reqs, tags, tests)
    hazards, hazard_problems = analyse_hazards(read_hazards(os.path.join(args.root, args.requirements)),
                                               reqs, rows)
    problems += hazard_problems
    m = {"rows": rows, "tests": tests, "problems": problems, "hazards": hazards,
         "uncontrolling": uncontrolling(rows, hazards)}
    extra = [tuple(x.split("=", 1)) for x in args.extra]
    links = [tuple(x.split("=", 1)) for x in args.link]
    os.makedirs(args.out, exist_ok=True)
    write_markdown(os.path.join(args.out, "matrix.md"), m, [])
    write_html(os.path.join(args.out, "matrix.html"), m, [], [])
    if args.report:
        os.makedirs(args.report, exist_ok=True)
        write_markdown(os.path.join(args.report, "report.md"), m, extra,
                       title="Traceability report (this run)")
        write_html(os.path.join(args.report, "report.html"), m, extra, links,
                   title="sawcal traceability report (this run)")
    covered = sum(1 for r in rows if r["verdict"] == "covered")
    controlled = sum(1 for h in hazards if h["verdict"] == "controlled")
    print(f"trace: {len(rows)} requirements, {covered} covered by passing tests; "
          f"{len(tests)} test cases; {len(hazards)} hazards, {controlled} controlled; "
          f"{len(problems)} problems")
    for p in problems:
        print(f"trace: problem: {p}", file=sys.stderr)
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
