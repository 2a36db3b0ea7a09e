"""phev-cosim: DDP energy management of a power-split PHEV, checked against an FMI 2.0 FMU.

The data flow: cycle -> model -> DDP -> policy -> FMU replay -> report.
"""
from .params import load_params, Params, ParameterError
from .cycles import load_cycle, DriveCycle, CycleError
from .powertrain import ModelOptions

__version__ = "0.1.0"
__all__ = ["load_params", "Params", "ParameterError", "load_cycle", "DriveCycle", "CycleError",
           "ModelOptions", "__version__"]
