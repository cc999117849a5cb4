"""Run folders that survive interruption: checked before any work, written atomically,
streamed trial by trial, resumed by running the same command again.

A run folder (``navkit compare --out DIR``) holds:

- ``run.json``: what the run is (its arguments, the hashes of the files it names, of the
  recordings its components read and of the code of the plugins it uses:
  :mod:`navkit.experiments.provenance`; navkit's version) and its ``state``, ``"running"`` until every
  output is written, then ``"complete"``. A folder whose ``run.json`` says ``"running"``
  holds a partial run.
- ``trials.jsonl``: one line per finished trial, appended, flushed and synced as each
  finishes, with the digest of what the trial is (:func:`task_digest`, over its number and
  the run's whole identity). Rerunning the same command reads it back, refuses a line that
  does not prove itself one of this run's trials (another run's, a number the run does not
  have, a trial twice: :func:`check_log_lines`), and runs only the trials missing.
- the outputs (``results.json``, ``timing.json``, ``trials.csv``, figures), each written
  to a temporary file in the folder and renamed into place, so that none is ever half
  written.

A different command into a folder that holds a run is refused, naming what differs, or,
with ``overwrite``, starts clean: every file a run writes is removed first (and nothing
else). So results and figures of two runs never sit side by side. A damaged ``run.json``
is written anew, and the run resumes, when the log holds saved units and every one proves
itself this command's; otherwise the folder is refused, naming the foreign line.

A folder has one writer at a time (:class:`FolderLock`): every command that writes a run
folder holds an exclusive lock on it (``.navkit.lock``, py-filelock) for as long as it
runs, and says who holds it in ``.navkit.lock.json`` (pid, command, start). A second
writer is refused at once, naming the holder. The operating system releases the lock of a
process that dies, so a lock left by a killed run is taken over by the next, which says so.
"""

from __future__ import annotations

import datetime
import hashlib
import json
import os
import sys
import tempfile
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

from filelock import FileLock, Timeout

from navkit.experiments.provenance import input_changes
from navkit.io.atomic import OutputError, atomic_write, atomic_write_text, write_failed

MANIFEST = "run.json"
TRIALS = "trials.jsonl"
LOCK = ".navkit.lock"
HOLDER = ".navkit.lock.json"
#: The identity keys of what a run reads besides its named files (:mod:`navkit.experiments.provenance`).
INPUT_KEYS = ("recordings", "code")
#: Why a run folder written before its identity held :data:`INPUT_KEYS` cannot be resumed or reported.
EARLIER_NAVKIT = (
    f"its {MANIFEST} was written by an earlier navkit and does not record the recordings and plugin code "
    "the run read, so its saved work cannot be proved this command's"
)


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


def check_file_outside_run_folders(path: Path, option: str) -> None:
    """Refuse, before any work, an output file (``option``: the flag that named it) that
    would land in the run folder of a ``compare`` or ``sweep`` (a folder holding
    ``run.json``), whose files it could replace. Raises :class:`OutputError`."""
    folder = Path(path).resolve().parent
    if (folder / MANIFEST).is_file():
        raise OutputError(
            f"{option} {path}: {folder} is the run folder of another command ({MANIFEST}), whose files "
            "this could replace; give a path outside it"
        )


