"""Reading the files a user names: regular files only, bounded in size, and TOML with its
errors naming the file.
"""

from __future__ import annotations

import os
import stat
import tomllib
from pathlib import Path
from typing import Any

from navkit.errors import ConfigError

#: The largest TOML file navkit reads [bytes]: far above any scenario or composition,
#: far below what would exhaust memory.
MAX_TOML_BYTES = 16 * 1024 * 1024


def check_regular_file(path: Path, kind: str, max_bytes: int | None = None) -> None:
    """Refuse, without opening it, a ``path`` that is missing, a directory, a FIFO, socket
    or device (opening a FIFO would wait for a writer; a device could be read forever), or
    larger than ``max_bytes``: a :class:`ConfigError` naming it (``kind`` names the file
    in messages: "TOML", "recording")."""
    try:
        info = os.stat(path)
    except FileNotFoundError:
        raise ConfigError(str(path), "", "no such file") from None
    except OSError as exc:
        raise ConfigError(str(path), "", f"cannot be read: {exc.strerror or exc}") from None
    if stat.S_ISDIR(info.st_mode):
        raise ConfigError(str(path), "", f"expected a {kind} file, found a directory")
    if not stat.S_ISREG(info.st_mode):
        raise ConfigError(str(path), "", f"expected a regular {kind} file, found a FIFO, socket or device")
    if max_bytes is not None and info.st_size > max_bytes:
        raise ConfigError(str(path), "", f"expected a {kind} file of at most {max_bytes} bytes, found {info.st_size}")


def read_regular_file(path: Path, kind: str, max_bytes: int) -> bytes:
    """The bytes of ``path``, a regular file of at most ``max_bytes`` bytes. A missing
    file, a directory, a FIFO, socket or device, a larger file or one that cannot be read
    is a :class:`ConfigError` naming it (:func:`check_regular_file`); ``kind`` names the
    file in messages ("TOML")."""
    check_regular_file(path, kind, max_bytes)
    try:
        with open(path, "rb") as fh:
            data = fh.read(max_bytes + 1)  # a file that grew since os.stat is still read no further
    except FileNotFoundError:
        raise ConfigError(str(path), "", "no such file") from None
    except OSError as exc:
        raise ConfigError(str(path), "", f"cannot be read: {exc.strerror or exc}") from None
    if len(data) > max_bytes:
        raise ConfigError(
            str(path), "", f"expected a {kind} file of at most {max_bytes} bytes, found more (it grew while read)"
        )
    return data


def read_toml(path: Path) -> dict[str, Any]:
    """Parse a TOML file; a missing, malformed, non-regular (a FIFO, a device), oversized
    or too deeply nested file is a :class:`ConfigError`."""
    data = read_regular_file(path, "TOML", MAX_TOML_BYTES)
    try:
        return tomllib.loads(data.decode())
    except RecursionError:
        raise ConfigError(
            str(path), "", "nested too deeply to read (arrays or tables within each other hundreds of levels deep)"
        ) from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(str(path), "", f"not valid TOML: {exc}") from None
    except UnicodeDecodeError as exc:
        raise ConfigError(str(path), "", f"expected a UTF-8 text file: {exc}") from None
