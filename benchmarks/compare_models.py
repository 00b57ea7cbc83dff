"""Two front-end runs on the same requests (two models, or one model under two best-of-N
settings): paired differences of their LM rows.

    python benchmarks/compare_models.py docs/results/frontend_tiny-centre-mini_b5c7a34.jsonl \\
        docs/results/frontend_tiny-mini_9918ed7.jsonl

Reads two results files of `benchmarks/frontend.py` (same dataset, split, seed and request
sample: their runs may differ only in the model and best-of-N's settings,
`benchmarks.frontend.BEST_OF_N_KEYS`), says what they differ in and prints, for each LM row both hold
(``lm_raw``, ``lm_refined``, ``lm_best``, ``lm_best_fallback``), the paired difference A - B of a
few scores over the requests both answered, overall and per hand, with its bootstrap 95 %
interval: the front-end table's own paired tables (`aggregate.paired_table`), one per score. CD in
cm; rates in points. Prints Markdown and the commit.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from graspopt.cli import UserError, run_main  # noqa: E402

KEYS = {"lm_raw": ("cd_cm", "suc", "part"), "lm_refined": ("intent",), "lm_best": ("intent", "part"),
        "lm_best_fallback": ("intent",)}  # LM row -> the scores compared


def read_pair(path_a: Path, path_b: Path) -> tuple[tuple[dict, dict], tuple[dict, dict]]:
    """((run identity, results) of A, of B), read once each; UserError unless both are results
    files of `benchmarks/frontend.py` whose runs differ at most in the model and best-of-N."""
    from benchmarks.frontend import differing_beyond_model, read_log

    (run_a, a), (run_b, b) = read_log(path_a), read_log(path_b)
    if run_a is None or run_b is None:
        raise UserError(f"{path_a if run_a is None else path_b} is not a results file of benchmarks/frontend.py")
    differing = differing_beyond_model(run_a, run_b)
    if differing:
        raise UserError(f"the two runs differ in {', '.join(differing)}, not only in the model or best-of-N settings")
    return (run_a, a), (run_b, b)


def tables_of(a: dict, b: dict, resamples: int = 1000) -> str:
    """Markdown: per score, the paired differences A - B of the LM rows both results hold
    (`aggregate.paired_table`; rows are named ``ROW@A``, ``ROW@B``)."""
    from llm_frontend import aggregate

    results = [{**entry, "row": f"{entry['row']}@{tag}"} for tag, found in (("A", a), ("B", b))
               for (row, _), entry in found.items() if row in KEYS]
    scores = dict.fromkeys(key for keys in KEYS.values() for key in keys)
    return "\n\n".join(aggregate.paired_table(results, [(f"{row}@A", f"{row}@B") for row, keys in KEYS.items()
                                                     if key in keys], key, resamples) for key in scores)


def paired_tables(path_a: Path, path_b: Path, resamples: int = 1000) -> str:
    """`tables_of` the two results files (`read_pair`)."""
    (_, a), (_, b) = read_pair(path_a, path_b)
    return tables_of(a, b, resamples)


def run_differences(run_a: dict, run_b: dict) -> list[str]:
    """The keys two run identities differ in, each as KEY A -> B ("(not recorded)": a key one
    run lacks, e.g. a file written before the key existed)."""
    def shown(run: dict, key: str) -> str:
        return str(run[key]) if key in run else "(not recorded)"

    return [f"{k} {shown(run_a, k)} -> {shown(run_b, k)}" for k in sorted(set(run_a) | set(run_b))
            if run_a.get(k) != run_b.get(k)]


@run_main
def main(argv: list[str] | None = None) -> int:
    from graspopt.provenance import git_commit

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("a", type=Path, help="results file of run A (benchmarks/frontend.py --out)")
    parser.add_argument("b", type=Path, help="results file of run B, same requests")
    parser.add_argument("--resamples", type=int, default=1000, help="bootstrap resamples")
    args = parser.parse_args(argv)
    (run_a, a), (run_b, b) = read_pair(args.a, args.b)
    table = tables_of(a, b, args.resamples)
    print(f"# compare_models: commit {git_commit()}, A = {args.a}, B = {args.b} (differing in "
          f"{', '.join(run_differences(run_a, run_b)) or 'nothing'}); paired bootstrap over requests")
    print(table)
    return 0


if __name__ == "__main__":
    sys.exit(main())
