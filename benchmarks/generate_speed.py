"""Seconds per verified grasp of ``generate --refine``'s best-of-N, in several ways of running it.

    python benchmarks/generate_speed.py --per-cell 3 --variants lazy:1,lazy:2,refine_all:1

A variant is ORDER:WORKERS[:PxA[:R]] (`llm_frontend.best_of_n.BestOfNConfig` order, workers and,
if given, the search pass's part x antipodal starts and the decoding rounds; without them the
defaults). Requests
are single-round conversations of a split, sampled per hand x level as the front-end table
samples them (`llm_frontend.comparison.sample_requests`), run one at a time. For each request
the N proposals are decoded once and every variant runs on the very same proposals, the order
of the variants rotating per request, after the request's workbench and verifier are built
(their one-off build is timed apart: a fresh ``generate`` process pays it once). The time of a
variant is decoding + best-of-N's wall time, as ``generate`` prints it. The deliveries are
scored by the table's scoring (`llm_frontend.comparison.score_delivery`), so the
intent-success of the variants is comparable; the agreement line says how often each variant
delivered what the first did.

With ``--out`` each request's results are appended as it finishes, after a first line naming
the run (model, dataset, split, seed, N, variants, fallback); a rerun with the same run and
``--out`` skips the requests already there and prints the tables over all of them (a file of
another run is refused). Results of a resumed run were timed at different times of the machine.

The machine is shared, and the same requests have run 1.9x slower an hour apart. So before each
request the run also times a **reference workload** (`reference_workload`: one fixed dataset
grasp, moved 1 cm, refined and lift-verified, the two steps best-of-N repeats; one thread) and
reports the seconds per verified grasp also as a multiple of it ("reference units"). Two runs'
seconds are comparable when their reference medians are; their reference units are comparable
when the machine slowed both alike.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from common import add_request_arguments  # noqa: E402

from graspopt.cli import UserError, positive_int, run_main  # noqa: E402
from llm_frontend.best_of_n import BestOfNConfig, format_starts  # noqa: E402

DEFAULT_VARIANTS = "lazy:1,lazy:2"


def parse_variants(text: str) -> list[tuple]:
    """"lazy:1,lazy:2:1x2,lazy:2:5x6:3" -> [("lazy", 1, None, 1), ("lazy", 2, (1, 2), 1),
    ("lazy", 2, (5, 6), 3)]: (order, workers, search starts or None for the default, rounds); a
    bare ORDER means one worker."""
    from llm_frontend.best_of_n import ORDERS, parse_search

    variants = []
    for item in filter(None, (part.strip() for part in text.split(","))):
        order, workers, search = (item.split(":", 2) + ["", ""])[:3]
        if order not in ORDERS or not (workers or "1").isdigit() or int(workers or "1") < 1:
            raise argparse.ArgumentTypeError(f"variant {item!r}: want ORDER:WORKERS[:PxA[:R]], ORDER one of "
                                             f"{', '.join(ORDERS)}")
        starts, rounds = parse_search(search) if search else (None, 1)
        variants.append((order, int(workers or "1"), starts, rounds))
    if len(set(variants)) != len(variants) or not variants:
        raise argparse.ArgumentTypeError(f"variants {text!r}: want distinct ORDER:WORKERS[:PxA[:R]] items")
    return variants


def variant_name(order: str, workers: int, starts: tuple[int, int] | None = None, rounds: int = 1) -> str:
    from llm_frontend.best_of_n import format_search

    return f"{order}:{workers}" + (f":{format_search(starts, rounds)}" if starts else "")


def warm_up(request) -> float:
    """Build the request's workbench (`llm_frontend.best_of_n.warm_up`: scene, programs,
    analyzer, lift simulation), as best-of-N's first pass and its search need it; seconds."""
    from graspopt.refine import RefineConfig
    from llm_frontend.best_of_n import quick_config, search_config
    from llm_frontend.best_of_n import warm_up as build

    started = time.perf_counter()
    build(request.hand, request.object_id, [quick_config(RefineConfig()), search_config(RefineConfig())], "lift")
    return time.perf_counter() - started


REFERENCE_HAND = "allegro"
REFERENCE_SHIFT_M = (0.01, 0.0, 0.0)


