"""Seconds per verified grasp of ``generate --refine``'s best-of-N, lazy against refine_all.

    nice -n 10 python benchmarks/generate_speed.py --model models/graspllm/tiny-mini --per-cell 3

Requests are single-round conversations of a split, sampled per hand x level as the front-end
table samples them (`llm_frontend.comparison.sample_requests`). For each request the N proposals
are decoded once and both orders (`llm_frontend.best_of_n.BestOfNConfig.order`) run on the very
same proposals, in alternating order per request, after the request's workbench and verifier
are built (their one-off build is timed apart: a fresh ``generate`` process pays it once). The
time of an order is decoding + ranking + refining + verifying, as ``generate`` prints it. The
deliveries are scored by the table's scoring (`llm_frontend.comparison.score_delivery`), so the
intent-success of both orders is comparable.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from graspopt.cli import existing_dir, positive_int, run_main  # noqa: E402

ORDERS = ("refine_all", "lazy")


def warm_up(request) -> float:
    """Build the request's workbench (scene, program, analyzer, lift verifier); seconds."""
    from graspopt.refine import RefineConfig
    from graspopt.scenecache import get_scene_cache
    from graspopt.workbench import get_workbench

    started = time.perf_counter()
    bench = get_workbench(request.hand, request.object_id)
    bench.program_for(RefineConfig().program)
    _ = bench.analyzer, bench.surface
    get_scene_cache(request.hand, request.object_id).verifier("lift")
    return time.perf_counter() - started


def run_request(ctx, request, index: int) -> list[dict]:
    """One result per order for ``request``: time, verified, score, proposals tried."""
    from graspopt.record import ObjectRef
    from llm_frontend.best_of_n import BestOfNConfig, best_of_n
    from llm_frontend.comparison import Delivery, _lm_request, score_delivery
    from llm_frontend.generate import propose

    config = ctx.config
    bundle = ctx.bundle(config.model)
    cloud = ctx.cloud(request, bundle.num_points)
    build_s = warm_up(request)
    started = time.perf_counter()
    records = propose(bundle, cloud, _lm_request(request, config.num_samples, config.temperature),
                      ObjectRef(id=request.object_id), ctx.parsed(request))
    decode_s = time.perf_counter() - started
    out = []
    for order in (ORDERS if index % 2 == 0 else ORDERS[::-1]):
        best = best_of_n(records, BestOfNConfig(order=order))
        seconds = decode_s + best.rank_s + best.refine_s + best.verify_s
        delivery = Delivery(best.results[0] if best.verified else None, best.refined > 0, seconds)
        score = score_delivery(ctx, request, delivery)
        out.append({"order": order, "conversation": request.conversation, "hand": request.hand,
                    "level": request.level, "time_s": seconds, "decode_s": decode_s, "build_s": build_s,
                    "verified": best.verified, "intent": bool(score["intent"]), "tried": best.tried,
                    "verifications": best.verifications, "delivered_id": delivery.grasp["id"] if delivery.grasp else None})
    return out


def bootstrap_interval(values, statistic, resamples: int = 1000, seed: int = 0) -> tuple[float, float]:
    """Seeded bootstrap 95 % interval of ``statistic`` over ``values`` (resampling requests)."""
    values = np.asarray(values, float)
    if len(values) == 0:
        return float("nan"), float("nan")
    rng = np.random.default_rng(seed)
    draws = [statistic(values[rng.integers(len(values), size=len(values))]) for _ in range(resamples)]
    return tuple(float(v) for v in np.percentile(draws, [2.5, 97.5]))


def table(results: list[dict]) -> str:
    """Markdown: per order, n, verified, intent-success (%), the median seconds per verified
    grasp, mean seconds per request, total seconds / verified, mean proposals refined; rates and
    medians with seeded bootstrap 95 % intervals over the requests."""
    lines = ["| order | n | verified | intent-success % | median s per verified grasp | "
             "mean s / request | total s / verified | proposals refined / request |",
             "|---|---|---|---|---|---|---|---|"]
    for order in ORDERS:
        rows = [r for r in results if r["order"] == order]
        if not rows:
            continue
        times = [r["time_s"] for r in rows if r["verified"]]
        intent = [100.0 * r["intent"] for r in rows]
        median = f"{np.median(times):.2f} [%.2f, %.2f]" % bootstrap_interval(times, np.median) if times else "-"
        lines.append(f"| {order} | {len(rows)} | {len(times)} | {np.mean(intent):.0f} "
                     "[%.0f, %.0f] | " % bootstrap_interval(intent, np.mean) + f"{median} | "
                     f"{np.mean([r['time_s'] for r in rows]):.2f} | "
                     f"{sum(r['time_s'] for r in rows) / max(len(times), 1):.2f} | "
                     f"{np.mean([r['tried'] for r in rows]):.2f} |")
    return "\n".join(lines)


