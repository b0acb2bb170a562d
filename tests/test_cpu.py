"""Issue 21.4: the same numbers on every x86-64 CPU, verified by the package.

numpy picks SIMD code for ``exp``, ``log``, ``power``, ``arctan2`` by the CPU
(``NPY_DISABLE_CPU_FEATURES`` takes paths away) and OpenBLAS picks its kernels
(``OPENBLAS_CORETYPE``); both changed logged numbers before the experiments used
``engine.portable`` and the fixed-order ``engine.lbfgs``.  A child process with the
lower paths recomputes the quick logs of the experiments that touch them, and they
must pass verify's rule against this process's logs (bytes for the simulations).
``NUMBA_CPU_NAME=generic`` is left out here: it recompiles every kernel (minutes).
"""
import os
import subprocess
import sys

import numpy as np
import pytest

from replication import cli, experiments
from replication.engine import optimal as O
from replication.experiments import verify

#: experiments whose numbers went through a CPU-dependent operation before issue 21.4
TOUCHED = ("leader_ensemble", "worstcase", "growth", "optimal")


def _lower_cpu() -> dict:
    """Environment of a child emulating a CPU without AVX2 / AVX-512 and an old BLAS."""
    from numpy._core._multiarray_umath import __cpu_features__ as have
    names = "X86_V3 X86_V4 AVX512_ICL" if "X86_V4" in have else "AVX2 FMA3 AVX512F AVX512_SKX"
    return {**os.environ, "NPY_DISABLE_CPU_FEATURES": names, "OPENBLAS_CORETYPE": "Prescott"}


_CHILD = """
import os, sys
from numpy._core._multiarray_umath import __cpu_features__ as have
off = os.environ["NPY_DISABLE_CPU_FEATURES"].split()
assert not any(have.get(name) for name in off), "emulation did not take"
from replication import experiments
for name in sys.argv[1:]:
    experiments.ensure(name, quick=True, progress=False)
"""


def test_quick_logs_on_an_emulated_lower_cpu_pass_verify(quick_data, tmp_path):
    env = {**_lower_cpu(), "REPLICATION_ROOT": str(tmp_path)}
    done = subprocess.run([sys.executable, "-c", _CHILD, *TOUCHED], env=env,
                          capture_output=True, text=True, timeout=3600)
    assert done.returncode == 0, done.stderr[-2000:]
    for name in TOUCHED:
        exp = experiments.EXPERIMENTS[name]
        here = exp.module.paths(exp.quick, quick_data / "data" / "quick")
        there = exp.module.paths(exp.quick, tmp_path / "data" / "quick")
        compare = verify.compare_solver_logs if exp.verify is verify.solver_check else \
            verify.compare_files
        for a, b in zip(here, there):
            check, result, detail = compare(a, b, verify.libm_reason(exp.quick))
            assert result in ("identical", "close"), (a.name, detail)
            if name != "optimal":  # simulations and portable arithmetic: the same bytes
                assert a.read_bytes() == b.read_bytes(), (a.name, detail)


def test_one_ulp_in_the_optimisers_start_does_not_change_verifys_verdict(quick_copy,
                                                                        monkeypatch, capsys):
    """A fake CPU difference: every array start of the solver moved by one ulp.  The
    recomputed optima differ from the recorded ones in their last bits (or more, where
    the solver stopped early), and verify must still pass them, by its stated rule."""
    root = quick_copy("cpu-ulp")
    monkeypatch.setenv("REPLICATION_ROOT", str(root))
    real = O.solve
    moved = []

    def solve(problem, x0, v0, start=None, **kw):
        if isinstance(start, np.ndarray):
            start = start + np.spacing(start)
            moved.append(1)
        return real(problem, x0, v0, start, **kw)

    monkeypatch.setattr(O, "solve", solve)
    code = cli.main(["verify", "--quick", "optimal"])
    out = capsys.readouterr().out
    assert moved and code == 0, out
    lines = [l for l in out.splitlines() if l.startswith("optimal: ")]
    assert len(lines) == 2 and all(" close " in l or " identical " in l for l in lines), out
    assert any(" close " in l for l in lines), out  # the perturbation did reach the logs


@pytest.mark.parametrize("ref, new, word", [
    ([np.nan, 1.0], [np.nan, 1.0 + 1e-6], "differ by 1e-06"),
    ([0.0, 0.0], [0.0, 1e-3], "differ by 1 (relative)"),
    ([np.nan, np.inf], [np.nan, 1.0], "NaN or infinite values in different places")])
def test_difference_messages_are_finite_and_say_what_differs(tmp_path, ref, new, word):
    """Issue 21.4: a NaN column read "numbers differ by inf (relative)"."""
    import pandas as pd
    result, detail = verify.compare_frames(pd.DataFrame({"a": ref}), pd.DataFrame({"a": new}))
    assert result == "MISMATCH" and word in detail, detail
