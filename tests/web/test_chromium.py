"""The DevTools-pipe driver (leafwind._chromium) on a small page of its own, and the
harness's matrix check on a stub page that returns the CPU poses (and on wrong ones)."""

from __future__ import annotations

import json
import os

import numpy as np
import pytest
from _webpage import canvas_mask, check_parity, iou, load, reference, write_masks

from leafwind._chromium import Chromium, ChromiumError, PageError

PAGE = """<!doctype html><html><body style="margin:0">
<canvas id="c" width="{w}" height="{h}"></canvas><script>
const gl = document.getElementById("c").getContext("webgl2");
window.draw = (r, g, b) => {{ gl.clearColor(r, g, b, 1); gl.clear(gl.COLOR_BUFFER_BIT); }};
window.draw(1, 0, 0);
window.facts = {{ webgl2: gl !== null, cbf: gl.getExtension("EXT_color_buffer_float") !== null,
                  size: [innerWidth, innerHeight] }};
console.error("a console error", 7);
window.later = new Promise((ok) => setTimeout(() => ok(41 + 1), 30));
</script></body></html>"""


def test_driver_opens_evaluates_reads_back_and_closes(browser, tmp_path):
    page = tmp_path / "p.html"
    page.write_text(PAGE.format(w=40, h=30))
    assert browser.open(page, size=(200, 120)) > 0
    facts = browser.evaluate("window.facts")
    assert facts == {"webgl2": True, "cbf": True, "size": [200, 120]}  # SwiftShader WebGL2
    assert browser.evaluate("window.later") == 42                     # promises awaited
    assert browser.console_errors == ["a console error 7"]
    x = np.array([1.5, -2.25, 3e-8, np.pi], np.float32)
    got = browser.float32(f"new Float32Array({json.dumps(x.tolist())})")
    assert got.dtype == np.float32 and np.array_equal(got, x)         # exact bytes
    big = browser.float32("new Float32Array(200000).map((_, i) => i)")
    assert big.shape == (200000,) and big[-1] == 199999
    rgba = browser.canvas_after("draw(0, 1, 0)")  # read in the task that drew it
    assert rgba.shape == (30, 40, 4) and (rgba.reshape(-1, 4) == (0, 255, 0, 255)).all()
    assert browser.screenshot()[:8] == b"\x89PNG\r\n\x1a\n"
    with pytest.raises(PageError, match="nope"):
        browser.evaluate("(async () => { throw new Error('nope'); })()")
    with pytest.raises(ChromiumError, match="not true within"):
        browser.wait_for("window.never", timeout=0.3)
    assert browser.wait_for("window.facts.webgl2") is True
    with pytest.raises(ChromiumError, match="no reply within"):
        browser.evaluate("new Promise(() => {})", timeout=0.3)
    assert browser.evaluate("1 + 1") == 2  # still usable after a timeout


def test_browser_is_killed_on_close_and_errors_are_clear(tmp_path):
    b = Chromium(timeout=30)
    pid = b.pid
    b.close()
    b.close()  # idempotent
    with pytest.raises(ProcessLookupError):
        os.kill(pid, 0)
    with pytest.raises(ChromiumError, match="could not start"):
        Chromium(browser=str(tmp_path / "no-such-browser"), timeout=5)


def _stub(scene, times, *, transpose=False, swap=False) -> str:
    """A page whose hooks return the CPU poses (column-major) at ``times``."""
    out = []
    for t in times:
        ref = reference(scene, t)
        arrs = {}
        for key in ("lamina", "petiole", "branch"):
            m = ref[key].copy()
            if swap and key == "lamina" and len(m) > 1:
                m[[0, 1]] = m[[1, 0]]
            cols = m if transpose else m.transpose(0, 2, 1)
            arrs[key] = cols.astype(np.float32).reshape(-1).tolist()
        out.append({"t": float(t), **arrs})
    return f"""<!doctype html><script>
const M = {json.dumps(out)};
const get = (k) => (t) => new Float32Array(M.find((e) => e.t === t)[k]);
window.leafwind = {{ ready: Promise.resolve(), laminaMatrices: get("lamina"),
  petioleMatrices: get("petiole"), branchMatrices: get("branch") }};
</script>"""


def test_parity_check_passes_the_poses_and_catches_a_wrong_page(browser, tmp_path):
    """The harness itself: a page giving ``leafwind poses`` passes; one giving the
    matrices row-major, or two leaves swapped, fails."""
    scene = load("twig", tmp_path)
    times = (0.0, 2.0)
    for name, kw, ok in (("good", {}, True), ("rows", {"transpose": True}, False),
                         ("swap", {"swap": True}, False)):
        page = tmp_path / f"{name}.html"
        page.write_text(_stub(scene, times, **kw))
        browser.open(page, size=(64, 64))
        browser.evaluate("leafwind.ready")
        if ok:
            worst = check_parity(browser, scene, times)
            assert max(worst.values()) < 1e-6  # float32 rounding only
        else:
            with pytest.raises(AssertionError, match="laminaMatrices"):
                check_parity(browser, scene, times)


def test_canvas_mask_reads_a_drawn_mask_right_way_up(browser, tmp_path):
    """The silhouette check's readback: a WebGL2 canvas showing a known mask (row 0 at
    the top: a corner marked) comes back as that mask, pure black and white."""
    h, w = 36, 64
    mask = np.zeros((h, w), bool)
    mask[2:10, 3:20] = True   # top left
    mask[20:30, 40:60] = True
    rows = json.dumps(np.argwhere(mask).tolist())
    page = tmp_path / "mask.html"
    page.write_text(f"""<!doctype html><body style="margin:0"><canvas width="{w}"
height="{h}"></canvas><script>
const gl = document.querySelector("canvas").getContext("webgl2", {{antialias: false}});
window.leafwind = {{ setTime() {{
  gl.enable(gl.SCISSOR_TEST); gl.clearColor(0, 0, 0, 1); gl.scissor(0, 0, {w}, {h});
  gl.clear(gl.COLOR_BUFFER_BIT); gl.clearColor(1, 1, 1, 1);
  for (const [y, x] of {rows}) {{ gl.scissor(x, {h} - 1 - y, 1, 1);
    gl.clear(gl.COLOR_BUFFER_BIT); }} }} }};
</script>""")
    browser.open(page, size=(w, h))
    got, impure = canvas_mask(browser, "leafwind.setTime(2)")
    assert impure == 0.0
    assert np.array_equal(got, mask)
    assert iou(got, mask) == 1.0 and iou(got, np.roll(mask, 3, axis=0)) < 0.8
    write_masks(tmp_path / "m.png", got, np.roll(mask, 3, axis=0))
    assert (tmp_path / "m.png").stat().st_size > 100
