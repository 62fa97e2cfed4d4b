"""Roughness time series seen by a wheel running at constant speed (positive = compresses the contact).

* :class:`Harmonics` — a sum of harmonics: one harmonic, or random roughness from a PSD
  with the PSD's exact amplitudes and random phases (no statistical scatter in band
  levels). Random roughness is periodic over its analysis window, so that a window of
  exactly that length sees every component on an FFT bin.
* :class:`Defect` — an isolated dip (cosine shaped) or a wheel flat, which repeats
  every wheel revolution.
"""
from dataclasses import dataclass

import numpy as np

from .errors import positive, require
from .roughness import temporal_psd

__all__ = ["Harmonics", "harmonic_roughness", "random_roughness", "Defect", "wheel_flat_depth"]


@dataclass(frozen=True)
class Harmonics:
    """``r(t) = Σ a_k cos(2π f_k t + φ_k)``."""

    f: np.ndarray
    """Frequencies, Hz."""
    amplitude: np.ndarray
    """Amplitudes, m."""
    phase: np.ndarray
    """Phases, rad."""
    period: float = None
    """Common period (s) when every f_k is a multiple of 1/period (random roughness)."""

    def sample(self, t):
        """Roughness at times ``t`` (s), 1-D array.

        On a uniform grid whose spacing divides the period, the sum is one inverse FFT;
        elsewhere it is summed directly in chunks.
        """
        t = np.asarray(t, dtype=float)
        if self.period is not None and t.size > 64:
            dt = t[1] - t[0]
            n = self.period / dt
            if (abs(n - round(n)) < 1e-6 and np.allclose(np.diff(t), dt, rtol=1e-9, atol=0)
                    and abs(t[0] / dt - round(t[0] / dt)) < 1e-6):
                return self._ifft(int(round(n)), dt, t)
        out = np.zeros(t.size)
        for i in range(0, t.size, 8192):
            tt = t[i:i + 8192, None]
            out[i:i + 8192] = (self.amplitude * np.cos(2 * np.pi * self.f * tt + self.phase)).sum(-1)
        return out

    def _ifft(self, n, dt, t):
        k = np.rint(self.f * self.period).astype(int)
        require(np.all(k < n // 2), "random roughness: the time step is too coarse for its "
                "highest frequency (need at least two samples per period)")
        spec = np.zeros(n // 2 + 1, dtype=complex)
        np.add.at(spec, k, self.amplitude * np.exp(1j * self.phase) * n / 2)
        one_period = np.fft.irfft(spec, n)
        return one_period[np.rint(t / dt).astype(np.int64) % n]

    def rms(self):
        return float(np.sqrt(np.sum(self.amplitude ** 2) / 2))


def harmonic_roughness(amplitude, frequency):
    """One harmonic of peak ``amplitude`` (m) at ``frequency`` (Hz), ``r = a sin(2π f t)``."""
    amplitude = positive("--amplitude", amplitude, "m")
    frequency = positive("--frequency", frequency, "Hz")
    return Harmonics(np.array([frequency]), np.array([amplitude]), np.array([-np.pi / 2]))


def random_roughness(psd, speed, period, f_lo=20.0, f_hi=1000.0, seed=0):
    """Random roughness from a wavenumber PSD, as seen at ``speed`` (m/s).

    Components on the grid ``k/period`` inside ``[f_lo, f_hi]`` Hz, amplitudes
    ``sqrt(2 S_f Δf)`` with ``S_f = 2π S_r(ω)`` the one-sided PSD per Hz, phases uniform
    from ``numpy.random.default_rng(seed)``.
    """
    period = positive("analysis window", period, "s")
    require(0 < f_lo < f_hi, f"roughness band needs 0 < f_lo < f_hi, got {f_lo}, {f_hi}")
    df = 1.0 / period
    k = np.arange(int(np.ceil(f_lo / df)), int(np.floor(f_hi / df)) + 1)
    f = k * df
    S_f = 2 * np.pi * temporal_psd(psd, 2 * np.pi * f, speed)
    phase = np.random.default_rng(seed).uniform(0, 2 * np.pi, f.size)
    return Harmonics(f, np.sqrt(2 * S_f * df), phase, period)


def wheel_flat_depth(length, wheel_radius):
    """Depth of a fresh wheel flat of chord ``length`` on a wheel of radius ``wheel_radius``."""
    return length ** 2 / (16 * wheel_radius)


@dataclass(frozen=True)
class Defect:
    """Cosine-shaped dip ``r = -depth (1 - cos(2π s/length))/2`` along the running path.

    ``kind = "dip"``: one dip starting at ``start`` (m of travel); ``kind = "flat"``: a
    wheel flat, repeating every wheel circumference ``2π wheel_radius``.
    """

    kind: str
    depth: float
    """m."""
    length: float
    """m."""
    speed: float
    """m/s."""
    start: float = 0.05
    """Travel (m) before the first defect."""
    wheel_radius: float = 0.5
    """m (flat only)."""

    def __post_init__(self):
        require(self.kind in ("dip", "flat"), f"defect kind must be dip or flat, got {self.kind!r}")
        positive("defect depth", self.depth, "m")
        positive("defect length", self.length, "m")
        positive("speed", self.speed, "m/s")

    def sample(self, t):
        s = np.asarray(t, dtype=float) * self.speed - self.start
        if self.kind == "flat":
            s = np.where(s >= 0, np.mod(s, 2 * np.pi * self.wheel_radius), s)
        inside = (s >= 0) & (s <= self.length)
        return np.where(inside, -self.depth * (1 - np.cos(2 * np.pi * s / self.length)) / 2, 0.0)
