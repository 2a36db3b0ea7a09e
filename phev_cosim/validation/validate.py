"""The main job: solve the DDP per variant and SOC mesh, replay its policy through the FMU,
compare (formulation §9).

One task per (variant, mesh) runs on the executor's workers (local processes or Dask, in
parallel): it **solves** its mesh with the worker's one numba thread, or loads the solution from
the cache, then **replays** it from every SOC_0 at ``h`` and, to check the replay's own
convergence, at ``2 h``. A replay's summary is cached too, keyed by what it depends on
(:func:`replay_key`), so a second run replays nothing it has already replayed. Each run is a
:class:`~phev_cosim.validation.results.RunResult`. The report is written by
:mod:`phev_cosim.reports.report`.
"""
from __future__ import annotations

import copy
import hashlib
import json
import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np
import pandas as pd

from ..dp.variants import RECOMMENDED, THESIS, Variant
from ..errors import InputError
from ..fmu.simulator import DEFAULT_H
from ..io import atomic_write_text, dumps_checked
from ..model.cycles import DEFAULT_MAX_GAP
from ..sources import replay_source_hash
from .cache import read_json_or_none
from .results import H_CONVERGENCE_FUEL, H_CONVERGENCE_SOC, HCheck, RunResult, all_converged, gap_pct

__all__ = ["H_CONVERGENCE_FUEL", "H_CONVERGENCE_SOC", "RunResult", "ValidationConfig", "gaps", "run_validation"]

#: which meshes are replayed again at 2h: the coarsest and densest ("ends"), all, or none
H_CHECKS = ("ends", "all", "none")
#: the replay summary's file format, part of its key (2: with a checksum, 3: with the gap budget,
#: 4: fuel in grams), so that a summary of an older format is left unreachable rather than warned
#: about (and replayed again)
REPLAY_FORMAT = 4


@dataclass(frozen=True)
class ValidationConfig:
    """What ``python -m phev_cosim validate`` runs (defaults: the thesis's Case Study 3 mesh study,
    for the thesis's DDP and the recommended one)."""

    cycle: str = "udds"
    cycle_unit: str | None = None
    cycle_max_gap: float = DEFAULT_MAX_GAP  # s: a longer gap in a cycle file is refused ...
    cycle_bridge_gaps: bool = False       # ... unless bridged (formulation §2)
    params: str | None = None
    soc_points: tuple[int, ...] = (221, 421, 621, 821, 1021, 1221, 1421, 1621)
    soc0s: tuple[float, ...] = (0.8, 0.3)
    variants: tuple[Variant, ...] = (THESIS, RECOMMENDED)
    mode: str = "closed"
    h: float = DEFAULT_H                  # the FMU's default internal step
    h_check: str = "ends"
    n_w: int = 50
    n_T: int = 50
    engine: str = "numba"
    workers: int = 2
    cache_dir: str = "build/cache"
    param_overrides: tuple[tuple[str, float], ...] = ()      # ("vehicle.m", 1800.0), ...
    trajectories_for: tuple[int, ...] = field(default=())   # meshes whose trajectories are kept

    def h_checked(self, n_s: int) -> bool:
        """Is the mesh ``n_s`` replayed again at 2h?"""
        if self.h_check == "all":
            return True
        if self.h_check == "ends":
            return n_s in (min(self.soc_points), max(self.soc_points))
        return False


def load_vehicle(cfg: ValidationConfig):
    """The vehicle with the config's overrides applied (``"section.key"`` -> new value)."""
    from ..model.params import ParameterError, load_params, params_from_dict
    p = load_params(cfg.params)
    if not cfg.param_overrides:
        return p
    d = copy.deepcopy(p.raw)
    for key, value in cfg.param_overrides:
        sec, _, name = key.partition(".")
        if sec not in d or name not in d[sec] or not isinstance(d[sec][name], dict) or "value" not in d[sec][name]:
            raise ParameterError(f"override {key!r}: no such scalar parameter (expected 'section.name', "
                                 f"e.g. 'vehicle.m')")
        d[sec][name]["value"] = value
    return params_from_dict(d, f"{p.source} with overrides {dict(cfg.param_overrides)}")


