# ruff: noqa  (a measurement script, kept as it was run; see docs/benchmarks.md, speed round 31)
# the level16 coder's first call in fresh processes: seconds, and numba's cache hits and misses
# usage: cd <a clone of the code to measure> && python <this script> 4   (the folder run from is imported first)
import json, subprocess, sys
CODE = """
import json, time, numpy as np
t0 = time.perf_counter()
from ddp import steps
f = steps._encode_level16()
t1 = time.perf_counter()
f(np.zeros(32), 4, 8, np.zeros(32, np.uint16), np.ones(4), np.ones(4))
t2 = time.perf_counter()
print(json.dumps({"import_s": round(t1 - t0, 3), "first_call_s": round(t2 - t1, 3),
                  "hits": sum(f.stats.cache_hits.values()), "misses": sum(f.stats.cache_misses.values()),
                  "cache": f.stats.cache_path}))
"""
for _ in range(int(sys.argv[1]) if len(sys.argv) > 1 else 3):
    print(subprocess.run([sys.executable, "-c", CODE], capture_output=True, text=True, check=True).stdout.strip())
