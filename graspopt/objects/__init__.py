"""Graspable objects: a seeded procedural library with semantic parts, and mesh import.

Every object is an `ObjectInstance` in frame O (z up, origin at the bounding-box centre, metres):
a watertight mesh with a part label per face, convex pieces (labelled by part) for collision
queries, and mass properties. CLI: `python -m graspopt.objects --help`.
"""

from graspopt.objects.cli import main
from graspopt.objects.importer import default_cache_dir, import_first_hint, import_mesh, load_object
from graspopt.objects.instance import (
    ConvexPiece, ObjectError, ObjectInstance, SurfaceSamples, export_object, sample_surface)
from graspopt.objects.library import category_info, list_categories, make_object
from graspopt.objects.source import load_reference, reference_json, source_digest

__all__ = [
    "ConvexPiece", "ObjectError", "ObjectInstance", "SurfaceSamples", "category_info", "default_cache_dir",
    "export_object", "import_first_hint", "import_mesh", "list_categories", "load_object", "load_reference",
    "main", "make_object", "reference_json", "sample_surface", "source_digest",
]
