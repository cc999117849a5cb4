"""Writing files whole or not at all: atomic writes (a temporary file renamed into place),
and JSON without NaN or infinity.
"""

from __future__ import annotations

import math
import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

from navkit.errors import NavkitError


class OutputError(NavkitError):
    """An output folder that cannot be used: a file in the way, not writable, or holding
    another run."""


class WriteFailed(OutputError):
    """A file of the run could not be written (a full disk, a quota, an I/O error): what
    the run had saved before is kept whole, so the same command resumes once it can write."""


def write_failed(path: Path, exc: OSError) -> WriteFailed:
    return WriteFailed(f"cannot write {path}: {exc.strerror or exc}")


def atomic_write(path: Path, write: Callable[[Path], Any]) -> Path:
    """Write ``path`` through a temporary file in the same folder, renamed into place once
    ``write(temporary_path)`` has returned: readers see the old file or the new one,
    never a part. The temporary name keeps ``path``'s suffix (for writers that infer the
    format from it). Returns ``path``."""
    fd, tmp = tempfile.mkstemp(prefix=f".{path.stem}-", suffix=path.suffix, dir=path.parent)
    os.close(fd)
    try:
        # mkstemp makes the file private (0600); an output gets the mode a new file gets here.
        os.chmod(tmp, 0o666 & ~_umask())
        write(Path(tmp))
        with open(tmp, "rb+") as fh:
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except OSError as exc:  # the old file, if any, is untouched
        Path(tmp).unlink(missing_ok=True)
        raise write_failed(path, exc) from None
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def _umask() -> int:
    """The process's umask (read by setting it and putting it back)."""
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def finite_json(value: Any, non_finite: Callable[[float], Any] = lambda x: None) -> Any:
    """``value`` (nested dicts and lists) with every non-finite float replaced by
    ``non_finite(it)`` (default None, JSON's null), for JSON, which has no infinity or NaN."""
    if isinstance(value, float) and not math.isfinite(value):
        return non_finite(value)
    if isinstance(value, dict):
        return {k: finite_json(v, non_finite) for k, v in value.items()}
    if isinstance(value, list):
        return [finite_json(v, non_finite) for v in value]
    return value


def atomic_write_text(path: Path, text: str) -> Path:
    """:func:`atomic_write` of ``text``."""
    return atomic_write(path, lambda p: p.write_text(text))
