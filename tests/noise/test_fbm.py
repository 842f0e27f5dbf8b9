"""Properties of the fBm generators: spectrum, variance law, periodicity, determinism."""

from __future__ import annotations

import math

import numpy as np
import pytest

from leafwind.noise import fbm, hurst_exponent, mpd_offset_std, spectral_exponent
from leafwind.noise.analysis import psd

METHODS = ("mpd", "sra", "spectral", "exact")
BETAS = (1.4, 2.0, 2.6)


def _expected_sampled_beta(beta: float, n: int) -> float:
    """β that the fit should find on *sampled* fBm (the exact method), from theory.

    Sampling fBm at unit spacing folds the spectrum: the cumulated fGn has spectral
    density ∝ Σ_k |f + k|^(−β). Fit that curve over the same band and bins the fit uses.
    """
    nperseg = 4096
    f = np.fft.rfftfreq(nperseg)[1:]
    k = np.arange(-200, 201)[:, None]
    s = np.sum(np.abs(f[None, :] + k) ** (-beta), axis=0)
    sel = (f >= 4 * f[0]) & (f <= 1 / 8)
    lf, lp = np.log10(f[sel]), np.log10(s[sel])
    edges = np.linspace(lf[0], lf[-1] + 1e-12, 25)
    idx = np.clip(np.digitize(lf, edges) - 1, 0, 23)
    cnt = np.bincount(idx, minlength=24)
    keep = cnt > 0
    cx = np.bincount(idx, lf, 24)[keep] / cnt[keep]
    cy = np.bincount(idx, lp, 24)[keep] / cnt[keep]
    return -float(np.polyfit(cx, cy, 1)[0])


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("beta", BETAS)
def test_mean_fitted_beta_over_20_seeds(method: str, beta: float) -> None:
    x = fbm(16, beta=beta, size=20, method=method, rng=2024)
    fitted = spectral_exponent(x)
    assert fitted.shape == (20,)
    target = _expected_sampled_beta(beta, 1 << 16) if method == "exact" else beta
    assert abs(fitted.mean() - target) <= 0.05, (method, beta, fitted.mean(), target)


def test_exact_is_aliased_at_small_hurst_as_theory_says() -> None:
    # The reason the exact method is compared with the aliased expectation: at H = 0.2
    # the folded spectrum is visibly flatter than 1/f^1.4 in the fitted band.
    assert _expected_sampled_beta(1.4, 1 << 16) < 1.38
    assert abs(_expected_sampled_beta(2.6, 1 << 16) - 2.6) < 0.02


@pytest.mark.parametrize("method", ("mpd", "exact", "sra"))
def test_hurst_estimate(method: str) -> None:
    for h in (0.3, 0.5, 0.8):
        x = fbm(14, hurst=h, size=16, method=method, rng=5)
        est = np.mean(hurst_exponent(x))
        tol = 0.02 if method == "exact" else 0.05
        assert abs(est - h) < tol, (method, h, est)


@pytest.mark.parametrize("h", (0.2, 0.5, 0.8))
def test_mpd_offsets_follow_eq8(h: float) -> None:
    sigma = 1.7
    levels = 10
    x = fbm(levels, hurst=h, sigma=sigma, size=4000, method="mpd", rng=11)
    n = 1 << levels
    assert np.all(x[:, 0] == 0.0)
    assert abs(x[:, -1].var() / sigma**2 - 1) < 0.06
    for lv in (1, 2, 5, levels):
        step = n >> (lv - 1)
        half = step // 2
        delta = x[:, half::step] - 0.5 * (x[:, : -1 : step] + x[:, step::step])
        expect = (0.5**lv) ** (2 * h) * (1 - 2 ** (2 * h - 2)) * sigma**2
        assert math.isclose(mpd_offset_std(lv, h, sigma) ** 2, expect, rel_tol=1e-12)
        assert abs(delta.var() / expect - 1) < 0.05, (lv, delta.var(), expect)
        # every segment gets its own offset: neighbours are uncorrelated
        if delta.shape[1] > 1:
            c = np.corrcoef(delta[:, 0], delta[:, 1])[0, 1]
            assert abs(c) < 0.06


def test_increment_variance_law() -> None:
    # var(X(t2) - X(t1)) = σ² |t2 - t1|^(2H) for the exact method, at several lags.
    h, sigma, levels = 0.7, 2.0, 12
    x = fbm(levels, hurst=h, sigma=sigma, size=400, method="exact", rng=3)
    n = 1 << levels
    for lag in (1, 16, 256):
        v = np.var(x[:, lag:] - x[:, :-lag])
        expect = sigma**2 * (lag / n) ** (2 * h)
        assert abs(v / expect - 1) < 0.08, (lag, v, expect)


