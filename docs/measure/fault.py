# ruff: noqa  (a measurement script, kept as it was run; see docs/benchmarks.md, speed round 19)
# first-write cost of a fresh store-sized array, by how it is touched
# usage: python docs/measure/fault.py plain|nohuge|populate|threads|mmap|mmap_threads <MB>   (run several in a row, with `sleep 8` between, in fresh processes)
import sys, time, ctypes, mmap
import numpy as np
mode, mb = sys.argv[1], int(sys.argv[2])
n = mb << 20
libc = ctypes.CDLL("libc.so.6", use_errno=True)
def madv(a, advice):
    addr = a.ctypes.data; start = addr & ~4095; ln = (addr + a.nbytes - start + 4095) & ~4095
    r = libc.madvise(ctypes.c_void_p(start), ctypes.c_size_t(ln), advice)
    return r, ctypes.get_errno()
if mode == "nohuge":
    np._core.multiarray._set_madvise_hugepage(False)
t0 = time.perf_counter()
if mode.startswith("mmap"):
    mm = mmap.mmap(-1, n)
    mm.madvise(mmap.MADV_NOHUGEPAGE)
    a = np.frombuffer(mm, np.uint8)
else:
    a = np.empty(n, np.uint8)
t1 = time.perf_counter()
if mode == "populate":
    print("populate", madv(a, 23))   # MADV_POPULATE_WRITE
t2 = time.perf_counter()
rows = a.reshape(-1, 1 << 16)  # 64 KB rows, as step rows are written
v = np.ones(1 << 16, np.uint8)
if mode in ("threads", "mmap_threads"):
    import numba
    @numba.njit(parallel=True)
    def touch(x):
        for i in numba.prange(x.shape[0] // 4096):
            x[i * 4096] = 0
    touch(np.empty(8192, np.uint8))
    t2 = time.perf_counter(); touch(a)
t3 = time.perf_counter()
for k in range(rows.shape[0]):
    rows[k] = v
t4 = time.perf_counter()
ah = [l for l in open("/proc/self/smaps_rollup") if "AnonHuge" in l]
print(f"{mode} {mb} MB: alloc {1e3*(t1-t0):.1f} ms, populate/touch {1e3*(t3-t2):.1f} ms, rows written {1e3*(t4-t3):.1f} ms, {ah[0].split()[1] if ah else '?'} kB huge")
