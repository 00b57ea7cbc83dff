"""The grasp record: the one interface between synthesis, verification, refinement and the LLM.

A record is a hand name, an object reference, the wrist pose ``X_OH`` (hand frame H in object
frame O; metres, quaternion wxyz) and the finger joints (rad or m, in the hand spec's order),
plus optional contacts, instruction (and its typed targets), metrics and provenance. JSONL on
disk; see docs/grasp_record.md.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Iterable, Mapping

import numpy as np

from graspopt.fileio import atomic_write

SCHEMA_VERSION = "graspopt.grasp/1"
QUATERNION_TOLERANCE = 1e-3
LIMIT_TOLERANCE = 1e-6
WRIST_VECTOR_SIZE = 7  # [x, y, z, qw, qx, qy, qz]
PALM = "palm"  # the contact "finger" of links outside every finger (hand specs, annotations, records)
# The part of an instructed contact that names a finger but no part ("grasp the mug with thumb and
# index finger"): the finger must touch the object, on whichever part. Only instruction targets hold it.
ANY_PART = "*"


def part_matches(wanted: str, touched: str | None) -> bool:
    """Does a finger that touches ``touched`` (None: touches nothing) make a contact asked on ``wanted``
    (a part name, or `ANY_PART`)?"""
    return touched is not None and wanted in (ANY_PART, touched)


def placed_contacts(contacts: Mapping[str, str]) -> dict[str, str]:
    """The finger -> part contacts that name a part (those on `ANY_PART` left out): what a record's
    own ``contacts`` may hold."""
    return {finger: part for finger, part in contacts.items() if part != ANY_PART}


class RecordError(ValueError):
    """A grasp record is malformed; the message says which field and what to fix."""


@dataclass(frozen=True)
class ObjectRef:
    """Which object a grasp is on.

    A library object is named by its id (``mug-s3-1a2b3c4d``, regenerated on load). An object
    loaded from a mesh file or an exported folder is named by ``path`` (absolute) and ``scale``,
    plus, when synthesis wrote it, its ``id`` (``mesh-<hash8>``), the ``sha256`` of the file's or
    folder's content and the ``options`` `graspopt.objects.import_mesh` was called with; loading
    checks all three (`graspopt.objects.load_reference`).
    """

    id: str | None = None
    path: str | None = None
    scale: float = 1.0
    sha256: str | None = None
    options: dict[str, Any] | None = None

    @property
    def ref(self) -> str:
        """The string `graspopt.objects.load_object` accepts (the path when there is one); prefer
        `load`, which also checks the id and content hash."""
        return str(self.path) if self.path is not None else str(self.id)

    def load(self):
        """The object this reference names (`graspopt.objects.load_reference`).

        Raises:
            graspopt.objects.ObjectError: the source moved, changed, or cannot be loaded.
        """
        from graspopt.objects import load_reference

        return load_reference(self.id, self.path, sha256=self.sha256, options=self.options,
                              scale=self.scale if self.path is not None else None)

    def to_json(self) -> dict[str, Any]:
        if self.path is None:
            return {"id": self.id}
        data: dict[str, Any] = {"path": self.path, "scale": self.scale}
        if self.id is not None:
            data["id"] = self.id
        if self.sha256 is not None:
            data["sha256"] = self.sha256
        if self.options:
            data["import"] = _jsonable(self.options)
        return data

    @classmethod
    def from_json(cls, obj: Any) -> "ObjectRef":
        """Parse a record's ``object`` field: an id string, ``{"id"}`` or ``{"path", "scale", ...}``."""
        if isinstance(obj, str):
            return cls(id=obj)
        if not isinstance(obj, dict) or not ("id" in obj or "path" in obj):
            raise RecordError("object must be a library id string or {'id': ...} or {'path': ..., 'scale': ...}")
        try:
            scale = float(obj.get("scale", 1.0))
        except (TypeError, ValueError):
            scale = float("nan")
        if not math.isfinite(scale) or scale <= 0:
            raise RecordError(f"object.scale must be a positive number, got {obj.get('scale')!r}")
        sha256, options = obj.get("sha256"), obj.get("import")
        if sha256 is not None and not (isinstance(sha256, str) and len(sha256) == 64):
            raise RecordError(f"object.sha256 must be 64 hex digits, got {sha256!r}")
        if options is not None and not isinstance(options, dict):
            raise RecordError(f"object.import must be a mapping of import options, got {options!r}")
        return cls(id=obj.get("id"), path=obj.get("path"), scale=scale, sha256=sha256, options=options)


