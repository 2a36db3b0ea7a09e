"""Files written whole: the one home of phev_cosim's crash-safe writes (bottom layer, stdlib only).

Every file goes to a temporary name in its own folder (``.<name>.<pid>.<n>.tmp``), is fsynced and
renamed into place, so a crash or a full disk can leave a temporary behind but never a partial
file under a real name. A write that fails (full disk, read-only folder) raises ``OSError`` whose
``filename`` is the final path, so the command line can say in one line what could not be
written. ``model``, ``fmu``, ``validation`` and ``reports`` all write through here; the generic
``ddp`` package, which imports nothing from phev_cosim, keeps its own small writer.
"""
from __future__ import annotations

import contextlib
import hashlib
import io
import itertools
import json
import os
import re
import shutil
from collections.abc import Iterator
from pathlib import Path

from .errors import InputError

_counter = itertools.count()
#: the temporaries this package (and ddp's writer) make: only these are ever cleaned up
TMP_PATTERN = re.compile(r"^\..+\.\d+\.[0-9a-f]+\.tmp$")


def tmp_name(path: Path) -> Path:
    """A temporary name beside ``path``, unique per process and call."""
    return path.with_name(f".{path.name}.{os.getpid()}.{next(_counter):x}.tmp")


def _named(e: OSError, path: Path) -> OSError:
    """The same error, naming the final path (a write's ENOSPC names no file)."""
    return type(e)(e.errno, f"{e.strerror or e}", str(path)) if e.errno else e


