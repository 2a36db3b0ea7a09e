"""Command-line options shared by the commands: one name, meaning and default each.

Every value is checked against its real domain when the command line is parsed (argparse then
prints one line naming the option, the value and what is allowed, and exits with status 2), or,
where the domain depends on the vehicle (SOC limits), before any work starts.
"""
from __future__ import annotations

import argparse
import math

from ..dp.variants import INTERPOLATIONS, VARIANTS
from ..errors import InputError
from ..model.maps import LOOKUPS

DEFAULT_MESHES = "221:200:1621"     # the thesis's Case Study 3
DEFAULT_MESH = 621                  # one mesh: the densest at which the recommended DDP is within 3%
DEFAULT_SOC0 = "0.8,0.3"
MIN_SOC_POINTS = 22                 # 10 buffer points beyond each SOC limit, both limits as points


def _fail(text: str, expected: str):
    raise argparse.ArgumentTypeError(f"{text!r}: expected {expected}")


def soc_points_list(text: str) -> tuple[int, ...]:
    """``221:200:1621`` (MATLAB-style start:step:stop) or ``221,621,1621``; each >= 22."""
    expected = (f"start:step:stop or a comma list of whole numbers, each at least {MIN_SOC_POINTS} "
                "(the mesh keeps 10 points beyond each SOC limit)")
    try:
        if ":" in text:
            a, s, b = (int(x) for x in text.split(":"))
            if s <= 0:
                _fail(text, f"a positive step in start:step:stop ({expected})")
            pts = tuple(range(a, b + 1, s))
            if not pts:
                _fail(text, f"a range that is not empty (start <= stop; {expected})")
        else:
            pts = tuple(int(x) for x in text.split(",") if x.strip())
    except ValueError:
        _fail(text, expected)
    if not pts or min(pts) < MIN_SOC_POINTS:
        _fail(text, expected)
    return tuple(sorted(set(pts)))


def soc_points_one(text: str) -> int:
    try:
        n = int(text)
    except ValueError:
        n = -1
    if n < MIN_SOC_POINTS:
        _fail(text, f"a whole number of SOC points, at least {MIN_SOC_POINTS}")
    return n


def int_at_least(lo: int, what: str):
    def parse(text: str) -> int:
        try:
            n = int(text)
        except ValueError:
            n = lo - 1
        if n < lo:
            _fail(text, f"a whole number of {what}, at least {lo}")
        return n
    return parse


def positive_float(what: str, hi: float | None = None):
    def parse(text: str) -> float:
        try:
            x = float(text)
        except ValueError:
            x = math.nan
        if not (math.isfinite(x) and x > 0 and (hi is None or x <= hi)):
            _fail(text, f"{what} > 0" + (f" and <= {hi:g}" if hi is not None else ""))
        return x
    return parse


def internal_step(text: str) -> float:
    """An FMU internal step within the simulator's own range (the FMU would refuse any other)."""
    from ..fmu.simulator import h_problem
    try:
        x = float(text)
    except ValueError:
        x = math.nan
    why = h_problem(x)
    if why:
        _fail(text, why.removeprefix("expected "))
    return x


def non_negative_float(what: str):
    def parse(text: str) -> float:
        try:
            x = float(text)
        except ValueError:
            x = math.nan
        if not (math.isfinite(x) and x >= 0):
            _fail(text, f"{what} >= 0")
        return x
    return parse


def soc_list(text: str) -> tuple[float, ...]:
    """``0.8,0.3``: initial SOCs (checked against the vehicle's limits before any work)."""
    try:
        vals = tuple(float(x) for x in text.split(",") if x.strip())
    except ValueError:
        vals = ()
    if not vals or not all(math.isfinite(v) for v in vals):
        _fail(text, "a comma list of SOC values such as 0.8,0.3")
    return vals


def variant_list(text: str) -> tuple[str, ...]:
    names = tuple(x.strip() for x in text.split(",") if x.strip())
    bad = [n for n in names if n not in VARIANTS]
    if not names or bad:
        _fail(text, f"variant names from {', '.join(VARIANTS)}, comma separated")
    return names


def size(text: str) -> int:
    from ddp.memory import parse_size
    try:
        return parse_size(text)
    except ValueError:
        _fail(text, "a size such as 16MB or 2GiB")


def check_soc0(soc0s, params) -> None:
    """Refuse an initial SOC outside the vehicle's SOC limits (before any work)."""
    b = params.battery
    for s in soc0s:
        if not (b.SOC_min <= s <= b.SOC_max):
            raise InputError(f"--soc0 {s:g}: expected a value within the vehicle's SOC limits "
                             f"[{b.SOC_min:g}, {b.SOC_max:g}]")


# -- groups ---------------------------------------------------------------------------------

def add_cycle(p: argparse.ArgumentParser, default: str | None = "udds") -> None:
    p.add_argument("--cycle", default=default,
                   help="built-in cycle (udds, hwfet, us06, ftp75, wltc_3b) or a CSV file "
                        + (f"(default {default})" if default else "(default: every built-in cycle)"))
    p.add_argument("--cycle-unit", default=None, choices=("mps", "kmh", "mph"),
                   help="speed unit of a CSV file whose header does not name one, or that has no header")
    from ..model.cycles import DEFAULT_MAX_GAP
    p.add_argument("--max-gap", type=positive_float("a gap in seconds"), default=DEFAULT_MAX_GAP, metavar="S",
                   help=f"longest interval between two samples of a CSV file that is resampled without "
                        f"--bridge-gaps (default {DEFAULT_MAX_GAP:g} s); a longer one is refused")
    p.add_argument("--bridge-gaps", action="store_true",
                   help="bridge a gap longer than --max-gap with a speed linear across it, instead of refusing it")


