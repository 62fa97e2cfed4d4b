"""Load–deflection characteristics of rail pads and ballast, and their bilinear fits.

All characteristics are *per support* (one rail seat: one pad, one semi-sleeper of
ballast), loads ``Q`` in N, deflections ``u`` in m, positive in compression.

The paper's measured limit curves are lost; :class:`PadCurve` is the smooth hardening
family that reconstructs them (soft initial branch, stiff final branch, see
``models/README.md`` and docs/model.md (1.1)).
"""
from dataclasses import dataclass

import numpy as np

from ..errors import ParameterError, positive, require

__all__ = [
    "PadCurve", "MixedPad", "HertzBallast", "Bilinear", "BilinearFit",
    "sample_curve", "fit_bilinear", "fit_characteristic",
]


def _invert_increasing(deflection, compliance, u, q_upper):
    """Load at which an increasing ``deflection(Q)`` reaches ``u`` (vectorised).

    Newton from Q = 0, safeguarded by the bracket ``[0, q_upper(u)]`` (bisection
    whenever a Newton step leaves it); for the concave curves of this module Newton
    alone converges monotonically.
    """
    u = np.asarray(u, dtype=float)
    lo, hi = np.zeros_like(u), np.asarray(q_upper(u), dtype=float) * np.ones_like(u)
    q = np.zeros_like(u)
    for _ in range(200):
        r = deflection(q) - u
        lo, hi = np.where(r < 0, q, lo), np.where(r > 0, q, hi)
        step = -r / compliance(q)
        qn = q + step
        qn = np.where((qn > lo) & (qn < hi), qn, (lo + hi) / 2)
        if np.all(np.abs(qn - q) <= 1e-13 * np.maximum(np.abs(qn), 1.0)):
            return qn
        q = qn
    raise RuntimeError("load inversion did not converge")  # unreachable for valid curves


@dataclass(frozen=True)
class PadCurve:
    """Rail-pad characteristic in compliance form ``u(Q) = Q/K_r + delta tanh(Q/Q_c)``.

    Stiffness rises smoothly from ``1/(1/K_r + delta/Q_c)`` at no load to ``K_r`` at
    high load (a hardening, profiled rubber pad).
    """

    K_r: float
    """Final (high-load) stiffness, N/m."""
    delta: float
    """Extra deflection taken up by the soft initial branch, m."""
    Q_c: float
    """Load scale of the transition from the soft to the stiff branch, N."""
    name: str = "pad"

    def __post_init__(self):
        positive(f"{self.name}.K_r", self.K_r, "N/m")
        positive(f"{self.name}.Q_c", self.Q_c, "N")
        require(np.isfinite(self.delta) and self.delta >= 0,
                f"{self.name}.delta must be finite and >= 0 m, got {self.delta!r}")

    def deflection(self, Q):
        """Deflection ``u`` (m) under load ``Q`` (N); array in, array out."""
        Q = np.asarray(Q, dtype=float)
        return Q / self.K_r + self.delta * np.tanh(Q / self.Q_c)

    def compliance(self, Q):
        """``du/dQ`` (m/N)."""
        Q = np.asarray(Q, dtype=float)
        return 1.0 / self.K_r + self.delta / self.Q_c / np.cosh(Q / self.Q_c) ** 2

    def load(self, u):
        """Load ``Q`` (N) at deflection ``u`` (m)."""
        return _invert_increasing(self.deflection, self.compliance, u, lambda u: self.K_r * u)


