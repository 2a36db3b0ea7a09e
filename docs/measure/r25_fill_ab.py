# ruff: noqa  (a measurement script, kept as it was run; see docs/benchmarks.md, speed round 25)
# the table fill of two versions of phev_cosim/dp/pair_kernels.py in ONE process, alternately over every stage chunk of a
# cycle (A: the copy in phev_cosim/dp/_pk_old.py, B: the package's): outputs compared (every field, the signs of zeros
# too), then wall and process seconds per round
# usage: git show <rev>:phev_cosim/dp/pair_kernels.py > phev_cosim/dp/_pk_old.py   (delete it afterwards)
#        NUMBA_THREADING_LAYER=omp python docs/measure/r25_fill_ab.py <variant> <cycle> <rounds>
import sys, time, numpy as np, numba
numba.set_num_threads(2)
from phev_cosim.validation.validate import ValidationConfig, problem_for
from phev_cosim.dp.variants import VARIANTS
import phev_cosim.dp.pair_kernels as NEW
import phev_cosim.dp._pk_old as OLD
fills = {"A": OLD._fill, "B": NEW._fill}
pb = problem_for(ValidationConfig(cycle=sys.argv[2]), VARIANTS[sys.argv[1]], 221)
N = pb.n_steps
def run(tag):
    NEW._fill = fills[tag]
    outs = []
    t = time.perf_counter(); c = time.process_time()
    for c0 in range(0, N, 64):
        outs.append(pb._mechanical_unique(np.arange(c0, min(c0 + 64, N)))[0])
    return (time.perf_counter() - t, time.process_time() - c), outs
ta, oa = run("A"); tb, ob = run("B")
same = all(np.array_equal(x[n], y[n]) and (x[n].dtype != float or np.array_equal(np.signbit(x[n]), np.signbit(y[n]))) for x, y in zip(oa, ob) for n in x)
print("equal", same, flush=True)
T = {"A": [], "B": []}
for r in range(int(sys.argv[3])):
    for tag in ("A", "B") if r % 2 == 0 else ("B", "A"):
        T[tag].append(run(tag)[0])
for i, nm in ((0, "wall"), (1, "cpu")):
    a = [x[i] for x in T["A"]]; b = [x[i] for x in T["B"]]
    print(nm, "A", [round(x, 3) for x in a]); print(nm, "B", [round(x, 3) for x in b])
    print(nm, "B/A medians", np.median(b) / np.median(a), "mins", min(b) / min(a))
