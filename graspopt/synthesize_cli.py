"""`python -m graspopt.synthesize`: the command line of grasp synthesis (`graspopt.synthesize`).

Argument parsing, the YAML config merge, the object references a user may give, and the per-hand
table; the work itself is `graspopt.synthesize.synthesize`. A ``--config`` file is read once, typed
(`graspopt.configfile.load_config` into `SynthesizeRun` and `SynthesisConfig`), and the flags given
on the command line override its keys.
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any, Literal

from graspopt.cli import (UserError, check_output_path, check_typed_values, configure_logging, existing_dir,
                          margin_or_none, non_negative_float_or_none, positive_int, read_config, run_main)
from graspopt.configfile import load_config
from graspopt.runstate import RunStateError, has_shards
from graspopt.synthesize import STARTS, SynthesisConfig, check_request, hand_limits, synthesize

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


def _mesh_file_hint(error: Exception, spec) -> str:
    """For a mesh file synthesize could not take as it is: how to import it with a scale or repair
    (synthesize reads a file in metres, unrepaired); "" otherwise."""
    from graspopt.objects import ObjectError

    files = [] if isinstance(spec, dict) else [ref for ref in _listed_refs(spec) if Path(ref).is_file()]
    if not isinstance(error, ObjectError) or not files:
        return ""
    from graspopt.objects import import_first_hint

    return " " + import_first_hint(files[0], "synthesize reads a mesh file in metres, as it is")


def object_refs(spec, seed: int) -> list[str]:
    """Object references from a CLI string ("mug,can", ids, paths) or a config mapping
    ``{categories: all | [names], seeds: [..] | N}`` (N: seeds 0..N-1)."""
    from graspopt import objects

    if isinstance(spec, dict):
        categories = objects.list_categories() if spec.get("categories", "all") == "all" else list(spec["categories"])
        seeds = spec.get("seeds", 1)
        seeds = list(range(seeds)) if isinstance(seeds, int) else list(seeds)
        return [objects.make_object(category, s).object_id for category in categories for s in seeds]
    return [ref if Path(ref).exists() else objects.load_object(ref, seed=seed).object_id for ref in _listed_refs(spec)]


def _listed_refs(spec) -> list[str]:
    """The object references of a CLI string ("mug,can") or a config list, stripped."""
    return [str(ref).strip() for ref in (spec if isinstance(spec, list) else str(spec).split(","))]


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
        rate = f"{t['verified'] / t['attempts'] * 100:>5.1f}%" if t["attempts"] else f"{'-':>6}"
        per = f"{t['cpu_s'] / t['verified']:>11.2f}" if t["verified"] else f"{'-':>11}"  # no grasp: no cost per grasp
        lines.append(f"{hand:<10} {t['objects']:>7} {t['attempts']:>8} {t['verified']:>8} {t['kept']:>6} {rate} {per}")
    return "\n".join(lines)


@dataclass(frozen=True)
class SynthesizeRun:
    """What a synthesize command runs besides its `SynthesisConfig`: the keys of a ``--config``
    file (and the flags) that are not `SynthesisConfig` fields. Defaults are the command's.

    Attributes:
        hand: hand name, comma list, or "all".
        object: library id, category, comma list or mesh path; in a file also a list, or a
            mapping ``{categories: all | [names], seeds: [..] | N}`` (`object_refs`).
        num: verified grasps per (hand, object).
        out: output folder (resumable); required.
        per_hand: ``{hand: {num: N, max_batches: M}}`` overrides (file only).
        workers / backend / address: where batches run (`graspopt.scheduler`).
        hand_dir: extra folders of hand models.
        collect: synthesize nothing; write the outputs from the shards already in ``out``.
    """

    hand: str = "all"
    object: str | list[str] | dict[str, Any] = "mug"
    num: int = 5
    seed: int = 0
    out: Path | None = None
    per_hand: dict[str, dict[str, int]] | None = None
    workers: int = 1
    backend: Literal["local", "ray"] = "local"
    address: str | None = None
    hand_dir: tuple[str, ...] = ()
    collect: bool = False
    quiet: bool = False


def protocol_list(text: str) -> tuple[str, ...]:
    """"dexgraspbench,lift+pregrasp" -> the protocol names, each one `protocol_names` knows."""
    from graspopt.protocols import protocol_names

    names = tuple(filter(None, (name.strip() for name in text.split(","))))
    unknown = [name for name in names if name not in protocol_names()]
    if unknown or not names:
        raise argparse.ArgumentTypeError(f"{text!r}: want comma-separated protocols from {', '.join(protocol_names())}")
    return names


def build_parser() -> argparse.ArgumentParser:
    """The command's flags; none has a default here (`argparse.SUPPRESS`): what is not given
    comes from ``--config`` or the dataclasses' defaults (`SynthesizeRun`, `SynthesisConfig`)."""
    from graspopt.protocols import protocol_names
    from graspopt.scheduler import BACKENDS

    parser = argparse.ArgumentParser(
        prog="python -m graspopt.synthesize",
        description="Synthesize verified grasps (Drake NLP + force-closure QP + simulated lift). Resumable: "
                    "run the same command again to continue (a different config on the same --out is refused; "
                    "raising --num or --max-batches extends the build).",
        epilog="examples:\n  python -m graspopt.synthesize --hand all --object mug --num 5 --seed 0 --out out/mug\n"
               "  python -m graspopt.synthesize --config configs/multigraspset_mini.yaml --workers 2\n"
               "A --config file's keys are these options' names (attempts_per_batch, ...) and any other "
               "SynthesisConfig field (program: {...}, antipodal: {...}, starts, ...); flags override it.",
        formatter_class=argparse.RawDescriptionHelpFormatter, argument_default=argparse.SUPPRESS,
    )
    parser.add_argument("--config", type=Path, help="YAML file whose keys are these options (CLI flags override)")
    parser.add_argument("--hand", help="hand name, comma list, or 'all' (default all)")
    parser.add_argument("--object", help="library id, category, comma list, or mesh path (default mug)")
    parser.add_argument("--num", type=positive_int, help="verified grasps per (hand, object) (default 5)")
    parser.add_argument("--seed", type=int, help="default 0")
    parser.add_argument("--out", type=Path, help="output folder (resumable)")
    parser.add_argument("--part", help="only grasps whose contacts lie on this part")
    parser.add_argument("--contacts", help="required contacts, e.g. thumb:handle,index:handle")
    parser.add_argument("--attempts-per-batch", type=positive_int,
                        help=f"default {SynthesisConfig.attempts_per_batch}")
    parser.add_argument("--max-batches", type=positive_int, help=f"default {SynthesisConfig.max_batches}")
    parser.add_argument("--protocol", choices=protocol_names(), help="verification protocol (default lift)")
    parser.add_argument("--also-protocols", type=protocol_list, metavar="P[,P]",
                        help="kept grasps must also pass these protocols, after --protocol (e.g. dexgraspbench); a "
                             "candidate failing one counts as failing verification and the next is simulated")
    parser.add_argument("--keep-within", type=margin_or_none, metavar="METRES,DEGREES",
                        help="keep only grasps whose object stays within this translation and rotation over the "
                             "protocol's load phases, a margin inside its pass limits (lift: 0.02,15), e.g. 0.01,10; "
                             "a candidate outside it counts as failing and the next is simulated (default none)")
    parser.add_argument("--min-epsilon", type=non_negative_float_or_none, metavar="EPS",
                        help="keep only grasps whose Ferrari-Canny epsilon, measured over the contact regions, "
                             "exceeds EPS (default 0: force closure proper); 'none' turns the test off, so the "
                             "force-closure QP residual alone decides (the program before session 19)")
    parser.add_argument("--starts", choices=STARTS,
                        help="how attempts start: auto (default: each hand spec's synthesis_starts), surface, "
                             "antipodal, or both (the candidate screen picks)")
    parser.add_argument("--workers", type=positive_int, help="local worker processes (default 1)")
    parser.add_argument("--backend", choices=BACKENDS, help="default local")
    parser.add_argument("--address", help="Ray cluster address (with --backend ray)")
    parser.add_argument("--hand-dir", action="append", type=existing_dir, help="extra folder of hand models")
    parser.add_argument("--collect", action="store_true",
                        help="synthesize nothing; write grasps.jsonl and summary.json from the shards already in --out")
    parser.add_argument("--quiet", action="store_true", help="no progress bar and no INFO log lines (warnings and errors still print)")
    return parser


