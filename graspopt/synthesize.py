"""Command line and driver: synthesize verified grasps with the Drake grasp program.

    python -m graspopt.synthesize --hand all --object mug --num 5 --seed 0 --out out/mug

Work is split into batches (hand, object, batch index); each batch runs a fixed number of seeded
attempts and writes its verified grasps to its own shard, atomically. A restarted run with the
same arguments reuses finished shards, so nothing is duplicated or lost; the same seed gives the
same grasps on local processes or on Ray. ``grasps.jsonl`` holds the first N grasps per
(hand, object) in batch order, and ``summary.json`` the attempt statistics.

``manifest.json`` records what every shard in the folder was made with (`run_identity`: code
version, seed, the config except the batch limits, content hashes of objects given as files);
a run with another identity is refused naming the differing keys, so shards are never mixed.
Raising ``num``, ``max_batches`` or ``per_hand`` limits is not a change: it extends the build.
``synthesize.lock`` keeps a second run off the folder (`graspopt.runstate`).
"""

from __future__ import annotations

import json
import logging
import multiprocessing
import sys
import time
import zlib
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
from tqdm import tqdm

from graspopt import acceptance, geometry
from graspopt.record import GraspRecord, atomic_write_text, record_to_dict, stored_pose, write_records
from graspopt.runstate import RunIdentity, claim_folder, legacy_identity, run_lock
from graspopt.starts import AntipodalConfig, antipodal_starts
from graspopt.synthesis import HandPose, ProgramConfig, ProgramFailure, grip_direction

LOG = logging.getLogger("graspopt.synthesize")
VERSION = "0.1.0"
# Part of every shard's identity (graspopt.runstate): bump when a code change makes a batch with
# the same config and seed produce other grasps, so that old shards are refused, not mixed in.
BATCH_CODE_VERSION = "graspopt.synthesize/batch-1"
# Config fields that limit how many batches run but never change what a batch produces.
NOT_BATCH_IDENTITY = ("max_batches",)


@dataclass(frozen=True)
class SynthesisConfig:
    """What to synthesize and how hard to try.

    Attributes:
        attempts_per_batch: seeded attempts in one batch (one shard).
        max_batches: give up on a (hand, object) after this many batches.
        max_penetration_cm: kept grasps penetrate at most this much (hand samples vs real mesh).
        max_fc_residual: kept grasps have a force-closure QP residual at most this (unit normal force).
        min_contact_fingers: kept grasps touch the object with at least this many fingers
            (capped at the hand's finger count).
        protocol: verification protocol every kept grasp passes.
        part: if set, start on and keep only grasps whose contacts all lie on this part.
        contacts: if set, finger -> part contacts every kept grasp must make.
        rolls_aligned / rolls_free: initial rolls tried per attempt, relative to the roll that lines
            the hand's closing axis up with the part's thinnest direction / uniformly random; the
            one whose closed fingers touch the object most goes on to the NLP.
        max_tilt_rad: free starts approach up to this far from the surface normal.
        starts: "surface" (default: approach a random surface point of the part along its normal,
            several rolls) or "antipodal" (`graspopt.starts`: the open hand around an antipodal
            pair of the mesh, falling back to a surface start when the part has none).
        antipodal: how antipodal starts are sampled (with ``starts="antipodal"``).
    """

    attempts_per_batch: int = 8
    max_batches: int = 12
    max_penetration_cm: float = acceptance.MAX_PENETRATION_CM
    max_fc_residual: float = acceptance.MAX_FC_RESIDUAL
    min_contact_fingers: int = acceptance.MIN_CONTACT_FINGERS
    protocol: str = "lift"
    part: str | None = None
    contacts: dict[str, str] | None = None
    rolls_aligned: int = 4
    rolls_free: int = 2
    max_tilt_rad: float = 1.1
    starts: str = "surface"
    antipodal: AntipodalConfig = field(default_factory=AntipodalConfig)
    program: ProgramConfig = field(default_factory=ProgramConfig)

    @property
    def acceptance(self) -> "acceptance.AcceptanceConfig":
        """The shared acceptance rule's limits, as this config sets them."""
        return acceptance.AcceptanceConfig(self.max_penetration_cm, self.max_fc_residual, self.min_contact_fingers)


