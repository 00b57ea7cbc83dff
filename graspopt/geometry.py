"""Frames and bases: the small pure rotation and basis helpers every layer uses, in one place.

Rotations are 3x3 numpy arrays acting on column vectors (``R @ v``); axes are 3-vectors in
whatever frame the caller names (usually O, the object frame, or H, the hand frame); lengths in
metres, angles in radians. Nothing here knows about Drake plants or objects; `approach_pose`
reads only a hand spec's approach axis and palm point.

Two tangent-basis rules exist on purpose: `tangent_basis` (one vector, helper x unless the vector
is within ~26 degrees of x, then y) and `tangent_bases` (many normals at once, helper the world
axis least aligned with each). Both are kept exactly as the code that grew them computed them,
because synthesis starts and force-closure residuals are reproducible to the last bit from a seed;
unifying the rules would rotate the bases and change those numbers.
"""

from __future__ import annotations

import math

import numpy as np

X_AXIS = np.array([1.0, 0.0, 0.0])
Y_AXIS = np.array([0.0, 1.0, 0.0])
Z_AXIS = np.array([0.0, 0.0, 1.0])
# A helper axis is used for a cross product only while |n . helper| is below this (the cross is
# then at least sin(acos(0.9)) ~ 0.44 long: well conditioned).
HELPER_ALIGNMENT_LIMIT = 0.9


def axis_angle_matrix(axis: np.ndarray, angle_rad: float) -> np.ndarray:
    """The rotation by ``angle_rad`` about ``axis`` (right-hand rule; Rodrigues' formula).

    Args:
        axis: (3,) rotation axis, any non-zero length (normalised here), in the frame the
            rotation acts in.
        angle_rad: rotation angle (rad).

    Returns:
        (3, 3) rotation matrix R with R @ axis = axis.
    """
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + math.sin(angle_rad) * K + (1 - math.cos(angle_rad)) * K @ K


def rotation_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The smallest rotation R with R @ a = b, for unit vectors a and b (same frame).

    Antiparallel a and b have no unique smallest rotation: the half turn about ``a x X`` (or
    ``a x Y`` when a lies along X) is returned. Parallel ones give the identity.

    Returns:
        (3, 3) rotation matrix.
    """
    v = np.cross(a, b)
    c = float(np.dot(a, b))
    if np.linalg.norm(v) < 1e-9:
        if c > 0:
            return np.eye(3)
        orthogonal = np.cross(a, [1.0, 0.0, 0.0])
        if np.linalg.norm(orthogonal) < 1e-6:
            orthogonal = np.cross(a, [0.0, 1.0, 0.0])
        return axis_angle_matrix(orthogonal, math.pi)
    return axis_angle_matrix(v, math.atan2(np.linalg.norm(v), c))


def tangent_basis(n: np.ndarray, helpers: tuple[np.ndarray, np.ndarray] = (X_AXIS, Y_AXIS)
                  ) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors (u, v) spanning the plane perpendicular to the unit vector ``n``.

    ``u = n x h / |n x h|`` with the helper h = ``helpers[0]`` unless ``|n . helpers[0]| >= 0.9``
    (then ``helpers[1]``), and ``v = n x u``; (u, v, n) is a right-handed orthonormal frame.
    Deterministic: the same n always gives the same basis (synthesis depends on it).

    Args:
        n: (3,) unit vector (e.g. an outward surface normal in O, or a closing axis).
        helpers: two non-parallel unit axes, tried in order (same frame as n).

    Returns:
        (u, v), each (3,), in n's frame.
    """
    helper = helpers[0] if abs(float(np.dot(n, helpers[0]))) < HELPER_ALIGNMENT_LIMIT else helpers[1]
    u = np.cross(n, helper)
    u /= np.linalg.norm(u)
    return u, np.cross(n, u)


def tangent_component(vectors: np.ndarray, n: np.ndarray) -> np.ndarray:
    """``vectors`` without their component along the unit vector ``n``: their projection onto the
    plane perpendicular to n (e.g. points or normals near a surface point onto its tangent plane).

    Args:
        vectors: (3,) or (N, 3), same frame as n.
        n: (3,) unit vector.

    Returns:
        An array of the shape of ``vectors``.
    """
    vectors = np.asarray(vectors, float)
    if vectors.ndim == 1:
        return vectors - np.dot(vectors, n) * n
    return vectors - np.outer(vectors @ n, n)