def problem_for(cfg: ValidationConfig, variant: Variant, n_s: int, params=None):
    """The DDP problem of one variant and SOC mesh."""
    from ..dp.problem import MeshSpec
    from ..model.cycles import load_cycle
    cycle = load_cycle(cfg.cycle, unit=cfg.cycle_unit, max_gap_s=cfg.cycle_max_gap, bridge_gaps=cfg.cycle_bridge_gaps)
    return variant.problem(params if params is not None else load_vehicle(cfg), cycle,
                           MeshSpec(n_w=cfg.n_w, n_s=n_s, n_T=cfg.n_T))


def cache_key(problem) -> str:
    """Parameters, cycle, mesh, formulation and the hash of the code (model, dp, ddp): what the
    DDP's answer depends on (:meth:`PHEVProblem.metadata`)."""
    return hashlib.sha256(json.dumps(problem.metadata(), sort_keys=True).encode()).hexdigest()[:20]


#: a solve whose per-step storage exceeds this streams it to a folder in the cache (a long
#: drive) instead of holding it in memory and writing one ``.npz``
STREAM_ABOVE_BYTES = 2**30


def streams(problem) -> bool:
    """Is this problem's solution streamed to disk (a folder) rather than held in memory?"""
    from ddp import storage_bytes
    return storage_bytes(problem, store_all_c2g=problem.level_set,
                         store_feasible=not problem.level_set) > STREAM_ABOVE_BYTES


def solution_path(problem, cache_dir: str | Path) -> Path:
    """The cached solution: one ``.npz``, or a folder (``.ddp``) for a streamed solve."""
    return Path(cache_dir) / f"ddp_{cache_key(problem)}.{'ddp' if streams(problem) else 'npz'}"


def solve_cached(problem, cache_dir: str | Path, engine: str = "numba", log=print, progress: bool = False):
    """The DDP solution with per-step feasibility (and J, L for a level-set problem), from the
    cache when it is there and belongs to this problem; a file that cannot be read or belongs
    to another problem is set aside with a one-line warning and solved again. A long drive's
    solve streams to a temporary folder beside it, renamed into place when done."""
    import os

    from ddp import Solution, SolutionMismatch, solve

    from .cache import set_aside
    path = solution_path(problem, cache_dir)
    if path.exists():
        try:
            sol = Solution.load(path, expect=problem.metadata())
            need = {"J": sol.c2g, "L": sol.level} if problem.level_set else {"the per-step feasibility mask": sol.feasible}
            lacks = [name for name, a in need.items() if a is None]
            if not lacks:
                return sol, True
            why = f"a DDP solution without {' and '.join(lacks)}, which the replay needs"
            log(f"warning: {set_aside(path, why)}")
        except SolutionMismatch as e:
            log(f"warning: {set_aside(path, str(e))}")
    stream_to = path.with_name(f".{path.name}.{os.getpid()}.tmp") if path.suffix == ".ddp" else None
    # a nearest-node replay needs the feasibility of every step, a level-set one J and L
    sol = solve(problem, engine=engine, store_feasible=not problem.level_set, store_all_c2g=problem.level_set,
                stream_to=stream_to, progress=progress)
    sol.save(path)
    return sol, False


def fmu_for(params, cache_dir: str | Path, log=print) -> Path:
    """The FMU of this vehicle and code version, built once into the cache and checked."""
    from .cache import cached_fmu
    return cached_fmu(params, cache_dir, log=log)


def replay_key(cfg: ValidationConfig, sol_path: Path, params_sha256: str, soc0: float, h: float) -> str:
    """What a replay's summary depends on: its solution (whose name is the solution's key), the
    vehicle the FMU is built for, the FMU's own files and the replay code (by content,
    :func:`phev_cosim.sources.replay_source_hash`), the start SOC, ``h`` and the mode. Not the
    FMU's file name: that hashes every file of the package, reports included."""
    blob = json.dumps({"solution": Path(sol_path).name, "vehicle": params_sha256, "code": replay_source_hash(),
                       "soc0": soc0, "h": h, "mode": cfg.mode, "format": REPLAY_FORMAT}, sort_keys=True)
    return hashlib.sha256(blob.encode()).hexdigest()[:20]


