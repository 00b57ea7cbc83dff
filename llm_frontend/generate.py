"""Grasps from an instruction: the trained front end proposes, Drake refines and verifies.

    python -m llm_frontend.generate --model runs/graspllm-tiny/model --object mug \\
        --instruction "use the Allegro hand to grasp the mug by its handle with thumb and index finger" \\
        --refine --out grasps.jsonl

The instruction is parsed for the hand, the part and per-finger contacts (`instruction`); the
model samples ``--num`` answers (8 by default) with the hand token and that hand's bin tokens
under constrained decoding (always a complete grasp), which the codec turns into wrist poses in
the object frame (metres, wxyz) and joint angles. ``--refine`` is best-of-N: each proposal is
projected to the nearest penetration-free, force-closure grasp that keeps the instructed
contacts (`graspopt.refine`) and simulated (`llm_frontend.best_of_n`): by default lazily, the
raw proposals ranked by a cheap distance score, then refined and verified one at a time until
one passes the lift, the next proposals worked on ahead by ``--workers`` processes (2 by
default; ``--order refine_all``: refine all, then verify in rank order). If none
of them verified, ``--fallback retrieval`` (the default) refines and verifies the training
grasps retrieved for the request (`llm_frontend.retrieval`: the nearest training objects by
point-cloud shape, their grasp for the hand, part and fingers, aligned to this cloud); a
delivered one says it is retrieved. The verified grasp comes first, and the command says
plainly when none verified. ``--verify`` verifies proposals as they are, best first.
"""

from __future__ import annotations

import argparse
import logging
import os
import sys
import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Sequence

import numpy as np

from graspopt.cli import check_output_path, non_negative_float, positive_float, positive_int, run_main
from llm_frontend.best_of_n import (ORDERS, BestOfNConfig, BestOfNError, FallbackUnavailable, best_of_n_with_fallback,
                                    delivered_summary, format_starts, parse_starts, round_seed)

LOG = logging.getLogger("llm_frontend.generate")
ROOT = Path(__file__).resolve().parents[1]
SHIPPED_MODEL = ROOT / "models" / "graspllm" / "tiny-centre-mini"
SHIPPED_DATASET = ROOT / "data" / "multigraspset_mini"  # Multi-GraspSet-mini, the shipped model's training data
FALLBACKS = ("retrieval", "synthesis", "none")
DEFAULT_FALLBACK_NUM = 2  # retrieved training grasps tried when none of the proposals verified
SYNTHESIS_FALLBACK_ATTEMPTS = 8  # seeded Drake synthesis attempts on the object when none verified
DEFAULT_NUM = 8  # proposals per request by default: best-of-N with --refine
DEFAULT_TEMPERATURE = 0.8  # sampling temperature when several proposals are drawn
# torch threads for decoding: the shipped model is small, and two threads on this shared 2-core
# machine made decoding 8 samples 3-35x slower than one (1.4-15 s against 0.3-0.4 s, load ~5).
DEFAULT_THREADS = 1
# processes refining and verifying proposals at once with --refine (proposals still taken in rank
# order, delivered sooner when the first proposals fail; `BestOfNConfig.workers`)
DEFAULT_WORKERS = min(2, os.cpu_count() or 1)


@dataclass(frozen=True)
class GenerateRequest:
    """One request. ``hand`` None: the hand the instruction names, else the model's choice among
    the hands it knows. ``num`` samples: greedy when ``temperature`` is 0 (then num must be 1)."""

    instruction: str
    hand: str | None = None
    num: int = 1
    temperature: float = 0.0
    seed: int = 0
    max_text_tokens: int = 24


class GenerateError(ValueError):
    """A request that cannot be served; the message says what to change."""


