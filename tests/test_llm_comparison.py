"""The front-end comparison: the shipped model reproduces its table's slice; best-of-N's order.

Regenerate the slice after shipping a new model (and the docs' tables with it):
    PYTHONPATH=$PWD python tests/test_llm_comparison.py --write
"""

import argparse
import json
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import graspopt  # noqa: F401,E402

SLICE = ROOT / "tests" / "fixtures" / "frontend_slice_tiny-centre-mini.json"
MODEL = ROOT / "models" / "graspllm" / "tiny-centre-mini"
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
        "models/graspllm/tiny-centre-mini changed: regenerate the slice (and the docs' tables) with "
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
    def instructed_proposals(index, cloud, hand, parsed, object_ref=None, num=1, seed=0):
        return retrieve(index, cloud, hand, parsed.part, dict(parsed.contacts) or None, object_ref, num, seed)

    fake = types.SimpleNamespace(build_index=lambda dataset, split="train", seed=0: index, retrieve=retrieve,
                                 instructed_proposals=instructed_proposals, RetrievalError=ValueError)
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
    """A stand-in proposal: its refinement gives ``refined`` and its cheap score is ``gap_m``."""

    def __init__(self, refined: dict, gap_m: float = 0.0):
        from graspopt.record import InstructionTarget

        self.instruction_target = InstructionTarget("handle")
        self.provenance = {}
        self.contacts = {}
        self.record_id = refined["id"]
        self.hand, self.object = "barrett", "stand-in"  # what best-of-N's warm-up reads (patched out)
        self.refined = refined
        self.gap_m = gap_m


def _fake_pipeline(monkeypatch, passing: set[str]) -> tuple[list[str], list[str]]:
    """Stand-ins for refinement, simulation and the cheap score; returns (refined, simulated) ids
    in call order."""
    import graspopt.refine  # noqa: F401  imported before record_to_dict is patched below: a module first
    import graspopt.verify  # noqa: F401  imported under the patch would keep the stand-in for the process
    from llm_frontend import best_of_n

    refined, simulated = [], []

    def refine_proposal(record, refine_config=None, hand_dirs=()):
        refined.append(record.record_id)
        return record.refined

    def verify_refined(data, protocol, hand_dirs=()):
        simulated.append(data["id"])
        return {**data, "metrics": {**data["metrics"], "verification": {"passed": data["id"] in passing}}}

    monkeypatch.setattr(best_of_n, "refine_proposal", refine_proposal)
    monkeypatch.setattr(best_of_n, "verify_refined", verify_refined)
    monkeypatch.setattr(best_of_n, "_bench", lambda record, hand_dirs: None)
    monkeypatch.setattr(best_of_n, "proposal_gap_m", lambda record, bench, radius_m: record.gap_m)
    monkeypatch.setattr("graspopt.record.record_to_dict", lambda record: {"id": record.record_id, "metrics": {}})
    return refined, simulated


def _proposals():
    """Decoding order; the cheap gaps rank them clean, passes, failed, deep, off-part."""
    return [_Record(_refined("failed", False), 0.03), _Record(_refined("deep", True, 0.05), 0.04),
            _Record(_refined("off-part", True, 0.0, part="body"), 0.05), _Record(_refined("clean", True, 0.01), 0.01),
            _Record(_refined("passes", True, 0.02), 0.02)]


def test_refine_all_verifies_in_rank_order_and_never_returns_a_failed_refinement(monkeypatch):
    from llm_frontend.best_of_n import BestOfNConfig, best_of_n, best_of_n_summary

    passing = {"passes", "off-part"}
    refined, simulated = _fake_pipeline(monkeypatch, passing)
    config = BestOfNConfig(order="refine_all")
    best = best_of_n(_proposals(), config)
    # Every proposal refined; ranked: on the instructed part first (least penetration first), then off it.
    assert len(refined) == 5 and simulated == ["clean", "passes"]
    assert best.verified and best.results[0]["id"] == "passes" and best.refined == 4 and best.verifications == 2
    assert [r["id"] for r in best.results] == ["passes", "clean", "deep", "off-part", "failed"]
    assert [r["metrics"]["best_of_n"]["outcome"] for r in best.results[2:]] == [
        "refined, not simulated (ranked after the verified grasp)"] * 2 + ["refinement failed; not verified"]
    passing.clear()
    simulated.clear()
    best = best_of_n(_proposals(), config)
    assert not best.verified and simulated == ["clean", "passes", "deep", "off-part"]
    assert "NONE VERIFIED" in best_of_n_summary(best, 5, "lift", 0.1)


