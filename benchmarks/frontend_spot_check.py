"""Re-run a seeded sample of a comparison results file's requests at this commit and compare.

    python benchmarks/frontend_spot_check.py docs/results/frontend_tiny-centre-mini_f82e144.jsonl \
        [--rows lm_refined,lm_best] [--requests 15] [--seed 0]

A table in docs/llm_frontend.md is made from a results file of `benchmarks/frontend.py` at some
commit. When later code touches what the table measures but the whole run is too long to repeat,
this re-runs ``--requests`` of its requests (drawn with ``--seed``, spread over hands) for the given
rows, with the file's own run settings, and prints how many come out the same: delivered,
intent-success, lift success, part and finger accuracy, refinement success, and CD / Pen to 1e-6
cm. Only ``lift`` is re-verified (the file's ``dexgraspbench`` column is not compared).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from common import git_commit  # noqa: E402

from graspopt.cli import UserError, positive_int, run_main  # noqa: E402

COMPARED = ("intent", "suc", "part", "fingers", "refine_success")
CLOSE = ("cd_cm", "pen_cm")


def read_results(path: Path) -> tuple[dict, dict[tuple[str, str], dict]]:
    """(the run's settings, {(conversation, row): result})."""
    lines = [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
    if not lines or "run" not in lines[0]:
        raise UserError(f"{path}: not a benchmarks/frontend.py results file (no run line first)")
    return lines[0]["run"], {(r["conversation"], r["row"]): r for r in lines[1:] if "score" in r}


def same(stored: dict, fresh: dict) -> list[str]:
    """The score keys on which a fresh result differs from the stored one (delivered included)."""
    differ = [] if stored.get("delivered") == fresh.get("delivered") else ["delivered"]
    a, b = stored["score"], fresh["score"]
    differ += [key for key in COMPARED if a.get(key) != b.get(key)]
    for key in CLOSE:
        x, y = a.get(key), b.get(key)
        if (x is None) != (y is None) or (x is not None and abs(x - y) > 1e-6):
            differ.append(key)
    return differ


@run_main
def main(argv: list[str] | None = None) -> int:
    from llm_frontend import comparison

    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("results", type=Path, help="a benchmarks/frontend.py results file (JSONL)")
    parser.add_argument("--rows", default="lm_refined,lm_best", help="rows to re-run (comma list)")
    parser.add_argument("--requests", type=positive_int, default=15, help="requests to re-run")
    parser.add_argument("--seed", type=int, default=0, help="seeds the draw of the requests")
    args = parser.parse_args(argv)
    if not args.results.is_file():
        raise UserError(f"no such results file {args.results}")
    run, stored = read_results(args.results)
    rows = [row for row in args.rows.split(",") if row]
    unknown = [row for row in rows if row not in comparison.METHODS]
    if unknown:
        raise UserError(f"unknown rows {unknown}; known: {', '.join(comparison.METHODS)}")
    config = comparison.ComparisonConfig(
        run["model"], run["dataset"], split=run["split"], seed=run["seed"], num_samples=run["num_samples"],
        temperature=run["temperature"], extra_protocols=(), best_of_n_order=run["best_of_n_order"],
        best_of_n_search=run["best_of_n_search"], best_of_n_starts=tuple(run["best_of_n_starts"]),
        best_of_n_rounds=run.get("best_of_n_rounds", 1))
    if config.identity()["model_crc32"] != run["model_crc32"]:
        raise UserError(f"the model {run['model']} is not the one the file was made with (bundle.json differs)")
    conversations = sorted({c for c, row in stored if row in rows and all((c, r) in stored for r in rows)})
    by_id = {r.conversation: r for r in comparison.sample_requests(run["dataset"], run["split"], 10**6, run["seed"])}
    pool = [by_id[c] for c in conversations if c in by_id]
    rng = np.random.default_rng(args.seed)
    hands = sorted({r.hand for r in pool})
    chosen = []  # round-robin over hands, each hand's requests in a seeded order
    queues = {h: [pool[i] for i in rng.permutation(len(pool)) if pool[i].hand == h] for h in hands}
    while len(chosen) < min(args.requests, len(pool)):
        for hand in hands:
            if queues[hand] and len(chosen) < args.requests:
                chosen.append(queues[hand].pop(0))
    print(f"# frontend_spot_check: commit {git_commit()}, {args.results} (results from "
          f"{', '.join(sorted({stored[(r.conversation, row)].get('commit', '?') for r in chosen for row in rows}))}), "
          f"{len(chosen)} requests (seed {args.seed}), rows {', '.join(rows)}; lift only")
    print("| row | requests | identical | differing (request: keys) |")
    print("|---|---|---|---|")
    fresh = {request.conversation: {r["row"]: r for r in comparison.run_request(config, request, rows)}
             for request in chosen}
    for row in rows:
        differing = [(r.conversation, same(stored[(r.conversation, row)], fresh[r.conversation][row])) for r in chosen]
        differing = [(c, keys) for c, keys in differing if keys]
        listed = "; ".join(f"{c}: {', '.join(keys)}" for c, keys in differing) or "-"
        print(f"| {row} | {len(chosen)} | {len(chosen) - len(differing)} | {listed} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
