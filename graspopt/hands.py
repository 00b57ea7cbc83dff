"""Hand registry and hand kinematics.

A hand is data: `models/sdf/<name>/<name>.sdf` plus `spec.yaml` (schema in docs/hand_spec.md).
This module finds hands, validates their specs, parses them into a MultibodyPlant (floating root
= hand frame H, couplings as SAP coupler constraints) and offers FK and surface sampling.
"""

from __future__ import annotations

import argparse
import functools
import json
import os
import re
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml
from pydrake.geometry import Box, Capsule, Cylinder, Shape, Sphere
from pydrake.math import RigidTransform
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph, DiscreteContactSolver, MultibodyPlant
from pydrake.multibody.tree import ModelInstanceIndex
from pydrake.systems.framework import DiagramBuilder

from graspopt.cli import UserError, existing_dir, run_main

HAND_PATH_ENV = "GRASPOPT_HAND_PATH"
SPEC_FILE = "spec.yaml"
_POSE_TOL = 1e-6  # rad or m; open/closed poses must satisfy couplings and limits to this tolerance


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


def builtin_hand_dir() -> Path:
    """The repository's built-in hand folder, `<repo>/models/sdf`."""
    return Path(__file__).resolve().parent.parent / "models" / "sdf"


def hand_search_dirs(extra_dirs=()) -> list[Path]:
    """Built-in dir, then $GRASPOPT_HAND_PATH entries (os.pathsep-separated), then `extra_dirs`; deduplicated."""
    env = [p for p in os.environ.get(HAND_PATH_ENV, "").split(os.pathsep) if p]
    dirs: list[Path] = []
    for d in [builtin_hand_dir(), *env, *extra_dirs]:
        p = Path(d).expanduser().resolve()
        if p not in dirs:
            dirs.append(p)
    return dirs


def _hand_folders(extra_dirs=()) -> dict[str, Path]:
    folders: dict[str, Path] = {}
    for d in hand_search_dirs(extra_dirs):
        if not d.is_dir():
            continue
        for sub in sorted(d.iterdir()):
            if (sub / SPEC_FILE).is_file():
                if sub.name in folders:
                    raise HandError(f"hand '{sub.name}' is defined twice ({folders[sub.name]} and {sub}); "
                                    "rename one folder or drop one search dir")
                folders[sub.name] = sub
    return folders


def list_hands(extra_dirs=()) -> list[str]:
    """Names of all hands (folders holding a spec.yaml) in the search directories, sorted."""
    return sorted(_hand_folders(extra_dirs))


def load_hand_spec(name: str, extra_dirs=()) -> HandSpec:
    """Loads and validates the spec of hand `name` (cached per spec file).

    Raises:
        UnknownHandError: no such hand; the message lists the known names.
        HandError: the spec is malformed; the message names the file and the field.
    """
    folders = _hand_folders(extra_dirs)
    if name not in folders:
        raise UnknownHandError(f"unknown hand '{name}'; known hands: {sorted(folders)} "
                               f"(add a folder via --hand-dir or ${HAND_PATH_ENV})")
    return _parse_spec_file(str(folders[name] / SPEC_FILE))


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
def _parse_spec_file(spec_path: str) -> HandSpec:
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
        if finger != "palm" and finger not in fingers:
            raise HandError(f"contact candidate on {c['link']}: finger '{finger}' is neither 'palm' nor in 'fingers'")
        if finger != "palm" and c["link"] not in fingers[finger]:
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
        closed_pose=_pose_vector(_require(raw, "closed_pose", dict, str(path)), joints, couplings, "closed_pose"))


# ----------------------------------------------------------------------------- plants


def _supports_couplers(plant: MultibodyPlant) -> bool:
    return plant.time_step() > 0 and plant.get_discrete_contact_solver() == DiscreteContactSolver.kSap


