"""The numba kernels' source: templates, compiled once per inner transition.

Each function below is plain Python. :mod:`ddp.engines.numba_engine` writes it into a generated
module beside an import of the problem's inner function (bound to the global name
``inner_row`` or ``inner_level``) and compiles it there with ``cache=True``, so that numba keeps
the machine code on disk and a second process starts without compiling (numba cannot cache a
kernel that receives its inner function as an argument or a closure variable). The helpers come
from :mod:`ddp.engines.numba_helpers`. Never call these functions directly.
"""
import math

import numba
import numpy as np

from .numba_helpers import below as _below
from .numba_helpers import blend as _blend
from .numba_helpers import block_min as _block_min
from .numba_helpers import cell_min as _cell_min
from .numba_helpers import deal as _deal
from .numba_helpers import lin as _lin
from .numba_helpers import mask as _mask
from .numba_helpers import next_run as _next_run
from .numba_helpers import push_run as _push_run
from .numba_helpers import snap_sorted as _snap_sorted
from .numba_helpers import weights as _weights
from .numba_helpers import weights_uniform as _weights_uniform

#: bound to the problem's inner functions in each generated module
inner_row = None
inner_level = None

__all__ = ["nearest_kernel", "level_kernel", "_offer_run", "_seed_runs", "_order_inputs", "_block_tables",
           "_region_summary", "_region_closed",
           "math", "np", "numba", "_block_shift", "_below", "_block_min", "_blend", "_cell_min", "_deal", "_lin",
           "_mask", "_next_run", "_push_run", "_snap_sorted", "_weights", "_weights_uniform"]


#: the plain parts each kernel's generated module compiles beside it (numba's plain pipeline)
PARTS = {"level_kernel": ("_offer_run", "_seed_runs", "_order_inputs", "_block_tables", "_region_summary",
                         "_region_closed", "_block_shift")}
#: the parts inlined by LLVM into their callers (``forceinline``)
INLINE_PARTS = frozenset({"_offer_run", "_region_summary", "_region_closed", "_block_shift"})


def _offer_run(u, a, b, c, row, w1, g1, aux_u, x2vals, tab, J_next, L_next, uniform, x0, dx, x2n, ok, g, jj, tw,
               bl, bj, arg):
    """The level-set kernel's evaluation of input ``u`` on the inner nodes ``a..b-1`` (unsigned)
    of one outer node: each node's level and cost, and the lexicographic choice against the node's
    best so far (``bl``, ``bj``, ``arg``, updated in place). ``c``, ``row``, ``w1``, ``g1``: the
    input's step cost, first next-row offset, next-row weight and outer level. Returns ``b - a``."""
    n2 = x2vals.shape[0]
    un2 = np.uint64(n2)
    inner_level(aux_u, x2vals, tab, a, b, x2n, ok, g)
    if uniform:
        for i2 in range(a, b):
            jj[i2], tw[i2] = _weights_uniform(x2n[i2], x0, dx, n2)
    else:
        for i2 in range(a, b):
            jj[i2], tw[i2] = _weights(x2vals, x2n[i2], uniform, x0, dx)
    for i2 in range(a, b):
        if not ok[i2]:
            continue
        j = np.uint64(row + jj[i2])
        t = tw[i2]
        lv = _blend(L_next, j, t, w1, un2)
        gi = g[i2] if g[i2] > g1 else g1
        lc = gi if gi > lv else lv
        if lc <= 0.0:
            jc = c + _blend(J_next, j, t, w1, un2)
            # both feasible: cost decides, then the lower input
            if not (bl[i2] > 0.0) and not (jc < bj[i2] or (jc == bj[i2] and u < arg[i2])):
                continue
        elif bl[i2] > 0.0 and (lc < bl[i2] or (lc == bl[i2] and u < arg[i2])):
            jc = c + _blend(J_next, j, t, w1, un2)
        else:
            continue
        bl[i2] = lc
        bj[i2] = jc
        arg[i2] = u
    return np.int64(b - a)


