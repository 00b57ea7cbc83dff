"""The command lines: documented inputs work, user mistakes get one line and exit code 2."""

import json
from pathlib import Path

import pytest

import graspopt  # noqa: F401
from graspopt import evaluate, hands, refine, synthesize, verify, viz

EXAMPLE = Path(__file__).resolve().parents[1] / "docs" / "examples" / "grasps.jsonl"


def test_hands_json_lists_the_five_hands_with_their_counts(capsys):
    assert hands.main(["--json"]) == 0
    registry = {entry["name"]: entry for entry in json.loads(capsys.readouterr().out)}
    counts = {name: (entry["num_finger_joints"], entry["num_independent_dof"]) for name, entry in registry.items()}
    assert counts == {"allegro": (16, 16), "shadow": (22, 18), "barrett": (8, 4), "jaco": (6, 3), "panda": (2, 1)}


@pytest.fixture(scope="module")
def verified(tmp_path_factory):
    out = tmp_path_factory.mktemp("verify") / "verified.jsonl"
    assert verify.main([str(EXAMPLE), "--out", str(out), "--quiet"]) == 0
    return out


def test_verify_reports_the_bad_line_and_writes_one_result_per_good_line(verified, capsys):
    results = [json.loads(line) for line in verified.read_text().splitlines()]
    assert len(results) == 4
    outcome = {r["source"]: r["metrics"]["verification"] for r in results}
    assert outcome["manual"]["passed"]
    assert outcome["manual (1.5 cm inside)"]["reason"].startswith("penetrating at start")
    assert not outcome["manual (open)"]["passed"]
    assert [p.name for p in verified.parent.iterdir()] == ["verified.jsonl"]  # no temporary files left


def test_evaluate_prints_a_row_per_hand(verified, capsys):
    assert evaluate.main([str(verified)]) == 0
    out = capsys.readouterr().out
    assert "barrett" in out and "panda" in out and "Suc" in out


def test_refine_saves_the_open_and_the_penetrating_proposals(tmp_path):
    out = tmp_path / "refined.jsonl"
    assert refine.main([str(EXAMPLE), "--out", str(out), "--verify", "--quiet"]) == 0
    results = {r["source"]: r for r in map(json.loads, out.read_text().splitlines())}
    deep = results["refine(manual (1.5 cm inside))"]["metrics"]
    assert deep["refine"]["before"]["penetration_cm"] > 1.0
    assert deep["refine"]["success"] and deep["penetration_cm"] <= 0.1
    assert deep["verification"]["passed"]


