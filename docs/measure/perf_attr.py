# ruff: noqa  (a measurement script, kept as it was run; see docs/benchmarks.md, speed round 17)
# the samples of prof_jit.py's solve window by shared object and by numba function (address ranges of prof_jit.py),
# then the hottest function by 256-byte blocks of its machine code; usage: python docs/measure/perf_attr.py P.data P.json
import json, sys, bisect, collections, subprocess
meta = json.load(open(sys.argv[2]))
starts = [r[0] for r in meta["ranges"]]
out = subprocess.run(["perf", "script", "-i", sys.argv[1], "-F", "time,ip,dso,sym"], capture_output=True, text=True).stdout
c = collections.Counter(); tot = 0
for line in out.splitlines():
    p = line.split()
    if len(p) < 3: continue
    t = float(p[0].rstrip(":"))
    if not (meta["t0"] <= t <= meta["t1"]): continue
    tot += 1
    ip = int(p[1], 16)
    dso = line.split("(")[-1].rstrip(")")
    if "JIT" in dso or "perf-" in dso or dso.startswith("[unknown"):
        i = bisect.bisect_right(starts, ip) - 1
        key = f"JIT {meta['ranges'][i][1]} :: {meta['ranges'][i][2][:70]}" if i >= 0 and ip - starts[i] < 400000 else "JIT ?"
    else:
        key = dso.split("/")[-1]
    c[key] += 1
print("samples in the solve:", tot)
for k, v in c.most_common(30):
    print(f"{100 * v / tot:6.2f}%  {k}")

# the hottest numba function by 256-byte blocks of its machine code
fn = collections.Counter(); offs = collections.defaultdict(collections.Counter)
for line in out.splitlines():
    p = line.split()
    if len(p) < 3: continue
    t = float(p[0].rstrip(":"))
    if not (meta["t0"] <= t <= meta["t1"]): continue
    ip = int(p[1], 16)
    i = bisect.bisect_right(starts, ip) - 1
    if i >= 0 and ip - starts[i] < 400000:
        fn[i] += 1; offs[i][(ip - starts[i]) // 256 * 256] += 1
i, n = fn.most_common(1)[0]
print(f"hottest: start {meta['ranges'][i][0]:x} {meta['ranges'][i][1]}, {n} samples; blocks over 1% of them:")
for o, v in sorted(offs[i].items()):
    if v > n / 100: print(f"  +{o:5x}: {100 * v / n:5.1f}%")
