"""The exit-code contract, command by command: a user mistake exits 2 with one ``error:`` line on
stderr, no traceback and no output file (README "Exit codes"; `graspopt.cli`).

Each row of the tables below is one command and one mistake. The checks must fire before any
heavy work (scene builds, model loads), so the whole file runs in seconds.
"""

from __future__ import annotations

import importlib
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

import graspopt  # noqa: F401  (Drake before coacd)

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "docs" / "examples" / "grasps.jsonl"
VERIFIED = ROOT / "tests" / "fixtures" / "grasps" / "barrett_can.jsonl"
DATASET = ROOT / "data" / "multigraspset_mini"
MODEL = ROOT / "models" / "graspllm" / "tiny-centre-mini"
MESHES = ROOT / "tests" / "fixtures" / "meshes"

MAINS = {
    "hands": "graspopt.hands",
    "objects": "graspopt.objects.cli",
    "synthesize": "graspopt.synthesize",
    "verify": "graspopt.verify",
    "refine": "graspopt.refine",
    "evaluate": "graspopt.evaluate",
    "viz": "graspopt.viz",
    "dataset": "graspopt.dataset.cli",
    "demo": "graspopt.demo",
    "generate": "llm_frontend.generate",
    "llm-evaluate": "llm_frontend.evaluate",
    "train": "llm_frontend.train",
}


@pytest.fixture
def place(tmp_path):
    """Named inputs for the argv templates: {empty}, {allbad}, {a_file}, {a_dir}, {out}, ..."""
    manual, first = (json.loads(line) for line in EXAMPLE.read_text().splitlines()[:2])
    (tmp_path / "empty.jsonl").write_text("")
    (tmp_path / "allbad.jsonl").write_text("not json\n" + json.dumps({**first, "hand": "robotiq"}) + "\n")
    (tmp_path / "unverified.jsonl").write_text(json.dumps(manual) + "\n")
    (tmp_path / "garbage.jsonl").write_text("not json\n[1, 2]\n")
    (tmp_path / "a_file").write_text("a regular file\n")
    (tmp_path / "cloud.npy").write_bytes(b"\x93NUMPY\x01\x00v\x00{'descr': '<f8', 'shape': (3,), }\n" + bytes(24))
    (tmp_path / "a_dir").mkdir()
    (tmp_path / "empty_dir").mkdir()
    (tmp_path / "empty.yaml").write_text("")
    (tmp_path / "garbled.yaml").write_text("hand: [panda\n")
    (tmp_path / "negative_num.yaml").write_text(f"hand: barrett\nobject: mug\nnum: -1\nout: {tmp_path / 'out'}\n")
    bad_hand = tmp_path / "hands" / "broken"
    bad_hand.mkdir(parents=True)
    (bad_hand / "spec.yaml").write_text("name: broken\njoints: [\n")
    names = {"empty": "empty.jsonl", "allbad": "allbad.jsonl", "unverified": "unverified.jsonl", "garbage": "garbage.jsonl",
             "binary": "cloud.npy", "a_file": "a_file", "a_dir": "a_dir", "empty_dir": "empty_dir", "empty_yaml": "empty.yaml", "garbled_yaml": "garbled.yaml",
             "negative_num_yaml": "negative_num.yaml", "bad_hands": "hands", "out": "out", "missing": "missing"}
    values = {key: str(tmp_path / name) for key, name in names.items()}
    values.update(example=str(EXAMPLE), verified=str(VERIFIED), dataset=str(DATASET), model=str(MODEL),
                  meshes=str(MESHES), proc="/proc/graspopt-cli-test")
    return values


def run_in_process(command: str, argv: list[str], capsys) -> tuple[int, str]:
    """(exit code, stderr) of ``command``'s main(argv); argparse's SystemExit counts as its code."""
    main = importlib.import_module(MAINS[command]).main
    try:
        code = main(argv)
    except SystemExit as exit_:
        code = exit_.code
    return code, capsys.readouterr().err


def assert_one_error_line(err: str, fragment: str) -> None:
    """One ``error:`` line containing ``fragment``; other lines only argparse usage, skipped-line
    reports or progress bars; no traceback."""
    assert "Traceback" not in err, err
    lines = [line for line in err.splitlines() if line.strip() and "%|" not in line]
    errors = [line for line in lines if "error:" in line]
    assert len(errors) == 1, err
    assert fragment.lower() in errors[0].lower(), err
    usage = any(line.startswith("usage:") for line in lines)
    for line in lines:
        assert line in errors or ": skipped: " in line or (usage and (line.startswith("usage:") or line.startswith(" "))), err


