"""Same seeds, same grasps: a golden of a handful of synthesis batches, to check a refactor changed nothing.

    python benchmarks/same_grasps.py [--out FILE]          # print (and write) the golden
    python benchmarks/same_grasps.py --check benchmarks/golden/same_grasps.json

Runs a few small batches (two hands x two library objects, fixed seeds, one worker, plus one
antipodal-start batch) through the library API `graspopt.synthesize.synthesize` into a temporary
folder and reduces what they produced to JSON: per grasp its record id, wrist position (m, O
frame), quaternion (wxyz), joints (rad or m), contacts and whether it passed verification, and per
(hand, object) the attempt counters (timings excluded). ``sha256`` is taken over that JSON, floats
written with Python's round-trip repr, so equal digests mean bit-identical grasps.
``--check FILE`` compares with a recorded golden and exits 1 on any difference, naming the first.

The check is exact, so it is a same-machine check for the third case: the wrench energy
(`graspopt.quality`) goes through numpy's BLAS, whose kernels (and so the last bits of a sum)
depend on the CPU. The golden was recorded on an AMD EPYC machine (session 11, with the default
screen simulating up to 5 candidates); on another CPU (the session-9 machine against an AMD EPYC
one) the two legacy cases were identical and the third differed by about 1e-5 m in the wrist
positions, one contact label with it, its counters the same. To check a refactor, run the
script on the same machine before and after it (``--out``) and compare the digests.

Re-recorded in session 18 (at the commit after a6a2ee2, digest e2dc0a55...): the force-closure
measure now includes the contact regions (246b404), which changes what synthesis accepts, on
purpose; the golden before it had also fallen behind the summary's ``payload_probe`` (6208165).
Re-recorded in session 19 (digest ae155bd1...): the default program keeps only grasps in force
closure (``min_epsilon`` 0); the two legacy cases, which pin ``min_epsilon: None``, were identical
before and after, the default case's Panda now rejects one of its three attempts as not in force
closure.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # this checkout's packages, not an installed copy

import graspopt  # noqa: F401,E402  (Drake's parser before coacd)
from graspopt import objects
from graspopt.configfile import load_config
from graspopt.record import read_records
from graspopt.synthesize import SynthesisConfig, synthesize

# The legacy program (`graspopt.synthesize.LEGACY_PROGRAM`) as config-file keys.
LEGACY = {"starts": "surface", "program": {"quality": "none"}, "screen": {"candidates": 1}, "min_epsilon": None}
# (hands, object categories (instance seed 0), seed, config-file overrides): one batch per (hand,
# object). The first two cases run the legacy program, the third the default one.
CASES = (
    (("barrett", "panda"), ("can", "mug"), 0, LEGACY),
    (("allegro",), ("box",), 3, {**LEGACY, "starts": "antipodal"}),
    (("jaco", "panda"), ("mug",), 0, {}),
)
ATTEMPTS_PER_BATCH = 3
TIMING_KEYS = ("cpu_s", "wall_s")


def run_cases() -> dict:
    """The golden's content (without its digest): grasps and counters of every case."""
    cases = []
    for hands, categories, seed, overrides in CASES:
        refs = [objects.make_object(category, 0).object_id for category in categories]
        config = load_config({"attempts_per_batch": ATTEMPTS_PER_BATCH, "max_batches": 1, **overrides}, SynthesisConfig)
        with tempfile.TemporaryDirectory(prefix="same-grasps-") as folder:
            # num is above what one batch can keep: every batch runs, exactly max_batches = 1 each.
            summary = synthesize(list(hands), refs, ATTEMPTS_PER_BATCH + 1, seed, Path(folder), config, workers=1,
                                 progress=False)
            records = [record for _, record in read_records(Path(folder) / "grasps.jsonl")[0]]
        grasps = [{
            "record_id": r.record_id,
            "position_m": [float(v) for v in r.position_m],
            "quaternion_wxyz": [float(v) for v in r.quaternion_wxyz],
            "joints": {name: float(value) for name, value in r.joints.items()},
            "contacts": r.contacts,
            "verified": bool(r.metrics["verification"]["passed"]),
        } for r in records]
        stats = [{k: v for k, v in row.items() if k not in TIMING_KEYS} for row in summary["rows"]]
        cases.append({"hands": list(hands), "objects": refs, "seed": seed, "overrides": overrides,
                      "attempts_per_batch": ATTEMPTS_PER_BATCH, "grasps": grasps, "stats": stats})
    return {"cases": cases}


def digest(content: dict) -> str:
    """sha256 of the canonical JSON of ``content`` (sorted keys, round-trip floats)."""
    return hashlib.sha256(json.dumps(content, sort_keys=True).encode()).hexdigest()


def first_difference(a, b, where: str = "") -> str | None:
    """The path of the first place two JSON values differ, with both values, or None."""
    if type(a) is not type(b):
        return f"{where or '/'}: {a!r} != {b!r}"
    if isinstance(a, dict):
        for key in sorted(set(a) | set(b)):
            if key not in a or key not in b:
                return f"{where}/{key}: only in {'golden' if key in a else 'this run'}"
            found = first_difference(a[key], b[key], f"{where}/{key}")
            if found:
                return found
        return None
    if isinstance(a, list):
        if len(a) != len(b):
            return f"{where}: {len(a)} items != {len(b)} items"
        for index, (x, y) in enumerate(zip(a, b)):
            found = first_difference(x, y, f"{where}/{index}")
            if found:
                return found
        return None
    return None if a == b else f"{where}: {a!r} != {b!r}"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                     epilog="example: python benchmarks/same_grasps.py --check "
                                            "benchmarks/golden/same_grasps.json")
    parser.add_argument("--out", type=Path, help="write the golden JSON here")
    parser.add_argument("--check", type=Path, help="compare with this golden; exit 1 on any difference")
    args = parser.parse_args(argv)
    start = time.perf_counter()
    content = run_cases()
    result = {**content, "sha256": digest(content)}
    seconds = time.perf_counter() - start
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        temporary = args.out.with_suffix(args.out.suffix + ".tmp")
        temporary.write_text(json.dumps(result, indent=1, sort_keys=True) + "\n")
        temporary.replace(args.out)
    grasp_count = sum(len(case["grasps"]) for case in content["cases"])
    print(f"{grasp_count} grasps in {seconds:.1f} s; sha256 {result['sha256']}")
    if args.check:
        golden = json.loads(args.check.read_text())
        difference = first_difference(golden.get("cases"), content["cases"], "/cases")
        if difference or golden.get("sha256") != result["sha256"]:
            print(f"DIFFERENT from {args.check}: {difference or 'sha256 differs'}")
            return 1
        print(f"identical to {args.check}")
    elif not args.out:
        print(json.dumps(result, indent=1, sort_keys=True))
    return 0


if __name__ == "__main__":
    sys.exit(main())
