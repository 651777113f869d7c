"""Test-wide defaults: a writable Numba cache, and import paths.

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

os.environ.setdefault("NUMBA_CACHE_DIR", str(Path(tempfile.gettempdir()) / "nbc_shake_env_tests"))
_TESTS = Path(__file__).resolve().parent
for _p in (str(_TESTS), str(_TESTS.parent)):
    if _p in sys.path:
        sys.path.remove(_p)
    sys.path.insert(0, _p)
