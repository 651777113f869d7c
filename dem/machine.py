"""Which machine a result came from: the CPU, the OS and the numerical libraries.

The engine gives the same bits for the same inputs on every CPU it was checked on (docs/physics.md,
Determinism), but a result is only as reproducible as what it records: rows, benchmark tables and
reports name the machine with these strings, so two results that differ can be told apart by
where they ran.
"""

from __future__ import annotations

import os
import platform


def machine_description() -> str:
    """The CPU model (from ``/proc/cpuinfo`` where there is one), the core count and the OS.

    e.g. ``"AMD EPYC, 2 logical CPUs, Linux 6.1"``.
    """
    model = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    model = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    return f"{model}, {os.cpu_count()} logical CPUs, {platform.system()} {platform.release()}"


def machine() -> str:
    """:func:`machine_description` and the versions of numpy, Numba and llvmlite, for a results row.

    e.g. ``"AMD EPYC, 2 logical CPUs, Linux 6.1; numpy 2.4.6, numba 0.68.1, llvmlite 0.50.0"``.
    """
    import llvmlite
    import numba
    import numpy as np

    return (f"{machine_description()}; numpy {np.__version__}, numba {numba.__version__}, "
            f"llvmlite {llvmlite.__version__}")