def test_lazy_refines_in_cheap_rank_order_and_stops_at_the_first_verified(monkeypatch):
    from llm_frontend.best_of_n import NOT_TRIED, BestOfNConfig, best_of_n, best_of_n_summary

    refined, simulated = _fake_pipeline(monkeypatch, {"passes", "off-part"})
    best = best_of_n(_proposals(), BestOfNConfig())
    assert refined == ["clean", "passes"] and simulated == ["clean", "passes"]
    assert best.verified and best.order == "lazy" and best.tried == 2 and best.verifications == 2
    # All five come back: the verified one, the one that failed its simulation, then the untried.
    assert [r["id"] for r in best.results] == ["passes", "clean", "failed", "deep", "off-part"]
    assert [r["metrics"]["best_of_n"]["outcome"] for r in best.results[2:]] == [NOT_TRIED] * 3
    assert [r["metrics"]["best_of_n"]["rank"] for r in best.results] == [1, 0, 2, 3, 4]
    text = best_of_n_summary(best, 5, "lift", 0.1)
    assert "2 of 5 proposals tried" in text and "the first listed (passes) passed" in text


def test_lazy_never_verifies_a_failed_refinement_and_verifies_exactly_when_refine_all_does(monkeypatch):
    from llm_frontend.best_of_n import BestOfNConfig, best_of_n

    for passing in ({"deep"}, set()):
        refined, simulated = _fake_pipeline(monkeypatch, passing)
        lazy = best_of_n(_proposals(), BestOfNConfig(order="lazy"))
        assert "failed" not in simulated and "failed" in refined  # ranked third: tried, never simulated
        eager = best_of_n(_proposals(), BestOfNConfig(order="refine_all"))
        assert lazy.verified == eager.verified == bool(passing)
        assert all(not r["metrics"].get("verification", {}).get("passed") for r in lazy.results[1:])
    assert lazy.tried == 5 and lazy.refined == 4 and [r["id"] for r in lazy.results][-1] == "failed"


def test_lazy_simulates_a_grasp_that_misses_the_instruction_only_after_all_others(monkeypatch):
    from llm_frontend.best_of_n import DEFERRED, BestOfNConfig, best_of_n

    proposals = _proposals()
    proposals[2].gap_m = 0.005  # off-part (touches the body, the handle was asked for) ranks first
    refined, simulated = _fake_pipeline(monkeypatch, {"off-part", "deep"})
    best = best_of_n(proposals, BestOfNConfig(search_proposals=0))
    assert refined == ["off-part", "clean", "passes", "failed", "deep"] and simulated == ["clean", "passes", "deep"]
    assert best.results[0]["id"] == "deep" and best.results[-1]["id"] == "off-part"
    assert best.results[-1]["metrics"]["best_of_n"]["outcome"] == DEFERRED
    assert best_of_n(proposals, BestOfNConfig(order="refine_all")).results[0]["id"] == "deep"  # the same grasp
    refined, simulated = _fake_pipeline(monkeypatch, {"off-part"})
    best = best_of_n(proposals, BestOfNConfig())
    # Two passes found nothing that meets the instruction and passes: the set-aside grasp is simulated last.
    assert simulated[-1] == "off-part" and simulated.count("off-part") == 1
    assert best.verified and best.results[0]["id"] == "off-part"


