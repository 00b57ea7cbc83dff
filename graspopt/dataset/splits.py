"""Train / val / test splits by object instance, stratified by category, deterministic."""

from __future__ import annotations

import math
import zlib
from collections import defaultdict
from typing import Iterable

import numpy as np

SPLITS = ("train", "val", "test")


def _round_half_up(x: float) -> int:
    return int(math.floor(x + 0.5))


def split_objects(
    object_ids_with_categories: Iterable[tuple[str, str]], seed: int, fractions=(0.8, 0.1, 0.1)
) -> dict[str, list[str]]:
    """Split object instances into train / val / test, per category.

    Each category's ids are sorted, shuffled with ``default_rng([seed, crc32(category)])`` and cut
    in that order into train, val, test. Val and test counts use cumulative rounding over the
    categories in sorted order, so the totals are ``round(N * f_val)`` and ``round(N * f_test)``
    even when every category is small (5 instances: half an object each; the categories then take
    turns giving one to val and one to test); at least one object per category stays in train.

    Args:
        object_ids_with_categories: (object_id, category) pairs; duplicates are ignored.
        seed: split seed.
        fractions: (train, val, test), non-negative, summing to 1.

    Returns:
        {"train": [...], "val": [...], "test": [...]}, each list sorted.
    """
    fractions = tuple(float(f) for f in fractions)
    if len(fractions) != 3 or min(fractions) < 0 or abs(sum(fractions) - 1.0) > 1e-9:
        raise ValueError(f"fractions must be three non-negative numbers summing to 1, got {fractions}")
    _, f_val, f_test = fractions
    by_category: dict[str, set[str]] = defaultdict(set)
    for object_id, category in object_ids_with_categories:
        by_category[str(category)].add(str(object_id))
    seen: dict[str, str] = {}
    for category, ids in by_category.items():
        for object_id in ids:
            if seen.setdefault(object_id, category) != category:
                raise ValueError(f"object {object_id} is listed under two categories: {seen[object_id]}, {category}")
    splits: dict[str, list[str]] = {name: [] for name in SPLITS}
    total, val_so_far, test_so_far = 0, 0, 0
    for category in sorted(by_category):
        ids = sorted(by_category[category])
        n = len(ids)
        total += n
        rng = np.random.default_rng([seed, zlib.crc32(category.encode())])
        order = [ids[i] for i in rng.permutation(n)]
        # Val and test take turns on the half objects: offset the test rounding by half a bin.
        n_test = _round_half_up(total * f_test - 0.5) - test_so_far
        n_val = _round_half_up(total * f_val) - val_so_far
        # Keep one object in train; val yields first (its cumulative rounding catches up later).
        n_test = max(0, min(n_test, n - 1))
        n_val = max(0, min(n_val, n - 1 - n_test))
        val_so_far += n_val
        test_so_far += n_test
        n_train = n - n_val - n_test
        splits["train"] += order[:n_train]
        splits["val"] += order[n_train:n_train + n_val]
        splits["test"] += order[n_train + n_val:]
    return {name: sorted(ids) for name, ids in splits.items()}
