"""Fixtures of the agents tests: one settled-bed cache for the session, tiny study configs."""

from __future__ import annotations

import os

import pytest


@pytest.fixture(scope="session")
def bed_cache(tmp_path_factory) -> str:
    """A settled-bed cache folder shared by every agents test (and their worker processes)."""
    path = os.environ.get("SHAKE_ENV_TEST_BED_CACHE") or str(tmp_path_factory.mktemp("beds"))
    return path


@pytest.fixture
def tiny(bed_cache, tmp_path):
    """Factory of tiny-preset StudyConfigs writing into this test's folder."""
    from agents import StudyConfig

    def make(method: str, **kw) -> StudyConfig:
        kw.setdefault("out", str(tmp_path / method))
        kw.setdefault("workers", 0)
        kw.setdefault("references", False)
        kw.setdefault("progress", False)
        kw.setdefault("bed_seeds", (0,))
        return StudyConfig(method=method, preset="tiny", cache_dir=bed_cache, **kw)

    return make
