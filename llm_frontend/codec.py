"""Grasps <-> bins: the front end's numpy codec (no torch, no tokenizer).

A grasp becomes a per-hand vector of *grasp values* ``[x, y, z, r_0 .. r_5, q_ind...]``: the wrist
position, the wrist rotation R_OH as its first two columns (the continuous "6-D" representation,
unitless, decoded by Gram-Schmidt) and the hand's independent joints (radians or metres, spec
order; coupled followers are recomputed from their leaders). Each value is discretised into
`NUM_BINS` uniform bins between per-hand lower and upper bounds fitted on a dataset, as in the
seed paper: ``B = floor((p - L) / W)``, decoded to the bin centre ``L + (B + 1/2) W``.

**Position frame.** The encoder reads the object's points as ``p_N = (p_S - origin_S) / radius_m``
(`CloudFrame`; `pointcloud.ObjectCloud.normalised`). A codec with ``position_frame = "cloud"``
bins the wrist position in that same frame (unit: cloud radii), so the LM predicts positions in
the frame it sees and the decoded position is scaled back by the cloud's radius. A codec with
``position_frame = "object"`` (codec.json version 1, e.g. models/graspllm/tiny-mini) bins the
position in metres, ``p_S - origin_S``.

**Position anchor.** The binned position is that of a point A fixed in the hand frame H:
``p_A = p_H + R_OH a_H``. With ``a_H = 0`` (every codec before version 3, e.g. tiny-mini) it is
the wrist origin, which sits 5-12 cm off the object, so an error in the rotation the LM predicts
swings the fingers by that lever arm. A codec fitted with ``anchor="grasp_centre"`` takes, per
hand, ``a_H`` = the mean over the training grasps of the contact centroid in H
(`grasp_centre_offsets`): the position it bins lies among the points the encoder reads, and
decoding puts the wrist back at ``p_H = p_A - R_OH a_H``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Iterable, Mapping, Sequence

import numpy as np

from graspopt.record import GraspRecord, ObjectRef, stored_pose, vector_to_record
from llm_frontend.constants import NUM_BINS

WRIST_VALUE_NAMES = ("x_m", "y_m", "z_m", "r_0", "r_1", "r_2", "r_3", "r_4", "r_5")
CLOUD_POSITION_NAMES = ("x_r", "y_r", "z_r")  # the position in cloud radii (position_frame "cloud")
POSITION_FRAMES = ("object", "cloud")
# Default wrist position bounds for a hand with no data yet: metres (object frame) or cloud radii.
DEFAULT_POSITION_BOUND_M = 0.35
DEFAULT_POSITION_BOUND_RADII = 3.0
CODEC_VERSION = 3  # 1: no position_frame field, positions in metres ("object"); 2: no anchors
ANCHORS = ("wrist", "grasp_centre")


class CodecError(ValueError):
    """A grasp, bound set or codec file that cannot be used; the message says why."""


@dataclass(frozen=True)
class CloudFrame:
    """The frame of the points the encoder reads: ``p_N = (p_S - origin_S) / radius_m``.

    S is the frame the grasp records are given in (the object frame O for library objects);
    ``origin_S`` (3,) metres is the cloud's centre in S, ``radius_m`` its radius (max |p - origin|).
    """

    origin_S: np.ndarray
    radius_m: float

    def __post_init__(self):
        origin = np.asarray(self.origin_S, dtype=float).reshape(3)
        if not (np.all(np.isfinite(origin)) and np.isfinite(self.radius_m) and self.radius_m > 0):
            raise CodecError(f"a cloud frame needs a finite origin and a positive radius, got {self.radius_m!r}")
        object.__setattr__(self, "origin_S", origin)
        object.__setattr__(self, "radius_m", float(self.radius_m))


IDENTITY_FRAME = CloudFrame(np.zeros(3), 1.0)

# ----------------------------------------------------------------------------- grasp values


def rotation_to_6d(R: np.ndarray) -> np.ndarray:
    """First two columns of a rotation matrix (3, 3), stacked column-major: (6,)."""
    R = np.asarray(R, dtype=float)
    return np.concatenate([R[:, 0], R[:, 1]])


def rotation_from_6d(values: np.ndarray) -> np.ndarray:
    """Nearest rotation (3, 3) to a 6-D value: Gram-Schmidt on the two columns, third = a x b.

    A second column parallel to the first (a model can emit that) is replaced by a fixed
    perpendicular direction, so every decoded answer is a rotation.

    Raises:
        CodecError: the first column is zero.
    """
    values = np.asarray(values, dtype=float).reshape(6)
    a, b = values[:3], values[3:]
    if np.linalg.norm(a) < 1e-9:
        raise CodecError("6-D rotation has a zero first column")
    a = a / np.linalg.norm(a)
    b = b - a * float(a @ b)
    if np.linalg.norm(b) < 1e-6:
        helper = np.array([1.0, 0.0, 0.0]) if abs(a[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
        b = helper - a * float(a @ helper)
    b = b / np.linalg.norm(b)
    return np.column_stack([a, b, np.cross(a, b)])


def value_names(spec, position_frame: str = "object") -> tuple[str, ...]:
    """Names of a hand's grasp values: the wrist's nine, then its independent joints."""
    position = CLOUD_POSITION_NAMES if position_frame == "cloud" else WRIST_VALUE_NAMES[:3]
    return position + WRIST_VALUE_NAMES[3:] + tuple(spec.independent_joint_names)


def check_position_frame(position_frame: str) -> str:
    if position_frame not in POSITION_FRAMES:
        raise CodecError(f"unknown position frame {position_frame!r}; expected one of {POSITION_FRAMES}")
    return position_frame


def to_frame(values: np.ndarray, frame: CloudFrame, position_frame: str) -> np.ndarray:
    """Grasp values with the wrist position (metres in S) moved into the codec's position frame:
    ``p - origin_S`` (metres, "object") or ``(p - origin_S) / radius_m`` (radii, "cloud")."""
    out = np.array(values, dtype=float)
    out[:3] = out[:3] - frame.origin_S
    if check_position_frame(position_frame) == "cloud":
        out[:3] /= frame.radius_m
    return out


def from_frame(values: np.ndarray, frame: CloudFrame, position_frame: str) -> np.ndarray:
    """Inverse of `to_frame`: the wrist position back in metres in S."""
    out = np.array(values, dtype=float)
    if check_position_frame(position_frame) == "cloud":
        out[:3] *= frame.radius_m
    out[:3] = out[:3] + frame.origin_S
    return out


def grasp_values(record: GraspRecord, spec, anchor_H: Sequence[float] | None = None) -> np.ndarray:
    """A record's grasp values (see the module docstring), shape (9 + independent joints,).
    ``anchor_H`` (3,) metres in the hand frame: the point whose position (in S) is the first
    three values, ``p_H + R_OH anchor_H``; None is the wrist origin."""
    if record.hand != spec.name:
        raise CodecError(f"record is for hand '{record.hand}', codec spec is '{spec.name}'")
    R = record.X_OH().rotation().matrix()
    q_ind = spec.reduce(np.array([record.joints[name] for name in spec.joint_names], dtype=float))
    position = np.asarray(record.position_m, float)
    if anchor_H is not None:
        position = position + R @ np.asarray(anchor_H, float)
    return np.concatenate([position, rotation_to_6d(R), q_ind])


def record_from_values(values: np.ndarray, spec, object_ref: ObjectRef, anchor_H: Sequence[float] | None = None,
                       **fields: Any) -> GraspRecord:
    """Inverse of `grasp_values` (same ``anchor_H``): a record with followers recomputed and
    joints clipped to limits."""
    values = np.asarray(values, dtype=float).reshape(-1)
    expected = len(WRIST_VALUE_NAMES) + spec.num_independent
    if values.size != expected:
        raise CodecError(f"a '{spec.name}' grasp has {expected} values, got {values.size}")
    if not np.all(np.isfinite(values)):
        raise CodecError("grasp values contain NaN or infinity")
    from pydrake.math import RigidTransform, RotationMatrix

    R = rotation_from_6d(values[3:9])
    position = values[:3] if anchor_H is None else values[:3] - R @ np.asarray(anchor_H, float)
    X_OH = RigidTransform(RotationMatrix(R), position)
    _, position, wxyz = stored_pose(X_OH)
    joints = np.clip(spec.expand(values[9:]), spec.lower, spec.upper)
    return vector_to_record(np.concatenate([position, wxyz, joints]), spec, object_ref, **fields)


# ----------------------------------------------------------------------------- bounds and bins


@dataclass(frozen=True)
class HandBounds:
    """Per-value bin range of one hand: ``lower[i] <= value i <= upper[i]`` (units of each value)."""

    hand: str
    names: tuple[str, ...]
    lower: np.ndarray
    upper: np.ndarray

    def __post_init__(self):
        lower, upper = np.asarray(self.lower, float), np.asarray(self.upper, float)
        if lower.shape != (len(self.names),) or upper.shape != lower.shape:
            raise CodecError(f"{self.hand}: bounds need {len(self.names)} lower and upper values")
        if not (np.all(np.isfinite(lower)) and np.all(np.isfinite(upper)) and np.all(upper > lower)):
            raise CodecError(f"{self.hand}: bounds must be finite with upper > lower")
        object.__setattr__(self, "lower", lower)
        object.__setattr__(self, "upper", upper)

    def to_json(self) -> dict[str, Any]:
        return {"hand": self.hand, "names": list(self.names), "lower": self.lower.tolist(), "upper": self.upper.tolist()}

    @staticmethod
    def from_json(data: Mapping[str, Any]) -> "HandBounds":
        return HandBounds(str(data["hand"]), tuple(data["names"]), np.array(data["lower"]), np.array(data["upper"]))


def default_bounds(spec, position_frame: str = "object") -> HandBounds:
    """Bounds for a hand without data: +-DEFAULT_POSITION_BOUND_M (or _RADII in the cloud frame),
    [-1, 1] rotation, joint limits."""
    index = {name: i for i, name in enumerate(spec.joint_names)}
    ind = [index[name] for name in spec.independent_joint_names]
    bound = DEFAULT_POSITION_BOUND_RADII if check_position_frame(position_frame) == "cloud" else DEFAULT_POSITION_BOUND_M
    lower = np.concatenate([np.full(3, -bound), np.full(6, -1.0), spec.lower[ind]])
    upper = np.concatenate([np.full(3, bound), np.full(6, 1.0), spec.upper[ind]])
    return HandBounds(spec.name, value_names(spec, position_frame), lower, upper)


def fit_bounds(spec, values: np.ndarray, margin: float = 0.05, position_frame: str = "object") -> HandBounds:
    """Bounds that cover ``values`` (M, n) widened by ``margin`` x range on each side.

    Rotation values stay within [-1, 1] and joints within their limits; a value with no spread
    (e.g. a joint never moved) keeps the default range. With no rows, `default_bounds`.
    """
    fallback = default_bounds(spec, position_frame)
    values = np.asarray(values, dtype=float)
    if values.size == 0:
        return fallback
    if values.ndim != 2 or values.shape[1] != len(fallback.names):
        raise CodecError(f"{spec.name}: expected values of shape (M, {len(fallback.names)}), got {values.shape}")
    low, high = values.min(axis=0), values.max(axis=0)
    spread = high - low
    lower = np.maximum(low - margin * spread, np.where(np.arange(low.size) < 3, -np.inf, fallback.lower))
    upper = np.minimum(high + margin * spread, np.where(np.arange(low.size) < 3, np.inf, fallback.upper))
    flat = upper - lower < 1e-6
    lower[flat], upper[flat] = fallback.lower[flat], fallback.upper[flat]
    return HandBounds(spec.name, fallback.names, lower, upper)


def to_bins(values: np.ndarray, bounds: HandBounds, num_bins: int = NUM_BINS) -> np.ndarray:
    """Bin index of each value (clipped into [0, num_bins)), as int64."""
    values = np.asarray(values, dtype=float)
    if values.shape != bounds.lower.shape:
        raise CodecError(f"{bounds.hand}: expected {bounds.lower.size} values, got {values.shape}")
    if not np.all(np.isfinite(values)):
        raise CodecError(f"{bounds.hand}: grasp values contain NaN or infinity")
    width = (bounds.upper - bounds.lower) / num_bins
    return np.clip(np.floor((values - bounds.lower) / width), 0, num_bins - 1).astype(np.int64)


def from_bins(bins: Sequence[int], bounds: HandBounds, num_bins: int = NUM_BINS) -> np.ndarray:
    """Bin centres of ``bins`` (the inverse of `to_bins` up to half a bin width)."""
    bins = np.asarray(bins)
    if bins.shape != bounds.lower.shape:
        raise CodecError(f"{bounds.hand}: a grasp has {bounds.lower.size} bins, got {bins.size}")
    if not np.issubdtype(bins.dtype, np.integer) or bins.min() < 0 or bins.max() >= num_bins:
        raise CodecError(f"bins must be integers in [0, {num_bins})")
    width = (bounds.upper - bounds.lower) / num_bins
    return bounds.lower + (bins + 0.5) * width


@dataclass(frozen=True)
class GraspCodec:
    """Grasps <-> bins for several hands. ``bounds`` by hand name; ``num_bins`` per value;
    ``position_frame`` "object" (metres) or "cloud" (radii of the cloud the encoder reads);
    ``anchors``: hand -> the point a_H (3,) metres in the hand frame whose position is binned (see
    the module docstring); a hand without one bins its wrist origin."""

    bounds: Mapping[str, HandBounds]
    num_bins: int = NUM_BINS
    position_frame: str = "object"
    anchors: Mapping[str, tuple[float, float, float]] = field(default_factory=dict)

    def __post_init__(self):
        check_position_frame(self.position_frame)
        anchors = {}
        for hand, offset in dict(self.anchors).items():
            offset = tuple(float(v) for v in np.asarray(offset, float).reshape(-1))
            if len(offset) != 3 or not np.all(np.isfinite(offset)):
                raise CodecError(f"{hand}: a position anchor is 3 finite numbers (metres in the hand frame)")
            anchors[str(hand)] = offset
        object.__setattr__(self, "anchors", anchors)

    def anchor(self, hand: str) -> tuple[float, float, float] | None:
        """The hand's position anchor a_H (metres, hand frame), or None for the wrist origin."""
        return self.anchors.get(hand)

    def raw_values(self, record: GraspRecord, spec) -> np.ndarray:
        """A record's grasp values with this codec's anchor, the position in metres in S."""
        return grasp_values(record, spec, self.anchor(record.hand))

    @property
    def hands(self) -> tuple[str, ...]:
        return tuple(sorted(self.bounds))

    def num_values(self, hand: str) -> int:
        return len(self._bounds(hand).names)

    def _bounds(self, hand: str) -> HandBounds:
        if hand not in self.bounds:
            raise CodecError(f"the codec has no bounds for hand '{hand}'; it knows {list(self.hands)}")
        return self.bounds[hand]

    def _frame(self, frame: CloudFrame | None) -> CloudFrame:
        if frame is None:
            if self.position_frame == "cloud":
                raise CodecError("this codec bins the wrist position in the cloud's frame: pass the cloud's CloudFrame")
            return IDENTITY_FRAME
        return frame

    def values(self, record: GraspRecord, spec, frame: CloudFrame | None = None) -> np.ndarray:
        """A record's grasp values with the position in this codec's frame (see `to_frame`)."""
        return to_frame(self.raw_values(record, spec), self._frame(frame), self.position_frame)

    def encode(self, record: GraspRecord, spec, frame: CloudFrame | None = None) -> np.ndarray:
        """A record's bins, shape (num_values(hand),). ``frame``: the cloud the model reads
        (required when position_frame is "cloud"; None means origin 0, radius 1)."""
        return to_bins(self.values(record, spec, frame), self._bounds(record.hand), self.num_bins)

    def decode(self, hand: str, bins: Sequence[int], spec, object_ref: ObjectRef, frame: CloudFrame | None = None,
               **fields: Any) -> GraspRecord:
        """Bins back to a record: wrist pose in S (metres; the frame ``frame.origin_S`` is given
        in), joints within limits."""
        values = from_frame(from_bins(bins, self._bounds(hand), self.num_bins), self._frame(frame), self.position_frame)
        return record_from_values(values, spec, object_ref, self.anchor(hand), **fields)

    def to_json(self) -> dict[str, Any]:
        """codec.json: version 2 when no hand has an anchor (the files of earlier codecs, byte for
        byte), else version 3 with ``anchors``."""
        data = {"version": CODEC_VERSION if self.anchors else 2, "position_frame": self.position_frame, "num_bins": self.num_bins,
                "bounds": [self.bounds[h].to_json() for h in self.hands]}
        if self.anchors:
            data["anchors"] = {hand: list(offset) for hand, offset in sorted(self.anchors.items())}
        return data

    @staticmethod
    def from_json(data: Mapping[str, Any]) -> "GraspCodec":
        """Read codec.json: version 3, 2 (no anchors) or 1 (no position_frame: positions in metres)."""
        version = data.get("version")
        if version not in (1, 2, CODEC_VERSION):
            raise CodecError(f"grasp codec version {version!r} is not 1, 2 or {CODEC_VERSION}")
        frame = "object" if version == 1 else str(data.get("position_frame"))
        bounds = {b["hand"]: HandBounds.from_json(b) for b in data["bounds"]}
        anchors = dict(data.get("anchors") or {}) if version == CODEC_VERSION else {}
        return GraspCodec(bounds, int(data["num_bins"]), check_position_frame(frame), anchors)


