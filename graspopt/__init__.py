"""graspopt: multi-hand grasp synthesis, refinement and verification on Drake."""

# Load Drake's parsers before anything can import `coacd`: coacd's bundled shared libraries,
# if loaded first, make Drake's SDFormat parser fail with "Caught an unknown exception!".
import pydrake.multibody.parsing  # noqa: F401,E402

__version__ = "0.1.0"