# (command, argv before --out, kind of --out); every command that writes files.
WRITERS = [
    ("objects", ["--export", "mug"], "dir"),
    ("synthesize", ["--hand", "panda", "--object", "mug", "--num", "1"], "dir"),
    ("verify", ["{example}"], "file"),
    ("refine", ["{example}"], "file"),
    ("viz", ["--hand", "panda", "--object", "mug"], "file"),
    ("dataset", ["build", "--grasps", "{verified}"], "dir"),
    ("dataset", ["export", "--format", "matrix", "--dataset", "{dataset}", "--hand", "panda"], "file"),
    ("dataset", ["browse", "--dataset", "{dataset}"], "dir"),
    ("demo", ["--num", "1", "--no-language"], "dir"),
    ("generate", ["--instruction", "grasp the mug", "--object", "mug"], "file"),
    ("llm-evaluate", ["--model", "{model}", "--dataset", "{dataset}", "--per-cell", "1"], "file"),
    ("train", ["--dataset", "{dataset}", "--max-steps", "1"], "dir"),
]
# An --out that cannot be written, per kind: under /proc, under a regular file, the wrong type.
UNWRITABLE = {
    "file": {"under-proc": "{proc}/out.jsonl", "under-a-file": "{a_file}/out.jsonl", "a-folder": "{a_dir}"},
    "dir": {"under-proc": "{proc}/out", "under-a-file": "{a_file}/out", "a-file": "{a_file}"},
}


@pytest.mark.parametrize("command, argv, out", [
    pytest.param(command, argv, out, id=f"{command}-{argv[0].strip('-{}')}-{name}")
    for command, argv, kind in WRITERS for name, out in UNWRITABLE[kind].items()])
def test_an_unwritable_out_is_refused_before_any_work(command, argv, out, place, capsys):
    started = time.perf_counter()
    code, err = run_in_process(command, [a.format(**place) for a in argv] + ["--out", out.format(**place)], capsys)
    assert code == 2
    assert_one_error_line(err, "--out")
    assert time.perf_counter() - started < 20, "the check must come before the work"
    assert not Path(place["proc"]).exists()


# (command, argv, a fragment of the error line, a path that must not exist afterwards)
BAD_INPUT = [
    ("hands", ["--hand-dir", "{bad_hands}"], "spec.yaml", None),
    ("objects", ["--import", "{meshes}/empty.obj", "--out", "{out}"], "empty", "{out}"),
    ("objects", ["--import", "{meshes}/garbage.glb", "--out", "{out}"], "garbage.glb", "{out}"),
    ("synthesize", ["--config", "{empty_yaml}"], "--out", None),
    ("synthesize", ["--config", "{garbled_yaml}"], "not valid YAML", None),
    ("synthesize", ["--hand", "panda", "--object", "{meshes}/open_box.obj", "--num", "1", "--out", "{out}"],
     "import it first: python -m graspopt.objects --import", "{out}"),
    ("synthesize", ["--collect", "--out", "{out}"], "holds no batch shards to collect", "{out}/grasps.jsonl"),
    ("synthesize", ["--address", "auto", "--out", "{out}"], "pass --backend ray with it", None),
    ("dataset", ["build", "--config", "{garbled_yaml}"], "not valid YAML", None),
    ("train", ["--config", "{garbled_yaml}"], "not valid YAML", None),
    ("verify", ["{empty}", "--out", "{out}"], "no grasp records", "{out}"),
    ("verify", ["{allbad}", "--out", "{out}"], "no valid grasp records", "{out}"),
    ("verify", ["{binary}", "--out", "{out}"], "not a UTF-8 text JSONL file", "{out}"),
    ("verify", ["{a_dir}", "--out", "{out}"], "is a folder; a JSONL file of grasp records is expected", "{out}"),
    ("refine", ["{empty}", "--out", "{out}"], "no grasp records", "{out}"),
    ("refine", ["{allbad}", "--out", "{out}"], "no valid grasp records", "{out}"),
    ("refine", ["{binary}", "--out", "{out}"], "not a UTF-8 text JSONL file", "{out}"),
    ("evaluate", ["{empty}"], "no grasp records", None),
    ("evaluate", ["{garbage}"], "no valid grasp records", None),
    ("viz", ["--grasp", "{empty}", "--out", "{out}"], "no grasp records", "{out}"),
    ("viz", ["--grasp", "{garbage}", "--out", "{out}"], "no valid grasp records", "{out}"),
    ("viz", ["--grasp", "{allbad}", "--out", "{out}"], "unknown hand", "{out}"),
    ("dataset", ["build", "--grasps", "{empty}", "--out", "{out}"], "no verified grasps", "{out}"),
    ("dataset", ["build", "--grasps", "{allbad}", "--out", "{out}"], "no verified grasps", "{out}"),
    ("dataset", ["stats", "--dataset", "{empty_dir}"], "", None),
    ("generate", ["--instruction", " ", "--object", "mug", "--out", "{out}"], "instruction is empty", "{out}"),
    ("llm-evaluate", ["--model", "{model}", "--dataset", "{empty_dir}", "--out", "{out}"], "", "{out}"),
    ("llm-evaluate", ["--hand", "robotiq", "--model", "{model}", "--per-cell", "1", "--out", "{out}"], "unknown hand",
     "{out}"),
    ("train", ["--dataset", "{empty_dir}", "--out", "{out}"], "not a multi-graspset folder", "{out}"),
]


