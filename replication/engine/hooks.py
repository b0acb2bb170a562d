"""Reading a kernel's or control's compiled hooks (``pair``, ``weight``, ``apply``).

Its own module so the kernel and control classes ask for their hooks without
importing the compiler (``compiled.py`` imports them, through the template).
"""


def hook(obj, name):
    """The compiled function ``name`` declared by a kernel or control class (or None).

    Looked up on the class, so a plain function, a ``staticmethod`` or a
    ``property`` returning the function (hooks that depend on parameters, as
    ``CuckerSmale.pair`` on delta) all work.
    """
    for cls in type(obj).__mro__:
        if name in cls.__dict__:
            raw = cls.__dict__[name]
            if isinstance(raw, property):
                raw = raw.fget(obj)
            if isinstance(raw, staticmethod):
                raw = raw.__func__
            return raw
    return None
