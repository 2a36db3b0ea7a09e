"""``python -m phev_cosim``: parse and check the options, call one function, print.

Exit status: 0 done; 1 a check the user asked for failed (``validate --tolerance``, a ``sweep``
run that failed); 2 the user's input was refused (one line on stderr naming the option, file or
key, the value, and what is allowed; nothing is written), or a file could not be written (a full
disk, a read-only folder: one line naming the file); 130 interrupted (Ctrl-C: one line). Anything
else is a bug and keeps its traceback.
"""
from __future__ import annotations

import argparse
import errno
import json
import os
import platform
import sys
from pathlib import Path

from ..errors import InputError
from . import options as opt

USAGE_ERROR = 2
INTERRUPTED = 130                                      # the shell's code for a command stopped by SIGINT
#: errors of a disk or folder the user gave, not of this code: a full disk, a read-only or
#: forbidden folder, a quota
_OUTPUT_ERRNOS = {errno.ENOSPC, errno.EROFS, errno.EACCES, errno.EPERM, errno.EDQUOT}


def machine_description() -> str:
    import os
    return f"{platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}, {platform.system()}"


def _command_line() -> str:
    return "python -m phev_cosim " + " ".join(sys.argv[1:])


def _vehicle_and_cycle(a):
    """Load (and so check) the vehicle and the cycle before any work."""
    from ..model.cycles import load_cycle
    from ..model.params import load_params
    return load_params(a.params), load_cycle(a.cycle, **opt.cycle_kw(a))


def cmd_cycles(a) -> int:
    from ..model.cycles import BUILTIN, load_cycle
    names = [a.cycle] if a.cycle else list(BUILTIN)
    cycles = [load_cycle(n, **opt.cycle_kw(a)) for n in names]            # all checked before printing
    for c in cycles:
        d = c.describe()
        hill = "" if c.grade is None else (f", elevation +{d['elevation_gain_m']:.1f} m / -{d['elevation_loss_m']:.1f} m, "
                                           f"steepest {d['max_grade_pct']:.1f}%")
        print(f"{d['name']:>8}: {d['samples']} samples, {d['duration_s']:.0f} s, {d['distance_km']:.3f} km "
              f"({d['distance_mi']:.3f} mi), top {d['top_speed_kmh']:.1f} km/h ({d['top_speed_mph']:.1f} mph){hill}  "
              f"[{d['source']}]")
    return 0


def cmd_solve(a) -> int:
    from ddp import solve, storage_bytes

    from ..dp.forward import no_path_reasons, predict
    from ..dp.problem import MeshSpec
    from ..validation.validate import STREAM_ABOVE_BYTES
    params, cycle = _vehicle_and_cycle(a)
    opt.check_soc0(a.soc0, params)
    if len(a.variant) != 1:
        raise InputError(f"--variant {','.join(a.variant)}: solve takes one variant")
    v = opt.variants_of(a)[0]
    prob = v.problem(params, cycle, MeshSpec(n_w=a.omega_points, n_s=a.soc_points, n_T=a.torque_points))
    keep_c2g = a.store_all_c2g or prob.level_set
    stream = a.stream or storage_bytes(prob, store_all_c2g=keep_c2g) > STREAM_ABOVE_BYTES
    ext = "ddp" if stream else "npz"
    out = Path(a.out) if a.out else Path("build") / f"solution_{cycle.name}_{v.name}_{a.soc_points}.{ext}"
    stream_to = None
    if stream:
        import os
        stream_to = out.with_name(f".{out.name}.{os.getpid()}.tmp")
    sol = solve(prob, engine=a.engine, memory_budget=a.memory_budget, store_all_c2g=keep_c2g,
                progress=not a.no_progress, stream_to=stream_to)
    predictions = []
    for soc0 in a.soc0:
        df, pred = predict(prob, sol, soc0, a.omega0)
        d = pred.to_dict()
        if not pred.feasible:
            # the fuel of a path that violates constraints is no prediction: say that there is no path, and why
            d.update({"fuel_gal": None, "fuel_g": None, "mpg": None, "no_feasible_path": no_path_reasons(prob, df)})
        predictions.append(d)
        if a.trajectory:
            path = Path(a.trajectory)
            if len(a.soc0) > 1:
                path = path.with_name(f"{path.stem}_soc{int(round(soc0 * 100)):02d}{path.suffix}")
            from ..io import atomic_write_text
            atomic_write_text(path, df.to_csv(index=False))
            d["trajectory_csv"] = str(path)
    sol.save(out)
    info = {"variant": v.name, "solution_file": str(out), "engine": a.engine, "partitions": sol.meta["partitions"],
            "seconds_total": round(sol.meta["seconds_total"], 3), "pairs_evaluated_share":
            round(sol.meta["pairs_evaluated"] / sol.meta["pairs_total"], 4), "predictions": predictions}
    print(json.dumps(info, indent=2))
    return 0


