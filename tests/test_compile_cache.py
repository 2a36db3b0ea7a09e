"""The compiled kernels load from numba's disk cache in a second process, and the cache does not
grow from one run to the next."""
from __future__ import annotations

import gc
import json
import os
import subprocess
import sys
import textwrap

import numpy as np
from numba.core.caching import NullCache
from numba.core.dispatcher import Dispatcher

from ddp import solve
from phev_cosim.dp.problem import MeshSpec
from phev_cosim.dp.variants import VARIANTS

_CODER = textwrap.dedent("""
    import json
    import numpy as np
    from ddp.steps import _encode_level16
    f = _encode_level16()
    v = np.linspace(-1.0, 1.0, 12)
    f(v, 3, 4, np.empty(12, np.uint16), np.empty(3), np.empty(3))
    print(json.dumps({"hits": sum(f.stats.cache_hits.values()), "misses": sum(f.stats.cache_misses.values())}))
""")


def _run_coder(cache_dir) -> dict:
    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache_dir))
    out = subprocess.run([sys.executable, "-c", _CODER], env=env, capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_the_level16_coder_is_compiled_once_then_loaded(tmp_path):
    """A closed-over dispatcher pickles with a fresh id in every process, so a kernel closing
    over one missed numba's cache each time and added an entry: compiled in the first process,
    the coder must load in the second, and the cache hold no more files than before."""
    first = _run_coder(tmp_path)
    files = sorted(p.name for p in tmp_path.rglob("*.nbc"))
    second = _run_coder(tmp_path)
    assert first == {"hits": 0, "misses": 1}
    assert second == {"hits": 1, "misses": 0}
    assert sorted(p.name for p in tmp_path.rglob("*.nbc")) == files


def _dispatchers():
    found = []
    for o in gc.get_objects():
        try:
            if isinstance(o, Dispatcher):
                found.append(o)
        except ReferenceError:          # a dead weak proxy among the objects
            continue
    return found


def test_no_cached_kernel_closes_over_a_dispatcher(params, udds):
    """Every disk-cached kernel a level-set solve compiles (its storage coder included) keys
    the cache by what it closes over; none may close over another compiled function."""
    prob = VARIANTS["recommended"].problem(params, udds.window(0, 40), MeshSpec(n_s=31))
    sol = solve(prob, engine="numba", store_all_c2g=True)
    assert np.isfinite(sol.c2g0).any()
    cached = [d for d in _dispatchers() if not isinstance(d._cache, NullCache)]
    assert any(d.py_func.__name__ == "encode" for d in cached)          # the coder was made
    bad = [d.py_func.__qualname__ for d in cached
           if any(isinstance(c.cell_contents, Dispatcher) for c in (d.py_func.__closure__ or ()))]
    assert bad == []
