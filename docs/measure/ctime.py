# ruff: noqa  (a measurement script, kept as it was run; see docs/benchmarks.md, speed round 13)
# compile time of the level-set kernel in one process, by numba pass (pipeline_times); usage: python docs/measure/ctime.py
# compile time of the level-set kernel in-process, by numba pass
import os, sys, tempfile, time
os.environ["DDP_KERNEL_DIR"] = tempfile.mkdtemp()
import numba; numba.set_num_threads(1)
import ddp.engines.numba_engine as ne
ne._compile_in_child = lambda k, s: False      # compile here
from phev_cosim.validation.validate import ValidationConfig, problem_for
from phev_cosim.dp.variants import RECOMMENDED
from ddp import solve
pb = problem_for(ValidationConfig(), RECOMMENDED, 41)
t0 = time.perf_counter()
solve(pb, engine="numba", store_all_c2g=True)
print("first solve", round(time.perf_counter() - t0, 1))
import importlib
for name, m in list(sys.modules.items()):
    if name.startswith("_ddp_kernel_level"):
        for fn in ["level_kernel"] + list(ne.numba_kernels.PARTS["level_kernel"]):
            k = getattr(m, fn)
            for sig, ov in k.overloads.items():
                pt = ov.metadata.get("pipeline_times", {})
                for pipe, passes in pt.items():
                    tot = sum(v.init + v.run + v.finalize for v in passes.values())
                    top = sorted(((v.init + v.run + v.finalize, k2) for k2, v in passes.items()), reverse=True)[:8]
                    print(fn, pipe, round(tot, 2), [(n.split('_', 1)[-1], round(t, 2)) for t, n in top])