def reference_record(dataset):
    """The reference workload's grasp: the first ``REFERENCE_HAND`` grasp of the dataset's train
    split (by record id), its wrist moved by ``REFERENCE_SHIFT_M`` (object frame, metres)."""
    from dataclasses import replace as replaced

    from graspopt.dataset import load_records

    records = sorted(load_records(dataset, hand=REFERENCE_HAND, split="train"), key=lambda r: r.record_id)
    if not records:
        raise UserError(f"{dataset}: no {REFERENCE_HAND} grasp in the train split for the reference workload")
    first = records[0]
    moved = np.asarray(first.position_m, float) + np.asarray(REFERENCE_SHIFT_M)
    return replaced(first, position_m=moved, metrics={}, record_id=first.record_id + "-reference")


def reference_workload(record) -> float:
    """Refine (`RefineConfig` defaults) and lift-verify ``record``: seconds. The same work every
    call (deterministic), so its time measures the machine, not the request."""
    from llm_frontend.best_of_n import refine_proposal, verify_refined

    started = time.perf_counter()
    verify_refined(refine_proposal(record), "lift")
    return time.perf_counter() - started


def run_request(ctx, request, index: int, variants: list[tuple], fallback: bool = False,
                reference: float | None = None) -> list[dict]:
    """One result per variant for ``request``: time, verified, score, proposals tried. With
    ``fallback``, a request none of whose proposals verified goes on to the retrieval fallback
    as ``generate --refine`` runs it by default (`llm_frontend.comparison.retrieval_offer`
    through `llm_frontend.best_of_n.after_fallback`; the retrieval index is built before the
    requests, as a ``generate`` process loads it from its disk cache); its time counts too."""
    from llm_frontend.best_of_n import after_fallback, best_of_rounds
    from llm_frontend.comparison import Delivery, later_rounds, retrieval_offer, sampled_proposals, score_delivery

    build_s = warm_up(request)
    records, decode_s = sampled_proposals(ctx, request)
    out = []
    rotation = index % len(variants)
    for order, workers, starts, rounds in variants[rotation:] + variants[:rotation]:
        best_config = BestOfNConfig(order=order, workers=workers, rounds=rounds)
        if starts:
            best_config = replace(best_config, search_part_starts=starts[0], search_antipodal_starts=starts[1])
        first = best_of_rounds(records, later_rounds(ctx, request), best_config)
        delivered = after_fallback(first, retrieval_offer(ctx, request) if fallback else None, best_config)
        seconds = decode_s + delivered.seconds
        grasp = delivered.results[0] if delivered.verified else None
        score = score_delivery(ctx, request, Delivery(grasp, first.refined > 0, seconds))
        out.append({"variant": variant_name(order, workers, starts, rounds), "conversation": request.conversation, "hand": request.hand,
                    "level": request.level, "time_s": seconds, "decode_s": decode_s, "build_s": build_s,
                    "verified": delivered.verified, "intent": bool(score["intent"]), "tried": first.tried,
                    "verifications": first.verifications, "delivered_id": grasp["id"] if grasp else None,
                    "fallback_ran": delivered.fallback is not None,
                    "by_fallback": bool(delivered.fallback and delivered.fallback.verified),
                    **({"reference_s": reference} if reference is not None else {})})
    return out


def bootstrap_interval(values, statistic, resamples: int = 1000, seed: int = 0) -> tuple[float, float]:
    """Seeded bootstrap 95 % interval of ``statistic`` over ``values`` (resampling requests)."""
    values = np.asarray(values, float)
    if len(values) == 0:
        return float("nan"), float("nan")
    rng = np.random.default_rng(seed)
    draws = [statistic(values[rng.integers(len(values), size=len(values))]) for _ in range(resamples)]
    return tuple(float(v) for v in np.percentile(draws, [2.5, 97.5]))


def _variant(result: dict) -> str:
    """A result's variant; files written before variants existed name only the order (one worker)."""
    return result.get("variant") or variant_name(result["order"], 1)