def cmd_study(a) -> int:
    from ..reports.study import soc_mesh_study, study_markdown, write_study
    params, cycle = _vehicle_and_cycle(a)
    if len(a.variant) != 1:
        raise InputError(f"--variant {','.join(a.variant)}: study takes one variant")
    v = opt.variants_of(a)[0]
    df = soc_mesh_study(params, cycle, a.soc_points, engine=a.engine, variant=v, n_w=a.omega_points,
                        n_T=a.torque_points, memory_budget=a.memory_budget, progress=not a.no_progress)
    write_study(df, Path(a.out), _command_line(), machine_description())
    print(study_markdown(df, _command_line(), machine_description()))
    return 0


def cmd_validate(a) -> int:
    import time

    from ..io import atomic_folder, check_output_folder, check_writable
    from ..reports.report import headline, render_trajectories, write_report
    from ..validation.validate import ValidationConfig, check_config, run_validation
    params, cycle = _vehicle_and_cycle(a)
    opt.check_soc0(a.soc0, params)
    pts = tuple(a.soc_points)
    cfg = ValidationConfig(cycle=a.cycle, cycle_unit=a.cycle_unit, cycle_max_gap=a.max_gap,
                           cycle_bridge_gaps=a.bridge_gaps, params=a.params, soc_points=pts,
                           soc0s=tuple(a.soc0), variants=opt.variants_of(a), mode=a.mode, h=a.h,
                           h_check=a.h_check, n_w=a.omega_points, n_T=a.torque_points, engine=a.engine,
                           workers=a.workers, cache_dir=a.cache_dir, trajectories_for=tuple(sorted({min(pts), max(pts)})))
    check_config(cfg, params, cycle.dt)
    check_writable(a.cache_dir, "--cache-dir")         # a read-only cache or --out: refused before any work
    check_output_folder(a.out)
    t0 = time.perf_counter()
    rendered = {}         # trajectory figures, drawn here while the workers go on (this process waits on them)

    def draw(res):
        if res["trajectories"]:
            rendered.update(render_trajectories(cfg, res["variant"], res["soc_points"], res["trajectories"]))
    df, trajs, timing = run_validation(cfg, progress=not a.no_progress, executor=a.executor, scheduler=a.scheduler,
                                       log=lambda m: print(m, file=sys.stderr), on_result=draw)
    t1 = time.perf_counter()
    with atomic_folder(a.out) as stage:               # the folder is replaced whole: never two runs mixed
        write_report(df, trajs, cfg, stage, _command_line(), machine_description(), t1 - t0, timing, rendered)
    report = Path(a.out) / "report.md"
    timing.report_s = time.perf_counter() - t1
    wall = time.perf_counter() - t0
    print(f"report: {report} ({wall:.0f} s: solves and replays {timing.wall_s:.0f} s on {cfg.workers} workers "
          f"(solving {timing.solves_s:.0f} s, replaying {timing.replays_s:.0f} s, summed over workers), "
          f"report {timing.report_s:.0f} s)")
    if len(set(cfg.soc0s)) > 1:
        head = headline(df)
        cols = ["soc_points", "variant", "depletion_ddp", "depletion_fmu", "depletion_gap", "cc_fuel_ddp_g",
                "cc_fuel_fmu_g", "cc_fuel_gap", "replay_in_h"]
        print(head[cols].to_string(index=False, float_format=lambda x: f"{x:.4f}"))
        if a.tolerance is not None:
            return _tolerance(df, cfg, a.tolerance)
    return 0