def _check_request(request: GenerateRequest) -> None:
    if not request.instruction or not request.instruction.strip():
        raise GenerateError("the instruction is empty; say which object, hand and (optionally) part to grasp")
    if request.num < 1:
        raise GenerateError(f"--num must be at least 1, got {request.num}")
    if not (np.isfinite(request.temperature) and request.temperature >= 0):
        raise GenerateError(f"--temperature must be >= 0, got {request.temperature}")
    if request.num > 1 and request.temperature == 0:
        raise GenerateError("several samples need --temperature > 0 (greedy decoding gives one answer)")


def check_hand_flag(bundle, hand: str | None) -> None:
    """Refuse a ``--hand`` the model was not trained for (with the right spelling when only the
    case differs: "Panda"), before the instruction is read against it."""
    if hand and hand not in bundle.hands:
        meant = next((h for h in bundle.hands if h == hand.strip().lower()), None)
        raise GenerateError(f"--hand {hand}: " + (f"did you mean {meant}? " if meant else "")
                            + f"the model was not trained for hand '{hand}'; it knows {', '.join(bundle.hands)}")


def choose_hand(bundle, request: GenerateRequest, named: str | None) -> list[str]:
    """The hands the answer may use: the requested one, the instruction's, or any the model knows."""
    hand = request.hand or named
    check_hand_flag(bundle, request.hand)
    if request.hand and named and request.hand != named:
        raise GenerateError(f"--hand {request.hand} contradicts the instruction, which names the {named} hand")
    if hand is None:
        if not bundle.ids.uses_hand:
            raise GenerateError("this model's answers carry no hand token (an ablation model): name the hand, "
                                "with --hand or in the instruction")
        return list(bundle.hands)
    if hand not in bundle.hands:
        raise GenerateError(f"the model was not trained for hand '{hand}'; it knows {', '.join(bundle.hands)}")
    return [hand]


def propose(bundle, cloud, request: GenerateRequest, object_ref, parsed=None) -> list:
    """Decode ``request.num`` grasp proposals on ``cloud`` as `GraspRecord`s (object frame O).

    Args:
        bundle: a loaded `llm_frontend.bundle.Bundle`.
        cloud: the object's `pointcloud.ObjectCloud`.
        object_ref: the `graspopt.record.ObjectRef` the records name.
        parsed: the `instruction.ParsedInstruction` (its contacts become the records' contacts).
    """
    import torch

    from graspopt import hands
    from graspopt.record import placed_contacts
    from llm_frontend import tokenizer as tok

    _check_request(request)
    excluded = set(parsed.excluded_parts) if parsed else set()
    targeted = {parsed.part, *parsed.contacts.values()} if parsed else set()
    if excluded & targeted:  # the parser never gives this; refuse rather than target an excluded part
        raise GenerateError(f"the instruction both targets and excludes {', '.join(sorted(excluded & targeted))}")
    allowed_hands = choose_hand(bundle, request, parsed.hand if parsed else None)
    prompt = tok.encode_prompt(request.instruction, bundle.tokenizer, bundle.ids, cloud.radius_m)
    constraint = tok.grasp_constraint(bundle.tokenizer, bundle.ids, bundle.codec, allowed_hands,
                                      request.max_text_tokens)
    longest = max(bundle.codec.num_values(h) for h in allowed_hands)
    generator = torch.Generator().manual_seed(int(request.seed))
    started = time.perf_counter()
    samples = bundle.model.generate_samples(
        torch.tensor([prompt]), torch.from_numpy(cloud.normalised[None]),
        max_new_tokens=request.max_text_tokens + longest + 2, eos_token_id=bundle.ids.eos, allowed=constraint,
        temperature=request.temperature, generator=generator, num_samples=request.num)
    seconds = (time.perf_counter() - started) / len(samples)
    records = []
    for index, generated in enumerate(samples):
        hand, bins = tok.parse_answer(generated, bundle.ids, bundle.codec,
                                      allowed_hands[0] if len(allowed_hands) == 1 else None)
        spec = hands.load_hand_spec(hand)
        target = parsed.target(spec.fingers) if parsed else None
        record = bundle.codec.decode(  # the wrist position comes back in the cloud's source frame
            hand, bins, spec, object_ref, cloud.frame, contacts=placed_contacts(target.contacts) if target else {},
            source="llm_frontend", instruction=request.instruction, instruction_target=target,
            record_id=f"llm-{hand}-{request.seed}-{index:02d}",
            provenance={"seed": request.seed, "sample": index,
                        "temperature": request.temperature, "bins": bins.tolist(),
                        "answer": bundle.tokenizer.decode(generated, skip_special_tokens=False),
                        "model": bundle.info.get("path", ""), "decode_s": seconds})
        records.append(record)
    return records


