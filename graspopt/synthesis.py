"""The Drake grasp program, shared by synthesis (`graspopt.synthesize`) and refinement (`graspopt.refine`).

One `GraspProgram` per (hand, object) holds an optimization scene (object welded at W == O, hand
root floating). It offers the three steps every grasp goes through:

1. `initialise` (`approach` + `close` per roll): kinematic initialisation. The palm faces a surface
   point of a part (or comes in tilted from its normal), the hand is sphere-traced along its
   approach axis until it nearly touches, then each finger closes from the spec's open pose
   toward its closed pose until one of its links reaches the surface. Several rolls about the
   approach axis are tried, relative to the one that lines the hand's closing axis up with the
   part's grip direction (`grip_direction`); a score (touching fingers, force-closure residual)
   picks the start.
2. `project`: a nonlinear program (SNOPT) over the wrist pose and joints, minimising a weighted
   change from the start, subject to no penetration (Drake's MinimumDistanceLowerBoundConstraint
   over every hand/object and hand/hand pair), the chosen contact links within [0, eps] of their
   object pieces (DistanceConstraint), couplings (linear equalities) and joint limits.
3. acceptance (in `graspopt.synthesize`/`refine`): penetration on the real mesh, the force-closure
   QP residual (Clarabel) as a cheap necessary test, then simulated verification.

The force-closure QP stays an acceptance test (its residual is flat 0 inside the wrench hull and
has no gradient across contact-set changes); with ``ProgramConfig.quality="wrench"`` the NLP also
minimises a smooth force-closure energy of the chosen contacts (`graspopt.quality`), and with
``ProgramConfig.press`` a last NLP keeps each chosen contact's closing motion pointed into the
surface (`graspopt.press`). The simulation that follows is the real judge.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

import numpy as np
from pydrake.math import RigidTransform
from pydrake.multibody.inverse_kinematics import InverseKinematics
from pydrake.solvers import SnoptSolver, SolverOptions

from graspopt import hands as hands_module
from graspopt.geometry import approach_pose, tangent_basis, tangent_component
from graspopt.record import part_matches
from graspopt.scene import PairDistance, Scene, SceneConfig, SceneQuery, build_scene

LOG = logging.getLogger(__name__)


@dataclass(frozen=True)
class ProgramConfig:
    """Parameters of the grasp program (metres, radians).

    Attributes:
        standoff_m: initial distance of the palm point from the surface point, along the normal.
        approach_gap_m: the sphere-traced approach stops when the hand is this close to the object.
        close_steps: increments from the open to the closed pose while closing the fingers.
        close_contact_m: a finger stops closing once one of its links is this close.
        contact_upper_m: chosen contact links end within [0, this] of their object piece.
        penetration_tolerance_m: the NLP allows signed distances down to minus this.
        influence_distance_m: pairs farther than this do not enter the no-penetration constraint.
        wrist_translation_weight / wrist_rotation_weight / joint_weight: the weighted change cost
            (per m^2, per quaternion-component^2, per rad^2).
        max_iterations: SNOPT major iteration limit.
        optimality_tolerance / feasibility_tolerance: SNOPT's major tolerances. Distance constraints
            on convex pieces are only piecewise smooth; SNOPT's defaults (1e-6) make it chase the
            optimum for seconds, 1e-3 / 1e-5 (10 micrometres) solves in milliseconds.
        quality: grasp quality inside the NLP: "none" (the projection only stays near the start)
            or "wrench" (`graspopt.quality.WrenchCost`: plus ``quality_weight`` times the squared
            net wrench of unit pushes at the contacts, DexGraspNet's force-closure energy).
        quality_weight: weight of the quality energy (dimensionless; the change cost charges 0.01
            for a 1 cm wrist move, the energy is about 1 for fingers pushing from one side).
        normal_sigma_m: length scale of the smooth object normal field the energy reads.
        quality_step_limit: SNOPT's "Major step limit" with a quality cost (relative change of the
            variables per major iteration; SNOPT's default 2 lets the first step, taken before it
            has any curvature, fly far from the start).
        quality_max_iterations: SNOPT major iteration limit of the quality NLP; a feasible point
            it stops at is kept (the energy falls most in the first iterations).
        quality_rounds: quality NLPs at most (>= 1). After the first, another starts from the
            last one's pose, its contact points re-read there, while ``project``'s ``again(pose)``
            says so (synthesis: while the pose's Ferrari-Canny epsilon is 0). One NLP stops at
            ``quality_max_iterations`` and carries the start's contact points; a new round follows
            contacts that slid.
        quality_judge: synthesis keeps the quality pose only if the exact static measure
            (`graspopt.quality.static_judge`: Ferrari-Canny epsilon, then the QP residual) does
            not rate the plain projection higher.
        press / press_cosine / press_weight / press_normal: keep the target contacts' closing
            motion pointed into the surface (`graspopt.press.check_config` has their meaning);
            press "none" (default) adds nothing.
        keep_off_clearance_m / keep_off_radius_m: with parts to keep off (``project(keep_off=)``,
            "not by the blade"), every hand geometry within ``keep_off_radius_m`` of one of their
            pieces at the NLP's start ends at least ``keep_off_clearance_m`` from it (above the
            2 mm at which `graspopt.evaluate` counts a contact).
    """

    standoff_m: float = 0.12
    approach_gap_m: float = 0.004
    close_steps: int = 24
    close_contact_m: float = 0.003
    contact_upper_m: float = 0.001
    penetration_tolerance_m: float = 0.0003
    influence_distance_m: float = 0.01
    wrist_translation_weight: float = 100.0
    wrist_rotation_weight: float = 10.0
    joint_weight: float = 1.0
    max_iterations: int = 300
    optimality_tolerance: float = 1e-3
    feasibility_tolerance: float = 1e-5
    quality: str = "none"
    quality_weight: float = 1.0
    normal_sigma_m: float = 0.004
    quality_step_limit: float = 0.1
    quality_max_iterations: int = 40
    quality_rounds: int = 1
    quality_judge: bool = False
    press: str = "none"
    press_cosine: float = 0.5
    press_weight: float = 10.0
    press_normal: str = "mesh"
    keep_off_clearance_m: float = 0.003
    keep_off_radius_m: float = 0.05

    def __post_init__(self) -> None:
        from graspopt import press
        from graspopt.quality import check_method

        check_method(self.quality)
        press.check_config(self)
        if not self.quality_weight >= 0:
            raise ValueError(f"quality_weight must be >= 0, got {self.quality_weight}")
        if isinstance(self.quality_rounds, bool) or not isinstance(self.quality_rounds, int) or self.quality_rounds < 1:
            raise ValueError(f"quality_rounds must be an integer >= 1, got {self.quality_rounds!r}")


@dataclass(frozen=True)
class ContactTarget:
    """A hand collision geometry that must end on the object, and the object piece it goes to."""

    link: str
    finger: str
    hand_geometry: object  # GeometryId
    object_geometry: object  # GeometryId
    part: str


@dataclass
class ProgramFailure:
    """Why a step failed (never None): the stage, a message, and Drake's infeasible constraints."""

    stage: str
    reason: str
    infeasible_constraints: list[str] = field(default_factory=list)

    def __str__(self) -> str:
        extra = f" (infeasible: {', '.join(self.infeasible_constraints[:6])})" if self.infeasible_constraints else ""
        return f"{self.stage}: {self.reason}{extra}"


