# ruff: noqa  (a measurement script, kept as it was run; see docs/benchmarks.md, speed round 32)
# a full solve's serial parts, three solves in one process: the stage's compiled chunk work, Stage.check and the rest of
# stage(); the kernel's compiled call and its Python wrapper; the rest of the solve (the stores, the loop)
# usage: NUMBA_THREADING_LAYER=omp python docs/measure/r32_serial_parts.py <variant> <cycle> <SOC points>
import sys, time, numba, numpy as np
numba.set_num_threads(2)
from ddp import solve
import ddp.engines.numba_engine as NE
import ddp.problem as DP
import phev_cosim.dp.problem as P
from phev_cosim.validation.validate import ValidationConfig, problem_for
from phev_cosim.dp.variants import VARIANTS
T = {}
def wrap(obj, name, key=None):
    f = getattr(obj, name); key = key or name
    def g(*a, **k):
        t = time.perf_counter(); r = f(*a, **k); T[key] = T.get(key, 0) + time.perf_counter() - t; return r
    setattr(obj, name, g)
orig_call = NE._call
def call(kernel, args):
    t = time.perf_counter(); orig_call(kernel, args); T["kernel_call"] = T.get("kernel_call", 0) + time.perf_counter() - t
NE._call = call
for n in ("_mechanical_unique", "_stage_fields", "_rise_max", "stage"):
    wrap(P.PHEVProblem, n)
wrap(DP.Stage, "check")
v = VARIANTS[sys.argv[1]]; cyc = sys.argv[2]; n = int(sys.argv[3])
for rep in range(3):
    pb = problem_for(ValidationConfig(cycle=cyc), v, n)
    T.clear()
    s = solve(pb, engine="numba", store_feasible=not pb.level_set, store_all_c2g=pb.level_set)
    m = s.meta
    tot, st, ke = m["seconds_total"], m["seconds_stage"], m["seconds_kernel"]
    chunk = T["_mechanical_unique"] + T["_stage_fields"] + T.get("_rise_max", 0)
    print(f"total {tot:.3f} stage {st:.3f} [chunks {chunk:.3f} check {T['check']:.3f} stage-rest {T['stage'] - chunk:.3f}] kernel {ke:.3f} [call {T['kernel_call']:.3f} wrapper {ke - T['kernel_call']:.3f}] other {tot - st - ke:.3f}", flush=True)
