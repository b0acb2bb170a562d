"""``warm.warm`` (run by ``make setup``) covers every built-in pair of hooks."""
from __future__ import annotations

from replication import controls as C, kernels as K
from replication.engine.compiled import hook
from replication.engine.warm import builtins


def test_warm_covers_every_builtin_control_and_kernel_form():
    pairs = builtins()
    classes = {cls for cls in vars(C).values() if isinstance(cls, type)
               and issubclass(cls, C.Control) and cls is not C.Control}
    classes |= {getattr(C, name) for name in C.ELSEWHERE}   # in their own modules
    assert classes <= {type(c) for _, c in pairs}
    kernel_forms = {hook(K.CuckerSmale(delta), "pair") for delta in (0.0, 0.3, 0.5, 1.0, 2.0)}
    assert kernel_forms == {hook(k, "pair") for k, _ in pairs}
    control_hooks = {(hook(c, "weight"), hook(c, "apply")) for _, c in pairs}
    # every compiled form of a built-in (Local's two forms, Weighted's two psi)
    for c in (C.Local(0.5, form="mean"), C.Local(0.5, form="symmetric"),
              C.Weighted(C.PsiEps(0.2)), C.Weighted(C.PsiRTheta(0.5, 2.0))):
        assert (hook(c, "weight"), hook(c, "apply")) in control_hooks
