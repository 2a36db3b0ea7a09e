# ruff: noqa  (a measurement script, kept as it was run; see docs/benchmarks.md, speed round 32)
# in one process: full solves alternately with the rise bound as it is (A) and a square-root-free bound (B: minus the
# power over the band's greatest or least open-circuit voltage, times dt/Q; valid, looser); hashes, times, pairs evaluated
# usage: NUMBA_THREADING_LAYER=omp python docs/measure/r32_rise_free_ab.py <variant> <cycle> <SOC points> <pairs>
import sys, time, hashlib, numba, numpy as np
numba.set_num_threads(2)
from ddp import solve
from phev_cosim.validation.validate import ValidationConfig, problem_for
from phev_cosim.dp.variants import VARIANTS
from phev_cosim.dp.problem import MeshSpec
import phev_cosim.dp.stage_kernels as SK

@numba.njit(parallel=True, cache=False, error_model="numpy")
def rise_free(P, drop, voc_max, voc_min, rdis_min, rch_min, dtq, out):
    nb = voc_max.shape[0]
    for i in numba.prange(P.shape[0]):
        p = P[i]
        d = drop[i]
        for b in range(nb):
            v = voc_max[b] if p > 0 else voc_min[b]
            r = -(p / v) * dtq
            r = -d if (d > 0 and -d < r) else r
            out[i, b] = r + (1e-12 + 1e-9 * abs(r))

fns = {"A": SK.rise_max, "B": rise_free}
v = VARIANTS[sys.argv[1]]; cyc = sys.argv[2]; n = int(sys.argv[3]); reps = int(sys.argv[4])
def run(tag):
    SK.rise_max = fns[tag]
    pb = problem_for(ValidationConfig(cycle=cyc), v, n)
    s = solve(pb, engine="numba", store_all_c2g=True)
    h = hashlib.sha256()
    for a in (s.c2g, s.policy, s.level):
        if a is not None:
            h.update(np.ascontiguousarray(a).tobytes())
    m = s.meta
    return h.hexdigest()[:16], m["seconds_total"], m["seconds_stage"], m["seconds_kernel"], m["pairs_evaluated"]
for t in ("A", "B"):
    print("warm", t, run(t), flush=True)
res = {"A": [], "B": []}
for rep in range(reps):
    for t in (("A", "B") if rep % 2 == 0 else ("B", "A")):
        r = run(t); res[t].append(r[1:4]); print(t, r, flush=True)
for t in res:
    x = np.array(res[t]); print(t, "median solve %.3f stage %.3f kernel %.3f" % tuple(np.median(x, axis=0)))
b = np.array(res["B"]); a = np.array(res["A"])
print("B/A per pair medians: solve %.3f stage %.3f kernel %.3f" % tuple(np.median(b / a, axis=0)))
