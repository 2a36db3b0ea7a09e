"""CLI commands about the FMU: build it, measure its step-size convergence."""
from __future__ import annotations

import sys
from pathlib import Path

from ..errors import InputError


def cmd_build_fmu(a) -> int:
    from fmpy.validation import validate_fmu

    from ..fmu.build import build_fmu
    out = build_fmu(a.out, a.params)
    problems = validate_fmu(str(out))
    print(f"built {out}")
    for p in problems:
        print(f"FMPy validation: {p}", file=sys.stderr)
    return 1 if problems else 0


def cmd_fmu_convergence(a) -> int:
    from ..fmu.build import build_fmu
    from ..fmu.convergence import convergence_markdown, h_convergence
    from ..io import atomic_write_text
    from ..model.cycles import load_cycle
    from . import options as opt
    from .commands import _command_line, machine_description
    cycle = load_cycle(a.cycle, **opt.cycle_kw(a))
    out = Path(a.out)
    fmu = build_fmu(out / "PhevPowertrain.fmu", a.params)
    res = h_convergence(fmu, cycle, a.h, tuple(a.integrator), (a.integrator[0], a.reference_h))
    text = convergence_markdown(res, cycle, _command_line(), machine_description())
    atomic_write_text(out / "fmu_convergence.md", text)
    atomic_write_text(out / "fmu_convergence.csv", res.to_csv(index=False))
    print(text)
    return 0


def cmd_fmu_env(a) -> int:
    from ..fmu.hosts import check, shell_lines
    print("# Environment for a C/C++ FMI host on Linux (e.g. fmusim, the ecos CLI):")
    for line in shell_lines():
        print(line)
    ok = True
    for what, good, detail in check(a.fmu):
        ok &= good
        print(f"# {'ok  ' if good else 'FAIL'} {what}: {detail}")
    return 0 if ok else 1


def cmd_export_crosscheck(a) -> int:
    from ..io import atomic_copy, check_writable
    from ..model.cycles import load_cycle
    from ..model.params import load_params
    from ..validation.cache import cache_lock, open_cache
    from ..validation.crosscheck import open_loop_inputs, write_crosscheck
    from ..validation.validate import ValidationConfig, fmu_for, problem_for, solve_cached
    from . import options as opt
    params = load_params(a.params)
    load_cycle(a.cycle, **opt.cycle_kw(a))
    opt.check_soc0(a.soc0, params)
    (v,) = opt.variants_of(a) if len(a.variant) == 1 else (None,)
    if v is None:
        raise InputError(f"--variant {','.join(a.variant)}: export-crosscheck takes one variant")
    cfg = ValidationConfig(cycle=a.cycle, cycle_unit=a.cycle_unit, cycle_max_gap=a.max_gap,
                           cycle_bridge_gaps=a.bridge_gaps, params=a.params, cache_dir=a.cache_dir)
    prob = problem_for(cfg, v, a.soc_points, params)
    check_writable(a.cache_dir, "--cache-dir")         # checked before any work
    open_cache(a.cache_dir)
    with cache_lock(a.cache_dir, log=lambda m: print(m, file=sys.stderr)):    # pruning waits meanwhile
        sol, _ = solve_cached(prob, a.cache_dir)
        fmu = fmu_for(prob.params, a.cache_dir)
        for soc0 in a.soc0:
            out = Path(a.out) if len(a.soc0) == 1 else Path(a.out) / f"soc{int(round(soc0 * 100)):02d}"
            steps, start = open_loop_inputs(prob, sol, soc0)
            files = write_crosscheck(fmu, steps, start, out, h=a.h)
            atomic_copy(fmu, out / "PhevPowertrain.fmu")
            for f in files.values():
                print(f"wrote {f}")
            print(f"wrote {out / 'PhevPowertrain.fmu'} (the FMU the reference was made with)")
    return 0


