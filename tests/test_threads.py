"""numba's threading layer: OpenMP first where it loads, and the user's choice kept (ddp.threads)."""
import os
import subprocess
import sys

import pytest

# a tiny interpolating solve runs the package's parallel loops; then the layer numba chose
_RUN = """
import numba, phev_cosim
from phev_cosim import MeshSpec, load_cycle, load_params, solve
from phev_cosim.dp.variants import INTERP
solve(INTERP.problem(load_params(), load_cycle("udds").window(0, 4), MeshSpec(n_s=41)), store_all_c2g=True)
print(numba.threading_layer())
"""


def _run(code: str, env: dict) -> subprocess.CompletedProcess:
    """``code`` in a fresh interpreter, with no threading-layer setting but those of ``env``."""
    base = {k: v for k, v in os.environ.items() if not k.startswith("NUMBA_THREADING_LAYER")}
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env={**base, **env}, timeout=600)


def _layer(env: dict, code: str = _RUN) -> str:
    p = _run(code, env)
    assert p.returncode == 0, p.stderr
    return p.stdout.strip().splitlines()[-1]


def _omp_loads() -> bool:
    """Whether numba's OpenMP layer loads here: numba alone, asked for it by name."""
    code = ("import numba, numpy as np\n@numba.njit(parallel=True)\ndef f(x):\n    for i in numba.prange(x.size):\n"
            "        x[i] += 1\nf(np.zeros(4))\nprint(numba.threading_layer())")
    p = _run(code, {"NUMBA_THREADING_LAYER": "omp"})
    return p.returncode == 0 and p.stdout.strip().endswith("omp")


def test_openmp_is_chosen_where_it_loads():
    # CI installs GNU OpenMP (libgomp1); without it this test says so instead of passing
    assert _omp_loads(), "numba's OpenMP layer does not load on this machine (libgomp1 missing?)"
    assert _layer({}) == "omp"


def test_numba_imported_first_gets_openmp_too():
    assert _layer({}, "import numba\n" + _RUN) == "omp"


@pytest.mark.parametrize("env", [{"NUMBA_THREADING_LAYER": "workqueue"},
                                 {"NUMBA_THREADING_LAYER_PRIORITY": "workqueue omp tbb"}])
def test_a_users_choice_is_kept(env):
    assert _layer(env) == "workqueue"
