# ruff: noqa  (a measurement script, kept as it was run; see docs/benchmarks.md, speed round 20)
# What the level-set kernel's working arrays cost to allocate: twenty arrays of n2 (or nu) elements per outer node, as
# the kernel allocates them (np.full / np.zeros / np.empty inside a prange body), against the same fills into rows
# allocated once per call; ns per outer node, on numba's threads.
# usage: NUMBA_THREADING_LAYER=omp python docs/measure/alloc_rows.py <n2> <nu> <outer nodes> <calls>
import sys, time
import numba
import numpy as np
numba.set_num_threads(2)


@numba.njit(parallel=True, cache=False)
def per_node(n1, n2, nu, out):
    for i in numba.prange(n1):
        a0 = np.zeros(n2, np.bool_); a1 = np.empty(nu); a2 = np.empty(nu); a3 = np.empty(nu); a4 = np.empty(nu, np.int64)
        a5 = np.full(n2, np.inf); a6 = np.full(n2, np.inf); a7 = np.zeros(n2, np.int64); a8 = np.zeros(n2, np.int64)
        a9 = np.zeros(n2); a10 = np.empty(n2); a11 = np.empty(n2, np.bool_); a12 = np.empty(n2)
        a13 = np.empty(n2 // 2 + 1, np.int64); a14 = np.empty(n2 // 2 + 1, np.int64); a15 = np.empty(n2 // 2 + 1, np.int64)
        a16 = np.empty(n2 // 2 + 1, np.int64); a17 = np.ones(n2, np.bool_); a18 = np.empty(n2 + 1, np.uint64)
        a19 = np.empty(n2 + 1, np.uint64)
        a1[0] = a2[0] = a3[0] = 1.0; a4[0] = 1; a10[0] = a12[0] = 1.0; a11[0] = True
        a13[0] = a14[0] = a15[0] = a16[0] = 1; a18[0] = a19[0] = 1
        out[i] = (a0[1] + a1[0] + a2[0] + a3[0] + a4[0] + a5[1] + a6[1] + a7[1] + a8[1] + a9[1] + a10[0] + a11[0] + a12[0]
                  + a13[0] + a14[0] + a15[0] + a16[0] + a17[1] + a18[0] + a19[0])


@numba.njit(parallel=True, cache=False)
def per_call(n1, n2, nu, out):
    nt = numba.get_num_threads()
    p = (n2 // 64 + 2) * 64
    pu = (nu // 64 + 2) * 64
    F = np.empty((nt, 6, p)); I = np.empty((nt, 8, p), np.int64); B = np.empty((nt, 3, p), np.bool_); U = np.empty((nt, 4, pu))
    for i in numba.prange(n1):
        t = numba.get_thread_id()
        a0 = B[t, 0]; a0[:n2] = False
        a5 = F[t, 0]; a5[:n2] = np.inf
        a6 = F[t, 1]; a6[:n2] = np.inf
        a7 = I[t, 0]; a7[:n2] = 0
        a8 = I[t, 1]; a8[:n2] = 0
        a9 = F[t, 2]; a9[:n2] = 0.0
        a17 = B[t, 1]; a17[:n2] = True
        a1 = U[t, 0]; a1[0] = 1.0
        out[i] = a0[1] + a5[1] + a6[1] + a7[1] + a8[1] + a9[1] + a17[1] + a1[0] + F[t, 3, 0] * 0 + I[t, 2, 0] * 0 + B[t, 2, 0] * 0


n2, nu, n1, calls = (int(x) for x in sys.argv[1:5])
out = np.empty(n1)
for f in (per_node, per_call):
    f(n1, n2, nu, out)
for rnd in range(3):
    for f in (per_node, per_call):
        t0 = time.perf_counter()
        for _ in range(calls):
            f(n1, n2, nu, out)
        dt = time.perf_counter() - t0
        print(f"round {rnd} {f.__name__}: {dt / (calls * n1) * 1e9:.0f} ns per outer node (wall, 2 threads)", flush=True)
