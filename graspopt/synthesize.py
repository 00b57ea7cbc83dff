"""The library API of grasp synthesis: `SynthesisConfig` and `synthesize`, a resumable build.

    python -m graspopt.synthesize --hand all --object mug --num 5 --seed 0 --out out/mug

Work is split into batches (hand, object, batch index); each batch runs a fixed number of seeded
attempts (`graspopt.attempt.run_batch`, on the backend `graspopt.scheduler` runs) and writes its
verified grasps to its own shard, atomically. The command line is `graspopt.synthesize_cli`. A restarted run with the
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
import math
import sys
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Literal

import numpy as np
from tqdm import tqdm

from graspopt import acceptance
from graspopt.attempt import BatchTask, longest_held, run_batch
from graspopt.record import atomic_write_text, write_records
from graspopt.runstate import RunIdentity, claim_folder, legacy_identity, run_lock
from graspopt.scheduler import run_tasks, shard_path
from graspopt.candidate import LiftScreenConfig
from graspopt.starts import AntipodalConfig
from graspopt.synthesis import ProgramConfig

LOG = logging.getLogger(__name__)

# Part of every shard's identity (graspopt.runstate): bump when a code change makes a batch with
# the same config and seed produce other grasps, so that old shards are refused, not mixed in.
BATCH_CODE_VERSION = "graspopt.synthesize/batch-1"
# Config fields that limit how many batches run but never change what a batch produces.
NOT_BATCH_IDENTITY = ("max_batches",)
STARTS = ("auto", "surface", "antipodal", "both")  # how attempts start (`SynthesisConfig.starts`)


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
        min_epsilon: kept grasps have a Ferrari-Canny epsilon, measured over the contact regions
            (`graspopt.evaluate.GraspAnalyzer.closure_contacts`), above this; the default 0 asks
            for force closure proper (`graspopt.acceptance.AcceptanceConfig.min_epsilon`). None:
            not tested, the QP residual alone decides (the program before session 19, and
            `LEGACY_PROGRAM`; docs/benchmarks.md, "Force closure as the default").
        protocol: verification protocol every kept grasp passes.
        also_protocols: further protocols a kept grasp must also pass, run in order after
            ``protocol`` passes (e.g. ("dexgraspbench",)); a candidate that fails one counts as
            failing verification and the screen goes on to its next candidate. Their results
            are stored in ``metrics.also_verified`` (protocol -> result).
        keep_within: (metres, degrees), or None (default): a kept grasp's object also stays within
            this translation and rotation of the protocol's reference pose (for `lift`, its pose
            after the squeeze) over all of ``protocol``'s load phases, a margin inside the
            protocol's own pass limits (the lift's 2 cm and 15 deg). The same simulation decides
            it; a candidate outside the margin counts as failing verification ("outside_margin")
            and the screen goes on to its next one.
        part: if set, start on and keep only grasps whose contacts all lie on this part.
        contacts: if set, finger -> part contacts every kept grasp must make.
        rolls_aligned / rolls_free: initial rolls tried per attempt, relative to the roll that lines
            the hand's closing axis up with the part's thinnest direction / uniformly random; the
            one whose closed fingers touch the object most goes on to the NLP.
        max_tilt_rad: free starts approach up to this far from the surface normal.
        starts: "auto" (default: the hand spec's ``synthesis_starts``, "both" unless the spec
            says otherwise), "surface" (approach a random surface point of the part along its
            normal, several rolls), "antipodal" (`graspopt.starts`: the open hand around an
            antipodal pair of the mesh, falling back to a surface start when the part has none)
            or "both" (the antipodal start, then the surface start's rolls, offered to ``screen``).
        antipodal: how antipodal starts are sampled (with ``starts="antipodal"``).
        program: the grasp program's parameters (`graspopt.synthesis.ProgramConfig`); synthesis
            runs the wrench-quality energy inside the NLP by default (`graspopt.quality`).
        screen: which projected candidates go to the simulated lift
            (`graspopt.candidate.LiftScreenConfig`; default: up to 5 closed starts projected and
            simulated best lift score first, until one passes).

    The defaults are the program measured best on the library and on pybullet's random meshes
    (docs/benchmarks.md, "Synthesis defaults"); `LEGACY_PROGRAM` is the one before them, which
    built Multi-GraspSet-mini.
    """

    attempts_per_batch: int = 8
    max_batches: int = 12
    max_penetration_cm: float = acceptance.MAX_PENETRATION_CM
    max_fc_residual: float = acceptance.MAX_FC_RESIDUAL
    min_contact_fingers: int = acceptance.MIN_CONTACT_FINGERS
    min_epsilon: float | None = 0.0
    protocol: str = "lift"
    also_protocols: tuple[str, ...] = ()
    keep_within: tuple[float, float] | None = None
    part: str | None = None
    contacts: dict[str, str] | None = None
    rolls_aligned: int = 4
    rolls_free: int = 2
    max_tilt_rad: float = 1.1
    starts: Literal["auto", "surface", "antipodal", "both"] = "auto"
    antipodal: AntipodalConfig = field(default_factory=AntipodalConfig)
    program: ProgramConfig = field(default_factory=lambda: ProgramConfig(quality="wrench"))
    screen: LiftScreenConfig = field(default_factory=lambda: LiftScreenConfig(candidates=5, simulate=5))

    def __post_init__(self) -> None:
        from graspopt.protocols import protocol_names

        object.__setattr__(self, "also_protocols", tuple(self.also_protocols))
        unknown = [name for name in self.also_protocols if name not in protocol_names()]
        if unknown:
            raise ValueError(f"also_protocols: unknown protocol(s) {unknown}; known: {protocol_names()}")
        if self.protocol in self.also_protocols or len(set(self.also_protocols)) != len(self.also_protocols):
            raise ValueError(f"also_protocols {list(self.also_protocols)} must be distinct and not repeat "
                             f"protocol {self.protocol!r}")
        if self.keep_within is not None:
            margin = tuple(self.keep_within)
            numbers = all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in margin)
            if len(margin) != 2 or not numbers or not all(math.isfinite(v) and v > 0 for v in margin):
                raise ValueError(f"keep_within must be (metres > 0, degrees > 0) or None, got {self.keep_within!r}")
            object.__setattr__(self, "keep_within", (float(margin[0]), float(margin[1])))

    @property
    def acceptance(self) -> "acceptance.AcceptanceConfig":
        """The shared acceptance rule's limits, as this config sets them."""
        return acceptance.AcceptanceConfig(self.max_penetration_cm, self.max_fc_residual, self.min_contact_fingers,
                                           self.min_epsilon)

    def starts_for(self, spec) -> str:
        """How this hand's attempts start: ``starts``, or with "auto" the spec's ``synthesis_starts``."""
        return spec.synthesis_starts if self.starts == "auto" else self.starts


