"""Per-request scores of the front-end comparison, aggregated per method and hand with
seeded bootstrap 95 % intervals, and printed as Markdown tables.

A per-request result is a dict with at least ``row`` (the method), ``hand``, ``level`` and
``score`` (`llm_frontend.evaluate.grasp_score`-style keys: ``cd_cm``, ``pen_cm``, ``suc``,
``suc_dexgraspbench``, ``part``, ``fingers``, ``refine_success``, ``intent``; a key is absent or
None when it does not apply). Each column's estimate averages the requests where it applies.
"""

from __future__ import annotations

import zlib
from dataclasses import dataclass
from typing import Any, Iterable, Sequence

import numpy as np

# (score key, column header, is a rate): the table's columns, in order.
COLUMNS: tuple[tuple[str, str, bool], ...] = (
    ("cd_cm", "CD cm", False),
    ("pen_cm", "Pen cm", False),
    ("suc", "Suc lift", True),
    ("suc_dexgraspbench", "Suc dexgraspbench", True),
    ("part", "Part (mid/high)", True),
    ("fingers", "Fingers (high)", True),
    ("refine_success", "Refined", True),
    ("intent", "Intent", True),
)
ALL = "all"


@dataclass(frozen=True)
class Estimate:
    """A mean over ``n`` requests with its bootstrap interval [low, high]; None values when n = 0."""

    mean: float | None
    low: float | None
    high: float | None
    n: int


def bootstrap_interval(values: Sequence[float], resamples: int = 1000, seed: int = 0,
                       confidence: float = 0.95) -> tuple[float, float]:
    """Percentile bootstrap interval of the mean of ``values``: ``resamples`` resamples with
    replacement drawn by a generator seeded with ``seed``.

    Raises:
        ValueError: no values, or a confidence outside (0, 1).
    """
    values = np.asarray(values, dtype=float)
    if values.size == 0:
        raise ValueError("a bootstrap interval needs at least one value")
    if not 0 < confidence < 1:
        raise ValueError(f"confidence must lie in (0, 1), got {confidence}")
    rng = np.random.default_rng(seed)
    means = values[rng.integers(0, values.size, size=(resamples, values.size))].mean(axis=1)
    tail = (1 - confidence) / 2
    return float(np.quantile(means, tail)), float(np.quantile(means, 1 - tail))


def estimate(values: Iterable[Any], resamples: int = 1000, seed: int = 0) -> Estimate:
    """Mean and bootstrap interval of the values that apply (None and NaN are left out; booleans
    count as 0 / 1)."""
    kept = [float(v) for v in values if v is not None and np.isfinite(float(v))]
    if not kept:
        return Estimate(None, None, None, 0)
    low, high = bootstrap_interval(kept, resamples, seed)
    return Estimate(float(np.mean(kept)), low, high, len(kept))


def cell_seed(seed: int, row: str, group: str, column: str) -> int:
    """The bootstrap seed of one table cell: fixed by its names, so a cell's interval does not
    depend on which other rows or groups the table holds."""
    return seed ^ zlib.crc32(f"{row}|{group}|{column}".encode())


def aggregate(results: Sequence[dict], resamples: int = 1000, seed: int = 0) -> dict[tuple[str, str], dict]:
    """(row, hand or "all") -> {"n": requests, column key -> `Estimate`, "time_s": median seconds}."""
    groups: dict[tuple[str, str], list[dict]] = {}
    for result in results:
        for group in (result["hand"], ALL):
            groups.setdefault((result["row"], group), []).append(result)
    table: dict[tuple[str, str], dict] = {}
    for (row, group), members in groups.items():
        cells: dict[str, Any] = {"n": len(members)}
        for key, _, _ in COLUMNS:
            cells[key] = estimate((m["score"].get(key) for m in members), resamples, cell_seed(seed, row, group, key))
        times = [m["time_s"] for m in members if m.get("time_s") is not None]
        cells["time_s"] = float(np.median(times)) if times else None
        table[(row, group)] = cells
    return table


def format_cell(value: Estimate, rate: bool) -> str:
    """``"38 [25, 51]"`` (a rate, percent) or ``"10.48 [9.10, 12.00]"`` (a mean); "-" when nothing applies."""
    if value.n == 0:
        return "-"
    if rate:
        return f"{100 * value.mean:.0f} [{100 * value.low:.0f}, {100 * value.high:.0f}]"
    return f"{value.mean:.2f} [{value.low:.2f}, {value.high:.2f}]"