def add_hand_to_plant(plant: MultibodyPlant, spec: HandSpec, model_name: str | None = None, *,
                      allow_uncoupled: bool = False) -> ModelInstanceIndex:
    """Parses the hand SDF into `plant` (not finalized); the root body H stays free (floating base).

    Couplings become Drake coupler constraints, which need a discrete plant using the SAP solver
    (`MultibodyPlant(time_step > 0)`; Drake 1.51's default approximation kLagged already uses SAP).

    Args:
        plant: an unfinalized plant, registered with a SceneGraph if geometry is needed.
        spec: the hand spec.
        model_name: model instance name (default: the SDF model name); needed for several copies.
        allow_uncoupled: on a plant without SAP, parse without coupler constraints instead of
            raising (for optimisation in reduced coordinates, where `coupling_matrix` holds them).

    Returns:
        The hand's model instance.
    """
    if plant.is_finalized():
        raise HandError("add_hand_to_plant needs an unfinalized plant")
    parser = Parser(plant)
    if spec.couplings and not _supports_couplers(plant):
        if not allow_uncoupled:
            raise HandError(f"hand '{spec.name}' has couplings, which need a discrete SAP plant: use "
                            "MultibodyPlant(time_step=...) with DiscreteContactApproximation kSap/kLagged/kSimilar, "
                            "or pass allow_uncoupled=True")
        text = re.sub(r"<drake:mimic[^>]*/>", "", spec.sdf_path.read_text())
        models = parser.AddModelsFromString(text, "sdf")
    else:
        models = parser.AddModels(str(spec.sdf_path))
    if len(models) != 1:
        raise HandError(f"{spec.sdf_path}: expected exactly one <model>, got {len(models)}")
    model = models[0]
    if model_name is not None:
        plant.RenameModelInstance(model, model_name)
    _check_plant_matches_spec(plant, model, spec)
    return model


def _check_plant_matches_spec(plant: MultibodyPlant, model: ModelInstanceIndex, spec: HandSpec) -> None:
    if not plant.HasBodyNamed(spec.hand_frame, model):
        raise HandError(f"{spec.sdf_path}: no link named hand_frame '{spec.hand_frame}'")
    for j in spec.joints:
        if not plant.HasJointNamed(j.name, model):
            raise HandError(f"{spec.sdf_path}: spec joint '{j.name}' is not in the SDF")
        joint = plant.GetJointByName(j.name, model)
        sdf_limits = (joint.position_lower_limits()[0], joint.position_upper_limits()[0])
        if not np.allclose(sdf_limits, (j.lower, j.upper), atol=1e-9):
            raise HandError(f"{spec.folder / SPEC_FILE}: limits of {j.name} {(j.lower, j.upper)} differ from SDF {sdf_limits}")
    body_names = {plant.get_body(b).name() for b in plant.GetBodyIndices(model)}
    for link in {c.link for c in spec.contact_candidates} | {t[0] for t in spec.fingertips.values()} | \
            {link for links in spec.fingers.values() for link in links}:
        if link not in body_names:
            raise HandError(f"{spec.folder / SPEC_FILE}: link '{link}' is not in {spec.sdf_path.name}")


def joint_position_indices(plant: MultibodyPlant, model: ModelInstanceIndex, spec: HandSpec) -> np.ndarray:
    """Index in the plant's full q of each spec joint, in spec order; (num_joints,) int."""
    return np.array([plant.GetJointByName(n, model).position_start() for n in spec.joint_names], dtype=int)


# ----------------------------------------------------------------------------- kinematics


def _shape_area(shape: Shape) -> float:
    if isinstance(shape, Box):
        a, b, c = shape.size()
        return 2 * (a * b + b * c + c * a)
    if isinstance(shape, Sphere):
        return 4 * np.pi * shape.radius() ** 2
    if isinstance(shape, Capsule):
        return 2 * np.pi * shape.radius() * shape.length() + 4 * np.pi * shape.radius() ** 2
    if isinstance(shape, Cylinder):
        return 2 * np.pi * shape.radius() * shape.length() + 2 * np.pi * shape.radius() ** 2
    raise HandError(f"collision shape {type(shape).__name__} is not a primitive (box, sphere, capsule, cylinder)")


