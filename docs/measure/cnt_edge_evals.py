# ruff: noqa  (a measurement script, kept as it was run; see docs/benchmarks.md, speed round 20)
# A counting copy of the level-set kernel (the recommended DDP, or VAR=interp): the main loop's evaluations at the
# nodes below the block bound's range (i < f0), above it (i >= f1) and inside, and how many of each changed the node's
# choice; of the evaluations above the range, those of inputs that charge the pack (P < 0), that have no power, at
# nodes at their level floor, and which of the level's terms alone exceeds the node's best (high_nxt_excl compares
# with the top node, not the limit: unused), and how many a lower bound of the next row's level would exclude (a lower
# bound of SOC_next - SOC over those nodes from the pack table's corners, then the row's least level from there up).
# usage: [VAR=interp] NUMBA_THREADING_LAYER=omp python docs/measure/cnt_edge_evals.py <cycle> <SOC points>
import os, sys, tempfile
os.environ["DDP_KERNEL_DIR"] = os.environ.get("KD", tempfile.mkdtemp())
import numba; numba.set_num_threads(2)
import numpy as np
import ddp.engines.numba_engine as ne
NAMES = ["ev_low", "ev_high", "ev_in", "chg_low", "chg_high", "chg_in", "inputs_taken", "ev_high_charge", "ev_high_zero", "ev_high_atfloor", "ev_high_charge_atfloor", "high_ok", "high_g_excl", "high_nxt_excl", "high_lv_excl", "high_g1_excl", "high_fallbound_excl", "high_fail"]
R = [
 ("seed, use_seed, out_J, out_L, out_pol, out_evals):", "seed, use_seed, out_J, out_L, out_pol, out_evals, out_cnt):"),
 ("    ncol = (n2 + BW - 1) // BW\n", """    ncol = (n2 + BW - 1) // BW
    sL = np.empty(J_next.shape[0])
    for r in range(n1n):
        m = np.inf
        for i in range(n2 - 1, -1, -1):
            m = min(m, L_next[r * n2 + i])
            sL[r * n2 + i] = m
"""),
 ("        for o in range(n_ord):\n            u = order[o]\n", """        cn = np.zeros(32, np.int64)
        for o in range(n_ord):
            u = order[o]
            cn[6] += 1
            # a lower bound of SOC_next - SOC over the nodes from f1 on (the pack's corners)
            pP = aux[i1, u][0]
            dr = aux[i1, u][1]
            vmx, vmn, rmx = -np.inf, np.inf, -np.inf
            for k in range(f1, n2):
                vmx = max(vmx, tab[0, k])
                vmn = min(vmn, tab[0, k])
                rmx = max(rmx, tab[1, k] if pP > 0 else tab[2, k])
            if pP == 0.0:
                fu = 0.0
            elif pP < 0.0:
                fu = -(2.0 * pP / (vmx + math.sqrt(vmx * vmx - 4.0 * rmx * pP))) * tab[3, 0]
            else:
                fu = -(2.0 * pP / vmn) * tab[3, 0]
            if dr > 0.0:
                fu = min(fu, -dr)
            fu = fu - (1e-12 + 1e-9 * abs(fu))
"""),
 ("""                    for i2 in range(a, b):
                        if not ok[i2]:
                            continue
                        j = np.uint64(row + jj[i2])""", """                    for i2 in range(a, b):
                        cn[0] += i2 < f0
                        cn[1] += i2 >= f1
                        cn[2] += (i2 >= f0) and (i2 < f1)
                        if i2 >= f1:
                            pp = aux[i1, u][0]
                            cn[7] += pp < 0.0
                            cn[8] += pp == 0.0
                            cn[9] += bl[i2] <= floor2[i2]
                            cn[10] += (pp < 0.0) and (bl[i2] <= floor2[i2])
                        if not ok[i2]:
                            continue
                        j = np.uint64(row + jj[i2])"""),
 ("""                        bl[i2] = lc
                        bj[i2] = jc
                        arg[i2] = u
                    a = b""", """                        bl[i2] = lc
                        bj[i2] = jc
                        arg[i2] = u
                        cn[3] += i2 < f0
                        cn[4] += i2 >= f1
                        cn[5] += (i2 >= f0) and (i2 < f1)
                    a = b"""),
 ("""                        t = tw[i2]
                        lv = _blend(L_next, j, t, w1, un2)
                        gi = g[i2] if g[i2] > g1 else g1""", """                        t = tw[i2]
                        lv = _blend(L_next, j, t, w1, un2)
                        if i2 >= f1:
                            cn[11] += 1
                            cn[12] += g[i2] > bl[i2]
                            cn[13] += (x2n[i2] - x2vals[n2 - 1]) > bl[i2]
                            cn[14] += lv > bl[i2]
                            cn[15] += g1 > bl[i2]
                            shf = (x2vals[i2] + fu - x0) * inv_dx - 1e-8
                            if shf < 0.0:
                                lbL = sL[row]
                            elif shf >= n2 - 1:
                                lbL = L_next[row + n2 - 1]
                            else:
                                Kf = int(math.floor(shf))
                                tf = shf - Kf
                                qa = L_next[row + Kf]
                                qb = L_next[row + Kf + 1]
                                if qa == np.inf:
                                    vv = np.inf
                                elif qb == np.inf:
                                    vv = qa if tf < 0.5 else np.inf
                                else:
                                    vv = qa + tf * (qb - qa)
                                lbL = min(vv, sL[row + Kf + 1])
                            lbL = lbL - 1e-12
                            cn[16] += max(lbL, g1) > bl[i2]
                            cn[17] += max(max(g[i2], g1), lv) > bl[i2]
                        gi = g[i2] if g[i2] > g1 else g1"""),
 ("        out_evals[i1] = evals", "        out_evals[i1] = evals\n        for q in range(32):\n            out_cnt[i1, q] = cn[q]"),
]
src0 = ne._source
def src(t):
    s = src0(t)
    if t.__name__ == "level_kernel":
        for a, b in R:
            assert s.count(a) == 1, a
            s = s.replace(a, b)
    return s
ne._source = src
TOT = np.zeros(32, np.int64)
_call0 = ne._call
def call(kernel, args):
    if len(args) == 26:
        cnt = np.zeros((args[0].shape[0], 32), np.int64)
        _call0(kernel, args + (cnt,))
        TOT[:] += cnt.sum(axis=0)
    else:
        _call0(kernel, args)
ne._call = call
from phev_cosim.validation.validate import ValidationConfig, problem_for
from phev_cosim.dp.variants import VARIANTS
from ddp import solve
pb = problem_for(ValidationConfig(cycle=sys.argv[1]), VARIANTS[os.environ.get('VAR', 'recommended')], int(sys.argv[2]))
s = solve(pb, engine="numba", store_all_c2g=True)
print(os.environ.get('VAR', 'recommended'), sys.argv[1:], "evals_total", round(s.meta["pairs_evaluated"] / 1e6, 2), "kernel",
      round(s.meta["seconds_kernel"], 2), " ".join(f"{n}={v/1e6:.2f}M" for n, v in zip(NAMES, TOT)))