def read_options(argv: list[str] | None) -> tuple[SynthesizeRun, SynthesisConfig]:
    """The run and the config from ``--config`` (if given) overridden by the flags given.

    Raises:
        UserError: a file key that is neither a flag nor a `SynthesisConfig` field, a value of
            the wrong type or out of range, a bad ``contacts`` string.
    """
    parser = build_parser()
    flags = vars(parser.parse_args(argv))
    path = flags.pop("config", None)
    values = read_config(path) if path is not None else {}  # UserError if missing or not a YAML mapping
    where = str(path) if path is not None else "command line"
    run_keys = {f.name for f in fields(SynthesizeRun)}
    config_keys = {f.name for f in fields(SynthesisConfig)}
    unknown = set(values) - run_keys - config_keys
    if unknown:
        raise UserError(f"{where}: unknown keys {sorted(unknown)}")
    check_typed_values(parser, values, where)  # the flags' range and choice checks, for the file's values
    hand_dirs = [*values.get("hand_dir", []), *flags.pop("hand_dir", [])]  # flags add to the file's folders
    values = {**values, **flags, **({"hand_dir": [str(d) for d in hand_dirs]} if hand_dirs else {})}
    if isinstance(values.get("contacts"), str):
        try:
            values["contacts"] = _parse_contacts(values["contacts"])
        except ValueError as error:
            raise UserError(str(error)) from None
    run = load_config({k: v for k, v in values.items() if k in run_keys}, SynthesizeRun, where)
    config = load_config({k: v for k, v in values.items() if k in config_keys}, SynthesisConfig, where)
    return run, config


