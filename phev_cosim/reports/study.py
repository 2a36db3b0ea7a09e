"""The SOC-mesh study of Case Study 3 (thesis 4.2.3, B.2): one solve per mesh, two forward passes."""
from __future__ import annotations

import time
from pathlib import Path

import pandas as pd

from ddp import solve

from ..dp.forward import predict
from ..dp.problem import MeshSpec
from ..dp.variants import THESIS, Variant
from ..model.cycles import DriveCycle
from ..model.params import Params

#: Thesis B.2 (UDDS, n_w = 50, n_T = 50): SOC points -> (final SOC from 0.8, mpg from 0.3, s/step).
THESIS_B2 = {
    221: (0.7025, 352.115, 0.6192), 421: (0.6050, 194.815, 1.1943), 621: (0.5733, 134.297, 1.7887),
    821: (0.5656, 113.64, 2.3805), 1021: (0.5615, 103.02, 2.9581), 1221: (0.55708, 96.15, 3.5435),
    1421: (0.54857, 89.29, 4.1233), 1621: (0.54875, 86.67, 4.6590),
}


def soc_mesh_study(params: Params, cycle: DriveCycle, soc_points: list[int], engine: str = "numba",
                   variant: Variant = THESIS, n_w: int = 50, n_T: int = 50,
                   memory_budget: int | None = None, progress: bool = False) -> pd.DataFrame:
    """Final SOC from 0.8 and mpg from 0.3 per SOC mesh, beside the thesis's B.2 values."""
    rows = []
    for n_s in soc_points:
        prob = variant.problem(params, cycle, MeshSpec(n_w=n_w, n_s=n_s, n_T=n_T))
        t0 = time.perf_counter()
        sol = solve(prob, engine=engine, memory_budget=memory_budget, progress=progress, store_all_c2g=prob.level_set)
        t_solve = time.perf_counter() - t0
        _, hi = predict(prob, sol, 0.8)
        _, lo = predict(prob, sol, 0.3)
        th = THESIS_B2.get(n_s, (float("nan"),) * 3) if cycle.name == "udds" else (float("nan"),) * 3
        rows.append({
            "soc_points": n_s, "d_soc": prob.d_soc,
            "soc_final_from_0.8": hi.soc_final, "thesis_soc_final": th[0],
            "soc_final_diff": hi.soc_final - th[0],
            # a forward pass without a feasible path: no fuel economy to report
            "mpg_from_0.3": lo.mpg if lo.feasible else float("nan"), "thesis_mpg": th[1],
            "mpg_rel_diff": (lo.mpg / th[1] - 1) if lo.feasible else float("nan"),
            "feasible_from_0.3": lo.feasible, "feasible_from_0.8": hi.feasible,
            "starts_from_0.3": lo.engine_starts, "free_steps_from_0.3": lo.free_steps,
            "free_steps_from_0.8": hi.free_steps,
            "solve_s": t_solve, "s_per_step": t_solve / prob.n_steps, "thesis_s_per_step": th[2],
        })
    return pd.DataFrame(rows)


def study_markdown(df: pd.DataFrame, command: str, machine: str) -> str:
    """The study table as Markdown with the command and machine that made it."""
    lines = [
        "| SOC points | d_SOC | final SOC from 0.8 | thesis | diff | mpg from 0.3 | thesis | rel. diff | starts (0.3) "
        "| free steps (0.3) | solve s | s/step | thesis s/step |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for d in df.to_dict("records"):
        mpg = (f"{d['mpg_from_0.3']:.1f} | {d['thesis_mpg']:.1f} | {d['mpg_rel_diff']:+.1%}" if d["feasible_from_0.3"]
               else f"no feasible path | {d['thesis_mpg']:.1f} | -")
        lines.append(
            f"| {d['soc_points']} | {d['d_soc']:.3g} | {d['soc_final_from_0.8']:.4f} | {d['thesis_soc_final']:.4f} | "
            f"{d['soc_final_diff']:+.4f} | {mpg} | "
            f"{d['starts_from_0.3']} | {d['free_steps_from_0.3']} | {d['solve_s']:.1f} | {d['s_per_step']:.4f} | "
            f"{d['thesis_s_per_step']:.3f} |")
    return "\n".join([f"Command: `{command}`", "", f"Machine: {machine}", "", *lines, ""])


def write_study(df: pd.DataFrame, out: Path, command: str, machine: str) -> None:
    out.mkdir(parents=True, exist_ok=True)
    from ..io import atomic_write_text
    atomic_write_text(out / "soc_mesh_study.csv", df.to_csv(index=False))
    atomic_write_text(out / "soc_mesh_study.md", study_markdown(df, command, machine))
