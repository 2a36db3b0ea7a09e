# ruff: noqa  (a measurement script, kept as it was run; see docs/benchmarks.md, speed round 31)
# numba cache misses in this process after three level-set and thesis solves (run it twice: the second should list none)
# usage: [PYTHONPATH=<clone of the code to measure>] python docs/measure/r31_cache_misses.py
import gc, sys, time
from phev_cosim.validation.validate import ValidationConfig, problem_for
from phev_cosim.dp.variants import VARIANTS
from ddp import solve
t=time.perf_counter()
for var in ("recommended","thesis","interp"):
    pb = problem_for(ValidationConfig(cycle="udds"), VARIANTS[var], 221)
    s = solve(pb, engine="numba", store_all_c2g=True)
print("solves", time.perf_counter()-t)
from numba.core.dispatcher import Dispatcher
tot=0
for o in gc.get_objects():
    try:
        ok = type(o).__mro__ and Dispatcher in type(o).__mro__
    except ReferenceError:
        continue
    if ok:
        st=o.stats
        if st.cache_misses:
            print("MISS", o.py_func.__module__, o.py_func.__qualname__, sum(st.cache_misses.values()))
        tot+=sum(st.cache_hits.values())
print("hits", tot)
