# ruff: noqa  (a measurement script, kept as it was run; see docs/benchmarks.md, speed round 17)
# the first stage of a short problem in a process with an empty numba cache: the stage tables' compile
# usage: rm -rf D; NUMBA_CACHE_DIR=D [PYTHONPATH=<worktree>] python docs/measure/fill_compile.py recommended
import time
t=time.perf_counter()
import numpy as np
from phev_cosim.validation.validate import ValidationConfig, problem_for
from phev_cosim.dp.variants import VARIANTS
import sys
pb = problem_for(ValidationConfig(cycle="udds"), VARIANTS[sys.argv[1]], 41)
t0=time.perf_counter(); s = pb.stage(100); print(f"first stage (fill compile) {time.perf_counter()-t0:.1f} s")
