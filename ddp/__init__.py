"""A generic grid DDP engine (knows nothing about vehicles).

A problem offers a 2-D state mesh with a separable transition (see :mod:`ddp.problem`);
:func:`solve` runs the backward recursion with the ``numpy`` (partitioned arrays) or ``numba``
(fused parallel kernel) engine, :func:`rollout` the forward pass.
"""
__version__ = "0.1.0"

from .grid import Grid, buffered_linspace
from .memory import MemoryBudgetError, plan_partitions
from .problem import ProblemError, SeparableProblem, Stage, check_problem
from .rollout import Rollout, rollout
from .solution import Solution, SolutionMismatch
from .solver import ENGINES, solve, storage_bytes
from .steps import RowFile, StepStore
from .threads import prefer_openmp

# before any parallel loop of this package or its users starts (none runs at import)
prefer_openmp()

__all__ = ["Grid", "buffered_linspace", "MemoryBudgetError", "plan_partitions", "SeparableProblem",
           "Stage", "ProblemError", "check_problem", "Rollout", "rollout", "Solution", "SolutionMismatch", "ENGINES", "solve",
           "storage_bytes", "StepStore", "RowFile"]
