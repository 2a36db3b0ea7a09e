# ruff: noqa  (a measurement script, kept as it was run; see docs/benchmarks.md, speed round 24)
# writes the level-set kernel sources of speed round 24 into a folder, from a given numba_kernels.py (74e4056's): the
# exact edge summaries (edges: both regions beyond the block bound's range, summarised again when one of their
# nodes changes; lowchg: the lower region alone; lowsum: the lower region, summarised again after any evaluation
# that reaches it; diag: lowsum with counts in out_evals, for r24_diag.py) and the ablations, which are NOT exact
# and only time what a part costs (noedge: both regions never visited; nobot, notop: one of them; noblocks: every
# block closed by its table test; noeval: no evaluation in the main loop; edges_notop: edges, the upper region
# never visited; edges_run: edges, a region summarised again after any run of evaluations that reaches it; noloop: no input taken after the guess; setuponly: each input's constants and bounds, no node
# visited; noedge_noblocks: noedge and noblocks together; tblcount: counts in out_evals, for r24_diag.py tables)
# kB_clip, kB_cliprun: edges' (and edges_run's) dirty flags, with the regions left out by starting or ending the pass over the
# nodes (no work in each band's piece): what commit 530d5ef keeps. With a second source (commit 530d5ef's kernel):
# kN.py, that source, and kN_bw64, kN_bw128 (blocks of 64 or 128 nodes), kN_bwrule (blocks by n2: what commit
# 2ca5373 keeps)
# usage: git show 74e4056:ddp/engines/numba_kernels.py > /tmp/k0.py; git show 530d5ef:ddp/engines/numba_kernels.py > /tmp/k1.py
#        python docs/measure/r24_variants.py /tmp/k0.py <out folder> [/tmp/k1.py]
#        then e.g. REC=A KB=<out>/kB_edges.py NUMBA_THREADING_LAYER=omp python docs/measure/kab.py <out>/kA.py wltc_3b 221 3 3
import os, re, sys
A = open(sys.argv[1]).read()
out = sys.argv[2]
os.makedirs(out, exist_ok=True)


def rep(s, old, new, cnt=1):
    assert s.count(old) == cnt, (old, s.count(old))
    return s.replace(old, new)


def write(name, s):
    open(os.path.join(out, name), "w").write(s)


write("kA.py", A)
BLOCK = """                        end = min(bhi, ib)
                        if col >= 0:"""
write("kB_noedge.py", rep(A, BLOCK, BLOCK.replace("                        if col >= 0:", "                        if col < 0:\n                            i = end\n                            continue\n                        if col >= 0:")))
for nm, cond in (("bot", "i < f0"), ("top", "i >= f1")):
    write(f"kB_no{nm}.py", rep(A, BLOCK, BLOCK.replace("                        if col >= 0:", f"                        if {cond}:\n                            i = end\n                            continue\n                        if col >= 0:")))
write("kB_noblocks.py", rep(A, """                            if lbv > 0.0:
                                nrow += end - i""", """                            if True:
                                nrow += end - i"""))
RUN = """                    a, b = _next_run(om, a, ub0)
                    if a == ub0:
                        break
"""
LOOP = """        for o in range(n_ord):
            u = order[o]
            ll, lj = LL[u], LJ[u]
"""
write("kB_noloop.py", rep(A, LOOP, LOOP.replace("range(n_ord)", "range(0)")))
PIECES = """            # which nodes the row bounds and the per-node bounds (om) leave open: branch-free"""
write("kB_setuponly.py", rep(A, PIECES, """            if b_lo < -1e300 and b_hi > 1e300:
                evals += 1
            continue
""" + PIECES))
NB = rep(A, """                            if lbv > 0.0:
                                nrow += end - i""", """                            if True:
                                nrow += end - i""")
write("kB_noedge_noblocks.py", rep(NB, BLOCK, BLOCK.replace("                        if col >= 0:", "                        if col < 0:\n                            i = end\n                            continue\n                        if col >= 0:")))
# counts in out_evals (for r24_diag.py tables): block table entries built, table tests, inputs ordered
t = A
for old in ["""                                tbl[s0, col] = t0
""", """                                tbl[s0 + 1, col] = t1
"""]:
    t = rep(t, old, old + """                                NB += 1
""")
t = rep(t, """                            lbv = (c - mJ)""", """                            NT += 1
                            lbv = (c - mJ)""")
t = t.replace("        for o in range(n_ord):\n", "        NB = np.int64(0)\n        NT = np.int64(0)\n        for o in range(n_ord):\n", 1)
t = t.replace("        out_evals[i1] = evals", "        out_evals[i1] = NB + NT * 1048576 + np.int64(n_ord) * 1099511627776")
write("kB_tblcount.py", t)
write("kB_noeval.py", rep(A, RUN, RUN + """                    if True:
                        evals += np.int64(b - a)
                        a = b
                        continue
"""))

