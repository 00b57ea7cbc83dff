"""Best-of-N's search: more starts on the instructed parts, more decoding rounds; intent-success per variant.

    python benchmarks/search_starts.py --split val --per-cell 3 --variants 1x2,3x4,5x6
    python benchmarks/search_starts.py --split val --per-cell 3 --variants 5x6,5x6:3

A variant PxA[:R] searches each instructed part with P surface starts and A antipodal starts in
the second pass (`llm_frontend.best_of_n.BestOfNConfig.search_part_starts` /
``search_antipodal_starts``) and decodes up to R rounds of proposals (``rounds``, default 1;
`llm_frontend.best_of_n.best_of_rounds`); the first variant is the reference. Mid- and high-level requests only (the
ones with a part), sampled as the front-end table samples them
(`llm_frontend.comparison.sample_requests`); each request's N proposals are decoded once and
every variant runs best-of-N on them (`--fallback none`), scored by the table's scoring. The
first pass is the same in every variant, so they differ only on requests it does not verify.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from common import add_request_arguments  # noqa: E402

from graspopt.cli import positive_int, run_main  # noqa: E402


def parse_variants(text: str) -> list[tuple[int, int, int]]:
    """"1x2,5x6:3" -> [(1, 2, 1), (5, 6, 3)]: (part starts, antipodal starts, rounds), each
    item read by `llm_frontend.best_of_n.parse_search`."""
    from llm_frontend.best_of_n import parse_search

    variants = [(*starts, rounds) for starts, rounds in
                (parse_search(item.strip()) for item in text.split(",") if item.strip())]
    if not variants or len(set(variants)) != len(variants):
        raise argparse.ArgumentTypeError(f"variants {text!r}: want distinct PxA[:R] items, P, A >= 0")
    return variants


def variant_name(part: int, antipodal: int, rounds: int) -> str:
    from llm_frontend.best_of_n import format_search

    return format_search((part, antipodal), rounds)


def paired_gain(results: list[dict], base: str, variant: str):
    """Intent-success of ``variant`` minus ``base`` on the same requests, in points: an
    `llm_frontend.aggregate.Estimate` (mean, bootstrap 95 % interval over requests)."""
    from llm_frontend.aggregate import estimate

    by: dict[str, dict] = {}
    for r in results:
        by.setdefault(r["conversation"], {})[r["variant"]] = r
    return estimate([100.0 * (v[variant]["intent"] - v[base]["intent"]) for v in by.values() if base in v and variant in v])


@run_main
def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python benchmarks/search_starts.py", description=__doc__.split("\n\n")[0],
                                     epilog=__doc__.split("\n\n", 1)[1], formatter_class=argparse.RawDescriptionHelpFormatter)
    add_request_arguments(parser, split="val")
    parser.add_argument("--variants", type=parse_variants, default=parse_variants("1x2,3x4,5x6"))
    parser.add_argument("--workers", type=positive_int, default=2, help="best-of-N workers per request")
    parser.add_argument("--out", type=Path, help="also write the per-request results here (JSONL)")
    args = parser.parse_args(argv)
    import torch
    from tqdm import tqdm

    from graspopt.provenance import git_commit
    from llm_frontend import comparison
    from llm_frontend.best_of_n import BestOfNConfig, best_of_rounds
    from llm_frontend.comparison import Delivery, score_delivery

    torch.set_num_threads(1)
    config = comparison.ComparisonConfig(str(args.model), str(args.dataset), args.split, args.seed, 8)
    ctx = comparison.get_context(config)
    requests = [r for r in comparison.sample_requests(args.dataset, args.split, args.per_cell, args.seed)
                if r.level != "low"]
    names = [variant_name(*variant) for variant in args.variants]
    results, started = [], time.perf_counter()
    for request in tqdm(requests, desc="requests"):
        records, _ = comparison.sampled_proposals(ctx, request)
        for name, (part, antipodal, rounds) in zip(names, args.variants):
            begin = time.perf_counter()
            best = best_of_rounds(records, comparison.later_rounds(ctx, request),
                                  BestOfNConfig(workers=args.workers, search_part_starts=part,
                                                search_antipodal_starts=antipodal, rounds=rounds))
            delivery = Delivery(best.results[0] if best.verified else None, best.refined > 0, 0.0)
            score = score_delivery(ctx, request, delivery)
            results.append({"variant": name, "conversation": request.conversation, "hand": request.hand,
                            "level": request.level, "intent": bool(score["intent"]), "verified": best.verified,
                            "time_s": time.perf_counter() - begin})
    if args.out:
        args.out.write_text("".join(json.dumps(r, sort_keys=True) + "\n" for r in results))
    load = os.getloadavg()
    print(f"# benchmarks/search_starts.py at commit {git_commit()}: model {args.model}, {args.dataset} split "
          f"{args.split}, {len(requests)} mid/high requests (<= {args.per_cell} per hand x level), best-of-8, "
          f"{args.workers} workers, seed {args.seed}; {time.perf_counter() - started:.0f} s, load {load[0]:.1f}")
    print("| variant (part x antipodal starts[:rounds]) | n | intent-success % | mean s / request | "
          f"paired vs {names[0]} (points) |")
    print("|---|---|---|---|---|")
    for name in names:
        rows = [r for r in results if r["variant"] == name]
        paired = paired_gain(results, names[0], name) if name != names[0] else None
        gain = f"{paired.mean:+.0f} [{paired.low:+.0f}, {paired.high:+.0f}]" if paired else "-"
        print(f"| {name} | {len(rows)} | {100.0 * np.mean([r['intent'] for r in rows]):.0f} | "
              f"{np.mean([r['time_s'] for r in rows]):.2f} | {gain} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
