"""The methods the front-end table compares, each a function of one request, and the one
scoring of what each delivers.

A request is a single-round conversation of a dataset split (an instruction for one hand on
one object, written from a dataset grasp, the reference). A method delivers at most one grasp
(a JSON record in the object frame O, metres, wxyz) or nothing; `score_delivery` scores every
method's delivery with the same code (`llm_frontend.evaluate.grasp_score`: CD to the reference,
two-sided penetration, lift, part, fingers, intent; plus other protocols where asked). A method
that delivers nothing fails every test and has no CD or Pen.

Methods (`METHODS`):
* ``gt``: the reference grasp itself;
* ``retrieval``: the nearest training object's grasp for the hand, part and fingers
  (`llm_frontend.retrieval`), with the request's instructed targets, refined;
* ``synthesis``: a semantics-free Drake synthesis grasp on the object (no instruction), drawn
  per request from a small per-(hand, object) build cached on disk: the feasibility ceiling,
  its part accuracy the chance level;
* ``lm_raw`` / ``lm_refined``: the model's greedy answer as decoded / refined (a failed
  refinement delivers nothing);
* ``lm_best``: best-of-N (`llm_frontend.best_of_n.best_of_n`, in ``best_of_n_order``), the same
  call ``generate --refine --fallback none`` makes: the model's own best (its refinement
  success: at least one of the proposals tried refined);
* ``lm_best_fallback``: what ``generate --refine`` delivers by default: ``lm_best``, then, when
  none verified, the retrieval fallback's grasps refined and verified (it shares ``lm_best``'s
  proposals and first stage when both rows run);
* ``split_raw`` / ``split_best``: the same with one model per hand (``split_models``);
* ``lm_raw@partial`` / ``lm_best@partial``: from a single-view partial cloud.
"""

from __future__ import annotations

import functools
import json
import time
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np

SYNTHESIS_SEED_OFFSET = 1000  # the dataset was synthesized with the run's seed: use others
PARTIAL = "@partial"


class Unavailable(RuntimeError):
    """A method that cannot run in this checkout (a module or model it needs is missing)."""


@dataclass(frozen=True)
class ComparisonConfig:
    """What the comparison runs with.

    Attributes:
        model: the bundle folder of the LM (the "mix" model, all hands).
        dataset: the Multi-GraspSet folder; split: the split the requests come from.
        seed: seeds the request sampling, the clouds, decoding and the synthesis draws.
        num_samples / temperature: best-of-N's proposals and their sampling temperature.
        synthesis_grasps / synthesis_attempts / synthesis_batches: the per-(hand, object) budget
            of the semantics-free synthesis (grasps wanted, attempts per batch, batches at most).
        cache_dir: where synthesis builds are kept across runs.
        extra_protocols: (method, protocol) pairs also verified beyond ``lift``.
        split_models: (hand, bundle folder) pairs of the one-model-per-hand rows.
        best_of_n_order: `llm_frontend.best_of_n.BestOfNConfig.order` of the best-of-N rows
            ("lazy", generate's default, or "refine_all").
        best_of_n_search: their `BestOfNConfig.search_proposals`.
        best_of_n_starts: their (`BestOfNConfig.search_part_starts`, ``search_antipodal_starts``).
        best_of_n_rounds: their `BestOfNConfig.rounds`.
    """

    model: str
    dataset: str
    split: str = "test"
    seed: int = 0
    num_samples: int = 8
    temperature: float = 0.8
    synthesis_grasps: int = 4
    synthesis_attempts: int = 8
    synthesis_batches: int = 2
    cache_dir: str = "benchmarks/out/frontend/cache"
    extra_protocols: tuple[tuple[str, str], ...] = (("gt", "dexgraspbench"), ("lm_best", "dexgraspbench"))
    split_models: tuple[tuple[str, str], ...] = ()
    best_of_n_order: str = "lazy"
    best_of_n_search: int = 8
    best_of_n_starts: tuple[int, int] = (5, 6)
    best_of_n_rounds: int = 1

    def identity(self) -> dict[str, Any]:
        """What results depend on (a resumed run must match it); the model by its bundle.json."""
        def digest(folder: str) -> int:
            path = Path(folder) / "bundle.json"
            return zlib.crc32(path.read_bytes()) if path.is_file() else 0

        return {"model": self.model, "model_crc32": digest(self.model), "dataset": self.dataset, "split": self.split,
                "seed": self.seed, "num_samples": self.num_samples, "temperature": self.temperature,
                "synthesis": [self.synthesis_grasps, self.synthesis_attempts, self.synthesis_batches],
                "split_models": {hand: [folder, digest(folder)] for hand, folder in self.split_models},
                "best_of_n_order": self.best_of_n_order, "best_of_n_search": self.best_of_n_search,
                "best_of_n_starts": list(self.best_of_n_starts),
                **({"best_of_n_rounds": self.best_of_n_rounds} if self.best_of_n_rounds != 1 else {})}  # 1: as before rounds


