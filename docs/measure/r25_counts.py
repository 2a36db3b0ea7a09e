# ruff: noqa  (a measurement script, kept as it was run; see docs/benchmarks.md, speed round 25)
# writes counting copies of the level-set kernel (and one timing variant) from a given numba_kernels.py (this round's,
# commit 8cfeca2, whose kernel is 0b30dff's) into a folder, and runs them with kab.py. Each counting copy returns four
# counts per outer node in out_evals, 16 bits each (so its "evals" column is meaningless):
#   blocks: block table tests; of them closed by the table; of them with a bound of -inf or NaN; input passes
#   masks:  open blocks (table bound not above 0) whose per-node masks then open no node; input passes; of the first,
#           those with a bound of -inf or NaN; -
#   split:  main-loop evaluations at nodes whose best is infeasible (bl > 0); of them with the same level as the best
#           (a tie); of them worse because of the next row's level alone (lv above g and the outer level); evaluations
#           at feasible nodes
#   where:  main-loop evaluations at infeasible nodes below f0 (the lower region beyond the SOC limit), from f0 to
#           the middle of the row, from the middle to f1, from f1 on (the upper region)
#   bands:  pieces of a pass (one per band of the rise bound) with a block table test; of them with every test closed;
#           the tests in those; all tests
#   level:  main-loop evaluations at infeasible nodes; of them that a local level bound (the next row's running minimum
#           of L up to x2 + rise, cell_min as the cost bound, less the row's margin) would skip; -; -
# and kB_hoist.py (exact, a timing variant): each thread's scratch arrays made once per step, not once per outer node.
# usage: git show 8cfeca2:ddp/engines/numba_kernels.py > /tmp/kA.py
#        python docs/measure/r25_counts.py /tmp/kA.py <out folder> [blocks|masks|split|where|bands|level ...]
#        (with modes: each counting copy run on every 3rd step of WLTC 3b at 221 points, one round)
#        KB=<out>/kB_hoist.py NUMBA_THREADING_LAYER=omp python docs/measure/kab.py <out>/kA.py wltc_3b 221 3 4
import os, subprocess, sys
A = open(sys.argv[1]).read()
out = sys.argv[2]
os.makedirs(out, exist_ok=True)
open(os.path.join(out, "kA.py"), "w").write(A)
cut = A.index("def level_kernel(")
HEAD, BODY = A[:cut], A[cut:]


def rep(s, old, new, cnt=1):
    assert s.count(old) == cnt, (old, s.count(old))
    return s.replace(old, new)


def counting(body):
    body = rep(body, "        evals = 0                                # (state, input) pairs evaluated, for benchmarks\n",
               "        evals = 0                                # (state, input) pairs evaluated, for benchmarks\n"
               "        c0 = 0\n        c1 = 0\n        c2 = 0\n        c3 = 0\n")
    return rep(body, "        out_evals[i1] = evals",
               "        out_evals[i1] = min(c0, 65535) | (min(c1, 65535) << 16) | (min(c2, 65535) << 32) | (min(c3, 32767) << 48)")


PASS = ("            rowf = ll <= 0.0\n            c = cost[i1, u]", "            rowf = ll <= 0.0\n            c3 += 1\n            c = cost[i1, u]")
TEST = "                            if lbv > 0.0:\n                                nrow += end - i"
EVAL = """                    for i2 in range(a, b):
                        if not ok[i2]:
                            continue
                        j = np.uint64(row + jj[i2])"""
REJECT = """                        else:
                            continue
                        bl[i2] = lc"""
MASKS = """                        for ii in range(np.uint64(i), np.uint64(end)):
                            q = off + ii
                            bnd = c + (_cell_min(J_next[q], J_next[q + one], tK, pJ[q]) - mJ)
                            nrow += _mask(ii, ll, lj, rowf, u, bnd, bl, bj, arg, floor2, lvb, x2vals, om)
"""
variants = {}
b = rep(counting(BODY), *PASS)
variants["blocks"] = rep(b, TEST, "                            c0 += 1\n                            if lbv != lbv or lbv == -np.inf:\n"
                         "                                c2 += 1\n                            if lbv > 0.0:\n"
                         "                                c1 += 1\n                                nrow += end - i")