# Provenance keys that carried the instruction's targets before `InstructionTarget` (read back into it).
_LEGACY_TARGET_KEYS = ("instructed_part", "excluded_parts")


@dataclass(frozen=True)
class InstructionTarget:
    """What the instruction a grasp answers asks of it: written by the front end
    (`llm_frontend.generate.propose`), kept by refinement (`graspopt.refine.instructed_targets`).

    Attributes:
        part: the object part asked for (canonical part name), or None.
        contacts: finger -> part for the fingers the instruction places (the hand spec's finger
            names, or ``palm``); empty when it places none. The part is `ANY_PART` for a finger
            the instruction names without a part ("with thumb and index finger").
        excluded_parts: parts the instruction says to keep off, in the order it names them.
        other_parts: the further parts a mid-level instruction asks for after ``part``, in its
            order ("by the body, bottom and rim": part body, other parts bottom and rim); a
            grasp may then hold with any of them as long as some finger holds ``part``.
        idle_fingers: fingers that must not touch the object ("without the little finger",
            "thumb and index only"); never one of ``contacts``.
    """

    part: str | None = None
    contacts: Mapping[str, str] = field(default_factory=dict)
    excluded_parts: tuple[str, ...] = ()
    other_parts: tuple[str, ...] = ()
    idle_fingers: tuple[str, ...] = ()

    def __post_init__(self) -> None:  # own copies: the target cannot change under the record
        object.__setattr__(self, "contacts", {str(f): str(p) for f, p in dict(self.contacts).items()})
        object.__setattr__(self, "excluded_parts", tuple(str(p) for p in self.excluded_parts))
        others = dict.fromkeys(str(p) for p in self.other_parts if p != self.part) if self.part else {}
        object.__setattr__(self, "other_parts", tuple(others))
        object.__setattr__(self, "idle_fingers", tuple(str(f) for f in self.idle_fingers if f not in self.contacts))

    @property
    def parts(self) -> tuple[str, ...]:
        """Every part asked for, ``part`` first; () when none is."""
        return (self.part, *self.other_parts) if self.part else ()

    def on_hand(self, fingers: Iterable[str]) -> "InstructionTarget":
        """The target as it applies to a hand with these ``fingers``: contacts and idle fingers of
        other fingers left out (an instruction parsed before the hand was chosen may name some)."""
        own = set(fingers)
        return replace(self, contacts={f: p for f, p in self.contacts.items() if f in own},
                       idle_fingers=tuple(f for f in self.idle_fingers if f in own))

    def to_json(self) -> dict[str, Any]:
        data = {"part": self.part, "contacts": dict(self.contacts), "excluded_parts": list(self.excluded_parts)}
        if self.other_parts:  # written only when there are some: older records read back unchanged
            data["other_parts"] = list(self.other_parts)
        if self.idle_fingers:  # likewise
            data["idle_fingers"] = list(self.idle_fingers)
        return data

    @classmethod
    def from_json(cls, obj: Any) -> "InstructionTarget":
        """Parse a record's ``instruction_target`` field (see `to_json`)."""
        if not isinstance(obj, dict) or not set(obj) <= {"part", "contacts", "excluded_parts", "other_parts",
                                                         "idle_fingers"}:
            raise RecordError("instruction_target must be {'part': name or null, 'contacts': {finger: part}, "
                              "'excluded_parts': [part, ...], optional 'other_parts': [part, ...], optional "
                              f"'idle_fingers': [finger, ...]}}, got {obj!r}")
        part, contacts, excluded = obj.get("part"), obj.get("contacts") or {}, obj.get("excluded_parts") or []
        others, idle = obj.get("other_parts") or [], obj.get("idle_fingers") or []
        if part is not None and not isinstance(part, str):
            raise RecordError(f"instruction_target.part must be a part name or null, got {part!r}")
        if not isinstance(contacts, dict):
            raise RecordError(f"instruction_target.contacts must map finger -> part, got {contacts!r}")
        if not isinstance(excluded, list) or not all(isinstance(p, str) for p in excluded):
            raise RecordError(f"instruction_target.excluded_parts must be a list of part names, got {excluded!r}")
        if not isinstance(others, list) or not all(isinstance(p, str) for p in others) or (others and not part):
            raise RecordError("instruction_target.other_parts must be a list of part names, after a part, "
                              f"got {others!r} (part {part!r})")
        if not isinstance(idle, list) or not all(isinstance(f, str) for f in idle):
            raise RecordError(f"instruction_target.idle_fingers must be a list of finger names, got {idle!r}")
        return cls(part or None, contacts, tuple(excluded), tuple(others), tuple(idle))