def post_process(records: Sequence, refine: bool, verify: bool, protocol: str = "lift",
                 progress: bool = False, refine_config=None, hand_dirs: Sequence[str] = ()) -> list[dict]:
    """Records as JSON dicts, refined (and verified) or verified as they are, in input order.

    Refinement runs in this process on the records themselves (`graspopt.refine.refine_record`);
    a proposal whose refinement failed comes back with ``metrics.refine.success = false`` and is
    not verified in place of a refined grasp.
    """
    from tqdm import tqdm

    from graspopt.record import RecordError, record_to_dict
    from graspopt.refine import RefineConfig, refine_record
    from graspopt.verify import verify_one
    from graspopt.workbench import get_workbench

    out = []
    for index, record in enumerate(tqdm(records, desc="refine" if refine else "verify", disable=not progress)):
        if refine:
            try:
                bench = get_workbench(record.hand, record.object, None, tuple(hand_dirs))
                refined = refine_record(record, bench, refine_config or RefineConfig(), protocol if verify else None)
            except (RecordError, ValueError, FileNotFoundError) as error:
                raise GenerateError(f"grasp {index}: {error}") from error
            out.append(record_to_dict(refined))
            continue
        data = record_to_dict(record)
        if verify:
            _, result, error = verify_one((index, data, protocol, tuple(hand_dirs)))
            if result is None:
                raise GenerateError(f"grasp {index}: {error}")
            data = result
        out.append(data)
    return out


def fallback_dataset(bundle, explicit: Path | None = None) -> Path | None:
    """The Multi-GraspSet folder whose training grasps back the proposals up: ``explicit``, else
    the bundle's own training dataset when that folder exists (as written, or under the project
    root), else the shipped Multi-GraspSet-mini if present; None when there is none."""
    if explicit is not None:
        return explicit
    trained_on = dict(bundle.info.get("train_config") or {}).get("dataset")
    for folder in ([Path(trained_on), ROOT / trained_on] if trained_on else []) + [SHIPPED_DATASET]:
        if (folder / "grasps").is_dir():
            return folder
    return None


def retrieval_fallback(index, cloud, hand: str, parsed, object_ref, num: int = DEFAULT_FALLBACK_NUM, seed: int = 0):
    """The fallback of ``generate --refine``: a callable giving up to ``num`` training grasps for
    ``hand`` retrieved for the request and aligned to ``cloud`` (`retrieval.instructed_proposals`),
    or raising `FallbackUnavailable` with the reason.

    Args:
        index: a `retrieval.RetrievalIndex`, or a callable building one (called only when needed).
        parsed: the request's `instruction.ParsedInstruction` (its targets go on the records).
    """
    def offer():
        from graspopt.dataset import DatasetError
        from llm_frontend.retrieval import RetrievalError, instructed_proposals

        try:
            built = index() if callable(index) else index
            return instructed_proposals(built, cloud, hand, parsed, object_ref, num=num, seed=seed)
        except (RetrievalError, DatasetError, FileNotFoundError) as error:
            raise FallbackUnavailable(f"retrieval: {error}") from None

    return offer


