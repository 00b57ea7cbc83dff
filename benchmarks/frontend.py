"""The front end against its baselines, as in the seed paper's main table, on one split.

    nice -n 10 python benchmarks/frontend.py --model models/graspllm/tiny-mini --per-cell 15 \\
        --out benchmarks/out/frontend/results.jsonl

Requests are single-round conversations of the split, sampled (seeded) per hand x level
(low / mid / high; the Panda has no high level, so --per-cell 15 gives 14 x 15 = 210). Every
method (`llm_frontend.comparison.METHODS`) answers every request and one scoring grades them
(`llm_frontend.comparison.score_delivery`): CD (cm) to the dataset grasp, penetration (cm),
lift and (for the rows --extra-protocol names) dexgraspbench success, part (mid/high) and finger
(high) accuracy, refinement success, intent-success (lift passed, instructed part and fingers
touched, penetration <= 0.1 cm). Rates carry seeded bootstrap 95 % intervals
(`llm_frontend.aggregate`).

Per-request results are appended to --out as they finish (one JSON line each; a rerun with the
same run identity skips the ones there) and the file is rewritten atomically, sorted, at the
end. A method that cannot run in this checkout (e.g. no llm_frontend.retrieval yet) shows as
"not available" and is retried by the next run.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import os
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from graspopt.cli import UserError, existing_dir, positive_int, run_main  # noqa: E402
from llm_frontend import aggregate, comparison  # noqa: E402
from llm_frontend.best_of_n import format_starts, parse_starts  # noqa: E402
from llm_frontend.comparison import ComparisonConfig, Request  # noqa: E402

DEFAULT_PAIRS = ("lm_best:retrieval", "lm_best_fallback:retrieval", "lm_best_fallback:lm_best", "lm_best:synthesis")
DEFAULT_ROWS = ("gt", "retrieval", "synthesis", "lm_raw", "lm_refined", "lm_best")
MODEL_FREE_ROWS = ("gt", "retrieval", "synthesis")  # what they deliver does not depend on the LM
MODEL_KEYS = ("model", "model_crc32", "split_models")  # the identity keys that name the LM(s)
BEST_OF_N_KEYS = ("best_of_n_order", "best_of_n_search", "best_of_n_starts", "best_of_n_rounds")  # only the best-of-N rows use them


def read_lines(path: Path) -> list[dict]:
    """The JSON lines of an appended results file, in order; a torn line (an interrupted append)
    is skipped; none if the file is missing."""
    if not path.is_file():
        return []
    entries = []
    for line in path.read_text().splitlines():
        try:
            entries.append(json.loads(line))
        except json.JSONDecodeError:
            continue
    return entries


def read_log(path: Path) -> tuple[dict | None, dict[tuple[str, str], dict]]:
    """(run identity or None, (row, conversation) -> result) of a results file (`read_lines`)."""
    identity, results = None, {}
    for entry in read_lines(path):
        if "run" in entry:
            identity = entry["run"]
        elif "score" in entry:
            results[(entry["row"], entry["conversation"])] = entry
    return identity, results


def append_line(path: Path, entry: dict) -> None:
    """Append one JSON line with a single write, flushed to disk; after a torn last line (an
    interrupted append) on a line of its own, so the torn one stays the only loss."""
    torn = False
    if path.is_file() and path.stat().st_size:
        with open(path, "rb") as handle:
            handle.seek(-1, os.SEEK_END)
            torn = handle.read(1) != b"\n"
    with open(path, "a") as handle:
        handle.write(("\n" if torn else "") + json.dumps(entry, sort_keys=True) + "\n")
        handle.flush()
        os.fsync(handle.fileno())


def check_identity(found: dict | None, wanted: dict, path: Path) -> None:
    if found is not None and found != wanted:
        differing = sorted(k for k in set(found) | set(wanted) if found.get(k) != wanted.get(k))
        raise UserError(f"{path} holds results of another run (differs in {', '.join(differing)}); "
                        "pass another --out or delete it")


def differing_beyond_model(run_a: dict, run_b: dict) -> list[str]:
    """The identity keys two runs differ in, apart from those naming the LM (`MODEL_KEYS`) and
    best-of-N's settings (`BEST_OF_N_KEYS`): empty when the model-free rows answered the same
    requests with the same sampling and synthesis budget."""
    ignored = set(MODEL_KEYS) | set(BEST_OF_N_KEYS)
    return sorted(k for k in (set(run_a) | set(run_b)) - ignored if run_a.get(k) != run_b.get(k))


def reused_results(path: Path, identity: dict, rows) -> dict[tuple[str, str], dict]:
    """The results of the model-free rows (`MODEL_FREE_ROWS`) among ``rows`` in another results
    file, whose run must equal ``identity`` except for the model (same dataset, split, seed,
    sampling and synthesis budget, so the same requests and deliveries). Each keeps its commit."""
    other, results = read_log(path)
    if other is None:
        raise UserError(f"--reuse {path}: not a results file of benchmarks/frontend.py")
    differing = differing_beyond_model(other, identity)
    if differing:
        raise UserError(f"--reuse {path}: its run differs in {', '.join(differing)}, not only in the model")
    return {key: entry for key, entry in results.items() if key[0] in MODEL_FREE_ROWS and key[0] in rows}


def _task(task: tuple[ComparisonConfig, Request, tuple[str, ...]]) -> list[dict]:
    config, request, rows = task
    return comparison.run_request(config, request, rows)


def _synthesis_task(task: tuple[ComparisonConfig, str, str]) -> None:
    config, hand, object_id = task
    comparison.synthesis_grasps(config, hand, object_id)


def _init_worker() -> None:
    import torch

    torch.set_num_threads(1)


def _map(function, tasks: list, workers: int, desc: str, progress: bool):
    """Yield function(task) as tasks finish: in this process or on a spawned pool."""
    from tqdm import tqdm

    bar = tqdm(total=len(tasks), desc=desc, unit="task", disable=not progress)
    if workers <= 1:
        _init_worker()
        for task in tasks:
            yield function(task)
            bar.update()
    else:
        with multiprocessing.get_context("spawn").Pool(workers, initializer=_init_worker) as pool:
            for output in pool.imap_unordered(function, tasks):
                yield output
                bar.update()
    bar.close()


def parse_args(argv):
    parser = argparse.ArgumentParser(prog="python benchmarks/frontend.py", description=__doc__.split("\n\n")[0],
                                     epilog=__doc__.split("\n\n", 1)[1], formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--model", type=existing_dir, default=Path("models/graspllm/tiny-mini"), help="LM bundle folder")
    parser.add_argument("--dataset", type=existing_dir, default=Path("data/multigraspset_mini"))
    parser.add_argument("--split", default="test", choices=("train", "val", "test"))
    parser.add_argument("--per-cell", type=positive_int, default=15, help="requests per (hand, level)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--hand", action="append", help="only this hand (repeatable)")
    parser.add_argument("--rows", default=",".join(DEFAULT_ROWS),
                        help=f"comma-separated methods, of: {', '.join(comparison.METHODS)}")
    parser.add_argument("--partial", action="store_true", help="add the single-view partial-cloud LM rows")
    parser.add_argument("--split-model", action="append", default=[], metavar="HAND=DIR",
                        help="a one-hand model for the split rows (repeatable); adds split_raw and split_best")
    parser.add_argument("--num", type=positive_int, default=8, help="best-of-N proposals")
    parser.add_argument("--temperature", type=float, default=0.8)
    parser.add_argument("--best-of-n-order", default="lazy", choices=("lazy", "refine_all"),
                        help="best-of-N rows: lazy (generate's default) or refine_all (the order before it)")
    parser.add_argument("--search-proposals", type=int, default=8,
                        help="best-of-N rows, lazy order: proposals refinement's search runs for when nothing "
                             "verified (BestOfNConfig.search_proposals; 0: one pass, every proposal searched)")
    parser.add_argument("--search-starts", type=parse_starts, default=ComparisonConfig.best_of_n_starts, metavar="PxA",
                        help="best-of-N rows, lazy order: the search pass's surface x antipodal starts per instructed "
                             "part (BestOfNConfig.search_part_starts / search_antipodal_starts; default "
                             f"{format_starts(ComparisonConfig.best_of_n_starts)})")
    parser.add_argument("--rounds", type=positive_int, default=ComparisonConfig.best_of_n_rounds,
                        help="best-of-N rows: decoding rounds at most (BestOfNConfig.rounds; default "
                             f"{ComparisonConfig.best_of_n_rounds})")
    parser.add_argument("--extra-protocol", action="append", metavar="ROW=PROTOCOL",
                        help="also verify this row's deliveries under this protocol (default: gt and lm_best "
                             "under dexgraspbench)")
    parser.add_argument("--paired", action="append", metavar="A:B",
                        help="also print the paired difference A - B (--paired-key, intent by default) over the same requests "
                             "(repeatable; default: lm_best and lm_best_fallback against retrieval and each other)")
    parser.add_argument("--paired-key", action="append", choices=[key for key, _, _ in aggregate.COLUMNS],
                        help="the score the paired differences compare (repeatable; default intent)")
    parser.add_argument("--synthesis-budget", default="4,8,2", help="grasps, attempts per batch, batches per (hand, object)")
    parser.add_argument("--out", type=Path, default=Path("benchmarks/out/frontend/results.jsonl"))
    parser.add_argument("--reuse", type=Path, action="append", default=[], metavar="FILE",
                        help="take the model-free rows' results (gt, retrieval, synthesis) from another results file "
                             "of the same run with another model, instead of recomputing them (repeatable)")
    parser.add_argument("--reuse-rows", default=",".join(MODEL_FREE_ROWS), metavar="ROWS",
                        help="which model-free rows --reuse takes (default all: %(default)s); e.g. gt,synthesis "
                             "after a change to refinement, so that retrieval, which refines, is recomputed")
    parser.add_argument("--workers", type=positive_int, default=1, help="worker processes")
    parser.add_argument("--resamples", type=positive_int, default=1000, help="bootstrap resamples")
    parser.add_argument("--quiet", action="store_true")
    return parser.parse_args(argv)


def reuse_rows(text: str) -> tuple[str, ...]:
    """The ``--reuse-rows`` list: model-free rows (`MODEL_FREE_ROWS`), comma-separated."""
    rows = tuple(dict.fromkeys(r for r in text.split(",") if r))
    wrong = [r for r in rows if r not in MODEL_FREE_ROWS]
    if wrong:
        raise UserError(f"--reuse-rows: {', '.join(wrong)} cannot be reused (they depend on the model); "
                        f"choose among {', '.join(MODEL_FREE_ROWS)}")
    return rows


def build_config(args) -> tuple[ComparisonConfig, tuple[str, ...]]:
    rows = [r for r in args.rows.split(",") if r]
    rows += [r + comparison.PARTIAL for r in ("lm_raw", "lm_best") if args.partial]
    rows += ["split_raw", "split_best"] if args.split_model else []
    unknown = [r for r in rows if r not in comparison.METHODS]
    if unknown:
        raise UserError(f"--rows: unknown method {', '.join(unknown)}; known: {', '.join(comparison.METHODS)}")
    pairs = [item.split("=", 1) for item in args.split_model]
    if any(len(p) != 2 or not Path(p[1]).is_dir() for p in pairs):
        raise UserError("--split-model takes HAND=DIR with an existing bundle folder")
    extra = [item.split("=", 1) for item in args.extra_protocol or ["gt=dexgraspbench", "lm_best=dexgraspbench"]]
    try:
        grasps, attempts, batches = (int(v) for v in args.synthesis_budget.split(","))
    except ValueError:
        raise UserError("--synthesis-budget takes three integers, e.g. 4,8,2") from None
    config = ComparisonConfig(str(args.model), str(args.dataset), args.split, args.seed, args.num, args.temperature,
                              grasps, attempts, batches, str(args.out.parent / "cache"),
                              tuple(tuple(e) for e in extra), tuple(tuple(p) for p in pairs),
                              best_of_n_order=args.best_of_n_order, best_of_n_search=args.search_proposals,
                              best_of_n_starts=tuple(args.search_starts), best_of_n_rounds=args.rounds)
    return config, tuple(dict.fromkeys(rows))


@run_main
def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    config, rows = build_config(args)
    reusable = reuse_rows(args.reuse_rows)
    from graspopt.fileio import atomic_write
    from graspopt.provenance import git_commit

    requests = comparison.sample_requests(args.dataset, args.split, args.per_cell, args.seed, args.hand)
    identity = config.identity()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    found, done = read_log(args.out)
    check_identity(found, identity, args.out)
    if found is None:
        append_line(args.out, {"run": identity})
    for path in args.reuse:
        for key, entry in reused_results(path, identity, tuple(r for r in rows if r in reusable)).items():
            if key not in done:
                append_line(args.out, entry)
                done[key] = entry
    commit = git_commit()
    started = time.perf_counter()
    todo = [(config, r, tuple(row for row in rows if (row, r.conversation) not in done)) for r in requests]
    todo = [task for task in todo if task[2]]
    pairs = sorted({(r.hand, r.object_id) for _, r, missing in todo if "synthesis" in missing})
    for _ in _map(_synthesis_task, [(config, h, o) for h, o in pairs], args.workers, "synthesis cache", not args.quiet):
        pass
    unavailable: dict[str, str] = {}
    computed = 0
    for results in _map(_task, todo, args.workers, f"{args.split} requests", not args.quiet):
        for result in results:
            if "unavailable" in result:
                unavailable[result["row"]] = "not available: " + result["unavailable"]
                continue
            result["commit"] = commit
            append_line(args.out, result)
            computed += 1
            done[(result["row"], result["conversation"])] = result
    elapsed = time.perf_counter() - started
    wanted = {r.conversation for r in requests}
    results = [done[key] for key in sorted(done) if key[1] in wanted and key[0] in rows]
    atomic_write(args.out, "".join(json.dumps(e, sort_keys=True) + "\n" for e in [{"run": identity}] + results))
    commits = sorted({r.get("commit", "?") for r in results})
    load = os.getloadavg()
    print(f"# benchmarks/frontend.py at commit {commit}" + (f" (results from {', '.join(commits)})" if commits != [commit] else "")
          + f": model {args.model}, {args.dataset} split {args.split}, n = {len(requests)} requests (<= {args.per_cell} "
          f"per hand x level), seed {args.seed}, best-of-{args.num} ({args.best_of_n_order}, search {args.search_proposals} x {format_starts(args.search_starts)}"
          f"{f', {args.rounds} rounds' if args.rounds > 1 else ''}) at T {args.temperature}, "
          f"bootstrap "
          f"{args.resamples}; {elapsed:.0f} s for {computed} new results on {os.cpu_count()} cores, load "
          f"{load[0]:.1f}/{load[1]:.1f}/{load[2]:.1f}")
    table = aggregate.aggregate(results, args.resamples, args.seed)
    for group in (aggregate.ALL, *sorted({r.hand for r in requests})):
        print(f"\n{group}:\n" + aggregate.markdown_table(table, rows, group, unavailable))
    pairs = [tuple(item.split(":", 1)) for item in args.paired or DEFAULT_PAIRS]
    pairs = [pair for pair in pairs if len(pair) == 2 and set(pair) <= set(rows)]
    for key in (args.paired_key or ["intent"]) if pairs else ():
        print("\npaired differences (same requests; bootstrap over requests):\n"
              + aggregate.paired_table(results, pairs, key, args.resamples, args.seed))
    print("\ntime (wall, this machine; synthesis: the build of its (hand, object), shared by its requests):\n"
          + aggregate.timing_table(results, rows))
    print(f"\nper-request results: {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
