"""The attempt policy of grasp synthesis: one seeded batch of attempts, start to verified record.

An attempt picks a part and a surface point (or an antipodal pair), closes the hand there, keeps
the best of a few rolls, projects it onto the grasp program's constraints, applies the shared
acceptance rule (`graspopt.acceptance`) and runs the verification protocol. With
``SynthesisConfig.screen`` (`graspopt.candidate.LiftScreenConfig`) it projects several of its
closed starts and simulates them best first by a cheap lift score, up to ``screen.simulate``
of them, until one passes. `run_batch` is pure
given its `BatchTask`: the batch's generator depends only on (seed, hand, object, batch), so the
same task gives the same grasps on any process or backend (`graspopt.scheduler`).
"""

from __future__ import annotations

import logging
import time
import zlib
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from graspopt import acceptance, geometry
from graspopt.record import PALM, GraspRecord, part_matches, record_to_dict, stored_pose
from graspopt.starts import antipodal_starts
from graspopt.synthesis import HandPose, ProgramFailure, grip_direction, rank_scored

if TYPE_CHECKING:
    from graspopt.synthesize import SynthesisConfig

LOG = logging.getLogger(__name__)
VERSION = "0.1.0"  # stored in every synthesized record's provenance


@dataclass(frozen=True)
class BatchTask:
    """One batch: ``config.attempts_per_batch`` seeded attempts of a hand on an object (one shard)."""

    hand: str
    object_ref: str
    batch: int
    seed: int
    config: SynthesisConfig
    hand_dirs: tuple[str, ...] = ()


def _tools(task: BatchTask):
    """(spec, object, surface samples, workbench) of this process for the task's hand and object."""
    from graspopt.workbench import get_workbench

    bench = get_workbench(task.hand, task.object_ref, None, task.hand_dirs)
    return bench.spec, bench.object, bench.surface, bench


def batch_seed(task: BatchTask, obj=None) -> np.random.Generator:
    """A generator that depends only on (seed, hand, object, batch): identical on any backend.

    The object is named by ``task.object_ref`` for a library object (or when ``obj`` is not
    given), and by its content id (``mesh-<hash8>``, `graspopt.objects.ObjectInstance.object_id`)
    for a mesh loaded from a file or folder, so the same mesh gets the same attempts wherever it
    lies and however its path is written.
    """
    name = task.object_ref if obj is None or obj.source == "library" else obj.object_id
    words = [task.seed, zlib.crc32(task.hand.encode()), zlib.crc32(name.encode()), task.batch]
    return np.random.default_rng(words)


def start_score(bench, threshold_m: float, wanted: dict[str, str] | None = None):
    """Rank closed starts: more touching fingers first (only those on their wanted part, less one
    per finger elsewhere, when parts are asked for), then a smaller force-closure residual
    (fingertips resting on one face touch but do not oppose each other)."""
    from graspopt.evaluate import patch_contacts
    from graspopt.force_closure import ForceClosureConfig, grasp_wrench_residual

    def score(pose: HandPose) -> tuple[int, float]:
        annotations = bench.analyzer.contacts(pose.X_OH, pose.q, threshold_m)
        if len(annotations) == 0:
            return (0, -float("inf"))
        fingers = {a.finger for a in annotations if a.finger != PALM}
        if wanted:
            on_part = {a.finger for a in annotations if a.finger in wanted and part_matches(wanted[a.finger], a.part)}
            off_part = {a.finger for a in annotations if a.finger in wanted and not part_matches(wanted[a.finger], a.part)}
            fingers_score = len(on_part) - len(off_part)
        else:
            fingers_score = min(len(fingers), 3)
        residual = grasp_wrench_residual(patch_contacts(annotations), ForceClosureConfig())
        return (fingers_score, -float(residual))

    return score


