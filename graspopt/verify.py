"""Command line: verify grasp records in simulation and write the results.

    python -m graspopt.verify GRASPS.jsonl --out RESULTS.jsonl [--protocol lift] [--workers N]

Each output line is the input record with ``metrics.verification`` (pass/fail, reason, per-phase
motion, times) and the static metrics (penetration, contacts, force closure). Bad input lines are
reported with their line number and skipped; the output file is written atomically.
"""

from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path

from graspopt import evaluate
from graspopt.batch import map_records, write_results
from graspopt.cli import check_output_path, configure_logging, existing_dir, positive_int, run_main
from graspopt.record import RecordError, record_from_dict, record_to_dict, validate_record
from graspopt.protocols import PREGRASP_SUFFIX, protocol_names

LOG = logging.getLogger("graspopt.verify")

def verify_record(record, bench, protocol: str = "lift"):
    """Verify one grasp record by simulation; the library form of ``python -m graspopt.verify``.

    Args:
        record: a `graspopt.record.GraspRecord` (object frame O, metres, wxyz).
        bench: the `graspopt.scenecache.SceneCache` of the record's hand and object (the
            yardstick only: no grasp program is built).
        protocol: a protocol name (`graspopt.protocols.protocol_names`).

    Returns:
        The record with ``metrics.verification`` and the static metrics (penetration, contacts,
        force closure) measured at its pose.

    Raises:
        RecordError / ValueError: the record does not fit its hand or object, or the protocol is unknown.
    """
    validate_record(record, bench.spec, bench.object.part_names)
    q = bench.spec.joint_vector(record.joints)
    X_OH = record.X_OH()
    result = bench.verifier(protocol).verify(X_OH, q)
    metrics = dict(record.metrics)
    metrics.update(bench.analyzer.measure(X_OH, q))
    metrics["verification"] = result.to_json()
    return record.with_updates(metrics=metrics)


def verify_one(task: tuple[int, dict, str, tuple[str, ...]]) -> tuple[int, dict | None, str | None]:
    """Worker adapter of `verify_record` for `graspopt.batch.map_records`: (line, record dict,
    protocol, hand_dirs) -> (line, output record dict or None, error or None)."""
    from graspopt.scenecache import get_scene_cache

    line_number, data, protocol, hand_dirs = task
    try:
        record = record_from_dict(data)
        bench = get_scene_cache(record.hand, record.object, None, hand_dirs)
        return line_number, record_to_dict(verify_record(record, bench, protocol)), None
    except (RecordError, ValueError, FileNotFoundError) as error:
        return line_number, None, str(error)


@run_main
def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m graspopt.verify",
        description="Verify grasp records (JSONL, docs/grasp_record.md) by simulated lift in Drake.",
        epilog="example: python -m graspopt.verify grasps.jsonl --out results.jsonl --protocol lift --workers 2",
    )
    parser.add_argument("grasps", type=Path, help="input JSONL of grasp records")
    parser.add_argument("--out", type=Path, required=True, help="output JSONL (written atomically)")
    parser.add_argument("--protocol", default="lift", choices=protocol_names(),
                        help="verification protocol; NAME+pregrasp executes open-then-close from a pre-grasp")
    parser.add_argument("--from-pregrasp", action="store_true",
                        help="execute each grasp as a robot would: fingers open, wrist backed off along the "
                             "approach, move in, close (same as --protocol NAME+pregrasp)")
    parser.add_argument("--workers", type=positive_int, default=1, help="local worker processes")
    parser.add_argument("--hand-dir", action="append", default=[], type=existing_dir, help="extra folder of hand models")
    parser.add_argument("--quiet", action="store_true", help="no progress bar and no INFO log lines (warnings and errors still print)")
    args = parser.parse_args(argv)
    check_output_path(args.out, "file")
    configure_logging(args.quiet)
    if args.from_pregrasp and not args.protocol.endswith(PREGRASP_SUFFIX):
        args.protocol += PREGRASP_SUFFIX

    try:
        results, errors = map_records(args.grasps, verify_one, (args.protocol, tuple(map(str, args.hand_dir))),
                                      args.workers, "verify", progress=not args.quiet)
    except RecordError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    write_results(args.out, results, errors, args.grasps)
    print(evaluate.format_table(evaluate.summarize(results)))
    print(f"wrote {len(results)} results to {args.out}; skipped {len(errors)} bad lines")
    return 0


if __name__ == "__main__":
    sys.exit(main())
