# ruff: noqa  (a measurement script, kept as it was run; see docs/benchmarks.md, speed round 22)
# the level-set kernel's cycles per outer node by part (set-up, guess, main loop, output) and, of the main loop, the per-input masks' share
# usage: NUMBA_THREADING_LAYER=omp python docs/measure/node_parts.py <variant> <cycle> <SOC points>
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
PHa = np.zeros((50, 8), np.int64)
numba_kernels._PH = PHa
numba_kernels.__all__ = list(numba_kernels.__all__) + ["_rdtsc"]
src0 = ne._source
txt = src0(numba_kernels.level_kernel)
assert "        i1 = deal[jd]\n" in txt and "        out_evals[i1] = evals" in txt
txt = txt.replace("        i1 = deal[jd]\n", "        i1 = deal[jd]\n        tc0 = _rdtsc()\n", 1)
txt = txt.replace("        if use_seed:\n", "        tc1 = _rdtsc()\n        if use_seed:\n", 1)
txt = txt.replace("        for o in range(n_ord):\n", "        tc2 = _rdtsc()\n        nopen = 0\n        for o in range(n_ord):\n", 1)
txt = txt.replace("            if nrow == 0:\n                continue", "            tm1 = _rdtsc()\n            PH[i1, 7] += tm1 - tm0\n            if nrow == 0:\n                continue\n            nopen += 1", 1)
txt = txt.replace("            u = order[o]\n            ll, lj = LL[u], LJ[u]\n", "            tm0 = _rdtsc()\n            u = order[o]\n            ll, lj = LL[u], LJ[u]\n", 1)
txt = txt.replace("        ubase = np.uint64(base)\n", "        tc3 = _rdtsc()\n        ubase = np.uint64(base)\n", 1)
txt = txt.replace("        out_evals[i1] = evals", "        PH[i1, 0] += tc1 - tc0\n        PH[i1, 1] += tc2 - tc1\n        PH[i1, 2] += tc3 - tc2\n        PH[i1, 3] += _rdtsc() - tc3\n        PH[i1, 4] += n_ord\n        PH[i1, 5] += nopen\n        PH[i1, 6] += evals\n        out_evals[i1] = evals", 1)
txt = txt.replace("out_evals):", "out_evals, PH):", 1)
ne._source = lambda t: txt if t.__name__ == "level_kernel" else src0(t)
ne._compile.cache_clear()
ne._compile_in_child = lambda k, s: False
pb = problem_for(ValidationConfig(cycle=cycle), VARIANTS[var], n_s)
kern = ne.make_level_kernel(pb.inner_numba_level)
rows = []
_call0 = ne._call
def call(kernel, args):
    t0 = time.perf_counter()
    _call0(kernel, args + ((PHa,) if len(args) == 26 else ()))
    w = time.perf_counter() - t0
    if len(args) == 26:
        ev = args[25]
        rows.append((w, ev.copy()))
ne._call = call
for rep in range(2):
    PHa[:] = 0
    t0 = time.perf_counter(); solve(pb, engine="numba", store_all_c2g=True); W = time.perf_counter() - t0
    tot = PHa[:, :4].sum()
    print(f"rep {rep}: solve {W:.2f} s; node cycles {tot/1e9:.2f} G: setup {PHa[:,0].sum()/tot:.1%} seed {PHa[:,1].sum()/tot:.1%} main {PHa[:,2].sum()/tot:.1%} out {PHa[:,3].sum()/tot:.1%}; of main: masks {PHa[:,7].sum()/PHa[:,2].sum():.1%};"
          f" inputs ordered {PHa[:,4].sum()/1e6:.2f} M, with open nodes {PHa[:,5].sum()/1e6:.2f} M, evals {PHa[:,6].sum()/1e6:.1f} M", flush=True)
    continue
    print("per node: cycles share, n_ord, nopen (M)")
    for i1 in range(50):
        print(i1, f"{PHa[i1,:4].sum()/tot:.3f}", f"{PHa[i1,4]/1e6:.3f}", f"{PHa[i1,5]/1e6:.3f}", f"{PHa[i1,6]/1e6:.2f}", end=" | ")
    print()
