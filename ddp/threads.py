"""Which threading layer runs numba's parallel loops: OpenMP first, where it loads.

A solve starts a few parallel loops per step, thousands per solve. On the 2-core machines this
project is measured on, starting one took a median 19 us under numba's TBB layer and 3 us under
OpenMP; the thesis's DDP on UDDS at 221 SOC points solved in a median 0.94 s under OpenMP against
1.49 s under TBB, and the other DDPs measured were faster too but for one case within the noise
(docs/benchmarks.md, speed round 14; how much of that the starts make is not attributed). numba's own order is TBB, OpenMP, workqueue;
:func:`prefer_openmp` puts OpenMP first unless the user has chosen a layer or an order
(``NUMBA_THREADING_LAYER``, ``NUMBA_THREADING_LAYER_PRIORITY`` or ``numba.config.THREADING_LAYER``).
GNU OpenMP is not fork-safe: the package starts its worker processes by spawn.
"""
from __future__ import annotations

import os
import sys

ORDER = ("omp", "tbb", "workqueue")
_NUMBA_DEFAULT = ["tbb", "omp", "workqueue"]


def prefer_openmp() -> None:
    """Put OpenMP first in numba's search for a threading layer, unless the user chose one. Before
    numba is imported this sets ``NUMBA_THREADING_LAYER_PRIORITY`` (so the processes this one
    spawns search alike); after, ``numba.config``. Without effect once a parallel loop has run."""
    if "NUMBA_THREADING_LAYER" in os.environ or "NUMBA_THREADING_LAYER_PRIORITY" in os.environ:
        return
    numba = sys.modules.get("numba")
    if numba is None:
        os.environ["NUMBA_THREADING_LAYER_PRIORITY"] = " ".join(ORDER)
    elif numba.config.THREADING_LAYER == "default" and list(numba.config.THREADING_LAYER_PRIORITY) == _NUMBA_DEFAULT:
        numba.config.THREADING_LAYER_PRIORITY = list(ORDER)
