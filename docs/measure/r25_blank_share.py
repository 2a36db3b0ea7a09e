# ruff: noqa  (a measurement script, kept as it was run; see docs/benchmarks.md, speed round 25)
# the recommended DDP's distinct steps of a cycle: the share of running-engine pairs whose M/G1 speed is out of range
# at the booked speed or at the step's start (a blanking model returns them blank at its first test), the share
# that is hard-feasible, and the share of running inputs out of the engine's torque limits at every step
# usage: python docs/measure/r25_blank_share.py <cycle>
import sys, numpy as np
from phev_cosim.validation.validate import ValidationConfig, problem_for
from phev_cosim.dp.variants import VARIANTS
import phev_cosim.model.pair as pr
pb = problem_for(ValidationConfig(cycle=sys.argv[1]), VARIANTS["recommended"], 221)
m = pb._compiled_model; par = m.par
N = pb.n_steps
v0 = pb.cycle.speed[:N]; a = pb._accel[:N]
va = np.unique(np.stack([v0, a], 1), axis=0)
v0, a = va[:, 0], va[:, 1]
dt = par[pr._DT]; K = par[pr._K]; Rt = par[pr._RTIRE]; R, S, RpS = par[pr._R], par[pr._S], par[pr._RPS]
vm = v0 + 0.5 * a * dt
wr2 = K * vm / Rt; wr2_0 = K * v0 / Rt
w_on = pb.outer_grid.values[1:]
i_w = np.maximum(pb.outer_grid.snap(w_on), 1)
wt = pb.steer_target(i_w[:, None], np.arange(1, pb.n_inputs)[None, :])   # (R, nu-1)
wb = 0.5 * (w_on[:, None] + wt)              # booked for ON2ON steered
s1 = (RpS * wb[None] - R * wr2[:, None, None]) / S
s1_0 = (RpS * w_on[None, :] - R * wr2_0[:, None]) / S
lo, hi = par[pr._M1_SMIN], par[pr._M1_SMAX]
bad_slot = (s1 < lo) | (s1 > hi)
bad_row = (s1_0 < lo) | (s1_0 > hi)
tot = bad_slot.size
print("distinct steps", len(va), "ON2ON pairs", tot, "blank by booked mg1 speed", bad_slot.mean(), "row-level (start speed)", bad_row.mean(),
      "either", (bad_slot | bad_row[:, :, None]).mean())
out, inv = pb._mechanical_unique(np.arange(0, N))
hf = out["hard_feasible"][:, 1:, 1:]
print("hard-feasible ON2ON share", hf.mean())
tab = m.tab
T_e = pb.input_torque[1, 1:]
cnt = 0; tot = 0
for r, w0 in enumerate(w_on):
    for j in range(len(T_e)):
        w = wb[r, j]
        pw, pw0, pwt = pr.polyval(tab, w), pr.polyval(tab, w0), pr.polyval(tab, wt[r, j])
        bad = T_e[j] < 0 or T_e[j] > par[pr._E_TMAX] or T_e[j] > pw or T_e[j] > pw0 or T_e[j] > pwt
        cnt += bad; tot += 1
print("engine torque blank share of ON2ON inputs", cnt / tot)
