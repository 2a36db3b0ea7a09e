# ruff: noqa  (a measurement script, kept as it was run; see docs/benchmarks.md, speed round 26)
# r25_bands.py with the variant from VARIANT (default the recommended DDP): full solves of that variant with the rise bound's band set to each value given (none: one band), alternately in
# one process: hashes, kernel and stage seconds, pairs evaluated
# usage: [VARIANT=interp] NUMBA_THREADING_LAYER=omp python docs/measure/r26_bands_variant.py <cycle> <SOC points> <band,band,...> <rounds>
import os, sys, time, hashlib, numpy as np, numba
numba.set_num_threads(2)
from phev_cosim.validation.validate import ValidationConfig, problem_for
from phev_cosim.dp.variants import VARIANTS
from ddp import solve
import ddp.engines.numba_engine as NE
NE._compile_in_child = lambda k, s: False
cyc, n_s, bands = sys.argv[1], int(sys.argv[2]), sys.argv[3].split(",")
pbs = {}
for b in bands:
    pb = problem_for(ValidationConfig(cycle=cyc), VARIANTS[os.environ.get("VARIANT", "recommended")], n_s)
    pb.rise_band = None if b == "none" else int(b)
    pbs[b] = pb
def h(s):
    x = hashlib.sha256()
    for a in (s.c2g, s.policy, s.level):
        x.update(np.ascontiguousarray(a).tobytes())
    return x.hexdigest()[:12]
for b, pb in pbs.items():
    s = solve(pb, engine="numba", store_all_c2g=True); print(b, "hash", h(s), flush=True)
T = {b: [] for b in bands}
for r in range(int(sys.argv[4])):
    for b in (bands if r % 2 == 0 else bands[::-1]):
        s = solve(pbs[b], engine="numba", store_all_c2g=True)
        T[b].append((s.meta["seconds_kernel"], s.meta["seconds_stage"], s.meta["pairs_evaluated"]))
for b in bands:
    print(b, "kernel", [round(x[0], 2) for x in T[b]], "stage", [round(x[1], 2) for x in T[b]], "evals", T[b][0][2] / 1e6)
base = np.array([x[0] for x in T[bands[0]]])
for b in bands[1:]:
    print(b, "kernel ratio to", bands[0], np.round(np.array([x[0] for x in T[b]]) / base, 3))
