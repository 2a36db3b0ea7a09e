# ruff: noqa  (a measurement script, kept as it was run; see docs/benchmarks.md, speed round 13)
# compile times of the package's own numba functions in a process with an empty numba cache; usage: python docs/measure/pkgc.py recommended|thesis
# compile times of the package's own numba functions in a process with an empty numba cache (as a fresh clone)
import os, sys, tempfile, time
os.environ["NUMBA_CACHE_DIR"] = tempfile.mkdtemp()
import numba; numba.set_num_threads(1)
from phev_cosim.validation.validate import ValidationConfig, problem_for
from phev_cosim.dp.variants import RECOMMENDED, THESIS
from phev_cosim.dp.forward import predict
from ddp import solve
v = {"thesis": THESIS, "recommended": RECOMMENDED}[sys.argv[1]]
t0 = time.perf_counter()
pb = problem_for(ValidationConfig(), v, 41)
s = solve(pb, engine="numba", store_all_c2g=pb.level_set, store_feasible=not pb.level_set)
t1 = time.perf_counter()
predict(pb, s, 0.8)
t2 = time.perf_counter()
print(sys.argv[1], "first solve", round(t1 - t0, 1), "first predict", round(t2 - t1, 1))
rows = []
for name, m in list(sys.modules.items()):
    if not (name.startswith("phev_cosim") or name.startswith("ddp")):
        continue
    for attr, obj in list(vars(m).items()):
        if isinstance(obj, numba.core.registry.CPUDispatcher) and obj.__module__ == name:
            for sig, ov in obj.overloads.items():
                pt = ov.metadata.get("pipeline_times", {}) if ov.metadata else {}
                tot = sum(v_.init + v_.run + v_.finalize for p in pt.values() for v_ in p.values())
                if tot:
                    rows.append((tot, f"{name}.{attr}"))
for t, n in sorted(rows, reverse=True)[:15]:
    print(f"{t:6.2f} {n}")
print("sum", round(sum(t for t, _ in rows), 1))
import phev_cosim.dp.pair_kernels as pk
for d in (pk._fill_one_row, pk._fill, pk._fill_row):
    for sig, ov in d.overloads.items():
        pt = ov.metadata.get("pipeline_times", {}) if ov.metadata else {}
        print(d.__name__ if hasattr(d, "__name__") else d, round(sum(v_.init + v_.run + v_.finalize for p in pt.values() for v_ in p.values()), 2), [str(x)[:40] for x in sig])