@dataclass
class HandPose:
    """A wrist pose and joints: X_OH (H in O) and q (spec order, rad or m)."""

    X_OH: RigidTransform
    q: np.ndarray


def grip_direction(points_O: np.ndarray, p_O: np.ndarray, n_O: np.ndarray, radius_m: float = 0.03,
                   normals_O: np.ndarray | None = None) -> np.ndarray:
    """The direction, in the tangent plane at ``p_O``, across which a hand should close (unit, O).

    Where the part curves (a can's side, a handle's tube) it is the direction in which the
    nearby surface normals turn most: closing along it wraps the part. On flat patches (a box
    face) it is the direction in which the part's nearby surface is narrowest.
    """
    n = np.asarray(n_O, float) / np.linalg.norm(n_O)
    near_mask = np.linalg.norm(points_O - p_O, axis=1) < radius_m
    if near_mask.sum() < 3:
        return tangent_basis(n)[0]
    if normals_O is not None:
        turned = tangent_component(normals_O[near_mask], n)
        _, singular, vt = np.linalg.svd(turned, full_matrices=False)
        if singular[0] / np.sqrt(len(turned)) > 0.15:  # normals turn by more than ~9 degrees
            axis = tangent_component(vt[0], n)
            return axis / np.linalg.norm(axis)
    near = points_O[near_mask] - p_O
    tangent = tangent_component(near, n)
    _, _, vt = np.linalg.svd(tangent - tangent.mean(axis=0), full_matrices=False)
    axis = tangent_component(vt[1], n)
    return axis / np.linalg.norm(axis)