@dataclass(frozen=True)
class Request:
    """One single-round request: ``reference`` is the id of the dataset grasp behind it;
    ``seed`` (from the run's seed and the conversation id) seeds its decoding and draws."""

    conversation: str
    hand: str
    level: str
    object_id: str
    instruction: str
    reference: str
    heldout_phrasing: bool
    seed: int


@dataclass
class Delivery:
    """What a method hands over: ``grasp`` (JSON record) or None; ``refine_success`` where the
    method refines (None otherwise); ``time_s`` its wall time; ``info`` for the log."""

    grasp: dict | None
    refine_success: bool | None
    time_s: float
    info: dict = field(default_factory=dict)


def sample_requests(dataset: str | Path, split: str, per_cell: int, seed: int,
                    hands: Sequence[str] | None = None) -> list[Request]:
    """Up to ``per_cell`` single-round requests per (hand, level) of the split, seeded
    (`llm_frontend.evaluate.sample_rows`)."""
    from graspopt.dataset import load_conversations
    from llm_frontend.evaluate import sample_rows

    rows = sample_rows(load_conversations(dataset, split=split), per_cell, seed, hands)
    return [Request(row["id"], row["hand"], row["level"], row["object_id"], row["conversations"][0]["value"],
                    row["grasp_ids"][0], bool(row["heldout_phrasing"]), seed ^ zlib.crc32(row["id"].encode()))
            for row in rows]


