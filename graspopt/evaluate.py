"""Static grasp metrics for one grasp, and the per-hand results table.

    python -m graspopt.evaluate RESULTS.jsonl

`grasp_metrics` measures penetration (cm, hand surface samples against the real mesh), the
contact annotation (which link/finger touches which part) and force closure (Clarabel QP residual
and Ferrari-Canny epsilon). `summarize` / `format_table` turn verified records into the table
(Suc, mean/max Pen, contacts, epsilon) per hand.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np

from graspopt import force_closure, metrics

CONTACT_THRESHOLD_M = 0.002
PATCH_POINTS_PER_LINK = 4  # force-closure contacts per touching link (a patch, not a point)


def patch_contacts(link_points: dict[str, np.ndarray], link_fingers: dict[str, str], mesh, threshold_m: float,
                   points_per_link: int = PATCH_POINTS_PER_LINK) -> list:
    """Force-closure contacts: up to ``points_per_link`` spread-out surface points per touching link.

    A link pressed on a surface touches it over a patch; several points of the patch let the
    linearised-cone model resist torsion about the contact normal, as a soft finger does. Points
    are chosen by farthest-point selection among the link's samples within ``threshold_m``.
    """
    contacts = []
    face_normals = np.asarray(mesh.face_normals)
    for link, points in link_points.items():
        signed, closest, faces = metrics.closest_surface_points(points, mesh)
        near = np.flatnonzero(signed <= threshold_m)
        if len(near) == 0:
            continue
        chosen = [near[np.argmin(signed[near])]]
        while len(chosen) < min(points_per_link, len(near)):
            gaps = np.min(np.linalg.norm(closest[near][:, None] - closest[chosen][None], axis=2), axis=1)
            if gaps.max() < 1e-3:
                break
            chosen.append(near[int(np.argmax(gaps))])
        for index in chosen:
            contacts.append(force_closure.Contact(
                point_O=closest[index], normal_O=face_normals[faces[index]], finger=link_fingers[link], link=link))
    return contacts


def grasp_metrics(
    kinematics,
    obj,
    X_OH,
    q: np.ndarray,
    *,
    contact_threshold_m: float = CONTACT_THRESHOLD_M,
    friction: float = 0.6,
) -> dict[str, Any]:
    """Penetration, contacts and force closure of a posed hand on an object.

    Args:
        kinematics: `graspopt.hands.HandKinematics` of the grasp's hand.
        obj: `graspopt.objects.ObjectInstance` (frame O).
        X_OH: wrist pose (RigidTransform, H in O).
        q: joints in hand-spec order (rad or m).
        contact_threshold_m: a link within this distance of the surface is in contact.
        friction: friction coefficient for the force-closure test.

    Returns:
        penetration_cm, contacts (finger -> part), contact_details (list of dicts),
        num_contacts, epsilon (Ferrari-Canny, L1), fc_residual (QP residual).
    """
    mesh = obj.mesh
    hand_points = kinematics.sample_surface_points(X_OH, q)
    link_points = kinematics.sample_link_surface_points(X_OH, q)
    link_fingers = {link: kinematics.spec.finger_of_link(link) or "palm" for link in link_points}
    annotations = metrics.annotate_contacts(
        link_points, link_fingers, mesh, obj.face_labels, obj.part_names, threshold_m=contact_threshold_m
    )
    contacts = patch_contacts(link_points, link_fingers, mesh, contact_threshold_m)
    closure = force_closure.evaluate_force_closure(
        contacts, force_closure.ForceClosureConfig(friction=friction), center_O=np.asarray(obj.com_O, float)
    )
    return {
        "penetration_cm": float(metrics.penetration_depth_cm(hand_points, mesh)),
        "contacts": metrics.finger_part_map(annotations),
        "contact_details": [
            {key: (value.tolist() if isinstance(value, np.ndarray) else value) for key, value in asdict(a).items()}
            for a in annotations
        ],
        "num_contacts": len(annotations),
        "epsilon": float(closure.epsilon),
        "fc_residual": float(closure.residual),
    }


def summarize(results: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per-hand rows: grasps, success rate, mean/max penetration (cm), mean contacts, median epsilon."""
    by_hand: dict[str, list[dict]] = {}
    for data in results:
        by_hand.setdefault(data["hand"], []).append(data.get("metrics", {}))
    rows = []
    for hand in sorted(by_hand):
        rows_metrics = by_hand[hand]
        verified = [m["verification"]["passed"] for m in rows_metrics if "verification" in m]
        penetration = [m["penetration_cm"] for m in rows_metrics if "penetration_cm" in m]
        contacts = [m["num_contacts"] for m in rows_metrics if "num_contacts" in m]
        epsilon = [m["epsilon"] for m in rows_metrics if "epsilon" in m]
        rows.append(
            {
                "hand": hand,
                "grasps": len(rows_metrics),
                "suc": (sum(verified) / len(verified)) if verified else float("nan"),
                "pen_mean_cm": statistics.fmean(penetration) if penetration else float("nan"),
                "pen_max_cm": max(penetration) if penetration else float("nan"),
                "contacts_mean": statistics.fmean(contacts) if contacts else float("nan"),
                "epsilon_median": statistics.median(epsilon) if epsilon else float("nan"),
            }
        )
    return rows


def format_table(rows: list[dict[str, Any]]) -> str:
    header = f"{'hand':<10} {'grasps':>6} {'Suc':>6} {'Pen mean cm':>12} {'Pen max cm':>11} {'contacts':>9} {'eps med':>8}"
    lines = [header, "-" * len(header)]
    for row in rows:
        lines.append(
            f"{row['hand']:<10} {row['grasps']:>6d} {row['suc'] * 100:>5.1f}% {row['pen_mean_cm']:>12.3f} "
            f"{row['pen_max_cm']:>11.3f} {row['contacts_mean']:>9.2f} {row['epsilon_median']:>8.4f}"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m graspopt.evaluate",
        description="Print the per-hand table (Suc, Pen, contacts, epsilon) of verified grasp records.",
        epilog="example: python -m graspopt.evaluate results.jsonl",
    )
    parser.add_argument("results", type=Path, help="JSONL written by `python -m graspopt.verify`")
    parser.add_argument("--json", action="store_true", help="print the rows as JSON")
    args = parser.parse_args(argv)
    if not args.results.is_file():
        print(f"error: results file not found: {args.results}", file=sys.stderr)
        return 2
    results, bad = [], []
    for line_number, line in enumerate(args.results.read_text().splitlines(), start=1):
        if line.strip():
            try:
                results.append(json.loads(line))
            except json.JSONDecodeError as error:
                bad.append(line_number)
                print(f"{args.results}:{line_number}: skipped: invalid JSON ({error.msg})", file=sys.stderr)
    rows = summarize(results)
    print(json.dumps(rows, indent=2) if args.json else format_table(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
