# ruff: noqa  (a measurement script, kept as it was run; see docs/benchmarks.md, speed round 17)
# a busy loop at SCHED_IDLE for <seconds>; prints blocks of 10,000 iterations per second (run by idle.py)
# usage: python docs/measure/spin.py <seconds>
import time, sys, os
os.sched_setscheduler(0, os.SCHED_IDLE, os.sched_param(0))
dur = float(sys.argv[1]); t0 = time.perf_counter(); n = 0
while time.perf_counter() - t0 < dur:
    for _ in range(10000): pass
    n += 1
print(f"spin {n/dur:.0f} blocks/s over {dur} s", flush=True)