def agreement(results: list[dict]) -> str:
    """How often the two orders agree on whether a request verified and on the grasp delivered,
    and the paired time ratio lazy / refine_all on the verified requests."""
    by = {}
    for r in results:
        by.setdefault(r["conversation"], {})[r["order"]] = r
    pairs = [v for v in by.values() if len(v) == 2]
    same_verdict = sum(v["lazy"]["verified"] == v["refine_all"]["verified"] for v in pairs)
    same_grasp = sum(v["lazy"]["delivered_id"] == v["refine_all"]["delivered_id"] for v in pairs)
    ratios = [v["lazy"]["time_s"] / v["refine_all"]["time_s"] for v in pairs if v["lazy"]["verified"]]
    paired = (f"; on the {len(ratios)} verified requests lazy takes a median {np.median(ratios):.2f} "
              "[%.2f, %.2f] of refine_all's time" % bootstrap_interval(ratios, np.median)) if ratios else ""
    return (f"{same_verdict} of {len(pairs)} requests verified by both orders or by neither; "
            f"the same grasp delivered for {same_grasp} of {len(pairs)}" + paired)


@run_main
def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python benchmarks/generate_speed.py", description=__doc__.split("\n\n")[0],
                                     epilog=__doc__.split("\n\n", 1)[1], formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--model", type=existing_dir, default=Path("models/graspllm/tiny-mini"))
    parser.add_argument("--dataset", type=existing_dir, default=Path("data/multigraspset_mini"))
    parser.add_argument("--split", default="test", choices=("train", "val", "test"))
    parser.add_argument("--per-cell", type=positive_int, default=3, help="requests per (hand, level)")
    parser.add_argument("--num", type=positive_int, default=8, help="best-of-N proposals")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, help="also write the per-request results here (JSONL)")
    parser.add_argument("--results", type=Path, help="print the tables of a JSONL written by --out (no run)")
    args = parser.parse_args(argv)
    if args.results is not None:
        results = [json.loads(line) for line in args.results.read_text().splitlines() if line.strip()]
        print(table(results) + "\n" + agreement(results))
        return 0
    import torch

    from graspopt.provenance import git_commit
    from llm_frontend import comparison

    torch.set_num_threads(1)
    config = comparison.ComparisonConfig(str(args.model), str(args.dataset), args.split, args.seed, args.num)
    ctx = comparison.get_context(config)
    requests = comparison.sample_requests(args.dataset, args.split, args.per_cell, args.seed)
    started = time.perf_counter()
    results = []
    for index, request in enumerate(requests):
        results.extend(run_request(ctx, request, index))
        print(f"{index + 1}/{len(requests)} {request.conversation}: "
              + ", ".join(f"{r['order']} {r['time_s']:.2f} s {'verified' if r['verified'] else 'none'}"
                          for r in results[-2:]), file=sys.stderr, flush=True)
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text("".join(json.dumps(r, sort_keys=True) + "\n" for r in results))
    load = os.getloadavg()
    print(f"# benchmarks/generate_speed.py at commit {git_commit()}: model {args.model}, {args.dataset} split "
          f"{args.split}, n = {len(requests)} requests (<= {args.per_cell} per hand x level), seed {args.seed}, "
          f"best-of-{args.num} at T {config.temperature}; {time.perf_counter() - started:.0f} s on {os.cpu_count()} "
          f"cores, load {load[0]:.1f}/{load[1]:.1f}/{load[2]:.1f}")
    print(table(results))
    print(agreement(results))
    builds = [r["build_s"] for r in results if r["order"] == ORDERS[0]]
    print(f"one-off workbench + verifier build per (hand, object), not in the times above: median "
          f"{np.median(builds):.2f} s over the requests (0 when already built)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
