"""Test-wide defaults: a writable Numba cache, import paths, and the agents and studies fixtures.

``tests/naive.py`` (slow reference implementations) is imported as ``naive``. The repository
root goes first on ``sys.path``: pytest puts ``tests/`` there, where the folder ``tests/dem``
(no ``__init__.py``) would otherwise shadow the editable-installed package ``dem`` as a
namespace package (setuptools' editable finder runs after the path finder).
"""

from __future__ import annotations

import os
import sys
import tempfile
from pathlib import Path

import pytest

os.environ.setdefault("NUMBA_CACHE_DIR", str(Path(tempfile.gettempdir()) / "nbc_shake_env_tests"))
_TESTS = Path(__file__).resolve().parent
for _p in (str(_TESTS), str(_TESTS.parent)):
    if _p in sys.path:
        sys.path.remove(_p)
    sys.path.insert(0, _p)


@pytest.fixture(scope="session")
def bed_cache(tmp_path_factory) -> str:
    """A settled-bed cache folder shared by every agents and studies test (and their worker processes)."""
    path = os.environ.get("SHAKE_ENV_TEST_BED_CACHE") or str(tmp_path_factory.mktemp("beds"))
    return path


@pytest.fixture
def tiny(bed_cache, tmp_path):
    """Factory of tiny-preset SearchConfigs writing into this test's folder."""
    from agents import SearchConfig

    def make(method: str, **kw) -> SearchConfig:
        kw.setdefault("out", str(tmp_path / method))
        kw.setdefault("workers", 0)
        kw.setdefault("references", False)
        kw.setdefault("progress", False)
        kw.setdefault("bed_seeds", (0,))
        return SearchConfig(method=method, preset="tiny", cache_dir=bed_cache, **kw)

    return make
