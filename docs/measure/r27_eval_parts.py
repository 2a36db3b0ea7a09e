# ruff: noqa  (a measurement script, kept as it was run; see docs/benchmarks.md, speed round 27)
# writes ablated copies of a given numba_kernels.py's level-set kernel (NOT exact; timed on A's steps with REC=A):
# kE_nocmp.py, the main loop's runs evaluated by the pack model and the weights but not compared (no node changes);
# kE_nopack.py, the runs neither evaluated nor compared (the runs found only); kE_nowts.py, evaluated by the pack model
# only (no weights, no compare)
# usage: cp ddp/engines/numba_kernels.py /tmp/kA.py; python docs/measure/r27_eval_parts.py /tmp/kA.py <out folder>
#        REC=A KB=<out>/kE_nocmp.py NUMBA_THREADING_LAYER=omp python docs/measure/kab.py /tmp/kA.py wltc_3b 621 3 3
import os, sys
s = open(sys.argv[1]).read()
cut = s.index("def level_kernel(")
H, B = s[:cut], s[cut:]
i0 = B.index("                    inner_level(aux[i1, u], x2vals, tab, a, b, x2n, ok, g)\n")
i1 = B.index("                    if uniform:\n", i0)
i2 = B.index("                    for i2 in range(a, b):\n                        if not ok[i2]:\n", i1)
i3 = B.index("                    a = b\n", i2)
os.makedirs(sys.argv[2], exist_ok=True)
# a sink so that LLVM keeps the work: the sum of the outputs goes into x2n[a] (read by nothing later)
sink = "                    acc = 0.0\n                    for i2 in range(a, b):\n                        acc += {}\n                    x2n[a] = acc\n"
open(os.path.join(sys.argv[2], "kE_nocmp.py"), "w").write(H + B[:i2] + sink.format("tw[i2] + jj[i2]") + B[i3:])
open(os.path.join(sys.argv[2], "kE_nopack.py"), "w").write(H + B[:i0] + "                    evals += np.int64(b - a)\n" + B[i3:])
open(os.path.join(sys.argv[2], "kE_nowts.py"), "w").write(H + B[:i1] + sink.format("x2n[i2] + g[i2]") + B[i3:])
