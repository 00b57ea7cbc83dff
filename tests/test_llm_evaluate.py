"""`llm_frontend.evaluate` refuses a ``--hand`` it cannot score (unknown, not trained for, no
requests) with exit 2 and no output, before the model loads when it can; it never prints empty tables."""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import pyarrow as pa
import pyarrow.parquet as pq
import pytest

import graspopt  # noqa: F401  (Drake before coacd)
from graspopt import hands
from graspopt.cli import UserError
from llm_frontend import evaluate

ROOT = Path(__file__).resolve().parents[1]
DATASET = ROOT / "data" / "multigraspset_mini"
MODEL = ROOT / "models" / "graspllm" / "tiny-centre-mini"
ALL_HANDS = ("allegro", "barrett", "jaco", "panda", "shadow")


def dataset_with_test_conversations(root: Path, keep) -> Path:
    """A dataset folder whose test split holds the mini set's test conversations for which
    ``keep(row)`` is true (an empty ``grasps/``: the checks run before any record is read)."""
    (root / "grasps").mkdir(parents=True)
    (root / "conversations").mkdir()
    (source,) = sorted((DATASET / "conversations").glob("test-*.parquet"))
    table = pq.read_table(source)
    rows = [row for row in table.to_pylist() if keep(row)]
    pq.write_table(pa.Table.from_pylist(rows, schema=table.schema), root / "conversations" / source.name)
    return root


def test_check_hands_refuses_names_outside_the_available_ones_and_lists_them():
    evaluate.check_hands(None, ["panda"], "unknown hand; known hands")  # no --hand: every hand
    evaluate.check_hands([], ["panda"], "unknown hand; known hands")
    evaluate.check_hands(["panda", "panda"], ["panda", "allegro"], "unknown hand; known hands")
    with pytest.raises(UserError, match=r"^--hand robotiq, ezgripper: unknown hand; known hands: allegro, panda$"):
        evaluate.check_hands(["robotiq", "panda", "ezgripper", "robotiq"], ["panda", "allegro"],
                             "unknown hand; known hands")


def test_hand_names_match_exactly_as_the_registry_and_synthesize_match_them():
    with pytest.raises(hands.UnknownHandError):  # what `synthesize --hand Allegro` meets
        hands.load_hand_spec("Allegro")
    with pytest.raises(UserError, match=r"^--hand Allegro: unknown hand; known hands: allegro, barrett"):
        evaluate.check_hands(["Allegro"], hands.list_hands(), "unknown hand; known hands")


@pytest.mark.parametrize("hand", ["robotiq", "Allegro"])
def test_an_unknown_hand_exits_2_before_the_model_loads_and_writes_nothing(hand, tmp_path, monkeypatch, capsys):
    def no_loading(*args, **kwargs):
        raise AssertionError("the model was loaded before --hand was checked")

    monkeypatch.setattr("llm_frontend.bundle.load_bundle", no_loading)
    out = tmp_path / "x.json"
    assert evaluate.main(["--model", str(MODEL), "--per-cell", "1", "--hand", hand, "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err == f"error: --hand {hand}: unknown hand; known hands: {', '.join(ALL_HANDS)}\n"
    assert not out.exists()


def test_a_hand_the_model_was_not_trained_for_is_refused_before_any_request():
    panda_only = SimpleNamespace(hands=("panda",))  # only its hands are read before the check
    with pytest.raises(UserError, match=r"^--hand allegro: the model was not trained for it; it knows: panda$"):
        evaluate.evaluate(panda_only, DATASET, "test", 1, 0, refine=False, progress=False, hands_filter=["allegro"])


def test_a_hand_without_requests_in_the_split_is_refused_naming_the_hands_that_have_some(tmp_path):
    dataset = dataset_with_test_conversations(tmp_path / "panda_only", lambda row: row["hand"] == "panda")
    bundle = SimpleNamespace(hands=ALL_HANDS)
    with pytest.raises(UserError, match=r"^--hand allegro: no single-round test requests for it in .*panda_only; "
                                        r"hands with some: panda$"):
        evaluate.evaluate(bundle, dataset, "test", 1, 0, refine=False, progress=False, hands_filter=["allegro"])


def test_a_split_without_single_round_requests_is_refused_not_scored_as_empty_tables(tmp_path):
    dataset = dataset_with_test_conversations(tmp_path / "none", lambda row: row["type"] != "single_round")
    with pytest.raises(UserError, match=r"^no single-round test requests in .*none$"):
        evaluate.evaluate(SimpleNamespace(hands=ALL_HANDS), dataset, "test", 1, 0, refine=False, progress=False)


def test_the_command_exits_2_for_a_hand_without_requests_and_writes_nothing(tmp_path, capsys):
    dataset = dataset_with_test_conversations(tmp_path / "panda_only", lambda row: row["hand"] == "panda")
    out = tmp_path / "x.json"
    argv = ["--model", str(MODEL), "--dataset", str(dataset), "--per-cell", "1", "--hand", "jaco", "--out", str(out),
            "--quiet"]
    assert evaluate.main(argv) == 2
    err = capsys.readouterr().err
    assert "error: --hand jaco: no single-round test requests for it" in err and "Traceback" not in err
    assert "Mean of empty slice" not in err and not out.exists()