def synthesis_fallback(hand: str, object_arg: str, parsed, seed: int = 0,
                       attempts: int = SYNTHESIS_FALLBACK_ATTEMPTS):
    """The other fallback of ``generate --refine``: a callable running ``attempts`` seeded attempts
    of the Drake grasp program (`graspopt.attempt.run_batch`) of ``hand`` on the object itself
    (``object_arg``: a library id or category, a mesh file or an exported folder), asked for the
    instructed finger contacts, else for the instructed part; it returns the grasps that passed the
    lift, with the request's targets on them, for best-of-N to refine and verify again (parts kept
    off and idle fingers are enforced there). Slower than retrieval (tens of seconds for the
    dexterous hands) but needs no dataset and no training object like this one."""
    def offer():
        from graspopt import hands
        from graspopt.attempt import BatchTask, run_batch
        from graspopt.hands import HandError
        from graspopt.objects import ObjectError
        from graspopt.record import ANY_PART, placed_contacts, record_from_dict
        from graspopt.synthesize import SynthesisConfig

        contacts = {finger: part for finger, part in parsed.contacts.items() if part != ANY_PART} if parsed else {}
        part = None if contacts or parsed is None else parsed.part
        config = SynthesisConfig(attempts_per_batch=attempts, max_batches=1, part=part, contacts=contacts or None)
        try:
            grasps = run_batch(BatchTask(hand, str(object_arg), 0, seed, config))["grasps"]
        except (ObjectError, HandError) as error:
            raise FallbackUnavailable(f"synthesis: {error}") from None
        target = parsed.target(hands.load_hand_spec(hand).fingers) if parsed is not None else None
        return [record_from_dict(data).with_updates(
                    instruction_target=target, contacts=placed_contacts(target.contacts) if target else {},
                    record_id=f"synthesis-{hand}-{seed}-{index:02d}") for index, data in enumerate(grasps)]

    return offer


def describe_result(data: dict, protocol: str = "lift") -> str:
    """One printed line per returned grasp: its id, hand, wrist position and what best-of-N did
    with it (`llm_frontend.best_of_n` outcomes), or its refinement and verification (with the
    reason a verification failed: "lift: fail (slipped during lift (1.6 cm, 33 deg))")."""
    metrics = data.get("metrics", {})
    passed = metrics.get("verification", {}).get("passed")
    refine = metrics.get("refine", {})
    head = f"{data['id']}: hand {data['hand']}, position_m {np.round(data['X_OH']['position_m'], 3).tolist()}"
    if refine and not refine.get("success"):
        return head + f", refinement failed ({refine.get('reason')}); not verified"
    outcome = metrics.get("best_of_n", {}).get("outcome")
    if outcome is not None and passed is None:
        return head + f", {outcome}"
    reason = metrics.get("verification", {}).get("reason")
    verdict = "pass" if passed else f"fail ({reason})" if reason else "fail"
    return head + (", refined" if refine else "") + (f", {protocol}: {verdict}" if passed is not None else "")


def best_first(results: Sequence[dict]) -> list[dict]:
    """Results ordered best first: lift passed, then refined, then least penetration (stable)."""
    def key(data: dict):
        metrics = data.get("metrics", {})
        return (not metrics.get("verification", {}).get("passed", False),
                not metrics.get("refine", {}).get("success", False),
                metrics.get("penetration_cm", float("inf")))

    return sorted(results, key=key)


def load_bundle_quietly(model):
    """`llm_frontend.bundle.load_bundle` without transformers' own "Loading weights" bar (its
    process-wide switch is restored after)."""
    from transformers.utils import logging as transformers_logging

    from llm_frontend.bundle import load_bundle

    was_enabled = transformers_logging.is_progress_bar_enabled()
    transformers_logging.disable_progress_bar()
    try:
        return load_bundle(model)
    finally:
        if was_enabled:
            transformers_logging.enable_progress_bar()


def _error_hint(error: Exception, args) -> str:
    """What generate's own flags can do about an error raised below it: import a mesh file first to
    repair it (generate reads a mesh with --scale only), or answer an unread instruction anyway."""
    from graspopt.objects import ObjectError, import_first_hint
    from llm_frontend.instruction import UnreadInstruction

    if isinstance(error, ObjectError) and args.object and Path(args.object).is_file():
        return " " + import_first_hint(args.object, "generate reads a mesh file as it is, scaled by --scale")
    if isinstance(error, UnreadInstruction):
        return " (or pass --allow-unrecognised to answer it anyway)"
    return ""