def _replays(cfg: ValidationConfig, variant: Variant, n_s: int, sol_path: str, fmu_path: str, sol=None,
             log=print, progress: bool = False) -> dict:
    """Every replay of one (variant, mesh), each from the replay cache if it was done (the
    solution is loaded from ``sol_path`` unless given; ``progress``: a bar over each replay's steps)."""
    from ddp import Solution

    from ..dp.forward import predict
    from ..fmu.run import FmuRunner
    from .replay import replay
    t0 = time.perf_counter()
    prob = problem_for(cfg, variant, n_s)
    rows, trajs, fmu = [], {}, None
    keep = n_s in cfg.trajectories_for
    try:
        for soc0 in cfg.soc0s:
            done = {}                       # h tag -> (summary, seconds, from the cache)
            pred = None                     # the DDP's own forward pass: one for both replays
            for h, tag in ((cfg.h, ""), (2 * cfg.h, "_2h")) if cfg.h_checked(n_s) else ((cfg.h, ""),):
                key = replay_key(cfg, sol_path, prob.params.sha256, soc0, h)
                cached = read_json_or_none(Path(cfg.cache_dir) / "replays" / f"{key}.json", log=log, need=("summary",))
                if cached is not None and not (keep and not tag and "trajectory" not in cached):
                    summary, replay_s, traj, hit = cached["summary"], 0.0, cached.get("trajectory"), True
                else:
                    if sol is None:
                        sol = Solution.load(sol_path, expect=prob.metadata())
                    if fmu is None:
                        fmu = FmuRunner(fmu_path)
                    t1 = time.perf_counter()
                    if pred is None:
                        pred = predict(prob, sol, soc0)
                    r = replay(prob, sol, fmu, soc0, cfg.mode, h, prediction=pred, progress=progress)
                    replay_s, hit = time.perf_counter() - t1, False
                    summary = r.summary.to_dict()
                    traj = {"fmu": r.trajectory.to_dict("list"), "ddp": r.ddp.to_dict("list")} if keep and not tag else None
                    atomic_write_text(Path(cfg.cache_dir) / "replays" / f"{key}.json",
                                      dumps_checked({"summary": summary, **({"trajectory": traj} if traj else {})},
                                                    default=_jsonable))
                done[tag] = (summary, replay_s, hit)
                if traj and not tag:
                    trajs[soc0] = {k: pd.DataFrame(v) for k, v in traj.items()}
            summary, replay_s, hit = done[""]
            check = HCheck.of(summary, done["_2h"][0], done["_2h"][1]) if "_2h" in done else None
            rows.append(RunResult(variant.name, n_s, prob.d_soc, summary, replay_s, hit, check))
    finally:
        if fmu is not None:
            fmu.close()
    return {"variant": variant.name, "soc_points": n_s, "rows": rows, "trajectories": trajs,
            "wall_s": time.perf_counter() - t0}


def _mesh_task(task) -> dict:
    """One task of a worker: solve (or load) one (variant, mesh) with the worker's thread, then
    replay it from every SOC_0."""
    cfg, variant, n_s, fmu_path, *rest = task
    bars = bool(rest and rest[0])           # progress bars over the steps (a task in the main process)
    t0 = time.perf_counter()
    prob = problem_for(cfg, variant, n_s)
    warnings: list[str] = []                # a damaged cache file set aside: reported by the parent
    sol, cached = solve_cached(prob, cfg.cache_dir, cfg.engine, log=warnings.append, progress=bars)
    t1 = time.perf_counter()
    res = _replays(cfg, variant, n_s, str(solution_path(prob, cfg.cache_dir)), fmu_path, sol=sol, log=warnings.append,
                   progress=bars)
    res["rows"] = [replace(r, solve_s=sol.meta["seconds_total"], solve_cached=cached) for r in res["rows"]]
    res.update({"solve_wall_s": t1 - t0, "replays_wall_s": time.perf_counter() - t1, "warnings": warnings})
    return res


