"""Elementwise math that gives the same bits on every x86-64 CPU.

numpy picks its transcendental loops by CPU at run time: on AVX-512 machines ``np.power``,
``np.sin``, ``np.cos`` and ``np.exp`` of float64 arrays go through Intel's SVML or numpy's own
AVX-512 kernels, elsewhere through the C library. The two differ in the last bit of some
results, and the simulation is chaotic, so a grain mass ``4/3 pi r**3 rho`` one bit apart
grows into another bed and another trajectory. Everything the engine computes from such
functions goes through here instead: each element is one call of the C library's scalar
function, which is what numpy itself calls on CPUs without those kernels, so the results are
those numpy gives there. The loops are compiled (:mod:`dem._jit`); Numba vectorises calls of
``math.sin`` only with Intel's SVML (the ``icc_rt`` package, ``numba.config.USING_SVML``), and
then these functions call :mod:`math` element by element instead. Sums, products, ``sqrt`` and
the kernels' IEEE arithmetic (no fast-math) are the same on every CPU already.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from ._jit import njit

COMPILED: bool = not numba.config.USING_SVML
"""Whether the loops are compiled (False where Numba would vectorise them with SVML)."""


SIN, COS, EXP, CUBE = 0, 1, 2, 3


@njit
def _map(which, x, out):
    """out[i] = f(x[i]) for f = sin, cos, exp or pow(., 3) (``which``), one libm call each."""
    for i in range(x.size):
        v = x[i]
        if which == SIN:
            out[i] = math.sin(v)
        elif which == COS:
            out[i] = math.cos(v)
        elif which == EXP:
            out[i] = math.exp(v)
        else:
            out[i] = math.pow(v, 3.0)


def _apply(which, scalar, x):
    a = np.asarray(x, dtype=np.float64)
    flat = np.ascontiguousarray(a.ravel())
    if COMPILED:
        out = np.empty_like(flat)
        _map(which, flat, out)
    else:
        out = np.fromiter(map(scalar, flat.tolist()), np.float64, flat.size)
    out = out.reshape(a.shape)
    return out if out.ndim else out[()]


def sin(x):
    """``sin`` of each element by the C library (float64 array; a 0-d input gives a scalar)."""
    return _apply(SIN, math.sin, x)


def cos(x):
    """``cos`` of each element by the C library (float64 array; a 0-d input gives a scalar)."""
    return _apply(COS, math.cos, x)


def exp(x):
    """``exp`` of each element by the C library (float64 array; a 0-d input gives a scalar)."""
    return _apply(EXP, math.exp, x)


def cube(x):
    """``x**3`` of each element by the C library's ``pow(x, 3)`` (float64; 0-d gives a scalar)."""
    return _apply(CUBE, lambda v: math.pow(v, 3.0), x)
