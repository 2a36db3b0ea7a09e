"""Design sweeps: a grid over cycles, SOC meshes and parameter overrides, one run per point.

The grid comes from a small TOML file::

    [sweep]
    cycles = ["udds", "hwfet"]
    soc_points = [221, 621]
    soc0 = [0.8, 0.3]          # optional, default 0.8 and 0.3
    h = 0.1                    # optional (the FMU's default)
    variants = ["recommended"] # optional: DDP variants by name

    [[overrides]]              # optional; each table is one vehicle
    name = "heavy"
    "vehicle.m" = 1900.0

Each run (cycle x vehicle x DDP variant x mesh) solves the DDP and replays every SOC_0 through
the FMU; its id covers everything its result depends on. Its
summary is written to ``<out>/runs/<run id>.json`` (with a checksum) as soon as it finishes, so a
sweep that is started again skips the runs already done (resume); a run file that fails its
checksum is set aside and the run done again; a run file written before fuel was a mass (in US
gallons) is kept, its fuel converted to grams on load. A failed run is reported with its
parameters in ``<out>/failed.json``; the other runs still finish.
"""
from __future__ import annotations

import contextlib
import hashlib
import json
import re
import time
import tomllib
from dataclasses import dataclass, replace
from pathlib import Path

import pandas as pd

from ..dp.variants import Variant
from ..errors import InputError
from ..io import atomic_write_text, dumps_checked
from .cache import read_json_or_none
from .results import GALLON_FIELDS, row_in_grams
from .validate import ValidationConfig, _replays, fmu_for, load_vehicle, problem_for, solution_path, solve_cached


class SweepError(InputError):
    """A sweep file is unusable; the message names the file and the key."""


@dataclass(frozen=True)
class Run:
    """One point of the grid: a cycle, a vehicle (the base or an override set), a DDP variant
    and a SOC mesh, replayed from every SOC_0 of the config."""

    run_id: str
    vehicle: str
    cfg: ValidationConfig
    n_s: int

    @property
    def variant(self) -> Variant:
        return self.cfg.variants[0]

    def describe(self) -> dict:
        return {"run_id": self.run_id, "cycle": self.cfg.cycle, "soc_points": self.n_s, "vehicle": self.vehicle,
                "variant": self.variant.name, "overrides": dict(self.cfg.param_overrides)}


def run_id(cfg: ValidationConfig, vehicle: str, n_s: int) -> str:
    """A readable prefix and a hash of everything the run's result depends on (cycle, vehicle and
    overrides, variant switches, meshes, SOC_0, h, replay mode), so that a changed setting is
    never answered by an old result. Input files count by their content, not their path: a
    vehicle JSON or cycle CSV edited in place gives a new id."""
    from ..io import file_sha256
    from ..model.params import load_params
    v = cfg.variants[0]
    cycle_file = Path(cfg.cycle)
    blob = json.dumps({"cycle": cycle_file.name if cycle_file.is_file() else cfg.cycle,
                       "cycle_sha256": file_sha256(cycle_file) if cycle_file.is_file() else None,
                       "unit": cfg.cycle_unit, "params_sha256": load_params(cfg.params).sha256,
                       "overrides": list(cfg.param_overrides), "variant": v.switches(), "n_s": n_s,
                       "n_w": cfg.n_w, "n_T": cfg.n_T, "soc0": list(cfg.soc0s), "h": cfg.h, "mode": cfg.mode},
                      sort_keys=True)
    return f"{Path(cfg.cycle).stem}_{n_s}_{vehicle}_{v.name}_{hashlib.sha256(blob.encode()).hexdigest()[:10]}"


