"""Hook parameters read by name: ``p.gamma``, not ``p[0]``.

A kernel's ``pair`` and a control's ``weight`` / ``apply`` receive their
parameters as one NamedTuple built from the numeric fields of the dataclass
(:func:`of`).  numba compiles a NamedTuple like a tuple (attribute access
resolves to a fixed index at compile time, so reading by name costs nothing),
and a hook that reads ``p.gamma`` gets gamma whatever the order of the fields:
reordering the fields of a control changes no number (``tests/test_params.py``).

The NamedTuple classes live in this module under names derived from their
fields (``P__gamma__q__leader``), so pickle, and with it numba's on-disk cache
index, finds them again in a new process (module ``__getattr__``).
"""
from __future__ import annotations

import collections
import dataclasses
import math
import numbers

_SEP = "__"
_CLASSES: dict = {}
_KINDS = {"int": int, "float": float, "bool": bool}


def _class(names: tuple):
    cls = _CLASSES.get(names)
    if cls is None:
        bad = [n for n in names if n.startswith("_") or _SEP in n or not n.isidentifier()]
        if bad:
            raise ValueError(f"hook parameter names must be identifiers without a leading '_' "
                             f"or '{_SEP}', got {bad}")
        cls = collections.namedtuple("P" + "".join(_SEP + n for n in names), names,
                                     module=__name__)
        _CLASSES[names] = cls
    return cls


def __getattr__(name):
    if name == "P" or name.startswith("P" + _SEP):
        return _class(tuple(name.split(_SEP)[1:]))
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def require_dataclass(cls, base: str) -> None:
    """``TypeError`` unless ``cls`` (a subclass of ``base``, "Control" or "Kernel") is a
    dataclass: its fields are the parameters its hooks read (:func:`of`), its key and
    its log record, so a plain class has none of them."""
    if not dataclasses.is_dataclass(cls):
        raise TypeError(f"{cls.__name__} derives from {base} but is not a dataclass: "
                        f"decorate it with @dataclass(frozen=True) and declare its "
                        f"parameters as fields")


def named(**values):
    """A parameter NamedTuple with these fields, in this order (``named(R2=4.0).R2``)."""
    if not values:
        return ()
    return _class(tuple(values))(**values)


def _declared(f):
    """The kind a field is annotated with (``int``, ``float``, ``bool``) or None."""
    ann = f.type
    if isinstance(ann, str):
        return _KINDS.get(ann.strip())
    return ann if ann in (int, float, bool) else None


def of(obj):
    """The numeric fields of the dataclass ``obj``, in declaration order, as a NamedTuple.

    Fields annotated ``int`` or ``bool`` are passed as integers, every other number as a
    float; fields holding other values (a ``form`` string, a callable) select hooks in
    Python and are not passed.  A field annotated ``int``, ``float`` or ``bool`` holding
    something else (``k="abc"``, ``k=2.5`` for an int) raises ``ValueError`` naming the
    field, before anything is compiled.
    """
    values = {}
    for f in dataclasses.fields(obj):
        value, kind = getattr(obj, f.name), _declared(f)
        where = f"{type(obj).__name__}.{f.name}"
        if kind is None:
            if isinstance(value, numbers.Real):
                values[f.name] = float(value)
            continue
        if not isinstance(value, numbers.Real) or (isinstance(value, bool) and kind is not bool):
            raise ValueError(f"{where} must be of type {kind.__name__}, got {value!r}")
        if kind is float:
            values[f.name] = float(value)
        elif not (math.isfinite(value) and float(value).is_integer()):
            raise ValueError(f"{where} must be a whole number ({kind.__name__}), got {value!r}")
        else:
            values[f.name] = kind(value)
    return named(**values)