def cycle_kw(a) -> dict:
    """The keywords of ``load_cycle`` that the cycle options give."""
    return {"unit": a.cycle_unit, "max_gap_s": a.max_gap, "bridge_gaps": a.bridge_gaps}


def add_vehicle(p: argparse.ArgumentParser) -> None:
    p.add_argument("--params", default=None, help="vehicle parameter JSON (default: the thesis vehicle)")


def add_mesh(p: argparse.ArgumentParser, many: bool) -> None:
    if many:
        p.add_argument("--soc-points", type=soc_points_list, default=soc_points_list(DEFAULT_MESHES),
                       help=f"SOC meshes, start:step:stop or a list (default {DEFAULT_MESHES}; at least "
                            f"{MIN_SOC_POINTS} points each)")
    else:
        p.add_argument("--soc-points", type=soc_points_one, default=DEFAULT_MESH,
                       help=f"SOC mesh points (default {DEFAULT_MESH}; at least {MIN_SOC_POINTS})")
    p.add_argument("--omega-points", type=int_at_least(9, "engine-speed points"), default=50,
                   help="engine-speed mesh points incl. 'off' (default 50, at least 9)")
    p.add_argument("--torque-points", type=int_at_least(1, "engine-torque points"), default=50,
                   help="engine-torque mesh points (default 50)")


def add_variant(p: argparse.ArgumentParser, default: str, many: bool) -> None:
    names = ", ".join(f"{n} ({v.description})" for n, v in VARIANTS.items())
    p.add_argument("--variant", type=variant_list, default=variant_list(default),
                   help=(f"DDP variant(s), comma separated (default {default}): " if many else
                         f"DDP variant (default {default}): ") + names)
    p.add_argument("--lookup", choices=LOOKUPS, default=None,
                   help="override the variant's map look-up rule (nearest, matlab_star, linear)")
    p.add_argument("--interpolation", choices=INTERPOLATIONS, default=None,
                   help="override how the cost-to-go is read at a next state: nearest node, or level-set "
                        "linear interpolation in SOC ('soc') or in SOC and engine speed ('soc+omega')")
    p.add_argument("--no-start-drop", action="store_true",
                   help="without the forced SOC drop at a start (a DDP-only artefact: a start always lowers SOC "
                        "by one mesh step)")
    p.add_argument("--no-standstill-rule", action="store_true",
                   help="without the kinetic-energy rule at v = 0 (a DDP-only artefact: at rest the pack pays "
                        "twice the kinetic energy)")
    p.add_argument("--mid-step", action="store_true",
                   help="evaluate each step at mid-step speed (books the kinetic-energy change exactly)")
    p.add_argument("--start-engine-speed", action="store_true",
                   help="book starts, stops and steered steps at their start-of-step engine speed, as the thesis "
                        "does (default for every variant but thesis and energy: at the mean of the step's two "
                        "engine speeds)")


def variants_of(a) -> tuple:
    """The variants named on the command line, each with the explicit switches on top."""
    from ..dp.variants import variant
    return tuple(variant(n).with_switches(
        lookup=a.lookup, interpolation=a.interpolation, forced_start_soc_drop=False if a.no_start_drop else None,
        standstill_ke_rule=False if a.no_standstill_rule else None, mid_step_speed=True if a.mid_step else None,
        mid_step_engine_speed=False if a.start_engine_speed else None)
        for n in a.variant)


def add_soc0(p: argparse.ArgumentParser) -> None:
    p.add_argument("--soc0", type=soc_list, default=soc_list(DEFAULT_SOC0),
                   help=f"initial SOCs, comma separated, within the vehicle's SOC limits (default {DEFAULT_SOC0})")


def add_engine(p: argparse.ArgumentParser) -> None:
    from ddp import ENGINES
    p.add_argument("--engine", choices=ENGINES, default="numba",
                   help="DDP engine: numba (pruned parallel kernels) or numpy (the thesis's partitioned arrays); "
                        "default numba")
    p.add_argument("--memory-budget", type=size, default=None,
                   help="bytes for a solve, e.g. 2GiB (default: half the free RAM)")


def add_replay(p: argparse.ArgumentParser) -> None:
    p.add_argument("--mode", choices=("closed", "open"), default="closed",
                   help="replay through the FMU in closed loop (default) or open loop")
    from ..fmu.simulator import DEFAULT_H, H_RANGE, MAX_INTERNAL_STEPS
    p.add_argument("--h", type=internal_step, default=DEFAULT_H,
                   help=f"FMU internal step, s (default {DEFAULT_H:g}, the FMU's; the FMU accepts "
                        f"{H_RANGE[0]:g} to {H_RANGE[1]:g}, and at most {MAX_INTERNAL_STEPS:,} internal steps "
                        f"per cycle step)")


def add_run(p: argparse.ArgumentParser, out: str) -> None:
    p.add_argument("--workers", type=int_at_least(1, "worker processes"), default=2,
                   help="parallel worker processes (default 2)")
    p.add_argument("--cache-dir", default="build/cache", help="DDP solution, FMU and replay cache (default build/cache)")
    p.add_argument("--out", default=out, help=f"output folder (default {out})")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    p.add_argument("--executor", choices=("local", "dask"), default="local",
                   help="local process pool (default) or Dask (a LocalCluster unless --scheduler is given)")
    p.add_argument("--scheduler", default=None, metavar="tcp://HOST:PORT", help="an existing Dask scheduler")
