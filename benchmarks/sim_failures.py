"""Why candidates that pass static acceptance fail the lift simulation: collect, classify, tabulate.

    python benchmarks/sim_failures.py --objects book,flashlight,knife --hands all [--press constraint] --out /tmp/simfail/diag

Runs the ordinary synthesis attempts (`graspopt.attempt.run_batch`, batch 0, seed 0, one batch of
8 attempts per (hand, object)) and records every candidate that reaches the simulated lift: its
verification result (phase and reason), what the squeeze left (per-finger contact force in the
simulation, how far the squeeze moved the object) and cheap static features of the candidate
(`static_features`). The verifier itself is not changed: it is wrapped to read its state after
the squeeze. Writes ``candidates.jsonl`` and prints the failure classes and, per feature bucket,
the lift pass rate. ``--table-only`` re-reads an existing ``candidates.jsonl``.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from common import table, wilson_interval  # noqa: E402

from graspopt import hands, objects  # noqa: E402
from graspopt.candidate import LiftScreenConfig, lift_score, static_features  # noqa: E402
from graspopt.verification import Verifier  # noqa: E402


def failure_class(reason: str) -> str:
    """The phase/symptom class of a verification reason ("" = passed)."""
    if not reason:
        return "passed"
    for prefix, label in (("penetrating at start", "penetrating at start"),
                          ("pushed away while squeezing", "pushed away by the squeeze"),
                          ("no contact after squeeze", "no contact after squeeze"),
                          ("slipped during lift", "slipped: lift (gravity + 10 cm rise)"),
                          ("slipped during hold", "slipped: hold"),
                          ("simulation diverged", "simulation diverged")):
        if reason.startswith(prefix):
            return label
    if reason.startswith("slipped under"):
        return "slipped: shake " + reason.split()[2]
    return reason


def squeeze_symptom(row: dict) -> str:
    """What the squeeze left, for a candidate that slipped under a load: fingers that touched
    statically but carry no force after the squeeze, and mu * total normal force vs the weight."""
    forces = row.get("sim_finger_forces_N", {})
    pressing = sum(1 for finger, force in forces.items() if finger != "palm" and force > 0.05)
    grip = 0.6 * sum(forces.values()) / max(row.get("weight_N", 1.0), 1e-9)
    lost = pressing < row["contact_fingers"]
    weak = grip < 3.0
    if lost and weak:
        return "lost a finger's contact in the squeeze, mu * grip force < 3 x weight"
    if lost:
        return "lost a finger's contact in the squeeze, grip force >= 3 x weight"
    if weak:
        return "kept every contact, mu * grip force < 3 x weight"
    return "kept every contact, grip force >= 3 x weight"


def symptom_table(rows: list[dict]) -> str:
    """Slipped candidates by load (lift/hold vs shake) and squeeze symptom."""
    slipped = [r for r in rows if r["class"].startswith("slipped")]
    counts: dict[tuple[str, str], int] = {}
    for row in slipped:
        load = "lift/hold" if "lift" in row["class"] or "hold" in row["class"] else "shake"
        key = (squeeze_symptom(row), load)
        counts[key] = counts.get(key, 0) + 1
    symptoms = sorted({key[0] for key in counts})
    body = [[label, counts.get((label, "lift/hold"), 0), counts.get((label, "shake"), 0)] for label in symptoms]
    return table(["after the squeeze (simulation)", "slipped in lift/hold", "slipped in shake"], body)


class _Recorder:
    """Wraps `Verifier._squeeze` / `Verifier.verify` (class level) to record the squeeze state."""

    def __init__(self):
        self.squeeze: dict = {}
        self.rows: list[dict] = []
        self.context: dict = {}
        self._original_squeeze = Verifier._squeeze
        self._original_verify = Verifier.verify

    def install(self) -> None:
        recorder = self

        def squeeze(verifier, start, target, X_rest=None):
            recorder._original_squeeze(verifier, start, target, X_rest)
            if verifier.protocol.name == "lift" and not recorder.squeeze:
                recorder.squeeze = squeeze_state(verifier)

        def verify(verifier, X_OH, q):
            recorder.squeeze = {}
            result = recorder._original_verify(verifier, X_OH, q)
            if verifier.protocol.name == "lift" and recorder.context:
                recorder.rows.append({**recorder.context, "passed": bool(result.passed), "reason": result.reason,
                                      "class": failure_class(result.reason), "sim_time_s": result.sim_time_s,
                                      "contacts_after_squeeze": result.contacts_after_squeeze,
                                      "X_OH": X_OH.GetAsMatrix4().tolist(), "q": [float(v) for v in q],
                                      "phases": [vars(p) for p in result.phases], **recorder.squeeze})
            return result

        Verifier._squeeze = squeeze
        Verifier.verify = verify


def squeeze_state(verifier: Verifier) -> dict:
    """Per-finger normal force (N) on the object after the squeeze, the object's weight (N)."""
    plant = verifier.scene.plant
    results = plant.get_contact_results_output_port().Eval(verifier.plant_context)
    object_index = verifier.object_body.index()
    forces: dict[str, float] = {}
    for i in range(results.num_point_pair_contacts()):
        info = results.point_pair_contact_info(i)
        a, b = info.bodyA_index(), info.bodyB_index()
        if (a == object_index) == (b == object_index):
            continue
        other = plant.get_body(b if a == object_index else a)
        finger = verifier.spec.finger_of_link(other.name()) or "palm"
        normal = np.asarray(info.point_pair().nhat_BA_W)
        forces[finger] = forces.get(finger, 0.0) + abs(float(np.asarray(info.contact_force()) @ normal))
    return {"sim_finger_forces_N": forces, "weight_N": float(verifier.object.mass_kg * 9.81)}


