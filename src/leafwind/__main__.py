"""``python -m leafwind``: the command line."""

from leafwind.cli import _console

_console()
