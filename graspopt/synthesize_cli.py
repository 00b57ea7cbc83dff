"""`python -m graspopt.synthesize`: the command line of grasp synthesis (`graspopt.synthesize`).

Argument parsing, the YAML config merge, the object references a user may give, and the per-hand
table; the work itself is `graspopt.synthesize.synthesize`.
"""

from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path

from graspopt.cli import (UserError, check_output_path, check_typed_values, existing_dir, positive_int, read_config,
                          run_main)
from graspopt.runstate import RunStateError
from graspopt.synthesize import SynthesisConfig, check_request, hand_limits, synthesize

def _parse_contacts(text: str | None) -> dict[str, str] | None:
    if not text:
        return None
    pairs = {}
    for item in text.split(","):
        if ":" not in item:
            raise ValueError(f"--contacts expects finger:part,finger:part; got '{item}'")
        finger, part = item.split(":", 1)
        pairs[finger.strip()] = part.strip()
    return pairs


def object_refs(spec, seed: int) -> list[str]:
    """Object references from a CLI string ("mug,can", ids, paths) or a config mapping
    ``{categories: all | [names], seeds: [..] | N}`` (N: seeds 0..N-1)."""
    from graspopt import objects

    if isinstance(spec, dict):
        categories = objects.list_categories() if spec.get("categories", "all") == "all" else list(spec["categories"])
        seeds = spec.get("seeds", 1)
        seeds = list(range(seeds)) if isinstance(seeds, int) else list(seeds)
        return [objects.make_object(category, s).object_id for category in categories for s in seeds]
    refs = []
    for ref in (spec if isinstance(spec, list) else str(spec).split(",")):
        ref = str(ref).strip()
        refs.append(ref if Path(ref).exists() else objects.load_object(ref, seed=seed).object_id)
    return refs


def per_hand_table(rows: list[dict]) -> str:
    """Attempts, verified, kept, yield and CPU seconds per verified grasp, per hand."""
    totals: dict[str, dict[str, float]] = {}
    for row in rows:
        total = totals.setdefault(row["hand"], {"objects": 0, "attempts": 0, "verified": 0, "kept": 0, "cpu_s": 0.0})
        total["objects"] += 1
        for key in ("attempts", "verified", "kept", "cpu_s"):
            total[key] += row.get(key, 0)
    lines = [f"{'hand':<10} {'objects':>7} {'attempts':>8} {'verified':>8} {'kept':>6} {'yield':>6} {'cpu s/grasp':>11}"]
    for hand, t in totals.items():
        rate = t["verified"] / t["attempts"] if t["attempts"] else float("nan")
        per = t["cpu_s"] / t["verified"] if t["verified"] else float("nan")
        lines.append(f"{hand:<10} {t['objects']:>7} {t['attempts']:>8} {t['verified']:>8} {t['kept']:>6} "
                     f"{rate * 100:>5.1f}% {per:>11.2f}")
    return "\n".join(lines)


@run_main
def main(argv: list[str] | None = None) -> int:
    from graspopt.protocols import protocol_names

    parser = argparse.ArgumentParser(
        prog="python -m graspopt.synthesize",
        description="Synthesize verified grasps (Drake NLP + force-closure QP + simulated lift). Resumable: "
                    "run the same command again to continue (a different config on the same --out is refused; "
                    "raising --num or --max-batches extends the build).",
        epilog="examples:\n  python -m graspopt.synthesize --hand all --object mug --num 5 --seed 0 --out out/mug\n"
               "  python -m graspopt.synthesize --config configs/multigraspset_mini.yaml --workers 2",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--config", type=Path, help="YAML file whose keys are these options (CLI flags override)")
    parser.add_argument("--hand", default="all", help="hand name, comma list, or 'all'")
    parser.add_argument("--object", default="mug", help="library id, category, comma list, or mesh path")
    parser.add_argument("--num", type=positive_int, default=5, help="verified grasps per (hand, object)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, help="output folder (resumable)")
    parser.add_argument("--part", help="only grasps whose contacts lie on this part")
    parser.add_argument("--contacts", help="required contacts, e.g. thumb:handle,index:handle")
    parser.add_argument("--attempts-per-batch", type=positive_int, default=SynthesisConfig.attempts_per_batch)
    parser.add_argument("--max-batches", type=positive_int, default=SynthesisConfig.max_batches)
    parser.add_argument("--protocol", default="lift", choices=protocol_names(), help="verification protocol")
    parser.add_argument("--workers", type=positive_int, default=1, help="local worker processes")
    parser.add_argument("--backend", choices=("local", "ray"), default="local")
    parser.add_argument("--address", help="Ray cluster address (with --backend ray)")
    parser.add_argument("--hand-dir", action="append", default=[], type=existing_dir, help="extra folder of hand models")
    parser.add_argument("--collect", action="store_true",
                        help="synthesize nothing; write grasps.jsonl and summary.json from the shards already in --out")
    parser.add_argument("--quiet", action="store_true")
    parser.set_defaults(per_hand=None)  # config-file only: {hand: {num: N, max_batches: M}}
    args = parser.parse_args(argv)
    objects_spec = args.object
    if args.config is not None:
        values = read_config(args.config)  # UserError if missing or not a YAML mapping
        unknown = set(values) - {action.dest for action in parser._actions} - {"per_hand"}
        if unknown:
            raise UserError(f"{args.config}: unknown keys {sorted(unknown)}")
        check_typed_values(parser, values, str(args.config))
        objects_spec = values.pop("object", objects_spec)
        parser.set_defaults(**{k: (Path(v) if k == "out" else v) for k, v in values.items()})
        args = parser.parse_args(argv)
        if any(a.startswith("--object") for a in (argv or sys.argv[1:])):
            objects_spec = args.object
    if args.out is None:
        raise UserError("--out is required (or `out:` in --config)")
    check_output_path(args.out, "dir")
    args.hand_dir = [str(d) for d in args.hand_dir]
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    from graspopt import hands

    try:
        hand_names = hands.list_hands(args.hand_dir) if args.hand == "all" else [h.strip() for h in str(args.hand).split(",")]
        for name in hand_names:
            hands.load_hand_spec(name, extra_dirs=args.hand_dir)
        refs = object_refs(objects_spec, args.seed)
        config = SynthesisConfig(
            attempts_per_batch=args.attempts_per_batch, max_batches=args.max_batches, protocol=args.protocol,
            part=args.part, contacts=_parse_contacts(args.contacts),
        )
        per_hand = args.per_hand or {}
        hand_limits(hands.list_hands(args.hand_dir), args.num, args.max_batches, per_hand)  # checks names, values
        per_hand = {h: v for h, v in per_hand.items() if h in hand_names}
        if not args.collect:
            check_request(hand_names, refs, config, tuple(args.hand_dir))
    except ValueError as error:
        raise UserError(str(error)) from None
    try:
        summary = synthesize(hand_names, refs, args.num, args.seed, args.out, config, args.workers, args.backend,
                             args.address, tuple(args.hand_dir), progress=not args.quiet, compute=not args.collect,
                             per_hand=per_hand)
    except RunStateError as error:
        raise UserError(str(error)) from None
    print(per_hand_table(summary["rows"]))
    for row in summary["rows"]:
        if row.get("reason"):
            print(f"no grasp of {row['hand']} on {row['object']}: {row['reason']}")
    print(f"wrote {args.out / 'grasps.jsonl'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
