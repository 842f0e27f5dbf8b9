"""Small text helpers for the lines the CLI prints."""

from __future__ import annotations

__all__ = ["plural"]


def plural(n: int, word: str, many: str | None = None) -> str:
    """``"1 frame"``, ``"2 frames"``; ``many`` for irregular plurals
    (``plural(n, "leaf", "leaves")``, ``plural(n, "series", "series")``)."""
    return f"{n} {word}" if n == 1 else f"{n} {many if many is not None else word + 's'}"
