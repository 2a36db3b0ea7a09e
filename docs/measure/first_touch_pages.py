# ruff: noqa  (a measurement script, kept as it was run; see docs/benchmarks.md, speed round 21)
# the first write of a fresh array in a fresh process, by how it is allocated: np = numpy's allocator (2 MB pages advised),
# np0 = numpy with its huge-page advice off (4 KB pages), mm = a private anonymous mmap (4 KB pages), pop = the same with
# MAP_POPULATE and no touch loop, popw = MADV_POPULATE_WRITE and no touch loop; then the whole array written once more
# usage: [NUMBA_NUM_THREADS=1] python docs/measure/first_touch_pages.py np|np0|mm|pop|popw <MB>   (in fresh processes, `sleep 8` between)
import numpy as np, time, sys, mmap
from numpy._core.multiarray import _set_madvise_hugepage
from ddp.steps import _touch_pages
touch = _touch_pages()
b = np.empty(8192, np.uint8); touch(b, 4096)   # compile/load
mode = sys.argv[1]; nb = int(float(sys.argv[2]) * 2**20)
t0 = time.perf_counter()
if mode == "np":
    a = np.empty(nb, np.uint8)
elif mode == "np0":
    _set_madvise_hugepage(False); a = np.empty(nb, np.uint8)
elif mode == "pop":
    m = mmap.mmap(-1, nb, flags=mmap.MAP_PRIVATE | mmap.MAP_ANONYMOUS | mmap.MAP_POPULATE); m.madvise(mmap.MADV_NOHUGEPAGE); a = np.frombuffer(m, np.uint8)
elif mode == "popw":
    m = mmap.mmap(-1, nb, flags=mmap.MAP_PRIVATE | mmap.MAP_ANONYMOUS); m.madvise(mmap.MADV_NOHUGEPAGE); m.madvise(23); a = np.frombuffer(m, np.uint8)
else:
    m = mmap.mmap(-1, nb, flags=mmap.MAP_PRIVATE | mmap.MAP_ANONYMOUS); a = np.frombuffer(m, np.uint8)
if mode not in ('pop', 'popw'): touch(a, 4096)
t1 = time.perf_counter()
a[:] = 1
t2 = time.perf_counter()
print(f"{mode} {sys.argv[2]} MB: touch {t1-t0:.4f}s  write {t2-t1:.4f}s")