def _seed_runs(i1, base, seed, phase, cost, next1, next1_w, level1, aux, x2vals, tab, J_next, L_next, uniform, x0,
               dx, x2n, ok, g, jj, tw, bl, bj, arg):
    """The level-set kernel's guess for outer node ``i1``: each run of inner nodes whose guessed
    input (``seed[base + i]``) is the same is evaluated for that input (if it is one the kernel
    evaluates at all: ``phase < 2``). Returns the pairs evaluated."""
    n2 = x2vals.shape[0]
    nu = cost.shape[1]
    evals = np.int64(0)
    one = np.uint64(1)
    un2 = np.uint64(n2)
    ubase = np.uint64(base)
    a = np.uint64(0)
    while a < un2:
        us = np.int64(seed[ubase + a])
        b = a + one
        while b < un2 and seed[ubase + b] == seed[ubase + a]:
            b += one
        if 0 <= us < nu and phase[us] < 2.0:
            evals += _offer_run(us, a, b, cost[i1, us], next1[i1, us] * n2, next1_w[i1, us], level1[i1, us],
                                aux[i1, us], x2vals, tab, J_next, L_next, uniform, x0, dx, x2n, ok, g, jj, tw,
                                bl, bj, arg)
        a = b
    return evals


def _block_shift(n2):
    """The log2 of the level-set kernel's block width for ``n2`` inner nodes: blocks of 32, 64 or
    128 nodes, the power of two nearest ``n2 / 12`` (about a dozen blocks a row). Wider blocks
    mean fewer block tests and more nodes tested one by one where a test fails: 128 nodes against
    32 took the recommended DDP's kernel 0.89-0.93x the time at 1621 SOC points and 1.15-1.18x at
    221 (docs/benchmarks.md, speed round 24)."""
    bsh = 5
    while bsh < 7 and n2 * n2 > 288 * (1 << (2 * bsh)):     # n2 / 12 above 2 ** (bsh + 1/2)
        bsh += 1
    return bsh


def _region_summary(lo, hi, bl, arg, floor2, x2vals):
    """The level-set kernel's summary of the inner nodes ``lo..hi-1``, each with a level floor
    above 0 (no input makes it feasible), for :func:`_region_closed`: over the nodes at their
    floor (``bl <= floor2``) the largest arg-min, level and level plus inner state; over the
    others the largest level and level plus inner state; the largest ``|bl| + |x2|`` (the
    rounding margin's scale). A node not yet reached (``bl`` infinite) keeps the region open."""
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


def _region_closed(u, ll, lvb, sm):
    """Does the per-node mask (:func:`ddp.engines.numba_helpers.mask`) close every node of a
    region summarised by :func:`_region_summary` to input ``u`` (row level bound ``ll``, the
    mask's lower-limit bound ``lvb``)? Each node is closed by a tie at its floor with a lower
    input, by ``ll`` above its level, or by ``lvb - x2`` above its level, tested here as ``bl + x2
    < lvb`` less a margin far above the rounding of either side; False wherever the summary
    cannot tell."""
    ga, gt, gb, xb, xt, mag = sm
    m = lvb - 1e-12 * (mag + abs(lvb) + 1.0)
    return ((u > ga) or (ll > gb) or (gt < m)) and ((ll > xb) or (xt < m))


