"""Cheap pre-simulation features of a grasp candidate and the lift screen that ranks candidates."""

from types import SimpleNamespace

import numpy as np
import pytest
from pydrake.math import RigidTransform

import graspopt  # noqa: F401
from graspopt import attempt
from graspopt.candidate import (MAX_LIFT_SCORE, LiftScreenConfig, closing_travel, lift_score, max_opposition,
                                normal_imbalance, pressing, squeeze_imbalance)
from graspopt.hands import HandKinematics, load_hand_spec
from graspopt.synthesis import rank_scored

PANDA_PRISMATIC = {"panda_finger_joint1", "panda_finger_joint2"}


@pytest.fixture(scope="module")
def panda():
    spec = load_hand_spec("panda")
    return spec, HandKinematics(spec)


def test_closing_travel_is_zero_at_the_closing_limit_and_capped_at_one_squeeze_step(panda):
    spec, _ = panda
    assert closing_travel(spec, np.zeros(2), PANDA_PRISMATIC).tolist() == [0.0, 0.0]  # fingers shut: no room
    assert closing_travel(spec, np.array(spec.open_pose), PANDA_PRISMATIC).tolist() == [1.0, 1.0]
    assert closing_travel(spec, np.array([0.005, 0.005]), PANDA_PRISMATIC) == pytest.approx([0.5, 0.5])


def test_pressing_is_one_into_a_face_the_finger_closes_on_and_zero_along_it(panda):
    spec, kinematics = panda
    q = np.array([0.02, 0.02])
    pad = kinematics.link_poses(RigidTransform(), q)["panda_leftfinger"].translation() + [0.0, 0.0, 0.05]

    def press(normal):
        detail = {"link": "panda_leftfinger", "finger": "left", "point_O": pad, "normal_O": normal}
        return pressing(kinematics, spec, RigidTransform(), q, [detail], PANDA_PRISMATIC)["left"]

    # The left finger sits at +y and closes toward -y: a face whose outward normal is +y is pressed.
    assert press([0.0, 1.0, 0.0]) == pytest.approx(1.0)
    assert press([0.0, -1.0, 0.0]) == pytest.approx(-1.0)
    assert press([0.0, 0.0, 1.0]) == pytest.approx(0.0, abs=1e-9)


def test_opposed_normals_balance_and_one_sided_normals_do_not():
    opposed = {"a": np.array([1.0, 0, 0]), "b": np.array([-1.0, 0, 0])}
    one_side = {"a": np.array([1.0, 0, 0]), "b": np.array([0.0, 1.0, 0]) / 1.0}
    assert normal_imbalance(opposed) == pytest.approx(0.0)
    assert max_opposition(opposed) == pytest.approx(1.0)
    assert normal_imbalance(one_side) == pytest.approx(np.sqrt(0.5))
    assert max_opposition(one_side) == pytest.approx(0.0)
    assert squeeze_imbalance(opposed, {"a": 1.0, "b": 1.0}) == pytest.approx(0.0)
    assert squeeze_imbalance(opposed, {"a": 1.0, "b": 0.0}) == pytest.approx(1.0)  # only one finger presses
    assert squeeze_imbalance(opposed, {}) == 1.0


def test_lift_score_gives_one_point_per_condition():
    config = LiftScreenConfig()
    good = {"epsilon": 0.05, "fc_residual": 0.0, "min_press": 0.9, "near_links": 2}
    assert lift_score(good, config) == (MAX_LIFT_SCORE, 0.05)
    assert lift_score({**good, "epsilon": 0.0}, config)[0] == 3
    assert lift_score({**good, "fc_residual": 0.2, "min_press": 0.1}, config)[0] == 2
    assert lift_score({"epsilon": 0.0, "fc_residual": 0.3, "min_press": -1.0, "near_links": 0}, config)[0] == 0


def test_default_screen_is_inactive_and_bad_settings_are_refused():
    assert not LiftScreenConfig().active
    assert LiftScreenConfig(candidates=3).active and LiftScreenConfig(min_score=3).active
    with pytest.raises(ValueError):
        LiftScreenConfig(candidates=0)
    with pytest.raises(ValueError):
        LiftScreenConfig(min_score=MAX_LIFT_SCORE + 1)


def test_ranked_starts_keep_the_first_of_equal_scores():
    ranked = rank_scored([((1, -0.2), "a"), ((2, -0.5), "b"), ((1, -0.2), "c"), ((2, -0.5), "d")])
    assert [pose for _, pose in ranked] == ["b", "d", "a", "c"]


class _Task:
    def __init__(self, screen):
        self.config = type("Config", (), {"screen": screen})()


def _fake_candidates(monkeypatch, outcomes):
    """Make `attempt._candidate` return ``outcomes[start]`` (a rejection key or a lift score)."""
    tried = []

    def candidate(task, bench, closed):
        tried.append(closed)
        outcome = outcomes[closed]
        if isinstance(outcome, str):
            return outcome
        return attempt.Candidate(SimpleNamespace(X_OH=closed, q=None), [], [], {"score": outcome})

    monkeypatch.setattr(attempt, "_candidate", candidate)
    monkeypatch.setattr("graspopt.candidate.static_features", lambda bench, X, q, measured: measured)
    monkeypatch.setattr("graspopt.candidate.lift_score", lambda features, config: features["score"])
    return tried


