"""The exceptions leafwind raises for bad input, and the warnings it gives.

Every public entry point validates its arguments and raises a subclass of
:class:`LeafwindError` whose message names the parameter, the value it got and what is
allowed, e.g. ``beta must be in (1, 3), got 3.4``. This module imports nothing.
"""

from __future__ import annotations

__all__ = [
    "ConfigError",
    "ExportError",
    "GeometryError",
    "GeometryWarning",
    "LeafwindError",
    "LeafwindWarning",
    "MotionError",
    "MotionWarning",
    "NoiseError",
    "RenderError",
    "ResourceError",
]


_UNSET = object()


def _show(value: object) -> str:
    """``value`` as a message shows it: floats by ``:g`` (a whole number keeps its
    ``.0``, so ``1.0`` where an integer is needed reads as a float), strings quoted,
    long text cut."""
    try:
        if isinstance(value, float):
            return repr(value) if value.is_integer() and abs(value) < 1e15 else f"{value:g}"
        text = repr(value) if isinstance(value, str | bytes) else str(value)
    except ValueError:  # an int past Python's str() digit limit
        bits = value.bit_length() if isinstance(value, int) else 0
        return f"an integer of {bits} bits" if bits else f"a {type(value).__name__}"
    return text if len(text) <= 80 else text[:77] + "..."


def _restore(cls: type, state: dict) -> LeafwindError:
    exc = cls.__new__(cls)
    exc.__dict__.update(state)
    Exception.__init__(exc, exc.describe())
    return exc


class LeafwindError(ValueError):
    """Base class of every error leafwind raises on purpose.

    Subclasses :class:`ValueError` so that code written against plain Python validation
    keeps working; the CLI turns any ``LeafwindError`` into one line on stderr and exit 1.

    An error about one parameter carries it as fields, set where the check is made:
    ``param`` (the API's name, or a scene key path such as ``motion.x.beta``), ``value``
    (what it got) and ``allowed`` (what it may be). The message is then built from the
    fields, ``beta must be in (1, 3), got 3.4``, and :meth:`describe` builds it again
    under another name (the CLI's flag or the TOML key the user wrote), so nobody parses
    or rewrites a message. Errors that are not about one parameter give ``message``.

    Parameters
    ----------
    message : str, optional
        The whole message; without it the message is built from the fields.
    param : str, optional
        The parameter's name.
    value : object, optional
        The value it got.
    allowed : str, optional
        What is allowed, as a phrase that follows "must be" (``"in (1, 3)"``, ``"≥ 1"``,
        ``"one of 'mpd', 'sra'"``).
    hint : str, optional
        Said after the rest, ``; did you mean 'sra'?``.
    """

    def __init__(
        self,
        message: str | None = None,
        *,
        param: str | None = None,
        value: object = _UNSET,
        allowed: str | None = None,
        hint: str | None = None,
    ) -> None:
        self.param = param
        self.hint = hint
        self.value = None if value is _UNSET else value
        self.has_value = value is not _UNSET
        self.allowed = allowed
        self.message = message
        super().__init__(self.describe())

    def __reduce__(self) -> tuple:
        # Keep the fields across pickling (process pools): the default would rebuild the
        # error from its message alone.
        return _restore, (type(self), dict(self.__dict__))

    def describe(self, name: str | None = None) -> str:
        """The message, calling the parameter ``name`` (default: ``param``)."""
        if self.message is not None:
            if self.param is None or name is None:
                return self.message
            return f"{name}: {self.message}"
        shown = name if name is not None else self.param
        parts = [shown or "value"]
        if self.allowed is not None:
            parts.append(f"must be {self.allowed}")
        if self.has_value:
            parts.append(("got " if self.allowed is None else ", got ")
                         + self.show_value(self.value))
        text = " ".join(parts).replace(" , got", ", got")
        return f"{text}; {self.hint}" if self.hint else text

    @staticmethod
    def show_value(value: object) -> str:
        """How the message shows ``value`` (floats by ``:g``, strings quoted)."""
        return _show(value)


class NoiseError(LeafwindError):
    """Invalid parameters for noise generation or analysis."""


class GeometryError(LeafwindError):
    """An invalid outline, mesh or texture (the message names point indices)."""


class MotionError(LeafwindError):
    """Invalid motion-model parameters."""


class ConfigError(LeafwindError):
    """An invalid scene file or setting: ``param`` is the key path (``motion.x.beta``).

    Its message always names the key: ``scene.toml: motion.x.beta must be < 3, got 3.4``,
    or ``scene.toml: leaf.outline: cannot read 'leaf.csv': ...`` for an error given as
    ``message``.

    Parameters
    ----------
    message, param, value, allowed
        As :class:`LeafwindError`.
    source : str, optional
        The scene file, shown first (left out for a scene built in Python).
    more : int
        How many other errors the file has (shown as ``(and 2 more)``).
    """

    def __init__(
        self,
        message: str | None = None,
        *,
        param: str | None = None,
        value: object = _UNSET,
        allowed: str | None = None,
        source: str | None = None,
        more: int = 0,
        hint: str | None = None,
    ) -> None:
        self.source = source or None
        self.more = more
        super().__init__(message, param=param, value=value, allowed=allowed, hint=hint)

    @staticmethod
    def show_value(value: object) -> str:
        """As TOML wrote it: a table is "a table", a list is ``[1, 2]``."""
        if isinstance(value, dict):
            return "a table"
        return _show(value)

    def describe(self, name: str | None = None) -> str:
        """The message, ``FILE: key ...``, calling the key ``name`` (default: ``param``)."""
        body = super().describe(name if name is not None else self.param)
        head = f"{self.source}: " if getattr(self, "source", None) else ""
        tail = f" (and {self.more} more)" if getattr(self, "more", 0) else ""
        return f"{head}{body}{tail}"


class RenderError(LeafwindError):
    """Rendering could not be set up or failed (e.g. no OpenGL 3.3+ context)."""


class ExportError(LeafwindError):
    """An export could not be produced."""


class ResourceError(LeafwindError):
    """A request would exceed a resource budget (memory), with how much it would need."""


class LeafwindWarning(UserWarning):
    """Base class of the warnings leafwind gives: the input is usable, but probably not
    what was meant. The CLI prints each as one ``leafwind: warning: ...`` line on stderr."""


class GeometryWarning(LeafwindWarning):
    """An outline that loads but looks wrong (e.g. far from its declared attachment)."""


class MotionWarning(LeafwindWarning):
    """Motion settings that work but probably not as meant (e.g. a clip that runs past
    the end of an anchored channel's path, into its mirror image)."""