def load_sweep(path: str | Path, base: ValidationConfig) -> list[Run]:
    """Expand a sweep file into runs; refuse, naming the file and key, what cannot run (an
    unknown key, cycle, variant or override key, a mesh or SOC_0 out of range)."""
    from ..dp.variants import variant as variant_by_name
    from ..fmu.simulator import h_problem
    from ..model.cycles import load_cycle
    from ..model.params import load_params
    path = Path(path)
    try:
        d = tomllib.loads(path.read_text())
    except OSError as e:
        raise SweepError(f"{path}: cannot read ({e.strerror})") from None
    except tomllib.TOMLDecodeError as e:
        raise SweepError(f"{path}: invalid TOML ({e})") from None
    sw = d.get("sweep")
    if not isinstance(sw, dict):
        raise SweepError(f"{path}: missing table [sweep]")
    unknown = set(d) - {"sweep", "overrides"}
    if unknown:
        raise SweepError(f"{path}: unknown key '{sorted(unknown)[0]}' (expected [sweep] and [[overrides]])")
    known = {"cycles", "soc_points", "soc0", "h", "mode", "variants"}
    if set(sw) - known:
        raise SweepError(f"{path}: sweep.{sorted(set(sw) - known)[0]}: unknown key (expected {sorted(known)})")
    cycles = sw.get("cycles", ["udds"])
    pts = sw.get("soc_points")
    if not (isinstance(cycles, list) and cycles and all(isinstance(c, str) for c in cycles)):
        raise SweepError(f"{path}: sweep.cycles: expected a list of cycle names or files")
    steps = []
    for c in cycles:
        try:
            steps.append(load_cycle(c if Path(c).is_absolute() or not (path.parent / c).exists() else path.parent / c).dt)
        except InputError as e:
            raise SweepError(f"{path}: sweep.cycles: {e}") from None
    if not (isinstance(pts, list) and pts and all(isinstance(n, int) and n >= 22 for n in pts)):
        raise SweepError(f"{path}: sweep.soc_points: expected a list of integers >= 22")
    names = sw.get("variants", ["recommended"])
    if not (isinstance(names, list) and names and all(isinstance(n, str) for n in names)):
        raise SweepError(f"{path}: sweep.variants: expected a list of variant names")
    try:
        variants = [variant_by_name(n) for n in names]
    except InputError as e:
        raise SweepError(f"{path}: sweep.variants: {e}") from None
    b = load_params(base.params).battery
    soc0 = sw.get("soc0", [0.8, 0.3])
    if not (isinstance(soc0, list) and soc0 and all(isinstance(s, (int, float)) and b.SOC_min <= s <= b.SOC_max
                                                     for s in soc0)):
        raise SweepError(f"{path}: sweep.soc0: expected a list of SOCs within the vehicle's limits "
                         f"[{b.SOC_min:g}, {b.SOC_max:g}]")
    h = sw.get("h", base.h)
    why = h_problem(h, min(steps))
    if why:
        raise SweepError(f"{path}: sweep.h = {h!r}: {why}")
    mode = sw.get("mode", base.mode)
    if mode not in ("closed", "open"):
        raise SweepError(f"{path}: sweep.mode: expected 'closed' or 'open', got {mode!r}")
    raw = load_params(base.params).raw
    vehicles = [("base", ())]
    for i, o in enumerate(d.get("overrides", [])):
        if not isinstance(o, dict):
            raise SweepError(f"{path}: overrides[{i}]: expected a table")
        name = str(o.get("name", f"vehicle{i}"))
        vals = []
        for k, v in o.items():
            if k == "name":
                continue
            sec, _, key = k.partition(".")
            if not (sec in raw and isinstance(raw[sec].get(key), dict) and "value" in raw[sec][key]):
                raise SweepError(f"{path}: overrides[{i}] ({name}): {k!r} is not a scalar parameter "
                                 f"(expected 'section.name', e.g. 'vehicle.m')")
            if not isinstance(v, (int, float)):
                raise SweepError(f"{path}: overrides[{i}] ({name}): {k} = {v!r}: expected a number")
            vals.append((k, float(v)))
        vehicles.append((name, tuple(sorted(vals))))
    cfg0 = replace(base, soc0s=tuple(float(s) for s in soc0), h=float(h), mode=str(mode), trajectories_for=(),
                   h_check="none")
    runs = []
    for c in cycles:
        cyc = c if Path(c).is_absolute() or not (path.parent / c).exists() else str(path.parent / c)
        for vname, vals in vehicles:
            for v in variants:
                for n in pts:
                    cfg = replace(cfg0, cycle=cyc, param_overrides=vals, variants=(v,))
                    runs.append(Run(run_id(cfg, vname, n), vname, cfg, n))
    return runs