def yaw_matrix(angle_rad: float) -> np.ndarray:
    """The rotation (3, 3) by ``angle_rad`` about z."""
    c, s = np.cos(angle_rad), np.sin(angle_rad)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def rotate_about_z(values: np.ndarray, angle_rad: float) -> np.ndarray:
    """Grasp values of the same grasp on the object turned by ``angle_rad`` about O's z axis
    (wrist position and both rotation columns turn; joints do not)."""
    Rz = yaw_matrix(angle_rad)
    out = np.array(values, dtype=float)
    for start in (0, 3, 6):
        out[start:start + 3] = Rz @ out[start:start + 3]
    return out


# Indices of the values that a turn about z mixes: x, y of the position and of both rotation columns.
_YAW_POSITION = (0, 1)
_YAW_ROTATION = (3, 4, 6, 7)


def yaw_symmetric(bounds: HandBounds, values: np.ndarray, margin: float = 0.05) -> HandBounds:
    """``bounds`` widened to cover every turn of ``values`` (M, n) about z: x and y get the
    symmetric range of the largest horizontal wrist distance, the rotations' x/y parts [-1, 1]."""
    lower, upper = bounds.lower.copy(), bounds.upper.copy()
    if len(values):
        radius = float(np.max(np.hypot(values[:, 0], values[:, 1]))) * (1.0 + margin)
    else:
        radius = float(bounds.upper[0])
    lower[list(_YAW_POSITION)], upper[list(_YAW_POSITION)] = -radius, radius
    lower[list(_YAW_ROTATION)], upper[list(_YAW_ROTATION)] = -1.0, 1.0
    return HandBounds(bounds.hand, bounds.names, lower, upper)


