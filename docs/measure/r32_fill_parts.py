# ruff: noqa  (a measurement script, kept as it was run; see docs/benchmarks.md, speed round 32)
# the table fill over every stage chunk of a cycle at 221 SOC points with parts of the pair model taken out of its SOURCE
# (NOT exact: only where the fill's time goes): M/G1's look-up, M/G2's, both, or everything after the blank tests;
# the copies are written beside the package's modules for the run and deleted after it
# usage: NUMBA_THREADING_LAYER=omp python docs/measure/r32_fill_parts.py <variant> <cycle> <rounds>   (from the clone's folder)
import sys, time, importlib, pathlib, numpy as np, numba
numba.set_num_threads(2)
root = pathlib.Path(__file__).resolve().parents[2] / "phev_cosim"
src_p = (root / "model/pair.py").read_text()
src_k = (root / "dp/pair_kernels.py").read_text()
E1 = "eta1, _ = lookup_at(tab, MG1, i1, wi1, in1, T_mg1, rule, par[_EFF_OUT])"
E2 = "    eta2, _ = lookup_at(tab, MG2, i2, w2, in2, T_mg2, rule, par[_EFF_OUT])\n    PE1"
BL = "    # electric powers (thesis 2.2, 2.6; formulation §5)\n"
assert E1 in src_p and E2 in src_p and BL in src_p
V = {
 "base": src_p,
 "noMG1": src_p.replace(E1, "eta1 = 0.9 + 0.0 * T_mg1"),
 "noMG2": src_p.replace(E2, "    eta2 = 0.9 + 0.0 * T_mg2\n    PE1"),
 "noLU": src_p.replace(E1, "eta1 = 0.9 + 0.0 * T_mg1").replace(E2, "    eta2 = 0.9 + 0.0 * T_mg2\n    PE1"),
 "early": src_p.replace(BL, BL + "    return (T_mg1 * omega_s1, fuel * dt, T_star, w_next, T_mg2, True, True, case == OFF2ON)\n"),
}
mods = {}
for k, s in V.items():
    (root / f"model/_px_{k}.py").write_text(s)
    (root / f"dp/_kx_{k}.py").write_text(src_k.replace("from ..model import pair, powertrain", f"from ..model import _px_{k} as pair, powertrain"))
    mods[k] = importlib.import_module(f"phev_cosim.dp._kx_{k}")
try:
    from phev_cosim.validation.validate import ValidationConfig, problem_for
    from phev_cosim.dp.variants import VARIANTS
    import phev_cosim.dp.pair_kernels as PK
    orig = PK.stage_tables
    pb = problem_for(ValidationConfig(cycle=sys.argv[2]), VARIANTS[sys.argv[1]], 221)
    N = pb.n_steps
    def run(k):
        PK._fill = mods[k]._fill
        t = time.perf_counter()
        for c0 in range(0, N, 64):
            pb._mechanical_unique(np.arange(c0, min(c0 + 64, N)))
        return time.perf_counter() - t
    for k in V: run(k)
    T = {k: [] for k in V}
    for r in range(int(sys.argv[3])):
        ks = list(V) if r % 2 == 0 else list(V)[::-1]
        for k in ks: T[k].append(run(k))
    for k in T: print(k, [round(x, 3) for x in T[k]], "median/base", round(float(np.median(np.array(T[k]) / np.array(T["base"]))), 3), flush=True)
finally:
    for k in V:
        (root / f"model/_px_{k}.py").unlink(); (root / f"dp/_kx_{k}.py").unlink()
