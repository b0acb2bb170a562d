"""Command line: ``python -m replication <command> ...``.

Commands are registered in :data:`~replication.paper.cli.base.COMMANDS`, a dict
``name -> register`` where ``register(subparsers)`` adds the command's subparser and sets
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
import functools
import json
import sys
from pathlib import Path
from typing import Optional, Sequence

from .base import (COMMANDS, PROG, UsageError, _DefaultsFormatter,  # noqa: F401
                   _int_from, _nonneg_int, _Parser, command)
from . import sweep_command  # noqa: F401  (registers the sweep command)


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
    from ...engine import logs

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
    fmt = _layout_format(info)
    ours = fmt in (logs.RUN_FORMAT, logs.SWEEP_FORMAT)
    if ours:
        print(f"kind: {fmt} log", file=out)
    else:
        print(f"kind: MCAP file not written by replication.logs (library "
              f"{info.library or '(none)'!r}, layout format {fmt!r})", file=out)
    if args.validate:
        if fmt == logs.RUN_FORMAT:
            logs.load_run_from(info)
        elif fmt == logs.SWEEP_FORMAT:
            logs.load_sweep_from(info)
        notes = list(info.notes)
        if not ours:
            notes.insert(0, "valid MCAP, but not a replication log: only the MCAP "
                            "structure and CRCs were checked")
        notes = "; ".join(notes)
        print("OK" + (f" ({notes})" if notes else ""), file=out)
    return 0


def _layout_format(info) -> Optional[str]:
    try:
        return json.loads(info.metadata.get("layout", {}).get("format", "null"))
    except ValueError:
        return None


# --------------------------------------------------------------------------- main

def _one_line_warning(message):
    """Warnings are one line, like errors (our own at once; numpy's after a success only,
    since after a failure the error line says what happened)."""
    print(f"{PROG}: warning: {' '.join(str(message).split())}", file=sys.stderr)


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog=PROG, description="Controlled Cucker-Smale flocking: "
                                            "reproduction tools.")
    from ...engine import __version__
    parser.add_argument("--version", action="version", version=f"replication {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for name in sorted(COMMANDS):
        COMMANDS[name](sub)
    return parser


def main(argv: Optional[Sequence[str]] = None) -> int:
    """Run the command line; return the exit code (0 success, 2 bad usage or bad file)."""
    from ...engine.logs import LogError

    parser = build_parser()
    argv = list(sys.argv[1:] if argv is None else argv)
    try:
        args = parser.parse_args(argv)
    except SystemExit as e:
        return e.code if isinstance(e.code, int) else (0 if e.code is None else 2)
    if getattr(args, "func", None) is None:
        print(f"{PROG}: error: missing command; choose from {', '.join(sorted(COMMANDS))}",
              file=sys.stderr)
        return 2
    import warnings
    deferred = []
    try:
        with warnings.catch_warnings():
            warnings.showwarning = lambda m, c, *a, **k: (
                _one_line_warning(m) if issubclass(c, UserWarning) else deferred.append(m))
            code = int(args.func(args) or 0)
        for m in dict.fromkeys(str(m) for m in deferred):  # numpy's, once each, if no error
            _one_line_warning(m)
        return code
    except (LogError, UsageError, ValueError, FloatingPointError) as e:
        # FloatingPointError: integrate.NonFiniteStateError (a run blew up)
        print(f"{PROG} {args.command}: error: {' '.join(str(e).split())}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # e.g. piped into `head` (before OSError, its base class)
        return 0
    except OSError as e:  # e.g. disk full or a folder that became read-only
        where = f"{e.filename}: " if getattr(e, "filename", None) else ""
        print(f"{PROG} {args.command}: error: {where}{e.strerror or e}{_kept(args)}",
              file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"{PROG} {args.command}: interrupted{_kept(args)}", file=sys.stderr)
        return 130


def _kept(args) -> str:
    """What an interrupted or failed command leaves: only the commands that record their
    finished work (``set_defaults(resumes=True)``) can be resumed by running them again."""
    if getattr(args, "resumes", False):
        return "; finished work is kept, rerun the same command to resume"
    return " (nothing was written)"


# --------------------------------------------------------------------------- experiments

def _experiment_names():
    from ..experiments import EXPERIMENTS
    return list(EXPERIMENTS)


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
    p.set_defaults(func=run_experiment, resumes=True)


def run_experiment(args) -> int:
    from .. import experiments
    if args.dask and not experiments.accepts_dask(args.name):
        takes = ", ".join(n for n in experiments.EXPERIMENTS if experiments.accepts_dask(n))
        raise UsageError(f"--dask does not apply to experiment {args.name!r} (it runs no "
                         f"sweep); experiments that take it: {takes}")
    if not args.force:
        _say_stale(experiments, args.name, args.quick, args.seed)
    for path in experiments.ensure(args.name, quick=args.quick, seed=args.seed,
                                   force=args.force, dask_address=args.dask):
        print(path)
    return 0


@command("figures")
def _register_figures(sub) -> None:
    p = sub.add_parser("figures", help="make every figure and REPLICATION.md",
                       description="For each experiment reuse the recorded logs while their "
                                   "config hash matches (recompute otherwise), then render "
                                   "figures 1-14 (1-8 as published, 9-14 beyond the paper) "
                                   "and write the replication report.")
    p.add_argument("--quick", action="store_true", help="small presets (tests)")
    p.set_defaults(func=run_figures, force=False, resumes=True)


@command("data")
def _register_data(sub) -> None:
    p = sub.add_parser("data", help="bring every recorded log up to date at the paper's "
                                    "settings",
                       description="Reuse the logs whose numbers key and file key are current, "
                                   "re-encode those where only the log writer changed, "
                                   "recompute the rest (--force: recompute every log).")
    p.add_argument("--quick", action="store_true", help="small presets (tests)")
    p.add_argument("--force", action="store_true", help="recompute every log")
    p.add_argument("--dask", metavar="ADDRESS", default=None,
                   help="run sweep chunks on this Dask scheduler")
    p.add_argument("--jobs", type=_int_from(1), default=1, metavar="J",
                   help="experiments run at once, each in its own process (make data: 2); "
                        "the same bytes for any J; at most the number of experiments and "
                        "of the cores this process may use (a larger J is capped, with a "
                        "note)")
    p.set_defaults(func=run_data, resumes=True)


def _jobs(asked: int, experiments: int, command: str = "data") -> int:
    """``--jobs``, capped at the experiments and at the cores this process may use (a
    process per experiment beyond them only competes for the same cores); one note on
    stderr when capped."""
    from ...engine.cores import allowed
    cores = len(allowed())
    cap = max(1, min(experiments, cores))
    if asked > cap:
        print(f"{PROG} {command}: note: --jobs {asked} capped at {cap} (the "
              f"{experiments} experiments, the {cores} cores this process may use)",
              file=sys.stderr)
    return min(asked, cap)


def run_data(args) -> int:
    from .. import experiments, paths
    paths.root()   # no checkout: one line before any "[data]" line
    experiments.ensure_all(
        list(experiments.EXPERIMENTS), jobs=_jobs(args.jobs, len(experiments.EXPERIMENTS)),
        quick=args.quick, force=args.force,
        dask_address=getattr(args, "dask", None),
        say=lambda line: print(line, file=sys.stderr, flush=True),
        say_stale=None if args.force else functools.partial(_report_stale, quick=args.quick))
    return 0


def _report_stale(name, quick):
    """:func:`_say_stale` for experiment ``name`` (module-level: a worker process runs it)."""
    from .. import experiments
    _say_stale(experiments, name, quick)


def _shown(path) -> str:
    """``path`` relative to the working folder where it lies below it."""
    try:
        return str(path.resolve().relative_to(Path.cwd().resolve()))
    except ValueError:
        return str(path)


def _say_stale(experiments, name, quick, seed=None):
    """One line on stderr per log re-encoded (only its writer changed), then one: the
    recorded logs are reused (inputs unchanged), or why some are recomputed (missing,
    unreadable or corrupt, or recorded with other inputs)."""
    from ..experiments._common import recorded_hash
    for path in experiments.reencode(name, quick=quick, seed=seed):
        print(f"re-encoded {_shown(path)} (writer changed, numbers current)", file=sys.stderr)
    old = experiments.stale(name, quick=quick, seed=seed)
    if not old:
        print(f"[{name}] reusing the recorded logs in {experiments.data_dir(quick, seed)} "
              f"(same config, code and library versions; --force recomputes)",
              file=sys.stderr)
        return
    missing = sum(not p.exists() for p in old)
    corrupt = sum(p.exists() and recorded_hash(p) is None for p in old)
    why = [f"{missing} missing"] + ([f"{corrupt} unreadable or corrupt"] if corrupt else [])
    why.append(f"{len(old) - missing - corrupt} recorded with other inputs (config, code "
               f"or library versions)")
    print(f"[{name}] recomputing {len(old)} log(s): {', '.join(why)}", file=sys.stderr)


def run_figures(args) -> int:
    from .. import experiments, figures, report
    for name in experiments.EXPERIMENTS:
        _say_stale(experiments, name, args.quick)
        experiments.ensure(name, quick=args.quick)
    for path in figures.render_all(quick=args.quick):
        print(path)
    print(report.write(quick=args.quick))
    return 0


# --------------------------------------------------------------------------- animate

@command("animate")
def _register_animate(sub) -> None:
    p = sub.add_parser("animate", help="render a run log to an animated GIF",
                       formatter_class=_DefaultsFormatter,
                       description="Render one run of a run log (written with every state "
                                   "kept) to an animated GIF: the agents, an arrow along "
                                   "each velocity, and t, X(t), V(t); for looking at a run "
                                   "without Foxglove.")
    p.add_argument("log", help="an .mcap run log written by replication.logs")
    p.add_argument("--out", required=True, help="the GIF to write (.gif); required")
    p.add_argument("--run", type=_nonneg_int, default=0, help="which run of a batch")
    p.add_argument("--every", type=_int_from(1), default=1, help="draw every k-th saved step")
    p.add_argument("--fps", type=_int_from(1), default=20, help="frames per second (<= 100)")
    p.set_defaults(func=run_animate)


def run_animate(args) -> int:
    from .. import animate, paths
    if not args.out.lower().endswith(".gif"):
        raise UsageError(f"--out must name a .gif file, got {args.out!r}")
    out = paths.check_writable(args.out, "--out")
    try:
        written = animate.animate(args.log, str(out), run=args.run, every=args.every,
                                  fps=args.fps)
    except animate.OptionError as e:
        raise UsageError(f"--{e.name} {e.rule}") from None
    print(written)
    return 0


# --------------------------------------------------------------------------- cache

@command("cache")
def _register_cache(sub) -> None:
    p = sub.add_parser("cache", help="show the folder of compiled integrators and audits",
                       description="Show the folder where the compiled integrators and the "
                                   "passing guarantee audits are kept between processes "
                                   "(REPLICATION_CACHE_DIR moves it; make clean-cache "
                                   "removes it, and everything is rebuilt on demand).")
    p.add_argument("--path", action="store_true", help="print only the folder")
    p.set_defaults(func=run_cache)


def run_cache(args) -> int:
    from ...engine.cache import folder
    path = folder()
    if args.path:
        print(path)
        return 0
    if not path.is_dir() and (path.exists() or path.is_symlink()):
        raise UsageError(f"{path} (the cache folder) is not a folder: remove that file, or "
                         f"set REPLICATION_CACHE_DIR to a folder")
    files = [f for f in path.rglob("*") if f.is_file()] if path.is_dir() else []
    size = sum(f.stat().st_size for f in files)
    print(f"{path}: {len(files)} files, {size / 2**20:.1f} MiB")
    return 0


# --------------------------------------------------------------------------- verify

@command("verify")
def _register_verify(sub) -> None:
    p = sub.add_parser("verify", help="recompute a seeded sample of every recorded log and "
                                      "compare it with data/ as committed",
                       formatter_class=_DefaultsFormatter,
                       description="Recompute a seeded sample of every recorded log (whole "
                                   "logs where that is cheap) and compare it with data/ as "
                                   "committed to git (not the working copy make data "
                                   "rewrites; untracked logs from disk): "
                                   "bytes (or, for sampled rows, every value bit for bit) "
                                   "where they must be equal, labels always, numbers within "
                                   "the stated tolerance.  Prints a table; exit code 1 on a "
                                   "mismatch.")
    p.add_argument("names", nargs="*", metavar="NAME",
                   help="experiments to verify (default: all)")
    p.add_argument("--quick", action="store_true", help="verify the quick presets' logs")
    p.add_argument("--sample", type=_int_from(1), default=3,
                   help="grid points re-run per sweep panel")
    p.add_argument("--seed", type=_nonneg_int, default=0, help="seed of the sample")
    p.add_argument("--jobs", type=_int_from(1), default=1, metavar="J",
                   help="experiments checked at once, each in its own process (make verify: "
                        "2); the same table for any J; capped at the cores this process "
                        "may use")
    p.set_defaults(func=run_verify)


def run_verify(args) -> int:
    from ..experiments import EXPERIMENTS, verify
    unknown = [n for n in args.names if n not in EXPERIMENTS]
    if unknown:
        raise UsageError(f"unknown experiment {unknown[0]!r}; valid: {', '.join(EXPERIMENTS)}")
    from ..experiments import data_dir
    with verify.committed_logs(data_dir(args.quick)) as (recorded, note):
        names = args.names or list(EXPERIMENTS)
        rows = verify.verify(names, quick=args.quick, sample=args.sample, seed=args.seed,
                             recorded=recorded, jobs=_jobs(args.jobs, len(names), "verify"))
    print(verify.format_table(rows, note))
    return 0 if all(r.ok for r in rows) else 1
