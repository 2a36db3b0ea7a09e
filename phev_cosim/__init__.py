"""phev-cosim: DDP energy management of a power-split PHEV, checked against an FMI 2.0 FMU.

The data flow, one way, one subpackage per stage::

    model/       cycle, vehicle parameters, the powertrain equations (the only copy of the physics)
    dp/          the vehicle as a ``ddp`` problem, its variants, the DDP's own prediction
    fmu/         the same equations in continuous time as an FMI 2.0 co-simulation FMU
    validation/  the FMU replays the DDP's policy; gaps between prediction and FMU
    reports/     tables and figures; studies and benchmarks
    cli/         ``python -m phev_cosim``

The names below are the facade: one import is enough for the common work::

    from phev_cosim import load_params, load_cycle, PHEVProblem, MeshSpec, solve, predict
    prob = PHEVProblem(load_params(), load_cycle("udds"), MeshSpec(n_s=621))
    df, prediction = predict(prob, solve(prob), soc0=0.8)

Everything but the model is imported on first use, so that the FMU, which bundles this package,
needs nothing beyond NumPy.
"""
from __future__ import annotations

from importlib import import_module

from .model.cycles import CycleError, DriveCycle, load_cycle
from .model.params import ParameterError, Params, load_params
from .model.powertrain import ModelOptions

__version__ = "0.1.0"

#: facade name -> module that defines it (imported lazily, see the module docstring)
_LAZY = {
    "PHEVProblem": ".dp.problem", "MeshSpec": ".dp.problem",
    "Variant": ".dp.variants", "VARIANTS": ".dp.variants", "variant": ".dp.variants",
    "predict": ".dp.forward", "forward_pass": ".dp.forward", "Prediction": ".dp.forward",
    "InterpolatedPolicy": ".dp.policy", "forward_interpolated": ".dp.policy",
    "build_fmu": ".fmu.build", "FmuRunner": ".fmu.run", "PowertrainSimulator": ".fmu.simulator",
    "replay": ".validation.replay", "ReplayResult": ".validation.replay",
    "ValidationConfig": ".validation.validate", "run_validation": ".validation.validate",
}


def __getattr__(name: str):
    if name == "solve":
        from ddp import solve
        return solve
    if name in _LAZY:
        return getattr(import_module(_LAZY[name], __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = ["load_params", "Params", "ParameterError", "load_cycle", "DriveCycle", "CycleError",
           "ModelOptions", "solve", *_LAZY, "__version__"]
