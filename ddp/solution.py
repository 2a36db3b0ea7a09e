"""Policy and cost-to-go storage: one compressed ``.npz`` file with its metadata, or, for a
solve streamed to disk (long drives), a folder of ``.npy`` files read a window at a time.

The folder holds ``policy.npy``, ``c2g0.npy`` and, as solved, ``feasible.npy``, ``c2g.npy`` and
``level.npy`` (with their per-row scales), and ``solution.json`` (format, mesh shape, kinds,
metadata), written last: a folder without it is incomplete.
"""
from __future__ import annotations

import json
import os
import shutil
import zipfile
import zlib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

try:                    # the same deflate streams as zlib's, several times faster to write
    from isal import isal_zlib as _isal_zlib
except ImportError:     # a platform without its wheels: the standard library's zlib
    _isal_zlib = None

from .steps import RowFile, StepStore

#: the folder format's name and version (a folder of another version is refused, not guessed at)
FOLDER_FORMAT = "ddp-solution-folder-1"
_INDEX = "solution.json"
_ROWS = ("policy", "feasible", "c2g", "level")      # per-step arrays: RowFiles when streamed


def _write_npy(fh, a) -> None:
    """One ``.npy`` entry; a :class:`RowFile` is copied row by row (never all in memory)."""
    if isinstance(a, RowFile):
        np.lib.format.write_array_header_2_0(fh, {"descr": np.lib.format.dtype_to_descr(a.dtype),
                                                  "fortran_order": False, "shape": a.shape})
        for k in range(len(a)):
            fh.write(a[k].tobytes())
    else:
        np.lib.format.write_array(fh, np.asanyarray(a), allow_pickle=False)


def _open_member(zf: zipfile.ZipFile, name: str, compresslevel: int):
    """Member ``name`` of ``zf`` (deflated) open for writing. At levels 1-3, where ISA-L
    (``isal``) is installed, its deflater replaces zlib's in the standard library's member writer:
    the member is the same standard deflate stream any zip reader (``np.load``) reads, written
    about seven times as fast as by zlib at level 1 with the same ratio (measured,
    docs/benchmarks.md, speed round 13). Elsewhere zlib's, at ``compresslevel``."""
    fh = zf.open(name, "w", force_zip64=True)
    if _isal_zlib is not None and 1 <= compresslevel <= 3 and hasattr(fh, "_compressor") and fh._file_size == 0:
        fh._compressor = _isal_zlib.compressobj(compresslevel, _isal_zlib.DEFLATED, -15)
    return fh


