# ruff: noqa  (a measurement script, kept as it was run; see docs/benchmarks.md, speed round 26)
# writes copies of a given numba_kernels.py whose level-set kernel leaves a part out; NOT exact, they only time what
# a part costs (as round 24's r24_variants.py did at 221 points, on this round's kernel):
#   kB_noblocks.py  every block closed by its table test (the blocks it leaves open never visited)
#   kB_noeval.py    no evaluation in the main loop (each input's pass made, the runs it leaves open not evaluated)
#   kB_setuponly.py each input's constants and bounds only (no band piece, no node visited, no evaluation)
#   kB_noedge.py    the regions beyond the SOC limits never visited (every pass from f0 to f1)
# usage: cp ddp/engines/numba_kernels.py /tmp/kA.py; python docs/measure/r26_ablations.py /tmp/kA.py <out folder>
#        REC=A KB=<out>/kB_noblocks.py NUMBA_THREADING_LAYER=omp python docs/measure/kab.py /tmp/kA.py wltc_3b 621 3 3
import os, sys
s = open(sys.argv[1]).read()
cut = s.index("def level_kernel(")
H, B = s[:cut], s[cut:]
def rep(b, o, n):
    assert b.count(o) == 1, o
    return b.replace(o, n)
out = sys.argv[2]
os.makedirs(out, exist_ok=True)
w = lambda name, b: open(os.path.join(out, name), "w").write(H + b)
w("kB_noblocks.py", rep(B, "                            if lbv > 0.0:\n", "                            if True:\n"))
w("kB_noeval.py", rep(B, "            if nrow == 0:\n                continue                      # no node this input's bounds leave open\n",
                      "            continue\n"))
w("kB_setuponly.py", rep(B, "            nrow = 0\n            ncr = 0\n", "            continue\n            nrow = 0\n            ncr = 0\n"))
b = rep(B, "            pa = f0 if (lo_ok and _region_closed(u, ll, (low2 - rise[i1, u, 0]) if local else -np.inf, lows)) else 0\n",
        "            pa = f0\n")
b = rep(b, "            pb = f1 if (hi_ok and _region_closed(u, ll, (low2 - rise[i1, u, hb]) if local else -np.inf, highs)) \\\n                else n2\n",
        "            pb = f1\n")
w("kB_noedge.py", b)
