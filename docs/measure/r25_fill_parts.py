# ruff: noqa  (a measurement script, kept as it was run; see docs/benchmarks.md, speed round 25)
# the SOC-free tables of every stage chunk of a cycle (recommended DDP, 221 SOC points), four rounds in one process:
# seconds in the compiled fill itself, in stage_tables, in mechanical_blocks and in _mechanical_unique (all of it)
# usage: NUMBA_THREADING_LAYER=omp python docs/measure/r25_fill_parts.py <cycle>
import sys, time, numpy as np, numba
numba.set_num_threads(2)
from phev_cosim.validation.validate import ValidationConfig, problem_for
from phev_cosim.dp.variants import VARIANTS
import phev_cosim.dp.pair_kernels as PK
import phev_cosim.dp.problem as P
pb = problem_for(ValidationConfig(cycle=sys.argv[1]), VARIANTS["recommended"], 221)
N = pb.n_steps
T = {}
f0 = PK._fill
def fill(*a):
    t = time.perf_counter(); f0(*a); T["fill"] = T.get("fill", 0) + time.perf_counter() - t
PK._fill = fill
st0 = PK.stage_tables
def st(*a, **k):
    t = time.perf_counter(); r = st0(*a, **k); T["stage_tables"] = T.get("stage_tables", 0) + time.perf_counter() - t; return r
P_st = None
import phev_cosim.dp.pair_kernels
phev_cosim.dp.pair_kernels.stage_tables = st
mb0 = P.PHEVProblem.mechanical_blocks
def mb(self, *a, **k):
    t = time.perf_counter(); r = mb0(self, *a, **k); T["mechanical_blocks"] = T.get("mechanical_blocks", 0) + time.perf_counter() - t; return r
P.PHEVProblem.mechanical_blocks = mb
for rep in range(4):
    T.clear()
    t = time.perf_counter()
    for c0 in range(0, N, 64):
        pb._mechanical_unique(np.arange(c0, min(c0 + 64, N)))
    T["unique"] = time.perf_counter() - t
    print({k: round(v, 3) for k, v in T.items()})