def test_lazy_searches_only_the_best_ranked_proposals_and_only_when_nothing_verified(monkeypatch):
    """First pass: every proposal with its own starts only; second pass: the k best-ranked again
    with only the searching starts (instructed parts, restarts). A pass-2 grasp that verifies wins."""
    from llm_frontend import best_of_n as module
    from llm_frontend.best_of_n import BestOfNConfig, best_of_n

    calls = []
    refined, simulated = _fake_pipeline(monkeypatch, set())
    fake = module.refine_proposal

    def refine_proposal(record, refine_config=None, hand_dirs=()):
        calls.append((record.record_id, refine_config.own_starts, refine_config.part_starts, refine_config.restarts))
        data = fake(record, refine_config, hand_dirs)
        searched = not refine_config.own_starts
        return {**data, "id": data["id"] + ("+searched" if searched else "")}

    monkeypatch.setattr(module, "refine_proposal", refine_proposal)
    best = best_of_n(_proposals(), BestOfNConfig(search_proposals=2))
    first_pass, second_pass = calls[:5], calls[5:]
    assert [c[0] for c in first_pass] == ["clean", "passes", "failed", "deep", "off-part"]
    assert all(own and parts == 0 and restarts == 0 for _, own, parts, restarts in first_pass)
    assert [(c[0], c[1]) for c in second_pass] == [("clean", False), ("passes", False)]
    assert second_pass[0][2] > 0 and second_pass[0][3] > 0  # the search uses the full part starts and restarts
    assert not best.verified and best.tried == 5
    # Nothing searched for a request verified in the first pass.
    calls.clear()
    _, _ = _fake_pipeline(monkeypatch, {"passes"})
    fake = module.refine_proposal
    monkeypatch.setattr(module, "refine_proposal", refine_proposal)
    best = best_of_n(_proposals(), BestOfNConfig(search_proposals=2))
    assert best.verified and [c[0] for c in calls] == ["clean", "passes"] and all(c[1] for c in calls)
    with pytest.raises(ValueError, match="search_proposals"):
        BestOfNConfig(search_proposals=-1)


def test_the_search_pass_takes_its_own_start_counts_and_the_first_pass_none(monkeypatch):
    from llm_frontend import best_of_n as module
    from llm_frontend.best_of_n import BestOfNConfig, best_of_n

    _fake_pipeline(monkeypatch, set())
    fake, calls = module.refine_proposal, []

    def refine_proposal(record, refine_config=None, hand_dirs=()):
        calls.append((refine_config.own_starts, refine_config.part_starts, refine_config.antipodal_starts))
        return fake(record, refine_config, hand_dirs)

    monkeypatch.setattr(module, "refine_proposal", refine_proposal)
    best_of_n(_proposals(), BestOfNConfig(search_proposals=2, search_part_starts=5, search_antipodal_starts=6))
    assert calls == [(True, 0, 0)] * 5 + [(False, 5, 6)] * 2
    calls.clear()
    best_of_n(_proposals(), BestOfNConfig(search_proposals=2, search_part_starts=None, search_antipodal_starts=None))
    assert calls[5:] == [(False, 1, 2)] * 2  # None: the refine config's own counts
    with pytest.raises(ValueError, match="search_part_starts"):
        BestOfNConfig(search_part_starts=-1)


def test_more_rounds_decode_only_when_none_verified_and_an_off_part_grasp_waits_for_the_last(monkeypatch):
    from llm_frontend.best_of_n import BestOfNConfig, best_of_n_summary, best_of_rounds, round_seed

    passing = {"off-part", "r2-passes"}  # round 0's only passing grasp misses the instructed part
    refined, simulated = _fake_pipeline(monkeypatch, passing)
    asked = []

    def more(round_):
        asked.append(round_)
        return [_Record(_refined("r2-passes" if round_ == 2 else f"r{round_}-fails", True), 0.01)]

    config = BestOfNConfig(search_proposals=0, rounds=3)
    best = best_of_rounds(_proposals(), more, config)
    assert asked == [1, 2] and best.rounds == 3 and best.verified and best.results[0]["id"] == "r2-passes"
    assert "off-part" not in simulated  # set aside in round 0 and never simulated: round 2 met the instruction
    assert [r["metrics"]["best_of_n"]["round"] for r in best.results] == [2, 1] + [0] * 5  # last round first
    assert best.tried == 5 + 1 + 1 and best.verifications == 3 + 1 + 1  # summed over the rounds
    assert "7 of 24 proposals tried in rank order in 3 rounds of 8" in best_of_n_summary(best, 8, "lift", 0.1)
    # One round (the default): the off-part grasp is the last resort, and nothing more is decoded.
    asked.clear()
    best = best_of_rounds(_proposals(), more, BestOfNConfig(search_proposals=0))
    assert asked == [] and best.rounds == 1 and best.results[0]["id"] == "off-part"
    # A first round that verifies ends the rounds.
    passing.add("passes")
    assert best_of_rounds(_proposals(), more, config).results[0]["id"] == "passes" and asked == []
    assert round_seed(5, 0) == 5 and round_seed(5, 2) != round_seed(5, 1) != 5
    with pytest.raises(ValueError, match="rounds"):
        BestOfNConfig(rounds=0)


