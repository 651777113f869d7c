"""Shared fixtures of the environment tests: one prepared tiny bed cache per session."""

from __future__ import annotations

import pytest

import dem
from shake_env import Scenario, bed_cache

BED_SEEDS = (0, 1)


@pytest.fixture(scope="session")
def tiny_cache(tmp_path_factory) -> str:
    """A cache folder holding the tiny preset's beds for seeds 0 and 1 (built once)."""
    d = tmp_path_factory.mktemp("beds")
    bed_cache.prepare_beds(dem.get_preset("tiny"), BED_SEEDS, d)
    return str(d)


@pytest.fixture(scope="session")
def short() -> Scenario:
    """A short study sinusoid (Gamma 1, 5 Hz, 0.05 s) to keep env tests cheap."""
    return Scenario(name="short", gamma=1.0, duration=0.05)