def _run(run: Run) -> dict:
    """One run in a worker: solve (or load) its DDP, then replay every SOC_0."""
    t0 = time.perf_counter()
    params = load_vehicle(run.cfg)
    prob = problem_for(run.cfg, run.variant, run.n_s, params)
    sol, cached = solve_cached(prob, run.cfg.cache_dir, run.cfg.engine)
    fmu = fmu_for(params, run.cfg.cache_dir)
    res = _replays(run.cfg, run.variant, run.n_s, str(solution_path(prob, run.cfg.cache_dir)), str(fmu))
    rows = [replace(r, solve_s=sol.meta["seconds_total"], solve_cached=cached).to_dict() for r in res["rows"]]
    return {**run.describe(), "rows": rows, "wall_s": time.perf_counter() - t0}


def run_sweep(runs: list[Run], out: str | Path, executor: str = "local", workers: int = 2,
              scheduler: str | None = None, progress: bool = True, log=print) -> tuple[pd.DataFrame, list[dict], int]:
    """Run what is not done yet. Returns (all results, failures, runs skipped as already done).

    A run's result is written to ``<out>/runs/<run id>.json`` as soon as it finishes (atomically);
    a damaged run file is set aside with a warning and the run done again.
    """
    from .cache import cache_lock, open_cache
    caches = sorted({r.cfg.cache_dir for r in runs})
    for c in caches:
        open_cache(c)
    with contextlib.ExitStack() as stack:   # pruning a cache waits while the sweep uses it
        for c in caches:
            stack.enter_context(cache_lock(c, log=log))
        return _run_sweep(runs, Path(out), executor, workers, scheduler, progress, log)


#: what a sweep writes into its folder (the only temporaries it cleans up there)
_SWEEP_FILES = re.compile(r"^(?:failed\.json|results\.csv)$")
_RUN_FILES = re.compile(r"^.+\.json$")


def _run_sweep(runs: list[Run], out: Path, executor: str, workers: int, scheduler: str | None, progress: bool,
               log) -> tuple[pd.DataFrame, list[dict], int]:
    from .cache import remove_stale_temporaries
    from .executors import run_tasks
    (out / "runs").mkdir(parents=True, exist_ok=True)
    remove_stale_temporaries(out, _SWEEP_FILES)
    remove_stale_temporaries(out / "runs", _RUN_FILES)
    done = {r.run_id: read_json_or_none(out / "runs" / f"{r.run_id}.json", log=log, need=("rows", "run_id"))
            for r in runs}
    todo = [r for r in runs if done[r.run_id] is None]
    skipped = len(runs) - len(todo)
    failures = []
    bar = None
    if progress:
        from tqdm.auto import tqdm
        bar = tqdm(total=len(todo), desc="sweep", unit="run")
    for run, res, err in run_tasks(_run, todo, executor, workers, scheduler):
        if err is None:
            atomic_write_text(out / "runs" / f"{run.run_id}.json", dumps_checked(res, default=float, indent=1))
            done[run.run_id] = res
        else:
            failures.append({**run.describe(), "error": f"{type(err).__name__}: {err}"})
        if bar:
            bar.update(1)
    if bar:
        bar.close()
    atomic_write_text(out / "failed.json", json.dumps(failures, indent=1))
    rows = []
    for r in runs:
        d = done[r.run_id]
        if d is not None:
            if any(k in row for row in d["rows"] for k in GALLON_FIELDS):   # an older run file: fuel in gal
                g2gal = load_vehicle(r.cfg).grams_to_gallons
                d = {**d, "rows": [row_in_grams(row, g2gal) for row in d["rows"]]}
            for row in d["rows"]:
                rows.append({"run_id": d["run_id"], "cycle": d["cycle"], "vehicle": d["vehicle"], **row})
    df = pd.DataFrame(rows)
    if len(df):
        atomic_write_text(out / "results.csv", df.to_csv(index=False))
    return df, failures, skipped
