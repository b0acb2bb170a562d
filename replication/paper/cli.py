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
    from ..engine import logs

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
    from ..engine import __version__
    parser.add_argument("--version", action="version", version=f"replication {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for name in sorted(COMMANDS):
        COMMANDS[name](sub)
    return parser


def main(argv: Optional[Sequence[str]] = None) -> int:
    """Run the command line; return the exit code (0 success, 2 bad usage or bad file)."""
    from ..engine.logs import LogError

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
        print(f"{PROG} {args.command}: error: {where}{e.strerror or e}; finished work is "
              f"kept, rerun the same command to resume", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"{PROG} {args.command}: interrupted; finished work is kept, rerun the same "
              f"command to resume", file=sys.stderr)
        return 130


# --------------------------------------------------------------------------- experiments

def _experiment_names():
    from .experiments import EXPERIMENTS
    return list(EXPERIMENTS)


def _int_from(low: int):
    """An argparse type: an integer >= ``low``."""
    def parse(text):
        try:
            value = int(text)
        except ValueError:
            value = None
        if value is None or value < low:
            raise argparse.ArgumentTypeError(f"must be an integer >= {low}, got {text!r}")
        return value
    return parse


_nonneg_int = _int_from(0)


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


def _say_stale(experiments, name, quick, seed=None):
    """One line on stderr: the recorded logs are reused (inputs unchanged), or why some
    are recomputed (missing, unreadable or corrupt, or recorded with other inputs)."""
    from .experiments._common import recorded_hash
    old = experiments.stale(name, quick=quick, seed=seed)
    if not old:
        print(f"[{name}] reusing the recorded logs in {experiments.data_dir(quick, seed)} "
              f"(same config, numerics version and runner code; --force recomputes)",
              file=sys.stderr)
        return
    missing = sum(not p.exists() for p in old)
    corrupt = sum(p.exists() and recorded_hash(p) is None for p in old)
    why = [f"{missing} missing"] + ([f"{corrupt} unreadable or corrupt"] if corrupt else [])
    why.append(f"{len(old) - missing - corrupt} recorded with other inputs (config, "
               f"numerics version or runner code)")
    print(f"[{name}] recomputing {len(old)} log(s): {', '.join(why)}", file=sys.stderr)


def run_figures(args) -> int:
    from . import experiments, figures, report
    for name in experiments.EXPERIMENTS:
        _say_stale(experiments, name, args.quick)
        experiments.ensure(name, quick=args.quick)
    for path in figures.render_all(quick=args.quick):
        print(path)
    print(report.write(quick=args.quick))
    return 0


# --------------------------------------------------------------------------- sweep

class _Grid:
    """A grid option: ``START:STOP:NUM`` (linear) or a comma list, counted before it
    is built (so an absurd NUM is refused without allocating it)."""

    def __init__(self, text):
        self.text = text
        try:
            if ":" in text:
                start, stop, num = text.split(":")
                self.linear = (float(start), float(stop), int(num))
                if self.linear[2] < 1:
                    raise ValueError
            else:
                self.linear = None
                self.items = [float(a) for a in text.split(",")]
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"must be START:STOP:NUM (NUM >= 1) or a comma-separated list of numbers, "
                f"got {text!r}") from None

    def __len__(self):
        return self.linear[2] if self.linear else len(self.items)

    def __str__(self):
        return self.text

    def values(self) -> list:
        if not self.linear:
            return self.items
        import numpy as np
        return [float(a) for a in np.linspace(*self.linear)]


#: the built-in controls and the options each takes, with their defaults; the others are refused
CONTROL_OPTIONS = {"none": {}, "total": {"gamma": 1.0}, "leader": {"q": 0.5, "gamma": 1.0},
                   "perturbed": {"alpha": 1.0, "beta": 10.0, "eps": 1e-5},
                   "local": {"R": 1.0, "gamma": 1.0}, "local-symmetric": {"R": 1.0, "gamma": 1.0},
                   "farthest": {"gamma": 1.0}}
CONTROL_CHOICES = tuple(CONTROL_OPTIONS)
#: the options of the built-in controls, with their help
CONTROL_FIELDS = {"gamma": "feedback gain (1/time), >= 0",
                  "R": "local radius (length), >= 0",
                  "q": "leader weight in (0, 1]",
                  "alpha": "perturbed control: consensus gain alpha (1/time)",
                  "beta": "perturbed control: perturbation gain beta (1/time)",
                  "eps": "perturbed control: weight exponent eps of (1 + r^2)^-eps"}