def legacy_instruction_target(provenance: dict[str, Any], contacts: dict[str, str]) -> InstructionTarget | None:
    """The target an older record kept in ``provenance["instructed_part"]`` / ``["excluded_parts"]``
    (its ``contacts`` were the instructed ones), or None when it has neither key."""
    if not any(key in provenance for key in _LEGACY_TARGET_KEYS):
        return None
    return InstructionTarget(provenance.get("instructed_part") or None, contacts,
                             tuple(provenance.get("excluded_parts") or ()))


@dataclass(frozen=True)
class GraspRecord:
    """One grasp.

    Attributes:
        hand: hand name in the registry (`graspopt.hands.list_hands`).
        object: the object the grasp is on.
        position_m: (3,) origin of H in O, metres.
        quaternion_wxyz: (4,) orientation of H in O, unit, w first.
        joints: finger joint name -> value (rad, or m for prismatic), every joint of the hand spec.
        contacts: optional finger -> object part (the instructed or annotated contacts).
        contact_details: optional per-link contacts (link, finger, part, point_O, normal_O, distance_m).
        instruction: optional natural-language instruction the grasp answers.
        instruction_target: optional typed targets of that instruction (part, finger contacts,
            excluded parts).
        source: who produced it (synthesis, refine, llm, manual, ...).
        metrics: measured numbers (penetration_cm, epsilon, verification, ...).
        provenance: seed, version, parameters.
        record_id: stable identifier, unique within a dataset.
    """

    hand: str
    object: ObjectRef
    position_m: np.ndarray
    quaternion_wxyz: np.ndarray
    joints: dict[str, float]
    contacts: dict[str, str] = field(default_factory=dict)
    contact_details: list[dict[str, Any]] = field(default_factory=list)
    instruction: str | None = None
    instruction_target: InstructionTarget | None = None
    source: str = "unknown"
    metrics: dict[str, Any] = field(default_factory=dict)
    provenance: dict[str, Any] = field(default_factory=dict)
    record_id: str = ""

    def with_updates(self, **changes: Any) -> "GraspRecord":
        return replace(self, **changes)

    def X_OH(self):
        """The wrist pose as a Drake RigidTransform (imported lazily: records need no Drake)."""
        return pose_from_fields(self.position_m, self.quaternion_wxyz)


def _finite_list(value: Any, size: int, what: str) -> np.ndarray:
    try:
        array = np.asarray(value, dtype=float).reshape(-1)
    except (TypeError, ValueError) as error:
        raise RecordError(f"{what} must be a list of {size} numbers, got {value!r}") from error
    if array.size != size:
        raise RecordError(f"{what} must have {size} numbers, got {array.size}")
    if not np.all(np.isfinite(array)):
        raise RecordError(f"{what} contains NaN or infinity: {array.tolist()}")
    return array


def pose_fields(X_OH) -> tuple[np.ndarray, np.ndarray]:
    """(position_m, quaternion_wxyz) of a Drake RigidTransform, the quaternion with w >= 0."""
    quaternion = X_OH.rotation().ToQuaternion()
    wxyz = np.array([quaternion.w(), quaternion.x(), quaternion.y(), quaternion.z()])
    return np.asarray(X_OH.translation(), float).copy(), (wxyz if wxyz[0] >= 0 else -wxyz)


def pose_from_fields(position_m, quaternion_wxyz):
    """The RigidTransform a record's pose fields stand for (the quaternion is normalised)."""
    from pydrake.common.eigen_geometry import Quaternion
    from pydrake.math import RigidTransform

    q = np.asarray(quaternion_wxyz, float)
    return RigidTransform(Quaternion(q / np.linalg.norm(q)), np.asarray(position_m, float))


