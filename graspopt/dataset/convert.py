"""Converters between dataset records and other projects' layouts: DexGraspNet qpos dicts, 4x4
matrices in the project's hand frame, and 4x4 gripper poses in a named convention (Contact-GraspNet's
Panda frame; see `graspopt.conventions`). Exporters ``to_*``, importers ``from_*``.

DexGraspNet stores, per object, a ``.npy`` of dicts ``{"qpos": {joint: value, "WRJTx"...: m,
"WRJRx"...: rad}, "scale": s, ...}`` whose wrist rotation is ``transforms3d.euler.mat2euler(R,
axes="sxyz")``: static (extrinsic) x, then y, then z, i.e. ``R = Rz(WRJRz) @ Ry(WRJRy) @ Rx(WRJRx)``
(Drake's RollPitchYaw has the same convention). The wrist here is X_OH, the hand root frame H of
*our* hand spec in the object frame O; DexGraspNet's own hand models may put their root elsewhere.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Sequence

import numpy as np

from graspopt import conventions
from graspopt.record import GraspRecord, ObjectRef, stored_pose, validate_record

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


def to_gripper_poses(records: Sequence[GraspRecord], convention: "conventions.GripperConvention") -> tuple[np.ndarray, np.ndarray]:
    """((N, 4, 4) X_OG in ``convention``, (N,) opening widths in metres) of records of its hand."""
    for record in records:
        if record.hand != convention.hand:
            raise ValueError(f"record {record.record_id} is for hand '{record.hand}'; "
                             f"the {convention.name} convention is for '{convention.hand}'")
    poses = conventions.gripper_from_hand(to_matrices(records), convention) if records else np.zeros((0, 4, 4))
    widths = np.array([conventions.joints_to_width(record.joints, convention) for record in records], float)
    return poses, widths


# --- importers --------------------------------------------------------------------------------
def _record(spec, object_ref: ObjectRef, X_OH: np.ndarray, joints: dict[str, float], *, source: str,
            record_id: str, provenance: dict[str, Any]) -> GraspRecord:
    """A validated record of X_OH (4x4, proper rotation) with the pose fields stored exactly."""
    from pydrake.math import RigidTransform, RotationMatrix

    R = RotationMatrix.ProjectToRotationMatrix(np.asarray(X_OH[:3, :3], float))  # float32 predictions
    _, position, quaternion = stored_pose(RigidTransform(R, np.asarray(X_OH[:3, 3], float)))
    record = GraspRecord(hand=spec.name, object=object_ref, position_m=position, quaternion_wxyz=quaternion,
                         joints=joints, source=source, provenance=provenance, record_id=record_id)
    validate_record(record, spec)
    return record


def object_reference(ref: str, scale: float | None = None) -> ObjectRef:
    """The record's object for a reference `graspopt.objects.load_object` accepts: a mesh file or
    exported folder is a path (with ``scale``), anything else an id (a library id or a category)."""
    from graspopt.objects.importer import MESH_SUFFIXES

    text = str(ref)
    if not text:
        raise ValueError("an object reference (library id, category or mesh path) is required")
    if Path(text).exists() or text.lower().endswith(MESH_SUFFIXES) or "/" in text:
        return ObjectRef(path=text, scale=1.0 if scale is None else float(scale))
    return ObjectRef(id=text)


def from_gripper_poses(poses: np.ndarray, widths, spec, object_ref: ObjectRef,
                       convention: "conventions.GripperConvention", *, source: str | None = None,
                       id_prefix: str = "") -> list[GraspRecord]:
    """Records of the project's hand from gripper poses in a named convention.

    Args:
        poses: (N, 4, 4) X_OG, the convention's gripper frame G in the object frame O (metres).
        widths: (N,) or one opening between the pads (m), clipped to the hand's joint limits
            (``provenance.width_clipped`` says when).
        spec: the convention's hand spec.
        id_prefix: record ids are ``<prefix><object>-<index>``.
    """
    if spec.name != convention.hand:
        raise ValueError(f"the {convention.name} convention is for hand '{convention.hand}', not '{spec.name}'")
    X_OH = conventions.hand_from_gripper(poses, convention)
    widths = np.broadcast_to(np.asarray(widths, float), (len(X_OH),)) if np.ndim(widths) == 0 else np.asarray(widths, float)
    if widths.shape != (len(X_OH),):
        raise ValueError(f"{len(X_OH)} poses but {widths.size} widths")
    records = []
    name = Path(object_ref.ref).stem if object_ref.path else object_ref.ref
    for index, (X, width) in enumerate(zip(X_OH, widths)):
        joints, clipped = conventions.width_to_joints(float(width), spec, convention)
        provenance = {"convention": convention.name, "index": index, "width_m": float(width), "width_clipped": clipped}
        records.append(_record(spec, object_ref, X, joints, source=source or f"{convention.name}-4x4",
                               record_id=f"{id_prefix}{name}-{index:04d}", provenance=provenance))
    return records


def from_matrices(matrices: np.ndarray, spec, object_ref: ObjectRef, joints: dict[str, float] | None = None,
                  *, source: str = "matrix", id_prefix: str = "") -> list[GraspRecord]:
    """Records of (N, 4, 4) X_OH in the project's hand frame H (the ``matrix`` export), all with
    ``joints`` (default: the spec's open pose; the matrix layout carries no joints)."""
    X_OH = conventions.check_poses(matrices, "X_OH")
    joints = dict(zip(spec.joint_names, map(float, spec.open_pose))) if joints is None else dict(joints)
    name = Path(object_ref.ref).stem if object_ref.path else object_ref.ref
    return [_record(spec, object_ref, X, joints, source=source, record_id=f"{id_prefix}{name}-{i:04d}",
                    provenance={"index": i}) for i, X in enumerate(X_OH)]


def dexgraspnet_rotation(euler_xyz) -> np.ndarray:
    """``R = Rz(rz) @ Ry(ry) @ Rx(rx)`` of (rx, ry, rz) rad (inverse of `dexgraspnet_euler_xyz`)."""
    from scipy.spatial.transform import Rotation

    return Rotation.from_euler("xyz", np.asarray(euler_xyz, float)).as_matrix()


DEXGRASPNET_PREFIXES = {"shadow": ("robot0:", "rh_")}  # DexGraspNet's own Shadow names -> our spec's


def _dexgraspnet_joint_name(name: str, spec) -> str:
    prefix = DEXGRASPNET_PREFIXES.get(spec.name)
    if name not in spec.joint_names and prefix and name.startswith(prefix[0]):
        return prefix[1] + name[len(prefix[0]):]
    return name


def from_dexgraspnet(grasps: Sequence[dict[str, Any]], spec, object_ref: ObjectRef | None = None,
                     *, source: str = "dexgraspnet") -> list[GraspRecord]:
    """Records from DexGraspNet-style dicts (the layout `to_dexgraspnet` writes).

    Each dict has ``qpos`` with every joint of ``spec`` (DexGraspNet's ``robot0:`` Shadow names are
    read as the spec's ``rh_``), ``WRJTx/y/z`` (m) and ``WRJRx/y/z`` (rad, extrinsic xyz); the
    wrist is taken as the spec's hand frame H. ``object_ref`` overrides each dict's
    ``object_code``; a ``scale`` other than 1 is refused (our objects are metric: scale the mesh).
    """
    records = []
    for index, grasp in enumerate(grasps):
        if not isinstance(grasp, dict) or not isinstance(grasp.get("qpos"), dict):
            raise ValueError(f"grasp {index}: expected a dict with a 'qpos' dict, got {type(grasp).__name__}")
        qpos = {_dexgraspnet_joint_name(str(k), spec): v for k, v in grasp["qpos"].items()}
        missing = [n for n in (*TRANSLATION_NAMES, *ROTATION_NAMES) if n not in qpos]
        if missing:
            raise ValueError(f"grasp {index}: qpos misses the wrist entries {missing}")
        scale = float(grasp.get("scale", 1.0))
        if abs(scale - 1.0) > 1e-12:
            raise ValueError(f"grasp {index}: scale {scale} (DexGraspNet's object scale) is not supported; "
                             "import the object mesh at that scale and use scale 1")
        target = object_ref or (object_reference(str(grasp["object_code"])) if grasp.get("object_code") else None)
        if target is None:
            raise ValueError(f"grasp {index}: no object_code; give the object")
        X = np.eye(4)
        X[:3, :3] = dexgraspnet_rotation([qpos.pop(n) for n in ROTATION_NAMES])
        X[:3, 3] = [float(qpos.pop(n)) for n in TRANSLATION_NAMES]
        try:
            joints = {name: float(value) for name, value in qpos.items()}
        except (TypeError, ValueError) as error:
            raise ValueError(f"grasp {index}: a joint value is not a number ({error})") from error
        record_id = str(grasp.get("record_id") or f"{source}-{index:04d}")
        records.append(_record(spec, target, X, joints, source=source, record_id=record_id,
                               provenance={"index": index}))
    return records


def read_pose_file(path: Path) -> tuple[np.ndarray, np.ndarray | None]:
    """(poses (N, 4, 4), widths (N,) or None) from a ``.npy`` of poses or an ``.npz`` with
    ``poses`` (or Contact-GraspNet's ``pred_grasps_cam``) and optional ``widths``."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"pose file not found: {path}")
    try:
        data = np.load(path, allow_pickle=False)
    except (ValueError, OSError) as error:
        raise ValueError(f"{path}: not a numpy .npy/.npz file of numbers ({error})") from error
    if isinstance(data, np.ndarray):
        return data, None
    with data:
        key = next((k for k in ("poses", "pred_grasps_cam") if k in data.files), None)
        if key is None:
            raise ValueError(f"{path}: an .npz needs a 'poses' array (N, 4, 4); it has {data.files}")
        widths = np.asarray(data["widths"], float) if "widths" in data.files else None
        return np.asarray(data[key], float), widths