def _used_by(option):
    return ", ".join(c for c in CONTROL_CHOICES if option in CONTROL_OPTIONS[c])


class _DefaultsFormatter(argparse.HelpFormatter):
    """Help with ``(default: ...)`` after every option that has a real default."""

    def _get_help_string(self, action):
        text = action.help or ""
        if not any(action.default is a for a in (None, False, argparse.SUPPRESS)) \
                and action.option_strings and "default" not in text:
            text += " (default: %(default)s)"
        return text


@command("sweep")
def _register_sweep(sub) -> None:
    p = sub.add_parser("sweep", help="consensus probability over an (X0, V0) grid",
                       formatter_class=_DefaultsFormatter,
                       description="Empirical consensus probability over an (X0, V0) grid "
                                   "for a built-in control or your own (--control "
                                   "MODULE:CLASS); writes a sweep log.  "
                                   "Interrupted runs resume from their finished chunks "
                                   "(kept in .partial/ beside the output until it is "
                                   "written).")
    p.add_argument("--control", default="local", metavar="CONTROL",
                   help=f"the feedback control u (section 2 of the paper): one of "
                        f"{', '.join(CONTROL_CHOICES)}, or MODULE:CLASS for your own "
                        f"control class (a replication.controls.Control; MODULE is "
                        f"imported from the current folder or the Python path)")
    p.add_argument("--param", action="append", default=[], metavar="NAME=VALUE",
                   help="a field of a MODULE:CLASS control, e.g. --param k=3 (repeatable)")
    for opt, unit in CONTROL_FIELDS.items():
        defaults = sorted({str(CONTROL_OPTIONS[c][opt]) for c in CONTROL_CHOICES
                           if opt in CONTROL_OPTIONS[c]})
        p.add_argument(f"--{opt}", type=float, default=None,
                       help=f"{unit}; only for --control {_used_by(opt)} "
                            f"(default: {', '.join(defaults)})")
    p.add_argument("--kernel", default="cucker-smale", metavar="KERNEL",
                   help="the interaction kernel a(r): cucker-smale, or MODULE:CLASS for your "
                        "own kernel class (a replication.kernels.Kernel)")
    p.add_argument("--kernel-param", action="append", default=[], metavar="NAME=VALUE",
                   help="a field of a MODULE:CLASS kernel, e.g. --kernel-param scale=2 "
                        "(repeatable)")
    p.add_argument("--delta", type=float, default=None,
                   help="Cucker-Smale kernel exponent: a(r) = (1 + r^2)^-delta "
                        "(default: 1.0)")
    p.add_argument("--N", type=int, default=20, help="number of agents (>= 2)")
    p.add_argument("--d", type=int, default=2, help="dimension (1, 2 or 3)")
    p.add_argument("--X0", type=_Grid, default=_Grid("0.05:1:20"),
                   help="grid of initial position spreads X0: START:STOP:NUM or a list")
    p.add_argument("--V0", type=_Grid, default=_Grid("0.05:1:20"),
                   help="grid of initial velocity spreads V0: START:STOP:NUM or a list")
    p.add_argument("--per-point", type=int, default=20,
                   help="seeded initial conditions per grid point")
    p.add_argument("--seed", type=_nonneg_int, default=0, help="sweep seed (integer >= 0)")
    p.add_argument("--dt", type=float, default=0.05, help="RK4 step (time units)")
    p.add_argument("--t-end", type=float, default=2000.0, help="horizon T (time units)")
    p.add_argument("--threshold", type=float, default=1e-5, help="consensus iff V(T) <= this")
    p.add_argument("--no-early-stop", action="store_true",
                   help="integrate every run to T (no proven early decisions)")
    p.add_argument("--dask", metavar="ADDRESS", default=None,
                   help="run chunks on this Dask scheduler (needs the dask extra)")
    p.add_argument("--out", required=True, help="sweep log to write (.mcap); required")
    p.set_defaults(func=run_sweep_command)


