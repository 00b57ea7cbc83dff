"""How far is the `dexgraspbench` protocol from DexGraspBench's own test? Re-verify stored grasps
under four variants of it and count the passes per hand.

    python benchmarks/dexgraspbench_fidelity.py [--dataset data/multigraspset_mini] [--per-hand 20] [--seed 0]

DexGraspBench (the benchmark BODex reports) fixes every object at 0.1 kg and measures the object's
motion from its pose before the squeeze; the project's `dexgraspbench` protocol keeps the object's
own mass and measures from the squeezed pose (`graspopt.protocols.Protocol.motion_from`,
``object_mass_kg``). Everything else (gravity off, reset per direction, 10 m/s^2 x mass for 2 s in
six directions, 5 cm and 15 deg) is the same in all four variants:

- ``own mass, from squeeze``: the `dexgraspbench` protocol as the project defines it;
- ``0.1 kg, from squeeze``: every object at 0.1 kg (density scaled; shape and centre unchanged);
- ``own mass, from start``: settling during the squeeze counts against the 5 cm / 15 deg;
- ``0.1 kg, from start``: both of DexGraspBench's choices.

Neither last variant is DexGraspBench exactly: its squeeze target comes from its synthesizer's
own squeeze pose, the project's from a fixed offset past the grasp (0.3 rad, 1 cm). The grasps are
a seeded sample of ``--per-hand`` stored grasps per hand from a dataset folder (every one passed
`lift` when it was stored). Prints the commit and a Markdown table: passes per variant with 95 %
Wilson intervals.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from collections import Counter
from itertools import groupby
from pathlib import Path

import numpy as np
from tqdm import tqdm

sys.path.insert(0, str(Path(__file__).resolve().parent))

from common import git_commit, rate_with_interval, table  # noqa: E402

from graspopt.cli import existing_dir, positive_int  # noqa: E402
from graspopt.dataset.tables import load_grasp_rows, row_to_record  # noqa: E402
from graspopt.protocols import DEXGRASPBENCH, Protocol  # noqa: E402
from graspopt.scenecache import get_scene_cache  # noqa: E402
from graspopt.verification import Verifier  # noqa: E402

DGB_OBJECT_MASS_KG = 0.1  # DexGraspBench's evaluation config (config/task/eval.yaml: obj_mass)


def variants() -> dict[str, Protocol]:
    """The four variants, by label; the first is the `dexgraspbench` protocol itself."""
    out = {}
    for mass_label, mass in (("own mass", None), ("0.1 kg", DGB_OBJECT_MASS_KG)):
        for motion_from in ("squeeze", "start"):
            label = f"{mass_label}, from {motion_from}"
            out[label] = dataclasses.replace(DEXGRASPBENCH, name=f"dexgraspbench[{label}]",
                                             object_mass_kg=mass, motion_from=motion_from)
    return out


def sample_rows(dataset: Path, per_hand: int, seed: int) -> list[dict]:
    """Up to ``per_hand`` stored grasps per hand, drawn with ``seed`` (hand, split, record id order)."""
    rows = sorted(load_grasp_rows(dataset), key=lambda r: (r["hand"], r["split"], r["record_id"]))
    rng = np.random.default_rng(seed)
    picked = []
    for hand in sorted({row["hand"] for row in rows}):
        of_hand = [row for row in rows if row["hand"] == hand]
        take = sorted(rng.choice(len(of_hand), size=min(per_hand, len(of_hand)), replace=False).tolist())
        picked += [of_hand[i] for i in take]
    return picked


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--dataset", type=existing_dir, default=Path("data/multigraspset_mini"),
                        help="a dataset folder (graspopt.dataset build output)")
    parser.add_argument("--per-hand", type=positive_int, default=20, help="stored grasps per hand")
    parser.add_argument("--seed", type=int, default=0, help="seed of the grasp sample")
    args = parser.parse_args(argv)

    protocols = variants()
    passes: Counter[tuple[str, str]] = Counter()  # (hand, variant label) -> grasps passed
    counts: Counter[str] = Counter()  # hand -> grasps tried
    records = sorted((row_to_record(row) for row in sample_rows(args.dataset, args.per_hand, args.seed)),
                     key=lambda r: (r.hand, r.object.ref))
    bar = tqdm(total=len(records), desc="re-verifying", unit="grasp")
    for (hand, _), group in groupby(records, key=lambda r: (r.hand, r.object.ref)):
        group = list(group)
        bench = get_scene_cache(hand, group[0].object)
        # One scene per variant and object: the 0.1 kg variants simulate another plant.
        verifiers = {label: Verifier(bench.spec, bench.object, protocol, kinematics=bench.kinematics)
                     for label, protocol in protocols.items()}
        for record in group:
            q = bench.spec.joint_vector(record.joints)
            counts[hand] += 1
            for label, verifier in verifiers.items():
                passes[hand, label] += bool(verifier.verify(record.X_OH(), q).passed)
            bar.update()
    bar.close()

    print(f"commit {git_commit()}; dataset {args.dataset}; {args.per_hand} stored grasps per hand, seed {args.seed}")
    labels = list(protocols)
    body = [[hand, counts[hand], *(rate_with_interval(passes[hand, label], counts[hand]) for label in labels)]
            for hand in sorted(counts)]
    total = sum(counts.values())
    body.append(["all", total, *(rate_with_interval(sum(passes[hand, label] for hand in counts), total)
                                 for label in labels)])
    print(table(["hand", "grasps", *labels], body))
    return 0


if __name__ == "__main__":
    sys.exit(main())
