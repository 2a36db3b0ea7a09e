# ruff: noqa  (a measurement script, kept as it was run; see docs/benchmarks.md, speed round 25)
# the stage's rise bound (stage_kernels.rise_max) against three rewrites on one WLTC 3b step, 1800 calls each:
# branch-free; bands outermost in chunks of 256 powers; a power of 0 written at once and the rest branch-free
# usage: NUMBA_THREADING_LAYER=omp python docs/measure/r25_rise_variants.py <SOC points>
import time, sys, numpy as np, numba
numba.set_num_threads(2)
from phev_cosim.validation.validate import ValidationConfig, problem_for
from phev_cosim.dp.variants import VARIANTS
from phev_cosim.dp.stage_kernels import rise_max
from phev_cosim.dp.pack_kernels import _current

@numba.njit(parallel=True, error_model="numpy")
def rise_bf(P, drop, voc_max, voc_min, rdis_min, rch_min, dtq, out):
    nb = voc_max.shape[0]
    for i in numba.prange(P.shape[0]):
        p = P[i]
        dis = p > 0
        d = drop[i]
        dd = d > 0
        for b in range(nb):
            c = _current(voc_max[b] if dis else voc_min[b], rdis_min[b] if dis else rch_min[b], p)
            c = 0.0 if c != c else c
            r = -c * dtq
            r = -d if (dd and -d < r) else r
            out[i, b] = r + (1e-12 + 1e-9 * abs(r))

@numba.njit(parallel=True, error_model="numpy")
def rise_bo(P, drop, voc_max, voc_min, rdis_min, rch_min, dtq, out):
    # bands outer inside a chunk of pairs: the pair loop vectorises
    nb = voc_max.shape[0]
    n = P.shape[0]
    nch = (n + 255) // 256
    for ch in numba.prange(nch):
        lo = ch * 256
        hi = min(n, lo + 256)
        for b in range(nb):
            vx, vn, rd, rc = voc_max[b], voc_min[b], rdis_min[b], rch_min[b]
            for i in range(lo, hi):
                p = P[i]
                dis = p > 0
                d = drop[i]
                c = _current(vx if dis else vn, rd if dis else rc, p)
                c = 0.0 if c != c else c
                r = -c * dtq
                r = -d if ((d > 0) and -d < r) else r
                out[i, b] = r + (1e-12 + 1e-9 * abs(r))

@numba.njit(parallel=True, error_model="numpy")
def rise_sk(P, drop, voc_max, voc_min, rdis_min, rch_min, dtq, out):
    nb = voc_max.shape[0]
    z = 1e-12 + 1e-9 * 0.0
    for i in numba.prange(P.shape[0]):
        p = P[i]
        d = drop[i]
        if p == 0.0:
            # no power, no current: the rise is 0, or the forced drop's
            r = -d if d > 0 else 0.0
            v = r + (1e-12 + 1e-9 * abs(r))
            for b in range(nb):
                out[i, b] = v
            continue
        dis = p > 0
        dd = d > 0
        for b in range(nb):
            c = _current(voc_max[b] if dis else voc_min[b], rdis_min[b] if dis else rch_min[b], p)
            c = 0.0 if c != c else c
            r = -c * dtq
            r = -d if (dd and -d < r) else r
            out[i, b] = r + (1e-12 + 1e-9 * abs(r))

pb = problem_for(ValidationConfig(cycle="wltc_3b"), VARIANTS["recommended"], int(sys.argv[1]))
for k in (1000, 400, 1500):
    st = pb.stage(k); aux = st.aux
    P = np.ascontiguousarray(aux[..., 0]).reshape(-1); drop = np.ascontiguousarray(aux[..., 1]).reshape(-1)
    ext = pb._rise_extremes; dtq = float(pb._pack_tab[0, 3])
    outs = [np.empty((P.shape[0], ext[0].shape[0])) for _ in range(4)]
    for f, o in zip((rise_max, rise_bf, rise_bo, rise_sk), outs): f(P, drop, *ext, dtq, o)
    print("equal", all(np.array_equal(outs[0], o) and np.array_equal(np.signbit(outs[0]), np.signbit(o)) for o in outs[1:]))
for rep in range(3):
    res = []
    for f, o in zip((rise_max, rise_bf, rise_bo, rise_sk), outs):
        t = time.perf_counter()
        for k in range(1800): f(P, drop, *ext, dtq, o)
        res.append(time.perf_counter() - t)
    print(" ".join(f"{x:.3f}" for x in res))
