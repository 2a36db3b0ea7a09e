# ruff: noqa  (a measurement script, kept as it was run; see docs/benchmarks.md, speed rounds 13 and 14)
# usage: VAR=recommended|interp python docs/measure/twice.py <cycle> <SOC points> none|inner|mid|tables|order  (a part of the level-set kernel done twice)
# a part of the level-set kernel done twice (same result): its cost is the difference
import os, sys, tempfile, time, hashlib
os.environ["DDP_KERNEL_DIR"] = os.environ.get("KD") or tempfile.mkdtemp()
import numba; numba.set_num_threads(2)
import numpy as np
import ddp.engines.numba_engine as ne
part = sys.argv[3]
EV = "                    inner_level(aux[i1, u], x2vals, tab, a, b, x2n, ok, g)\n"
MID = "                            for ii in range(np.uint64(i), np.uint64(end)):\n                                q = off + ii\n"
src0 = ne._source
def src(t):
    s = src0(t)
    if t.__name__ == "level_kernel" and part != "none":
        if part == "inner":
            assert EV in s
            s = s.replace(EV, EV + EV)
        elif part == "mid":
            assert MID in s
            body = MID + "                                bnd = c + (_cell_min(J_next[q], J_next[q + one], tK, pJ[q]) - mJ)\n                                nrow += _mask(ii, ll, lj, rowf, u, bnd, bl, bj, arg, floor2, lvb, x2vals, rm, om)\n"
            assert body in s
            s = s.replace(body, body + body.replace("nrow +=", "nrow2 +="))
            s = s.replace("        covered = n2 ", "        nrow2 = 0\n        covered = n2 ")
        elif part == "tables":
            A = "        tbl, rowslot, kmin, nK = _block_tables(i1, local, phase, next1, next1_w, rise, inv_dx, emesh, n1n, ncol)\n"
            assert A in s
            s = s.replace(A, A + A)
        elif part == "order":
            A = "        n_ord = _order_inputs(i1, cost, feas, valid, next1, next1_w, level1, lmin, jmin, LL, LJ, phase, order)\n"
            assert A in s
            s = s.replace(A, A + A)
    return s
ne._source = src
from phev_cosim.validation.validate import ValidationConfig, problem_for
from phev_cosim.dp.variants import VARIANTS; RECOMMENDED = VARIANTS[os.environ.get("VAR", "recommended")]
from ddp import solve
pb = problem_for(ValidationConfig(cycle=sys.argv[1]), RECOMMENDED, int(sys.argv[2]))
solve(problem_for(ValidationConfig(cycle="udds"), RECOMMENDED, 41), engine="numba", store_all_c2g=True)
ks = []
for r in range(2):
    s = solve(pb, engine="numba", store_all_c2g=True); ks.append(s.meta["seconds_kernel"])
h = hashlib.sha256(); h.update(np.ascontiguousarray(s.policy).tobytes())
print(part, "kernel", [round(k, 2) for k in ks], "hash", h.hexdigest()[:10], flush=True)
