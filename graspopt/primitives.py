"""Exact signed distance from points to the hands' collision primitives, in numpy.

The hands' collision geometry is made of Drake primitives (box, sphere, capsule, cylinder; see
`graspopt.hands.HandKinematics.collision_geometries`). This module answers "how deep inside the
hand is this point" for many points at once, which the object-in-hand half of the two-sided
penetration measure (`graspopt.metrics.Penetration`) needs. Distances are in metres, NEGATIVE
INSIDE and positive outside (the convention of `graspopt.metrics`), and match Drake's
`QueryObject.ComputeSignedDistanceToPoint` (a test checks it).

Frames: ``p_G`` are points in a primitive's geometry frame G (Drake's convention: box centred at
G, cylinders and capsules along G's z axis, centred at G).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.geometry import Box, Capsule, Cylinder, Shape, Sphere
from pydrake.math import RigidTransform


def _box(half: np.ndarray, p: np.ndarray) -> np.ndarray:
    q = np.abs(p) - half
    outside = np.linalg.norm(np.maximum(q, 0.0), axis=1)
    inside = np.minimum(q.max(axis=1), 0.0)
    return outside + inside


def _capsule(radius: float, length: float, p: np.ndarray) -> np.ndarray:
    z = np.clip(p[:, 2], -length / 2, length / 2)
    axis_point = np.zeros_like(p)
    axis_point[:, 2] = z
    return np.linalg.norm(p - axis_point, axis=1) - radius


def _cylinder(radius: float, length: float, p: np.ndarray) -> np.ndarray:
    radial = np.linalg.norm(p[:, :2], axis=1) - radius
    axial = np.abs(p[:, 2]) - length / 2
    q = np.stack([radial, axial], axis=1)
    return np.linalg.norm(np.maximum(q, 0.0), axis=1) + np.minimum(q.max(axis=1), 0.0)


def signed_distance(shape: Shape, p_G: np.ndarray) -> np.ndarray:
    """Signed distance (N,) m from points p_G (N, 3) to ``shape`` in its frame G; negative inside.

    Raises:
        TypeError: the shape is not a box, sphere, capsule or cylinder.
    """
    p = np.asarray(p_G, dtype=float).reshape(-1, 3)
    if isinstance(shape, Box):
        return _box(np.asarray(shape.size(), float) / 2, p)
    if isinstance(shape, Sphere):
        return np.linalg.norm(p, axis=1) - shape.radius()
    if isinstance(shape, Capsule):
        return _capsule(shape.radius(), shape.length(), p)
    if isinstance(shape, Cylinder):
        return _cylinder(shape.radius(), shape.length(), p)
    raise TypeError(f"no signed distance for a {type(shape).__name__}; hands use box, sphere, capsule, cylinder")


def bounding_radius(shape: Shape) -> float:
    """Radius (m) of a sphere about G that contains the shape."""
    if isinstance(shape, Box):
        return float(np.linalg.norm(shape.size()) / 2)
    if isinstance(shape, Sphere):
        return float(shape.radius())
    if isinstance(shape, Capsule):
        return float(shape.length() / 2 + shape.radius())
    if isinstance(shape, Cylinder):
        return float(np.hypot(shape.length() / 2, shape.radius()))
    raise TypeError(f"no bounding radius for a {type(shape).__name__}")


@dataclass(frozen=True)
class PosedPrimitive:
    """One collision primitive of a posed hand: its link, its shape and X_OG (pose of G in O)."""

    link: str
    shape: Shape
    X_OG: RigidTransform


def depth_inside(primitives: list[PosedPrimitive], points_O: np.ndarray) -> np.ndarray:
    """How deep (m, >= 0) each point lies inside the union of the primitives; 0 outside.

    A point inside several primitives counts its deepest one. Points farther from a primitive's
    centre than its bounding radius are skipped for that primitive (exact, only faster).

    Args:
        primitives: the posed hand geometry.
        points_O: (N, 3) points in O, metres.

    Returns:
        (N,) depths in metres.
    """
    points = np.asarray(points_O, dtype=float).reshape(-1, 3)
    depth = np.zeros(len(points))
    for primitive in primitives:
        centre = primitive.X_OG.translation()
        near = np.linalg.norm(points - centre, axis=1) <= bounding_radius(primitive.shape)
        if not near.any():
            continue
        p_G = primitive.X_OG.inverse().multiply(points[near].T).T
        depth[near] = np.maximum(depth[near], -signed_distance(primitive.shape, p_G))
    return depth
