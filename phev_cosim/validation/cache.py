"""The cache of DDP solutions, FMUs and replays: crash-safe writes, identity checks, a size policy.

- Every file is written to a temporary name in its own folder and renamed into place when
  complete (:func:`atomic_write_bytes`), so a crash or a full disk can leave a temporary file
  behind but never a damaged file under a real name; :func:`prune` removes stale temporaries.
- A cached file that cannot be read, or that belongs to another run (a solution of another
  problem, an FMU of another vehicle or code version), is set aside (:func:`set_aside`: renamed
  to ``<name>.bad-<time>``) with a one-line warning naming it, and rebuilt.
- Concurrent writers of one entry (two runs, Dask workers on a shared file system) are safe: the
  rename is atomic, and an FMU build holds a lock file (``fcntl.flock``), so the second builder
  waits and then reuses the first one's FMU.
- :func:`prune` keeps the cache below a size (oldest use first) and removes set-aside files,
  temporaries and FMUs of other code versions.
"""
from __future__ import annotations

import contextlib
import json
import os
import shutil
import time
import zipfile
from pathlib import Path

#: temporaries older than this (s) belong to a crashed writer and are removed by prune()
STALE_TMP_S = 3600.0


def _tmp_name(path: Path) -> Path:
    return path.with_name(f".{path.name}.{os.getpid()}.{time.monotonic_ns():x}.tmp")


