# ruff: noqa  (a measurement script, kept as it was run; see docs/benchmarks.md, speed round 23)
# how many inputs one exact test per input would close the region above the upper SOC limit for (a lower bound of the next SOC, the next row's suffix minimum of the level there, and the excess over the limit), on the final best levels
# usage: NUMBA_THREADING_LAYER=omp python docs/measure/top_region_est.py <variant> <cycle> <SOC points> <every k-th step>
import sys
import numpy as np
import numba
numba.set_num_threads(2)
import ddp.engines.numba_engine as ne
from phev_cosim.validation.validate import ValidationConfig, problem_for
from phev_cosim.dp.variants import VARIANTS
from phev_cosim.model.battery import pack_current
from ddp import solve
var, cyc, n_s, every = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4])
pb = problem_for(ValidationConfig(cycle=cyc), VARIANTS[var], n_s)
rec = []; step = [0]; _call0 = ne._call
def call(kernel, args):
    _call0(kernel, args)
    if len(args) == 26:
        if step[0] % every == 0:
            rec.append(tuple(np.array(a) if isinstance(a, np.ndarray) else a for a in args))
        step[0] += 1
ne._call = call
solve(pb, engine="numba", store_all_c2g=True)
tab = pb._pack_tab
n2 = tab.shape[0]
floor2 = pb.inner_level_floor()
f0 = int(np.argmax(floor2 <= 0)); f1 = n2 - int(np.argmax(floor2[::-1] <= 0))
top = np.arange(f1, n2)
vmax, vmin, rmax_d, rmax_c = tab[top, 0].max(), tab[top, 0].min(), tab[top, 1].max(), tab[top, 2].max()
dtq = tab[0, 3]
x2 = pb.inner_grid.values; x0 = x2[0]; dx = pb.inner_grid.dx
emesh_lo = max(0.0, np.max(np.arange(n2) - (x2 - x0) / dx))
n_in = n_close = n_open_now = 0
import collections; st = collections.Counter()
for r in rec:
    cost, feas, valid, next1, w1, g1, aux = r[:7]
    L_next = r[15]; bl = r[23]; arg = r[24]
    n1 = cost.shape[0]
    Ln = L_next.reshape(-1, n2)
    SL = np.minimum.accumulate(Ln[:, ::-1], axis=1)[:, ::-1]
    mar = 1e-13 * (np.max(np.abs(np.where(np.isfinite(Ln), Ln, 0)), axis=1) + 1.0)
    BL = bl.reshape(n1, n2)[:, f1:]
    AR = arg.reshape(n1, n2)[:, f1:]
    for i1 in range(n1):
        us = np.flatnonzero(feas[i1] & valid[i1] & (w1[i1] == 0))
        if len(us) == 0: continue
        P = aux[i1, us, 0]; drop = aux[i1, us, 1]
        dis = P > 0
        with np.errstate(invalid="ignore"):
            I = pack_current(np.where(dis, vmin, vmax), np.where(dis, rmax_d, rmax_c), P)
        I = np.where(np.isnan(I), 2 * P / vmin, I)
        fall = -I * dtq
        fall = np.where(drop > 0, np.minimum(fall, -drop), fall)
        fall = fall - (1e-12 + 1e-9 * np.abs(fall))
        sh = fall / dx - 1e-8 - emesh_lo - 1e-9
        K = np.floor(sh).astype(int); tf = sh - K
        pos = top[None, :] + K[:, None]
        j = np.clip(pos, 0, n2 - 2)
        t = np.where(pos < 0, 0.0, np.where(pos > n2 - 2, 1.0, tf[:, None]))
        rr = next1[i1, us][:, None]
        a_, b_ = Ln[rr, j], Ln[rr, j + 1]
        with np.errstate(invalid="ignore"):
            v = a_ + t * (b_ - a_)
        v = np.where(np.isnan(v), np.minimum(a_, b_), v)
        lb = np.minimum(v, SL[rr, j + 1]) - mar[next1[i1, us]][:, None]
        hi_ = tab[0, 5]
        lbA = lb
        lbB = (x2[top][None, :] + fall[:, None] - hi_) - 1e-12
        lb = np.maximum(lbA, lbB)
        st["closed by B alone"] += np.all(lbB > BL[i1][None, :], axis=1).sum()
        st["closed by B alone, open by tie"] += (np.all(lbB > BL[i1][None, :], axis=1) & ~np.all((BL[i1][None, :] <= floor2[f1:][None, :]) & (us[:, None] > AR[i1][None, :]), axis=1)).sum()
        st["closed by A+B, open by tie"] += (np.all(lb > BL[i1][None, :], axis=1) & ~np.all((BL[i1][None, :] <= floor2[f1:][None, :]) & (us[:, None] > AR[i1][None, :]), axis=1)).sum()
        closed = np.all(lb > BL[i1][None, :], axis=1)
        # the mask's floor-tie test alone (final best): every top node at its floor with arg < u
        tie = np.all((BL[i1][None, :] <= floor2[f1:][None, :]) & (us[:, None] > AR[i1][None, :]), axis=1)
        n_in += len(us); n_close += closed.sum(); n_open_now += (~tie).sum()
        ob = (~closed) & (~tie)
        st["both"] += ob.sum()
        st["charging"] += (ob & (fall > 0)).sum()
        st["u<maxarg"] += (ob & (us < AR[i1].max())).sum()
        st["u<minarg"] += (ob & (us < AR[i1].min())).sum()
        st["all top at floor"] += (ob & np.all(BL[i1] <= floor2[f1:])).sum()
        st["nodes open (bound<=bl) per ob input"] += ((lb <= BL[i1][None, :]) & ob[:, None]).sum()
        st["nodes open & not tie"] += ((lb <= BL[i1][None, :]) & ~((BL[i1][None, :] <= floor2[f1:][None, :]) & (us[:, None] > AR[i1][None, :])) & ob[:, None]).sum()
        n_both = 0
print(f"inputs {n_in}: top left open by the floor-tie test now {n_open_now/n_in:.1%}; closed by the new test {n_close/n_in:.1%}; open by both {np.nan}")

for k, v in st.items(): print(k, v, f'{v/max(st["both"],1):.3f}')
