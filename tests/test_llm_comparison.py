"""The front-end comparison: the shipped model reproduces its table's slice; best-of-N's order.

Regenerate the slice after shipping a new model (and the docs' tables with it):
    PYTHONPATH=$PWD python tests/test_llm_comparison.py --write
"""

import json
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import graspopt  # noqa: F401,E402

SLICE = ROOT / "tests" / "fixtures" / "frontend_slice_tiny-mini.json"
MODEL = ROOT / "models" / "graspllm" / "tiny-mini"
DATASET = ROOT / "data" / "multigraspset_mini"
PICKS = (0, 4, 8)  # of the per-cell-1 sample: allegro high, barrett low, jaco mid


def slice_results() -> dict:
    """The ``lm_raw`` rows of three fixed test requests, as the table computes them."""
    from llm_frontend import comparison

    config = comparison.ComparisonConfig(str(MODEL.relative_to(ROOT)), str(DATASET.relative_to(ROOT)))
    requests = comparison.sample_requests(DATASET, "test", 1, 0)
    chosen = [requests[i] for i in PICKS]
    results = [r for request in chosen for r in comparison.run_request(config, request, ("lm_raw",))]
    return {"model_crc32": config.identity()["model_crc32"], "conversations": [r.conversation for r in chosen],
            "results": [{"conversation": r["conversation"], "score": r["score"], "bins": r["info"]["bins"]}
                        for r in results]}


def test_the_shipped_model_reproduces_its_table_slice(monkeypatch):
    monkeypatch.chdir(ROOT)
    expected = json.loads(SLICE.read_text())
    got = slice_results()
    assert got["model_crc32"] == expected["model_crc32"], (
        "models/graspllm/tiny-mini changed: regenerate the slice (and the docs' tables) with "
        "`PYTHONPATH=$PWD python tests/test_llm_comparison.py --write`")
    assert got["conversations"] == expected["conversations"]
    for mine, theirs in zip(got["results"], expected["results"]):
        assert mine["bins"] == theirs["bins"]
        assert mine["score"].keys() == theirs["score"].keys()
        for key, value in theirs["score"].items():
            assert mine["score"][key] == (pytest.approx(value, rel=1e-9, abs=1e-12) if isinstance(value, float)
                                          else value), key


def test_the_retrieval_row_refines_what_retrieval_returns_and_says_when_it_is_missing(monkeypatch, tmp_path):
    """Against the agreed signature of llm_frontend.retrieval (a stand-in returns the request's own
    dataset grasp, which refines); without the module the row is "unavailable", not an error."""
    import types

    import llm_frontend
    from llm_frontend import comparison

    monkeypatch.chdir(ROOT)
    config = comparison.ComparisonConfig(str(MODEL), str(DATASET), cache_dir=str(tmp_path))
    request = comparison.sample_requests(DATASET, "test", 1, 0)[PICKS[1]]  # barrett, low level
    calls = []

    def retrieve(index, cloud, hand, part=None, contacts=None, object_ref=None, num=1, seed=0):
        calls.append((index.name, hand, object_ref.id, num))
        reference = comparison.get_context(config).references[request.reference]
        return [reference.with_updates(object=object_ref, contacts={}, record_id="retrieved")]

    index = types.SimpleNamespace(num_points=1024, name="index of train")
    fake = types.SimpleNamespace(build_index=lambda dataset, split="train", seed=0: index, retrieve=retrieve,
                                 RetrievalError=ValueError)
    monkeypatch.setitem(sys.modules, "llm_frontend.retrieval", fake)
    monkeypatch.setattr(llm_frontend, "retrieval", fake, raising=False)
    (result,) = comparison.run_request(config, request, ("retrieval",))
    assert calls == [("index of train", "barrett", request.object_id, 1)]
    assert result["score"]["refine_success"] is True and result["delivered"] and result["score"]["cd_cm"] < 1.0
    assert result["info"]["retrieved"] == "retrieved"
    monkeypatch.setitem(sys.modules, "llm_frontend.retrieval", None)
    monkeypatch.delattr(llm_frontend, "retrieval")
    other = comparison.ComparisonConfig(str(MODEL), str(DATASET), cache_dir=str(tmp_path / "other"))
    (result,) = comparison.run_request(other, request, ("retrieval",))
    assert "score" not in result and "retrieval is missing" in result["unavailable"]


def _refined(name, success, penetration_cm=0.0, part="handle"):
    return {"id": name, "contact_details": [{"finger": "thumb", "part": part}],
            "metrics": {"refine": {"success": success, "reason": "" if success else "no"},
                        "penetration_cm": penetration_cm}}


class _Record:
    def __init__(self):
        from graspopt.record import InstructionTarget

        self.instruction_target = InstructionTarget("handle")
        self.provenance = {}
        self.contacts = {}


def test_best_of_n_verifies_in_rank_order_and_never_returns_a_failed_refinement(monkeypatch):
    from llm_frontend import generate

    refined = [_refined("failed", False), _refined("deep", True, 0.05), _refined("off-part", True, 0.0, part="body"),
               _refined("clean", True, 0.01), _refined("passes", True, 0.02)]
    passing = {"passes", "off-part"}
    simulated = []

    def verify_one(task):
        data = task[1]
        simulated.append(data["id"])
        return 0, {**data, "metrics": {**data["metrics"], "verification": {"passed": data["id"] in passing}}}, None

    monkeypatch.setattr(generate, "post_process", lambda records, **_: refined)
    monkeypatch.setattr("graspopt.verify.verify_one", verify_one)
    best = generate.best_of_n([_Record() for _ in refined])
    # Ranked: on the instructed part first (least penetration first), then off it; failures last.
    assert simulated == ["clean", "passes"]
    assert best.verified and best.results[0]["id"] == "passes" and best.refined == 4 and best.verifications == 2
    assert [r["id"] for r in best.results] == ["passes", "clean", "deep", "off-part", "failed"]
    passing.clear()
    simulated.clear()
    best = generate.best_of_n([_Record() for _ in refined])
    assert not best.verified and simulated == ["clean", "passes", "deep", "off-part"]
    assert "NONE VERIFIED" in generate.best_of_n_summary(best, 5, "lift", 0.1)


def test_the_results_log_resumes_past_a_torn_line_and_refuses_another_run(tmp_path):
    sys.path.insert(0, str(ROOT / "benchmarks"))
    import frontend

    from graspopt.cli import UserError

    log = tmp_path / "results.jsonl"
    frontend.append_line(log, {"run": {"seed": 0}})
    frontend.append_line(log, {"row": "gt", "conversation": "c1", "score": {"suc": True}})
    with open(log, "a") as handle:
        handle.write('{"row": "gt", "conversation": "c2", "sco')  # interrupted mid-append
    identity, done = frontend.read_log(log)
    assert identity == {"seed": 0} and list(done) == [("gt", "c1")]
    frontend.check_identity(identity, {"seed": 0}, log)
    with pytest.raises(UserError, match="differs in seed"):
        frontend.check_identity(identity, {"seed": 1}, log)


if __name__ == "__main__":
    if sys.argv[1:] != ["--write"]:
        sys.exit("usage: PYTHONPATH=$PWD python tests/test_llm_comparison.py --write")
    from graspopt.fileio import atomic_write

    atomic_write(SLICE, json.dumps(slice_results(), indent=1, sort_keys=True) + "\n")
    print(f"wrote {SLICE}")
