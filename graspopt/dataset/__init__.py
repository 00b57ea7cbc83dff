"""The Multi-GraspSet dataset: verified grasp records -> annotated, split, Parquet, with a card.

Splits are by object instance (stratified by category); one Parquet config per hand (joint counts
differ) plus the conversations. `load_records` reads grasps back as `GraspRecord`s; the converters
give DexGraspNet's qpos dicts and 4x4 wrist matrices. CLI: `python -m graspopt.dataset --help`;
layout and schema: docs/dataset.md.
"""

from graspopt.dataset.build import BuildReport, build_dataset
from graspopt.dataset.convert import dexgraspnet_euler_xyz, to_dexgraspnet, to_matrices
from graspopt.dataset.splits import SPLITS, split_objects
from graspopt.dataset.tables import DatasetError, load_conversations, load_records, read_objects
from graspopt.dataset.stats import dataset_stats, format_stats, reverify

__all__ = [
    "BuildReport", "DatasetError", "SPLITS", "build_dataset", "dataset_stats", "dexgraspnet_euler_xyz",
    "format_stats", "load_conversations", "load_records", "read_objects", "reverify", "split_objects",
    "to_dexgraspnet", "to_matrices",
]
