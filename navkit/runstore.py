"""Run folders that survive interruption: checked before any work, written atomically,
streamed trial by trial, resumed by running the same command again.

A run folder (``navkit compare --out DIR``) holds:

- ``run.json``: what the run is (its arguments, the hashes of the files it reads, navkit's
  version) and its ``state``, ``"running"`` until every output is written, then
  ``"complete"``. A folder whose ``run.json`` says ``"running"`` holds a partial run.
- ``trials.jsonl``: one line per finished trial, appended, flushed and synced as each
  finishes. Rerunning the same command reads it back and runs only the trials missing.
- the outputs (``results.json``, ``timing.json``, ``trials.csv``, figures), each written
  to a temporary file in the folder and renamed into place, so that none is ever half
  written.

A different command into a folder that holds a run is refused, naming what differs, or,
with ``overwrite``, starts clean: every file a run writes is removed first (and nothing
else). So results and figures of two runs never sit side by side.
"""

from __future__ import annotations

import datetime
import hashlib
import json
import math
import os
import tempfile
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import Any

from navkit.errors import NavkitError

MANIFEST = "run.json"
TRIALS = "trials.jsonl"


class OutputError(NavkitError):
    """An output folder that cannot be used: a file in the way, not writable, or holding
    another run."""


class RunInterrupted(NavkitError):
    """The run was stopped by a signal; ``status`` is the exit status (130 for SIGINT,
    143 for SIGTERM) and the message says what was saved and how to resume."""

    def __init__(self, message: str, status: int) -> None:
        super().__init__(message)
        self.status = status


def check_output_folder(out: Path) -> None:
    """Refuse, before any work, a folder that cannot take the run's files: a file (or a
    file among its parents) in the way, a folder that cannot be created, or one that
    cannot be written to (tested by creating and removing a file in it). Creates the
    folder. Raises :class:`OutputError` naming the path and the problem."""
    for parent in [out, *out.parents]:
        if parent.exists() and not parent.is_dir():
            raise OutputError(f"--out {out}: {parent} is a file, not a folder")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"--out {out}: cannot create the folder: {exc.strerror or exc}") from None
    try:
        fd, probe = tempfile.mkstemp(prefix=".navkit-write-test-", dir=out)
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise OutputError(f"--out {out}: cannot write in the folder: {exc.strerror or exc}") from None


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


def file_digest(path: Path | str) -> str | None:
    """sha256 of the file at ``path``, or None if there is none."""
    path = Path(path)
    if not path.is_file():
        return None
    return hashlib.sha256(path.read_bytes()).hexdigest()


