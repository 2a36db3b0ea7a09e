# ruff: noqa  (a measurement script, kept as it was run; see docs/benchmarks.md, speed round 26)
# the samples of prof_jit.py's solve window per thread, by numba function (its address ranges), OpenMP's runtime
# (libgomp) or other shared object
# usage: NUMBA_CACHE_DIR=<new> DDP_KERNEL_DIR=<new> NUMBA_THREADING_LAYER=omp perf record -k mono -F 1999 -o P.data python docs/measure/prof_jit.py recommended 621 wltc_3b P.json
#        perf script -i P.data -F tid,time,ip,dso,sym > P.txt; python docs/measure/r26_perf_threads.py P.txt P.json
import json, collections, re, bisect, sys
meta = json.load(open(sys.argv[2])); t0, t1 = meta['t0'], meta['t1']
ranges = sorted(meta['ranges'], key=lambda r: r[0]); starts = [r[0] for r in ranges]
c = collections.Counter(); tot = collections.Counter()
for line in open(sys.argv[1]):
    p = line.split()
    if len(p) < 3: continue
    tid = int(p[0]); t = float(p[1].rstrip(':'))
    if not (t0 <= t <= t1): continue
    ip = int(p[2], 16); rest = ' '.join(p[3:])
    if 'libgomp' in rest: cat = 'gomp'
    elif 'JIT' in rest or 'perf-' in rest or 'unknown' in rest:
        i = bisect.bisect_right(starts, ip) - 1
        cat = 'jit:' + ranges[i][1][:40] if i >= 0 else 'jit?'
    else:
        m = re.search(r'\(([^)]*)\)', rest); cat = (m.group(1).split('/')[-1] if m else rest)[:40]
    c[(tid, cat)] += 1; tot[tid] += 1
for tid in tot:
    print(tid, tot[tid])
    for (t, cat), n in sorted(c.items(), key=lambda x: -x[1]):
        if t == tid and n > tot[tid] * 0.01: print('   ', cat, n, f"{n/tot[tid]:.1%}")
