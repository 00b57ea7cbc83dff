"""The post-solver: project proposed grasps to the nearest feasible, force-closure grasp.

    python -m graspopt.refine PROPOSALS.jsonl --out REFINED.jsonl [--verify] [--workers N]

For each record the grasp program (`graspopt.synthesis.GraspProgram.project`) finds the pose of
minimum weighted change that has no penetration and keeps the instructed contacts (the record's
``contacts``, else the fingers already near the surface). Proposals deep inside the object are
backed off along the approach axis, proposals far from it are re-approached and closed, with
restarts; a grasp that cannot be saved is returned with ``refine.success = false`` and the reason.
"""

from __future__ import annotations

import argparse
import logging
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from pydrake.math import RigidTransform, RotationMatrix

from graspopt import acceptance, evaluate
from graspopt.acceptance import AcceptanceConfig
from graspopt.batch import map_records, write_results
from graspopt.cli import check_output_path, configure_logging, existing_dir, positive_int, run_main
from graspopt.configfile import load_config
from graspopt.record import (ANY_PART, RecordError, legacy_instruction_target, record_from_dict, record_to_dict,
                             stored_pose, validate_record)
from graspopt.refine_starts import (instructed_part_starts, palm_point_O, release_fingers, release_from_parts,
                                    release_off_part)
from graspopt.synthesis import GraspProgram, HandPose, ProgramConfig, ProgramFailure

LOG = logging.getLogger("graspopt.refine")


@dataclass(frozen=True)
class RefineConfig:
    """Attributes:
    deep_penetration_m: deeper than this, back off before projecting.
    far_m: farther than this from the object, re-approach and close before projecting.
    backoff_step_m: step of the back-off along the approach axis.
    restarts: how many restarts (rolled about the approach axis by +-restart_roll_rad, +-2x, ...,
        then backed off and re-approached) after the direct attempts fail.
    part_starts: starts tried on each instructed part when the proposal's own fail: the part's
        surface sample nearest the proposal's palm, then samples spread over the part (farthest
        point order), each approached at four rolls and the best closed start kept (`part_points`).
    antipodal_starts: before those, open-hand starts around this many antipodal pairs on each
        instructed part (`graspopt.starts.antipodal_starts`), closed as they are placed.
    own_starts: try the proposal's own starts first (as proposed, backed off or re-approached;
        fingers re-closed; aimed at the nearest surface point). Off for a pass that only searches
        (`llm_frontend.best_of_n`'s second pass).
    release_off_part: on a mid-level instruction (a part, no per-finger contacts), open the
        fingers of each start that touch mostly another part before projecting (`release_off_part`).
    acceptance: the shared acceptance rule (`graspopt.acceptance`, the same limits synthesis
        keeps grasps by); its ``min_contact_fingers`` is also the number of contact targets below
        which a start is re-approached.
    target_radius_m: a finger becomes a contact target of a start's projection when its nearest
        contact link is within this distance (m) of the (instructed) part; a start with fewer
        targets than ``min_contact_fingers`` is skipped.
    placed_target_radius_m: the same for a finger that ``contacts`` places on a part (a
        high-level instruction's "thumb on the lid", or the record's own contacts): the
        acceptance rule asks for that contact, so the projection may reach farther for it (m).
    """

    program: ProgramConfig = field(default_factory=ProgramConfig)
    deep_penetration_m: float = 0.004
    far_m: float = 0.01
    backoff_step_m: float = 0.01
    restarts: int = 4
    restart_roll_rad: float = 0.35
    part_starts: int = 1
    antipodal_starts: int = 2
    release_off_part: bool = True
    own_starts: bool = True
    acceptance: AcceptanceConfig = field(default_factory=AcceptanceConfig)
    target_radius_m: float = 0.03
    placed_target_radius_m: float = 0.06


@dataclass
class RefineOutcome:
    pose: HandPose
    success: bool
    reason: str
    steps: list[str]
    time_s: float


def _approach_axis_O(program: GraspProgram, X_OH: RigidTransform) -> np.ndarray:
    axis = np.asarray(program.spec.approach_axis_H, float)
    return X_OH.rotation().matrix() @ (axis / np.linalg.norm(axis))