def stored_pose(X_OH):
    """``(X_read, position_m, quaternion_wxyz)``: the pose fields a record stores for ``X_OH`` and
    the transform they read back as, bit for bit.

    Grasps are measured and verified as ``X_read`` and stored with exactly these fields, so that
    re-verifying a stored record reproduces its result to the last bit (contact simulation can
    turn a 1e-16 difference into another outcome on a marginal grasp). Recomputing the fields
    from ``X_read`` would not do: the quaternion -> matrix -> quaternion round trip can move the
    last bit, and the record would then read back as a neighbouring transform.
    """
    position, quaternion = pose_fields(X_OH)
    return pose_from_fields(position, quaternion), position, quaternion


def _brief(value: Any, limit: int = 60) -> str:
    """``type repr`` of a bad value for an error message, the repr cut to ``limit`` characters."""
    text = repr(value)
    return f"{type(value).__name__} {text if len(text) <= limit else text[:limit - 3] + '...'}"


def _optional(data: dict[str, Any], key: str, kind: type, expected: str) -> Any:
    """``data[key]`` when it is a ``kind``, an empty ``kind`` when absent or null.

    Raises:
        RecordError: it is another type; the message names ``key`` and says it must be ``expected``.
    """
    value = data.get(key)
    if value is None:
        return kind()
    if not isinstance(value, kind):
        raise RecordError(f"{key} must be {expected}, got {_brief(value)}")
    return value


def _contacts(data: dict[str, Any]) -> dict[str, str]:
    """The ``contacts`` field: finger -> part name, both strings ({} when absent)."""
    contacts = _optional(data, "contacts", dict, "an object mapping finger -> part name")
    for finger, part in contacts.items():
        if not isinstance(part, str):
            raise RecordError(f"contacts.{finger} must be a part name (a string), got {_brief(part)}")
    return dict(contacts)


def _contact_details(data: dict[str, Any]) -> list[dict[str, Any]]:
    """The ``contact_details`` field: a list of per-link objects ([] when absent)."""
    expected = "a list of objects (link, finger, part, point_O, normal_O, distance_m)"
    details = _optional(data, "contact_details", list, expected)
    for index, detail in enumerate(details):
        if not isinstance(detail, dict):
            raise RecordError(f"contact_details[{index}] must be an object (link, finger, part, point_O, "
                              f"normal_O, distance_m), got {_brief(detail)}")
    return list(details)


def record_from_dict(data: dict[str, Any]) -> GraspRecord:
    """Parse the JSON form (see docs/grasp_record.md). Structural checks only; see `validate_record`."""
    if not isinstance(data, dict):
        raise RecordError(f"a record must be a JSON object, got {type(data).__name__}")
    for key in ("hand", "object", "X_OH", "joints"):
        if key not in data:
            raise RecordError(f"record is missing the required field '{key}'")
    obj_ref = ObjectRef.from_json(data["object"])
    pose = data["X_OH"]
    if not isinstance(pose, dict) or "position_m" not in pose or "quaternion_wxyz" not in pose:
        raise RecordError("X_OH must be {'position_m': [x, y, z], 'quaternion_wxyz': [w, x, y, z]}")
    joints = data["joints"]
    if not isinstance(joints, dict):
        raise RecordError("joints must be an object mapping joint name -> value")
    joint_values: dict[str, float] = {}
    for name, value in joints.items():
        try:
            joint_values[str(name)] = float(value)
        except (TypeError, ValueError) as error:
            raise RecordError(f"joint '{name}' has a non-numeric value {value!r}") from error
    contacts = _contacts(data)
    contact_details = _contact_details(data)
    metrics = dict(_optional(data, "metrics", dict, "an object of measured values (penetration_cm, epsilon, ...)"))
    provenance = dict(_optional(data, "provenance", dict, "an object (seed, batch, version, parameters)"))
    instruction = data.get("instruction")
    if instruction is not None and not isinstance(instruction, str):
        raise RecordError(f"instruction must be a string or null, got {_brief(instruction)}")
    if data.get("instruction_target") is not None:
        target = InstructionTarget.from_json(data["instruction_target"])
    else:  # older records: the targets travelled in provenance; they move to the typed field
        target = legacy_instruction_target(provenance, contacts)
    if target is not None:
        provenance = {k: v for k, v in provenance.items() if k not in _LEGACY_TARGET_KEYS}
    return GraspRecord(
        hand=str(data["hand"]),
        object=obj_ref,
        position_m=_finite_list(pose["position_m"], 3, "X_OH.position_m"),
        quaternion_wxyz=_finite_list(pose["quaternion_wxyz"], 4, "X_OH.quaternion_wxyz"),
        joints=joint_values,
        contacts=contacts,
        contact_details=contact_details,
        instruction=instruction,
        instruction_target=target,
        source=str(data.get("source", "unknown")),
        metrics=metrics,
        provenance=provenance,
        record_id=str(data.get("id", "")),
    )


