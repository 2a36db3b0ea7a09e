"""Thesis Case Study 2 (Table 4.4): engine always on, three variables (T_e meshed; T_mg1 follows
from the power balance 3.10) against four (T_e and T_mg1 both meshed), on the same mesh.

Both are :class:`ddp.SeparableProblem`s over (engine speed, SOC) with the battery part of
:mod:`phev_cosim.dp.problem`; the engine-speed mesh has no "off" node.
"""
from __future__ import annotations

import numpy as np
import pandas as pd

from ddp import Grid, Stage, buffered_linspace

from ..model.cycles import DriveCycle
from ..model.params import Params, mpg
from ..model.powertrain import ON2ON, ModelOptions, ddp_four_variable_step, ddp_mechanical_step
from .problem import INFEASIBLE_COST, LBFT, MeshSpec, inner_numpy, pack_tables, soc_mesh
from .variants import THESIS

T_MG1_MESH = 65.0   # N*m, A.2's trq_mg1_mesh = +-65


class AlwaysOnProblem:
    """Engine always on; ``n_tmg1=None`` is the three-variable model, else the four-variable one."""

    infeasible_cost = INFEASIBLE_COST
    level_set = False
    inner_numpy = staticmethod(inner_numpy)

    def __init__(self, params: Params, cycle: DriveCycle, n_w: int = 50, n_s: int = 201, n_te: int = 40,
                 n_tmg1: int | None = None, options: ModelOptions | None = None):
        self.params, self.cycle = params, cycle
        self.options = THESIS.options() if options is None else options
        e = params.engine
        self.outer_grid = Grid.from_values(buffered_linspace(e.omega_min, e.omega_max, n_w, 3),
                                           exact=(e.omega_min, e.omega_max))
        self.inner_grid = soc_mesh(params, MeshSpec(n_s=n_s))
        self.d_soc = float(self.inner_grid.dx)
        self.te = np.linspace(0.0, 78 * LBFT, n_te)
        self.tmg1 = None if n_tmg1 is None else np.linspace(-T_MG1_MESH, T_MG1_MESH, n_tmg1)
        self.n_inputs = n_te if n_tmg1 is None else n_te * n_tmg1
        self.n_steps = cycle.n_samples - 1
        self.dt = cycle.dt
        w = self.outer_grid.values[:, None]
        if self.tmg1 is None:
            self._args = (np.broadcast_to(w, (n_w, n_te)), np.broadcast_to(self.te[None, :], (n_w, n_te)))
        else:
            te, tm = np.meshgrid(self.te, self.tmg1, indexing="ij")
            self._args = (np.broadcast_to(w, (n_w, te.size)), np.broadcast_to(te.ravel()[None, :], (n_w, te.size)),
                          np.broadcast_to(tm.ravel()[None, :], (n_w, te.size)))
        self._accel = cycle.accel

    @property
    def inner_numba(self):
        from .pack_kernels import pack_row
        return pack_row

    def mechanical(self, k: int):
        v, a = self.cycle.speed[k], self._accel[k]
        g = 0.0 if self.cycle.grade is None else self.cycle.grade[k]
        if self.tmg1 is None:
            w, te = self._args
            return ddp_mechanical_step(self.params, ON2ON, w, te, v, a, self.dt, self.options, grade=g)
        w, te, tm = self._args
        return ddp_four_variable_step(self.params, w, te, tm, v, a, self.dt, self.options, grade=g)

    def stage(self, k: int) -> Stage:
        m = self.mechanical(k)
        shape = m.feasible.shape
        return Stage(cost=np.ascontiguousarray(m.fuel_g * self.params.grams_to_gallons, dtype=float),
                     feasible=np.ascontiguousarray(m.feasible), valid=np.ones(shape, bool),
                     next1=self.outer_grid.snap(m.omega_ce_next),
                     aux=np.stack([m.P_batt, np.zeros(shape)], axis=-1))

    def inner_tables(self) -> np.ndarray:
        return pack_tables(self.params, self.inner_grid, self.dt)

    def terminal_cost(self) -> np.ndarray:
        return np.zeros(len(self.outer_grid) * len(self.inner_grid))

    def metadata(self) -> dict:
        return {"problem": "always-on", "variables": 3 if self.tmg1 is None else 4, "cycle": self.cycle.name,
                "mesh": [len(self.outer_grid), len(self.inner_grid), len(self.te),
                         0 if self.tmg1 is None else len(self.tmg1)], "params_sha256": self.params.sha256}


def case_study_2(params: Params, cycle: DriveCycle, window: tuple[int, int], full_cycle: bool = True,
                 engines: tuple[str, ...] = ("numba", "numpy"), memory_budget: int = 2 << 30) -> pd.DataFrame:
    """Table 4.4 on this machine: seconds per step of both formulations on the same mesh
    (50 w x 201 SOC x 40 T_e [x 41 T_mg1]), and, with ``full_cycle``, the fuel each finds."""
    import time

    from ddp import rollout, solve
    rows = []
    for n_tmg1 in (None, 41):
        for engine in engines:
            prob = AlwaysOnProblem(params, cycle.window(*window), n_tmg1=n_tmg1)
            # warm-up: numba compiles the kernel for these argument types outside the timing
            solve(AlwaysOnProblem(params, cycle.window(window[0], window[0] + 3), n_s=41, n_te=4,
                                  n_tmg1=None if n_tmg1 is None else 3), engine=engine)
            t0 = time.perf_counter()
            solve(prob, engine=engine, memory_budget=memory_budget)
            gamma = (time.perf_counter() - t0) / prob.n_steps
            row = {"variables": 3 if n_tmg1 is None else 4, "engine": engine, "inputs": prob.n_inputs,
                   "gamma_s_per_step": gamma}
            if full_cycle and engine == engines[0]:
                full = AlwaysOnProblem(params, cycle, n_tmg1=n_tmg1)
                sol = solve(full, engine=engine)
                for soc0 in (0.3, 0.8):
                    r = rollout(full, sol, soc0)
                    fuel = float(r.cost.sum())
                    row[f"fuel_gal_from_{soc0}"] = fuel
                    row[f"final_soc_from_{soc0}"] = float(full.inner_grid.values[r.i2[-1]])
                    row[f"mpg_from_{soc0}"] = mpg(cycle.distance_mi, fuel)
            rows.append(row)
    return pd.DataFrame(rows)
