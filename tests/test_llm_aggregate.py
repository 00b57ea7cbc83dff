"""The comparison table's statistics: bootstrap intervals and per-method, per-hand aggregation."""

import numpy as np
import pytest

from llm_frontend import aggregate
from llm_frontend.aggregate import Estimate, aggregate as aggregate_results, bootstrap_interval, estimate


def test_bootstrap_of_a_constant_is_that_constant():
    assert bootstrap_interval([1.0] * 20) == (1.0, 1.0)
    assert bootstrap_interval([0.25]) == (0.25, 0.25)


def test_bootstrap_of_a_fair_coin_matches_the_normal_approximation():
    values = [1.0, 0.0] * 100  # p = 0.5, n = 200: the 95 % half-width is 1.96 * sqrt(0.25 / 200) = 0.069
    low, high = bootstrap_interval(values, resamples=4000, seed=3)
    assert low == pytest.approx(0.5 - 0.069, abs=0.01) and high == pytest.approx(0.5 + 0.069, abs=0.01)


def test_bootstrap_is_seeded_and_the_seed_matters():
    values = np.random.default_rng(0).random(30)
    assert bootstrap_interval(values, seed=1) == bootstrap_interval(values, seed=1)
    assert bootstrap_interval(values, seed=1) != bootstrap_interval(values, seed=2)
    with pytest.raises(ValueError, match="at least one"):
        bootstrap_interval([])


def test_estimate_leaves_out_what_does_not_apply_and_counts_booleans():
    assert estimate([True, False, None, float("nan"), True, True]).mean == pytest.approx(0.75)
    assert estimate([True, False, None, True, True]).n == 4
    assert estimate([None, None]) == Estimate(None, None, None, 0)


def _result(row, hand, **score):
    return {"row": row, "hand": hand, "level": "mid", "score": score, "time_s": 1.0}


def test_aggregation_groups_by_method_and_hand_and_pools_all():
    results = [_result("lm", "allegro", suc=True, cd_cm=2.0), _result("lm", "allegro", suc=False, cd_cm=4.0),
               _result("lm", "panda", suc=True, cd_cm=None), _result("gt", "panda", suc=True, cd_cm=0.0)]
    table = aggregate_results(results, resamples=200, seed=0)
    assert set(table) == {("lm", "allegro"), ("lm", "panda"), ("lm", "all"), ("gt", "panda"), ("gt", "all")}
    assert table[("lm", "allegro")]["suc"].mean == 0.5 and table[("lm", "allegro")]["cd_cm"].mean == 3.0
    assert table[("lm", "all")]["n"] == 3
    assert table[("lm", "all")]["suc"].mean == pytest.approx(2 / 3)
    assert table[("lm", "all")]["cd_cm"].n == 2  # the request that delivered nothing has no CD
    assert table[("lm", "all")]["part"].n == 0


def test_a_cell_interval_does_not_depend_on_the_other_rows():
    lm = [_result("lm", "allegro", suc=bool(i % 3)) for i in range(12)]
    alone = aggregate_results(lm, seed=5)[("lm", "allegro")]["suc"]
    with_others = aggregate_results(lm + [_result("gt", "allegro", suc=True)] * 4, seed=5)[("lm", "allegro")]["suc"]
    assert alone == with_others


def test_markdown_table_prints_rates_in_percent_with_intervals_and_notes_missing_rows():
    results = [_result("lm", "allegro", suc=True, intent=False), _result("lm", "allegro", suc=True, intent=True)]
    text = aggregate.markdown_table(aggregate_results(results, seed=0), ["lm", "retrieval"], "all",
                                    {"retrieval": "not available"})
    lm_line = next(line for line in text.splitlines() if line.startswith("| lm |"))
    assert "| 100 [100, 100] |" in lm_line and "| 50 [0, 100] |" in lm_line
    assert "| retrieval | 0 | not available |" in text


def test_the_paired_difference_compares_two_methods_on_the_same_requests_only():
    def result(row, conversation, hand, intent):
        return {"row": row, "conversation": conversation, "hand": hand, "level": "mid", "score": {"intent": intent}}

    results = [result("a", f"c{i}", "panda" if i % 2 else "jaco", True) for i in range(20)]
    results += [result("b", f"c{i}", "panda" if i % 2 else "jaco", i < 10) for i in range(20)]
    results += [result("b", "only-b", "panda", False), result("a", "no-score", "jaco", None)]
    both = aggregate.paired_difference(results, "a", "b")
    assert both.n == 20 and both.mean == pytest.approx(0.5) and 0 < both.low < 0.5 < both.high
    assert aggregate.paired_difference(results, "b", "a").mean == pytest.approx(-0.5)
    assert aggregate.paired_difference(results, "a", "b", group="panda").n == 10
    same = aggregate.paired_difference(results, "a", "a")
    assert (same.mean, same.low, same.high) == (0.0, 0.0, 0.0)  # a method against itself: exactly no difference
    table = aggregate.paired_table(results, [("a", "b"), ("a", "missing")])
    assert "| a - b | 20 | +50 [" in table and "missing" not in table


def test_a_paired_table_of_a_mean_reads_in_its_own_unit():
    results = [{"row": row, "conversation": f"c{i}", "hand": "barrett", "level": "low",
                "score": {"cd_cm": 10.0 + i + (2.5 if row == "a" else 0.0)}} for row in "ab" for i in range(8)]
    table = aggregate.paired_table(results, [("a", "b")], "cd_cm")
    assert "| A - B (cd_cm) |" in table and "| a - b | 8 | +2.50 [+2.50, +2.50] |" in table