class FolderLock:
    """The exclusive lock of one run folder for the life of one command (the module's
    docstring). ``acquire()`` takes it at once or raises :class:`OutputError` naming the
    holder (pid, command, start time); it returns the holder it took over, if a killed
    process left its note behind (None otherwise). ``release()`` gives it back; a process
    that ends releases it anyway. Usable as a context manager."""

    def __init__(self, out: Path) -> None:
        self.out = Path(out)
        self._lock: Any = None

    def acquire(self) -> dict[str, Any] | None:

        lock = FileLock(str(self.out / LOCK), thread_local=False)
        try:
            lock.acquire(timeout=0)
        except Timeout:
            raise OutputError(
                f"--out {self.out} is being written by another navkit command ({_holder_text(self._holder())}); "
                "wait for it to finish, or give another --out"
            ) from None
        except OSError as exc:
            raise OutputError(f"--out {self.out}: cannot lock the folder ({exc})") from None
        self._lock = lock
        stale = self._holder()
        now = datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds")
        note = {"pid": os.getpid(), "command": " ".join(sys.argv) or "python", "started_utc": now}
        atomic_write_text(self.out / HOLDER, json.dumps(note) + "\n")
        return stale

    def release(self) -> None:
        if self._lock is None:
            return
        try:
            (self.out / HOLDER).unlink(missing_ok=True)
        finally:
            self._lock.release()
            self._lock = None

    def _holder(self) -> dict[str, Any] | None:
        try:
            note = json.loads((self.out / HOLDER).read_text())
        except (OSError, ValueError):
            return None
        return note if isinstance(note, dict) else None

    def __enter__(self) -> FolderLock:
        self.acquire()
        return self

    def __exit__(self, *exc: object) -> None:
        self.release()


def _holder_text(note: dict[str, Any] | None) -> str:
    if note is None:
        return "its note not yet written"
    return f"pid {note.get('pid')}, `{note.get('command')}`, since {note.get('started_utc')}"


