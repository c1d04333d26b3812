#!/usr/bin/python3
"""Checks the JSON Schemas in schemas/ against the files sawcal reads and writes.

Usage: /usr/bin/python3 tools/validate_schemas.py SAWCAL_EXECUTABLE OUTDIR

Checks that every schema is a valid draft 2020-12 schema, validates the bundled
examples, runs SAWCAL_EXECUTABLE to write a result of every kind, an acceptance
file, a simulated session and truth, and a fault script (which `sawcal acquire`
must accept) into OUTDIR and validates each, then checks that the schemas refuse
a few files the C++ readers refuse. Prints one line per file; on the first
failure prints the validator's message (JSON path and reason) and exits 1.

Debian's python3-jsonschema (4.10) and the standard library only."""

import copy
import json
import math
import os
import subprocess
import sys

from jsonschema import Draft202012Validator
from jsonschema.exceptions import best_match

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SCHEMA_DIR = os.path.join(ROOT, "schemas")
KINDS = ("session", "result", "faults", "acceptance", "truth")


class Failure(Exception):
    pass


def shown(path):
    """A path as given relative to the current folder when it is inside it."""
    rel = os.path.relpath(path)
    return path if rel.startswith("..") else rel


def strict_pairs(pairs):
    out = {}
    for key, value in pairs:
        if key in out:
            raise ValueError(f"key {key!r} appears more than once in its object")
        out[key] = value
    return out


def strict_float(text):
    x = float(text)
    if not math.isfinite(x):
        raise ValueError(f"number {text} is not finite")
    return x


def refuse_constant(name):
    raise ValueError(f"{name} is not JSON")


def load(path):
    """Reads JSON as strictly as sawcal's reader does (no duplicate keys, NaN or overflow)."""
    try:
        with open(path, encoding="utf-8") as f:
            return json.load(f, object_pairs_hook=strict_pairs, parse_float=strict_float,
                             parse_constant=refuse_constant)
    except (OSError, ValueError) as e:
        raise Failure(f"{shown(path)}: $: cannot read: {e}") from None


def save(path, doc):
    with open(path, "w", encoding="utf-8") as f:
        json.dump(doc, f, indent=1)
        f.write("\n")


def first_error(validator, doc):
    return best_match(validator.iter_errors(doc))


def describe(error):
    """The error's JSON path and reason, a long echo of the instance cut short."""
    message = error.message
    if len(message) > 160:
        message = f"{message[:120]}... (fails {error.validator}: {json.dumps(error.validator_value)[:80]})"
    return f"{error.json_path}: {message}"


def validate(validators, kind, doc, label):
    error = first_error(validators[kind], doc)
    if error is not None:
        raise Failure(f"{kind} {label}: {describe(error)}")
    print(f"schemas: OK {kind} {label}")


def validate_file(validators, kind, path):
    validate(validators, kind, load(path), shown(path))


def refuse(validators, kind, doc, label):
    error = first_error(validators[kind], doc)
    if error is None:
        raise Failure(f"{kind} {label}: the schema accepts it, but the reader refuses it")
    print(f"schemas: OK {kind} refuses {label} ({describe(error)})")


def run(sawcal, args, allowed, stdout_path=None):
    """Runs sawcal with args; its exit code must be in allowed."""
    command = [sawcal] + args
    try:
        out = subprocess.run(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, check=False)
    except OSError as e:
        raise Failure(f"{' '.join(command)}: cannot run: {e}") from None
    if out.returncode not in allowed:
        raise Failure(f"{' '.join(command)}: exit {out.returncode} (expected {' or '.join(map(str, allowed))}): "
                      f"{out.stderr.decode('utf-8', 'replace').strip()}")
    if stdout_path is not None:
        with open(stdout_path, "wb") as f:
            f.write(out.stdout)
    return out.returncode


def point_arg(p):
    return ",".join(f"{x:.9f}" for x in p)


