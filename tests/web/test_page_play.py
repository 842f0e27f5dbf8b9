"""The exported page in headless Chromium: where its leaves are, an hour of play, and
its controls.

- silhouette: ``setSilhouette(true)``, ``setTime(2)``; the canvas against
  :meth:`leafwind.render.Renderer.silhouette` of the same scene, camera and time at the
  same pixel size: IoU >= 0.9 (issue 14's must-show). The masks and their difference are
  written to ``silhouette-*.png`` in the test's folder.
- an hour: a looping scene's matrices at t and t + k·loop agree (float32), finite and
  still the CPU poses at 3600 s; the lit frame at 3600 s shows the leaves.
- controls: ``setWind`` changes the motion and a preset set back restores it;
  ``play``/``pause``/``time``/``setTime``.
"""

from __future__ import annotations

import time

import numpy as np
import pytest
from _webpage import (
    canvas_mask,
    check_parity,
    export,
    iou,
    load,
    page_matrices,
    parity_error,
    reference,
    size_of,
    web_export_missing,
    write_masks,
)

from leafwind.render import Renderer

pytestmark = pytest.mark.skipif(web_export_missing() is not None,
                                reason=str(web_export_missing()))

SIZE = (320, 180)
SIL = (640, 360)  # the silhouette's: half the scene's 1280 x 720, leaves 10-20 px long
LOOP = '[layout]\nkind = "twig"\n\n[wind]\npreset = "strong-breeze"\n'
LOOP_TOML = "seed = 5\nduration = 10.0\nloop = true\n" + LOOP


@pytest.fixture(scope="module")
def pages(tmp_path_factory):
    folder = tmp_path_factory.mktemp("pages")
    (folder / "loop.toml").write_text(LOOP_TOML)
    out = {}
    for name in ("default", str(folder / "loop.toml")):
        scene = load(name, folder)
        key = "loop" if name.endswith(".toml") else name
        out[key] = (scene, export(scene, folder / f"{key}.html"))
    return out


def _open(browser, page, size=SIZE):
    browser.open(page, size=size)
    browser.evaluate("leafwind.ready")
    assert browser.console_errors == []
    return browser.evaluate("leafwind.info")


def test_silhouette_matches_leafwinds_render(browser, pages, gl, tmp_path):
    scene, page = pages["default"]
    _open(browser, page, SIL)
    got, impure = canvas_mask(browser, "leafwind.setSilhouette(true); leafwind.setTime(2)")
    assert got.shape == SIL[::-1]
    assert impure < 0.005, f"{impure:.2%} of the silhouette's pixels are not pure black/white"
    # The full level of detail everywhere: the shape of the leaves, not a LOD policy.
    r = Renderer(scene, size=SIL, ctx=gl, samples=0, shadows=False, shadow_size=256,
                 lod_pixels=0.0, mid_pixels=0.0)
    try:
        want = r.silhouette(2.0)
    finally:
        r.release()
    write_masks(tmp_path / "silhouette-page-native-diff.png", got, want)
    assert 0.005 < want.mean() < 0.5
    score = iou(got, want)
    assert score >= 0.9, f"silhouette IoU {score:.3f} < 0.9 (see {tmp_path})"
    # Off again: the lit frame has colours, not two.
    lit = browser.canvas_after("leafwind.setSilhouette(false); leafwind.setTime(2)")
    assert len(np.unique(lit[..., :3].reshape(-1, 3), axis=0)) > 50


def test_an_hour_of_play_has_no_drift_or_seam(browser, pages):
    scene, page = pages["loop"]
    info = _open(browser, page)
    loop = info["loop"]
    assert loop == pytest.approx(scene.config.duration)
    size = size_of(scene)
    for t in (0.7,):
        first = page_matrices(browser, scene, t)
        for k in (1, 359):
            later = page_matrices(browser, scene, t + k * loop)
            for key in first:
                # float32 time at an hour: a step of 2.4e-4 s, motion of a few m/s.
                err = parity_error(later[key], first[key], size)
                assert err < 1e-3, (key, t, k, err)
    end = page_matrices(browser, scene, 3600.0)
    assert all(np.isfinite(m).all() for m in end.values())
    check_parity(browser, scene, times=(3600.0,), tol=1e-3)
    # The frame at an hour shows the leaves: lit pixels where the silhouette is white
    # differ from the same pixels of a frame with the leaves elsewhere.
    mask, _ = canvas_mask(browser, "leafwind.setSilhouette(true); leafwind.setTime(3600)")
    lit = browser.canvas_after("leafwind.setSilhouette(false); leafwind.setTime(3600)")
    rgb = lit[..., :3].astype(int)
    assert mask.sum() > 50
    assert rgb[mask].mean(0).tolist() != pytest.approx(rgb[~mask].mean(0).tolist(), abs=10)
    assert len(np.unique(rgb.reshape(-1, 3), axis=0)) > 50


