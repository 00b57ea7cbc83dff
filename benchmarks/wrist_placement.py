"""Where the LM puts the wrist: its distance from the object's surface, and how far it is from the
dataset grasp it was asked for, against the dataset grasps themselves.

    python benchmarks/wrist_placement.py --model models/graspllm/tiny-mini --split val --per-cell 3

For single-round requests of a split (sampled per hand x level as the front-end table samples them,
`llm_frontend.comparison.sample_requests`), the greedy proposal's wrist origin (the hand frame H's
origin in the object frame O, metres) is compared with the request's dataset grasp:

- ``surface d``: the signed distance of the wrist origin to the object mesh (positive outside),
  LM and dataset side by side. If the two distributions agree, the LM has learned how far from
  the object a wrist sits.
- ``wrist error``: |p_LM - p_dataset|, the distance between the two wrist origins.

A wrist error several times the spread of ``surface d``, on an object a few centimetres across,
means the wrist is at the right distance but on another side of the object. Prints a Markdown
table per hand (medians and ranges) and the commit.
"""

from __future__ import annotations

import argparse
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from graspopt.cli import existing_dir, positive_int, run_main  # noqa: E402


def placements(model: str, dataset: str, split: str, per_cell: int, seed: int) -> dict[str, list[tuple]]:
    """hand -> [(LM surface distance m, dataset surface distance m, wrist error m)] per request."""
    import graspopt  # noqa: F401  (Drake's parser before coacd)
    from graspopt import metrics
    from graspopt.workbench import get_workbench
    from llm_frontend import comparison

    config = comparison.ComparisonConfig(model=model, dataset=dataset, split=split)
    ctx = comparison.Context(config)
    found: dict[str, list[tuple]] = defaultdict(list)
    for request in comparison.sample_requests(dataset, split, per_cell, seed):
        proposal, _ = comparison._greedy(ctx, request, model, False)
        reference = ctx.references[request.reference]
        mesh = get_workbench(request.hand, reference.object.ref).object.mesh
        wrists = np.array([proposal.position_m, reference.position_m], float)
        lm_d, gt_d = metrics.signed_distance_to_mesh(wrists, mesh)
        found[request.hand].append((float(lm_d), float(gt_d), float(np.linalg.norm(wrists[0] - wrists[1]))))
    return found


def table(found: dict[str, list[tuple]]) -> str:
    """Markdown: per hand, n, median [min, max] of both surface distances and the wrist error (cm)."""
    def cell(values) -> str:
        values = 100.0 * np.asarray(values)
        return f"{np.median(values):.1f} [{values.min():.1f}, {values.max():.1f}]"

    lines = ["| hand | n | LM surface d cm | dataset surface d cm | wrist error cm |", "|---|---|---|---|---|"]
    for hand in sorted(found):
        lm, gt, error = zip(*found[hand])
        lines.append(f"| {hand} | {len(lm)} | {cell(lm)} | {cell(gt)} | {cell(error)} |")
    return "\n".join(lines)


@run_main
def main(argv: list[str] | None = None) -> int:
    from graspopt.provenance import git_commit

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--model", type=existing_dir, default="models/graspllm/tiny-mini", help="model bundle")
    parser.add_argument("--dataset", type=existing_dir, default="data/multigraspset_mini")
    parser.add_argument("--split", default="val", choices=("train", "val", "test"))
    parser.add_argument("--per-cell", type=positive_int, default=3, help="requests per hand x level")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    found = placements(str(args.model), str(args.dataset), args.split, args.per_cell, args.seed)
    print(f"# wrist_placement: commit {git_commit()}, model {args.model}, {args.dataset} split {args.split}, "
          f"greedy, {sum(map(len, found.values()))} requests (<= {args.per_cell} per hand x level), seed {args.seed}")
    print(table(found))
    return 0


if __name__ == "__main__":
    sys.exit(main())
