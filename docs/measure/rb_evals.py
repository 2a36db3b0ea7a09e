# ruff: noqa  (a measurement script, kept as it was run; see docs/benchmarks.md, speed round 24)
# rb_ab.py with the pairs evaluated printed: full solves in one process, alternately, with different rise-bound band widths (none: one bound)
# usage: NUMBA_THREADING_LAYER=omp python docs/measure/rb_evals.py <variant> <SOC points> <cycle> <widths, comma-separated> [rounds]
import sys, time, hashlib
import numba
numba.set_num_threads(2)
from phev_cosim.validation.validate import ValidationConfig, problem_for
from phev_cosim.dp.variants import VARIANTS
from ddp import solve
v, n, cyc = sys.argv[1], int(sys.argv[2]), sys.argv[3]
widths = [None if x == "none" else int(x) for x in sys.argv[4].split(",")]
rounds = int(sys.argv[5]) if len(sys.argv) > 5 else 3
pb0 = problem_for(ValidationConfig(cycle="udds"), VARIANTS[v], 41)
solve(pb0, engine="numba", store_all_c2g=pb0.level_set, store_feasible=not pb0.level_set)
res = {c: [] for c in widths}
for r in range(rounds):
    for c in widths:
        pb = problem_for(ValidationConfig(cycle=cyc), VARIANTS[v], n)
        pb.rise_band = c
        s = solve(pb, engine="numba", store_all_c2g=pb.level_set, store_feasible=not pb.level_set)
        m = s.meta
        h = hashlib.sha256(s.policy_array().tobytes() if hasattr(s, "policy_array") else b"").hexdigest()[:8]
        res[c].append((m['seconds_total'], m['seconds_stage'], m['seconds_kernel']))
        print(c, m['pairs_evaluated'], f"solve {m['seconds_total']:.2f} model {m['seconds_stage']:.2f} kernel {m['seconds_kernel']:.2f}", flush=True)
for c in widths:
    print(c, "solve", " ".join(f"{x[0]:.3f}" for x in res[c]), "model", " ".join(f"{x[1]:.3f}" for x in res[c]), "kernel", " ".join(f"{x[2]:.3f}" for x in res[c]))