@dataclass(frozen=True)
class BatchTask:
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


def batch_seed(task: BatchTask) -> np.random.Generator:
    """A generator that depends only on (seed, hand, object, batch): identical on any backend."""
    words = [task.seed, zlib.crc32(task.hand.encode()), zlib.crc32(task.object_ref.encode()), task.batch]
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
        fingers = {a.finger for a in annotations if a.finger != "palm"}
        if wanted:
            on_part = {a.finger for a in annotations if wanted.get(a.finger) == a.part}
            off_part = {a.finger for a in annotations if a.finger in wanted and wanted[a.finger] != a.part}
            fingers_score = len(on_part) - len(off_part)
        else:
            fingers_score = min(len(fingers), 3)
        residual = grasp_wrench_residual(patch_contacts(annotations), ForceClosureConfig())
        return (fingers_score, -float(residual))

    return score


def _start(task: BatchTask, rng, attempt_index: int, tools) -> tuple[str, HandPose | ProgramFailure | None]:
    """Pick the attempt's part and surface point and return (part, best closed start).

    The part cycles over the object's parts (or is the requested one). Rolls about the approach
    axis are relative to the one lining the hand's closing axis up with the part's grip direction
    (jittered, both ways and crossed), plus free rolls on an approach tilted up to max_tilt from the
    normal (over a rim or an edge straight-on approaches meet a wall with the fingertips).
    """
    spec, obj, surface, bench = tools
    program, config = bench.program, task.config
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
    closed = program.initialise(p_O, n_O, rolls[: config.rolls_aligned], grip, score=score)
    if config.rolls_free:
        tilted = geometry.tilted(n_O, float(rng.uniform(0.0, config.max_tilt_rad)), float(rng.uniform(-np.pi, np.pi)))
        free = program.initialise(p_O, tilted, rolls[4:], score=score)
        if isinstance(closed, ProgramFailure) or (not isinstance(free, ProgramFailure) and score(free) > score(closed)):
            closed = free
    return part, closed


def _antipodal_start(task: BatchTask, rng, attempt_index: int, tools) -> tuple[str, HandPose] | None:
    """(part, closed start) from an antipodal pair whose first point is on the attempt's part
    (the same part cycle as `_start`), or None when the part has no collision-free pair."""
    spec, obj, surface, bench = tools
    config = task.config
    labels = np.asarray(surface.part_names)[surface.labels]
    parts = [config.part] if config.part else sorted(set(obj.part_names) & set(labels))
    part = parts[(task.batch * config.attempts_per_batch + attempt_index) % len(parts)]
    program = bench.program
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


def _attempt(task: BatchTask, rng, attempt_index: int, tools, stats: dict) -> dict | None:
    """One seeded attempt: start, project, accept, verify. Returns a record dict or None (counted)."""
    spec, obj, _, bench = tools
    config = task.config
    started = _antipodal_start(task, rng, attempt_index, tools) if config.starts == "antipodal" else None
    if config.starts == "antipodal" and started is None:
        stats["antipodal_fallback"] = stats.get("antipodal_fallback", 0) + 1
    part, closed = started or _start(task, rng, attempt_index, tools)
    if closed is None or isinstance(closed, ProgramFailure):
        stats["no_surface_on_part" if closed is None else "approach_failed"] += 1
        return None
    needed = config.acceptance.needed_fingers(len(spec.fingers))
    targets = bench.program.contact_targets(closed, wanted_contacts(spec, config))
    if len(targets) < needed:
        stats["too_few_contacts"] += 1
        return None
    projected = bench.program.project(closed, targets)
    if isinstance(projected, ProgramFailure):
        stats["projection_failed"] += 1
        LOG.debug("attempt %d: %s", attempt_index, projected)
        return None
    X_read, position, quaternion = stored_pose(projected.X_OH)  # measured and verified as it will read back
    projected = HandPose(X_read, np.array([float(v) for v in projected.q]))
    measured = bench.analyzer.measure(projected.X_OH, projected.q)
    reason = rejection(measured, config, len(spec.fingers))
    if reason:
        stats[reason] += 1
        return None
    result = bench.verifier(config.protocol).verify(projected.X_OH, projected.q)
    LOG.debug("attempt %d: %s (residual %.3f, eps %.4f, contacts %s)", attempt_index, result.reason or "verified",
              measured["fc_residual"], measured["epsilon"], measured["contacts"])
    if not result.passed:
        stats["failed_verification"] += 1
        return None
    stats["verified"] += 1
    record = GraspRecord(
        hand=spec.name,
        object=bench.object_ref,
        position_m=position,
        quaternion_wxyz=quaternion,
        joints=dict(zip(spec.joint_names, map(float, projected.q))),
        contacts=measured.pop("contacts"),
        contact_details=measured.pop("contact_details"),
        source="synthesis",
        metrics={**measured, "verification": result.to_json(), "start_part": part},
        provenance={"seed": task.seed, "batch": task.batch, "attempt": attempt_index, "version": VERSION},
        record_id=f"{spec.name}-{obj.object_id}-b{task.batch:04d}-a{attempt_index:02d}",
    )
    return record_to_dict(record)