def _jsonable(value: Any) -> Any:
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return _jsonable(value.tolist())
    if isinstance(value, (np.floating, float)):
        return float(value) if math.isfinite(float(value)) else None
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, np.bool_):
        return bool(value)
    return value


def record_to_dict(record: GraspRecord) -> dict[str, Any]:
    """The JSON form of a record (inverse of `record_from_dict`)."""
    data: dict[str, Any] = {
        "schema": SCHEMA_VERSION,
        "id": record.record_id,
        "hand": record.hand,
        "object": record.object.to_json(),
        "X_OH": {
            "position_m": [float(x) for x in record.position_m],
            "quaternion_wxyz": [float(x) for x in record.quaternion_wxyz],
        },
        "joints": {name: float(value) for name, value in record.joints.items()},
        "source": record.source,
    }
    if record.contacts:
        data["contacts"] = dict(record.contacts)
    if record.contact_details:
        data["contact_details"] = _jsonable(record.contact_details)
    if record.instruction is not None:
        data["instruction"] = record.instruction
    if record.instruction_target is not None:
        data["instruction_target"] = record.instruction_target.to_json()
    if record.metrics:
        data["metrics"] = _jsonable(record.metrics)
    if record.provenance:
        data["provenance"] = _jsonable(record.provenance)
    return data


def validate_record(record: GraspRecord, spec, part_names: Iterable[str] | None = None) -> None:
    """Check a record against its hand spec (`graspopt.hands.HandSpec`) and, given the object's
    ``part_names``, its contacts against the object's parts.

    Raises:
        RecordError: hand mismatch, unknown or missing joints, values outside the joint limits,
            a non-unit quaternion, non-finite numbers, or a contact naming a finger the hand or a
            part the object does not have.
    """
    if record.hand != spec.name:
        raise RecordError(f"record is for hand '{record.hand}' but was checked against '{spec.name}'")
    norm = float(np.linalg.norm(record.quaternion_wxyz))
    if abs(norm - 1.0) > QUATERNION_TOLERANCE:
        raise RecordError(
            f"X_OH.quaternion_wxyz must be a unit quaternion (w, x, y, z); its norm is {norm:.6f}"
        )
    known = set(spec.joint_names)
    unknown = [name for name in record.joints if name not in known]
    if unknown:
        raise RecordError(f"unknown joints for hand '{spec.name}': {unknown}; expected {list(spec.joint_names)}")
    missing = [name for name in spec.joint_names if name not in record.joints]
    if missing:
        raise RecordError(f"missing joints for hand '{spec.name}': {missing}")
    for joint in spec.joints:
        value = record.joints[joint.name]
        if not math.isfinite(value):
            raise RecordError(f"joint '{joint.name}' is not finite ({value})")
        if value < joint.lower - LIMIT_TOLERANCE or value > joint.upper + LIMIT_TOLERANCE:
            raise RecordError(
                f"joint '{joint.name}' = {value:.6g} is outside its limits [{joint.lower:.6g}, {joint.upper:.6g}]"
            )
    validate_contacts(record, spec, part_names)


def validate_contacts(record: GraspRecord, spec, part_names: Iterable[str] | None = None) -> None:
    """Check ``contacts`` (finger -> part), ``contact_details`` and ``instruction_target`` against the
    hand's fingers (and ``palm``) and, when given, the object's ``part_names``.

    Raises:
        RecordError: naming the bad finger or part and listing the valid ones.
    """
    fingers = [*spec.fingers, PALM]
    parts = None if part_names is None else list(part_names)
    entries = [(f"contacts.{finger}", finger, part) for finger, part in record.contacts.items()]
    entries += [(f"contact_details[{index}]", detail.get("finger"), detail.get("part"))
                for index, detail in enumerate(record.contact_details) if isinstance(detail, dict)]
    target = record.instruction_target
    if target is not None:
        entries += [(f"instruction_target.contacts.{finger}", finger, None if part == ANY_PART else part)
                    for finger, part in target.contacts.items()]
        entries += [("instruction_target.part", None, target.part)]
        entries += [(f"instruction_target.excluded_parts[{i}]", None, part) for i, part in enumerate(target.excluded_parts)]
        entries += [(f"instruction_target.other_parts[{i}]", None, part) for i, part in enumerate(target.other_parts)]
        entries += [(f"instruction_target.idle_fingers[{i}]", finger, None) for i, finger in enumerate(target.idle_fingers)]
    for where, finger, part in entries:
        if finger is not None and finger not in fingers:
            raise RecordError(f"{where}: hand '{spec.name}' has no finger '{finger}'; its fingers: {', '.join(fingers)}")
        if parts is not None and part is not None and part not in parts:
            raise RecordError(f"{where}: the object has no part '{part}'; its parts: {', '.join(parts)}")


