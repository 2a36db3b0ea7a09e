# ruff: noqa  (a measurement script, kept as it was run; see docs/benchmarks.md, speed round 17)
# per-function profile of a solve: the address ranges of every numba function compiled in this process (caches
# empty, so that each can be inspected), and the measured solve's window in CLOCK_MONOTONIC, into a JSON file
# (the level-set kernel's parallel loop bodies' machine code goes to P_kernel_<address>.bin, for objdump -b binary)
# usage: NUMBA_CACHE_DIR=<new> DDP_KERNEL_DIR=<new> NUMBA_THREADING_LAYER=omp perf record -k mono -F 1999 -o P.data python docs/measure/prof_jit.py recommended 221 wltc_3b P.json; python docs/measure/perf_attr.py P.data P.json
import os, sys, time, gc, json
from phev_cosim.validation.validate import ValidationConfig, problem_for
from phev_cosim.dp.variants import VARIANTS
from ddp import solve
import ddp.engines.numba_engine as NE
NE._compile_in_child = lambda k, s: False
import numba
numba.set_num_threads(int(os.environ.get("THR", "2")))
v = VARIANTS[sys.argv[1]]; n = int(sys.argv[2]); cyc = sys.argv[3]
pb = problem_for(ValidationConfig(cycle=cyc), v, n)
solve(pb, engine="numba", store_all_c2g=pb.level_set, store_feasible=not pb.level_set)
from numba.core.dispatcher import Dispatcher
ranges = []
for obj in gc.get_objects():
    try:
        ok = type(obj) is not None and isinstance(obj, Dispatcher)
    except ReferenceError:
        ok = False
    if ok:
        for sig, cres in obj.overloads.items():
            lib = cres.library
            try:
                fns = [f.name for f in lib.get_defined_functions()]
            except Exception:
                continue
            for name in fns:
                try:
                    addr = lib.get_pointer_to_function(name)
                except Exception:
                    continue
                if addr:
                    ranges.append((addr, obj.py_func.__qualname__, name[:120]))
                    if 'level_kernel' in obj.py_func.__qualname__ and 'parfor' in name:
                        import ctypes
                        open(os.path.splitext(sys.argv[4])[0] + '_kernel_%x.bin' % addr, 'wb').write(ctypes.string_at(addr, 200000))
ranges = sorted(set(ranges))
t0 = time.clock_gettime(time.CLOCK_MONOTONIC)
s = solve(pb, engine="numba", store_all_c2g=pb.level_set, store_feasible=not pb.level_set)
t1 = time.clock_gettime(time.CLOCK_MONOTONIC)
print(f"evals {s.meta['pairs_evaluated']/1e6:.0f}M solve {t1 - t0:.2f} s kernel {s.meta['seconds_kernel']:.2f} stage {s.meta['seconds_stage']:.2f}", numba.threading_layer())
json.dump({"t0": t0, "t1": t1, "ranges": ranges}, open(sys.argv[4], "w"))