def run_batch(task: BatchTask) -> dict:
    """Run one batch; returns {"grasps": [...], "stats": {...}}. Pure given the task."""
    tools = _tools(task)
    rng = batch_seed(task)
    stats = {key: 0 for key in ("attempts", "verified", "approach_failed", "too_few_contacts", "projection_failed",
                                "penetrating", "not_force_closure", "off_part", "wrong_contacts",
                                "failed_verification", "no_surface_on_part")}
    grasps = []
    cpu_start = time.process_time()
    wall_start = time.perf_counter()
    for attempt_index in range(task.config.attempts_per_batch):
        stats["attempts"] += 1
        try:
            grasp = _attempt(task, rng, attempt_index, tools, stats)
        except RuntimeError as error:  # a Drake query or solver refusing this configuration
            LOG.warning("%s on %s, batch %d attempt %d: %s", task.hand, task.object_ref, task.batch, attempt_index, error)
            stats["errors"] = stats.get("errors", 0) + 1
            grasp = None
        if grasp is not None:
            grasps.append(grasp)
    stats["cpu_s"] = time.process_time() - cpu_start
    stats["wall_s"] = time.perf_counter() - wall_start
    return {"grasps": grasps, "stats": stats}


def shard_path(out: Path, task: BatchTask) -> Path:
    safe = task.object_ref.replace("/", "_")
    return out / "shards" / task.hand / safe / f"batch_{task.batch:04d}.json"


def _run_tasks(tasks: list[BatchTask], workers: int, backend: str, address: str | None):
    """Yield (task, output) as batches finish, on local processes or on Ray."""
    if backend == "ray":
        import ray

        if not ray.is_initialized():
            ray.init(address=address, num_cpus=None if address else workers, include_dashboard=False,
                     log_to_driver=False, ignore_reinit_error=True)
        remote = ray.remote(run_batch)
        pending = {remote.remote(task): task for task in tasks}
        while pending:
            done, _ = ray.wait(list(pending), num_returns=1)
            for reference in done:
                yield pending.pop(reference), ray.get(reference)
        return
    if workers <= 1:
        for task in tasks:
            yield task, run_batch(task)
        return
    context = multiprocessing.get_context("spawn")
    with context.Pool(workers) as pool:
        for task, output in zip(tasks, pool.imap(run_batch, tasks)):
            yield task, output


def check_request(hands: list[str], object_refs: list[str], config: SynthesisConfig, hand_dirs=()) -> None:
    """Refuse a part or contact request that no hand or object can meet, naming what exists."""
    from graspopt.workbench import get_workbench

    for hand in hands:
        for ref in object_refs:
            bench = get_workbench(hand, ref, None, tuple(hand_dirs))
            parts = set(bench.object.part_names)
            if config.part and config.part not in parts:
                raise ValueError(f"object {bench.object.object_id} has no part '{config.part}'; its parts: {sorted(parts)}")
            for finger, part in (config.contacts or {}).items():
                if finger not in bench.spec.fingers:
                    raise ValueError(f"hand '{hand}' has no finger '{finger}'; its fingers: {list(bench.spec.fingers)}")
                if part not in parts:
                    raise ValueError(f"object {bench.object.object_id} has no part '{part}'; its parts: {sorted(parts)}")