def main(argv):
    if len(argv) != 3:
        print("usage: validate_schemas.py SAWCAL_EXECUTABLE OUTDIR", file=sys.stderr)
        return 64
    sawcal = os.path.abspath(argv[1])
    outdir = argv[2]
    os.makedirs(outdir, exist_ok=True)
    example_session = os.path.join(ROOT, "examples", "session.json")
    example_truth = os.path.join(ROOT, "examples", "truth.json")

    def out(name):
        return os.path.join(outdir, name)

    # 1. the schemas themselves
    validators = {}
    for kind in KINDS:
        path = os.path.join(SCHEMA_DIR, f"{kind}.schema.json")
        schema = load(path)
        try:
            Draft202012Validator.check_schema(schema)
        except Exception as e:  # SchemaError
            raise Failure(f"{shown(path)}: {getattr(e, 'json_path', '$')}: not a valid schema: "
                          f"{getattr(e, 'message', e)}") from None
        if schema.get("$schema") != "https://json-schema.org/draft/2020-12/schema":
            raise Failure(f"{shown(path)}: $schema: not draft 2020-12")
        validators[kind] = Draft202012Validator(schema)
        print(f"schemas: OK schema {shown(path)}")

    # 2. the bundled examples
    validate_file(validators, "session", example_session)
    validate_file(validators, "truth", example_truth)

    # 3. what sawcal writes (calibrate on the example is computed but not accepted: exit 5)
    judged = (0, 5)
    run(sawcal, ["calibrate", example_session, "-o", out("calibrate.json")], judged)
    validate_file(validators, "result", out("calibrate.json"))
    run(sawcal, ["calibrate", example_session, "--estimator", "joint", "-o", out("calibrate-joint.json")], judged)
    validate_file(validators, "result", out("calibrate-joint.json"))
    run(sawcal, ["calibrate", example_session, "--estimator", "stepwise", "-o", out("calibrate-stepwise.json")],
        judged)
    validate_file(validators, "result", out("calibrate-stepwise.json"))
    # Without pivot samples (the probe tip given by the session) the pivot point is written null.
    no_pivot = load(example_session)
    del no_pivot["pivot"]
    no_pivot["probe_tip"] = load(out("calibrate.json"))["probe_tip"]
    save(out("session-without-pivot.json"), no_pivot)
    run(sawcal, ["calibrate", out("session-without-pivot.json"), "-o", out("calibrate-without-pivot.json")], judged)
    if load(out("calibrate-without-pivot.json")).get("tracker_p_pivot", 0) is not None:
        raise Failure(f"{shown(out('calibrate-without-pivot.json'))}: $.tracker_p_pivot: expected null")
    validate_file(validators, "result", out("calibrate-without-pivot.json"))
    run(sawcal, ["pivot", example_session, "-o", out("pivot.json")], judged)
    validate_file(validators, "result", out("pivot.json"))
    run(sawcal, ["hand-eye", example_session, "-o", out("hand-eye.json")], judged)
    validate_file(validators, "result", out("hand-eye.json"))
    teeth = load(out("calibrate.json"))["teeth"]
    run(sawcal, ["frame", "--p1", point_arg(teeth["p1"]["flange_p"]), "--p2", point_arg(teeth["p2"]["flange_p"]),
                 "--p3", point_arg(teeth["p3"]["flange_p"]), "-o", out("frame.json")], judged)
    validate_file(validators, "result", out("frame.json"))
    run(sawcal, ["calibrate", "--print-acceptance"], (0,), stdout_path=out("acceptance.json"))
    validate_file(validators, "acceptance", out("acceptance.json"))
    run(sawcal, ["simulate-session", "-o", out("simulated-session.json"), "--truth", out("simulated-truth.json")],
        (0,))
    validate_file(validators, "session", out("simulated-session.json"))
    validate_file(validators, "truth", out("simulated-truth.json"))

    # A fault script using every key (the repository has none as a file, only in its tests' sources);
    # the real reader must accept it: acquire completes (0) or stops on the scripted disconnect (4), never 2.
    faults = {
        "schema": "sawcal.faults.v1",
        "tracker": [
            {"kind": "hide", "tool": "marker", "first_frame": 40, "last_frame": 60},
            {"kind": "drop", "first_frame": 100, "last_frame": 104},
            {"kind": "stale", "first_frame": 200},
            {"kind": "nan", "tool": "probe", "first_frame": 300, "last_frame": 310},
            {"kind": "disconnect", "first_frame": 4000000000},
        ],
        "arm": {"refuse_moves": [7, 12], "disconnect_at_move": 100000},
        "operator": {"wobble_frames": 30},
    }
    save(out("faults.json"), faults)
    validate_file(validators, "faults", out("faults.json"))
    for name in ("acquired-session.json", "acquired-truth.json"):
        if os.path.exists(out(name)):
            os.remove(out(name))  # acquire resumes an existing session
    run(sawcal, ["acquire", "--simulated", "--quiet", "--faults", out("faults.json"), "-o", out("acquired-session.json"),
                 "--truth", out("acquired-truth.json")], (0, 4))
    print(f"schemas: OK sawcal acquire accepts {shown(out('faults.json'))}")
    validate_file(validators, "session", out("acquired-session.json"))
    validate_file(validators, "truth", out("acquired-truth.json"))

    # 4. files the readers refuse must be refused by the schemas, and one they accept accepted
    session = load(example_session)
    bad = copy.deepcopy(session)
    bad["schema"] = "sawcal.session.v2"
    refuse(validators, "session", bad, "a session with schema sawcal.session.v2")
    bad = copy.deepcopy(session)
    del bad["hand_eye"][0]["base_T_flange"][3]
    refuse(validators, "session", bad, "a session with a pose of 3 rows (hand_eye[0].base_T_flange)")
    extra = copy.deepcopy(session)
    extra["operator_note"] = "keys not listed are ignored by the session reader"
    validate(validators, "session", extra, "a session with an unknown top-level key (the reader ignores it)")
    result = load(out("calibrate.json"))
    bad = copy.deepcopy(result)
    bad["accepted"] = "false"
    refuse(validators, "result", bad, "a result with \"accepted\" as a string")
    bad = copy.deepcopy(result)
    bad["flange_T_saw"] = bad["flange_T_saw"][:3]
    refuse(validators, "result", bad, "a result with a pose of 3 rows (flange_T_saw)")
    bad = copy.deepcopy(load(out("pivot.json")))
    bad["tracker_p_pivot"] = None
    refuse(validators, "result", bad, "a pivot result with a null pivot point")
    bad = copy.deepcopy(load(out("acceptance.json")))
    bad["limits"]["tcp_r95"]["limits"] = 1
    refuse(validators, "acceptance", bad, "an acceptance file with an unknown key")
    bad = copy.deepcopy(faults)
    bad["trackers"] = []
    refuse(validators, "faults", bad, "a fault script with an unknown top-level key")
    return 0


if __name__ == "__main__":
    try:
        sys.exit(main(sys.argv))
    except Failure as failure:
        print(f"schemas: FAIL {failure}", file=sys.stderr)
        sys.exit(1)
