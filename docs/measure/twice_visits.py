# ruff: noqa  (a measurement script, kept as it was run; see docs/benchmarks.md, speed round 18)
# The level-set kernel with one pass done twice (MODE=open: the node visits in open blocks; MODE=edge: the
# visits outside the block bound's range; MODE=none: as it is): two warm solves of the recommended DDP,
# kernel seconds and the hash of J, L and the policy (the same in every mode).
# usage: KD=<kernel folder per mode> MODE=none|open|edge NUMBA_THREADING_LAYER=omp python docs/measure/twice_visits.py <cycle> <SOC points>
import os, sys, tempfile, time, hashlib
os.environ["DDP_KERNEL_DIR"] = os.environ.get("KD", tempfile.mkdtemp())
import numba; numba.set_num_threads(2)
import numpy as np
import ddp.engines.numba_engine as ne
MODE = os.environ.get("MODE", "none")
A = """                            for ii in range(np.uint64(i), np.uint64(end)):
                                q = off + ii
                                bnd = c + (_cell_min(J_next[q], J_next[q + one], tK, pJ[q]) - mJ)
                                nrow += _mask(ii, ll, lj, rowf, u, bnd, bl, bj, arg, floor2, lvb, x2vals, rm, om)
"""
B = A.replace("nrow +=", "dummy +=").replace("for ii in range(np.uint64(i), np.uint64(end)):", "for ii in range(np.uint64(i), np.uint64(end)):")
R = {"none": [],
     "open": [(A, "                            if col >= 0:\n    " + B.replace("\n    ", "\n        ").rstrip(" ") + A)],
     "edge": [(A, "                            if col < 0:\n    " + B.replace("\n    ", "\n        ").rstrip(" ") + A)]}[MODE]
R = R + [("        for o in range(n_ord):\n            u = order[o]\n", "        dummy = 0\n        for o in range(n_ord):\n            u = order[o]\n"),
         ("        out_evals[i1] = evals", "        out_evals[i1] = evals + 0 * dummy")]
src0 = ne._source
def src(t):
    s = src0(t)
    if t.__name__ == "level_kernel":
        for a, b in R:
            assert a in s, a
            s = s.replace(a, b)
    return s
ne._source = src
from phev_cosim.validation.validate import ValidationConfig, problem_for
from phev_cosim.dp.variants import VARIANTS
from ddp import solve
pb0 = problem_for(ValidationConfig(cycle="udds"), VARIANTS["recommended"], 41)
solve(pb0, engine="numba", store_all_c2g=True)
pb = problem_for(ValidationConfig(cycle=sys.argv[1]), VARIANTS["recommended"], int(sys.argv[2]))
for r in range(2):
    s = solve(pb, engine="numba", store_all_c2g=True)
    h = hashlib.sha256()
    for a in (s.c2g, s.policy, s.level):
        h.update(np.ascontiguousarray(a).tobytes())
    print(MODE, "kernel", round(s.meta["seconds_kernel"], 2), "hash", h.hexdigest()[:12], flush=True)
