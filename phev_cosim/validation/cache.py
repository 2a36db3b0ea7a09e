"""The cache of DDP solutions, FMUs and replays: crash-safe writes, identity checks, a size policy.

- Every file is written to a temporary name in its own folder and renamed into place when
  complete (:mod:`phev_cosim.io`), so a crash or a full disk can leave a temporary file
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
import re
import shutil
import time
import zipfile
import zlib
from pathlib import Path

from ..errors import InputError
from ..io import loads_checked, remove_orphaned_temp_folders

#: temporaries older than this (s) belong to a crashed writer and are removed by prune()
STALE_TMP_S = 3600.0


#: the marker that makes a folder a cache: the cache command touches no folder without it, and
#: its lock is held shared by every running validate or sweep and exclusively by pruning
MARKER = ".phev-cosim-cache"
#: what this tool writes into a cache, by folder: solutions (a file, or for a streamed solve a
#: folder ``.ddp``) and FMUs at the top, replay summaries in replays/ (each also set aside as
#: ``<name>.bad-<time>-<pid>`` or as a temporary)
_ENTRIES = {"": re.compile(r"^(?:ddp_[0-9a-f]+\.(?:npz|ddp)|PhevPowertrain_[0-9a-f]+_[0-9a-f]+\.fmu)$"),
            "replays": re.compile(r"^[0-9a-f]+\.json$")}
_SET_ASIDE = re.compile(r"^(.+)\.bad-[0-9T]+(?:-\d+)?$")
_TMP = re.compile(r"^\.(.+)\.\d+\.[0-9a-f]+\.tmp$")
#: the folder a streamed solve writes into, ``.<name>.<pid>.tmp``, renamed to ``<name>`` when done
_TMP_FOLDER = re.compile(r"^\.(.+\.ddp)\.(\d+)\.tmp$")


def remove_stale_temporaries(folder: str | Path, names: re.Pattern | None = None) -> int:
    """Remove the temporaries a crashed writer of this tool left in ``folder`` (not below it):
    named ``.<name>.<pid>.<n>.tmp`` for a ``<name>`` this tool writes there (``names``; default:
    the cache's entries) and older than :data:`STALE_TMP_S`. Returns how many."""
    names = names or _ENTRIES[""]
    d = Path(folder)
    n = 0
    now = time.time()
    for f in d.glob(".*.tmp") if d.is_dir() else ():
        try:
            if f.is_dir() and not f.is_symlink():
                # a streamed solve's folder: stale once its writer is gone and it is old
                m = _TMP_FOLDER.match(f.name)
                if m and names.match(m.group(1)) and not _alive(int(m.group(2))) \
                        and now - entry_mtime(f) > STALE_TMP_S:
                    shutil.rmtree(f, ignore_errors=True)
                    n += 1
                continue
            m = _TMP.match(f.name)
            if m and names.match(m.group(1)) and now - f.stat().st_mtime > STALE_TMP_S:
                f.unlink()
                n += 1
        except FileNotFoundError:
            pass
    return n


def _alive(pid: int) -> bool:
    """Is process ``pid`` running (on this machine)?"""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def mark_cache(cache_dir: str | Path) -> Path:
    """Make ``cache_dir`` (created if needed) a cache of this tool: write its marker if absent."""
    d = Path(cache_dir)
    d.mkdir(parents=True, exist_ok=True)
    try:        # created once and never replaced: the lock lives on this file (its inode)
        fd = os.open(d / MARKER, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
    except FileExistsError:
        return d
    with os.fdopen(fd, "w") as f:
        f.write(json.dumps({"what": "phev-cosim cache: DDP solutions, FMUs, replay summaries", "layout": 1}) + "\n")
    return d


def open_cache(cache_dir: str | Path) -> Path:
    """Make ``cache_dir`` a marked cache (created if needed) and remove what crashed writers of
    this tool left in it: stale temporaries of its own entries, nothing else."""
    d = mark_cache(cache_dir)
    for sub, entry in _ENTRIES.items():
        remove_stale_temporaries(d / sub, entry)
    remove_orphaned_temp_folders()                 # FMU builds and FMPy extractions of killed runs
    return d


@contextlib.contextmanager
def cache_lock(cache_dir: str | Path, exclusive: bool = False, log=print):
    """The cache's lock (on its marker): shared while a validate or sweep uses it, exclusive while
    pruning, so that pruning never removes a file a running process uses (it waits for them)."""
    import fcntl
    marker = mark_cache(cache_dir) / MARKER
    fd = os.open(marker, os.O_RDONLY)
    try:
        mode = fcntl.LOCK_EX if exclusive else fcntl.LOCK_SH
        try:
            fcntl.flock(fd, mode | fcntl.LOCK_NB)
        except BlockingIOError:
            log(f"{cache_dir}: in use by a running validate or sweep; waiting for it to finish" if exclusive
                else f"{cache_dir}: being pruned; waiting")
            fcntl.flock(fd, mode)
        yield
    finally:
        os.close(fd)


def set_aside(path: str | Path, reason: str) -> str:
    """Rename a damaged or foreign cache file out of the way; return the one-line warning."""
    path = Path(path)
    dest = path.with_name(f"{path.name}.bad-{time.strftime('%Y%m%dT%H%M%S')}-{os.getpid()}")
    try:
        os.replace(path, dest)
    except FileNotFoundError:            # another process set it aside first
        return f"{path}: {reason}; already set aside by another run, rebuilding"
    return f"{path}: {reason}; set aside as {dest.name} and rebuilt"


def read_json_or_none(path: str | Path, log=print, need: tuple[str, ...] = ()):
    """The checksummed JSON object in ``path`` (:func:`phev_cosim.io.dumps_checked`), or None if
    there is none; a file that does not parse, fails its checksum or lacks a key of ``need`` is
    set aside with a one-line warning (and None returned, so the caller computes it again)."""
    path = Path(path)
    if not path.exists():
        return None
    try:
        obj = loads_checked(path.read_text())
        missing = [k for k in need if k not in obj]
        if missing:
            raise ValueError(f"no {', '.join(missing)}")
        return obj
    except (OSError, ValueError) as e:
        log(f"warning: {set_aside(path, f'unusable ({type(e).__name__}: {e})')}")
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
    except (OSError, zipfile.BadZipFile, ValueError, KeyError, zlib.error) as e:   # zlib: a damaged compressed member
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


def cache_files(cache_dir: str | Path) -> dict[str, list[Path]]:
    """The files of the cache that this tool made, by kind: ``entries`` (solutions, FMUs, replay
    summaries), ``set_aside``, ``temporaries``; anything else in the folder is not touched."""
    out: dict[str, list[Path]] = {"entries": [], "set_aside": [], "temporaries": []}
    for sub, entry in _ENTRIES.items():
        folder = Path(cache_dir) / sub
        for f in sorted(folder.iterdir()) if folder.is_dir() else ():
            if f.is_symlink() or not (f.is_file() or f.is_dir()):
                continue
            if f.is_dir() and not (f.name.endswith(".ddp") or ".ddp." in f.name):
                continue                         # a folder entry is a streamed solution
            tmp = _TMP_FOLDER if f.is_dir() else _TMP
            if entry.match(f.name):
                out["entries"].append(f)
            elif (m := _SET_ASIDE.match(f.name)) and entry.match(m.group(1)):
                out["set_aside"].append(f)
            elif (m := tmp.match(f.name)) and entry.match(m.group(1)):
                out["temporaries"].append(f)
    return out


def entry_bytes(f: Path) -> int:
    """Bytes of a cache entry: a file's size, or the sum over a streamed solution's folder."""
    if f.is_dir():
        return sum(g.stat().st_size for g in f.rglob("*") if g.is_file())
    return f.stat().st_size


def _newest(f: Path, when: str) -> float:
    """The latest ``st_<when>`` of an entry: for a folder, of it and its files (a streamed solve
    writes and reads its files, which does not touch the folder's own times)."""
    files = [f] + ([g for g in f.rglob("*") if g.is_file()] if f.is_dir() else [])
    return max(getattr(g.stat(), f"st_{when}") for g in files)


def entry_mtime(f: Path) -> float:
    """When an entry was last written."""
    return _newest(f, "mtime")


def entry_atime(f: Path) -> float:
    """When an entry was last read."""
    return _newest(f, "atime")


def check_cache(cache_dir: str | Path) -> Path:
    """``cache_dir`` if it is a cache of this tool (it has the marker); else :class:`InputError`."""
    d = Path(cache_dir)
    if not d.is_dir():
        raise InputError(f"--cache-dir {d}: no such folder")
    if not (d / MARKER).is_file():
        raise InputError(f"--cache-dir {d}: not a phev-cosim cache (no {MARKER} marker, which validate and sweep "
                         f"write); nothing removed")
    return d


def prune(cache_dir: str | Path, max_bytes: int | None = None, keep: tuple[str, ...] = (), log=print) -> dict:
    """Remove set-aside files, stale temporaries and FMUs of other code versions; then, with
    ``max_bytes``, the least recently used entries until the cache fits. Only files this tool
    made (:func:`cache_files`) in a marked cache (:func:`check_cache`) are touched, under the
    cache's exclusive lock. Returns what it did."""
    from ..fmu.build import code_tag
    d = check_cache(cache_dir)
    removed, freed = [], 0
    tag = code_tag()
    with cache_lock(d, exclusive=True, log=log):
        files = cache_files(d)
        now = time.time()
        stale = files["set_aside"] + [f for f in files["temporaries"] if now - entry_mtime(f) > STALE_TMP_S]
        stale += [f for f in files["entries"] if f.suffix == ".fmu" and not f.name.endswith(f"_{tag}.fmu")]
        for f in stale:
            if f.name not in keep:
                freed += entry_bytes(f)
                _remove(f)
                removed.append(f)
        live = sorted((f for f in files["entries"] if f not in removed), key=entry_atime)
        size = sum(entry_bytes(f) for f in live)
        if max_bytes is not None:
            for f in live:
                if size <= max_bytes:
                    break
                if f.name in keep:
                    continue
                s = entry_bytes(f)
                _remove(f)
                size -= s
                freed += s
                removed.append(f)
    for f in removed:
        log(f"removed {f}")
    return {"removed": len(removed), "freed_bytes": freed, "size_bytes": size}


def _remove(f: Path) -> None:
    if f.is_dir() and not f.is_symlink():
        shutil.rmtree(f, ignore_errors=True)
        return
    f.unlink(missing_ok=True)
    if f.suffix == ".fmu":
        Path(f"{f}.lock").unlink(missing_ok=True)           # an FMU's build lock goes with it


def cache_size(cache_dir: str | Path) -> int:
    """Bytes of the cache's own entries (what the size policy counts)."""
    return sum(entry_bytes(f) for f in cache_files(cache_dir)["entries"]) if Path(cache_dir).is_dir() else 0
