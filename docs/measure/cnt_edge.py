# ruff: noqa  (a measurement script, kept as it was run; see docs/benchmarks.md, speed round 18)
# A counting copy of the level-set kernel (the recommended DDP): visits to the nodes outside the block
# bound's range (no input makes them feasible), how many are at their level floor, how many of those are
# final (no later input in the order has a lower index), and the evaluations there.
# usage: NUMBA_THREADING_LAYER=omp python docs/measure/cnt_edge.py <cycle> <SOC points>
import os, sys, tempfile
os.environ["DDP_KERNEL_DIR"] = os.environ.get("KD", tempfile.mkdtemp())
import numba; numba.set_num_threads(2)
import numpy as np
import ddp.engines.numba_engine as ne
NAMES = ["edge_visits", "at_floor", "final", "om_at_edge", "phase0_edge_visits", "edge_low", "edge_high"]
R = [
 ("seed, use_seed, out_J, out_L, out_pol, out_evals):", "seed, use_seed, out_J, out_L, out_pol, out_evals, out_cnt):"),
 ("        for o in range(n_ord):\n            u = order[o]\n", """        cn = np.zeros(16, np.int64)
        mina = np.empty(n_ord + 1, np.int64)
        mina[n_ord] = 1 << 40
        for o in range(n_ord - 1, -1, -1):
            mina[o] = min(mina[o + 1], order[o])
        for o in range(n_ord):
            u = order[o]
"""),
 ("""                            for ii in range(np.uint64(i), np.uint64(end)):
                                q = off + ii
                                bnd = c + (_cell_min(J_next[q], J_next[q + one], tK, pJ[q]) - mJ)
                                nrow += _mask(ii, ll, lj, rowf, u, bnd, bl, bj, arg, floor2, lvb, x2vals, rm, om)
""", """                            if col < 0:
                                for ii in range(i, end):
                                    cn[0] += 1
                                    cn[1] += bl[ii] <= floor2[ii]
                                    cn[2] += (bl[ii] <= floor2[ii]) and (arg[ii] <= mina[o])
                                    cn[4] += rowf
                                    cn[5] += ii < f0
                                    cn[6] += ii >= f1
                            for ii in range(np.uint64(i), np.uint64(end)):
                                q = off + ii
                                bnd = c + (_cell_min(J_next[q], J_next[q + one], tK, pJ[q]) - mJ)
                                nrow += _mask(ii, ll, lj, rowf, u, bnd, bl, bj, arg, floor2, lvb, x2vals, rm, om)
                            if col < 0:
                                for ii in range(i, end):
                                    cn[3] += om[ii]
"""),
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
    if len(args) == 26:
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
print(sys.argv[1:], "evals_total", s.meta["pairs_evaluated"]/1e6, "kernel", round(s.meta["seconds_kernel"], 2), " ".join(f"{n}={v/1e6:.1f}M" for n, v in zip(NAMES, TOT)))
