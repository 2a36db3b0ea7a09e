"""Export a solved DDP as a controller FMU and the closed loop as an SSP system (docs/fmu.md).

The policy FMU starts the plant as the closed-loop replay does (:func:`phev_cosim.validation.replay.replay`):
from the DDP's prediction's start state, with the plant switches of the DDP's formulation.
"""
from __future__ import annotations

from pathlib import Path

from ddp import Solution

from ..control.policy_fmu import build_policy_fmu
from ..control.system import ssp_archive
from ..dp.forward import predict
from ..dp.problem import PHEVProblem
from ..dp.variants import Variant
from ..errors import InputError
from ..fmu.build import build_fmu
from ..fmu.simulator import DEFAULT_H, DEFAULT_INTEGRATOR
from ..io import atomic_write_bytes
from .replay import fmu_switches

POLICY_FILE, PLANT_FILE, SYSTEM_FILE = "PhevPolicy.fmu", "PhevPowertrain.fmu", "PhevSystem.ssp"


def start_values(problem: PHEVProblem, sol: Solution, soc0: float, h: float = DEFAULT_H,
                 integrator: str = DEFAULT_INTEGRATOR, prediction: tuple | None = None) -> dict:
    """The plant's start values and internal step as the closed-loop replay sets them."""
    _, pred = prediction if prediction is not None else predict(problem, sol, soc0)
    w0 = pred.omega0
    return {"soc0": float(pred.soc0), "engine_on0": bool(w0 > 0), "omega_ce0": float(w0) if w0 > 0 else 0.0,
            "h": float(h), "integrator": str(integrator)}


def export_policy(problem: PHEVProblem, sol: Solution, variant: Variant, soc0: float, out_dir: str | Path,
                  h: float = DEFAULT_H, integrator: str = DEFAULT_INTEGRATOR,
                  prediction: tuple | None = None) -> dict[str, Path]:
    """Write ``PhevPolicy.fmu``, ``PhevPowertrain.fmu`` and ``PhevSystem.ssp`` into ``out_dir``.

    The plant FMU is the one ``build-fmu`` makes, with the system's start values and switches
    as its defaults as well as bound in the SSD (for hosts that ignore the SSD's bindings).
    """
    if problem.cycle.grade is not None:
        # the policy FMU sends the plant the cycle's speed and acceleration, not yet its grade
        raise InputError(f"cycle {problem.cycle.name}: a cycle with road grade cannot be exported as a policy "
                         f"system yet (the policy FMU has no grade output); use a flat cycle")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    start = start_values(problem, sol, soc0, h, integrator, prediction)
    switches = fmu_switches(problem.variant)
    policy = build_policy_fmu(out / POLICY_FILE, problem, sol, variant, start, switches)
    plant = build_fmu(out / PLANT_FILE, params=problem.params, start_values={**start, **switches})
    ssp = atomic_write_bytes(out / SYSTEM_FILE, ssp_archive(policy, plant, {**start, **switches}, start,
                                                            problem.cycle.duration_s))
    return {"policy": policy, "plant": plant, "system": ssp}