@contextlib.contextmanager
def atomic_file(path: str | Path) -> Iterator[io.BufferedWriter]:
    """Open a temporary beside ``path`` for binary writing; on success fsync and rename it to
    ``path``, on any failure remove it and re-raise (an ``OSError`` names ``path``)."""
    path = Path(path)
    tmp = tmp_name(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        with open(tmp, "wb") as f:
            yield f
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except OSError as e:
        raise _named(e, path) from e
    finally:
        with contextlib.suppress(OSError):
            tmp.unlink(missing_ok=True)


def atomic_write_bytes(path: str | Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` through a temporary file in the same folder and a rename."""
    with atomic_file(path) as f:
        f.write(data)
    return Path(path)


def atomic_write_text(path: str | Path, text: str) -> Path:
    return atomic_write_bytes(path, text.encode())


def atomic_copy(src: str | Path, dst: str | Path) -> Path:
    return atomic_write_bytes(dst, Path(src).read_bytes())


def figure_bytes(fig, fmt: str = "png", **kw) -> bytes:
    """``fig.savefig`` into memory: the file's bytes."""
    buf = io.BytesIO()
    fig.savefig(buf, format=fmt, **kw)
    return buf.getvalue()


def atomic_savefig(fig, path: str | Path, **kw) -> Path:
    """``fig.savefig`` through a temporary file and a rename."""
    return atomic_write_bytes(path, figure_bytes(fig, Path(path).suffix.lstrip(".") or "png", **kw))


# -- checksummed JSON: a cached result that was edited or damaged is recognised -----------------
def dumps_checked(obj: dict, **kw) -> str:
    """``obj`` as JSON with a ``sha256`` of its canonical form added (``loads_checked`` tests it)."""
    body = {k: v for k, v in obj.items() if k != "sha256"}
    return json.dumps({**body, "sha256": _digest(body)}, **kw)


def loads_checked(text: str) -> dict:
    """The object :func:`dumps_checked` wrote, without its checksum; ``ValueError`` saying why if
    the text is not JSON, not an object, has no checksum or fails it."""
    obj = json.loads(text)
    if not isinstance(obj, dict):
        raise ValueError(f"a JSON {type(obj).__name__}, not an object")
    if "sha256" not in obj:
        raise ValueError("no checksum")
    body = {k: v for k, v in obj.items() if k != "sha256"}
    if obj["sha256"] != _digest(body):
        raise ValueError("checksum does not match the content (edited or damaged)")
    return body


def _digest(body: dict) -> str:
    return hashlib.sha256(json.dumps(body, sort_keys=True, separators=(",", ":")).encode()).hexdigest()


def file_sha256(path: str | Path) -> str:
    """The SHA-256 of a file's bytes (what a run id or cache key hashes for an input file)."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


# -- a folder this tool must write, checked before any work ------------------------------------
def check_writable(folder: str | Path, option: str, name: str | Path | None = None) -> Path:
    """Create ``folder`` if needed and prove it writable with a temporary file; else
    :class:`InputError` naming the option and the folder (or ``name``, what the user gave)."""
    folder = Path(folder)
    try:
        folder.mkdir(parents=True, exist_ok=True)
        probe = tmp_name(folder / "write-check")
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as e:
        raise InputError(f"{option} {name or folder}: cannot write there ({e.strerror or e})") from None
    return folder


# -- an output folder written as a unit --------------------------------------------------------
#: written into every output folder published by :func:`atomic_folder`
OUTPUT_MARKER = ".phev-cosim-output"
#: staging and replaced folders older than this (s) belong to a crashed run and are removed
STALE_FOLDER_S = 3600.0


def check_output_folder(out: str | Path, option: str = "--out") -> Path:
    """Refuse (:class:`InputError`), before any work, an output folder that cannot be written or
    replaced as a whole: one whose parent is not writable, or an existing folder holding files
    this tool did not write (no :data:`OUTPUT_MARKER` and no earlier ``results.json``)."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise InputError(f"{option} {out}: exists and is not a folder")
    check_writable(out.parent, option, out)          # the folder is renamed into place there
    if out.is_dir():
        names = {f.name for f in out.iterdir()}
        if names and not names & {OUTPUT_MARKER, "results.json"}:
            raise InputError(f"{option} {out}: holds files this tool did not write (it replaces the folder as "
                             f"a whole); choose a new or empty folder")
        check_writable(out, option)
    return out


@contextlib.contextmanager
def atomic_folder(out: str | Path) -> Iterator[Path]:
    """Yield a staging folder beside ``out``; when the block succeeds it replaces ``out`` whole
    (rename), so that a reader never sees files of two runs side by side and a crash or a full
    disk leaves the previous folder as it was. On failure the staging folder is removed."""
    out = Path(out)
    _remove_stale_folders(out)
    tag = f"{os.getpid()}.{next(_counter):x}"
    stage = out.with_name(f".{out.name}.{tag}.tmpdir")
    stage.mkdir(parents=True)
    try:
        yield stage
        (stage / OUTPUT_MARKER).write_text("written as a whole by phev-cosim; replaced as a whole by its next run\n")
        if out.exists():
            old = out.with_name(f".{out.name}.{tag}.old")
            os.rename(out, old)
            os.rename(stage, out)
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.rename(stage, out)
    except OSError as e:
        shutil.rmtree(stage, ignore_errors=True)
        raise _named(e, out) from e
    except BaseException:
        shutil.rmtree(stage, ignore_errors=True)
        raise


def _remove_stale_folders(out: Path) -> None:
    """What a run killed while publishing ``out`` left beside it (its staging or replaced folder)."""
    import time
    rx = re.compile(rf"^\.{re.escape(out.name)}\.\d+\.[0-9a-f]+\.(?:tmpdir|old)$")
    parent = out.parent
    for f in parent.glob(f".{out.name}.*") if parent.is_dir() else ():
        with contextlib.suppress(OSError):
            if rx.match(f.name) and f.is_dir() and time.time() - f.stat().st_mtime > STALE_FOLDER_S:
                shutil.rmtree(f)


# -- temporary folders of FMU builds and FMPy extractions ----------------------------------------
_TEMP_FOLDER = re.compile(r"^phev_(?:fmu|fmpy)_(\d+)_")


def temp_folder(kind: str) -> Path:
    """A new folder ``phev_<kind>_<pid>_*`` in the temporary directory: its name says which
    process made it, so that :func:`remove_orphaned_temp_folders` can remove it once that process
    is gone (a kill -9 leaves it behind)."""
    import tempfile
    return Path(tempfile.mkdtemp(prefix=f"phev_{kind}_{os.getpid()}_"))


def remove_orphaned_temp_folders() -> int:
    """Remove the ``phev_fmu_*`` and ``phev_fmpy_*`` folders of processes that no longer run (this
    user's only); returns how many."""
    import tempfile
    n = 0
    root = Path(tempfile.gettempdir())
    for d in root.glob("phev_*_*_*"):
        m = _TEMP_FOLDER.match(d.name)
        if not m or int(m.group(1)) == os.getpid():
            continue
        try:
            if d.stat().st_uid != os.getuid() or not d.is_dir():
                continue
            os.kill(int(m.group(1)), 0)          # still running (or a pid reused): keep
        except ProcessLookupError:
            shutil.rmtree(d, ignore_errors=True)
            n += 1
        except OSError:
            pass
    return n