# The program before the measured defaults (surface starts, no quality energy, one candidate, no
# epsilon test): what built Multi-GraspSet-mini (configs/multigraspset_mini.yaml pins it) and what
# a manifest that lacks one of these keys ran (`run_identity`).
LEGACY_PROGRAM = {"starts": "surface", "program": ProgramConfig(), "screen": LiftScreenConfig(), "min_epsilon": None}

def check_request(hands: list[str], object_refs: list[str], config: SynthesisConfig, hand_dirs=()) -> None:
    """Refuse a hand that fails `graspopt.hands.check_hand` (its SDF and spec), and a part or
    contact request that no hand or object can meet, naming what exists."""
    from graspopt.workbench import get_workbench

    from graspopt.hands import check_hand, load_hand_spec

    for hand in hands:
        check_hand(load_hand_spec(hand, extra_dirs=tuple(hand_dirs)))  # before any batch runs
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
    # A key a stored manifest lacks was added after it, with a default that kept the behaviour of
    # its time: the legacy program's.
    return RunIdentity(batch(config), batch(SynthesisConfig(**LEGACY_PROGRAM)), digests)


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
        for task, output in run_tasks(run_batch, wave, workers, backend, address):
            atomic_write_text(shard_path(out, task), json.dumps(output))
            key = (task.hand, task.object_ref)
            before = kept_count(task.hand, found[key])
            found[key][task.batch] = output
            bar.update(kept_count(task.hand, found[key]) - before)
    bar.close()
    return found


PROBE_GRASPS = 2  # slipped grasps of an empty pair that the payload probe re-simulates