def collect(hand_names: list[str], categories: list[str], out: Path, config=None) -> list[dict]:
    """Run batch 0 of every (hand, object) with ``config`` (a `graspopt.synthesize.SynthesisConfig`;
    None: the default) and return the candidates that reached the lift."""
    from graspopt.attempt import BatchTask, _tools, run_batch
    from graspopt.synthesize import SynthesisConfig

    recorder = _Recorder()
    recorder.install()
    config = config or SynthesisConfig()
    path = out / "candidates.jsonl"
    out.mkdir(parents=True, exist_ok=True)
    with path.open("w") as handle:
        for hand in hand_names:
            for category in categories:
                ref = objects.make_object(category, 0).object_id
                task = BatchTask(hand, ref, 0, 0, config)
                bench = _tools(task)[3]
                original = bench.analyzer.measure

                def measure(X_OH, q, _bench=bench, _hand=hand, _category=category, **kw):
                    measured = original(X_OH, q, **kw)
                    recorder.context = {"hand": _hand, "object": _category,
                                        **static_features(_bench, X_OH, q, measured)}
                    return measured

                bench.analyzer.measure = measure
                try:
                    stats = run_batch(task)["stats"]
                finally:
                    bench.analyzer.measure = original
                for row in recorder.rows:
                    handle.write(json.dumps(row) + "\n")
                handle.flush()
                print(f"{hand} {category}: {stats['failed_verification']} failed sim, {stats['verified']} verified, "
                      f"{len(recorder.rows)} recorded", flush=True)
                recorder.rows = []
    return [json.loads(line) for line in path.read_text().splitlines() if line]


def class_table(rows: list[dict]) -> str:
    classes = sorted({row["class"] for row in rows})
    hand_names = sorted({row["hand"] for row in rows})
    body = []
    for label in classes:
        counts = [sum(1 for r in rows if r["hand"] == h and r["class"] == label) for h in hand_names]
        body.append([label, *counts, sum(counts)])
    body.append(["all reaching the lift", *[sum(1 for r in rows if r["hand"] == h) for h in hand_names], len(rows)])
    return table(["class", *hand_names, "all"], body)


