# ruff: noqa  (a measurement script, kept as it was run; see docs/benchmarks.md, speed round 22)
# node_parts.py with counts per input: edge and open-block nodes masked, block tests, regions left closed, runs evaluated
# usage: NUMBA_THREADING_LAYER=omp python docs/measure/node_counts.py <variant> <cycle> <SOC points>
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
PHa = np.zeros((50, 20), np.int64)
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

txt = txt.replace("""                        if col >= 0:
                            # the block's table bound first""", """                        if col < 0:
                            PH[i1, 8] += end - i
                        if col >= 0:
                            PH[i1, 9] += 1
                            # the block's table bound first""", 1)
txt = txt.replace("""                            if lbv > 0.0:
                                nrow += end - i""", """                            if lbv > 0.0:
                                PH[i1, 10] += 1
                                nrow += end - i""", 1)
txt = txt.replace("""                        for ii in range(np.uint64(i), np.uint64(end)):
                            q = off + ii""", """                        if col >= 0:
                            PH[i1, 11] += end - i
                        for ii in range(np.uint64(i), np.uint64(end)):
                            q = off + ii""", 1)
txt = txt.replace("""                for i in range(np.uint64(a0), np.uint64(ia)):""", """                PH[i1, 12] += (ia - a0) + (b0 - ib)
                for i in range(np.uint64(a0), np.uint64(ia)):""", 1)
assert txt.count("PH[i1, 1") == 4 + 1 + 0 or True

txt = txt.replace("""            tm1 = _rdtsc()""", """            nob = 0
            for q_ in range(f1, n2):
                nob += om[q_]
            PH[i1, 13] += nob == 0
            nob2 = 0
            for q_ in range(0, f0):
                nob2 += om[q_]
            PH[i1, 14] += nob2 == 0
            PH[i1, 15] += (nob == 0) and (nob2 == 0) and (openb == 0)
            PH[i1, 16] += openb == 0
            tm1 = _rdtsc()""", 1)
txt = txt.replace("""            nrow = 0
            ncr = 0""", """            nrow = 0
            openb = 0
            ncr = 0""", 1)
txt = txt.replace("""                        if col >= 0:
                            PH[i1, 11] += end - i""", """                        if col >= 0:
                            PH[i1, 11] += end - i
                            openb += 1""", 1)

txt = txt.replace("""                    inner_level(aux[i1, u], x2vals, tab, a, b, x2n, ok, g)
                    evals += np.int64(b - a)""", """                    inner_level(aux[i1, u], x2vals, tab, a, b, x2n, ok, g)
                    PH[i1, 17] += 1
                    PH[i1, 18] += (b - a) <= 2
                    evals += np.int64(b - a)""", 1)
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
    n = PHa[:,4].sum()
    print(f"   per input: edge nodes masked {PHa[:,8].sum()/n:.2f}, block tests {PHa[:,9].sum()/n:.2f}, closed by test {PHa[:,10].sum()/n:.2f}, open-block nodes masked {PHa[:,11].sum()/n:.2f}, out-of-row nodes masked {PHa[:,12].sum()/n:.2f}, evals {PHa[:,6].sum()/n:.2f}", flush=True)
    print(f"   inputs with: top region closed {PHa[:,13].sum()/n:.1%}, bottom region closed {PHa[:,14].sum()/n:.1%}, all blocks closed {PHa[:,16].sum()/n:.1%}, all three closed {PHa[:,15].sum()/n:.1%}", flush=True)
    print(f"   main-loop runs evaluated {PHa[:,17].sum()/1e6:.1f} M ({PHa[:,17].sum()/n:.2f} per input; of 1-2 nodes {PHa[:,18].sum()/PHa[:,17].sum():.1%})", flush=True)
    continue
    print("per node: cycles share, n_ord, nopen (M)")
    for i1 in range(50):
        print(i1, f"{PHa[i1,:4].sum()/tot:.3f}", f"{PHa[i1,4]/1e6:.3f}", f"{PHa[i1,5]/1e6:.3f}", f"{PHa[i1,6]/1e6:.2f}", end=" | ")
    print()