def test_search_starts_default_to_five_surface_and_six_antipodal_and_parse_as_PxA():
    import argparse

    from llm_frontend.best_of_n import BestOfNConfig, format_search, format_starts, parse_search, parse_starts
    from llm_frontend.comparison import ComparisonConfig, _best_of_n_config

    assert (BestOfNConfig().search_part_starts, BestOfNConfig().search_antipodal_starts) == (5, 6)
    assert parse_starts("5x6") == (5, 6) and parse_starts(" 0x3 ") == (0, 3)
    for bad in ("5", "5x", "x6", "5x6x1", "-1x2", "ax2", ""):
        with pytest.raises(argparse.ArgumentTypeError, match="want PxA"):
            parse_starts(bad)
    assert parse_search("5x6") == ((5, 6), 1) and parse_search("5x6:3") == ((5, 6), 3)
    assert format_search((5, 6), 3) == "5x6:3" and format_search((1, 2)) == "1x2" == format_starts((1, 2))
    for bad in ("5x6:0", "5x6:x", "5x6:3:1", ":3"):
        with pytest.raises(argparse.ArgumentTypeError, match="want PxA"):
            parse_search(bad)
    config = ComparisonConfig("m", "d", best_of_n_starts=(3, 4))
    assert config.identity()["best_of_n_starts"] == [3, 4]  # a resumed run must have the same starts
    chosen = _best_of_n_config(type("Ctx", (), {"config": config})())
    assert (chosen.search_part_starts, chosen.search_antipodal_starts) == (3, 4)


def _outcomes(best) -> list[tuple]:
    return [(r["id"], r["metrics"]["best_of_n"]["outcome"], r["metrics"]["best_of_n"]["rank"],
             r["metrics"]["best_of_n"].get("pass"), r["metrics"].get("verification", {}).get("passed"))
            for r in best.results]


@pytest.mark.skipif(not __import__("graspopt.scheduler").scheduler.can_fork(), reason="forked workers: Linux only")
def test_two_workers_deliver_exactly_what_one_worker_does(monkeypatch):
    """The workers refine and verify ahead in rank order; the records, their order and outcomes,
    and the counts are those of one worker, whatever verifies (or nothing) and in either pass."""
    from llm_frontend import best_of_n as module
    from llm_frontend.best_of_n import BestOfNConfig, best_of_n

    monkeypatch.setattr(module, "warm_up", lambda *args: None)
    for passing in ({"passes"}, {"deep"}, {"off-part"}, {"failed"}, set()):
        for search in (0, 2):
            _fake_pipeline(monkeypatch, passing)
            one = best_of_n(_proposals(), BestOfNConfig(search_proposals=search))
            two = best_of_n(_proposals(), BestOfNConfig(search_proposals=search, workers=2))
            assert _outcomes(two) == _outcomes(one), (passing, search)
            assert (two.verified, two.tried, two.refined, two.verifications) == \
                (one.verified, one.tried, one.refined, one.verifications)
            assert two.workers == 2 and two.wall_s > 0
    with pytest.raises(ValueError, match="workers"):
        BestOfNConfig(workers=0)


