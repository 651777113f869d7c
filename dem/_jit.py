"""One place that decides how every kernel is compiled.

Kernels are serial and cached. Fast-math flags are the STUMPY set: ``nnan`` and
``ninf`` are left out on purpose so that a blow-up still produces NaN and the
driver can detect it (``(x - y) + y`` must not turn NaN into 0).
"""

from __future__ import annotations

import functools

import numba

FASTMATH = {"nsz", "arcp", "contract", "afn", "reassoc"}

njit = functools.partial(numba.njit, cache=True, fastmath=FASTMATH, nogil=True)
"""``numba.njit`` with the project's flags: ``cache=True``, fast-math without nnan/ninf."""