def _unit_vectors(rng: np.random.Generator, n: int) -> np.ndarray:
    v = rng.normal(size=(n, 3))
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def _sample_shape_surface(shape: Shape, n: int, rng: np.random.Generator) -> np.ndarray:
    """n points uniformly distributed on the surface of `shape`, in its geometry frame G; (n, 3)."""
    if isinstance(shape, Sphere):
        return shape.radius() * _unit_vectors(rng, n)
    if isinstance(shape, Box):
        half = np.asarray(shape.size()) / 2
        face_areas = np.array([half[1] * half[2], half[0] * half[2], half[0] * half[1]])
        axis = rng.choice(3, size=n, p=face_areas / face_areas.sum())
        p = rng.uniform(-1, 1, size=(n, 3)) * half
        p[np.arange(n), axis] = np.where(rng.random(n) < 0.5, -1, 1) * half[axis]
        return p
    r, length = shape.radius(), shape.length()
    cap_area = 4 * np.pi * r**2 if isinstance(shape, Capsule) else 2 * np.pi * r**2
    on_side = rng.random(n) < (2 * np.pi * r * length) / (2 * np.pi * r * length + cap_area)
    theta = rng.uniform(0, 2 * np.pi, n)
    p = np.column_stack([r * np.cos(theta), r * np.sin(theta), rng.uniform(-length / 2, length / 2, n)])
    caps = ~on_side
    if isinstance(shape, Capsule):  # hemispheres centred at z = +-length/2
        d = _unit_vectors(rng, int(caps.sum()))
        p[caps] = r * d + np.outer(np.where(d[:, 2] >= 0, 1, -1) * length / 2, [0, 0, 1])
    else:  # flat discs at z = +-length/2
        rho = r * np.sqrt(rng.random(int(caps.sum())))
        p[caps] = np.column_stack([rho * np.cos(theta[caps]), rho * np.sin(theta[caps]),
                                   np.where(rng.random(int(caps.sum())) < 0.5, -1, 1) * length / 2])
    return p


