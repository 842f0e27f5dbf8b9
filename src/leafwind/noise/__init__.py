"""1/f^β noise: fractional Brownian motion generators, bounded channels, analysis.

- :func:`fbm`: fBm on [0, 1] by random midpoint displacement (the paper's method),
  successive random additions, FFT synthesis or exact circulant embedding.
- :class:`NoiseChannel`: the bounded, looping noise function N(t) of the motion
  equations.
- :func:`psd`, :func:`spectral_exponent`, :func:`hurst_exponent`: the measurements.
"""

from leafwind.noise._params import METHODS, SPECTRAL_BETA_RANGE
from leafwind.noise.analysis import hurst_exponent, psd, spectral_exponent
from leafwind.noise.channel import NoiseChannel
from leafwind.noise.fbm import fbm, mpd_offset_std
from leafwind.noise.interp import loop_interp, loop_slopes

__all__ = [
    "METHODS",
    "SPECTRAL_BETA_RANGE",
    "NoiseChannel",
    "fbm",
    "hurst_exponent",
    "loop_interp",
    "loop_slopes",
    "mpd_offset_std",
    "psd",
    "spectral_exponent",
]