def grasp_centre_offsets(records: Iterable[GraspRecord]) -> dict[str, tuple[float, float, float]]:
    """hand -> the mean, over its records with contacts, of the contact centroid in the hand
    frame H (metres): ``R_OH^T (mean_i c_i - p_H)`` with c_i the records' ``contact_details``
    points (object frame). A point fixed in H that sits where the hand holds things."""
    centroids_H: dict[str, list[np.ndarray]] = {}
    for record in records:
        points = [d["point_O"] for d in record.contact_details if "point_O" in d]
        if not points:
            continue
        R = record.X_OH().rotation().matrix()
        centroid_H = R.T @ (np.mean(np.asarray(points, float), axis=0) - np.asarray(record.position_m, float))
        centroids_H.setdefault(record.hand, []).append(centroid_H)
    return {hand: tuple(float(v) for v in np.mean(rows, axis=0)) for hand, rows in sorted(centroids_H.items())}


def fit_codec(records: Iterable[GraspRecord], specs: Mapping[str, Any], num_bins: int = NUM_BINS,
              margin: float = 0.05, yaw_invariant: bool = False, position_frame: str = "object",
              frames: Mapping[str, Sequence[CloudFrame]] | None = None, anchor: str = "wrist") -> GraspCodec:
    """A codec whose bounds cover ``records`` (normally the training split); hands in ``specs``
    without records get `default_bounds`. ``yaw_invariant``: the bounds also cover the grasps
    turned by any angle about z (training with yaw augmentation, see `rotate_about_z`).

    ``frames``: the cloud frames each object is shown in (object id -> frames; e.g. its full
    cloud and its partial views); every record is fitted in every frame of its object. Needed
    when ``position_frame`` is "cloud"; without it the identity frame is used.

    ``anchor``: "wrist" bins the wrist origin; "grasp_centre" bins each hand's mean contact
    centroid (`grasp_centre_offsets` of ``records``; a hand without contacts keeps its wrist).
    """
    check_position_frame(position_frame)
    if anchor not in ANCHORS:
        raise CodecError(f"unknown position anchor {anchor!r}; expected one of {ANCHORS}")
    records = list(records)
    anchors = grasp_centre_offsets(records) if anchor == "grasp_centre" else {}
    values: dict[str, list[np.ndarray]] = {hand: [] for hand in specs}
    for record in records:
        if record.hand not in specs:
            raise CodecError(f"record {record.record_id} is for hand '{record.hand}', which has no spec here")
        raw = grasp_values(record, specs[record.hand], anchors.get(record.hand))
        if frames is None and position_frame == "cloud":
            raise CodecError("a codec in the cloud frame is fitted with the objects' cloud frames")
        object_frames = (IDENTITY_FRAME,) if frames is None else frames.get(record.object.id) or ()
        if not object_frames:
            raise CodecError(f"record {record.record_id}: no cloud frame for object {record.object.id!r}")
        values[record.hand] += [to_frame(raw, frame, position_frame) for frame in object_frames]
    bounds = {}
    for hand, rows in values.items():
        table = np.array(rows) if rows else np.empty((0, len(value_names(specs[hand]))))
        bounds[hand] = fit_bounds(specs[hand], table, margin, position_frame)
        if yaw_invariant:
            bounds[hand] = yaw_symmetric(bounds[hand], table, margin)
    return GraspCodec(bounds, num_bins, position_frame, anchors)  # every record's hand has a spec (checked above)