class HandKinematics:
    """A finalized discrete SAP plant holding only the hand (floating root H), for FK and sampling.

    Frames: the world of this plant is the object frame O (W == O), so link poses are X_OL.
    Build once per hand and reuse; `set_configuration` mutates `context`.
    """

    def __init__(self, spec: HandSpec, time_step: float = 1e-3):
        self.spec = spec
        builder = DiagramBuilder()
        self.plant, self.scene_graph = AddMultibodyPlantSceneGraph(builder, time_step)
        self.model = add_hand_to_plant(self.plant, spec)
        self.plant.Finalize()
        self.diagram = builder.Build()
        self.diagram_context = self.diagram.CreateDefaultContext()
        self.context = self.plant.GetMyMutableContextFromRoot(self.diagram_context)
        self._root = self.plant.GetBodyByName(spec.hand_frame, self.model)
        self._q_index = joint_position_indices(self.plant, self.model, spec)
        self._bodies = [self.plant.get_body(b) for b in self.plant.GetBodyIndices(self.model)]
        inspector = self.scene_graph.model_inspector()
        self._geometries = [(body.name(), inspector.GetShape(g), inspector.GetPoseInFrame(g), g)
                            for body in self._bodies for g in self.plant.GetCollisionGeometriesForBody(body)]
        self._surface_cache: dict[tuple[int, int], tuple[np.ndarray, np.ndarray]] = {}

    def set_configuration(self, X_OH: RigidTransform, q: np.ndarray) -> None:
        """Sets the hand pose X_OH and the full joint vector q (num_joints,), spec order."""
        q = np.asarray(q, dtype=float)
        if q.shape != (self.spec.num_joints,):
            raise HandError(f"{self.spec.name}: expected q of shape ({self.spec.num_joints},), got {q.shape}")
        self.plant.SetFreeBodyPose(self.context, self._root, X_OH)
        positions = self.plant.GetPositions(self.context)
        positions[self._q_index] = q
        self.plant.SetPositions(self.context, positions)

    def link_poses(self, X_OH: RigidTransform, q: np.ndarray) -> dict[str, RigidTransform]:
        """X_OL for every link of the hand."""
        self.set_configuration(X_OH, q)
        return {b.name(): self.plant.EvalBodyPoseInWorld(self.context, b) for b in self._bodies}

    def fingertip_positions(self, X_OH: RigidTransform, q: np.ndarray) -> dict[str, np.ndarray]:
        """Finger -> fingertip point p_O (3,), m."""
        X_OL = self.link_poses(X_OH, q)
        return {f: X_OL[link] @ p_L for f, (link, p_L) in self.spec.fingertips.items()}

    def closing_axis_H(self) -> np.ndarray:
        """The hand's grip (closing) axis in H, unit, sign as the SVD gives it: the principal axis
        of its fingertips' open-to-closed motion and open spread, across the approach axis (the
        Panda's finger axis, the thumb-to-fingers axis of a dexterous hand)."""
        approach = np.asarray(self.spec.approach_axis_H, float)
        approach = approach / np.linalg.norm(approach)
        open_tips = np.array(list(self.fingertip_positions(RigidTransform(), self.spec.open_pose).values()))
        closed_tips = np.array(list(self.fingertip_positions(RigidTransform(), self.spec.closed_pose).values()))
        spread = np.vstack([closed_tips - open_tips, open_tips - open_tips.mean(axis=0)])
        spread = spread - np.outer(spread @ approach, approach)
        _, _, vt = np.linalg.svd(spread, full_matrices=False)
        return vt[0] / np.linalg.norm(vt[0])

    def collision_geometries(self) -> list[tuple[str, Shape, RigidTransform]]:
        """(link name, shape, X_LG) of every collision primitive of the hand."""
        return [(link, shape, X_LG) for link, shape, X_LG, _ in self._geometries]

    def posed_primitives(self, X_OH: RigidTransform, q: np.ndarray) -> list:
        """Every collision primitive posed at (X_OH, q): `graspopt.primitives.PosedPrimitive`s in O."""
        from graspopt.primitives import PosedPrimitive

        X_OL = self.link_poses(X_OH, q)
        return [PosedPrimitive(link, shape, X_OL[link] @ X_LG) for link, shape, X_LG, _ in self._geometries]

    def self_collisions(self, q: np.ndarray, margin: float = 0.0) -> list[tuple[str, str, float]]:
        """Unfiltered hand geometry pairs closer than `margin` (m) at q: (link A, link B, signed distance)."""
        self.set_configuration(RigidTransform(), q)
        query = self.scene_graph.get_query_output_port().Eval(
            self.scene_graph.GetMyContextFromRoot(self.diagram_context))
        inspector = query.inspector()
        link_of = {g: link for link, _, _, g in self._geometries}
        return [(link_of[r.id_A], link_of[r.id_B], r.distance)
                for r in query.ComputeSignedDistancePairwiseClosestPoints(max_distance=max(margin, 0.0) + 1e-3)
                if r.distance < margin and inspector.GetFrameId(r.id_A) != inspector.GetFrameId(r.id_B)]

    def sample_surface_points(self, X_OH: RigidTransform, q: np.ndarray, num_points: int = 512,
                              seed: int = 0) -> np.ndarray:
        """Area-weighted points on the collision primitives' surfaces, posed at (X_OH, q); (num_points, 3) in O.

        Deterministic: link-frame samples are drawn once per (num_points, seed) and cached.
        """
        key = (int(num_points), int(seed))
        if key not in self._surface_cache:
            rng = np.random.default_rng(seed)
            areas = np.array([_shape_area(shape) for _, shape, _, _ in self._geometries])
            which = np.sort(rng.choice(len(areas), size=num_points, p=areas / areas.sum()))
            p_L = np.zeros((num_points, 3))
            for i in np.unique(which):
                rows = which == i
                _, shape, X_LG, _ = self._geometries[i]
                p_L[rows] = (X_LG @ _sample_shape_surface(shape, int(rows.sum()), rng).T).T
            self._surface_cache[key] = (which, p_L)
        which, p_L = self._surface_cache[key]
        X_OL = self.link_poses(X_OH, q)
        p_O = np.empty_like(p_L)
        for i in np.unique(which):
            rows = which == i
            p_O[rows] = (X_OL[self._geometries[i][0]] @ p_L[rows].T).T
        return p_O

    def sample_link_surface_points(self, X_OH: RigidTransform, q: np.ndarray, points_per_geometry: int = 64,
                                   seed: int = 0) -> dict[str, np.ndarray]:
        """Link name -> (K, 3) points on that link's collision primitives, posed at (X_OH, q), in O.

        Every primitive gets ``points_per_geometry`` samples whatever its size (contact
        annotation must see small fingertip pads too). Deterministic; link-frame samples cached.
        """
        key = ("per_geometry", int(points_per_geometry), int(seed))
        if key not in self._surface_cache:
            rng = np.random.default_rng(seed)
            per_link: dict[str, list[np.ndarray]] = {}
            for link, shape, X_LG, _ in self._geometries:
                points = (X_LG @ _sample_shape_surface(shape, points_per_geometry, rng).T).T
                per_link.setdefault(link, []).append(points)
            self._surface_cache[key] = {link: np.vstack(chunks) for link, chunks in per_link.items()}
        X_OL = self.link_poses(X_OH, q)
        return {link: (X_OL[link] @ p_L.T).T for link, p_L in self._surface_cache[key].items()}


