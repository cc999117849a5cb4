"""The ``navkit`` command line.

Errors navkit raises on purpose (bad files, unknown names, failing plugins) are printed
as one message, without a traceback, and exit with status 2.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from collections.abc import Sequence

from navkit.errors import NavkitError
from navkit.plugin_manager import DISABLE_EXTERNAL_ENV, Plugins, load_plugins


def _plugins_from(args: argparse.Namespace) -> Plugins:
    return load_plugins(load_external=False if args.no_external_plugins else None)


def cmd_plugins(args: argparse.Namespace) -> int:
    """List every registered component."""
    plugins = _plugins_from(args)
    rows = [
        {
            "kind": info.kind,
            "name": info.name,
            "plugin": info.plugin,
            "module": info.module,
            "distribution": info.distribution or "(in-process)",
            "summary": info.summary,
        }
        for info in plugins.registry
    ]
    if args.json:
        json.dump({"components": rows}, sys.stdout, indent=2)
        sys.stdout.write("\n")
        return 0
    columns = ("kind", "name", "module", "distribution")
    widths = {c: max(len(c), *(len(r[c]) for r in rows)) if rows else len(c) for c in columns}
    print("  ".join(c.upper().ljust(widths[c]) for c in columns).rstrip())
    for r in rows:
        print("  ".join(r[c].ljust(widths[c]) for c in columns).rstrip())
    print(f"\n{len(rows)} components from {len(plugins.sources)} plugins")
    return 0


def cmd_benchmark(args: argparse.Namespace) -> int:
    """Time planning ticks."""
    from navkit.benchmark import run_benchmark

    run_benchmark(
        presets=args.presets, obstacles=args.obstacles, ticks=args.ticks, seed=args.seed,
        registry=_plugins_from(args).registry, stream=sys.stdout,
    )
    return 0


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, found {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 1, found {value}")
    return value


def _count(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, found {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 0, found {value}")
    return value


def build_parser() -> argparse.ArgumentParser:
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument(
        "--no-external-plugins", action="store_true",
        help=f"load only navkit's built-in plugins (same as {DISABLE_EXTERNAL_ENV}=1)",
    )
    parser = argparse.ArgumentParser(prog="navkit", description="Local robot navigation among moving obstacles.")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    p = sub.add_parser("plugins", parents=[common], help="list every registered component and where it came from")
    p.add_argument("--json", action="store_true", help="print JSON for machines")
    p.set_defaults(func=cmd_plugins)

    b = sub.add_parser("benchmark", parents=[common], help="median and p95 time of one planning tick")
    b.add_argument("--presets", nargs="+", default=["conventional", "enhanced"], metavar="PLANNER",
                   help="preset names or composition files (default: conventional enhanced)")
    b.add_argument("--obstacles", type=_count, nargs="+", default=[12], metavar="N", help="obstacle counts (default: 12)")
    b.add_argument("--ticks", type=_positive_int, default=500, help="timed ticks per configuration (default: 500)")
    b.add_argument("--seed", type=int, default=0, help="seed of the random tick states (default: 0)")
    b.set_defaults(func=cmd_benchmark)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except NavkitError as exc:
        print(f"navkit: error: {exc}", file=sys.stderr)
        return 2
    except BrokenPipeError:
        # The reader went away (navkit plugins | head): stop quietly, as Unix tools do.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 1


if __name__ == "__main__":
    sys.exit(main())
