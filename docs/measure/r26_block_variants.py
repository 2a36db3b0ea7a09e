# ruff: noqa  (a measurement script, kept as it was run; see docs/benchmarks.md, speed round 26)
# writes two copies of a given numba_kernels.py whose level-set kernel takes other block widths at 1621 SOC points:
# kB256.py (blocks of 256 nodes above 1000 inner nodes, 128 above 500, else 32) and kB64.py (64 above 1000, else 32);
# and two at 621 points: kB621_128.py (128 above 500, else 32) and kB621_32.py (128 above 1000, else 32); the kernel's
# own rule (_block_shift) gives 128 at 1621 points and 64 at 621
# usage: cp ddp/engines/numba_kernels.py /tmp/kA.py; python docs/measure/r26_block_variants.py /tmp/kA.py <out folder>
#        REC=A KB=<out>/kB256.py NUMBA_THREADING_LAYER=omp python docs/measure/kab.py /tmp/kA.py wltc_3b 1621 4 4
#        REC=A KB=<out>/kB621_128.py NUMBA_THREADING_LAYER=omp python docs/measure/kab.py /tmp/kA.py wltc_3b 621 3 4
import os, sys
s = open(sys.argv[1]).read()
old = """    bsh = 5
    while bsh < 7 and n2 * n2 > 288 * (1 << (2 * bsh)):     # n2 / 12 above 2 ** (bsh + 1/2)
        bsh += 1
    return bsh"""
assert s.count(old) == 1
os.makedirs(sys.argv[2], exist_ok=True)
open(os.path.join(sys.argv[2], "kB256.py"), "w").write(s.replace(old, "    return 8 if n2 > 1000 else (7 if n2 > 500 else 5)"))
open(os.path.join(sys.argv[2], "kB64.py"), "w").write(s.replace(old, "    return 6 if n2 > 1000 else 5"))
open(os.path.join(sys.argv[2], "kB621_128.py"), "w").write(s.replace(old, "    return 7 if n2 > 500 else 5"))
open(os.path.join(sys.argv[2], "kB621_32.py"), "w").write(s.replace(old, "    return 7 if n2 > 1000 else 5"))
