"""Peak memory of writing ``poses.npz``: streamed (``leafwind poses``) against in memory.

Each case runs in a fresh subprocess on a canopy of ``leaves`` leaves for ``duration``
seconds at 30 fps, and reports that process's peak resident set (``VmHWM``, Linux; not
``ru_maxrss``, which can keep the high-water mark of the large process that started it):

- ``streamed``: ``leafwind poses`` (:func:`leafwind.scene.poses_file.stream_poses`, a
  tile of leaves × frames at a time through raw ``.npy`` scratch files);
- ``in_memory``: :func:`~leafwind.scene.poses_file.poses_arrays` then
  :func:`~leafwind.scene.poses_file.write_poses` (every array held whole: what
  ``leafwind poses`` did before it streamed).

``x_in_memory`` is the streamed peak over the in-memory one; ``arrays_mb`` the size of the
file's arrays uncompressed (what the in-memory path holds). Both write the same arrays.
``python -m bench.bench_poses_memory [--leaves 2000 20000] [--duration 2]``.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

_CHILD = r"""
import sys, time
from pathlib import Path
mode, scene_file, out = sys.argv[1:4]
t0 = time.perf_counter()
if mode == "streamed":
    from leafwind.cli import main
    if main(["poses", scene_file, "-o", out]):
        raise SystemExit("leafwind poses failed")
else:
    from leafwind.scene import load_scene
    from leafwind.scene.poses_file import poses_arrays, write_poses
    write_poses(out, poses_arrays(load_scene(scene_file)))
s = time.perf_counter() - t0
hwm = next(int(x.split()[1]) for x in open("/proc/self/status") if x.startswith("VmHWM"))
print("RESULT", hwm * 1024, s)
"""


def _measure(mode: str, leaves: int, duration: float, folder: Path) -> tuple[int, float]:
    scene = folder / f"canopy{leaves}.toml"
    scene.write_text(f'duration = {duration}\nfps = 30\n[layout]\nkind = "canopy"\n'
                     f"count = {leaves}\n")
    out = folder / f"{mode}{leaves}.npz"
    done = subprocess.run([sys.executable, "-c", _CHILD, mode, str(scene), str(out)],
                          check=True, capture_output=True, text=True)
    line = next(x for x in done.stdout.splitlines() if x.startswith("RESULT"))
    _, rss, secs = line.split()
    out.unlink()
    return int(rss), float(secs)


def run(quick: bool = False, leaves: tuple[int, ...] = (2000, 20000),
        duration: float = 2.0) -> list[dict]:
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for n in leaves[:1] if quick else leaves:
            frames = round(duration * 30)
            peaks = {}
            for mode in ("in_memory", "streamed"):
                rss, secs = _measure(mode, n, duration, Path(tmp))
                peaks[mode] = rss
                rows.append({"bench": "poses_memory", "case": mode, "leaves": n,
                             "frames": frames, "arrays_mb": n * frames * 352 / 1e6,
                             "peak_mb": rss / 1e6, "s": secs,
                             "x_in_memory": rss / peaks["in_memory"]})
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(prog="python -m bench.bench_poses_memory")
    ap.add_argument("--leaves", type=int, nargs="+", default=[2000, 20000])
    ap.add_argument("--duration", type=float, default=2.0)
    args = ap.parse_args()
    t0 = time.perf_counter()
    for r in run(leaves=tuple(args.leaves), duration=args.duration):
        print(json.dumps(r))
    print(f"# {time.perf_counter() - t0:.0f} s", file=sys.stderr)


if __name__ == "__main__":
    main()