def test_the_fallback_runs_only_when_no_proposal_verified_and_its_grasp_is_marked_as_such(monkeypatch):
    from llm_frontend.best_of_n import BestOfNConfig, FallbackUnavailable, best_of_n_with_fallback, delivered_summary

    def never():
        raise AssertionError("the fallback ran although a proposal verified")

    refined, _ = _fake_pipeline(monkeypatch, {"passes", "retrieved-a"})
    delivered = best_of_n_with_fallback(_proposals(), never, BestOfNConfig())
    assert delivered.verified and delivered.fallback is None and delivered.results[0]["id"] == "passes"
    retrieved = [_Record(_refined("retrieved-a", True), 0.02), _Record(_refined("retrieved-b", True), 0.01)]
    for record in retrieved:
        record.refined["provenance"] = {"retrieved_object": "mug-s9"}
    refined, simulated = _fake_pipeline(monkeypatch, {"retrieved-a"})
    delivered = best_of_n_with_fallback(_proposals(), lambda: retrieved, BestOfNConfig())
    assert delivered.verified and not delivered.proposals.verified and delivered.fallback.verified
    # The fallback's records in one full pass, cheapest gap first; the proposals' two passes before them.
    assert refined[-2:] == ["retrieved-b", "retrieved-a"] and simulated[-2:] == ["retrieved-b", "retrieved-a"]
    ids = [r["id"] for r in delivered.results]
    assert ids[0] == "retrieved-a" and ids[-1] == "retrieved-b" and len(ids) == 7
    assert delivered.results[0]["metrics"]["best_of_n"]["fallback"] is True
    assert not any(r["metrics"]["best_of_n"].get("fallback") for r in delivered.results[1:6])
    text = delivered_summary(delivered, 5, "lift", 0.1)
    assert "none verified" in text and "NONE VERIFIED" not in text
    assert "the first listed (retrieved-a, retrieved from mug-s9) passed" in text and "not the model's proposal" in text
    _fake_pipeline(monkeypatch, set())
    nothing = best_of_n_with_fallback(_proposals(), lambda: retrieved, BestOfNConfig())
    assert not nothing.verified and "fallback: 2 retrieved" in delivered_summary(nothing, 5, "lift", 0.1)
    assert "NONE VERIFIED" in delivered_summary(nothing, 5, "lift", 0.1)

    def unavailable():
        raise FallbackUnavailable("no dataset to retrieve from")

    missing = best_of_n_with_fallback(_proposals(), unavailable, BestOfNConfig())
    assert not missing.verified and missing.fallback is None and missing.results == missing.proposals.results
    text = delivered_summary(missing, 5, "lift", 0.1)
    assert "NONE VERIFIED" in text and "no fallback: no dataset to retrieve from" in text


@pytest.mark.slow
def test_the_retrieval_fallback_refines_and_verifies_training_grasps_for_the_request():
    """The real pipeline: training grasps retrieved for a Barrett request on the body of an unseen
    mug, refined and simulated; whatever comes back first keeps the instruction if it passed."""
    from graspopt.objects import load_object
    from graspopt.record import ObjectRef
    from llm_frontend.best_of_n import BestOfN, after_fallback
    from llm_frontend.generate import retrieval_fallback
    from llm_frontend.instruction import parse_instruction
    from llm_frontend.pointcloud import cloud_from_object
    from llm_frontend.retrieval import build_index

    mug = load_object("mug-s0-188d427e")  # a validation object: not in the index's train split
    from graspopt import hands

    parsed = parse_instruction("Grasp the mug by its body with the Barrett hand.",
                               hands={"barrett": hands.load_hand_spec("barrett")}, part_names=mug.part_names,
                               category=mug.category)
    built = []
    offer = retrieval_fallback(lambda: built.append(1) or build_index(DATASET), cloud_from_object(mug, 1024, 0),
                               "barrett", parsed, ObjectRef(id=mug.object_id), num=2, seed=0)
    assert not built  # the index is built only when the fallback is called
    delivered = after_fallback(BestOfN([], False, 0, 0, 0.0, 0.0), offer)
    assert built == [1] and delivered.fallback is not None and len(delivered.results) == 2
    assert delivered.fallback.tried == (1 if delivered.fallback.results[0]["metrics"].get("verification", {}).get(
        "passed") else 2)  # lazy: the second is tried only if the first did not verify
    assert all("retrieval" in r["source"] and r["metrics"]["best_of_n"]["fallback"] for r in delivered.results)
    for data in delivered.results:  # a failed refinement is never simulated
        metrics = data["metrics"]
        assert ("verification" in metrics) <= metrics.get("refine", {}).get("success", False)
    if delivered.verified:
        first = delivered.results[0]
        assert first["metrics"]["verification"]["passed"] and first["metrics"]["penetration_cm"] <= 0.1
        assert "body" in {c["part"] for c in first["contact_details"]}


