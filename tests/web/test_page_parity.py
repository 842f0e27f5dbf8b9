"""The exported page in headless Chromium: its GPU matrices are ``leafwind poses``.

Issue 14's must-show: for the default scene, a twig and a 200-leaf tree, the lamina,
petiole and branch matrices the page computes, read back from the GPU, within 1e-4 of
the CPU poses relative to the scene's size, at 0, 1/3, 2 and 7.77 s; the page's
``info``; no console error on load; the folder export (``leafwind export --format web``,
under ``-m slow``) served statically gives the same matrices.
"""

from __future__ import annotations

import numpy as np
import pytest
from _webpage import (
    SCENES,
    TIMES,
    check_parity,
    export,
    export_cli,
    load,
    reference,
    scene_file,
    serve,
    web_cli_missing,
    web_export_missing,
)

pytestmark = pytest.mark.skipif(web_export_missing() is not None,
                                reason=str(web_export_missing()))

SIZE = (320, 180)  # the scenes' 16:9 at a quarter of 1280 x 720


@pytest.fixture(scope="module")
def pages(tmp_path_factory):
    """Each scene exported once: (scene, page path)."""
    folder = tmp_path_factory.mktemp("pages")
    out = {}
    for name in SCENES:
        scene = load(name, folder)
        out[name] = (scene, export(scene, folder / f"{name}.html"))
    return out


def _open(browser, page, size=SIZE):
    browser.open(page, size=size)
    browser.evaluate("leafwind.ready")
    return browser.evaluate("leafwind.info")


@pytest.mark.parametrize("name", list(SCENES))
def test_page_matrices_are_the_poses(browser, pages, name):
    scene, page = pages[name]
    info = _open(browser, page)
    assert browser.console_errors == []
    assert info["leaves"] == scene.n_leaves
    assert info["branches"] == len(scene.rig.branches)
    assert info["three"] == "187"
    assert info["duration"] == pytest.approx(scene.config.duration)
    assert info["fps"] == pytest.approx(scene.config.fps)
    assert info["loop"] is None
    assert list(info["size"]) == [scene.config.output.width, scene.config.output.height]
    assert info["maxTextureSize"] >= 4096
    worst = check_parity(browser, scene, TIMES)
    # The motion is there: the leaves move between the times compared, by more than the
    # tolerance (a page frozen at t = 0 fails above).
    a, b = reference(scene, 0.0)["lamina"], reference(scene, 2.0)["lamina"]
    assert np.abs(a - b)[:, :3, :3].max() > 100 * max(*worst.values(), 1e-4)


def test_page_file_is_self_contained(pages):
    """One file: no script, style or image from elsewhere, nothing from the network."""
    text = pages["default"][1].read_text("utf-8")
    for bad in ('src="http', "src='http", 'href="http', 'import("http', 'from "http',
                ' src="./', ' src="/'):
        assert bad not in text, bad
    assert "REVISION" in text  # three.js inlined


@pytest.mark.slow
@pytest.mark.skipif(web_cli_missing() is not None, reason=str(web_cli_missing()))
def test_folder_export_served_gives_the_same_matrices(browser, tmp_path):
    scene = load("twig", tmp_path)
    out = export_cli(scene_file("twig", tmp_path), tmp_path / "twig-web", "--format", "web")
    names = {p.name for p in out.iterdir()}
    assert {"index.html", "leafwind-wind.js"} <= names, names
    with serve(out) as url:
        _open(browser, url + "index.html")
        assert browser.console_errors == []
        check_parity(browser, scene, times=(2.0, 7.77))
    html = export_cli(scene_file("twig", tmp_path), tmp_path / "twig.html")
    _open(browser, html)
    check_parity(browser, scene, times=(2.0,))