class Context:
    """The per-process state of a comparison: bundles, the reference records, clouds, parsed
    instructions, the retrieval index, and the greedy proposal shared by ``lm_raw`` and
    ``lm_refined``. Built once per process (`get_context`)."""

    def __init__(self, config: ComparisonConfig):
        from graspopt import hands
        from graspopt.dataset import load_records

        self.config = config
        self.references = {r.record_id: r for r in load_records(config.dataset, split=config.split)}
        self.specs = {name: hands.load_hand_spec(name) for name in hands.list_hands()}
        self._bundles: dict[str, Any] = {}
        self._memo: dict[tuple, Any] = {}  # per request: parsed instruction, clouds, greedy proposals
        self._kept: dict[tuple, Any] = {}  # for the whole run: the retrieval index, synthesis grasps

    def bundle(self, folder: str):
        if folder not in self._bundles:
            from llm_frontend.bundle import load_bundle

            self._bundles[folder] = load_bundle(folder)
            self._bundles[folder].info["path"] = folder
        return self._bundles[folder]

    def memo(self, key: tuple, make: Callable[[], Any]) -> Any:
        """``make()``, computed once while this request's entries are kept."""
        if key not in self._memo:
            if len(self._memo) > 64:  # requests come one after another: keep only recent entries
                self._memo.clear()
            self._memo[key] = make()
        return self._memo[key]

    def kept(self, key: tuple, make: Callable[[], Any]) -> Any:
        """``make()``, computed once per process."""
        if key not in self._kept:
            self._kept[key] = make()
        return self._kept[key]

    def bench(self, request: Request):
        from graspopt.workbench import get_workbench

        return get_workbench(request.hand, request.object_id)

    def parsed(self, request: Request):
        from llm_frontend.instruction import parse_instruction

        obj = self.bench(request).object
        return self.memo(("parsed", request.conversation), lambda: parse_instruction(
            request.instruction, hands=self.specs, part_names=obj.part_names, category=obj.category))

    def targets(self, request: Request) -> tuple[str | None, dict[str, str]]:
        """(part, finger -> part contacts) the request is scored on: the part on mid and high
        levels only, as `llm_frontend.evaluate` scores it."""
        parsed = self.parsed(request)
        return (parsed.part if request.level != "low" else None), dict(parsed.contacts)

    def cloud(self, request: Request, num_points: int, partial: bool = False):
        """The object's full cloud (seeded by the run) or a single-view partial one (seeded by the request)."""
        from llm_frontend import pointcloud

        obj = self.bench(request).object
        if not partial:
            return self.memo(("cloud", obj.object_id, num_points),
                             lambda: pointcloud.cloud_from_object(obj, num_points, self.config.seed))
        make = getattr(pointcloud, "partial_view_cloud", None)
        if make is None:
            raise Unavailable("llm_frontend.pointcloud.partial_view_cloud is missing")
        return self.memo(("partial", request.conversation, num_points), lambda: make(obj, num_points, request.seed))

    def retrieval_index(self):
        try:
            from llm_frontend import retrieval
        except ImportError as error:
            raise Unavailable("llm_frontend.retrieval is missing") from error
        return retrieval, self.kept(("retrieval-index",), lambda: retrieval.build_index(
            self.config.dataset, split="train", seed=self.config.seed))


@functools.lru_cache(maxsize=2)
def get_context(config: ComparisonConfig) -> Context:
    """This process's `Context` of ``config`` (one per worker process)."""
    return Context(config)


# --- methods ----------------------------------------------------------------------------------
def _without_verification(data: dict) -> dict:
    """A stored record as a fresh delivery: its verification is from another run, so it is redone."""
    metrics = {k: v for k, v in data.get("metrics", {}).items() if k not in ("verification", "verification_unrefined")}
    return {**data, "metrics": metrics}


def ground_truth(ctx: Context, request: Request) -> Delivery:
    from graspopt.record import record_to_dict

    return Delivery(_without_verification(record_to_dict(ctx.references[request.reference])), None, 0.0)


def _refined(record, time_s: float, info: dict | None = None) -> Delivery:
    """Refine and verify (lift) one record as generate does; nothing is delivered on failure."""
    from llm_frontend.generate import post_process

    started = time.perf_counter()
    (data,) = post_process([record], refine=True, verify=True)
    success = bool(data["metrics"]["refine"]["success"])
    return Delivery(data if success else None, success, time_s + time.perf_counter() - started,
                    {**(info or {}), **({} if success else {"refine_reason": data["metrics"]["refine"]["reason"]})})


def retrieval_refine(ctx: Context, request: Request) -> Delivery:
    from graspopt.record import ObjectRef

    retrieval, index = ctx.retrieval_index()
    parsed = ctx.parsed(request)
    started = time.perf_counter()
    try:
        found = retrieval.instructed_proposals(index, ctx.cloud(request, index.num_points), request.hand, parsed,
                                               ObjectRef(id=request.object_id), num=1, seed=request.seed)
    except retrieval.RetrievalError as error:  # e.g. no training grasp of the hand: nothing delivered
        found, reason = [], str(error)
    else:
        reason = "nothing retrieved"
    if not found:
        return Delivery(None, False, time.perf_counter() - started, {"reason": reason})
    return _refined(found[0], time.perf_counter() - started, {"retrieved": found[0].record_id})