@dataclass(frozen=True)
class MixedPad:
    """Pad inside the tolerance band: ``u(Q) = u_soft(Q) + θ(Q) (u_stiff(Q) - u_soft(Q))``.

    ``θ = t`` for a pad that sits at one place in the band: ``t = 0`` is the soft limit,
    ``t = 1`` the stiff limit, ``t = 1/2`` the medium pad (the mean of the limit
    deflections at equal load). With ``t_high`` the position drifts smoothly from ``t``
    at no load to ``t_high`` at high load, ``θ(Q) = t + (t_high - t) tanh(Q/Q_s)``: the
    elastic and the rigid part of a manufactured pad then vary independently.
    """

    soft: PadCurve
    stiff: PadCurve
    t: float
    """Position in the band at no load, 0 (soft) to 1 (stiff)."""
    name: str = "pad"
    t_high: float = None
    """Position in the band at high load (default: ``t``)."""
    Q_s: float = 1e4
    """Load scale of the drift from ``t`` to ``t_high``, N."""

    def __post_init__(self):
        for label, v in (("t", self.t), ("t_high", self.t if self.t_high is None else self.t_high)):
            require(np.isfinite(v) and 0.0 <= v <= 1.0,
                    f"{self.name}: band position {label} must be in [0, 1], got {v!r}")
        positive(f"{self.name}.Q_s", self.Q_s, "N")

    def _theta(self, Q):
        if self.t_high is None:
            return self.t, 0.0
        th = np.tanh(np.asarray(Q, dtype=float) / self.Q_s)
        return self.t + (self.t_high - self.t) * th, (self.t_high - self.t) * (1 - th ** 2) / self.Q_s

    def deflection(self, Q):
        th, _ = self._theta(Q)
        us = self.soft.deflection(Q)
        return us + th * (self.stiff.deflection(Q) - us)

    def compliance(self, Q):
        th, dth = self._theta(Q)
        us, ut = self.soft.deflection(Q), self.stiff.deflection(Q)
        cs, ct = self.soft.compliance(Q), self.stiff.compliance(Q)
        return cs + th * (ct - cs) + dth * (ut - us)

    def load(self, u):
        k_max = max(self.soft.K_r, self.stiff.K_r)
        return _invert_increasing(self.deflection, self.compliance, u, lambda u: k_max * u)


@dataclass(frozen=True)
class HertzBallast:
    """Ballast under a semi-sleeper, Hertz law ``Q = C_H u^(3/2)``."""

    C_H: float
    """Hertz constant, N/m^1.5."""
    name: str = "ballast"

    def __post_init__(self):
        positive(f"{self.name}.C_H", self.C_H, "N/m^1.5")

    def deflection(self, Q):
        return (np.asarray(Q, dtype=float) / self.C_H) ** (2.0 / 3.0)

    def load(self, u):
        return self.C_H * np.asarray(u, dtype=float) ** 1.5


@dataclass(frozen=True)
class Bilinear:
    """Continuous bilinear law through the origin.

    ``B(u) = k_elastic u`` for ``u <= u_transition``, then slope ``k_rigid``.
    """

    k_elastic: float
    """Slope of the elastic (initial) part, N/m per support."""
    k_rigid: float
    """Slope of the rigid (final) part, N/m per support."""
    u_transition: float
    """Deflection at the change of slope, m."""

    @property
    def transition_load(self):
        """Load at the change of slope, N."""
        return self.k_elastic * self.u_transition

    def load(self, u):
        u = np.asarray(u, dtype=float)
        return np.where(u <= self.u_transition, self.k_elastic * u,
                        self.transition_load + self.k_rigid * (u - self.u_transition))

    def deflection(self, Q):
        Q = np.asarray(Q, dtype=float)
        return np.where(Q <= self.transition_load, Q / self.k_elastic,
                        self.u_transition + (Q - self.transition_load) / self.k_rigid)


@dataclass(frozen=True)
class BilinearFit:
    """A bilinear least-squares fit and the samples it was made from."""

    name: str
    law: Bilinear
    u: np.ndarray
    """Deflection samples, m, increasing."""
    Q: np.ndarray
    """Load samples, N."""
    q_max: float
    """Largest load of the fit range, N."""

    @property
    def rms_error(self):
        """rms of ``B(u) - Q`` over the samples, as a fraction of ``q_max``."""
        return float(np.sqrt(np.mean((self.law.load(self.u) - self.Q) ** 2)) / self.q_max)


def sample_curve(curve, q_max, n=201):
    """Samples ``(u, Q)`` of a characteristic, uniform in deflection over ``0 <= Q <= q_max``.

    Uniform-in-deflection sampling weights the least-squares fit evenly along the
    deflection axis, on which the bilinear law is defined.
    """
    q_max = positive("q_max", q_max, "N")
    require(int(n) == n and n >= 8, f"number of samples must be an integer >= 8, got {n!r}")
    u = np.linspace(0.0, float(curve.deflection(q_max)), int(n))
    Q = curve.load(u)
    Q[-1] = q_max
    return u, Q


