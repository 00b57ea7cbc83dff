"""Simulated grasp verification in Drake: does the grasp hold the object?

The hand is welded at the world origin (W == H: the wrist is held), the object is free, and the
finger actuators are driven by Drake's implicit PD controllers (gains scaled by the hands' own
effort limits) toward a squeeze target slightly past the grasp. Gravity, the inertial force of the
wrist's lift and the disturbances are applied to the object as external forces expressed in H;
for a wrist that only translates this is the same physics as moving the hand. A protocol is data
(`graspopt.protocols.Protocol`, with the scene it simulates in), so a new benchmark is a new
config, not a fork.
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import asdict, dataclass, field

import numpy as np
from pydrake.math import RigidTransform
from pydrake.multibody.math import SpatialForce
from pydrake.multibody.plant import ExternallyAppliedSpatialForce
from pydrake.systems.analysis import Simulator

from graspopt import hands as hands_module
from graspopt import metrics
from graspopt.protocols import LIFT, ForcePhase, Protocol, get_protocol
from graspopt.scene import Scene, build_scene

LOG = logging.getLogger(__name__)
GRAVITY_W = np.array([0.0, 0.0, -9.81])  # m/s^2 in the object's canonical frame (z up)


@dataclass
class PhaseResult:
    name: str
    max_translation_m: float
    max_rotation_deg: float
    passed: bool


@dataclass
class VerificationResult:
    """The outcome of one verification.

    Attributes:
        reason: empty on success; otherwise why it failed ("penetrating at start ...",
            "no contact after squeeze", "slipped during lift", "slipped under -z force", ...).
        phases: per phase (or per direction) the largest translation (m) and rotation (deg) of
            the object relative to the hand.
        contacts_after_squeeze: number of hand-object contact pairs after the (first) squeeze.
        initial_penetration_cm: two-sided penetration at the start (the larger of the
            hand-in-object and object-in-hand depths, both stored), cm; the start limit applies to it.
    """

    passed: bool
    reason: str
    protocol: str
    initial_penetration_cm: float
    contacts_after_squeeze: int = 0
    initial_penetration_hand_in_object_cm: float = float("nan")
    initial_penetration_object_in_hand_cm: float = float("nan")
    phases: list[PhaseResult] = field(default_factory=list)
    sim_time_s: float = 0.0
    wall_time_s: float = 0.0

    def to_json(self) -> dict:
        return asdict(self)


def minimum_jerk_acceleration(t: float, duration: float, height: float) -> float:
    """Acceleration (m/s^2) of a minimum-jerk rise of ``height`` m over ``duration`` s, at time t."""
    if duration <= 0 or t < 0 or t > duration:
        return 0.0
    tau = t / duration
    return height / duration**2 * (60 * tau - 180 * tau**2 + 120 * tau**3)


def step_along_closing(spec: "hands_module.HandSpec", q: np.ndarray, revolute_rad: float, prismatic_m: float,
                       prismatic: set[str]) -> np.ndarray:
    """``q`` with each independent joint moved in the hand's closing direction (the sign of
    closed_pose - open_pose) by ``revolute_rad`` or, for joints named in ``prismatic``,
    ``prismatic_m``; negative amounts open the hand. Clipped to the joint limits."""
    q_independent = spec.reduce(q)
    return np.clip(spec.expand(q_independent + closing_step(spec, revolute_rad, prismatic_m, prismatic)),
                   spec.lower, spec.upper)


def closing_step(spec: "hands_module.HandSpec", revolute_rad: float, prismatic_m: float,
                 prismatic: set[str]) -> np.ndarray:
    """(num_independent,) one closing step of each independent joint: ``revolute_rad`` (or
    ``prismatic_m`` for joints in ``prismatic``) times the sign of closed_pose - open_pose; 0 for
    joints that do not move when the hand closes. Limits are not applied."""
    closing = spec.reduce(spec.closed_pose) - spec.reduce(spec.open_pose)
    step = np.zeros(len(spec.independent_joint_names))
    for index, name in enumerate(spec.independent_joint_names):
        amount = prismatic_m if name in prismatic else revolute_rad
        step[index] = amount * np.sign(closing[index]) if abs(closing[index]) > 1e-9 else 0.0
    return step


def squeeze_target(spec: "hands_module.HandSpec", q: np.ndarray, protocol: Protocol, prismatic: set[str]) -> np.ndarray:
    """The PD target: each independent joint moved past ``q`` in the hand's closing direction,
    revolute joints by ``squeeze_revolute_rad``, prismatic ones by ``squeeze_prismatic_m``."""
    return step_along_closing(spec, q, protocol.squeeze_revolute_rad, protocol.squeeze_prismatic_m, prismatic)


def pregrasp_joints(spec: "hands_module.HandSpec", q: np.ndarray, protocol: Protocol, prismatic: set[str]) -> np.ndarray:
    """The fingers' opening before the close (``protocol.pregrasp_opening``), full joint vector."""
    if protocol.pregrasp_opening == "open_pose":
        return np.asarray(spec.open_pose, float).copy()
    return step_along_closing(spec, q, -protocol.pregrasp_margin_revolute_rad, -protocol.pregrasp_margin_prismatic_m,
                              prismatic)


