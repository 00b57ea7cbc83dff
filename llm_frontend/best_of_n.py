"""Best-of-N: from N decoded proposals to the one verified grasp a user receives.

``generate --refine`` and the comparison table's ``lm_best`` row both call `best_of_n`. What
counts as verified is the same in every order: a proposal whose refinement (`graspopt.refine`)
is accepted and whose refined grasp then passes the simulation (`graspopt.verify.verify_one`).
The order only decides how much work is done before the first such grasp is found:

* ``lazy`` (default): the raw proposals are ranked by a cheap geometric score
  (`proposal_gap_m`, one signed-distance query each), then refined and verified one at a time
  in that order, stopping at the first that passes; the rest are never touched. Refinement's
  costly search (starts on the instructed parts, restarts) runs in a second pass, for the
  ``search_proposals`` best-ranked proposals only, if the first pass verified nothing.
* ``refine_all`` (the former behaviour): every proposal is refined, the refined ones are ranked
  (`rank_key`) and verified in that order until one passes.

`best_of_n_with_fallback` backs the proposals up: if none verified, records from a fallback
source (``generate --refine``: training grasps retrieved for the request, `llm_frontend.retrieval`)
go through the same refinement and verification, and a verified one is returned, marked as such.

With ``search_proposals=0`` both orders verify a request iff the other does (when nothing
passes, both have refined every proposal and simulated every refined one); they may return
different verified grasps. With the two-pass default the lazy order searches fewer proposals,
so it can miss a grasp that refine_all would find.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace
from typing import Callable, Literal, Sequence

import numpy as np

ORDERS = ("lazy", "refine_all")
# What happened to each proposal (``metrics.best_of_n.outcome`` of its returned record).
VERIFIED = "verified"
FAILED_VERIFICATION = "refined, failed verification"
REFINE_FAILED = "refinement failed; not verified"
NOT_SIMULATED = "refined, not simulated (ranked after the verified grasp)"
NOT_TRIED = "not tried (an earlier one verified)"
DEFERRED = "refined, misses the instruction; not simulated (ranked after the verified grasp)"
NONE_VERIFIED = ("the grasps listed are not verified successes. Try a larger --num, another --seed or another "
                 "instruction")


class BestOfNError(ValueError):
    """A proposal that does not fit its hand or object, or a simulation that failed to run."""


class FallbackUnavailable(Exception):
    """Raised by a fallback that cannot offer grasps for this request; the message says why."""


@dataclass(frozen=True)
class BestOfNConfig:
    """How best-of-N spends its work; none of it changes what counts as verified.

    Attributes:
        order: "lazy" (rank raw proposals cheaply, then refine and verify each in turn, stop at
            the first verified) or "refine_all" (refine all, rank refined, verify in order).
        protocol: the verification protocol (`graspopt.protocols.protocol_names`).
        gap_radius_m: the cheap score's query radius (m); fingers farther than this from their
            target part count as this far.
        search_proposals: lazy only. With k > 0, the first pass refines each proposal with its
            own starts only (`quick_config`: no starts on the instructed parts, no restarts), and
            if none verified, a second pass refines the k best-ranked proposals again with only
            those searching starts (`search_config`). 0: one pass with the full refine config.
            Searching is what costs (several approaches and closes per start), so it runs only
            when the cheap pass verified nothing. Default 8: on the 210-request comparison, k = 8
            gave intent-success 66 % against 59 % for k = 3, at 2.70 s against 2.45 s median per
            verified grasp (docs/llm_frontend.md).
        workers: processes refining and verifying proposals at once (`graspopt.scheduler.map_ahead`;
            forked, Linux only, else 1; lazy order only). The lazy order then works on the
            next proposals in rank order while the first is simulated, and reads their outcomes
            in rank order, so it returns what one worker would given the same outcome per
            proposal. More workers cut the wall time when the first proposals fail and cost CPU
            time on the proposals worked on ahead of a verified one. (Outcomes are not bit for
            bit reproducible either way: SNOPT's projection can end differently when the same
            program is solved again later in a process; on 196 test requests 195 got the same
            grasp with 1 and 2 workers, docs/llm_frontend.md.)
        rounds: decoding rounds at most (`best_of_rounds`): when none of a round's N proposals
            verified, N more are decoded with another seed (`round_seed`) and tried the same
            way, up to ``rounds`` rounds in all; 1 (the default): one round. More rounds cost
            time only on requests the earlier rounds did not verify.
        search_part_starts / search_antipodal_starts: lazy only, the second pass's starts per
            instructed part (`graspopt.refine.RefineConfig.part_starts` / ``antipodal_starts``;
            None: the refine config's own, 1 and 2). The fallback's single pass keeps the refine
            config's. Default 5 and 6: chosen on 27 val mid/high requests (intent 67 % with the
            refine config's 1x2, 74 % with 3x4, 78 % with 5x6) and confirmed on 45 test mid/high
            requests (64 % -> 80 %, paired +16 [+7, +27]) at about 18 % more time per request;
            the second pass runs only when the first verified nothing (docs/llm_frontend.md).
    """

    order: Literal["lazy", "refine_all"] = "lazy"
    protocol: str = "lift"
    gap_radius_m: float = 0.2
    search_proposals: int = 8
    workers: int = 1
    search_part_starts: int | None = 5
    search_antipodal_starts: int | None = 6
    rounds: int = 1

    def __post_init__(self):
        if self.order not in ORDERS:
            raise ValueError(f"best-of-N order must be one of {', '.join(ORDERS)}, got {self.order!r}")
        if not self.gap_radius_m > 0:
            raise ValueError(f"gap_radius_m must be > 0, got {self.gap_radius_m}")
        if self.search_proposals < 0:
            raise ValueError(f"search_proposals must be >= 0, got {self.search_proposals}")
        if self.workers < 1:
            raise ValueError(f"workers must be >= 1, got {self.workers}")
        if self.rounds < 1:
            raise ValueError(f"rounds must be >= 1, got {self.rounds}")
        for name in ("search_part_starts", "search_antipodal_starts"):
            if getattr(self, name) is not None and getattr(self, name) < 0:
                raise ValueError(f"{name} must be >= 0 or None, got {getattr(self, name)}")


def quick_config(refine_config):
    """``refine_config`` with only the proposal's own starts (no part starts, no restarts)."""
    return replace(refine_config, part_starts=0, antipodal_starts=0, restarts=0)


def parse_starts(text: str) -> tuple[int, int]:
    """argparse ``type=``: "5x6" -> (5, 6), a second pass's (part starts, antipodal starts) per
    instructed part. Raises argparse.ArgumentTypeError saying what is wanted."""
    import argparse

    parts = text.strip().split("x")
    try:
        counts = tuple(int(n) for n in parts)
    except ValueError:
        counts = ()
    if len(counts) != 2 or min(counts) < 0:
        raise argparse.ArgumentTypeError(f"search starts {text!r}: want PxA, two integers >= 0 (e.g. 5x6: 5 surface and "
                         "6 antipodal starts per instructed part)")
    return counts


def format_starts(starts: tuple[int, int]) -> str:
    """(5, 6) -> "5x6", as `parse_starts` reads it."""
    return f"{starts[0]}x{starts[1]}"


def parse_search(text: str) -> tuple[tuple[int, int], int]:
    """argparse ``type=``: "5x6" -> ((5, 6), 1), "5x6:3" -> ((5, 6), 3): the search pass's starts
    (`parse_starts`) and the decoding rounds (`BestOfNConfig.rounds`), as benchmark variants
    name them."""
    import argparse

    starts, _, rounds = text.partition(":")
    if rounds and not (rounds.isdigit() and int(rounds) >= 1):
        raise argparse.ArgumentTypeError(f"search {text!r}: want PxA[:R], R an integer >= 1")
    return parse_starts(starts), int(rounds or "1")


def format_search(starts: tuple[int, int], rounds: int = 1) -> str:
    """((5, 6), 3) -> "5x6:3", ((5, 6), 1) -> "5x6", as `parse_search` reads it."""
    return format_starts(starts) + (f":{rounds}" if rounds > 1 else "")


def search_config(refine_config, part_starts: int | None = None, antipodal_starts: int | None = None):
    """``refine_config`` with only the searching starts (instructed parts, restarts), with
    ``part_starts`` / ``antipodal_starts`` per instructed part when given (None: the config's)."""
    counts = {"part_starts": part_starts, "antipodal_starts": antipodal_starts}
    return replace(refine_config, own_starts=False, **{k: v for k, v in counts.items() if v is not None})


@dataclass
class BestOfN:
    """What best-of-N delivers for one request.

    Attributes:
        results: JSON records of all N proposals, best first: the verified grasp (if any), then
            the others tried in the order tried (those that failed verification, then those whose
            refinement failed), then those never tried or never simulated. Each carries
            ``metrics.best_of_n = {"rank", "outcome"[, "gap_m"]}``; a proposal whose refinement
            failed is never verified.
        verified: whether ``results[0]`` passed verification (the grasp a user receives).
        refined: how many proposals were refined and accepted (lazy: of those tried).
        verifications: how many simulations ran before one passed (or all refined failed).
        tried: how many proposals were refined (N for refine_all).
        refine_s / verify_s / rank_s: time refining / verifying (summed over the proposals read,
            on whichever worker) / scoring the raw proposals, seconds.
        order: the `BestOfNConfig.order` used.
        wall_s: wall seconds from the call to its return (NaN: not measured, then
            rank_s + refine_s + verify_s stands for it); with one worker about that sum.
        workers: the `BestOfNConfig.workers` used.
        rounds: decoding rounds run (`best_of_rounds`; 1 for `best_of_n`).
    """

    results: list[dict]
    verified: bool
    refined: int
    verifications: int
    refine_s: float
    verify_s: float
    tried: int = 0
    rank_s: float = 0.0
    order: str = "refine_all"
    wall_s: float = float("nan")
    workers: int = 1
    rounds: int = 1

    @property
    def seconds(self) -> float:
        """Wall seconds ranking, refining and verifying (`wall_s`, else the sum of the stages)."""
        return self.wall_s if self.wall_s == self.wall_s else self.rank_s + self.refine_s + self.verify_s


def proposal_gap_m(record, bench, radius_m: float = 0.2) -> float:
    """The cheap pre-refinement score of one raw proposal (lower is better), metres.

    The mean, over the fingers refinement will try to place (`graspopt.refine.instructed_contacts`:
    the instructed finger -> part contacts, every finger on the instructed part, else every
    finger on any part), of the signed distance from the finger's nearest contact-candidate link
    to its target part (for a finger on any part: any part the instruction does not exclude),
    clipped to [0, ``radius_m``]: one batched signed-distance query on the
    workbench's scene at the proposal's pose (joints clipped to their limits, as refinement
    clips them). Penetration counts as touching (distance 0): on the validation split,
    penetrating proposals refine no less often than ones just off the surface.

    Args:
        record: a `graspopt.record.GraspRecord` (object frame O).
        bench: the `graspopt.workbench.Workbench` of its hand and object.
    """
    from graspopt.record import part_matches
    from graspopt.refine import instructed_contacts

    spec = bench.spec
    q = np.clip(spec.joint_vector(record.joints), spec.lower, spec.upper)
    wanted = instructed_contacts(record, spec)  # finger -> part, or None: every finger, any part
    excluded = set(_asked(record)[2])
    nearest = dict.fromkeys(wanted or spec.fingers, radius_m)
    candidates = {candidate.link for candidate in spec.contact_candidates}
    for link, part, distance_m in bench.query.link_part_distances(record.X_OH(), q, radius_m):
        finger = spec.finger_of_link(link)
        if link not in candidates or finger not in nearest or part in excluded \
                or (wanted and not part_matches(wanted[finger], part)):
            continue
        nearest[finger] = min(nearest[finger], max(distance_m, 0.0))
    return float(np.mean(list(nearest.values())))


def rank_key(data: dict, part: str | None, contacts: dict[str, str], excluded: Sequence[str] = ()) -> tuple:
    """Cheap ranking of a refined proposal (no simulation), for ``refine_all``: refinement
    accepted, then the instruction met (touches the instructed ``part``, makes the instructed
    finger -> part ``contacts`` and touches no ``excluded`` part, `evaluate.meets_instruction`),
    then least penetration."""
    from llm_frontend.evaluate import meets_instruction

    metrics = data.get("metrics", {})
    return (not metrics.get("refine", {}).get("success", False), not meets_instruction(data, part, contacts, excluded),
            metrics.get("penetration_cm", float("inf")))


def _bench(record, hand_dirs: Sequence[str]):
    from graspopt.workbench import get_workbench

    return get_workbench(record.hand, record.object, None, tuple(hand_dirs))


def refine_proposal(record, refine_config=None, hand_dirs: Sequence[str] = ()) -> dict:
    """One proposal refined (`graspopt.refine.refine_record`, not verified), as a JSON record."""
    from graspopt.record import RecordError, record_to_dict
    from graspopt.refine import RefineConfig, refine_record

    try:
        return record_to_dict(refine_record(record, _bench(record, hand_dirs), refine_config or RefineConfig()))
    except (RecordError, ValueError, FileNotFoundError) as error:
        raise BestOfNError(f"grasp {record.record_id}: {error}") from error


def verify_refined(data: dict, protocol: str, hand_dirs: Sequence[str] = ()) -> dict:
    """A refined JSON record verified under ``protocol`` (`graspopt.verify.verify_one`)."""
    from graspopt.verify import verify_one

    _, result, error = verify_one((0, data, protocol, tuple(hand_dirs)))
    if result is None:
        raise BestOfNError(f"grasp {data.get('id')}: verification failed to run: {error}")
    return result


def _marked(data: dict, rank: int, outcome: str, **extra) -> dict:
    return {**data, "metrics": {**data.get("metrics", {}), "best_of_n": {"rank": rank, "outcome": outcome, **extra}}}


def _passed(data: dict) -> bool:
    return bool(data.get("metrics", {}).get("verification", {}).get("passed", False))


def _refine_ok(data: dict) -> bool:
    return bool(data["metrics"]["refine"]["success"])


def lazy_best_of_n(records: Sequence, config: BestOfNConfig, refine_config=None, hand_dirs: Sequence[str] = (),
                   progress: bool = False, last_resort: bool = True) -> BestOfN:
    """Rank the raw proposals by `proposal_gap_m` (ties keep decoding order), then refine and
    verify each in that order and stop at the first verified grasp; in two passes when
    ``config.search_proposals`` > 0 (see `BestOfNConfig`). A refined grasp that misses the
    instruction (`rank_key`'s second criterion, by which refine_all ranks too) is set aside and
    simulated only once every pass has found nothing that meets it and passes (and only with
    ``last_resort``; else it stays set aside, as `best_of_rounds` leaves it before its last round).

    With ``config.workers`` > 1 the next proposals in rank order are refined and verified ahead,
    on forked workers (`graspopt.scheduler.map_ahead`), and their outcomes are read in rank
    order: given the same outcome per proposal, the grasp returned and every record are those of
    one worker, and only the wall time (`BestOfN.wall_s`) changes (see `BestOfNConfig.workers`)."""
    from contextlib import closing

    from graspopt.record import RecordError, record_to_dict
    from graspopt.refine import RefineConfig
    from graspopt.scheduler import map_ahead
    from tqdm import tqdm

    started = time.perf_counter()
    try:
        gaps = [proposal_gap_m(record, _bench(record, hand_dirs), config.gap_radius_m) for record in records]
    except (RecordError, ValueError, FileNotFoundError) as error:
        raise BestOfNError(f"a proposal does not fit its hand or object: {error}") from error
    order = sorted(range(len(records)), key=gaps.__getitem__)
    rank_of = {index: rank for rank, index in enumerate(order)}
    rank_s = time.perf_counter() - started
    full = refine_config or RefineConfig()
    passes = ([(order, full)] if config.search_proposals == 0 else
              [(order, quick_config(full)), (order[: config.search_proposals],
                search_config(full, config.search_part_starts, config.search_antipodal_starts))])
    if config.workers > 1:
        warm_up(records[0].hand, records[0].object, [pass_config for _, pass_config in passes], config.protocol,
                hand_dirs)
    timing = {"refine": 0.0, "verify": 0.0}
    tried: dict[int, dict] = {}  # proposal index -> its latest outcome
    deferred: dict[int, dict] = {}  # proposal index -> refined, accepted, but missing the instruction
    verified_index = None

    def attempt(job: tuple[int, int]) -> tuple[dict, bool, float, float]:
        """(pass number, proposal index) -> (the refined record, whether it is set aside: accepted
        but missing the instruction; else verified if accepted), seconds refining and verifying."""
        number, index = job
        begin = time.perf_counter()
        data = refine_proposal(records[index], passes[number][1], hand_dirs)
        refine_s = time.perf_counter() - begin
        set_aside = _refine_ok(data) and _instruction_key(data, records[index])[1]
        if not _refine_ok(data) or set_aside:
            return data, set_aside, refine_s, 0.0
        begin = time.perf_counter()
        return verify_refined(data, config.protocol, hand_dirs), False, refine_s, time.perf_counter() - begin

    def settle(index: int, data: dict, **extra) -> None:
        tried[index] = _marked(data, rank_of[index], _outcome(data), gap_m=gaps[index], **extra)

    with tqdm(total=sum(len(indices) for indices, _ in passes), desc="refine + verify", disable=not progress) as bar:
        for number, (indices, _) in enumerate(passes):
            jobs = [(number, index) for index in indices]
            with closing(map_ahead(attempt, jobs, config.workers)) as outcomes:
                for (_, index), (data, set_aside, refine_s, verify_s) in zip(jobs, outcomes):
                    bar.update(1)
                    timing["refine"] += refine_s
                    timing["verify"] += verify_s
                    extra = {} if len(passes) == 1 else {"pass": number + 1}
                    if number and not _refine_ok(data) and index in tried and _refine_ok(tried[index]):
                        continue  # the search found nothing; the first pass's refined grasp stays
                    if set_aside:
                        deferred[index] = data
                        tried[index] = _marked(data, rank_of[index], DEFERRED, gap_m=gaps[index], **extra)
                        continue
                    settle(index, data, **extra)
                    if _passed(data):
                        verified_index = index
                        break
            if verified_index is not None:
                break
    if verified_index is None and last_resort:  # the refined grasps that miss the instruction, best first
        last = sorted(deferred, key=lambda k: (_instruction_key(deferred[k], records[k]), rank_of[k]))

        def verify_deferred(index: int) -> tuple[dict, float]:
            begin = time.perf_counter()
            return verify_refined(deferred[index], config.protocol, hand_dirs), time.perf_counter() - begin

        with closing(map_ahead(verify_deferred, last, config.workers)) as outcomes:
            for index, (data, verify_s) in zip(last, outcomes):
                timing["verify"] += verify_s
                settle(index, data)
                if _passed(data):
                    verified_index = index
                    break
    untried = [_marked(record_to_dict(records[index]), rank, NOT_TRIED, gap_m=gaps[index])
               for rank, index in enumerate(order) if index not in tried]
    ranked = [tried[index] for index in order if index in tried and index != verified_index]
    first = [tried[verified_index]] if verified_index is not None else []
    simulated = [d for d in ranked if _refine_ok(d) and d["metrics"]["best_of_n"]["outcome"] != DEFERRED]
    set_aside = [d for d in ranked if d["metrics"]["best_of_n"]["outcome"] == DEFERRED]
    results = first + simulated + [d for d in ranked if not _refine_ok(d)] + untried + set_aside
    accepted = len(first) + len(simulated) + len(set_aside)
    verifications = len(first) + len(simulated)
    return BestOfN(results, bool(first), accepted, verifications, timing["refine"], timing["verify"], len(tried),
                   rank_s, "lazy", time.perf_counter() - started, config.workers)


def warm_up(hand: str, object_ref, refine_configs: Sequence, protocol: str, hand_dirs: Sequence[str] = ()) -> None:
    """Build what refining and verifying ``hand`` on the object (a library id, path or record
    `ObjectRef`) needs: the scene, the grasp programs of ``refine_configs``, the analyzer, the
    ``protocol``'s simulation, in this process's workbench (forked workers inherit it instead of
    each building its own)."""
    from graspopt.workbench import get_workbench

    bench = get_workbench(hand, object_ref, None, tuple(hand_dirs))
    for refine_config in refine_configs:
        bench.program_for(refine_config.program)
    _ = bench.analyzer, bench.surface, bench.verifier(protocol)


def _asked(record) -> tuple[str | None, dict[str, str], tuple[str, ...]]:
    """(part, finger -> part contacts, excluded parts) a proposal was asked for: its instruction
    target's (fingers on `graspopt.record.ANY_PART` included), else its own contacts (refinement
    may fill a record's contacts with its own, so the refined record cannot say) and none excluded."""
    target = record.instruction_target
    if target is None:
        return None, dict(record.contacts or {}), ()
    return target.part, dict(target.contacts), tuple(target.excluded_parts)


def _instruction_key(data: dict, record) -> tuple:
    """`rank_key` of a refined record against what its proposal was asked for."""
    return rank_key(data, *_asked(record))


def _outcome(data: dict) -> str:
    return (VERIFIED if _passed(data) else FAILED_VERIFICATION) if _refine_ok(data) else REFINE_FAILED


def refine_all_best_of_n(records: Sequence, config: BestOfNConfig, refine_config=None, hand_dirs: Sequence[str] = (),
                         progress: bool = False, last_resort: bool = True) -> BestOfN:
    """Refine every proposal, rank the refined ones (`rank_key`) and verify them in that order,
    stopping at the first that passes (the behaviour before the lazy order); in this process
    (``config.workers`` is for the lazy order). ``last_resort`` is the lazy order's; here grasps
    that miss the instruction are simulated after those that meet it either way."""
    from tqdm import tqdm

    started = time.perf_counter()
    refined = [refine_proposal(record, refine_config, hand_dirs)
               for record in tqdm(records, desc="refine", disable=not progress)]
    refine_s = time.perf_counter() - started
    keys = [_instruction_key(data, record) for data, record in zip(refined, records)]
    ranked = [refined[i] for i in sorted(range(len(refined)), key=keys.__getitem__)]
    accepted = [(rank, data) for rank, data in enumerate(ranked) if _refine_ok(data)]
    started = time.perf_counter()
    tried: list[dict] = []
    for rank, data in accepted:
        result = verify_refined(data, config.protocol, hand_dirs)
        tried.append(_marked(result, rank, VERIFIED if _passed(result) else FAILED_VERIFICATION))
        if _passed(result):
            break
    verify_s = time.perf_counter() - started
    verified = bool(tried) and _passed(tried[-1])
    first = tried[-1:] if verified else []
    rest = tried[:-1] if verified else tried
    results = (first + rest + [_marked(data, rank, NOT_SIMULATED) for rank, data in accepted[len(tried):]]
               + [_marked(data, rank, REFINE_FAILED) for rank, data in enumerate(ranked) if not _refine_ok(data)])
    return BestOfN(results, verified, len(accepted), len(tried), refine_s, verify_s, len(records), 0.0, "refine_all",
                   refine_s + verify_s)


def best_of_n(records: Sequence, config: BestOfNConfig = BestOfNConfig(), refine_config=None,
              hand_dirs: Sequence[str] = (), progress: bool = False, last_resort: bool = True) -> BestOfN:
    """Best-of-N over ``records`` (decoded proposals, `graspopt.record.GraspRecord`s in the
    object frame) in ``config.order``: what ``generate --refine`` gives (one round; see
    `best_of_rounds`). ``last_resort``: see `lazy_best_of_n`.

    Raises:
        BestOfNError: a proposal does not fit its hand or object, or a simulation failed to run.
    """
    if not records:
        raise BestOfNError("best-of-N needs at least one proposal")
    run = lazy_best_of_n if config.order == "lazy" else refine_all_best_of_n
    return run(records, config, refine_config, hand_dirs, progress, last_resort)


ROUND_SEED_STEP = 7919  # round r decodes with seed + r * this (a prime: rounds never share a seed nearby)


def round_seed(seed: int, round_: int) -> int:
    """The decoding seed of round ``round_`` (0: the request's own) of a request seeded ``seed``."""
    return int(seed) + ROUND_SEED_STEP * int(round_)


def best_of_rounds(records: Sequence, more: Callable[[int], Sequence] | None, config: BestOfNConfig = BestOfNConfig(),
                   refine_config=None, hand_dirs: Sequence[str] = (), progress: bool = False) -> BestOfN:
    """`best_of_n` over ``records`` (round 0); while none verified and fewer than
    ``config.rounds`` rounds ran, `best_of_n` again over ``more(r)``, the N proposals of round r
    (decoded with `round_seed`), r = 1, 2, ... A refined grasp that misses the instruction is
    simulated only in the last round allowed (`lazy_best_of_n`'s last resort), so a grasp off the
    instructed part never ends the rounds early; those of earlier rounds stay set aside (also
    when ``more`` offers no records, which ends the rounds).

    Returns one `BestOfN`: the last round's results first (its verified grasp, if any, leads),
    then the earlier rounds' records, each marked ``metrics.best_of_n.round``; counts and stage
    times summed over the rounds; ``wall_s`` from the call to the return, so it includes
    decoding the later rounds."""
    started = time.perf_counter()
    done: list[BestOfN] = []
    batch = records
    for round_ in range(config.rounds):
        if round_:
            batch = list(more(round_)) if more is not None else []
            if not batch:
                break
        final = round_ == config.rounds - 1 or more is None
        best = best_of_n(batch, config, refine_config, hand_dirs, progress, last_resort=final)
        for data in best.results:
            data["metrics"]["best_of_n"]["round"] = round_
        done.append(best)
        if best.verified:
            break
    last = done[-1]
    if len(done) == 1:
        return last
    return BestOfN([data for best in reversed(done) for data in best.results], last.verified,
                   sum(b.refined for b in done), sum(b.verifications for b in done), sum(b.refine_s for b in done),
                   sum(b.verify_s for b in done), sum(b.tried for b in done), sum(b.rank_s for b in done), last.order,
                   time.perf_counter() - started, last.workers, len(done))


@dataclass
class Delivered:
    """Best-of-N over the model's proposals and, when none verified, over a fallback's.

    Attributes:
        proposals: best-of-N over the language model's proposals.
        fallback: best-of-N over the fallback's proposals (e.g. retrieved training grasps), or
            None when it was not needed (a proposal verified), not given, or had nothing to offer.
        fallback_note: why no fallback ran although nothing verified ("" otherwise).
        offer_s: wall seconds the fallback took to offer its records (e.g. building the
            retrieval index and retrieving), before their refinement.
    """

    proposals: BestOfN
    fallback: BestOfN | None = None
    fallback_note: str = ""
    offer_s: float = 0.0

    @property
    def verified(self) -> bool:
        """Whether ``results[0]`` passed verification (the grasp a user receives)."""
        return self.proposals.verified or bool(self.fallback and self.fallback.verified)

    @property
    def results(self) -> list[dict]:
        """Every record, best first: the verified grasp (the model's, else the fallback's), then
        the model's proposals in `BestOfN.results` order, then the fallback's other records."""
        if self.fallback is None:
            return self.proposals.results
        if self.fallback.verified:
            return self.fallback.results[:1] + self.proposals.results + self.fallback.results[1:]
        return self.proposals.results + self.fallback.results

    @property
    def seconds(self) -> float:
        """Wall seconds ranking, refining and verifying, both stages, and the fallback's offer
        (decoding not included)."""
        return self.offer_s + sum(b.seconds for b in (self.proposals, self.fallback) if b is not None)


def best_of_n_with_fallback(records: Sequence, fallback: Callable[[], Sequence] | None,
                            config: BestOfNConfig = BestOfNConfig(), refine_config=None,
                            hand_dirs: Sequence[str] = (), progress: bool = False,
                            more: Callable[[int], Sequence] | None = None) -> Delivered:
    """`best_of_rounds` over ``records`` (and ``more``'s later rounds, up to ``config.rounds``);
    if none verified, `best_of_n` over ``fallback()``'s records.

    The fallback's records (e.g. `llm_frontend.retrieval.instructed_proposals`: training grasps
    aligned to the object, with the request's targets) go through the same refinement and
    verification, in one pass with the full refine config (``search_proposals`` 0: a fallback
    offers few records, each searched at once). What counts as verified is unchanged; each
    fallback record is marked ``metrics.best_of_n.fallback = true``.

    Args:
        fallback: called only when no proposal verified; returns records (possibly none), or
            raises `FallbackUnavailable` with the reason, which `Delivered.fallback_note` keeps.
    """
    first = best_of_rounds(records, more, config, refine_config, hand_dirs, progress)
    return after_fallback(first, fallback, config, refine_config, hand_dirs, progress)


def after_fallback(first: BestOfN, fallback: Callable[[], Sequence] | None, config: BestOfNConfig = BestOfNConfig(),
                   refine_config=None, hand_dirs: Sequence[str] = (), progress: bool = False) -> Delivered:
    """The second stage of `best_of_n_with_fallback`, given its first (``first``, best-of-N over
    the model's proposals)."""
    if first.verified or fallback is None:
        return Delivered(first)
    started = time.perf_counter()
    try:
        extra = list(fallback())
    except FallbackUnavailable as reason:
        return Delivered(first, None, str(reason), time.perf_counter() - started)
    offer_s = time.perf_counter() - started
    if not extra:
        return Delivered(first, None, "the fallback offered no grasp", offer_s)
    second = best_of_n(extra, replace(config, search_proposals=0, rounds=1), refine_config, hand_dirs, progress)
    for data in second.results:
        data["metrics"]["best_of_n"]["fallback"] = True
    return Delivered(first, second, "", offer_s)


def delivered_summary(delivered: Delivered, num: int, protocol: str, decode_s: float) -> str:
    """`best_of_n_summary` of the model's proposals, then what the fallback did when it ran."""
    lines = [best_of_n_summary(delivered.proposals, num, protocol, decode_s, final=delivered.fallback is None)]
    seconds = decode_s + delivered.seconds
    fallback = delivered.fallback
    if fallback is None:
        if delivered.fallback_note:
            lines.append(f"no fallback: {delivered.fallback_note}")
        return "\n".join(lines)
    head = (f"fallback: {fallback.tried} retrieved training grasp(s) refined and tried ({delivered.offer_s:.2f} s to "
            f"retrieve), {fallback.verifications} simulated under {protocol}")
    if not fallback.verified:
        lines.append(head + f": NONE VERIFIED ({seconds:.2f} s in all); {NONE_VERIFIED}")
    else:
        data = fallback.results[0]
        source = data.get("provenance", {}).get("retrieved_object")
        lines.append(head + f"; the first listed ({data['id']}, retrieved from {source or 'a training object'}) "
                     f"passed: {seconds:.2f} s in all for this verified grasp. It is a retrieved grasp, not the "
                     "model's proposal")
    return "\n".join(lines)


def best_of_n_summary(best: BestOfN, num: int, protocol: str, decode_s: float, final: bool = True) -> str:
    """What a user reads after ``generate --refine``: what was tried, refined and simulated, the
    time to the verified grasp (decoding included), or plainly that none verified (with
    ``final`` False, that a fallback follows)."""
    seconds = decode_s + best.seconds
    total = num * best.rounds
    rounds = f" in {best.rounds} rounds of {num}" if best.rounds > 1 else ""
    if best.order == "lazy":
        head = (f"best-of-{num} (lazy): {best.tried} of {total} proposals tried in rank order{rounds}, "
                f"{best.refined} refined, {best.verifications} simulated under {protocol}")
    else:
        head = (f"best-of-{num}: {best.refined} of {total} proposals refined{rounds}, {best.verifications} of them "
                f"simulated under {protocol} in rank order")
    if not best.verified and not final:
        return head + f": none verified ({seconds:.2f} s)"
    if not best.verified:
        return head + f": NONE VERIFIED ({seconds:.2f} s); {NONE_VERIFIED}"
    workers = (f"; refine and verify summed over {best.workers} workers, the ones worked on ahead not counted"
               if best.workers > 1 else "")
    return (head + f"; the first listed ({best.results[0]['id']}) passed: {seconds:.2f} s for this verified grasp "
            f"(decode {decode_s:.2f} s, rank {best.rank_s:.2f} s, refine {best.refine_s:.2f} s, "
            f"verify {best.verify_s:.2f} s{workers})")
