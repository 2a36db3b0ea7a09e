# ruff: noqa  (a measurement script, kept as it was run; see docs/benchmarks.md, speed round 13)
# deflate speed and ratio of a saved solution's members: zlib, zlib-ng, ISA-L (pip install isal zlib-ng); usage: python docs/measure/zbench.py <solution .npz>
import zipfile, time, zlib, sys
from isal import isal_zlib
from zlib_ng import zlib_ng
z = zipfile.ZipFile(sys.argv[1])  # as run: the recommended DDP on UDDS at 1621 points
for name in ("c2g.npy", "level.npy", "policy.npy"):
    data = z.read(name)
    for lib, mod, levels in (("zlib", zlib, (1,)), ("zlib-ng", zlib_ng, (1,)), ("isal", isal_zlib, (0, 1))):
        for lv in levels:
            t = time.perf_counter()
            c = mod.compressobj(lv, mod.DEFLATED, -15)
            out = c.compress(data) + c.flush()
            dt = time.perf_counter() - t
            # readable by stdlib zlib
            assert zlib.decompress(out, -15) == data
            print(f"{name:11s} {lib:8s} level {lv}: {dt:5.2f} s  ratio {len(data)/len(out):5.2f}")
    t = time.perf_counter(); zlib.crc32(data); print("  crc32", round(time.perf_counter()-t, 3))
