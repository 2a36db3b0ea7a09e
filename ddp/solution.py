"""Policy and cost-to-go storage: one compressed ``.npz`` file with its metadata."""
from __future__ import annotations

import json
import os
import zipfile
import zlib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .steps import StepStore


def policy_dtype(n_inputs: int) -> np.dtype:
    """The smallest unsigned integer type that holds every input index."""
    for dt in (np.uint8, np.uint16, np.uint32):
        if n_inputs - 1 <= np.iinfo(dt).max:
            return np.dtype(dt)
    return np.dtype(np.uint64)


class SolutionMismatch(ValueError):
    """A saved solution does not belong to the problem it is used with."""


@dataclass(eq=False)
class Solution:
    """A solved DDP: ``policy[k, x]`` and the cost-to-go.

    ``c2g0`` is the cost-to-go at step 0 (float64); ``c2g`` optionally every step (a
    :class:`~ddp.steps.StepStore` of ``n_steps + 1`` rows, float32; for a level-set solve the
    raw ``J`` of :mod:`ddp.interp`, whose feasibility is ``level <= 0``, the level in 16-bit
    codes that keep its sign exact). ``meta`` holds the problem's
    identity (parameter hash, cycle, mesh), the engine, versions, partitions, memory, timings.
    """

    policy: np.ndarray
    c2g0: np.ndarray
    n1: int
    n2: int
    meta: dict = field(default_factory=dict)
    c2g: StepStore | None = None
    feasible: np.ndarray | None = None    # packed bits per step: cost-to-go below the penalty
    level: StepStore | None = None        # level-set problems: level L per step

    def feasible_at(self, k: int) -> np.ndarray:
        """Boolean mask over states: the cost-to-go at step ``k`` is below the infeasibility cost."""
        if self.feasible is None:
            raise ValueError("this solution was solved without store_feasible=True")
        return np.unpackbits(self.feasible[k], count=self.n1 * self.n2).astype(bool)

    @property
    def n_steps(self) -> int:
        return self.policy.shape[0]

    @property
    def nbytes(self) -> int:
        """Bytes held in memory by the arrays."""
        parts = [self.policy, self.c2g0, self.feasible, self.c2g, self.level]
        return sum(p.nbytes for p in parts if p is not None)

    def save(self, path: str | Path, compresslevel: int = 1) -> Path:
        """Write one compressed ``.npz`` (ZIP, deflate): to a temporary name in the same folder,
        then renamed into place, so a crash or a full disk never leaves a partial file under
        ``path``."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        arrays = {"policy": self.policy, "c2g0": self.c2g0, "shape": np.array([self.n1, self.n2]),
                  "meta": np.array(json.dumps(self.meta, sort_keys=True, default=str))}
        if self.c2g is not None:
            arrays.update(self.c2g.arrays("c2g"))
        if self.feasible is not None:
            arrays["feasible"] = self.feasible
        if self.level is not None:
            arrays.update(self.level.arrays("level"))
        tmp = path.with_name(f".{path.name}.{os.getpid()}.{id(self):x}.tmp")
        try:
            with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED, compresslevel=compresslevel) as zf:
                for name, a in arrays.items():
                    with zf.open(f"{name}.npy", "w", force_zip64=True) as fh:
                        np.lib.format.write_array(fh, np.asanyarray(a), allow_pickle=False)
            with open(tmp, "rb") as fh:
                os.fsync(fh.fileno())
            os.replace(tmp, path)
        except OSError as e:            # name the file (a write's ENOSPC names none)
            if e.errno:
                raise type(e)(e.errno, e.strerror, str(path)) from e
            raise
        finally:
            tmp.unlink(missing_ok=True)
        return path

    @classmethod
    def load(cls, path: str | Path, expect: dict | None = None) -> Solution:
        """Load a solution; with ``expect``, every key given must match the file's metadata.

        Raises :class:`SolutionMismatch` naming the file when it cannot be read (damaged,
        truncated, empty, not a solution) or was solved for another problem.
        """
        path = Path(path)
        try:
            with np.load(path, allow_pickle=False) as z:
                meta = json.loads(str(z["meta"]))
                n1, n2 = (int(a) for a in z["shape"])
                sol = cls(z["policy"], z["c2g0"], n1, n2, meta,
                          StepStore.from_arrays(z, "c2g", n1, n2) if "c2g" in z.files else None,
                          z["feasible"] if "feasible" in z.files else None,
                          StepStore.from_arrays(z, "level", n1, n2) if "level" in z.files else None)
        except (OSError, KeyError, ValueError, EOFError, zipfile.BadZipFile, zlib.error) as e:
            raise SolutionMismatch(f"{path}: not a readable DDP solution ({type(e).__name__}: {e})") from None
        if sol.policy.shape[1:] != (n1 * n2,) or sol.c2g0.shape != (n1 * n2,):
            raise SolutionMismatch(f"{path}: arrays do not match their stated mesh {n1} x {n2}")
        for key, want in (expect or {}).items():
            have = meta.get("problem", {}).get(key)
            if json.dumps(have, sort_keys=True, default=str) != json.dumps(want, sort_keys=True, default=str):
                raise SolutionMismatch(f"{path}: solved for {key} = {have!r}, but this problem has {want!r}")
        return sol
