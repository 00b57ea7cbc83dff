"""Median wall time of one `lift` verification per hand, on this machine.

    python benchmarks/verify_speed.py [--grasps 20] [--objects can,mug,bottle]

The grasps are what synthesis hands to the verifier (projected, force-closure-tested proposals on
library objects, passing or failing); each is verified again here, timed on its own. A failing
grasp stops at its first failed phase, so the passing grasps' column is the cost of the full
5.4 s protocol.
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from common import candidate_grasps, median, table  # noqa: E402

from graspopt import hands, objects  # noqa: E402
from graspopt.scenecache import get_scene_cache as get_workbench  # noqa: E402


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--grasps", type=int, default=20, help="grasps per hand")
    parser.add_argument("--objects", default="can,mug,bottle")
    parser.add_argument("--hands", default="all")
    args = parser.parse_args()
    hand_names = hands.list_hands() if args.hands == "all" else args.hands.split(",")
    refs = [objects.make_object(name, 0).object_id for name in args.objects.split(",")]
    rows = []
    for hand in hand_names:
        times, sims, passed, full = [], [], 0, []
        per_object = -(-args.grasps // len(refs))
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
    print(f"# verify_speed: protocol lift, objects {args.objects}, {platform.processor() or platform.machine()}, "
          f"{os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f}")
    print(table(["hand", "grasps", "median wall s", "max wall s", "median wall s of passing (full protocol)",
                 "median sim s", "passed"], rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
