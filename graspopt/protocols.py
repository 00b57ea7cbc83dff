"""Verification protocols as data: what a grasp must withstand, and in which simulated scene.

A `Protocol` is a sequence of load phases (`ForcePhase`) with its pass limits and the
`SceneConfig` of the simulation it runs in; `graspopt.verification.Verifier` runs it. A new
benchmark is a new `Protocol`, not a fork of the simulation. Protocols are named: "lift",
"dexgraspbench", "dexgraspbench-squeeze" (its squeeze alone, a cheap check), and each with
"+pregrasp" (executed open-then-close from a pre-grasp).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from graspopt.acceptance import FRICTION
from graspopt.scene import SceneConfig

# The scene every protocol simulates in unless it says otherwise: SAP point contact at 2 ms,
# the shared friction, and actuators at full effort 0.1 rad / 5 mm from their PD targets.
SIMULATION_SCENE = SceneConfig(
    mode="simulation", time_step_s=0.002, friction=FRICTION, pd_saturation_revolute_rad=0.1,
    pd_saturation_prismatic_m=0.005, hydroelastic=False, contact_approximation="sap",
    point_stiffness_N_per_m=2.0e4, dissipation_s=0.05,
)


@dataclass(frozen=True)
class ForcePhase:
    """A stretch of simulated time with a constant set of loads on the object.

    Attributes:
        name: label used in results and failure reasons ("lift", "+x", ...).
        duration_s: length of the phase (s).
        gravity: whether the object feels gravity (world -z, in its canonical orientation).
        lift_height_m: the wrist rises this far along world +z during the phase on a minimum-jerk
            profile; the object feels the corresponding inertial force.
        accel_W: an extra disturbance, as an acceleration (m/s^2) along world axes, times the
            object's mass.
    """

    name: str
    duration_s: float
    gravity: bool = True
    lift_height_m: float = 0.0
    accel_W: tuple[float, float, float] = (0.0, 0.0, 0.0)


@dataclass(frozen=True)
class Protocol:
    """A verification protocol.

    Attributes:
        trials: sequences of phases. With ``reset_each_trial`` every trial starts again from the
            grasp and re-squeezes; otherwise the trials run back to back after one squeeze.
            A trial with no phases checks the squeeze alone.
        squeeze_duration_s / squeeze_ramp_s: the squeeze lasts this long; its PD targets ramp
            from the grasp to the squeeze target over the first ``squeeze_ramp_s``.
        support_during_squeeze: hold the object with a critically damped spring
            (``support_frequency_hz``, updated every ``support_interval_s``) to where the grasp
            puts it while the fingers close, as a table would; released before the loads.
        scene: the simulation scene the protocol runs in (`graspopt.scene.SceneConfig`, mode
            "simulation"): time step, friction, contact model, and the PD position error at which
            an actuator reaches its effort limit (kp = effort / ``pd_saturation_*``).
        squeeze_revolute_rad / squeeze_prismatic_m: how far past the grasp each independent
            joint's PD target goes, in the hand's closing direction (closed_pose - open_pose).
        max_translation_m / max_rotation_deg: allowed motion of the object relative to the hand,
            measured from its pose after the squeeze (``motion_from="squeeze"``) or from its
            pose at the start, before the squeeze (``motion_from="start"``, as DexGraspBench
            measures it: settling while squeezing counts against the limits).
        motion_from: "squeeze" (default) or "start": where the load phases' motion is measured from.
        object_mass_kg: if set, every object is simulated with this mass (its density scaled:
            shape, centre of mass and convex pieces unchanged) and the loads scale with it, as
            DexGraspBench sets every object to 0.1 kg; None (default): the object's own mass.
        max_initial_penetration_m: deeper grasps fail outright, before simulation.
        max_squeeze_translation_m / max_squeeze_rotation_deg: the squeeze may settle the object
            a little (gravity is off, so nothing else holds it); a squeeze that moves it farther
            than this has not held the grasp that was proposed ("pushed away while squeezing").
        start_from: "grasp" (default) starts the simulation at the recorded grasp and squeezes
            past it. "pregrasp" executes the grasp as a robot would: the fingers start open
            (``pregrasp_opening``), the wrist starts ``pregrasp_backoff_m`` back along the hand's
            approach axis and moves in to the recorded wrist pose over ``pregrasp_approach_s``
            (the object resting on the soft support meanwhile), then the fingers close to the
            usual squeeze target. The start-penetration limit applies to the pre-grasp.
        pregrasp_opening: "open_pose" (the spec's open pose) or "margin" (the recorded joints
            opened by ``pregrasp_margin_revolute_rad`` / ``pregrasp_margin_prismatic_m`` against
            the closing direction, within the limits).
    """

    name: str
    description: str
    trials: tuple[tuple[ForcePhase, ...], ...]
    reset_each_trial: bool = False
    scene: SceneConfig = SIMULATION_SCENE
    squeeze_duration_s: float = 0.4
    squeeze_ramp_s: float = 0.25
    squeeze_revolute_rad: float = 0.3
    squeeze_prismatic_m: float = 0.01
    max_translation_m: float = 0.02
    max_rotation_deg: float = 15.0
    max_initial_penetration_m: float = 0.01
    max_squeeze_translation_m: float = 0.05
    max_squeeze_rotation_deg: float = 45.0
    monitor_interval_s: float = 0.02
    support_during_squeeze: bool = True
    support_frequency_hz: float = 4.0
    support_interval_s: float = 0.005
    start_from: str = "grasp"
    pregrasp_opening: str = "open_pose"
    pregrasp_backoff_m: float = 0.005
    pregrasp_approach_s: float = 0.2
    pregrasp_margin_revolute_rad: float = 0.3
    pregrasp_margin_prismatic_m: float = 0.01
    motion_from: str = "squeeze"
    object_mass_kg: float | None = None

    def __post_init__(self) -> None:
        if self.scene.mode != "simulation":
            raise ValueError(f"a protocol's scene must be a simulation scene, got mode {self.scene.mode!r}")
        if self.start_from not in ("grasp", "pregrasp"):
            raise ValueError(f"start_from must be 'grasp' or 'pregrasp', got {self.start_from!r}")
        if self.pregrasp_opening not in ("open_pose", "margin"):
            raise ValueError(f"pregrasp_opening must be 'open_pose' or 'margin', got {self.pregrasp_opening!r}")
        if self.motion_from not in ("squeeze", "start"):
            raise ValueError(f"motion_from must be 'squeeze' or 'start', got {self.motion_from!r}")
        if self.object_mass_kg is not None and not (math.isfinite(self.object_mass_kg) and self.object_mass_kg > 0):
            raise ValueError(f"object_mass_kg must be a finite number > 0 or None, got {self.object_mass_kg!r}")
        if not (self.pregrasp_backoff_m >= 0 and self.pregrasp_approach_s > 0):
            raise ValueError("pregrasp_backoff_m must be >= 0 and pregrasp_approach_s > 0")


def _directions(accel: float) -> list[tuple[str, tuple[float, float, float]]]:
    axes = []
    for index, axis in enumerate("xyz"):
        for sign in (1.0, -1.0):
            vector = [0.0, 0.0, 0.0]
            vector[index] = sign * accel
            axes.append((f"{'+' if sign > 0 else '-'}{axis}", tuple(vector)))
    return axes


LIFT = Protocol(
    name="lift",
    description=(
        "friction 0.6; squeeze (targets 0.3 rad / 1 cm past the grasp, full effort from 0.1 rad / 5 mm) "
        "with gravity off and the object on a soft support; gravity on, lift 10 cm along +z in 1 s, hold 1 s; "
        "then 10 m/s^2 x mass along +-x, +-y, +-z for 0.5 s each; pass within 2 cm and 15 deg"
    ),
    trials=(
        (
            ForcePhase("lift", 1.0, gravity=True, lift_height_m=0.10),
            ForcePhase("hold", 1.0, gravity=True),
            *(ForcePhase(name, 0.5, gravity=True, accel_W=accel) for name, accel in _directions(10.0)),
        ),
    ),
)

DEXGRASPBENCH = Protocol(
    name="dexgraspbench",
    description=(
        "BODex's benchmark: gravity off; for each of six directions reset, squeeze, then "
        "10 m/s^2 x mass for 2 s; pass within 5 cm and 15 deg"
    ),
    trials=tuple((ForcePhase(name, 2.0, gravity=False, accel_W=accel),) for name, accel in _directions(10.0)),
    reset_each_trial=True,
    max_translation_m=0.05,
    support_during_squeeze=False,
)

# DexGraspBench's squeeze alone, a cheap check (0.4 s simulated against 14.4 s): gravity off, no
# support, so fingers that reach the surface at different moments or push unevenly knock the free
# object away ("pushed away while squeezing", "no contact after squeeze"). A grasp that fails it
# fails `DEXGRASPBENCH` with the same reason: each of its trials resets to the same state and
# squeezes the same way.
# The lift's squeeze holds the object on a soft support and so does not see this.
DEXGRASPBENCH_SQUEEZE = replace(
    DEXGRASPBENCH, name="dexgraspbench-squeeze", trials=((),), reset_each_trial=False,
    description=("DexGraspBench's squeeze alone: gravity off, no support; the object must stay touched and "
                 "within 5 cm and 45 deg while the fingers close"),
)

PROTOCOLS: dict[str, Protocol] = {protocol.name: protocol for protocol in (LIFT, DEXGRASPBENCH, DEXGRASPBENCH_SQUEEZE)}
PREGRASP_SUFFIX = "+pregrasp"  # "lift+pregrasp": the lift protocol, executed from a pre-grasp


def from_pregrasp(protocol: Protocol) -> Protocol:
    """The same protocol executed open-then-close from a pre-grasp (see `Protocol.start_from`)."""
    if protocol.start_from == "pregrasp":
        return protocol
    return replace(protocol, name=protocol.name + PREGRASP_SUFFIX, start_from="pregrasp",
                   description=protocol.description + "; executed from a pre-grasp: fingers open, wrist "
                               f"{protocol.pregrasp_backoff_m * 1000:g} mm back along the approach, moves in, then closes")


def protocol_names() -> list[str]:
    """Every protocol name `get_protocol` accepts, the pre-grasp variants included."""
    return sorted([*PROTOCOLS, *(name + PREGRASP_SUFFIX for name in PROTOCOLS)])


def get_protocol(name: str) -> Protocol:
    """A protocol by name: "lift", "dexgraspbench", "dexgraspbench-squeeze", or one with "+pregrasp" appended."""
    base = name[: -len(PREGRASP_SUFFIX)] if name.endswith(PREGRASP_SUFFIX) else name
    if base not in PROTOCOLS:
        raise ValueError(f"unknown verification protocol '{name}'; known: {protocol_names()}")
    return from_pregrasp(PROTOCOLS[base]) if base != name else PROTOCOLS[base]
