"""Why a (hand, object) pair got no grasp: reasons a user can act on, never a silent zero.

`zero_yield_reason` looks at what is true of the pair before any attempt (is every convex piece
of the object wider than the hand opens? is the load of the verification more than a fingertip
grip at the hand's effort limits holds by friction?) and at what the attempts met (the count of
rejections at each stage), and says it in one sentence. When the attempts' grasps slipped in
the simulated lift, `payload_probe` measures whether the object's weight is why: it re-simulates
the grasps that held longest with the object made lighter (same shape, density scaled) and finds
the heaviest version they hold. Widths and openings are in metres, masses in kg, forces in N.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from pydrake.math import RigidTransform
from pydrake.multibody.tree import JacobianWrtVariable

from graspopt.acceptance import FRICTION

_CLOSURES = (0.25, 0.5, 0.75)  # fractions of the way from the open to the closed pose for the grip estimate
_DIRECTIONS = 2000  # seeded unit directions (plus each hull's face normals) for the caliper widths
_WIDE_MARGIN = 1.05  # claim "too wide" only beyond 5 % more than the opening (the widths are estimates)
_REJECTIONS = {
    "no_surface_on_part": "no surface point on the requested part",
    "approach_failed": "the approach missed or collided",
    "too_few_contacts": "too few fingers reached the surface",
    "projection_failed": "the Drake program found no feasible grasp",
    "penetrating": "the grasps penetrated",
    "not_force_closure": "the grasps were not in force closure",
    "off_part": "the fingers left the requested part",
    "wrong_contacts": "the requested finger contacts were not made",
    "failed_verification": "the grasps slipped in the simulated lift",
    "screened_out": "the grasps scored too low to be worth a simulated lift",
}


def _kg(mass_kg: float) -> str:
    """A mass for a sentence: three decimals, or two significant digits below 10 g (0.00024)."""
    return f"{mass_kg:.3f}" if mass_kg >= 0.01 else f"{mass_kg:.2g}"


def _newtons(force_N: float) -> str:
    """A force for a sentence: one decimal, or two significant digits below 0.1 N."""
    return f"{force_N:.1f}" if force_N >= 0.1 else f"{force_N:.2g}"


def opening_m(kinematics) -> float:
    """The hand's widest opening across its closing axis: the spread of the fingertips along
    `HandKinematics.closing_axis_H` at the open pose (the aperture `graspopt.starts` uses)."""
    tips = np.array(list(kinematics.fingertip_positions(RigidTransform(), kinematics.spec.open_pose).values()))
    along = tips @ kinematics.closing_axis_H()
    return float(along.max() - along.min())


def caliper_width_m(vertices: np.ndarray, directions: np.ndarray) -> float:
    """Smallest extent of a point set over unit ``directions`` (K, 3): an estimate, from above,
    of its minimum width."""
    extents = vertices @ directions.T  # (V, K)
    return float((extents.max(axis=0) - extents.min(axis=0)).min())


def narrowest_piece(obj) -> tuple[float, str]:
    """(width m, part) of the object's narrowest convex piece: where a hand has the best chance to
    close across."""
    from scipy.spatial import ConvexHull, QhullError

    rng = np.random.default_rng(0)
    sampled = rng.normal(size=(_DIRECTIONS, 3))
    sampled /= np.linalg.norm(sampled, axis=1, keepdims=True)
    best = (float("inf"), "")
    for piece in obj.convex_pieces:
        vertices = np.asarray(piece.vertices_O, float)
        try:
            normals = ConvexHull(vertices).equations[:, :3]
        except (QhullError, ValueError):  # flat or degenerate piece: it is as thin as it gets
            normals = np.zeros((0, 3))
        width = caliper_width_m(vertices, np.vstack([sampled, normals]))
        best = min(best, (width, piece.part))
    return best


def fingertip_squeeze_N(kinematics, closure: float) -> float:
    """The largest total force the fingertips press toward their centroid at one pose, with every
    actuated joint within its effort limit and the pushes balancing (no net force on the object).

    The pose is ``closure`` of the way from the open to the closed pose (H at the origin). Each
    fingertip pushes with F_f >= 0 along the unit direction d_f to the fingertips' centroid; the
    independent joints (couplings as in `HandSpec.coupling_matrix`) must supply
    tau = sum_f F_f A^T J_f^T d_f (J_f the fingertip's translational Jacobian), |tau_j| <= effort_j
    (0 for a joint without an actuator). A linear programme: maximise sum_f F_f.
    """
    from scipy.optimize import linprog

    spec, plant, model = kinematics.spec, kinematics.plant, kinematics.model
    effort = {}
    for index in plant.GetJointActuatorIndices(model):
        actuator = plant.get_joint_actuator(index)
        effort[actuator.joint().name()] = actuator.effort_limit()
    limits = np.array([effort.get(name, 0.0) for name in spec.independent_joint_names])
    A, _ = spec.coupling_matrix()  # (num_joints, num_independent)
    q = spec.open_pose + closure * (spec.closed_pose - spec.open_pose)
    tips = kinematics.fingertip_positions(RigidTransform(), q)  # sets the pose in kinematics.context
    centre = np.mean(list(tips.values()), axis=0)
    columns = [plant.GetJointByName(name, model).velocity_start() for name in spec.joint_names]
    torque_per_newton, push = [], []  # per fingertip: (num_independent,), (3,)
    for finger, (link, p_L) in spec.fingertips.items():
        J = plant.CalcJacobianTranslationalVelocity(
            kinematics.context, JacobianWrtVariable.kV, plant.GetBodyByName(link, model).body_frame(),
            np.asarray(p_L, float), plant.world_frame(), plant.world_frame())  # (3, nv)
        d = (centre - tips[finger]) / max(np.linalg.norm(centre - tips[finger]), 1e-9)
        torque_per_newton.append(d @ J[:, columns] @ A)
        push.append(d)
    G = np.array(torque_per_newton).T  # (num_independent, fingertips)
    result = linprog(-np.ones(G.shape[1]), A_ub=np.vstack([G, -G]), b_ub=np.concatenate([limits, limits]),
                     A_eq=np.array(push).T, b_eq=np.zeros(3), bounds=(0, None), method="highs")
    return float(-result.fun) if result.status == 0 else float("nan")  # nan: said as such, not hidden


def fingertip_hold_N(kinematics, friction: float = FRICTION) -> float:
    """What a fingertip grip at the hand's effort limits holds by friction: ``friction`` times the
    largest `fingertip_squeeze_N` over a few closures (`_CLOSURES`). An estimate, not a bound: it
    leaves out the palm and the inner links, which an enveloping grasp also presses with."""
    return friction * max(fingertip_squeeze_N(kinematics, closure) for closure in _CLOSURES)


def peak_load_N(mass_kg: float, protocol: str = "lift") -> float:
    """The largest load the verification protocol puts on the object: mass times the largest
    |gravity + disturbance| of its phases (the wrist's own lift acceleration, < 1 m/s^2, left out)."""
    from graspopt.protocols import get_protocol
    from graspopt.verification import GRAVITY_W

    phases = [phase for trial in get_protocol(protocol).trials for phase in trial]
    return mass_kg * max(np.linalg.norm(np.asarray(phase.accel_W, float) + (GRAVITY_W if phase.gravity else 0.0))
                         for phase in phases)


PROBE_STEPS = 3  # bisection steps over the mass fraction: resolution 1/8 of the object's mass


@dataclass(frozen=True)
class PayloadProbe:
    """How heavy a version of the object the grasps that slipped can hold (`payload_probe`).

    Attributes:
        mass_kg: the object's mass.
        grasps: how many slipped grasps were re-simulated.
        simulations: how many simulations the probe ran.
        held_kg: the heaviest scaled mass any of them held (None: none held even ``slipped_kg``).
        slipped_kg: the lightest scaled mass at which the grasp that held ``held_kg`` slipped
            (with ``held_kg`` None: the lightest mass tried, at which every grasp slipped).
    """

    mass_kg: float
    grasps: int
    simulations: int
    held_kg: float | None
    slipped_kg: float

    def sentence(self, protocol: str = "lift") -> str:
        """What the probe found, as a clause of `zero_yield_reason`."""
        one = self.grasps == 1
        grasps = "the grasp" if one else f"the {self.grasps} grasps"
        lighter = "re-simulated with the object made lighter (same shape, density scaled), "
        longest = f"that held longest in the {protocol} protocol"
        if self.held_kg is None:
            return (f"{lighter}{grasps} {longest} {'slips' if one else 'slip'} even at {self.slipped_kg:.3f} kg "
                    f"({self.slipped_kg / self.mass_kg:.0%} of its {_kg(self.mass_kg)} kg): "
                    f"{'it does' if one else 'they do'} not hold whatever the weight, so the weight is not why")
        best = grasps if one else f"the best of {grasps}"
        return (f"{lighter}{best} {longest} holds it at {self.held_kg:.3f} kg and slips at {self.slipped_kg:.3f} kg, "
                f"against its {_kg(self.mass_kg)} kg: the grasps found are too weak for its weight")


def with_mass_scaled(obj, fraction: float):
    """The object with its density (so its mass and inertia) scaled by ``fraction``; shape, parts,
    convex pieces and centre of mass unchanged."""
    return obj.with_mass(obj.mass_kg * fraction)


def payload_probe(spec, obj, grasps: Sequence[tuple[object, np.ndarray]], protocol: str = "lift",
                  kinematics=None, steps: int = PROBE_STEPS) -> PayloadProbe:
    """Bisect, for each grasp, the fraction of the object's mass at which it still holds.

    Args:
        spec: the hand spec; obj: the object; kinematics: its `graspopt.hands.HandKinematics`
            (built if None).
        grasps: (X_OH RigidTransform, q in spec order) of grasps that slipped at the object's
            own mass.
        protocol: the verification protocol name.
        steps: bisection steps per grasp over (0, 1]: the first tries 1/2, the resolution is 2^-steps.

    Returns:
        The heaviest mass any grasp held, and the lightest at which that grasp slipped.
    """
    from graspopt.verification import Verifier

    if not grasps:
        raise ValueError("payload_probe needs at least one grasp that slipped")
    verifiers: dict[float, Verifier] = {}

    def holds(X_OH, q, fraction: float) -> bool:
        if fraction not in verifiers:
            verifiers[fraction] = Verifier(spec, with_mass_scaled(obj, fraction), protocol, kinematics=kinematics)
        return verifiers[fraction].verify(X_OH, q).passed

    simulations = 0
    best_held, best_slipped = 0.0, 1.0
    lightest_tried = 1.0
    for X_OH, q in grasps:
        held, slipped = 0.0, 1.0
        for _ in range(steps):
            middle = 0.5 * (held + slipped)
            simulations += 1
            if holds(X_OH, q, middle):
                held = middle
            else:
                slipped = middle
        lightest_tried = min(lightest_tried, slipped)
        if held > best_held:
            best_held, best_slipped = held, slipped
    mass = float(obj.mass_kg)
    if best_held == 0.0:
        return PayloadProbe(mass, len(grasps), simulations, None, lightest_tried * mass)
    return PayloadProbe(mass, len(grasps), simulations, best_held * mass, best_slipped * mass)


def rejection_counts(stats: Mapping[str, float]) -> dict[str, int]:
    """Rejections by stage (the `_REJECTIONS` keys present in ``stats``), most frequent first."""
    counts = {key: int(stats.get(key, 0)) for key in _REJECTIONS if stats.get(key)}
    return dict(sorted(counts.items(), key=lambda item: (-item[1], item[0])))


@dataclass(frozen=True)
class Aperture:
    """The hand's widest opening against the object's narrowest convex piece (m)."""

    opening_m: float
    width_m: float
    part: str

    @property
    def too_wide(self) -> bool:
        """Every piece is wider than the hand opens (claimed only beyond `_WIDE_MARGIN`: the widths
        are estimates): a reason that holds before any attempt, whatever the attempts met."""
        return self.width_m > self.opening_m * _WIDE_MARGIN


def aperture(kinematics, obj) -> Aperture:
    """`opening_m` of the hand against `narrowest_piece` of the object."""
    width, part = narrowest_piece(obj)
    return Aperture(opening_m(kinematics), width, part)


def zero_yield_reason(spec, kinematics, obj, stats: Mapping[str, float], protocol: str = "lift",
                      probe: PayloadProbe | None = None, fit: Aperture | None = None) -> str:
    """One sentence on why no grasp of ``spec``'s hand on ``obj`` was kept.

    Args:
        spec: the hand spec; kinematics: its `graspopt.hands.HandKinematics`.
        obj: the object (its convex pieces and mass).
        stats: the attempt statistics of the pair (attempts and rejection counts).
        protocol: the verification protocol the grasps had to pass (for its peak load).
        probe: what `payload_probe` measured on the grasps that slipped, if it ran.
        fit: `aperture` of the hand and object, if the caller has it (computed otherwise).
    """
    fit = fit or aperture(kinematics, obj)
    opening, width, part = fit.opening_m, fit.width_m, fit.part
    if fit.too_wide:
        return (f"every part of the object is wider than the {spec.name}'s {opening * 100:.1f} cm opening "
                f"(narrowest: the {part}, about {width * 100:.1f} cm)")
    attempts = int(stats.get("attempts", 0))
    counts = rejection_counts(stats)
    if not attempts or not counts:
        return f"no attempt was made ({attempts} attempts)"
    key = next(iter(counts))
    load, hold = peak_load_N(obj.mass_kg, protocol), fingertip_hold_N(kinematics)
    # Not a verdict of infeasibility: the estimate leaves out the palm and the inner links, and an
    # Allegro grasp has held a 1.5 kg block (29.7 N) against its 11.5 N (docs/benchmarks.md).
    payload = (f"the {protocol} protocol's peak load ({_newtons(load)} N for {_kg(obj.mass_kg)} kg) is {load / hold:.1f} "
               f"times what a fingertip grip at the {spec.name}'s effort limits holds at friction {FRICTION:g} "
               f"({hold:.1f} N, an estimate): only a grasp that also bears on the palm or the inner links can "
               "hold it" if load > hold else
               f"the object weighs {_kg(obj.mass_kg)} kg ({protocol} peak load {_newtons(load)} N; a best-case "
               f"fingertip grip at the effort limits holds about {hold:.1f} N)")
    breakdown = ", ".join(f"{count} {name}" for name, count in counts.items())
    notes = []
    if stats.get("failed_also_verification"):
        notes.append(f"{int(stats['failed_also_verification'])} passed the {protocol} protocol and failed a further "
                     "one the run asked for")
    if stats.get("outside_margin"):
        notes.append(f"{int(stats['outside_margin'])} passed it outside the run's keep_within margin")
    if notes:
        breakdown += f" (of the failed_verification, {' and '.join(notes)})"
    measured = f"{probe.sentence(protocol)}; " if probe is not None else ""
    return (f"{attempts} attempts, none kept; most often {_REJECTIONS[key]} ({counts[key]} of {attempts}); "
            f"rejections by stage: {breakdown}; {measured}{payload}; its narrowest convex piece (of the {part}) "
            f"is about {width * 100:.1f} cm across, against a {opening * 100:.1f} cm opening")