@pytest.mark.parametrize(
    "command, argv, message",
    [
        (verify.main, ["missing.jsonl", "--out", "x.jsonl"], "not found"),
        (refine.main, ["missing.jsonl", "--out", "x.jsonl"], "not found"),
        (evaluate.main, ["missing.jsonl"], "not found"),
        (synthesize.main, ["--hand", "robotiq", "--object", "mug", "--out", "x"], "known hands"),
        (synthesize.main, ["--hand", "panda", "--object", "teacup", "--out", "x"], "categories"),
        (synthesize.main, ["--hand", "panda", "--object", "mug", "--part", "spout", "--out", "x"], "its parts"),
        (synthesize.main, ["--hand", "panda", "--object", "mug", "--contacts", "thumb:rim", "--out", "x"], "its fingers"),
        (viz.main, ["--hand", "robotiq", "--object", "mug", "--out", "x.html"], "known hands"),
    ],
)
def test_user_mistakes_exit_2_with_a_message(command, argv, message, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert command(argv) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err


def test_viz_writes_a_self_contained_html(tmp_path):
    out = tmp_path / "scene.html"
    assert viz.main(["--grasp", str(EXAMPLE), "--hand", "panda", "--out", str(out)]) == 0
    html = out.read_text()
    assert html.startswith("<!DOCTYPE html>") or "<html" in html[:200]
    assert len(html) > 10_000


def test_verify_with_two_workers_gives_the_same_results(verified, tmp_path):
    out = tmp_path / "two.jsonl"
    assert verify.main([str(EXAMPLE), "--out", str(out), "--workers", "2", "--quiet"]) == 0

    def outcomes(path):
        return [(r["id"], r["source"], r["metrics"]["verification"]["passed"], r["metrics"]["verification"]["reason"])
                for r in map(json.loads, path.read_text().splitlines())]

    assert outcomes(out) == outcomes(verified)


def test_refine_accounts_for_failed_refinements_apart_from_verified_ones(tmp_path, capsys):
    """A proposal that cannot be refined is reported as failed and never verified as if refined."""
    lines = [json.loads(line) for line in EXAMPLE.read_text().splitlines()[:1]]
    # The can is taller than the Panda's 8 cm opening: no grasp has a finger on its lid and the other on its base.
    hopeless = dict(lines[0], source="hopeless", contacts={"left": "lid", "right": "base"})
    proposals = tmp_path / "proposals.jsonl"
    proposals.write_text("\n".join(json.dumps(d) for d in (lines[0], hopeless)) + "\n")
    out = tmp_path / "refined.jsonl"
    assert refine.main([str(proposals), "--out", str(out), "--verify", "--verify-unrefined", "--quiet"]) == 0
    printed = capsys.readouterr().out
    results = [json.loads(line) for line in out.read_text().splitlines()]
    failed = [r for r in results if not r["metrics"]["refine"]["success"]]
    assert len(failed) == 1 and failed[0]["source"] == "hopeless"
    assert "verification" not in failed[0]["metrics"]  # graded apart, labelled as unrefined
    assert "verification_unrefined" in failed[0]["metrics"]
    counts = refine.accounting(results)
    assert counts["refine_failed"] == 1
    assert sum(v for k, v in counts.items() if k != "proposals") == counts["proposals"] == 2
    assert "refinement: 1/2 refined, 1 failed (not verified)" in printed
    assert f"verified success: {counts['refined_verified']}/2 proposals (1 + " in printed
    row = evaluate.summarize(results)[0]
    assert row["refined"] == 0.5 and row["suc"] <= 0.5  # the failed refinement counts as a failure
    # ... but its pose, the proposal's own, is no refined grasp: penetration describes the refined one
    refined = next(r for r in results if r["metrics"]["refine"]["success"])
    deeper = [dict(r, metrics={**r["metrics"], "penetration_cm": 5.0}) if r is failed[0] else r for r in results]
    assert evaluate.summarize(deeper)[0]["pen_max_cm"] == refined["metrics"]["penetration_cm"]


@pytest.mark.parametrize("quiet, shown", [(False, ["INFO x: said", "WARNING x: warned"]), (True, ["WARNING x: warned"])])
def test_quiet_keeps_warnings_and_drops_info_lines(quiet, shown):
    import subprocess
    import sys

    code = ("import logging; from graspopt.cli import configure_logging; "
            f"configure_logging({quiet}); logging.getLogger('x').info('said'); logging.getLogger('x').warning('warned')")
    err = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stderr
    assert err.strip().splitlines() == shown


def test_viz_shows_one_hand_on_one_object_and_says_what_it_left_out(tmp_path, capsys):
    from graspopt import objects

    lines = [line for line in EXAMPLE.read_text().splitlines() if '"hand": "panda"' in line and '"X_OH"' in line]
    moved = json.loads(lines[0])
    moved["object"] = {"id": objects.make_object("mug", 0).object_id}  # the same pose, said to be on the mug
    (tmp_path / "mixed.jsonl").write_text("\n".join([*lines, json.dumps(moved)]) + "\n")
    assert viz.main(["--grasp", str(tmp_path / "mixed.jsonl"), "--out", str(tmp_path / "v.html")]) == 0
    captured = capsys.readouterr()
    assert f"({len(lines)} poses of panda on can-" in captured.out
    assert f"showing the {len(lines)} of {len(lines) + 1} records" in captured.err