def table(results: list[dict]) -> str:
    """Markdown: per variant (in order of appearance), n, verified, intent-success (%), the
    median seconds per verified grasp, the same in reference units (each time over the reference
    workload's time before its request; "-" for results without one), mean seconds per request,
    total seconds / verified, mean proposals refined; rates and medians with seeded bootstrap
    95 % intervals over the requests."""
    lines = ["| variant (order:workers[:starts]) | n | verified | intent-success % | median s per verified grasp | "
             "median reference units per verified grasp | mean s / request | total s / verified | "
             "proposals refined / request |",
             "|---|---|---|---|---|---|---|---|---|"]
    for variant in dict.fromkeys(map(_variant, results)):
        rows = [r for r in results if _variant(r) == variant]
        times = [r["time_s"] for r in rows if r["verified"]]
        intent = [100.0 * r["intent"] for r in rows]
        median = f"{np.median(times):.2f} [%.2f, %.2f]" % bootstrap_interval(times, np.median) if times else "-"
        units = [r["time_s"] / r["reference_s"] for r in rows if r["verified"] and r.get("reference_s")]
        relative = f"{np.median(units):.2f} [%.2f, %.2f]" % bootstrap_interval(units, np.median) if units else "-"
        lines.append(f"| {variant} | {len(rows)} | {len(times)} | {np.mean(intent):.0f} "
                     "[%.0f, %.0f] | " % bootstrap_interval(intent, np.mean) + f"{median} | {relative} | "
                     f"{np.mean([r['time_s'] for r in rows]):.2f} | "
                     f"{sum(r['time_s'] for r in rows) / max(len(times), 1):.2f} | "
                     f"{np.mean([r['tried'] for r in rows]):.2f} |")
    return "\n".join(lines)


def reference_summary(results: list[dict]) -> str:
    """One line: the reference workload's seconds over the requests (median [min, max]), or that
    the results have none."""
    seconds = list({r["conversation"]: r["reference_s"] for r in results if r.get("reference_s")}.values())
    if not seconds:
        return "reference workload: not timed in these results"
    return (f"reference workload ({REFERENCE_HAND} grasp moved {REFERENCE_SHIFT_M[0] * 100:.0f} cm, refined and "
            f"lift-verified, before each request): median {np.median(seconds):.2f} s [min {min(seconds):.2f}, "
            f"max {max(seconds):.2f}] over {len(seconds)} requests")


def agreement(results: list[dict]) -> str:
    """Per variant after the first: how often it agrees with the first on whether a request
    verified and on the grasp delivered, and the paired time ratio to the first on the requests
    both verified (median, bootstrap interval)."""
    by: dict[str, dict[str, dict]] = {}
    for r in results:
        by.setdefault(r["conversation"], {})[_variant(r)] = r
    variants = list(dict.fromkeys(map(_variant, results)))
    lines = []
    for variant in variants[1:]:
        base = variants[0]
        pairs = [v for v in by.values() if base in v and variant in v]
        same_verdict = sum(v[base]["verified"] == v[variant]["verified"] for v in pairs)
        same_grasp = sum(v[base]["delivered_id"] == v[variant]["delivered_id"] for v in pairs)
        ratios = [v[variant]["time_s"] / v[base]["time_s"] for v in pairs if v[base]["verified"] and v[variant]["verified"]]
        paired = (f"; on the {len(ratios)} requests both verified {variant} takes a median {np.median(ratios):.2f} "
                  "[%.2f, %.2f] of %s's time" % (*bootstrap_interval(ratios, np.median), base)) if ratios else ""
        lines.append(f"{variant} against {base}: {same_verdict} of {len(pairs)} requests verified by both or by "
                     f"neither; the same grasp delivered for {same_grasp} of {len(pairs)}" + paired)
    return "\n".join(lines)


def run_identity(args) -> dict:
    """What makes two runs' results the same measurement (the ``--out`` file's first line)."""
    return {"model": str(args.model), "dataset": str(args.dataset), "split": args.split, "seed": args.seed,
            "per_cell": args.per_cell, "num": args.num, "fallback": bool(args.fallback),
            "variants": [variant_name(*variant) for variant in args.variants]}


def read_results(path: Path, identity: dict | None = None) -> list[dict]:
    """The per-request results of a ``--out`` file (its run line skipped, a torn line too:
    `frontend.read_lines`); with ``identity``, refuse a file of another run
    (`frontend.check_identity`). A missing file has none when resuming (``identity`` given)."""
    from frontend import check_identity, read_lines

    if identity is None and not path.is_file():
        raise UserError(f"--results {path}: no such file (write one with --out)")
    lines = read_lines(path)
    runs = [line["run"] for line in lines if "run" in line]
    if identity is not None and lines and not runs:
        raise UserError(f"{path} was written before runs were named and cannot be resumed; print it with "
                        "--results, or choose another --out")
    if identity is not None and runs:
        check_identity(runs[0], identity, path)
    return [line for line in lines if "run" not in line]