def load_target(object_arg: str | None, points_arg: str | None, scale: float | None):
    """(ObjectInstance or None, the cloud's points in its own frame (metres) or None, ObjectRef, part
    names, category) of the CLI's object; read and checked before the model loads, so a wrong
    path or a bad cloud is reported at once."""
    from graspopt.objects import load_object, reference_json
    from graspopt.record import ObjectRef
    from llm_frontend.pointcloud import check_points, read_points

    if object_arg is None and points_arg is None:
        raise GenerateError("say what to grasp: --object (library id, category or mesh file) or --points FILE")
    if points_arg is not None:
        points = read_points(points_arg)
        check_points(points, what=points_arg, scale=scale)
        return None, points, ObjectRef(path=str(Path(points_arg).resolve()), scale=scale or 1.0), (), None
    if scale is not None and not Path(object_arg).is_file():
        what = "an exported object folder" if Path(object_arg).is_dir() else "a library object"
        raise GenerateError(f"--scale applies to a mesh file or a point cloud; {object_arg} is {what}, already in "
                            "metres: drop --scale (or re-import the mesh with python -m graspopt.objects --import "
                            "FILE --scale S --out DIR)")
    obj = load_object(object_arg, scale=scale)
    ref = ObjectRef.from_json(reference_json(obj, object_arg))  # absolute path, content hash, import options
    return obj, None, ref, tuple(obj.part_names), obj.category


def target_cloud(obj, points, num_points: int, seed: int, scale: float | None, what: str | None):
    """The model's input cloud (`llm_frontend.pointcloud.ObjectCloud`) of `load_target`'s object:
    ``num_points`` seeded samples of the mesh, or of the user's points (``what``: their file)."""
    from llm_frontend.pointcloud import cloud_from_object, cloud_from_points

    if points is not None:
        return cloud_from_points(points, num_points, seed, scale, what=what)
    return cloud_from_object(obj, num_points, seed)


def write_view(path: Path, obj, results: Sequence[dict]) -> Path:
    """The framed MeshCat page (`graspopt.viz.records_html`) of the results' first hand, best first."""
    from graspopt import viz
    from graspopt.record import atomic_write_text, record_from_dict

    records = [record_from_dict(data) for data in results]
    chosen = [r for r in records if r.hand == records[0].hand]
    return atomic_write_text(path, viz.records_html(chosen[0].hand, obj, chosen))


def command_line_fallback(args, bundle, cloud, hand: str, parsed, object_ref):
    """The fallback ``--fallback`` asks for (None for none): retrieval from `fallback_dataset`'s
    train split, its index built only if no proposal verified, or synthesis on the object."""
    if args.fallback == "none":
        return None
    if args.fallback == "synthesis":
        if args.scale is not None:
            from graspopt.objects import import_first_hint

            def unscaled():
                raise FallbackUnavailable("synthesis reads the mesh file without --scale " + import_first_hint(
                    args.object, "on the file as it is, the object would have the wrong size"))
            return unscaled
        return synthesis_fallback(hand, args.object, parsed, args.seed)
    dataset = fallback_dataset(bundle, args.fallback_dataset)
    if dataset is None:
        def unavailable():
            raise FallbackUnavailable("no dataset to retrieve from (the model's training dataset is not here); "
                                      "pass --fallback-dataset DIR")
        return unavailable

    def index():
        from llm_frontend.retrieval import cached_index

        LOG.info("loading (or building once) the retrieval index of %s", dataset)
        return cached_index(dataset, split="train")

    return retrieval_fallback(index, cloud, hand, parsed, object_ref, args.fallback_num, args.seed)


MAX_GENERATE_BYTES = 4 * 2**30  # refuse one decoding batch estimated above this (bytes)