# the lower region's summary, summarised again after any evaluation that reaches it
s = A
s = rep(s, '''PARTS = {"level_kernel": ("_offer_run", "_seed_runs", "_order_inputs", "_block_tables")}''',
        '''PARTS = {"level_kernel": ("_offer_run", "_seed_runs", "_order_inputs", "_block_tables", "_low_summary")}''')
s = rep(s, '''INLINE_PARTS = frozenset({"_offer_run"})''', '''INLINE_PARTS = frozenset({"_offer_run", "_low_summary"})''')
s = rep(s, '''def _order_inputs(''', '''def _low_summary(hi, bl, arg, floor2, x2vals):
    """The nodes 0..hi-1 (each with a level floor above 0): over those at their floor the largest
    arg-min and bl + x2, over the others the largest bl and bl + x2, the scale of the margin."""
    ga = np.int64(-1)
    gt = -np.inf
    gb = -np.inf
    xb = -np.inf
    xt = -np.inf
    mag = 0.0
    for i in range(hi):
        b = bl[i]
        x = x2vals[i]
        t = b + x
        mag = max(mag, abs(b) + abs(x))
        if b <= floor2[i]:
            ga = max(ga, arg[i])
            gt = max(gt, t)
            gb = max(gb, b)
        else:
            xb = max(xb, b)
            xt = max(xt, t)
    return ga, gt, gb, xb, xt, mag


def _order_inputs(''')
s = rep(s, '''        for o in range(n_ord):
            u = order[o]
            ll, lj = LL[u], LJ[u]
''', '''        lows = _low_summary(f0, bl, arg, floor2, x2vals)
        low_dirty = False
        uf0 = np.uint64(f0)
        for o in range(n_ord):
            u = order[o]
            ll, lj = LL[u], LJ[u]
            if low_dirty:
                lows = _low_summary(f0, bl, arg, floor2, x2vals)
                low_dirty = False
            ga_, gt_, gb_, xb_, xt_, mag_ = lows
            lv0 = (low2 - rise[i1, u, 0]) if local else -np.inf
            m_ = lv0 - 1e-12 * (mag_ + abs(lv0) + 1.0)
            low_closed = ((u > ga_) or (ll > gb_) or (gt_ < m_)) and ((ll > xb_) or (xt_ < m_))
            lo_start = f0 if low_closed else 0
''')
s = rep(s, '''                for i in range(np.uint64(a0), np.uint64(ia)):
                    nrow += _mask(i, ll, lj, rowf, u, b_lo, bl, bj, arg, floor2, lvb, x2vals, om)
                if ia > a0:
                    ncr = _push_run(cr_a, cr_b, ncr, np.uint64(a0), np.uint64(ia))''',
'''                a0s = min(max(a0, lo_start), ia)
                nrow += a0s - a0
                for i in range(np.uint64(a0s), np.uint64(ia)):
                    nrow += _mask(i, ll, lj, rowf, u, b_lo, bl, bj, arg, floor2, lvb, x2vals, om)
                if ia > a0s:
                    ncr = _push_run(cr_a, cr_b, ncr, np.uint64(a0s), np.uint64(ia))''')
s = rep(s, BLOCK, '''                        end = min(bhi, ib)
                        if i < lo_start:
                            nrow += end - i
                            i = end
                            continue
                        if col >= 0:''')
s = rep(s, RUN, RUN + '''                    if a < uf0:
                        low_dirty = True
''')
write("kB_lowsum.py", s)
# the same with counts: inputs, closed by the summary, closed by the per-node masks, summaries made again
d = s.replace("            lo_start = f0 if low_closed else 0\n", '''            lo_start = f0 if low_closed else 0
            mc_ = True
            for i_ in range(f0):
                bli_ = bl[i_]
                flo_ = max(floor2[i_], (low2 - rise[i1, u, 0] if local else -np.inf) - x2vals[i_])
                op_ = (bli_ > 0.0) & (ll <= bli_) & ~((bli_ < flo_) | ((bli_ <= flo_) & (u > arg[i_])))
                if op_:
                    mc_ = False
            DG += np.int64(low_closed) + 1024 * np.int64(mc_) + 1048576 * np.int64(low_dirty_prev)
''')
d = d.replace("""            if low_dirty:
                lows = _low_summary(f0, bl, arg, floor2, x2vals)""", """            low_dirty_prev = low_dirty
            if low_dirty:
                lows = _low_summary(f0, bl, arg, floor2, x2vals)""")
