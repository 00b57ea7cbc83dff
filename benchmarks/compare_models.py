"""Two front-end models on the same requests: paired differences of their LM rows.

    python benchmarks/compare_models.py docs/results/frontend_tiny-centre-mini_b5c7a34.jsonl \\
        docs/results/frontend_tiny-mini_9918ed7.jsonl

Reads two results files of `benchmarks/frontend.py` (one per model, same dataset, split, seed and
request sample) and prints, for each LM row both hold (``lm_raw``, ``lm_refined``, ``lm_best``,
``lm_best_fallback``, ...), the paired difference A - B of a few scores over the requests both
answered, overall and per hand, with its bootstrap 95 % interval (`aggregate.paired_difference`).
CD in cm; rates in points. Prints Markdown and the commit.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from graspopt.cli import UserError, run_main  # noqa: E402

HANDS = ("allegro", "barrett", "jaco", "panda", "shadow")
KEYS = {"lm_raw": ("cd_cm", "suc", "part"), "lm_refined": ("intent",), "lm_best": ("intent", "part"),
        "lm_best_fallback": ("intent",)}
SAME_RUN = ("dataset", "split", "seed")  # what makes the two files' requests the same


def paired_table(path_a: Path, path_b: Path, resamples: int = 1000) -> str:
    """Markdown: one line per (LM row, score) both files hold, A - B overall and per hand."""
    from benchmarks.frontend import read_log
    from llm_frontend import aggregate

    (run_a, a), (run_b, b) = read_log(path_a), read_log(path_b)
    if run_a is None or run_b is None:
        raise UserError(f"{path_a if run_a is None else path_b} is not a results file of benchmarks/frontend.py")
    differing = [k for k in SAME_RUN if run_a.get(k) != run_b.get(k)]
    if differing:
        raise UserError(f"the two runs differ in {', '.join(differing)}: their requests are not the same")
    results = [{**entry, "row": f"{entry['row']}@{tag}"} for tag, found in (("A", a), ("B", b))
               for (row, _), entry in found.items() if row in KEYS]
    lines = [f"| A - B | n | all | {' | '.join(HANDS)} |", "|---|---|---|" + "---|" * len(HANDS)]
    for row, keys in KEYS.items():
        for key in keys:
            cells = [aggregate.paired_difference(results, f"{row}@A", f"{row}@B", key, group, resamples)
                     for group in ("all", *HANDS)]
            if not cells[0].n:
                continue
            scale, digits, unit = (1.0, 2, "cm") if key == "cd_cm" else (100.0, 0, "points")
            text = [f"{c.mean * scale:+.{digits}f} [{c.low * scale:+.{digits}f}, {c.high * scale:+.{digits}f}]"
                    if c.n else "-" for c in cells]
            lines.append(f"| {row} {key} ({unit}) | {cells[0].n} | " + " | ".join(text) + " |")
    return "\n".join(lines)


@run_main
def main(argv: list[str] | None = None) -> int:
    from graspopt.provenance import git_commit

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("a", type=Path, help="results file of model A (benchmarks/frontend.py --out)")
    parser.add_argument("b", type=Path, help="results file of model B, same requests")
    parser.add_argument("--resamples", type=int, default=1000, help="bootstrap resamples")
    args = parser.parse_args(argv)
    table = paired_table(args.a, args.b, args.resamples)
    print(f"# compare_models: commit {git_commit()}, A = {args.a}, B = {args.b}; paired bootstrap over requests")
    print(table)
    return 0


if __name__ == "__main__":
    sys.exit(main())
