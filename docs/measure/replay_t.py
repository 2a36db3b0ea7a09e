# ruff: noqa  (a measurement script, kept as it was run; see docs/benchmarks.md, speed rounds 9 and 16)
# one closed-loop UDDS replay with its prediction, per DDP and SOC_0, alone in one process (reps after a warm-up)
# usage: PYTHONPATH=<checkout> python docs/measure/replay_t.py [reps]
import statistics, sys, time, tempfile, os
from phev_cosim import load_params, load_cycle
from phev_cosim.dp.variants import VARIANTS
from phev_cosim.dp.problem import MeshSpec
from phev_cosim.dp.forward import predict
from phev_cosim.validation.replay import replay
from phev_cosim.fmu.run import FmuRunner
from phev_cosim.fmu.build import build_fmu
from ddp import solve
p = load_params(); cyc = load_cycle("udds")
fmu = os.path.join(tempfile.mkdtemp(), "PhevPowertrain.fmu"); build_fmu(fmu)
reps = int(sys.argv[1]) if len(sys.argv) > 1 else 3
for name in ("thesis", "recommended"):
    prob = VARIANTS[name].problem(p, cyc, MeshSpec(n_s=221))
    sol = solve(prob, store_all_c2g=prob.level_set, store_feasible=not prob.level_set)
    with FmuRunner(fmu) as runner:
        for soc0 in (0.3, 0.8):
            t = []
            for r in range(reps + 1):
                t0 = time.perf_counter(); pred = predict(prob, sol, soc0)
                res = replay(prob, sol, runner, soc0, prediction=pred)
                if r: t.append(time.perf_counter() - t0)
            print(f"{name} SOC_0 {soc0}: median {statistics.median(t):.2f} s (min {min(t):.2f}, max {max(t):.2f})", flush=True)
