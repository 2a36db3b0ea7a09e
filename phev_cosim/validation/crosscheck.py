"""Cross-check files for a DDP policy replayed open loop (layout of the FMI cross-check repository).

``<model>_in.csv`` holds the inputs (a step change at a time is written as two rows with the
same time stamp, the value before and the value after, so a tool that interpolates between rows
still applies piecewise-constant inputs), ``<model>_ref.csv`` the FMU's outputs at every
communication point, ``<model>_ref.opt`` the experiment (start, stop, step, tolerance).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from ddp import Solution

from ..dp.forward import predict
from ..dp.problem import PHEVProblem
from ..fmu.run import FmuRunner, run_schedule
from ..fmu.simulator import DEFAULT_H
from ..io import atomic_write_text
from .replay import fmu_switches, input_command

REF_OUTPUTS = ("soc", "omega_ce", "omega_mg1", "omega_mg2", "T_mg1", "T_mg2", "T_fb", "P_batt", "fuel_mass",
               "distance", "engine_state")


def open_loop_inputs(problem: PHEVProblem, sol: Solution, soc0: float) -> tuple[pd.DataFrame, dict]:
    """The DDP's prediction's input sequence as FMU inputs per step, and the FMU's start values."""
    df, s = predict(problem, sol, soc0)
    # the node each input was chosen at (not the speed snapped again: after a fallback they differ)
    cmds = [input_command(problem, int(i), int(u)) for i, u in zip(df["node_w"], df["input"])]
    steps = pd.DataFrame({"time": df["t_s"].to_numpy(), "v": df["v_mps"].to_numpy(),
                          "a": df["a_mps2"].to_numpy(), "engine_on": [c[0] for c in cmds],
                          "T_e_cmd": [c[1] for c in cmds]})
    if problem.speed_steps:
        steps["omega_ce_cmd"] = [c[2] for c in cmds]
    if problem.cycle.grade is not None:
        steps["grade"] = problem.cycle.grade[:len(steps)]
    start = {"soc0": s.soc0, "engine_on0": s.omega0 > 0, "omega_ce0": s.omega0, **fmu_switches(problem.variant)}
    return steps, start


def write_crosscheck(fmu_path: str | Path, steps: pd.DataFrame, start: dict, out: str | Path,
                     model: str = "PhevPowertrain", dt: float = 1.0, h: float = DEFAULT_H) -> dict[str, Path]:
    """Replay ``steps`` open loop through the FMU and write the three cross-check files."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    with FmuRunner(fmu_path, {**start, "h": h}) as r:
        ref = run_schedule(r, steps["v"].to_numpy(), steps["a"].to_numpy(), steps["engine_on"].to_numpy(),
                           steps["T_e_cmd"].to_numpy(), dt,
                           steps["omega_ce_cmd"].to_numpy() if "omega_ce_cmd" in steps else None,
                           steps["grade"].to_numpy() if "grade" in steps else None)
    # inputs: the held value of step k on [t_k, t_k+1]; at each t_k the old and the new value
    rows = []
    steered, graded = "omega_ce_cmd" in steps, "grade" in steps
    for k, r_ in enumerate(steps.itertuples(index=False)):
        t0, t1 = k * dt, (k + 1) * dt
        extra = ((r_.omega_ce_cmd,) if steered else ()) + ((r_.grade,) if graded else ())
        rows.append((t0, r_.v, r_.a, int(bool(r_.engine_on)), r_.T_e_cmd, *extra))
        rows.append((t1, r_.v + r_.a * dt, r_.a, int(bool(r_.engine_on)), r_.T_e_cmd, *extra))
    inp = pd.DataFrame(rows, columns=["time", "v", "a", "engine_on", "T_e_cmd"] + (["omega_ce_cmd"] if steered else [])
                       + (["grade"] if graded else []))
    files = {"in": out / f"{model}_in.csv", "ref": out / f"{model}_ref.csv", "opt": out / f"{model}_ref.opt"}
    atomic_write_text(files["in"], inp.to_csv(index=False, float_format="%.17g"))
    ref_out = ref.rename(columns={"t_s": "time"})[["time", *REF_OUTPUTS]]
    atomic_write_text(files["ref"], ref_out.to_csv(index=False, float_format="%.17g"))
    stop = len(steps) * dt
    atomic_write_text(files["opt"], f"StartTime, 0.0\nStopTime, {stop!r}\nStepSize, {dt!r}\nRelTol, 1e-06\n")
    atomic_write_text(out / "start_values.txt", "".join(f"{k}, {v!r}\n" for k, v in {**start, "h": h}.items()))
    return files


def simulate_crosscheck(fmu_path: str | Path, folder: str | Path, model: str = "PhevPowertrain") -> pd.DataFrame:
    """Read the cross-check files back and simulate them with ``fmpy.simulate_fmu``."""
    from fmpy import simulate_fmu
    folder = Path(folder)
    opt = dict(line.split(",", 1) for line in (folder / f"{model}_ref.opt").read_text().splitlines() if line.strip())
    start = {}
    for line in (folder / "start_values.txt").read_text().splitlines():
        k, v = (x.strip() for x in line.split(",", 1))
        start[k] = v == "True" if v in ("True", "False") else (v.strip("'") if v.startswith("'") else float(v))
    inp = pd.read_csv(folder / f"{model}_in.csv")
    reals = [c for c in inp.columns if c != "engine_on"]
    arr = np.zeros(len(inp), dtype=[(c, bool if c == "engine_on" else float) for c in inp.columns])
    for c in reals:
        arr[c] = inp[c].to_numpy()
    arr["engine_on"] = inp["engine_on"].to_numpy().astype(bool)
    res = simulate_fmu(str(fmu_path), start_time=float(opt["StartTime"]), stop_time=float(opt["StopTime"]),
                       output_interval=float(opt["StepSize"]), input=arr, start_values=start,
                       output=list(REF_OUTPUTS))
    return pd.DataFrame(res)