def _start(task: BatchTask, rng, attempt_index: int, tools) -> tuple[str, list[HandPose] | ProgramFailure | None]:
    """Pick the attempt's part and surface point and return (part, closed starts, best first).

    The part cycles over the object's parts (or is the requested one). Rolls about the approach
    axis are relative to the one lining the hand's closing axis up with the part's grip direction
    (jittered, both ways and crossed), plus free rolls on an approach tilted up to max_tilt from the
    normal (over a rim or an edge straight-on approaches meet a wall with the fingertips).
    """
    spec, obj, surface, bench = tools
    program, config = bench.program_for(task.config.program), task.config
    labels = np.asarray(surface.part_names)[surface.labels]
    parts = [config.part] if config.part else sorted(set(obj.part_names) & set(labels))
    part = parts[(task.batch * config.attempts_per_batch + attempt_index) % len(parts)]
    candidates = np.flatnonzero(labels == part)
    if len(candidates) == 0:
        return part, None
    pick = int(rng.choice(candidates))
    p_O, n_O = surface.points_O[pick], surface.normals_O[pick]
    grip = grip_direction(surface.points_O[candidates], p_O, n_O, normals_O=surface.normals_O[candidates])
    jitter = rng.normal(0.0, np.radians(15.0), size=4)
    rolls = list(jitter + np.array([0.0, np.pi, np.pi / 2, -np.pi / 2]))
    score = start_score(bench, config.program.close_contact_m, wanted_contacts(spec, config))
    rolls += list(rng.uniform(-np.pi, np.pi, size=config.rolls_free))
    closed = program.initialise_ranked(p_O, n_O, rolls[: config.rolls_aligned], grip, score=score)
    if config.rolls_free:
        tilted = geometry.tilted(n_O, float(rng.uniform(0.0, config.max_tilt_rad)), float(rng.uniform(-np.pi, np.pi)))
        free = program.initialise_ranked(p_O, tilted, rolls[4:], score=score)
        if isinstance(closed, ProgramFailure):
            closed = free
        elif not isinstance(free, ProgramFailure):  # a free start goes first only if it scores higher
            closed = rank_scored(closed + free)
    return part, closed if isinstance(closed, ProgramFailure) else [pose for _, pose in closed]


def _antipodal_start(task: BatchTask, rng, attempt_index: int, tools) -> tuple[str, HandPose] | None:
    """(part, closed start) from an antipodal pair whose first point is on the attempt's part
    (the same part cycle as `_start`), or None when the part has no collision-free pair."""
    spec, obj, surface, bench = tools
    config = task.config
    labels = np.asarray(surface.part_names)[surface.labels]
    parts = [config.part] if config.part else sorted(set(obj.part_names) & set(labels))
    part = parts[(task.batch * config.attempts_per_batch + attempt_index) % len(parts)]
    program = bench.program_for(config.program)
    found = antipodal_starts(bench.hand_frame(config.antipodal.hand_samples), surface, labels == part, obj.mesh, rng, config.antipodal,
                             count=config.antipodal.ranked_starts)
    if not found:
        return None
    closed = [_place_and_close(program, HandPose(X_OH, spec.open_pose.copy()), config.antipodal.advance)
              for X_OH in found]
    if len(closed) == 1:
        return part, closed[0]
    score = start_score(bench, config.program.close_contact_m, wanted_contacts(spec, config))
    values = [score(pose) for pose in closed]
    return part, closed[max(range(len(closed)), key=lambda k: (values[k], -k))]


def _place_and_close(program, placed: HandPose, advance: bool) -> HandPose:
    """Close the fingers of an open hand, first sphere-traced to the object if ``advance``."""
    if advance:
        advanced = program.approach(placed)
        placed = placed if isinstance(advanced, ProgramFailure) else advanced
    return program.close(placed)


def wanted_contacts(spec, config: SynthesisConfig) -> dict[str, str] | None:
    """finger -> part the grasp must use: ``--contacts``, or every finger on ``--part``."""
    return config.contacts or ({finger: config.part for finger in spec.fingers} if config.part else None)


