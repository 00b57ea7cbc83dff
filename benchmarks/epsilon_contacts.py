"""How much of "epsilon 0" was the contact model? Ferrari-Canny epsilon of stored grasps on witness
patches alone (the measure before 246b404, which the mini dataset's records store) and with each
contact link's region added (`graspopt.evaluate.GraspAnalyzer.closure_contacts`, the measure since).

    python benchmarks/epsilon_contacts.py GRASPS.jsonl|DATASET_DIR [...] [--hands panda,barrett]

Force closure is measured on the hand links within 2 mm of the object. Until 246b404 each was one
contact: Drake's witness point of the link's closest pair, spread into a 4 mm patch
(`graspopt.evaluate.patch_contacts`). Where a flat pad lies on a flat face the whole overlap is at
distance ~0 and the witness is one arbitrary point of it, often a corner of the pad, so two pads
squarely on opposite faces can get witnesses whose connecting line leaves both friction cones:
epsilon 0 for a grasp in force closure. The measure now adds each link's region
(`graspopt.evaluate.region_contacts`: of its surface samples, those within the same 2 mm, at their
closest mesh points with those faces' normals, thinned by farthest-point sampling).

This re-measures every grasp of the files both ways. Adding contacts can only grow the grasp
wrench space, so a grasp in force closure stays so ("turned 0" should be 0); "turned > 0" counts
grasps that the regions put in closure. Nothing is simulated and no file is changed. Prints
Markdown (Wilson 95 % intervals) and the commit.
"""

from __future__ import annotations

import argparse
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from common import rate_with_interval  # noqa: E402
from graspopt.cli import run_main  # noqa: E402

def epsilons(record) -> tuple[str, float, float]:
    """(hand, epsilon on witness patches alone, epsilon with the regions added) of one stored grasp
    (a `graspopt.record.GraspRecord`)."""
    from graspopt import force_closure
    from graspopt.acceptance import FRICTION
    from graspopt.evaluate import CONTACT_THRESHOLD_M, patch_contacts
    from graspopt.scenecache import get_scene_cache

    cache = get_scene_cache(record.hand, record.object)
    analyzer = cache.analyzer
    X_OH, q = record.X_OH(), cache.spec.joint_vector(record.joints)
    annotations = analyzer.contacts(X_OH, q, CONTACT_THRESHOLD_M)
    config = force_closure.ForceClosureConfig(friction=FRICTION)
    center = np.asarray(analyzer.object.com_O, float)
    with_regions = analyzer.closure_contacts(X_OH, q, annotations, CONTACT_THRESHOLD_M)
    return (record.hand, force_closure.evaluate_force_closure(patch_contacts(annotations), config, center_O=center).epsilon,
            force_closure.evaluate_force_closure(with_regions, config, center_O=center).epsilon)


def table(measured: list[tuple[str, float, float]]) -> str:
    """Markdown: per hand and over all, the grasps with epsilon > 0 each way and how many changed."""
    by_hand: dict[str, list[tuple[float, float]]] = defaultdict(list)
    for hand, witness, regions in measured:
        by_hand[hand].append((witness, regions))
    by_hand["all"] = [pair for hand in sorted(by_hand) for pair in by_hand[hand]]
    lines = ["| hand | grasps | eps > 0, witness patches | eps > 0, + regions (now) | turned > 0 | turned 0 |",
             "|---|---|---|---|---|---|"]
    for hand, pairs in by_hand.items():
        witness = sum(w > 0 for w, _ in pairs)
        regions = sum(r > 0 for _, r in pairs)
        lines.append(f"| {hand} | {len(pairs)} | {rate_with_interval(witness, len(pairs))} | "
                     f"{rate_with_interval(regions, len(pairs))} | {sum(w <= 0 < r for w, r in pairs)} | "
                     f"{sum(r <= 0 < w for w, r in pairs)} |")
    return "\n".join(lines)


def read_grasps(path: Path) -> list:
    """The grasp records of a synthesize grasps.jsonl (bad lines are skipped with a warning) or of a
    dataset folder."""
    from graspopt.dataset import load_records
    from graspopt.record import read_records

    if path.is_dir():
        return load_records(path)
    records, errors = read_records(path)
    for line, error in errors:
        print(f"warning: {path}:{line}: skipped: {error}", file=sys.stderr)
    return [record for _, record in records]


@run_main
def main(argv: list[str] | None = None) -> int:
    from tqdm import tqdm

    from graspopt.evaluate import REGION_POINTS_PER_LINK, REGION_SAMPLES_PER_PRIMITIVE
    from graspopt.provenance import git_commit

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("grasps", type=Path, nargs="+", help="grasps.jsonl files (synthesize's) or dataset folders")
    parser.add_argument("--hands", default=None, help="comma-separated hands (default: every hand in the file)")
    args = parser.parse_args(argv)
    missing = [str(path) for path in args.grasps if not path.exists()]
    if missing:
        parser.error(f"not found: {', '.join(missing)}")
    hands = set(args.hands.split(",")) if args.hands else None
    rows = [record for path in args.grasps for record in read_grasps(path) if hands is None or record.hand in hands]
    measured = [epsilons(record) for record in tqdm(rows, desc="grasps", unit="grasp")]
    print(f"# epsilon_contacts: commit {git_commit()}, {' '.join(map(str, args.grasps))}, {len(rows)} grasps; "
          f"{REGION_POINTS_PER_LINK} region points per link of {REGION_SAMPLES_PER_PRIMITIVE} samples per primitive")
    print(table(measured))
    return 0


if __name__ == "__main__":
    sys.exit(main())
