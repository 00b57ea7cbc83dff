"""The seed paper's ablations of the front end, at one stated CPU budget, scored on the test split.

    python benchmarks/ablations.py train base          # one variant (resumable; run several at once)
    python benchmarks/ablations.py train --all
    python benchmarks/ablations.py table --per-cell 15 --workers 2

Every variant is the recipe of the shipped tiny model (`configs/graspllm_tiny.yaml`: the tiny
Llama, the point encoder, Multi-GraspSet-mini, seed 0) at one step budget, with one thing changed:

    base          two stages (align ALIGN_STEPS, instruct INSTRUCT_STEPS), all conversation types,
                  384 bins, hand and scale tokens (the seed paper's full model)
    no_hand       answers carry no <hand_x> token; decoding is told the requested hand
    no_scale      no <scale_k> token after the point token
    one_stage     no align stage: instruct alone for ALIGN_STEPS + INSTRUCT_STEPS steps
    bins_128, bins_256, bins_512
                  that many bins per grasp value
    single_only   instruct on single-round grasp conversations only (no multi-round, no captions)

The budget is a quarter of tiny-mini's (961 + 3,962 steps): a variant trains in 12-20 minutes
on one core of this machine, so the table ranks recipes at this budget, not at convergence.
`table` scores each trained variant's raw proposal (greedy, no refinement: the seed paper's
setting) on the same seeded requests with `benchmarks/frontend.py`'s scoring (`lm_raw`), plus its
validation loss and bin accuracy; per-request results go to benchmarks/out/ablations/VARIANT.jsonl
(resumable) and the table prints the commit.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from graspopt.cli import UserError, positive_int, read_config, run_main  # noqa: E402

RECIPE = ROOT / "configs" / "graspllm_tiny.yaml"
ALIGN_STEPS, INSTRUCT_STEPS = 240, 990
ALIGN = {"name": "align", "epochs": 1, "learning_rate": 1.0e-3, "types": ["single_round"], "steps": ALIGN_STEPS}
INSTRUCT = {"name": "instruct", "epochs": 1, "learning_rate": 5.0e-4, "steps": INSTRUCT_STEPS}

# variant -> TrainConfig keys that differ from the base recipe at this budget
VARIANTS: dict[str, dict] = {
    "base": {},
    "no_hand": {"hand_token": False},
    "no_scale": {"scale_token": False},
    "one_stage": {"stages": [{**INSTRUCT, "steps": ALIGN_STEPS + INSTRUCT_STEPS}]},
    "bins_128": {"num_bins": 128},
    "bins_256": {"num_bins": 256},
    "bins_512": {"num_bins": 512},
    "single_only": {"stages": [ALIGN, {**INSTRUCT, "types": ["single_round"]}]},
}


def variant_config(name: str, runs: Path) -> dict:
    """The TrainConfig keys of one variant: the recipe, the budget, the variant's change."""
    if name not in VARIANTS:
        raise UserError(f"unknown variant {name!r}; variants: {', '.join(VARIANTS)}")
    values = read_config(RECIPE)
    values.update({"out": str(runs / name), "threads": 1, "stages": [ALIGN, INSTRUCT]})
    values.update(VARIANTS[name])
    return values


def train_variant(name: str, runs: Path, progress: bool) -> dict:
    from llm_frontend.train import config_from_dict, train

    config = config_from_dict(variant_config(name, runs), f"ablation {name}")
    if (Path(config.out) / "model" / "bundle.json").is_file():
        return json.loads((Path(config.out) / "metrics.json").read_text())
    return train(config, progress)


def train_seconds(run: Path) -> float:
    """Wall seconds of a run's optimisation steps (the last logged step of each stage)."""
    last: dict[str, float] = {}
    for line in (run / "train_log.jsonl").read_text().splitlines():
        entry = json.loads(line)
        if "seconds" in entry:
            last[entry["stage"]] = entry["seconds"]
    return sum(last.values())