variants["masks"] = rep(rep(counting(BODY), "            rowf = ll <= 0.0\n            c = cost[i1, u]",
                            "            rowf = ll <= 0.0\n            c1 += 1\n            c = cost[i1, u]"), MASKS,
                        MASKS.replace("                        for ii", "                        anyopen = False\n                        for ii")
                        + "                            anyopen = anyopen or om[ii]\n"
                        + "                        if col >= 0 and not anyopen:\n                            c0 += 1\n"
                        + "                            if lbv != lbv or lbv == -np.inf:\n                                c2 += 1\n")
s = counting(BODY)
s = rep(s, EVAL, """                    for i2 in range(a, b):
                        wasinf = bl[i2] > 0.0
                        if wasinf:
                            c0 += 1
                        else:
                            c3 += 1
                        if not ok[i2]:
                            continue
                        j = np.uint64(row + jj[i2])""")
variants["split"] = rep(s, REJECT, """                        else:
                            if wasinf:
                                if lc == bl[i2]:
                                    c1 += 1
                                elif lv >= lc and lv > g[i2] and lv > g1:
                                    c2 += 1
                            continue
                        bl[i2] = lc""")
variants["where"] = rep(counting(BODY), EVAL, """                    for i2 in range(a, b):
                        if bl[i2] > 0.0:
                            if i2 < uf0:
                                c0 += 1
                            elif i2 >= uf1:
                                c3 += 1
                            elif i2 < np.uint64(n2 // 2):
                                c1 += 1
                            else:
                                c2 += 1
                        if not ok[i2]:
                            continue
                        j = np.uint64(row + jj[i2])""")
b = counting(BODY)
b = rep(b, "                if ib > ia:\n", "                nbt = 0\n                nbc = 0\n                if ib > ia:\n")
b = rep(b, TEST, "                            nbt += 1\n                            if lbv > 0.0:\n"
        "                                nbc += 1\n                                nrow += end - i")
variants["bands"] = rep(b, "                bnd_i += 1\n", "                if nbt > 0:\n                    c0 += 1\n"
                        "                    c3 += nbt\n                    if nbc == nbt:\n                        c1 += 1\n"
                        "                        c2 += nbt\n                bnd_i += 1\n")
s = counting(BODY)
s = rep(s, "    pJ = np.empty(J_next.shape[0] if local else 1)\n",
        "    pJ = np.empty(J_next.shape[0] if local else 1)\n    pL = np.empty(J_next.shape[0])\n    marL = np.empty(n1n)\n")
s = rep(s, "            if local:\n                pJ[i] = mj       # least cost-to-go of the row's nodes up to i (inf while all are)\n",
        "            if local:\n                pJ[i] = mj       # least cost-to-go of the row's nodes up to i (inf while all are)\n"
        "            pL[i] = ml\n")
s = rep(s, "        marJ[r] = 1e-13 * (aj + 1.0)\n", "        marJ[r] = 1e-13 * (aj + 1.0)\n        marL[r] = 1e-13 * (al + 1.0)\n")
variants["level"] = rep(s, EVAL, """                    for i2 in range(a, b):
                        if bl[i2] > 0.0:
                            c0 += 1
                            dh_ = rise[i1, u, i2 // rband]
                            sh_ = dh_ * inv_dx + 1e-8 + emesh + 1e-9
                            K_ = int(math.floor(sh_))
                            tK_ = sh_ - K_
                            p_ = np.int64(i2) + K_
                            if w1 == 0.0 and p_ >= 0 and p_ < n2 - 1:
                                q_ = np.uint64(row + p_)
                                lbd = _cell_min(L_next[q_], L_next[q_ + one], tK_, pL[q_]) - marL[r1]
                                if lbd - 1e-12 * (abs(lbd) + 1.0) > bl[i2]:
                                    c1 += 1
                        if not ok[i2]:
                            continue
                        j = np.uint64(row + jj[i2])""")
