# ruff: noqa  (a measurement script, kept as it was run; see docs/benchmarks.md, speed round 32)
# how much looser the square-root-free rise bound is than the corner bound: the pack current at the band's corner over
# the power over the voltage, for every hard-feasible pair of a full WLTC 3b at 221 SOC points
# usage: python docs/measure/r32_rise_slack.py
import numpy as np, numba
from phev_cosim.validation.validate import ValidationConfig, problem_for
from phev_cosim.dp.variants import VARIANTS
pb = problem_for(ValidationConfig(cycle="wltc_3b"), VARIANTS["recommended"], 221)
tab = pb._pack_tab
vmax, vmin, rdis, rch = pb._rise_extremes
print("bands", len(vmax), vmax, vmin, rdis, rch, "dtq", tab[0,3])
Ps = []
for c0 in range(0, pb.n_steps, 64):
    o, inv = pb._mechanical_unique(np.arange(c0, min(c0 + 64, pb.n_steps)))
    P = o["P_batt"][o["hard_feasible"]]
    Ps.append(P)
P = np.concatenate(Ps)
print("pairs", P.size, "P range", P.min(), P.max(), "quantiles", np.quantile(P, [0.01, 0.1, 0.5, 0.9, 0.99]))
for b in range(len(vmax)):
    d = P[P > 0]; c = P[P < 0]
    Id = 2*d/(vmax[b] + np.sqrt(np.maximum(vmax[b]**2 - 4*rdis[b]*d, 0)))
    Ic = 2*c/(vmin[b] + np.sqrt(vmin[b]**2 - 4*rch[b]*c))
    rd = Id / (d / vmax[b]); rc = (c / vmin[b]) / Ic
    print(b, "discharge I/(P/V): median", np.median(rd), "p99", np.quantile(rd, .99), "max", rd.max(),
          "| charge (P/V)/I: median", np.median(rc), "p99", np.quantile(rc, .99), "max", rc.max())
