# ruff: noqa  (a measurement script, kept as it was run; see docs/benchmarks.md, speed round 22)
# the per-step imbalance of deals of the outer nodes to two threads, from each node's measured cycles (node_cycles.py's recording)
# usage: NUMBA_THREADING_LAYER=omp python docs/measure/deal_sim.py <variant> <cycle> <SOC points>
import os, sys, time
import numpy as np
import numba
from numba import types
from numba.extending import intrinsic
from llvmlite import ir
var, cycle, n_s = sys.argv[1], sys.argv[2], int(sys.argv[3])
every = int(sys.argv[4]) if len(sys.argv) > 4 else 1
numba.set_num_threads(2)
import ddp.engines.numba_engine as ne
from ddp.engines import numba_kernels
from phev_cosim.validation.validate import ValidationConfig, problem_for
from phev_cosim.dp.variants import VARIANTS
from ddp import solve

@intrinsic
def _rdtsc(typingctx):
    def codegen(context, builder, sig, args):
        fnty = ir.FunctionType(ir.IntType(64), [])
        fn = builder.module.declare_intrinsic("llvm.readcyclecounter", fnty=fnty)
        return builder.call(fn, [])
    return types.int64(), codegen
numba_kernels._rdtsc = _rdtsc
numba_kernels.__all__ = list(numba_kernels.__all__) + ["_rdtsc"]
src0 = ne._source
txt = src0(numba_kernels.level_kernel)
assert "        i1 = deal[jd]\n" in txt and "        out_evals[i1] = evals" in txt
txt = txt.replace("        i1 = deal[jd]\n", "        i1 = deal[jd]\n        tc0 = _rdtsc()\n", 1)
txt = txt.replace("        out_evals[i1] = evals", "        out_evals[i1] = (_rdtsc() - tc0) * 4 + numba.get_thread_id()", 1)
ne._source = lambda t: txt if t.__name__ == "level_kernel" else src0(t)
ne._compile.cache_clear()
ne._compile_in_child = lambda k, s: False
pb = problem_for(ValidationConfig(cycle=cycle), VARIANTS[var], n_s)
kern = ne.make_level_kernel(pb.inner_numba_level)
rows = []
_call0 = ne._call
def call(kernel, args):
    t0 = time.perf_counter()
    _call0(kernel, args)
    w = time.perf_counter() - t0
    if len(args) == 26:
        ev = args[25]
        rows.append((w, ev.copy()))
ne._call = call
for rep in range(2):
    rows.clear()
    solve(pb, engine="numba", store_all_c2g=True)
C = np.array([ev >> 2 for (w, ev) in rows], float)   # steps x nodes
n = C.shape[1]
def loss(assign):  # assign: node -> thread
    b = np.zeros((C.shape[0], 2))
    for i1 in range(n):
        b[:, assign[i1]] += C[:, i1]
    return (b.max(1).sum() - b.mean(1).sum()) / b.max(1).sum()
rr = [i % 2 for i in range(n)]
snake = [0 if (i % 4) in (0, 3) else 1 for i in range(n)]
halves = [0 if i < n // 2 else 1 for i in range(n)]
print(f"imbalance loss: halves {loss(halves):.1%}, round-robin {loss(rr):.1%}, snake {loss(snake):.1%}")
# per-step oracle with equal counts (greedy on that step's own cycles, sorted descending, cardinality 25)
b = np.zeros((C.shape[0], 2))
for s_ in range(C.shape[0]):
    order = np.argsort(-C[s_]); cnt = [0, 0]
    for i1 in order:
        t = 0 if (b[s_, 0] <= b[s_, 1] and cnt[0] < n // 2) or cnt[1] >= n - n // 2 else 1
        b[s_, t] += C[s_, i1]; cnt[t] += 1
print(f"oracle (each step's own cycles, greedy, equal counts): {(b.max(1).sum() - b.mean(1).sum()) / b.max(1).sum():.1%}")
# previous step's cycles as the predictor
b = np.zeros((C.shape[0], 2))
for s_ in range(C.shape[0]):
    pred = C[s_ - 1] if s_ > 0 else C[s_]
    order = np.argsort(-pred); cnt = [0, 0]; pb_ = [0.0, 0.0]
    for i1 in order:
        t = 0 if (pb_[0] <= pb_[1] and cnt[0] < n // 2) or cnt[1] >= n - n // 2 else 1
        pb_[t] += pred[i1]; b[s_, t] += C[s_, i1]; cnt[t] += 1
print(f"predicted by the step before's cycles: {(b.max(1).sum() - b.mean(1).sum()) / b.max(1).sum():.1%}")
