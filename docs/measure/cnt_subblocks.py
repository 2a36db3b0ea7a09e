# ruff: noqa  (a measurement script, kept as it was run; see docs/benchmarks.md, speed round 18)
# A counting copy of the level-set kernel (the recommended DDP): node visits in open blocks; how many of
# them a block bound built afresh at each test would close, and sub-blocks of SB nodes with their own
# table entries (built at first use, as the block table is); the span of the open sub-blocks; a check
# that no node the sub-block bound closes is one the per-node bound opens (must be 0).
# usage: SB=8 NUMBA_THREADING_LAYER=omp python docs/measure/cnt_subblocks.py <cycle> <SOC points>
import os, sys, tempfile
os.environ["DDP_KERNEL_DIR"] = os.environ.get("KD", tempfile.mkdtemp())
import numba; numba.set_num_threads(2)
import numpy as np
import ddp.engines.numba_engine as ne
SB = int(os.environ.get("SB", "8"))
NAMES = ["visits_open_tested", "fresh_block_closes", f"sub{SB}_closes (entries built at first use)", "om_in_open", "om_in_closed_sub(must be 0)", "tests", "open_tests", "edge_visits", "sub_entries", "span_visits", "spans"]
R = [
 ("seed, use_seed, out_J, out_L, out_pol, out_evals):", "seed, use_seed, out_J, out_L, out_pol, out_evals, out_cnt):"),
 ("        for o in range(n_ord):\n            u = order[o]\n", "        cn = np.zeros(16, np.int64)\n        for o in range(n_ord):\n            u = order[o]\n"),
 ("                                t0 = tbl[s0, col]\n", "                                cn[5] += 1\n                                t0 = tbl[s0, col]\n"),
 ("""                            for ii in range(np.uint64(i), np.uint64(end)):
                                q = off + ii
                                bnd = c + (_cell_min(J_next[q], J_next[q + one], tK, pJ[q]) - mJ)
                                nrow += _mask(ii, ll, lj, rowf, u, bnd, bl, bj, arg, floor2, lvb, x2vals, rm, om)
""", """                            if col >= 0:
                                cn[6] += 1
                                cn[0] += end - i
                                ff0 = _block_min(J_next, pJ, bj, bl, row + K, i, end - i)
                                ff1 = _block_min(J_next, pJ, bj, bl, row + K + 1, i, end - i)
                                lbf = (c - mJ) + ((1.0 - tK) * ff0 + tK * ff1) - (10.0 * mJ + 1e-12 * (abs(c) + abs(ff0) + abs(ff1) + 1.0))
                                if lbf > 0.0:
                                    cn[1] += end - i
                                fo = -1
                                lo_ = -1
                                for sc in range(col * 32 // %d, (col * 32 + 32) // %d):
                                    slo = max(sc * %d, blo)
                                    shi = min(sc * %d + %d, bhi)
                                    pa_ = max(slo, i)
                                    pb_ = min(shi, end)
                                    if pb_ <= pa_:
                                        continue
                                    e0 = tbl8[s0, sc]
                                    if e0 != e0:
                                        lo0 = max(slo, -K)
                                        e0 = _block_min(J_next, pJ, bj, bl, row + K, lo0, min(shi, n2 - K) - lo0)
                                        tbl8[s0, sc] = e0
                                        cn[8] += 1
                                    e1 = tbl8[s0 + 1, sc]
                                    if e1 != e1:
                                        lo1 = max(slo, -K - 1)
                                        e1 = _block_min(J_next, pJ, bj, bl, row + K + 1, lo1, min(shi, n2 - K - 1) - lo1)
                                        tbl8[s0 + 1, sc] = e1
                                        cn[8] += 1
                                    lbs = (c - mJ) + ((1.0 - tK) * e0 + tK * e1) - (10.0 * mJ + 1e-12 * (abs(c) + abs(e0) + abs(e1) + 1.0))
                                    if lbs > 0.0:
                                        cn[2] += pb_ - pa_
                                        closed[pa_:pb_] = True
                                    else:
                                        closed[pa_:pb_] = False
                                        if fo < 0:
                                            fo = pa_
                                        lo_ = pb_
                                if fo >= 0:
                                    cn[9] += lo_ - fo
                                    cn[10] += 1
                            else:
                                cn[7] += end - i
                            for ii in range(np.uint64(i), np.uint64(end)):
                                q = off + ii
                                bnd = c + (_cell_min(J_next[q], J_next[q + one], tK, pJ[q]) - mJ)
                                nrow += _mask(ii, ll, lj, rowf, u, bnd, bl, bj, arg, floor2, lvb, x2vals, rm, om)
                            if col >= 0:
                                for ii in range(i, end):
                                    cn[3] += om[ii]
                                    cn[4] += om[ii] and closed[ii]
"""),
 ("        rm = np.ones(n2, np.bool_)\n", "        rm = np.ones(n2, np.bool_)\n        closed = np.zeros(n2, np.bool_)\n"),
 ("        tbl, rowslot, kmin, nK = _block_tables(i1, local, phase, next1, next1_w, rise, inv_dx, emesh, n1n, ncol)\n", "        tbl, rowslot, kmin, nK = _block_tables(i1, local, phase, next1, next1_w, rise, inv_dx, emesh, n1n, ncol)\n        tbl8 = np.full((tbl.shape[0], (ncol * 32) // %d + 1), np.nan)\n"),
 ("        out_evals[i1] = evals", "        out_evals[i1] = evals\n        for q in range(16):\n            out_cnt[i1, q] = cn[q]"),
]
src0 = ne._source
def src(t):
    s = src0(t)
    if t.__name__ == "level_kernel":
        for a, b in R:
            assert a in s, a
            s = s.replace(a, b.replace("%d", str(SB)))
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
