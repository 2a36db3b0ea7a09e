# ruff: noqa  (a measurement script, kept as it was run; see docs/benchmarks.md, speed round 22)
# per-step thread imbalance of the level-set kernel: each outer node's cycles (the CPU's time-stamp counter) and thread, two solves
# usage: NUMBA_THREADING_LAYER=omp [PYTHONPATH=<checkout>] python docs/measure/node_cycles.py <variant> <cycle> <SOC points>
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
    t0 = time.perf_counter(); solve(pb, engine="numba", store_all_c2g=True); W = time.perf_counter() - t0
    tot_w = sum(r[0] for r in rows)
    # per step: the cycles of each thread
    busy = np.zeros((len(rows), 2))
    for s, (w, ev) in enumerate(rows):
        for x in ev:
            busy[s, x & 3] += x >> 2
    mx = busy.max(1); mean = busy.mean(1)
    # cycles -> seconds: total cycles summed over both threads / (2 * wall of kernel calls) is a lower bound of the rate
    print(f"rep {rep}: solve {W:.2f} s, kernel calls {tot_w:.2f} s, {len(rows)} steps; busy cycles thread0 {busy[:,0].sum()/1e9:.2f} G, thread1 {busy[:,1].sum()/1e9:.2f} G;"
          f" sum over steps of max {mx.sum()/1e9:.2f} G vs mean {mean.sum()/1e9:.2f} G -> imbalance loss {(mx.sum()-mean.sum())/mx.sum():.1%}", flush=True)
    # ratio of in-node time to the call's wall (launch, row minima, gaps)
    rate = 2.6e9  # nominal, rdtsc ~ constant tsc at bogomips/2 MHz
    print(f"   in-node time at {rate/1e9} GHz tsc: max-thread sum {mx.sum()/rate:.2f} s of {tot_w:.2f} s kernel wall", flush=True)