d = d.replace("        lows = _low_summary(f0, bl, arg, floor2, x2vals)\n        low_dirty = False\n",
              "        lows = _low_summary(f0, bl, arg, floor2, x2vals)\n        low_dirty = False\n        DG = np.int64(0)\n")
d = d.replace("        out_evals[i1] = evals", "        out_evals[i1] = DG + np.int64(n_ord) * 1073741824")
write("kB_diag.py", d)

# both regions, summarised again when one of their nodes changes
s = A
s = rep(s, '''PARTS = {"level_kernel": ("_offer_run", "_seed_runs", "_order_inputs", "_block_tables")}''',
        '''PARTS = {"level_kernel": ("_offer_run", "_seed_runs", "_order_inputs", "_block_tables", "_edge_summary",
                         "_edge_closed")}''')
s = rep(s, '''INLINE_PARTS = frozenset({"_offer_run"})''', '''INLINE_PARTS = frozenset({"_offer_run", "_edge_summary", "_edge_closed"})''')
s = rep(s, '''def _order_inputs(''', '''def _edge_summary(lo, hi, bl, arg, floor2, x2vals):
    """The nodes lo..hi-1 (each with a level floor above 0): over those at their floor the largest
    arg-min, bl + x2 and bl; over the others the largest bl and bl + x2; the margin's scale."""
    ga = np.int64(-1)
    gt = -np.inf
    gb = -np.inf
    xb = -np.inf
    xt = -np.inf
    mag = 0.0
    for i in range(lo, hi):
        b = bl[i]
        x = x2vals[i]
        t = b + x
        mag = max(mag, abs(b) + abs(x))
        if b <= floor2[i]:
            ga = max(ga, arg[i])
            gt = max(gt, t)
            gb = max(gb, b)
        else:
            xb = max(xb, b)
            xt = max(xt, t)
    return ga, gt, gb, xb, xt, mag


def _edge_closed(u, ll, lvb, sm):
    """Does every node of a summarised region stay closed to input u (row level bound ll, the
    lower-limit bound lvb)?"""
    ga, gt, gb, xb, xt, mag = sm
    m = lvb - 1e-12 * (mag + abs(lvb) + 1.0)
    return ((u > ga) or (ll > gb) or (gt < m)) and ((ll > xb) or (xt < m))


def _order_inputs(''')
s = rep(s, '''        for o in range(n_ord):
            u = order[o]
            ll, lj = LL[u], LJ[u]
''', '''        uf0 = np.uint64(f0)
        uf1 = np.uint64(f1)
        lo_ok = f0 > 0 and (f0 - 1) // rband == 0
        hb = f1 // rband
        hi_ok = f1 < n2 and hb == (n2 - 1) // rband
        lows = _edge_summary(0, f0, bl, arg, floor2, x2vals)
        highs = _edge_summary(f1, n2, bl, arg, floor2, x2vals)
        lo_dirty = False
        hi_dirty = False
        for o in range(n_ord):
            u = order[o]
            ll, lj = LL[u], LJ[u]
            if lo_dirty:
                lows = _edge_summary(0, f0, bl, arg, floor2, x2vals)
                lo_dirty = False
            if hi_dirty:
                highs = _edge_summary(f1, n2, bl, arg, floor2, x2vals)
                hi_dirty = False
            lo_start = f0 if (lo_ok and _edge_closed(u, ll, (low2 - rise[i1, u, 0]) if local else -np.inf, lows)) else 0
            hi_end = f1 if (hi_ok and _edge_closed(u, ll, (low2 - rise[i1, u, hb]) if local else -np.inf, highs)) else n2
''')
s = rep(s, '''                for i in range(np.uint64(a0), np.uint64(ia)):
                    nrow += _mask(i, ll, lj, rowf, u, b_lo, bl, bj, arg, floor2, lvb, x2vals, om)
                if ia > a0:
                    ncr = _push_run(cr_a, cr_b, ncr, np.uint64(a0), np.uint64(ia))''',
'''                a0s = min(max(a0, lo_start), ia)
                a1s = max(min(ia, hi_end), a0s)
                nrow += (a0s - a0) + (ia - a1s)
                for i in range(np.uint64(a0s), np.uint64(a1s)):
                    nrow += _mask(i, ll, lj, rowf, u, b_lo, bl, bj, arg, floor2, lvb, x2vals, om)
                if a1s > a0s:
                    ncr = _push_run(cr_a, cr_b, ncr, np.uint64(a0s), np.uint64(a1s))''')
s = rep(s, BLOCK, '''                        end = min(bhi, ib)
                        if i < lo_start or i >= hi_end:
                            nrow += end - i
                            i = end
                            continue
                        if col >= 0:''')