def took_over_text(out: Path, note: dict[str, Any] | None) -> str | None:
    """The line to say when a lock left by a process that no longer runs was taken over."""
    return (
        None if note is None else f"--out {out}: took over the lock of a run that no longer runs ({_holder_text(note)})"
    )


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
        self,
        out: Path,
        identity: dict[str, Any],
        outputs: Sequence[str],
        *,
        overwrite: bool = False,
        log: str = TRIALS,
        unit: str = "trial",
        tasks: Callable[[int], str | None] | None = None,
    ) -> None:
        self.out = Path(out)
        self.log, self.unit = log, unit
        #: unit number -> the digest of what that unit is (:func:`task_digest`), None for a
        #: number the run does not have: each line of the log carries its unit's, and a resume
        #: refuses a line whose digest is not this run's for its number, a number this run
        #: does not have, or a number twice.
        self.tasks = tasks
        self.identity = json.loads(json.dumps(identity))  # as it reads back from JSON
        self.outputs = tuple(outputs)
        check_output_folder(self.out)
        self.lock = FolderLock(self.out)
        #: The holder of a lock left by a killed run, taken over (None if there was none).
        self.took_over = self.lock.acquire()
        #: The line to say when a damaged run.json was written anew (None otherwise).
        self.rebuilt: str | None = None
        try:
            stored, damage = read_manifest(self.out)
            leftovers = self._our_files()
            self.resumed = not overwrite and (
                damage is not None or (stored is not None and stored.get("identity") == self.identity)
            )
            if overwrite:
                for path in leftovers:
                    path.unlink()
            elif not self.resumed and (stored is not None or leftovers):
                raise OutputError(self._refusal(stored))
            # With a damaged run.json, refused unless the log proves itself this command's.
            self.finished: dict[int, Any] = self._read_trials(damage) if self.resumed else {}
            self._write_manifest("running")
        except BaseException:
            self.lock.release()
            raise

    def close(self) -> None:
        """Give the folder's lock back (the command is done with it, finished or not)."""
        self.lock.release()

    def __enter__(self) -> RunStore:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # --- state ----------------------------------------------------------------------

    def _our_files(self) -> list[Path]:
        found = {self.out / MANIFEST, self.out / self.log}
        for pattern in self.outputs:
            found.update(self.out.glob(pattern))
        return sorted(p for p in found if p.is_file())

    def _refusal(self, stored: dict[str, Any] | None) -> str:
        if stored is None:
            return (
                f"--out {self.out} holds the output of another run (no {MANIFEST} says which); "
                "give --overwrite to replace it, or another --out"
            )
        old = stored["identity"]
        if old.get("command") == self.identity.get("command") and any(
            k in self.identity and k not in old for k in INPUT_KEYS
        ):
            return (
                f"--out {self.out} holds a {stored['state']} run: {EARLIER_NAVKIT}; give --overwrite to start "
                "clean, or another --out"
            )
        state = "complete" if stored.get("state") == "complete" else "unfinished"
        return (
            f"--out {self.out} holds another {state} run: {identity_differences(old, self.identity)}; "
            "give another --out, or --overwrite to replace it"
        )

    def _write_manifest(self, state: str) -> None:
        now = datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds")
        document = {"state": state, "identity": self.identity, "updated_utc": now}
        atomic_write_text(self.out / MANIFEST, json.dumps(document, indent=2) + "\n")

    def _read_trials(self, damage: str | None = None) -> dict[int, Any]:
        """The finished units of an earlier run of this command: a last line cut short by
        an interruption is dropped (that unit runs again). With ``tasks``, every whole line
        must prove its unit: a foreign or repeated one is refused, naming it.

        damage: what is wrong with run.json, if it is damaged. Then the log must hold at
        least one unit and every unit prove itself one of this command's (each digest covers
        the run's whole identity): the saved units are kept and the run resumes, run.json
        written anew (said in :attr:`rebuilt`); otherwise refused, naming the foreign line."""
        finished, keep = read_log(self.out / self.log, self.unit)
        preface = ""
        if damage is not None:
            if self.tasks is None or not keep:
                raise OutputError(
                    f"--out {self.out}: {MANIFEST} is damaged ({damage}), and {self.log} holds no saved {self.unit} "
                    "that "
                    f"proves itself this command's; give --overwrite to start clean, or another --out"
                )
            preface = f"{MANIFEST} is damaged ({damage}), and "
        if self.tasks is not None:
            check_log_lines(self.out, self.log, self.unit, keep, self.tasks, preface=preface)
        if (self.out / self.log).is_file():
            # Rewrite the log without the broken line, so that appends start on a clean line.
            atomic_write(self.out / self.log, lambda p: p.write_bytes(b"".join(k + b"\n" for k in keep)))
        if damage is not None:
            self.rebuilt = (
                f"--out {self.out}: {MANIFEST} was damaged ({damage}); all {len(finished)} {self.unit}s saved in "
                f"{self.log} prove themselves this command's, so {MANIFEST} was written anew and the run resumes"
            )
        return finished

    # --- during the run -------------------------------------------------------------

    def record(self, trial: int, rows: Any) -> None:
        """Append one finished unit's rows (with its task digest, given ``tasks``), flushed
        and synced before returning. If the line cannot be written whole (a full disk), the
        log is cut back to the lines before it and :class:`WriteFailed` is raised: the log
        never holds part of a line that later lines would follow."""
        line = {self.unit: trial, "rows": rows}
        if self.tasks is not None:
            line["task"] = self.tasks(trial)
        path = self.out / self.log
        data = memoryview((json.dumps(line) + "\n").encode())
        # Unbuffered, so that nothing of the line is left to be written after it is cut back.
        fd = os.open(path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o666)
        try:
            before = os.lseek(fd, 0, os.SEEK_END)
            try:
                while data:
                    data = data[os.write(fd, data) :]
                os.fsync(fd)
            except OSError as exc:
                try:
                    os.ftruncate(fd, before)  # needs no space
                except OSError:
                    pass  # a line cut short at the end is dropped when the log is read
                raise write_failed(path, exc) from None
        finally:
            os.close(fd)
        self.finished[trial] = rows

    def saved(self) -> int:
        """How many units the log holds whole (what a rerun will not run again); read from
        the file, so that a unit written just before an interruption counts."""
        return saved_units(self.out / self.log, self.unit)

    def complete(self) -> None:
        """Mark the run complete: every output has been written."""
        self._write_manifest("complete")


