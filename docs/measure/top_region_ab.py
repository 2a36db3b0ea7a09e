# ruff: noqa  (a measurement script, kept as it was run; see docs/benchmarks.md, speed round 23)
# A: the package's level-set kernel; B: the same with one exact test per input that closes the region above the upper SOC limit (the bound of top_region_est.py; the next SOC's lower bound computed here per recorded step); same process, alternately, outputs compared
# usage: NUMBA_THREADING_LAYER=omp python docs/measure/top_region_ab.py <variant> <cycle> <SOC points> <every k-th step> <rounds>
import sys, time, os
import numpy as np
import numba
numba.set_num_threads(2)
import ddp.engines.numba_engine as ne
from ddp.engines import numba_kernels
from phev_cosim.validation.validate import ValidationConfig, problem_for
from phev_cosim.dp.variants import VARIANTS
from phev_cosim.model.battery import pack_current
from ddp import solve
var, cyc, n_s, every, rounds = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4]), int(sys.argv[5])
pb = problem_for(ValidationConfig(cycle=cyc), VARIANTS[var], n_s)
kA = ne.make_level_kernel(pb.inner_numba_level)
src0 = ne._source
txt = src0(numba_kernels.level_kernel)
def rep(old, new, count=1):
    global txt
    assert txt.count(old) == count, (old, txt.count(old))
    txt = txt.replace(old, new)
rep("out_evals):", "out_evals, fall, high2):")
rep("    # how far a node's position on the mesh can exceed its index", """    SLn = np.empty(L_next.shape[0] if local else 1)
    marL = np.empty(n1n)
    for r in numba.prange(n1n):
        al = 0.0
        m = np.inf
        for k in range(np.uint64(n2)):
            i = np.uint64(r * n2 + n2 - 1) - k
            lv = L_next[i]
            m = min(m, lv)
            if lv < np.inf:
                al = max(al, abs(lv))
            if local:
                SLn[i] = m
        marL[r] = 1e-13 * (al + 1.0)
    emesh_lo = 0.0
    for i in range(n2):
        emesh_lo = max(emesh_lo, i - (x2vals[i] - x0) * inv_dx)
    # how far a node's position on the mesh can exceed its index""")
rep("            mJ = marJ[r1]\n", """            mJ = marJ[r1]
            top_closed = False
            if near and f1 < n2:
                fl = fall[i1, u]
                shf = fl * inv_dx - 1e-8 - emesh_lo - 1e-9
                Kf = int(math.floor(shf))
                tf = shf - Kf
                mL = marL[r1]
                allc = True
                for it in range(f1, n2):
                    pos = it + Kf
                    jt = min(max(pos, 0), n2 - 2)
                    tt = 0.0 if pos < 0 else (1.0 if pos > n2 - 2 else tf)
                    qa = np.uint64(row + jt)
                    a_ = L_next[qa]
                    b_ = L_next[qa + one]
                    v = a_ + tt * (b_ - a_)
                    v = v if v == v else min(a_, b_)
                    lbt = max(min(v, SLn[qa + one]) - mL, (x2vals[it] + fl - high2) - 1e-12)
                    allc = allc & (lbt > bl[it])
                top_closed = allc
""")
rep("""                        end = min(bhi, ib)
""", """                        end = min(bhi, ib)
                        if top_closed and i >= f1:
                            i = end
                            continue
""")
rep("""                for i in range(np.uint64(ib), np.uint64(b0)):
                    nrow += _mask(i, ll, lj, rowf, u, b_hi, bl, bj, arg, floor2, lvb, x2vals, om)
                if b0 > ib:
                    ncr = _push_run(cr_a, cr_b, ncr, np.uint64(ib), np.uint64(b0))""", """                te = max(ib, min(b0, f1)) if top_closed else b0
                for i in range(np.uint64(ib), np.uint64(te)):
                    nrow += _mask(i, ll, lj, rowf, u, b_hi, bl, bj, arg, floor2, lvb, x2vals, om)
                if te > ib:
                    ncr = _push_run(cr_a, cr_b, ncr, np.uint64(ib), np.uint64(te))""")
if os.environ.get("DUMP"):
    open(os.environ["DUMP"], "w").write(txt)
ne._source = lambda t: txt if t.__name__ == "level_kernel" else src0(t)
ne._compile.cache_clear()
ne._compile_in_child = lambda k, s: False
kB = ne.make_level_kernel(pb.inner_numba_level)
ne._source = src0
ne._compile.cache_clear()
rec = []; step = [0]; _call0 = ne._call
def call(kernel, args):
    _call0(kernel, args)
    if len(args) == 26:
        if step[0] % every == 0:
            rec.append(tuple(np.array(a) if isinstance(a, np.ndarray) else a for a in args))
        step[0] += 1
ne._call = call
solve(pb, engine="numba", store_all_c2g=True)
ne._call = _call0
tab = pb._pack_tab
n2 = tab.shape[0]
floor2 = pb.inner_level_floor()
f1 = n2 - int(np.argmax(floor2[::-1] <= 0))
top = np.arange(f1, n2)
vmax, vmin, rmax_d, rmax_c = tab[top, 0].max(), tab[top, 0].min(), tab[top, 1].max(), tab[top, 2].max()
dtq = tab[0, 3]; hi = float(tab[0, 5])
falls = []
for r in rec:
    aux = r[6]; P = aux[..., 0]; drop = aux[..., 1]; dis = P > 0
    with np.errstate(invalid="ignore"):
        I = pack_current(np.where(dis, vmin, vmax), np.where(dis, rmax_d, rmax_c), P)
    I = np.where(np.isnan(I), 2 * P / vmin, I)
    fall = -I * dtq
    fall = np.where(drop > 0, np.minimum(fall, -drop), fall)
    falls.append(np.ascontiguousarray(fall - (1e-12 + 1e-9 * np.abs(fall))))
print(len(rec), "steps of", step[0], flush=True)
outs = {t: [tuple(np.empty_like(a) for a in r[22:26]) for r in rec] for t in "AB"}
def run(t, i):
    r = rec[i]
    if t == "A":
        kA(*(r[:22] + outs["A"][i]))
    else:
        kB(*(r[:22] + outs["B"][i] + (falls[i], hi)))
run("A", 0); run("B", 0)
for rnd in range(rounds):
    per = {"A": 0.0, "B": 0.0}
    for i in range(len(rec)):
        for t in (("A", "B") if (i + rnd) % 2 == 0 else ("B", "A")):
            t0 = time.perf_counter(); run(t, i); per[t] += time.perf_counter() - t0
    same = all(all(np.array_equal(a, b) for a, b in zip(outs["A"][i][:3], outs["B"][i][:3])) for i in range(len(rec)))
    ev = [sum(int(o[3].sum()) for o in outs[t]) for t in "AB"]
    print(f"round {rnd}: A {per['A']:.3f} B {per['B']:.3f} B/A {per['B']/per['A']:.3f} equal {same} evals {ev[0]/1e6:.1f}M {ev[1]/1e6:.1f}M", flush=True)
