# ruff: noqa  (a measurement script, kept as it was run; see docs/benchmarks.md, speed round 14)
# writing 60 MB of float32 rows (UDDS, 1370 steps x 11,050 states) into fresh memory, then again
# usage: python docs/measure/touch.py
import numpy as np, time
def rss():
    return {l.split(':')[0]: l.split(':')[1].strip() for l in open('/proc/self/smaps_rollup') if l.startswith(('AnonHugePages', 'Rss'))}
a = np.empty((1370, 11050), np.float32)
t = time.perf_counter()
for k in range(1370): a[k] = 1.0
print('fill rows', time.perf_counter() - t, rss())
b = np.empty((1370, 11050), np.float32)
t = time.perf_counter(); b[:] = 1.0; print('fill whole', time.perf_counter() - t)
t = time.perf_counter()
for k in range(1370): b[k] = 2.0
print('refill rows', time.perf_counter() - t)