#: How many differences a refusal names before "and N more" (run.json holds them all).
NAMED_DIFFERENCES = 2
#: The longest a value is quoted in a refusal, in characters (longer ones end in "...").
QUOTED_VALUE_CHARS = 48
#: Hex digits of a run's digest in its default folder's name (:func:`default_run_folder`).
FOLDER_DIGEST_CHARS = 8


def default_run_folder(command: str, name: str, identity: Mapping[str, Any]) -> Path:
    """The folder a run writes into when no ``--out`` is given:
    ``out/<command>-<name>-<the first 8 hex digits of run_digest(identity)>`` (``name``: the
    scenario's or spec's file stem, characters other than letters, digits, ``.``, ``_`` and
    ``-`` as ``_``). Two runs that differ in anything their identity holds (arguments, the
    content of their files, recordings, plugin code) land in different folders; the same
    run again lands in the same one, so it resumes or finds itself complete."""
    stem = "".join(c if c.isalnum() or c in "._-" else "_" for c in name) or "run"
    return Path("out") / f"{command}-{stem}-{run_digest(identity)[:FOLDER_DIGEST_CHARS]}"


def _quoted(value: Any) -> str:
    """A value of an identity as a refusal quotes it: strings bare, lists and tables in
    brackets, at most :data:`QUOTED_VALUE_CHARS` characters."""
    if isinstance(value, Mapping):
        text = "{" + ", ".join(f"{k}: {_quoted(v)}" for k, v in value.items()) + "}"
    elif isinstance(value, list | tuple):
        text = "[" + ", ".join(_quoted(v) for v in value) + "]"
    else:
        text = "none" if value is None else str(value)
    return text if len(text) <= QUOTED_VALUE_CHARS else text[: QUOTED_VALUE_CHARS - 3] + "..."


def _changed_files(key: str, named: str, old: Mapping[str, Any], new: Mapping[str, Any]) -> str:
    """The phrase for a ``<base>_sha256`` key of two identities that name the same files
    (their key ``named``) with other content: which of them changed (``the file of planner
    enhanced changed``)."""
    base = key.removesuffix("_sha256")
    was, now, names = old.get(key), new.get(key), new.get(named)
    if isinstance(was, Mapping) and isinstance(now, Mapping):
        changed = [label for label in now if was.get(label) != now[label]]
    elif isinstance(was, list) and isinstance(now, list) and isinstance(names, list) and len(names) == len(now):
        changed = [names[i] for i in range(len(now)) if i >= len(was) or was[i] != now[i]]
    else:
        return f"the file of {base} {_quoted(names)} changed"
    singular = base.removesuffix("s")
    return f"the file of {singular} {', '.join(map(str, changed)) or _quoted(names)} changed"


def _named_key(base: str, identity: Mapping[str, Any]) -> str:
    """The key of an identity that names the files whose digests ``<base>_sha256`` holds:
    ``base`` itself (a comparison's ``planners``) or the spec's (a sweep's ``spec.scenario``)."""
    return f"spec.{base}" if f"spec.{base}" in identity else base


def identity_differences(old: Mapping[str, Any], new: Mapping[str, Any]) -> str:
    """What differs between the identity of the run in a folder (``old``) and this run's
    (``new``), in one short phrase for a refusal, without digests (run.json keeps those):
    ``planners differ: this run [a, b], the folder's [a, c]``, ``the file of scenario
    case_ii changed``, ``recording x.csv changed``, ``the code of navkit changed (version
    0.3.0)``; the first :data:`NAMED_DIFFERENCES` named, then ``and N more``."""

    phrases = []
    keys = [k for k in new if k not in INPUT_KEYS] + [k for k in old if k not in new and k not in INPUT_KEYS]
    for key in keys:
        if old.get(key) == new.get(key):
            continue
        if key.endswith("_sha256"):
            named = _named_key(key.removesuffix("_sha256"), new)
            if old.get(named) == new.get(named):  # else the files named differ: said once, by name
                phrases.append(_changed_files(key, named, old, new))
            continue
        verb = "differ" if isinstance(new.get(key, old.get(key)), list) else "differs"
        phrases.append(f"{key} {verb}: this run {_quoted(new.get(key))}, the folder's {_quoted(old.get(key))}")
    phrases += input_changes(old, new)
    if not phrases:
        return f"its {MANIFEST} records another run"
    first = phrases[:NAMED_DIFFERENCES]
    more = len(phrases) - len(first)
    return "; ".join(first) + (f"; and {more} more difference{'s' if more > 1 else ''}" if more else "")