def cmd_export_policy(a) -> int:
    from ..model.cycles import load_cycle
    from ..model.params import load_params
    from ..validation.policy_export import export_policy
    from ..validation.validate import ValidationConfig, problem_for, solve_cached
    from . import options as opt
    params = load_params(a.params)
    load_cycle(a.cycle, unit=a.cycle_unit)
    opt.check_soc0(a.soc0, params)
    if len(a.variant) != 1:
        raise InputError(f"--variant {','.join(a.variant)}: export-policy takes one variant")
    if len(a.soc0) != 1:
        raise InputError(f"--soc0 {','.join(f'{s:g}' for s in a.soc0)}: export-policy takes one initial SOC")
    (v,) = opt.variants_of(a)
    cfg = ValidationConfig(cycle=a.cycle, cycle_unit=a.cycle_unit, params=a.params, n_w=a.omega_points,
                           n_T=a.torque_points, cache_dir=a.cache_dir)
    prob = problem_for(cfg, v, a.soc_points, params)
    sol, _ = solve_cached(prob, a.cache_dir)
    files = export_policy(prob, sol, v, a.soc0[0], a.out, h=a.h)
    for what, f in files.items():
        print(f"wrote {f} ({f.stat().st_size / 2**20:.2f} MiB, {what})")
    return 0


def register(sub) -> None:
    from . import options as opt
    p = sub.add_parser("build-fmu", help="build the FMI 2.0 co-simulation FMU and validate it with FMPy")
    p.add_argument("--out", default="build/PhevPowertrain.fmu", help="FMU file (default build/PhevPowertrain.fmu)")
    opt.add_vehicle(p)
    p.set_defaults(func=cmd_build_fmu)

    p = sub.add_parser("fmu-env", help="print the environment a C/C++ FMI host needs for the FMU, and check it")
    p.add_argument("--fmu", default=None, help="an FMU to check (optional)")
    p.set_defaults(func=cmd_fmu_env)

    p = sub.add_parser("export-crosscheck", help="write <model>_in.csv, _ref.csv, _ref.opt of a DDP policy replayed "
                                                 "open loop (FMI cross-check layout)")
    opt.add_cycle(p)
    opt.add_vehicle(p)
    opt.add_mesh(p, many=False)
    opt.add_variant(p, "recommended", many=False)
    opt.add_soc0(p)
    opt.add_replay(p)
    p.add_argument("--cache-dir", default="build/cache", help="DDP solution, FMU and replay cache (default build/cache)")
    p.add_argument("--out", default="build/crosscheck", help="output folder (default build/crosscheck; one "
                                                             "subfolder per SOC_0 when several are given)")
    p.set_defaults(func=cmd_export_crosscheck)

    p = sub.add_parser("export-policy", help="write the DDP's policy as a controller FMU (PhevPolicy.fmu) and the "
                                             "closed loop with the plant FMU as an SSP system (PhevSystem.ssp)")
    opt.add_cycle(p)
    opt.add_vehicle(p)
    opt.add_mesh(p, many=False)
    opt.add_variant(p, "recommended", many=False)
    p.add_argument("--soc0", type=opt.soc_list, default=(0.8,),
                   help="the plant's initial SOC in the system, within the vehicle's SOC limits (default 0.8)")
    from ..fmu.simulator import DEFAULT_H
    p.add_argument("--h", type=opt.positive_float("an internal step in seconds", 1.0), default=DEFAULT_H,
                   help=f"the plant FMU's internal step in the system, s (default {DEFAULT_H:g})")
    p.add_argument("--cache-dir", default="build/cache", help="DDP solution cache (default build/cache)")
    p.add_argument("--out", default="build/policy", help="output folder (default build/policy)")
    p.set_defaults(func=cmd_export_policy)

    p = sub.add_parser("fmu-convergence", help="run the FMU on a cycle with an engine schedule at several internal "
                                               "steps h and tabulate the results")
    opt.add_cycle(p)
    opt.add_vehicle(p)
    p.add_argument("--h", type=opt.internal_step, nargs="+",
                   default=[0.4, 0.2, 0.1, 0.05, 0.01], help="internal steps, s (default 0.4 0.2 0.1 0.05 0.01)")
    p.add_argument("--integrator", nargs="+", choices=("heun", "euler"), default=["heun", "euler"],
                   help="integrators (default heun euler); the first also makes the reference run")
    p.add_argument("--reference-h", type=opt.internal_step, default=0.002,
                   help="the reference run's step, s (default 0.002)")
    p.add_argument("--out", default="build/fmu_convergence", help="output folder (default build/fmu_convergence)")
    p.set_defaults(func=cmd_fmu_convergence)