def synthesis_grasps(config: ComparisonConfig, hand: str, object_id: str) -> tuple[list[dict], float]:
    """The semantics-free synthesis grasps of (hand, object) and the build's wall seconds, built
    into ``config.cache_dir`` on first use (resumable: `graspopt.synthesize.synthesize`).

    The seed is offset (`SYNTHESIS_SEED_OFFSET`) so these are not the dataset's own grasps."""
    from graspopt.synthesize import SynthesisConfig, synthesize

    out = Path(config.cache_dir) / "synthesis" / hand / object_id
    if not (out / "summary.json").is_file():
        synthesize([hand], [object_id], config.synthesis_grasps, config.seed + SYNTHESIS_SEED_OFFSET, out,
                   SynthesisConfig(attempts_per_batch=config.synthesis_attempts, max_batches=config.synthesis_batches),
                   progress=False)
    summary = json.loads((out / "summary.json").read_text())
    grasps = [json.loads(line) for line in (out / "grasps.jsonl").read_text().splitlines() if line.strip()]
    return grasps, float(sum(row.get("wall_s", 0.0) for row in summary["rows"]))


def synthesis(ctx: Context, request: Request) -> Delivery:
    grasps, build_s = ctx.kept(("synthesis", request.hand, request.object_id),
                               lambda: synthesis_grasps(ctx.config, request.hand, request.object_id))
    info = {"build_s": build_s, "available": len(grasps)}
    if not grasps:
        return Delivery(None, None, build_s, info)
    pick = int(np.random.default_rng(request.seed).integers(len(grasps)))
    return Delivery(_without_verification(grasps[pick]), None, build_s, {**info, "pick": pick})


def _lm_request(request: Request, num: int = 1, temperature: float = 0.0, seed: int | None = None):
    """The request as ``generate`` takes it; ``seed`` None: the request's own."""
    from llm_frontend.generate import GenerateRequest

    return GenerateRequest(request.instruction, hand=request.hand, num=num, temperature=temperature,
                           seed=request.seed if seed is None else seed)


def _greedy(ctx: Context, request: Request, folder: str, partial: bool):
    """(greedy proposal, decode seconds), shared by the raw and refined rows."""
    from graspopt.record import ObjectRef
    from llm_frontend.generate import propose

    def make():
        bundle = ctx.bundle(folder)
        cloud = ctx.cloud(request, bundle.num_points, partial)
        started = time.perf_counter()
        (record,) = propose(bundle, cloud, _lm_request(request), ObjectRef(id=request.object_id), ctx.parsed(request))
        return record, time.perf_counter() - started

    return ctx.memo(("greedy", request.conversation, folder, partial), make)


def lm_raw(ctx: Context, request: Request, folder: str | None = None, partial: bool = False) -> Delivery:
    from graspopt.record import record_to_dict

    record, decode_s = _greedy(ctx, request, folder or ctx.config.model, partial)
    return Delivery(record_to_dict(record), None, decode_s, {"bins": record.provenance["bins"]})


def lm_refined(ctx: Context, request: Request, folder: str | None = None, partial: bool = False) -> Delivery:
    record, decode_s = _greedy(ctx, request, folder or ctx.config.model, partial)
    return _refined(record, decode_s)


def sampled_proposals(ctx: Context, request: Request, folder: str | None = None, partial: bool = False,
                      round_: int = 0):
    """(the request's ``num_samples`` decoded proposals at the config's temperature, decode
    seconds): what best-of-N starts from, as ``generate`` samples them (seeded by the request;
    round r > 0 of `llm_frontend.best_of_n.best_of_rounds` decodes with its `round_seed`, on
    the same cloud)."""
    from graspopt.record import ObjectRef
    from llm_frontend.best_of_n import round_seed
    from llm_frontend.generate import propose

    bundle = ctx.bundle(folder or ctx.config.model)
    cloud = ctx.cloud(request, bundle.num_points, partial)
    started = time.perf_counter()
    lm_request = _lm_request(request, ctx.config.num_samples, ctx.config.temperature, round_seed(request.seed, round_))
    records = propose(bundle, cloud, lm_request, ObjectRef(id=request.object_id), ctx.parsed(request))
    return records, time.perf_counter() - started


