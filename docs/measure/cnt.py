# ruff: noqa  (a measurement script, kept as it was run; see docs/benchmarks.md, speed round 12)
# counters in the level-set kernel (a patched copy of its source, an extra output out_cnt[n1, 10])
# usage: KD=<empty kernel folder> python docs/measure/cnt.py <cycle> <SOC points>
import os, sys, tempfile
os.environ["DDP_KERNEL_DIR"] = os.environ.get("KD", tempfile.mkdtemp())
import numba; numba.set_num_threads(2)
import numpy as np
import ddp.engines.numba_engine as ne
NAMES = ["inputs", "pieces", "block tests", "block skips", "table builds", "mid visits", "edge visits", "evals", "runs", "rebuilds"]
R = [
 ("seed, use_seed, out_J, out_L, out_pol, out_evals):", "seed, use_seed, out_J, out_L, out_pol, out_evals, out_cnt):"),
 ("        for o in range(n_ord):\n            u = order[o]\n", "        cn = np.zeros(10, np.int64)\n        for o in range(n_ord):\n            u = order[o]\n            cn[0] += 1\n"),
 ("                    pa = b0\n", "                    pa = b0\n                    cn[1] += 1\n"),
 ("                                t0 = tbl[s0, col]\n", "                                cn[2] += 1\n                                t0 = tbl[s0, col]\n"),
 ("                                    tbl[s0, col] = t0\n", "                                    tbl[s0, col] = t0\n                                    cn[4] += 1\n"),
 ("                                    tbl[s0 + 1, col] = t1\n", "                                    tbl[s0 + 1, col] = t1\n                                    cn[4] += 1\n"),
 ("                                if lbv > 0.0:\n                                    nrow += end - i\n", "                                if lbv > 0.0:\n                                    cn[3] += 1\n                                    nrow += end - i\n"),
 ("                            for ii in range(np.uint64(i), np.uint64(end)):\n", "                            cn[5] += end - i\n                            for ii in range(np.uint64(i), np.uint64(end)):\n"),
 ("                    for i in range(np.uint64(a0), np.uint64(ia)):\n", "                    cn[6] += ia - a0\n                    for i in range(np.uint64(a0), np.uint64(ia)):\n"),
 ("                    for i in range(np.uint64(ib), np.uint64(b0)):\n", "                    cn[6] += b0 - ib\n                    for i in range(np.uint64(ib), np.uint64(b0)):\n"),
 ("                    evals += np.int64(b - a)\n", "                    evals += np.int64(b - a)\n                    cn[7] += b - a\n                    cn[8] += 1\n"),
 ("                m = _rebuild_runs(rm, seg_a, seg_b, nseg, seg_a2, seg_b2)\n", "                m = _rebuild_runs(rm, seg_a, seg_b, nseg, seg_a2, seg_b2)\n                cn[9] += 1\n"),
 ("        out_evals[i1] = evals", "        out_evals[i1] = evals\n        for q in range(10):\n            out_cnt[i1, q] = cn[q]"),
]
src0 = ne._source
def src(t):
    s = src0(t)
    if t.__name__ == "level_kernel":
        for a, b in R:
            assert a in s, a
            s = s.replace(a, b)
    return s
ne._source = src
TOT = np.zeros(10, np.int64)
_call0 = ne._call
def call(kernel, args):
    if len(args) == 26:   # the level kernel
        cnt = np.zeros((args[0].shape[0], 10), np.int64)
        _call0(kernel, args + (cnt,))
        TOT[:] += cnt.sum(axis=0)
    else:
        _call0(kernel, args)
ne._call = call
from phev_cosim.validation.validate import ValidationConfig, problem_for
from phev_cosim.dp.variants import RECOMMENDED
from ddp import solve
pb = problem_for(ValidationConfig(cycle=sys.argv[1]), RECOMMENDED, int(sys.argv[2]))
s = solve(pb, engine="numba", store_all_c2g=True)
print(sys.argv[1:], "RB", os.environ.get("RB"), "kernel", round(s.meta["seconds_kernel"], 2), " ".join(f"{n}={v/1e6:.1f}M" for n, v in zip(NAMES, TOT)))
