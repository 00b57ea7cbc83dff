"""How reproducible is refinement inside one process? Each proposal refined twice in a row.

    python benchmarks/refine_repeat.py --per-cell 1 --split val

SNOPT keeps state between solves (Drake issue #11098), so the same projection solved again later
in a process can end elsewhere. For requests sampled as the front-end table samples them
(`llm_frontend.comparison.sample_requests`), the shipped model's N proposals are decoded once;
each is refined (`llm_frontend.best_of_n.refine_proposal`, best-of-N's first-pass config) and
then refined again at once, in the same process. The table counts, per hand, proposals whose two
refinements disagree on acceptance, and whose accepted poses differ by more than 1e-9 (wrist
position m, joint rad). No simulation.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from graspopt.cli import existing_dir, positive_int, run_main  # noqa: E402
from llm_frontend.generate import SHIPPED_MODEL  # noqa: E402


def _pose(data: dict) -> np.ndarray:
    return np.concatenate([data["X_OH"]["position_m"], data["X_OH"]["quaternion_wxyz"], list(data["joints"].values())])


def compare(first: dict, second: dict) -> tuple[bool, bool]:
    """(acceptance differs, both accepted and the poses differ by more than 1e-9)."""
    ok = [d["metrics"]["refine"]["success"] for d in (first, second)]
    moved = all(ok) and float(np.max(np.abs(_pose(first) - _pose(second)))) > 1e-9
    return ok[0] != ok[1], moved


@run_main
def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python benchmarks/refine_repeat.py", description=__doc__.split("\n\n")[0],
                                     epilog=__doc__.split("\n\n", 1)[1], formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--model", type=existing_dir, default=Path(SHIPPED_MODEL))
    parser.add_argument("--dataset", type=existing_dir, default=Path("data/multigraspset_mini"))
    parser.add_argument("--split", default="val", choices=("train", "val", "test"))
    parser.add_argument("--per-cell", type=positive_int, default=1, help="requests per (hand, level)")
    parser.add_argument("--num", type=positive_int, default=8, help="proposals per request")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    import torch
    from tqdm import tqdm

    from graspopt.provenance import git_commit
    from graspopt.record import ObjectRef
    from graspopt.refine import RefineConfig
    from llm_frontend import comparison
    from llm_frontend.best_of_n import quick_config, refine_proposal
    from llm_frontend.comparison import _lm_request
    from llm_frontend.generate import propose

    torch.set_num_threads(1)
    config = comparison.ComparisonConfig(str(args.model), str(args.dataset), args.split, args.seed, args.num)
    ctx = comparison.get_context(config)
    requests = comparison.sample_requests(args.dataset, args.split, args.per_cell, args.seed)
    refine_config = quick_config(RefineConfig())
    counts: dict[str, list[int]] = {}
    for request in tqdm(requests, desc="requests"):
        bundle = ctx.bundle(config.model)
        records = propose(bundle, ctx.cloud(request, bundle.num_points),
                          _lm_request(request, config.num_samples, config.temperature),
                          ObjectRef(id=request.object_id), ctx.parsed(request))
        row = counts.setdefault(request.hand, [0, 0, 0, 0])
        for record in records:
            first = refine_proposal(record, refine_config)
            second = refine_proposal(record, refine_config)
            flipped, moved = compare(first, second)
            row[0] += 1
            row[1] += first["metrics"]["refine"]["success"]
            row[2] += flipped
            row[3] += moved
    load = os.getloadavg()
    print(f"# benchmarks/refine_repeat.py at commit {git_commit()}: model {args.model}, {args.dataset} split "
          f"{args.split}, {len(requests)} requests (<= {args.per_cell} per hand x level), {args.num} proposals each, "
          f"seed {args.seed}; load {load[0]:.1f}")
    print("| hand | proposals | accepted (first) | acceptance differs | both accepted, pose differs |")
    print("|---|---|---|---|---|")
    total = [0, 0, 0, 0]
    for hand, row in sorted(counts.items()):
        total = [a + b for a, b in zip(total, row)]
        print(f"| {hand} | {row[0]} | {row[1]} | {row[2]} | {row[3]} |")
    print(f"| all | {total[0]} | {total[1]} | {total[2]} | {total[3]} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
