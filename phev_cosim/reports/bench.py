"""Benchmark of the DDP solver: full-cycle solves of every variant and engine, in one run.

Each case is one full solve of the cycle as ``validate`` runs it (per-step feasibility kept; J and
L of every step for a level-set variant), in a fresh child process so that its peak RSS is its
own (the kernels come from numba's disk cache, compiled before the timings). Cases run in
alternating order within each repetition, so that the machine's load hits all of them alike;
ratios are taken within a repetition and the median reported. In the same run, a floor
micro-kernel (a square root, a few multiply-adds, a round to an index and a gather from a table
of the size of the cost-to-go: the least work a (state, input) pair needs) measures what this
machine does per element, and the thesis's seconds per step (B.2) give the ratio to the thesis.
"""
from __future__ import annotations

import math
import resource
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from multiprocessing import get_context

import numba
import numpy as np
import pandas as pd

from ..dp.variants import INTERP, STEER, THESIS, Variant
from ..model.cycles import DriveCycle
from ..model.params import Params
from .study import THESIS_B2

#: the variants the benchmark times, each under its own name
BENCH_VARIANTS: tuple[Variant, ...] = (THESIS, INTERP, INTERP.with_switches(interpolation="soc+omega"), STEER)
DEFAULT_POINTS = (221, 621, 1621, 4001, 10001)


@dataclass(frozen=True)
class Case:
    variant: Variant
    engine: str
    n_s: int


def _solve_case(args) -> dict:
    """One full solve in this (child) process: wall, stage and kernel seconds, pairs, peak RSS."""
    params, cycle, case = args
    from ddp import solve

    from ..dp.problem import MeshSpec
    v = case.variant
    prob = v.problem(params, cycle, MeshSpec(n_s=case.n_s))
    warm = v.problem(params, cycle.window(0, 3), MeshSpec(n_s=41))
    solve(warm, engine=case.engine, store_feasible=True, store_all_c2g=warm.level_set)   # load/compile kernels
    rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    t0 = time.perf_counter()
    sol = solve(prob, engine=case.engine, store_feasible=True, store_all_c2g=prob.level_set)
    wall = time.perf_counter() - t0
    m = sol.meta
    return {"variant": v.name, "engine": case.engine, "soc_points": case.n_s, "solve_s": wall,
            "stage_s": m["seconds_stage"], "kernel_s": m["seconds_kernel"], "steps": m["n_steps"],
            "pairs": m["pairs_total"], "pairs_evaluated": m["pairs_evaluated"],
            "peak_rss_MiB": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
            "rss_before_MiB": rss0 / 1024, "solution_MiB": sol.nbytes / 2**20}


@numba.njit(parallel=True, error_model="numpy", cache=True)
def _floor_kernel(x2, p, table, steps):
    """The least work of one step, laid out as the solver's: for each outer node (in parallel)
    and each input, a pass over the inner nodes with a square root, a few multiply-adds, a round
    to an index, a gather from a cost-to-go-sized table and a running minimum."""
    n1, nu = p.shape
    n2 = x2.shape[0]
    m = table.shape[0]
    total = 0.0
    for k in range(steps):
        acc = np.zeros(n1)
        for i1 in numba.prange(n1):
            best = np.full(n2, np.inf)
            for u in range(nu):
                pu = p[i1, u] + k
                for i2 in range(n2):
                    x = np.sqrt(x2[i2] * x2[i2] + 4.0 * pu)
                    j = int(math.floor(x * 7.5 + 0.5))
                    j = j if j < m else m - 1
                    v = table[j] + 0.5 * x
                    best[i2] = v if v < best[i2] else best[i2]
            acc[i1] = best.sum()
        total += acc.sum()
    return total


def floor_ns_per_element(n_s: int = 1621, steps: int = 100) -> float:
    """The floor micro-kernel: ns per (state, input) pair on all threads, over ``steps`` steps of
    50 x 51 x ``n_s`` pairs, after compilation."""
    rng = np.random.default_rng(0)
    x2, p, table = rng.random(n_s) * 400, rng.random((50, 51)), rng.random(50 * n_s)
    _floor_kernel(x2[:50], p[:2], table, 1)
    t0 = time.perf_counter()
    _floor_kernel(x2, p, table, steps)
    return (time.perf_counter() - t0) / (50 * 51 * n_s * steps) * 1e9