def rejection(measured: dict, config: SynthesisConfig, num_fingers: int) -> str | None:
    """The statistics key of the first acceptance test (`graspopt.acceptance`) a projected grasp
    fails, or None. ``num_fingers`` is the hand's finger count."""
    verdict = acceptance.check(measured, config.acceptance, num_fingers, part=config.part, contacts=config.contacts)
    return verdict.key if verdict else None


@dataclass
class Candidate:
    """A projected start that passed the acceptance rule: its pose (as it reads back from the
    record), the stored position and quaternion, the static measurement and its lift score."""

    pose: HandPose
    position: list
    quaternion: list
    measured: dict
    lift: tuple[int, float] | None = None


def _candidate(task: BatchTask, bench, closed: HandPose) -> Candidate | str:
    """Project one closed start and apply the acceptance rule: the candidate, or the statistics
    key of why it was dropped."""
    config, spec = task.config, bench.spec
    program = bench.program_for(config.program)
    targets = program.contact_targets(closed, wanted_contacts(spec, config))
    if len(targets) < config.acceptance.needed_fingers(len(spec.fingers)):
        return "too_few_contacts"
    from graspopt.quality import static_judge

    def not_in_closure(pose: HandPose) -> bool:  # another quality round while epsilon is 0
        return not bench.analyzer.measure(pose.X_OH, pose.q)["epsilon"] > 0

    projected = program.project(closed, targets, static_judge(bench.analyzer) if config.program.quality_judge else None,
                                again=not_in_closure if config.program.quality_rounds > 1 else None)
    if isinstance(projected, ProgramFailure):
        LOG.debug("%s", projected)
        return "projection_failed"
    X_read, position, quaternion = stored_pose(projected.X_OH)  # measured and verified as it will read back
    projected = HandPose(X_read, np.array([float(v) for v in projected.q]))
    measured = bench.analyzer.measure(projected.X_OH, projected.q)
    return rejection(measured, config, len(spec.fingers)) or Candidate(projected, position, quaternion, measured)


def _ranked(task: BatchTask, bench, starts: list[HandPose], reasons: list[str]):
    """The accepted candidates of an attempt in the order they are to be simulated
    (`graspopt.candidate.LiftScreenConfig`), projected lazily.

    Starts are projected in order until one scores `MAX_LIFT_SCORE` (or none are left); the best
    candidate so far by `lift_score` (the earliest among ties) is yielded, and projection resumes
    only if another candidate is asked for. Candidates scoring below ``screen.min_score`` are
    not yielded. Each rejected start's statistics key is appended to ``reasons``."""
    from graspopt.candidate import MAX_LIFT_SCORE, lift_score, static_features

    screen = task.config.screen
    pending, accepted = list(starts[: screen.candidates]), []
    while pending or accepted:
        while pending:
            found = _candidate(task, bench, pending.pop(0))
            if isinstance(found, str):
                reasons.append(found)
                continue
            if not screen.active:
                yield found
                break
            found.lift = lift_score(static_features(bench, found.pose.X_OH, found.pose.q, found.measured), screen)
            accepted.append(found)
            if found.lift[0] == MAX_LIFT_SCORE:
                break
        if not screen.active:
            continue
        if not accepted:
            return
        best = max(accepted, key=lambda candidate: screen.rank(candidate.lift))
        accepted.remove(best)
        if best.lift[0] < screen.min_score:
            reasons.append("screened_out")
            return
        yield best


def _first_to_pass(candidates, verify, limit: int):
    """Simulate ``candidates`` (an iterator, best first) with ``verify`` until one passes or
    ``limit`` have been simulated; the iterator is not advanced past the last one simulated (it
    projects lazily). Returns (the last candidate simulated, its result, how many were
    simulated), (None, None, 0) when there was none."""
    chosen = result = None
    simulated = 0
    for simulated, chosen in enumerate(candidates, start=1):
        result = verify(chosen)
        if result.passed or simulated == limit:
            break
    return chosen, result, simulated