@pytest.mark.parametrize("command, argv, message, absent", [
    pytest.param(*row, id=f"{row[0]}-{'-'.join(a.strip('-{}') for a in row[1][:2])}") for row in BAD_INPUT])
def test_empty_or_all_bad_input_exits_2_and_writes_nothing(command, argv, message, absent, place, capsys):
    code, err = run_in_process(command, [a.format(**place) for a in argv], capsys)
    assert code == 2
    assert_one_error_line(err, message)
    if absent:
        assert not Path(absent.format(**place)).exists()


# (command, argv, a fragment of the error line): values refused while parsing the arguments.
BAD_VALUES = [
    ("hands", ["--hand-dir", "{missing}"], "--hand-dir"),
    ("objects", ["--import", "{meshes}/peg.obj", "--scale", "-1", "--out", "{out}"], "--scale"),
    ("objects", ["--import", "{meshes}/peg.obj", "--coacd-threshold", "0", "--out", "{out}"], "--coacd-threshold"),
    ("synthesize", ["--num", "0", "--out", "{out}"], "--num"),
    ("synthesize", ["--workers", "0", "--out", "{out}"], "--workers"),
    ("synthesize", ["--max-batches", "0", "--out", "{out}"], "--max-batches"),
    ("synthesize", ["--attempts-per-batch", "-1", "--out", "{out}"], "--attempts-per-batch"),
    ("synthesize", ["--min-epsilon", "-1", "--out", "{out}"], "--min-epsilon"),
    ("synthesize", ["--protocol", "shake", "--out", "{out}"], "--protocol"),
    ("synthesize", ["--hand-dir", "{missing}", "--out", "{out}"], "--hand-dir"),
    ("synthesize", ["--config", "{negative_num_yaml}"], "num"),
    ("verify", ["{example}", "--workers", "0", "--out", "{out}"], "--workers"),
    ("verify", ["{example}", "--hand-dir", "{missing}", "--out", "{out}"], "--hand-dir"),
    ("refine", ["{example}", "--workers", "0", "--out", "{out}"], "--workers"),
    ("refine", ["{example}", "--protocol", "shake", "--out", "{out}"], "--protocol"),
    ("viz", ["--hand", "panda", "--object", "mug", "--hand-dir", "{missing}", "--out", "{out}"], "--hand-dir"),
    ("dataset", ["stats", "--dataset", "{dataset}", "--reverify", "-3"], "--reverify"),
    ("demo", ["--num", "0", "--out", "{out}"], "--num"),
    ("demo", ["--workers", "0", "--out", "{out}"], "--workers"),
    ("generate", ["--instruction", "grasp the mug", "--object", "mug", "--num", "0"], "--num"),
    ("generate", ["--instruction", "grasp the mug", "--object", "mug", "--num", "1000000", "--temperature", "1"], "GB"),
    ("generate", ["--instruction", "grasp the mug", "--object", "mug", "--temperature", "-1"], "--temperature"),
    ("generate", ["--instruction", "grasp the mug", "--object", "mug", "--protocol", "shake"], "--protocol"),
    ("generate", ["--instruction", "grasp the mug", "--object", "mug", "--html", "{a_file}/view.html"], "--html"),
    ("llm-evaluate", ["--model", "{model}", "--per-cell", "-2"], "--per-cell"),
    ("llm-evaluate", ["--model", "{missing}", "--out", "{out}"], "--model"),
    ("train", ["--max-steps", "-1", "--out", "{out}"], "--max-steps"),
    ("train", ["--threads", "0", "--out", "{out}"], "--threads"),
]


