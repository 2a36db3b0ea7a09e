# ruff: noqa  (a measurement script, kept as it was run; see docs/benchmarks.md, speed round 15)
# round 12's cnt.py with six more counters: improvements (all, feasible), evaluations at nodes
# infeasible so far (all, by a phase-0 input, not ok, above the SOC mesh's upper limit: the last two
# counters were changed between runs, see benchmarks.md); VAR picks the variant
# (it patches the kernel source of commit 678462b: run it from a worktree of that commit)
# usage: KD=<empty kernel folder> VAR=recommended python docs/measure/cnt_level.py <cycle> <SOC points>
import os, sys, tempfile
os.environ["DDP_KERNEL_DIR"] = os.environ.get("KD", tempfile.mkdtemp())
import numba; numba.set_num_threads(2)
import numpy as np
import ddp.engines.numba_engine as ne
NAMES = ["improved", "imp_feasible", "inputs", "pieces", "block tests", "block skips", "table builds", "mid visits", "edge visits", "evals", "runs", "rebuilds"]
NAMES = NAMES[2:] + NAMES[:2] + ["ev_infeas_node", "ev_notok", "ev_inf_rowf", "ev_inf_buffer_top"]
R = [
 ("seed, use_seed, out_J, out_L, out_pol, out_evals):", "seed, use_seed, out_J, out_L, out_pol, out_evals, out_cnt):"),
 ("        for o in range(n_ord):\n            u = order[o]\n", "        cn = np.zeros(16, np.int64)\n        for o in range(n_ord):\n            u = order[o]\n            cn[0] += 1\n"),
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
 ("                        bl[i2] = lc\n                        bj[i2] = jc\n                        arg[i2] = u\n                    a = b\n", "                        bl[i2] = lc\n                        bj[i2] = jc\n                        arg[i2] = u\n                        cn[10] += 1\n                        cn[11] += lc <= 0.0\n                    a = b\n"),
 ("                    for i2 in range(a, b):\n                        if not ok[i2]:\n                            continue\n                        j = np.uint64(row + jj[i2])", "                    for i2 in range(a, b):\n                        cn[12] += bl[i2] > 0.0\n                        cn[13] += not ok[i2]\n                        cn[14] += (bl[i2] > 0.0) and rowf\n                        cn[15] += (bl[i2] > 0.0) and floor2[i2] > 0.0 and i2 > n2 // 2\n                        if not ok[i2]:\n                            continue\n                        j = np.uint64(row + jj[i2])"),
 ("        out_evals[i1] = evals", "        out_evals[i1] = evals\n        for q in range(16):\n            out_cnt[i1, q] = cn[q]"),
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
TOT = np.zeros(16, np.int64)
_call0 = ne._call
def call(kernel, args):
    if len(args) == 26:   # the level kernel
        cnt = np.zeros((args[0].shape[0], 16), np.int64)
        _call0(kernel, args + (cnt,))
        TOT[:] += cnt.sum(axis=0)
    else:
        _call0(kernel, args)
ne._call = call
from phev_cosim.validation.validate import ValidationConfig, problem_for
from phev_cosim.dp.variants import VARIANTS
from ddp import solve
pb = problem_for(ValidationConfig(cycle=sys.argv[1]), VARIANTS[os.environ.get('VAR','recommended')], int(sys.argv[2]))
s = solve(pb, engine="numba", store_all_c2g=True)
print(sys.argv[1:], "evals_total", s.meta["pairs_evaluated"]/1e6, "RB", os.environ.get("RB"), "kernel", round(s.meta["seconds_kernel"], 2), " ".join(f"{n}={v/1e6:.1f}M" for n, v in zip(NAMES, TOT)))
