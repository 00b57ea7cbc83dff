"""Static grasp metrics for one grasp, and the per-hand results table.

    python -m graspopt.evaluate RESULTS.jsonl

`GraspAnalyzer.measure` gives penetration (cm, hand surface samples against the real mesh), the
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
from graspopt.acceptance import FRICTION
from graspopt.cli import UserError, run_main
from graspopt.geometry import tangent_basis
from graspopt.record import PALM
from graspopt.scene import SceneConfig, SceneQuery, build_scene

CONTACT_THRESHOLD_M = 0.002
PATCH_RADIUS_M = 0.004  # force-closure contacts are small patches (see `patch_contacts`)
REGION_POINTS_PER_LINK = 3  # and the region each link lies on (see `region_contacts`)
REGION_SAMPLES_PER_PRIMITIVE = 64


def farthest_points(points: np.ndarray, count: int) -> np.ndarray:
    """Indices of ``count`` of ``points`` (N, 3), each chosen farthest from those before it (the
    first point first); every index when N <= count. Deterministic."""
    if len(points) <= count:
        return np.arange(len(points))
    if count <= 0:
        return np.arange(0)
    chosen = [0]
    distance = np.linalg.norm(points - points[0], axis=1)
    for _ in range(count - 1):
        chosen.append(int(np.argmax(distance)))
        distance = np.minimum(distance, np.linalg.norm(points - points[chosen[-1]], axis=1))
    return np.array(chosen)


def region_contacts(link_points: dict[str, np.ndarray], mesh, annotations, threshold_m: float,
                    per_link: int = REGION_POINTS_PER_LINK) -> list:
    """Force-closure contacts over the region where each annotated link lies on the surface.

    A link flat on a flat face is within ``threshold_m`` of it over a whole patch, and the witness
    point of its closest pair is an arbitrary point of that patch (often a corner of the pad); two
    pads squarely on opposite faces can get witnesses whose connecting line leaves both friction
    cones. So each link's surface samples (``link_points``: link -> (K, 3) in O) within
    ``threshold_m`` of the mesh, thinned to ``per_link`` by `farthest_points`, become contacts at
    their closest mesh points with those faces' outward normals (O frame, metres).
    """
    if not annotations:
        return []
    face_normals = np.asarray(mesh.face_normals)
    samples = [link_points[annotation.link] for annotation in annotations]
    signed, closest, faces = metrics.closest_surface_points(np.vstack(samples), mesh)  # one query for all links
    owner = np.repeat(np.arange(len(samples)), [len(points) for points in samples])  # sample -> annotation
    near = np.abs(signed) <= threshold_m
    contacts = []
    for index, annotation in enumerate(annotations):
        rows = np.flatnonzero(near & (owner == index))
        for i in rows[farthest_points(closest[rows], per_link)]:
            contacts.append(force_closure.Contact(point_O=closest[i], normal_O=face_normals[faces[i]],
                                                  finger=annotation.finger, link=annotation.link, part=annotation.part))
    return contacts


def patch_contacts(annotations, radius_m: float = PATCH_RADIUS_M) -> list:
    """Force-closure contacts: each annotated contact as a patch of four points.

    A link pressed on a surface touches it over a patch, which resists torsion about the contact
    normal as a soft finger does; a single point with a linearised cone cannot (two opposing
    point contacts never reach force closure). Each contact becomes its witness point plus
    three points on a ``radius_m`` circle in the tangent plane, all with the same normal.
    """
    contacts = []
    for annotation in annotations:
        normal = np.asarray(annotation.normal_O, float)
        u, v = tangent_basis(normal)
        offsets = [np.zeros(3)] + [radius_m * (np.cos(a) * u + np.sin(a) * v) for a in (0.0, 2.094, 4.189)]
        for offset in offsets:
            contacts.append(force_closure.Contact(
                point_O=np.asarray(annotation.point_O, float) + offset, normal_O=normal,
                finger=annotation.finger, link=annotation.link, part=annotation.part))
    return contacts


class GraspAnalyzer:
    """Measures grasps of one hand on one object; its Drake scene is built once.

    Contacts are exact: Drake's signed distance between each hand collision primitive and each
    convex piece of the object (the pieces tile the mesh); the contact normal is the mesh's
    outward face normal at the witness point. Force closure is measured on each contact link's
    witness patch and on the region where the link lies within the threshold of the surface
    (`closure_contacts`). Penetration is two-sided: 512 hand surface samples
    against the real mesh, and the object's probe points against the hand's primitives
    (`graspopt.metrics.two_sided_penetration`).
    """

    def __init__(self, spec, obj, query: SceneQuery | None = None, kinematics=None):
        from graspopt.hands import HandKinematics

        self.spec = spec
        self.object = obj
        self.mesh = obj.mesh
        self.query = query or SceneQuery(build_scene(spec, obj, SceneConfig(mode="optimization")))
        self.kinematics = kinematics or HandKinematics(spec)

    def contacts(self, X_OH, q: np.ndarray, threshold_m: float = CONTACT_THRESHOLD_M) -> list:
        """One `metrics.ContactAnnotation` per hand link within ``threshold_m`` of the object."""
        closest: dict[str, object] = {}
        for pair in self.query.hand_object_distances(X_OH, q, threshold_m):
            if pair.distance_m <= threshold_m and (pair.link not in closest or pair.distance_m < closest[pair.link].distance_m):
                closest[pair.link] = pair
        if not closest:
            return []
        pairs = list(closest.values())
        points = np.array([pair.p_O_object for pair in pairs])
        _, _, faces = metrics.closest_surface_points(points, self.mesh)
        normals = np.asarray(self.mesh.face_normals)[faces]
        return [
            metrics.ContactAnnotation(
                link=pair.link, finger=self.spec.finger_of_link(pair.link) or PALM, part=pair.part,
                point_O=pair.p_O_object, normal_O=normal, distance_m=pair.distance_m)
            for pair, normal in zip(pairs, normals)
        ]

    def closure_contacts(self, X_OH, q: np.ndarray, annotations, threshold_m: float = CONTACT_THRESHOLD_M) -> list:
        """The contacts force closure is measured on: each annotated link's witness point as a
        patch (`patch_contacts`) and the region it lies on (`region_contacts`)."""
        link_points = {} if not annotations else self.kinematics.sample_link_surface_points(
            X_OH, q, points_per_geometry=REGION_SAMPLES_PER_PRIMITIVE)
        return patch_contacts(annotations) + region_contacts(link_points, self.mesh, annotations, threshold_m)

    def penetration(self, X_OH, q: np.ndarray) -> "metrics.Penetration":
        """Two-sided penetration (`graspopt.metrics.Penetration`) of the grasp, cm."""
        return metrics.grasp_penetration(self.kinematics, X_OH, q, self.mesh)

    def measure(self, X_OH, q: np.ndarray, *, contact_threshold_m: float = CONTACT_THRESHOLD_M,
                friction: float = FRICTION) -> dict[str, Any]:
        """penetration_cm (two-sided: the larger of penetration_hand_in_object_cm and
        penetration_object_in_hand_cm), contacts (finger -> part), contact_details, num_contacts,
        epsilon, fc_residual."""
        annotations = self.contacts(X_OH, q, contact_threshold_m)
        closure = force_closure.evaluate_force_closure(
            self.closure_contacts(X_OH, q, annotations, contact_threshold_m),
            force_closure.ForceClosureConfig(friction=friction), center_O=np.asarray(self.object.com_O, float))
        penetration = self.penetration(X_OH, q)
        return {
            "penetration_cm": float(penetration.cm),
            "penetration_hand_in_object_cm": float(penetration.hand_in_object_cm),
            "penetration_object_in_hand_cm": float(penetration.object_in_hand_cm),
            "contacts": metrics.finger_part_map(annotations),
            "contact_details": [
                {key: (value.tolist() if isinstance(value, np.ndarray) else value) for key, value in asdict(a).items()}
                for a in annotations
            ],
            "num_contacts": len(annotations),
            "epsilon": float(closure.epsilon),
            "fc_residual": float(closure.residual),
        }


def passed(metrics: dict[str, Any]) -> bool | None:
    """Did the grasp pass: its verification's result; False for a proposal whose refinement failed
    (it was never the refined grasp); None when nothing was graded."""
    if "verification" in metrics:
        return bool(metrics["verification"]["passed"])
    if metrics.get("refine", {}).get("success") is False:
        return False
    return None


def summarize(results: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per-hand rows: grasps, success rate, mean/max penetration (cm), mean contacts, median epsilon.

    Suc counts a proposal whose refinement failed as a failure; ``refined`` is the share of
    refinement attempts that succeeded (None when nothing was refined). Penetration, contacts and
    epsilon describe the grasps delivered: a record whose refinement failed keeps its input pose,
    so it is left out of them."""
    by_hand: dict[str, list[dict]] = {}
    for data in results:
        by_hand.setdefault(data["hand"], []).append(data.get("metrics", {}))
    rows = []
    for hand in sorted(by_hand):
        rows_metrics = by_hand[hand]
        verified = [p for p in map(passed, rows_metrics) if p is not None]
        refined = [m["refine"]["success"] for m in rows_metrics if "refine" in m]
        delivered = [m for m in rows_metrics if m.get("refine", {}).get("success", True)]
        penetration = [m["penetration_cm"] for m in delivered if "penetration_cm" in m]
        contacts = [m["num_contacts"] for m in delivered if "num_contacts" in m]
        epsilon = [m["epsilon"] for m in delivered if "epsilon" in m]
        rows.append(
            {
                "hand": hand,
                "grasps": len(rows_metrics),
                "suc": (sum(verified) / len(verified)) if verified else float("nan"),
                "refined": (sum(refined) / len(refined)) if refined else None,
                "pen_mean_cm": statistics.fmean(penetration) if penetration else float("nan"),
                "pen_max_cm": max(penetration) if penetration else float("nan"),
                "contacts_mean": statistics.fmean(contacts) if contacts else float("nan"),
                "epsilon_median": statistics.median(epsilon) if epsilon else float("nan"),
            }
        )
    return rows


