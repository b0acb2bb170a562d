"""The ``sweep`` command: a consensus-probability map of any control and kernel,
built-in or ``MODULE:CLASS`` with typed ``--param`` / ``--kernel-param``."""
from __future__ import annotations

import argparse

from ...engine.params import require_dataclass
from .base import UsageError, _DefaultsFormatter, _nonneg_int, command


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
#: built-in controls given by their class, whose fields are given with --param
CONTROL_CLASSES = {"sdre": "replication.engine.sdre:SDRE",
                   "learned": "replication.paper.experiments.learned:Learned"}
CONTROL_CHOICES = tuple(CONTROL_OPTIONS) + tuple(CONTROL_CLASSES)
#: the options of the built-in controls, with their help
CONTROL_FIELDS = {"gamma": "feedback gain (1/time), >= 0",
                  "R": "local radius (length), >= 0",
                  "q": "leader weight in (0, 1]",
                  "alpha": "perturbed control: consensus gain alpha (1/time)",
                  "beta": "perturbed control: perturbation gain beta (1/time)",
                  "eps": "perturbed control: weight exponent eps of (1 + r^2)^-eps"}


def _used_by(option):
    return ", ".join(c for c in CONTROL_OPTIONS if option in CONTROL_OPTIONS[c])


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
                   help="a field of a MODULE:CLASS control, e.g. --param k=3, or of "
                        f"{', '.join(CONTROL_CLASSES)} (sdre, state-dependent Riccati feedback: "
                        "--param nu=0.25 the control price, default 0.25; --param R=1 the "
                        "sensing radius, default none: centralised; learned, the feedback "
                        "fitted to SDRE in data/learned.mcap: --param R=1 one of its radii "
                        "0.5, 1, 2, --param gain=1, --param normalise=best, flock or ball) "
                        "(repeatable)")
    for opt, unit in CONTROL_FIELDS.items():
        defaults = sorted({str(CONTROL_OPTIONS[c][opt]) for c in CONTROL_OPTIONS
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
    p.set_defaults(func=run_sweep_command, resumes=True)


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
    kind = f"{base.__module__.replace('.engine', '')}.{base.__name__}"
    if not (isinstance(cls, type) and issubclass(cls, base)):
        raise UsageError(f"{option} {text} is not a {kind} class")
    try:
        require_dataclass(cls, kind)
    except TypeError as e:
        raise UsageError(f"{option} {text}: {e}") from None
    fields = {f.name: f for f in dataclasses.fields(cls)}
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
    from ...engine import controls
    text = CONTROL_CLASSES.get(a.control, a.control)
    return _user_class("--control", text, controls.Control, a.param, "--param")


def _kernel_from_args(a):
    """``--kernel``: the Cucker-Smale kernel of ``--delta``, or MODULE:CLASS."""
    from ...engine import kernels
    if a.kernel == "cucker-smale":
        if a.kernel_param:
            raise UsageError("--kernel-param applies only to a MODULE:CLASS kernel; the "
                             "Cucker-Smale kernel takes --delta")
        return kernels.CuckerSmale(1.0 if a.delta is None else a.delta)
    if ":" not in a.kernel:
        raise UsageError(f"--kernel must be cucker-smale or MODULE:CLASS, got {a.kernel!r}")
    if a.delta is not None:
        raise UsageError(f"--delta applies to the Cucker-Smale kernel; give the fields of "
                         f"{a.kernel} as --kernel-param NAME=VALUE")
    return _user_class("--kernel", a.kernel, kernels.Kernel, a.kernel_param, "--kernel-param")


def _control_from_args(a):
    from ...engine import controls
    given = [o for o in CONTROL_FIELDS if getattr(a, o) is not None]
    if ":" in a.control or a.control in CONTROL_CLASSES:
        if given:
            raise UsageError(f"--{given[0]} does not apply to --control {a.control}; give "
                             f"its fields as --param NAME=VALUE")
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
    return {"none": lambda: controls.Uncontrolled(), "total": lambda: controls.Total(k["gamma"]),
            "leader": lambda: controls.Leader(k["q"], k["gamma"]),
            "perturbed": lambda: controls.Perturbed(k["alpha"], k["beta"], k["eps"]),
            "local": lambda: controls.Local(k["R"], k["gamma"], "mean"),
            "local-symmetric": lambda: controls.Local(k["R"], k["gamma"], "symmetric"),
            "farthest": lambda: controls.Farthest(k["gamma"])}[a.control]()


def run_sweep_command(args) -> int:
    import os
    from .. import paths
    from ...engine import sweep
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
