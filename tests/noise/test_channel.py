"""NoiseChannel: bounded, looping, smooth, and the paper's findings measurable."""

from __future__ import annotations

from itertools import pairwise

import numpy as np
import pytest

from leafwind.noise import NoiseChannel, fbm, loop_interp, spectral_exponent


@pytest.mark.parametrize("method", ("mpd", "sra", "spectral", "exact"))
@pytest.mark.parametrize("beta", (1.2, 2.0, 2.9))
def test_bounded_everywhere(method: str, beta: float) -> None:
    for seed in range(5):
        ch = NoiseChannel(beta=beta, period=20.0, method=method, seed=seed, scale=3.0)
        t = np.linspace(-7.0, 47.0, 20001)
        v = ch(t)
        assert np.all(np.abs(v) <= 1.0)
        assert np.all(np.abs(ch.table) <= 1.0)


def test_loops_after_one_period() -> None:
    ch = NoiseChannel(beta=1.7, period=6.5, phase=1.25, seed=3)
    t = np.linspace(0.0, 6.5, 777)
    np.testing.assert_allclose(ch(t + 6.5), ch(t), atol=1e-12)
    np.testing.assert_allclose(ch(t - 13.0), ch(t), atol=1e-12)


def test_phase_is_a_time_offset() -> None:
    a = NoiseChannel(beta=2.0, period=8.0, phase=0.0, seed=1)
    b = NoiseChannel(beta=2.0, period=8.0, phase=2.5, seed=1)
    t = np.linspace(0, 8, 100)
    np.testing.assert_allclose(b(t), a(t + 2.5), atol=1e-12)


def test_smooth_no_steps_no_kinks() -> None:
    # Continuous (no steps) and C¹ (no kinks at the samples): one-sided slopes at every
    # table sample agree, where linear interpolation would jump by the change of slope.
    ch = NoiseChannel(beta=2.2, period=10.0, rate=8.0, seed=2)
    dt = 1.0 / ch.samples_per_second
    knots = np.arange(ch.table.size) * dt
    eps = 1e-6 * dt
    left = (ch(knots) - ch(knots - eps)) / eps
    right = (ch(knots + eps) - ch(knots)) / eps
    scale = np.abs(np.diff(ch.table)).max() / dt
    assert np.max(np.abs(left - right)) < 1e-3 * scale
    chords = np.abs(np.diff(np.r_[ch.table, ch.table[0]])) / dt
    assert np.median(chords) > 0.1 * scale  # the table does vary between samples
    v = ch(np.arange(0, 10, 1 / 600))
    assert np.abs(np.diff(v)).max() <= 1.01 * np.max(np.abs(ch.table - np.roll(ch.table, 1)))


def test_interp_stays_between_samples() -> None:
    rng = np.random.default_rng(0)
    table = rng.uniform(-1, 1, size=(4, 37))
    u = rng.uniform(-100, 100, size=(4, 5000))
    v = loop_interp(table, u)
    i0 = np.floor(np.mod(u, 37)).astype(int) % 37
    i1 = (i0 + 1) % 37
    y0 = np.take_along_axis(table, i0, -1)
    y1 = np.take_along_axis(table, i1, -1)
    assert np.all(v >= np.minimum(y0, y1)) and np.all(v <= np.maximum(y0, y1))
    # passes through the samples
    np.testing.assert_allclose(loop_interp(table, np.arange(37.0)[None]), table, atol=1e-15)


def test_larger_beta_is_smoother() -> None:
    # Finding 1: at equal scale, a larger β gives smaller frame-to-frame changes.
    def roughness(beta: float) -> float:
        vals = []
        for seed in range(20):
            ch = NoiseChannel(beta=beta, period=8.0, seed=seed)
            v = ch(np.arange(0.0, 8.0, 1 / 60))
            vals.append(np.sqrt(np.mean(np.diff(v) ** 2)))
        return float(np.mean(vals))

    r = [roughness(b) for b in (1.3, 1.8, 2.3, 2.8)]
    assert all(a > b for a, b in pairwise(r)), r


def test_longer_period_larger_fluctuation() -> None:
    # Finding 1: at a fixed per-channel scale a longer period fluctuates more.
    def rms(period: float) -> float:
        vals = [np.sqrt(np.mean(NoiseChannel(beta=2.0, period=period, seed=s).table ** 2))
                for s in range(20)]
        return float(np.mean(vals))

    r = [rms(p) for p in (2.0, 4.0, 8.0, 16.0)]
    assert all(a < b for a, b in pairwise(r)), r


def test_soft_limiter_keeps_the_spectrum() -> None:
    # The mapping to (-1, 1) must keep the fitted slope in the band of interest.
    fitted_raw, fitted_n = [], []
    for s in range(12):
        ch = NoiseChannel(beta=2.0, period=64.0, rate=256.0, seed=s)
        fs = ch.samples_per_second
        fitted_n.append(spectral_exponent(ch.table, fs=fs, band=(0.1, 8.0)))
        raw = fbm(int(np.log2(ch.table.size)), beta=2.0, periodic=True, rng=s)[:-1]
        fitted_raw.append(spectral_exponent(raw, fs=fs, band=(0.1, 8.0)))
    assert abs(np.mean(fitted_n) - np.mean(fitted_raw)) < 0.1
    assert abs(np.mean(fitted_n) - 2.0) < 0.12


def test_same_seed_same_bytes() -> None:
    a = NoiseChannel(beta=1.9, period=5.0, seed=8)
    b = NoiseChannel(beta=1.9, period=5.0, seed=8)
    c = NoiseChannel(beta=1.9, period=5.0, seed=9)
    t = np.linspace(0, 5, 301)
    assert a(t).tobytes() == b(t).tobytes()
    assert not np.array_equal(a(t), c(t))
    assert a.with_changes(phase=1.0).table.tobytes() == a.table.tobytes()


def test_shapes_follow_t() -> None:
    ch = NoiseChannel(seed=0)
    assert ch(1.0).shape == ()
    assert ch(np.zeros((3, 4))).shape == (3, 4)
    assert ch.table.size >= ch.period * ch.rate
    assert "NoiseChannel(" in repr(ch)
