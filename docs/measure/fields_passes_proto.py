# ruff: noqa  (a measurement script, kept as it was run; see docs/benchmarks.md, speed round 23)
# a prototype: a stage chunk's compiled fields' pass and rise-bound pass (as in the code) against one pass doing both; same process, alternately
# usage: NUMBA_THREADING_LAYER=omp python docs/measure/fields_passes_proto.py <cycle> <SOC points>
import sys, time, math
import numpy as np
import numba
numba.set_num_threads(2)
from phev_cosim.validation.validate import ValidationConfig, problem_for
from phev_cosim.dp.variants import VARIANTS
from phev_cosim.dp import problem as P_
from phev_cosim.dp.stage_kernels import stage_fields, rise_max
from phev_cosim.dp.pack_kernels import _current
from ddp.engines.numba_helpers import snap_sorted

@numba.njit(parallel=True, cache=False, error_model="numpy")
def fused(fuel_g, miss_J, P, start, feas_src, valid, w_next, g2g, miss_cost, drop_soc,
          values, uniform, x0, dx, voc_max, voc_min, rdis_min, rch_min, dtq, cost, feas, next1, aux, rise):
    n_t, rows, nu = P.shape
    n = values.shape[0]
    nb = voc_max.shape[0]
    for q in numba.prange(n_t * rows):
        t = q // rows
        r = q - t * rows
        for u in range(nu):
            cost[t, r, u] = fuel_g[t, r, u] * g2g + miss_cost * miss_J[t, r, u]
            feas[t, r, u] = feas_src[t, r, u] and valid[r, u]
            x = w_next[t, r, u]
            if n == 1:
                next1[t, r, u] = 0
            elif uniform:
                s = math.floor((x - x0) / dx + 0.5)
                next1[t, r, u] = 0 if not (s > 0) else (n - 1 if s > n - 1 else int(s))
            else:
                next1[t, r, u] = snap_sorted(values, x)
            p = P[t, r, u]
            d = drop_soc if start[t, r, u] else 0.0
            aux[t, r, u, 0] = p
            aux[t, r, u, 1] = d
            dis = p > 0
            for b in range(nb):
                c = 0.0 if p == 0.0 else _current(voc_max[b] if dis else voc_min[b], rdis_min[b] if dis else rch_min[b], p)
                rr = -(0.0 if c != c else c) * dtq
                if d > 0 and -d < rr:
                    rr = -d
                rise[t, r, u, b] = rr + (1e-12 + 1e-9 * abs(rr))

pb = problem_for(ValidationConfig(cycle=sys.argv[1]), VARIANTS["recommended"], int(sys.argv[2]))
ks = np.arange(0, 64)
m, inv = pb._mechanical_unique(ks)
g = pb.outer_grid
valid = np.ascontiguousarray(pb.input_valid)
ext = pb._rise_extremes
dtq = float(pb._pack_tab[0, 3])
dsoc = pb.d_soc if pb.options.forced_start_soc_drop else 0.0
Pm = m["P_batt"]
def two():
    cost, next1 = np.empty(Pm.shape), np.empty(Pm.shape, np.int64)
    feas, aux = np.empty(Pm.shape, bool), np.empty(Pm.shape + (2,))
    stage_fields(m["fuel_g"], m["miss_J"], Pm, m["start"], m["hard_feasible"], valid, m["omega_ce_next"], float(pb.params.grams_to_gallons),
                 P_.TRACE_MISS_COST, dsoc, g.values, bool(g.uniform), float(g.x0), float(g.dx), cost, feas, next1, aux)
    Pf = np.ascontiguousarray(aux[..., 0]).reshape(-1)
    dr = np.ascontiguousarray(aux[..., 1]).reshape(-1)
    out = np.empty((Pf.shape[0], ext[0].shape[0]))
    rise_max(Pf, dr, *ext, dtq, out)
    return cost, feas, next1, aux, out.reshape(Pm.shape + (-1,))
def one():
    cost, next1 = np.empty(Pm.shape), np.empty(Pm.shape, np.int64)
    feas, aux = np.empty(Pm.shape, bool), np.empty(Pm.shape + (2,))
    rise = np.empty(Pm.shape + (ext[0].shape[0],))
    fused(m["fuel_g"], m["miss_J"], Pm, m["start"], m["hard_feasible"], valid, m["omega_ce_next"], float(pb.params.grams_to_gallons),
          P_.TRACE_MISS_COST, dsoc, g.values, bool(g.uniform), float(g.x0), float(g.dx), *ext, dtq, cost, feas, next1, aux, rise)
    return cost, feas, next1, aux, rise
a, b = two(), one()
print("equal", [np.array_equal(x, y) for x, y in zip(a, b)], [np.array_equal(x, y, equal_nan=True) for x, y in zip(a, b)], Pm.shape)
for x, y in zip(a, b):
    if not np.array_equal(x, y):
        d = np.argwhere(x != y)[:3]; print(d, [x[tuple(i)] for i in d], [y[tuple(i)] for i in d])
for rnd in range(4):
    ta = tb = 0.0
    for i in range(20):
        for f in ((two, one) if i % 2 == 0 else (one, two)):
            t0 = time.perf_counter(); f(); dt = time.perf_counter() - t0
            if f is two: ta += dt
            else: tb += dt
    print(f"round {rnd}: two passes {ta/20*1e3:.2f} ms, fused {tb/20*1e3:.2f} ms, B/A {tb/ta:.3f}")