def _simulation_order(screen, starts, take=None):
    """The starts whose candidates the attempt would simulate, in order (the first ``take``
    asked for), and the rejection keys recorded on the way."""
    reasons = []
    order = []
    for candidate in attempt._ranked(_Task(screen), None, starts, reasons):
        order.append(candidate.pose.X_OH)
        if len(order) == take:
            break
    return order, reasons


def test_the_screen_simulates_its_best_scoring_candidate_first(monkeypatch):
    tried = _fake_candidates(monkeypatch, {"s0": (2, 0.0), "s1": "penetrating", "s2": (3, 0.01), "s3": (4, 0.1)})
    order, reasons = _simulation_order(LiftScreenConfig(candidates=3), ["s0", "s1", "s2", "s3"], take=1)
    assert order == ["s2"] and tried == ["s0", "s1", "s2"]  # at most `candidates` projected
    assert reasons == ["penetrating"]


def test_the_next_best_candidates_follow_in_score_order(monkeypatch):
    _fake_candidates(monkeypatch, {"s0": (2, 0.0), "s1": (3, 0.0), "s2": (3, 0.01)})
    order, _ = _simulation_order(LiftScreenConfig(candidates=3, simulate=3), ["s0", "s1", "s2"])
    assert order == ["s2", "s1", "s0"]


def test_closure_first_simulates_every_candidate_in_force_closure_before_the_others(monkeypatch):
    _fake_candidates(monkeypatch, {"s0": (3, 0.0), "s1": (1, 0.02), "s2": (2, 0.01), "s3": (3, 0.0)})
    starts = ["s0", "s1", "s2", "s3"]
    assert _simulation_order(LiftScreenConfig(candidates=4, simulate=4), starts)[0] == ["s0", "s3", "s2", "s1"]
    closure_first = LiftScreenConfig(candidates=4, simulate=4, closure_first=True)
    assert _simulation_order(closure_first, starts)[0] == ["s2", "s1", "s0", "s3"]


def test_the_screen_stops_at_a_full_score_and_projects_the_rest_only_when_asked(monkeypatch):
    tried = _fake_candidates(monkeypatch, {"s0": (MAX_LIFT_SCORE, 0.0), "s1": (MAX_LIFT_SCORE, 0.5), "s2": (1, 0.0)})
    screen = LiftScreenConfig(candidates=3, simulate=3)
    assert _simulation_order(screen, ["s0", "s1", "s2"], take=1)[0] == ["s0"]
    assert tried == ["s0"]
    tried.clear()
    assert _simulation_order(screen, ["s0", "s1", "s2"])[0] == ["s0", "s1", "s2"]
    assert tried == ["s0", "s1", "s2"]


def test_candidates_below_the_minimum_score_are_never_simulated(monkeypatch):
    _fake_candidates(monkeypatch, {"s0": (2, 0.0)})
    assert _simulation_order(LiftScreenConfig(min_score=3), ["s0"]) == ([], ["screened_out"])
    _fake_candidates(monkeypatch, {"s0": (3, 0.0), "s1": (2, 0.0)})
    assert _simulation_order(LiftScreenConfig(candidates=2, min_score=3, simulate=2), ["s0", "s1"])[0] == ["s0"]


def test_without_the_screen_the_first_start_decides(monkeypatch):
    tried = _fake_candidates(monkeypatch, {"s0": "not_force_closure", "s1": (4, 0.1)})
    assert _simulation_order(LiftScreenConfig(), ["s0", "s1"]) == ([], ["not_force_closure"])
    assert tried == ["s0"]


def test_more_simulations_than_candidates_simulate_every_candidate(monkeypatch):
    assert LiftScreenConfig(candidates=2, simulate=5) == LiftScreenConfig(candidates=2, simulate=2)
    _fake_candidates(monkeypatch, {"s0": (2, 0.0), "s1": (3, 0.0), "s2": (4, 0.0)})
    assert _simulation_order(LiftScreenConfig(candidates=2, simulate=5), ["s0", "s1", "s2"])[0] == ["s1", "s0"]


def test_zero_simulations_are_refused():
    with pytest.raises(ValueError, match="simulate"):
        LiftScreenConfig(simulate=0)


def _verifier(passing):
    """A stand-in `verify` that passes the named candidates and records what it simulated."""
    simulated = []

    def verify(candidate):
        simulated.append(candidate)
        return SimpleNamespace(passed=candidate in passing)
    return verify, simulated


def _lazy(names, projected):
    for name in names:
        projected.append(name)
        yield name


def test_a_failed_lift_falls_back_to_the_next_candidate_until_one_passes():
    verify, simulated = _verifier({"c1"})
    projected = []
    chosen, result, count = attempt._first_to_pass(_lazy(["c0", "c1", "c2"], projected), verify, limit=3)
    assert (chosen, result.passed, count) == ("c1", True, 2) and simulated == ["c0", "c1"]
    assert projected == ["c0", "c1"]  # the candidate after the one that passed is never projected


def test_the_fallback_stops_at_its_simulation_limit():
    verify, simulated = _verifier({"c2"})
    chosen, result, count = attempt._first_to_pass(iter(["c0", "c1", "c2"]), verify, limit=2)
    assert (chosen, result.passed, count) == ("c1", False, 2) and simulated == ["c0", "c1"]


def test_an_attempt_without_candidates_simulates_nothing():
    verify, simulated = _verifier(set())
    assert attempt._first_to_pass(iter(()), verify, limit=3) == (None, None, 0) and simulated == []
