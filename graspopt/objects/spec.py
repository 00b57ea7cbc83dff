"""The data that defines a library category: parts, parameter ranges, density and a builder."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

# A builder maps sampled parameters to labelled convex point sets: [(part, (n, 3) points), ...].
# It works in a builder frame with z up; the library recentres the result to frame O.
Builder = Callable[[dict[str, float]], list[tuple[str, np.ndarray]]]


@dataclass(frozen=True)
class CategorySpec:
    """One procedural object category.

    Attributes:
        name: category name, e.g. "mug" (lower case, underscores).
        description: one line, including the canonical resting orientation.
        parts: every part the builder emits, in label order.
        param_ranges_m: parameter -> (low, high), sampled uniformly per instance (metres unless
            the name ends in _rad).
        density_kg_m3: the material density for really hollow categories (mug, cup, bowl, pan:
            open cavity), else the bulk density of the solid stand-in (a closed hollow object
            such as a teapot gets a low value, so that the mass is realistic).
        build: the builder.
        version: bump when the builder's geometry changes, so that old object ids stop matching.
    """

    name: str
    description: str
    parts: tuple[str, ...]
    param_ranges_m: dict[str, tuple[float, float]]
    density_kg_m3: float
    build: Builder
    version: int = 1
