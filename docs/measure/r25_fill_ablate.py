# ruff: noqa  (a measurement script, kept as it was run; see docs/benchmarks.md, speed round 25)
# the table fill over every stage chunk of a cycle with the pair model's switches changed (NOT exact: only where the
# fill's time goes): nearest look-ups, no trace miss (so no bisection), no blanking; five rounds in one process
# usage: NUMBA_THREADING_LAYER=omp python docs/measure/r25_fill_ablate.py <cycle>
import sys, time, numpy as np, numba, dataclasses
numba.set_num_threads(2)
from phev_cosim.validation.validate import ValidationConfig, problem_for
from phev_cosim.dp.variants import VARIANTS
import phev_cosim.dp.pair_kernels as PK
import phev_cosim.model.pair as pr
pb = problem_for(ValidationConfig(cycle=sys.argv[1]), VARIANTS["recommended"], 221)
N = pb.n_steps
m0 = pb._compiled_model
def variant(**kw):
    f = m0.flags.copy(); p = m0.par.copy()
    for k, v in kw.items():
        if k.startswith("_F_"): f[getattr(pr, k)] = v
        else: p[getattr(pr, k)] = v
    return pr.PairModel(p, f, m0.tab)
models = {"base": m0, "nearest": variant(_F_LOOKUP=0), "notrace": variant(_F_TRACE=0), "noblank": variant(_F_BLANK=0)}
def run(m):
    pb.__dict__["_compiled_model"] = m
    t = time.perf_counter()
    for c0 in range(0, N, 64):
        pb._mechanical_unique(np.arange(c0, min(c0 + 64, N)))
    return time.perf_counter() - t
for m in models.values(): run(m)
T = {k: [] for k in models}
for r in range(5):
    for k, m in models.items():
        T[k].append(run(m))
for k in T: print(k, [round(x, 3) for x in T[k]], "median/base", round(np.median(np.array(T[k]) / np.array(T["base"])), 3))
