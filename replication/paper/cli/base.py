"""What every command shares: one-line usage errors, the parser class, the registry."""
from __future__ import annotations

import argparse
from typing import Callable, Dict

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


class _DefaultsFormatter(argparse.HelpFormatter):
    """Help with ``(default: ...)`` after every option that has a real default."""

    def _get_help_string(self, action):
        text = action.help or ""
        if not any(action.default is a for a in (None, False, argparse.SUPPRESS)) \
                and action.option_strings and "default" not in text:
            text += " (default: %(default)s)"
        return text