def test_mpd_creases_documented_ratio() -> None:
    # MPD's increments are not stationary: the lag-2 increment variance at odd starting
    # positions exceeds the even ones (≈ 1.42 at H = 0.2); exact fBm gives 1.
    def ratio(method: str) -> float:
        x = fbm(12, hurst=0.2, size=300, method=method, rng=9)
        inc = x[:, 2:] - x[:, :-2]
        return float(inc[:, 1::2].var() / inc[:, 0::2].var())

    assert 1.3 < ratio("mpd") < 1.55
    assert abs(ratio("exact") - 1) < 0.05


@pytest.mark.parametrize("method", METHODS)
def test_periodic_seam(method: str) -> None:
    x = fbm(12, beta=2.0, size=50, method=method, periodic=True, rng=4)
    np.testing.assert_array_equal(x[:, -1], x[:, 0])
    steps = np.abs(np.diff(x[:, :-1], axis=-1))
    seam = np.abs(x[:, -1] - x[:, -2])  # the step from the last distinct sample onto the loop
    ratio = seam / steps.mean(axis=-1)
    assert ratio.mean() <= 1.5, ratio.mean()
    # wrapped around, the spectrum is still 1/f^β (no jump = no f^-2 leakage floor)
    assert abs(spectral_exponent(x[:, :-1]).mean() - 2.0) < 0.1


@pytest.mark.parametrize("method", METHODS)
def test_shapes_dtypes_and_determinism(method: str) -> None:
    a = fbm(8, beta=1.8, size=(3, 2), method=method, rng=123)
    b = fbm(8, beta=1.8, size=(3, 2), method=method, rng=123)
    c = fbm(8, beta=1.8, size=(3, 2), method=method, rng=124)
    assert a.shape == (3, 2, 257) and a.dtype == np.float64
    assert a.tobytes() == b.tobytes()
    assert not np.array_equal(a, c)
    f32 = fbm(8, beta=1.8, method=method, rng=1, dtype=np.float32)
    assert f32.dtype == np.float32 and f32.shape == (257,)
    assert np.all(f32[0] == 0)


def test_generator_is_threaded_and_global_state_untouched() -> None:
    state = np.random.get_state()[1].copy()  # noqa: NPY002
    g = np.random.default_rng(5)
    a = fbm(6, beta=2.0, rng=g)
    b = fbm(6, beta=2.0, rng=g)
    assert not np.array_equal(a, b)  # the same generator advances
    np.testing.assert_array_equal(np.random.get_state()[1], state)  # noqa: NPY002


def test_mpd_blocked_path_matches_definition() -> None:
    # Long series take the cache-blocked path; its midpoints must still satisfy eq. (3)
    # with offsets of the eq. (8) variance at the finest level.
    x = fbm(19, hurst=0.5, size=2, method="mpd", rng=1)
    n = 1 << 19
    delta = x[:, 1::2] - 0.5 * (x[:, :-1:2] + x[:, 2::2])
    expect = mpd_offset_std(19, 0.5) ** 2
    assert abs(delta.var() / expect - 1) < 0.01
    assert x.shape == (2, n + 1)


def test_psd_of_white_noise_is_flat() -> None:
    rng = np.random.default_rng(0)
    w = rng.standard_normal((10, 1 << 14))
    f, p = psd(w, fs=2.0)
    assert f[0] > 0 and f[-1] == pytest.approx(1.0)
    assert abs(spectral_exponent(w, fs=2.0).mean()) < 0.05
    assert p.mean() == pytest.approx(1.0, rel=0.05)  # one-sided PSD of unit white noise, fs=2


@pytest.mark.parametrize("dtype", (np.float64, np.float32))
@pytest.mark.parametrize(
    ("levels", "size"),
    [(0, (2,)), (1, (2,)), (2, (2,)), (3, (2,)), (5, (3,)), (12, (40,)), (19, (2,))],
)
def test_mpd_compiled_and_numpy_paths_same_bytes(dtype, levels: int, size) -> None:
    from leafwind.noise import _kernels as K
    from leafwind.noise.fbm import mpd_offset_std

    n = 1 << levels
    rng = np.random.default_rng(17)
    z = rng.standard_normal((*size, n + 1)).astype(dtype)
    z[:, 0] = 0
    ts = np.array([2.0 * mpd_offset_std(lv, 0.3) for lv in range(levels + 1)])
    a, b = z.copy(), z.copy()
    assert K.have_jit(), "numba is a dependency: the compiled path must be in use"
    K.mpd_levels(a, ts, jit=True)
    K.mpd_levels(b, ts, jit=False)
    assert a.tobytes() == b.tobytes()
    # Whole generation, segmented rows (L > SEGMENT_LEVELS) and chunked batches included.
    for periodic in (False, True):
        a, b = np.empty_like(z), np.empty_like(z)
        K.mpd_generate(a, np.random.default_rng(3), ts, 0.7, periodic, jit=True)
        K.mpd_generate(b, np.random.default_rng(3), ts, 0.7, periodic, jit=False)
        assert a.tobytes() == b.tobytes()


