"""Number and table formatting shared by the declarations and the report.

Every number is printed with :data:`SIG` significant digits, so the same data
give the same text byte for byte.
"""
from __future__ import annotations

import math

import numpy as np

SIG = 4  # significant digits of every number in the report


def fmt(x, sig: int = SIG) -> str:
    """A number with ``sig`` significant digits; bools as yes/no; nan as n/a."""
    if isinstance(x, (bool, np.bool_)):
        return "yes" if x else "no"
    if isinstance(x, (int, np.integer)):
        return str(int(x))
    if isinstance(x, str):
        return x
    x = float(x)
    if math.isnan(x):
        return "n/a"
    if math.isinf(x):
        return "inf" if x > 0 else "-inf"
    if x == 0:
        return "0"
    return f"{x:.{sig}g}"


def pct(x) -> str:
    x = float(x)
    return "n/a" if math.isnan(x) else f"{100 * x:.2f} %"


def table(header, rows) -> str:
    out = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    out += ["| " + " | ".join(str(c).replace("|", "\\|") for c in r) + " |" for r in rows]
    return "\n".join(out)


def join(pairs, unit: str = "") -> str:
    """``value (panel), ...`` of a :meth:`checks.Measured.series`."""
    return ", ".join(f"{fmt(v)}{unit} ({t})" for t, v in pairs)
