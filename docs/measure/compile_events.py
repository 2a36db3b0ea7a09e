# ruff: noqa  (a measurement script, kept as it was run; see docs/benchmarks.md, speed round 16)
# which numba functions compile in one process running validate's tasks in-process, and their seconds
# usage (from a fresh clone, so that nothing of the package is cached): PYTHONPATH=<clone> python docs/measure/compile_events.py <cycle file> <new cache folder> thesis|recommended
import sys, time, collections
from numba.core import event
rec = collections.defaultdict(float)
cnt = collections.Counter()
class L(event.Listener):
    def on_start(self, ev): ev._t0 = time.perf_counter(); self.t0 = time.perf_counter()
    def on_end(self, ev):
        d = ev.data
        name = getattr(d.get("dispatcher"), "py_func", None)
        name = f"{name.__module__}.{name.__qualname__}" if name else str(d)
        rec[name] += time.perf_counter() - self.t0; cnt[name] += 1
lst = L(); event.register("numba:compile", lst)
t0 = time.perf_counter()
from phev_cosim.validation.validate import ValidationConfig, run_validation
from phev_cosim.dp.variants import VARIANTS
cfg = ValidationConfig(cycle=sys.argv[1], soc_points=(41,), workers=1, cache_dir=sys.argv[2], h=0.05, h_check="none",
                       variants=tuple(VARIANTS[v] for v in sys.argv[3].split(",")))
run_validation(cfg, progress=False, executor="local", log=lambda m: None)
tot = time.perf_counter() - t0
for k, v in sorted(rec.items(), key=lambda kv: -kv[1])[:40]:
    print(f"{v:7.2f} s {cnt[k]:3d}x {k}")
print(f"compile events total (nested counted twice) {sum(rec.values()):.1f}; whole run {tot:.1f} s")