def rank_scored(scored: list[tuple[object, HandPose]]) -> list[tuple[object, HandPose]]:
    """(score, pose) pairs sorted best first; equal scores keep their order (Python's sort is stable)."""
    return sorted(scored, key=lambda item: item[0], reverse=True)


class GraspProgram:
    """The grasp program for one hand and one object; its scene is built once and reused."""

    def __init__(self, hand, obj, config: ProgramConfig = ProgramConfig(), query: SceneQuery | None = None,
                 kinematics=None):
        """``query``: the optimization scene's `SceneQuery`, ``kinematics``: the hand's
        `graspopt.hands.HandKinematics`, both to share (built here when None)."""
        self.spec = hands_module.load_hand_spec(hand) if isinstance(hand, str) else hand
        self.object = obj
        self.config = config
        self.query = query or SceneQuery(build_scene(self.spec, obj, SceneConfig(mode="optimization")))
        self.scene: Scene = self.query.scene
        self._kinematics = kinematics
        self.plant_context = self.query.plant_context
        self._finger_of_independent = self._independent_joint_fingers()
        self._closing_axis_H: np.ndarray | None = None
        self._candidate_links = {candidate.link for candidate in self.spec.contact_candidates}
        self._normal_field = None
        self._pinch_poses: dict[tuple[str, ...], np.ndarray] = {}

    # --- kinematic helpers -------------------------------------------------------------------
    def _independent_joint_fingers(self) -> list[str | None]:
        plant = self.scene.plant
        fingers = []
        for name in self.spec.independent_joint_names:
            joint = plant.GetJointByName(name, self.scene.hand_model)
            fingers.append(self.spec.finger_of_link(joint.child_body().name()))
        return fingers

    def hand_object_distances(self, pose: HandPose, max_distance_m: float = 0.05) -> list[PairDistance]:
        """Hand-geometry / object-piece pairs closer than ``max_distance_m`` at ``pose``."""
        return self.query.hand_object_distances(pose.X_OH, pose.q, max_distance_m)

    def min_distance(self, pose: HandPose, max_distance_m: float = 0.5) -> float:
        """Smallest hand-object signed distance (m), capped at ``max_distance_m``.

        The same value as the minimum over `hand_object_distances`, without building a
        `PairDistance` (two world poses) for each of the hundreds of pairs within range: the
        sphere-traced approach asks for it dozens of times per start.
        """
        return self.query.min_hand_object_distance(pose.X_OH, pose.q, max_distance_m)

    # --- step 1: approach and close --------------------------------------------------------
    def approach(self, pose: HandPose, max_steps: int = 40) -> HandPose | ProgramFailure:
        """Sphere-trace the hand along its approach axis until it is ``approach_gap_m`` away.

        A start that already penetrates (the hand is wide, the object concave) is first backed out
        against the approach axis, in standoff-sized steps, up to three times.
        """
        approach_O = pose.X_OH.rotation().matrix() @ (
            np.asarray(self.spec.approach_axis_H, float) / np.linalg.norm(self.spec.approach_axis_H)
        )
        X = pose.X_OH
        for _ in range(3):
            if self.min_distance(HandPose(X, pose.q)) > 0:
                break
            X = RigidTransform(X.rotation(), X.translation() - self.config.standoff_m * approach_O)
        travelled = 0.0
        limit = self.config.standoff_m * 5.0
        for _ in range(max_steps):
            distance = self.min_distance(HandPose(X, pose.q))
            if distance < 0:
                return ProgramFailure("approach", f"hand penetrates the object at the start ({distance * 1000:.1f} mm)")
            if distance <= self.config.approach_gap_m + 1e-4:
                return HandPose(X, pose.q)
            step = distance - self.config.approach_gap_m
            travelled += step
            if travelled > limit:
                return ProgramFailure("approach", "the approach axis misses the object")
            X = RigidTransform(X.rotation(), X.translation() + step * approach_O)
        return HandPose(X, pose.q)

    def closing_axis_H(self) -> np.ndarray:
        """The hand's grip direction in H (`graspopt.hands.HandKinematics.closing_axis_H`)."""
        if self._closing_axis_H is None:
            self._closing_axis_H = self.kinematics().closing_axis_H()
        return self._closing_axis_H

    def kinematics(self):
        """The hand's `graspopt.hands.HandKinematics`: the one shared at construction, else built
        once here."""
        if self._kinematics is None:
            self._kinematics = hands_module.HandKinematics(self.spec)
        return self._kinematics

    def opened(self, pose: HandPose, fingers: set[str]) -> HandPose:
        """``pose`` with the independent joints of ``fingers`` at the open pose (their couplings
        follow); the wrist and the other fingers are kept."""
        u = self.spec.reduce(pose.q)
        u_open = self.spec.reduce(self.spec.open_pose)
        for index, finger in enumerate(self._finger_of_independent):
            if finger in fingers:
                u[index] = u_open[index]
        return HandPose(pose.X_OH, np.clip(self.spec.expand(u), self.spec.lower, self.spec.upper))

    def pinch_pose(self, fingers: tuple[str, ...]) -> np.ndarray:
        """A closing target (full joint vector, rad) for a pinch: the closed pose with the
        independent joints of ``fingers`` chosen, within their limits, so that their fingertips
        meet (least squares of the tip-to-tip distances, L-BFGS-B from the closed pose, a small
        pull toward it). The hand's closed pose is a power grasp, and for some hands it leaves
        the thumb far from every fingertip (the Allegro's thumb ends 9 cm from its index).
        Deterministic and cached per finger set."""
        from scipy.optimize import minimize

        key = tuple(sorted(fingers))
        cache = self._pinch_poses
        if key not in cache:
            spec = self.spec
            kinematics = self.kinematics()
            u_closed = spec.reduce(spec.closed_pose)
            moving = [index for index, finger in enumerate(self._finger_of_independent) if finger in key]
            lower, upper = spec.reduce(spec.lower)[moving], spec.reduce(spec.upper)[moving]

            def full(x):
                u = u_closed.copy()
                u[moving] = x
                return np.clip(spec.expand(u), spec.lower, spec.upper)

            def cost(x):
                tips = kinematics.fingertip_positions(RigidTransform(), full(x))
                points = np.array([tips[finger] for finger in key])
                spread = points - points.mean(axis=0)
                return float(np.sum(spread ** 2)) + 1e-4 * float(np.sum((x - u_closed[moving]) ** 2))

            found = minimize(cost, np.clip(u_closed[moving], lower, upper), method="L-BFGS-B",
                             bounds=list(zip(lower, upper)))
            cache[key] = full(found.x)
        return cache[key].copy()

    def close(self, pose: HandPose, closed_q: np.ndarray | None = None) -> HandPose:
        """Close each finger from ``pose.q`` toward the closed pose (or ``closed_q``, e.g. a
        `pinch_pose`) until it touches."""
        spec, config = self.spec, self.config
        u_start = spec.reduce(pose.q)
        u_closed = spec.reduce(spec.closed_pose if closed_q is None else closed_q)
        fingers = self._finger_of_independent
        active = {finger for finger in fingers if finger is not None}
        u = u_start.copy()
        for step in range(1, config.close_steps + 1):
            if not active:
                break
            fraction = step / config.close_steps
            trial = u.copy()
            for index, finger in enumerate(fingers):
                if finger in active:
                    trial[index] = u_start[index] + fraction * (u_closed[index] - u_start[index])
            q_trial = np.clip(spec.expand(trial), spec.lower, spec.upper)
            touching = self._touching_fingers(HandPose(pose.X_OH, q_trial))
            for index, finger in enumerate(fingers):
                if finger in active:
                    u[index] = trial[index]
            active -= touching
        return HandPose(pose.X_OH, np.clip(spec.expand(u), spec.lower, spec.upper))

    def initialise(self, p_O: np.ndarray, n_O: np.ndarray, rolls_rad, grip_direction_O: np.ndarray | None = None,
                   score=None) -> HandPose | ProgramFailure:
        """Approach ``p_O`` against its normal ``n_O`` at each roll, close, and keep the best start.

        ``score(pose)`` ranks the closed starts (higher is better; default: how many fingers touch);
        ties keep the first. ``grip_direction_O`` makes the rolls relative to the one that lines
        the closing axis up with it.
        """
        ranked = self.initialise_ranked(p_O, n_O, rolls_rad, grip_direction_O, score)
        return ranked if isinstance(ranked, ProgramFailure) else ranked[0][1]

    def initialise_ranked(self, p_O: np.ndarray, n_O: np.ndarray, rolls_rad, grip_direction_O: np.ndarray | None = None,
                          score=None) -> list[tuple[object, HandPose]] | ProgramFailure:
        """Every roll's closed start with its score, best first (ties in roll order), as `initialise`
        ranks them; a failure if no roll reached the object."""
        score = score or (lambda pose: len(self._touching_fingers(pose)))
        scored: list[tuple[object, HandPose]] = []
        failure: ProgramFailure | None = None
        closing = self.closing_axis_H() if grip_direction_O is not None else None
        for roll in rolls_rad:
            X0 = approach_pose(self.spec, p_O, n_O, float(roll), self.config.standoff_m, closing, grip_direction_O)
            approached = self.approach(HandPose(X0, self.spec.open_pose.copy()))
            if isinstance(approached, ProgramFailure):
                failure = approached
                continue
            closed = self.close(approached)
            scored.append((score(closed), closed))
        if not scored:
            return failure or ProgramFailure("approach", "no roll reached the object")
        return rank_scored(scored)

    def _touching_fingers(self, pose: HandPose) -> set[str]:
        touching = set()
        for pair in self.hand_object_distances(pose, self.config.close_contact_m):
            if pair.distance_m <= self.config.close_contact_m:
                finger = self.spec.finger_of_link(pair.link)
                if finger is not None:
                    touching.add(finger)
        return touching

    # --- step 2: projection ----------------------------------------------------------------
    def normal_field(self):
        """The object's smooth normal field (`graspopt.quality.NormalField`) on the same 4096
        seeded surface samples synthesis starts from (built once)."""
        if self._normal_field is None:
            from graspopt.objects import sample_surface
            from graspopt.quality import NormalField

            surface = sample_surface(self.object, 4096, seed=0)
            self._normal_field = NormalField(surface.points_O, surface.normals_O, self.config.normal_sigma_m)
        return self._normal_field

    def quality_cost(self, targets: list[ContactTarget]):
        """The NLP's quality cost for ``targets`` at the positions now in the plant context
        (`graspopt.quality.WrenchCost`; torques about the object's centre of mass)."""
        from graspopt.quality import WrenchCost

        return WrenchCost(self.query, targets, self.normal_field(), np.asarray(self.object.com_O, float),
                          self.config.quality_weight)

    def contact_targets(
        self, pose: HandPose, fingers_to_parts: dict[str, str] | None = None, max_distance_m: float = 0.03,
        parts: tuple[str, ...] | None = None,
    ) -> list[ContactTarget]:
        """For each finger (or each finger in ``fingers_to_parts``), its contact-candidate link
        geometry (hand spec) nearest the object (on the wanted part if given, else on any of
        ``parts`` if given) within ``max_distance_m`` (m), and that piece."""
        best: dict[str, tuple[float, ContactTarget]] = {}
        for pair in self.hand_object_distances(pose, max_distance_m):
            link, part, distance = pair.link, pair.part, pair.distance_m
            if link not in self._candidate_links:
                continue  # knuckles and bases may touch, but are not where a grasp is held
            if parts is not None and part not in parts:
                continue
            finger = self.spec.finger_of_link(link) or "palm"
            if fingers_to_parts is not None:
                if finger not in fingers_to_parts or not part_matches(fingers_to_parts[finger], part):
                    continue
            elif finger == "palm":
                continue
            if finger not in best or distance < best[finger][0]:
                best[finger] = (distance, ContactTarget(link, finger, pair.hand_geometry, pair.object_geometry, part))
        return [target for _, target in best.values()]

    def project(self, start: HandPose, targets: list[ContactTarget], judge=None, again=None,
                keep_off: tuple[str, ...] = ()) -> HandPose | ProgramFailure:
        """Nearest (weighted) pose to ``start`` with no penetration and the targets in contact
        (and, with ``keep_off`` parts, every hand geometry near them clear of them:
        ``config.keep_off_clearance_m``).

        With ``config.quality`` set, a second NLP starts from that pose and also minimises the
        quality energy (`graspopt.quality`), the change still measured from ``start``; if SNOPT
        ends it at a point that violates a constraint, the first pose is returned. While
        ``again(pose)`` is true, up to ``config.quality_rounds`` quality NLPs in all run, each
        from the last one's pose (a failed round keeps the pose before it). ``judge(pose)``
        (higher is better, e.g. `graspopt.quality.static_judge`), if given, picks between the two
        (ties keep the quality pose). With ``config.press`` set, a last NLP of the same kind
        starts from the pose so far and adds the press terms (`graspopt.press`).
        """
        projected = self._solve(start, targets, None, keep_off=keep_off)
        if isinstance(projected, ProgramFailure) or not targets:
            return projected
        if self.config.quality != "none":
            improved = self._solve(start, targets, projected, keep_off=keep_off)
            for _ in range(self.config.quality_rounds - 1):
                if isinstance(improved, ProgramFailure) or again is None or not again(improved):
                    break
                further = self._solve(start, targets, improved, keep_off=keep_off)
                if isinstance(further, ProgramFailure):
                    break
                improved = further
            if not isinstance(improved, ProgramFailure):
                projected = projected if judge is not None and judge(projected) > judge(improved) else improved
        if self.config.press != "none":
            pressed = self._solve(start, targets, projected, stage="press", keep_off=keep_off)
            if not isinstance(pressed, ProgramFailure):
                projected = pressed
        return projected

    def _solve(self, start: HandPose, targets: list[ContactTarget], guess: HandPose | None,
               stage: str = "quality", keep_off: tuple[str, ...] = ()) -> HandPose | ProgramFailure:
        """One SNOPT solve: without ``guess`` the plain projection from ``start``; with it, the
        ``stage`` NLP ("quality": plus the quality cost, or "press": plus
        `graspopt.press.add_press_terms`) from ``guess`` (a point SNOPT
        stops at without proving optimality is kept when it satisfies every constraint).
        ``keep_off``: parts no hand geometry may end within ``config.keep_off_clearance_m`` of
        (the pairs within ``config.keep_off_radius_m`` at the NLP's first pose)."""
        plant, config, spec = self.scene.plant, self.config, self.spec
        ik = InverseKinematics(plant, self.plant_context, with_joint_limits=True)
        prog = ik.get_mutable_prog()
        q = ik.q()
        q_start = self.scene.plant_positions(start.X_OH, start.q, base=plant.GetPositions(self.plant_context))
        no_penetration = ik.AddMinimumDistanceLowerBoundConstraint(
            -config.penetration_tolerance_m, config.influence_distance_m
        )
        no_penetration.evaluator().set_description("no penetration (hand-object and hand-hand)")
        for target in targets:
            binding = ik.AddDistanceConstraint(
                (target.hand_geometry, target.object_geometry), 0.0, config.contact_upper_m
            )
            binding.evaluator().set_description(f"contact {target.finger}/{target.link} on {target.part}")
        if keep_off:
            first = guess if guess is not None else start
            for pair in self.hand_object_distances(first, config.keep_off_radius_m):
                if pair.part in keep_off:
                    binding = ik.AddDistanceConstraint((pair.hand_geometry, pair.object_geometry),
                                                       config.keep_off_clearance_m, np.inf)
                    binding.evaluator().set_description(f"{pair.link} clear of the {pair.part}")
        indices = self.scene.hand_q_indices
        for coupling in spec.couplings:
            follower = indices[spec.joint_names.index(coupling.follower)]
            leader = indices[spec.joint_names.index(coupling.leader)]
            binding = prog.AddLinearEqualityConstraint(
                np.array([[1.0, -coupling.ratio]]), np.array([coupling.offset]), np.array([q[follower], q[leader]])
            )
            binding.evaluator().set_description(f"coupling {coupling.follower} = {coupling.ratio} {coupling.leader}")
        weights = np.full(plant.num_positions(), config.joint_weight)
        floating = self.scene.floating_q_slice
        weights[floating.start : floating.start + 4] = config.wrist_rotation_weight
        weights[floating.start + 4 : floating.stop] = config.wrist_translation_weight
        cost = prog.AddQuadraticErrorCost(np.diag(weights), q_start, q)
        cost.evaluator().set_description("weighted change from the start pose")
        q_guess = q_start
        if guess is not None:
            q_guess = self.scene.plant_positions(guess.X_OH, guess.q, base=q_start)
            plant.SetPositions(self.plant_context, q_guess)
            if stage == "quality":
                quality = prog.AddCost(self.quality_cost(targets), q)
                quality.evaluator().set_description(f"grasp quality ({config.quality})")
            else:
                from graspopt.press import add_press_terms

                add_press_terms(self, prog, q, targets)
        options = SolverOptions()
        options.SetOption(SnoptSolver.id(), "Major iterations limit", config.max_iterations)
        options.SetOption(SnoptSolver.id(), "Major optimality tolerance", config.optimality_tolerance)
        options.SetOption(SnoptSolver.id(), "Major feasibility tolerance", config.feasibility_tolerance)
        if guess is not None:  # the energy's gradient at the guess would make SNOPT's first step huge
            options.SetOption(SnoptSolver.id(), "Major step limit", config.quality_step_limit)
            options.SetOption(SnoptSolver.id(), "Major iterations limit", config.quality_max_iterations)
        try:
            result = SnoptSolver().Solve(prog, q_guess, options)
        except RuntimeError as error:  # e.g. a distance query Drake cannot evaluate for this pair
            return ProgramFailure("project", f"SNOPT raised: {error}")
        stalled_feasible = guess is not None and not result.GetInfeasibleConstraintNames(prog)
        if not result.is_success() and not stalled_feasible:
            return ProgramFailure(
                "project", f"SNOPT: {result.get_solution_result()}", list(result.GetInfeasibleConstraintNames(prog))
            )
        q_solution = result.GetSolution(q)
        quaternion = q_solution[floating.start : floating.start + 4]
        quaternion = quaternion / np.linalg.norm(quaternion)
        from pydrake.common.eigen_geometry import Quaternion

        X_OH = RigidTransform(Quaternion(quaternion), q_solution[floating.start + 4 : floating.stop])
        q_hand = np.clip(q_solution[indices], spec.lower, spec.upper)
        return HandPose(X_OH, q_hand)