def pregrasp_wrist(spec: "hands_module.HandSpec", X_OH: RigidTransform, backoff_m: float) -> RigidTransform:
    """X_OH moved ``backoff_m`` back along the hand's approach axis (O frame, metres)."""
    axis_H = np.asarray(spec.approach_axis_H, float)
    axis_O = X_OH.rotation().matrix() @ (axis_H / np.linalg.norm(axis_H))
    return RigidTransform(X_OH.rotation(), X_OH.translation() - backoff_m * axis_O)


def _relative_motion(X_ref: RigidTransform, X_now: RigidTransform) -> tuple[float, float]:
    """Translation (m) and rotation angle (deg) between two poses of the object in H."""
    translation = float(np.linalg.norm(X_now.translation() - X_ref.translation()))
    R = X_ref.rotation().inverse().multiply(X_now.rotation()).matrix()
    cosine = np.clip((np.trace(R) - 1.0) / 2.0, -1.0, 1.0)
    return translation, math.degrees(math.acos(cosine))


class Verifier:
    """Runs a protocol on grasps of one hand on one object; the diagram is built once."""

    def __init__(self, hand: "hands_module.HandSpec | str", obj, protocol: Protocol | str = LIFT, kinematics=None):
        self.protocol = get_protocol(protocol) if isinstance(protocol, str) else protocol
        self.spec = hands_module.load_hand_spec(hand) if isinstance(hand, str) else hand
        # DexGraspBench-style protocols simulate every object at one mass (density scaled).
        self.object = obj if self.protocol.object_mass_kg is None else obj.with_mass(self.protocol.object_mass_kg)
        self.scene: Scene = build_scene(self.spec, self.object, self.protocol.scene)
        self.kinematics = kinematics or hands_module.HandKinematics(self.spec)
        self.mesh = obj.mesh
        plant = self.scene.plant
        self.simulator = Simulator(self.scene.diagram)
        self.context = self.simulator.get_mutable_context()
        self.plant_context = plant.GetMyMutableContextFromRoot(self.context)
        self.object_body = self.scene.object_body
        self._actuated_joint_indices = self._actuator_joint_order()
        self._default_positions = np.array(plant.GetPositions(self.plant_context))
        self._prismatic = self.scene.prismatic_joints()
        self._desired_port = plant.get_desired_state_input_port(self.scene.hand_model)
        self._force_port = plant.get_applied_spatial_force_input_port()
        self._actuation_port = plant.get_actuation_input_port(self.scene.hand_model)
        self._actuation_port.FixValue(self.plant_context, np.zeros(len(self._actuated_joint_indices)))

    def _actuator_joint_order(self) -> np.ndarray:
        """For each actuator of the hand (Drake's order), the index of its joint in the spec."""
        plant = self.scene.plant
        order = []
        for actuator_index in plant.GetJointActuatorIndices(self.scene.hand_model):
            name = plant.get_joint_actuator(actuator_index).joint().name()
            order.append(self.spec.joint_names.index(name))
        return np.array(order, dtype=int)

    # --- simulation pieces -------------------------------------------------------------------
    def _reset(self, X_HO: RigidTransform, q: np.ndarray) -> None:
        plant = self.scene.plant
        self.context.SetTime(0.0)
        positions = self._default_positions.copy()  # never the last run's state, which may be NaN
        positions[self.scene.hand_q_indices] = q
        plant.SetPositions(self.plant_context, positions)
        plant.SetVelocities(self.plant_context, np.zeros(plant.num_velocities()))
        plant.SetFreeBodyPose(self.plant_context, self.object_body, X_HO)
        self.simulator.Initialize()

    def _apply_force(self, force_H: np.ndarray, torque_H: np.ndarray | None = None) -> None:
        """A force (N) at the object's COM and a torque (N m), both expressed in H (== W here)."""
        applied = ExternallyAppliedSpatialForce()
        applied.body_index = self.object_body.index()
        applied.p_BoBq_B = np.asarray(self.object.com_O, float)
        torque = np.zeros(3) if torque_H is None else np.asarray(torque_H, float)
        applied.F_Bq_W = SpatialForce(torque, np.asarray(force_H, float))
        self._force_port.FixValue(self.plant_context, [applied])

    def _support_wrench(self, X_ref: RigidTransform) -> tuple[np.ndarray, np.ndarray]:
        """Spring-damper (critically damped, ``support_frequency_hz``) pulling the object back to
        ``X_ref``: the support (a table, a fixture) it rests on while the fingers close."""
        plant, body = self.scene.plant, self.object_body
        omega = 2.0 * math.pi * self.protocol.support_frequency_hz
        mass = self.object.mass_kg
        X_now = self._object_pose()
        R_WO = X_now.rotation().matrix()
        inertia_W = R_WO @ np.asarray(self.object.inertia_O, float) @ R_WO.T  # about the COM
        velocity = plant.EvalBodySpatialVelocityInWorld(self.plant_context, body)
        com_now = X_now @ np.asarray(self.object.com_O, float)
        com_ref = X_ref @ np.asarray(self.object.com_O, float)
        com_velocity = velocity.translational() + np.cross(velocity.rotational(), com_now - X_now.translation())
        force = -mass * (omega**2 * (com_now - com_ref) + 2.0 * omega * com_velocity)
        error = X_now.rotation().multiply(X_ref.rotation().inverse()).ToAngleAxis()
        rotation_vector = error.axis() * error.angle() if error.angle() > 1e-12 else np.zeros(3)
        # Per-axis through the inertia tensor: a scalar inertia would over-drive the light axes of
        # long thin objects (a knife about its blade) and make this explicit update unstable.
        torque = -inertia_W @ (omega**2 * rotation_vector + 2.0 * omega * velocity.rotational())
        return force, torque

    def _object_pose(self) -> RigidTransform:
        return self.scene.plant.EvalBodyPoseInWorld(self.plant_context, self.object_body)

    def _hand_object_contacts(self) -> int:
        results = self.scene.plant.get_contact_results_output_port().Eval(self.plant_context)
        object_index = self.object_body.index()
        count = 0
        for i in range(results.num_point_pair_contacts()):
            info = results.point_pair_contact_info(i)
            if (info.bodyA_index() == object_index) != (info.bodyB_index() == object_index):
                count += 1
        object_geometries = self.scene.object_geometry_parts
        for i in range(results.num_hydroelastic_contacts()):
            surface = results.hydroelastic_contact_info(i).contact_surface()
            if (surface.id_M() in object_geometries) != (surface.id_N() in object_geometries):
                count += 1
        return count

    def _approach(self, q_open: np.ndarray, X_HO_start: RigidTransform, X_HO_grasp: RigidTransform) -> None:
        """The wrist moves in from the pre-grasp: the support's reference slides from the object's
        pre-grasp pose to its grasp pose (in H) over ``pregrasp_approach_s``, fingers held open."""
        protocol = self.protocol
        actuated = self._actuated_joint_indices
        self._desired_port.FixValue(self.plant_context, np.concatenate([q_open[actuated], np.zeros(len(actuated))]))
        begin = self.context.get_time()
        steps = max(1, int(round(protocol.pregrasp_approach_s / protocol.support_interval_s)))
        p_start, p_grasp = X_HO_start.translation(), X_HO_grasp.translation()
        for step in range(1, steps + 1):
            fraction = step / steps
            X_ref = RigidTransform(X_HO_grasp.rotation(), p_start + fraction * (p_grasp - p_start))
            self._apply_force(*self._support_wrench(X_ref))
            self.simulator.AdvanceTo(begin + fraction * protocol.pregrasp_approach_s)

    def _squeeze(self, start: np.ndarray, target: np.ndarray, X_rest: RigidTransform | None = None) -> None:
        """Ramp the PD targets from the grasp to the squeeze target, then hold them.

        A ramp, not a step, and (``support_during_squeeze``) the object held by a soft support
        while the fingers close, as it rests on a table before a lift; fingers that reach the
        surface a moment apart would otherwise knock the weightless object away. The support is
        released before the first load phase.
        """
        protocol = self.protocol
        actuated = self._actuated_joint_indices
        X_rest = self._object_pose() if X_rest is None else X_rest
        begin = self.context.get_time()
        steps = max(1, int(round(protocol.squeeze_duration_s / protocol.support_interval_s)))
        for step in range(1, steps + 1):
            time_s = step * protocol.squeeze_duration_s / steps
            fraction = min(1.0, time_s / protocol.squeeze_ramp_s)
            desired = start + fraction * (target - start)
            self._desired_port.FixValue(self.plant_context, np.concatenate([desired[actuated], np.zeros(len(actuated))]))
            if protocol.support_during_squeeze:
                self._apply_force(*self._support_wrench(X_rest))
            else:
                self._apply_force(np.zeros(3))
            self.simulator.AdvanceTo(begin + time_s)

    def _run_phase(self, phase: ForcePhase, X_ref: RigidTransform, R_HW: np.ndarray) -> PhaseResult:
        """Advance through one phase; stop early once the object has moved too far."""
        protocol = self.protocol
        mass = self.object.mass_kg
        start = self.context.get_time()
        worst_translation = worst_rotation = 0.0
        steps = max(1, int(round(phase.duration_s / protocol.monitor_interval_s)))
        dt = phase.duration_s / steps
        for step in range(steps):
            midpoint = (step + 0.5) * dt
            specific_force_W = np.asarray(phase.accel_W, float).copy()
            if phase.gravity:
                specific_force_W += GRAVITY_W
            lift = minimum_jerk_acceleration(midpoint, phase.duration_s, phase.lift_height_m)
            specific_force_W[2] -= lift  # inertial force of the wrist's upward acceleration
            self._apply_force(mass * (R_HW @ specific_force_W))
            self.simulator.AdvanceTo(start + (step + 1) * dt)
            translation, rotation = _relative_motion(X_ref, self._object_pose())
            worst_translation = max(worst_translation, translation)
            worst_rotation = max(worst_rotation, rotation)
            if translation > protocol.max_translation_m or rotation > protocol.max_rotation_deg:
                return PhaseResult(phase.name, worst_translation, worst_rotation, False)
        return PhaseResult(phase.name, worst_translation, worst_rotation, True)

    # --- public ------------------------------------------------------------------------------
    def verify(self, X_OH: RigidTransform, q: np.ndarray) -> VerificationResult:
        """Run the protocol on the grasp (X_OH: hand in object frame; q: joints in spec order).

        A simulation that diverges (Drake refuses a non-finite state) is a failed grasp with the
        reason "simulation diverged", never an exception.
        """
        try:
            return self._verify(X_OH, q)
        except RuntimeError as error:
            LOG.warning("simulation diverged for %s on %s: %s", self.spec.name, self.object.object_id, error)
            return VerificationResult(False, f"simulation diverged ({str(error).splitlines()[0][:120]})",
                                      self.protocol.name, float("nan"))

    def _verify(self, X_OH: RigidTransform, q: np.ndarray) -> VerificationResult:
        wall_start = time.perf_counter()
        protocol = self.protocol
        q = np.clip(self.spec.expand(self.spec.reduce(np.asarray(q, float))), self.spec.lower, self.spec.upper)
        X_HO = X_OH.inverse()
        pregrasp = protocol.start_from == "pregrasp"
        q_start = pregrasp_joints(self.spec, q, protocol, self._prismatic) if pregrasp else q
        X_OH_start = pregrasp_wrist(self.spec, X_OH, protocol.pregrasp_backoff_m) if pregrasp else X_OH
        penetration = metrics.grasp_penetration(self.kinematics, X_OH_start, q_start, self.mesh)
        result = VerificationResult(False, "", protocol.name, penetration.cm,
                                    initial_penetration_hand_in_object_cm=penetration.hand_in_object_cm,
                                    initial_penetration_object_in_hand_cm=penetration.object_in_hand_cm)
        if penetration.cm > protocol.max_initial_penetration_m * 100.0:
            side = "hand in object" if penetration.hand_in_object_cm >= penetration.object_in_hand_cm else "object in hand"
            result.reason = (
                f"penetrating at start ({penetration.cm:.2f} cm {side} > {protocol.max_initial_penetration_m * 100:.2f} cm)"
            )
            result.wall_time_s = time.perf_counter() - wall_start
            return result
        X_HO_start = X_OH_start.inverse()
        R_HW = X_HO.rotation().matrix()  # W here: the object's canonical frame at the grasp
        target = squeeze_target(self.spec, q, protocol, self._prismatic)
        sim_time = 0.0
        first = True
        for trial in protocol.trials:
            if first or protocol.reset_each_trial:
                self._reset(X_HO_start, q_start)
                if pregrasp:
                    self._approach(q_start, X_HO_start, X_HO)
                    sim_time += protocol.pregrasp_approach_s
                self._squeeze(q_start, target, X_HO if pregrasp else None)
                sim_time += protocol.squeeze_duration_s
                contacts = self._hand_object_contacts()
                if first:
                    result.contacts_after_squeeze = contacts
                X_squeezed = self._object_pose()
                X_ref = X_HO if protocol.motion_from == "start" else X_squeezed
                squeeze_motion, squeeze_rotation = _relative_motion(X_HO, X_squeezed)
                if squeeze_motion > protocol.max_squeeze_translation_m or squeeze_rotation > protocol.max_squeeze_rotation_deg:
                    result.reason = f"pushed away while squeezing ({squeeze_motion * 100:.1f} cm, {squeeze_rotation:.0f} deg)"
                    break
                if contacts == 0:
                    result.reason = "no contact after squeeze"
                    break
                first = False
            for phase in trial:
                phase_result = self._run_phase(phase, X_ref, R_HW)
                sim_time += phase.duration_s
                result.phases.append(phase_result)
                if not phase_result.passed:
                    load = "during" if phase.name in ("lift", "hold") else "under"
                    suffix = "" if load == "during" else " force"
                    result.reason = (
                        f"slipped {load} {phase.name}{suffix} "
                        f"({phase_result.max_translation_m * 100:.1f} cm, {phase_result.max_rotation_deg:.0f} deg)"
                    )
                    break
            if result.reason:
                break
        result.passed = not result.reason
        result.sim_time_s = sim_time
        result.wall_time_s = time.perf_counter() - wall_start
        return result
