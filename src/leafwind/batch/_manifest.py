"""``OUTDIR/manifest.jsonl``: one JSON object per job, rewritten whole after each job.

Each rewrite goes to a temporary file renamed over the old one (signals held back for
the rename), so the manifest on disk is always a whole file: Ctrl-C, a crash or a full
disk leaves the last good one.
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from leafwind.errors import ConfigError

__all__ = ["MANIFEST", "STATUSES", "Manifest", "read_manifest"]

MANIFEST = "manifest.jsonl"
#: A job's status: ``pending`` (not run yet, or interrupted), ``done``, ``failed``.
STATUSES = ("pending", "done", "failed")


@dataclass
class Manifest:
    """The records of a batch's jobs, by id, in plan order (docs/cluster.md lists the
    fields). ``path`` is the file; :meth:`write` rewrites it atomically."""

    path: Path
    entries: dict[str, dict[str, Any]] = field(default_factory=dict)

    def __iter__(self) -> Iterator[dict[str, Any]]:
        return iter(self.entries.values())

    def __len__(self) -> int:
        return len(self.entries)

    def __getitem__(self, job_id: str) -> dict[str, Any]:
        return self.entries[job_id]

    def __contains__(self, job_id: object) -> bool:
        return job_id in self.entries

    def counts(self) -> dict[str, int]:
        """How many jobs have each status."""
        out = dict.fromkeys(STATUSES, 0)
        for e in self.entries.values():
            out[e.get("status", "pending")] = out.get(e.get("status", "pending"), 0) + 1
        return out

    def text(self) -> str:
        return "".join(json.dumps(e, sort_keys=False, ensure_ascii=False) + "\n"
                       for e in self.entries.values())

    def write(self) -> None:
        """Rewrite the file whole (temporary file + rename)."""
        from leafwind import _signals
        from leafwind._io import write_bytes_atomic

        data = self.text().encode("utf-8")
        with _signals.deferred():
            write_bytes_atomic(self.path, data)


def read_manifest(path: str | os.PathLike[str]) -> Manifest:
    """Read a batch's manifest (``OUTDIR/manifest.jsonl``, or ``OUTDIR`` itself).

    A missing file is an empty manifest; a line that is not a JSON object with an
    ``id`` raises :class:`~leafwind.errors.ConfigError` naming its line.
    """
    p = Path(path)
    if p.is_dir():
        p = p / MANIFEST
    m = Manifest(p)
    if not p.exists():
        return m
    for n, line in enumerate(p.read_text("utf-8").splitlines(), 1):
        if not line.strip():
            continue
        try:
            e = json.loads(line)
        except json.JSONDecodeError as exc:
            raise ConfigError(f"line {n}: not JSON ({exc.msg})", source=str(p)) from None
        if not isinstance(e, dict) or not isinstance(e.get("id"), str):
            raise ConfigError(f"line {n}: not a job record (an object with an id)",
                              source=str(p))
        m.entries[e["id"]] = e
    return m