def tangent_bases(normals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Tangent bases of many unit normals at once: (t1, t2), each (N, 3), with (t1, t2, n) a
    right-handed orthonormal frame per row.

    The helper of each row is the world axis least aligned with its normal (``t1 = n x e /
    |n x e|``, ``t2 = n x t1``); this is the force-closure friction cone's basis (see the module
    docstring for why it differs from `tangent_basis`).

    Args:
        normals: (N, 3) unit normals (any one frame).
    """
    helper = np.eye(3)[np.argmin(np.abs(normals), axis=1)]
    t1 = np.cross(normals, helper)
    t1 /= np.linalg.norm(t1, axis=1, keepdims=True)
    return t1, np.cross(normals, t1)


def tilted(n: np.ndarray, angle_rad: float, azimuth_rad: float) -> np.ndarray:
    """The direction ``n`` (normalised here) tilted by ``angle_rad`` toward the tangent direction
    at ``azimuth_rad`` (measured from u toward v of `tangent_basis`); unit, same frame as n."""
    n = np.asarray(n, float) / np.linalg.norm(n)
    u, v = tangent_basis(n)
    direction = np.cos(azimuth_rad) * u + np.sin(azimuth_rad) * v
    return np.cos(angle_rad) * n + np.sin(angle_rad) * direction


def frame_from_xy(x_axis: np.ndarray, y_axis: np.ndarray) -> np.ndarray:
    """The rotation whose columns are (x, y, x cross y), from two orthonormal axes of a frame
    expressed in another (e.g. a hand's closing and approach axes in O give R_OF)."""
    return np.column_stack([x_axis, y_axis, np.cross(x_axis, y_axis)])


def frame_from_xz(x_axis: np.ndarray, z_axis: np.ndarray) -> np.ndarray:
    """The rotation whose columns are (x, z cross x, z), from two orthonormal axes (right-handed)."""
    x_axis, z_axis = np.asarray(x_axis, float), np.asarray(z_axis, float)
    return np.column_stack([x_axis, np.cross(z_axis, x_axis), z_axis])


def approach_pose(spec, p_O: np.ndarray, n_O: np.ndarray, roll_rad: float, standoff_m: float,
                  closing_axis_H: np.ndarray | None = None, grip_direction_O: np.ndarray | None = None):
    """X_OH with the hand's approach axis along -n_O and its palm point ``standoff_m`` out along n_O.

    Args:
        spec: the hand spec (`graspopt.hands.HandSpec`); only ``approach_axis_H`` and
            ``palm_point_H`` (H, m) are read.
        p_O: surface point (m, O). n_O: outward normal there (O; normalised here).
        roll_rad: rotation about the approach axis; with ``closing_axis_H`` and
            ``grip_direction_O`` it is added to the roll that lines the hand's closing axis up with
            the grip direction (e.g. across a handle).
        standoff_m: distance of the palm point from the surface point.

    Returns:
        The pose of H in O as a Drake RigidTransform.
    """
    from pydrake.math import RigidTransform, RotationMatrix

    approach_H = np.asarray(spec.approach_axis_H, float)
    approach_H = approach_H / np.linalg.norm(approach_H)
    target_O = -np.asarray(n_O, float) / np.linalg.norm(n_O)
    # Rotation taking approach_H to target_O, then a roll about target_O.
    R_align = rotation_between(approach_H, target_O)
    if closing_axis_H is not None and grip_direction_O is not None:
        c_O = R_align @ np.asarray(closing_axis_H, float)
        g_O = np.asarray(grip_direction_O, float)
        roll_rad += math.atan2(float(np.dot(np.cross(c_O, g_O), target_O)), float(np.dot(c_O, g_O)))
    R_OH = RotationMatrix(axis_angle_matrix(target_O, roll_rad) @ R_align)
    palm_O = np.asarray(p_O, float) + standoff_m * np.asarray(n_O, float) / np.linalg.norm(n_O)
    p_OH = palm_O - R_OH.matrix() @ np.asarray(spec.palm_point_H, float)
    return RigidTransform(R_OH, p_OH)