def back_off(program: GraspProgram, pose: HandPose, config: RefineConfig, max_steps: int = 30) -> HandPose:
    """Move the hand against its approach axis, open, until it no longer penetrates."""
    axis = _approach_axis_O(program, pose.X_OH)
    X = pose.X_OH
    q_open = program.spec.open_pose.copy()
    for _ in range(max_steps):
        if program.min_distance(HandPose(X, q_open)) > program.config.approach_gap_m:
            break
        X = RigidTransform(X.rotation(), X.translation() - config.backoff_step_m * axis)
    return HandPose(X, q_open)


def aim_at_object(program: GraspProgram, X_OH: RigidTransform) -> RigidTransform:
    """X_OH turned (by the smallest rotation) so that its approach axis points from the palm at
    the nearest point of the object's surface, and moved to the approach standoff from it.

    For proposals whose approach axis misses the object (a learned model's wrist a few cm or
    tens of degrees off): the re-approach then reaches the surface. Roll is kept.
    """
    from graspopt.metrics import closest_surface_points
    from graspopt.geometry import rotation_between

    palm_O = palm_point_O(program, X_OH)
    _, closest, face = closest_surface_points(palm_O[None], program.object.mesh)
    target = closest[0] - palm_O
    if np.linalg.norm(target) < 1e-6:  # palm on the surface: approach along the inward normal
        target = -program.object.mesh.face_normals[face[0]]
    target = target / np.linalg.norm(target)
    R_OH = RotationMatrix(rotation_between(_approach_axis_O(program, X_OH), target) @ X_OH.rotation().matrix())
    palm_new = closest[0] - program.config.standoff_m * target
    return RigidTransform(R_OH, palm_new - R_OH.matrix() @ np.asarray(program.spec.palm_point_H, float))


