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
    except (LogError, UsageError, ValueError) as e:
        print(f"{PROG} {args.command}: error: {' '.join(str(e).split())}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"{PROG} {args.command}: interrupted; finished work is kept, rerun the same "
              f"command to resume", file=sys.stderr)
        return 130
    except BrokenPipeError:  # e.g. piped into `head`
        return 0


# --------------------------------------------------------------------------- experiments

def _experiment_names():
    from .experiments import EXPERIMENTS
    return list(EXPERIMENTS)


def _nonneg_int(text):
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be an integer >= 0, got {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be an integer >= 0, got {text!r}")
    return value


@command("run")
def _register_run(sub) -> None:
    p = sub.add_parser("run", help="run one experiment of section 6 and write its logs",
                       description="Run one experiment and write its MCAP logs to data/ "
                                   "(reused while the config hash is unchanged).")
    p.add_argument("name", choices=_experiment_names(), metavar="NAME",
                   help="one of: " + ", ".join(_experiment_names()))
    p.add_argument("--quick", action="store_true", help="small preset (tests), data/quick/")
    p.add_argument("--seed", type=_nonneg_int, default=None,
                   help="override the experiment seed (logs go to data/seedS/)")
    p.add_argument("--force", action="store_true", help="recompute even if the logs are current")
    p.add_argument("--dask", metavar="ADDRESS", default=None,
                   help="run sweep chunks on this Dask scheduler (region experiments)")
    p.set_defaults(func=run_experiment)


def run_experiment(args) -> int:
    from . import experiments
    for path in experiments.ensure(args.name, quick=args.quick, seed=args.seed,
                                   force=args.force, dask_address=args.dask):
        print(path)
    return 0


@command("figures")
def _register_figures(sub) -> None:
    p = sub.add_parser("figures", help="make every figure and REPLICATION.md",
                       description="For each experiment reuse the recorded logs while their "
                                   "config hash matches (recompute otherwise), then render "
                                   "figures 1-10 and write the replication report.")
    p.add_argument("--quick", action="store_true", help="small presets (tests)")
    p.set_defaults(func=run_figures, force=False)


@command("data")
def _register_data(sub) -> None:
    p = sub.add_parser("data", help="recompute every recorded log at the paper's settings")
    p.add_argument("--quick", action="store_true", help="small presets (tests)")
    p.add_argument("--dask", metavar="ADDRESS", default=None,
                   help="run sweep chunks on this Dask scheduler")
    p.set_defaults(func=run_data)


def run_data(args) -> int:
    from . import experiments
    for name in experiments.EXPERIMENTS:
        print(f"[data] {name}", file=sys.stderr)
        experiments.ensure(name, quick=args.quick, force=True,
                           dask_address=getattr(args, "dask", None))
    return 0


def run_figures(args) -> int:
    from . import experiments, figures, report
    for name in experiments.EXPERIMENTS:
        experiments.ensure(name, quick=args.quick)
    for path in figures.render_all(quick=args.quick):
        print(path)
    print(report.write(quick=args.quick))
    return 0


# --------------------------------------------------------------------------- sweep

def _grid(text):
    """START:STOP:NUM (linear) or a comma list."""
    try:
        if ":" in text:
            start, stop, num = text.split(":")
            import numpy as np
            num = int(num)
            if num < 1:
                raise ValueError
            return [float(a) for a in np.linspace(float(start), float(stop), num)]
        return [float(a) for a in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"must be START:STOP:NUM or a comma-separated list of numbers, got {text!r}") from None


CONTROL_CHOICES = ("none", "total", "leader", "perturbed", "local", "local-symmetric")


@command("sweep")
def _register_sweep(sub) -> None:
    p = sub.add_parser("sweep", help="consensus probability over an (X0, V0) grid",
                       description="Empirical consensus probability over an (X0, V0) grid "
                                   "for any built-in control; writes a sweep log.  "
                                   "Interrupted runs resume from their finished chunks.")
    p.add_argument("--control", choices=CONTROL_CHOICES, default="local")
    p.add_argument("--gamma", type=float, default=1.0, help="feedback gain (1/time)")
    p.add_argument("--R", type=float, default=1.0, help="local radius (length)")
    p.add_argument("--q", type=float, default=0.5, help="leader weight in (0, 1]")
    p.add_argument("--alpha", type=float, default=1.0)
    p.add_argument("--beta", type=float, default=10.0)
    p.add_argument("--eps", type=float, default=1e-5)
    p.add_argument("--delta", type=float, default=1.0, help="Cucker-Smale kernel exponent")
    p.add_argument("--N", type=int, default=20, help="number of agents (>= 2)")
    p.add_argument("--d", type=int, default=2, help="dimension (1, 2 or 3)")
    p.add_argument("--X0", type=_grid, default=_grid("0.05:1:20"), help="START:STOP:NUM or list")
    p.add_argument("--V0", type=_grid, default=_grid("0.05:1:20"), help="START:STOP:NUM or list")
    p.add_argument("--per-point", type=int, default=20, help="initial conditions per point")
    p.add_argument("--seed", type=_nonneg_int, default=0)
    p.add_argument("--dt", type=float, default=0.05)
    p.add_argument("--t-end", type=float, default=2000.0)
    p.add_argument("--threshold", type=float, default=1e-5, help="consensus iff V(T) <= this")
    p.add_argument("--no-early-stop", action="store_true", help="integrate every run to T")
    p.add_argument("--dask", metavar="ADDRESS", default=None, help="Dask scheduler address")
    p.add_argument("--out", required=True, help="sweep log to write (.mcap)")
    p.set_defaults(func=run_sweep_command)


def _control_from_args(a):
    from . import controls as C
    return {"none": lambda: C.Uncontrolled(), "total": lambda: C.Total(a.gamma),
            "leader": lambda: C.Leader(a.q, a.gamma),
            "perturbed": lambda: C.Perturbed(a.alpha, a.beta, a.eps),
            "local": lambda: C.Local(a.R, a.gamma, "mean"),
            "local-symmetric": lambda: C.Local(a.R, a.gamma, "symmetric")}[a.control]()


def run_sweep_command(args) -> int:
    import os
    from . import kernels, logs, sweep
    try:
        spec = sweep.SweepSpec(_control_from_args(args), N=args.N, X0=args.X0, V0=args.V0,
                               kernel=kernels.CuckerSmale(args.delta), d=args.d,
                               per_point=args.per_point, seed=args.seed, dt=args.dt,
                               t_end=args.t_end, threshold=args.threshold,
                               early_stop=not args.no_early_stop)
    except ValueError as e:
        raise UsageError(str(e)) from None
    ckpt = os.path.join(os.path.dirname(os.path.abspath(args.out)), ".partial")
    try:
        frame = sweep.run_sweep(spec, checkpoint_dir=ckpt, dask_address=args.dask)
    except ValueError as e:
        raise UsageError(str(e)) from None
    logs.write_sweep(args.out, frame, meta={"sweep": spec.config(),
                                            "config_hash": spec.config_hash()})
    table = sweep.probability_table(frame)
    print(f"{args.out}: {len(frame)} runs, {len(table)} points, "
          f"consensus in {frame.consensus.mean():.1%} of runs")
    return 0