def later_rounds(ctx: Context, request: Request, folder: str | None = None, partial: bool = False):
    """``more(r)`` for `llm_frontend.best_of_n.best_of_rounds`: round r's proposals
    (`sampled_proposals`), as ``generate --rounds`` decodes them."""
    return lambda round_: sampled_proposals(ctx, request, folder, partial, round_)[0]


def _best(ctx: Context, request: Request, folder: str, partial: bool):
    """(best-of-N over the model's proposals, in up to the config's rounds, seconds), shared by
    ``lm_best`` and ``lm_best_fallback``; the seconds include decoding every round."""
    from llm_frontend.best_of_n import best_of_rounds

    def make():
        records, decode_s = sampled_proposals(ctx, request, folder, partial)
        started = time.perf_counter()
        best = best_of_rounds(records, later_rounds(ctx, request, folder, partial), _best_of_n_config(ctx))
        return best, decode_s + time.perf_counter() - started

    return ctx.memo(("best", request.conversation, folder, partial), make)


def _best_of_n_config(ctx: Context):
    from llm_frontend.best_of_n import BestOfNConfig

    part, antipodal = ctx.config.best_of_n_starts
    return BestOfNConfig(order=ctx.config.best_of_n_order, search_proposals=ctx.config.best_of_n_search,
                         search_part_starts=part, search_antipodal_starts=antipodal, rounds=ctx.config.best_of_n_rounds)


def _best_info(best) -> dict:
    return {"refined": best.refined, "verifications": best.verifications, "tried": best.tried,
            "order": best.order, "rank_s": best.rank_s, "refine_s": best.refine_s, "verify_s": best.verify_s}


def lm_best(ctx: Context, request: Request, folder: str | None = None, partial: bool = False) -> Delivery:
    """Best-of-N as ``generate --refine --fallback none`` runs it (`llm_frontend.best_of_n.best_of_n`
    with the config's order, lift); the time counts decoding, ranking, refining and verifying."""
    best, seconds = _best(ctx, request, folder or ctx.config.model, partial)
    return Delivery(best.results[0] if best.verified else None, best.refined > 0, seconds, _best_info(best))


def lm_best_fallback(ctx: Context, request: Request) -> Delivery:
    """What ``generate --refine`` delivers by default: best-of-N, then, if none verified, the
    retrieval fallback (`llm_frontend.generate.retrieval_fallback`, its default number of
    retrieved grasps) through `llm_frontend.best_of_n.after_fallback`. The time adds the fallback's."""
    from llm_frontend.best_of_n import after_fallback

    best, seconds = _best(ctx, request, ctx.config.model, False)
    started = time.perf_counter()
    delivered = after_fallback(best, retrieval_offer(ctx, request), _best_of_n_config(ctx))
    second = delivered.fallback
    info = {**_best_info(best), "fallback_tried": second.tried if second else 0,
            "fallback_verified": bool(second and second.verified), "fallback_note": delivered.fallback_note}
    refined = best.refined > 0 or bool(second and second.refined > 0)
    return Delivery(delivered.results[0] if delivered.verified else None, refined,
                    seconds + time.perf_counter() - started, info)


