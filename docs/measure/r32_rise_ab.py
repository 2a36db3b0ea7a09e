# ruff: noqa  (a measurement script, kept as it was run; see docs/benchmarks.md, speed round 32)
# in one process: full solves alternately with the rise bound as it is (A) and another valid bound (hashes, times, pairs
# evaluated):
#   B: without the square root, minus the power over the band's greatest (discharge) or least (charge) open-circuit
#      voltage, times dt/Q (looser);
#   C: the exact maximum over each band's nodes, read from a table over the pack power in steps of h W at the power
#      rounded down to the table's grid (every node's rise falls as the power rises); the corner formula outside it
# usage: NUMBA_THREADING_LAYER=omp python docs/measure/r32_rise_ab.py <variant> <cycle> <SOC points> <pairs> B|C [h, default 10]
import sys, hashlib, math, numba, numpy as np
numba.set_num_threads(2)
from ddp import solve
from phev_cosim.validation.validate import ValidationConfig, problem_for
from phev_cosim.dp.variants import VARIANTS
from phev_cosim.model.battery import pack_current
import phev_cosim.dp.stage_kernels as SK
which = sys.argv[5]
H = float(sys.argv[6]) if len(sys.argv) > 6 else 10.0


@numba.njit(parallel=True, error_model="numpy")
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


def build_table(pb, h):
    tab = pb._pack_tab; n = tab.shape[0]; band = pb.rise_band or n
    b = pb.params.battery
    m = int(math.ceil(-b.P_min / h)) + 1
    K = m + int(math.ceil(b.P_max / h)) + 2
    Pk = (np.arange(K) - m) * h
    T = np.zeros(((n + band - 1) // band, K))
    dtq = tab[0, 3]
    for bi, s0 in enumerate(range(0, n, band)):
        v = tab[s0:s0 + band, 0][:, None]; rd = tab[s0:s0 + band, 1][:, None]; rc = tab[s0:s0 + band, 2][:, None]
        r = np.where(Pk[None, :] > 0, rd, rc)
        with np.errstate(invalid="ignore"):
            cur = pack_current(v, r, Pk[None, :])
        rise = np.where(np.isnan(cur), -np.inf, -cur * dtq)
        mx = rise.max(axis=0)
        T[bi] = np.where(np.isfinite(mx), mx, 0.0)
    return T, -m * h, 1.0 / h, Pk


@numba.njit(parallel=True, error_model="numpy")
def rise_tab(P, drop, T, P0, invh, h, vmax, vmin, rdis, rch, dtq, out):
    nb = T.shape[0]; K = T.shape[1]
    for i in numba.prange(P.shape[0]):
        p = P[i]; d = drop[i]
        k = int(math.floor((p - P0) * invh))
        if k >= 0 and k < K and P0 + k * h > p:
            k -= 1
        inside = k >= 0 and k < K - 1
        for b in range(nb):
            if inside:
                r = T[b, k]
            else:
                dis = p > 0
                c = 0.0 if p == 0.0 else SK._current(vmax[b] if dis else vmin[b], rdis[b] if dis else rch[b], p)
                r = -(0.0 if c != c else c) * dtq
            if d > 0 and -d < r:
                r = -d
            out[i, b] = r + (1e-12 + 1e-9 * abs(r))


v = VARIANTS[sys.argv[1]]; cyc = sys.argv[2]; n = int(sys.argv[3]); reps = int(sys.argv[4])
if which == "C":
    T, P0, invh, Pk = build_table(problem_for(ValidationConfig(cycle=cyc), v, n), H)
    assert np.all(P0 + np.arange(len(Pk)) * H == Pk)        # the grid's nodes exactly
    print("table", T.shape, "P0", P0, flush=True)
    other = lambda P, drop, vmax, vmin, rdis, rch, dtq, out: rise_tab(P, drop, T, P0, invh, H, vmax, vmin, rdis, rch,
                                                                      dtq, out)
else:
    other = rise_free
fns = {"A": SK.rise_max, which: other}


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


for t in ("A", which):
    print("warm", t, run(t), flush=True)
res = {"A": [], which: []}
for rep in range(reps):
    for t in (("A", which) if rep % 2 == 0 else (which, "A")):
        r = run(t); res[t].append(r[1:4]); print(t, r, flush=True)
for t in res:
    x = np.array(res[t]); print(t, "median solve %.3f stage %.3f kernel %.3f" % tuple(np.median(x, axis=0)))
b = np.array(res[which]); a = np.array(res["A"])
print(f"{which}/A per pair medians: solve %.3f stage %.3f kernel %.3f" % tuple(np.median(b / a, axis=0)))