@dataclass
class Verdict:
    """A candidate's simulated verification: ``protocol``'s result, whether it stayed within
    ``SynthesisConfig.keep_within``, then the results of ``SynthesisConfig.also_protocols`` run
    while each passes (protocol -> result)."""

    result: object  # graspopt.verification.VerificationResult
    also: dict
    within_margin: bool = True

    @property
    def passed(self) -> bool:
        return self.result.passed and self.within_margin and all(extra.passed for extra in self.also.values())

    @property
    def failed_also(self) -> bool:
        """Whether the main protocol passed, within the margin, and a further one did not."""
        return self.result.passed and self.within_margin and not self.passed

    @property
    def outside_margin(self) -> bool:
        """Whether the main protocol passed but the object moved beyond ``keep_within``."""
        return self.result.passed and not self.within_margin


def within(result, keep_within: tuple[float, float] | None) -> bool:
    """Whether ``result``'s object stayed within ``keep_within`` (metres, degrees) over every
    load phase (True without a margin)."""
    if keep_within is None:
        return True
    translation = max((phase.max_translation_m for phase in result.phases), default=0.0)
    rotation = max((phase.max_rotation_deg for phase in result.phases), default=0.0)
    return translation <= keep_within[0] and rotation <= keep_within[1]


def verify_candidate(bench, config: SynthesisConfig, X_OH, q) -> Verdict:
    """``config.protocol`` and its margin, then each of ``config.also_protocols`` until one fails."""
    result = bench.verifier(config.protocol).verify(X_OH, q)
    verdict = Verdict(result, {}, within(result, config.keep_within))
    for name in config.also_protocols if verdict.passed else ():
        verdict.also[name] = bench.verifier(name).verify(X_OH, q)
        if not verdict.also[name].passed:
            break
    return verdict


SLIPS_KEPT = 2  # slipped candidates a batch keeps for the payload probe (`graspopt.feasibility`)


def slip_entry(candidate: Candidate, result, attempt_index: int) -> dict | None:
    """A candidate that slipped under the main protocol's loads, as a batch keeps it for
    `graspopt.feasibility.payload_probe`: its stored pose fields (O, metres), joints (spec order),
    how many load phases it held and why it failed. None for any other outcome (passed, or failed
    before the loads: penetrating, pushed away while squeezing, no contact, diverged)."""
    if result.passed or not result.phases or result.phases[-1].passed:
        return None
    return {"position_m": [float(v) for v in candidate.position], "quaternion_wxyz": [float(v) for v in candidate.quaternion],
            "q": [float(v) for v in candidate.pose.q], "phases_held": sum(phase.passed for phase in result.phases),
            "reason": result.reason, "attempt": attempt_index}


def longest_held(slips: list[dict], keep: int) -> list[dict]:
    """The ``keep`` slipped candidates that held the most load phases (ties: the earlier first)."""
    return sorted(slips, key=lambda slip: -slip["phases_held"])[:keep]