def synthesize(
    hands: list[str], object_refs: list[str], num: int, seed: int, out: Path, config: SynthesisConfig,
    workers: int = 1, backend: str = "local", address: str | None = None, hand_dirs: tuple[str, ...] = (),
    progress: bool = True, compute: bool = True, per_hand: dict[str, dict[str, int]] | None = None,
) -> dict:
    """Synthesize ``num`` verified grasps per (hand, object) into ``out``; resumable. Returns the summary.

    With ``compute=False`` nothing new is synthesized: ``grasps.jsonl`` and ``summary.json`` are
    written from the shards already there (a partial build's current state).
    ``per_hand`` overrides ``num`` and ``config.max_batches`` for some hands, e.g.
    ``{"panda": {"max_batches": 16}}`` for a hand whose yield is low. Batch seeds do not depend on
    either limit, so raising them later extends a build without changing what is already there.
    ``out`` is locked for the run (`graspopt.runstate.run_lock`) and its ``manifest.json`` must
    match this run's batch identity (`run_identity`), else nothing is run or written.

    Raises:
        RunStateError: ``out`` holds shards of another config or is in use by another run.
    """
    limits = hand_limits(hands, num, config.max_batches, per_hand)
    if compute:
        check_request(hands, object_refs, config, hand_dirs)
    out.mkdir(parents=True, exist_ok=True)
    with run_lock(out):
        legacy = legacy_identity(out, BATCH_CODE_VERSION, NOT_BATCH_IDENTITY)  # a folder older than manifests
        claim_folder(out, run_identity(seed, config, object_refs), legacy)
        found = _build(hands, object_refs, seed, out, config, limits, workers, backend, address, hand_dirs,
                       progress, compute)
        return _write_outputs(found, limits, seed, num, out, config, per_hand, tuple(hand_dirs))


def run_identity(seed: int, config: SynthesisConfig, refs: list[str]) -> RunIdentity:
    """The identity of every batch of a run: code version, seed, the config minus the limits
    (`NOT_BATCH_IDENTITY`), and the content digest of objects given as files or folders."""
    from graspopt.objects import source_digest

    def batch(of: SynthesisConfig) -> dict:
        values = asdict(of)
        for key in NOT_BATCH_IDENTITY:
            values.pop(key)
        return {"code": BATCH_CODE_VERSION, "seed": seed, "config": values}

    digests = {ref: source_digest(ref) for ref in refs if Path(ref).exists()}
    return RunIdentity(batch(config), batch(SynthesisConfig()), digests)


def _build(hands, object_refs, seed, out, config, limits, workers, backend, address, hand_dirs, progress,
           compute) -> dict[tuple[str, str], dict[int, dict]]:
    """Read the shards there and run the missing batches: (hand, object) -> batch -> shard."""
    # Object-major order: a partial build covers every hand on the objects it has reached.
    found: dict[tuple[str, str], dict[int, dict]] = {(h, o): {} for o in object_refs for h in hands}
    for (hand, ref), batches in found.items():
        for batch in range(limits[hand][1]):
            path = shard_path(out, BatchTask(hand, ref, batch, seed, config))
            if path.is_file():
                batches[batch] = json.loads(path.read_text())
    def kept_count(hand: str, batches: dict[int, dict]) -> int:
        return min(limits[hand][0], sum(len(b["grasps"]) for b in batches.values()))

    bar = tqdm(total=sum(limits[h][0] for h, _ in found), desc="synthesize", unit="grasp", disable=not progress)
    bar.update(sum(kept_count(hand, batches) for (hand, _), batches in found.items()))
    next_batch = {key: 0 for key in found}
    while True:
        wave = []
        for (hand, ref), batches in found.items():
            hand_num, hand_max_batches = limits[hand]
            have = sum(len(b["grasps"]) for b in batches.values())
            need = max(1, workers) if have < hand_num else 0
            while need and next_batch[(hand, ref)] < hand_max_batches:
                batch = next_batch[(hand, ref)]
                next_batch[(hand, ref)] += 1
                if batch in batches:
                    continue
                wave.append(BatchTask(hand, ref, batch, seed, config, hand_dirs))
                need -= 1
        if not wave or not compute:
            break
        for task, output in _run_tasks(wave, workers, backend, address):
            atomic_write_text(shard_path(out, task), json.dumps(output))
            key = (task.hand, task.object_ref)
            before = kept_count(task.hand, found[key])
            found[key][task.batch] = output
            bar.update(kept_count(task.hand, found[key]) - before)
    bar.close()
    return found