def _starts(program: GraspProgram, proposal: HandPose, config: RefineConfig, parts: tuple[str, ...] = (),
            on_part=None):
    """Start poses for the projection, nearest first: the proposal's own (`_own_starts`, unless
    ``config.own_starts`` is off), then ``on_part(X_OH, parts)``'s starts on the instructed
    parts (`instructed_part_starts`), then rolled, backed off and re-approached along the
    approach axis."""
    if config.own_starts:
        yield from _own_starts(program, proposal, config)
    if parts and on_part is not None:  # the instruction's parts, for a wrist far from them
        yield from on_part(proposal.X_OH, parts)
    for restart in range(config.restarts):
        roll = config.restart_roll_rad * (restart // 2 + 1) * (1 if restart % 2 == 0 else -1)
        backed = back_off(program, HandPose(_rolled(program, proposal.X_OH, roll), proposal.q), config)
        approached = program.approach(backed)
        if not isinstance(approached, ProgramFailure):
            yield f"rolled {np.degrees(roll):+.0f} deg and re-approached", program.close(approached)


def _own_starts(program: GraspProgram, proposal: HandPose, config: RefineConfig):
    """The proposal's own starts: itself (backed off if deep, re-approached if far), its wrist
    with the fingers re-closed from the open pose, its wrist aimed at the nearest surface point."""
    distance = program.min_distance(proposal, max_distance_m=0.5)
    if distance < -config.deep_penetration_m:
        yield f"back off ({distance * 1000:.1f} mm inside)", program.close(back_off(program, proposal, config))
    elif distance > config.far_m:
        approached = program.approach(HandPose(proposal.X_OH, program.spec.open_pose.copy()))
        if not isinstance(approached, ProgramFailure):
            yield f"re-approach ({distance * 1000:.1f} mm away)", program.close(approached)
    else:
        yield "as proposed", proposal
    opened = HandPose(proposal.X_OH, program.spec.open_pose.copy())
    if program.min_distance(opened, max_distance_m=0.05) >= 0:
        yield "fingers re-closed", program.close(opened)
    aimed = program.approach(HandPose(aim_at_object(program, proposal.X_OH), program.spec.open_pose.copy()))
    if not isinstance(aimed, ProgramFailure):
        yield "aimed at the nearest surface point and re-approached", program.close(aimed)


def _rolled(program: GraspProgram, X_OH: RigidTransform, roll_rad: float) -> RigidTransform:
    """X_OH rotated by ``roll_rad`` about the approach axis through the palm point."""
    from pydrake.common.eigen_geometry import AngleAxis
    from pydrake.math import RotationMatrix

    axis = _approach_axis_O(program, X_OH)
    palm_O = palm_point_O(program, X_OH)
    R = RotationMatrix(AngleAxis(roll_rad, axis))
    return RigidTransform(R, palm_O - R @ palm_O) @ X_OH


def refine_pose(
    program: GraspProgram,
    start: HandPose,
    contacts: dict[str, str] | None,
    config: RefineConfig = RefineConfig(),
    accept=None,
    on_part=None,
    prepare=None,
    target_parts: tuple[str, ...] = (),
    idle: frozenset[str] = frozenset(),
    keep_off: tuple[str, ...] = (),
) -> RefineOutcome:
    """Refine one proposal: the first start (see `_starts`) whose projection is accepted.

    Args:
        program: the grasp program of the proposal's hand and object.
        start: the proposal (X_OH, q).
        contacts: finger -> part contacts to keep; None keeps the fingers already near the surface.
        accept: optional ``accept(pose) -> str`` returning "" if the projected pose is good enough
            (e.g. the force-closure residual test), else why not; by default every projection is.
        on_part: optional ``on_part(X_OH, parts)`` yielding (label, closed start) on the
            instructed parts (`instructed_part_starts`), tried after the proposal's own starts.
        prepare: optional ``prepare(pose) -> pose`` applied to every closed start before its
            contact targets are chosen (`release_off_part`).
        target_parts: a mid-level instruction's parts, the first one asked for first (e.g. body,
            bottom, rim): each finger's target is then its nearest contact link on any of them
            (instead of on its part in ``contacts``, which still places the starts), and a start
            none of whose targets is on the first part is skipped.
        idle: fingers the instruction keeps off the object: never contact targets.
        keep_off: parts the instruction keeps the hand off ("not by the blade"): never contact
            targets nor where the on-part starts go, and the projection keeps every hand geometry
            clear of them (`GraspProgram.project`). With no ``contacts``, ``on_part``'s starts go
            to every other part.
    """
    began = time.perf_counter()
    steps: list[str] = []
    needed = config.acceptance.needed_fingers(len(program.spec.fingers))
    reason = "no start reached the object"
    names = program.object.part_names
    allowed = tuple(part for part in names if part not in keep_off) if keep_off else None
    parts = start_parts(contacts, names, keep_off) if on_part is not None else ()
    for label, pose in _starts(program, start, config, parts, on_part):  # finite: see `_starts`
        if prepare is not None:
            pose = prepare(pose)
        if target_parts:
            targets = program.contact_targets(pose, None, max_distance_m=config.target_radius_m, parts=target_parts)
        else:
            radius = config.placed_target_radius_m if contacts else config.target_radius_m
            targets = program.contact_targets(pose, contacts, max_distance_m=radius, parts=allowed)
        targets = [target for target in targets if target.finger not in idle]
        if len(targets) < needed:
            reason = f"{label}: too few contact targets ({len(targets)} < {needed})"
            steps.append(_timed(reason, began))
            continue
        if target_parts and not any(target.part == target_parts[0] for target in targets):
            reason = f"{label}: no contact target on the {target_parts[0]}"
            steps.append(_timed(reason, began))
            continue
        projected = program.project(pose, targets, keep_off=keep_off)
        if isinstance(projected, ProgramFailure):
            reason = f"{label}: {projected}"
            steps.append(_timed(reason, began))
            continue
        verdict = accept(projected) if accept else ""
        if verdict:
            reason = f"{label}: {verdict}"
            steps.append(_timed(reason, began))
            continue
        steps.append(_timed(f"{label}: projected with {len(targets)} contacts", began))
        return RefineOutcome(projected, True, "", steps, time.perf_counter() - began)
    return RefineOutcome(start, False, reason, steps, time.perf_counter() - began)


def start_parts(contacts: dict[str, str] | None, part_names, keep_off: tuple[str, ...] = ()) -> tuple[str, ...]:
    """The parts the on-part starts go to for ``contacts``: the parts they name, sorted, then (when
    some finger may touch any part, `ANY_PART`) the object's other parts in their order; never
    one of ``keep_off``. Without contacts: every part not kept off when some are, else none."""
    if not contacts:
        return tuple(part for part in part_names if part not in keep_off) if keep_off else ()
    named = sorted({part for part in contacts.values() if part != ANY_PART})
    anywhere = [part for part in part_names if part not in named] if ANY_PART in contacts.values() else []
    return tuple(part for part in (*named, *anywhere) if part not in keep_off)


def _timed(step: str, began: float) -> str:
    """``step`` with the refinement's elapsed wall time, for the record's ``refine.steps``."""
    return f"{step} [{time.perf_counter() - began:.2f} s]"


# --- command line -----------------------------------------------------------------------------
def _acceptance(bench, config: RefineConfig, parts: tuple[str, ...] = (), contacts: dict[str, str] | None = None,
                idle: frozenset[str] = frozenset(), keep_off: tuple[str, ...] = ()):
    """``accept(pose) -> str``: "" when the projected grasp passes the shared acceptance rule
    (`graspopt.acceptance.check`: penetration both ways, force closure, the instructed parts (every
    finger on one of them, the first held) or contacts, no ``idle`` finger touching, nothing on a
    ``keep_off`` part), else why not."""

    def accept(pose: HandPose) -> str:
        measured = bench.analyzer.measure(pose.X_OH, pose.q)
        verdict = acceptance.check(measured, config.acceptance, len(bench.spec.fingers),
                                   part=parts[0] if parts else None, other_parts=parts[1:], contacts=contacts,
                                   idle_fingers=sorted(idle), excluded_parts=keep_off)
        return str(verdict) if verdict else ""

    return accept


def instructed_targets(record, spec) -> tuple[dict[str, str] | None, tuple[str, ...]]:
    """What refinement must keep, as (contacts, parts).

    With an ``instruction_target`` (`graspopt.record.InstructionTarget`): its finger -> part
    contacts on the hand's fingers (a high-level instruction), else its parts (a mid-level one:
    every finger contact on one of them, the first touched; `InstructionTarget.parts`). Without
    one: the record's own ``contacts`` (e.g. a synthesized grasp's). Else (None, ()): the fingers
    already near the surface."""
    target = record.instruction_target or legacy_instruction_target(record.provenance or {}, dict(record.contacts or {}))
    if target is not None:
        contacts = target.on_hand(spec.fingers).contacts
        return (dict(contacts), ()) if contacts else (None, target.parts)
    if record.contacts:
        return {f: p for f, p in record.contacts.items() if f in spec.fingers} or None, ()
    return None, ()


def instructed_idle(record, spec) -> frozenset[str]:
    """The fingers of ``spec`` the record's instruction keeps off the object (`InstructionTarget.idle_fingers`)."""
    target = record.instruction_target
    return frozenset(target.on_hand(spec.fingers).idle_fingers) if target else frozenset()


def instructed_keep_off(record, part_names) -> tuple[str, ...]:
    """The object's parts the record's instruction keeps the hand off (`InstructionTarget.excluded_parts`)."""
    target = record.instruction_target
    return tuple(part for part in target.excluded_parts if part in part_names) if target else ()


def instructed_contacts(record, spec) -> dict[str, str] | None:
    """The finger -> part contacts the projection's starts aim for (see `instructed_targets`):
    on a mid-level instruction every finger on its first part."""
    contacts, parts = instructed_targets(record, spec)
    if contacts:
        return contacts
    return {finger: parts[0] for finger in spec.fingers} if parts else None


_SUMMARY_KEYS = ("penetration_cm", "penetration_hand_in_object_cm", "penetration_object_in_hand_cm",
                 "num_contacts", "epsilon", "fc_residual")


# Metrics that report a simulation of the input's pose: they say nothing of the refined grasp (and a
# failed refinement's proposal is not verified in its place), so refine never carries them over.
SIMULATION_KEYS = ("verification", "also_verified", "verification_unrefined")


def _without_simulations(metrics: dict) -> dict:
    return {key: value for key, value in metrics.items() if key not in SIMULATION_KEYS}


def refine_record(record, bench, config: RefineConfig = RefineConfig(), protocol: str | None = None,
                  verify_unrefined: bool = False):
    """Refine one grasp record with the post-solver; the library form of ``python -m graspopt.refine``.

    Args:
        record: a `graspopt.record.GraspRecord` (object frame O, metres, wxyz).
        bench: the `graspopt.workbench.Workbench` of the record's hand and object.
        config: post-solver settings and the shared acceptance rule.
        protocol: if set, verify the refined grasp by simulation under this protocol.
        verify_unrefined: if refinement fails, verify the proposal as it is, stored apart under
            ``metrics["verification_unrefined"]`` (never as ``verification``).

    Returns:
        The output record. ``metrics["refine"]["success"]`` is true only when the post-solver's
        grasp, as it reads back from the file, passes the acceptance rule; then the record holds
        that grasp and (with ``protocol``) its ``verification``. On failure the record keeps the
        proposal's pose, its measurements and the reason, and has no ``verification``. Either way
        no simulation result of the input (`SIMULATION_KEYS`) is carried over: without
        ``protocol`` the output has none.

    Raises:
        RecordError / ValueError: the record does not fit its hand or object.
    """
    spec = bench.spec
    # Proposals may step over a joint limit; bringing them back is part of refinement.
    q = np.clip(spec.joint_vector(record.joints), spec.lower, spec.upper)
    record = record.with_updates(joints=dict(zip(spec.joint_names, q)))
    validate_record(record, spec, bench.object.part_names)
    contacts, parts = instructed_targets(record, spec)
    idle = instructed_idle(record, spec)
    keep_off = instructed_keep_off(record, bench.object.part_names)
    accept = _acceptance(bench, config, parts=parts, contacts=contacts, idle=idle, keep_off=keep_off)
    before = bench.analyzer.measure(record.X_OH(), q)
    wanted = instructed_contacts(record, spec)
    program = bench.program_for(config.program)
    # A low-level instruction that keeps the hand off parts starts, too, on every other part.
    starts_for = wanted or ({finger: ANY_PART for finger in spec.fingers} if keep_off else None)
    on_part = instructed_part_starts(bench, program, config, starts_for) if starts_for else None
    prepare = release_off_part(bench, program, parts[0], parts[1:]) if parts and config.release_off_part else None
    if keep_off:
        prepare = release_from_parts(bench, program, set(keep_off), then=prepare)
    if idle:
        prepare = release_fingers(bench, program, idle, then=prepare)
    outcome = refine_pose(program, HandPose(record.X_OH(), q), wanted, config, accept=accept, on_part=on_part,
                          prepare=prepare, target_parts=parts, idle=idle, keep_off=keep_off)
    reason = outcome.reason
    if outcome.success:
        X_read, position, quaternion = stored_pose(outcome.pose.X_OH)  # judged as it will read back
        pose = HandPose(X_read, outcome.pose.q)
        verdict = accept(pose)
        if verdict:
            reason = f"{verdict} after read-back"
    diagnostics = {"success": not reason, "reason": reason, "steps": outcome.steps, "time_s": outcome.time_s,
                   "before": {key: before[key] for key in _SUMMARY_KEYS}}
    if reason:  # failed: the proposal stays, measured as it is, and is not verified in its place
        metrics = {**_without_simulations(record.metrics), **{key: before[key] for key in _SUMMARY_KEYS},
                   "refine": diagnostics}
        if protocol and verify_unrefined:
            metrics["verification_unrefined"] = bench.verifier(protocol).verify(record.X_OH(), q).to_json()
        return record.with_updates(metrics=metrics)
    after = bench.analyzer.measure(pose.X_OH, pose.q)
    metrics = {**_without_simulations(record.metrics), **{key: after[key] for key in _SUMMARY_KEYS},
               "refine": diagnostics}
    if protocol:
        metrics["verification"] = bench.verifier(protocol).verify(pose.X_OH, pose.q).to_json()
    return record.with_updates(
        position_m=position, quaternion_wxyz=quaternion,
        joints=dict(zip(spec.joint_names, map(float, pose.q))),
        contacts=record.contacts or after["contacts"], contact_details=after["contact_details"],
        source=f"refine({record.source})", metrics=metrics,
    )


def refine_one(task: tuple) -> tuple[int, dict | None, str | None]:
    """Worker adapter of `refine_record` for `graspopt.batch.map_records`.

    ``task`` is (line, record dict, protocol or None, hand_dirs[, verify_unrefined[, RefineConfig]]);
    returns (line, output record dict or None, error or None).
    """
    from graspopt.workbench import get_workbench

    line, data, protocol, hand_dirs, *rest = task
    verify_unrefined = bool(rest[0]) if rest else False
    config = rest[1] if len(rest) > 1 else RefineConfig()
    try:
        record = record_from_dict(data)
        bench = get_workbench(record.hand, record.object, None, hand_dirs)
        refined = refine_record(record, bench, config, protocol, verify_unrefined)
        return line, record_to_dict(refined), None
    except (RecordError, ValueError, FileNotFoundError) as error:
        return line, None, str(error)
    except SystemExit as error:  # how pydrake reports a failed internal check (e.g. on a pose 1e15 m away)
        said = (str(error).splitlines() or [repr(error.code)])[0][:160]
        return line, None, f"Drake failed on this grasp ({said}); is its pose near the object?"


def accounting(results: list[dict]) -> dict[str, int]:
    """How refinement and verification went over output records; the four counts add up to
    ``proposals``: refine failed, refined but not verified, refined and failed the simulation,
    refined and passed it."""
    counts = {"proposals": len(results), "refine_failed": 0, "refined_unverified": 0,
              "refined_verify_failed": 0, "refined_verified": 0}
    for data in results:
        metrics = data.get("metrics", {})
        if not metrics.get("refine", {}).get("success", False):
            counts["refine_failed"] += 1
        elif "verification" not in metrics:
            counts["refined_unverified"] += 1
        elif metrics["verification"].get("passed"):
            counts["refined_verified"] += 1
        else:
            counts["refined_verify_failed"] += 1
    return counts


def format_accounting(counts: dict[str, int]) -> str:
    """Refinement success and verified success, as separate lines that add up."""
    n = counts["proposals"]
    refined = n - counts["refine_failed"]
    lines = [f"refinement: {refined}/{n} refined, {counts['refine_failed']} failed (not verified)"]
    graded = counts["refined_verified"] + counts["refined_verify_failed"]
    if graded:
        lines.append(f"verification of the refined: {counts['refined_verified']} passed, "
                     f"{counts['refined_verify_failed']} failed")
        lines.append(f"verified success: {counts['refined_verified']}/{n} proposals "
                     f"({counts['refine_failed']} + {counts['refined_verify_failed']} + "
                     f"{counts['refined_verified']}"
                     + (f" + {counts['refined_unverified']} unverified" if counts["refined_unverified"] else "")
                     + f" = {n})")
    return "\n".join(lines)


@run_main
def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m graspopt.refine",
        description="Project grasp proposals to the nearest penetration-free, force-closure grasp (Drake NLP).",
        epilog="example: python -m graspopt.refine proposals.jsonl --out refined.jsonl --verify [--config refine.yaml]",
    )
    from graspopt.protocols import protocol_names

    parser.add_argument("grasps", type=Path, help="input JSONL of grasp records (proposals)")
    parser.add_argument("--out", type=Path, required=True, help="output JSONL (written atomically)")
    parser.add_argument("--verify", action="store_true", help="also verify each refined grasp in simulation")
    parser.add_argument("--verify-unrefined", action="store_true",
                        help="with --verify: also grade proposals whose refinement failed, as they are, under "
                             "metrics.verification_unrefined (never counted as refined)")
    parser.add_argument("--protocol", default="lift", choices=protocol_names(), help="verification protocol")
    parser.add_argument("--config", type=Path,
                        help="YAML file of RefineConfig keys (program: {...}, acceptance: {...}, restarts, ...)")
    parser.add_argument("--workers", type=positive_int, default=1, help="local worker processes")
    parser.add_argument("--hand-dir", action="append", default=[], type=existing_dir, help="extra folder of hand models")
    parser.add_argument("--quiet", action="store_true", help="no progress bar and no INFO log lines (warnings and errors still print)")
    args = parser.parse_args(argv)
    config = load_config(args.config, RefineConfig) if args.config is not None else RefineConfig()
    check_output_path(args.out, "file")
    configure_logging(args.quiet)
    protocol = args.protocol if args.verify else None
    try:
        results, errors = map_records(args.grasps, refine_one,
                                      (protocol, tuple(map(str, args.hand_dir)), args.verify_unrefined, config), args.workers,
                                      "refine", progress=not args.quiet)
    except RecordError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    write_results(args.out, results, errors, args.grasps)
    print(f"skipped {len(errors)} bad lines; wrote {args.out}")
    print(format_accounting(accounting(results)))
    if args.verify:
        print(evaluate.format_table(evaluate.summarize(results)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
