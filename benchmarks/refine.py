"""Refinement benchmark: verified grasps perturbed as a language model's proposals might be, then refined.

    python benchmarks/refine.py --grasps benchmarks/out/synthesis/grasps.jsonl [--per-hand 20]

Each verified grasp is perturbed (position by a random direction of fixed length, orientation by a
random axis of fixed angle; two levels: 1 cm / 10 deg and 3 cm / 30 deg) and refined with
`graspopt.refine.refine_record` (the CLI's path: projection, force-closure acceptance, then `lift`).
Reported per hand and level: fraction refined to penetration <= 1 mm, verification pass rate of the
perturbed grasp and of the refined one, median refine time, and the Chamfer distance (cm, mean
unsquared, 512 hand points) between the refined and the original grasp.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

import numpy as np
from pydrake.common.eigen_geometry import AngleAxis
from pydrake.math import RigidTransform, RotationMatrix

sys.path.insert(0, str(Path(__file__).resolve().parent))

from common import median, table  # noqa: E402

from graspopt import metrics  # noqa: E402
from graspopt.record import RecordError, pose_fields, read_records  # noqa: E402
from graspopt.refine import refine_record  # noqa: E402
from graspopt.workbench import get_workbench  # noqa: E402

LEVELS = ((0.01, 10.0), (0.03, 30.0))


def perturb(X_OH: RigidTransform, shift_m: float, angle_deg: float, rng) -> RigidTransform:
    direction = rng.normal(size=3)
    axis = rng.normal(size=3)
    R = RotationMatrix(AngleAxis(np.radians(angle_deg), axis / np.linalg.norm(axis)))
    return RigidTransform(R.multiply(X_OH.rotation()), X_OH.translation() + shift_m * direction / np.linalg.norm(direction))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--grasps", type=Path, default=Path("benchmarks/out/synthesis/grasps.jsonl"))
    parser.add_argument("--per-hand", type=int, default=20)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    records = [r for _, r in read_records(args.grasps)[0] if r.metrics.get("verification", {}).get("passed")]
    rng = np.random.default_rng(args.seed)
    rows = []
    for hand in sorted({r.hand for r in records}):
        chosen = [r for r in records if r.hand == hand][: args.per_hand]
        for shift, angle in LEVELS:
            refined_ok, before_pass, after_pass, times, chamfers = 0, 0, 0, [], []
            for record in chosen:
                bench = get_workbench(record.hand, record.object.ref)
                q = bench.spec.joint_vector(record.joints)
                X_bad = perturb(record.X_OH(), shift, angle, rng)
                before_pass += bench.verifier("lift").verify(X_bad, q).passed
                position, quaternion = pose_fields(X_bad)
                proposal = record.with_updates(position_m=position, quaternion_wxyz=quaternion, metrics={})
                try:
                    refined = refine_record(proposal, bench)
                except (RecordError, ValueError):
                    continue
                diagnostics = refined.metrics["refine"]
                times.append(diagnostics["time_s"])
                if not diagnostics["success"]:  # a failed refinement is never verified in place of a refined grasp
                    continue
                q_refined = bench.spec.joint_vector(refined.joints)
                refined_ok += refined.metrics["penetration_cm"] <= 0.1
                after_pass += bench.verifier("lift").verify(refined.X_OH(), q_refined).passed
                original_points = bench.kinematics.sample_surface_points(record.X_OH(), q)
                refined_points = bench.kinematics.sample_surface_points(refined.X_OH(), q_refined)
                chamfers.append(metrics.chamfer_distance_cm(original_points, refined_points, squared=False))
            n = max(1, len(chosen))
            rows.append([hand, f"{shift * 100:.0f} cm / {angle:.0f} deg", len(chosen), f"{100 * refined_ok / n:.0f}%",
                         f"{100 * before_pass / n:.0f}%", f"{100 * after_pass / n:.0f}%", median(times), median(chamfers)])
    print(f"# refine: {args.grasps}; seed {args.seed}; {os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f}")
    print(table(["hand", "perturbation", "grasps", "refined to pen <= 1 mm", "lift pass before", "lift pass after",
                 "median refine s", "median Chamfer cm (to original)"], rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
