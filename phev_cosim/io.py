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


def atomic_savefig(fig, path: str | Path, **kw) -> Path:
    """``fig.savefig`` through a temporary file and a rename."""
    buf = io.BytesIO()
    fig.savefig(buf, format=Path(path).suffix.lstrip(".") or "png", **kw)
    return atomic_write_bytes(path, buf.getvalue())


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
def check_writable(folder: str | Path, option: str) -> Path:
    """Create ``folder`` if needed and prove it writable with a temporary file; else
    :class:`InputError` naming the option and the folder."""
    folder = Path(folder)
    try:
        folder.mkdir(parents=True, exist_ok=True)
        probe = tmp_name(folder / "write-check")
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as e:
        raise InputError(f"{option} {folder}: cannot write there ({e.strerror or e})") from None
    return folder
