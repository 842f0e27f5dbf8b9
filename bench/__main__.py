"""``python -m bench [--quick] [--only NAME]``: run the benchmarks, print a table, write JSON.

Every figure is a ratio measured in the same run against a floor or a peer (numpy's
RNG, a copy of the output array, a static scene), because the machines are shared.
"""

from __future__ import annotations

import argparse
import importlib
import json
import platform
import time
from pathlib import Path

from rich.console import Console
from rich.table import Table

SUITES = ["bench_noise", "bench_poses", "bench_render", "bench_field", "bench_export",
          "bench_usd", "bench_viewer", "bench_batch", "bench_web"]


def main() -> None:
    ap = argparse.ArgumentParser(prog="python -m bench")
    ap.add_argument("--quick", action="store_true", help="fewer repeats and sizes")
    ap.add_argument("--only", action="append", help="run only these suites (bench_noise, ...)")
    ap.add_argument("--json", default="bench/results/latest.json", help="where to write JSON")
    args = ap.parse_args()
    console = Console()
    results: dict[str, list[dict]] = {}
    for name in args.only or SUITES:
        try:
            mod = importlib.import_module(f"bench.{name}")
        except ModuleNotFoundError as exc:
            if exc.name == f"bench.{name}":
                continue  # that suite is not written yet
            raise
        console.print(f"[bold]{name}[/bold] …")
        t0 = time.perf_counter()
        rows = mod.run(quick=args.quick)
        results[name] = rows
        table = Table(title=f"{name} ({time.perf_counter() - t0:.0f} s)")
        keys: list[str] = []
        for r in rows:  # suites mix row kinds: show the union of their columns, in order
            keys += [k for k in r if k not in keys]
        for k in keys:
            table.add_column(k, justify="right")
        for r in rows:
            table.add_row(*[_fmt(r.get(k)) for k in keys])
        console.print(table)
    out = Path(args.json)
    out.parent.mkdir(parents=True, exist_ok=True)
    meta = {"python": platform.python_version(), "machine": platform.machine(),
            "processor": platform.processor(), "time": time.strftime("%Y-%m-%d %H:%M:%S")}
    out.write_text(json.dumps({"meta": meta, "results": results}, indent=1))
    console.print(f"wrote {out}")


def _fmt(v: object) -> str:
    if isinstance(v, float):
        return f"{v:.3g}" if abs(v) < 1000 else f"{v:.0f}"
    return "" if v is None else str(v)


if __name__ == "__main__":
    main()
