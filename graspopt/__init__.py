"""graspopt: Drake-based multi-hand grasp synthesis."""

__version__ = "0.1.0"