s = rep(s, '''                for i in range(np.uint64(ib), np.uint64(b0)):
                    nrow += _mask(i, ll, lj, rowf, u, b_hi, bl, bj, arg, floor2, lvb, x2vals, om)
                if b0 > ib:
                    ncr = _push_run(cr_a, cr_b, ncr, np.uint64(ib), np.uint64(b0))''', '''                b1s = max(min(b0, hi_end), ib)
                ibs = min(max(ib, lo_start), b1s)
                nrow += (ibs - ib) + (b0 - b1s)
                for i in range(np.uint64(ibs), np.uint64(b1s)):
                    nrow += _mask(i, ll, lj, rowf, u, b_hi, bl, bj, arg, floor2, lvb, x2vals, om)
                if b1s > ibs:
                    ncr = _push_run(cr_a, cr_b, ncr, np.uint64(ibs), np.uint64(b1s))''')
s = rep(s, '''                        bl[i2] = lc
                        bj[i2] = jc
                        arg[i2] = u
                    a = b''', '''                        bl[i2] = lc
                        bj[i2] = jc
                        arg[i2] = u
                        lo_dirty |= i2 < uf0
                        hi_dirty |= i2 >= uf1
                    a = b''')
write("kB_edges.py", s)
write("kB_lowchg.py", rep(s, "        hi_ok = f1 < n2 and hb == (n2 - 1) // rband\n", "        hi_ok = False\n"))
write("kB_edges_notop.py", rep(s, "            hi_end = f1 if (hi_ok and _edge_closed(u, ll, (low2 - rise[i1, u, hb]) if local else -np.inf, highs)) else n2\n",
                               "            hi_end = f1\n"))
E = rep(s, """                        arg[i2] = u
                        lo_dirty |= i2 < uf0
                        hi_dirty |= i2 >= uf1
""", """                        arg[i2] = u
""")
write("kB_edges_run.py", rep(E, RUN, RUN + """                    lo_dirty |= a < uf0
                    hi_dirty |= b > uf1
"""))

# the regions left out at the pass's ends
C = A
C = rep(C, '''PARTS = {"level_kernel": ("_offer_run", "_seed_runs", "_order_inputs", "_block_tables")}''',
        '''PARTS = {"level_kernel": ("_offer_run", "_seed_runs", "_order_inputs", "_block_tables", "_edge_summary",
                         "_edge_closed")}''')
C = rep(C, '''INLINE_PARTS = frozenset({"_offer_run"})''', '''INLINE_PARTS = frozenset({"_offer_run", "_edge_summary", "_edge_closed"})''')
i0, i1 = s.index("def _edge_summary("), s.index("def _order_inputs(")
C = rep(C, "def _order_inputs(", s[i0:i1] + "def _order_inputs(")
i0 = s.index("        uf0 = np.uint64(f0)\n")
i1 = s.index("\n", s.index("            hi_end = f1 if")) + 1
C = rep(C, LOOP, s[i0:i1])
C = rep(C, """            pa = 0
            pb = n2
""", """            pa = lo_start
            pb = hi_end
""")
C = rep(C, '''                        bl[i2] = lc
                        bj[i2] = jc
                        arg[i2] = u
                    a = b''', '''                        bl[i2] = lc
                        bj[i2] = jc
                        arg[i2] = u
                        lo_dirty |= i2 < uf0
                        hi_dirty |= i2 >= uf1
                    a = b''')
write("kB_clip.py", C)
CR = rep(C, '''                        arg[i2] = u
                        lo_dirty |= i2 < uf0
                        hi_dirty |= i2 >= uf1
''', '''                        arg[i2] = u
''')
write("kB_cliprun.py", rep(CR, RUN, RUN + """                    lo_dirty |= a < uf0
                    hi_dirty |= b > uf1
"""))

if len(sys.argv) > 3:
    N = open(sys.argv[3]).read()
    write("kN.py", N)
    i = N.index("def level_kernel(")
    for w in (64, 128):
        write(f"kN_bw{w}.py", N[:i] + re.sub(r"\bBW\b", str(w), N[i:]))
    R = rep(N, """    ncol = (n2 + BW - 1) // BW
""", """    # blocks of 32, 64 or 128 nodes: the power of two nearest n2 / 12, about a dozen blocks a row
    bsh = 5
    while bsh < 7 and n2 * n2 > 288 * (1 << (2 * bsh)):
        bsh += 1
    bw = 1 << bsh
    ncol = (n2 + bw - 1) >> bsh
""")
    R = rep(R, """                            col = i // BW
                            blo = max(col * BW, f0)
                            bhi = min(col * BW + BW, f1)""", """                            col = i >> bsh
                            blo = max(col << bsh, f0)
                            bhi = min((col << bsh) + bw, f1)""")
    write("kN_bwrule.py", R)