def _field_value(cls, field, option: str, text: str):
    """``text`` converted to the declared type of ``field`` of the dataclass ``cls``
    (float, int, bool or str; other annotations take a number or the text)."""
    import typing
    try:
        kind = typing.get_type_hints(cls).get(field.name, field.type)
    except Exception:  # noqa: BLE001 - an annotation that does not evaluate
        kind = field.type
    name = getattr(kind, "__name__", str(kind)).replace("typing.", "")
    where = f"{option} {field.name}={text}: field {field.name!r} of {cls.__name__} is {name}"
    if kind in (bool, "bool"):
        if text.lower() in ("true", "1", "yes"):
            return True
        if text.lower() in ("false", "0", "no"):
            return False
        raise UsageError(f"{where}; give true or false")
    if kind in (int, "int"):
        try:
            return int(text)
        except ValueError:
            raise UsageError(f"{where}; give an integer") from None
    if kind in (float, "float"):
        try:
            return float(text)
        except ValueError:
            raise UsageError(f"{where}; give a number") from None
    if kind in (str, "str"):
        return text
    for conv in (int, float):
        try:
            return conv(text)
        except ValueError:
            pass
    return text


def _user_class(option: str, text: str, base, items, param_option: str):
    """Build ``MODULE:CLASS`` (a subclass of ``base``) with the ``NAME=VALUE`` fields
    ``items``, each converted to the field's declared type before anything compiles."""
    import dataclasses
    import importlib
    import os
    import sys
    module, _, name = text.partition(":")
    if os.getcwd() not in sys.path:  # the console script does not put it there
        sys.path.insert(0, os.getcwd())
    try:
        cls = getattr(importlib.import_module(module), name)
    except (ImportError, AttributeError) as e:
        raise UsageError(f"{option} {text}: cannot import {name!r} from {module!r} "
                         f"({e})") from None
    except Exception as e:  # noqa: BLE001 - the user's module raised while importing
        raise UsageError(f"{option} {text}: importing {module!r} failed: "
                         f"{type(e).__name__}: {' '.join(str(e).split())}") from None
    if not (isinstance(cls, type) and issubclass(cls, base)):
        raise UsageError(f"{option} {text} is not a {base.__module__.replace('.engine', '')}."
                         f"{base.__name__} class")
    fields = {f.name: f for f in dataclasses.fields(cls)} if dataclasses.is_dataclass(cls) \
        else {}
    given = {}
    for item in items:
        key, eq, value = item.partition("=")
        if not eq or not key:
            raise UsageError(f"{param_option} must be NAME=VALUE, got {item!r}")
        if key not in fields:
            raise UsageError(f"{param_option} {item}: {cls.__name__} has no field {key!r}; "
                             f"its fields: {', '.join(fields) or '(none)'}")
        given[key] = _field_value(cls, fields[key], param_option, value)
    try:
        return cls(**given)
    except TypeError as e:
        raise UsageError(f"{param_option}: {e}") from None
    except ValueError as e:
        raise UsageError(str(e)) from None
    except Exception as e:  # noqa: BLE001 - the user's __post_init__ (or a kernel check) raised
        raise UsageError(f"{option} {text}: building {cls.__name__}({', '.join(items)}) "
                         f"raised {type(e).__name__}: {' '.join(str(e).split())}") from None


def _user_control(a):
    from ..engine import controls as C
    return _user_class("--control", a.control, C.Control, a.param, "--param")


def _kernel_from_args(a):
    """``--kernel``: the Cucker-Smale kernel of ``--delta``, or MODULE:CLASS."""
    from ..engine import kernels as K
    if a.kernel == "cucker-smale":
        if a.kernel_param:
            raise UsageError("--kernel-param applies only to a MODULE:CLASS kernel; the "
                             "Cucker-Smale kernel takes --delta")
        return K.CuckerSmale(1.0 if a.delta is None else a.delta)
    if ":" not in a.kernel:
        raise UsageError(f"--kernel must be cucker-smale or MODULE:CLASS, got {a.kernel!r}")
    if a.delta is not None:
        raise UsageError(f"--delta applies to the Cucker-Smale kernel; give the fields of "
                         f"{a.kernel} as --kernel-param NAME=VALUE")
    return _user_class("--kernel", a.kernel, K.Kernel, a.kernel_param, "--kernel-param")


