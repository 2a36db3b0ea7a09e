# ruff: noqa  (a measurement script, kept as it was run; see docs/benchmarks.md, speed round 17)
# a solve with two spinning processes at SCHED_IDLE beside it (spin.py), each reporting the work it got done
# usage: python docs/measure/idle.py recommended 221 wltc_3b <seconds the spinners run>
import os, sys, time, subprocess
import numba; numba.set_num_threads(2)
from phev_cosim.validation.validate import ValidationConfig, problem_for
from phev_cosim.dp.variants import VARIANTS
from ddp import solve
v = VARIANTS[sys.argv[1]]; n = int(sys.argv[2]); cyc = sys.argv[3]
pb = problem_for(ValidationConfig(cycle=cyc), v, n)
solve(pb, engine="numba", store_all_c2g=pb.level_set, store_feasible=not pb.level_set)
dur = float(sys.argv[4])
sp = [subprocess.Popen([sys.executable, os.path.join(os.path.dirname(os.path.abspath(__file__)), "spin.py"), str(dur)]) for _ in range(2)]
time.sleep(0.3)
t = time.perf_counter(); s = solve(pb, engine="numba", store_all_c2g=pb.level_set, store_feasible=not pb.level_set); w = time.perf_counter() - t
print(f"{sys.argv[1]} {n} {cyc}: solve {w:.2f} s (stage {s.meta['seconds_stage']:.2f}, kernel {s.meta['seconds_kernel']:.2f})", flush=True)
for p in sp: p.wait()
