# ruff: noqa  (a measurement script, kept as it was run; see docs/benchmarks.md, speed round 19)
# A counting copy of the level-set kernel (the recommended DDP, or VAR=interp): of the inputs the loop takes, how many
# leave no node inside the block bound's range row-open (exactly, by the row bounds), and how many of those also leave
# every row-open node beyond it final: inputs an exact early stop could skip; and (the last five counts, added for the
# second table of docs/benchmarks.md, speed round 19) how the kernel's own row-open count is made up.
# usage: NUMBA_THREADING_LAYER=omp python docs/measure/cnt_break.py <cycle> <SOC points>
import os, sys, tempfile
os.environ["DDP_KERNEL_DIR"] = os.environ.get("KD", tempfile.mkdtemp())
import numba; numba.set_num_threads(2)
import numpy as np
import ddp.engines.numba_engine as ne
NAMES = ["ordered", "taken", "no_inrange_open", "and_edges_final", "phase0_taken", "inrange_open_nodes", "nseg_sum", "rebuilds", "rebuild_cond", "nrow_sum", "covered_sum", "near_inputs", "skipped_nodes"]
R = [
 ("seed, use_seed, out_J, out_L, out_pol, out_evals):", "seed, use_seed, out_J, out_L, out_pol, out_evals, out_cnt):"),
 ("        for o in range(n_ord):\n            u = order[o]\n", """        cn = np.zeros(16, np.int64)
        cn[0] += n_ord
        mina = np.empty(n_ord + 1, np.int64)
        mina[n_ord] = 1 << 40
        for o in range(n_ord - 1, -1, -1):
            mina[o] = min(mina[o + 1], order[o])
        for o in range(n_ord):
            u = order[o]
            cn[1] += 1
            cn[4] += LL[u] <= 0.0
            cn[6] += nseg
            nin = 0
            for ii in range(f0, f1):
                if bl[ii] > 0.0:
                    nin += LL[u] <= bl[ii]
                else:
                    nin += (LL[u] <= 0.0) and (LJ[u] <= bj[ii])
            cn[5] += nin
            if nin == 0:
                cn[2] += 1
                nf = 0
                for ii in list(range(0, f0)) + list(range(f1, n2)):
                    if bl[ii] > 0.0 and LL[u] <= bl[ii]:
                        fin = (bl[ii] <= floor2[ii]) and (arg[ii] <= mina[o])
                        nf += not fin
                    elif bl[ii] <= 0.0 and (LL[u] <= 0.0) and (LJ[u] <= bj[ii]):
                        nf += 1
                cn[3] += nf == 0
"""),
 ("                m = _rebuild_runs(rm, seg_a, seg_b, nseg, seg_a2, seg_b2)\n", "                m = _rebuild_runs(rm, seg_a, seg_b, nseg, seg_a2, seg_b2)\n                cn[7] += 1\n"),
 ("            if 4 * nrow < 3 * covered:\n", "            cn[8] += 4 * nrow < 3 * covered\n            cn[9] += nrow\n            cn[10] += covered\n            if 4 * nrow < 3 * covered:\n"),
 ("            if nrow == 0:\n", "            cn[11] += near\n            if nrow == 0:\n"),
 ("                                    nrow += end - i\n", "                                    nrow += end - i\n                                    cn[12] += end - i\n"),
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
print(sys.argv[1:], "evals_total", s.meta["pairs_evaluated"]/1e6, "kernel", round(s.meta["seconds_kernel"], 2), " ".join(f"{n}={v/1e6:.2f}M" for n, v in zip(NAMES, TOT)))