UNVERIFIED_NOTE = "-: no verification in these records; run graspopt.verify"


def _cell(value: float, width: int, spec: str, suffix: str = "") -> str:
    """``value`` formatted to ``width`` (``suffix`` included), or "-" when it is missing (nan)."""
    if value is None or not np.isfinite(value):
        return f"{'-':>{width}}"
    return f"{format(value, spec)}{suffix}".rjust(width)


def format_table(rows: list[dict[str, Any]]) -> str:
    """The per-hand table of `summarize` rows; a metric no record carries shows "-", with a note
    when success is missing (records that were never verified)."""
    header = f"{'hand':<10} {'grasps':>6} {'Suc':>6} {'Pen mean cm':>12} {'Pen max cm':>11} {'contacts':>9} {'eps med':>8}"
    lines = [header, "-" * len(header)]
    for row in rows:
        lines.append(" ".join([
            f"{row['hand']:<10}", f"{row['grasps']:>6d}", _cell(row["suc"] * 100, 6, ".1f", "%"),
            _cell(row["pen_mean_cm"], 12, ".3f"), _cell(row["pen_max_cm"], 11, ".3f"),
            _cell(row["contacts_mean"], 9, ".2f"), _cell(row["epsilon_median"], 8, ".4f")]))
    if any(not np.isfinite(row["suc"]) for row in rows):
        lines.append(UNVERIFIED_NOTE)
    return "\n".join(lines)