def test_best_of_n_config_rejects_an_unknown_order():
    from llm_frontend.best_of_n import BestOfNConfig

    with pytest.raises(ValueError, match="lazy, refine_all"):
        BestOfNConfig(order="greedy")


def test_the_cheap_score_prefers_fingers_on_the_instructed_part(monkeypatch):
    """On a real plant: a dataset grasp on its part scores near 0; the same grasp 15 cm away
    scores more; a part the grasp does not touch scores more than the one it touches."""
    from graspopt.record import InstructionTarget
    from graspopt.workbench import get_workbench
    from llm_frontend import comparison
    from llm_frontend.best_of_n import proposal_gap_m

    monkeypatch.chdir(ROOT)
    config = comparison.ComparisonConfig(str(MODEL), str(DATASET))
    request = comparison.sample_requests(DATASET, "test", 1, 0)[PICKS[2]]  # jaco mid
    reference = comparison.get_context(config).references[request.reference]
    bench = get_workbench(reference.hand, reference.object)
    touched = sorted({d["part"] for d in reference.contact_details or []})
    other = next(p for p in bench.object.part_names if p not in touched)
    on_part = reference.with_updates(contacts={}, instruction_target=InstructionTarget(touched[0]))
    position = list(np.asarray(reference.position_m) + [0.0, 0.0, 0.15])
    assert proposal_gap_m(on_part, bench) < 0.02
    assert proposal_gap_m(on_part.with_updates(position_m=position), bench) > proposal_gap_m(on_part, bench) + 0.05
    assert proposal_gap_m(on_part.with_updates(instruction_target=InstructionTarget(other)), bench) > \
        proposal_gap_m(on_part, bench)
    # The score's distance-only query is the full pair query without its witness points.
    q = bench.spec.joint_vector(reference.joints)
    full = sorted((p.link, p.part, p.distance_m) for p in bench.query.hand_object_distances(reference.X_OH(), q, 0.2))
    assert len(full) > 10 and sorted(bench.query.link_part_distances(reference.X_OH(), q, 0.2)) == full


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


def test_the_speed_benchmark_pairs_the_variants_on_the_same_requests():
    sys.path.insert(0, str(ROOT / "benchmarks"))
    import generate_speed

    def row(variant, conversation, time_s, verified, grasp):
        return {"variant": variant, "conversation": conversation, "time_s": time_s, "verified": verified,
                "intent": verified, "tried": 8 if variant == "refine_all:1" else 1, "delivered_id": grasp}

    results = [row("refine_all:1", "a", 10.0, True, "g1"), row("lazy:2", "a", 4.0, True, "g2"),
               row("refine_all:1", "b", 8.0, False, None), row("lazy:2", "b", 8.0, False, None)]
    text = generate_speed.agreement(results)
    assert text.startswith("lazy:2 against refine_all:1: 2 of 2 requests verified by both or by neither; "
                           "the same grasp delivered for 1 of 2")
    assert "lazy:2 takes a median 0.40" in text
    lines = generate_speed.table(results).splitlines()
    assert lines[2].startswith("| refine_all:1 | 2 | 1 | 50 ") and "| 10.00 [10.00, 10.00] | - | 9.00 | 18.00 | 8.00 |" in lines[2]
    # With the reference workload timed before each request, times are also read in its units.
    timed = [{**r, "reference_s": 2.0 if r["conversation"] == "a" else 4.0} for r in results]
    assert "| 4.00 [4.00, 4.00] | 2.00 [2.00, 2.00] |" in generate_speed.table(timed).splitlines()[3]
    assert "median 3.00 s [min 2.00, max 4.00] over 2 requests" in generate_speed.reference_summary(timed)
    assert generate_speed.reference_summary(results) == "reference workload: not timed in these results"
    # A file written before variants (it names the order only) reads as one worker.
    assert generate_speed.table([{**results[0], "variant": None, "order": "lazy"}]).splitlines()[2].startswith("| lazy:1 |")
    assert generate_speed.parse_variants("lazy:2,refine_all,lazy:2:1x2,lazy:2:5x6:3") == [
        ("lazy", 2, None, 1), ("refine_all", 1, None, 1), ("lazy", 2, (1, 2), 1), ("lazy", 2, (5, 6), 3)]
    assert generate_speed.variant_name("lazy", 2, (1, 2)) == "lazy:2:1x2" and generate_speed.variant_name("lazy", 2) == "lazy:2"
    assert generate_speed.variant_name("lazy", 2, (5, 6), 3) == "lazy:2:5x6:3"
    for bad in ("lazy:0", "greedy:1", "lazy:1,lazy:1", "", "lazy:2:5", "lazy:2:1x2:0", "lazy:2:1x2:3:1", "lazy:2::3"):
        with pytest.raises(argparse.ArgumentTypeError):
            generate_speed.parse_variants(bad)


