"""The procedural object library: category registry, seeded sampling and stable object ids."""

from __future__ import annotations

import hashlib
import json
import re

import numpy as np

from graspopt.objects import kitchen, tools
from graspopt.objects.instance import ObjectError, ObjectInstance, instance_from_pieces
from graspopt.objects.spec import CategorySpec

# Bump when the sampling scheme or the id hash changes for every category at once.
LIBRARY_VERSION = 1
LIBRARY_ID_PATTERN = re.compile(r"^(?P<category>[a-z_]+)-s(?P<seed>\d+)-(?P<hash>[0-9a-f]{8})$")

_REGISTRY: dict[str, CategorySpec] = {spec.name: spec for spec in kitchen.CATEGORIES + tools.CATEGORIES}


def list_categories() -> list[str]:
    """Names of all library categories, sorted."""
    return sorted(_REGISTRY)


def category_spec(category: str) -> CategorySpec:
    """The spec of `category`; ObjectError listing the known categories if there is none."""
    try:
        return _REGISTRY[category]
    except KeyError:
        raise ObjectError(f"unknown object category {category!r}; known categories: "
                          f"{', '.join(list_categories())}") from None


def category_info() -> list[dict]:
    """One JSON-ready dict per category: name, description, parts, dimension ranges, density."""
    return [{"name": spec.name, "description": spec.description, "parts": list(spec.parts),
             "dimension_ranges_m": {k: [lo, hi] for k, (lo, hi) in spec.param_ranges_m.items()},
             "density_kg_m3": spec.density_kg_m3}
            for spec in (_REGISTRY[name] for name in list_categories())]


def sample_params(spec: CategorySpec, seed: int) -> dict[str, float]:
    """Draw each parameter uniformly from its range, in declaration order, with default_rng(seed)."""
    rng = np.random.default_rng(seed)
    return {name: float(rng.uniform(lo, hi)) for name, (lo, hi) in spec.param_ranges_m.items()}


def params_hash(spec: CategorySpec, params: dict[str, float]) -> str:
    """8 hex digits identifying (library version, category version, exact parameter values)."""
    payload = json.dumps({"library": LIBRARY_VERSION, "category": spec.name,
                          "version": spec.version, "params": {k: repr(v) for k, v in params.items()}},
                         sort_keys=True)
    return hashlib.sha256(payload.encode()).hexdigest()[:8]


def make_object(category: str, seed: int = 0) -> ObjectInstance:
    """Build the library object `category` with shape parameters drawn from default_rng(seed).

    The same (category, seed) always gives the identical mesh and object id.
    """
    spec = category_spec(category)
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ObjectError(f"seed must be a non-negative integer, got {seed!r}")
    seed = int(seed)
    params = sample_params(spec, seed)
    pieces = spec.build(params)
    unknown = {part for part, _ in pieces} - set(spec.parts)
    if unknown:
        raise ObjectError(f"internal: builder of {category!r} emitted undeclared parts {unknown}")
    object_id = f"{spec.name}-s{seed}-{params_hash(spec, params)}"
    return instance_from_pieces(object_id=object_id, category=spec.name, seed=seed, params=params,
                                part_names=spec.parts, pieces=pieces,
                                density_kg_m3=spec.density_kg_m3, source="library")


def object_from_id(object_id: str) -> ObjectInstance:
    """Regenerate a library object from its id and check that the parameter hash still matches."""
    match = LIBRARY_ID_PATTERN.match(object_id)
    if match is None:
        raise ObjectError(f"{object_id!r} is not a library object id (expected CATEGORY-sSEED-HASH8, "
                          f"e.g. mug-s3-1a2b3c4d)")
    obj = make_object(match["category"], int(match["seed"]))
    if obj.object_id != object_id:
        raise ObjectError(f"object id {object_id!r} does not match this library version, which "
                          f"builds {obj.object_id!r} for {match['category']} seed {match['seed']}; "
                          f"the object was made by a different graspopt version")
    return obj
