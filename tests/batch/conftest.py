"""One local Ray instance for the batch tests that use the ray executor: started once,
on the first test that asks for it, and shut down when this folder's tests are done (so
its processes do not idle beside the rest of the suite)."""

from __future__ import annotations

from pathlib import Path

import pytest

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "single-leaf.toml"


@pytest.fixture(scope="package")
def ray_local():
    import ray  # in the dev extra: a missing Ray fails these tests, it never skips them

    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False,
             configure_logging=False)
    try:
        yield ray
    finally:
        ray.shutdown()


def plan_text(*, outputs: str = '["clip.mp4", "poses.npz"]', sweep: str = "",
              extra: str = "") -> str:
    """A tiny plan on the single-leaf example: 64x36, two frames, draft."""
    return (f'scene = "{EXAMPLE}"\noutputs = {outputs}\nduration = 0.2\nfps = 10\n'
            f'size = "64x36"\nquality = "draft"\n{extra}\n[sweep]\n{sweep}\n')