def _check_samples(u, Q):
    u = np.asarray(u, dtype=float)
    Q = np.asarray(Q, dtype=float)
    require(u.ndim == 1 and u.shape == Q.shape and u.size >= 4,
            f"deflection u and load Q must be 1-D arrays of equal length >= 4, "
            f"got shapes {u.shape} and {Q.shape}")
    require(np.all(np.isfinite(u)) and np.all(np.isfinite(Q)),
            "deflection u and load Q must be finite (no NaN or inf)")
    require(np.all(u >= 0) and np.all(Q >= 0),
            "deflection u and load Q must be >= 0 (compression positive)")
    require(np.all(np.diff(u) > 0), "deflection u must be strictly increasing")
    require(np.all(np.diff(Q) >= 0),
            "load Q must be non-decreasing in u (a monotone load–deflection curve)")
    require(Q[-1] > 0, "load Q must reach a value > 0")
    return u, Q


def _bilinear_sse(u, Q, u0):
    """Least-squares ``(k_e, k_r)`` and squared error for each transition in ``u0``.

    With ``u0`` fixed the law is linear in ``(k_e, k_r)``: basis
    ``min(u, u0)`` and ``max(u - u0, 0)``; the 2×2 normal equations are solved for all
    ``u0`` at once.
    """
    a = np.minimum(u[None, :], u0[:, None])
    b = np.maximum(u[None, :] - u0[:, None], 0.0)
    saa, sab, sbb = (a * a).sum(1), (a * b).sum(1), (b * b).sum(1)
    sqa, sqb = (a * Q).sum(1), (b * Q).sum(1)
    det = saa * sbb - sab ** 2
    with np.errstate(divide="ignore", invalid="ignore"):
        ke = (sqa * sbb - sqb * sab) / det
        kr = (sqb * saa - sqa * sab) / det
    sse = ((ke[:, None] * a + kr[:, None] * b - Q[None, :]) ** 2).sum(1)
    sse = np.where(det > 0, sse, np.inf)
    return ke, kr, sse


def fit_bilinear(u, Q, q_max=None, name="curve"):
    """Least-squares bilinear fit of load–deflection samples.

    Parameters
    ----------
    u, Q : array_like, shape (n,)
        Deflection (m, strictly increasing, >= 0) and load (N, non-decreasing).
    q_max : float, optional
        Load the rms error is referred to, N (default ``Q[-1]``).

    Returns
    -------
    BilinearFit
        Minimiser of ``sum (B(u_i) - Q_i)^2`` over ``k_e, k_r, u_0``: for each ``u_0``
        the stiffnesses are exact linear least squares; ``u_0`` by a dense scan, a finer
        scan and golden-section refinement around the best point.
    """
    u, Q = _check_samples(u, Q)
    q_max = float(Q[-1]) if q_max is None else positive("q_max", q_max, "N")
    # SSE(u0) is smooth between samples and kinked at them: a scan ~10 points per sample
    # interval, a finer scan around its best point, then golden section
    grid = np.linspace(u[1], u[-2], 10 * u.size)
    i = int(np.argmin(_bilinear_sse(u, Q, grid)[2]))
    fine = np.linspace(grid[max(i - 2, 0)], grid[min(i + 2, grid.size - 1)], 201)
    j = int(np.argmin(_bilinear_sse(u, Q, fine)[2]))
    lo, hi = fine[max(j - 1, 0)], fine[min(j + 1, fine.size - 1)]
    g = (np.sqrt(5) - 1) / 2
    for _ in range(60):
        c, d = hi - g * (hi - lo), lo + g * (hi - lo)
        sc, sd = _bilinear_sse(u, Q, np.array([c, d]))[2]
        if sc < sd:
            hi = d
        else:
            lo = c
    u0 = np.array([(lo + hi) / 2])
    ke, kr, _ = _bilinear_sse(u, Q, u0)
    if not (ke[0] > 0 and kr[0] > 0):
        raise ParameterError(f"{name}: the bilinear fit gives a non-positive stiffness "
                             f"(k_elastic={ke[0]:.4g}, k_rigid={kr[0]:.4g} N/m); "
                             "the curve must be a hardening load–deflection characteristic")
    return BilinearFit(name, Bilinear(float(ke[0]), float(kr[0]), float(u0[0])), u, Q, q_max)


def fit_characteristic(curve, q_max, n=201, name=None):
    """Sample a characteristic (:func:`sample_curve`) and fit it (:func:`fit_bilinear`)."""
    u, Q = sample_curve(curve, q_max, n)
    return fit_bilinear(u, Q, q_max, name=name or getattr(curve, "name", "curve"))
