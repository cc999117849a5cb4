"""Digests of files: what the run folders record of every file they read."""

from __future__ import annotations

import hashlib
from pathlib import Path


def file_digest(path: Path | str) -> str | None:
    """sha256 of the file at ``path``, or None if there is none."""
    path = Path(path)
    if not path.is_file():
        return None
    return hashlib.sha256(path.read_bytes()).hexdigest()