def _write_outputs(found, limits, seed, num, out, config, per_hand, hand_dirs: tuple[str, ...] = ()) -> dict:
    """Write grasps.jsonl (the first N grasps per (hand, object) in batch order) and summary.json."""
    kept, summary_rows = [], []
    for (hand, ref), batches in found.items():
        grasps = [g for batch in sorted(batches) for g in batches[batch]["grasps"]][:limits[hand][0]]
        kept.extend(grasps)
        stats: dict[str, float] = {}
        for batch in batches.values():
            for key, value in batch["stats"].items():
                stats[key] = stats.get(key, 0) + value
        stats.update(hand=hand, object=ref, kept=len(grasps))
        if not grasps:
            stats["reason"] = _zero_yield_reason(hand, ref, stats, hand_dirs)
        summary_rows.append(stats)
    write_records(out / "grasps.jsonl", kept)
    summary = {"seed": seed, "num": num, "per_hand": per_hand or {}, "config": asdict(config), "rows": summary_rows}
    atomic_write_text(out / "summary.json", json.dumps(summary, indent=2))
    return summary


def _zero_yield_reason(hand: str, ref: str, stats: dict, hand_dirs: tuple[str, ...] = ()) -> str:
    """Why the pair got no grasp (`graspopt.feasibility.zero_yield_reason`), or why that is unknown."""
    from graspopt.feasibility import zero_yield_reason
    from graspopt.scenecache import get_scene_cache

    try:
        scene = get_scene_cache(hand, ref, None, hand_dirs)
    except (ValueError, FileNotFoundError) as error:
        return f"no grasp kept; the hand or object could not be loaded to say why ({error})"
    return zero_yield_reason(scene.spec, scene.kinematics, scene.object, stats)


def hand_limits(
    hands: list[str], num: int, max_batches: int, per_hand: dict[str, dict[str, int]] | None,
) -> dict[str, tuple[int, int]]:
    """``hand -> (num, max_batches)``: the defaults with ``per_hand`` overrides applied.

    Raises:
        ValueError: ``per_hand`` names a hand not in ``hands``, a key other than ``num`` and
            ``max_batches``, or a value that is not a positive integer.
    """
    per_hand = per_hand or {}
    if not isinstance(per_hand, dict):
        raise ValueError(f"per_hand must map hand names to {{num, max_batches}}, got {per_hand!r}")
    unknown = sorted(set(per_hand) - set(hands))
    if unknown:
        raise ValueError(f"per_hand names hands that are not in this build: {unknown}; hands: {hands}")
    limits = {}
    for hand in hands:
        override = per_hand.get(hand) or {}
        bad_keys = sorted(set(override) - {"num", "max_batches"})
        if bad_keys:
            raise ValueError(f"per_hand.{hand}: unknown keys {bad_keys}; allowed: num, max_batches")
        values = (override.get("num", num), override.get("max_batches", max_batches))
        for key, value in zip(("num", "max_batches"), values):
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                name = f"per_hand.{hand}.{key}" if key in override else key  # blame where the value came from
                raise ValueError(f"{name} must be a positive integer, got {value!r}")
        limits[hand] = values
    return limits


def main(argv: list[str] | None = None) -> int:
    """``python -m graspopt.synthesize`` (see `graspopt.synthesize_cli`)."""
    from graspopt.synthesize_cli import main as cli_main

    return cli_main(argv)


def object_refs(spec, seed: int) -> list[str]:
    """Object references of a CLI string or config mapping (see `graspopt.synthesize_cli.object_refs`)."""
    from graspopt.synthesize_cli import object_refs as parse

    return parse(spec, seed)


if __name__ == "__main__":
    sys.exit(main())
