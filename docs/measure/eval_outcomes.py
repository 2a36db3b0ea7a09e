# ruff: noqa  (a measurement script, kept as it was run; see docs/benchmarks.md, speed round 23)
# the level-set kernel's main-loop evaluations by inner node and outcome (undeliverable, level or cost rejected, changed), with the solve's guess and with a perfect one; the cost rejects' gap to the best against the bound's slack, and the exact ties
# usage: NUMBA_THREADING_LAYER=omp python docs/measure/eval_outcomes.py <variant> <cycle> <SOC points>
import sys, time
import numpy as np
import numba
numba.set_num_threads(2)
import ddp.engines.numba_engine as ne
from ddp.engines import numba_kernels
from phev_cosim.validation.validate import ValidationConfig, problem_for
from phev_cosim.dp.variants import VARIANTS
from ddp import solve
var, cyc, n_s = sys.argv[1], sys.argv[2], int(sys.argv[3])
src0 = ne._source
txt = src0(numba_kernels.level_kernel)
old = """                    for i2 in range(a, b):
                        if not ok[i2]:
                            continue"""
assert txt.count(old) == 1
txt = txt.replace(old, """                    for i2 in range(a, b):
                        PH[i1, i2, 5] += 1
                        if not ok[i2]:
                            PH[i1, i2, 0] += 1
                            continue""")
old = """                            if not (bl[i2] > 0.0) and not (jc < bj[i2] or (jc == bj[i2] and u < arg[i2])):
                                continue
                        elif bl[i2] > 0.0 and (lc < bl[i2] or (lc == bl[i2] and u < arg[i2])):
                            jc = c + _blend(J_next, j, t, w1, un2)
                        else:
                            continue
                        bl[i2] = lc"""
assert txt.count(old) == 1, txt.count(old)
i = txt.rfind(old)
txt = txt[:i] + """                            if not (bl[i2] > 0.0) and not (jc < bj[i2] or (jc == bj[i2] and u < arg[i2])):
                                PH[i1, i2, 2] += 1
                                if near:
                                    dh_ = rise[i1, u, i2 // rband]
                                    sh_ = dh_ * inv_dx + 1e-8 + emesh + 1e-9
                                    K_ = int(math.floor(sh_))
                                    tK_ = sh_ - K_
                                    if i2 + K_ >= 0 and i2 + K_ <= n2 - 2:
                                        q_ = row + i2 + K_
                                        bnd_ = c + (_cell_min(J_next[q_], J_next[q_ + 1], tK_, pJ[q_]) - mJ)
                                        sl_ = jc - bnd_
                                        gp_ = jc - bj[i2]
                                        rr_ = gp_ / sl_ if sl_ > 0 else 99.0
                                        b_ = 0 if rr_ < 0.01 else (1 if rr_ < 0.1 else (2 if rr_ < 0.3 else (3 if rr_ < 0.6 else (4 if rr_ <= 1.0 else 5))))
                                        HG[i1, b_] += 1
                                        HG[i1, 6 + (0 if gp_ == 0.0 else 1)] += 1
                                        if gp_ == 0.0:
                                            TI[i1, 0] += c == 0.0
                                            TI[i1, 1] += bj[i2] == 0.0
                                            TI[i1, 2] += cost[i1, arg[i2]] == c
                                            TI[i1, 3] += 1
                                            TI[i1, 4 + min(u, 240) // 40] += 1
                                            TI[i1, 11 + min(arg[i2], 240) // 40] += 1
                                            av = arg[i2]
                                            TI[i1, 18] += aux[i1, u, 0] == aux[i1, av, 0]
                                            TI[i1, 19] += next1[i1, u] == next1[i1, av]
                                            TD[i1, min(max(u - av, -10), 10) + 10] += 1
                                            TD[i1, 21] += x2n[i2] == x2n[i2] and J_next[row + jj[i2]] == J_next[row + jj[i2] + 1]
                                            TD[i1, 22] += tw[i2] == 0.0
                                continue
                        elif bl[i2] > 0.0 and (lc < bl[i2] or (lc == bl[i2] and u < arg[i2])):
                            jc = c + _blend(J_next, j, t, w1, un2)
                        else:
                            PH[i1, i2, 1 if bl[i2] <= 0.0 else 3] += 1
                            continue
                        PH[i1, i2, 4] += 1
                        bl[i2] = lc""" + txt[i + len(old):]
