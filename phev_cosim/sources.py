"""Cache identity by content: hashes of the source files a cached result's numbers depend on.

A cached DDP solution is valid while the model, the DDP problem and the generic solver are the
same code (:data:`SOLUTION_SOURCES`); a cached replay while its solution, the FMU's own files and
the replay code are (:data:`REPLAY_SOURCES`). Nothing is bumped by hand, and an edit elsewhere (a
report, the command line) keeps every cached result. Imports nothing from the package, so every
layer can use it.
"""
from __future__ import annotations

import hashlib
from functools import lru_cache
from pathlib import Path

#: the folder that holds the ``phev_cosim`` and ``ddp`` packages (and ``fmu_src`` in a checkout)
ROOT = Path(__file__).resolve().parents[1]
#: what a DDP solution's numbers depend on (folders and files relative to :data:`ROOT`)
SOLUTION_SOURCES = ("phev_cosim/model", "phev_cosim/dp", "ddp")
#: what a replay's numbers depend on besides its solution: the FMU's own files (the slave, its
#: integrator and the model it integrates, its model description) and the replay code (the
#: master, the replay loop and the DDP's prediction)
REPLAY_SOURCES = ("fmu_src/phev_powertrain.py", "phev_cosim/_fmu_src/phev_powertrain.py",   # checkout, installed
                  "phev_cosim/fmu/simulator.py", "phev_cosim/fmu/build.py",
                  "phev_cosim/model", "phev_cosim/fmu/run.py", "phev_cosim/validation/replay.py",
                  "phev_cosim/dp/forward.py", "phev_cosim/dp/policy.py", "phev_cosim/dp/controller.py",
                  "phev_cosim/validation/diagnostics.py")


def source_files(paths: tuple[str, ...], root: Path = ROOT) -> list[Path]:
    """Every file under ``paths`` (files or folders relative to ``root``), byte code left out,
    in a fixed order; a path that does not exist (``fmu_src`` of an installed package) adds none."""
    out: list[Path] = []
    for rel in paths:
        p = root / rel
        found = [p] if p.is_file() else sorted(f for f in p.rglob("*") if f.is_file()) if p.is_dir() else []
        out += [f for f in found if "__pycache__" not in f.parts and f.suffix != ".pyc"]
    return out


@lru_cache(maxsize=16)
def _digest(paths: tuple[str, ...], root: Path) -> str:
    h = hashlib.sha256()
    for f in source_files(paths, root):
        h.update(f.relative_to(root).as_posix().encode() + b"\0")
        h.update(f.read_bytes())
        h.update(b"\0")
    return h.hexdigest()[:16]


def source_hash(paths: tuple[str, ...], root: Path | None = None) -> str:
    """A short hash of the names and contents of the files under ``paths`` (read once per
    process and ``root``: the code a process runs does not change under it)."""
    return _digest(tuple(paths), Path(ROOT if root is None else root).resolve())


def solution_source_hash(root: Path | None = None) -> str:
    """The hash of the code a DDP solution's numbers depend on (model, dp, ddp)."""
    return source_hash(SOLUTION_SOURCES, root)


def replay_source_hash(root: Path | None = None) -> str:
    """The hash of the FMU's own files and the replay code (a replay's key adds its solution)."""
    return source_hash(REPLAY_SOURCES, root)
