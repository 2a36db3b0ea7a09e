# ruff: noqa  (a measurement script, kept as it was run; see docs/benchmarks.md, speed round 26)
# per-step kernel seconds and pairs evaluated of full solves (the thesis variant and the recommended DDP, alternately,
# after a warm-up solve each), summed by the cycle's speed band and by whether the vehicle stands still
# usage: NUMBA_THREADING_LAYER=omp python docs/measure/r26_per_step.py <cycle> <SOC points> <rounds> <out.npz>
import time, sys, numpy as np, numba
numba.set_num_threads(2)
from phev_cosim.validation.validate import ValidationConfig, problem_for
from phev_cosim.dp.variants import VARIANTS
import ddp.engines.numba_engine as E
import ddp.solver as S
from ddp.solver import solve
cyc, pts, rounds = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
rec = []
def wrap(name):
    f = getattr(E, name)
    def g(*a, **k):
        t = time.perf_counter(); r = f(*a, **k); rec.append((time.perf_counter() - t, r)); return r
    setattr(E, name, g)
wrap("step_numba_level"); wrap("step_numba")
mk = lambda v: problem_for(ValidationConfig(cycle=cyc), VARIANTS[v], pts)
for v in ("thesis", "recommended"):
    p = mk(v); solve(p, store_all_c2g=p.level_set, store_feasible=True)
res = {}
for r in range(rounds):
    for v in ("thesis", "recommended"):
        p = mk(v); rec.clear()
        sol = solve(p, store_all_c2g=p.level_set, store_feasible=True)
        t = np.array([x[0] for x in rec][::-1]); e = np.array([x[1] for x in rec][::-1], float)
        res.setdefault(v, []).append(t); res.setdefault(v + "_ev", []).append(e)
        print(v, r, f"kernel {t.sum():.3f} meta {sol.meta['seconds_kernel']:.3f}", flush=True)
        del sol
speed = p.cycle.speed[:p.n_steps]
np.savez(sys.argv[4], speed=speed, **{k: np.array(v) for k, v in res.items()})
tt, tr = np.median(res["thesis"], 0), np.median(res["recommended"], 0)
bands = [(-1, 0.01), (0.01, 5), (5, 10), (10, 15), (15, 20), (20, 25), (25, 30), (30, 40), (40, 100)]
print("speed m/s | steps | thesis s | recommended s | ratio | rec share")
for lo, hi in bands:
    m = (speed > lo) & (speed <= hi)
    print(f"{lo:5.2f}-{hi:5.1f} | {m.sum():5d} | {tt[m].sum():.3f} | {tr[m].sum():.3f} | {tr[m].sum()/max(tt[m].sum(),1e-9):.2f} | {tr[m].sum()/tr.sum():.2f}")
print(f"all | {len(speed)} | {tt.sum():.3f} | {tr.sum():.3f} | {tr.sum()/tt.sum():.2f}")
