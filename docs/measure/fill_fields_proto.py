# ruff: noqa  (a measurement script, kept as it was run; see docs/benchmarks.md, speed round 23)
# a prototype: the table fill's source with its table writes replaced by a stage chunk's fields and rise bound, against the code's tables, fields' pass and rise bound, on one chunk; same process, alternately, fields compared
# usage: NUMBA_THREADING_LAYER=omp python docs/measure/fill_fields_proto.py <cycle> <SOC points> [first step]
import sys, time, math, inspect
import numpy as np
import numba
numba.set_num_threads(2)
from phev_cosim.validation.validate import ValidationConfig, problem_for
from phev_cosim.dp.variants import VARIANTS
from phev_cosim.dp import problem as P_
import phev_cosim.dp.pair_kernels as pk
from phev_cosim.dp.pack_kernels import _current
from ddp.engines.numba_helpers import snap_sorted
from ddp.engines.numba_helpers import deal as _deal
from phev_cosim.model import pair

src = inspect.getsource(pk._make_fill)
old_sig = "def fill(par, flags, tab, v, a, cos_g, sin_g, with_off, w_on, torque, w_target, nt, out_f, out_b):"
new_sig = ("def fill(par, flags, tab, v, a, cos_g, sin_g, with_off, w_on, torque, w_target, nt, valid, g2g, miss_cost, drop_soc, "
           "values, steer_, lvl, vmax, vmin, rdis, rch, dtq, cost, feas, next1, aux, level1, rise):")
assert old_sig in src
src = src.replace(old_sig, new_sig).replace("n_t, nu, n_run = v.shape[0], out_f.shape[3], w_on.shape[0]", "n_t, nu, n_run = v.shape[0], cost.shape[2], w_on.shape[0]")
old_w = """                    out_f[0, t, r, j] = res[0]
                    out_f[1, t, r, j] = res[1]
                    out_f[2, t, r, j] = res[2]
                    out_f[3, t, r, j] = res[3]
                    out_f[4, t, r, j] = res[4]
                    out_b[0, t, r, j] = res[5]
                    out_b[1, t, r, j] = res[6]
                    out_b[2, t, r, j] = res[7]"""
new_w = """                    p = res[0]
                    cost[t, r, j] = res[1] * g2g + miss_cost * res[2]
                    hf = res[5] if steer_ else res[6]
                    feas[t, r, j] = (hf if lvl else res[5]) and valid[r, j]
                    next1[t, r, j] = snap_sorted(values, res[3])
                    d = drop_soc if res[7] else 0.0
                    aux[t, r, j, 0] = p
                    aux[t, r, j, 1] = d
                    level1[t, r, j] = -1.0 if steer_ else res[4]
                    dis = p > 0
                    for b in range(vmax.shape[0]):
                        c = 0.0 if p == 0.0 else _current(vmax[b] if dis else vmin[b], rdis[b] if dis else rch[b], p)
                        rr = -(0.0 if c != c else c) * dtq
                        if d > 0 and -d < rr:
                            rr = -d
                        rise[t, r, j, b] = rr + (1e-12 + 1e-9 * abs(rr))"""
assert old_w in src
src = src.replace(old_w, new_w).replace("return numba.njit(cache=True, error_model=\"numpy\", parallel=True)(fill)", "return numba.njit(cache=False, error_model=\"numpy\", parallel=True)(fill)")
ns = dict(vars(pk)); ns.update(snap_sorted=snap_sorted, _current=_current)
exec(src, ns)
ffill = ns["_make_fill"]("proto")

pb = problem_for(ValidationConfig(cycle=sys.argv[1]), VARIANTS["recommended"], int(sys.argv[2]))
c0 = int(sys.argv[3]) if len(sys.argv) > 3 else 0
ks = np.arange(c0, c0 + 64)
def A():
    tables, inv = pb._mechanical_unique(ks)
    f = pb._stage_fields(tables, pb.input_case, pb.input_valid)
    return f, pb._rise_max(f["aux"])
g = pb.outer_grid
model = pb._compiled_model
ext = pb._rise_extremes
def B():
    cols = [pb.cycle.speed[ks], pb._accel[ks]]
    va, inv = np.unique(np.stack(cols, axis=1), axis=0, return_inverse=True)
    n_t = len(va); rows = len(g); nu = pb.n_inputs
    w_on = np.ascontiguousarray(g.values[1:], dtype=float)
    i_w = np.maximum(g.snap(w_on), 1)
    wt = np.ascontiguousarray(pb.steer_target(i_w[:, None], np.arange(1, nu)[None, :]), dtype=float)
    shape = (n_t, rows, nu)
    cost, next1 = np.empty(shape), np.empty(shape, np.int64)
    feas, aux, level1 = np.empty(shape, bool), np.empty(shape + (2,)), np.empty(shape)
    rise = np.empty(shape + (ext[0].shape[0],))
    # the off row's inputs past its two: as the tables' zeros give them
    cost[:, 0, 2:] = 0.0; feas[:, 0, 2:] = False; next1[:, 0, 2:] = 0; aux[:, 0, 2:] = 0.0; level1[:, 0, 2:] = -1.0; rise[:, 0, 2:] = 1e-12
    th = np.zeros(n_t)
    ffill(model.par, model.flags, model.tab, np.ascontiguousarray(va[:, 0]), np.ascontiguousarray(va[:, 1]), np.cos(th), np.sin(th), True,
          w_on, np.ascontiguousarray(pb.input_torque[1], dtype=float), wt, numba.get_num_threads(), np.ascontiguousarray(pb.input_valid),
          float(pb.params.grams_to_gallons), P_.TRACE_MISS_COST, pb.d_soc if pb.options.forced_start_soc_drop else 0.0, g.values,
          True, True, *ext, float(pb._pack_tab[0, 3]), cost, feas, next1, aux, level1, rise)
    return {"cost": cost, "feasible": feas, "next1_w": (next1, None), "aux": aux, "level1": level1}, rise
fa, ra = A(); fb, rb = B()
print("equal: cost", np.array_equal(fa["cost"], fb["cost"]), "feas", np.array_equal(fa["feasible"], fb["feasible"]),
      "next1", np.array_equal(fa["next1_w"][0], fb["next1_w"][0]), "aux", np.array_equal(fa["aux"], fb["aux"]),
      "level1", np.array_equal(fa["level1"], fb["level1"]), "rise", np.array_equal(ra, rb), fa["cost"].shape)
for rnd in range(4):
    ta = tb = 0.0
    for i in range(10):
        for f in ((A, B) if i % 2 == 0 else (B, A)):
            t0 = time.perf_counter(); f(); dt = time.perf_counter() - t0
            if f is A: ta += dt
            else: tb += dt
    print(f"round {rnd}: now {ta/10*1e3:.1f} ms, fused fill {tb/10*1e3:.1f} ms a chunk, B/A {tb/ta:.3f}", flush=True)