def atomic_write_bytes(path: str | Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` through a temporary file in the same folder and a rename."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = _tmp_name(path)
    try:
        with open(tmp, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    return path


def atomic_write_text(path: str | Path, text: str) -> Path:
    return atomic_write_bytes(path, text.encode())


def atomic_copy(src: str | Path, dst: str | Path) -> Path:
    return atomic_write_bytes(dst, Path(src).read_bytes())


def atomic_savefig(fig, path: str | Path, **kw) -> Path:
    """``fig.savefig`` through a temporary file and a rename."""
    import io
    buf = io.BytesIO()
    fig.savefig(buf, format=Path(path).suffix.lstrip(".") or "png", **kw)
    return atomic_write_bytes(path, buf.getvalue())


def remove_stale_temporaries(cache_dir: str | Path) -> int:
    """Remove temporaries a crashed writer left (older than :data:`STALE_TMP_S`); returns how many."""
    d = Path(cache_dir)
    n = 0
    if d.exists():
        now = time.time()
        for f in d.rglob("*.tmp"):
            try:
                if f.is_dir():      # a solve streaming to disk: its files change, not the folder
                    newest = max([g.stat().st_mtime for g in f.iterdir()] + [f.stat().st_mtime])
                    if now - newest > STALE_TMP_S:
                        shutil.rmtree(f, ignore_errors=True)
                        n += 1
                elif now - f.stat().st_mtime > STALE_TMP_S:
                    f.unlink()
                    n += 1
            except FileNotFoundError:
                pass
    return n


def set_aside(path: str | Path, reason: str) -> str:
    """Rename a damaged or foreign cache file out of the way; return the one-line warning."""
    path = Path(path)
    dest = path.with_name(f"{path.name}.bad-{time.strftime('%Y%m%dT%H%M%S')}-{os.getpid()}")
    try:
        os.replace(path, dest)
    except FileNotFoundError:            # another process set it aside first
        return f"{path}: {reason}; already set aside by another run, rebuilding"
    return f"{path}: {reason}; set aside as {dest.name} and rebuilt"


def read_json_or_none(path: str | Path, log=print):
    """The JSON in ``path``, or None if there is none; a damaged file is set aside (warning)."""
    path = Path(path)
    if not path.exists():
        return None
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError) as e:
        log(f"warning: {set_aside(path, f'unreadable ({type(e).__name__}: {e})')}")
        return None


@contextlib.contextmanager
def file_lock(path: str | Path):
    """An exclusive advisory lock on ``path`` (created if needed), held for the ``with`` block."""
    import fcntl
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "a+") as f:
        fcntl.flock(f.fileno(), fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(f.fileno(), fcntl.LOCK_UN)


def fmu_problem(path: Path, params, tag: str) -> str | None:
    """Why the cached FMU at ``path`` is not the FMU of ``params`` and this code (None if it is)."""
    try:
        with zipfile.ZipFile(path) as z:
            names = set(z.namelist())
            if "modelDescription.xml" not in names:
                return "no modelDescription.xml"
            if not any(n.startswith("binaries/linux64/") and n.endswith(".so") for n in names):
                return "no linux64 binary"
            if "resources/vehicle.json" not in names:
                return "no vehicle file"
            if json.loads(z.read("resources/vehicle.json")) != params.raw:
                return "built for another vehicle"
            if not any(n.startswith(f"resources/phev_cosim_{tag}/") for n in names):
                return "built from another code version"
            bad = z.testzip()
            if bad is not None:
                return f"damaged member {bad}"
    except (OSError, zipfile.BadZipFile, ValueError, KeyError) as e:
        return f"unreadable ({type(e).__name__}: {e})"
    return None


def cached_fmu(params, cache_dir: str | Path, log=print) -> Path:
    """The FMU of this vehicle and code, from the cache if a checked one is there, else built
    (under a lock, to a temporary name, then renamed)."""
    from ..fmu.build import build_fmu, bundle_tag, code_tag, vehicle_text
    tag = bundle_tag(vehicle_text(params))
    path = Path(cache_dir) / f"PhevPowertrain_{params.sha256[:12]}_{code_tag()}.fmu"
    with file_lock(path.with_name(path.name + ".lock")):
        if path.exists():
            why = fmu_problem(path, params, tag)
            if why is None:
                return path
            log(f"warning: {set_aside(path, why)}")
        build_fmu(path, params=params)
    return path


def prune(cache_dir: str | Path, max_bytes: int | None = None, keep: tuple[str, ...] = (), log=print) -> dict:
    """Remove set-aside files, stale temporaries and FMUs of other code versions; then, with
    ``max_bytes``, the least recently used entries until the cache fits. Returns what it did."""
    from ..fmu.build import code_tag
    d = Path(cache_dir)
    removed, freed = [], 0
    if not d.exists():
        return {"removed": 0, "freed_bytes": 0, "size_bytes": 0}
    tag = code_tag()
    now = time.time()
    files = [f for f in d.rglob("*") if f.is_file() and not f.name.endswith(".lock")]
    for f in files:
        n = f.name
        stale = (n.endswith(".tmp") and now - f.stat().st_mtime > STALE_TMP_S) or ".bad-" in n \
            or ".bad-" in f.parent.name \
            or (n.startswith("PhevPowertrain_") and n.endswith(".fmu") and not n.endswith(f"_{tag}.fmu"))
        if stale and n not in keep:
            freed += f.stat().st_size
            f.unlink(missing_ok=True)
            removed.append(n)
    # a solve streaming into a temporary folder is not an entry yet
    live = sorted((f for f in d.rglob("*") if f.is_file() and not f.name.endswith((".lock", ".tmp"))
                   and not f.parent.name.endswith(".tmp")),
                  key=lambda f: f.stat().st_atime)
    size = sum(f.stat().st_size for f in live)
    if max_bytes is not None:
        for f in live:
            if size <= max_bytes:
                break
            if f.name in keep:
                continue
            s = f.stat().st_size
            f.unlink(missing_ok=True)
            size -= s
            freed += s
            removed.append(f.name)
    for n in removed:
        log(f"removed {d / n}")
    return {"removed": len(removed), "freed_bytes": freed, "size_bytes": size}


def cache_size(cache_dir: str | Path) -> int:
    d = Path(cache_dir)
    return sum(f.stat().st_size for f in d.rglob("*") if f.is_file()) if d.exists() else 0
