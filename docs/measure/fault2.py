# ruff: noqa  (a measurement script, kept as it was run; see docs/benchmarks.md, speed round 19)
# first-write cost of a fresh 1 GB array after the machine's free memory has settled, by how it is touched
# usage: python docs/measure/fault2.py plain|populate|populate2|touch1 <MB>   (with `sleep 8` between runs)
import sys, time, ctypes, threading
import numpy as np
mode, mb = sys.argv[1], int(sys.argv[2])
n = mb << 20
libc = ctypes.CDLL("libc.so.6", use_errno=True)
def madv(addr, ln, advice):
    return libc.madvise(ctypes.c_void_p(addr), ctypes.c_size_t(ln), advice)
a = np.empty(n, np.uint8)
addr = a.ctypes.data; start = (addr + 4095) & ~4095; end = (addr + n) & ~4095
t0 = time.perf_counter()
if mode == "populate":
    r = madv(start, end - start, 23)
elif mode == "populate2":
    mid = start + (((end - start) // 2) & ~((2 << 20) - 1))
    th = [threading.Thread(target=madv, args=(s, e - s, 23)) for s, e in ((start, mid), (mid, end))]
    [t.start() for t in th]; [t.join() for t in th]
elif mode == "touch1":
    a[::4096] = 0
t1 = time.perf_counter()
rows = a.reshape(-1, 1 << 16); v = np.ones(1 << 16, np.uint8)
for k in range(rows.shape[0]):
    rows[k] = v
t2 = time.perf_counter()
print(f"{mode} {mb} MB: prefault {1e3*(t1-t0):.0f} ms, rows written {1e3*(t2-t1):.0f} ms, total {1e3*(t2-t0):.0f} ms")
