"""Cheap static features of a projected grasp candidate, read before the simulated lift.

The lift (`graspopt.verification`) squeezes each independent joint a fixed step past the grasp
in the hand's closing direction; a finger whose joints sit at their limits in that direction
cannot press, and contacts that all push from one side hold nothing against gravity. These
features say how much of that a candidate has, from the spec, the pose and the static
measurement `graspopt.evaluate.GraspAnalyzer.measure` already made (no simulation).
`LiftScreenConfig` / `lift_score` turn them into the attempt policy's choice of which candidate
to simulate (`graspopt.attempt`). What they predict is measured in docs/benchmarks.md ("Why
candidates fail the lift test"): the typical failure is a finger whose closing motion slides
along the surface instead of pressing into it. Frames: O object, H hand; metres and radians.
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import combinations

import numpy as np

from graspopt.record import PALM

# The squeeze step the features measure travel against: the lift protocol's, rad and m.
SQUEEZE_REVOLUTE_RAD = 0.3
SQUEEZE_PRISMATIC_M = 0.01


def joint_fingers(plant, hand_model, spec) -> list[str | None]:
    """For each joint of ``spec`` (spec order), the finger its child link belongs to (None: palm)."""
    return [spec.finger_of_link(plant.GetJointByName(name, hand_model).child_body().name())
            for name in spec.joint_names]


def closing_travel(spec, q: np.ndarray, prismatic: set[str]) -> np.ndarray:
    """Per joint (spec order), the room left to its limit in the closing direction (the sign of
    closed_pose - open_pose) as a fraction of the squeeze step (0 at the limit, capped at 1);
    NaN for joints that do not move when the hand closes."""
    q = np.asarray(q, float)
    closing = np.asarray(spec.closed_pose, float) - np.asarray(spec.open_pose, float)
    room = np.where(closing > 0, spec.upper - q, q - spec.lower)
    step = np.array([SQUEEZE_PRISMATIC_M if name in prismatic else SQUEEZE_REVOLUTE_RAD for name in spec.joint_names])
    fraction = np.clip(room / step, 0.0, 1.0)
    return np.where(np.abs(closing) > 1e-9, fraction, np.nan)


def finger_travel(travel: np.ndarray, fingers: list[str | None]) -> dict[str, float]:
    """finger -> the largest closing travel fraction over its moving joints (a finger can press
    while any of its joints can still close)."""
    out: dict[str, float] = {}
    for value, finger in zip(travel, fingers):
        if finger is None or np.isnan(value):
            continue
        out[finger] = max(out.get(finger, 0.0), float(value))
    return out


def finger_normals(contact_details: list[dict]) -> dict[str, np.ndarray]:
    """finger (or palm) -> the unit mean outward object normal of its contacts (O)."""
    sums: dict[str, np.ndarray] = {}
    for detail in contact_details:
        sums[detail["finger"]] = sums.get(detail["finger"], np.zeros(3)) + np.asarray(detail["normal_O"], float)
    return {finger: total / max(np.linalg.norm(total), 1e-12) for finger, total in sums.items()}


def normal_imbalance(normals: dict[str, np.ndarray]) -> float:
    """|mean of the per-finger unit normals|: 0 when equal pushes balance, 1 when all push one way."""
    if not normals:
        return 1.0
    return float(np.linalg.norm(np.mean(list(normals.values()), axis=0)))


def max_opposition(normals: dict[str, np.ndarray]) -> float:
    """The largest -n_i . n_j over pairs of touching fingers (1: exactly opposed; -1 with < 2)."""
    values = [-float(a @ b) for a, b in combinations(normals.values(), 2)]
    return max(values, default=-1.0)


def pressing(kinematics, spec, X_OH, q: np.ndarray, contact_details: list[dict], prismatic: set[str],
             step_rad: float = 0.05, step_m: float = 0.002) -> dict[str, float]:
    """finger -> how squarely closing the hand presses its contacts into the object: the largest
    over its contact links of cos(angle) between the contact point's motion, when every joint
    closes a small step (`graspopt.verification.step_along_closing`), and the inward normal
    (1: straight in, 0: sliding along the surface, < 0: pulling away). The palm does not move."""
    from graspopt.verification import step_along_closing

    before = kinematics.link_poses(X_OH, q)
    after = kinematics.link_poses(X_OH, step_along_closing(spec, q, step_rad, step_m, prismatic))
    out: dict[str, float] = {}
    for detail in contact_details:
        link, finger = detail["link"], detail["finger"]
        if finger == PALM or link not in before:
            continue
        p_L = before[link].inverse() @ np.asarray(detail["point_O"], float)
        motion = after[link] @ p_L - before[link] @ p_L
        length = float(np.linalg.norm(motion))
        value = float(-(motion @ np.asarray(detail["normal_O"], float)) / length) if length > 1e-9 else 0.0
        out[finger] = max(out.get(finger, -1.0), value)
    return out


def squeeze_imbalance(normals: dict[str, np.ndarray], press: dict[str, float]) -> float:
    """|sum of the inward normals of fingers that press in (press > 0.3), weighted by how
    squarely| / their count: what the squeeze would push the object with, if nothing held it
    (0: the pushes balance; 1: they all push one way; 1 when no finger presses)."""
    pushes = [max(press.get(finger, 0.0), 0.0) * normals[finger] for finger in normals
              if finger != PALM and press.get(finger, 0.0) > 0.3]
    if not pushes:
        return 1.0
    return float(np.linalg.norm(np.sum(pushes, axis=0)) / len(pushes))


def static_features(bench, X_OH, q: np.ndarray, measured: dict) -> dict:
    """Cheap features of one measured candidate (see the module docstring).

    Keys: epsilon, fc_residual, contact_fingers (fingers other than the palm), palm_contact,
    normal_imbalance, max_opposition, wrench_energy (`graspopt.quality.wrench_energy` of the
    contacts about the centre of mass), min_finger_travel_rad (smallest closing travel of a
    touching finger, in rad-equivalents of the squeeze step), fingers_without_travel (touching
    fingers with less than a third of the squeeze step left), near_links (links within 1 cm
    but not in contact), min_free_distance_mm (nearest link that is not in contact).
    """
    from graspopt.quality import wrench_energy

    spec = bench.spec
    scene = bench.query.scene
    prismatic = scene.prismatic_joints()
    travel = finger_travel(closing_travel(spec, q, prismatic), joint_fingers(scene.plant, scene.hand_model, spec))
    details = measured["contact_details"]
    normals = finger_normals(details)
    touching = [finger for finger in normals if finger != PALM]
    touching_travel = [travel.get(finger, 0.0) for finger in touching]
    contact_links = {detail["link"] for detail in details}
    near = bench.query.hand_object_distances(X_OH, q, 0.01)
    free = [pair.distance_m for pair in near if pair.link not in contact_links]
    if details:
        points = np.array([detail["point_O"] for detail in details], float)
        outward = np.array([detail["normal_O"] for detail in details], float)
        center = np.asarray(bench.object.com_O, float)
        rho = max(0.01, float(np.linalg.norm(points - center, axis=1).max()))
        energy = wrench_energy(points, outward, center, rho)[0]
    else:
        energy = 1.0
    press = pressing(bench.kinematics, spec, X_OH, q, details, prismatic)
    return {
        "pressing_fingers": sum(value > 0.3 for value in press.values()),
        "min_press": min(press.values(), default=-1.0),
        "squeeze_imbalance": squeeze_imbalance(normals, press),
        "epsilon": float(measured["epsilon"]),
        "fc_residual": float(measured["fc_residual"]),
        "contact_fingers": len(touching),
        "palm_contact": PALM in normals,
        "normal_imbalance": normal_imbalance(normals),
        "max_opposition": max_opposition(normals),
        "wrench_energy": float(energy),
        "min_finger_travel_rad": SQUEEZE_REVOLUTE_RAD * min(touching_travel, default=0.0),
        "fingers_without_travel": sum(value < 1.0 / 3.0 for value in touching_travel),
        "near_links": len({pair.link for pair in near} - contact_links),
        "min_free_distance_mm": 1000.0 * min(free, default=0.01),
    }


@dataclass(frozen=True)
class LiftScreenConfig:
    """Which projected candidates of an attempt go to the simulated lift (`SynthesisConfig.screen`).

    With the defaults an attempt projects its best closed start only and simulates it if it
    passes the acceptance rule, as synthesis always did. With ``candidates`` > 1 it projects
    up to that many of its closed starts (best start score first), scores each accepted one
    with `lift_score` and simulates only the best (stopping early at a full score); with
    ``min_score`` > 0 it simulates nothing when the best scores below it. With ``simulate`` > 1
    an attempt whose simulated candidate fails simulates its next best accepted candidate, up to
    that many simulations (a failing lift stops early and is cheap); the first to pass is kept.

    Attributes:
        candidates: closed starts of an attempt that may be projected and measured (>= 1).
        min_score: the lift score (0-4) a candidate needs to be simulated.
        max_fc_residual: a `lift_score` point for a force-closure QP residual below this.
        min_press: a point when every touching finger's contact is pressed in at least this
            squarely by closing (`pressing`, a cosine).
        min_near_links: a point when at least this many links not in contact are within 1 cm.
        simulate: accepted candidates of an attempt that may be simulated, best score first,
            until one passes (>= 1; a value above ``candidates`` is lowered to it, so a config
            that lowers ``candidates`` alone stays valid and names the screen it runs).
        closure_first: rank every candidate in force closure (epsilon > 0) above every one that
            is not, then by score (`rank`); by default epsilon > 0 is one point of four.
    """

    candidates: int = 1
    min_score: int = 0
    max_fc_residual: float = 0.1
    min_press: float = 0.3
    min_near_links: int = 1
    simulate: int = 1
    closure_first: bool = False

    def __post_init__(self) -> None:
        if self.candidates < 1 or not 0 <= self.min_score <= MAX_LIFT_SCORE:
            raise ValueError(f"candidates must be >= 1 and min_score in [0, {MAX_LIFT_SCORE}], "
                             f"got {self.candidates}, {self.min_score}")
        if self.simulate < 1:
            raise ValueError(f"simulate must be >= 1, got {self.simulate}")
        object.__setattr__(self, "simulate", min(self.simulate, self.candidates))

    def rank(self, lift: tuple[int, float]) -> tuple:
        """The sort key of a candidate's `lift_score` (higher first)."""
        return (lift[1] > 0, *lift) if self.closure_first else lift

    @property
    def active(self) -> bool:
        """Whether the screen does anything (else synthesis runs as it always did)."""
        return self.candidates > 1 or self.min_score > 0


MAX_LIFT_SCORE = 4


def lift_score(features: dict, config: LiftScreenConfig) -> tuple[int, float]:
    """(points, epsilon): one point each for epsilon > 0, a QP residual below
    ``config.max_fc_residual``, every touching finger pressed in (``min_press``) and links
    near the object beyond the contacts (``min_near_links``); higher is better.

    On 188 candidates of the held-out library objects that reached the lift (docs/benchmarks.md,
    "Why candidates fail the lift test") 9 % of those with 0-2 points passed, 46 % with 3-4.
    """
    points = (int(features["epsilon"] > 0) + int(features["fc_residual"] < config.max_fc_residual)
              + int(features["min_press"] >= config.min_press) + int(features["near_links"] >= config.min_near_links))
    return points, float(features["epsilon"])