def retrieval_offer(ctx: Context, request: Request):
    """``generate --refine``'s fallback for the request (`llm_frontend.generate.retrieval_fallback`:
    its default number of training grasps retrieved for the hand, part and fingers, aligned to
    the request's cloud), on this context's retrieval index."""
    from graspopt.record import ObjectRef
    from llm_frontend.generate import DEFAULT_FALLBACK_NUM, retrieval_fallback

    _, index = ctx.retrieval_index()
    return retrieval_fallback(index, ctx.cloud(request, index.num_points), request.hand, ctx.parsed(request),
                              ObjectRef(id=request.object_id), DEFAULT_FALLBACK_NUM, request.seed)


def _split(method):
    def run(ctx: Context, request: Request) -> Delivery:
        folder = dict(ctx.config.split_models).get(request.hand)
        if folder is None:
            raise Unavailable(f"no per-hand model for {request.hand} (pass --split-model {request.hand}=DIR)")
        return method(ctx, request, folder)

    return run


METHODS: dict[str, Callable[[Context, Request], Delivery]] = {
    "gt": ground_truth,
    "retrieval": retrieval_refine,
    "synthesis": synthesis,
    "lm_raw": lm_raw,
    "lm_refined": lm_refined,
    "lm_best": lm_best,
    "lm_best_fallback": lm_best_fallback,
    "split_raw": _split(lm_raw),
    "split_best": _split(lm_best),
    "lm_raw" + PARTIAL: functools.partial(lm_raw, partial=True),
    "lm_best" + PARTIAL: functools.partial(lm_best, partial=True),
}


# --- scoring ----------------------------------------------------------------------------------
def _verified(data: dict, protocol: str) -> dict:
    """The record verified under ``protocol``: its own verification when this run made it under
    that protocol, else a fresh one (`graspopt.verify.verify_one`, which also re-measures)."""
    from graspopt.verify import verify_one

    if data.get("metrics", {}).get("verification", {}).get("protocol") == protocol:
        return data
    _, result, error = verify_one((0, data, protocol, ()))
    if result is None:
        raise RuntimeError(f"{data.get('id')}: verification under {protocol} failed to run: {error}")
    return result


def score_delivery(ctx: Context, request: Request, delivery: Delivery, protocols: Sequence[str] = ()) -> dict:
    """The request's scores of one delivery (see `llm_frontend.evaluate`): ``suc`` is the lift,
    ``suc_<protocol>`` each of ``protocols``; nothing delivered fails them all."""
    from llm_frontend.evaluate import failed_refinement_score, grasp_score

    part, contacts = ctx.targets(request)
    if delivery.grasp is None:
        score = failed_refinement_score(part, contacts)
        score.update({f"suc_{p}": False for p in protocols})
    else:
        data = _verified(delivery.grasp, "lift")
        score = grasp_score(data, ctx.references[request.reference], part, contacts)
        for protocol in protocols:
            score[f"suc_{protocol}"] = bool(_verified(delivery.grasp, protocol)["metrics"]["verification"]["passed"])
    score["refine_success"] = delivery.refine_success
    return score


def run_request(config: ComparisonConfig, request: Request, methods: Sequence[str]) -> list[dict]:
    """One result per method: the request's fields, ``row``, ``score``, ``time_s`` (the method),
    ``score_s`` (scoring), ``info``; or ``unavailable`` (the reason) and no score."""
    ctx = get_context(config)
    extra = {}
    for method, protocol in config.extra_protocols:
        extra.setdefault(method, []).append(protocol)
    out = []
    for method in methods:
        base = {"row": method, "conversation": request.conversation, "hand": request.hand, "level": request.level,
                "object_id": request.object_id, "heldout_phrasing": request.heldout_phrasing}
        try:
            delivery = METHODS[method](ctx, request)
        except Unavailable as reason:
            out.append({**base, "unavailable": str(reason)})
            continue
        started = time.perf_counter()
        score = score_delivery(ctx, request, delivery, extra.get(method, ()))
        out.append({**base, "score": score, "time_s": delivery.time_s, "score_s": time.perf_counter() - started,
                    "delivered": delivery.grasp is not None, "info": delivery.info})
    return out
