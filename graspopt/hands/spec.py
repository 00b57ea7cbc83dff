"""Hand specs: the validated data a hand is (joints, couplings, fingers, pads, poses, axes).

`HandSpec` is what `spec.yaml` parses into (schema in docs/hand_spec.md); `parse_spec_file`
validates a file and raises `HandError` naming the file and the field. Frames: H is the hand
frame (the root body named in the spec), L a link's body frame; metres and radians.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from graspopt.record import PALM

HAND_PATH_ENV = "GRASPOPT_HAND_PATH"
SPEC_FILE = "spec.yaml"
_POSE_TOL = 1e-6  # rad or m; open/closed poses must satisfy couplings and limits to this tolerance
# How synthesis may start an attempt (`graspopt.synthesize.SynthesisConfig.starts`); a spec names
# the one that suits its hand with ``synthesis_starts`` (docs/hand_spec.md).
SYNTHESIS_STARTS = ("surface", "antipodal", "both")


class HandError(ValueError):
    """A hand spec or hand model is invalid or inconsistent; the message says what to fix."""


class UnknownHandError(HandError):
    """No hand of the requested name exists in the search directories."""


@dataclass(frozen=True)
class JointSpec:
    """One finger joint. Limits in rad (revolute) or m (prismatic)."""

    name: str
    lower: float
    upper: float


@dataclass(frozen=True)
class Coupling:
    """q_follower = ratio * q_leader + offset (offset in rad or m)."""

    follower: str
    leader: str
    ratio: float
    offset: float


@dataclass(frozen=True)
class ContactCandidate:
    """A pad that may touch the object: pad point p_LC (m) and unit outward normal n_L, in link frame L."""

    link: str
    finger: str
    point_L: np.ndarray
    normal_L: np.ndarray


@dataclass(frozen=True)
class HandSpec:
    """A validated hand spec. Arrays are read-only; joint vectors follow `joints` order."""

    name: str
    folder: Path
    sdf_path: Path
    hand_frame: str
    notes: str
    approach_axis_H: np.ndarray  # (3,) unit palm normal (grasp side), in H
    palm_point_H: np.ndarray  # (3,) m, in H
    joints: tuple[JointSpec, ...]
    couplings: tuple[Coupling, ...]
    fingers: dict[str, tuple[str, ...]]
    contact_candidates: tuple[ContactCandidate, ...]
    fingertips: dict[str, tuple[str, np.ndarray]]
    open_pose: np.ndarray  # (num_joints,)
    closed_pose: np.ndarray  # (num_joints,)
    synthesis_starts: str = "both"  # how synthesis starts attempts with starts="auto" (SYNTHESIS_STARTS)

    @property
    def joint_names(self) -> tuple[str, ...]:
        return tuple(j.name for j in self.joints)

    @property
    def num_joints(self) -> int:
        return len(self.joints)

    @property
    def lower(self) -> np.ndarray:
        return np.array([j.lower for j in self.joints])

    @property
    def upper(self) -> np.ndarray:
        return np.array([j.upper for j in self.joints])

    @property
    def independent_joint_names(self) -> tuple[str, ...]:
        followers = {c.follower for c in self.couplings}
        return tuple(n for n in self.joint_names if n not in followers)

    @property
    def num_independent(self) -> int:
        return len(self.independent_joint_names)

    def coupling_matrix(self) -> tuple[np.ndarray, np.ndarray]:
        """Returns (A, b) with q_full = A @ q_ind + b; A (num_joints, num_independent), b (num_joints,)."""
        names = self.joint_names
        ind = {n: i for i, n in enumerate(self.independent_joint_names)}
        A = np.zeros((self.num_joints, self.num_independent))
        b = np.zeros(self.num_joints)
        couplings = {c.follower: c for c in self.couplings}
        for row, n in enumerate(names):
            if n in couplings:
                c = couplings[n]
                A[row, ind[c.leader]] = c.ratio
                b[row] = c.offset
            else:
                A[row, ind[n]] = 1.0
        return A, b

    def expand(self, q_ind: np.ndarray) -> np.ndarray:
        """Independent joint vector (num_independent,) -> full joint vector (num_joints,)."""
        q_ind = np.asarray(q_ind, dtype=float)
        if q_ind.shape != (self.num_independent,):
            raise HandError(f"{self.name}: expected q_ind of shape ({self.num_independent},), got {q_ind.shape}")
        A, b = self.coupling_matrix()
        return A @ q_ind + b

    def reduce(self, q_full: np.ndarray) -> np.ndarray:
        """Full joint vector (num_joints,) -> independent joints (num_independent,); followers are dropped."""
        q_full = np.asarray(q_full, dtype=float)
        if q_full.shape != (self.num_joints,):
            raise HandError(f"{self.name}: expected q_full of shape ({self.num_joints},), got {q_full.shape}")
        index = {n: i for i, n in enumerate(self.joint_names)}
        return q_full[[index[n] for n in self.independent_joint_names]]

    def finger_of_link(self, link: str) -> str | None:
        """The finger owning `link`, or None (e.g. for the palm / hand frame link)."""
        for finger, links in self.fingers.items():
            if link in links:
                return finger
        return None

    def joint_vector(self, mapping: dict[str, float]) -> np.ndarray:
        """Joint-name -> value mapping to a (num_joints,) vector; every joint must be given exactly once."""
        unknown = sorted(set(mapping) - set(self.joint_names))
        missing = [n for n in self.joint_names if n not in mapping]
        if unknown or missing:
            raise HandError(f"{self.name}: joint mapping has unknown joints {unknown} and misses {missing}; "
                            f"expected exactly {list(self.joint_names)}")
        return np.array([float(mapping[n]) for n in self.joint_names])


# ----------------------------------------------------------------------------- registry


def _vec3(value, what: str, unit: bool = False) -> np.ndarray:
    try:
        v = np.array([float(x) for x in value])
    except (TypeError, ValueError):
        raise HandError(f"{what} must be a list of 3 numbers, got {value!r}") from None
    if v.shape != (3,):
        raise HandError(f"{what} must have 3 entries, got {len(v)}")
    if unit:
        norm = np.linalg.norm(v)
        if abs(norm - 1.0) > 1e-3:
            raise HandError(f"{what} must be a unit vector (norm {norm:.4f})")
        v = v / norm
    v.setflags(write=False)
    return v


def _require(raw: dict, key: str, kind, path: str):
    if key not in raw:
        raise HandError(f"{path}: missing required key '{key}'")
    if not isinstance(raw[key], kind):
        raise HandError(f"{path}: '{key}' must be a {getattr(kind, '__name__', kind)}, got {type(raw[key]).__name__}")
    return raw[key]


def _pose_vector(raw_pose, joints, couplings, what: str) -> np.ndarray:
    names = [j.name for j in joints]
    if not isinstance(raw_pose, dict):
        raise HandError(f"{what} must map joint names to values")
    unknown = sorted(set(raw_pose) - set(names))
    missing = [n for n in names if n not in raw_pose]
    if unknown or missing:
        raise HandError(f"{what}: unknown joints {unknown}, missing joints {missing}")
    q = np.array([float(raw_pose[n]) for n in names])
    for j, v in zip(joints, q):
        if not j.lower - _POSE_TOL <= v <= j.upper + _POSE_TOL:
            raise HandError(f"{what}: {j.name} = {v} outside [{j.lower}, {j.upper}]")
    index = {n: i for i, n in enumerate(names)}
    for c in couplings:
        expected = c.ratio * q[index[c.leader]] + c.offset
        if abs(q[index[c.follower]] - expected) > _POSE_TOL:
            raise HandError(f"{what}: {c.follower} = {q[index[c.follower]]} violates coupling "
                            f"{c.follower} = {c.ratio} * {c.leader} + {c.offset} (= {expected})")
    q.setflags(write=False)
    return q


@functools.lru_cache(maxsize=None)
def parse_spec_file(spec_path: str) -> HandSpec:
    path = Path(spec_path)
    try:
        raw = yaml.safe_load(path.read_text())
    except yaml.YAMLError as e:
        raise HandError(f"{path}: not valid YAML: {e}") from None
    if not isinstance(raw, dict):
        raise HandError(f"{path}: top level must be a mapping")
    try:
        return _build_spec(raw, path)
    except HandError as e:
        message = str(e)
        raise HandError(message if message.startswith(str(path)) else f"{path}: {message}") from None
    except (TypeError, ValueError, KeyError) as e:
        raise HandError(f"{path}: malformed entry ({type(e).__name__}: {e})") from None


def _build_spec(raw: dict, path: Path) -> HandSpec:
    name = _require(raw, "name", str, str(path))
    if name != path.parent.name:
        raise HandError(f"name '{name}' must equal its folder name '{path.parent.name}'")
    sdf_path = path.parent / _require(raw, "sdf", str, str(path))
    if not sdf_path.is_file():
        raise HandError(f"sdf file {sdf_path} does not exist")
    joints = tuple(JointSpec(str(j["name"]), float(j["lower"]), float(j["upper"]))
                   for j in _require(raw, "joints", list, str(path)))
    names = [j.name for j in joints]
    if len(set(names)) != len(names) or not names:
        raise HandError(f"'joints' must be a non-empty list of unique names, got {names}")
    for j in joints:
        if not j.lower <= j.upper:
            raise HandError(f"joint {j.name}: lower {j.lower} > upper {j.upper}")
    couplings = tuple(Coupling(str(c["follower"]), str(c["leader"]), float(c["ratio"]), float(c.get("offset", 0.0)))
                      for c in raw.get("couplings") or [])
    followers = [c.follower for c in couplings]
    for c in couplings:
        if c.follower not in names or c.leader not in names:
            raise HandError(f"coupling {c.follower} <- {c.leader} names a joint not in 'joints'")
        if c.leader in followers or c.follower == c.leader:
            raise HandError(f"coupling {c.follower} <- {c.leader}: leaders must be independent joints (no chains)")
    if len(set(followers)) != len(followers):
        raise HandError(f"a joint follows more than one leader: {followers}")
    fingers = {str(f): tuple(str(link) for link in links) for f, links in _require(raw, "fingers", dict, str(path)).items()}
    candidates = []
    for c in _require(raw, "contact_candidates", list, str(path)):
        finger = str(c["finger"])
        if finger != PALM and finger not in fingers:
            raise HandError(f"contact candidate on {c['link']}: finger '{finger}' is neither '{PALM}' nor in 'fingers'")
        if finger != PALM and c["link"] not in fingers[finger]:
            raise HandError(f"contact candidate: link {c['link']} is not listed under finger '{finger}'")
        candidates.append(ContactCandidate(str(c["link"]), finger, _vec3(c["point_L"], f"{c['link']} point_L"),
                                           _vec3(c["normal_L"], f"{c['link']} normal_L", unit=True)))
    fingertips = {}
    for finger, tip in _require(raw, "fingertips", dict, str(path)).items():
        if finger not in fingers or tip["link"] not in fingers[finger]:
            raise HandError(f"fingertip '{finger}': finger or link {tip.get('link')} not in 'fingers'")
        fingertips[str(finger)] = (str(tip["link"]), _vec3(tip["point_L"], f"fingertip {finger} point_L"))
    return HandSpec(
        name=name, folder=path.parent, sdf_path=sdf_path,
        hand_frame=_require(raw, "hand_frame", str, str(path)), notes=str(raw.get("notes", "")),
        approach_axis_H=_vec3(_require(raw, "approach_axis_H", list, str(path)), "approach_axis_H", unit=True),
        palm_point_H=_vec3(_require(raw, "palm_point_H", list, str(path)), "palm_point_H"),
        joints=joints, couplings=couplings, fingers=fingers, contact_candidates=tuple(candidates),
        fingertips=fingertips,
        open_pose=_pose_vector(_require(raw, "open_pose", dict, str(path)), joints, couplings, "open_pose"),
        closed_pose=_pose_vector(_require(raw, "closed_pose", dict, str(path)), joints, couplings, "closed_pose"),
        synthesis_starts=_synthesis_starts(raw, str(path)))


def _synthesis_starts(raw: dict, where: str) -> str:
    """The spec's optional ``synthesis_starts`` (default "both"), checked."""
    value = raw.get("synthesis_starts", "both")
    if value not in SYNTHESIS_STARTS:
        raise HandError(f"{where}: synthesis_starts must be one of {list(SYNTHESIS_STARTS)}, got {value!r}")
    return str(value)


# ----------------------------------------------------------------------------- plants
