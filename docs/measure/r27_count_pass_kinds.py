# ruff: noqa  (a measurement script, kept as it was run; see docs/benchmarks.md, speed round 27)
# writes counting copies of a given numba_kernels.py's level-set kernel whose "evals" column (as kab.py prints it)
# is no longer the pairs evaluated but: kC_all.py, all input passes; kC_closed.py, the passes that the bounds close
# everywhere (no node left open, so no evaluation); kC_closed_near.py, those of them with the local bound (a block
# table); kC_blocks.py, the block-table tests; kC_masks.py, the per-node bound tests; kC_open_blocks.py, the block
# tests that leave the block open
# usage: cp ddp/engines/numba_kernels.py /tmp/kA.py; python docs/measure/r27_count_pass_kinds.py /tmp/kA.py <out folder>
#        REC=A KB=<out>/kC_all.py NUMBA_THREADING_LAYER=omp python docs/measure/kab.py /tmp/kA.py wltc_3b 221 3 1
import os, sys
s = open(sys.argv[1]).read()
cut = s.index("def level_kernel(")
H, B = s[:cut], s[cut:]
def rep(b, o, n, count=1):
    assert b.count(o) == count, (o, b.count(o))
    return b.replace(o, n)
os.makedirs(sys.argv[2], exist_ok=True)
b0 = rep(B, "                    evals += np.int64(b - a)\n", "")
b0 = rep(b0, "            evals += _seed_runs(", "            _seed_runs(")
def out(name, b):
    open(os.path.join(sys.argv[2], name), "w").write(H + b)
out("kC_all.py", rep(b0, "            rowf = ll <= 0.0\n", "            rowf = ll <= 0.0\n            evals += np.int64(1)\n"))
out("kC_closed.py", rep(b0, "            if nrow == 0:\n", "            if nrow == 0:\n                evals += np.int64(1)\n"))
out("kC_closed_near.py", rep(b0, "            if nrow == 0:\n", "            if nrow == 0:\n                evals += np.int64(1 if near else 0)\n"))
out("kC_blocks.py", rep(b0, "                        if col >= 0:\n", "                        if col >= 0:\n                            evals += np.int64(1)\n"))
out("kC_masks.py", rep(b0, "nrow += _mask(", "evals += np.int64(1); nrow += _mask(", count=3))
out("kC_open_blocks.py", rep(b0, "                            if lbv > 0.0:\n", "                            evals += np.int64(0 if lbv > 0.0 else 1)\n                            if lbv > 0.0:\n"))
# (added after the first counts: nrow above counts the nodes the row bounds leave open, the closed blocks' nodes
# included, so "closed" was the passes the row bounds close) kC_evalpass.py: the passes that evaluate at least one
# node (the rest are closed everywhere by the row, block and per-node bounds)
b = rep(B, "                    evals += np.int64(b - a)\n", "                    got = True\n")
b = rep(b, "            evals += _seed_runs(", "            _seed_runs(")
b = rep(b, "        for o in range(n_ord):\n", "        got = False\n        for o in range(n_ord):\n            evals += np.int64(1 if got else 0)\n            got = False\n")
b = rep(b, "        ubase = np.uint64(base)\n", "        evals += np.int64(1 if got else 0)\n        ubase = np.uint64(base)\n")
out("kC_evalpass.py", b)
# (added after those) kC_tblcalls.py: the block-table entries built (calls of _block_min); kC_tblnodes.py: the
# nodes they take
o0 = "                                t0 = _block_min(J_next, pJ, bj, bl, row + K, lo0, min(bhi, n2 - K) - lo0)\n"
o1 = "                                t1 = _block_min(J_next, pJ, bj, bl, row + K + 1, lo1, min(bhi, n2 - K - 1) - lo1)\n"
out("kC_tblcalls.py", rep(rep(b0, o0, o0 + "                                evals += np.int64(1)\n"),
                          o1, o1 + "                                evals += np.int64(1)\n"))
out("kC_tblnodes.py", rep(rep(b0, o0, o0 + "                                evals += np.int64(min(bhi, n2 - K) - lo0)\n"),
                          o1, o1 + "                                evals += np.int64(min(bhi, n2 - K - 1) - lo1)\n"))
# (added after those) kC_runs.py: the main loop's runs of open nodes (one pack evaluation call each); kC_crspan.py:
# the nodes of the spans the runs are searched in (the pieces the bounds took, cr_a..cr_b)
out("kC_runs.py", rep(b0, "                    inner_level(aux[i1, u], x2vals, tab, a, b, x2n, ok, g)\n",
                      "                    inner_level(aux[i1, u], x2vals, tab, a, b, x2n, ok, g)\n                    evals += np.int64(1)\n"))
out("kC_crspan.py", rep(b0, "                ua0 = cr_a[s]\n                ub0 = cr_b[s]\n",
                        "                ua0 = cr_a[s]\n                ub0 = cr_b[s]\n                evals += np.int64(ub0 - ua0)\n"))