def _same(a: dict, b: dict, size: float) -> float:
    return max(parity_error(a[k], b[k], size) for k in a)


def _until(browser, scene, ref: np.ndarray, tol: float, *, equal: bool,
           deadline: float = 60.0) -> None:
    """Play (a wind change fades in over the frames played), and poll until
    ``laminaMatrices(2)`` is within ``tol`` of ``ref`` (``equal``) or off it by more:
    each round plays half a second of scene time, then reads the matrices."""
    end = time.monotonic() + deadline
    while True:
        t0 = browser.evaluate("leafwind.play(), leafwind.time()")
        browser.wait_for(f"leafwind.time() > {t0} + 0.5", timeout=30)
        err = np.abs(page_matrices(browser, scene, 2.0)["lamina"] - ref).max()
        if (err < tol) == equal:
            return
        if time.monotonic() > end:
            raise AssertionError(f"laminaMatrices(2) still {'off' if equal else 'at'} the "
                                 f"poses after {deadline:g} s (error {err:.3g}, tol {tol:g})")


@pytest.mark.slow  # the fades play in real time: 10-20 s here
def test_controls_change_the_wind_live_and_time_behaves(browser, pages):
    scene, page = pages["default"]
    _open(browser, page)
    size = size_of(scene)
    tol = 1e-4 * size
    ref = reference(scene, 2.0)
    before = page_matrices(browser, scene, 2.0)
    assert _same(before, {k: ref[k] for k in before}, size) < 1e-4
    preset = scene.config.wind.preset
    # The page's menu (a <select> of preset names): the strongest other than the scene's.
    offered = browser.evaluate("[...document.querySelectorAll('select option')]"
                               ".map((o) => o.value)")
    assert preset in offered, offered
    other = [p for p in offered if p != preset][-1]
    browser.evaluate(f"leafwind.setWind({{preset: {other!r}}})")
    assert browser.evaluate(f"[...document.querySelectorAll('select')].some("
                            f"(s) => s.value === {other!r})")
    _until(browser, scene, ref["lamina"], 100 * tol, equal=False)
    # Choosing the scene's preset again (from another) gives its speed back, too.
    browser.evaluate(f"leafwind.setWind({{preset: {other!r}}}); "
                     f"leafwind.setWind({{preset: {preset!r}}})")
    _until(browser, scene, ref["lamina"], tol, equal=True)
    assert _same(page_matrices(browser, scene, 2.0), before, size) < 1e-4
    # The speed, too; and the page's controls show it (a field or a label with the value).
    browser.evaluate("leafwind.setWind({speed: 7.5})")
    _until(browser, scene, ref["lamina"], 100 * tol, equal=False)
    assert browser.evaluate(
        "[...document.querySelectorAll('input, select, output')].some("
        "(e) => Math.abs(Number(e.value) - 7.5) < 1e-6) || "
        "document.body.innerText.includes('7.5')")
    # Choosing the scene's preset again (from another) gives its speed back, too.
    browser.evaluate(f"leafwind.setWind({{preset: {other!r}}}); "
                     f"leafwind.setWind({{preset: {preset!r}}})")
    _until(browser, scene, ref["lamina"], tol, equal=True)
    # Time: setTime pauses there; paused time stays over animation frames; play advances.
    frames = ("new Promise((ok) => requestAnimationFrame(() => requestAnimationFrame("
              "() => requestAnimationFrame(() => ok(leafwind.time())))))")
    browser.evaluate("leafwind.setTime(1.25)")
    assert browser.evaluate("leafwind.time()") == pytest.approx(1.25)
    assert browser.evaluate(frames) == pytest.approx(1.25)
    browser.evaluate("leafwind.play()")
    assert browser.wait_for("leafwind.time() > 1.3 && leafwind.time()", timeout=20) > 1.3
    browser.evaluate("leafwind.pause()")
    t1 = browser.evaluate("leafwind.time()")
    assert browser.evaluate(frames) == pytest.approx(t1)
    assert browser.console_errors == []