def test_mpd_kernel_builds_twice_and_under_threads() -> None:
    """Two threads taking the first fbm call at once each build the kernel; the second
    build must not re-decorate the helpers the first one already compiled."""
    import threading

    from leafwind._jit import LazyKernel
    from leafwind.noise import _kernels as K

    for _ in range(2):
        kern = LazyKernel(K._build).get()
        assert kern is not None
    x = np.zeros((1, 9))
    x[0, 1:-1] = 1.0
    ts = np.ones(4)
    y = x.copy()
    kern(x, ts, np.empty(5), np.empty(5), np.empty(4))
    K.mpd_levels_numpy(y, ts)
    assert x.tobytes() == y.tobytes()

    fresh = LazyKernel(K._build)
    start = threading.Barrier(4)
    got, errors = [], []

    def first_call() -> None:
        start.wait()
        try:
            got.append(fresh.get())
        except Exception as e:
            errors.append(e)

    threads = [threading.Thread(target=first_call) for _ in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors
    assert len(got) == 4 and all(g is got[0] for g in got)


def _mpd_by_the_book(levels: int, hurst: float, sigma: float, seed: int,
                     segment_levels: int) -> np.ndarray:
    """MPD written from the paper's recursion and the documented draw order, one point at
    a time: an independent reading of what a seed means."""
    rng = np.random.default_rng(seed)
    n = 1 << levels

    def refine(x: list[float], z: list[float], first_level: int) -> None:
        # x: the points of one grid (ends set); z[i] = slot i's normal, level order.
        m = len(x) - 1
        step, lv = m, first_level
        while step > 1:
            half = step // 2
            for k, i in enumerate(range(half, m, step)):
                slot = (m // step) + k  # level order: 2**(l-1) + k on this grid
                std = mpd_offset_std(lv, hurst, sigma)
                x[i] = ((z[slot] * (2 * std) + x[i - half]) + x[i + half]) * 0.5
            step, lv = half, lv + 1

    if levels <= segment_levels:
        z = list(rng.standard_normal(n + 1))
        x = [0.0] * (n + 1)
        x[n] = z[n] * sigma
        refine(x, z, 1)
        return np.array(x)
    seg = 1 << segment_levels
    k = n // seg
    zc = [0.0, *rng.standard_normal(k)]
    coarse = [0.0] * (k + 1)
    coarse[k] = zc[k] * sigma
    refine(coarse, zc, 1)
    x = [0.0] * (n + 1)
    x[::seg] = coarse
    for j in range(k):
        z = [0.0, *rng.standard_normal(seg - 1), 0.0]
        part = x[j * seg : (j + 1) * seg + 1]
        refine(part, z, levels - segment_levels + 1)
        x[j * seg : (j + 1) * seg + 1] = part
    return np.array(x)


@pytest.mark.parametrize("levels", [1, 3, 6, 9])
def test_mpd_follows_the_documented_draw_order(levels: int, monkeypatch) -> None:
    from leafwind.noise import _kernels as K

    for jit in (False, True):
        monkeypatch.setattr(K, "_use_jit", lambda size, j, jit=jit: jit and K.have_jit())
        got = fbm(levels, hurst=0.3, sigma=1.7, rng=11, method="mpd")
        want = _mpd_by_the_book(levels, 0.3, 1.7, 11, K.SEGMENT_LEVELS)
        np.testing.assert_allclose(got, want, rtol=1e-13, atol=1e-13)
        # Long rows: a small segment size exercises the coarse grid + segments order.
        monkeypatch.setattr(K, "SEGMENT_LEVELS", 3)
        got = fbm(levels, hurst=0.3, sigma=1.7, rng=11, method="mpd")
        want = _mpd_by_the_book(levels, 0.3, 1.7, 11, 3)
        np.testing.assert_allclose(got, want, rtol=1e-13, atol=1e-13)
        monkeypatch.undo()


def test_out_parameter() -> None:
    buf = np.empty((4, 1025))
    res = fbm(10, beta=2.0, size=4, rng=3, out=buf)
    assert res is buf
    assert buf.tobytes() == fbm(10, beta=2.0, size=4, rng=3).tobytes()
    buf2 = np.empty((4, 1025))
    assert fbm(10, beta=1.5, size=4, rng=3, out=buf2, method="exact") is buf2
    from leafwind.errors import NoiseError

    with pytest.raises(NoiseError, match="out must be"):
        fbm(10, beta=2.0, size=4, out=np.empty((4, 1024)))
    with pytest.raises(NoiseError, match="out must be"):
        fbm(10, beta=2.0, size=4, out=np.empty((4, 1025), dtype=np.float32))