def _fsync(path: Path) -> None:
    with open(path, "rb") as fh:
        os.fsync(fh.fileno())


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
        """Bytes held in memory by the arrays (of a streamed array: its mapped window)."""
        parts = [self.policy, self.c2g0, self.feasible, self.c2g, self.level]
        return sum(p.nbytes for p in parts if p is not None)

    @property
    def streamed(self) -> bool:
        """The per-step arrays live in files (a solve streamed to disk), not in memory."""
        return isinstance(self.policy, RowFile)

    def _arrays(self) -> dict:
        arrays = {"policy": self.policy, "c2g0": self.c2g0}
        if self.c2g is not None:
            arrays.update(self.c2g.arrays("c2g"))
        if self.feasible is not None:
            arrays["feasible"] = self.feasible
        if self.level is not None:
            arrays.update(self.level.arrays("level"))
        return arrays

    def save(self, path: str | Path, compresslevel: int = 1) -> Path:
        """Write one compressed ``.npz`` (ZIP, deflate), or with a ``path`` that does not end in
        ``.npz`` a solution folder (the module docstring): to a temporary name in the same
        folder, then renamed into place, so a crash or a full disk never leaves a partial file
        under ``path``. A streamed solution's own files are moved, not copied."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        if path.suffix != ".npz":
            return self._save_folder(path)
        arrays = {**self._arrays(), "shape": np.array([self.n1, self.n2]),
                  "meta": np.array(json.dumps(self.meta, sort_keys=True, default=str))}
        tmp = path.with_name(f".{path.name}.{os.getpid()}.{id(self):x}.tmp")
        try:
            with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED, compresslevel=compresslevel) as zf:
                for name, a in arrays.items():
                    with _open_member(zf, f"{name}.npy", compresslevel) as fh:
                        _write_npy(fh, a)
            _fsync(tmp)
            os.replace(tmp, path)
        except OSError as e:            # name the file (a write's ENOSPC names none)
            if e.errno:
                raise type(e)(e.errno, e.strerror, str(path)) from e
            raise
        finally:
            tmp.unlink(missing_ok=True)
        return path

    def _save_folder(self, path: Path) -> Path:
        arrays = self._arrays()
        files = {name: a for name, a in arrays.items() if isinstance(a, RowFile)}
        homes = {a.path.parent for a in files.values()}
        # a streamed solve's own folder (its files and nothing else) becomes the solution
        own = len(homes) == 1 and next(iter(homes)) != path and all(a.path.name == f"{n}.npy" for n, a in files.items())
        build = next(iter(homes)) if own else path.with_name(f".{path.name}.{os.getpid()}.{id(self):x}.tmp")
        build.mkdir(exist_ok=True)
        try:
            for name, a in arrays.items():
                if name.endswith("_kind") or (own and name in files):
                    continue
                with open(build / f"{name}.npy", "wb") as fh:
                    _write_npy(fh, a)
                _fsync(build / f"{name}.npy")
            index = {"format": FOLDER_FORMAT, "shape": [self.n1, self.n2], "meta": self.meta,
                     "arrays": sorted(n for n in arrays if not n.endswith("_kind")),
                     "kinds": {p: getattr(self, p).kind for p in ("c2g", "level") if getattr(self, p) is not None}}
            (build / _INDEX).write_text(json.dumps(index, sort_keys=True, default=str))
            _fsync(build / _INDEX)
            old = None
            if path.exists():           # replace a previous solution: set it aside, then drop it
                old = path.with_name(f".{path.name}.{os.getpid()}.old")
                os.replace(path, old)
            os.replace(build, path)
            if old is not None:
                shutil.rmtree(old, ignore_errors=True) if old.is_dir() else old.unlink(missing_ok=True)
        except BaseException:
            if not own:
                shutil.rmtree(build, ignore_errors=True)
            raise
        if own:
            for a in files.values():
                a.path = path / a.path.name
        return path

    @classmethod
    def _load_folder(cls, path: Path) -> Solution:
        index = json.loads((path / _INDEX).read_text())
        if index.get("format") != FOLDER_FORMAT:
            raise ValueError(f"folder format {index.get('format')!r}, this version reads {FOLDER_FORMAT!r}")
        n1, n2 = (int(x) for x in index["shape"])
        z = {}
        for name in index["arrays"]:
            f = path / f"{name}.npy"
            z[name] = RowFile(f) if name in _ROWS else np.load(f, allow_pickle=False)
        for prefix, kind in index["kinds"].items():
            z[f"{prefix}_kind"] = np.array(kind)
        return cls(z["policy"], z["c2g0"], n1, n2, index["meta"],
                   StepStore.from_arrays(z, "c2g", n1, n2) if "c2g" in z else None, z.get("feasible"),
                   StepStore.from_arrays(z, "level", n1, n2) if "level" in z else None)

    @classmethod
    def load(cls, path: str | Path, expect: dict | None = None) -> Solution:
        """Load a solution; with ``expect``, every key given must match the file's metadata.

        Raises :class:`SolutionMismatch` naming the file when it cannot be read (damaged,
        truncated, empty, not a solution) or was solved for another problem.
        """
        path = Path(path)
        try:
            if path.is_dir():
                sol = cls._load_folder(path)
            else:
                with np.load(path, allow_pickle=False) as z:
                    n1, n2 = (int(a) for a in z["shape"])
                    sol = cls(z["policy"], z["c2g0"], n1, n2, json.loads(str(z["meta"])),
                              StepStore.from_arrays(z, "c2g", n1, n2) if "c2g" in z.files else None,
                              z["feasible"] if "feasible" in z.files else None,
                              StepStore.from_arrays(z, "level", n1, n2) if "level" in z.files else None)
            n1, n2, meta = sol.n1, sol.n2, sol.meta
        except (OSError, KeyError, ValueError, EOFError, zipfile.BadZipFile, zlib.error) as e:
            raise SolutionMismatch(f"{path}: not a readable DDP solution ({type(e).__name__}: {e})") from None
        if sol.policy.shape[1:] != (n1 * n2,) or sol.c2g0.shape != (n1 * n2,):
            raise SolutionMismatch(f"{path}: arrays do not match their stated mesh {n1} x {n2}")
        for key, want in (expect or {}).items():
            have = meta.get("problem", {}).get(key)
            if json.dumps(have, sort_keys=True, default=str) != json.dumps(want, sort_keys=True, default=str):
                raise SolutionMismatch(f"{path}: solved for {key} = {have!r}, but this problem has {want!r}")
        return sol
