"""One place that decides how every kernel is compiled.

Kernels are serial, cached and compiled with strict IEEE arithmetic (no fast-math). Fast-math
lets LLVM contract ``a*b + c`` into an FMA or reassociate sums differently in different
copies of a loop (it unswitches loops on runtime flags), so the same step could round
differently depending on where a chunk of steps ends: results would depend on how often a
callback runs. Strict arithmetic keeps every step bitwise reproducible whatever the chunking,
and keeps NaN visible to the blow-up detector. Measured cost: see docs/benchmarks.md.
"""

from __future__ import annotations

import functools

import numba

FASTMATH: bool = False

njit = functools.partial(numba.njit, cache=True, fastmath=FASTMATH, nogil=True)
"""``numba.njit`` with the project's flags: ``cache=True``, strict IEEE arithmetic."""
