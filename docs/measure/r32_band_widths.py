# ruff: noqa  (a measurement script, kept as it was run; see docs/benchmarks.md, speed round 32)
# full solves of the recommended DDP with the rise bound in bands of the given widths (SOC nodes), two rounds in
# alternating order: hash, solve, stage and kernel seconds, pairs evaluated
# usage: NUMBA_THREADING_LAYER=omp python docs/measure/r32_band_widths.py <cycle> <SOC points> <widths, e.g. 256,128,64,32>
import sys, hashlib, numba, numpy as np
numba.set_num_threads(2)
from ddp import solve
from phev_cosim.validation.validate import ValidationConfig, problem_for
from phev_cosim.dp.variants import VARIANTS
cyc, n = sys.argv[1], int(sys.argv[2]); bands = [int(x) for x in sys.argv[3].split(",")]
def run(b):
    pb = problem_for(ValidationConfig(cycle=cyc), VARIANTS["recommended"], n)
    pb.__dict__.pop("_rise_extremes", None)
    pb.rise_band = b
    s = solve(pb, engine="numba", store_all_c2g=True)
    h = hashlib.sha256()
    for a in (s.c2g, s.policy, s.level):
        h.update(np.ascontiguousarray(a).tobytes())
    m = s.meta
    return h.hexdigest()[:16], round(m["seconds_total"], 3), round(m["seconds_stage"], 3), round(m["seconds_kernel"], 3), m["pairs_evaluated"]
run(bands[0])
for rep in range(2):
    for b in (bands if rep % 2 == 0 else bands[::-1]):
        print(b, run(b), flush=True)