def test_the_speed_benchmarks_reference_is_one_fixed_dataset_grasp_moved_a_centimetre():
    sys.path.insert(0, str(ROOT / "benchmarks"))
    import generate_speed
    from graspopt.dataset import load_records

    reference = generate_speed.reference_record(DATASET)
    first = min(load_records(DATASET, hand="allegro", split="train"), key=lambda r: r.record_id)
    assert reference.record_id == first.record_id + "-reference" and reference.hand == "allegro"
    assert np.allclose(np.asarray(reference.position_m) - np.asarray(first.position_m), [0.01, 0.0, 0.0])
    assert reference.joints == first.joints and reference.metrics == {}
    assert generate_speed.reference_record(DATASET).record_id == reference.record_id  # the same every run


def test_the_speed_benchmark_appends_each_request_and_resumes_only_its_own_run(tmp_path):
    from types import SimpleNamespace

    from graspopt.cli import UserError

    sys.path.insert(0, str(ROOT / "benchmarks"))
    import generate_speed

    args = SimpleNamespace(model="m", dataset="d", split="test", seed=0, per_cell=2, num=8, fallback=True,
                           variants=generate_speed.parse_variants("lazy:2"))
    identity = generate_speed.run_identity(args)
    out = tmp_path / "speed.jsonl"
    assert generate_speed.read_results(out, identity) == []  # nothing yet: a fresh run
    generate_speed.append_results(out, [{"conversation": "a", "variant": "lazy:2"}], identity)
    generate_speed.append_results(out, [{"conversation": "b", "variant": "lazy:2"}], identity)
    assert [r["conversation"] for r in generate_speed.read_results(out, identity)] == ["a", "b"]
    assert out.read_text().count('"run"') == 1  # the run is named once, first
    with out.open("a") as handle:
        handle.write('{"conversation": "c", "vari')  # a run killed mid-write
    assert [r["conversation"] for r in generate_speed.read_results(out, identity)] == ["a", "b"]
    generate_speed.append_results(out, [{"conversation": "c", "variant": "lazy:2"}], identity)  # the resumed run
    assert [r["conversation"] for r in generate_speed.read_results(out, identity)] == ["a", "b", "c"]
    with pytest.raises(UserError, match="another run .*differs in seed"):
        generate_speed.read_results(out, {**identity, "seed": 1})
    with pytest.raises(UserError, match="no such file"):
        generate_speed.read_results(tmp_path / "missing.jsonl")  # --results of a file that is not there
    old = tmp_path / "old.jsonl"
    old.write_text(json.dumps({"conversation": "a", "variant": "lazy:2"}) + "\n")
    assert len(generate_speed.read_results(old)) == 1  # printable
    with pytest.raises(UserError, match="cannot be resumed"):
        generate_speed.read_results(old, identity)


def test_a_finger_touching_two_parts_makes_the_contact_asked_for_on_either():
    from llm_frontend.evaluate import instruction_scores, meets_instruction

    data = {"contact_details": [
        {"finger": "thumb", "part": "body", "distance_m": 0.0}, {"finger": "thumb", "part": "handle", "distance_m": 0.001},
        {"finger": "index", "part": "body", "distance_m": 0.0}]}
    # the thumb's last contact is on the body, but it touches the handle too: as acceptance reads it
    assert instruction_scores(data, "handle", {"thumb": "handle"}) == {"part": True, "fingers": 1.0}
    assert instruction_scores(data, "handle", {"thumb": "handle", "index": "handle"})["fingers"] == 0.5
    assert not meets_instruction(data, "handle", {"thumb": "handle", "index": "handle"})
    assert meets_instruction(data, "body", {"thumb": "body", "index": "body"})
    assert instruction_scores({"contact_details": []}, "rim", {"thumb": "rim"}) == {"part": False, "fingers": 0.0}


