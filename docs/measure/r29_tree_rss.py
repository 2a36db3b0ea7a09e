# ruff: noqa
# Usage: python docs/measure/r29_tree_rss.py COMMAND...  (e.g. python -m phev_cosim validate --no-progress)
# Samples the RSS of a command and its child processes every 50 ms; prints each process's peak
import subprocess, sys, time, psutil, json
cmd = sys.argv[1:]
p = subprocess.Popen(cmd)
root = psutil.Process(p.pid)
peaks = {}
series = []
t0 = time.time()
while p.poll() is None:
    try:
        procs = [root] + root.children(recursive=True)
    except psutil.NoSuchProcess:
        break
    snap = {}
    for q in procs:
        try:
            rss = q.memory_info().rss
            snap[q.pid] = rss
            if rss > peaks.get(q.pid, (0, ""))[0]:
                peaks[q.pid] = (rss, " ".join(q.cmdline())[:80], round(time.time() - t0, 1))
        except psutil.Error:
            pass
    series.append((round(time.time() - t0, 2), snap))
    time.sleep(0.05)
for pid, (rss, c, t) in sorted(peaks.items(), key=lambda x: -x[1][0])[:8]:
    print(pid, rss // 1024, "kB at", t, "s", c)
json.dump(series, open("rss_series.json", "w"))