def _order_inputs(i1, cost, feas, valid, next1, next1_w, level1, lmin, jmin, LL, LJ, phase, order):
    """The level-set kernel's row bounds of outer node ``i1``'s inputs (``LL``, ``LJ``), their
    phase (0: may give a feasible level, 1: may not, 2: cannot change any node) and the order in
    which they are taken (``order``): phase 0, then phase 1, each in input index order. Sorting
    each phase by its bound let the loop stop at the first input that changes no node; it almost
    never did (0.01 M of 9.90 M inputs), and the sort cost 4-14% of the kernel
    (docs/benchmarks.md, speed rounds 19 and 21). Returns how many inputs are ordered (phases 0
    and 1)."""
    nu = cost.shape[1]
    for u in range(nu):
        LL[u] = np.inf
        LJ[u] = np.inf
        phase[u] = 2.0
        if not (valid[i1, u] and feas[i1, u]):
            continue                      # hard-infeasible: L = inf never wins
        r = next1[i1, u]
        ml, mj = lmin[r], jmin[r]
        if next1_w[i1, u] > 0.0:
            ml = min(ml, lmin[r + 1])
            mj = min(mj, jmin[r + 1])
        LL[u] = max(level1[i1, u], ml)
        LJ[u] = cost[i1, u] + mj
        if LL[u] == np.inf:
            # no finite level reachable: L = inf, which changes no node (a tie with an
            # infinite node keeps its lower input); phase 2, never visited
            continue
        phase[u] = 0.0 if LL[u] <= 0.0 else 1.0
    n = 0
    for ph in (0.0, 1.0):
        for u in range(nu):
            if phase[u] == ph:
                order[n] = u
                n += 1
    return n


def _block_tables(i1, local, phase, next1, next1_w, rise, inv_dx, emesh, n1n, ncol):
    """The level-set kernel's block table of outer node ``i1``: one row per (next outer row,
    shift) its phase-0 inputs of the local bound can use, one column per block (``ncol``), every
    entry not yet built (NaN); the row of (row ``r``, shift ``K``) is ``rowslot[r] * nK + K -
    kmin``. Returns ``(tbl, rowslot, kmin, nK)``."""
    nu = phase.shape[0]
    kmin = 1 << 40
    kmax = -(1 << 40)
    nr_used = 0
    rowslot = np.full(n1n, -1, np.int64)
    if local:
        for u in range(nu):
            if phase[u] == 0.0 and next1_w[i1, u] == 0.0:
                for b in range(rise.shape[2]):
                    # the same shift as the kernel's local bound takes
                    K = int(math.floor(rise[i1, u, b] * inv_dx + 1e-8 + emesh + 1e-9))
                    kmin = min(kmin, K)
                    kmax = max(kmax, K)
                if rowslot[next1[i1, u]] < 0:
                    rowslot[next1[i1, u]] = nr_used
                    nr_used += 1
    nK = kmax - kmin + 2 if nr_used > 0 else 0
    return np.full((nr_used * nK, ncol), np.nan), rowslot, kmin, nK