def _tolerance(df, cfg, tol: float) -> int:
    """Exit 1 unless every variant's densest mesh is within ``tol`` percent on both headline gaps."""
    import numpy as np

    from ..validation.validate import gaps
    g = gaps(df)
    ok_all = True
    for v in cfg.variants:
        dense = g[g["variant"] == v.name].sort_values("soc_points").iloc[-1]
        dep, fuel = dense["depletion_gap_pct"], dense["cc_fuel_gap_pct"]
        ok = bool(np.isfinite(dep) and np.isfinite(fuel) and abs(dep) <= tol and abs(fuel) <= tol)
        ok_all &= ok
        what = (f"depletion gap {dep:+.1f}%, charge-corrected fuel gap {fuel:+.1f}%" if np.isfinite(dep) and np.isfinite(fuel)
                else "no feasible path")
        print(f"{v.name}, densest mesh ({int(dense['soc_points'])}): {what}: {'within' if ok else 'NOT within'} {tol:g}%")
    return 0 if ok_all else 1


def cmd_compare(a) -> int:
    from ..io import atomic_write_text
    from ..reports.compare import compare, compare_markdown, compare_plot
    df = compare(a.reports, a.bench)
    md = compare_markdown(df, _command_line())
    if a.plot:
        compare_plot(df, a.plot)
    if a.out:
        atomic_write_text(Path(a.out), md)
        atomic_write_text(Path(a.out).with_suffix(".csv"), df.to_csv(index=False))
    print(md)
    return 0


def cmd_bench(a) -> int:
    from ..io import atomic_write_text
    from ..reports.bench import BENCH_VARIANTS, bench_markdown, bench_plot, case_study_2_markdown, cases_for, run_bench
    params, cycle = _vehicle_and_cycle(a)
    pts, reps = (a.soc_points, a.reps)
    if a.quick:
        cycle, pts, reps = cycle.window(20, 40), (41,), 1
    cases = cases_for(pts, BENCH_VARIANTS, tuple(a.engines.split(",")), numpy_max=a.numpy_max)
    # --quick is a smoke test: two cases at a time, whose times are not to be read
    df, floor = run_bench(params, cycle, cases, reps=reps, progress=not a.no_progress, at_once=2 if a.quick else 1)
    out = Path(a.out)
    md = bench_markdown(df, floor, _command_line(), machine_description(), cycle.name)
    if a.case_study_2:
        from ..dp.case_study2 import case_study_2
        cs = case_study_2(params, cycle, (600, 631) if not a.quick else (0, 20), full_cycle=not a.quick)
        atomic_write_text(out / "case_study_2.csv", cs.to_csv(index=False))
        md += case_study_2_markdown(cs)
    atomic_write_text(out / "bench.csv", df.to_csv(index=False))
    atomic_write_text(out / "bench.md", md)
    bench_plot(df, out / "bench_scaling.png")
    print(md)
    return 0


def cmd_sweep(a) -> int:
    from ..io import check_writable
    from ..validation.sweep import load_sweep, run_sweep
    from ..validation.validate import ValidationConfig
    runs = load_sweep(a.file, ValidationConfig(params=a.params, workers=a.workers, cache_dir=a.cache_dir))
    check_writable(a.cache_dir, "--cache-dir")         # a read-only cache or --out: refused before any work
    check_writable(a.out, "--out")
    df, failures, skipped = run_sweep(runs, a.out, a.executor, a.workers, a.scheduler, progress=not a.no_progress,
                                      log=lambda m: print(m, file=sys.stderr))
    print(f"{len(runs)} runs: {skipped} already done, {len(runs) - skipped - len(failures)} run now, "
          f"{len(failures)} failed; results in {Path(a.out) / 'results.csv'}")
    for f in failures:
        print(f"FAILED {f['run_id']} ({f['cycle']}, {f['soc_points']} SOC points, vehicle {f['vehicle']} "
              f"{f['overrides']}, variant {f['variant']}): {f['error']}", file=sys.stderr)
    return 1 if failures else 0


