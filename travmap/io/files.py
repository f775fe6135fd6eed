"""Crash-safe file writes: write to a temporary name in the same folder, fsync, then rename.

A reader (or a run killed at any moment) sees either the old file or the whole
new one, never half of it. A run killed mid-write leaves its temporary
(``.NAME.xxxx.tmp``) beside the target; the next write of that target removes
the ones older than STALE_TEMPORARY_S (no live writer holds one that long).
"""

from __future__ import annotations

import contextlib
import glob
import math
import os
import tempfile
import time
from pathlib import Path

import numpy as np

from travmap.errors import TravmapError

STALE_TEMPORARY_S = 3600.0


def remove_stale_temporaries(
    folder: str | Path, pattern: str, older_than_s: float = STALE_TEMPORARY_S
) -> int:
    """Remove the files of ``folder`` matching the glob ``pattern`` last modified more than
    ``older_than_s`` ago (temporaries of killed writers); how many were removed."""
    now = time.time()
    removed = 0
    for candidate in Path(folder).glob(pattern):
        try:
            if now - candidate.stat().st_mtime > older_than_s:
                candidate.unlink()
                removed += 1
        except OSError:
            continue  # gone already, or not ours to remove: leave it
    return removed


def temporary_beside(path: Path) -> tuple[int, str]:
    """(fd, name) of a new temporary for ``path`` in its folder (so the rename is atomic), after
    removing the stale temporaries earlier writes of ``path`` left behind."""
    remove_stale_temporaries(path.parent, f".{glob.escape(path.name)}.*.tmp")
    return tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)


def atomic_write_bytes(path: str | Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically; errors (full disk, no permission) name the file."""
    path = Path(path)
    try:
        fd, tmp = temporary_beside(path)
    except OSError as exc:
        raise TravmapError(f"{path}: cannot write ({exc.strerror or exc})") from None
    try:
        os.fchmod(fd, 0o666 & ~_umask())
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except OSError as exc:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise TravmapError(f"{path}: cannot write ({exc.strerror or exc})") from None
    return path


@contextlib.contextmanager
def atomic_output(path: Path, what: str, errors: tuple[type[BaseException], ...] = ()):
    """The name of a temporary beside ``path`` for a library to write (a GeoTIFF, a LAS file);
    renamed onto ``path`` with the umask's mode when the block ends, removed when it fails.
    OSError and ``errors`` become a TravmapError naming the file and ``what``."""
    try:
        fd, tmp = temporary_beside(path)
    except OSError as exc:
        raise TravmapError(f"{path}: cannot write {what} ({exc.strerror or exc})") from None
    os.close(fd)
    try:
        yield tmp
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600; outputs are for others to read
        os.replace(tmp, path)
    except (OSError, *errors) as exc:
        Path(tmp).unlink(missing_ok=True)
        raise TravmapError(f"{path}: cannot write {what} ({exc})") from None
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def make_output_dir(path: str | Path) -> Path:
    """Create an output folder (and its parents); a failure names the folder."""
    path = Path(path)
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise TravmapError(
            f"{path}: cannot create the output folder ({exc.strerror or exc})"
        ) from None
    return path


def read_bytes(path: str | Path, what: str) -> bytes:
    """The bytes of a file; ``what`` names it in the errors ("dataset", "model")."""
    path = Path(path)
    try:
        return path.read_bytes()
    except FileNotFoundError:
        raise TravmapError(f"{path}: {what} file not found") from None
    except OSError as exc:
        raise TravmapError(f"{path}: cannot read the {what} ({exc.strerror or exc})") from None


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def atomic_write_text(path: str | Path, text: str) -> Path:
    """:func:`atomic_write_bytes` for UTF-8 text."""
    return atomic_write_bytes(path, text.encode("utf-8"))


def save_npz(path: str | Path, kind: str, version: int, meta: dict, arrays: dict) -> Path:
    """Arrays and JSON metadata in one compressed .npz (no pickled objects), written atomically."""
    import io
    import json

    import numpy as np

    buffer = io.BytesIO()
    header = {"format": kind, "version": version, **meta}
    np.savez_compressed(
        buffer, **arrays, meta=np.frombuffer(json.dumps(header).encode(), dtype=np.uint8)
    )
    return atomic_write_bytes(path, buffer.getvalue())


def load_npz(path: str | Path, kind: str, version: int, what: str):
    """(metadata, arrays) of a file written by :func:`save_npz`; errors name the file and the problem.

    what: how the file is called in messages ("wall file", "map file").
    """
    import json

    import numpy as np

    path = Path(path)
    if not path.is_file():
        raise TravmapError(f"{path}: {what} not found")
    try:
        with open(path, "rb") as fh:
            head = fh.read(4)
    except OSError as exc:
        raise TravmapError(f"{path}: cannot read {what} ({exc.strerror or exc})") from None
    if head != b"PK\x03\x04":  # an .npz is a zip archive; anything else is the wrong file
        raise TravmapError(f"{path}: not a {what} (travmap's .npz){_looks_like(head)}")
    try:
        with np.load(path, allow_pickle=False) as data:
            meta = json.loads(bytes(data["meta"]).decode())
            if meta.get("format") != kind:
                raise TravmapError(f"{path}: not a {kind} file")
            if meta.get("version") != version:
                raise TravmapError(
                    f"{path}: {what} format version {meta.get('version')}, this travmap reads {version}"
                )
            return meta, {name: data[name] for name in data.files if name != "meta"}
    except TravmapError:
        raise
    except (OSError, ValueError, KeyError) as exc:
        raise TravmapError(f"{path}: cannot read {what} ({exc})") from None


def _looks_like(head: bytes) -> str:
    """What a file that is not an .npz seems to be, for the error message."""
    kinds = {
        b"II*\x00": "a TIFF",
        b"MM\x00*": "a TIFF",
        b"\x89MCA": "an MCAP log",
        b"\x89PNG": "a PNG image",
        b"PAR1": "a Parquet file",
    }
    for magic, kind in kinds.items():
        if head.startswith(magic):
            return f"; it is {kind}"
    if head and all(32 <= b < 127 or b in (9, 10, 13) for b in head):
        return "; it is a text file"
    return ""


def json_safe(value):
    """A JSON-able copy of nested dicts/lists/tuples: non-finite floats become None, numpy scalars
    plain Python numbers (for files and log messages that standard JSON readers must read)."""
    if isinstance(value, dict):
        return {k: json_safe(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [json_safe(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, np.generic):
        return json_safe(value.item())
    return value
