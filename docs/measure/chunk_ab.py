# ruff: noqa  (a measurement script, kept as it was run; see docs/benchmarks.md, speed round 23)
# full solves in one process, alternately, with stage chunks of different numbers of steps (model, kernel seconds)
# usage: NUMBA_THREADING_LAYER=omp python docs/measure/chunk_ab.py <variant> <SOC points> <cycle> <chunk sizes, comma-separated> [rounds]
import sys, time
import numba
numba.set_num_threads(2)
import phev_cosim.dp.problem as P
from phev_cosim.validation.validate import ValidationConfig, problem_for
from phev_cosim.dp.variants import VARIANTS
from ddp import solve
v, n, cyc = sys.argv[1], int(sys.argv[2]), sys.argv[3]
chunks = [int(x) for x in sys.argv[4].split(",")]
rounds = int(sys.argv[5]) if len(sys.argv) > 5 else 3
pb0 = problem_for(ValidationConfig(cycle="udds"), VARIANTS[v], 41)
solve(pb0, engine="numba", store_all_c2g=pb0.level_set, store_feasible=not pb0.level_set)
res = {c: [] for c in chunks}
for r in range(rounds):
    for c in chunks:
        P.STAGE_CHUNK = c
        pb = problem_for(ValidationConfig(cycle=cyc), VARIANTS[v], n)
        s = solve(pb, engine="numba", store_all_c2g=pb.level_set, store_feasible=not pb.level_set)
        m = s.meta
        res[c].append((m['seconds_total'], m['seconds_stage'], m['seconds_kernel']))
        print(c, f"solve {m['seconds_total']:.2f} model {m['seconds_stage']:.2f} kernel {m['seconds_kernel']:.2f}", flush=True)
for c in chunks:
    print(c, "model", " ".join(f"{x[1]:.3f}" for x in res[c]))
