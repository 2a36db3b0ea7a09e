# ruff: noqa  (a measurement script, kept as it was run; see docs/benchmarks.md, speed round 22)
# the stage tables' fill: cycles per engine-speed row (time-stamp counter), and the two threads' shares under static halves and a round-robin deal
# usage: [MODE=rr] NUMBA_THREADING_LAYER=omp python docs/measure/fill_rows.py <cycle> <variant>
import os, sys, time, inspect, textwrap
import numpy as np
import numba
from numba import types
from numba.extending import intrinsic
from llvmlite import ir
numba.set_num_threads(2)
from phev_cosim.dp import pair_kernels as pk
from phev_cosim.validation.validate import ValidationConfig, problem_for
from phev_cosim.dp.variants import VARIANTS
from ddp import solve
@intrinsic
def _rdtsc(typingctx):
    def codegen(context, builder, sig, args):
        fn = builder.module.declare_intrinsic("llvm.readcyclecounter", fnty=ir.FunctionType(ir.IntType(64), []))
        return builder.call(fn, [])
    return types.int64(), codegen
cyc, var = sys.argv[1], sys.argv[2]
src = inspect.getsource(pk._make_fill)
src = src.replace("out_f, out_b):", "out_f, out_b, CY):", 1)
if os.environ.get("MODE") == "rr":
    src = src.replace("        for r in numba.prange(r0 + n_run):\n", "        dl = _deal(r0 + n_run, numba.get_num_threads())\n        for jd in numba.prange(r0 + n_run):\n            r = dl[jd]\n")
src = src.replace("            nj = 2 if r < r0 else nu\n", "            tq0 = _rdtsc()\n            nj = 2 if r < r0 else nu\n", 1)
src = src.replace("                    out_b[2, t, r, j] = res[7]\n", "                    out_b[2, t, r, j] = res[7]\n            CY[r] += _rdtsc() - tq0\n", 1)
ns = dict(vars(pk)); ns["_rdtsc"] = _rdtsc
from ddp.engines.numba_helpers import deal as _deal
ns["_deal"] = _deal
exec(textwrap.dedent(src).replace("cache=True", "cache=False"), ns)
fillC = ns["_make_fill"](pk._SOURCE_TAG + "C")
CY = np.zeros(64, np.int64)
fillA = pk._fill
pk._fill = lambda *a: fillC(*a, CY)
pb = problem_for(ValidationConfig(cycle=cyc), VARIANTS[var], 221)
solve(pb, engine="numba", store_all_c2g=pb.level_set, store_feasible=not pb.level_set)
CY[:] = 0; pb._chunk = None
pb2 = problem_for(ValidationConfig(cycle=cyc), VARIANTS[var], 221)
solve(pb2, engine="numba", store_all_c2g=pb.level_set, store_feasible=not pb.level_set)
n = 50
c = CY[:n].astype(float)
h = n // 2
print(var, cyc, os.environ.get("MODE", "halves"), f"total {c.sum()/1e9:.3f} G")
print(f"static halves: {c[:h].sum()/1e9:.3f} / {c[h:].sum()/1e9:.3f} G -> loss {1 - c.sum()/2/max(c[:h].sum(), c[h:].sum()):.1%};"
      f" round-robin: {c[0::2].sum()/1e9:.3f} / {c[1::2].sum()/1e9:.3f} G -> loss {1 - c.sum()/2/max(c[0::2].sum(), c[1::2].sum()):.1%};"
      f" pairs of rows dealt: {c[[i for i in range(n) if (i//2)%2==0]].sum()/1e9:.3f} / {c[[i for i in range(n) if (i//2)%2==1]].sum()/1e9:.3f} G")