def _jsonable(x):
    if isinstance(x, (np.integer,)):
        return int(x)
    if isinstance(x, (np.floating,)):
        return float(x)
    if isinstance(x, np.bool_):
        return bool(x)
    raise TypeError(f"not JSON serialisable: {type(x).__name__}")


@dataclass
class Timing:
    """Seconds of a validation run: the wall time of the solve-and-replay stage and of the
    report, and within the first, the time the workers spent solving and replaying (summed over
    workers, so together about ``workers`` times the stage's wall time)."""

    wall_s: float = 0.0
    solves_s: float = 0.0
    replays_s: float = 0.0
    report_s: float = 0.0
    solves_cached: int = 0
    solves_run: int = 0
    replays_cached: int = 0
    replays_run: int = 0

    def to_dict(self) -> dict:
        return asdict(self)


def run_validation(cfg: ValidationConfig, progress: bool = True, executor: str = "local",
                   scheduler: str | None = None, log=print, on_result=None) -> tuple[pd.DataFrame, dict, Timing]:
    """Solve every (variant, mesh) and replay each through the FMU, one task per (variant,
    mesh) on the executor's workers; results, kept trajectories, timing.

    Each worker solves with one thread and then replays: measured on this 2-core machine, a numba
    solve with both threads is only 1.1-1.25x as fast as with one (the model and the storage are
    single-threaded), so two workers each solving and replaying use the cores better than solving
    one mesh after another on both (docs/validation.md, "Time of the default run").

    The cache is marked as one and its lock held shared for the whole run, so that pruning it
    (``cache``) waits rather than removing a file this run uses. ``on_result``: called in this
    process with each (variant, mesh)'s result as it arrives (its ``variant``, ``soc_points`` and
    kept ``trajectories``), while the workers go on.
    """
    from .cache import cache_lock, open_cache
    open_cache(cfg.cache_dir)
    with cache_lock(cfg.cache_dir, log=log):
        return _run_validation(cfg, progress, executor, scheduler, log, on_result)


def _run_validation(cfg: ValidationConfig, progress: bool, executor: str, scheduler: str | None,
                    log, on_result=None) -> tuple[pd.DataFrame, dict, Timing]:
    from .executors import run_tasks
    timing = Timing()
    params = load_vehicle(cfg)
    fmu = fmu_for(params, cfg.cache_dir, log=log)
    t0 = time.perf_counter()
    in_process = executor == "local" and (cfg.workers == 1 or len(cfg.variants) * len(cfg.soc_points) == 1)
    tasks = sorted([(cfg, v, n, str(fmu), progress and in_process) for v in cfg.variants for n in cfg.soc_points],
                   key=lambda t: -(t[2] * (2.5 if t[1].interpolation != "nearest" else 1.0)))  # largest first
    results = []
    bar = None
    if progress:
        from tqdm.auto import tqdm
        bar = tqdm(total=len(tasks), desc="validate (solve and replay)", unit="mesh")
    # one group per variant: on a new machine each compiles its own kernel, at the start, on
    # its own worker (measured: docs/validation.md, "Time of the default run")
    for (_, v, n, *_), res, err in run_tasks(_mesh_task, tasks, executor, cfg.workers, scheduler,
                                             group=lambda t: t[1].name):
        if err is not None:
            raise RuntimeError(f"validation of {v.name} at {n} SOC points failed: {err}") from err
        results.append(res)
        for w in res["warnings"]:
            log(w)
        if on_result is not None:
            on_result(res)
        if bar:
            bar.update(1)
    if bar:
        bar.close()
    wall = time.perf_counter() - t0
    rows = []
    for res in results:
        timing.solves_s += res["solve_wall_s"]
        timing.replays_s += res["replays_wall_s"]
        for r in res["rows"]:
            rows.append(r.to_dict())
            timing.replays_cached += r.cached
            timing.replays_run += not r.cached
        timing.solves_cached += res["rows"][0].solve_cached
        timing.solves_run += not res["rows"][0].solve_cached
    timing.wall_s = wall
    names = [v.name for v in cfg.variants]
    df = pd.DataFrame(rows)
    df["variant_order"] = df["variant"].map(names.index)
    df = df.sort_values(["variant_order", "soc0", "soc_points"], ascending=[True, False, True])
    df = df.drop(columns="variant_order").reset_index(drop=True)
    trajs = {(res["variant"], res["soc_points"]): res["trajectories"] for res in results if res["trajectories"]}
    return df, trajs, timing


