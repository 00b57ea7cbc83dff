"""Why a (hand, object) pair got no grasp: reasons a user can act on, never a silent zero.

`zero_yield_reason` looks at what is true of the pair before any attempt (is every convex piece
of the object wider than the hand opens?) and at what the attempts met (their most frequent
rejection), and says it in one sentence. Widths and openings are in metres, masses in kg.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from pydrake.math import RigidTransform

_DIRECTIONS = 2000  # seeded unit directions (plus each hull's face normals) for the caliper widths
_WIDE_MARGIN = 1.05  # claim "too wide" only beyond 5 % more than the opening (the widths are estimates)
_REJECTIONS = {
    "no_surface_on_part": "no surface point on the requested part",
    "approach_failed": "the approach missed or collided",
    "too_few_contacts": "too few fingers reached the surface",
    "projection_failed": "the Drake program found no feasible grasp",
    "penetrating": "the grasps penetrated",
    "not_force_closure": "the grasps were not in force closure",
    "off_part": "the fingers left the requested part",
    "wrong_contacts": "the requested finger contacts were not made",
    "failed_verification": "the grasps slipped in the simulated lift",
    "screened_out": "the grasps scored too low to be worth a simulated lift",
}


def opening_m(kinematics) -> float:
    """The hand's widest opening across its closing axis: the spread of the fingertips along
    `HandKinematics.closing_axis_H` at the open pose (the aperture `graspopt.starts` uses)."""
    tips = np.array(list(kinematics.fingertip_positions(RigidTransform(), kinematics.spec.open_pose).values()))
    along = tips @ kinematics.closing_axis_H()
    return float(along.max() - along.min())


def caliper_width_m(vertices: np.ndarray, directions: np.ndarray) -> float:
    """Smallest extent of a point set over unit ``directions`` (K, 3): an estimate, from above,
    of its minimum width."""
    extents = vertices @ directions.T  # (V, K)
    return float((extents.max(axis=0) - extents.min(axis=0)).min())


def narrowest_piece(obj) -> tuple[float, str]:
    """(width m, part) of the object's narrowest convex piece: where a hand has the best chance to
    close across."""
    from scipy.spatial import ConvexHull, QhullError

    rng = np.random.default_rng(0)
    sampled = rng.normal(size=(_DIRECTIONS, 3))
    sampled /= np.linalg.norm(sampled, axis=1, keepdims=True)
    best = (float("inf"), "")
    for piece in obj.convex_pieces:
        vertices = np.asarray(piece.vertices_O, float)
        try:
            normals = ConvexHull(vertices).equations[:, :3]
        except (QhullError, ValueError):  # flat or degenerate piece: it is as thin as it gets
            normals = np.zeros((0, 3))
        width = caliper_width_m(vertices, np.vstack([sampled, normals]))
        best = min(best, (width, piece.part))
    return best


def zero_yield_reason(spec, kinematics, obj, stats: Mapping[str, float]) -> str:
    """One sentence on why no grasp of ``spec``'s hand on ``obj`` was kept.

    Args:
        spec: the hand spec; kinematics: its `graspopt.hands.HandKinematics`.
        obj: the object (its convex pieces and mass).
        stats: the attempt statistics of the pair (attempts and rejection counts).
    """
    opening = opening_m(kinematics)
    width, part = narrowest_piece(obj)
    if width > opening * _WIDE_MARGIN:
        return (f"every part of the object is wider than the {spec.name}'s {opening * 100:.1f} cm opening "
                f"(narrowest: the {part}, about {width * 100:.1f} cm)")
    attempts = int(stats.get("attempts", 0))
    counts = {key: int(stats.get(key, 0)) for key in _REJECTIONS if stats.get(key)}
    if not attempts or not counts:
        return f"no attempt was made ({attempts} attempts)"
    key = max(counts, key=lambda k: (counts[k], k))
    return (f"{attempts} attempts, none kept; most often {_REJECTIONS[key]} ({counts[key]} of {attempts}); "
            f"the object weighs {obj.mass_kg:.3f} kg and its narrowest part ({part}) is about "
            f"{width * 100:.1f} cm across, against a {opening * 100:.1f} cm opening")
