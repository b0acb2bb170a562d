"""Command line: ``python -m replication <command> ...``.

Commands are registered in :data:`COMMANDS`, a dict ``name -> register`` where
``register(subparsers)`` adds the command's subparser and sets
``func=<callable(args) -> int exit code>`` on it.  Add a command with::

    from replication import cli

    @cli.command("figures")
    def _figures(sub):
        p = sub.add_parser("figures", help="...")
        p.set_defaults(func=run_figures)

Errors: bad usage and bad files print ONE line on stderr and exit with code 2
(no traceback); success exits 0.
"""
from __future__ import annotations

import argparse
import json
import sys
from typing import Callable, Dict, Optional, Sequence

PROG = "python -m replication"

#: name -> function adding the command's subparser (see module docstring)
COMMANDS: Dict[str, Callable[[argparse._SubParsersAction], None]] = {}


class UsageError(Exception):
    """Bad command-line usage: reported as one line on stderr, exit code 2."""


class _Parser(argparse.ArgumentParser):
    """ArgumentParser whose errors are one line on stderr and exit code 2."""

    def error(self, message):  # noqa: D401 - argparse API
        self.exit(2, f"{self.prog}: error: {' '.join(message.split())}\n")


def command(name: str):
    """Decorator registering ``register(subparsers)`` as the command ``name``."""
    def deco(register):
        COMMANDS[name] = register
        return register
    return deco


# --------------------------------------------------------------------------- inspect

def _fmt_time(ns: int) -> str:
    return f"{ns / 1e9:.9g} s"


@command("inspect")
def _register_inspect(sub) -> None:
    p = sub.add_parser("inspect", help="show the channels, time range and metadata of a log",
                       description="Show the channels (topic, schema, encoding, message "
                                   "count), time range and params/provenance metadata of an "
                                   "MCAP log.")
    p.add_argument("file", help="an .mcap log written by replication.logs")
    p.add_argument("--validate", action="store_true",
                   help="also read the whole file: check every CRC, the summary, the "
                        "message counts and (for replication logs) every step")
    p.set_defaults(func=run_inspect)


def run_inspect(args) -> int:
    from . import logs

    info = logs.validate(args.file) if args.validate else logs.read_index(args.file)
    out = sys.stdout
    print(f"file: {info.path}", file=out)
    print(f"library: {info.library}" + (f"  profile: {info.profile}" if info.profile else ""),
          file=out)
    stats = info.statistics
    counts = stats.channel_message_counts if stats is not None else {}
    rows = []
    for cid in sorted(info.channels):
        ch = info.channels[cid]
        schema = info.schemas.get(ch.schema_id)
        rows.append((ch.topic, schema.name if schema else "(none)",
                     f"{ch.message_encoding}/{schema.encoding}" if schema else ch.message_encoding,
                     str(counts.get(cid, 0))))
    head = ("topic", "schema", "encoding", "messages")
    widths = [max([len(h)] + [len(r[i]) for r in rows]) for i, h in enumerate(head)]
    print("channels:", file=out)
    for r in [head] + rows:
        print("  " + "  ".join(c.ljust(w) for c, w in zip(r, widths)).rstrip(), file=out)
    if stats is not None and stats.message_count:
        print(f"time range: {_fmt_time(stats.message_start_time)} .. "
              f"{_fmt_time(stats.message_end_time)}  ({stats.message_count} messages, "
              f"{stats.chunk_count} chunks)", file=out)
    else:
        print("time range: (no messages)", file=out)
    for name in ["params", "provenance"] + sorted(set(info.metadata) - {"params", "provenance"}):
        if name not in info.metadata:
            continue
        print(f"{name}:", file=out)
        for k in sorted(info.metadata[name]):
            print(f"  {k} = {info.metadata[name][k]}", file=out)
    if args.validate:
        fmt = _layout_format(info)
        if fmt == logs.RUN_FORMAT:
            logs._load_run(info)
        elif fmt == logs.SWEEP_FORMAT:
            logs._load_sweep(info)
        notes = "; ".join(info.notes)
        print("OK" + (f" ({notes})" if notes else ""), file=out)
    return 0


def _layout_format(info) -> Optional[str]:
    try:
        return json.loads(info.metadata.get("layout", {}).get("format", "null"))
    except ValueError:
        return None


# --------------------------------------------------------------------------- main

def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog=PROG, description="Controlled Cucker-Smale flocking: "
                                            "reproduction tools.")
    from . import __version__
    parser.add_argument("--version", action="version", version=f"replication {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for name in sorted(COMMANDS):
        COMMANDS[name](sub)
    return parser


def main(argv: Optional[Sequence[str]] = None) -> int:
    """Run the command line; return the exit code (0 success, 2 bad usage or bad file)."""
    from .logs import LogError

    parser = build_parser()
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv:
        print(f"{PROG}: error: missing command; choose from {', '.join(sorted(COMMANDS))}",
              file=sys.stderr)
        return 2
    try:
        args = parser.parse_args(argv)
    except SystemExit as e:
        return e.code if isinstance(e.code, int) else (0 if e.code is None else 2)
    if getattr(args, "func", None) is None:
        print(f"{PROG}: error: missing command; choose from {', '.join(sorted(COMMANDS))}",
              file=sys.stderr)
        return 2
    try:
        return int(args.func(args) or 0)
    except (LogError, UsageError) as e:
        print(f"{PROG} {args.command}: error: {' '.join(str(e).split())}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # e.g. piped into `head`
        return 0