def score_variant(name: str, runs: Path, args) -> list[dict]:
    """The variant's lm_raw results on the seeded requests (resumable per request)."""
    sys.path.insert(0, str(ROOT / "benchmarks"))
    import frontend

    from llm_frontend import comparison
    from llm_frontend.comparison import ComparisonConfig

    model = runs / name / "model"
    out = args.out / f"{name}.jsonl"
    out.parent.mkdir(parents=True, exist_ok=True)
    config = ComparisonConfig(str(model), str(args.dataset), "test", args.seed, 1, 0.8, 1, 1, 1,
                              str(args.out / "cache"), (), ())
    identity = config.identity()
    found, done = frontend.read_log(out)
    frontend.check_identity(found, identity, out)
    if found is None:
        frontend.append_line(out, {"run": identity})
    requests = comparison.sample_requests(args.dataset, "test", args.per_cell, args.seed)
    todo = [(config, r, ("lm_raw",)) for r in requests if ("lm_raw", r.conversation) not in done]
    for results in frontend._map(frontend._task, todo, args.workers, f"{name} requests", not args.quiet):
        for result in results:
            frontend.append_line(out, result)
            done[(result["row"], result["conversation"])] = result
    wanted = {r.conversation for r in requests}
    return [{**r, "row": name} for key, r in sorted(done.items()) if key[1] in wanted]


def print_table(names: list[str], runs: Path, args) -> None:
    from graspopt.provenance import git_commit
    from llm_frontend import aggregate

    results, extra = [], {}
    for name in names:
        results += score_variant(name, runs, args)
        metrics = json.loads((runs / name / "metrics.json").read_text())
        last = metrics.get("instruct") or metrics[list(metrics)[-1]]
        steps = sum(stage["steps"] for stage in metrics.values())
        extra[name] = (steps, train_seconds(runs / name), last["val_loss"], last["bin_accuracy"], last["bin_within_2"])
    table = aggregate.aggregate(results, args.resamples, args.seed)
    print(f"# benchmarks/ablations.py at commit {git_commit()}: recipe {RECIPE.name}, "
          f"budget align {ALIGN_STEPS} + instruct {INSTRUCT_STEPS} steps (batch 16, 1 thread), "
          f"raw greedy proposals on the test split, n = {len(results) // max(1, len(names))} requests per variant "
          f"(<= {args.per_cell} per hand x level), seed {args.seed}, bootstrap {args.resamples}\n")
    print("| variant | steps | train s | val loss | bin acc | bin +-2 |")
    print("|---|---|---|---|---|---|")
    for name in names:
        steps, seconds, loss, exact, near = extra[name]
        print(f"| {name} | {steps} | {seconds:.0f} | {loss:.3f} | {100 * exact:.1f} % | {100 * near:.1f} % |")
    print("\n" + aggregate.markdown_table(table, names, aggregate.ALL))
    pairs = [(name, "base") for name in names if name != "base"] if "base" in names else []
    for key in ("cd_cm", "part", "suc") if pairs else ():
        print(f"\npaired against base ({key}; same requests, bootstrap over requests):\n"
              + aggregate.paired_table(results, pairs, key, args.resamples, args.seed))


@run_main
def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python benchmarks/ablations.py", description=__doc__.split("\n\n")[0],
                                     epilog=__doc__.split("\n\n", 1)[1], formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("command", choices=("train", "table"))
    parser.add_argument("variants", nargs="*", help=f"of: {', '.join(VARIANTS)} (default: all)")
    parser.add_argument("--runs", type=Path, default=ROOT / "runs" / "ablations", help="one run folder per variant")
    parser.add_argument("--dataset", type=Path, default=ROOT / "data" / "multigraspset_mini")
    parser.add_argument("--per-cell", type=positive_int, default=15, help="table: requests per (hand, level)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--workers", type=positive_int, default=1)
    parser.add_argument("--resamples", type=positive_int, default=1000)
    parser.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "out" / "ablations")
    parser.add_argument("--quiet", action="store_true")
    args = parser.parse_args(argv)
    names = args.variants or list(VARIANTS)
    for name in names:
        variant_config(name, args.runs)  # unknown names fail before any work
    if args.command == "train":
        for name in names:
            started = time.perf_counter()
            metrics = train_variant(name, args.runs, not args.quiet)
            print(f"{name}: {json.dumps(metrics)} ({time.perf_counter() - started:.0f} s)")
        return 0
    missing = [n for n in names if not (args.runs / n / "model" / "bundle.json").is_file()]
    if missing:
        raise UserError(f"not trained yet: {', '.join(missing)} (python benchmarks/ablations.py train {' '.join(missing)})")
    print_table(names, args.runs, args)
    return 0


if __name__ == "__main__":
    sys.exit(main())