@pytest.mark.parametrize("command, argv, message", [
    pytest.param(*row, id=f"{row[0]}-{row[2].strip('-')}-{row[1][-3 if '--out' in row[1] else -1]}") for row in BAD_VALUES])
def test_out_of_range_values_are_refused_at_parse_time(command, argv, message, place, capsys):
    started = time.perf_counter()
    code, err = run_in_process(command, [a.format(**place) for a in argv], capsys)
    assert code == 2
    assert_one_error_line(err, message)
    assert time.perf_counter() - started < 20
    assert not Path(place["out"]).exists()


def test_a_huge_generate_request_is_refused_with_its_memory_estimate(place, capsys):
    argv = ["--instruction", "grasp the mug", "--object", "mug", "--num", "1000000", "--temperature", "1"]
    code, err = run_in_process("generate", argv, capsys)
    assert code == 2
    gigabytes = float(err.split(" GB")[0].split()[-1].replace(",", ""))
    assert gigabytes > 100  # the KV cache of a million sequences, not just the prompt copies


def test_evaluate_says_why_success_is_missing_for_unverified_records(place, capsys):
    from graspopt import evaluate

    assert evaluate.main([place["unverified"]]) == 0
    out = capsys.readouterr().out
    assert "nan" not in out
    assert "no verification in these records; run graspopt.verify" in out


def test_evaluate_table_marks_unverified_rows_with_a_footnote():
    from graspopt import evaluate

    table = evaluate.format_table(evaluate.summarize([{"hand": "panda", "metrics": {}}]))
    assert "nan" not in table
    assert "no verification in these records; run graspopt.verify" in table
    row = next(line for line in table.splitlines() if line.startswith("panda"))
    assert row.split()[2] == "-"


@pytest.mark.parametrize("argv", [
    pytest.param(["-m", "graspopt.verify", "{allbad}", "--out", "{out}"], id="verify-all-bad"),
    pytest.param(["-m", "graspopt.hands", "--hand-dir", "{bad_hands}"], id="hands-bad-spec"),
    pytest.param(["-m", "llm_frontend.generate", "--instruction", "grasp the mug", "--object", "mug",
                  "--out", "{a_file}/out.jsonl"], id="generate-out-under-a-file", marks=pytest.mark.slow),
])
def test_as_a_real_process_no_traceback_reaches_stderr(argv, place):
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    result = subprocess.run([sys.executable, *[a.format(**place) for a in argv]], capture_output=True, text=True,
                            env=env, cwd=ROOT, timeout=120)
    assert result.returncode == 2, result.stderr
    assert_one_error_line(result.stderr, "")
    assert not Path(place["out"]).exists()


def test_a_bug_still_exits_1_with_its_traceback(capsys):
    from graspopt.cli import UserError, run_main

    @run_main
    def main(argv=None):
        if argv == ["mistake"]:
            raise UserError("you asked for the impossible\nsecond line is dropped")
        raise ZeroDivisionError("a bug")

    assert main(["mistake"]) == 2
    assert capsys.readouterr().err == "error: you asked for the impossible\n"
    with pytest.raises(ZeroDivisionError):
        main([])


def test_the_synthesize_table_prints_a_dash_not_nan_for_a_hand_without_grasps():
    from graspopt.synthesize_cli import per_hand_table

    table = per_hand_table([{"hand": "allegro", "attempts": 2, "verified": 0, "kept": 0, "cpu_s": 3.0},
                            {"hand": "barrett", "attempts": 4, "verified": 2, "kept": 2, "cpu_s": 3.0}])
    assert "nan" not in table
    allegro, barrett = table.splitlines()[1:]
    assert allegro.split()[-2:] == ["0.0%", "-"] and barrett.split()[-2:] == ["50.0%", "1.50"]
