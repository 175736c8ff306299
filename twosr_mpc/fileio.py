"""Writing results: JSON (strict: non-finite numbers become null), always atomically.

A file is written to a temporary name in the same directory and renamed onto the target, so a
reader never sees half a file and a failure leaves the old file (or none) in place.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import IO, Any

import numpy as np

__all__ = ["jsonable", "publish", "write_atomic", "write_json"]


def jsonable(obj: Any) -> Any:
    """Convert numpy values and non-finite floats into strict-JSON values."""
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return jsonable(obj.tolist())
    if isinstance(obj, (np.bool_, bool)):
        return bool(obj)
    if isinstance(obj, (np.integer, int)):
        return int(obj)
    if isinstance(obj, (np.floating, float)):
        value = float(obj)
        return value if math.isfinite(value) else None
    return obj


def write_atomic(path: str | os.PathLike[str], writer: Callable[[IO[Any]], object],
                 binary: bool = False) -> None:
    """Call ``writer(file)`` on a temporary file beside ``path``, then rename it onto ``path``.

    What ``writer`` returns is ignored (so ``lambda fh: fh.write(text)`` will do).

    Raises
    ------
    OSError
        When the directory cannot be written; nothing is left behind.
    """
    target = Path(path)
    directory = target.parent if str(target.parent) else Path(".")
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=directory)
    try:
        # mkstemp makes the file private (0600); give it the permissions of an ordinary new file
        umask = os.umask(0)
        os.umask(umask)
        os.fchmod(fd, 0o666 & ~umask)
        mode, encoding = ("wb", None) if binary else ("w", "utf-8")
        with os.fdopen(fd, mode, encoding=encoding) as fh:
            writer(fh)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, target)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise


def write_json(path: str | os.PathLike[str], data: Any) -> None:
    """Write ``data`` as strict JSON, atomically."""
    clean = jsonable(data)
    write_atomic(path, lambda fh: json.dump(clean, fh, indent=1, allow_nan=False))


def publish(text: str, data: Any, path: str | os.PathLike[str] | None) -> None:
    """Print a benchmark's Markdown ``text`` and, when ``path`` is given, write its ``data`` as
    JSON there (:func:`write_json`) and say so."""
    print(text)
    if path is not None:
        write_json(path, data)
        print(f"\nwrote {path}")
