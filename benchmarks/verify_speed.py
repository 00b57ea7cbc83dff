"""What one `lift` verification costs per hand, on this machine.

    python benchmarks/verify_speed.py [--grasps 20] [--objects can,mug,bottle]
    python benchmarks/verify_speed.py --records RUN/grasps.jsonl [--grasps 12]

Without ``--records`` the grasps are what synthesis hands to the verifier (projected,
force-closure-tested proposals on library objects, passing or failing); each is verified again
here, timed on its own. A failing grasp stops at its first failed phase, so the passing grasps'
column is the cost of the full 5.4 s protocol.

``--records`` times kept grasps of a synthesis run instead (a seeded sample of up to ``--grasps``
per hand, every one of which passed `lift` when it was kept). Each verified grasp costs at least
one passing simulation, so the median CPU seconds of a passing lift is a floor under synthesis's
"CPU s per verified grasp" on this machine, whatever the grasp program does before it. Times are
CPU (``time.process_time``, this process and its threads) and wall; the verifier is built before
the clock starts.
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time
from collections import defaultdict
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from common import candidate_grasps, git_commit, median, table  # noqa: E402

from graspopt import hands, objects  # noqa: E402
from graspopt.record import read_records  # noqa: E402
from graspopt.scenecache import get_scene_cache as get_workbench  # noqa: E402


def header(source: str) -> str:
    return (f"# verify_speed: commit {git_commit()}, protocol lift, {source}, "
            f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f}")


def candidates_table(hand_names: list[str], object_names: list[str], count: int) -> str:
    refs = [objects.make_object(name, 0).object_id for name in object_names]
    rows = []
    for hand in hand_names:
        times, sims, passed, full = [], [], 0, []
        per_object = -(-count // len(refs))
        for ref in refs:
            verifier = get_workbench(hand, ref).verifier("lift")
            for X_OH, q, _ in candidate_grasps(hand, ref, per_object):
                start = time.perf_counter()
                result = verifier.verify(X_OH, q)
                times.append(time.perf_counter() - start)
                sims.append(result.sim_time_s)
                passed += result.passed
                if result.passed:
                    full.append(times[-1])
        rows.append([hand, len(times), median(times), max(times), median(full), median(sims), f"{passed}/{len(times)}"])
    return table(["hand", "grasps", "median wall s", "max wall s", "median wall s of passing (full protocol)",
                  "median sim s", "passed"], rows)


def records_table(path: str, hand_names: list[str] | None, count: int, seed: int = 0) -> str:
    """Per hand: CPU and wall seconds of re-verifying a seeded sample of kept grasps."""
    records, _ = read_records(path)
    by_hand = defaultdict(list)
    for _, record in records:
        if hand_names is None or record.hand in hand_names:
            by_hand[record.hand].append(record)
    rng = np.random.default_rng(seed)
    rows = []
    for hand in sorted(by_hand):
        kept = by_hand[hand]
        sample = [kept[i] for i in sorted(rng.choice(len(kept), min(count, len(kept)), replace=False))]
        cpu, wall, passed = [], [], 0
        for record in sample:
            bench = get_workbench(hand, record.object)
            verifier = bench.verifier("lift")  # built (once per object) before the clock starts
            q = bench.spec.joint_vector(record.joints)
            cpu_start, wall_start = time.process_time(), time.perf_counter()
            result = verifier.verify(record.X_OH(), q)
            cpu.append(time.process_time() - cpu_start)
            wall.append(time.perf_counter() - wall_start)
            passed += result.passed
        rows.append([hand, len(sample), len({r.object.ref for r in sample}), f"{passed}/{len(sample)}", median(cpu),
                     float(np.percentile(cpu, 25)), float(np.percentile(cpu, 75)), median(wall)])
    over_hands = median([row[4] for row in rows])
    return (table(["hand", "kept grasps timed", "objects", "pass again", "median CPU s (the floor)",
                   "CPU p25", "CPU p75", "median wall s"], rows)
            + f"\n\nmedian over hands of the per-hand floor: {over_hands:.3f} CPU s per verified grasp")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--grasps", type=int, default=20, help="grasps per hand")
    parser.add_argument("--objects", default="can,mug,bottle", help="library categories (without --records)")
    parser.add_argument("--hands", default="all")
    parser.add_argument("--records", help="time kept grasps of this grasps.jsonl instead of fresh candidates")
    args = parser.parse_args()
    if args.grasps < 1:
        parser.error("--grasps must be >= 1")
    if args.records:
        if not Path(args.records).is_file():
            parser.error(f"--records: no such file {args.records}")
        print(header(f"kept grasps of {args.records}, <= {args.grasps} per hand (seed 0)"))
        print(records_table(args.records, None if args.hands == "all" else args.hands.split(","), args.grasps))
        return 0
    hand_names = hands.list_hands() if args.hands == "all" else args.hands.split(",")
    print(header(f"candidates on {args.objects}"))
    print(candidates_table(hand_names, args.objects.split(","), args.grasps))
    return 0


if __name__ == "__main__":
    sys.exit(main())