def generation_memory_bytes(model_dir: Path, instruction: str, num: int, max_text_tokens: int = 24) -> int | None:
    """Estimated peak bytes of decoding ``num`` samples in one batch, from the bundle's JSON files
    only (no weights are loaded); None when they cannot be read (`load_bundle` then says why).

    float32 throughout: per sample the KV cache (2 x layers x kv heads x head dim x sequence), the
    prompt embeddings and one layer's prefill activations, and the next-token logits. The sequence
    is the point tokens + about 3 tokens per instruction word + 16 template tokens, then at most
    ``max_text_tokens`` free text, a hand token, the longest hand's bins and eos.
    """
    import json

    try:
        lm = json.loads((model_dir / "model" / "lm" / "config.json").read_text())
        groups = int(json.loads((model_dir / "model" / "graspllm.json").read_text())["encoder"]["num_groups"])
        bins = max(len(b["names"]) for b in json.loads((model_dir / "codec.json").read_text())["bounds"])
        layers, hidden, vocabulary = int(lm["num_hidden_layers"]), int(lm["hidden_size"]), int(lm["vocab_size"])
        heads = int(lm.get("num_key_value_heads") or lm["num_attention_heads"])
        head_dim = int(lm.get("head_dim") or hidden // int(lm["num_attention_heads"]))
        intermediate = int(lm.get("intermediate_size", 4 * hidden))
    except (OSError, ValueError, KeyError, TypeError, ZeroDivisionError):
        return None
    prompt = groups + 3 * len(instruction.split()) + 16
    sequence = prompt + max_text_tokens + 1 + bins + 1
    per_sample = 4 * (2 * layers * heads * head_dim * sequence + prompt * (hidden * 4 + intermediate * 3)
                      + 3 * vocabulary)
    return per_sample * num


def check_memory(model_dir: Path, request: GenerateRequest, limit: int = MAX_GENERATE_BYTES) -> None:
    """Refuse (GenerateError) a request whose `generation_memory_bytes` estimate exceeds ``limit``."""
    num = request.num
    estimate = generation_memory_bytes(model_dir, request.instruction, num, request.max_text_tokens)
    if estimate is not None and estimate > limit:
        per_run = max(1, limit * num // estimate)
        raise GenerateError(f"--num {num} needs about {estimate / 1e9:,.1f} GB to decode in one batch (estimate for "
                            f"{model_dir.name}; limit {limit / 1e9:.1f} GB): ask for at most {per_run} per run")


@run_main
def main(argv: list[str] | None = None) -> int:
    from graspopt.protocols import protocol_names

    parser = argparse.ArgumentParser(
        prog="python -m llm_frontend.generate", description=__doc__.split("\n\n")[0],
        epilog=__doc__.split("\n\n")[1], formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--model", type=Path, default=SHIPPED_MODEL,
                        help="a trained bundle folder (llm_frontend.train's out/model); default: the shipped "
                             "models/graspllm/tiny-centre-mini")
    parser.add_argument("--instruction", required=True, help="what to do, in English")
    parser.add_argument("--object", help="library id (mug-s0-188d427e), category (mug) or mesh file (.obj/.stl/.ply)")
    parser.add_argument("--points", help="a point cloud file (.npy/.xyz/.txt/.pcd/.ply) instead of --object; "
                                         "no --refine/--verify (they need a mesh)")
    parser.add_argument("--scale", type=positive_float, help="multiply the mesh or cloud by this to get metres (e.g. 0.001)")
    parser.add_argument("--hand", help="force this hand (default: the one the instruction names, else the model's choice)")
    parser.add_argument("--num", type=positive_int,
                        help=f"number of proposals (default {DEFAULT_NUM}, or 1 with --temperature 0); with --refine "
                             "the best verified one comes first (best-of-N)")
    parser.add_argument("--temperature", type=non_negative_float, help="sampling temperature (default 0 for one, 0.8 for several)")
    parser.add_argument("--seed", type=int, default=0, help="seeds the point sampling and the decoding")
    parser.add_argument("--refine", action="store_true", help="project each proposal with the Drake post-solver and verify it")
    parser.add_argument("--verify", action="store_true", help="verify proposals (without --refine: as they are)")
    parser.add_argument("--protocol", default="lift", choices=protocol_names(), help="verification protocol")
    parser.add_argument("--order", default="lazy", choices=ORDERS,
                        help="best-of-N with --refine: lazy (default: rank the raw proposals by a cheap distance "
                             "score, refine and verify one at a time, stop at the first verified) or refine_all "
                             "(refine every proposal, then verify in rank order); both verify the same requests")
    search_starts = (BestOfNConfig.search_part_starts, BestOfNConfig.search_antipodal_starts)
    parser.add_argument("--search-starts", type=parse_starts, default=search_starts,
                        metavar="PxA", help="with --refine and the lazy order: when no proposal verifies with its own "
                                            "starts, the search pass tries P surface and A antipodal starts on each "
                                            "instructed part (default "
                                            f"{format_starts(search_starts)})")
    parser.add_argument("--rounds", type=positive_int, default=BestOfNConfig.rounds,
                        help="with --refine: decoding rounds at most; when none of a round's --num proposals verifies, "
                             "--num more are decoded with another seed and tried the same way (default "
                             f"{BestOfNConfig.rounds}; more rounds cost time only when the earlier ones found nothing)")
    parser.add_argument("--workers", type=positive_int, default=DEFAULT_WORKERS,
                        help=f"with --refine and the lazy order: processes refining and verifying the next proposals "
                             f"while one is simulated (default {DEFAULT_WORKERS}, min(2, cores); forked, Linux only). "
                             "Proposals are still taken in rank order, so the grasp returned is the one --workers 1 "
                             "finds (up to SNOPT's run-to-run variation), sooner when the first proposals fail")
    parser.add_argument("--fallback", default="retrieval", choices=FALLBACKS,
                        help="with --refine, when none of the proposals verified: retrieval (default: refine and "
                             "verify training grasps retrieved for the request from --fallback-dataset; a delivered "
                             "one is marked as retrieved), synthesis (run "
                             f"{SYNTHESIS_FALLBACK_ATTEMPTS} attempts of the Drake grasp program on the object for the "
                             "instructed part or fingers, then refine and verify what held; slower, no dataset "
                             "needed) or none")
    parser.add_argument("--fallback-dataset", type=Path,
                        help="the Multi-GraspSet folder to retrieve from (default: the model's training dataset, "
                             "else the shipped data/multigraspset_mini)")
    parser.add_argument("--fallback-num", type=positive_int, default=DEFAULT_FALLBACK_NUM,
                        help=f"retrieved grasps to try (default {DEFAULT_FALLBACK_NUM})")
    parser.add_argument("--allow-unrecognised", action="store_true",
                        help="answer an instruction of which the parser understands nothing but the hand (e.g. not "
                             "in English); the model still reads the raw text")
    parser.add_argument("--out", type=Path, help="write the grasps as JSONL here (default: print a table only)")
    parser.add_argument("--html", type=Path, help="also write a framed MeshCat view of the grasps (needs --object)")
    parser.add_argument("--threads", type=positive_int, default=DEFAULT_THREADS,
                        help=f"torch threads for decoding (default {DEFAULT_THREADS}; more only help a large model "
                             "on idle cores)")
    parser.add_argument("--quiet", action="store_true")
    args = parser.parse_args(argv)
    if args.out is not None:
        check_output_path(args.out, "file")
    if args.html is not None:
        check_output_path(args.html, "file", flag="--html")
    if args.fallback_dataset is not None and not (args.fallback_dataset / "grasps").is_dir():
        print(f"error: --fallback-dataset {args.fallback_dataset} is not a Multi-GraspSet folder (no grasps/ in it); "
              "pass a dataset built by python -m graspopt.dataset, or --fallback none", file=sys.stderr)
        return 2
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    from graspopt import evaluate, hands
    from graspopt.objects import ObjectError
    from graspopt.record import write_records
    from llm_frontend.bundle import BundleError, load_bundle
    from llm_frontend.instruction import InstructionError, parse_instruction
    from llm_frontend.pointcloud import CloudError
    from llm_frontend.tokenizer import TokenizerError

    num = args.num if args.num is not None else (1 if args.temperature == 0 else DEFAULT_NUM)
    temperature = args.temperature if args.temperature is not None else (DEFAULT_TEMPERATURE if num > 1 else 0.0)
    request = GenerateRequest(args.instruction, args.hand, num, temperature, args.seed)
    try:
        _check_request(request)
        check_memory(args.model, request)
        if args.points and args.object:
            raise GenerateError("give the object either as a mesh or library id (--object) or as a cloud (--points), "
                                "not both")
        if args.points and args.html:
            raise GenerateError("--html needs the object's mesh: pass --object MESH instead of --points")
        if args.points and (args.refine or args.verify):
            raise GenerateError("--refine and --verify need the object's mesh: pass --object MESH instead of --points")
        import torch

        torch.set_num_threads(args.threads)
        obj, points, ref, part_names, category = load_target(args.object, args.points, args.scale)
        bundle = load_bundle_quietly(args.model) if args.quiet else load_bundle(args.model)
        bundle.info["path"] = str(args.model)
        cloud = target_cloud(obj, points, bundle.num_points, args.seed, args.scale, args.points)
        check_hand_flag(bundle, args.hand)
        specs = {h: hands.load_hand_spec(h) for h in bundle.hands}
        parsed = parse_instruction(args.instruction, hands=specs, part_names=part_names, category=category,
                                   explicit_hand=args.hand, allow_unrecognised=args.allow_unrecognised)
        for note in parsed.notes:
            print(f"warning: {note}", file=sys.stderr)
        if not args.quiet:
            print(f"instruction read as: {parsed.summary()}")
        if parsed.part and parsed.part not in part_names:
            raise GenerateError(f"the instruction names part '{parsed.part}', which this object does not have; "
                                f"its parts: {', '.join(part_names)}")
        started = time.perf_counter()
        records = propose(bundle, cloud, request, ref, parsed)
        decode_s = time.perf_counter() - started
        config = BestOfNConfig(order=args.order, protocol=args.protocol, workers=args.workers, rounds=args.rounds,
                               search_part_starts=args.search_starts[0], search_antipodal_starts=args.search_starts[1])
        best = None
        if args.refine:
            fallback = command_line_fallback(args, bundle, cloud, records[0].hand, parsed, ref)

            def more(round_: int) -> list:
                return propose(bundle, cloud, replace(request, seed=round_seed(request.seed, round_)), ref, parsed)

            best = best_of_n_with_fallback(records, fallback, config, progress=not args.quiet, more=more)
        results = best.results if best else best_first(post_process(records, False, args.verify, args.protocol,
                                                                    not args.quiet))
    except (GenerateError, BestOfNError, BundleError, CloudError, ObjectError, InstructionError, TokenizerError) as error:
        print(f"error: {error}{_error_hint(error, args)}", file=sys.stderr)
        return 2
    if args.out:
        write_records(args.out, results)
    for data in results:  # refinement keeps off excluded parts; an unrefined proposal may not: say so
        touched = sorted({c.get("part") for c in data.get("contact_details", [])} & set(parsed.excluded_parts))
        if touched:
            print(f"warning: {data['id']} touches the excluded {', '.join(touched)}", file=sys.stderr)
    if args.html:
        write_view(args.html, obj, results)
    for data in results:
        print(describe_result(data, args.protocol))
    if best is not None:
        print(delivered_summary(best, len(records), args.protocol, decode_s))
    elif args.verify:
        print(evaluate.format_table(evaluate.summarize(results)))
        verified = sum(1 for data in results if data.get("metrics", {}).get("verification", {}).get("passed"))
        print(f"{verified} of {len(results)} proposals verified"
              + ("" if verified else ": none verified; try a larger --num or another instruction"))
    if args.out:
        print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
