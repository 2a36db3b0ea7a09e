# ruff: noqa  (a measurement script, kept as it was run; see docs/benchmarks.md, speed round 27)
# writes counting copies of a given numba_kernels.py's level-set kernel whose "evals" column (as kab.py prints it)
# counts, of the main loop's evaluations (the guess's left out): kT_rej.py, those a feasible node rejects on cost;
# kT_tie.py, those of them that tie its best exactly (a lower input keeps it); kT_tie_same.py, those ties whose
# kept input has the same step cost and next engine-speed row; kT_tie_zero.py, ties at a cost-to-go of exactly 0
# usage: cp ddp/engines/numba_kernels.py /tmp/kA.py; python docs/measure/r27_count_ties.py /tmp/kA.py <out folder>
#        REC=A KB=<out>/kT_tie.py NUMBA_THREADING_LAYER=omp python docs/measure/kab.py /tmp/kA.py wltc_3b 221 3 1
import os, sys
s = open(sys.argv[1]).read()
cut = s.index("def level_kernel(")
H, B = s[:cut], s[cut:]
def rep(b, o, n, count=1):
    assert b.count(o) == count, (o, b.count(o))
    return b.replace(o, n)
os.makedirs(sys.argv[2], exist_ok=True)
b0 = rep(B, "                    evals += np.int64(b - a)\n", "")
b0 = rep(b0, "            evals += _seed_runs(", "            _seed_runs(")
old = ("                            if not (bl[i2] > 0.0) and not (jc < bj[i2] or (jc == bj[i2] and u < arg[i2])):\n"
       "                                continue\n")
def var(name, expr):
    new = ("                            if not (bl[i2] > 0.0) and not (jc < bj[i2] or (jc == bj[i2] and u < arg[i2])):\n"
           f"                                evals += np.int64(1 if ({expr}) else 0)\n"
           "                                continue\n")
    open(os.path.join(sys.argv[2], name), "w").write(H + rep(b0, old, new))
var("kT_rej.py", "True")
var("kT_tie.py", "jc == bj[i2]")
var("kT_tie_same.py", "jc == bj[i2] and cost[i1, arg[i2]] == c and next1[i1, arg[i2]] == r1")
var("kT_tie_zero.py", "jc == bj[i2] and jc == c")
# (added after the first counts) kT_tie_dup.py: ties whose kept input also has the same pack inputs (power and
# forced drop) and outer level, an exact duplicate of the evaluated one; kT_tie_samec.py: ties with the same step
# cost whatever the row
var("kT_tie_dup.py", "jc == bj[i2] and cost[i1, arg[i2]] == c and next1[i1, arg[i2]] == r1 and "
    "aux[i1, arg[i2], 0] == aux[i1, u, 0] and aux[i1, arg[i2], 1] == aux[i1, u, 1] and level1[i1, arg[i2]] == g1")
var("kT_tie_samec.py", "jc == bj[i2] and cost[i1, arg[i2]] == c")
# (added after those) kT_self.py: the main loop's evaluations at a node whose best so far is the evaluated input's
# own (from the guess), whatever the node's feasibility
old2 = "                        if not ok[i2]:\n                            continue\n                        j = np.uint64(row + jj[i2])\n"
assert b0.count(old2) == 1
open(os.path.join(sys.argv[2], "kT_self.py"), "w").write(H + b0.replace(old2,
    "                        evals += np.int64(1 if (arg[i2] == u and bl[i2] < np.inf) else 0)\n" + old2))
