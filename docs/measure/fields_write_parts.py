# ruff: noqa  (a measurement script, kept as it was run; see docs/benchmarks.md, speed round 23)
# with r23_fused_fill.patch applied: variants of the fill's field writes (all, the cost only, no next-node search, no level and rise bound) against the tables, one process (run on the patch's first version, in which its pair_kernels.stage_chunk was named stage_fields and wrote the fields for every variant: rename it back to run it on the patch)
# usage: NUMBA_THREADING_LAYER=omp python docs/measure/fields_write_parts.py <variant> <SOC points> <cycle>
import sys, time, re
import numpy as np
import numba
numba.set_num_threads(2)
src = open("/work/main/phev_cosim/dp/pair_kernels.py").read()
body0 = src[src.index("    lvl = fpar[4] != 0.0\n"):src.index("def _make_driver")]
variants = {
 "full": body0,
 "cost only": "    cost[t, r, j] = res[1]\n\n\n",
 "no snap": body0.replace("n1 = n_b if w == w_b else (n_a if w == w_a else snap_one(values, fpar[5] != 0.0, fpar[6], fpar[7], w))", "n1 = n_b"),
 "no level, no rise": body0.replace("""    if lvl:
        level1[t, r, j] = -1.0 if steer else res[4]
    for b in range(ext.shape[1]):
        rise[t, r, j, b] = rise_one(res[0], d, ext[0, b], ext[1, b], ext[2, b], ext[3, b], fpar[3])""", ""),
}
mods = {}
for k, body in variants.items():
    s = src.replace(body0, body)
    name = "phev_cosim.dp._var_" + re.sub(r"\W", "_", k)
    import types, importlib.util
    path = f"/work/main/phev_cosim/dp/_var_{re.sub(r'[^a-z]', '_', k)}.py"
    open(path, "w").write(s)
    spec = importlib.util.spec_from_file_location(name, path)
    m = importlib.util.module_from_spec(spec); sys.modules[name] = m; spec.loader.exec_module(m)
    mods[k] = (m, path)
from phev_cosim.validation.validate import ValidationConfig, problem_for
from phev_cosim.dp.variants import VARIANTS
import phev_cosim.dp.problem as P_
from phev_cosim.dp import pair_kernels as pk
v, n, cyc = sys.argv[1], int(sys.argv[2]), sys.argv[3]
pb = problem_for(ValidationConfig(cycle=cyc), VARIANTS[v], n)
chunks = [np.arange(c0, min(c0 + 64, pb.n_steps)) for c0 in range(0, pb.n_steps, 64)]
def args(ks):
    va, inv, g = pb._distinct_steps(ks)
    w_on = pb.outer_grid.values[1:, None]
    return pb._fill_args(va[:, 0], va[:, 1], w_on, True, pb._steered_targets(w_on), g)
tab = pb._pack_tab
fs = {"tables": lambda a: pk.stage_tables(pb._compiled_model, *a)}
for k, (m, _) in mods.items():
    fs[k] = (lambda m: lambda a: m.stage_fields(pb._compiled_model, *a, valid=pb.input_valid, grams_to_gallons=float(pb.params.grams_to_gallons),
                     miss_cost=P_.TRACE_MISS_COST, drop_soc=pb.d_soc if pb.options.forced_start_soc_drop else 0.0,
                     dtq=float(tab[0, 3]), level_set=pb.level_set, outer=pb.outer_grid, rise_ext=None))(m)
A = [args(ks) for ks in chunks]
for f in fs.values(): f(A[0])
for r in range(3):
    t = {k: 0.0 for k in fs}
    for i, a in enumerate(A):
        keys = list(fs) if (i + r) % 2 == 0 else list(fs)[::-1]
        for k in keys:
            t0 = time.perf_counter(); fs[k](a); t[k] += time.perf_counter() - t0
    print(f"round {r}: " + "  ".join(f"{k} {x:.3f}" for k, x in t.items()), flush=True)
import os
for _, p in mods.values(): os.remove(p)
