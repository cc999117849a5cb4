"""The ``navkit`` command line: ``main(argv)``.

The parser (:mod:`navkit.cli.parser`) is built first, and only once an argument list is
read does the command's module (:mod:`navkit.cli.commands`, which imports the whole
pipeline) load: ``navkit --version`` and ``navkit --help`` take a tenth of a second, not
the most of a second a full import takes. This is navkit's one deferred import of its own
code. Errors navkit raises on purpose (bad files, unknown names, failing plugins) are
printed as one message, without a traceback, and exit with status 2.
"""

from __future__ import annotations

import argparse
import importlib
import os
import signal
import sys
import threading
from collections.abc import Sequence

from navkit.cli.parser import build_parser
from navkit.errors import NavkitError, RunInterrupted, SignalStop, stop_on_signal
from navkit.plugin.contracts import CHECKS_ENV


def main(argv: Sequence[str] | None = None) -> int:

    # navkit's own SIGINT handler for the whole command: Ctrl-C raises SignalStop, so a bare
    # KeyboardInterrupt is known to be a plugin's raise (navkit.errors.is_stop).
    ours = (
        threading.current_thread() is threading.main_thread()
        and signal.getsignal(signal.SIGINT) is signal.default_int_handler
    )
    previous = signal.signal(signal.SIGINT, stop_on_signal) if ours else None
    try:
        return _main(argv)
    finally:
        if ours:
            signal.signal(signal.SIGINT, previous)


def _main(argv: Sequence[str] | None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    checks = getattr(args, "checks", None)
    if checks is None:
        return _run_command(args)
    # An environment variable, so that the pool's and a local Dask cluster's worker
    # processes, started from this one, check as this command does; put back afterwards
    # for a caller that runs several commands in one process.
    before = os.environ.get(CHECKS_ENV)
    os.environ[CHECKS_ENV] = checks
    try:
        return _run_command(args)
    finally:
        if before is None:
            del os.environ[CHECKS_ENV]
        else:
            os.environ[CHECKS_ENV] = before


def _run_command(args: argparse.Namespace) -> int:
    try:
        command = getattr(importlib.import_module("navkit.cli.commands"), args.command_function)
        return command(args)
    except NavkitError as exc:
        if isinstance(exc, RunInterrupted):
            print(f"navkit: {exc}", file=sys.stderr)
            return exc.status
        print(f"navkit: error: {exc}", file=sys.stderr)
        return 2
    except SignalStop as stop:  # outside the parts that turn signals into a clean stop
        print("navkit: interrupted", file=sys.stderr)
        return stop.status
    except KeyboardInterrupt:  # no signal raised it: code did, a plugin's most likely
        print(
            "navkit: error: a KeyboardInterrupt was raised, and no signal did (no Ctrl-C reached navkit): "
            "a plugin's code, most likely",
            file=sys.stderr,
        )
        return 2
    except BrokenPipeError:
        # The reader went away (navkit plugins | head): stop quietly, as Unix tools do.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 1
    except OSError as exc:  # the machine's, not navkit's: a file navkit could not read or write
        where = f": {exc.filename}" if exc.filename else ""
        print(f"navkit: error: {exc.strerror or exc}{where}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