def read_manifest(folder: Path) -> tuple[dict[str, Any] | None, str | None]:
    """A run folder's run.json: (its document, None); (None, None) without one; or (None,
    what is wrong with it) for one that cannot be read, is not JSON, or is not a run's
    record (an object with a ``state`` string and an ``identity`` object)."""
    path = Path(folder) / MANIFEST
    if not path.is_file():
        return None, None
    try:
        data = json.loads(path.read_bytes())
    except OSError as exc:
        return None, f"cannot be read: {exc.strerror or exc}"
    except ValueError as exc:
        return None, f"not JSON: {exc}"
    if not isinstance(data, dict):
        return None, f"expected a JSON object, found {type(data).__name__}"
    missing = [k for k, kind in (("state", str), ("identity", dict)) if not isinstance(data.get(k), kind)]
    if missing:
        return None, f"expected the keys state and identity, found no valid {' or '.join(missing)}"
    return data, None


def check_log_lines(
    folder: Path,
    log: str,
    unit: str,
    lines: Sequence[bytes],
    tasks: Callable[[int], str | None],
    *,
    option: str = "--out",
    preface: str = "",
    remedy: str = "give --overwrite to start clean, or another --out",
) -> None:
    """Refuse a run folder's log (``log``, its whole ``lines``) unless every line proves
    itself one of the run's units: ``tasks(number)`` is the digest the line of unit
    ``number`` must carry (:func:`task_digest`), None for a number the run does not have.
    A unit twice, a number the run does not have, rows of the wrong shape, a digest of
    another run or none: :class:`OutputError` naming the line. The one check of a resume
    and of a report (``option``: how the message names the folder; ``preface``: what to
    say first; ``remedy``: what to do)."""
    seen: set[int] = set()
    for number, line in enumerate(lines, start=1):
        record = json.loads(line)
        key = int(record[unit])
        expected = tasks(key)
        if key in seen:
            problem = f"{unit} {key} a second time"
        elif expected is None:
            problem = f"{unit} {key}, which this run does not have"
        elif not (
            isinstance(record["rows"], list) and record["rows"] and all(isinstance(r, dict) for r in record["rows"])
        ):
            problem = (
                f"{unit} {key} with rows of the wrong shape (expected a non-empty list of rows, found "
                f"{str(record['rows'])[:60]})"
            )
        elif record.get("task") != expected:
            problem = (
                f"{unit} {key} of another run (task {str(record.get('task'))[:12]}, this run's {expected[:12]})"
                if record.get("task")
                else f"{unit} {key} without the task digest that proves which it is"
            )
        else:
            seen.add(key)
            continue
        raise OutputError(
            f"{option} {folder}: {preface}{log} line {number} holds {problem}: the folder mixes runs; {remedy}"
        )


def run_digest(identity: Mapping[str, Any]) -> str:
    """The sha256 of a run's whole identity (as it reads back from JSON): what each unit's
    :func:`task_digest` includes, so that a log line proves every input of its run."""
    return task_digest(json.loads(json.dumps(identity)))


def task_digest(task: Mapping[str, Any]) -> str:
    """The sha256 of what one unit of work is (a JSON-ready mapping: its number, point,
    trial, seed, planner and the digests of its composition and scenario): the proof a log
    line carries of which unit its rows are."""
    text = json.dumps(task, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(text.encode()).hexdigest()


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
