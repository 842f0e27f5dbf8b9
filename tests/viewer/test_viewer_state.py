"""The viewer's window-free parts: settings edits, clock, worker, probe, script actions."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from leafwind.errors import ConfigError, LeafwindError
from leafwind.scene import load_scene_config, scene_toml
from leafwind.viewer.app import parse_action
from leafwind.viewer.state import PARAMS, Clock, SceneWorker, effective, with_value


def test_import_is_light():
    code = ("import sys, leafwind.viewer, leafwind.viewer.app, leafwind.viewer.state\n"
            "print(','.join(m for m in ('moderngl', 'moderngl_window', 'glfw', 'imgui_bundle')"
            " if m in sys.modules))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.strip()
    assert out == ""


@pytest.mark.parametrize("p", PARAMS, ids=lambda p: p.path)
def test_every_slider_edits_its_key_and_survives_a_save(p):
    cfg = load_scene_config()
    value = p.hi if p.integer else (p.lo + p.hi) / 2 + 0.123
    value = int(value) if p.integer else min(value, p.hi)
    new = with_value(cfg, p.path, value)
    assert effective(new, p.path) == pytest.approx(value, abs=1e-9)
    back = load_scene_config(text=scene_toml(new))
    assert effective(back, p.path) == pytest.approx(value, abs=1e-9)


def test_effective_falls_back_to_preset_and_species():
    cfg = load_scene_config()
    assert effective(cfg, "wind.speed") == 7.0          # the moderate breeze of the default
    assert effective(cfg, "motion.wx") == 0.30          # Cornus walteri
    assert effective(cfg, "motion.y.period") == 8.0
    # The gust field's length follows the speed until set (7.6 m in the moderate breeze).
    assert effective(cfg, "wind.gust_length") == pytest.approx(0.3 * 7.0 * 3.6, rel=0.02)
    assert effective(with_value(cfg, "wind.gust_length", 2.5), "wind.gust_length") == 2.5
    gale = with_value(with_value(cfg, "wind.speed", 3.0), "wind.preset", "gale")
    assert effective(gale, "wind.speed") == 19.0        # a preset clears the override


def test_bad_values_name_the_key():
    cfg = load_scene_config()
    with pytest.raises(ConfigError, match=r"motion\.x\.beta"):
        with_value(cfg, "motion.x.beta", 3.5)
    with pytest.raises(ConfigError, match="unknown key"):
        with_value(cfg, "motion.q", 1.0)


def test_clock():
    c = Clock(fps=30)
    assert c.advance(0.5) == 0.5
    c.faster(True)
    assert c.speed == 2.0
    c.advance(0.25)
    assert c.t == pytest.approx(1.0)
    c.step(3)
    assert not c.playing and c.t == pytest.approx(1.1)
    assert c.advance(1.0) == pytest.approx(1.1)          # paused: time stands
    c.scrub(-5.0)
    assert c.t == 0.0


def test_worker_builds_only_the_newest_and_reports_errors():
    cfg = load_scene_config()
    w = SceneWorker()
    try:
        for beta in np.linspace(1.5, 2.5, 20):
            w.submit(with_value(cfg, "motion.x.beta", float(beta)))
        built = w.wait()
        assert built is not None and built.error is None
        assert built.config.motion.x.beta == 2.5
        vals = built.probe.values(3.0)
        assert vals.shape == (3, 200) and np.all(np.abs(vals) <= 1.0)
        # The probe is leaf 0's noise: the same values as the rig's own drives.
        ref = np.stack([d(np.array([3.0]))[0, 0] for d in built.scene.rig.leaves.drives])
        np.testing.assert_allclose(vals[:, -1], ref, atol=1e-6)
        bad = cfg.model_copy(update={"wind": cfg.wind.model_copy(update={"direction":
                                                                        (0.0, 1.0, 0.0)})})
        w.submit(bad)
        assert "direction" in w.wait().error
    finally:
        w.close()


def test_probe_spectrum_slope_follows_beta():
    cfg = load_scene_config()
    w = SceneWorker()
    try:
        slopes = []
        for beta in (1.4, 2.6):
            w.submit(with_value(with_value(cfg, "motion.x.beta", beta), "motion.x.period", 30.0))
            probe = w.wait().probe
            f, p = probe.spectra[0]
            sel = (f > f[0] * 2) & (f < f[-1] / 4)
            slopes.append(-np.polyfit(np.log(f[sel]), np.log(p[sel]), 1)[0])
        assert slopes[1] > slopes[0] + 0.5  # the plot shows what beta does
    finally:
        w.close()


def test_parse_action():
    a = parse_action("1.5:set=motion.wx=0.8")
    assert (a.t, a.name, a.arg) == (1.5, "set", "motion.wx=0.8")
    assert parse_action("0:quit").name == "quit"
    for bad in ("x:quit", "1", "1:explode", "-1:quit"):
        with pytest.raises(LeafwindError, match=r"^action must be TIME:ACTION") as info:
            parse_action(bad)
        assert (info.value.param, info.value.value) == ("action", bad)  # the CLI says --at


def test_unknown_keys_say_what_was_meant():
    cfg = load_scene_config()
    with pytest.raises(ConfigError, match=r"motion\.wxx: unknown key; did you mean 'motion\.wx'"):
        with_value(cfg, "motion.wxx", 1.0)
    with pytest.raises(ConfigError, match=r"wind\.azimut: .*did you mean 'wind\.azimuth'"):
        with_value(cfg, "wind.azimut", 1.0)
    with pytest.raises(ConfigError, match="nokey: unknown key; allowed keys: seed"):
        with_value(cfg, "nokey", 1.0)
    with pytest.raises(ConfigError, match=r"motion\.wx\.q: .*motion\.wx is a value"):
        with_value(cfg, "motion.wx.q", 1.0)
    with pytest.raises(ConfigError, match=r"wind\.azimuth must be a valid number, got 'abc'"):
        with_value(cfg, "wind.azimuth", "abc")
