# ruff: noqa  (a measurement script, kept as it was run; see docs/benchmarks.md, speed round 23)
# with r23_fused_fill.patch applied and the old pair_kernels.py copied to phev_cosim/dp/_old_pair_kernels.py: the old fill (tables), the new fill writing tables, the new fill writing the fields (no rise bound); per-chunk seconds over a cycle (run on the patch's first version, in which its pair_kernels.stage_chunk was named stage_fields and wrote the fields for every variant: rename it back to run it on the patch)
# usage: git show 3c4e5e1:phev_cosim/dp/pair_kernels.py > phev_cosim/dp/_old_pair_kernels.py; NUMBA_THREADING_LAYER=omp python docs/measure/fill_modes_ab.py <variant> <SOC points> <cycle>
import sys, time
import numpy as np
import numba
numba.set_num_threads(2)
from phev_cosim.validation.validate import ValidationConfig, problem_for
from phev_cosim.dp.variants import VARIANTS
from phev_cosim.dp import pair_kernels as new, _old_pair_kernels as old
import phev_cosim.dp.problem as P_
v, n, cyc = sys.argv[1], int(sys.argv[2]), sys.argv[3]
pb = problem_for(ValidationConfig(cycle=cyc), VARIANTS[v], n)
chunks = [np.arange(c0, min(c0 + 64, pb.n_steps)) for c0 in range(0, pb.n_steps, 64)]
def args(ks):
    va, inv, g = pb._distinct_steps(ks)
    w_on = pb.outer_grid.values[1:, None]
    return pb._fill_args(va[:, 0], va[:, 1], w_on, True, pb._steered_targets(w_on), g)
def T_old(a): old.stage_tables(pb._compiled_model, *a)
def T_new(a): new.stage_tables(pb._compiled_model, *a)
tab = pb._pack_tab
def F_new(a):
    new.stage_fields(pb._compiled_model, *a, valid=pb.input_valid, grams_to_gallons=float(pb.params.grams_to_gallons),
                     miss_cost=P_.TRACE_MISS_COST, drop_soc=pb.d_soc if pb.options.forced_start_soc_drop else 0.0,
                     dtq=float(tab[0, 3]), level_set=pb.level_set, outer=pb.outer_grid, rise_ext=None)
A = [args(ks) for ks in chunks]
fs = {"old tables": T_old, "new tables": T_new, "new fields (no rise)": F_new}
for f in fs.values(): f(A[0])
for r in range(3):
    t = {k: 0.0 for k in fs}
    for i, a in enumerate(A):
        keys = list(fs) if (i + r) % 2 == 0 else list(fs)[::-1]
        for k in keys:
            t0 = time.perf_counter(); fs[k](a); t[k] += time.perf_counter() - t0
    print(f"round {r}: " + "  ".join(f"{k} {x:.3f}" for k, x in t.items()), flush=True)