def _previous_probes(out: Path) -> dict[tuple[str, str], dict]:
    """(hand, object) -> the payload probe the last summary.json stored (its inputs included), so
    a summary rewritten from the same shards does not simulate again."""
    try:
        rows = json.loads((out / "summary.json").read_text())["rows"]
    except (OSError, ValueError, KeyError, TypeError):
        return {}
    return {(row["hand"], row["object"]): row["payload_probe"] for row in rows
            if isinstance(row, dict) and isinstance(row.get("payload_probe"), dict) and "hand" in row and "object" in row}


def _write_outputs(found, limits, seed, num, out, config, per_hand, hand_dirs: tuple[str, ...] = ()) -> dict:
    """Write grasps.jsonl (the first N grasps per (hand, object) in batch order) and summary.json.

    A pair with no grasp gets a reason (`graspopt.feasibility.zero_yield_reason`); when its
    batches kept candidates that slipped in the lift, the `PROBE_GRASPS` that held longest are
    re-simulated lighter (`graspopt.feasibility.payload_probe`) and the row stores the result.
    """
    kept, summary_rows = [], []
    previous = _previous_probes(out)
    for (hand, ref), batches in found.items():
        grasps = [g for batch in sorted(batches) for g in batches[batch]["grasps"]][:limits[hand][0]]
        kept.extend(grasps)
        stats: dict[str, float] = {}
        for batch in batches.values():
            for key, value in batch["stats"].items():
                stats[key] = stats.get(key, 0) + value
        stats.update(hand=hand, object=ref, kept=len(grasps))
        if not grasps:
            slips = longest_held([slip for batch in sorted(batches) for slip in batches[batch].get("slipped", [])],
                                 PROBE_GRASPS)
            stats["reason"], probe = _zero_yield_reason(hand, ref, stats, hand_dirs, config.protocol, slips,
                                                        previous.get((hand, ref)))
            if probe is not None:
                stats["payload_probe"] = probe
        summary_rows.append(stats)
    write_records(out / "grasps.jsonl", kept)
    summary = {"seed": seed, "num": num, "per_hand": per_hand or {}, "config": asdict(config), "rows": summary_rows}
    atomic_write_text(out / "summary.json", json.dumps(summary, indent=2))
    return summary


def _zero_yield_reason(hand: str, ref: str, stats: dict, hand_dirs: tuple[str, ...] = (), protocol: str = "lift",
                       slips: list[dict] = (), previous: dict | None = None) -> tuple[str, dict | None]:
    """(why the pair got no grasp, the payload probe's row entry or None).

    The probe (`graspopt.feasibility.payload_probe`) runs on ``slips`` (`graspopt.attempt.slip_entry`
    dicts), unless ``previous`` holds its result for the same slips and protocol, or the object is
    too wide for the hand anyway.
    """
    from graspopt.feasibility import PayloadProbe, aperture, payload_probe, zero_yield_reason
    from graspopt.record import pose_from_fields
    from graspopt.scenecache import get_scene_cache

    try:
        scene = get_scene_cache(hand, ref, None, hand_dirs)
    except (ValueError, FileNotFoundError) as error:
        return f"no grasp kept; the hand or object could not be loaded to say why ({error})", None
    probe = entry = None
    fit = aperture(scene.kinematics, scene.object)
    if slips and not fit.too_wide:
        inputs = {"protocol": protocol, "slips": list(slips)}
        if previous is not None and previous.get("inputs") == inputs:
            probe = PayloadProbe(**previous["result"])
        else:
            grasps = [(pose_from_fields(s["position_m"], s["quaternion_wxyz"]), np.asarray(s["q"], float)) for s in slips]
            LOG.info("payload probe: %s on %s, %d slipped grasps re-simulated lighter", hand, ref, len(grasps))
            try:
                probe = payload_probe(scene.spec, scene.object, grasps, protocol, kinematics=scene.kinematics)
            except (RuntimeError, ValueError) as error:  # the summary is written without it, never lost
                LOG.warning("payload probe of %s on %s failed: %s", hand, ref, error)
        entry = {"inputs": inputs, "result": asdict(probe)} if probe is not None else None
    return zero_yield_reason(scene.spec, scene.kinematics, scene.object, stats, protocol, probe, fit), entry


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


if __name__ == "__main__":
    sys.exit(main())