def bucket_table(rows: list[dict], feature: str, edges: list[float]) -> list[list]:
    """Rows [feature, bucket, n, passed, pass rate [CI]] for ``edges`` (buckets [e_i, e_i+1))."""
    values = np.array([float(r[feature]) for r in rows])
    passed = np.array([bool(r["passed"]) for r in rows])
    body = []
    bounds = [-np.inf, *edges, np.inf]
    for low, high in zip(bounds[:-1], bounds[1:]):
        mask = (values >= low) & (values < high)
        n, k = int(mask.sum()), int(passed[mask].sum())
        if n == 0:
            continue
        lo, hi = wilson_interval(k, n)
        label = f"< {high:g}" if low == -np.inf else (f">= {low:g}" if high == np.inf else f"[{low:g}, {high:g})")
        body.append([feature, label, n, k, f"{100 * k / n:.0f}% [{100 * lo:.0f}-{100 * hi:.0f}]"])
    return body


FEATURE_BUCKETS = {
    "epsilon": [1e-9, 0.02, 0.06],
    "fc_residual": [1e-6, 0.1, 0.2],
    "contact_fingers": [2, 3, 4],
    "normal_imbalance": [0.3, 0.6, 0.8],
    "wrench_energy": [0.1, 0.3, 0.6],
    "min_finger_travel_rad": [0.05, 0.15, 0.29],
    "fingers_without_travel": [1, 2],
    "max_opposition": [0.0, 0.5, 0.87],
    "min_free_distance_mm": [1.0, 3.0, 6.0],
    "near_links": [1, 3, 6],
    "min_press": [0.0, 0.3, 0.6],
    "pressing_fingers": [1, 2, 3],
    "squeeze_imbalance": [0.2, 0.4, 0.6],
    "lift_score": [1, 2, 3, 4],
}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--objects", default="book,flashlight,knife,ladle,pan,spray_bottle,teapot,wine_glass")
    parser.add_argument("--hands", default="all")
    parser.add_argument("--out", type=Path, default=Path("/tmp/simfail/diag"))
    parser.add_argument("--table-only", action="store_true")
    parser.add_argument("--press", choices=("none", "constraint", "cost"), default="none",
                        help="ProgramConfig.press (graspopt.press) for the attempts")
    parser.add_argument("--press-cosine", type=float, default=0.5, help="ProgramConfig.press_cosine")
    args = parser.parse_args()
    hand_names = hands.list_hands() if args.hands == "all" else args.hands.split(",")
    if args.table_only:
        rows = [json.loads(line) for line in (args.out / "candidates.jsonl").read_text().splitlines() if line]
    else:
        from graspopt.synthesis import ProgramConfig
        from graspopt.synthesize import SynthesisConfig

        program = ProgramConfig(press=args.press, press_cosine=args.press_cosine)
        rows = collect(hand_names, args.objects.split(","), args.out, SynthesisConfig(program=program))
    screen = LiftScreenConfig()
    for row in rows:
        row["lift_score"] = lift_score(row, screen)[0]
    print(f"\n## failure classes ({len(rows)} candidates reached the lift)")
    print(class_table(rows))
    print("\n## slipped candidates by squeeze symptom")
    print(symptom_table(rows))
    print("\n## lift pass rate per static-feature bucket")
    body = []
    for feature, edges in FEATURE_BUCKETS.items():
        body += bucket_table(rows, feature, edges)
    print(table(["feature", "bucket", "n", "passed", "pass rate [95% CI]"], body))
    print(f"\nmean simulated time: passing {np.mean([r['sim_time_s'] for r in rows if r['passed']]):.2f} s, "
          f"failing {np.mean([r['sim_time_s'] for r in rows if not r['passed']]):.2f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