def read_results(path: Path) -> list[dict[str, Any]]:
    """The records of a results JSONL; bad lines are reported on stderr with their line number.

    Raises:
        UserError: the file is missing, empty, or has no usable line.
    """
    from graspopt.batch import no_records_message

    if not path.is_file():
        raise UserError(f"results file not found: {path}")
    results, errors = [], []
    for line_number, line in enumerate(path.read_text().splitlines(), start=1):
        if not line.strip():
            continue
        try:
            data = json.loads(line)
        except json.JSONDecodeError as error:
            errors.append((line_number, f"invalid JSON ({error.msg})"))
            continue
        if not isinstance(data, dict) or not isinstance(data.get("hand"), str):
            errors.append((line_number, "not a grasp record (no 'hand')"))
        else:
            results.append(data)
    for line_number, message in errors:
        print(f"{path}:{line_number}: skipped: {message}", file=sys.stderr)
    if not results:
        raise UserError(no_records_message(path, errors))
    return results


@run_main
def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m graspopt.evaluate",
        description="Print the per-hand table (Suc, Pen, contacts, epsilon) of verified grasp records.",
        epilog="example: python -m graspopt.evaluate results.jsonl",
    )
    parser.add_argument("results", type=Path, help="JSONL written by `python -m graspopt.verify`")
    parser.add_argument("--json", action="store_true", help="print the rows as JSON")
    args = parser.parse_args(argv)
    rows = summarize(read_results(args.results))
    if args.json:  # a metric no record carries is null (JSON has no NaN)
        rows = [{k: (None if isinstance(v, float) and not np.isfinite(v) else v) for k, v in row.items()} for row in rows]
    print(json.dumps(rows, indent=2) if args.json else format_table(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