def cmd_cache(a) -> int:
    from ..validation.cache import cache_size, check_cache, prune
    check_cache(a.cache_dir)                           # a folder that is not a cache: refused, untouched
    before = cache_size(a.cache_dir)
    res = prune(a.cache_dir, a.max_size, log=lambda m: None if a.quiet else print(m, flush=True))
    print(f"{a.cache_dir}: {before / 2**20:.0f} MiB before, {res['size_bytes'] / 2**20:.0f} MiB after "
          f"({res['removed']} files removed)")
    return 0


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="python -m phev_cosim",
                                 description="DDP energy management of a power-split PHEV, validated against an FMI 2.0 FMU.")
    sub = ap.add_subparsers(dest="command", metavar="COMMAND")

    p = sub.add_parser("cycles", help="describe the built-in drive cycles or a CSV file")
    opt.add_cycle(p, default=None)
    p.set_defaults(func=cmd_cycles)

    p = sub.add_parser("solve", help="solve the DDP on one mesh, print its predictions, save the solution")
    opt.add_cycle(p)
    opt.add_vehicle(p)
    opt.add_mesh(p, many=False)
    opt.add_variant(p, "recommended", many=False)
    opt.add_soc0(p)
    opt.add_engine(p)
    p.add_argument("--omega0", type=opt.non_negative_float("an engine speed in rad/s"), default=None,
                   help="initial engine speed of the prediction, rad/s (default: the best one)")
    p.add_argument("--store-all-c2g", action="store_true", help="keep the cost-to-go of every step")
    p.add_argument("--out", default=None, help="solution file (default build/solution_<cycle>_<variant>_<points>.npz, "
                                               "or .ddp, a folder, for a streamed solve)")
    p.add_argument("--stream", action="store_true",
                   help="stream the per-step storage to disk (a .ddp folder) instead of holding it in memory; "
                        "automatic when it would exceed 1 GiB (long drives)")
    p.add_argument("--trajectory", default=None, help="write each prediction step by step as CSV here")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_solve)

    p = sub.add_parser("study", help="the SOC-mesh study of the thesis's Case Study 3 (B.2)")
    opt.add_cycle(p)
    opt.add_vehicle(p)
    opt.add_mesh(p, many=True)
    opt.add_variant(p, "thesis", many=False)
    opt.add_engine(p)
    p.add_argument("--out", default="build/study", help="output folder (default build/study)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_study)

    p = sub.add_parser("validate", help="the main job: replay each DDP's policy through the FMU for each SOC mesh "
                                        "and report how far its predictions are from the FMU")
    opt.add_cycle(p)
    opt.add_vehicle(p)
    opt.add_mesh(p, many=True)
    opt.add_variant(p, "thesis,recommended", many=True)
    opt.add_soc0(p)
    opt.add_replay(p)
    p.add_argument("--h-check", choices=("ends", "all", "none"), default="ends",
                   help="replay again at 2h to check convergence in h: on the coarsest and densest mesh (default), "
                        "on all, or none")
    p.add_argument("--tolerance", type=opt.non_negative_float("a tolerance in percent"), default=None, metavar="PCT",
                   help="exit 1 unless each variant's densest mesh is within PCT percent on both headline gaps")
    opt.add_engine(p)
    opt.add_run(p, "build/validation")
    p.set_defaults(func=cmd_validate)

    p = sub.add_parser("sweep", help="solve and replay a grid of cycles, vehicles, variants and SOC meshes (TOML file)")
    p.add_argument("file", help="sweep TOML file ([sweep] cycles, soc_points, soc0, variants; [[overrides]])")
    opt.add_vehicle(p)
    opt.add_run(p, "build/sweep")
    p.set_defaults(func=cmd_sweep)

    p = sub.add_parser("compare", help="one table over several validate reports: variant x SOC mesh -> prediction, FMU, gap")
    p.add_argument("reports", nargs="+", help="validate report folders (each with results.json)")
    p.add_argument("--bench", default=None, help="bench.csv of `bench`, for solve times")
    p.add_argument("--out", default=None, help="also write the table here (Markdown) and a .csv beside it")
    p.add_argument("--plot", default=None, help="also plot both gaps against the mesh to this PNG")
    p.set_defaults(func=cmd_compare)

    p = sub.add_parser("bench", help="benchmark full-cycle solves of every DDP variant and engine against the "
                                     "machine's floor and the thesis")
    opt.add_cycle(p)
    opt.add_vehicle(p)
    p.add_argument("--soc-points", type=opt.soc_points_list, default=(221, 621, 1621, 4001, 10001),
                   help="SOC meshes (default 221,621,1621,4001,10001)")
    p.add_argument("--engines", default="numba,numpy", choices=("numba,numpy", "numba", "numpy"),
                   help="engines (default numba,numpy)")
    p.add_argument("--numpy-max", type=opt.int_at_least(22, "SOC points"), default=621,
                   help="largest mesh for the numpy engine (default 621: beyond, a solve takes many minutes)")
    p.add_argument("--reps", type=opt.int_at_least(1, "repetitions"), default=1,
                   help="repetitions in alternating order (default 1)")
    p.add_argument("--quick", action="store_true",
                   help="a tiny mesh (41 SOC points) on seconds 20-40 of the cycle only, two cases at a time "
                        "(a smoke test: its times are not to be read)")
    p.add_argument("--case-study-2", action="store_true", help="also Table 4.4: three vs four meshed variables")
    p.add_argument("--out", default="build/bench", help="output folder (default build/bench)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_bench)

    p = sub.add_parser("cache", help="show the cache's size and prune it (old code versions, damaged files, size limit); "
                                     "touches only files validate and sweep made in a folder they marked as a cache, "
                                     "and waits while a validate or sweep uses it")
    p.add_argument("--cache-dir", default="build/cache", help="the cache (default build/cache)")
    p.add_argument("--max-size", type=opt.size, default=None, help="remove least recently used files beyond this size, e.g. 2GiB")
    p.add_argument("--quiet", action="store_true", help="do not list removed files")
    p.set_defaults(func=cmd_cache)

    from . import fmu as cli_fmu
    cli_fmu.register(sub)
    return ap


def _one_line_warnings() -> None:
    """A cycle file's unused column and the like: one line on stderr, ``warning: ...``."""
    import warnings

    from ..model.cycles import CycleWarning
    fmt = warnings.formatwarning

    def one_line(message, category, filename, lineno, line=None):
        if issubclass(category, CycleWarning):
            return f"warning: {message}\n"
        return fmt(message, category, filename, lineno, line)
    warnings.formatwarning = one_line


def main(argv: list[str] | None = None) -> int:
    from ddp import MemoryBudgetError
    _one_line_warnings()
    # the commands write figures to files and never show them: a file-only backend unless the
    # user chose one (the library's plotting functions leave the backend to their caller)
    os.environ.setdefault("MPLBACKEND", "Agg")
    ap = build_parser()
    try:
        a = ap.parse_args(argv)
    except SystemExit as e:
        return int(e.code or 0)
    if not getattr(a, "func", None):
        ap.print_help()
        return USAGE_ERROR
    try:
        return int(a.func(a) or 0)
    except KeyboardInterrupt:
        return _interrupted()
    except Exception as e:
        if _raised_while_interrupted(e):
            return _interrupted()
        if isinstance(e, (InputError, MemoryBudgetError)):
            print(f"error: {e}", file=sys.stderr)
            return USAGE_ERROR
        if not isinstance(e, OSError) or e.errno not in _OUTPUT_ERRNOS:
            raise                                      # anything else is a bug: keep the traceback
        print(f"error: cannot write {e.filename or 'a file'}: {e.strerror}; nothing was left half-written "
              f"under a final name", file=sys.stderr)
        return USAGE_ERROR


def _interrupted() -> int:
    print("interrupted: nothing was left half-written under a final name (a new run resumes from the cache)",
          file=sys.stderr)
    return INTERRUPTED


def _raised_while_interrupted(e: BaseException) -> bool:
    """Did ``e`` come from clean-up code that failed while a Ctrl-C unwound the stack? Python
    3.11's ``shutil.rmtree``, stopped between closing a folder and noting it closed, closes it
    again in a ``finally``: ``OSError: [Errno 9] Bad file descriptor`` then replaces the
    ``KeyboardInterrupt``, which stays in the exception's context."""
    seen = set()
    while e is not None and id(e) not in seen:
        if isinstance(e, KeyboardInterrupt):
            return True
        seen.add(id(e))
        e = e.__context__
    return False
