"""Automatic framing: every corner of the scene's box in view, and the view filled."""

from __future__ import annotations

import numpy as np
import pytest

from leafwind.render.camera import frame_bounds, mat_look_at


@pytest.mark.parametrize("box", [
    [[-0.1, 0.0, -0.02], [0.1, 0.05, 0.02]],      # a thin twig
    [[-2.0, 0.0, -2.0], [2.0, 4.0, 2.0]],         # a canopy
    [[0.3, 1.0, -0.5], [0.4, 1.01, 0.5]],          # a flat sheet off the origin
])
@pytest.mark.parametrize("aspect", [16 / 9, 1.0, 0.5])
def test_frame_bounds_sees_every_corner_and_fills_the_frame(box, aspect) -> None:
    b = np.array(box, dtype=float)
    cam = frame_bounds(b, aspect=aspect, margin=1.0)
    view = mat_look_at(cam.eye, cam.target)
    proj = cam.projection(aspect)
    corners = np.array([[b[i, 0], b[j, 1], b[k, 2], 1.0]
                        for i in (0, 1) for j in (0, 1) for k in (0, 1)])
    clip = (proj @ view @ corners.T).T
    ndc = clip[:, :3] / clip[:, 3:4]
    assert np.all(clip[:, 3] > 0)  # in front of the camera
    assert np.all(np.abs(ndc[:, :2]) <= 1 + 1e-9)  # inside the frame
    assert np.max(np.abs(ndc[:, :2])) > 1 - 1e-6  # and touching its edge: no slack
    assert np.all((ndc[:, 2] > -1) & (ndc[:, 2] < 1))  # between near and far
