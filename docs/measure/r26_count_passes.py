# ruff: noqa  (a measurement script, kept as it was run; see docs/benchmarks.md, speed round 26)
# writes counting copies of a given numba_kernels.py's level-set kernel whose "evals" column (as kab.py prints it) is
# no longer the pairs evaluated but: kC_p1.py, the input passes of inputs whose row bounds leave no feasible level
# (rowf false); kC_p1nodes.py, the nodes those passes take; kC_all.py, all input passes
# usage: cp ddp/engines/numba_kernels.py /tmp/kA.py; python docs/measure/r26_count_passes.py /tmp/kA.py <out folder>
#        REC=A KB=<out>/kC_p1.py NUMBA_THREADING_LAYER=omp python docs/measure/kab.py /tmp/kA.py wltc_3b 221 3 1
import os, sys
s = open(sys.argv[1]).read()
cut = s.index("def level_kernel(")
H, B = s[:cut], s[cut:]
def rep(b, o, n):
    assert b.count(o) == 1, o
    return b.replace(o, n)
os.makedirs(sys.argv[2], exist_ok=True)
b1 = rep(B, "                    evals += np.int64(b - a)\n", "")
b1 = rep(b1, "            evals += _seed_runs(", "            _seed_runs(")
b1 = rep(b1, "            rowf = ll <= 0.0\n", "            rowf = ll <= 0.0\n            evals += np.int64(0 if rowf else 1)\n")
open(os.path.join(sys.argv[2], "kC_p1.py"), "w").write(H + b1)
b2 = rep(b1, "            evals += np.int64(0 if rowf else 1)\n", "            evals += np.int64(0 if rowf else (pb - pa))\n")
open(os.path.join(sys.argv[2], "kC_p1nodes.py"), "w").write(H + b2)
b3 = rep(b1, "            evals += np.int64(0 if rowf else 1)\n", "            evals += np.int64(1)\n")
open(os.path.join(sys.argv[2], "kC_all.py"), "w").write(H + b3)