# ----------------------------------------------------------------------------- CLI


def _rounded(vector: np.ndarray) -> list[float]:
    return [round(float(v), 6) + 0.0 for v in vector]  # + 0.0: no "-0.0" in the JSON


def registry_json(extra_dirs=()) -> list[dict]:
    """A JSON-able summary of every hand: joints (with couplings), counts, fingers, and its axes in
    H: the approach axis (palm normal, from the spec), the closing axis (unsigned, from the
    fingertips' motion, see `HandKinematics.closing_axis_H`) and the palm point (m)."""
    out = []
    for name in list_hands(extra_dirs):
        spec = load_hand_spec(name, extra_dirs)
        couplings = {c.follower: c for c in spec.couplings}
        joints = []
        for j in spec.joints:
            entry = {"name": j.name, "lower": j.lower, "upper": j.upper}
            if j.name in couplings:
                c = couplings[j.name]
                entry.update(leader=c.leader, ratio=c.ratio, offset=c.offset)
            joints.append(entry)
        out.append({"name": name, "hand_frame": spec.hand_frame, "sdf": str(spec.sdf_path),
                    "num_finger_joints": spec.num_joints, "num_independent_dof": spec.num_independent,
                    "joints": joints, "fingers": {f: list(links) for f, links in spec.fingers.items()},
                    "approach_axis_H": _rounded(spec.approach_axis_H),
                    "closing_axis_H": _rounded(HandKinematics(spec).closing_axis_H()),
                    "palm_point_H": _rounded(spec.palm_point_H)})
    return out


@run_main
def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m graspopt.hands",
        description="List the registered hands (built-in, $GRASPOPT_HAND_PATH and --hand-dir folders).",
        epilog="example: python -m graspopt.hands --json --hand-dir tests/fixtures/hands")
    parser.add_argument("--json", action="store_true", help="print the registry as JSON")
    parser.add_argument("--hand-dir", action="append", default=[], metavar="DIR", type=existing_dir,
                        help="extra folder whose sub-folders with a spec.yaml are hands (repeatable)")
    args = parser.parse_args(argv)
    try:
        registry = registry_json([str(d) for d in args.hand_dir])
    except HandError as e:
        raise UserError(str(e)) from None
    if args.json:
        print(json.dumps(registry, indent=2))
        return 0
    print(f"{'hand':<12}{'joints':>7}{'indep.':>7}  fingers")
    for hand in registry:
        print(f"{hand['name']:<12}{hand['num_finger_joints']:>7}{hand['num_independent_dof']:>7}  "
              f"{', '.join(hand['fingers'])}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
