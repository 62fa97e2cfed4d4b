"""Roughness time series seen by a wheel running at constant speed (positive = compresses the contact).

* :class:`Harmonics` — a sum of harmonics: one harmonic, or random roughness from a PSD
  with the PSD's exact amplitudes and random phases (no statistical scatter in band
  levels). Random roughness is periodic over its analysis window, so that a window of
  exactly that length sees every component on an FFT bin.
* :class:`Profile` — a measured roughness profile ``r(x)`` run over at constant speed.
* :class:`Defect` — an isolated dip (cosine shaped) or a wheel flat, which repeats
  every wheel revolution.
"""
from dataclasses import dataclass

import numpy as np

from ..errors import positive, require
from ..frequency.roughness import temporal_psd

__all__ = ["Harmonics", "harmonic_roughness", "random_roughness", "Defect", "wheel_flat_depth",
           "Profile", "profile_roughness", "PROFILE_F_TOP"]

PROFILE_F_TOP = 1000.0  # Hz: a profile must carry the roughness up to here (top band of the model)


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

    def delayed(self, delay):
        """``t -> r(t + delay)`` as :class:`Harmonics` (phases advanced by ``2π f delay``;
        ``delay`` in s), so that it is sampled by one inverse FFT on the step grid too."""
        return Harmonics(self.f, self.amplitude, self.phase + 2 * np.pi * self.f * delay,
                         self.period)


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
    """Depth (m) of a rounded (worn) wheel flat of length ``length`` (m) on a wheel of radius
    ``wheel_radius`` (m): ``d = L²/(16 R)`` (docs/model.md section 7), as deep as a fresh
    flat (a chord, sagitta ``l²/(8 R)``) of length ``L/√2``; its shape is :class:`Defect`'s
    cosine."""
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
        if self.kind == "flat":  # a chord of the wheel: shorter than its diameter
            require(self.length < 2 * positive("wheel radius", self.wheel_radius, "m"),
                    f"--length {self.length:g} m: a wheel flat is a chord of the wheel, "
                    f"shorter than its diameter {2 * self.wheel_radius:g} m")

    def sample(self, t):
        s = np.asarray(t, dtype=float) * self.speed - self.start
        if self.kind == "flat":
            s = np.where(s >= 0, np.mod(s, 2 * np.pi * self.wheel_radius), s)
        inside = (s >= 0) & (s <= self.length)
        return np.where(inside, -self.depth * (1 - np.cos(2 * np.pi * s / self.length)) / 2, 0.0)


@dataclass(frozen=True)
class Profile:
    """Roughness profile ``r(x)`` run over at ``speed``: ``r(t) = r(x[0] + speed t)``.

    Between samples a cubic spline (not-a-knot) interpolates, so a profile sampled at
    ``λ/32`` gives a sinusoid's amplitude within about 1e-6.
    """

    x: np.ndarray
    """Positions along the rail, m, strictly increasing, shape (n,)."""
    r: np.ndarray
    """Roughness, m, shape (n,)."""
    speed: float
    """m/s."""

    def sample(self, t):
        from scipy.interpolate import CubicSpline
        s = self.x[0] + self.speed * np.asarray(t, dtype=float)
        require(s.size == 0 or s.max() <= self.x[-1] * (1 + 1e-12) + 1e-12,
                f"roughness profile ends at x = {self.x[-1]:g} m, the run reaches {s.max():g} m")
        return CubicSpline(self.x, self.r)(s)


def profile_roughness(x, r, speed, duration, step, where="--roughness-profile"):
    """A :class:`Profile` after checking that it covers the run and resolves its band.

    The profile must be at least ``speed · duration`` long, and its largest spacing
    ``dx`` must resolve the roughness up to ``f_top = min(PROFILE_F_TOP, 1/(2 step))``:
    ``speed / (2 dx) >= f_top``. ``where`` names the input in the messages.
    """
    x, r = np.asarray(x, dtype=float), np.asarray(r, dtype=float)
    speed = positive("speed", speed, "m/s")
    need = speed * positive("--duration", duration, "s")
    have = x[-1] - x[0]
    require(have >= need * (1 - 1e-9), f"{where}: the profile covers {have:g} m, the run needs "
            f"speed x duration = {need:g} m; allowed: --duration <= {have / speed:g} s at "
            f"{speed * 3.6:g} km/h, or a longer profile")
    f_top = min(PROFILE_F_TOP, 0.5 / positive("--step", step, "s"))
    dx = float(np.max(np.diff(x)))
    require(speed / (2 * dx) >= f_top * (1 - 1e-9),
            f"{where}: spacing {dx:g} m resolves roughness only up to speed/(2 dx) = "
            f"{speed / (2 * dx):.4g} Hz at {speed * 3.6:g} km/h, below the {f_top:g} Hz the run "
            f"needs; allowed: spacing <= {speed / (2 * f_top):.4g} m")
    return Profile(x, r, speed)


def _rate_of(roughness):
    """A function ``t -> r'(t)`` (m/s) for the roughness kinds railtrack makes (or the
    roughness' own ``rate``, e.g. :class:`railtrack.timedomain.loadprofile.ProfileRoughness`)."""
    if callable(getattr(roughness, "rate", None)):
        return roughness.rate
    if isinstance(roughness, Harmonics):
        d = Harmonics(roughness.f, roughness.amplitude * 2 * np.pi * roughness.f,
                      roughness.phase + np.pi / 2, roughness.period)
        return d.sample
    if isinstance(roughness, Defect):
        def rate(t):
            s = np.asarray(t, dtype=float) * roughness.speed - roughness.start
            if roughness.kind == "flat":
                s = np.where(s >= 0, np.mod(s, 2 * np.pi * roughness.wheel_radius), s)
            inside = (s >= 0) & (s <= roughness.length)
            k = 2 * np.pi / roughness.length
            return np.where(inside, -0.5 * roughness.depth * k * roughness.speed
                            * np.sin(k * s), 0.0)
        return rate

    def rate(t, dt=1e-7):  # any other roughness: central difference
        t = np.asarray(t, dtype=float)
        return (roughness.sample(t + dt) - roughness.sample(t - dt)) / (2 * dt)
    return rate


def _ramped(roughness, ramp, delay=0.0):
    """``t -> (r, r')`` of the roughness at ``t + delay`` (s) with the raised-cosine fade-in
    over ``ramp`` s (of ``t + delay``). A delayed :class:`Harmonics` is sampled as its
    :meth:`~Harmonics.delayed` copy (one inverse FFT instead of a sum per harmonic)."""
    offset = delay
    if delay and isinstance(roughness, Harmonics):
        roughness, offset = roughness.delayed(delay), 0.0
    rate = _rate_of(roughness)

    def at(t):
        t = np.atleast_1d(np.asarray(t, dtype=float))
        r, dr = roughness.sample(t + offset), rate(t + offset)
        if ramp > 0:
            tr = t + delay
            inside = tr < ramp
            w, dw = np.ones(t.shape), np.zeros(t.shape)  # the cosines of the ramp only
            w[inside] = 0.5 * (1 - np.cos(np.pi * tr[inside] / ramp))
            dw[inside] = 0.5 * np.pi / ramp * np.sin(np.pi * tr[inside] / ramp)
            r, dr = r * w, dr * w + r * dw
        return r, dr
    return at
