# ruff: noqa  (a measurement script, kept as it was run; see docs/benchmarks.md, speed round 25)
# the stage fields of every stage chunk of UDDS at 221 SOC points, for the thesis variant and the recommended DDP: their
# table shapes and three rounds of _stage_fields
# usage: NUMBA_THREADING_LAYER=omp python docs/measure/r25_fields.py
import sys, time, numpy as np, numba
numba.set_num_threads(2)
from phev_cosim.validation.validate import ValidationConfig, problem_for
from phev_cosim.dp.variants import VARIANTS
for var in ("thesis", "recommended"):
    pb = problem_for(ValidationConfig(cycle="udds"), VARIANTS[var], 221)
    N = pb.n_steps
    chunks = [pb._mechanical_unique(np.arange(c0, min(c0 + 64, N)))[0] for c0 in range(0, N, 64)]
    print(var, "rows", sum(c["P_batt"].shape[0] for c in chunks), chunks[0]["P_batt"].shape, {k: (v.dtype, v.flags.c_contiguous) for k, v in chunks[0].items()})
    for r in range(3):
        t = time.perf_counter()
        for c in chunks:
            pb._stage_fields(c, pb.input_case, pb.input_valid)
        print(var, "fields", round(time.perf_counter() - t, 3))