def test_a_finger_asked_on_any_part_makes_its_contact_by_touching_any():
    from graspopt.record import ANY_PART
    from llm_frontend.evaluate import instruction_scores

    data = {"contact_details": [{"finger": "thumb", "part": "body", "distance_m": 0.0}]}
    assert instruction_scores(data, None, {"thumb": ANY_PART}) == {"fingers": 1.0}
    assert instruction_scores(data, None, {"thumb": ANY_PART, "index": ANY_PART}) == {"fingers": 0.5}


def test_reuse_takes_only_model_free_rows_and_only_from_the_same_run_with_another_model(tmp_path):
    from benchmarks import frontend as bench
    from graspopt.cli import UserError

    identity = {"model": "a", "model_crc32": 1, "split_models": {}, "dataset": "d", "split": "test", "seed": 0}
    other = tmp_path / "other.jsonl"
    lines = [{"run": {**identity, "model": "b", "model_crc32": 2}}] + [
        {"row": row, "conversation": "c1", "score": {"suc": True}, "commit": "abc"} for row in ("gt", "retrieval", "lm_raw")]
    other.write_text("".join(json.dumps(line) + "\n" for line in lines))
    reused = bench.reused_results(other, identity, ("gt", "retrieval", "lm_raw", "lm_best"))
    assert sorted(reused) == [("gt", "c1"), ("retrieval", "c1")]  # the LM's own rows are never reused
    assert reused[("gt", "c1")]["commit"] == "abc"  # each result keeps the commit it was computed at
    assert sorted(bench.reused_results(other, identity, ("gt",))) == [("gt", "c1")]  # only rows asked for
    with pytest.raises(UserError, match="differs in seed"):
        bench.reused_results(other, {**identity, "seed": 1}, ("gt",))
    # best-of-N's settings change only the best-of-N rows, so the model-free rows still apply
    assert sorted(bench.reused_results(other, {**identity, "best_of_n_starts": [5, 6]}, ("gt",))) == [("gt", "c1")]
    with pytest.raises(UserError, match="not a results file"):
        bench.reused_results(tmp_path / "missing.jsonl", identity, ("gt",))
    # --reuse-rows narrows what is taken (after a refinement change, retrieval is recomputed)
    assert bench.reuse_rows("gt,synthesis,gt") == ("gt", "synthesis")
    with pytest.raises(UserError, match="lm_best cannot be reused"):
        bench.reuse_rows("gt,lm_best")


def test_compare_models_pairs_the_same_requests_of_two_runs_and_refuses_different_samples(tmp_path):
    from benchmarks.compare_models import paired_tables, read_pair, run_differences
    from graspopt.cli import UserError

    def write(name, run, intents):
        lines = [{"run": run}] + [{"row": "lm_best", "conversation": f"c{i}", "hand": "allegro", "level": "mid",
                                   "score": {"intent": v}} for i, v in enumerate(intents)]
        path = tmp_path / name
        path.write_text("".join(json.dumps(line) + "\n" for line in lines))
        return path

    run = {"model": "a", "dataset": "d", "split": "test", "seed": 0}
    a = write("a.jsonl", run, [True, True, False, True])
    b = write("b.jsonl", {**run, "model": "b"}, [True, False, False, False])
    line = next(row for row in paired_tables(a, b).splitlines() if row.startswith("| lm_best@A - lm_best@B"))
    assert line.startswith("| lm_best@A - lm_best@B | 4 | +50 [")  # (0 + 1 + 0 + 1) / 4
    with pytest.raises(UserError, match="differ in seed"):
        paired_tables(a, write("c.jsonl", {**run, "seed": 1}, [True]))
    # two settings of best-of-N on one model compare too, and the header says what differs
    starts = write("d.jsonl", {**run, "best_of_n_starts": [5, 6]}, [True, True, True, True])
    assert paired_tables(starts, a)
    (run_starts, _), (run_a, _) = read_pair(starts, a)
    assert run_differences(run_starts, run_a) == ["best_of_n_starts [5, 6] -> (not recorded)"]
    assert run_differences(run_a, {**run, "model": "b"}) == ["model a -> b"]
