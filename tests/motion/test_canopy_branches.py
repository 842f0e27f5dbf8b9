"""canopy(branches=...): a fixed number of main branches; unset, the automatic rule as before."""

from __future__ import annotations

import math

import numpy as np
import pytest

from leafwind.errors import MotionError
from leafwind.motion import build_rig
from leafwind.motion.layouts import canopy

FIELDS = ("parent", "branch_rest", "branch_length", "branch_thickness", "leaf_branch",
          "leaf_rest", "leaf_scale")


def _auto(n_leaves: int, pairs: int = 3) -> int:
    n_twigs = -(-n_leaves // (2 * pairs))
    return int(np.clip(round(math.sqrt(n_twigs)), 1, 48))


@pytest.mark.parametrize("n, kw", [(1, {}), (1000, {}), (10_000, {"pairs": 2, "rng": 3}),
                                   (100_000, {"variation": 0.7})])
def test_default_is_the_automatic_rule_bit_for_bit(n, kw):
    a = canopy(n, **kw)
    b = canopy(n, branches=_auto(n, kw.get("pairs", 3)), **kw)
    for f in FIELDS:
        x, y = getattr(a, f), getattr(b, f)
        assert x.dtype == y.dtype and np.array_equal(x, y), f
    # The rule itself: 1k leaves -> 13 main branches, 10k -> 41, 100k -> the cap of 48.
    assert [_auto(k) for k in (1_000, 10_000, 100_000)] == [13, 41, 48]


@pytest.mark.parametrize("n, branches", [(1_000, 48), (100_000, 48), (60, 1), (12, 5),
                                         (500, 300)])
def test_shape_is_trunk_main_branches_and_twigs(n, branches):
    lay = canopy(n, branches=branches, rng=2)
    n_twigs = -(-n // 6)
    assert lay.parent.shape == (1 + branches + n_twigs,)
    assert lay.branch_rest.shape == (1 + branches + n_twigs, 4, 4)
    assert lay.n_leaves == n
    # Trunk, then the main branches on it, then twigs on the main branches, round-robin.
    assert lay.parent[0] == -1 and np.all(lay.parent[1:1 + branches] == 0)
    owners = lay.parent[1 + branches:]
    assert np.array_equal(owners, 1 + np.arange(n_twigs) % branches)
    assert np.all(lay.leaf_branch >= 1 + branches)
    # A rig builds on it (with more main branches than twigs, some stay bare).
    rig = build_rig(lay, rng=2)
    assert len(rig.branches) == 1 + branches + n_twigs and len(rig.leaves) == n


@pytest.mark.parametrize("bad", [0, -3, 1001, 2.0, "48", True])
def test_bad_branches_name_the_parameter(bad):
    with pytest.raises(MotionError, match=r"^branches must be"):
        canopy(100, branches=bad)