def cases_for(points, variants=BENCH_VARIANTS, engines=("numba", "numpy"), numpy_max: int = 621) -> list[Case]:
    """Every variant and engine at every mesh; the array (numpy) engine only up to ``numpy_max``
    SOC points (it takes minutes per solve beyond)."""
    return [Case(v, e, n) for n in points for v in variants for e in engines if e == "numba" or n <= numpy_max]


def run_bench(params: Params, cycle: DriveCycle, cases: list[Case], reps: int = 1,
              progress: bool = True, at_once: int = 1) -> tuple[pd.DataFrame, float]:
    """All cases, ``reps`` times in alternating order, each in a fresh process; plus the floor.
    ``at_once`` > 1 runs that many cases side by side (a smoke test: their times then share the
    cores and are not to be read)."""
    floor = floor_ns_per_element()
    jobs = [(r, c) for r in range(reps) for c in (cases if r % 2 == 0 else cases[::-1])]
    rows = []
    ctx = get_context("spawn")
    with ProcessPoolExecutor(max(1, at_once), mp_context=ctx, max_tasks_per_child=1) as ex:
        futs = [ex.submit(_solve_case, (params, cycle, c)) for _, c in jobs]
        it = zip(jobs, futs)
        if progress:
            from tqdm.auto import tqdm
            it = tqdm(it, total=len(jobs), desc="bench", unit="solve")
        for (r, _), f in it:
            rows.append({"rep": r, **f.result()})
    df = pd.DataFrame(rows)
    df["ns_per_pair"] = df["kernel_s"] / df["pairs"] * 1e9
    df["ns_per_evaluated_pair"] = df["kernel_s"] / df["pairs_evaluated"].clip(lower=1) * 1e9
    df["pruned_share"] = 1.0 - df["pairs_evaluated"] / df["pairs"]
    # the rest of a solve: chiefly writing the per-step storage (policy, J, L) into fresh memory
    df["other_s"] = df["solve_s"] - df["stage_s"] - df["kernel_s"]
    df["gamma_s_per_step"] = df["solve_s"] / df["steps"]
    df["thesis_gamma"] = [THESIS_B2.get(n, (np.nan,) * 3)[2] if cycle.name == "udds" else np.nan
                          for n in df["soc_points"]]
    df["speedup_vs_thesis"] = df["thesis_gamma"] / df["gamma_s_per_step"]
    base = df[(df["variant"] == THESIS.name) & (df["engine"] == "numba")].set_index(["rep", "soc_points"])["solve_s"]
    df["ratio_to_thesis"] = [s / base.get((r, n), np.nan) for r, n, s in zip(df["rep"], df["soc_points"], df["solve_s"])]
    df["floor_ns_per_element"] = floor
    return df, floor