txt = txt.replace("out_evals):", "out_evals, PH, HG, TI, TD):", 1)
ne._source = lambda t: txt if t.__name__ == "level_kernel" else src0(t)
ne._compile.cache_clear()
ne._compile_in_child = lambda k, s: False
pb = problem_for(ValidationConfig(cycle=cyc), VARIANTS[var], n_s)
n2 = len(pb.inner_grid)
PHn = np.zeros((len(pb.outer_grid), n2, 6), np.int64)
PHp = np.zeros_like(PHn)
HGn = np.zeros((len(pb.outer_grid), 8), np.int64); HGp = np.zeros_like(HGn); TIn = np.zeros((len(pb.outer_grid), 20), np.int64); TIp = np.zeros_like(TIn); TDn = np.zeros((len(pb.outer_grid), 23), np.int64); TDp = np.zeros_like(TDn)
_call0 = ne._call
def call(kernel, args):
    _call0(kernel, args + ((PHn, HGn, TIn, TDn) if len(args) == 26 else ()))
    if len(args) == 26:
        scratch = tuple(np.empty_like(a) for a in args[22:26])
        _call0(kernel, args[:20] + (args[24].astype(args[20].dtype), True) + scratch + (PHp, HGp, TIp, TDp))
        assert np.array_equal(scratch[2], args[24])
ne._call = call
solve(pb, engine="numba", store_all_c2g=True)
floor2 = pb.inner_level_floor()
f0 = int(np.argmax(floor2 <= 0)); f1 = n2 - int(np.argmax(floor2[::-1] <= 0))
print("f0, f1", f0, f1)
names = ["undeliverable", "feasible node, level reject", "feasible node, cost reject", "infeasible node, level reject", "changed", "total"]
for tag, PH in (("guess", PHn), ("perfect", PHp)):
    S = PH.sum(0)
    print(tag)
    for reg, sl in (("below", slice(0, f0)), ("inside", slice(f0, f1)), ("above", slice(f1, n2))):
        print(f"  {reg:7s}", "  ".join(f"{nm} {S[sl, k].sum()/1e6:.2f}M" for k, nm in enumerate(names)))
    # inside by distance from the limits
    ins = S[f0:f1]
    m = ins.shape[0]
    for lo_, hi_ in ((0, 10), (10, 30), (30, m - 30), (m - 30, m - 10), (m - 10, m)):
        print(f"   inside nodes {lo_}-{hi_}: ", "  ".join(f"{ins[lo_:hi_, k].sum()/1e6:.2f}" for k in range(6)))

for tag, HG in (("guess", HGn), ("perfect", HGp)):
    h = HG.sum(0)
    print(tag, "cost rejects by gap/slack: <0.01 %d, <0.1 %d, <0.3 %d, <0.6 %d, <=1 %d, other %d; gap zero %d, nonzero %d" % tuple(h))

t = TIp.sum(0)
print("perfect ties: c==0 %d, best==0 %d, same c as arg %d, total %d" % tuple(t[:4]))
print("  u by 40s", t[4:11], " arg by 40s", t[11:18])
print("inputs: case", pb.input_case[25, :12], "torque", pb.input_torque[25, :12])

print("same P as arg %d, same next row %d" % (t[18], t[19]))
d = TDp.sum(0)
print("u - arg from -10..10:", d[:21], " J_next flat in the cell", d[21], " weight 0", d[22])