def _attempt(task: BatchTask, rng, attempt_index: int, tools, stats: dict, slips: list | None = None) -> dict | None:
    """One seeded attempt: start, project, accept, verify. Returns a record dict or None (counted).
    Candidates that slipped under the main protocol are appended to ``slips`` (`slip_entry`)."""
    spec, obj, _, bench = tools
    config = task.config
    mode = config.starts_for(spec)
    started = _antipodal_start(task, rng, attempt_index, tools) if mode in ("antipodal", "both") else None
    if mode == "antipodal" and started is None:
        stats["antipodal_fallback"] = stats.get("antipodal_fallback", 0) + 1
    if mode == "both":  # the antipodal start first, then the surface start's rolls, for the screen to choose
        part, closed = _start(task, rng, attempt_index, tools)
        if started is not None:
            part, closed = started[0], [started[1], *(closed if isinstance(closed, list) else [])]
    else:
        part, closed = (started[0], [started[1]]) if started is not None else _start(task, rng, attempt_index, tools)
    if closed is None or isinstance(closed, ProgramFailure):
        stats["no_surface_on_part" if closed is None else "approach_failed"] += 1
        return None
    reasons: list[str] = []

    def verify(candidate: Candidate) -> Verdict:
        verdict = verify_candidate(bench, config, candidate.pose.X_OH, candidate.pose.q)
        slip = slip_entry(candidate, verdict.result, attempt_index)
        if slip is not None and slips is not None:
            slips.append(slip)
        failed = next((f"{name}: {r.reason}" for name, r in verdict.also.items() if not r.passed),
                      "outside the keep_within margin" if verdict.outside_margin else "")
        LOG.debug("attempt %d: %s (residual %.3f, eps %.4f, contacts %s)", attempt_index,
                  verdict.result.reason or failed or "verified", candidate.measured["fc_residual"],
                  candidate.measured["epsilon"], candidate.measured["contacts"])
        return verdict

    chosen, result, simulated = _first_to_pass(_ranked(task, bench, closed, reasons), verify, config.screen.simulate)
    if simulated > 1:
        stats["resimulated"] = stats.get("resimulated", 0) + simulated - 1
    if chosen is None:
        reason = "screened_out" if "screened_out" in reasons else (reasons[0] if reasons else "too_few_contacts")
        stats[reason] = stats.get(reason, 0) + 1
        return None
    if not result.passed:
        stats["failed_verification"] += 1
        if result.failed_also:
            stats["failed_also_verification"] = stats.get("failed_also_verification", 0) + 1
        if result.outside_margin:
            stats["outside_margin"] = stats.get("outside_margin", 0) + 1
        return None
    projected, measured = chosen.pose, chosen.measured
    stats["verified"] += 1
    screened = {"lift_score": chosen.lift[0]} if chosen.lift is not None else {}
    record = GraspRecord(
        hand=spec.name,
        object=bench.object_ref,
        position_m=chosen.position,
        quaternion_wxyz=chosen.quaternion,
        joints=dict(zip(spec.joint_names, map(float, projected.q))),
        contacts=measured.pop("contacts"),
        contact_details=measured.pop("contact_details"),
        source="synthesis",
        metrics={**measured, "verification": result.result.to_json(), "start_part": part, **screened,
                 **({"also_verified": {name: r.to_json() for name, r in result.also.items()}} if result.also else {})},
        provenance={"seed": task.seed, "batch": task.batch, "attempt": attempt_index, "version": VERSION},
        record_id=f"{spec.name}-{obj.object_id}-b{task.batch:04d}-a{attempt_index:02d}",
    )
    return record_to_dict(record)


def run_batch(task: BatchTask) -> dict:
    """Run one batch; returns {"grasps": [...], "stats": {...}, "slipped": [...]} (``slipped``: the
    `SLIPS_KEPT` candidates that held longest of those that slipped, `slip_entry`). Pure given the task."""
    tools = _tools(task)
    rng = batch_seed(task, tools[1])
    stats = {key: 0 for key in ("attempts", "verified", "approach_failed", "too_few_contacts", "projection_failed",
                                "penetrating", "not_force_closure", "off_part", "wrong_contacts",
                                "failed_verification", "no_surface_on_part")}
    grasps, slips = [], []
    cpu_start = time.process_time()
    wall_start = time.perf_counter()
    for attempt_index in range(task.config.attempts_per_batch):
        stats["attempts"] += 1
        try:
            grasp = _attempt(task, rng, attempt_index, tools, stats, slips)
        except RuntimeError as error:  # a Drake query or solver refusing this configuration
            LOG.warning("%s on %s, batch %d attempt %d: %s", task.hand, task.object_ref, task.batch, attempt_index, error)
            stats["errors"] = stats.get("errors", 0) + 1
            grasp = None
        if grasp is not None:
            grasps.append(grasp)
    stats["cpu_s"] = time.process_time() - cpu_start
    stats["wall_s"] = time.perf_counter() - wall_start
    return {"grasps": grasps, "stats": stats, "slipped": longest_held(slips, SLIPS_KEPT)}