hoist = rep(BODY, """    for jd in numba.prange(n1):
        i1 = deal[jd]
        base = i1 * n2
        evals = 0                                # (state, input) pairs evaluated, for benchmarks
        om = np.zeros(n2, np.bool_)
        LL = np.empty(nu)
        LJ = np.empty(nu)
        phase = np.empty(nu)
        order = np.empty(nu, np.int64)
        n_ord = _order_inputs(i1, cost, feas, valid, next1, next1_w, level1, lmin, jmin, LL, LJ, phase, order)
        bj = np.full(n2, np.inf)
        bl = np.full(n2, np.inf)
        arg = np.zeros(n2, np.int64)
        jj = np.zeros(n2, np.int64)
        tw = np.zeros(n2)
        x2n = np.empty(n2)
        ok = np.empty(n2, np.bool_)
        g = np.empty(n2)
        cr_a = np.empty(n2 + 1, np.uint64)
        cr_b = np.empty(n2 + 1, np.uint64)
""", """    ntr = max(nt, 1)
    for th in numba.prange(ntr):
      om = np.zeros(n2, np.bool_)
      LL = np.empty(nu)
      LJ = np.empty(nu)
      phase = np.empty(nu)
      order = np.empty(nu, np.int64)
      bj = np.empty(n2)
      bl = np.empty(n2)
      arg = np.empty(n2, np.int64)
      jj = np.zeros(n2, np.int64)
      tw = np.zeros(n2)
      x2n = np.empty(n2)
      ok = np.empty(n2, np.bool_)
      g = np.empty(n2)
      cr_a = np.empty(n2 + 1, np.uint64)
      cr_b = np.empty(n2 + 1, np.uint64)
      q_, r_ = n1 // ntr, n1 % ntr
      jd0 = th * q_ + min(th, r_)
      for jd in range(jd0, jd0 + q_ + (1 if th < r_ else 0)):
        i1 = deal[jd]
        base = i1 * n2
        evals = 0                                # (state, input) pairs evaluated, for benchmarks
        n_ord = _order_inputs(i1, cost, feas, valid, next1, next1_w, level1, lmin, jmin, LL, LJ, phase, order)
        bj[:] = np.inf
        bl[:] = np.inf
        arg[:] = 0
""")
open(os.path.join(out, "kB_hoist.py"), "w").write(HEAD + hoist)
for name, body in variants.items():
    open(os.path.join(out, f"kB_{name}.py"), "w").write(HEAD + body)
# kab.py with the four counts of B printed after each round
here = os.path.dirname(os.path.abspath(__file__))
k = open(os.path.join(here, "kab.py")).read()
k = rep(k, '    print(f"round {rnd}', '    o3 = np.concatenate([o[3] for o in outs["B"]]); m = 65535\n'
        '    print("outer nodes", len(o3), "counts", [int(((o3 >> (16 * f)) & m).sum()) for f in range(4)],'
        ' "saturated", int(sum(((o3 >> (16 * f)) & m == m).sum() for f in range(3))), flush=True)\n'
        '    print(f"round {rnd}')
open(os.path.join(out, "kab_counts.py"), "w").write(k)
for mode in sys.argv[3:]:
    print(mode, flush=True)
    env = dict(os.environ, KB=os.path.join(out, f"kB_{mode}.py"), REC="A", NUMBA_THREADING_LAYER="omp")
    subprocess.run([sys.executable, os.path.join(out, "kab_counts.py"), os.path.join(out, "kA.py"), "wltc_3b", "221",
                    "3", "1"], env=env, check=True)