def nearest_kernel(cost, feas, valid, next1, aux, x2vals, tab, c2g_next, penalty,
           uniform, x0, dx, nt, out_c2g, out_pol, out_evals):
    """One nearest-node backward step over all states (next states snapped to the nearest node).

    ``inner_row(aux_u, x2vals, tab_t, lo, hi, out_x2n, out_ok)`` is a numba njit function that
    fills the next inner state and the feasibility flag for the inner nodes ``lo..hi-1``, for one
    (outer node, input) whose auxiliary numbers are ``aux_u``; ``tab_t`` is the problem's inner
    table transposed, ``(n_tab, n2)``, so that each column is contiguous. The kernel calls it on
    runs of nodes over whole arrays: a per-element call re-read the row constants each time, and
    sliced views lose numba's contiguity typing; either kept LLVM from vectorising (2-3x slower).

    **Exact pruning.** Every total of input ``u`` at outer node ``i1`` is at least
    ``lb[u] = (cost + penalty if infeasible) + min(C2G_next over the next outer row)`` (rounding
    is monotone, so the bound holds in floating point too). The inputs are taken in increasing
    ``lb`` (ties by input index), and input ``u`` is evaluated only on the inner nodes whose best
    total so far is at least ``lb[u]``: no other node can change. Once no node is left, the
    remaining inputs cannot change anything. Comparisons are lexicographic in (total, input
    index), so the result is the in-order arg-min with ties to the lowest input, exactly.
    """
    n1, nu = cost.shape
    n2 = x2vals.shape[0]
    n1n = c2g_next.shape[0] // n2
    rowmin = np.empty(n1n)
    for r in numba.prange(n1n):
        rowmin[r] = c2g_next[r * n2:(r + 1) * n2].min()
    # the work per outer node varies a lot (whole ranges of engine speed are infeasible);
    # prange hands each of the ``nt`` threads a contiguous block, so deal the nodes out (a snake)
    deal = _deal(n1, nt)
    for jd in numba.prange(n1):
        i1 = deal[jd]
        base = i1 * n2
        evals = 0                                # (state, input) pairs evaluated, for benchmarks
        lb = np.empty(nu)
        for u in range(nu):
            if not valid[i1, u]:
                lb[u] = penalty                  # exact: no cost-to-go is added
            else:
                lb[u] = (cost[i1, u] + (0.0 if feas[i1, u] else penalty)) + rowmin[next1[i1, u]]
        order = np.argsort(lb, kind="mergesort")     # stable: equal bounds keep input order
        best = np.full(n2, np.inf)
        arg = np.zeros(n2, np.int64)
        jj = np.empty(n2, np.int64)
        x2n = np.empty(n2)
        ok = np.empty(n2, np.bool_)
        # open runs [seg_a[s], seg_b[s]) of inner nodes that the next input may still improve
        seg_a = np.empty(n2 // 2 + 1, np.int64)
        seg_b = np.empty(n2 // 2 + 1, np.int64)
        seg_a[0], seg_b[0] = 0, n2
        seg_a2 = np.empty(n2 // 2 + 1, np.int64)
        seg_b2 = np.empty(n2 // 2 + 1, np.int64)
        nseg = 1
        for o in range(nu):
            u = order[o]
            bound = lb[u]
            # keep the nodes whose best is >= bound (runs only shrink: best falls, bound rises),
            # into the spare buffers: a run can split in several, so writing in place would
            # overwrite runs not yet read
            m = 0
            for s in range(nseg):
                i = seg_a[s]
                b = seg_b[s]
                while i < b:
                    while i < b and best[i] < bound:
                        i += 1
                    if i == b:
                        break
                    j = i + 1
                    while j < b and best[j] >= bound:
                        j += 1
                    seg_a2[m] = i
                    seg_b2[m] = j
                    m += 1
                    i = j
            seg_a, seg_a2 = seg_a2, seg_a
            seg_b, seg_b2 = seg_b2, seg_b
            nseg = m
            if nseg == 0:
                break                            # no node can improve on any later input
            if not valid[i1, u]:
                for s in range(nseg):
                    for i2 in range(seg_a[s], seg_b[s]):
                        if penalty < best[i2] or (penalty == best[i2] and u < arg[i2]):
                            best[i2] = penalty
                            arg[i2] = u
                continue
            c = cost[i1, u]
            f = feas[i1, u]
            row = next1[i1, u] * n2
            au = aux[i1, u]
            for s in range(nseg):
                a = seg_a[s]
                b = seg_b[s]
                inner_row(au, x2vals, tab, a, b, x2n, ok)
                evals += b - a
                # snap, exactly as ddp.grid.Grid.snap
                if uniform:
                    for i2 in range(a, b):
                        t = math.floor((x2n[i2] - x0) / dx + 0.5)
                        jj[i2] = 0 if not (t > 0) else (n2 - 1 if t > n2 - 1 else int(t))
                else:
                    for i2 in range(a, b):
                        jj[i2] = _snap_sorted(x2vals, x2n[i2])
                cf = c + 0.0
                cp = c + penalty
                for i2 in range(a, b):
                    tot = (cf if (f and ok[i2]) else cp) + c2g_next[row + jj[i2]]
                    bi = best[i2]
                    take = (tot < bi) | ((tot == bi) & (u < arg[i2]))
                    best[i2] = tot if take else bi
                    arg[i2] = u if take else arg[i2]
        for i2 in range(n2):
            out_c2g[base + i2] = best[i2]
            out_pol[base + i2] = arg[i2]
        out_evals[i1] = evals


def level_kernel(cost, feas, valid, next1, next1_w, level1, aux, rise, rband, local, floor2, low2, x2vals, tab,
           J_next, L_next, uniform, x0, dx, nt, seed, use_seed, out_J, out_L, out_pol, out_evals):
    """One level-set backward step over all states (:mod:`ddp.interp`).

    ``inner_level(aux_u, x2vals, tab_t, lo, hi, out_x2n, out_ok, out_g)`` fills the next inner
    state, the hard feasibility flag and the continuous violation ``g`` (``<= 0``: met) for the
    inner nodes ``lo..hi-1``.

    **Exact pruning**, as in :func:`nearest_kernel`, with two bounds per input: ``LL[u]``, a lower
    bound of the level it can give any node (its outer level, and the least finite level of its
    next outer row(s)), and ``LJ[u]``, a lower bound of its cost (its step cost plus the least
    finite cost-to-go there). Interpolation is a convex combination, so it cannot go below the
    least neighbour but by a rounding error; the bounds subtract a margin far larger than that.
    A node that is feasible so far can change only for an input with ``LL <= 0`` and ``LJ`` at most
    its cost; an infeasible node only for an input with ``LL`` at most its level. Inputs that may
    give a feasible level come first, then the others; each is evaluated on the nodes it may
    still change, and comparisons are lexicographic with the input index, so
    the result equals the in-order choice of :func:`ddp.interp.better`, ties to the lowest input.

    **A local cost bound** (``local``: a uniform inner mesh and the stage's ``rise``, an upper
    bound of ``x2_next - x2`` over the nodes where the input is deliverable). A node can reach no
    inner state above ``x2 + rise``, so its interpolated cost-to-go there is at least the least of
    the next row's nodes below that point and of the row's interpolant at it (the interpolant is
    monotone between two nodes, and rounding is monotone); that bound, minus the row's margin, is
    taken at every node the block bound below does not skip, and a feasible node is evaluated
    only where it is at most its cost. It is exact: it only skips pairs that cannot change a node.
    ``rise`` is ``(n1, nu, nb)``: one bound per band of ``rband`` inner nodes (``nb = 1``, ``rband
    = n2``: one for all), each node reading its band's; the nodes are taken band by band.

    **A level floor** (``floor2``: per inner node, a lower bound of ``g`` under every input, -inf
    where there is none; ``low2``: a lower limit of the inner state whose shortfall ``low2 -
    x2_next`` the inner level includes, -inf for none). With the rise bound, an input's level at
    node ``x2`` is at least ``max(floor2, low2 - x2 - rise)``. An infeasible node whose level is
    below that cannot change; at it, only by a tie with a lower input index, so an input above
    its arg-min skips it.

    **A block bound** (with the local bound). The inner nodes fall into blocks of 32, 64 or 128
    (:func:`_block_shift`), less
    the nodes before the first and after the last whose level floor is at most 0: no input makes
    those feasible, and they are visited one by one. For an input whose local bound reads the
    next row at shift ``K + tK`` (``0 <= tK < 1``), every node ``i`` of a block has ``bound(i) -
    best(i) >= (1 - tK) T[K] + tK T[K + 1]``, less the margins, where ``T[K]`` is the least
    ``pJ[i + K] - best(i)`` over the block's nodes whose node ``i + K`` is in the row (``pJ``: the
    row's running minimum; the interpolant is at least the line between the running minima where
    the cell's lower node is finite). Where that is above 0 no node of the block can change and
    none is visited; a block cut by a band's end or the row's edge is bounded by the same entry (a
    least value over more nodes). ``T`` is built per (next row, shift, block) at its first use by
    an outer node; the best only falls, so an entry built earlier stays a lower bound. A block
    with an infeasible node or an infinite ``J`` at a cell's lower node has ``T = -inf`` (always
    visited).

    **The regions outside the blocks** (the nodes below ``f0`` and from ``f1`` on, whose level
    floor is above 0: every input leaves them infeasible, and only their level can change).
    Each is summarised (:func:`_region_summary`) and closed for an input by one test of the per-node
    mask's own rules (:func:`_region_closed`) instead of a test per node; the input's pass over the
    nodes then starts after the lower region or ends before the upper one. A summary is made
    again after one of its nodes changed. Where a region spans two bands of the rise bound it is
    visited node by node, as before.

    **A guess first** (``use_seed``: ``seed``, one input per state, e.g. the step after's
    choice). Before the inputs are taken in their order, each run of inner nodes with the same
    guessed input is evaluated for it, so that the bounds start from a near-best total instead
    of infinity. The choice is a minimum under a total order (lexicographic with the input
    index), so the order in which pairs are evaluated does not change it, nor does the guess.
    """
    n1, nu = cost.shape
    n2 = x2vals.shape[0]
    n1n = J_next.shape[0] // n2
    # least finite level and cost-to-go of each next outer row, minus a rounding margin
    lmin = np.empty(n1n)
    jmin = np.empty(n1n)
    marJ = np.empty(n1n)
    pJ = np.empty(J_next.shape[0] if local else 1)
    inv_dx = 1.0 / dx
    for r in numba.prange(n1n):
        ml, mj, al, aj = np.inf, np.inf, 0.0, 0.0
        for i in range(np.uint64(r * n2), np.uint64((r + 1) * n2)):     # unsigned: no negative-index test
            lv, jv = L_next[i], J_next[i]
            if lv < np.inf:
                ml = min(ml, lv)
                al = max(al, abs(lv))
            if jv < np.inf:
                mj = min(mj, jv)
                aj = max(aj, abs(jv))
            if local:
                pJ[i] = mj       # least cost-to-go of the row's nodes up to i (inf while all are)
        marJ[r] = 1e-13 * (aj + 1.0)
        lmin[r] = ml - 1e-13 * (al + 1.0)
        jmin[r] = mj - marJ[r]
    # how far a node's position on the mesh can exceed its index (a uniform mesh up to rounding)
    emesh = 0.0
    for i in range(n2):
        emesh = max(emesh, (x2vals[i] - x0) * inv_dx - i)
    # the block bound's nodes: from the first to the last inner node whose level floor lets an
    # input make it feasible (beyond them, e.g. a mesh's buffer nodes past a limit, every node is
    # infeasible under every input, which would keep every block it shares open)
    f0 = 0
    while f0 < n2 and floor2[f0] > 0.0:
        f0 += 1
    f1 = n2
    while f1 > f0 and floor2[f1 - 1] > 0.0:
        f1 -= 1
    bsh = _block_shift(n2)
    bw = 1 << bsh
    ncol = (n2 + bw - 1) >> bsh
    # the regions below f0 and from f1 on are summarised (below) where each lies within one band of
    # the rise bound, whose lower-limit bound its test reads
    uf0 = np.uint64(f0)
    uf1 = np.uint64(f1)
    lo_ok = f0 > 0 and (f0 - 1) // rband == 0
    hb = f1 // rband
    hi_ok = f1 < n2 and hb == (n2 - 1) // rband
    deal = _deal(n1, nt)
    for jd in numba.prange(n1):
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
        one = np.uint64(1)
        un2 = np.uint64(n2)
        tbl, rowslot, kmin, nK = _block_tables(i1, local, phase, next1, next1_w, rise, inv_dx, emesh, n1n, ncol)
        if use_seed:
            evals += _seed_runs(i1, base, seed, phase, cost, next1, next1_w, level1, aux, x2vals, tab, J_next, L_next,
                                uniform, x0, dx, x2n, ok, g, jj, tw, bl, bj, arg)
        # the regions' summaries, for one test per input; made again only after a node of theirs
        # changed, which is rare (recommended DDP, WLTC 3b, 221 SOC points: 1.3 M changes in 49 M
        # evaluations there, docs/benchmarks.md, speed round 23)
        lows = _region_summary(0, f0, bl, arg, floor2, x2vals)
        highs = _region_summary(f1, n2, bl, arg, floor2, x2vals)
        lo_dirty = False
        hi_dirty = False
        for o in range(n_ord):
            u = order[o]
            ll, lj = LL[u], LJ[u]
            if lo_dirty:
                lows = _region_summary(0, f0, bl, arg, floor2, x2vals)
                lo_dirty = False
            if hi_dirty:
                highs = _region_summary(f1, n2, bl, arg, floor2, x2vals)
                hi_dirty = False
            # the nodes this input's pass takes: the regions it cannot change left out (at the
            # pass's ends, so that no band's piece does more work)
            pa = f0 if (lo_ok and _region_closed(u, ll, (low2 - rise[i1, u, 0]) if local else -np.inf, lows)) else 0
            pb = f1 if (hi_ok and _region_closed(u, ll, (low2 - rise[i1, u, hb]) if local else -np.inf, highs)) \
                else n2
            rowf = ll <= 0.0
            c = cost[i1, u]
            r1 = next1[i1, u]
            row = r1 * n2
            w1 = next1_w[i1, u]
            g1 = level1[i1, u]
            near = local and w1 == 0.0 and rowf
            mJ = marJ[r1]
            if near:
                b_lo = c + _below(x0 - dx, x0, inv_dx, n2, J_next, pJ, row, mJ)
                b_hi = c + _below(x2vals[n2 - 1] + dx, x0, inv_dx, n2, J_next, pJ, row, mJ)
            else:
                b_lo, b_hi = -np.inf, -np.inf
            # which nodes the row bounds and the per-node bounds (om) leave open: branch-free
            # passes over unsigned indices (no negative-index wrap-around), which LLVM vectorises
            nrow = 0
            ncr = 0
            bnd_i = 0
            bend = rband
            while pa < pb:
                # one piece of the row per band of the rise bound (one band without it)
                a0 = pa
                b0 = min(pb, bend)
                pa = b0
                dh = rise[i1, u, bnd_i] if local else 0.0
                lvb = low2 - dh if local else -np.inf    # the level's lower-limit bound, less x2
                if near:
                    # the local bound at node i on a uniform mesh: at position i + sh (sh >= the
                    # true offset)
                    sh = dh * inv_dx + 1e-8 + emesh + 1e-9
                    K = int(math.floor(sh))
                    tK = sh - K
                    s0 = rowslot[r1] * nK + (K - kmin)
                else:
                    K, tK, s0 = 0, 0.0, 0
                ia = min(max(a0, -K), b0) if near else b0
                ib = max(min(b0, n2 - 1 - K), ia) if near else b0
                for i in range(np.uint64(a0), np.uint64(ia)):
                    nrow += _mask(i, ll, lj, rowf, u, b_lo, bl, bj, arg, floor2, lvb, x2vals, om)
                if ia > a0:
                    ncr = _push_run(cr_a, cr_b, ncr, np.uint64(a0), np.uint64(ia))
                if ib > ia:
                    off = np.uint64(row + K)
                    i = ia
                    while i < ib:
                        # the block of node i: the nodes of its bw-block within f0..f1-1, or
                        # a run of nodes that no input makes feasible below f0 or from f1 on
                        # (no table)
                        if i < f0:
                            blo, bhi, col = 0, f0, -1
                        elif i < f1:
                            col = i >> bsh
                            blo = max(col << bsh, f0)
                            bhi = min((col << bsh) + bw, f1)
                        else:
                            blo, bhi, col = f1, n2, -1
                        end = min(bhi, ib)
                        if col >= 0:
                            # the block's table bound first (see the docstring); an entry of
                            # shift K covers the block's nodes whose shifted node is in the
                            # row, a superset of any piece of the block this loop takes
                            t0 = tbl[s0, col]
                            if t0 != t0:
                                lo0 = max(blo, -K)
                                t0 = _block_min(J_next, pJ, bj, bl, row + K, lo0, min(bhi, n2 - K) - lo0)
                                tbl[s0, col] = t0
                            t1 = tbl[s0 + 1, col]
                            if t1 != t1:
                                lo1 = max(blo, -K - 1)
                                t1 = _block_min(J_next, pJ, bj, bl, row + K + 1, lo1, min(bhi, n2 - K - 1) - lo1)
                                tbl[s0 + 1, col] = t1
                            lbv = (c - mJ) + ((1.0 - tK) * t0 + tK * t1) - (
                                10.0 * mJ + 1e-12 * (abs(c) + abs(t0) + abs(t1) + 1.0))
                            if lbv > 0.0:
                                nrow += end - i
                                i = end
                                continue
                        for ii in range(np.uint64(i), np.uint64(end)):
                            q = off + ii
                            bnd = c + (_cell_min(J_next[q], J_next[q + one], tK, pJ[q]) - mJ)
                            nrow += _mask(ii, ll, lj, rowf, u, bnd, bl, bj, arg, floor2, lvb, x2vals, om)
                        ncr = _push_run(cr_a, cr_b, ncr, np.uint64(i), np.uint64(end))
                        i = end
                for i in range(np.uint64(ib), np.uint64(b0)):
                    nrow += _mask(i, ll, lj, rowf, u, b_hi, bl, bj, arg, floor2, lvb, x2vals, om)
                if b0 > ib:
                    ncr = _push_run(cr_a, cr_b, ncr, np.uint64(ib), np.uint64(b0))
                bnd_i += 1
                bend += rband
            if nrow == 0:
                continue                      # no node this input's bounds leave open
            for s in range(ncr):
                ua0 = cr_a[s]
                ub0 = cr_b[s]
                a = ua0
                while a < ub0:
                    a, b = _next_run(om, a, ub0)
                    if a == ub0:
                        break
                    # _offer_run's evaluation, written out: as a call, compiled by numba's plain
                    # pipeline, it made the kernel 1.3x slower (docs/benchmarks.md, speed round 10)
                    inner_level(aux[i1, u], x2vals, tab, a, b, x2n, ok, g)
                    evals += np.int64(b - a)
                    if uniform:
                        for i2 in range(a, b):
                            jj[i2], tw[i2] = _weights_uniform(x2n[i2], x0, dx, n2)
                    else:
                        for i2 in range(a, b):
                            jj[i2], tw[i2] = _weights(x2vals, x2n[i2], uniform, x0, dx)
                    for i2 in range(a, b):
                        if not ok[i2]:
                            continue
                        j = np.uint64(row + jj[i2])
                        t = tw[i2]
                        lv = _blend(L_next, j, t, w1, un2)
                        gi = g[i2] if g[i2] > g1 else g1
                        lc = gi if gi > lv else lv
                        if lc <= 0.0:
                            jc = c + _blend(J_next, j, t, w1, un2)
                            # both feasible: cost decides, then the lower input
                            if not (bl[i2] > 0.0) and not (jc < bj[i2] or (jc == bj[i2] and u < arg[i2])):
                                continue
                        elif bl[i2] > 0.0 and (lc < bl[i2] or (lc == bl[i2] and u < arg[i2])):
                            jc = c + _blend(J_next, j, t, w1, un2)
                        else:
                            continue
                        bl[i2] = lc
                        bj[i2] = jc
                        arg[i2] = u
                        lo_dirty |= i2 < uf0
                        hi_dirty |= i2 >= uf1
                    a = b
        ubase = np.uint64(base)
        for i2 in range(np.uint64(n2)):
            out_J[ubase + i2] = bj[i2]
            out_L[ubase + i2] = bl[i2]
            out_pol[ubase + i2] = arg[i2]
        out_evals[i1] = evals