def markdown_table(table: dict[tuple[str, str], dict], rows: Sequence[str], group: str,
                   notes: dict[str, str] | None = None) -> str:
    """One Markdown table of ``group`` (a hand or "all"): a line per method in ``rows``; rates in
    percent with their 95 % intervals; a row without results reads ``notes[row]`` (e.g. "not
    available") or is left out."""
    header = ["method", "n", *(title for _, title, _ in COLUMNS), "median s"]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for row in rows:
        cells = table.get((row, group))
        if cells is None:
            if notes and row in notes:
                lines.append("| " + " | ".join([row, "0", notes[row]] + [""] * (len(header) - 3)) + " |")
            continue
        time_s = "-" if cells["time_s"] is None else f"{cells['time_s']:.2f}"
        lines.append("| " + " | ".join([row, str(cells["n"]),
                                        *(format_cell(cells[key], rate) for key, _, rate in COLUMNS), time_s]) + " |")
    return "\n".join(lines)


def timing_table(results: Sequence[dict], rows: Sequence[str]) -> str:
    """Markdown: per method, requests, mean method and scoring seconds per request, and the
    median seconds per delivered grasp (for best-of-N: per verified grasp, what a user waits)."""
    lines = ["| method | n | method s / request | scoring s / request | median s per delivered grasp | delivered |",
             "|---|---|---|---|---|---|"]
    for row in rows:
        members = [r for r in results if r["row"] == row]
        if not members:
            continue
        delivered = [r["time_s"] for r in members if r.get("delivered")]
        lines.append(f"| {row} | {len(members)} | {np.mean([r['time_s'] for r in members]):.2f} | "
                     f"{np.mean([r.get('score_s', 0.0) for r in members]):.2f} | "
                     + (f"{np.median(delivered):.2f}" if delivered else "-") + f" | {len(delivered)} |")
    return "\n".join(lines)


def paired_difference(results: Sequence[dict], row_a: str, row_b: str, key: str = "intent", group: str = ALL,
                      resamples: int = 1000, seed: int = 0) -> Estimate:
    """Mean over requests of ``row_a``'s ``key`` minus ``row_b``'s on the same request (the
    requests where both apply, in ``group``: a hand or "all"), with a bootstrap interval over
    requests: the paired comparison, tighter than two unpaired intervals side by side."""
    def by_request(row: str) -> dict[str, float]:
        return {r["conversation"]: float(r["score"][key]) for r in results
                if r["row"] == row and group in (ALL, r["hand"]) and r["score"].get(key) is not None}

    a, b = by_request(row_a), by_request(row_b)
    shared = sorted(set(a) & set(b))
    return estimate([a[c] - b[c] for c in shared], resamples, cell_seed(seed, f"{row_a}-{row_b}", group, key))


def paired_table(results: Sequence[dict], pairs: Sequence[tuple[str, str]], key: str = "intent",
                 resamples: int = 1000, seed: int = 0) -> str:
    """Markdown: per pair (A, B), the paired difference A - B of ``key`` (a rate in percentage
    points, or a mean in its own unit, e.g. cm), overall and per hand, with 95 % intervals; an
    interval above 0 means A is ahead beyond resampling noise (for a rate)."""
    rate = next((is_rate for column, _, is_rate in COLUMNS if column == key), True)
    scale, digits = (100, 0) if rate else (1, 2)
    hands = sorted({r["hand"] for r in results})
    lines = [f"| A - B ({key}{', points' if rate else ''}) | n | " + " | ".join([ALL, *hands]) + " |",
             "|" + "---|" * (len(hands) + 3)]
    for row_a, row_b in pairs:
        cells = [paired_difference(results, row_a, row_b, key, group, resamples, seed) for group in (ALL, *hands)]
        if cells[0].n == 0:
            continue
        text = [f"{scale * c.mean:+.{digits}f} [{scale * c.low:+.{digits}f}, {scale * c.high:+.{digits}f}]"
                if c.n else "-" for c in cells]
        lines.append(f"| {row_a} - {row_b} | {cells[0].n} | " + " | ".join(text) + " |")
    return "\n".join(lines)
