# ruff: noqa  (a measurement script, kept as it was run; see docs/benchmarks.md, speed round 25)
# first touch of a solve's per-step stores at 1621 SOC points on WLTC 3b (1801 x 81050): fresh_array for float32 J,
# 16-bit levels and 8-bit policies, then a float32-sized anonymous mapping with MAP_POPULATE, and one whose pages are
# written from one thread; three rounds
# usage: python docs/measure/r25_touch.py
import mmap, time, numpy as np
from ddp.steps import fresh_array
n = 1801 * 81050 * 4
fresh_array((10, 1000000), np.float32)
for rep in range(3):
    t = time.perf_counter(); a = fresh_array((1801, 81050), np.float32); t1 = time.perf_counter()
    b = fresh_array((1801, 81050), np.uint16); t2 = time.perf_counter(); c = fresh_array((1800, 81050), np.uint8)
    t3 = time.perf_counter()
    buf = mmap.mmap(-1, n, flags=mmap.MAP_PRIVATE | mmap.MAP_ANONYMOUS | mmap.MAP_POPULATE); t4 = time.perf_counter()
    buf2 = mmap.mmap(-1, n, flags=mmap.MAP_PRIVATE | mmap.MAP_ANONYMOUS); buf2.madvise(mmap.MADV_NOHUGEPAGE)
    t5 = time.perf_counter(); d = np.ndarray((n,), np.uint8, buffer=buf2); d[::4096] = 0; t6 = time.perf_counter()
    print(f"fresh f32 {t1-t:.3f} u16 {t2-t1:.3f} u8 {t3-t2:.3f}  populate {t4-t3:.3f}  one-thread touch {t6-t5:.3f}")
    del a, b, c, d; buf.close(); buf2.close()
