# ruff: noqa  (a measurement script, kept as it was run; see docs/benchmarks.md, speed round 13)
# one validate task in phases: problem, solve_cached (solve and save), the solve itself, fsync; usage: python docs/measure/task.py recommended|thesis <SOC points>...
import time, sys, tempfile
import numba; numba.set_num_threads(1)
from phev_cosim.validation.validate import ValidationConfig, problem_for
from phev_cosim.validation.validate import solve_cached
from phev_cosim.dp.variants import RECOMMENDED, THESIS
import ddp.solution as dsol
_fs = dsol._fsync
acc = {"fsync": 0.0}
def fs(p):
    t = time.perf_counter(); _fs(p); acc["fsync"] += time.perf_counter() - t
dsol._fsync = fs
v = {"thesis": THESIS, "recommended": RECOMMENDED}[sys.argv[1]]
cfg = ValidationConfig(cache_dir=tempfile.mkdtemp(dir="build"))
for n in map(int, sys.argv[2:]):
    t0 = time.perf_counter(); prob = problem_for(cfg, v, n); t1 = time.perf_counter()
    sol, cached = solve_cached(prob, cfg.cache_dir, cfg.engine, log=print, progress=False)
    t2 = time.perf_counter()
    print(n, "problem", round(t1 - t0, 2), "solve_cached", round(t2 - t1, 2), "seconds_total", round(sol.meta["seconds_total"], 2), "fsync", round(acc["fsync"], 2))
    acc["fsync"] = 0
