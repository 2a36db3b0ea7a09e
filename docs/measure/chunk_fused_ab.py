# ruff: noqa  (a measurement script, kept as it was run; see docs/benchmarks.md, speed round 23)
# with r23_fused_fill.patch applied: a whole cycle's stage chunks in one process, alternately, the code before (A; its fields' pass from a copy of the old stage_kernels.py) and PHEVProblem._stage_chunk (B)
# usage: git show 3c4e5e1:phev_cosim/dp/stage_kernels.py > old_stage_kernels.py; NUMBA_THREADING_LAYER=omp python docs/measure/chunk_fused_ab.py <variant> <SOC points> <cycle> old_stage_kernels.py [rounds]
import sys, time, importlib.util
import numpy as np
import numba
numba.set_num_threads(2)
from phev_cosim.validation.validate import ValidationConfig, problem_for
from phev_cosim.dp.variants import VARIANTS
import phev_cosim.dp.problem as P_
spec = importlib.util.spec_from_file_location("phev_cosim.dp._old_stage_kernels", sys.argv[4])
old = importlib.util.module_from_spec(spec); sys.modules[spec.name] = old; spec.loader.exec_module(old)
v, n, cyc = sys.argv[1], int(sys.argv[2]), sys.argv[3]
rounds = int(sys.argv[5]) if len(sys.argv) > 5 else 3
pb = problem_for(ValidationConfig(cycle=cyc), VARIANTS[v], n)
def A(ks):
    m, inv = pb._mechanical_unique(ks)
    lvl = pb.level_set
    if pb.interpolation == "soc+omega":
        f = pb._stage_fields(m, pb.input_case, pb.input_valid)
    else:
        P = m["P_batt"]; g = pb.outer_grid
        cost, next1 = np.empty(P.shape), np.empty(P.shape, np.int64)
        feas, aux = np.empty(P.shape, bool), np.empty(P.shape + (2,))
        old.stage_fields(m["fuel_g"], m["miss_J"], P, m["start"], m["hard_feasible"] if lvl else m["feasible"],
                         np.ascontiguousarray(pb.input_valid), m["omega_ce_next"], float(pb.params.grams_to_gallons),
                         P_.TRACE_MISS_COST, pb.d_soc if pb.options.forced_start_soc_drop else 0.0, g.values,
                         bool(g.uniform), float(g.x0), float(g.dx) if g.dx else 1.0, cost, feas, next1, aux)
        f = {"cost": cost, "feasible": feas, "level1": m["speed_margin"] if lvl else None, "next1_w": (next1, None), "aux": aux}
    n_b = len(pb._rise_extremes[0]) if lvl else 0
    whole = lvl and f["aux"][..., 0].size * n_b * 8 <= P_.RISE_CHUNK_BYTES
    return f, inv, pb._rise_max(f["aux"]) if whole else None
B = pb._stage_chunk
chunks = [np.arange(c0, min(c0 + 64, pb.n_steps)) for c0 in range(0, pb.n_steps, 64)]
fa, ia, ra = A(chunks[1]); fb, ib, rb = B(chunks[1])
same = all(np.array_equal(fa[k], fb[k]) for k in ("cost", "feasible", "aux")) and np.array_equal(fa["next1_w"][0], fb["next1_w"][0]) \
    and ((ra is None and rb is None) or np.array_equal(ra, rb)) and ((fa["level1"] is None) or np.array_equal(fa["level1"], fb["level1"]))
print("equal", same, flush=True)
for r in range(rounds):
    t = {"A": 0.0, "B": 0.0}
    for i, ks in enumerate(chunks):
        for tag, f in ((("A", A), ("B", B)) if (i + r) % 2 == 0 else (("B", B), ("A", A))):
            t0 = time.perf_counter(); f(ks); t[tag] += time.perf_counter() - t0
    print(f"round {r}: A {t['A']:.3f} s  B {t['B']:.3f} s  B/A {t['B']/t['A']:.3f}", flush=True)
