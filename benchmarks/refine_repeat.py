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

sys.path.insert(0, str(Path(__file__).resolve().parent))

from common import add_request_arguments, table  # noqa: E402

from graspopt.cli import positive_int, run_main  # noqa: E402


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
    add_request_arguments(parser, split="val", per_cell=1)
    parser.add_argument("--num", type=positive_int, default=8, help="proposals per request")
    args = parser.parse_args(argv)
    import torch
    from tqdm import tqdm

    from graspopt.provenance import git_commit
    from graspopt.refine import RefineConfig
    from llm_frontend import comparison
    from llm_frontend.best_of_n import quick_config, refine_proposal

    torch.set_num_threads(1)
    config = comparison.ComparisonConfig(str(args.model), str(args.dataset), args.split, args.seed, args.num)
    ctx = comparison.get_context(config)
    requests = comparison.sample_requests(args.dataset, args.split, args.per_cell, args.seed)
    refine_config = quick_config(RefineConfig())
    counts: dict[str, list[int]] = {}
    for request in tqdm(requests, desc="requests"):
        records, _ = comparison.sampled_proposals(ctx, request)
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
    rows = [[hand, *row] for hand, row in sorted(counts.items())]
    rows.append(["all", *(sum(column) for column in zip(*counts.values()))])
    print(table(["hand", "proposals", "accepted (first)", "acceptance differs", "both accepted, pose differs"], rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