def bench_markdown(df: pd.DataFrame, floor: float, command: str, machine: str, cycle: str) -> str:
    g = df.groupby(["soc_points", "variant", "engine"], sort=False).agg(
        solve_s=("solve_s", "median"), stage_s=("stage_s", "median"), kernel_s=("kernel_s", "median"),
        other_s=("other_s", "median"), ratio=("ratio_to_thesis", "median"), ratio_max=("ratio_to_thesis", "max"),
        ns_pair=("ns_per_pair", "median"), ns_eval=("ns_per_evaluated_pair", "median"),
        pruned=("pruned_share", "median"), rss=("peak_rss_MiB", "max"), sol=("solution_MiB", "max"),
        speedup=("speedup_vs_thesis", "median")).reset_index()
    reps = df["rep"].nunique()
    L = [f"Command: `{command}`", "", f"Machine: {machine}", "",
         f"Full {cycle} solves as `validate` runs them (per-step feasibility; J and L of every step for the "
         f"level-set variants), n_w = n_T = 50, each in a fresh process; medians over {reps} repetition(s) in "
         f"alternating order. Floor micro-kernel in the same run: **{floor:.2f} ns per element** on all threads. "
         "\"other\" is the rest of a solve, chiefly writing each step's policy (and J and L) into the "
         "solution's storage, memory the process touches for the first time.", "",
         "| SOC pts | variant | engine | solve (s) | model (s) | kernel (s) | other (s) | x thesis variant "
         "| ns/pair (all) | ns/pair (evaluated) | pruned | peak RSS (MiB) | solution (MiB) | speed-up vs thesis B.2 |",
         "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in g.to_dict("records"):
        sp = f"{r['speedup']:.0f}x" if np.isfinite(r["speedup"]) else "-"
        ratio = f"{r['ratio']:.2f}" + (f" (worst {r['ratio_max']:.2f})" if reps > 1 else "")
        L.append(f"| {r['soc_points']} | {r['variant']} | {r['engine']} | {r['solve_s']:.2f} | {r['stage_s']:.2f} | "
                 f"{r['kernel_s']:.2f} | {r['other_s']:.2f} | {ratio} | {r['ns_pair']:.3f} | {r['ns_eval']:.2f} | {r['pruned']:.1%} | "
                 f"{r['rss']:.0f} | {r['sol']:.0f} | {sp} |")
    return "\n".join(L) + "\n"


def bench_plot(df: pd.DataFrame, path) -> None:
    import matplotlib.pyplot as plt

    from ..io import atomic_savefig
    fig, ax = plt.subplots(1, 2, figsize=(11, 4))
    for (v, e), g in df.groupby(["variant", "engine"], sort=False):
        g = g.groupby("soc_points")["solve_s"].median()
        ax[0].loglog(g.index, g.values, "-o", label=f"{v} ({e})")
    th = pd.Series({n: v[2] * 1369 for n, v in THESIS_B2.items()})
    ax[0].loglog(th.index, th.values, "k:o", label="thesis B.2 (MATLAB, 2012)")
    ax[0].set(xlabel="SOC points", ylabel="full UDDS solve (s)", title="Solve time against the SOC mesh")
    n = df[df["engine"] == "numba"]
    for v, g in n.groupby("variant", sort=False):
        g = g.groupby("soc_points")["pruned_share"].median()
        ax[1].semilogx(g.index, 100 * g.values, "-o", label=v)
    ax[1].set(xlabel="SOC points", ylabel="pairs pruned (%)", title="Share of (state, input) pairs never evaluated")
    for a in ax:
        a.grid(True, which="both", alpha=0.3)
        a.legend(fontsize=8)
    fig.tight_layout()
    atomic_savefig(fig, path, dpi=110)
    plt.close(fig)


def case_study_2_markdown(cs: pd.DataFrame) -> str:
    """Table 4.4 on this machine (:func:`phev_cosim.dp.case_study2.case_study_2`), as Markdown."""
    def f(r, k, fmt):
        return format(r[k], fmt) if k in r and r[k] == r[k] else "-"
    lines = ["", "Case Study 2 (Table 4.4 mesh: 50 w x 201 SOC x 40 T_e [x 41 T_mg1], engine always on):", "",
             "| variables | engine | inputs | gamma (s/step) | fuel from 0.3 (gal) | final SOC from 0.3 | mpg from 0.3 "
             "| fuel from 0.8 (gal) | final SOC from 0.8 |", "|---|---|---|---|---|---|---|---|---|"]
    for r in cs.to_dict("records"):
        lines.append(f"| {r['variables']} | {r['engine']} | {r['inputs']} | {r['gamma_s_per_step']:.4f} | "
                     f"{f(r, 'fuel_gal_from_0.3', '.4f')} | {f(r, 'final_soc_from_0.3', '.4f')} | "
                     f"{f(r, 'mpg_from_0.3', '.1f')} | {f(r, 'fuel_gal_from_0.8', '.4f')} | {f(r, 'final_soc_from_0.8', '.4f')} |")
    g = cs.set_index(["variables", "engine"])["gamma_s_per_step"]
    for e in sorted(set(cs["engine"])):
        lines.append(f"\nTime ratio four/three variables ({e}): {g[(4, e)] / g[(3, e)]:.1f}x "
                     f"(thesis: 12.7474/0.4779 = 26.7x)")
    return "\n".join(lines) + "\n"