@run_main
def main(argv: list[str] | None = None) -> int:
    args, config = read_options(argv)
    if args.out is None:
        raise UserError("--out is required (or `out:` in --config)")
    check_output_path(args.out, "dir")
    if args.collect and not has_shards(Path(args.out)):
        raise UserError(f"--collect: {args.out} holds no batch shards to collect; run without --collect first")
    if args.address and args.backend != "ray":
        raise UserError(f"--address {args.address} is a Ray cluster address: pass --backend ray with it")
    configure_logging(args.quiet)
    from graspopt import hands

    hand_dir = list(args.hand_dir)
    try:
        hand_names = hands.list_hands(hand_dir) if args.hand == "all" else [h.strip() for h in str(args.hand).split(",")]
        for name in hand_names:
            hands.load_hand_spec(name, extra_dirs=hand_dir)
        refs = object_refs(args.object, args.seed)
        per_hand = args.per_hand or {}
        hand_limits(hands.list_hands(hand_dir), args.num, config.max_batches, per_hand)  # checks names, values
        per_hand = {h: v for h, v in per_hand.items() if h in hand_names}
        if not args.collect:
            check_request(hand_names, refs, config, tuple(hand_dir))
    except ValueError as error:
        raise UserError(str(error) + _mesh_file_hint(error, args.object)) from None
    try:
        summary = synthesize(hand_names, refs, args.num, args.seed, args.out, config, args.workers, args.backend,
                             args.address, tuple(hand_dir), progress=not args.quiet, compute=not args.collect,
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