def record_to_vector(record: GraspRecord, spec) -> np.ndarray:
    """Flatten to ``[x, y, z, qw, qx, qy, qz, q_0 .. q_{n-1}]`` (metres, unit quaternion, spec joint order)."""
    validate_record(record, spec)
    joints = [record.joints[name] for name in spec.joint_names]
    return np.concatenate([record.position_m, record.quaternion_wxyz, joints]).astype(float)


def vector_to_record(vector: np.ndarray, spec, object_ref: ObjectRef, **fields: Any) -> GraspRecord:
    """Inverse of `record_to_vector`; the quaternion is normalised (sign fixed to w >= 0)."""
    vector = np.asarray(vector, dtype=float).reshape(-1)
    expected = WRIST_VECTOR_SIZE + spec.num_joints
    if vector.size != expected:
        raise RecordError(f"a '{spec.name}' grasp vector has {expected} numbers, got {vector.size}")
    if not np.all(np.isfinite(vector)):
        raise RecordError("grasp vector contains NaN or infinity")
    quaternion = vector[3:7]
    norm = np.linalg.norm(quaternion)
    if norm < 1e-9:
        raise RecordError("grasp vector has a zero quaternion")
    quaternion = quaternion / norm
    if quaternion[0] < 0:
        quaternion = -quaternion
    joints = dict(zip(spec.joint_names, (float(v) for v in vector[7:])))
    return GraspRecord(
        hand=spec.name, object=object_ref, position_m=vector[:3].copy(), quaternion_wxyz=quaternion,
        joints=joints, **fields,
    )


def read_records(path: str | Path) -> tuple[list[tuple[int, GraspRecord]], list[tuple[int, str]]]:
    """Read a JSONL file.

    Returns:
        (records, errors): ``records`` as (line number, record); ``errors`` as (line number, message)
        for every line that could not be parsed. Blank lines are ignored; nothing is dropped silently.

    Raises:
        RecordError: ``path`` is missing, is a folder, or is not UTF-8 text (e.g. a binary file).
    """
    path = Path(path)
    if path.is_dir():
        inside = path / "grasps.jsonl"  # what synthesis writes in its --out folder
        hint = f" (did you mean {inside}?)" if inside.is_file() else ""
        raise RecordError(f"{path} is a folder; a JSONL file of grasp records is expected{hint}")
    if not path.is_file():
        raise RecordError(f"grasp file not found: {path}")
    records: list[tuple[int, GraspRecord]] = []
    errors: list[tuple[int, str]] = []
    try:
        with path.open("r", encoding="utf-8") as handle:
            for line_number, line in enumerate(handle, start=1):
                if not line.strip():
                    continue
                try:
                    records.append((line_number, record_from_dict(json.loads(line))))
                except json.JSONDecodeError as error:
                    errors.append((line_number, f"invalid JSON: {error.msg} (column {error.colno})"))
                except RecordError as error:
                    errors.append((line_number, str(error)))
    except UnicodeDecodeError:  # a binary file (.npy, .ply, ...) given as the grasps
        raise RecordError(f"not a UTF-8 text JSONL file: {path}") from None
    return records, errors


def atomic_write_text(path: str | Path, text: str) -> Path:
    """Write ``text`` to ``path`` atomically (see `graspopt.fileio.atomic_write`)."""
    return atomic_write(path, text)


def write_records(path: str | Path, records: Iterable[GraspRecord | dict[str, Any]]) -> Path:
    """Write records as JSONL, atomically (a reader never sees a half-written file)."""
    lines = []
    for record in records:
        data = record_to_dict(record) if isinstance(record, GraspRecord) else _jsonable(record)
        lines.append(json.dumps(data, sort_keys=False))
    return atomic_write_text(path, "\n".join(lines) + ("\n" if lines else ""))