def append_results(path: Path, results: list[dict], identity: dict) -> None:
    """Append one request's results (`frontend.append_line`), after the run line, written first."""
    from frontend import append_line

    path.parent.mkdir(parents=True, exist_ok=True)
    if not path.is_file() or path.stat().st_size == 0:
        append_line(path, {"run": identity})
    for result in results:
        append_line(path, result)


@run_main
def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python benchmarks/generate_speed.py", description=__doc__.split("\n\n")[0],
                                     epilog=__doc__.split("\n\n", 1)[1], formatter_class=argparse.RawDescriptionHelpFormatter)
    add_request_arguments(parser)
    parser.add_argument("--num", type=positive_int, default=8, help="best-of-N proposals")
    parser.add_argument("--variants", type=parse_variants, default=parse_variants(DEFAULT_VARIANTS),
                        help=f"comma-separated ORDER:WORKERS[:PxA] to compare, the first the reference (default "
                             f"{DEFAULT_VARIANTS}; PxA: the search pass's starts, default "
                             f"{format_starts((BestOfNConfig.search_part_starts, BestOfNConfig.search_antipodal_starts))}"
                             "; R: decoding rounds, default 1)")
    parser.add_argument("--fallback", action="store_true",
                        help="as generate --refine by default: requests where no proposal verified go on to the "
                             "retrieval fallback (without it: generate --refine --fallback none)")
    parser.add_argument("--out", type=Path, help="also write the per-request results here (JSONL), as they finish; "
                                                 "a rerun with the same --out resumes")
    parser.add_argument("--results", type=Path, help="print the tables of a JSONL written by --out (no run)")
    args = parser.parse_args(argv)
    if args.results is not None:
        results = read_results(args.results)
        print(table(results) + "\n" + agreement(results) + "\n" + reference_summary(results))
        return 0
    identity = run_identity(args)
    results = read_results(args.out, identity) if args.out else []
    import torch

    from graspopt.provenance import git_commit
    from llm_frontend import comparison

    torch.set_num_threads(1)
    config = comparison.ComparisonConfig(str(args.model), str(args.dataset), args.split, args.seed, args.num)
    ctx = comparison.get_context(config)
    requests = comparison.sample_requests(args.dataset, args.split, args.per_cell, args.seed)
    if args.fallback:
        ctx.retrieval_index()  # built once, as generate loads it from its cache (retrieval.cached_index)
    reference = reference_record(args.dataset)
    reference_workload(reference)  # its workbench built once, untimed
    started = time.perf_counter()
    done = {r["conversation"] for r in results}
    for index, request in enumerate(requests):
        if request.conversation in done:
            continue
        reference_s = reference_workload(reference)
        new = run_request(ctx, request, index, args.variants, args.fallback, reference_s)
        results.extend(new)
        if args.out:
            append_results(args.out, new, identity)
        print(f"{index + 1}/{len(requests)} {request.conversation} (reference {reference_s:.2f} s): "
              + ", ".join(f"{r['variant']} {r['time_s']:.2f} s {'verified' if r['verified'] else 'none'}"
                          for r in new), file=sys.stderr, flush=True)
    resumed = len(done & {r.conversation for r in requests})
    load = os.getloadavg()
    print(f"# benchmarks/generate_speed.py at commit {git_commit()}: model {args.model}, {args.dataset} split "
          f"{args.split}, n = {len(requests)} requests (<= {args.per_cell} per hand x level), seed {args.seed}, "
          f"best-of-{args.num} at T {config.temperature}, search starts "
          f"{format_starts((BestOfNConfig.search_part_starts, BestOfNConfig.search_antipodal_starts))} "
          "unless a variant names them, "
          f"{'then the retrieval fallback (generate --refine)' if args.fallback else 'no fallback (--fallback none)'}; "
          f"{time.perf_counter() - started:.0f} s for {len(requests) - resumed} requests"
          + (f" ({resumed} resumed from {args.out})" if resumed else "") + f" on {os.cpu_count()} "
          f"cores, load {load[0]:.1f}/{load[1]:.1f}/{load[2]:.1f}")
    print(table(results))
    print(agreement(results))
    print(reference_summary(results))
    builds = [r["build_s"] for r in results if r["variant"] == variant_name(*args.variants[0])]
    print(f"one-off workbench + verifier build per (hand, object), not in the times above: median "
          f"{np.median(builds):.2f} s over the requests (0 when already built)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
