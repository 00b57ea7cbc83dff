"""How low can a request's Chamfer distance go? CD between the dataset grasp behind a request and
the *other* dataset grasps that meet the same instruction.

    python benchmarks/cd_floor.py --split test --per-cell 15

The front-end table scores a proposal's CD against the one dataset grasp its conversation was
written from (`llm_frontend.evaluate.grasp_score`). A request usually has several valid answers:
other grasps of the same hand on the same object that touch the same part with the same fingers.
A method that returns one of those, not the reference, is right and still pays their CD. For the
front-end table's requests (`llm_frontend.comparison.sample_requests`, same seed and cell size),
this prints, per hand and level:

- ``alternatives``: the median number of other grasps of the split (same hand, same object) that
  meet the request's instruction as scored (instructed part on mid/high, every instructed finger
  on high; any grasp on low);
- ``nearest alt CD``: the mean over requests of the smallest CD (cm, unsquared, 512 hand-surface
  samples each, as the table) to one of them: what a method that always picks the closest valid
  answer would score;
- ``typical alt CD``: the mean over requests of the median CD to them: what picking a valid
  answer at random scores. A target below this asks a method to read the reference's choice from
  nothing in the request.

Means carry bootstrap 95 % intervals over requests, like the table's CD column. Requests with no
alternative are counted, not scored. Prints Markdown and the commit.
"""

from __future__ import annotations

import argparse
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from graspopt.cli import existing_dir, positive_int, run_main  # noqa: E402


def alternative_cds(dataset: str, split: str, per_cell: int, seed: int) -> dict[tuple[str, str], list[np.ndarray]]:
    """(hand, level) -> per request, the CDs (cm) from its reference grasp to every other grasp of
    the split on the same object and hand that meets the request's instruction."""
    import graspopt  # noqa: F401  (Drake's parser before coacd)
    from graspopt.metrics import chamfer_distance_cm
    from graspopt.record import record_to_dict
    from llm_frontend import comparison
    from llm_frontend.evaluate import hand_points, meets_instruction

    ctx = comparison.Context(comparison.ComparisonConfig(model="", dataset=dataset, split=split))
    by_pair: dict[tuple[str, str], list] = defaultdict(list)
    for record in ctx.references.values():
        by_pair[(record.hand, record.object.id)].append(record)
    samples: dict[str, np.ndarray] = {}

    def surface(record) -> np.ndarray:
        """The CD's point set of a stored grasp (`evaluate.hand_points`), computed once."""
        if record.record_id not in samples:
            samples[record.record_id] = hand_points(record)
        return samples[record.record_id]

    found: dict[tuple[str, str], list[np.ndarray]] = defaultdict(list)
    for request in comparison.sample_requests(dataset, split, per_cell, seed):
        reference = ctx.references[request.reference]
        part, contacts = ctx.targets(request)
        others = [r for r in by_pair[(request.hand, request.object_id)]
                  if r.record_id != reference.record_id and meets_instruction(record_to_dict(r), part, contacts)]
        found[(request.hand, request.level)].append(
            np.array([chamfer_distance_cm(surface(reference), surface(r), squared=False) for r in others]))
    return found


def _mean(values) -> str:
    from llm_frontend.aggregate import estimate, format_cell

    return format_cell(estimate(values), rate=False)


def table(found: dict[tuple[str, str], list[np.ndarray]]) -> str:
    """Markdown: per hand x level and per level over hands, the counts and the two CD means over
    requests with their bootstrap 95 % intervals (as the front-end table's CD column)."""
    rows = dict(sorted(found.items()))
    for level in ("low", "mid", "high"):
        rows[("all", level)] = [cds for (hand, lv), lists in found.items() if lv == level for cds in lists]
    rows[("all", "all")] = [cds for lists in found.values() for cds in lists]
    lines = ["| hand | level | requests | without alternative | alternatives (median) | nearest alt CD cm | typical alt CD cm |",
             "|---|---|---|---|---|---|---|"]
    for (hand, level), lists in rows.items():
        if not lists:
            continue
        scored = [cds for cds in lists if cds.size]
        lines.append(f"| {hand} | {level} | {len(lists)} | {len(lists) - len(scored)} | "
                     f"{np.median([cds.size for cds in lists]):.0f} | {_mean([cds.min() for cds in scored])} | "
                     f"{_mean([np.median(cds) for cds in scored])} |")
    return "\n".join(lines)


@run_main
def main(argv: list[str] | None = None) -> int:
    from graspopt.provenance import git_commit

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--dataset", type=existing_dir, default="data/multigraspset_mini")
    parser.add_argument("--split", default="test", choices=("train", "val", "test"))
    parser.add_argument("--per-cell", type=positive_int, default=15, help="requests per hand x level (the table's 15)")
    parser.add_argument("--seed", type=int, default=0, help="the table's request seed")
    args = parser.parse_args(argv)
    found = alternative_cds(str(args.dataset), args.split, args.per_cell, args.seed)
    print(f"# cd_floor: commit {git_commit()}, {args.dataset} split {args.split}, "
          f"{sum(map(len, found.values()))} requests (<= {args.per_cell} per hand x level), seed {args.seed}")
    print(table(found))
    return 0


if __name__ == "__main__":
    sys.exit(main())
