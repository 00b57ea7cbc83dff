"""Shared test settings: fixtures folder, a private COACD cache."""

from pathlib import Path

import pytest

import graspopt  # noqa: F401  (loads Drake's parser before anything imports coacd)

FIXTURES = Path(__file__).parent / "fixtures"


@pytest.fixture(autouse=True, scope="session")
def _private_cache(tmp_path_factory):
    import os

    os.environ.setdefault("GRASPOPT_CACHE", str(tmp_path_factory.mktemp("graspopt_cache")))
    yield
