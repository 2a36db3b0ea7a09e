"""Backward recursion over a separable problem (thesis 3.1, A.1, A.4)."""
from __future__ import annotations

import platform
import resource
import time
from pathlib import Path
from typing import Literal

import numpy as np

from . import __version__
from .engines.numpy_engine import step_numpy, step_numpy_level
from .memory import PartitionPlan, default_budget, plan_partitions
from .problem import SeparableProblem
from .solution import Solution, policy_dtype
from .steps import WINDOW_BYTES, RowFile, StepStore, fresh_array

ENGINES = ("numba", "numpy")


def _rss_peak_bytes() -> int:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024


def storage_bytes(problem: SeparableProblem, store_all_c2g: bool = False, store_feasible: bool = False) -> int:
    """Bytes of a solve's per-step storage (what :func:`solve` holds in memory, or streams):
    the policy, and as asked J (float32) and L (16-bit) of ``n_steps + 1`` steps and the
    feasibility bits."""
    n_states = len(problem.outer_grid) * len(problem.inner_grid)
    N = problem.n_steps
    out = N * n_states * policy_dtype(problem.n_inputs).itemsize
    if store_all_c2g:
        out += (N + 1) * n_states * (6 if problem.level_set else 4)
    if store_feasible:
        out += N * ((n_states + 7) // 8)
    return out


def solve(problem: SeparableProblem, engine: Literal["numba", "numpy"] = "numba",
          memory_budget: int | None = None, store_all_c2g: bool = False, progress: bool = False,
          store_feasible: bool = False, stream_to: str | Path | None = None) -> Solution:
    """Solve ``problem`` backwards from its terminal cost.

    Parameters
    ----------
    engine : "numba" (fused parallel kernel) or "numpy" (the thesis's partitioned arrays)
    memory_budget : bytes for storage plus one partition (default: half the available RAM)
    store_all_c2g : keep the cost-to-go of every step (float32) in the solution (and, for an
        interpolating problem, the level of every step, which its forward pass needs)
    store_feasible : keep, per step, which states have a cost-to-go below the penalty (1 bit each)
    progress : show a progress bar over time steps (with the time left)
    stream_to : a folder (made if needed; it should hold nothing else) to stream the per-step
        policy, cost-to-go, level and feasibility into, as ``.npy`` files written one window of
        steps at a time (:class:`~ddp.steps.RowFile`), instead of holding them in memory: for
        drives whose storage does not fit. The numbers are the same either way; ``Solution.save``
        to a folder path then moves these files into the solution folder.
    """
    if engine not in ENGINES:
        raise ValueError(f"engine: expected one of {ENGINES}, got {engine!r}")
    n1, n2, nu, N = len(problem.outer_grid), len(problem.inner_grid), problem.n_inputs, problem.n_steps
    n_states = n1 * n2
    pdt = policy_dtype(nu)
    interpolate = bool(problem.level_set)
    n_bytes_bits = (n_states + 7) // 8
    stream = stream_to is not None
    storage = storage_bytes(problem, store_all_c2g, store_feasible)
    # streamed: one mapped window per file, and the level's per-row scales
    fixed = 3 * n_states * 8 + (4 * WINDOW_BYTES + (N + 1) * n1 * 16 if stream else storage)
    budget = default_budget() if memory_budget is None else int(memory_budget)
    if engine == "numpy":
        plan: PartitionPlan = plan_partitions(n_states, nu, fixed, budget)
    else:
        # the fused kernel keeps only a few rows per thread: the storage (plus ~64 B per state for
        # the cost-to-go rows) is what must fit; plan_partitions raises with the figure if not
        plan_partitions(n_states, 1, fixed, budget, bytes_per_pair=64)
        plan = PartitionPlan(n_states, nu, budget, fixed, 64, 1, n_states)

    # from here on the solve's own figures: the storage's first touch (fresh_array) is counted
    rss0 = _rss_peak_bytes()
    t0 = time.perf_counter()
    folder = Path(stream_to) if stream else None
    if stream:
        folder.mkdir(parents=True, exist_ok=True)
    policy = RowFile(folder / "policy.npy", (N, n_states), pdt) if stream else fresh_array((N, n_states), pdt)
    c2g_all = StepStore(N + 1, n1, n2, "f32", folder / "c2g.npy" if stream else None) if store_all_c2g else None
    feas_bits = None
    if store_feasible:
        feas_bits = RowFile(folder / "feasible.npy", (N, n_bytes_bits), np.uint8) if stream else \
            np.empty((N, n_bytes_bits), np.uint8)
    c2g = np.ascontiguousarray(problem.terminal_cost(), dtype=np.float64)
    if c2g.shape != (n_states,):
        raise ValueError(f"terminal_cost: expected shape {(n_states,)}, got {c2g.shape}")
    if c2g_all is not None:
        c2g_all.put(N, c2g)
    tab = np.ascontiguousarray(problem.inner_tables(), dtype=np.float64)
    penalty = float(problem.infeasible_cost)
    level = level_all = None
    if interpolate:
        # the level-set rule (ddp.interp): J and L per state; c2g reports J, plus the penalty
        # where L > 0, so that everything downstream reads feasibility as before
        level = np.ascontiguousarray(problem.terminal_level(), dtype=np.float64)
        # optional: per inner node, a lower bound of the inner level under every input
        floor2 = getattr(problem, "inner_level_floor", None)
        floor2 = None if floor2 is None else np.ascontiguousarray(floor2(), dtype=np.float64)
        # optional: a lower limit of the inner state whose shortfall the inner level includes
        low2 = getattr(problem, "inner_level_low", None)
        low2 = None if low2 is None else float(low2())
        if level.shape != (n_states,):
            raise ValueError(f"terminal_level: expected shape {(n_states,)}, got {level.shape}")
        out_L = np.empty(n_states, np.float64)
        level_all = StepStore(N + 1, n1, n2, "level16", folder / "level.npy" if stream else None) \
            if store_all_c2g else None
        if level_all is not None:
            level_all.put(N, level)
    t_stage = t_kernel = 0.0
    evaluated = 0 if engine == "numba" else N * n_states * nu      # the array method evaluates every pair
    steps = range(N - 1, -1, -1)
    bar = None
    if progress:
        from tqdm.auto import tqdm
        bar = tqdm(total=N, desc=f"DDP {engine}", unit="step", leave=False)
    out = np.empty(n_states, np.float64)
    pol_k = np.empty(n_states, np.int64 if engine == "numpy" else pdt)
    # the level-set kernel evaluates the step after's choice first (a near-best start for its
    # bounds; the result does not depend on it)
    pol_next = np.empty_like(pol_k)
    seeded = False
    for k in steps:
        ta = time.perf_counter()
        stage = problem.stage(k)
        stage.check(n1, nu, n1, n2)
        if stage.next1_w is not None and not interpolate:
            raise ValueError("Stage.next1_w given, but the problem does not ask for interpolation")
        tb = time.perf_counter()
        if interpolate:
            if engine == "numpy":
                for lo in range(0, n_states, plan.states_per_partition):
                    hi = min(n_states, lo + plan.states_per_partition)
                    step_numpy_level(stage, problem.inner_grid, problem.inner_numpy_level, tab, c2g, level,
                                     lo, hi, out, out_L, pol_k)
            else:
                from .engines.numba_engine import step_numba_level
                evaluated += step_numba_level(stage, problem.inner_grid, problem.inner_numba_level, tab, c2g, level,
                                              out, out_L, pol_k, floor2, low2, pol_next if seeded else None)
            level, out_L = out_L, level
        elif engine == "numpy":
            for lo in range(0, n_states, plan.states_per_partition):
                hi = min(n_states, lo + plan.states_per_partition)
                step_numpy(stage, problem.inner_grid, problem.inner_numpy, tab, c2g, penalty, lo, hi, out, pol_k)
        else:
            from .engines.numba_engine import step_numba
            evaluated += step_numba(stage, problem.inner_grid, problem.inner_numba, tab, c2g, penalty, out, pol_k)
        tc = time.perf_counter()
        t_stage += tb - ta
        t_kernel += tc - tb
        policy[k] = pol_k
        if interpolate and engine == "numba":
            pol_k, pol_next = pol_next, pol_k
            seeded = True
        c2g, out = out, c2g
        if c2g_all is not None:
            c2g_all.put(k, c2g)
        if level_all is not None:
            level_all.put(k, level)
        if feas_bits is not None:
            feas_bits[k] = np.packbits(c2g < penalty if level is None else level <= 0)
        if bar is not None:
            bar.update(1)
        # the stage's arrays may be a problem's whole chunk of steps: let it go before the next
        # stage is made, so that two chunks are never held at once
        del stage
    if bar is not None:
        bar.close()
    for f in (policy, feas_bits, c2g_all and c2g_all.codes, level_all and level_all.codes):
        if isinstance(f, RowFile):
            f.finish()
    wall = time.perf_counter() - t0
    meta = {
        "problem": problem.metadata(),
        "engine": engine, "interpolation": interpolate,
        "ddp_version": __version__,
        "numpy": np.__version__,
        "python": platform.python_version(),
        "partitions": plan.n_partitions,
        "states_per_partition": plan.states_per_partition,
        "memory_budget_bytes": budget,
        "peak_estimate_bytes": plan.peak_estimate,
        "rss_peak_growth_bytes": max(0, _rss_peak_bytes() - rss0),
        "seconds_total": wall,
        "seconds_stage": t_stage,
        "seconds_kernel": t_kernel,
        "seconds_per_step": wall / max(N, 1),
        "n_states": n_states, "n_inputs": nu, "n_steps": N,
        "pairs_total": N * n_states * nu, "pairs_evaluated": int(evaluated),
        "storage_bytes": storage, "streamed": stream,
    }
    c2g0 = c2g.copy()
    if level is not None:
        c2g0 = np.where(level <= 0, c2g0, penalty + np.where(np.isfinite(c2g0), c2g0, penalty))
    return Solution(policy, c2g0, n1, n2, meta, c2g_all, feas_bits, level_all)
