"""Other projects' gripper frames, and the map between them and the project's hand frames.

A gripper convention names a frame G on a hand by three facts: the closing axis (from one
finger pad to the other), the approach axis (from the wrist toward the object), both unit vectors
in G, and the depth ``contact_depth_m`` of the contact midpoint (half-way between the finger pads)
along the approach axis from G's origin. The project's hand frame H states the same facts for the
same physical hand (see models/sdf/<hand>/). The map ``X_HG`` puts G's axes on H's and G's contact
midpoint on H's pad centre, so a pose ``X_OG`` in the convention is the hand pose
``X_OH = X_OG @ X_HG^-1`` (O = object frame; metres; 4x4 homogeneous matrices).

Contact-GraspNet (and ACRONYM, and 6-DOF GraspNet, whose frame it reuses) writes Franka Panda
grasps with approach +z, closing +x and the contact midpoint 0.1034 m along z (the grasp pose is
``contact + width/2 * baseline - 0.1034 * approach``). The project's Panda (models/sdf/panda) has
approach +z and its fingers slide along y (panda_finger_joint1 moves the left finger along +y);
the pads' centre is at z = 0.0584 (finger joints) + 0.04525 (pad point in the finger) = 0.10365 m.
So ``R_HG = Rz(+90 deg)`` (G's x is H's y; G's y is H's -x) and G's origin lies 0.25 mm above H's
along z: the two frames sit on the same panda_hand link, and the 0.25 mm is the difference between
the two models' pad centres. The Panda is symmetric under a half turn about the approach axis, so
the opposite closing sign would be the same grasp with the fingers' names swapped.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from graspopt.geometry import frame_from_xz

ORTHONORMAL_TOLERANCE = 1e-3  # how far a given 3x3 may be from a rotation (float32 predictions)


class ConventionError(ValueError):
    """A pose or width cannot be read in the named convention; the message says why."""


@dataclass(frozen=True)
class GripperConvention:
    """A parallel gripper's frame G in another project's convention, and the project's hand it maps to.

    Attributes:
        name: the convention's name (the ``--format`` of the dataset CLI is ``<name>-4x4``).
        hand: the project's hand (`graspopt.hands`) the grasps are for.
        closing_axis_G / approach_axis_G: unit vectors in G.
        contact_depth_m: the contact midpoint is at ``contact_depth_m * approach_axis_G`` in G.
        closing_axis_H / approach_axis_H: the same axes in the project's hand frame H.
        pad_centre_H: the finger pads' midpoint in H (metres).
        opening_joint: the hand's independent joint set from a width: ``q = width * joint_per_width``
            (the other fingers follow through the spec's couplings).
        joint_per_width: joint value (m) per metre of opening between the pads.
        max_width_m: the widest opening the convention's gripper has.
    """

    name: str
    hand: str
    closing_axis_G: tuple[float, float, float]
    approach_axis_G: tuple[float, float, float]
    contact_depth_m: float
    closing_axis_H: tuple[float, float, float]
    approach_axis_H: tuple[float, float, float]
    pad_centre_H: tuple[float, float, float]
    opening_joint: str
    joint_per_width: float
    max_width_m: float


CGN_PANDA = GripperConvention(
    name="cgn", hand="panda",
    closing_axis_G=(1.0, 0.0, 0.0), approach_axis_G=(0.0, 0.0, 1.0), contact_depth_m=0.1034,
    closing_axis_H=(0.0, 1.0, 0.0), approach_axis_H=(0.0, 0.0, 1.0), pad_centre_H=(0.0, 0.0, 0.0584 + 0.04525),
    opening_joint="panda_finger_joint1", joint_per_width=0.5, max_width_m=0.08,
)

CONVENTIONS: dict[str, GripperConvention] = {c.name: c for c in (CGN_PANDA,)}


def get_convention(name: str) -> GripperConvention:
    if name not in CONVENTIONS:
        raise ConventionError(f"unknown gripper convention '{name}'; known: {sorted(CONVENTIONS)}")
    return CONVENTIONS[name]


def X_HG(convention: GripperConvention) -> np.ndarray:
    """4x4 pose of the convention's frame G in the project's hand frame H (metres)."""
    R_HG = frame_from_xz(convention.closing_axis_H, convention.approach_axis_H) @ frame_from_xz(
        convention.closing_axis_G, convention.approach_axis_G).T
    contact_G = convention.contact_depth_m * np.asarray(convention.approach_axis_G, float)
    X = np.eye(4)
    X[:3, :3] = R_HG
    X[:3, 3] = np.asarray(convention.pad_centre_H, float) - R_HG @ contact_G
    return X


def check_poses(poses: np.ndarray, what: str = "pose") -> np.ndarray:
    """The poses as a float (N, 4, 4) array (a single (4, 4) becomes N = 1).

    Raises:
        ConventionError: wrong shape, non-finite numbers, a last row other than [0, 0, 0, 1], or a
            rotation block farther than 1e-3 from a proper rotation.
    """
    poses = np.asarray(poses, dtype=float)
    if poses.shape == (4, 4):
        poses = poses[None]
    if poses.ndim != 3 or poses.shape[1:] != (4, 4):
        raise ConventionError(f"{what}s must be an (N, 4, 4) array of homogeneous transforms, got shape {poses.shape}")
    if not np.all(np.isfinite(poses)):
        raise ConventionError(f"{what}s contain NaN or infinity")
    for i, pose in enumerate(poses):
        if np.max(np.abs(pose[3] - [0.0, 0.0, 0.0, 1.0])) > 1e-9:
            raise ConventionError(f"{what} {i}: last row must be [0, 0, 0, 1], got {pose[3].tolist()}")
        R = pose[:3, :3]
        if np.max(np.abs(R.T @ R - np.eye(3))) > ORTHONORMAL_TOLERANCE or np.linalg.det(R) < 0:
            raise ConventionError(f"{what} {i}: the 3x3 block is not a rotation (det {np.linalg.det(R):.4f})")
    return poses


def hand_from_gripper(X_OG: np.ndarray, convention: GripperConvention) -> np.ndarray:
    """(N, 4, 4) X_OH of the project's hand for poses X_OG (N, 4, 4 or 4, 4) in the convention."""
    return check_poses(X_OG, f"{convention.name} pose") @ np.linalg.inv(X_HG(convention))


def gripper_from_hand(X_OH: np.ndarray, convention: GripperConvention) -> np.ndarray:
    """(N, 4, 4) X_OG in the convention for hand poses X_OH (inverse of `hand_from_gripper`)."""
    return check_poses(X_OH, "hand pose") @ X_HG(convention)


def width_to_joints(width_m: float, spec, convention: GripperConvention) -> tuple[dict[str, float], bool]:
    """(joint name -> value in spec order, clipped): the hand opened ``width_m`` between the pads.

    The width is clipped to the joint limits (a prediction may be wider than the gripper opens or
    negative); the second value says whether it was.
    """
    if not np.isfinite(width_m):
        raise ConventionError(f"width must be a finite number of metres, got {width_m}")
    index = spec.independent_joint_names.index(convention.opening_joint)
    q_independent = spec.reduce(spec.open_pose).copy()
    q_independent[index] = width_m * convention.joint_per_width
    q = spec.expand(q_independent)
    clipped = np.clip(q, spec.lower, spec.upper)
    return dict(zip(spec.joint_names, map(float, clipped))), bool(np.any(clipped != q))


def joints_to_width(joints: dict[str, float], convention: GripperConvention) -> float:
    """Opening between the pads (m) of a joint dict (inverse of `width_to_joints`)."""
    return float(joints[convention.opening_joint]) / convention.joint_per_width