def _control_from_args(a):
    from ..engine import controls as C
    given = [o for o in CONTROL_FIELDS if getattr(a, o) is not None]
    if ":" in a.control:
        if given:
            raise UsageError(f"--{given[0]} applies to the built-in controls; give the fields "
                             f"of {a.control} as --param NAME=VALUE")
        return _user_control(a)
    if a.control not in CONTROL_CHOICES:
        raise UsageError(f"--control must be one of {', '.join(CONTROL_CHOICES)} or "
                         f"MODULE:CLASS, got {a.control!r}")
    if a.param:
        raise UsageError("--param applies only to a MODULE:CLASS control")
    for o in given:
        if o not in CONTROL_OPTIONS[a.control]:
            raise UsageError(f"--{o} does not apply to --control {a.control} (it is used by "
                             f"--control {_used_by(o)})")
    k = {**CONTROL_OPTIONS[a.control], **{o: getattr(a, o) for o in given}}
    return {"none": lambda: C.Uncontrolled(), "total": lambda: C.Total(k["gamma"]),
            "leader": lambda: C.Leader(k["q"], k["gamma"]),
            "perturbed": lambda: C.Perturbed(k["alpha"], k["beta"], k["eps"]),
            "local": lambda: C.Local(k["R"], k["gamma"], "mean"),
            "local-symmetric": lambda: C.Local(k["R"], k["gamma"], "symmetric"),
            "farthest": lambda: C.Farthest(k["gamma"])}[a.control]()


def run_sweep_command(args) -> int:
    import os
    from . import paths
    from ..engine import sweep
    runs = len(args.X0) * len(args.V0) * max(args.per_point, 1)
    if runs > sweep.MAX_RUNS:
        raise UsageError(f"--X0 x --V0 x --per-point = {len(args.X0)} x {len(args.V0)} x "
                         f"{args.per_point} = {runs:,} runs, more than the limit of "
                         f"{sweep.MAX_RUNS:,}: use a coarser grid or split the sweep")
    try:
        spec = sweep.SweepSpec(_control_from_args(args), N=args.N, X0=args.X0.values(),
                               V0=args.V0.values(), kernel=_kernel_from_args(args),
                               d=args.d, per_point=args.per_point, seed=args.seed,
                               dt=args.dt, t_end=args.t_end, threshold=args.threshold,
                               early_stop=not args.no_early_stop)
    except ValueError as e:
        raise UsageError(str(e)) from None
    out = paths.check_writable(args.out, "--out")
    ckpt = os.path.join(os.path.dirname(os.path.abspath(out)), ".partial")
    frame = sweep.run_sweep(spec, checkpoint_dir=ckpt, dask_address=args.dask, out=str(out),
                            meta={"sweep": spec.config(), "config_hash": spec.config_hash()})
    table = sweep.probability_table(frame)
    print(f"{args.out}: {len(frame)} runs, {len(table)} points, "
          f"consensus in {frame.consensus.mean():.1%} of runs")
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
    from . import animate, paths
    if not args.out.lower().endswith(".gif"):
        raise UsageError(f"--out must name a .gif file, got {args.out!r}")
    out = paths.check_writable(args.out, "--out")
    try:
        written = animate.animate(args.log, str(out), run=args.run, every=args.every,
                                  fps=args.fps)
    except ValueError as e:
        raise UsageError(str(e).replace("run must", "--run must").replace(
            "fps must", "--fps must")) from None
    print(written)
    return 0


# --------------------------------------------------------------------------- verify

@command("verify")
def _register_verify(sub) -> None:
    p = sub.add_parser("verify", help="recompute a seeded sample of every recorded log and "
                                      "compare it with data/",
                       formatter_class=_DefaultsFormatter,
                       description="Recompute a seeded sample of every recorded log (whole "
                                   "logs where that is cheap) and compare it with data/: "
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
    p.set_defaults(func=run_verify)


def run_verify(args) -> int:
    from .experiments import EXPERIMENTS, verify
    unknown = [n for n in args.names if n not in EXPERIMENTS]
    if unknown:
        raise UsageError(f"unknown experiment {unknown[0]!r}; valid: {', '.join(EXPERIMENTS)}")
    rows = verify.verify(args.names or list(EXPERIMENTS), quick=args.quick,
                         sample=args.sample, seed=args.seed)
    print(verify.format_table(rows))
    return 0 if all(r.ok for r in rows) else 1
