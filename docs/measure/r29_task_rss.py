# ruff: noqa
# Usage: NUMBA_THREADING_LAYER=omp python docs/measure/r29_task_rss.py rec|thesis N_SOC CACHE_DIR
# The RSS of one default-validate task (solve from an empty cache, save, predictions, replays), by phase, in one process
import sys, time, threading, resource
import numba
numba.set_num_threads(1)
import ddp, ddp.solution
from phev_cosim.validation import validate as V
from phev_cosim.dp.variants import RECOMMENDED, THESIS
import phev_cosim.dp.forward as F, phev_cosim.validation.replay as R
variant = RECOMMENDED if sys.argv[1] == "rec" else THESIS
n = int(sys.argv[2])
def rss():
    return int(open("/proc/self/statm").read().split()[1]) * 4096 // 2**20
marks = []
samples = []
stop = False
def sampler():
    while not stop:
        samples.append((time.perf_counter(), rss()))
        time.sleep(0.01)
th = threading.Thread(target=sampler, daemon=True); th.start()
def wrap(mod, name):
    f = getattr(mod, name)
    def g(*a, **k):
        marks.append((time.perf_counter(), name + " start", rss()))
        r = f(*a, **k)
        marks.append((time.perf_counter(), name + " end", rss()))
        return r
    setattr(mod, name, g)
wrap(ddp, "solve")
S = ddp.Solution
orig_save = S.save
def save(self, *a, **k):
    marks.append((time.perf_counter(), "save start", rss())); r = orig_save(self, *a, **k)
    marks.append((time.perf_counter(), "save end", rss())); return r
S.save = save
wrap(F, "predict"); wrap(R, "replay")
import phev_cosim.validation.validate as VV
cfg = V.ValidationConfig(cache_dir=sys.argv[3])
params = V.load_vehicle(cfg)
fmu = V.fmu_for(params, cfg.cache_dir, log=lambda *a: None)
t0 = time.perf_counter()
marks.append((t0, "task start", rss()))
V._mesh_task((cfg, variant, n, str(fmu)))
marks.append((time.perf_counter(), "task end", rss()))
stop = True; th.join()
peak = max(samples, key=lambda s: s[1])
for t, m, r in marks:
    mx = max([s[1] for s in samples if s[0] <= t] or [0])
    print(f"{t - t0:7.2f} s  {m:14s} rss {r:5d} MiB  (max so far {mx})")
print("peak", peak[1], "MiB at", round(peak[0] - t0, 2), "s; ru_maxrss", resource.getrusage(resource.RUSAGE_SELF).ru_maxrss // 1024, "MiB")
last = -1
for t, r in samples:
    if int((t - t0) * 2) != last:
        last = int((t - t0) * 2); print(round(t - t0, 2), r, end="; ")