class RunStore:
    """A run folder for one command (see the module's docstring).

    out: the folder. identity: what makes two runs the same (JSON-ready: arguments, file
    hashes); a stored run with another identity is refused unless ``overwrite``.
    outputs: glob patterns of every file the run writes besides run.json and the log,
    removed when the run starts clean. log: the name of the log of finished units of work
    (``trials.jsonl`` for a comparison, ``episodes.jsonl`` for a sweep); unit: the key
    that numbers them in each line (``"trial"``, ``"episode"``). Raises :class:`OutputError` on an unusable folder
    or a different run.
    """

    def __init__(
        self, out: Path, identity: dict[str, Any], outputs: Sequence[str], *, overwrite: bool = False,
        log: str = TRIALS, unit: str = "trial",
    ) -> None:
        self.out = Path(out)
        self.log, self.unit = log, unit
        self.identity = json.loads(json.dumps(identity))  # as it reads back from JSON
        self.outputs = tuple(outputs)
        check_output_folder(self.out)
        stored = self._read_manifest()
        leftovers = self._our_files()
        if stored is not None and stored.get("identity") == self.identity and not overwrite:
            self.resumed = True
        elif (stored is not None or leftovers) and not overwrite:
            raise OutputError(self._refusal(stored))
        else:
            self.resumed = False
            for path in leftovers:
                path.unlink()
        self._write_manifest("running")
        self.finished: dict[int, Any] = self._read_trials() if self.resumed else {}

    # --- state ----------------------------------------------------------------------

    def _our_files(self) -> list[Path]:
        found = {self.out / MANIFEST, self.out / self.log}
        for pattern in self.outputs:
            found.update(self.out.glob(pattern))
        return sorted(p for p in found if p.is_file())

    def _read_manifest(self) -> dict[str, Any] | None:
        path = self.out / MANIFEST
        if not path.is_file():
            return None
        try:
            data = json.loads(path.read_text())
        except (OSError, ValueError) as exc:
            raise OutputError(f"--out {self.out}: {path.name} cannot be read ({exc}); give --overwrite to start clean") from None
        return data if isinstance(data, dict) else None

    def _refusal(self, stored: dict[str, Any] | None) -> str:
        if stored is None or not isinstance(stored.get("identity"), dict):
            return (f"--out {self.out} holds the output of another run (no {MANIFEST} says which); "
                    "give --overwrite to replace it, or another --out")
        old = stored["identity"]
        keys = sorted(k for k in set(old) | set(self.identity) if old.get(k) != self.identity.get(k))
        differs = "; ".join(f"{k}: {old.get(k)!r} there, {self.identity.get(k)!r} now" for k in keys)
        return (f"--out {self.out} holds a {stored.get('state', 'partial')} run of another command ({differs}); "
                "give --overwrite to replace it, or another --out")

    def _write_manifest(self, state: str) -> None:
        now = datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")
        document = {"state": state, "identity": self.identity, "updated_utc": now}
        atomic_write_text(self.out / MANIFEST, json.dumps(document, indent=2) + "\n")

    def _read_trials(self) -> dict[int, Any]:
        """The finished units of an earlier run of this command: a last line cut short by
        an interruption is dropped (that unit runs again); a line twice, once."""
        finished, keep = read_log(self.out / self.log, self.unit)
        if (self.out / self.log).is_file():
            # Rewrite the log without the broken line, so that appends start on a clean line.
            atomic_write(self.out / self.log, lambda p: p.write_bytes(b"".join(k + b"\n" for k in keep)))
        return finished

    # --- during the run -------------------------------------------------------------

    def record(self, trial: int, rows: Any) -> None:
        """Append one finished unit's rows, flushed and synced before returning."""
        with open(self.out / self.log, "a") as fh:
            fh.write(json.dumps({self.unit: trial, "rows": rows}) + "\n")
            fh.flush()
            os.fsync(fh.fileno())
        self.finished[trial] = rows

    def saved(self) -> int:
        """How many units the log holds whole (what a rerun will not run again); read from
        the file, so that a unit written just before an interruption counts."""
        return saved_units(self.out / self.log, self.unit)

    def complete(self) -> None:
        """Mark the run complete: every output has been written."""
        self._write_manifest("complete")


def read_log(log: Path, unit: str) -> tuple[dict[int, Any], list[bytes]]:
    """A run folder's log: {unit number: rows} of its whole lines (a line twice counts
    once, the later one), and those lines. A line cut short by an interruption, or not a
    unit's, is left out of both. Nothing for a missing log."""
    finished: dict[int, Any] = {}
    keep: list[bytes] = []
    if not log.is_file():
        return finished, keep
    for line in log.read_bytes().split(b"\n"):
        try:
            record = json.loads(line)
            key, rows = int(record[unit]), record["rows"]
        except (ValueError, KeyError, TypeError):
            continue  # the line being written when the run stopped (or not a unit's)
        finished[key] = rows
        keep.append(line)
    return finished, keep


def saved_units(log: Path, unit: str) -> int:
    """How many distinct units the log holds in whole lines; 0 if there is no log."""
    return len(read_log(log, unit)[0])


def remove_outputs(out: Path, patterns: Iterable[str]) -> None:
    """Remove the files matching ``patterns`` in ``out`` (outputs a new run replaces)."""
    for pattern in patterns:
        for path in out.glob(pattern):
            if path.is_file():
                path.unlink()