def gaps(df: pd.DataFrame) -> pd.DataFrame:
    """The headline gaps per variant and mesh, in percent: SOC depletion from the highest SOC_0
    and charge-corrected fuel from the lowest. ``NaN`` where the DDP has no feasible path. The one
    place they are computed (reports and ``compare`` read them from here)."""
    out = []
    for (variant, n), g in df.groupby(["variant", "soc_points"], sort=False):
        hi = g[g["soc0"] == g["soc0"].max()].iloc[0]
        lo = g[g["soc0"] == g["soc0"].min()].iloc[0]
        r = {"variant": variant, "soc_points": n,
             "ddp_depletion": hi["ddp_soc_depletion"], "fmu_depletion": hi["fmu_soc_depletion"],
             "depletion_gap_pct": gap_pct(hi["ddp_soc_depletion"], hi["fmu_soc_depletion"]),
             "ddp_cc_fuel_g": lo["ddp_cc_fuel_g"], "fmu_cc_fuel_g": lo["fmu_cc_fuel_g"],
             "cc_fuel_gap_pct": gap_pct(lo["ddp_cc_fuel_g"], lo["fmu_cc_fuel_g"]),
             "ddp_mpg": lo["ddp_mpg"], "fmu_mpg": lo["fmu_mpg"],
             "ddp_feasible": bool(hi["ddp_feasible"] and lo["ddp_feasible"]),
             "h_converged": all_converged(g["h_converged"]) if "h_converged" in g else None,
             "solve_s": float(g["solve_s"].iloc[0]) if "solve_s" in g else float("nan"),
             "solve_cached": bool(g["solve_cached"].iloc[0]) if "solve_cached" in g else False}
        if not lo["ddp_feasible"]:       # no feasible path (A.1, B.1): no prediction to compare
            r.update({k: float("nan") for k in ("ddp_cc_fuel_g", "cc_fuel_gap_pct", "ddp_mpg")})
        if not hi["ddp_feasible"]:
            r.update({k: float("nan") for k in ("ddp_depletion", "depletion_gap_pct")})
        out.append(r)
    return pd.DataFrame(out)


def config_dict(cfg: ValidationConfig) -> dict:
    return asdict(cfg)


def check_config(cfg: ValidationConfig, params, step: float = 1.0) -> None:
    """Refuse a configuration that cannot run, before any work: SOC_0 outside the vehicle's SOC
    limits, meshes below their minimum, an internal step the FMU would refuse for the cycle's
    ``step`` (s), an unknown check mode."""
    from ..dp.problem import MeshSpec
    b = params.battery
    for s in cfg.soc0s:
        if not (b.SOC_min <= s <= b.SOC_max):
            raise InputError(f"initial SOC {s:g}: expected a value within the vehicle's SOC limits "
                             f"[{b.SOC_min:g}, {b.SOC_max:g}]")
    for n in cfg.soc_points:
        MeshSpec.check_counts(n_s=n, n_w=cfg.n_w, n_T=cfg.n_T)
    from ..fmu.simulator import h_problem
    for h in (cfg.h, 2 * cfg.h) if cfg.h_check != "none" else (cfg.h,):   # 2h: the convergence check's
        why = h_problem(h, step)
        if why:
            raise InputError(f"internal step h = {h:g} s{' (twice --h, for --h-check)' if h != cfg.h else ''}: {why}")
    if cfg.h_check not in H_CHECKS:
        raise InputError(f"h check {cfg.h_check!r}: expected one of {', '.join(H_CHECKS)}")
    if cfg.mode not in ("closed", "open"):
        raise InputError(f"replay mode {cfg.mode!r}: expected closed or open")
    if not cfg.variants or not cfg.soc_points or not cfg.soc0s:
        raise InputError("nothing to validate: give at least one variant, SOC mesh and initial SOC")
