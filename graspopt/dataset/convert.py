"""Converters from dataset records to other projects' layouts: DexGraspNet qpos dicts, 4x4 matrices.

DexGraspNet stores, per object, a ``.npy`` of dicts ``{"qpos": {joint: value, "WRJTx"...: m,
"WRJRx"...: rad}, "scale": s, ...}`` whose wrist rotation is ``transforms3d.euler.mat2euler(R,
axes="sxyz")``: static (extrinsic) x, then y, then z, i.e. ``R = Rz(WRJRz) @ Ry(WRJRy) @ Rx(WRJRx)``
(Drake's RollPitchYaw has the same convention). The wrist here is X_OH, the hand root frame H of
*our* hand spec in the object frame O; DexGraspNet's own hand models may put their root elsewhere.
"""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np

from graspopt.record import GraspRecord

TRANSLATION_NAMES = ("WRJTx", "WRJTy", "WRJTz")
ROTATION_NAMES = ("WRJRx", "WRJRy", "WRJRz")


def quaternion_to_matrix(quaternion_wxyz: np.ndarray) -> np.ndarray:
    """(3, 3) rotation matrix of a quaternion (w, x, y, z); normalised first."""
    w, x, y, z = np.asarray(quaternion_wxyz, float) / np.linalg.norm(quaternion_wxyz)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


def to_matrices(records: Sequence[GraspRecord]) -> np.ndarray:
    """(N, 4, 4) homogeneous X_OH of each record (metres)."""
    matrices = np.tile(np.eye(4), (len(records), 1, 1))
    for i, record in enumerate(records):
        matrices[i, :3, :3] = quaternion_to_matrix(record.quaternion_wxyz)
        matrices[i, :3, 3] = record.position_m
    return matrices


def dexgraspnet_euler_xyz(R: np.ndarray) -> np.ndarray:
    """(rx, ry, rz) rad with ``R = Rz(rz) @ Ry(ry) @ Rx(rx)`` (transforms3d "sxyz")."""
    from scipy.spatial.transform import Rotation

    return Rotation.from_matrix(R).as_euler("xyz")  # lower case: extrinsic axes


def to_dexgraspnet(records: Sequence[GraspRecord], spec) -> list[dict[str, Any]]:
    """DexGraspNet-style dicts, one per record of ``spec``'s hand.

    Returns:
        ``[{"qpos": {joint names in spec order..., WRJTx/y/z (m), WRJRx/y/z (rad)}, "scale": 1.0,
        "object_code": object id, "record_id": ...}, ...]``. Scale is 1: our objects are metric.
    """
    grasps = []
    for record in records:
        if record.hand != spec.name:
            raise ValueError(f"record {record.record_id} is for hand '{record.hand}', not '{spec.name}'")
        qpos = {name: float(record.joints[name]) for name in spec.joint_names}
        qpos.update(zip(TRANSLATION_NAMES, (float(v) for v in record.position_m)))
        euler = dexgraspnet_euler_xyz(quaternion_to_matrix(record.quaternion_wxyz))
        qpos.update(zip(ROTATION_NAMES, (float(v) for v in euler)))
        grasps.append({"qpos": qpos, "scale": 1.0, "object_code": record.object.ref, "record_id": record.record_id})
    return grasps
